//! Creating the two udpm sockets with the options liblcm uses on Linux (spec section 1.1).

use std::io;
use std::net::{Ipv4Addr, SocketAddrV4, UdpSocket};
use std::os::fd::AsRawFd;
use std::time::Duration;

use socket2::{Domain, Protocol, Socket, Type};

use crate::handle::Error;
use crate::url::UdpmConfig;

/// `SO_RCVBUF` requested when the URL has no `recv_buf_size`. liblcm leaves the kernel default
/// (~208 KiB), which overflows as soon as one 1 MiB message (16 full fragments) arrives faster
/// than the thread drains it; we target throughput, so ask for much more.
pub(crate) const DEFAULT_RECV_BUF_BYTES: usize = 8 << 20;

/// How long one blocking `recvmsg` waits before the thread rechecks its stop flag; bounds how
/// long a dropped handle's thread and socket linger.
pub(crate) const RECV_POLL: Duration = Duration::from_millis(50);

fn udp_socket() -> io::Result<Socket> {
    Socket::new(Domain::IPV4, Type::DGRAM, Some(Protocol::UDP))
}

/// The send socket: `IP_MULTICAST_TTL=ttl`, `IP_MULTICAST_LOOP=1`, joined to the group as liblcm
/// does, never connected (datagrams go out with `send_to`).
pub(crate) fn send_socket(cfg: &UdpmConfig) -> Result<UdpSocket, Error> {
    let s = udp_socket().map_err(Error::io("creating the send socket"))?;
    s.set_multicast_ttl_v4(u32::from(cfg.ttl))
        .map_err(Error::io(format!("setting IP_MULTICAST_TTL={}", cfg.ttl)))?;
    s.set_multicast_loop_v4(true)
        .map_err(Error::io("setting IP_MULTICAST_LOOP"))?;
    s.join_multicast_v4(&cfg.group, &Ipv4Addr::UNSPECIFIED)
        .map_err(Error::io(format!(
            "joining {} on the send socket (is there a multicast route?)",
            cfg.group
        )))?;
    Ok(s.into())
}

/// The receive socket: `SO_REUSEADDR` (liblcm on Linux sets only that, and it is enough for
/// several liblcm, Java and Rust processes to share a multicast port; adding `SO_REUSEPORT`
/// would buy nothing here), a large `SO_RCVBUF`, `SO_TIMESTAMP`, bound to group:port as liblcm
/// binds on Linux (so unicast traffic to the port is not received), joined with INADDR_ANY.
///
/// Returns the socket and the receive buffer the kernel actually granted.
pub(crate) fn recv_socket(cfg: &UdpmConfig) -> Result<(UdpSocket, usize), Error> {
    let s = udp_socket().map_err(Error::io("creating the receive socket"))?;
    s.set_reuse_address(true)
        .map_err(Error::io("setting SO_REUSEADDR"))?;
    let want = cfg.recv_buf_size.unwrap_or(DEFAULT_RECV_BUF_BYTES);
    set_recv_buffer(&s, want).map_err(Error::io(format!("setting SO_RCVBUF={want}")))?;
    set_bool_opt(&s, libc::SOL_SOCKET, libc::SO_TIMESTAMP)
        .map_err(Error::io("setting SO_TIMESTAMP"))?;
    let addr = SocketAddrV4::new(cfg.group, cfg.port);
    s.bind(&addr.into())
        .map_err(Error::io(format!("binding the receive socket to {addr}")))?;
    s.join_multicast_v4(&cfg.group, &Ipv4Addr::UNSPECIFIED)
        .map_err(Error::io(format!(
            "joining {} on the receive socket",
            cfg.group
        )))?;
    s.set_read_timeout(Some(RECV_POLL))
        .map_err(Error::io("setting SO_RCVTIMEO"))?;
    let granted = s.recv_buffer_size().unwrap_or(0);
    Ok((s.into(), granted))
}

