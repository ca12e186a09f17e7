//! Scalars as text, appended straight to an output buffer, byte for byte what the slower
//! reference paths print:
//!
//! - CSV floats: Rust's `{:?}` for f64 (the shortest text that reads back to the same bits,
//!   `1e-7` and `1e16` with an exponent, `1.0` with its `.0`), `NaN`, `inf`, `-inf`; f32 widened
//!   to f64 first. The digits come from `zmij` (the shortest round trip, as std's) and are laid
//!   out the way `{:?}` lays them out.
//! - JSON floats: serde_json's text (which is `zmij`'s), non-finite as the strings `"NaN"`,
//!   `"inf"`, `"-inf"`.
//! - Integers: `itoa` (what `{}` and serde_json print).
//! - CSV fields: the `csv` crate's default quoting (quotes around a field holding `,` `"` `\r`
//!   or `\n`, inner quotes doubled).
//! - JSON strings: serde_json's escaping (`\"` `\\` `\b` `\f` `\n` `\r` `\t`, other control
//!   bytes `\u00XX`, everything else as is).

/// Appends an integer in decimal.
#[inline]
pub fn push_int<I: itoa::Integer>(out: &mut Vec<u8>, v: I) {
    let mut b = itoa::Buffer::new();
    out.extend_from_slice(b.format(v).as_bytes());
}

/// Appends `v` as Rust's `{:?}` prints it, except that NaN and the infinities are `NaN`, `inf`,
/// `-inf` (which `{:?}` also prints).
pub fn push_f64_debug(out: &mut Vec<u8>, v: f64) {
    if (1e-4..1e16).contains(&v.abs()) {
        // The common case. Here std prints plain digits, and so does zmij (plain for decimal
        // exponents -5..=15, always with a `.`): the texts agree but for a rounding tie.
        let mut b = zmij::Buffer::new();
        let s = b.format_finite(v).as_bytes();
        if short_expansion(v).is_some_and(|exact| exact == printed_digits(s) + 1) {
            use std::io::Write as _;
            let _ = write!(out, "{v:?}");
            return;
        }
        out.extend_from_slice(s);
        return;
    }
    if !v.is_finite() {
        out.extend_from_slice(non_finite_name(v));
        return;
    }
    if v == 0.0 {
        out.extend_from_slice(if v.is_sign_negative() {
            b"-0.0"
        } else {
            b"0.0"
        });
        return;
    }
    let mut b = zmij::Buffer::new();
    let s = b.format_finite(v).as_bytes();
    if let Some(exact) = short_expansion(v) {
        // A tie is possible (std rounds the last digit half up, zmij half to even): std itself.
        if exact == printed_digits(s) + 1 {
            use std::io::Write as _;
            let _ = write!(out, "{v:?}");
            return;
        }
    }
    // std's rule (float_to_general_debug): an exponent outside [1e-4, 1e16), plain otherwise.
    let exponential = !(1e-4..1e16).contains(&v.abs());
    if !exponential && s.contains(&b'.') && !s.iter().any(|&c| c == b'e' || c == b'E') {
        // Plain digits with a point: the same text std prints.
        out.extend_from_slice(s);
        return;
    }
    let Some(d) = Digits::parse(s) else {
        use std::io::Write as _;
        let _ = write!(out, "{v:?}");
        return;
    };
    if d.negative {
        out.push(b'-');
    }
    if d.len == 0 {
        out.extend_from_slice(b"0.0");
        return;
    }
    let digits = &d.buf[..d.len];
    if exponential {
        out.push(digits[0]);
        if digits.len() > 1 {
            out.push(b'.');
            out.extend_from_slice(&digits[1..]);
        }
        out.push(b'e');
        push_int(out, d.exp);
    } else if d.exp >= 0 {
        // d.ddd × 10^exp: exp + 1 integer digits.
        let int_len = d.exp as usize + 1;
        if digits.len() <= int_len {
            out.extend_from_slice(digits);
            out.extend(std::iter::repeat_n(b'0', int_len - digits.len()));
            out.extend_from_slice(b".0");
        } else {
            out.extend_from_slice(&digits[..int_len]);
            out.push(b'.');
            out.extend_from_slice(&digits[int_len..]);
        }
    } else {
        out.extend_from_slice(b"0.");
        out.extend(std::iter::repeat_n(b'0', (-d.exp - 1) as usize));
        out.extend_from_slice(digits);
    }
}

