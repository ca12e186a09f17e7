//! Big-endian primitive encoding as `lcm_coretypes.h` defines it.
//!
//! Generated code only ever calls into this module, so the wire rules (string length includes the
//! NUL, booleans are one byte, floats are their IEEE bit patterns) live in exactly one place.
//! [`Reader`] never panics and never lets a length field ask for more memory than the remaining
//! input could fill; it also bounds struct nesting so a hostile recursive message cannot overflow
//! the stack.

use thiserror::Error;

/// Deepest struct nesting [`Reader::nested`] accepts while decoding.
pub const MAX_NESTING_DEPTH: usize = 64;

/// Why a value could not be encoded.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum EncodeError {
    /// A `Vec` member's length disagrees with the dimension member that sizes it.
    #[error("{field}: length {actual} does not match its dimension {expected}")]
    LengthMismatch {
        /// The `Vec` member's name.
        field: &'static str,
        /// The dimension member's value.
        expected: i64,
        /// The `Vec`'s actual length.
        actual: usize,
    },
    /// A dimension member holds a negative count.
    #[error("{field}: negative array dimension {value}")]
    NegativeDimension {
        /// The dimension member's name.
        field: &'static str,
        /// Its (negative) value.
        value: i64,
    },
    /// A string is too long for LCM's i32 length prefix.
    #[error("string of {len} bytes is too long for LCM")]
    StringTooLong {
        /// The string's length in bytes, without the NUL.
        len: usize,
    },
}

/// Why bytes could not be decoded.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum DecodeError {
    /// The input ended before a value was complete.
    #[error("input truncated: needed {needed} more bytes at offset {offset}")]
    Truncated {
        /// Offset (from the start of the input) of the value that did not fit.
        offset: usize,
        /// How many bytes were missing.
        needed: usize,
    },
    /// The 8-byte fingerprint in front of the message is not this type's (another type, or
    /// another version of the schema).
    #[error("fingerprint mismatch: expected {expected:#018x}, found {found:#018x}")]
    FingerprintMismatch {
        /// This type's fingerprint.
        expected: u64,
        /// The fingerprint on the wire.
        found: u64,
    },
    /// A string length or array count is negative, or larger than the rest of the input
    /// could hold.
    #[error("invalid length {value} at offset {offset}")]
    InvalidLength {
        /// Offset of the length field.
        offset: usize,
        /// The length as read.
        value: i64,
    },
    /// A string's last byte (inside its declared length) is not the NUL LCM requires.
    #[error("string at offset {offset} is not NUL-terminated")]
    MissingNul {
        /// Offset of the string's length prefix.
        offset: usize,
    },
    /// Structs nested deeper than [`MAX_NESTING_DEPTH`]: refused so that a hostile recursive
    /// message cannot overflow the stack.
    #[error("struct nesting deeper than {MAX_NESTING_DEPTH}")]
    TooDeep,
}

/// Appends big-endian primitives to a byte buffer.
#[derive(Debug)]
pub struct Writer<'a> {
    buf: &'a mut Vec<u8>,
}

