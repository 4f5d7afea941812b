//! Ranges and cross-field rules: the [`Validator`] every scenario kind builds its errors with.

use super::*;
use crate::signal::{JointSignals, Sine, SumOfSines};
use crate::urdf::{ChainDescription, DhSpec, UrdfError, UrdfOptions};
use dzlab_core::actuator::Friction;
use dzlab_core::control::{NominalModel, SlidingModeLaw, SlidingSurface, Switching};
use dzlab_core::dynamics::chain::ChainModel;
use dzlab_core::dynamics::{G1Form, Manipulator, TwoLinkArm, TwoLinkInertial};
use dzlab_core::sensor::{Encoder, JointSensors, VelocitySource};
use dzlab_core::{ParamError, Vector};

/// Validation context: builds errors that name the file. Shared by every scenario kind (arms
/// here and in [`crate::discrete_control`], study B in `teleop`, which adds its own checks in its
/// own `impl Validator` block). Public because a controller kind's
/// [`ControllerKindSpec::build`](super::ControllerKindSpec::build) takes it; only the crate makes one.
pub struct Validator<'a> {
    /// The source named in errors.
    pub(crate) file: &'a str,
}

/// The condition number above which `M(q0)` draws a warning: beyond 1e12 the solve
/// `M q̈ = τ − …` of every plant step keeps fewer than 4 significant digits of `q̈` (double
/// precision has ~16), so a run from there can diverge for numerical reasons alone (iCub at
/// q = 0: κ ≈ 1.8e17).
pub const MASS_MATRIX_CONDITION_WARNING: f64 = 1e12;

/// The 2-norm condition number of a symmetric matrix (`λ_max / λ_min` of its eigenvalues'
/// magnitudes); `∞` when it is singular or not positive definite.
pub fn spd_condition_number(m: nalgebra::DMatrix<f64>) -> f64 {
    let e = m.symmetric_eigen().eigenvalues;
    let (lo, hi) = e.iter().fold((f64::INFINITY, 0.0_f64), |(lo, hi), &l| (lo.min(l), hi.max(l.abs())));
    if lo > 0.0 { hi / lo } else { f64::INFINITY }
}

/// One warning line per coordinate of `desc` (its joints but the mimic joints) whose initial angle
/// `q0[i]` is outside its joint's `[lower, upper]` (none when `q0` does not have one entry per
/// coordinate: the length is refused elsewhere).
pub fn joint_limit_warnings(file: &str, desc: &crate::urdf::ChainDescription, q0: &[f64]) -> Vec<String> {
    let coordinates = desc.coordinates();
    if q0.len() != coordinates.len() {
        return Vec::new();
    }
    (0..q0.len())
        .filter(|&i| !(desc.lower[coordinates[i]]..=desc.upper[coordinates[i]]).contains(&q0[i]))
        .map(|i| {
            let j = coordinates[i];
            format!(
                "warning: {file}: `initial.q[{i}]` = {} is outside joint `{}`'s position limits [{}, {}] \
                 (the model's <limit>): dzlab does not enforce them, the run starts there",
                q0[i], desc.joint_names[j], desc.lower[j], desc.upper[j]
            )
        })
        .collect()
}

/// The warning line for a mass matrix at the initial state, `m` (n × n, column-major), of the
/// scenario `file`, when its condition number exceeds [`MASS_MATRIX_CONDITION_WARNING`].
pub fn mass_matrix_warning(file: &str, n: usize, m: &[f64]) -> Option<String> {
    let kappa = spd_condition_number(nalgebra::DMatrix::from_column_slice(n, n, m));
    if kappa <= MASS_MATRIX_CONDITION_WARNING {
        return None;
    }
    let what = if kappa.is_finite() {
        format!("ill-conditioned (condition number {kappa:.2e} > {MASS_MATRIX_CONDITION_WARNING:.0e})")
    } else {
        "singular or not positive definite".to_string()
    };
    Some(format!(
        "warning: {file}: the mass matrix M(q) at initial.q is {what}: each plant step solves M q̈ = τ with \
         few correct digits, and the run may diverge for numerical reasons alone; start from another \
         initial.q (away from the singular pose)"
    ))
}

