//! The trait every generated LCM type implements.
//!
//! A message on the wire is its 8-byte big-endian fingerprint followed by its body; nested
//! structs are encoded as bare bodies. The generator computes each type's full (recursive)
//! fingerprint at build time and emits it as a literal, so nothing is hashed at run time.

use crate::codec::{DecodeError, EncodeError, Reader, Writer};

/// A type with an LCM encoding.
pub trait Message: Sized {
    /// `package.name` as the schema spells it (`name` alone for types without a package).
    const TYPE_NAME: &'static str;
    /// The official LCM fingerprint (the recursive hash of spec section 4.2).
    const FINGERPRINT: u64;
    /// The fewest bytes any body of this type occupies (variable arrays empty, strings empty);
    /// decoders use it to bound allocations by the remaining input.
    const MIN_BODY_SIZE: usize;

    /// Encodes the body (no fingerprint) onto `w`.
    fn encode_body(&self, w: &mut Writer<'_>) -> Result<(), EncodeError>;
    /// Decodes a body (no fingerprint) from `r`.
    fn decode_body(r: &mut Reader<'_>) -> Result<Self, DecodeError>;
    /// Encoded size of the body in bytes.
    fn body_len(&self) -> usize;

    /// Encoded size including the fingerprint.
    fn encoded_len(&self) -> usize {
        8 + self.body_len()
    }

    /// Appends fingerprint and body to `buf`; on error `buf` is left as it was.
    fn encode_into(&self, buf: &mut Vec<u8>) -> Result<(), EncodeError> {
        let start = buf.len();
        buf.reserve(self.encoded_len());
        let mut w = Writer::new(buf);
        w.put_u64(Self::FINGERPRINT);
        let out = self.encode_body(&mut w);
        if out.is_err() {
            buf.truncate(start);
        }
        out
    }

    /// Fingerprint and body in a new buffer.
    fn encode(&self) -> Result<Vec<u8>, EncodeError> {
        let mut buf = Vec::with_capacity(self.encoded_len());
        self.encode_into(&mut buf)?;
        Ok(buf)
    }

    /// Checks the fingerprint and decodes the body. Trailing bytes are ignored, as the official
    /// decoders ignore them.
    fn decode(data: &[u8]) -> Result<Self, DecodeError> {
        let mut r = Reader::new(data);
        let found = r.get_u64()?;
        if found != Self::FINGERPRINT {
            return Err(DecodeError::FingerprintMismatch {
                expected: Self::FINGERPRINT,
                found,
            });
        }
        Self::decode_body(&mut r)
    }
}