impl<'a> Writer<'a> {
    /// A writer appending to `buf` (existing contents are kept).
    pub fn new(buf: &'a mut Vec<u8>) -> Self {
        Self { buf }
    }
    /// Appends a signed byte.
    pub fn put_i8(&mut self, v: i8) {
        self.buf.push(v as u8);
    }
    /// Appends a byte.
    pub fn put_u8(&mut self, v: u8) {
        self.buf.push(v);
    }
    /// Appends a big-endian i16.
    pub fn put_i16(&mut self, v: i16) {
        self.buf.extend_from_slice(&v.to_be_bytes());
    }
    /// Appends a big-endian i32.
    pub fn put_i32(&mut self, v: i32) {
        self.buf.extend_from_slice(&v.to_be_bytes());
    }
    /// Appends a big-endian i64.
    pub fn put_i64(&mut self, v: i64) {
        self.buf.extend_from_slice(&v.to_be_bytes());
    }
    /// Appends a big-endian u64 (fingerprints).
    pub fn put_u64(&mut self, v: u64) {
        self.buf.extend_from_slice(&v.to_be_bytes());
    }
    /// Appends an f32 as its big-endian IEEE 754 bit pattern.
    pub fn put_f32(&mut self, v: f32) {
        self.buf.extend_from_slice(&v.to_bits().to_be_bytes());
    }
    /// Appends an f64 as its big-endian IEEE 754 bit pattern.
    pub fn put_f64(&mut self, v: f64) {
        self.buf.extend_from_slice(&v.to_bits().to_be_bytes());
    }
    /// Appends a boolean as one byte, 0 or 1.
    pub fn put_bool(&mut self, v: bool) {
        self.buf.push(u8::from(v));
    }
    /// Appends raw bytes, no length prefix (`byte` arrays; the count is its own member).
    pub fn put_bytes(&mut self, v: &[u8]) {
        self.buf.extend_from_slice(v);
    }
    /// i32 `len + 1`, the UTF-8 bytes, then a NUL.
    pub fn put_string(&mut self, v: &str) -> Result<(), EncodeError> {
        let len = v.len();
        let prefix = i32::try_from(len + 1).map_err(|_| EncodeError::StringTooLong { len })?;
        self.put_i32(prefix);
        self.buf.extend_from_slice(v.as_bytes());
        self.buf.push(0);
        Ok(())
    }
    /// Encoded size of a string: prefix, bytes, NUL.
    pub fn string_len(v: &str) -> usize {
        4 + v.len() + 1
    }
}

/// Reads big-endian primitives from a byte slice without ever panicking.
#[derive(Debug, Clone)]
pub struct Reader<'a> {
    buf: &'a [u8],
    pos: usize,
    depth: usize,
}

