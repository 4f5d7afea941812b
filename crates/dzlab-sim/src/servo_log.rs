//! # Real servo logs (BAM's raw JSON)
//!
//! Reads a recording of a servo on a pendulum bench in the raw format of Rhoban/bam
//! (`bam/dynamixel/record.py`; the files under `data/xl330-pendulum/`), as it is:
//!
//! `{"mass", "length", "kp", "vin", "motor", "trajectory", "entries": [{"timestamp", "position",
//! "speed", "goal_position", "load", "input_volts", "temp", "torque_enable"}, …]}`.
//!
//! Units: s, rad, rad/s, kg, m, V, °C. `load` is the servo's "present PWM" register, an unsigned
//! 16-bit count holding a two's-complement value; `duty = (i16) load / 885`
//! ([`ServoFirmware::XL330_PWM_FULL_SCALE`]). Angle 0 = pendulum hanging down.
//!
//! A bad log is refused with one line naming the file, the entry and the field
//! ([`ServoLogError`]): a missing or non-numeric field, a non-finite number, a timestamp that
//! does not increase, fewer than two entries.
//!
//! ## Resampling
//! The timestamps are not uniform (about 190 Hz, jittered). [`ServoLog::resample`] puts the log
//! on the grid `t_k = k Δt`, `k = 0 … ⌈t_last / Δt⌉ − 1`, by **linear interpolation** between the
//! two recorded samples around `t_k` (the first segment extended backwards for the `t_k` before
//! the first timestamp); `torque_enable` is interpolated as 0/1 and read back as `> 0.5`. Linear
//! interpolation because it is what BAM's `bam/process.py` does (its replays, whose errors are
//! the reference, run on that grid), and because at 190 Hz recorded against a 200 Hz grid it
//! neither overshoots nor invents samples the way a higher-order interpolant could on the
//! encoder's 1-count steps.
use std::fmt;
use std::path::Path;

use dzlab_core::actuator::ServoFirmware;
use serde_json::Value;

/// One recorded sample, in the log's units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ServoSample {
    /// Time since the start of the recording \[s\].
    pub t: f64,
    /// Measured angle \[rad\] (0 = hanging down).
    pub position: f64,
    /// The servo's own speed estimate \[rad/s\].
    pub speed: f64,
    /// Goal angle sent to the firmware \[rad\].
    pub goal: f64,
    /// Measured PWM duty ∈ \[−1, 1\] (`load` as i16 / 885).
    pub duty: f64,
    /// Measured supply \[V\].
    pub input_volts: f64,
    /// Temperature \[°C\].
    pub temp: f64,
    /// Motor on (false: bridge open, the pendulum swings freely).
    pub torque_enable: bool,
}

/// A servo log as recorded: the bench, the firmware gain and the samples.
#[derive(Debug, Clone, PartialEq)]
pub struct ServoLog {
    /// Load mass \[kg\].
    pub mass: f64,
    /// Distance of the mass from the axis \[m\].
    pub length: f64,
    /// Firmware position gain (register units).
    pub kp: f64,
    /// Nominal supply \[V\].
    pub vin: f64,
    /// Servo model name (e.g. `"xl330"`).
    pub motor: String,
    /// Name of the goal trajectory (e.g. `"sin_sin"`).
    pub trajectory: String,
    /// Samples, strictly increasing in `t`.
    pub samples: Vec<ServoSample>,
}

/// The log on a uniform grid `t_k = k dt` (see the module's "Resampling").
#[derive(Debug, Clone, PartialEq)]
pub struct UniformServoLog {
    /// Grid step \[s\].
    pub dt: f64,
    /// Samples at `t_k = k dt` (`duty`, `input_volts`, `temp` interpolated like the rest).
    pub samples: Vec<ServoSample>,
}

/// A log refused: `file: entry N: `field`: problem` (entry omitted for the header).
#[derive(Debug, Clone, PartialEq)]
pub struct ServoLogError {
    /// The file as given.
    pub file: String,
    /// Index of the offending entry, `None` for a header field or the whole file.
    pub entry: Option<usize>,
    /// The field (`""` for the whole file).
    pub field: String,
    /// What is wrong.
    pub problem: String,
}

