//! Scalars as text, appended straight to an output buffer, byte for byte what the slower
//! reference paths print:
//!
//! - CSV floats: Rust's `{:?}` for f64 (the shortest text that reads back to the same bits,
//!   `1e-7` and `1e16` with an exponent, `1.0` with its `.0`), `NaN`, `inf`, `-inf`; f32 widened
//!   to f64 first. The digits come from `zmij` (the shortest round trip, as std's) and are laid
//!   out the way `{:?}` lays them out.
//! - JSON floats: serde_json's text (which is `zmij`'s), non-finite as the strings `"NaN"`,
//!   `"inf"`, `"-inf"`.
//! - Integers: decimal, written straight into the buffer (what `{}`, `itoa` and serde_json
//!   print).
//!
//! The hot paths (integers, the digits of a float) write into the buffer's spare capacity
//! after one `reserve` instead of formatting into a stack buffer and copying that with a call to
//! `memcpy`: the short copies were a fifth of the export's formatting time.
//! - CSV fields: the `csv` crate's default quoting (quotes around a field holding `,` `"` `\r`
//!   or `\n`, inner quotes doubled).
//! - JSON strings: serde_json's escaping (`\"` `\\` `\b` `\f` `\n` `\r` `\t`, other control
//!   bytes `\u00XX`, everything else as is).

/// Spare room [`push_short`] reserves: more than any integer of 64 bits (`-` and 20 digits) or
/// float (`-2.2250738585072014e-308`, 24 bytes) takes.
pub(crate) const ROOM: usize = 32;

/// An integer of at most 64 bits, as its sign and magnitude.
pub trait DecInt: Copy {
    /// (negative, magnitude).
    fn parts(self) -> (bool, u64);
}

macro_rules! dec_int {
    (signed: $($s:ty),*; unsigned: $($u:ty),*) => {
        $(impl DecInt for $s {
            #[inline(always)]
            fn parts(self) -> (bool, u64) {
                (self < 0, (self as i64).unsigned_abs())
            }
        })*
        $(impl DecInt for $u {
            #[inline(always)]
            fn parts(self) -> (bool, u64) {
                (false, self as u64)
            }
        })*
    };
}
dec_int!(signed: i8, i16, i32, i64, isize; unsigned: u8, u16, u32, u64, usize);

/// The eight decimal digits of `x < 10^8` as the bytes 0..=9 of a little-endian word, most
/// significant digit in the lowest byte (SWAR: both four-digit halves, then the pairs, then
/// the digits, split in parallel lanes with multiply-and-shift divisions, no branches).
#[inline(always)]
fn digits8(x: u32) -> u64 {
    debug_assert!(x < 100_000_000);
    let x = u64::from(x);
    let hi = x / 10_000;
    let lo = x - hi * 10_000;
    // 32-bit lanes: [hi, lo], each < 10^4.
    let merged = hi | (lo << 32);
    // Per lane: v / 100 as (v * 10486) >> 20 (exact for v < 43_699; v * 10486 < 2^27 stays
    // inside its lane, and the mask drops what the upper lane shifts into the lower one).
    let top = ((merged * 10_486) >> 20) & ((0x7f << 32) | 0x7f);
    let bot = merged - 100 * top;
    // 16-bit lanes: [hi / 100, hi % 100, lo / 100, lo % 100], each < 100.
    let pairs = (bot << 16) + top;
    // Per lane: v / 10 as (v * 103) >> 10 (exact for v < 179; v * 103 < 2^14).
    let tens = ((pairs * 103) >> 10) & 0x000f_000f_000f_000f;
    let ones = pairs - 10 * tens;
    // 8-bit lanes: the eight digits.
    (ones << 8) + tens
}

/// Bytes [`write_int`] may store at its destination (it writes whole 8-byte words): `-`, then
/// at most 20 digits, the last word ending at most 21 bytes in.
pub(crate) const INT_STORE: usize = 24;
const _: () = assert!(INT_STORE <= ROOM, "push_int_reserved promises ROOM");

