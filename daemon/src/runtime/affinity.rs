//! `--rt-cpu N`: the loop thread alone on CPU N, every other hscd thread (bus inputs, publisher,
//! the hardware bridge's IO thread, the main thread) on the remaining CPUs of the process's
//! allowed set. On a machine where the bus side is busy (an input flood decoding on one core)
//! this keeps it from delaying the loop's wake-ups on the loop's core — the usual way to run a
//! 1 kHz haptic loop next to other work (best with that CPU also kept free of other processes:
//! `isolcpus`, or `taskset` for them). Threads inherit the affinity of the thread that spawns
//! them, so [`keep_off`] runs first in the daemon and the loop thread pins itself with
//! [`pin_current_thread`].

use std::io;

/// The CPUs the calling thread may run on, ascending.
pub fn allowed_cpus() -> io::Result<Vec<usize>> {
    // SAFETY: cpu_set_t is plain data; zeroed is the empty set.
    let mut set: libc::cpu_set_t = unsafe { std::mem::zeroed() };
    // SAFETY: sched_getaffinity writes at most size_of::<cpu_set_t>() bytes into `set`.
    let r = unsafe { libc::sched_getaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &mut set) };
    if r != 0 {
        return Err(io::Error::last_os_error());
    }
    let max = 8 * std::mem::size_of::<libc::cpu_set_t>();
    // SAFETY: CPU_ISSET reads the set for an index below its capacity.
    Ok((0..max)
        .filter(|&c| unsafe { libc::CPU_ISSET(c, &set) })
        .collect())
}

/// Restricts the calling thread to `cpus`.
pub fn pin_current_thread(cpus: &[usize]) -> io::Result<()> {
    // SAFETY: as above.
    let mut set: libc::cpu_set_t = unsafe { std::mem::zeroed() };
    for &c in cpus {
        // SAFETY: CPU_SET writes the bit for an index the caller took from allowed_cpus.
        unsafe { libc::CPU_SET(c, &mut set) };
    }
    // SAFETY: sched_setaffinity reads size_of::<cpu_set_t>() bytes from `set`.
    let r = unsafe { libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set) };
    if r == 0 {
        Ok(())
    } else {
        Err(io::Error::last_os_error())
    }
}

/// Why `--rt-cpu` cannot be honoured. The texts are what `hscd` prints; an OS error is part
/// of the text, not a `source`, so a chain printer does not repeat it.
#[derive(Debug, thiserror::Error)]
pub enum AffinityError {
    /// `cpu` is not in the process's allowed set.
    #[error("--rt-cpu {cpu}: not a CPU this process may use (allowed: {allowed:?})")]
    NotAllowed {
        /// The CPU asked for.
        cpu: usize,
        /// The CPUs the process may use.
        allowed: Vec<usize>,
    },
    /// `cpu` is the only allowed CPU: nothing left for the bus threads.
    #[error(
        "--rt-cpu {cpu}: it is the only CPU this process may use; the bus threads need \
         another one"
    )]
    OnlyCpu {
        /// The CPU asked for.
        cpu: usize,
    },
    /// `sched_getaffinity` failed.
    #[error("reading the CPU affinity: {0}")]
    Read(io::Error),
    /// `sched_setaffinity` failed.
    #[error("--rt-cpu {cpu}: setting the affinity: {err}")]
    Set {
        /// The CPU asked for.
        cpu: usize,
        /// The OS error.
        err: io::Error,
    },
}

/// The CPUs other than `cpu` of `allowed`, if `cpu` is allowed and at least one other is.
pub fn others(allowed: &[usize], cpu: usize) -> Result<Vec<usize>, AffinityError> {
    if !allowed.contains(&cpu) {
        return Err(AffinityError::NotAllowed {
            cpu,
            allowed: allowed.to_vec(),
        });
    }
    let rest: Vec<usize> = allowed.iter().copied().filter(|&c| c != cpu).collect();
    if rest.is_empty() {
        return Err(AffinityError::OnlyCpu { cpu });
    }
    Ok(rest)
}

/// Moves the calling thread (and so every thread it spawns from now on) off `cpu`, after
/// checking that `cpu` may host the loop.
pub fn keep_off(cpu: usize) -> Result<(), AffinityError> {
    let allowed = allowed_cpus().map_err(AffinityError::Read)?;
    let rest = others(&allowed, cpu)?;
    pin_current_thread(&rest).map_err(|err| AffinityError::Set { cpu, err })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn others_refuses_a_cpu_not_allowed_or_alone() {
        assert_eq!(others(&[0, 1, 3], 1).ok(), Some(vec![0, 3]));
        let text = |r: Result<Vec<usize>, AffinityError>| r.err().map(|e| e.to_string());
        assert_eq!(
            text(others(&[0, 1], 5)).as_deref(),
            Some("--rt-cpu 5: not a CPU this process may use (allowed: [0, 1])")
        );
        assert_eq!(
            text(others(&[2], 2)).as_deref(),
            Some(
                "--rt-cpu 2: it is the only CPU this process may use; the bus threads need \
                 another one"
            )
        );
    }

    #[test]
    fn a_thread_pins_itself_and_reads_it_back() {
        let allowed = allowed_cpus().unwrap_or_default();
        assert!(!allowed.is_empty());
        let last = allowed[allowed.len() - 1];
        // On a scratch thread: the test harness keeps its affinity.
        let seen = std::thread::spawn(move || {
            pin_current_thread(&[last]).map(|()| allowed_cpus().unwrap_or_default())
        })
        .join()
        .unwrap_or_else(|_| panic!("pinning thread panicked"));
        assert_eq!(seen.ok(), Some(vec![last]));
    }
}
