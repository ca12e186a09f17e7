//! The daemon's policy on the bus URL: [`lcm::url`] parses it (the same parser the handle uses,
//! so what the config accepts is exactly what hscd can open), and a `udpm` ttl above 0 — which
//! would let datagrams leave the machine — is refused unless `lcm.allow_ttl_above_zero`.

use thiserror::Error;

pub use lcm::url::{DEFAULT_URL as DEFAULT_LCM_URL, LcmUrl, parse as parse_lcm_url};

/// Why hscd refuses a bus URL.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum UrlPolicyError {
    /// Not a URL [`lcm::url::parse`] accepts.
    #[error(transparent)]
    Parse(#[from] lcm::UrlError),
    /// A udpm ttl above 0 without `lcm.allow_ttl_above_zero`.
    #[error(
        "`{url}` has ttl={ttl}, which lets datagrams leave this machine; set lcm.allow_ttl_above_zero = true to allow it"
    )]
    TtlAboveZero {
        /// The URL as given.
        url: String,
        /// Its ttl.
        ttl: u8,
    },
}

/// Parses `url` with [`lcm::url::parse`] and applies the ttl policy.
pub fn check_lcm_url(url: &str, allow_ttl_above_zero: bool) -> Result<LcmUrl, UrlPolicyError> {
    let parsed = parse_lcm_url(url)?;
    if let LcmUrl::Udpm(c) = &parsed {
        if c.ttl > 0 && !allow_ttl_above_zero {
            return Err(UrlPolicyError::TtlAboveZero {
                url: url.to_owned(),
                ttl: c.ttl,
            });
        }
    }
    Ok(parsed)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_url_passes_the_policy() {
        assert!(matches!(
            check_lcm_url(DEFAULT_LCM_URL, false),
            Ok(LcmUrl::Udpm(c)) if c.ttl == 0 && c.port == 7667
        ));
        assert!(matches!(
            check_lcm_url("memq://", false),
            Ok(LcmUrl::Memq { .. })
        ));
    }

    #[test]
    fn ttl_above_zero_refused_unless_allowed() {
        let url = "udpm://239.255.76.67:7667?ttl=1";
        assert!(check_lcm_url(url, false).is_err_and(|e| e.to_string().contains("ttl=1")));
        assert!(check_lcm_url(url, true).is_ok());
    }

    #[test]
    fn malformed_urls_rejected_whatever_the_policy() {
        for bad in [
            "239.255.76.67:7667",
            "tcpq://x",
            "udpm://10.0.0.1:7667",
            "udpm://239.255.76.67:99999",
            "udpm://239.255.76.67:7667?tll=0",
            "udpm://239.255.76.67:7667?ttl=-1",
        ] {
            assert!(
                matches!(check_lcm_url(bad, true), Err(UrlPolicyError::Parse(_))),
                "{bad} should be rejected"
            );
        }
    }
}