/// The number of significant digits of `v`'s exact decimal value when it has at most 18 (only
/// then can `v` lie exactly halfway between two shortest candidates of one digit fewer);
/// `None` for the usual full-precision values.
fn short_expansion(v: f64) -> Option<usize> {
    let bits = v.to_bits();
    let exp_bits = ((bits >> 52) & 0x7ff) as i32;
    let frac = bits & ((1u64 << 52) - 1);
    let (mut m, mut e) = if exp_bits == 0 {
        (frac, -1074)
    } else {
        (frac | (1u64 << 52), exp_bits - 1075)
    };
    if m == 0 {
        return None;
    }
    let tz = m.trailing_zeros();
    m >>= tz;
    e += tz as i32;
    // The exact value as an integer of significant digits (trailing decimal zeros removed).
    let exact: u128 = if e < 0 {
        // m / 2^q = m·5^q / 10^q; 28 or more factors of 5 give more than 18 digits.
        let q = -e as u32;
        if q > 27 {
            return None;
        }
        u128::from(m) * 5u128.pow(q)
    } else {
        if e > 74 {
            // A tie needs the value without its trailing zeros to end in 5, so 5^(e+1) | m:
            // impossible for m < 2^53 once e >= 23.
            return None;
        }
        let mut x = u128::from(m) << e;
        while x % 10 == 0 {
            x /= 10;
        }
        x
    };
    let digits = exact.checked_ilog10().map_or(1, |l| l as usize + 1);
    (digits <= 18).then_some(digits)
}

/// Significant digits in a formatted float (leading and trailing zeros and the exponent not
/// counted).
fn printed_digits(s: &[u8]) -> usize {
    let mant = match s.iter().position(|&c| c == b'e' || c == b'E') {
        Some(i) => &s[..i],
        None => s,
    };
    let mut n = 0;
    let mut pending_zeros = 0;
    for &c in mant.iter().filter(|c| c.is_ascii_digit()) {
        if c == b'0' {
            if n > 0 {
                pending_zeros += 1;
            }
        } else {
            n += pending_zeros + 1;
            pending_zeros = 0;
        }
    }
    n
}

/// The significant digits of a formatted float (no leading or trailing zeros) and the decimal
/// exponent of the first one: value = d.ddd × 10^exp.
struct Digits {
    negative: bool,
    buf: [u8; 40],
    len: usize,
    exp: i32,
}

impl Digits {
    fn parse(s: &[u8]) -> Option<Self> {
        let (negative, s) = match s.split_first() {
            Some((b'-', rest)) => (true, rest),
            _ => (false, s),
        };
        let (mant, exp_text) = match s.iter().position(|&c| c == b'e' || c == b'E') {
            Some(i) => (&s[..i], Some(&s[i + 1..])),
            None => (s, None),
        };
        let mut e10: i32 = match exp_text {
            Some(t) => std::str::from_utf8(t).ok()?.parse().ok()?,
            None => 0,
        };
        let mut d = Digits {
            negative,
            buf: [0; 40],
            len: 0,
            exp: 0,
        };
        // Position of the decimal point among the mantissa's digits.
        let mut int_digits: i32 = 0;
        let mut seen_point = false;
        let mut leading = true;
        let mut zeros_skipped_after_point: i32 = 0;
        for &c in mant {
            match c {
                b'.' if !seen_point => seen_point = true,
                b'0'..=b'9' => {
                    if leading && c == b'0' {
                        if seen_point {
                            zeros_skipped_after_point += 1;
                        }
                        continue;
                    }
                    leading = false;
                    if !seen_point {
                        int_digits += 1;
                    }
                    if d.len == d.buf.len() {
                        return None;
                    }
                    d.buf[d.len] = c;
                    d.len += 1;
                }
                _ => return None,
            }
        }
        while d.len > 0 && d.buf[d.len - 1] == b'0' {
            d.len -= 1;
        }
        if d.len == 0 {
            return Some(d);
        }
        // value = 0.DIGITS × 10^(int_digits - zeros) × 10^e10, first digit at int_digits - 1.
        e10 += if int_digits > 0 {
            int_digits - 1
        } else {
            -zeros_skipped_after_point - 1
        };
        d.exp = e10;
        Some(d)
    }
}

/// Appends `v` as serde_json writes an f64 `Number`, or the strings `"NaN"`, `"inf"`, `"-inf"`
/// for what JSON cannot hold.
#[inline]
pub fn push_f64_json(out: &mut Vec<u8>, v: f64) {
    if v.is_finite() {
        let mut b = zmij::Buffer::new();
        out.extend_from_slice(b.format_finite(v).as_bytes());
    } else {
        out.push(b'"');
        out.extend_from_slice(non_finite_name(v));
        out.push(b'"');
    }
}

/// How both CSV and JSON spell a NaN or an infinity (JSON as a string).
fn non_finite_name(v: f64) -> &'static [u8] {
    if v.is_nan() {
        b"NaN"
    } else if v > 0.0 {
        b"inf"
    } else {
        b"-inf"
    }
}

/// Appends one CSV field as the `csv` crate's default writer does.
pub fn push_csv_field(out: &mut Vec<u8>, field: &[u8]) {
    if !field
        .iter()
        .any(|&b| matches!(b, b',' | b'"' | b'\r' | b'\n'))
    {
        out.extend_from_slice(field);
        return;
    }
    out.push(b'"');
    for &b in field {
        if b == b'"' {
            out.push(b'"');
        }
        out.push(b);
    }
    out.push(b'"');
}

