//! `--draw KEY=DIST` and a scenario's `[montecarlo.draws]`: the distributions of a Monte Carlo
//! study's parameters, and the draws that become `--set` overrides (`dzlab montecarlo`'s module
//! documentation has the forms, the ranges and the seeding). Parsed and checked here, with the
//! other overrides of a scenario, before anything runs; a bad distribution is one line naming the
//! file (or `--draw`), the key and the allowed range.

use crate::json_schema::DistTable;
use rand::SeedableRng;
use rand::rngs::ChaCha12Rng;
use rand_distr::{Distribution, LogNormal, Normal, Uniform};
use serde::{Deserialize, Serialize};

/// The scenario table holding the distributions.
pub const TABLE: &str = "montecarlo";

/// Least probability a truncation interval must hold (rejection sampling draws 1/p times on
/// average).
const MIN_MASS: f64 = 1e-3;

/// Redraws before a truncated draw gives up (at `MIN_MASS` the chance of reaching it is e^-1000).
const MAX_TRIES: usize = 1_000_000;

/// The distributions' names and arguments, for messages.
pub const ALLOWED: &str = "uniform(a, b), normal(mu, sigma[, lo, hi]), lognormal(mu, sigma[, lo, hi])";

/// One parameter's distribution.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Dist {
    /// Uniform on `[a, b)`.
    Uniform {
        /// Lower bound.
        a: f64,
        /// Upper bound.
        b: f64,
    },
    /// Normal, optionally truncated to `[lo, hi]`.
    Normal {
        /// Mean.
        mu: f64,
        /// Standard deviation.
        sigma: f64,
        /// Truncation interval.
        truncate: Option<(f64, f64)>,
    },
    /// `exp(N(mu, sigma))`, optionally truncated (on the value) to `[lo, hi]`.
    LogNormal {
        /// Mean of the underlying normal.
        mu: f64,
        /// Standard deviation of the underlying normal.
        sigma: f64,
        /// Truncation interval of the value.
        truncate: Option<(f64, f64)>,
    },
}

/// Standard normal CDF.
fn phi(x: f64) -> f64 {
    0.5 * libm::erfc(-x / std::f64::consts::SQRT_2)
}

impl Dist {
    /// Checks the ranges; the message is `field = value: allowed …`.
    pub fn validate(&self) -> Result<(), String> {
        let finite = |name: &str, x: f64| {
            if x.is_finite() { Ok(()) } else { Err(format!("{name} = {x}: must be finite")) }
        };
        let (mu, sigma, truncate, log) = match *self {
            Self::Uniform { a, b } => {
                finite("a", a)?;
                finite("b", b)?;
                if a >= b {
                    return Err(format!("b = {b}: allowed > a = {a}"));
                }
                return Ok(());
            }
            Self::Normal { mu, sigma, truncate } => (mu, sigma, truncate, false),
            Self::LogNormal { mu, sigma, truncate } => (mu, sigma, truncate, true),
        };
        finite("mu", mu)?;
        if !(sigma.is_finite() && sigma > 0.0) {
            let allowed = dzlab_core::error::Allowed { finite: sigma.is_finite(), allowed: "> 0 (finite)" };
            return Err(format!("sigma = {sigma}: {allowed}"));
        }
        if let Some((lo, hi)) = truncate {
            if lo.is_nan() || hi.is_nan() || lo >= hi {
                return Err(format!("truncate = [{lo}, {hi}]: allowed lo < hi"));
            }
            if log && lo < 0.0 {
                return Err(format!("truncate = [{lo}, {hi}]: allowed 0 <= lo < hi (a lognormal is positive)"));
            }
            let (l, h) = if log { (lo.ln(), hi.ln()) } else { (lo, hi) };
            let mass = phi((h - mu) / sigma) - phi((l - mu) / sigma);
            if mass.is_nan() || mass < MIN_MASS {
                return Err(format!(
                    "truncate = [{lo}, {hi}]: holds {mass:.2e} of the distribution; allowed an interval holding at \
                     least {MIN_MASS} of it"
                ));
            }
        }
        Ok(())
    }

