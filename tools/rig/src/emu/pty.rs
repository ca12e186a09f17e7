//! The pseudo-terminal the emulator plays the device on: master side non-blocking, slave side
//! in raw mode (no echo, no line discipline) before the host opens it, and an optional stable
//! symlink to the slave (like /dev/serial/by-id) so a host can reopen it by name after an
//! emulated unplug, when the new pty has a new number.

use std::ffi::CStr;
use std::io;
use std::os::fd::{AsRawFd, FromRawFd, OwnedFd};
use std::path::{Path, PathBuf};

/// One pseudo-terminal pair; dropping it closes both sides (the host sees a hang-up, as on an
/// unplug).
#[derive(Debug)]
pub struct Pty {
    /// The device side: the emulator reads and writes frames here.
    pub master: OwnedFd,
    /// Kept open so the master never reads EIO while no host is attached.
    _slave: OwnedFd,
    /// The host side's path (/dev/pts/N), what the host driver opens.
    pub slave_path: PathBuf,
}

fn check(r: libc::c_int) -> io::Result<libc::c_int> {
    if r < 0 {
        Err(io::Error::last_os_error())
    } else {
        Ok(r)
    }
}

impl Pty {
    /// A new pair: master non-blocking, slave raw.
    pub fn open() -> io::Result<Self> {
        let (mut m, mut s) = (-1, -1);
        // SAFETY: openpty writes two descriptors; name, termios and winsize may be null.
        check(unsafe {
            libc::openpty(
                &mut m,
                &mut s,
                std::ptr::null_mut(),
                std::ptr::null(),
                std::ptr::null(),
            )
        })?;
        // SAFETY: both descriptors were just created and are owned by nobody else.
        let (master, slave) = unsafe { (OwnedFd::from_raw_fd(m), OwnedFd::from_raw_fd(s)) };
        // SAFETY: termios is plain data; tcgetattr fills it for a valid descriptor.
        let mut t: libc::termios = unsafe { std::mem::zeroed() };
        check(unsafe { libc::tcgetattr(slave.as_raw_fd(), &mut t) })?;
        // SAFETY: cfmakeraw edits the struct we own.
        unsafe { libc::cfmakeraw(&mut t) };
        check(unsafe { libc::tcsetattr(slave.as_raw_fd(), libc::TCSANOW, &t) })?;
        // SAFETY: fcntl on a descriptor we own.
        let fl = check(unsafe { libc::fcntl(master.as_raw_fd(), libc::F_GETFL) })?;
        check(unsafe { libc::fcntl(master.as_raw_fd(), libc::F_SETFL, fl | libc::O_NONBLOCK) })?;
        let mut name = [0 as libc::c_char; 128];
        // SAFETY: ttyname_r writes a NUL-terminated name into our buffer of the given size.
        let r = unsafe { libc::ttyname_r(slave.as_raw_fd(), name.as_mut_ptr(), name.len()) };
        if r != 0 {
            return Err(io::Error::from_raw_os_error(r));
        }
        // SAFETY: ttyname_r succeeded, so the buffer holds a NUL-terminated string.
        let path = unsafe { CStr::from_ptr(name.as_ptr()) }
            .to_string_lossy()
            .into_owned();
        Ok(Self {
            master,
            _slave: slave,
            slave_path: PathBuf::from(path),
        })
    }

    /// Reads what is available (non-blocking): Ok(0) when nothing is there.
    pub fn read(&self, buf: &mut [u8]) -> io::Result<usize> {
        // SAFETY: reading into a live buffer of the given length from a descriptor we own.
        let n = unsafe { libc::read(self.master.as_raw_fd(), buf.as_mut_ptr().cast(), buf.len()) };
        if n < 0 {
            let e = io::Error::last_os_error();
            return match e.kind() {
                io::ErrorKind::WouldBlock | io::ErrorKind::Interrupted => Ok(0),
                _ => Err(e),
            };
        }
        Ok(n as usize)
    }

    /// Writes a frame; bytes the pty cannot take now (host not reading) are dropped, as a UART
    /// with nobody listening would. Returns whether all of it went out.
    pub fn write(&self, bytes: &[u8]) -> bool {
        // SAFETY: writing from a live buffer of the given length to a descriptor we own.
        let n = unsafe { libc::write(self.master.as_raw_fd(), bytes.as_ptr().cast(), bytes.len()) };
        n == bytes.len() as isize
    }
}

/// Points `link` at `target` (replacing an old link atomically).
pub fn relink(link: &Path, target: &Path) -> io::Result<()> {
    let tmp = link.with_extension("tmp-link");
    let _ = std::fs::remove_file(&tmp);
    std::os::unix::fs::symlink(target, &tmp)?;
    std::fs::rename(&tmp, link)
}