/// Writes `m` in decimal at `dst`; returns its length (1 to 20).
///
/// # Safety
/// `dst` must be valid for writes of `INT_STORE - 1` bytes (bytes past the returned length may
/// be overwritten with garbage).
#[inline(always)]
unsafe fn write_u64(dst: *mut u8, m: u64) -> usize {
    const ASCII: u64 = 0x3030_3030_3030_3030;
    // The leading chunk (< 10^8, at least 1 digit): its digits without the leading zeros,
    // shifted down to the lowest bytes; `0` keeps one digit.
    let lead = |x: u32| -> (u64, usize) {
        let raw = digits8(x);
        let zeros = (raw.trailing_zeros() / 8).min(7);
        ((raw + ASCII) >> (8 * zeros), 8 - zeros as usize)
    };
    // SAFETY (all three arms): the stores are 8-byte words at offsets 0, d (<= 8) and d + 8
    // (d <= 4 in the last arm, where m < 1.9 * 10^19 has at most 4 leading digits): the last
    // ends at most at 20 (< 16 in the middle arm, 8 in the first), inside the 23 bytes the
    // caller guarantees.
    unsafe {
        if m < 100_000_000 {
            let (w, d) = lead(m as u32);
            dst.cast::<u64>().write_unaligned(w.to_le());
            d
        } else if m < 10_000_000_000_000_000 {
            let hi = m / 100_000_000;
            let lo = (m - hi * 100_000_000) as u32;
            let (w, d) = lead(hi as u32);
            dst.cast::<u64>().write_unaligned(w.to_le());
            dst.add(d)
                .cast::<u64>()
                .write_unaligned((digits8(lo) + ASCII).to_le());
            d + 8
        } else {
            let top = m / 10_000_000_000_000_000;
            let rest = m - top * 10_000_000_000_000_000;
            let mid = rest / 100_000_000;
            let lo = (rest - mid * 100_000_000) as u32;
            let (w, d) = lead(top as u32);
            dst.cast::<u64>().write_unaligned(w.to_le());
            dst.add(d)
                .cast::<u64>()
                .write_unaligned((digits8(mid as u32) + ASCII).to_le());
            dst.add(d + 8)
                .cast::<u64>()
                .write_unaligned((digits8(lo) + ASCII).to_le());
            d + 16
        }
    }
}

/// Writes `v` in decimal at `dst` (what `{}` prints); returns its length (at most 21).
///
/// # Safety
/// `dst` must be valid for writes of [`INT_STORE`] bytes (bytes past the returned length may
/// be overwritten with garbage).
#[inline(always)]
pub(crate) unsafe fn write_int<I: DecInt>(dst: *mut u8, v: I) -> usize {
    let (negative, m) = v.parts();
    let s = usize::from(negative);
    // SAFETY: the caller gives INT_STORE bytes at `dst`: the sign takes the first (written
    // always, kept only when negative), `write_u64` at most the next INT_STORE - 1.
    unsafe {
        *dst = b'-';
        s + write_u64(dst.add(s), m)
    }
}

/// Appends an integer in decimal.
#[inline]
pub fn push_int<I: DecInt>(out: &mut Vec<u8>, v: I) {
    out.reserve(ROOM);
    // SAFETY: `reserve` leaves ROOM >= INT_STORE bytes of spare capacity; `write_int`
    // initializes the `n` bytes after `len` that `set_len` then includes.
    unsafe {
        let len = out.len();
        let n = write_int(out.as_mut_ptr().add(len), v);
        out.set_len(len + n);
    }
}

/// [`push_int`] without the `reserve`.
///
/// # Safety
/// `out` must have at least [`ROOM`] bytes of spare capacity.
#[inline(always)]
pub(crate) unsafe fn push_int_reserved<I: DecInt>(out: &mut Vec<u8>, v: I) {
    debug_assert!(out.capacity() - out.len() >= ROOM);
    // SAFETY: the caller gives ROOM >= INT_STORE bytes of spare capacity; `write_int`
    // initializes the `n` bytes after `len` that `set_len` then includes.
    unsafe {
        let len = out.len();
        let n = write_int(out.as_mut_ptr().add(len), v);
        out.set_len(len + n);
    }
}