/// `SO_RCVBUFFORCE` when privileged (it may exceed `net.core.rmem_max`), plain `SO_RCVBUF`
/// otherwise, which the kernel silently caps at `rmem_max`.
fn set_recv_buffer(s: &Socket, bytes: usize) -> io::Result<()> {
    let v = libc::c_int::try_from(bytes).unwrap_or(libc::c_int::MAX);
    if set_int_opt(s, libc::SOL_SOCKET, libc::SO_RCVBUFFORCE, v).is_ok() {
        return Ok(());
    }
    s.set_recv_buffer_size(bytes)
}

fn set_bool_opt(s: &Socket, level: libc::c_int, name: libc::c_int) -> io::Result<()> {
    set_int_opt(s, level, name, 1)
}

fn set_int_opt(
    s: &Socket,
    level: libc::c_int,
    name: libc::c_int,
    v: libc::c_int,
) -> io::Result<()> {
    // SAFETY: the fd is a live socket owned by `s`; the option value is a c_int on the stack and
    // its exact size is passed.
    let rc = unsafe {
        libc::setsockopt(
            s.as_raw_fd(),
            level,
            name,
            (&v as *const libc::c_int).cast(),
            std::mem::size_of::<libc::c_int>() as libc::socklen_t,
        )
    };
    if rc == 0 {
        Ok(())
    } else {
        Err(io::Error::last_os_error())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn get_int_opt(fd: std::os::fd::RawFd, level: libc::c_int, name: libc::c_int) -> libc::c_int {
        let mut v: libc::c_int = 0;
        let mut len = std::mem::size_of::<libc::c_int>() as libc::socklen_t;
        // SAFETY: valid fd, out-pointers to locals of the size passed.
        let rc = unsafe {
            libc::getsockopt(
                fd,
                level,
                name,
                (&mut v as *mut libc::c_int).cast(),
                &mut len,
            )
        };
        assert_eq!(rc, 0, "getsockopt: {}", io::Error::last_os_error());
        v
    }

    /// Opens sockets on a multicast group, so only inside the test network namespace.
    fn require_netns() {
        assert_eq!(
            std::env::var("HSC_NETNS").as_deref(),
            Ok("1"),
            "opens multicast sockets: run inside `unshare -n` with HSC_NETNS=1 (see scripts/test)"
        );
    }

    #[test]
    fn sockets_get_liblcm_options() {
        require_netns();
        let cfg = UdpmConfig {
            port: 17_690,
            ttl: 3, // only read back, never used to send
            recv_buf_size: Some(1 << 20),
            ..UdpmConfig::default()
        };
        let tx = send_socket(&cfg).unwrap();
        assert_eq!(tx.multicast_ttl_v4().unwrap(), 3);
        assert!(tx.multicast_loop_v4().unwrap());
        assert!(
            tx.peer_addr().is_err(),
            "the send socket must not be connected"
        );

        let (rx, granted) = recv_socket(&cfg).unwrap();
        let fd = rx.as_raw_fd();
        assert_eq!(get_int_opt(fd, libc::SOL_SOCKET, libc::SO_REUSEADDR), 1);
        assert_eq!(get_int_opt(fd, libc::SOL_SOCKET, libc::SO_TIMESTAMP), 1);
        assert_eq!(get_int_opt(fd, libc::SOL_SOCKET, libc::SO_REUSEPORT), 0);
        assert!(granted >= 1 << 20, "SO_RCVBUF {granted}");
        assert_eq!(
            rx.local_addr().unwrap(),
            std::net::SocketAddr::from((cfg.group, cfg.port)),
            "bound to group:port as liblcm on Linux"
        );
        // The kernel rounds the timeout up to whole jiffies.
        let t = rx.read_timeout().unwrap().unwrap();
        assert!(
            t >= RECV_POLL && t < RECV_POLL + Duration::from_millis(20),
            "{t:?}"
        );
        // A second receive socket on the same port must coexist (other processes, liblcm, Java).
        let (_rx2, _) = recv_socket(&cfg).unwrap();
    }
}