impl Validator<'_> {
    /// Warns (once per message, on stderr) for each joint whose `initial.q` lies outside the
    /// chain's position limits (the URDF's `<limit lower upper>`): dzlab does not enforce them,
    /// so the run starts there as written ([`joint_limit_warnings`]).
    pub(crate) fn warn_beyond_joint_limits(&self, desc: &crate::urdf::ChainDescription, q0: &[f64]) {
        for w in joint_limit_warnings(self.file, desc, q0) {
            super::warn_once(&w);
        }
    }

    /// Warns (once per message, on stderr) when the plant's mass matrix at the initial state,
    /// `m` (n × n, column-major), is ill-conditioned ([`mass_matrix_warning`]).
    pub(crate) fn warn_ill_conditioned(&self, n: usize, m: &[f64]) {
        if let Some(w) = mass_matrix_warning(self.file, n, m) {
            super::warn_once(&w);
        }
    }

    pub(crate) fn invalid(&self, field: &str, value: impl ToString, allowed: &str) -> ScenarioError {
        ScenarioError::Invalid {
            file: self.file.into(),
            field: field.into(),
            value: value.to_string(),
            allowed: allowed.into(),
        }
    }

    /// `switching = "boundary_layer"` without its widths.
    pub(super) fn missing_boundary_layer(&self) -> ScenarioError {
        self.invalid(
            "controller.sliding.boundary_layer",
            "missing",
            "one width > 0 per joint for switching = \"boundary_layer\"",
        )
    }

    pub(crate) fn param(&self, prefix: &str, e: ParamError) -> ScenarioError {
        self.invalid(&format!("{prefix}.{}", e.field), e.value, e.allowed)
    }

    /// `field` has `len` entries where `n` (one per joint) are needed.
    pub(crate) fn count_of(&self, field: &str, len: usize, n: usize) -> ScenarioError {
        self.invalid(field, format!("{len} entries"), &format!("exactly {n} (one per joint)"))
    }

    pub(crate) fn positive(&self, field: &str, x: f64) -> Result<(), ScenarioError> {
        if x.is_finite() && x > 0.0 { Ok(()) } else { Err(self.invalid(field, x, "> 0 (finite)")) }
    }

    pub(crate) fn finite(&self, field: &str, x: f64) -> Result<(), ScenarioError> {
        if x.is_finite() { Ok(()) } else { Err(self.invalid(field, x, "a finite number")) }
    }

    /// A per-joint vector with every entry finite and ≥ `min`.
    pub(crate) fn joint_vec<const N: usize>(
        &self,
        field: &str,
        xs: &[f64],
        min: f64,
        allowed: &str,
    ) -> Result<Vector<N>, ScenarioError> {
        Ok(Vector::<N>::from_column_slice(&self.joint_values(field, xs, min, allowed, N)?))
    }

    /// [`Self::joint_vec`] for `n` joints known at run time.
    pub(crate) fn joint_values(
        &self,
        field: &str,
        xs: &[f64],
        min: f64,
        allowed: &str,
        n: usize,
    ) -> Result<Vec<f64>, ScenarioError> {
        if xs.len() != n {
            return Err(self.count_of(field, xs.len(), n));
        }
        for (j, &x) in xs.iter().enumerate() {
            if !(x.is_finite() && x >= min) {
                return Err(self.invalid(&format!("{field}[{j}]"), x, allowed));
            }
        }
        Ok(xs.to_vec())
    }

    pub(super) fn positive_vec<const N: usize>(&self, field: &str, xs: &[f64]) -> Result<Vector<N>, ScenarioError> {
        Ok(Vector::<N>::from_column_slice(&self.positive_values(field, xs, N)?))
    }

    /// [`Self::positive_vec`] for `n` joints known at run time.
    pub(super) fn positive_values(&self, field: &str, xs: &[f64], n: usize) -> Result<Vec<f64>, ScenarioError> {
        let v = self.joint_values(field, xs, 0.0, "> 0 (finite)", n)?;
        match v.iter().position(|&x| x <= 0.0) {
            Some(j) => Err(self.invalid(&format!("{field}[{j}]"), v[j], "> 0 (finite)")),
            None => Ok(v),
        }
    }

    /// A [`PerJoint`] value for `n` joints, every entry finite.
    pub(super) fn per_joint(&self, field: &str, p: &PerJoint, n: usize) -> Result<Vec<f64>, ScenarioError> {
        match p {
            PerJoint::Each(v) if v.len() != n => return Err(self.count_of(field, v.len(), n)),
            _ => {}
        }
        let out: Vec<f64> = (0..n).map(|j| p.get(j)).collect();
        match out.iter().position(|x| !x.is_finite()) {
            Some(j) => Err(self.invalid(&format!("{field}[{j}]"), out[j], "a finite number")),
            None => Ok(out),
        }
    }

    pub(super) fn plant(&self, prefix: &str, p: &PlantSpec) -> Result<TwoLinkArm, ScenarioError> {
        match *p {
            PlantSpec::TwoLink { m1, m2, l1, l2, g, g1_form } => {
                let form = match g1_form {
                    G1FormSpec::Standard => G1Form::Standard,
                    G1FormSpec::AsPrinted => G1Form::AsPrinted,
                };
                TwoLinkArm::new(m1, m2, l1, l2, g, form).map_err(|e| self.param(prefix, e))
            }
            ref other => Err(self.invalid(&format!("{prefix}.kind"), plant_kind(other), "\"two_link\"")),
        }
    }

    /// A chain plant's description: the file (relative to the scenario's folder) read, its
    /// armature and gravity replaced by the scenario's.
    pub(super) fn sensors(&self, s: &SensorSpec) -> Result<JointSensors, ScenarioError> {
        if !(1..=dzlab_core::sensor::MAX_WINDOW).contains(&s.velocity_window) {
            return Err(self.invalid("sensor.velocity_window", s.velocity_window, "1 ..= 31 (samples)"));
        }
        let encoder = if s.ppr == 0 { Encoder::EXACT } else { Encoder::new(s.ppr, s.quadrature) };
        let velocity = match s.velocity {
            VelocitySpec::Exact => VelocitySource::Exact,
            VelocitySpec::BackwardDifference => VelocitySource::BackwardDifference { window: s.velocity_window },
        };
        JointSensors::new(encoder, velocity, s.delay_samples).map_err(|e| self.param("sensor", e))
    }

    pub(super) fn plant_inertial(&self, prefix: &str, p: &PlantSpec) -> Result<TwoLinkInertial, ScenarioError> {
        match *p {
            PlantSpec::TwoLinkInertial { m1, m2, l1, l2, lc1, lc2, i1, i2, g } => {
                TwoLinkInertial::new(m1, m2, l1, l2, lc1, lc2, i1, i2, g).map_err(|e| self.param(prefix, e))
            }
            ref other => Err(self.invalid(&format!("{prefix}.kind"), plant_kind(other), "\"two_link_inertial\"")),
        }
    }

    pub(super) fn chain(&self, prefix: &str, p: &PlantSpec) -> Result<ChainDescription, ScenarioError> {
        let (file, armature, gravity, urdf) = match p {
            PlantSpec::Urdf { file, tip, base, locked, inertia, mimic, armature, gravity } => {
                (file, armature, gravity, Some((tip, base, locked, *inertia, *mimic)))
            }
            PlantSpec::Dh { file, armature, gravity } => (file, armature, gravity, None),
            other => return Err(self.invalid(&format!("{prefix}.kind"), plant_kind(other), "\"urdf\" or \"dh\"")),
        };
        let err = |message: String| ScenarioError::File {
            file: self.file.into(),
            field: format!("{prefix}.file"),
            message: one_line(&message),
        };
        let (text, name) = read_relative(self.file, file).map_err(|e| err(e.to_string()))?;
        // The joint count is bounded before anything beyond parsing (validation is O(n³) in time
        // and O(n²) in memory: a file of 10⁵ joints would otherwise run out of memory).
        let too_many = |n: usize| {
            if n > MAX_HEAP_JOINTS {
                Err(self.invalid(
                    &format!("{prefix}.file"),
                    format!("{file} with {n} joints"),
                    &format!("at most {MAX_HEAP_JOINTS} movable joints"),
                ))
            } else {
                Ok(())
            }
        };
        let mut desc = if let Some((tip, base, locked, inertia, mimic)) = urdf {
            let options = UrdfOptions { tip: tip.clone(), base: base.clone(), locked: locked.clone(), inertia, mimic };
            ChainDescription::from_urdf_str_with(&text, &name, &options).map_err(|e| {
                let field = match &e {
                    UrdfError::BadTip { .. } | UrdfError::AmbiguousTip { .. } => format!("{prefix}.tip"),
                    UrdfError::BadBase { .. } => format!("{prefix}.base"),
                    UrdfError::BadLocked { joint, .. } => format!("{prefix}.locked.{joint}"),
                    _ => return err(format!("{name}: {e}")),
                };
                ScenarioError::File { file: self.file.into(), field, message: one_line(&format!("{name}: {e}")) }
            })?
        } else {
            let spec = DhSpec::parse(&text, &name).map_err(|e| err(format!("{name}: {e}")))?;
            too_many(spec.links.len())?;
            spec.description().map_err(|e| err(format!("{name}: {e}")))?
        };
        too_many(desc.dof())?;
        // One entry per coordinate: the movable joints but the mimic joints (which follow theirs).
        let coordinates = desc.coordinates();
        let n = coordinates.len();
        if armature.len() != n {
            let what = if desc.mimic.is_empty() {
                format!("exactly {n} (one per joint of {name})")
            } else {
                format!(
                    "exactly {n} (one per coordinate of {name}: its {} mimic joints follow theirs)",
                    desc.mimic.len()
                )
            };
            return Err(self.invalid(&format!("{prefix}.armature"), format!("{} entries", armature.len()), &what));
        }
        for (j, &a) in armature.iter().enumerate() {
            if !(a.is_finite() && a >= 0.0) {
                return Err(self.invalid(&format!("{prefix}.armature[{j}]"), a, ">= 0 (kg m^2)"));
            }
        }
        for (i, &g) in gravity.iter().enumerate() {
            self.finite(&format!("{prefix}.gravity[{i}]"), g)?;
        }
        for w in &desc.warnings {
            warn_once(&format!("warning: {}: {name}: {w}", self.file));
        }
        // A coordinate's armature sits on its own joint (a mimic joint's is 0).
        desc.armature = vec![0.0; desc.dof()];
        for (&j, &a) in coordinates.iter().zip(armature) {
            desc.armature[j] = a;
        }
        desc.gravity = (*gravity).into();
        Ok(desc)
    }

    /// The fixed-size model of a chain whose joint count is `N`.
    pub(super) fn chain_model<const N: usize>(
        &self,
        prefix: &str,
        d: &ChainDescription,
    ) -> Result<ChainModel<N>, ScenarioError> {
        d.model::<N>().map_err(|e| ScenarioError::File {
            file: self.file.into(),
            field: format!("{prefix}.file"),
            message: e.to_string(),
        })
    }

    pub(super) fn friction<const N: usize>(
        &self,
        prefix: &str,
        f: &FrictionSpec,
    ) -> Result<Friction<N>, ScenarioError> {
        let (c, v) = self.friction_values(prefix, f, N)?;
        let (c, v) = (Vector::<N>::from_column_slice(&c), Vector::<N>::from_column_slice(&v));
        Friction::new(c.into(), v.into()).map_err(|e| self.param(prefix, e))
    }

    /// `(coulomb, viscous)` of a `[friction]` table for `n` joints, each ≥ 0.
    pub(super) fn friction_values(
        &self,
        prefix: &str,
        f: &FrictionSpec,
        n: usize,
    ) -> Result<(Vec<f64>, Vec<f64>), ScenarioError> {
        let c = self.joint_values(&format!("{prefix}.coulomb"), &f.coulomb, 0.0, ">= 0 (N m)", n)?;
        let v = self.joint_values(&format!("{prefix}.viscous"), &f.viscous, 0.0, ">= 0 (N m s/rad)", n)?;
        Ok((c, v))
    }

    pub(crate) fn signals<const N: usize>(
        &self,
        prefix: &str,
        s: &[SignalSpec],
    ) -> Result<JointSignals<N>, ScenarioError> {
        let list = self.signal_list(prefix, s, N)?;
        let len = list.len();
        let joints: [_; N] = list
            .try_into()
            .map_err(|_| self.invalid(prefix, format!("{len} entries"), &format!("exactly {N} (one per joint)")))?;
        Ok(JointSignals(joints))
    }

    /// One validated sum of sines per joint, for `n` joints.
    pub(crate) fn signal_list(
        &self,
        prefix: &str,
        s: &[SignalSpec],
        n: usize,
    ) -> Result<Vec<SumOfSines>, ScenarioError> {
        if s.len() != n {
            return Err(self.count_of(prefix, s.len(), n));
        }
        let mut out = Vec::with_capacity(n);
        for (j, sig) in s.iter().enumerate() {
            self.finite(&format!("{prefix}[{j}].offset"), sig.offset)?;
            let mut terms = Vec::with_capacity(sig.sines.len());
            for (i, t) in sig.sines.iter().enumerate() {
                let p = format!("{prefix}[{j}].sines[{i}]");
                self.finite(&format!("{p}.amplitude"), t.amplitude)?;
                self.finite(&format!("{p}.omega"), t.omega)?;
                self.finite(&format!("{p}.phase"), t.phase)?;
                terms.push(Sine { amplitude: t.amplitude, omega: t.omega, phase: t.phase });
            }
            out.push(SumOfSines { offset: sig.offset, terms });
        }
        Ok(out)
    }

    pub(super) fn controller<const N: usize, M: Manipulator<N> + Copy>(
        &self,
        c: &ControllerSpec,
        dt: f64,
        model: M,
    ) -> Result<AnyController<N, M>, ScenarioError> {
        let friction = self.friction::<N>("controller.nominal.friction", &c.nominal().friction)?;
        let nominal = NominalModel { model, friction };
        if !c.uses_nominal_friction() && friction != Friction::NONE {
            return Err(self.invalid(
                "controller.nominal.friction",
                "non-zero",
                &format!(
                    "zero coulomb and viscous for kind = \"{}\" (it uses the rigid-body model only)",
                    c.kind().as_str()
                ),
            ));
        }
        c.build(self, dt, nominal)
    }

    pub(super) fn sliding<const N: usize, M: Manipulator<N>>(
        &self,
        s: &SlidingSpec,
        nominal: NominalModel<N, M>,
    ) -> Result<SlidingModeLaw<N, M>, ScenarioError> {
        let c = self.positive_vec::<N>("controller.sliding.c", &s.c)?;
        let kg = self.joint_vec::<N>("controller.sliding.kg", &s.kg, 0.0, ">= 0")?;
        let ks = self.joint_vec::<N>("controller.sliding.ks", &s.ks, 0.0, ">= 0")?;
        let switching = match (s.switching, &s.boundary_layer) {
            (SwitchingKind::Sign, _) => Switching::Sign,
            (SwitchingKind::BoundaryLayer, Some(phi)) => {
                Switching::BoundaryLayer(self.positive_vec::<N>("controller.sliding.boundary_layer", phi)?)
            }
            (SwitchingKind::BoundaryLayer, None) => return Err(self.missing_boundary_layer()),
        };
        let law =
            SlidingModeLaw { surface: SlidingSurface { c }, kg, ks, switching, sign: s.switching_sign.into(), nominal };
        law.validate().map_err(|e| self.param("controller.sliding", e))?;
        Ok(law)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const V: Validator<'static> = Validator { file: "dir/f.toml" };

    #[test]
    pub(super) fn range_errors_are_one_line_naming_file_field_and_range() {
        assert_eq!(
            V.positive("timing.control_period", 0.0).unwrap_err().to_string(),
            "dir/f.toml: `timing.control_period` = 0: allowed > 0 (finite)"
        );
        assert!(V.positive("duration", 1e-9).is_ok());
        assert_eq!(
            V.positive("duration", f64::INFINITY).unwrap_err().to_string(),
            "dir/f.toml: `duration` = inf: must be finite (allowed > 0)"
        );
        assert_eq!(
            V.finite("initial.q", f64::NAN).unwrap_err().to_string(),
            "dir/f.toml: `initial.q` = NaN: must be finite"
        );
        assert_eq!(
            V.joint_values("controller.pd.kp", &[1.0, -1.0], 0.0, ">= 0", 2).unwrap_err().to_string(),
            "dir/f.toml: `controller.pd.kp[1]` = -1: allowed >= 0"
        );
        assert_eq!(
            V.joint_values("controller.pd.kp", &[1.0, 2.0, 3.0], 0.0, ">= 0", 2).unwrap_err().to_string(),
            "dir/f.toml: `controller.pd.kp` = 3 entries: allowed exactly 2 (one per joint)"
        );
        assert_eq!(V.joint_vec::<2>("controller.pd.kp", &[1.0, 0.0], 0.0, ">= 0").unwrap(), Vector::<2>::new(1.0, 0.0));
        assert_eq!(
            V.positive_vec::<2>("plant.armature", &[1.0, 0.0]).unwrap_err().to_string(),
            "dir/f.toml: `plant.armature[1]` = 0: allowed > 0 (finite)"
        );
        assert_eq!(V.per_joint("x", &PerJoint::All(2.5), 3).unwrap(), vec![2.5; 3]);
        assert_eq!(
            V.per_joint("x", &PerJoint::Each(vec![1.0]), 3).unwrap_err().to_string(),
            "dir/f.toml: `x` = 1 entries: allowed exactly 3 (one per joint)"
        );
    }

    /// κ(M(q0)): iCub at q = 0 (the whole 32-joint tree, its fingers in line) is far beyond the
    /// bound and warns; the iiwa model at q = 0 and a diagonal matrix do not; a singular or
    /// indefinite matrix is ∞.
    #[test]
    fn an_ill_conditioned_mass_matrix_at_the_initial_state_warns() {
        use dzlab_core::dynamics::chain::heap::{ChainDataDyn, crba};
        let kappa_at_zero = |path: &str| {
            let text = std::fs::read_to_string(path).unwrap();
            let options = crate::urdf::UrdfOptions { tip: Some("l_gripper".into()), ..Default::default() };
            let options = if path.contains("icub") { options } else { Default::default() };
            let d = crate::urdf::ChainDescription::from_urdf_str_with(&text, path, &options).unwrap();
            let model = d.model_dyn().unwrap();
            let mut data = ChainDataDyn::new(d.dof());
            let m = crba(&model, &mut data, &vec![0.0; d.dof()]).clone();
            (d.dof(), m)
        };
        let root = env!("CARGO_MANIFEST_DIR");
        let (n, m) = kappa_at_zero(&format!("{root}/tests/fixtures/urdf_corpus/icub.urdf"));
        assert_eq!(n, 32);
        let kappa = spd_condition_number(m.clone());
        assert!(kappa > 1e15, "iCub at q = 0: κ = {kappa:e}");
        let w = mass_matrix_warning("s/icub.toml", n, m.as_slice()).expect("a warning");
        assert!(w.starts_with("warning: s/icub.toml: the mass matrix M(q) at initial.q is ill-conditioned"), "{w}");
        let (n, m) = kappa_at_zero(&format!("{root}/../../models/iiwa14_class.urdf"));
        let kappa = spd_condition_number(m.clone());
        assert!(kappa < MASS_MATRIX_CONDITION_WARNING, "iiwa at q = 0: κ = {kappa:e}");
        assert_eq!(mass_matrix_warning("s/iiwa.toml", n, m.as_slice()), None);
        let diag = nalgebra::DMatrix::from_diagonal(&nalgebra::DVector::from_vec(vec![2.0, 0.5]));
        assert_eq!(spd_condition_number(diag), 4.0);
        let singular = nalgebra::DMatrix::from_row_slice(2, 2, &[1.0, 1.0, 1.0, 1.0]);
        assert_eq!(spd_condition_number(singular.clone()), f64::INFINITY);
        let w = mass_matrix_warning("f.toml", 2, singular.as_slice()).unwrap();
        assert!(w.contains("singular or not positive definite"), "{w}");
        let indefinite = nalgebra::DMatrix::from_row_slice(2, 2, &[1.0, 0.0, 0.0, -1.0]);
        assert_eq!(spd_condition_number(indefinite), f64::INFINITY);
    }

    /// An initial angle beyond the URDF's limits is named (joint, value, limits), one line each.
    #[test]
    fn an_initial_state_beyond_the_joint_limits_warns() {
        let text =
            std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../../models/iiwa14_class.urdf")).unwrap();
        let d = crate::urdf::ChainDescription::from_urdf_str(&text, "iiwa14_class.urdf").unwrap();
        let n = d.dof();
        assert!(joint_limit_warnings("s.toml", &d, &vec![0.0; n]).is_empty());
        let mut q0 = vec![0.0; n];
        q0[1] = d.upper[1] + 0.1;
        let w = joint_limit_warnings("s.toml", &d, &q0);
        assert_eq!(w.len(), 1, "{w:?}");
        assert!(
            w[0].starts_with(&format!(
                "warning: s.toml: `initial.q[1]` = {} is outside joint `{}`'s position limits [",
                q0[1], d.joint_names[1]
            )),
            "{}",
            w[0]
        );
        assert!(joint_limit_warnings("s.toml", &d, &[0.0]).is_empty(), "a wrong length is refused elsewhere");
    }

    /// A built-in scenario with `set` applied, loaded (parse, validate, build): the error's text.
    pub(super) fn load_error(set: &str) -> String {
        let text = crate::builtin::get("scenarios/ffsgr_pd.toml").unwrap();
        Scenario::from_toml_str(text, "s/ffsgr_pd.toml", &[set.to_string()]).unwrap_err().to_string()
    }

    #[test]
    pub(super) fn scenario_ranges_are_checked_with_one_line_errors() {
        let text = crate::builtin::get("scenarios/ffsgr_pd.toml").unwrap();
        Scenario::from_toml_str(text, "s/ffsgr_pd.toml", &[]).expect("the built-in file is valid");
        for (set, want) in [
            ("sensor.delay_samples=64", "s/ffsgr_pd.toml: `sensor.delay_samples` = 64: allowed 0 ..= 63"),
            ("timing.control_period=-0.001", "s/ffsgr_pd.toml: `timing.control_period` = -0.001: allowed > 0 (finite)"),
            (
                "controller.pd.kp=[180.0]",
                "s/ffsgr_pd.toml: `controller.pd.kp` = 1 entries: allowed exactly 2 (one per joint)",
            ),
            ("limits.max_abs_q=0.0", "s/ffsgr_pd.toml: `limits.max_abs_q` = 0: allowed > 0 (finite)"),
        ] {
            let e = load_error(set);
            assert_eq!(e, want, "--set {set}");
            assert!(!e.contains('\n'));
        }
    }
}
