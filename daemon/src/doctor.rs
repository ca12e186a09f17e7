//! `hscd --doctor`: where would the bus go? Reports the effective LCM URL, group, port and ttl,
//! whether the ttl policy would refuse it, the interface and source address the kernel would
//! route the group through, whether a multicast route exists and whether `lo` has MULTICAST.
//!
//! Split in two: [`gather`] reads the machine (`/proc/net/route`, `SIOCGIFFLAGS`, a
//! connected — never sending — UDP socket), [`diagnose`] is pure and decides from those facts,
//! so the decision table is unit-tested without a network.
//!
//! Exit codes (see [`Verdict::exit_code`]): 0 fine; 1 the bus would not work on this machine
//! (no route, interface down or without MULTICAST); 2 the datagrams would leave the machine
//! without the config saying so (ttl > 0 and `lcm.allow_ttl_above_zero = false`, which hscd
//! refuses at start).

use std::fmt::Write as _;
use std::net::{Ipv4Addr, SocketAddr, UdpSocket};
use std::os::fd::AsRawFd;

use crate::config::{DEFAULT_LCM_URL, LcmUrl, parse_lcm_url};

/// `IFF_UP` from `<net/if.h>`.
const IFF_UP: u32 = 0x1;
/// `IFF_LOOPBACK`.
const IFF_LOOPBACK: u32 = 0x8;
/// `IFF_MULTICAST`.
const IFF_MULTICAST: u32 = 0x1000;
/// `RTF_UP` from `<linux/route.h>`.
const RTF_UP: u32 = 0x1;

/// One IPv4 route of the main table (`/proc/net/route`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Route {
    /// Interface name.
    pub iface: String,
    /// Destination network.
    pub destination: Ipv4Addr,
    /// Prefix length of the mask.
    pub prefix_len: u32,
    /// Gateway (0.0.0.0 = on link).
    pub gateway: Ipv4Addr,
}

/// Why no source address is known for a group.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum SourceAddrError {
    /// Not asked (memq, or a URL that does not parse).
    #[error("not looked up")]
    NotLookedUp,
    /// The kernel refused the lookup; the OS error's text (`io::Error` is neither `Clone` nor
    /// `Eq`, which these facts are, for the tests).
    #[error("{0}")]
    Os(String),
    /// A v4 socket reported a v6 address.
    #[error("unexpected IPv6 source {0}")]
    Ipv6(std::net::SocketAddrV6),
}

/// What [`gather`] found out about the machine for one group.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BusFacts {
    /// The longest-prefix route the group matches, if any.
    pub route: Option<Route>,
    /// Flags of that route's interface (`SIOCGIFFLAGS`).
    pub route_iface_flags: Option<u32>,
    /// The source address the kernel picks for the group (connected UDP socket), or the error.
    pub source_addr: Result<Ipv4Addr, SourceAddrError>,
    /// Flags of `lo`.
    pub lo_flags: Option<u32>,
}

impl BusFacts {
    /// Nothing known (memq, or a URL that does not parse).
    pub fn unknown() -> BusFacts {
        BusFacts {
            route: None,
            route_iface_flags: None,
            source_addr: Err(SourceAddrError::NotLookedUp),
            lo_flags: None,
        }
    }
}

/// The doctor's conclusion.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Verdict {
    /// The bus works and stays where the config says.
    #[default]
    Ok,
    /// The bus would not work here (no route, interface down or not multicast-capable).
    Unusable,
    /// Datagrams would leave the machine though the config does not allow it (hscd refuses).
    WouldLeaveMachine,
}

impl Verdict {
    /// The process exit code for this verdict.
    pub fn exit_code(self) -> u8 {
        match self {
            Verdict::Ok => 0,
            Verdict::Unusable => 1,
            Verdict::WouldLeaveMachine => 2,
        }
    }
}

/// The report: text for a human, one `key: value` per line, and the verdict.
#[derive(Debug, Clone, Default)]
pub struct Diagnosis {
    /// Printed on stdout.
    pub text: String,
    /// Decides the exit code.
    pub verdict: Verdict,
}