/// Appends a short byte string (a formatted number, a JSON key) with at most two fixed-size
/// copies instead of a call to `memcpy` (longer ones with `extend_from_slice`).
#[inline(always)]
pub(crate) fn push_short(out: &mut Vec<u8>, s: &[u8]) {
    if s.len() > ROOM {
        out.extend_from_slice(s);
        return;
    }
    out.reserve(ROOM);
    // SAFETY: `reserve` left ROOM bytes of spare capacity.
    unsafe { push_short_reserved(out, s) }
}

/// Appends a byte string of any length: up to 64 bytes with at most four fixed-size copies
/// (a JSON line's `,"channel":…,"type":…,"value":` head, a plan's closing brackets), longer
/// ones with `extend_from_slice` (a call to `memcpy`, which costs more than the copy here).
#[inline(always)]
pub(crate) fn push_bytes(out: &mut Vec<u8>, s: &[u8]) {
    let n = s.len();
    if n <= ROOM {
        push_short(out, s);
        return;
    }
    if n > 2 * ROOM {
        out.extend_from_slice(s);
        return;
    }
    out.reserve(n);
    let len = out.len();
    let src = s.as_ptr();
    // SAFETY: 32 < n <= 64; `reserve(n)` leaves `n` writable bytes after `len`. The four
    // 16-byte copies cover 0..32 and n-32..n, all inside 0..n of `s` and of the spare capacity,
    // and together all of 0..n; then `n` bytes after `len` are initialized.
    unsafe {
        let dst = out.as_mut_ptr().add(len);
        std::ptr::copy_nonoverlapping(src, dst, 16);
        std::ptr::copy_nonoverlapping(src.add(16), dst.add(16), 16);
        std::ptr::copy_nonoverlapping(src.add(n - 32), dst.add(n - 32), 16);
        std::ptr::copy_nonoverlapping(src.add(n - 16), dst.add(n - 16), 16);
        out.set_len(len + n);
    }
}

/// [`push_short`] without the `reserve`.
///
/// # Safety
/// `out` must have at least `max(s.len(), ROOM)` bytes of spare capacity.
#[inline(always)]
pub(crate) unsafe fn push_short_reserved(out: &mut Vec<u8>, s: &[u8]) {
    let n = s.len();
    debug_assert!(out.capacity() - out.len() >= n.max(ROOM));
    if n > ROOM {
        out.extend_from_slice(s);
        return;
    }
    let len = out.len();
    // SAFETY: `len <= capacity`, so `dst` is the start of the spare capacity, at least
    // ROOM >= n bytes by the caller's promise; `write_short` initializes `n` bytes there.
    unsafe {
        write_short(out.as_mut_ptr().add(len), s);
        out.set_len(len + n);
    }
}

/// Writes `s` (at most [`ROOM`] bytes) at `dst` with at most two fixed-size copies; returns
/// `s.len()`.
///
/// # Safety
/// `s.len() <= ROOM` and `dst` valid for writes of `s.len()` bytes, not overlapping `s`.
#[inline(always)]
pub(crate) unsafe fn write_short(dst: *mut u8, s: &[u8]) -> usize {
    let n = s.len();
    debug_assert!(n <= ROOM);
    let src = s.as_ptr();
    // SAFETY: `src` has `n` readable bytes and `dst` `n` writable ones (the caller's promise);
    // each pair of copies (or the three bytes) stays inside `0..n` of both and together they
    // cover it.
    unsafe {
        if n >= 16 {
            std::ptr::copy_nonoverlapping(src, dst, 16);
            std::ptr::copy_nonoverlapping(src.add(n - 16), dst.add(n - 16), 16);
        } else if n >= 8 {
            std::ptr::copy_nonoverlapping(src, dst, 8);
            std::ptr::copy_nonoverlapping(src.add(n - 8), dst.add(n - 8), 8);
        } else if n >= 4 {
            std::ptr::copy_nonoverlapping(src, dst, 4);
            std::ptr::copy_nonoverlapping(src.add(n - 4), dst.add(n - 4), 4);
        } else if n > 0 {
            // 1 to 3 bytes: the first, the middle and the last (some of them the same).
            *dst = *src;
            *dst.add(n / 2) = *src.add(n / 2);
            *dst.add(n - 1) = *src.add(n - 1);
        }
    }
    n
}

