// The controller's constructor calls, written out and rebuilt on the host: one text for both
// precisions. `build.rs` includes this file twice, in `mod double` (`dz` = `dzlab_core`,
// `Real = f64`) and in `mod single` (`dz` = `dzlab_core_f32`, `Real = f32`); every float is
// written with `{:?}` of its own type, which parses back to the same bits as a literal of that
// type, so the board's constructors receive exactly the values the simulator's did.

use dz::Real;
use dz::Vector;
use dz::actuator::Friction;
use dz::control::{NominalModel, Pd, Rasmc, SlidingModeLaw, SlidingSurface, Smc, Switching, SwitchingSign};
use dz::dynamics::chain::spatial::{M3, Se3, V3};
use dz::dynamics::chain::{ChainModel, JointKind};
use dz::dynamics::{G1Form, Manipulator, TwoLinkArm};
use dz::estimator::{DeadZoneNn, RbfLayer, SNorm, WcNorm, WidthConvention};

/// The RASMC type the firmware runs (`N` joints on the model `M`: the 2-link arm, or a chain).
pub type Ctrl<const N: usize, M> = Rasmc<N, M>;
/// The PD type the firmware runs.
pub type PdCtrl<const N: usize, M> = Pd<N, M>;
/// The SMC type the firmware runs (eq. 31 without the networks).
pub type SmcCtrl<const N: usize, M> = Smc<N, M>;

/// A nominal model the firmware can be written for: rebuilt on the host by the calls its
/// [`ModelText::source`] writes, which must give the same value back.
pub trait ModelText<const N: usize>: Manipulator<N> + PartialEq + Sized {
    /// The model's type as written in `controller.rs`.
    fn type_name() -> String;
    /// The model rebuilt by the calls [`ModelText::source`] writes.
    fn rebuild(&self) -> Result<Self, dz::ParamError>;
    /// The model's constructor call (an expression ending in `?` where it validates).
    fn source(&self) -> String;
}

impl ModelText<2> for TwoLinkArm {
    fn type_name() -> String {
        "TwoLinkArm".into()
    }

    fn rebuild(&self) -> Result<Self, dz::ParamError> {
        TwoLinkArm::new(self.m1, self.m2, self.l1, self.l2, self.g, self.g1_form)
    }

    fn source(&self) -> String {
        let g1 = match self.g1_form {
            G1Form::Standard => "G1Form::Standard",
            G1Form::AsPrinted => "G1Form::AsPrinted",
        };
        format!(
            "TwoLinkArm::new({}, {}, {}, {}, {}, {g1})?",
            num(self.m1),
            num(self.m2),
            num(self.l1),
            num(self.l2),
            num(self.g)
        )
    }
}

/// A chain (`[plant] kind = "urdf"` or `"dh"`): written field by field as a struct literal (every
/// field is plain data; the simulator validated the model it built).
impl<const N: usize> ModelText<N> for ChainModel<N> {
    fn type_name() -> String {
        format!("ChainModel<{N}>")
    }

    fn rebuild(&self) -> Result<Self, dz::ParamError> {
        // Every field by name (no `..`): a field added to the model stops this build until
        // `source` writes it too.
        Ok(ChainModel {
            parent: self.parent,
            kind: self.kind,
            axis: self.axis,
            placement: self.placement,
            inertia: self.inertia,
            armature: self.armature,
            viscous: self.viscous,
            coulomb: self.coulomb,
            lower: self.lower,
            upper: self.upper,
            effort: self.effort,
            velocity: self.velocity,
            gravity: self.gravity,
            tool: self.tool,
            tool_body: self.tool_body,
        })
    }