/// The URL hscd would use and where it came from, *before* the ttl policy (so the doctor can
/// report a URL hscd would refuse): `lcm.url` (or `--lcm-url`), else `LCM_DEFAULT_URL`, else
/// the default — the same order as `Config::effective_lcm_url`.
pub fn chosen_url(config_url: Option<&str>, env_default: Option<&str>) -> (String, &'static str) {
    match (config_url, env_default) {
        (Some(u), _) => (u.to_owned(), "lcm.url / --lcm-url"),
        (None, Some(e)) if !e.is_empty() => (e.to_owned(), "LCM_DEFAULT_URL"),
        _ => (DEFAULT_LCM_URL.to_owned(), "built-in default"),
    }
}

/// Parses `/proc/net/route` text. Addresses there are the raw network-order `u32` printed
/// in host order, so the native-endian bytes are the address bytes.
pub fn parse_proc_net_route(text: &str) -> Vec<Route> {
    let hex = |s: &str| u32::from_str_radix(s, 16).ok();
    text.lines()
        .skip(1)
        .filter_map(|line| {
            let f: Vec<&str> = line.split_whitespace().collect();
            if f.len() < 8 {
                return None;
            }
            let flags = hex(f[3])?;
            if flags & RTF_UP == 0 {
                return None;
            }
            let destination = Ipv4Addr::from(hex(f[1])?.to_ne_bytes());
            let gateway = Ipv4Addr::from(hex(f[2])?.to_ne_bytes());
            let mask = u32::from_be_bytes(hex(f[7])?.to_ne_bytes());
            Some(Route {
                iface: f[0].to_owned(),
                destination,
                prefix_len: mask.count_ones(),
                gateway,
            })
        })
        .collect()
}

/// The longest-prefix match for `addr` (what the kernel's main table would pick).
pub fn route_for(routes: &[Route], addr: Ipv4Addr) -> Option<Route> {
    let a = u32::from(addr);
    routes
        .iter()
        .filter(|r| {
            let mask = if r.prefix_len == 0 {
                0
            } else {
                u32::MAX << (32 - r.prefix_len.min(32))
            };
            a & mask == u32::from(r.destination) & mask
        })
        .max_by_key(|r| r.prefix_len)
        .cloned()
}

/// The interface's flags by `SIOCGIFFLAGS`. Not `/sys/class/net`: sysfs shows the network
/// namespace it was mounted in, so inside `unshare -n` it would describe the host's `lo`.
fn iface_flags(iface: &str) -> Option<u32> {
    let name = iface.as_bytes();
    if name.is_empty() || name.len() >= libc::IFNAMSIZ {
        return None;
    }
    let sock = UdpSocket::bind((Ipv4Addr::UNSPECIFIED, 0)).ok()?;
    // SAFETY: ifreq is plain old data, all-zero is a valid value.
    let mut req: libc::ifreq = unsafe { std::mem::zeroed() };
    for (dst, src) in req.ifr_name.iter_mut().zip(name) {
        *dst = *src as libc::c_char;
    }
    // SAFETY: SIOCGIFFLAGS reads ifr_name and writes ifr_flags of the ifreq we own; the fd
    // is a live socket for the duration of the call.
    let rc = unsafe { libc::ioctl(sock.as_raw_fd(), libc::SIOCGIFFLAGS as _, &mut req) };
    if rc != 0 {
        return None;
    }
    // SAFETY: the kernel filled the flags member of the union.
    let flags = unsafe { req.ifr_ifru.ifru_flags };
    Some(u32::from(flags as u16))
}

/// Reads the machine for `group:port`. Sends nothing: `connect` on a UDP socket only asks the
/// kernel for a route and a source address (the `ip route get` equivalent).
pub fn gather(group: Ipv4Addr, port: u16) -> BusFacts {
    let routes = std::fs::read_to_string("/proc/net/route")
        .map(|t| parse_proc_net_route(&t))
        .unwrap_or_default();
    let route = route_for(&routes, group);
    let route_iface_flags = route.as_ref().and_then(|r| iface_flags(&r.iface));
    let source_addr = UdpSocket::bind((Ipv4Addr::UNSPECIFIED, 0))
        .and_then(|s| {
            s.connect((group, port))?;
            s.local_addr()
        })
        .map_err(|e| SourceAddrError::Os(e.to_string()))
        .and_then(|a| match a {
            SocketAddr::V4(v4) => Ok(*v4.ip()),
            SocketAddr::V6(v6) => Err(SourceAddrError::Ipv6(v6)),
        });
    BusFacts {
        route,
        route_iface_flags,
        source_addr,
        lo_flags: iface_flags("lo"),
    }
}

