//! LCM provider URLs: `udpm://GROUP:PORT?ttl=N&recv_buf_size=B` and `memq://[NAME]`.
//!
//! Pure parsing, no sockets. Defaults follow liblcm 1.5.3 (`udpm://239.255.76.67:7667?ttl=0`).
//! Deliberately stricter than liblcm: an unknown option or a malformed value is an error here,
//! where liblcm only prints "unknown provider argument" and carries on, because a typo in a
//! rig's bus URL (say `tll=0`) must not silently fall back to a default.

use std::fmt;
use std::net::Ipv4Addr;
use std::str::FromStr;

use thiserror::Error;

/// The URL liblcm uses when none is given and `LCM_DEFAULT_URL` is unset or empty.
pub const DEFAULT_URL: &str = "udpm://239.255.76.67:7667?ttl=0";
/// The environment variable liblcm consults for the default URL.
pub const ENV_DEFAULT_URL: &str = "LCM_DEFAULT_URL";
/// liblcm's default multicast group.
pub const DEFAULT_GROUP: Ipv4Addr = Ipv4Addr::new(239, 255, 76, 67);
/// liblcm's default port.
pub const DEFAULT_PORT: u16 = 7667;

/// A parsed provider URL.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum LcmUrl {
    /// UDP multicast, wire-compatible with liblcm and lcm.jar.
    Udpm(UdpmConfig),
    /// In-process bus. An empty name is a bus private to one handle (and its clones), as liblcm's
    /// `memq://` is; a non-empty name is shared by every handle in the process that uses it.
    Memq {
        /// The bus name: empty for a private bus, else shared process-wide by name.
        name: String,
    },
}

/// Settings of a `udpm://` URL.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct UdpmConfig {
    /// IPv4 multicast group (224.0.0.0/4).
    pub group: Ipv4Addr,
    /// UDP port (every member of the bus uses the same one).
    pub port: u16,
    /// `IP_MULTICAST_TTL`; 0 keeps every datagram on this host.
    pub ttl: u8,
    /// Requested `SO_RCVBUF` in bytes; `None` means the transport's own (large) default.
    pub recv_buf_size: Option<usize>,
}

impl Default for UdpmConfig {
    fn default() -> Self {
        Self {
            group: DEFAULT_GROUP,
            port: DEFAULT_PORT,
            ttl: 0,
            recv_buf_size: None,
        }
    }
}

/// Why a URL was refused; every variant names the offending part.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum UrlError {
    /// No `provider://` in front.
    #[error("URL {url:?} has no \"provider://\" prefix")]
    MissingScheme {
        /// The URL as given.
        url: String,
    },
    /// A provider other than `udpm` or `memq`.
    #[error("unknown LCM provider {provider:?} (expected udpm or memq)")]
    UnknownProvider {
        /// The text before `://`.
        provider: String,
    },
    /// The group does not parse as an IPv4 address.
    #[error("udpm group {group:?} is not an IPv4 address")]
    BadGroup {
        /// The group as written.
        group: String,
    },
    /// The group is IPv4 but outside 224.0.0.0/4.
    #[error("udpm group {group} is not an IPv4 multicast address (224.0.0.0/4)")]
    NotMulticast {
        /// The parsed address.
        group: Ipv4Addr,
    },
    /// The port is not a number in 1..=65535.
    #[error("udpm port {port:?} is not a number in 1..=65535")]
    BadPort {
        /// The port as written.
        port: String,
    },
    /// An option without `=value`.
    #[error("udpm option {option:?} has no value (expected key=value)")]
    MissingValue {
        /// The option as written.
        option: String,
    },
    /// `ttl` is not an integer in 0..=255.
    #[error("udpm ttl {value:?} is not an integer in 0..=255")]
    BadTtl {
        /// The value as written.
        value: String,
    },
    /// `recv_buf_size` is not a positive integer.
    #[error("udpm recv_buf_size {value:?} is not a positive integer")]
    BadRecvBufSize {
        /// The value as written.
        value: String,
    },
    /// The same option twice: refused rather than guessing which one wins.
    #[error("udpm option {option:?} given more than once")]
    DuplicateOption {
        /// The option's key.
        option: String,
    },
    /// An option other than `ttl` and `recv_buf_size`: refused so a typo (`tll=0`) cannot
    /// silently fall back to a default.
    #[error(
        "unknown udpm option {option:?} (only ttl and recv_buf_size exist; liblcm would warn, we refuse)"
    )]
    UnknownOption {
        /// The option's key.
        option: String,
    },
    /// A `memq://` URL with `?options`.
    #[error("memq URL {url:?} takes no options")]
    MemqOptions {
        /// The URL as given.
        url: String,
    },
}