/// Appends `v` as Rust's `{:?}` prints it, except that NaN and the infinities are `NaN`, `inf`,
/// `-inf` (which `{:?}` also prints).
#[inline]
pub fn push_f64_debug(out: &mut Vec<u8>, v: f64) {
    out.reserve(ROOM);
    // SAFETY: `reserve` left ROOM bytes of spare capacity.
    unsafe { push_f64_debug_reserved(out, v) }
}

/// [`push_f64_debug`] without the `reserve`; it appends at most ROOM bytes (`{:?}` of an f64
/// is at most 24: `-2.2250738585072014e-308`).
///
/// # Safety
/// `out` must have at least [`ROOM`] bytes of spare capacity.
#[inline(always)]
pub(crate) unsafe fn push_f64_debug_reserved(out: &mut Vec<u8>, v: f64) {
    if (1e-4..1e16).contains(&v.abs()) {
        // The common case. Here std prints plain digits, and so does zmij (plain for decimal
        // exponents -5..=15, always with a `.`): the texts agree but for a rounding tie.
        let mut b = zmij::Buffer::new();
        let s = b.format_finite(v).as_bytes();
        // A tie needs the exact value to have one significant digit more than zmij printed.
        // But a normal f64 whose exact value X has k <= 15 significant digits has no round-trip
        // text of fewer digits: any such decimal is at least one unit of X's last digit away,
        // more than |X| * 10^-k > |X| * 2^-53 >= half an ulp. So a text of at most 15 bytes
        // (at most 14 digits, with its `.`) is never a tie, and the exact expansion (a u128
        // product for the short binary fractions that print short) is skipped.
        if s.len() > 15
            && may_have_short_expansion(v)
            && short_expansion(v).is_some_and(|exact| exact == printed_digits(s) + 1)
        {
            push_std_debug(out, v);
            return;
        }
        // SAFETY: the caller gives ROOM bytes; zmij's text is at most 24 < ROOM.
        unsafe { push_short_reserved(out, s) };
        return;
    }
    push_f64_debug_outside(out, v);
}

/// `{:?}` itself (a rounding tie, where zmij and std differ).
#[cold]
#[inline(never)]
fn push_std_debug(out: &mut Vec<u8>, v: f64) {
    use std::io::Write as _;
    let _ = write!(out, "{v:?}");
}

