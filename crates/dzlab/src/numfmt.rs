//! # Printed numbers: their meaningful digits, not float noise
//!
//! What the commands print (tables on stdout, `report.html`) shows a number to
//! [`SIGNIFICANT`] significant digits with trailing zeros dropped, so `0.7010000000000001` prints
//! as `0.701` and `0.004999999999999893` as `0.005`. Files (`trace.csv`, `metrics.json`,
//! `report.json`, …) keep full precision: they are written elsewhere, never through this module.

use serde_json::Value;

/// Significant digits kept by [`num`] (an f64 holds 15–17; six are far above what any metric or
/// parameter of a study means, and far below the last-bit noise of a computation).
pub const SIGNIFICANT: usize = 6;

/// `x` to [`SIGNIFICANT`] significant digits, trailing zeros dropped: plain notation for
/// `1e-4 <= |x| < 1e6`, otherwise `1.23457e-7` / `1.84616e6`; integers below 1e15 print whole
/// (`1846160`, not `1.84616e6`, when `x` is integral); `NaN`, `inf`, `-inf` as such; `-0` as `0`.
pub fn num(x: f64) -> String {
    num_sig(x, SIGNIFICANT)
}

/// [`num`] with `sig` (at least 1) significant digits.
pub fn num_sig(x: f64, sig: usize) -> String {
    let sig = sig.max(1);
    if x.is_nan() {
        return "NaN".into();
    }
    if x.is_infinite() {
        return if x > 0.0 { "inf".into() } else { "-inf".into() };
    }
    if x == 0.0 {
        return "0".into();
    }
    if x.fract() == 0.0 && x.abs() < 1e15 {
        return format!("{x:.0}");
    }
    // The exponent after rounding to `sig` digits (999999.7 rounds to 1.00000e6).
    let sci = format!("{:.*e}", sig - 1, x);
    let (mantissa, exp) = sci.split_once('e').expect("`{:e}` has an exponent");
    let exp: i32 = exp.parse().expect("`{:e}` exponent is an integer");
    if (-4..6).contains(&exp) {
        let decimals = (sig as i32 - 1 - exp).max(0) as usize;
        trim_zeros(&format!("{x:.decimals$}"))
    } else {
        format!("{}e{exp}", trim_zeros(mantissa))
    }
}

/// A number written in full precision (a CSV cell, `f64::to_string`) to its meaningful digits
/// through [`num`]; integers (all digits) and any other text unchanged.
pub fn text(s: &str) -> String {
    match s.parse::<f64>() {
        Ok(x) if !s.chars().all(|c| c.is_ascii_digit() || c == '-') => num(x),
        _ => s.to_string(),
    }
}

/// Drops trailing zeros after a decimal point, and the point itself when nothing follows it.
fn trim_zeros(s: &str) -> String {
    if !s.contains('.') {
        return s.to_string();
    }
    s.trim_end_matches('0').trim_end_matches('.').to_string()
}

/// A JSON value as text for people: numbers through [`num`], strings as they are, arrays as
/// `[a, b]`, objects as `key: value, …`, `null` as `null`.
pub fn json(v: &Value) -> String {
    match v {
        Value::Null => "null".into(),
        Value::Bool(b) => b.to_string(),
        Value::Number(n) => match n.as_f64() {
            Some(x) if n.is_f64() => num(x),
            _ => n.to_string(),
        },
        Value::String(s) => s.clone(),
        Value::Array(a) => format!("[{}]", a.iter().map(json).collect::<Vec<_>>().join(", ")),
        Value::Object(m) => m.iter().map(|(k, v)| format!("{k}: {}", json(v))).collect::<Vec<_>>().join(", "),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json as j;

    #[test]
    fn float_noise_is_gone() {
        assert_eq!(num(0.7010000000000001), "0.701");
        assert_eq!(num(0.004999999999999893), "0.005");
        assert_eq!(num(13.184000000000001), "13.184");
        assert_eq!(num(0.1 + 0.2), "0.3");
    }

    #[test]
    fn meaningful_digits_are_kept() {
        assert_eq!(num(0.016052763376135815), "0.0160528");
        assert_eq!(num(43610.57024954741), "43610.6");
        assert_eq!(num(-2.342643972350494e-06), "-2.34264e-6");
        assert_eq!(num(1.736839634298057e-06), "1.73684e-6");
        assert_eq!(num(1846159.6549352757), "1.84616e6");
        assert_eq!(num(0.0001), "0.0001");
        assert_eq!(num(123456.4), "123456");
        assert_eq!(num(999999.7), "1e6");
        assert_eq!(num_sig(std::f64::consts::PI, 3), "3.14");
        assert_eq!(num_sig(2.6, 0), "3");
    }

    #[test]
    fn integers_and_special_values() {
        assert_eq!(num(20.0), "20");
        assert_eq!(num(-50.0), "-50");
        assert_eq!(num(1846160.0), "1846160");
        assert_eq!(num(1e20), "1e20");
        assert_eq!(num(0.0), "0");
        assert_eq!(num(-0.0), "0");
        assert_eq!(num(f64::NAN), "NaN");
        assert_eq!(num(f64::INFINITY), "inf");
        assert_eq!(num(f64::NEG_INFINITY), "-inf");
    }

    #[test]
    fn number_text_loses_float_noise_only() {
        assert_eq!(text("0.7010000000000001"), "0.701");
        assert_eq!(text("12"), "12");
        assert_eq!(text("-3"), "-3");
        assert_eq!(text("completed"), "completed");
        assert_eq!(text("[1.0, 2.0]"), "[1.0, 2.0]");
        assert_eq!(text(""), "");
    }

    #[test]
    fn json_values_read_as_text() {
        assert_eq!(json(&j!(0.7010000000000001)), "0.701");
        assert_eq!(json(&j!(3)), "3");
        assert_eq!(json(&j!(null)), "null");
        assert_eq!(json(&j!([0.6, 0.1 + 0.2])), "[0.6, 0.3]");
        assert_eq!(json(&j!("Table 1")), "Table 1");
        assert_eq!(json(&j!({"reduction": 0.06451145267133696, "ok": true})), "ok: true, reduction: 0.0645115");
    }
}