impl FromStr for LcmUrl {
    type Err = UrlError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        parse(s)
    }
}

impl fmt::Display for LcmUrl {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            LcmUrl::Udpm(c) => {
                write!(f, "udpm://{}:{}?ttl={}", c.group, c.port, c.ttl)?;
                if let Some(b) = c.recv_buf_size {
                    write!(f, "&recv_buf_size={b}")?;
                }
                Ok(())
            }
            LcmUrl::Memq { name } => write!(f, "memq://{name}"),
        }
    }
}

/// The URL to use given the value of `LCM_DEFAULT_URL` (unset or empty → [`DEFAULT_URL`]).
pub fn resolve_default(env_value: Option<&str>) -> &str {
    match env_value {
        Some(v) if !v.trim().is_empty() => v.trim(),
        _ => DEFAULT_URL,
    }
}

/// Parses a provider URL. An empty string means [`DEFAULT_URL`], as in `lcm_create("")`.
pub fn parse(url: &str) -> Result<LcmUrl, UrlError> {
    let url = url.trim();
    if url.is_empty() {
        return parse(DEFAULT_URL);
    }
    let (provider, rest) = url
        .split_once("://")
        .ok_or_else(|| UrlError::MissingScheme {
            url: url.to_owned(),
        })?;
    match provider {
        "udpm" => parse_udpm(rest).map(LcmUrl::Udpm),
        "memq" => {
            if rest.contains('?') {
                return Err(UrlError::MemqOptions {
                    url: url.to_owned(),
                });
            }
            Ok(LcmUrl::Memq {
                name: rest.to_owned(),
            })
        }
        other => Err(UrlError::UnknownProvider {
            provider: other.to_owned(),
        }),
    }
}