/// [`push_f64_debug`] of the values outside `[1e-4, 1e16)` (exponents, zeros, NaN, infinities).
#[inline(never)]
fn push_f64_debug_outside(out: &mut Vec<u8>, v: f64) {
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
#[inline]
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

/// The first test of [`short_expansion`] for a normal `v`, inline: `None` there unless the
/// value is an odd integer times 2^e with e >= -27 (fewer factors of 5 than 28 in its
/// decimal expansion).
#[inline(always)]
fn may_have_short_expansion(v: f64) -> bool {
    let bits = v.to_bits();
    let exp_bits = ((bits >> 52) & 0x7ff) as i32;
    let m = (bits & ((1u64 << 52) - 1)) | (1u64 << 52);
    exp_bits - 1075 + m.trailing_zeros() as i32 >= -27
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
    out.reserve(ROOM);
    // SAFETY: `reserve` left ROOM bytes of spare capacity.
    unsafe { push_f64_json_reserved(out, v) }
}

/// [`push_f64_json`] without the `reserve`; it appends at most 24 bytes.
///
/// # Safety
/// `out` must have at least [`ROOM`] bytes of spare capacity.
#[inline(always)]
pub(crate) unsafe fn push_f64_json_reserved(out: &mut Vec<u8>, v: f64) {
    if v.is_finite() {
        let mut b = zmij::Buffer::new();
        // SAFETY: the caller gives ROOM bytes; zmij's text is at most 24 < ROOM.
        unsafe { push_short_reserved(out, b.format_finite(v).as_bytes()) };
    } else {
        out.push(b'"');
        out.extend_from_slice(non_finite_name(v));
        out.push(b'"');
    }
}

/// Writes [`push_f64_json`]'s text of `v` at `dst`; returns its length (at most 24: zmij's
/// longest, `-2.2250738585072014e-308`, or `"-inf"`).
///
/// # Safety
/// `dst` must be valid for writes of [`ROOM`] bytes.
#[inline(always)]
pub(crate) unsafe fn write_f64_json(dst: *mut u8, v: f64) -> usize {
    if v.is_finite() {
        let mut b = zmij::Buffer::new();
        let s = b.format_finite(v).as_bytes();
        // SAFETY: zmij's text is at most 24 <= ROOM bytes, which the caller gives at `dst`.
        unsafe { write_short(dst, s) }
    } else {
        let name: &[u8] = if v.is_nan() {
            b"\"NaN\""
        } else if v > 0.0 {
            b"\"inf\""
        } else {
            b"\"-inf\""
        };
        // SAFETY: at most 6 bytes, inside the ROOM the caller gives.
        unsafe { write_short(dst, name) }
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
        // A rounding tie with a 19-byte text (9004061519150340 / 2^5), found when the tie
        // check was skipped below 20 bytes; kept as the check's guard.
        9_004_061_519_150_340.0 / 32.0,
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

    /// Every digit count and every width's extremes, appended after what the buffer holds
    /// (the short copies must not touch the bytes before).
    #[test]
    fn integer_edges_of_every_width_append_like_display() {
        let mut out = b"x".to_vec();
        let mut want = String::from("x");
        let mut check = |out: &mut Vec<u8>, text: String| {
            want.push_str(&text);
            want.push(',');
            out.push(b',');
            assert_eq!(std::str::from_utf8(out).unwrap(), want);
        };
        for k in 0..19u32 {
            let p = 10i64.pow(k);
            for v in [p - 1, p, p + 1, -p + 1, -p, -p - 1] {
                push_int(&mut out, v);
                check(&mut out, v.to_string());
            }
        }
        for v in [i64::MIN, i64::MAX, 0] {
            push_int(&mut out, v);
            check(&mut out, v.to_string());
        }
        for v in [u64::MAX, 10u64.pow(19), 10u64.pow(19) - 1] {
            push_int(&mut out, v);
            check(&mut out, v.to_string());
        }
        push_int(&mut out, i8::MIN);
        check(&mut out, i8::MIN.to_string());
        push_int(&mut out, i16::MIN);
        check(&mut out, i16::MIN.to_string());
        push_int(&mut out, i32::MIN);
        check(&mut out, i32::MIN.to_string());
        push_int(&mut out, u8::MAX);
        check(&mut out, u8::MAX.to_string());
        push_int(&mut out, usize::MAX);
        check(&mut out, usize::MAX.to_string());
        push_int(&mut out, isize::MIN);
        check(&mut out, isize::MIN.to_string());
    }

    /// Every value's stores stay inside its INT_STORE bytes, for the widest values of every
    /// digit count and sign (the bytes after are a canary).
    #[test]
    fn write_int_stays_inside_its_store() {
        let mut values: Vec<i128> = vec![0, i128::from(i64::MIN), i128::from(u64::MAX)];
        for k in 0..20u32 {
            let p = 10i128.pow(k);
            values.extend([p - 1, p, -(p - 1), -p]);
        }
        for v in values {
            let mut buf = [0xAAu8; INT_STORE + 16];
            let (n, want) = if let Ok(v) = i64::try_from(v) {
                // SAFETY: `buf` has more than INT_STORE bytes.
                (unsafe { write_int(buf.as_mut_ptr(), v) }, v.to_string())
            } else if let Ok(v) = u64::try_from(v) {
                // SAFETY: as above.
                (unsafe { write_int(buf.as_mut_ptr(), v) }, v.to_string())
            } else {
                // Below i64::MIN: no 64-bit integer.
                continue;
            };
            assert_eq!(std::str::from_utf8(&buf[..n]).unwrap(), want);
            assert!(buf[INT_STORE..].iter().all(|&b| b == 0xAA), "{v}");
        }
    }

    /// The SWAR digits of every value below 10^5, of a stride through the rest of 10^8 and
    /// of the edges (the lanes' divisions are exact far beyond their inputs' ranges).
    #[test]
    fn eight_digit_chunks_match_display() {
        let check = |x: u32| {
            let w = (digits8(x) + 0x3030_3030_3030_3030).to_le_bytes();
            assert_eq!(std::str::from_utf8(&w).unwrap(), format!("{x:08}"));
        };
        let stride = (100_000..100_000_000).step_by(9_973);
        for x in (0..100_000).chain(stride).chain([99_990_000, 99_999_999]) {
            check(x);
        }
    }

    /// Every length from 0 to 100 (the short copies, the four-copy range 33..=64 and its
    /// edges, `extend_from_slice`) after a prefix, into a buffer with no spare capacity.
    #[test]
    fn byte_strings_of_every_length_append_whole() {
        let src: Vec<u8> = (0..100u8).collect();
        for n in 0..=100 {
            let mut out = b"pre".to_vec();
            out.shrink_to_fit();
            push_bytes(&mut out, &src[..n]);
            assert_eq!(&out[..3], b"pre");
            assert_eq!(&out[3..], &src[..n], "{n}");
        }
    }

    /// [`push_int_reserved`] into exactly ROOM bytes of spare capacity.
    #[test]
    fn reserved_pushes_fill_exactly_the_room() {
        for v in [i64::MIN, i64::MAX, -1, 0] {
            let mut out = Vec::with_capacity(ROOM);
            assert!(out.capacity() - out.len() >= ROOM);
            // SAFETY: ROOM bytes of spare capacity, checked above.
            unsafe { push_int_reserved(&mut out, v) };
            assert_eq!(out, v.to_string().as_bytes());
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 20_000, ..ProptestConfig::default() })]

        /// Several values after a prefix of any length: the text of each, the prefix intact
        /// (the fast paths write through spare capacity with overlapping copies).
        #[test]
        fn appended_numbers_keep_what_came_before(
            prefix in proptest::collection::vec(any::<u8>(), 0..70),
            ints in proptest::collection::vec(any::<i64>(), 0..6),
            floats in proptest::collection::vec(any::<u64>(), 0..6),
        ) {
            let mut out = prefix.clone();
            let mut want = prefix;
            for (i, f) in ints.iter().zip(&floats) {
                push_int(&mut out, *i);
                want.extend_from_slice(i.to_string().as_bytes());
                let v = f64::from_bits(*f);
                push_f64_debug(&mut out, v);
                want.extend_from_slice(reference(v).as_bytes());
                push_f64_json(&mut out, v);
                want.extend_from_slice(json_reference(v).as_bytes());
            }
            prop_assert_eq!(out, want);
        }

        #[test]
        fn unsigned_integers_format_like_display(v in any::<u64>(), w in any::<u32>()) {
            let mut out = Vec::new();
            push_int(&mut out, v);
            push_int(&mut out, w);
            prop_assert_eq!(String::from_utf8(out).unwrap(), format!("{v}{w}"));
        }

        /// Any bit pattern (subnormals, NaNs with payloads, infinities, -0.0 included).
        #[test]
        fn any_f64_formats_like_the_reference(bits in any::<u64>()) {
            let v = f64::from_bits(bits);
            prop_assert_eq!(debug(v), reference(v));
            prop_assert_eq!(json(v), json_reference(v));
        }

        /// Short binary fractions (odd m times 2^-e, e <= 27: the values whose exact expansion
        /// is short, where ties live), of every magnitude in the plain range, so that their
        /// texts fall on both sides of the 15-byte length below which the tie check is
        /// skipped.
        #[test]
        fn short_binary_fractions_format_like_the_reference(
            m in 1u64..(1u64 << 53),
            e in 0i32..=27,
            scale in -14i32..16,
        ) {
            let v = (m as f64) * 2f64.powi(-e);
            let v = v * 10f64.powi(scale) / 10f64.powi(v.log10().floor() as i32);
            prop_assert_eq!(debug(v), reference(v), "{:e}", v);
            let short = (m as f64) * 2f64.powi(-e);
            prop_assert_eq!(debug(short), reference(short), "{:e}", short);
            prop_assert_eq!(debug(-short), reference(-short), "{:e}", -short);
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