    fn source(&self) -> String {
        let v3 = |v: &V3| format!("V3::new({}, {}, {})", num(v.x), num(v.y), num(v.z));
        let m3 = |m: &M3| {
            let e: Vec<String> = (0..3).flat_map(|r| (0..3).map(move |c| (r, c))).map(|rc| num(m[rc])).collect();
            format!("M3::new({})", e.join(", "))
        };
        let se3 = |p: &Se3| format!("Se3 {{ rot: {}, trans: {} }}", m3(&p.rot), v3(&p.trans));
        let arr = |items: Vec<String>| format!("[{}]", items.join(", "));
        let parent = arr(self.parent.iter().map(|p| format!("{p:?}")).collect());
        let kind = arr(
            self.kind
                .iter()
                .map(|k| match k {
                    JointKind::Revolute => "JointKind::Revolute".to_string(),
                    JointKind::Prismatic => "JointKind::Prismatic".to_string(),
                })
                .collect(),
        );
        let inertia = arr(
            self.inertia.iter().map(|i| format!("Inertia {{ m: {}, h: {}, i_o: {} }}", num(i.m), v3(&i.h), m3(&i.i_o))).collect(),
        );
        format!(
            "ChainModel::<{N}> {{ parent: {parent}, kind: {kind}, axis: {axis}, placement: {placement}, inertia: {inertia}, armature: {armature}, viscous: {viscous}, coulomb: {coulomb}, lower: {lower}, upper: {upper}, effort: {effort}, velocity: {velocity}, gravity: {gravity}, tool: {tool}, tool_body: {tool_body} }}",
            axis = arr(self.axis.iter().map(v3).collect()),
            placement = arr(self.placement.iter().map(se3).collect()),
            armature = list(&self.armature),
            viscous = list(&self.viscous),
            coulomb = list(&self.coulomb),
            lower = list(&self.lower),
            upper = list(&self.upper),
            effort = list(&self.effort),
            velocity = list(&self.velocity),
            gravity = v3(&self.gravity),
            tool = se3(&self.tool),
            tool_body = self.tool_body,
        )
    }
}

/// The arguments of `RbfLayer::new` for one layer: the centres, one width, the convention.
#[derive(Debug, Clone, PartialEq)]
pub struct LayerArgs {
    pub centres: Vec<Real>,
    pub width: Real,
    pub convention: WidthConvention,
}

impl LayerArgs {
    fn build(&self) -> Result<RbfLayer, dz::ParamError> {
        RbfLayer::new(&self.centres, &[self.width], self.convention)
    }
}

/// The layers of the controller in the order estimator, compensator of joint 0, then of joint 1, …
fn layers_of<const N: usize, M>(c: &Ctrl<N, M>) -> Vec<&RbfLayer> {
    c.nn.iter().flat_map(|nn| [&nn.estimator, &nn.compensator]).collect()
}

/// The controller rebuilt on the host by the constructor calls [`source`] writes.
pub fn rebuild<const N: usize, M: ModelText<N>>(c: &Ctrl<N, M>, layers: &[LayerArgs]) -> Result<Ctrl<N, M>, dz::ParamError> {
    let law = rebuild_law(&c.law)?;
    let built: Vec<RbfLayer> = layers.iter().map(LayerArgs::build).collect::<Result<_, _>>()?;
    let nn = |j: usize| DeadZoneNn { estimator: built[2 * j], compensator: built[2 * j + 1], ..c.nn[j] };
    Rasmc::new(law, core::array::from_fn(nn), c.s_norm, c.wc_norm, c.dt)
}

/// The sliding-mode law rebuilt by the calls [`law_source`] writes (the nominal model through
/// the core's validating constructors, the rest field by field).
fn rebuild_law<const N: usize, M: ModelText<N>>(law: &SlidingModeLaw<N, M>) -> Result<SlidingModeLaw<N, M>, dz::ParamError> {
    let f = &law.nominal.friction;
    let nominal = NominalModel { model: law.nominal.model.rebuild()?, friction: Friction::new(f.coulomb, f.viscous)? };
    Ok(SlidingModeLaw {
        surface: SlidingSurface { c: law.surface.c },
        kg: law.kg,
        ks: law.ks,
        switching: law.switching,
        sign: law.sign,
        nominal,
    })
}

/// The SMC controller rebuilt on the host by the constructor calls [`source_smc`] writes.
pub fn rebuild_smc<const N: usize, M: ModelText<N>>(c: &SmcCtrl<N, M>) -> Result<SmcCtrl<N, M>, dz::ParamError> {
    Ok(Smc { law: rebuild_law(&c.law)? })
}

/// The statements `let nominal = …; let law = …;` of [`rebuild_law`], written out (indented
/// for the body of `controller()`; `v` is the generated closure that makes a `Vector<N>`).
fn law_source<const N: usize, M: ModelText<N>>(law: &SlidingModeLaw<N, M>) -> String {
    let f = &law.nominal.friction;
    let switching = match law.switching {
        Switching::Sign => "Switching::Sign".to_string(),
        Switching::BoundaryLayer(phi) => format!("Switching::BoundaryLayer(v({}))", vecn(&phi)),
    };
    let sign = match law.sign {
        SwitchingSign::Plus => "SwitchingSign::Plus",
        SwitchingSign::AsPrinted => "SwitchingSign::AsPrinted",
    };
    format!(
        r#"let nominal = NominalModel {{
        model: {model},
        friction: Friction::new({coulomb}, {viscous})?,
    }};
    let law = SlidingModeLaw {{
        surface: SlidingSurface {{ c: v({c}) }},
        kg: v({kg}),
        ks: v({ks}),
        switching: {switching},
        sign: {sign},
        nominal,
    }};"#,
        model = law.nominal.model.source(),
        coulomb = list(&f.coulomb),
        viscous = list(&f.viscous),
        c = vecn(&law.surface.c),
        kg = vecn(&law.kg),
        ks = vecn(&law.ks),
    )
}

