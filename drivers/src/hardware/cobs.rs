//! COBS (Consistent Overhead Byte Stuffing): the packet is re-coded without any 0x00 byte, so a
//! single 0x00 ends every frame and a receiver resynchronises at the next one after any error.

use thiserror::Error;

/// A COBS-coded block that cannot be decoded.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Error)]
pub enum CobsError {
    /// No bytes between two delimiters where a block was expected.
    #[error("empty COBS block")]
    Empty,
    /// A 0x00 inside the block, which COBS never produces.
    #[error("zero byte inside a COBS block")]
    ZeroByte,
    /// A code byte points past the block's end.
    #[error("COBS code runs past the end of the block")]
    Truncated,
    /// The decoded packet would exceed the limit (the limit, bytes).
    #[error("decoded packet longer than {0} bytes")]
    TooLong(usize),
}

/// Appends the COBS coding of `data` (without the 0x00 delimiter) to `out`.
pub fn encode_into(data: &[u8], out: &mut Vec<u8>) {
    let mut code_at = out.len();
    out.push(0); // placeholder for the first code byte
    let mut code: u8 = 1;
    for &b in data {
        if b == 0 {
            out[code_at] = code;
            code_at = out.len();
            out.push(0);
            code = 1;
        } else {
            out.push(b);
            code += 1;
            if code == 0xFF {
                out[code_at] = code;
                code_at = out.len();
                out.push(0);
                code = 1;
            }
        }
    }
    out[code_at] = code;
}

/// Decodes one COBS block (delimiter already removed) into `out` (cleared first), refusing
/// packets longer than `max_len`.
pub fn decode_into(block: &[u8], out: &mut Vec<u8>, max_len: usize) -> Result<(), CobsError> {
    out.clear();
    if block.is_empty() {
        return Err(CobsError::Empty);
    }
    let mut i = 0;
    while i < block.len() {
        let code = block[i];
        if code == 0 {
            return Err(CobsError::ZeroByte);
        }
        let run = usize::from(code) - 1;
        let end = i + 1 + run;
        if end > block.len() {
            return Err(CobsError::Truncated);
        }
        let chunk = &block[i + 1..end];
        if chunk.contains(&0) {
            return Err(CobsError::ZeroByte);
        }
        out.extend_from_slice(chunk);
        i = end;
        // A code below 0xFF stands for "run, then a zero" unless the block ends here.
        if code != 0xFF && i < block.len() {
            out.push(0);
        }
        if out.len() > max_len {
            return Err(CobsError::TooLong(max_len));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn enc(d: &[u8]) -> Vec<u8> {
        let mut v = Vec::new();
        encode_into(d, &mut v);
        v
    }

    #[test]
    fn known_vectors() {
        // The examples of Cheshire & Baker / the Wikipedia table.
        assert_eq!(enc(&[0x00]), [0x01, 0x01]);
        assert_eq!(enc(&[0x00, 0x00]), [0x01, 0x01, 0x01]);
        assert_eq!(
            enc(&[0x11, 0x22, 0x00, 0x33]),
            [0x03, 0x11, 0x22, 0x02, 0x33]
        );
        assert_eq!(
            enc(&[0x11, 0x22, 0x33, 0x44]),
            [0x05, 0x11, 0x22, 0x33, 0x44]
        );
        assert_eq!(
            enc(&[0x11, 0x00, 0x00, 0x00]),
            [0x02, 0x11, 0x01, 0x01, 0x01]
        );
        assert_eq!(enc(&[]), [0x01]);
        let ones: Vec<u8> = (1..=254).collect();
        let mut want = vec![0xFF];
        want.extend(&ones);
        want.push(0x01);
        assert_eq!(enc(&ones), want);
    }

    #[test]
    fn round_trip_and_no_zero() {
        let mut out = Vec::new();
        for len in 0..600 {
            let data: Vec<u8> = (0..len).map(|i| (i * 7 % 5) as u8).collect();
            let e = enc(&data);
            assert!(!e.contains(&0));
            decode_into(&e, &mut out, 1000).unwrap_or_else(|err| panic!("{len}: {err}"));
            assert_eq!(out, data);
        }
    }

    #[test]
    fn bad_blocks() {
        let mut out = Vec::new();
        assert_eq!(decode_into(&[], &mut out, 10), Err(CobsError::Empty));
        assert_eq!(
            decode_into(&[0x03, 0x11], &mut out, 10),
            Err(CobsError::Truncated)
        );
        assert_eq!(
            decode_into(&[0x02, 0x00], &mut out, 10),
            Err(CobsError::ZeroByte)
        );
        assert_eq!(
            decode_into(&[0x05, 1, 2, 3, 4], &mut out, 3),
            Err(CobsError::TooLong(3))
        );
    }
}