    /// One value from `rng`.
    pub fn sample(&self, rng: &mut ChaCha12Rng) -> Result<f64, String> {
        enum Sampler {
            U(Uniform<f64>),
            N(Normal<f64>),
            L(LogNormal<f64>),
        }
        let (truncate, sampler) = match *self {
            Self::Uniform { a, b } => (None, Sampler::U(Uniform::new(a, b).map_err(|e| e.to_string())?)),
            Self::Normal { mu, sigma, truncate } => {
                (truncate, Sampler::N(Normal::new(mu, sigma).map_err(|e| e.to_string())?))
            }
            Self::LogNormal { mu, sigma, truncate } => {
                (truncate, Sampler::L(LogNormal::new(mu, sigma).map_err(|e| e.to_string())?))
            }
        };
        let value = |rng: &mut ChaCha12Rng| match &sampler {
            Sampler::U(d) => d.sample(rng),
            Sampler::N(d) => d.sample(rng),
            Sampler::L(d) => d.sample(rng),
        };
        for _ in 0..MAX_TRIES {
            let x = value(rng);
            if x.is_finite() && truncate.is_none_or(|(lo, hi)| (lo..=hi).contains(&x)) {
                return Ok(x);
            }
        }
        Err(format!("no value inside the truncation interval after {MAX_TRIES} tries"))
    }

    /// The string form.
    pub fn describe(&self) -> String {
        let t = |t: Option<(f64, f64)>| t.map_or(String::new(), |(lo, hi)| format!(", {lo}, {hi}"));
        match *self {
            Self::Uniform { a, b } => format!("uniform({a}, {b})"),
            Self::Normal { mu, sigma, truncate } => format!("normal({mu}, {sigma}{})", t(truncate)),
            Self::LogNormal { mu, sigma, truncate } => format!("lognormal({mu}, {sigma}{})", t(truncate)),
        }
    }

    /// Parses the string form `name(x, y[, lo, hi])` (not validated).
    pub fn parse(s: &str) -> Result<Self, String> {
        let s = s.trim();
        let bad = || format!("`{s}`: expected one of {ALLOWED}");
        let (name, rest) = s.split_once('(').ok_or_else(bad)?;
        let args = rest.trim_end().strip_suffix(')').ok_or_else(bad)?;
        let args = args
            .split(',')
            .map(|a| a.trim().parse::<f64>().map_err(|_| format!("`{s}`: `{}` is not a number", a.trim())))
            .collect::<Result<Vec<f64>, String>>()?;
        let name = name.trim();
        let truncated = |args: &[f64]| match args.len() {
            2 => Ok(None),
            4 => Ok(Some((args[2], args[3]))),
            n => Err(format!("`{s}`: {name} takes 2 or 4 arguments (mu, sigma[, lo, hi]), got {n}")),
        };
        match name {
            "uniform" if args.len() == 2 => Ok(Self::Uniform { a: args[0], b: args[1] }),
            "uniform" => Err(format!("`{s}`: uniform takes 2 arguments (a, b), got {}", args.len())),
            "normal" => Ok(Self::Normal { mu: args[0], sigma: args[1], truncate: truncated(&args)? }),
            "lognormal" => Ok(Self::LogNormal { mu: args[0], sigma: args[1], truncate: truncated(&args)? }),
            _ => Err(format!("unknown distribution `{name}`: allowed {ALLOWED}")),
        }
    }

    /// Parses a TOML value: the string form, or `{ dist = "…", a, b | mu, sigma[, truncate] }`
    /// (the inline table read through the schema's own type, [`DistTable`]: one definition of
    /// its fields for the JSON Schema and the parser).
    pub fn from_toml(v: &toml::Value) -> Result<Self, String> {
        match v {
            toml::Value::String(s) => Self::parse(s),
            toml::Value::Table(t) if !t.contains_key("dist") => Err(format!("dist: missing; allowed {ALLOWED}")),
            toml::Value::Table(_) => {
                // serde's message names the field and the allowed ones ("unknown field `sd`,
                // expected one of `mu`, `sigma`, `truncate`").
                let t: DistTable =
                    v.clone().try_into().map_err(|e: toml::de::Error| e.message().trim_end().to_string())?;
                let pair = |t: Option<[f64; 2]>| t.map(|[lo, hi]| (lo, hi));
                Ok(match t {
                    DistTable::Uniform { a, b } => Self::Uniform { a, b },
                    DistTable::Normal { mu, sigma, truncate } => Self::Normal { mu, sigma, truncate: pair(truncate) },
                    DistTable::Lognormal { mu, sigma, truncate } => {
                        Self::LogNormal { mu, sigma, truncate: pair(truncate) }
                    }
                })
            }
            other => Err(format!("{other}: expected a string such as \"normal(1.0, 0.1)\" or an inline table")),
        }
    }
}