const HEX: &[u8; 16] = b"0123456789abcdef";

/// Appends a JSON string (with its quotes) as serde_json escapes it.
pub fn push_json_str(out: &mut Vec<u8>, s: &str) {
    out.push(b'"');
    let bytes = s.as_bytes();
    let mut start = 0;
    for (i, &b) in bytes.iter().enumerate() {
        let esc: &[u8] = match b {
            b'"' => b"\\\"",
            b'\\' => b"\\\\",
            0x08 => b"\\b",
            0x0c => b"\\f",
            b'\n' => b"\\n",
            b'\r' => b"\\r",
            b'\t' => b"\\t",
            0x00..=0x1f => b"",
            _ => continue,
        };
        out.extend_from_slice(&bytes[start..i]);
        if esc.is_empty() {
            out.extend_from_slice(b"\\u00");
            out.push(HEX[usize::from(b >> 4)]);
            out.push(HEX[usize::from(b & 0xf)]);
        } else {
            out.extend_from_slice(esc);
        }
        start = i + 1;
    }
    out.extend_from_slice(&bytes[start..]);
    out.push(b'"');
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn debug(v: f64) -> String {
        let mut out = Vec::new();
        push_f64_debug(&mut out, v);
        String::from_utf8(out).unwrap()
    }

    fn reference(v: f64) -> String {
        let mut s = String::new();
        crate::schema::Value::F64(v).write_scalar(&mut s);
        s
    }

    fn json(v: f64) -> String {
        let mut out = Vec::new();
        push_f64_json(&mut out, v);
        String::from_utf8(out).unwrap()
    }

    fn json_reference(v: f64) -> String {
        crate::schema::Value::F64(v).to_json().to_string()
    }

    const EDGES: &[f64] = &[
        0.0,
        -0.0,
        1.0,
        -1.0,
        0.1,
        1e-4,
        9.999999999999999e-5,
        1e-5,
        1e-7,
        1.5e-7,
        1e15,
        1e16,
        9999999999999998.0,
        1.2345e20,
        123456789.0,
        0.000123,
        f64::MIN_POSITIVE,
        5e-324,
        -5e-324,
        f64::from_bits(0x000f_ffff_ffff_ffff),
        f64::MAX,
        f64::MIN,
        f64::EPSILON,
        f64::NAN,
        f64::INFINITY,
        f64::NEG_INFINITY,
        1e300,
        1e-300,
        100.0,
        1e22,
        1e23,
    ];

    #[test]
    fn float_edges_match_the_reference_paths() {
        for &v in EDGES {
            assert_eq!(debug(v), reference(v), "{v:e}");
            assert_eq!(json(v), json_reference(v), "{v:e}");
            let f = v as f32;
            assert_eq!(debug(f64::from(f)), reference(f64::from(f)), "{f:e}");
        }
        for e in -330..310 {
            for m in [1.0, 1.5, 9.999, 2.5] {
                let v: f64 = format!("{m}e{e}").parse().unwrap();
                assert_eq!(debug(v), reference(v), "{v:e}");
                assert_eq!(json(v), json_reference(v), "{v:e}");
            }
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 20_000, ..ProptestConfig::default() })]

        /// Any bit pattern (subnormals, NaNs with payloads, infinities, -0.0 included).
        #[test]
        fn any_f64_formats_like_the_reference(bits in any::<u64>()) {
            let v = f64::from_bits(bits);
            prop_assert_eq!(debug(v), reference(v));
            prop_assert_eq!(json(v), json_reference(v));
        }

        #[test]
        fn any_f32_formats_like_the_reference(bits in any::<u32>()) {
            let v = f64::from(f32::from_bits(bits));
            prop_assert_eq!(debug(v), reference(v));
            prop_assert_eq!(json(v), json_reference(v));
        }

        #[test]
        fn integers_format_like_display(v in any::<i64>()) {
            let mut out = Vec::new();
            push_int(&mut out, v);
            prop_assert_eq!(String::from_utf8(out).unwrap(), v.to_string());
        }

        #[test]
        fn strings_escape_like_serde_json_and_quote_like_csv(s in "(?s).{0,40}", bytes in proptest::collection::vec(any::<u8>(), 0..40)) {
            let mut out = Vec::new();
            push_json_str(&mut out, &s);
            prop_assert_eq!(String::from_utf8(out).unwrap(), serde_json::to_string(&s).unwrap());
            let text = String::from_utf8_lossy(&bytes).into_owned();
            for field in [s.clone(), text] {
                let mut w = csv::Writer::from_writer(Vec::new());
                w.write_record(["x", field.as_str()]).unwrap();
                let want = w.into_inner().unwrap();
                let mut got = b"x,".to_vec();
                push_csv_field(&mut got, field.as_bytes());
                got.push(b'\n');
                prop_assert_eq!(got, want);
            }
        }
    }
}
