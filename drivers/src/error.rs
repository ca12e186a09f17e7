//! Driver errors: each device has its own error type, and every one of them can say what kind
//! of failure it is, so the daemon's fault logic never has to know the device.

/// What went wrong, device-independently.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum ErrorKind {
    /// The device did not answer in time (for example an encoder dropout).
    Timeout,
    /// The device or its link is gone.
    Disconnected,
    /// A reading or a command is outside the device's valid range (also non-finite commands).
    OutOfRange,
    /// The device reports an internal fault (for example a motor amplifier trip).
    Fault,
    /// Anything else.
    Other,
}

impl core::fmt::Display for ErrorKind {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(match self {
            ErrorKind::Timeout => "timeout",
            ErrorKind::Disconnected => "disconnected",
            ErrorKind::OutOfRange => "out of range",
            ErrorKind::Fault => "device fault",
            ErrorKind::Other => "other error",
        })
    }
}

/// A driver error. `Send + Sync + 'static` so it can cross to the daemon's bus side and into
/// `anyhow`.
pub trait Error: std::error::Error + Send + Sync + 'static {
    /// What kind of failure this is, for the daemon's fault logic.
    fn kind(&self) -> ErrorKind;
}

/// The error type a device uses (embedded-hal's `ErrorType` pattern: one associated type shared
/// by the device traits a type implements).
pub trait ErrorType {
    /// The device's error type.
    type Error: Error;
}

impl<T: ErrorType + ?Sized> ErrorType for &mut T {
    type Error = T::Error;
}