/// FNV-1a, 64 bits (stable, so a key's stream never changes).
fn fnv1a64(s: &str) -> u64 {
    s.bytes().fold(0xcbf2_9ce4_8422_2325, |h, b| (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3))
}

/// The generator of draw `draw`'s value of `key` (see the module doc).
pub fn stream(seed: u64, draw: u64, key: &str) -> ChaCha12Rng {
    let mut k = [0u8; 32];
    k[..8].copy_from_slice(&seed.to_le_bytes());
    k[8..16].copy_from_slice(&fnv1a64(key).to_le_bytes());
    k[16..].copy_from_slice(b"dzlab-montecarlo");
    let mut rng = ChaCha12Rng::from_seed(k);
    rng.set_stream(draw);
    rng
}

/// Reads `[montecarlo]` of a scenario text: the key paths and their distributions, sorted by key.
pub fn file_dists(text: &str, file: &str) -> Result<Vec<(String, Dist)>, String> {
    // The loader has reported syntax errors already.
    let Ok(mut table) = toml::from_str::<toml::Table>(text) else { return Ok(Vec::new()) };
    let Some(mc) = table.remove(TABLE) else { return Ok(Vec::new()) };
    let toml::Value::Table(mut mc) = mc else {
        return Err(format!("{file}: `{TABLE}`: allowed a table with a `draws` table"));
    };
    let draws = mc.remove("draws");
    if let Some(k) = mc.keys().next() {
        return Err(format!("{file}: `{TABLE}.{k}`: unknown key; allowed draws"));
    }
    let Some(draws) = draws else { return Ok(Vec::new()) };
    let toml::Value::Table(draws) = draws else {
        return Err(format!("{file}: `{TABLE}.draws`: allowed a table of \"key.path\" = \"distribution\""));
    };
    draws
        .iter()
        .map(|(k, v)| {
            let d = Dist::from_toml(v)
                .and_then(|d| d.validate().map(|()| d))
                .map_err(|m| format!("{file}: `{TABLE}.draws.\"{k}\"`: {m}"))?;
            Ok((k.trim().to_string(), d))
        })
        .collect()
}

/// Parses one `--draw KEY=DIST`.
pub fn cli_dist(spec: &str) -> Result<(String, Dist), String> {
    let (key, dist) = spec.split_once('=').ok_or_else(|| {
        format!("--draw {spec}: expected KEY=DIST, e.g. plant.m2=uniform(1.5,2.5); DIST one of {ALLOWED}")
    })?;
    let key = key.trim();
    if key.is_empty() {
        return Err(format!("--draw {spec}: empty key"));
    }
    let d = Dist::parse(dist).and_then(|d| d.validate().map(|()| d)).map_err(|m| format!("--draw {spec}: {m}"))?;
    Ok((key.to_string(), d))
}

/// The file's distributions, then the command line's (replacing a key's, or added after): the
/// order of the columns.
pub fn merge(mut dists: Vec<(String, Dist)>, cli: Vec<(String, Dist)>) -> Vec<(String, Dist)> {
    for (k, d) in cli {
        match dists.iter_mut().find(|(x, _)| *x == k) {
            Some(slot) => slot.1 = d,
            None => dists.push((k, d)),
        }
    }
    dists
}

/// The values of draw `draw`, in the order of `dists`.
pub fn draw_values(seed: u64, draw: u64, dists: &[(String, Dist)]) -> Result<Vec<f64>, String> {
    dists.iter().map(|(k, d)| d.sample(&mut stream(seed, draw, k)).map_err(|m| format!("{k}: {m}"))).collect()
}