fn flag_words(flags: Option<u32>) -> String {
    match flags {
        None => "unknown".to_owned(),
        Some(f) => {
            let mut w = vec![];
            w.push(if f & IFF_UP != 0 { "UP" } else { "DOWN" });
            if f & IFF_LOOPBACK != 0 {
                w.push("LOOPBACK");
            }
            w.push(if f & IFF_MULTICAST != 0 {
                "MULTICAST"
            } else {
                "NO-MULTICAST"
            });
            format!("{} (0x{f:x})", w.join(","))
        }
    }
}

/// Decides from the URL, the policy and the facts. `facts` is only consulted for udpm.
pub fn diagnose(
    url: &str,
    source: &str,
    allow_ttl_above_zero: bool,
    facts: &BusFacts,
) -> Diagnosis {
    let mut t = String::new();
    let _ = writeln!(t, "lcm url: {url} (from {source})");
    let parsed = match parse_lcm_url(url) {
        Ok(p) => p,
        Err(e) => {
            let _ = writeln!(t, "error: {e}");
            let _ = writeln!(t, "verdict: UNUSABLE (hscd refuses this URL)");
            return Diagnosis {
                text: t,
                verdict: Verdict::Unusable,
            };
        }
    };
    let (group, port, ttl) = match parsed {
        LcmUrl::Memq { .. } => {
            let _ = writeln!(t, "provider: memq (in-process queue, no network)");
            let _ = writeln!(t, "verdict: OK");
            return Diagnosis {
                text: t,
                verdict: Verdict::Ok,
            };
        }
        LcmUrl::Udpm(c) => (c.group, c.port, c.ttl),
    };
    let refused = ttl > 0 && !allow_ttl_above_zero;
    let _ = writeln!(t, "provider: udpm");
    let _ = writeln!(t, "group: {group}");
    let _ = writeln!(t, "port: {port}");
    let _ = writeln!(t, "ttl: {ttl}");
    let _ = writeln!(t, "lcm.allow_ttl_above_zero: {allow_ttl_above_zero}");
    let _ = writeln!(
        t,
        "ttl above zero refused: {}",
        if refused {
            "yes (hscd will not start)"
        } else if ttl > 0 {
            "no (allowed by config)"
        } else {
            "n/a (ttl is 0)"
        }
    );
    match &facts.route {
        Some(r) => {
            let _ = writeln!(
                t,
                "route: {}/{} dev {} gateway {}",
                r.destination, r.prefix_len, r.iface, r.gateway
            );
        }
        None => {
            let _ = writeln!(t, "route: none in the main table");
        }
    }
    let iface = facts.route.as_ref().map(|r| r.iface.as_str());
    let _ = writeln!(t, "interface: {}", iface.unwrap_or("none"));
    let _ = writeln!(
        t,
        "interface flags: {}",
        flag_words(facts.route_iface_flags)
    );
    match &facts.source_addr {
        Ok(a) if a.is_unspecified() => {
            let _ = writeln!(t, "source address: {a} (chosen at send time)");
        }
        Ok(a) => {
            let _ = writeln!(t, "source address: {a}");
        }
        Err(e) => {
            let _ = writeln!(t, "source address: none ({e})");
        }
    }
    let is_multicast_route = facts
        .route
        .as_ref()
        .is_some_and(|r| r.prefix_len > 0 && r.destination.is_multicast());
    let _ = writeln!(
        t,
        "multicast route: {}",
        if is_multicast_route {
            "yes"
        } else if facts.route.is_some() {
            "no (the group follows the default route)"
        } else {
            "no"
        }
    );
    let lo_multicast = facts.lo_flags.is_some_and(|f| f & IFF_MULTICAST != 0);
    let _ = writeln!(
        t,
        "lo: {}{}",
        flag_words(facts.lo_flags),
        if lo_multicast {
            ""
        } else {
            " — `ip link set lo multicast on` to allow a loopback bus"
        }
    );
    let loopback_iface = facts
        .route_iface_flags
        .is_some_and(|f| f & IFF_LOOPBACK != 0);
    let leaves = ttl > 0 && !loopback_iface;
    // With ttl 0 the kernel delivers only to this host's own sockets, whatever the interface.
    let _ = writeln!(
        t,
        "leaves this machine: {}",
        if ttl == 0 {
            "no (ttl 0: delivered to local sockets only)"
        } else if leaves {
            "YES"
        } else {
            "no (loopback interface)"
        }
    );
    let mut problems: Vec<String> = vec![];
    let verdict = if refused {
        problems.push(format!(
            "ttl={ttl} lets datagrams leave this machine; set lcm.allow_ttl_above_zero = true to allow it"
        ));
        Verdict::WouldLeaveMachine
    } else {
        let flags = facts.route_iface_flags.unwrap_or(0);
        if facts.route.is_none() || facts.source_addr.is_err() {
            problems.push(format!(
                "no route to {group}: publishing would fail (ENETUNREACH)"
            ));
        } else if flags & IFF_UP == 0 {
            problems.push(format!("interface {} is down", iface.unwrap_or("?")));
        } else if flags & IFF_MULTICAST == 0 {
            problems.push(format!(
                "interface {} has no MULTICAST flag: nothing would be delivered",
                iface.unwrap_or("?")
            ));
        }
        if problems.is_empty() {
            Verdict::Ok
        } else {
            Verdict::Unusable
        }
    };
    if leaves && !refused {
        let _ = writeln!(
            t,
            "warning: datagrams will leave through {} (allowed by lcm.allow_ttl_above_zero)",
            iface.unwrap_or("?")
        );
    }
    for p in &problems {
        let _ = writeln!(t, "problem: {p}");
    }
    let word = match verdict {
        Verdict::Ok => "OK",
        Verdict::Unusable => "UNUSABLE",
        Verdict::WouldLeaveMachine => "WOULD LEAVE THE MACHINE (refused)",
    };
    let _ = writeln!(t, "verdict: {word}");
    Diagnosis { text: t, verdict }
}

