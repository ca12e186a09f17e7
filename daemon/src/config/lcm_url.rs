//! The part of LCM URL parsing the config needs: the provider, and for `udpm` the group, port
//! and ttl, so that a URL that would let datagrams leave the machine is refused up front.

use std::net::Ipv4Addr;

/// The default bus when neither the config nor `LCM_DEFAULT_URL` names one.
pub const DEFAULT_LCM_URL: &str = "udpm://239.255.76.67:7667?ttl=0";

/// A checked LCM URL.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum LcmUrl {
    /// UDP multicast.
    Udpm {
        /// Multicast group.
        group: Ipv4Addr,
        /// UDP port.
        port: u16,
        /// IP multicast TTL (0 = never leaves the host).
        ttl: u8,
    },
    /// In-process queue (tests).
    Memq,
}

/// Parses `udpm://GROUP:PORT?opt=val&...` or `memq://`. Unknown udpm options are rejected so a
/// typo such as `tll=0` cannot silently fall back to a default.
pub fn parse_lcm_url(url: &str) -> Result<LcmUrl, String> {
    let (provider, rest) = url
        .split_once("://")
        .ok_or_else(|| format!("`{url}` is not `provider://...`"))?;
    match provider {
        "memq" => Ok(LcmUrl::Memq),
        "udpm" => parse_udpm(rest),
        other => Err(format!(
            "unsupported LCM provider `{other}` (expected udpm or memq)"
        )),
    }
}

fn parse_udpm(rest: &str) -> Result<LcmUrl, String> {
    let (addr, query) = rest.split_once('?').unwrap_or((rest, ""));
    let (group_text, port_text) = if addr.is_empty() {
        ("239.255.76.67", "7667")
    } else {
        addr.split_once(':')
            .ok_or_else(|| format!("`{addr}` is not GROUP:PORT"))?
    };
    let group: Ipv4Addr = group_text
        .parse()
        .map_err(|_| format!("`{group_text}` is not an IPv4 address"))?;
    if !group.is_multicast() {
        return Err(format!("`{group}` is not a multicast group (224.0.0.0/4)"));
    }
    let port: u16 = port_text
        .parse()
        .map_err(|_| format!("`{port_text}` is not a UDP port"))?;
    // LCM's own default ttl is 0.
    let mut ttl = 0u8;
    for option in query.split('&').filter(|s| !s.is_empty()) {
        let (key, value) = option
            .split_once('=')
            .ok_or_else(|| format!("option `{option}` is not key=value"))?;
        match key {
            "ttl" => {
                ttl = value
                    .parse()
                    .map_err(|_| format!("ttl `{value}` is not 0..=255"))?
            }
            "recv_buf_size" => {
                value
                    .parse::<u32>()
                    .map_err(|_| format!("recv_buf_size `{value}` is not a size"))?;
            }
            other => return Err(format!("unknown udpm option `{other}`")),
        }
    }
    Ok(LcmUrl::Udpm { group, port, ttl })
}

/// Parses and applies the ttl policy.
pub fn check_lcm_url(url: &str, allow_ttl_above_zero: bool) -> Result<LcmUrl, String> {
    let parsed = parse_lcm_url(url)?;
    if let LcmUrl::Udpm { ttl, .. } = parsed {
        if ttl > 0 && !allow_ttl_above_zero {
            return Err(format!(
                "`{url}` has ttl={ttl}, which lets datagrams leave this machine; set lcm.allow_ttl_above_zero = true to allow it"
            ));
        }
    }
    Ok(parsed)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_url_parses_with_ttl_zero() {
        assert_eq!(
            parse_lcm_url(DEFAULT_LCM_URL),
            Ok(LcmUrl::Udpm {
                group: Ipv4Addr::new(239, 255, 76, 67),
                port: 7667,
                ttl: 0
            })
        );
        assert!(matches!(
            parse_lcm_url("udpm://"),
            Ok(LcmUrl::Udpm {
                port: 7667,
                ttl: 0,
                ..
            })
        ));
        assert_eq!(parse_lcm_url("memq://"), Ok(LcmUrl::Memq));
    }

    #[test]
    fn ttl_above_zero_refused_unless_allowed() {
        let url = "udpm://239.255.76.67:7667?ttl=1";
        assert!(check_lcm_url(url, false).is_err_and(|e| e.contains("ttl=1")));
        assert!(check_lcm_url(url, true).is_ok());
    }

    #[test]
    fn malformed_urls_rejected() {
        for bad in [
            "239.255.76.67:7667",
            "tcpq://x",
            "udpm://10.0.0.1:7667",
            "udpm://239.255.76.67:99999",
            "udpm://239.255.76.67:7667?tll=0",
            "udpm://239.255.76.67:7667?ttl=-1",
            "udpm://239.255.76.67",
        ] {
            assert!(parse_lcm_url(bad).is_err(), "{bad} should be rejected");
        }
    }
}
