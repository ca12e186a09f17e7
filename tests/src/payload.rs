//! The deterministic payload pattern every transport test and peer agrees on.
//!
//! Byte `i` is `(i * 7 + salt) % 251`. 251 is prime and no fragment size used by liblcm (65487,
//! 65485 in fragment 0) or lcm.jar (64000) is a multiple of it, so a fragment placed at the
//! wrong offset, duplicated or dropped changes the bytes. `tests/peers/udpm_peer.py` and
//! `tests/peers/JavaPub.java` compute the same pattern.

/// `len` pattern bytes for `salt`.
pub fn pattern(len: usize, salt: u8) -> Vec<u8> {
    (0..len)
        .map(|i| ((i as u64 * 7 + u64::from(salt)) % 251) as u8)
        .collect()
}

/// First offset where `got` differs from the pattern, for readable failure messages.
pub fn first_mismatch(got: &[u8], want_len: usize, salt: u8) -> Option<usize> {
    let want = pattern(want_len, salt);
    if got.len() != want.len() {
        return Some(got.len().min(want.len()));
    }
    got.iter().zip(&want).position(|(a, b)| a != b)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pattern_matches_the_peer_formula() {
        assert_eq!(pattern(4, 5), [5, 12, 19, 26]);
        let p = pattern(300, 0);
        assert_eq!(p[251 / 7 + 1], ((251 / 7 + 1) * 7 % 251) as u8);
        assert_eq!(first_mismatch(&p, 300, 0), None);
        assert_eq!(first_mismatch(&p[..299], 300, 0), Some(299));
        assert_eq!(first_mismatch(&pattern(300, 1), 300, 0), Some(0));
    }
}