impl fmt::Display for ServoLogError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: ", self.file)?;
        if let Some(i) = self.entry {
            write!(f, "entry {i}: ")?;
        }
        if !self.field.is_empty() {
            write!(f, "`{}`: ", self.field)?;
        }
        f.write_str(&self.problem)
    }
}

impl std::error::Error for ServoLogError {}

impl ServoLog {
    /// Reads and checks a raw BAM log file.
    pub fn read(path: impl AsRef<Path>) -> Result<Self, ServoLogError> {
        let path = path.as_ref();
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| ServoLogError {
            file: file.clone(),
            entry: None,
            field: String::new(),
            problem: format!("cannot read: {e}"),
        })?;
        Self::parse(&file, &text)
    }

    /// Parses and checks the text of a raw BAM log; `file` names it in errors.
    pub fn parse(file: &str, text: &str) -> Result<Self, ServoLogError> {
        let err = |entry: Option<usize>, field: &str, problem: String| ServoLogError {
            file: file.to_string(),
            entry,
            field: field.to_string(),
            problem,
        };
        let root: Value = serde_json::from_str(text).map_err(|e| err(None, "", format!("not JSON: {e}")))?;
        let num = |obj: &Value, entry: Option<usize>, field: &str| -> Result<f64, ServoLogError> {
            match obj.get(field) {
                None => Err(err(entry, field, "missing".into())),
                Some(v) => match v.as_f64() {
                    Some(x) if x.is_finite() => Ok(x),
                    Some(x) => Err(err(entry, field, format!("{x} is not finite"))),
                    None => Err(err(entry, field, format!("{v} is not a number"))),
                },
            }
        };
        let text_field = |field: &str| -> Result<String, ServoLogError> {
            match root.get(field) {
                None => Err(err(None, field, "missing".into())),
                Some(v) => {
                    v.as_str().map(str::to_string).ok_or_else(|| err(None, field, format!("{v} is not a string")))
                }
            }
        };
        let positive = |field: &str| -> Result<f64, ServoLogError> {
            let x = num(&root, None, field)?;
            if x > 0.0 { Ok(x) } else { Err(err(None, field, format!("{x}: must be > 0"))) }
        };
        let (mass, length, kp, vin) = (positive("mass")?, positive("length")?, positive("kp")?, positive("vin")?);
        let (motor, trajectory) = (text_field("motor")?, text_field("trajectory")?);
        let entries = match root.get("entries") {
            None => return Err(err(None, "entries", "missing".into())),
            Some(Value::Array(a)) => a,
            Some(_) => return Err(err(None, "entries", "not a list".into())),
        };
        if entries.len() < 2 {
            return Err(err(None, "entries", format!("{} entries: too short (need at least 2)", entries.len())));
        }
        let mut samples = Vec::with_capacity(entries.len());
        for (i, e) in entries.iter().enumerate() {
            let at = Some(i);
            let t = num(e, at, "timestamp")?;
            if let Some(prev) = samples.last().map(|s: &ServoSample| s.t)
                && t <= prev
            {
                return Err(err(at, "timestamp", format!("{t} s does not increase (previous {prev} s)")));
            }
            let load = num(e, at, "load")?;
            if !(0.0..=65535.0).contains(&load) || load.fract() != 0.0 {
                return Err(err(at, "load", format!("{load} is not an unsigned 16-bit count")));
            }
            let torque_enable = match e.get("torque_enable") {
                None => return Err(err(at, "torque_enable", "missing".into())),
                Some(Value::Bool(b)) => *b,
                Some(v) => return Err(err(at, "torque_enable", format!("{v} is not true/false"))),
            };
            samples.push(ServoSample {
                t,
                position: num(e, at, "position")?,
                speed: num(e, at, "speed")?,
                goal: num(e, at, "goal_position")?,
                duty: (load as u16 as i16) as f64 / ServoFirmware::XL330_PWM_FULL_SCALE,
                input_volts: num(e, at, "input_volts")?,
                temp: num(e, at, "temp")?,
                torque_enable,
            });
        }
        Ok(Self { mass, length, kp, vin, motor, trajectory, samples })
    }

    /// The log on the grid `t_k = k dt`, `dt` > 0 \[s\], by linear interpolation (module docs).
    pub fn resample(&self, dt: f64) -> UniformServoLog {
        assert!(dt > 0.0 && dt.is_finite(), "dt = {dt}: must be > 0");
        let s = &self.samples;
        let t_last = s[s.len() - 1].t;
        let n = (t_last / dt).ceil() as usize;
        let mut out = Vec::with_capacity(n);
        let mut j = 0; // the segment [s[j], s[j + 1]] holds t (or t precedes s[0])
        for k in 0..n {
            let t = k as f64 * dt;
            while j + 2 < s.len() && t > s[j + 1].t {
                j += 1;
            }
            let (a, b) = (&s[j], &s[j + 1]);
            let lerp = |x: f64, y: f64| x + (y - x) * (t - a.t) / (b.t - a.t);
            let on = lerp(a.torque_enable as u8 as f64, b.torque_enable as u8 as f64);
            out.push(ServoSample {
                t,
                position: lerp(a.position, b.position),
                speed: lerp(a.speed, b.speed),
                goal: lerp(a.goal, b.goal),
                duty: lerp(a.duty, b.duty),
                input_volts: lerp(a.input_volts, b.input_volts),
                temp: lerp(a.temp, b.temp),
                torque_enable: on > 0.5,
            });
        }
        UniformServoLog { dt, samples: out }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const HEAD: &str = r#""mass": 0.49, "length": 0.1, "kp": 100, "vin": 7.4, "motor": "xl330", "trajectory": "t""#;

    fn entry(t: f64, load: u32, on: bool) -> String {
        format!(
            r#"{{"position": {t}, "speed": 0.0, "load": {load}, "input_volts": 7.3, "temp": 28, "timestamp": {t}, "goal_position": 0.0, "torque_enable": {on}}}"#
        )
    }

    #[test]
    fn load_is_twos_complement_and_resampling_is_linear() {
        let text = format!(
            r#"{{{HEAD}, "entries": [{}, {}, {}]}}"#,
            entry(0.01, 65535, true),
            entry(0.02, 885, true),
            entry(0.03, 0, false)
        );
        let log = ServoLog::parse("x.json", &text).unwrap();
        assert_eq!(log.samples[0].duty, -1.0 / 885.0);
        assert_eq!(log.samples[1].duty, 1.0);
        let u = log.resample(0.005);
        assert_eq!(u.samples.len(), 6);
        // t = 0 precedes the first sample: the first segment extended backwards.
        assert!((u.samples[0].position - 0.0).abs() < 1e-15);
        assert!((u.samples[3].position - 0.015).abs() < 1e-15);
        // torque_enable: 1 → 0 over the last segment, > 0.5 until its middle.
        assert!(u.samples[4].torque_enable);
        assert!(!u.samples[5].torque_enable);
    }

    #[test]
    fn a_bad_log_is_one_line_naming_file_entry_and_field() {
        let bad_t = format!(r#"{{{HEAD}, "entries": [{}, {}]}}"#, entry(0.02, 0, true), entry(0.02, 0, true));
        let e = ServoLog::parse("a.json", &bad_t).unwrap_err().to_string();
        assert_eq!(e, "a.json: entry 1: `timestamp`: 0.02 s does not increase (previous 0.02 s)");
        let missing = format!(
            r#"{{{HEAD}, "entries": [{}, {}]}}"#,
            entry(0.01, 0, true),
            entry(0.02, 0, true).replace(r#""speed": 0.0, "#, "")
        );
        let e = ServoLog::parse("b.json", &missing).unwrap_err().to_string();
        assert_eq!(e, "b.json: entry 1: `speed`: missing");
        let nan = format!(
            r#"{{{HEAD}, "entries": [{}, {}]}}"#,
            entry(0.01, 0, true),
            entry(0.02, 0, true).replace(r#""temp": 28"#, r#""temp": "NaN""#)
        );
        let e = ServoLog::parse("c.json", &nan).unwrap_err().to_string();
        assert_eq!(e, r#"c.json: entry 1: `temp`: "NaN" is not a number"#);
        let short = format!(r#"{{{HEAD}, "entries": [{}]}}"#, entry(0.01, 0, true));
        let e = ServoLog::parse("d.json", &short).unwrap_err().to_string();
        assert_eq!(e, "d.json: `entries`: 1 entries: too short (need at least 2)");
        assert!(!e.contains('\n'));
    }
}