/// The overrides of draw `draw`'s scenario: `set`, then each drawn value as `KEY=VALUE` (shortest
/// round-trip digits, so the scenario gets the drawn bits), in the order of `dists`.
pub fn draw_overrides(set: &[String], dists: &[(String, Dist)], values: &[f64]) -> Vec<String> {
    let mut sets = set.to_vec();
    sets.extend(dists.iter().zip(values).map(|((k, _), x)| format!("{k}={x:?}")));
    sets
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn distributions_parse_validate_and_name_the_range() {
        assert_eq!(Dist::parse("uniform(1.5, 2.5)").unwrap(), Dist::Uniform { a: 1.5, b: 2.5 });
        assert_eq!(
            Dist::parse(" normal(13, 2, 9, 17) ").unwrap(),
            Dist::Normal { mu: 13.0, sigma: 2.0, truncate: Some((9.0, 17.0)) }
        );
        let err = |s: &str| Dist::parse(s).and_then(|d| d.validate()).unwrap_err();
        assert!(err("normal(1, -0.1)").contains("sigma = -0.1: allowed > 0"));
        assert!(err("uniform(2, 1)").contains("allowed > a = 2"));
        assert!(err("gauss(1, 2)").contains("allowed uniform(a, b), normal"));
        assert!(err("normal(1, 2, 3)").contains("2 or 4 arguments"));
        assert!(err("lognormal(0, 1, -1, 2)").contains("0 <= lo"));
        assert!(err("normal(0, 1, 10, 11)").contains("holds"));
        assert!(err("normal(0, x)").contains("`x` is not a number"));
        let t: toml::Table =
            toml::from_str("d = { dist = \"lognormal\", mu = 0, sigma = 0.05, truncate = [0.9, 1.1] }").unwrap();
        assert_eq!(
            Dist::from_toml(&t["d"]).unwrap(),
            Dist::LogNormal { mu: 0.0, sigma: 0.05, truncate: Some((0.9, 1.1)) }
        );
        let t: toml::Table = toml::from_str("d = { dist = \"uniform\", a = 0, b = 1, mu = 2 }").unwrap();
        assert_eq!(Dist::from_toml(&t["d"]).unwrap_err(), "unknown field `mu`, expected `a` or `b`");
        let t: toml::Table = toml::from_str("d = { dist = \"gauss\", mu = 0 }").unwrap();
        assert!(Dist::from_toml(&t["d"]).unwrap_err().contains("expected one of `uniform`, `normal`, `lognormal`"));
        let t: toml::Table = toml::from_str("d = { dist = \"normal\", mu = 0 }").unwrap();
        assert_eq!(Dist::from_toml(&t["d"]).unwrap_err(), "missing field `sigma`");
    }

    #[test]
    fn a_draw_depends_on_seed_draw_and_key_only() {
        let d = Dist::Normal { mu: 0.0, sigma: 1.0, truncate: None };
        let a = vec![("x".to_string(), d), ("y".to_string(), d)];
        let b = vec![("y".to_string(), d)];
        let va = draw_values(7, 3, &a).unwrap();
        let vb = draw_values(7, 3, &b).unwrap();
        assert_eq!(va[1], vb[0], "another key changes nothing");
        assert_ne!(va[0], va[1], "keys have their own streams");
        assert_ne!(draw_values(7, 4, &b).unwrap(), vb, "draws have their own streams");
        assert_ne!(draw_values(8, 3, &b).unwrap(), vb, "seeds have their own streams");
        // Truncated draws stay inside.
        let t = Dist::Normal { mu: 0.0, sigma: 1.0, truncate: Some((-0.5, 0.2)) };
        for i in 0..200 {
            let x = t.sample(&mut stream(1, i, "k")).unwrap();
            assert!((-0.5..=0.2).contains(&x));
        }
    }

    #[test]
    fn fnv_is_the_reference_function() {
        // FNV-1a 64 test vectors.
        assert_eq!(fnv1a64(""), 0xcbf2_9ce4_8422_2325);
        assert_eq!(fnv1a64("a"), 0xaf63_dc4c_8601_ec8c);
        assert_eq!(fnv1a64("foobar"), 0x8594_4171_f739_67e8);
    }
}