/// The whole `--doctor`: choose the URL, gather the facts for a udpm group, diagnose.
/// `config_url` / `allow_ttl_above_zero` are the `[lcm]` section with `--lcm-url` applied.
pub fn run(
    config_url: Option<&str>,
    allow_ttl_above_zero: bool,
    env_default: Option<&str>,
) -> Diagnosis {
    let (url, source) = chosen_url(config_url, env_default);
    let facts = match parse_lcm_url(&url) {
        Ok(LcmUrl::Udpm(c)) => gather(c.group, c.port),
        _ => BusFacts::unknown(),
    };
    diagnose(&url, source, allow_ttl_above_zero, &facts)
}

#[cfg(test)]
mod tests {
    use super::*;

    // `ip route add 224.0.0.0/4 dev lo` plus a default route via eth0, as x86 prints them.
    const ROUTES: &str = "Iface\tDestination\tGateway \tFlags\tRefCnt\tUse\tMetric\tMask\t\tMTU\tWindow\tIRTT\n\
eth0\t00000000\t0102A8C0\t0003\t0\t0\t0\t00000000\t0\t0\t0\n\
lo\t000000E0\t00000000\t0001\t0\t0\t0\t000000F0\t0\t0\t0\n\
eth0\t0002A8C0\t00000000\t0001\t0\t0\t0\t00FFFFFF\t0\t0\t0\n";

    fn facts(route_iface: Option<&str>, flags: u32) -> BusFacts {
        let routes = parse_proc_net_route(ROUTES);
        let route = route_iface.and_then(|i| routes.iter().find(|r| r.iface == i).cloned());
        BusFacts {
            source_addr: if route.is_some() {
                Ok(Ipv4Addr::LOCALHOST)
            } else {
                Err(SourceAddrError::Os("Network is unreachable".into()))
            },
            route,
            route_iface_flags: Some(flags),
            lo_flags: Some(0x1009),
        }
    }

