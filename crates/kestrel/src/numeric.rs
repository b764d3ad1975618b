//! Value parsers for numeric options. Every numeric option goes through one of these
//! (with `allow_negative_numbers`, so `--fps -5` reaches the check instead of being
//! taken for an unknown flag): non-finite values are refused everywhere, and each
//! parser says what it expected.

fn parse_f64(s: &str) -> Result<f64, String> {
    let v: f64 = s
        .trim()
        .parse()
        .map_err(|_| format!("`{s}` is not a number"))?;
    if !v.is_finite() {
        return Err(format!("`{s}` is not a finite number"));
    }
    Ok(v)
}

/// A finite number > 0.
pub fn positive(s: &str) -> Result<f64, String> {
    let v = parse_f64(s)?;
    if v > 0.0 {
        Ok(v)
    } else {
        Err(format!("expected a positive number, got {v}"))
    }
}

/// A finite number ≥ 0.
pub fn non_negative(s: &str) -> Result<f64, String> {
    let v = parse_f64(s)?;
    if v >= 0.0 {
        Ok(v)
    } else {
        Err(format!("expected a number ≥ 0, got {v}"))
    }
}

/// A whole number ≥ 1.
pub fn count_at_least_one(s: &str) -> Result<u32, String> {
    let v: i64 = s
        .trim()
        .parse()
        .map_err(|_| format!("`{s}` is not a whole number"))?;
    if v < 1 || v > i64::from(u32::MAX) {
        return Err(format!("expected a whole number ≥ 1, got {v}"));
    }
    Ok(v as u32)
}

/// A whole number ≥ 0 (a count of things).
pub fn count(s: &str) -> Result<usize, String> {
    let v: i64 = s
        .trim()
        .parse()
        .map_err(|_| format!("`{s}` is not a whole number"))?;
    usize::try_from(v).map_err(|_| format!("expected a whole number ≥ 0, got {v}"))
}

/// A seed: any whole number ≥ 0.
pub fn seed(s: &str) -> Result<u64, String> {
    let v: i128 = s
        .trim()
        .parse()
        .map_err(|_| format!("`{s}` is not a whole number"))?;
    u64::try_from(v).map_err(|_| format!("expected a whole number from 0 to {}, got {v}", u64::MAX))
}

/// A JPEG quality: 0 (uncompressed) or 1..=100.
pub fn jpeg_quality(s: &str) -> Result<u8, String> {
    let v: i64 = s
        .trim()
        .parse()
        .map_err(|_| format!("`{s}` is not a whole number"))?;
    if (0..=100).contains(&v) {
        Ok(v as u8)
    } else {
        Err(format!(
            "expected 0 (uncompressed) or a quality 1..=100, got {v}"
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn refuses_what_each_option_cannot_take() {
        assert_eq!(positive("30"), Ok(30.0));
        for bad in ["0", "-5", "nan", "inf", "-inf", "abc", ""] {
            assert!(positive(bad).is_err(), "{bad}");
        }
        assert_eq!(non_negative("0"), Ok(0.0));
        assert!(non_negative("-1").is_err());
        assert!(non_negative("NaN").is_err());
        assert_eq!(count_at_least_one("3"), Ok(3));
        assert!(count_at_least_one("0").is_err());
        assert!(count_at_least_one("-2").is_err());
        assert_eq!(count("0"), Ok(0));
        assert!(count("-1").is_err());
        assert!(seed("-1").is_err());
        assert_eq!(seed("18446744073709551615"), Ok(u64::MAX));
        assert_eq!(jpeg_quality("0"), Ok(0));
        assert!(jpeg_quality("101").is_err());
        assert!(jpeg_quality("-3").is_err());
    }
}