/// `GROUP:PORT?opts`, where GROUP, PORT and the options may each be left out (liblcm defaults).
fn parse_udpm(rest: &str) -> Result<UdpmConfig, UrlError> {
    let mut cfg = UdpmConfig::default();
    let (addr, query) = match rest.split_once('?') {
        Some((a, q)) => (a, Some(q)),
        None => (rest, None),
    };
    let (group, port) = match addr.rsplit_once(':') {
        Some((g, p)) => (g, Some(p)),
        None => (addr, None),
    };
    if !group.is_empty() {
        let ip: Ipv4Addr = group.parse().map_err(|_| UrlError::BadGroup {
            group: group.to_owned(),
        })?;
        if !ip.is_multicast() {
            return Err(UrlError::NotMulticast { group: ip });
        }
        cfg.group = ip;
    }
    if let Some(p) = port {
        cfg.port = match p.parse::<u16>() {
            Ok(n) if n > 0 => n,
            _ => return Err(UrlError::BadPort { port: p.to_owned() }),
        };
    }
    let mut seen_ttl = false;
    let mut seen_buf = false;
    for opt in query.into_iter().flat_map(|q| q.split('&')) {
        if opt.is_empty() {
            continue;
        }
        let (key, value) = opt.split_once('=').ok_or_else(|| UrlError::MissingValue {
            option: opt.to_owned(),
        })?;
        let duplicate = || UrlError::DuplicateOption {
            option: key.to_owned(),
        };
        match key {
            "ttl" => {
                if std::mem::replace(&mut seen_ttl, true) {
                    return Err(duplicate());
                }
                cfg.ttl = value.parse().map_err(|_| UrlError::BadTtl {
                    value: value.to_owned(),
                })?;
            }
            "recv_buf_size" => {
                if std::mem::replace(&mut seen_buf, true) {
                    return Err(duplicate());
                }
                let bad = || UrlError::BadRecvBufSize {
                    value: value.to_owned(),
                };
                let n: usize = value.parse().map_err(|_| bad())?;
                if n == 0 {
                    return Err(bad());
                }
                cfg.recv_buf_size = Some(n);
            }
            _ => {
                return Err(UrlError::UnknownOption {
                    option: key.to_owned(),
                });
            }
        }
    }
    Ok(cfg)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn udpm(url: &str) -> UdpmConfig {
        match parse(url) {
            Ok(LcmUrl::Udpm(c)) => c,
            other => panic!("{url}: {other:?}"),
        }
    }

    #[test]
    fn default_url_matches_liblcm() {
        let c = udpm(DEFAULT_URL);
        assert_eq!(c, UdpmConfig::default());
        assert_eq!(c.group, Ipv4Addr::new(239, 255, 76, 67));
        assert_eq!(c.port, 7667);
        assert_eq!(c.ttl, 0);
        assert_eq!(udpm(""), c);
    }

    #[test]
    fn full_url_round_trips() {
        let c = udpm("udpm://239.1.2.3:1234?ttl=1&recv_buf_size=8388608");
        assert_eq!(c.group, Ipv4Addr::new(239, 1, 2, 3));
        assert_eq!(c.port, 1234);
        assert_eq!(c.ttl, 1);
        assert_eq!(c.recv_buf_size, Some(8_388_608));
        let shown = LcmUrl::Udpm(c).to_string();
        assert_eq!(udpm(&shown), c);
    }

    #[test]
    fn parts_may_be_omitted() {
        assert_eq!(udpm("udpm://").port, DEFAULT_PORT);
        assert_eq!(udpm("udpm://?ttl=3").ttl, 3);
        assert_eq!(udpm("udpm://239.9.9.9").port, DEFAULT_PORT);
        assert_eq!(udpm("udpm://239.9.9.9").group, Ipv4Addr::new(239, 9, 9, 9));
        assert_eq!(udpm("udpm://:9000").group, DEFAULT_GROUP);
        assert_eq!(udpm("udpm://:9000").port, 9000);
    }

    #[test]
    fn ttl_bounds() {
        assert_eq!(udpm("udpm://?ttl=255").ttl, 255);
        for bad in ["256", "-1", "x", ""] {
            assert_eq!(
                parse(&format!("udpm://?ttl={bad}")),
                Err(UrlError::BadTtl { value: bad.into() })
            );
        }
    }

    #[test]
    fn errors_name_the_bad_part() {
        assert_eq!(
            parse("udpm://10.0.0.1:7667"),
            Err(UrlError::NotMulticast {
                group: Ipv4Addr::new(10, 0, 0, 1)
            })
        );
        assert_eq!(
            parse("udpm://239.1.2:7667"),
            Err(UrlError::BadGroup {
                group: "239.1.2".into()
            })
        );
        assert_eq!(
            parse("udpm://239.1.2.3:0"),
            Err(UrlError::BadPort { port: "0".into() })
        );
        assert_eq!(
            parse("udpm://239.1.2.3:70000"),
            Err(UrlError::BadPort {
                port: "70000".into()
            })
        );
        assert_eq!(
            parse("udpm://?tll=0"),
            Err(UrlError::UnknownOption {
                option: "tll".into()
            })
        );
        assert_eq!(
            parse("udpm://?ttl"),
            Err(UrlError::MissingValue {
                option: "ttl".into()
            })
        );
        assert_eq!(
            parse("udpm://?ttl=0&ttl=1"),
            Err(UrlError::DuplicateOption {
                option: "ttl".into()
            })
        );
        assert_eq!(
            parse("udpm://?recv_buf_size=0"),
            Err(UrlError::BadRecvBufSize { value: "0".into() })
        );
        assert_eq!(
            parse("tcpq://x"),
            Err(UrlError::UnknownProvider {
                provider: "tcpq".into()
            })
        );
        assert_eq!(
            parse("239.255.76.67:7667"),
            Err(UrlError::MissingScheme {
                url: "239.255.76.67:7667".into()
            })
        );
        let msg = parse("udpm://?tll=0").err().map(|e| e.to_string());
        assert!(msg.is_some_and(|m| m.contains("tll")));
    }

    #[test]
    fn memq_names() {
        assert_eq!(parse("memq://"), Ok(LcmUrl::Memq { name: "".into() }));
        assert_eq!(
            parse("memq://bus1"),
            Ok(LcmUrl::Memq {
                name: "bus1".into()
            })
        );
        assert!(matches!(
            parse("memq://?x=1"),
            Err(UrlError::MemqOptions { .. })
        ));
    }

    #[test]
    fn env_resolution() {
        assert_eq!(resolve_default(None), DEFAULT_URL);
        assert_eq!(resolve_default(Some("")), DEFAULT_URL);
        assert_eq!(resolve_default(Some("  ")), DEFAULT_URL);
        assert_eq!(resolve_default(Some("memq://")), "memq://");
    }
}
