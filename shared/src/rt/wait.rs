//! The hot path of a 1 kHz loop: the monotonic clock and the waits on absolute
//! deadlines. No allocation, no locks, no formatting; never a panic on a valid
//! descriptor.

use std::os::fd::RawFd;

const NS_PER_S: u64 = 1_000_000_000;

/// Most descriptors [`wait_any_readable_until`] waits on at once.
pub const MAX_WAIT_FDS: usize = 8;

/// `ns` as a timespec (seconds + nanoseconds).
#[inline]
fn timespec_from_ns(ns: u64) -> libc::timespec {
    libc::timespec { tv_sec: (ns / NS_PER_S) as libc::time_t, tv_nsec: (ns % NS_PER_S) as libc::c_long }
}

/// Now on `CLOCK_MONOTONIC`, ns. Hot path: a vDSO call (≈ 20–24 ns here), no system call.
#[inline]
pub fn now_ns() -> u64 {
    let mut ts = libc::timespec { tv_sec: 0, tv_nsec: 0 };
    // SAFETY: `ts` is a valid, writable timespec; CLOCK_MONOTONIC always exists on Linux, so
    // the call cannot fail and `ts` is always written.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    ts.tv_sec as u64 * NS_PER_S + ts.tv_nsec as u64
}

/// How [`sleep_until_ns`] returned.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Sleep {
    /// The deadline has passed.
    Reached,
    /// A signal handler ran first (e.g. SIGTERM, see [`crate::shutdown`]); the deadline may not
    /// have passed yet: check the termination flag, then sleep again if the loop goes on.
    Interrupted,
}

/// Sleeps until `CLOCK_MONOTONIC` reaches `deadline_ns` (absolute, ns), with
/// `clock_nanosleep(TIMER_ABSTIME)`. Returns at once if the deadline has passed.
///
/// Absolute deadlines (`next += period; sleep_until_ns(next)`) keep a periodic loop from
/// drifting: the time spent working and the wake-up latency are not added to every period, as
/// they would be with a relative sleep (8–12 % drift measured here at 1 ms). Hot path.
#[inline]
pub fn sleep_until_ns(deadline_ns: u64) -> Sleep {
    let ts = timespec_from_ns(deadline_ns);
    // SAFETY: `ts` is a valid timespec (tv_nsec < 1e9); the remaining-time pointer may be null
    // with TIMER_ABSTIME.
    let rc = unsafe { libc::clock_nanosleep(libc::CLOCK_MONOTONIC, libc::TIMER_ABSTIME, &ts, std::ptr::null_mut()) };
    // clock_nanosleep returns the error number itself (it does not set errno). Besides EINTR
    // only EINVAL (bad timespec or clock) is possible, which cannot happen with the values
    // above.
    if rc == libc::EINTR { Sleep::Interrupted } else { Sleep::Reached }
}

/// How a wait for readable descriptors returned.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Wait {
    /// At least one descriptor is readable: a `read` will not block. This includes hang-up
    /// (writer closed: `read` returns 0), error and invalid-descriptor conditions, which the
    /// next `read` reports.
    Readable,
    /// The deadline passed with nothing readable.
    Timeout,
    /// A signal handler ran first (or, rarely, the kernel was short of memory for the poll):
    /// check the termination flag, then wait again if the loop goes on.
    Interrupted,
}

/// Waits until `fd` is readable or `CLOCK_MONOTONIC` reaches `deadline_ns` (absolute, ns;
/// `None` = no deadline). A deadline already passed still polls once, with zero timeout, so a
/// readable `fd` reports [`Wait::Readable`], never [`Wait::Timeout`]. Hot path.
#[inline]
pub fn wait_readable_until(fd: RawFd, deadline_ns: Option<u64>) -> Wait {
    wait_any_readable_until(&[fd], deadline_ns).0
}