/// The head of `controller.rs`: the joint count, the control period and the controller type.
fn head<const N: usize>(path: &str, period: Real, what: &str, ty: &str) -> String {
    format!(
        r#"// Generated by build.rs from {path}: its controller, every value from the file.

/// Joints of the controller (the scenario's).
pub const N: usize = {N};

/// Control period \[s\] ({what}).
pub const PERIOD: Real = {period};

/// The controller type.
pub type Ctrl = {ty};
"#,
        period = num(period),
    )
}

/// The text of `controller.rs` for an SMC scenario: [`rebuild_smc`], written out.
pub fn source_smc<const N: usize, M: ModelText<N>>(path: &str, c: &SmcCtrl<N, M>, period: Real) -> String {
    let head = head::<N>(path, period, "the scenario's `timing.control_period`", &format!("Smc<{N}, {}>", M::type_name()));
    format!(
        r#"{head}
/// The controller of `{path}`, or the field the core's constructors reject.
pub fn controller() -> Result<Ctrl, ParamError> {{
    let v = |a: [Real; N]| Vector::<N>::from(a);
    {law}
    Ok(Smc {{ law }})
}}
"#,
        law = law_source(&c.law),
    )
}

/// The PD controller rebuilt on the host by the constructor calls [`source_pd`] writes.
pub fn rebuild_pd<const N: usize, M: ModelText<N>>(c: &PdCtrl<N, M>) -> Result<PdCtrl<N, M>, dz::ParamError> {
    let gravity = match &c.gravity_compensation {
        Some(m) => Some(m.rebuild()?),
        None => None,
    };
    Pd::new(c.kp, c.kd, gravity)
}

/// The text of `controller.rs` for a PD scenario: [`rebuild_pd`], written out.
pub fn source_pd<const N: usize, M: ModelText<N>>(path: &str, c: &PdCtrl<N, M>, period: Real) -> String {
    let gravity = match &c.gravity_compensation {
        Some(m) => format!("Some({})", m.source()),
        None => "None".into(),
    };
    let head = head::<N>(path, period, "the scenario's `timing.control_period`", &format!("Pd<{N}, {}>", M::type_name()));
    format!(
        r#"{head}
/// The controller of `{path}`, or the field the core's constructors reject.
pub fn controller() -> Result<Ctrl, ParamError> {{
    let v = |a: [Real; N]| Vector::<N>::from(a);
    Pd::new(v({kp}), v({kd}), {gravity})
}}
"#,
        kp = vecn(&c.kp),
        kd = vecn(&c.kd),
    )
}

/// A float as a Rust literal that parses back to the same bits (the runtime values are validated
/// finite; the others are written as the named constants).
fn num(x: Real) -> String {
    match x {
        x if x.is_nan() => "Real::NAN".into(),
        Real::INFINITY => "Real::INFINITY".into(),
        Real::NEG_INFINITY => "Real::NEG_INFINITY".into(),
        x => format!("{x:?}"),
    }
}

fn list(a: &[Real]) -> String {
    format!("[{}]", a.iter().map(|&x| num(x)).collect::<Vec<_>>().join(", "))
}

fn vecn<const N: usize>(v: &Vector<N>) -> String {
    list(v.as_slice())
}

/// `a` where every joint has it, else `[a, b, …][j]`.
fn per_joint(items: Vec<String>) -> String {
    if items.iter().all(|x| *x == items[0]) { items[0].clone() } else { format!("[{}][j]", items.join(", ")) }
}

