//! Who may E-stop, and where the page may be served from (pure).
//!
//! - Bound to a loopback address without `--token`: anyone on this machine may E-stop (the
//!   endpoint still wants `Content-Type: application/json`, which a cross-site form cannot
//!   send without a CORS preflight we never answer, and a loopback `Host`, which a DNS
//!   rebinding page does not have).
//! - Bound anywhere else, or given `--token`: `Authorization: Bearer TOKEN` is required.

use std::net::SocketAddr;

/// Why a token is refused.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum TokenError {
    /// A `--token` of the wrong length or alphabet.
    #[error("--token must be 16 to 128 characters of A-Z, a-z, 0-9, '_' and '-'")]
    Shape,
    /// A token had to be generated but the OS random source failed (its error).
    #[error("no random source for the E-stop token: {0}")]
    Random(String),
}

/// A token's allowed shape.
pub fn valid_token(t: &str) -> bool {
    (16..=128).contains(&t.len())
        && t.bytes()
            .all(|b| b.is_ascii_alphanumeric() || b == b'_' || b == b'-')
}

/// The token the E-stop endpoint requires, if any: the given one, else a new one (from
/// `random`) when `bind` is not a loopback address.
pub fn estop_token(
    bind: SocketAddr,
    given: Option<&str>,
    random: impl FnOnce() -> Result<String, TokenError>,
) -> Result<Option<String>, TokenError> {
    match given {
        Some(t) if valid_token(t) => Ok(Some(t.to_string())),
        Some(_) => Err(TokenError::Shape),
        None if bind.ip().is_loopback() => Ok(None),
        None => random().map(Some),
    }
}

/// 128 bits from the kernel's random source, as 32 hex digits.
pub fn random_token() -> Result<String, TokenError> {
    use std::io::Read;
    let mut b = [0u8; 16];
    std::fs::File::open("/dev/urandom")
        .and_then(|mut f| f.read_exact(&mut b))
        .map_err(|e| TokenError::Random(e.to_string()))?;
    Ok(b.iter().map(|x| format!("{x:02x}")).collect())
}

/// Whether `header` (an `Authorization` value) carries `token`; compared in constant time.
pub fn bearer_matches(header: Option<&str>, token: &str) -> bool {
    let Some(given) = header.and_then(|h| h.strip_prefix("Bearer ")) else {
        return false;
    };
    let (a, b) = (given.trim().as_bytes(), token.as_bytes());
    a.len() == b.len() && a.iter().zip(b).fold(0u8, |acc, (x, y)| acc | (x ^ y)) == 0
}

/// Whether a `Host` header names this machine's loopback (`127.0.0.1`, `localhost`, `[::1]`,
/// with or without a port).
pub fn loopback_host(host: &str) -> bool {
    let name = if let Some(rest) = host.strip_prefix('[') {
        rest.split(']').next().unwrap_or("")
    } else {
        host.rsplit_once(':').map_or(host, |(h, _)| h)
    };
    name.eq_ignore_ascii_case("localhost")
        || name
            .parse::<std::net::IpAddr>()
            .is_ok_and(|ip| ip.is_loopback())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn addr(s: &str) -> SocketAddr {
        s.parse().expect("address")
    }

    #[test]
    fn off_loopback_a_token_is_generated_on_loopback_none_unless_given() {
        let rng = || Ok("0123456789abcdef0123456789abcdef".to_string());
        assert_eq!(estop_token(addr("127.0.0.1:8460"), None, rng), Ok(None));
        assert_eq!(estop_token(addr("[::1]:8460"), None, rng), Ok(None));
        assert_eq!(
            estop_token(addr("0.0.0.0:8460"), None, rng),
            Ok(Some("0123456789abcdef0123456789abcdef".into()))
        );
        assert_eq!(
            estop_token(addr("192.168.1.5:8460"), None, rng).map(|t| t.is_some()),
            Ok(true)
        );
        let mine = "lab-screen-2_token";
        assert_eq!(
            estop_token(addr("127.0.0.1:1"), Some(mine), rng),
            Ok(Some(mine.into()))
        );
        assert_eq!(
            estop_token(addr("0.0.0.0:1"), Some("short"), rng),
            Err(TokenError::Shape)
        );
        assert_eq!(
            estop_token(addr("0.0.0.0:1"), Some("has space in it ok?"), rng),
            Err(TokenError::Shape)
        );
    }

    #[test]
    fn random_tokens_are_valid_and_differ() {
        let (a, b) = (
            random_token().expect("urandom"),
            random_token().expect("urandom"),
        );
        assert!(valid_token(&a) && a.len() == 32);
        assert_ne!(a, b);
    }

    #[test]
    fn bearer_and_host_checks() {
        let t = "0123456789abcdef";
        assert!(bearer_matches(Some("Bearer 0123456789abcdef"), t));
        assert!(!bearer_matches(Some("Bearer 0123456789abcdeF"), t));
        assert!(!bearer_matches(Some("Bearer 0123456789abcde"), t));
        assert!(!bearer_matches(Some("Basic 0123456789abcdef"), t));
        assert!(!bearer_matches(None, t));
        for ok in [
            "127.0.0.1:8460",
            "localhost:1",
            "LOCALHOST",
            "[::1]:8460",
            "127.0.0.1",
        ] {
            assert!(loopback_host(ok), "{ok}");
        }
        for bad in ["evil.example:8460", "192.168.1.2:8460", "", "[fe80::1]:1"] {
            assert!(!loopback_host(bad), "{bad}");
        }
    }
}