/// Waits until any of `fds` (at most [`MAX_WAIT_FDS`]) is readable or `CLOCK_MONOTONIC`
/// reaches `deadline_ns` (absolute, ns; `None` = no deadline), with `ppoll` and a timeout of
/// `deadline − now` at ns precision. Returns the outcome and a bitmask in which bit `i` is set
/// when `fds[i]` is readable (in the sense of [`Wait::Readable`]); the mask is 0 unless the
/// outcome is `Readable`. A negative descriptor is skipped (its bit stays clear).
///
/// A deadline already passed still polls once, with zero timeout. [`Wait::Timeout`] is only
/// returned at or after the deadline. Hot path: the poll set is a stack array.
///
/// # Panics
/// If `fds` holds more than [`MAX_WAIT_FDS`] descriptors (a programming error).
pub fn wait_any_readable_until(fds: &[RawFd], deadline_ns: Option<u64>) -> (Wait, u32) {
    assert!(fds.len() <= MAX_WAIT_FDS, "wait_any_readable_until: more than MAX_WAIT_FDS descriptors");
    let mut pfds = [libc::pollfd { fd: -1, events: 0, revents: 0 }; MAX_WAIT_FDS];
    for (p, &fd) in pfds.iter_mut().zip(fds) {
        *p = libc::pollfd { fd, events: libc::POLLIN, revents: 0 };
    }
    let n = fds.len();
    loop {
        let timeout = deadline_ns.map(|d| timespec_from_ns(d.saturating_sub(now_ns())));
        let timeout_ptr = match &timeout {
            Some(ts) => ts as *const libc::timespec,
            None => std::ptr::null(),
        };
        // SAFETY: `pfds[..n]` are valid pollfd entries in a live stack array of at least `n`
        // elements; `timeout_ptr` is null or points at `timeout`, which outlives the call; a null
        // sigmask keeps the thread's signal mask.
        let rc = unsafe { libc::ppoll(pfds.as_mut_ptr(), n as libc::nfds_t, timeout_ptr, std::ptr::null()) };
        if rc > 0 {
            let ready = libc::POLLIN | libc::POLLHUP | libc::POLLERR | libc::POLLNVAL;
            let mask = pfds[..n]
                .iter()
                .enumerate()
                .filter(|(_, p)| p.revents & ready != 0)
                .fold(0u32, |m, (i, _)| m | (1 << i));
            return (Wait::Readable, mask);
        }
        if rc < 0 {
            // EINTR: a signal handler ran. ENOMEM is the only other failure possible with these
            // arguments; it is transient, and the caller waits again like after a signal.
            return (Wait::Interrupted, 0);
        }
        // rc == 0: timed out. The kernel's expiry is `its now + timeout`, never before our
        // deadline; the check only guards that promise against a clock disagreement.
        match deadline_ns {
            Some(d) if now_ns() < d => continue,
            _ => return (Wait::Timeout, 0),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::os::fd::{AsRawFd, OwnedFd};
    use std::os::unix::thread::JoinHandleExt;
    use std::sync::Arc;
    use std::sync::atomic::{AtomicBool, Ordering};
    use std::time::Duration;

    const MS: u64 = 1_000_000;

    fn pipe() -> (OwnedFd, OwnedFd) {
        let (r, w) = std::io::pipe().expect("pipe");
        (r.into(), w.into())
    }

    fn write_byte(w: &OwnedFd) {
        // SAFETY: writes one byte from a live stack buffer to an open pipe.
        let n = unsafe { libc::write(w.as_raw_fd(), [1u8].as_ptr().cast(), 1) };
        assert_eq!(n, 1);
    }

    #[test]
    fn now_ns_is_monotonic() {
        let a = now_ns();
        let b = now_ns();
        assert!(b >= a);
        assert!(a > 0);
    }

    #[test]
    fn timespec_splits_seconds_and_nanoseconds() {
        let ts = timespec_from_ns(3 * NS_PER_S + 7);
        assert_eq!((ts.tv_sec, ts.tv_nsec), (3, 7));
    }

    #[test]
    fn sleep_until_returns_at_or_after_the_deadline() {
        for _ in 0..20 {
            let deadline = now_ns() + MS;
            while sleep_until_ns(deadline) == Sleep::Interrupted {}
            assert!(now_ns() >= deadline);
        }
        // A deadline in the past returns at once, as Reached.
        assert_eq!(sleep_until_ns(now_ns().saturating_sub(MS)), Sleep::Reached);
    }

    #[test]
    fn wait_times_out_at_or_after_the_deadline_when_nothing_is_written() {
        let (r, _w) = pipe();
        let deadline = now_ns() + 5 * MS;
        assert_eq!(wait_readable_until(r.as_raw_fd(), Some(deadline)), Wait::Timeout);
        assert!(now_ns() >= deadline);
        // Past deadline, nothing written: a zero-timeout poll, Timeout.
        assert_eq!(wait_readable_until(r.as_raw_fd(), Some(0)), Wait::Timeout);
    }

    #[test]
    fn wait_reports_readable_when_written_even_with_a_past_deadline() {
        let (r, w) = pipe();
        write_byte(&w);
        assert_eq!(wait_readable_until(r.as_raw_fd(), Some(now_ns() + 1000 * MS)), Wait::Readable);
        assert_eq!(wait_readable_until(r.as_raw_fd(), Some(now_ns().saturating_sub(MS))), Wait::Readable);
        assert_eq!(wait_readable_until(r.as_raw_fd(), Some(0)), Wait::Readable);
        assert_eq!(wait_readable_until(r.as_raw_fd(), None), Wait::Readable);
    }

    #[test]
    fn wait_wakes_when_another_thread_writes() {
        let (r, w) = pipe();
        let writer = std::thread::spawn(move || {
            std::thread::sleep(Duration::from_millis(20));
            write_byte(&w);
            w
        });
        let outcome = loop {
            match wait_readable_until(r.as_raw_fd(), Some(now_ns() + 10_000 * MS)) {
                Wait::Interrupted => continue,
                other => break other,
            }
        };
        assert_eq!(outcome, Wait::Readable);
        drop(writer.join().unwrap());
    }

    #[test]
    fn hang_up_counts_as_readable() {
        let (r, w) = pipe();
        drop(w);
        assert_eq!(wait_readable_until(r.as_raw_fd(), None), Wait::Readable);
    }

    #[test]
    fn wait_any_reports_which_descriptors_are_readable() {
        let pipes: Vec<_> = (0..MAX_WAIT_FDS).map(|_| pipe()).collect();
        let fds: Vec<RawFd> = pipes.iter().map(|(r, _)| r.as_raw_fd()).collect();
        assert_eq!(wait_any_readable_until(&fds, Some(now_ns() + MS)), (Wait::Timeout, 0));
        write_byte(&pipes[1].1);
        write_byte(&pipes[7].1);
        assert_eq!(wait_any_readable_until(&fds, Some(0)), (Wait::Readable, 0b1000_0010));
        // A negative descriptor is skipped.
        let with_gap = [-1, fds[1]];
        assert_eq!(wait_any_readable_until(&with_gap, None), (Wait::Readable, 0b10));
        // No descriptor at all: a plain timed wait.
        let deadline = now_ns() + MS;
        assert_eq!(wait_any_readable_until(&[], Some(deadline)), (Wait::Timeout, 0));
        assert!(now_ns() >= deadline);
    }

    #[test]
    #[should_panic(expected = "MAX_WAIT_FDS")]
    fn wait_any_refuses_more_than_eight_descriptors() {
        let _ = wait_any_readable_until(&[0; MAX_WAIT_FDS + 1], Some(0));
    }

    extern "C" fn ignore_usr1(_: libc::c_int) {}

    #[test]
    fn wait_returns_interrupted_when_a_signal_handler_runs() {
        // A SIGUSR1 handler without SA_RESTART, the previous disposition saved and restored.
        // SAFETY: all-zero is a valid sigaction to fill in.
        let mut action: libc::sigaction = unsafe { std::mem::zeroed() };
        action.sa_sigaction = ignore_usr1 as extern "C" fn(libc::c_int) as libc::sighandler_t;
        action.sa_flags = 0;
        // SAFETY: all-zero is a valid sigaction for the kernel to write the old one into.
        let mut previous: libc::sigaction = unsafe { std::mem::zeroed() };
        // SAFETY: both pointers point at live sigaction values; the handler does nothing, which
        // is async-signal-safe.
        let rc = unsafe {
            libc::sigemptyset(&mut action.sa_mask);
            libc::sigaction(libc::SIGUSR1, &action, &mut previous)
        };
        assert_eq!(rc, 0);

        let (r, w) = pipe();
        let done = Arc::new(AtomicBool::new(false));
        let waiter = {
            let done = done.clone();
            let fd = r.as_raw_fd();
            std::thread::spawn(move || {
                let outcome = wait_readable_until(fd, Some(now_ns() + 30_000 * MS));
                done.store(true, Ordering::Release);
                outcome
            })
        };
        // The signal can land before the waiter enters ppoll (then the handler runs and ppoll
        // blocks): keep signalling until it is out. After 10 s, unblock it by writing, so a
        // broken implementation fails instead of hanging.
        let give_up = now_ns() + 10_000 * MS;
        while !done.load(Ordering::Acquire) {
            if now_ns() > give_up {
                write_byte(&w);
                break;
            }
            // SAFETY: the thread has not been joined, so its pthread_t is valid.
            unsafe { libc::pthread_kill(waiter.as_pthread_t(), libc::SIGUSR1) };
            std::thread::sleep(Duration::from_millis(10));
        }
        let outcome = waiter.join().unwrap();
        // SAFETY: restores the disposition saved above.
        unsafe { libc::sigaction(libc::SIGUSR1, &previous, std::ptr::null_mut()) };
        assert_eq!(outcome, Wait::Interrupted);
    }
}
