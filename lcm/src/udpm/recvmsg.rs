//! One `recvmsg(2)` call returning the datagram's length, sender and kernel receive timestamp
//! (`SCM_TIMESTAMP`, enabled by `SO_TIMESTAMP` on the socket). std has no API for ancillary data,
//! so this is the only `unsafe` of the transport, kept to one small function.

use std::io;
use std::mem::{MaybeUninit, size_of};
use std::net::{Ipv4Addr, SocketAddr, SocketAddrV4};
use std::os::fd::RawFd;

/// What one receive produced; the bytes are in the caller's buffer.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Datagram {
    pub(crate) len: usize,
    pub(crate) source: Option<SocketAddr>,
    /// Kernel receive time, µs since the Unix epoch.
    pub(crate) kernel_utime: Option<i64>,
    /// The datagram was longer than the buffer (cannot happen with a 64 KiB buffer and IPv4).
    pub(crate) truncated: bool,
}

/// Room for one `cmsghdr` + `timeval` (32 bytes on 64-bit Linux) with slack, u64-aligned as
/// `CMSG_*` require.
type CmsgBuf = [u64; 8];

/// Receives one datagram into `buf`.
pub(crate) fn recv_datagram(fd: RawFd, buf: &mut [u8]) -> io::Result<Datagram> {
    recv_parts(fd, buf, &mut [], 0)
}

/// Looks at the next datagram without consuming it: its first `buf.len()` bytes land in `buf`,
/// and `len` is the datagram's full length (`MSG_PEEK | MSG_TRUNC`), so a receiver can read a
/// fragment header and decide where the payload goes before receiving it.
pub(crate) fn peek_datagram(fd: RawFd, buf: &mut [u8]) -> io::Result<Datagram> {
    recv_parts(fd, buf, &mut [], libc::MSG_PEEK | libc::MSG_TRUNC)
}

/// One `recvmsg` scattering the datagram over `head`, then `tail` (which the kernel writes and
/// may start uninitialised: a reassembly buffer's spare capacity). Without `MSG_TRUNC` in
/// `flags`, `len` is the bytes written: first `head` fills, then the first `len - head.len()`
/// bytes of `tail` are initialised.
pub(crate) fn recv_parts(
    fd: RawFd,
    head: &mut [u8],
    tail: &mut [MaybeUninit<u8>],
    flags: libc::c_int,
) -> io::Result<Datagram> {
    let mut addr = MaybeUninit::<libc::sockaddr_storage>::zeroed();
    let mut cmsg_buf: CmsgBuf = [0; 8];
    let mut iov = [
        libc::iovec {
            iov_base: head.as_mut_ptr().cast(),
            iov_len: head.len(),
        },
        libc::iovec {
            iov_base: tail.as_mut_ptr().cast(),
            iov_len: tail.len(),
        },
    ];
    // SAFETY: msghdr is plain old data; all-zero is a valid empty header.
    let mut msg: libc::msghdr = unsafe { std::mem::zeroed() };
    msg.msg_name = addr.as_mut_ptr().cast();
    msg.msg_namelen = size_of::<libc::sockaddr_storage>() as libc::socklen_t;
    msg.msg_iov = iov.as_mut_ptr();
    msg.msg_iovlen = if tail.is_empty() { 1 } else { 2 };
    msg.msg_control = cmsg_buf.as_mut_ptr().cast();
    msg.msg_controllen = size_of::<CmsgBuf>() as _;

    // SAFETY: every pointer in `msg` refers to a live local, `head` or `tail`, each with its true
    // length; the kernel only writes bytes (any bit pattern is a valid u8 / MaybeUninit<u8>).
    let n = unsafe { libc::recvmsg(fd, &mut msg, flags) };
    if n < 0 {
        return Err(io::Error::last_os_error());
    }
    let len = n as usize;

    let mut kernel_utime = None;
    // SAFETY: the kernel filled `msg_control`/`msg_controllen`; CMSG_FIRSTHDR/NXTHDR stay within
    // them and return null at the end. The timeval may be unaligned, hence read_unaligned.
    unsafe {
        let mut c = libc::CMSG_FIRSTHDR(&msg);
        while !c.is_null() {
            if (*c).cmsg_level == libc::SOL_SOCKET && (*c).cmsg_type == libc::SCM_TIMESTAMP {
                let tv: libc::timeval =
                    std::ptr::read_unaligned(libc::CMSG_DATA(c).cast::<libc::timeval>());
                kernel_utime = Some(tv.tv_sec * 1_000_000 + tv.tv_usec);
            }
            c = libc::CMSG_NXTHDR(&msg, c);
        }
    }

    // SAFETY: the storage was zeroed and the kernel wrote at most `msg_namelen` bytes into it.
    let addr = unsafe { addr.assume_init() };
    let source = if i32::from(addr.ss_family) == libc::AF_INET {
        // SAFETY: ss_family says the storage holds a sockaddr_in; storage is larger and aligned.
        let sin: libc::sockaddr_in =
            unsafe { std::ptr::read((&addr as *const libc::sockaddr_storage).cast()) };
        Some(SocketAddr::V4(SocketAddrV4::new(
            Ipv4Addr::from(u32::from_be(sin.sin_addr.s_addr)),
            u16::from_be(sin.sin_port),
        )))
    } else {
        None
    };

    Ok(Datagram {
        len,
        source,
        kernel_utime,
        truncated: msg.msg_flags & libc::MSG_TRUNC != 0,
    })
}