    #[cfg(target_endian = "little")]
    #[test]
    fn proc_net_route_parsed_and_longest_prefix_wins() {
        let routes = parse_proc_net_route(ROUTES);
        assert_eq!(routes.len(), 3);
        let r = route_for(&routes, Ipv4Addr::new(239, 255, 76, 67)).unwrap();
        assert_eq!((r.iface.as_str(), r.prefix_len), ("lo", 4));
        assert_eq!(r.destination, Ipv4Addr::new(224, 0, 0, 0));
        let d = route_for(&routes, Ipv4Addr::new(8, 8, 8, 8)).unwrap();
        assert_eq!((d.iface.as_str(), d.prefix_len), ("eth0", 0));
        assert_eq!(d.gateway, Ipv4Addr::new(192, 168, 2, 1));
        let l = route_for(&routes, Ipv4Addr::new(192, 168, 2, 7)).unwrap();
        assert_eq!(l.prefix_len, 24);
        assert!(route_for(&routes[1..2], Ipv4Addr::new(10, 0, 0, 1)).is_none());
    }

    #[test]
    fn lo_flags_read_from_the_kernel() {
        // Every network namespace has lo, up or not; it is always LOOPBACK.
        let f = iface_flags("lo").expect("lo exists");
        assert_ne!(f & IFF_LOOPBACK, 0, "{f:x}");
        assert_eq!(iface_flags("no-such-if0"), None);
        assert_eq!(iface_flags("a-name-longer-than-ifnamsiz"), None);
    }

    #[test]
    fn ttl_zero_on_loopback_route_is_ok() {
        let d = diagnose(DEFAULT_LCM_URL, "x", false, &facts(Some("lo"), 0x1009));
        assert_eq!(d.verdict, Verdict::Ok, "{}", d.text);
        assert!(d.text.contains("interface: lo\n"), "{}", d.text);
        assert!(d.text.contains("multicast route: yes"), "{}", d.text);
        assert!(d.text.contains("ttl: 0\n"), "{}", d.text);
    }

    #[test]
    fn ttl_above_zero_refused_unless_allowed() {
        let url = "udpm://239.255.76.67:7667?ttl=1";
        let d = diagnose(url, "x", false, &facts(Some("lo"), 0x1009));
        assert_eq!(d.verdict, Verdict::WouldLeaveMachine);
        assert_eq!(d.verdict.exit_code(), 2);
        assert!(d.text.contains("ttl above zero refused: yes"), "{}", d.text);
        // Allowed, through a real interface: reported loudly but it is what the config asked.
        let d = diagnose(url, "x", true, &facts(Some("eth0"), 0x1003));
        assert_eq!(d.verdict, Verdict::Ok, "{}", d.text);
        assert!(d.text.contains("leaves this machine: YES"), "{}", d.text);
        assert!(
            d.text
                .contains("warning: datagrams will leave through eth0")
        );
    }

    #[test]
    fn no_route_or_no_multicast_is_unusable() {
        let d = diagnose(DEFAULT_LCM_URL, "x", false, &facts(None, 0));
        assert_eq!(d.verdict, Verdict::Unusable, "{}", d.text);
        assert_eq!(d.verdict.exit_code(), 1);
        let d = diagnose(DEFAULT_LCM_URL, "x", false, &facts(Some("lo"), 0x9));
        assert_eq!(d.verdict, Verdict::Unusable, "{}", d.text);
        assert!(d.text.contains("no MULTICAST"), "{}", d.text);
        let d = diagnose(DEFAULT_LCM_URL, "x", false, &facts(Some("lo"), 0x1008));
        assert!(d.text.contains("is down"), "{}", d.text);
    }

    #[test]
    fn memq_and_malformed() {
        let d = diagnose("memq://", "x", false, &BusFacts::unknown());
        assert_eq!(d.verdict, Verdict::Ok);
        let d = diagnose("udpm://10.0.0.1:1", "x", false, &BusFacts::unknown());
        assert_eq!(d.verdict, Verdict::Unusable);
    }
}
