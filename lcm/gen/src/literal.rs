//! Numeric literals of the type language: integers (decimal or `0x` hex, optionally negative)
//! and decimal floating point. Pure string checks, shared by the parser and the IR.

/// Why a literal is not an acceptable integer.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum IntError {
    /// Not decimal or hex digits at all.
    NotInteger,
    /// `010`: C (and so official lcm-gen) would read octal 8, other languages decimal 10.
    LeadingZero,
    /// Does not fit in an i64.
    TooLarge,
}

/// Parses `[-](decimal | 0x hex)` into an i64.
pub fn parse_int(text: &str) -> Option<i64> {
    check_int(text).ok()
}

/// Like [`parse_int`], saying why a literal is rejected.
pub fn check_int(text: &str) -> Result<i64, IntError> {
    let (negative, body) = match text.strip_prefix('-') {
        Some(rest) => (true, rest),
        None => (false, text),
    };
    let (digits, radix) = match body.strip_prefix("0x").or_else(|| body.strip_prefix("0X")) {
        Some(hex) => (hex, 16),
        None => (body, 10),
    };
    if digits.is_empty() || !digits.chars().all(|c| c.is_digit(radix)) {
        return Err(IntError::NotInteger);
    }
    if radix == 10 && digits.len() > 1 && digits.starts_with('0') {
        return Err(IntError::LeadingZero);
    }
    let magnitude = u64::from_str_radix(digits, radix).map_err(|_| IntError::TooLarge)?;
    if negative {
        // i64::MIN has no positive counterpart, so go through i128.
        i64::try_from(-i128::from(magnitude)).map_err(|_| IntError::TooLarge)
    } else {
        i64::try_from(magnitude).map_err(|_| IntError::TooLarge)
    }
}

/// Parses a decimal floating-point literal `[-](d+[.d*] | .d+)[(e|E)[+|-]d+]` (integers
/// included). Rejects `inf`, `nan` and hex floats, which Rust's `parse` or C's `strtod` would
/// take but which no generated language can spell the same way.
pub fn parse_float(text: &str) -> Option<f64> {
    let body = text.strip_prefix('-').unwrap_or(text);
    let (mantissa, exponent) = match body.find(['e', 'E']) {
        Some(at) => (&body[..at], Some(&body[at + 1..])),
        None => (body, None),
    };
    let (int_part, frac_part) = match mantissa.split_once('.') {
        Some((i, f)) => (i, f),
        None => (mantissa, ""),
    };
    let all_digits = |s: &str| s.chars().all(|c| c.is_ascii_digit());
    if int_part.is_empty() && frac_part.is_empty()
        || !all_digits(int_part)
        || !all_digits(frac_part)
    {
        return None;
    }
    if let Some(exp) = exponent {
        let exp_digits = exp.strip_prefix(['+', '-']).unwrap_or(exp);
        if exp_digits.is_empty() || !all_digits(exp_digits) {
            return None;
        }
    }
    text.parse::<f64>().ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn integers() {
        assert_eq!(parse_int("0"), Some(0));
        assert_eq!(parse_int("16"), Some(16));
        assert_eq!(parse_int("-16"), Some(-16));
        assert_eq!(parse_int("0x7fffffffffffffff"), Some(i64::MAX));
        assert_eq!(parse_int("-0x8000000000000000"), Some(i64::MIN));
        assert_eq!(parse_int("-9223372036854775808"), Some(i64::MIN));
        assert_eq!(check_int("9223372036854775808"), Err(IntError::TooLarge));
        assert_eq!(check_int("0xffffffffffffffff"), Err(IntError::TooLarge));
        assert_eq!(check_int("010"), Err(IntError::LeadingZero));
        assert_eq!(check_int("0x"), Err(IntError::NotInteger));
        assert_eq!(check_int("1.5"), Err(IntError::NotInteger));
        assert_eq!(check_int("--1"), Err(IntError::NotInteger));
        assert_eq!(check_int(""), Err(IntError::NotInteger));
    }

    #[test]
    fn floats() {
        assert_eq!(parse_float("0.5"), Some(0.5));
        assert_eq!(parse_float("-2.5e-3"), Some(-2.5e-3));
        assert_eq!(parse_float("1E+10"), Some(1e10));
        assert_eq!(parse_float(".5"), Some(0.5));
        assert_eq!(parse_float("5."), Some(5.0));
        assert_eq!(parse_float("3"), Some(3.0));
        for bad in [
            "inf", "nan", "-", ".", "1e", "1e+", "0x10", "1.2.3", "e5", "1_000",
        ] {
            assert_eq!(parse_float(bad), None, "{bad}");
        }
    }
}