impl<'a> Reader<'a> {
    /// A reader at the start of `buf`, at nesting depth 0.
    pub fn new(buf: &'a [u8]) -> Self {
        Self {
            buf,
            pos: 0,
            depth: 0,
        }
    }
    /// Bytes not yet consumed.
    pub fn remaining(&self) -> usize {
        self.buf.len() - self.pos
    }
    /// Offset of the next byte to read.
    pub fn position(&self) -> usize {
        self.pos
    }
    fn take<const N: usize>(&mut self) -> Result<[u8; N], DecodeError> {
        let bytes = self.get_bytes(N)?;
        let mut out = [0u8; N];
        out.copy_from_slice(bytes);
        Ok(out)
    }
    /// The next `n` raw bytes.
    pub fn get_bytes(&mut self, n: usize) -> Result<&'a [u8], DecodeError> {
        if n > self.remaining() {
            return Err(DecodeError::Truncated {
                offset: self.pos,
                needed: n - self.remaining(),
            });
        }
        let out = &self.buf[self.pos..self.pos + n];
        self.pos += n;
        Ok(out)
    }
    /// Reads a signed byte.
    pub fn get_i8(&mut self) -> Result<i8, DecodeError> {
        Ok(i8::from_be_bytes(self.take()?))
    }
    /// Reads a byte.
    pub fn get_u8(&mut self) -> Result<u8, DecodeError> {
        Ok(u8::from_be_bytes(self.take()?))
    }
    /// Reads a big-endian i16.
    pub fn get_i16(&mut self) -> Result<i16, DecodeError> {
        Ok(i16::from_be_bytes(self.take()?))
    }
    /// Reads a big-endian i32.
    pub fn get_i32(&mut self) -> Result<i32, DecodeError> {
        Ok(i32::from_be_bytes(self.take()?))
    }
    /// Reads a big-endian i64.
    pub fn get_i64(&mut self) -> Result<i64, DecodeError> {
        Ok(i64::from_be_bytes(self.take()?))
    }
    /// Reads a big-endian u64 (fingerprints).
    pub fn get_u64(&mut self) -> Result<u64, DecodeError> {
        Ok(u64::from_be_bytes(self.take()?))
    }
    /// Reads an f32 as its big-endian IEEE 754 bit pattern.
    pub fn get_f32(&mut self) -> Result<f32, DecodeError> {
        Ok(f32::from_bits(u32::from_be_bytes(self.take()?)))
    }
    /// Reads an f64 as its big-endian IEEE 754 bit pattern.
    pub fn get_f64(&mut self) -> Result<f64, DecodeError> {
        Ok(f64::from_bits(u64::from_be_bytes(self.take()?)))
    }
    /// Any non-zero byte is `true`, as Java and Python read it.
    pub fn get_bool(&mut self) -> Result<bool, DecodeError> {
        Ok(self.get_u8()? != 0)
    }
    /// Invalid UTF-8 is replaced with U+FFFD, as the official Python decoder does.
    pub fn get_string(&mut self) -> Result<String, DecodeError> {
        let offset = self.pos;
        let len = self.get_i32()?;
        if len < 1 {
            return Err(DecodeError::InvalidLength {
                offset,
                value: i64::from(len),
            });
        }
        let bytes = self.get_bytes(len as usize)?;
        let (text, nul) = bytes.split_at(bytes.len() - 1);
        if nul != [0] {
            return Err(DecodeError::MissingNul { offset });
        }
        Ok(String::from_utf8_lossy(text).into_owned())
    }
    /// Validates an array count read from the wire before anything is allocated for it:
    /// non-negative, and `count * min_elem_size` fits in the remaining input (elements of
    /// zero minimum size are counted as one byte, so a count can never exceed the input).
    pub fn check_count(&self, count: i64, min_elem_size: usize) -> Result<usize, DecodeError> {
        let invalid = DecodeError::InvalidLength {
            offset: self.pos,
            value: count,
        };
        let n = usize::try_from(count).map_err(|_| invalid.clone())?;
        match n.checked_mul(min_elem_size.max(1)) {
            Some(bytes) if bytes <= self.remaining() => Ok(n),
            _ => Err(invalid),
        }
    }
    /// Runs `f` one struct level deeper, refusing past [`MAX_NESTING_DEPTH`].
    pub fn nested<T>(
        &mut self,
        f: impl FnOnce(&mut Self) -> Result<T, DecodeError>,
    ) -> Result<T, DecodeError> {
        if self.depth >= MAX_NESTING_DEPTH {
            return Err(DecodeError::TooDeep);
        }
        self.depth += 1;
        let out = f(self);
        self.depth -= 1;
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn empty_string_is_len_one_then_nul() {
        let mut buf = Vec::new();
        Writer::new(&mut buf).put_string("").unwrap();
        assert_eq!(buf, [0, 0, 0, 1, 0]);
        assert_eq!(Reader::new(&buf).get_string().unwrap(), "");
    }

    #[test]
    fn string_without_nul_is_rejected() {
        let buf = [0, 0, 0, 2, b'a', b'b'];
        assert!(matches!(
            Reader::new(&buf).get_string(),
            Err(DecodeError::MissingNul { .. })
        ));
    }

    #[test]
    fn lying_lengths_never_allocate() {
        let buf = [0x7f, 0xff, 0xff, 0xff];
        assert!(Reader::new(&buf).get_string().is_err());
        let r = Reader::new(&buf);
        assert!(r.check_count(i64::MAX, 8).is_err());
        assert!(r.check_count(-1, 1).is_err());
        assert_eq!(r.check_count(4, 1).unwrap(), 4);
        assert!(r.check_count(5, 0).is_err());
    }

    #[test]
    fn floats_roundtrip_bit_exact() {
        let mut buf = Vec::new();
        let mut w = Writer::new(&mut buf);
        w.put_f64(-14283.285714285714);
        w.put_f32(f32::NAN);
        assert_eq!(&buf[..8], &[0xc0, 0xcb, 0xe5, 0xa4, 0x92, 0x49, 0x24, 0x92]);
        let mut r = Reader::new(&buf);
        assert_eq!(r.get_f64().unwrap(), -14283.285714285714);
        assert!(r.get_f32().unwrap().is_nan());
        assert!(r.get_i8().is_err());
    }

    #[test]
    fn nesting_is_bounded() {
        fn dive(r: &mut Reader<'_>) -> Result<(), DecodeError> {
            r.nested(dive)
        }
        let mut r = Reader::new(&[]);
        assert_eq!(dive(&mut r), Err(DecodeError::TooDeep));
    }
}