/// The text of `controller.rs`: [`rebuild`], written out.
pub fn source<const N: usize, M: ModelText<N>>(path: &str, c: &Ctrl<N, M>, layers: &[LayerArgs]) -> String {
    let s_norm = match c.s_norm {
        SNorm::Joint => "SNorm::Joint",
        SNorm::Vector => "SNorm::Vector",
    };
    let wc_norm = match c.wc_norm {
        WcNorm::Matrix => "WcNorm::Matrix",
        WcNorm::Joint => "WcNorm::Joint",
    };
    let new_layer = |l: &LayerArgs| {
        let convention = match l.convention {
            WidthConvention::TwoBSquared => "WidthConvention::TwoBSquared",
            WidthConvention::BSquared => "WidthConvention::BSquared",
        };
        format!("RbfLayer::new(&{}, &[{}], {convention})?", list(&l.centres), num(l.width))
    };
    // One `layer` when all the layers are the same arguments, else `layers[i]` for each distinct one.
    let mut distinct: Vec<&LayerArgs> = Vec::new();
    let index: Vec<usize> = layers
        .iter()
        .map(|l| {
            distinct.iter().position(|d| *d == l).unwrap_or_else(|| {
                distinct.push(l);
                distinct.len() - 1
            })
        })
        .collect();
    let layers_let = match distinct[..] {
        [one] => format!("let layer = {};", new_layer(one)),
        _ => format!("let layers = [{}];", distinct.iter().map(|l| new_layer(l)).collect::<Vec<_>>().join(", ")),
    };
    let name = |i: usize| if distinct.len() == 1 { "layer".to_string() } else { format!("layers[{i}]") };
    let nn = |field: fn(&DeadZoneNn) -> Real| per_joint(c.nn.iter().map(|n| num(field(n))).collect());
    let head = head::<N>(path, c.dt, "the controller's period, `Rasmc::dt`", &format!("Rasmc<{N}, {}>", M::type_name()));
    format!(
        r#"{head}
/// The controller of `{path}`, or the field the core's constructors reject.
pub fn controller() -> Result<Ctrl, ParamError> {{
    let v = |a: [Real; N]| Vector::<N>::from(a);
    {law}
    {layers_let}
    let (s_gain, t_gain) = ({s_gain}, {t_gain});
    let nn = |j: usize| DeadZoneNn {{
        estimator: {estimator},
        compensator: {compensator},
        s_gain: s_gain[j],
        t_gain: t_gain[j],
        k1: {k1},
        k2: {k2},
        w_d0: {w_d0},
        w_c0: {w_c0},
    }};
    Rasmc::new(law, core::array::from_fn(nn), {s_norm}, {wc_norm}, PERIOD)
}}
"#,
        law = law_source(&c.law),
        s_gain = list(&c.nn.iter().map(|n| n.s_gain).collect::<Vec<_>>()),
        t_gain = list(&c.nn.iter().map(|n| n.t_gain).collect::<Vec<_>>()),
        estimator = per_joint((0..N).map(|j| name(index[2 * j])).collect()),
        compensator = per_joint((0..N).map(|j| name(index[2 * j + 1])).collect()),
        k1 = nn(|n| n.k1),
        k2 = nn(|n| n.k2),
        w_d0 = nn(|n| n.w_d0),
        w_c0 = nn(|n| n.w_c0),
    )
}

/// The arguments of the loaded controller's layers (two a joint): its centres, and the width and
/// its convention from the validated `[controller.estimator]` (a built layer keeps `1/den` only).
pub fn rasmc_layers<const N: usize, M>(c: &Ctrl<N, M>, est: &dzlab_sim::scenario::EstimatorSpec) -> Vec<LayerArgs> {
    use dzlab_sim::scenario::WidthConventionSpec;
    let convention = match est.width_convention {
        WidthConventionSpec::TwoBSquared => WidthConvention::TwoBSquared,
        WidthConventionSpec::BSquared => WidthConvention::BSquared,
    };
    layers_of(c).into_iter().map(|l| LayerArgs { centres: l.centres().to_vec(), width: est.width as Real, convention }).collect()
}

/// The text of `controller.rs` for a loaded controller, after checking that the written calls,
/// run on the host, give the simulator's controller back.
pub fn emit<const N: usize, M: ModelText<N>>(
    path: &str,
    loaded: Loaded<Ctrl<N, M>, PdCtrl<N, M>, SmcCtrl<N, M>, LayerArgs, Real>,
) -> Result<String, BuildError> {
    let unrebuildable = || BuildError::Rebuild { file: path.into() };
    match loaded {
        Loaded::Rasmc(ctrl, layers) => {
            if rebuild(&ctrl, &layers).as_ref() != Ok(&*ctrl) {
                return Err(unrebuildable());
            }
            Ok(source(path, &ctrl, &layers))
        }
        Loaded::Pd(pd, period) => {
            if rebuild_pd(&pd).as_ref() != Ok(&pd) {
                return Err(unrebuildable());
            }
            Ok(source_pd(path, &pd, period))
        }
        Loaded::Smc(smc, period) => {
            if rebuild_smc(&smc).as_ref() != Ok(&smc) {
                return Err(unrebuildable());
            }
            Ok(source_smc(path, &smc, period))
        }
    }
}
