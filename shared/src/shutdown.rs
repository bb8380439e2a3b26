//! SIGINT/SIGTERM handling for every process of the pipeline: the one place that handles them.
//!
//! The processes build their iceoryx2 nodes with `SignalHandlingMode::Disabled`, so nothing
//! else captures these signals. [`install`] puts in a handler that only stores the signal number
//! and sets a sticky flag (two atomic stores: async-signal-safe); the loop polls
//! [`termination_requested`] once per cycle and shuts down cleanly (exit 0).
//!
//! The handler is installed **without `SA_RESTART`**, so a blocking `read`/`write` in the thread
//! that receives the signal fails with `EINTR` instead of resuming. `clock_nanosleep`, `ppoll`,
//! `epoll_wait` and friends return `EINTR` after any handler regardless of that flag (signal(7)),
//! which is what makes [`crate::rt::sleep_until_ns`] and [`crate::rt::wait_readable_until`]
//! return `Interrupted` promptly. (`signal-hook`'s registry always sets `SA_RESTART`, hence
//! plain `sigaction` here.)
//!
//! A signal sent to the process is delivered to *one* thread that does not block it. For the
//! loop thread to be the one woken, run the loop on the main thread or call
//! [`block_in_current_thread`] on every other thread (threads inherit the mask of their
//! creator, so calling it in a helper thread before it spawns more is enough). Otherwise the
//! loop sees the flag at its next wake-up: one period later for a periodic loop, never for a
//! wait without deadline.

use std::io;
use std::sync::atomic::{AtomicBool, AtomicI32, Ordering};

/// Set by the handler or [`request_termination`]; never cleared.
static TERMINATION: AtomicBool = AtomicBool::new(false);
/// The first signal received (0 = none).
static SIGNAL: AtomicI32 = AtomicI32::new(0);
/// [`install`] has succeeded once.
static INSTALLED: AtomicBool = AtomicBool::new(false);

/// The signals [`install`] handles.
const HANDLED: [libc::c_int; 2] = [libc::SIGINT, libc::SIGTERM];

extern "C" fn on_signal(sig: libc::c_int) {
    // Only lock-free atomics: async-signal-safe, and errno is left untouched.
    let _ = SIGNAL.compare_exchange(0, sig, Ordering::AcqRel, Ordering::Acquire);
    TERMINATION.store(true, Ordering::Release);
}

/// Installs the SIGINT and SIGTERM handler (no `SA_RESTART`). Idempotent: later calls after a
/// success do nothing.
///
/// # Errors
/// The `sigaction` error, if the kernel refuses (it does not for these two signals).
pub fn install() -> io::Result<()> {
    if INSTALLED.load(Ordering::Acquire) {
        return Ok(());
    }
    // Two racing first calls install the same handler twice, which is harmless.
    for sig in HANDLED {
        // SAFETY: all-zero is a valid sigaction to fill in (no flags, empty mask set below).
        let mut action: libc::sigaction = unsafe { std::mem::zeroed() };
        action.sa_sigaction = on_signal as extern "C" fn(libc::c_int) as libc::sighandler_t;
        action.sa_flags = 0; // no SA_RESTART, no SA_SIGINFO (one-argument handler)
        // SAFETY: `action` is a live sigaction; the handler only does atomic stores, which are
        // async-signal-safe; a null old-action pointer is allowed.
        let rc = unsafe {
            libc::sigemptyset(&mut action.sa_mask);
            libc::sigaction(sig, &action, std::ptr::null_mut())
        };
        if rc != 0 {
            return Err(io::Error::last_os_error());
        }
    }
    INSTALLED.store(true, Ordering::Release);
    Ok(())
}

/// True once SIGINT or SIGTERM arrived (after [`install`]) or [`request_termination`] was
/// called; stays true. Hot path: one atomic load.
#[inline]
pub fn termination_requested() -> bool {
    TERMINATION.load(Ordering::Acquire)
}

/// The first signal number received (`libc::SIGINT` = 2 or `libc::SIGTERM` = 15), if any.
/// `None` after a mere [`request_termination`].
pub fn which() -> Option<i32> {
    match SIGNAL.load(Ordering::Acquire) {
        0 => None,
        sig => Some(sig),
    }
}

/// Sets the termination flag as a signal would, without a signal number: for tests and for
/// internal fatal paths that want the loop's orderly shutdown.
pub fn request_termination() {
    TERMINATION.store(true, Ordering::Release);
}

/// Blocks SIGINT and SIGTERM in the calling thread (and in the threads it creates later), so
/// that the process's signals go to a thread that waits for them, the loop thread.
///
/// # Errors
/// The `pthread_sigmask` error (none is possible with these arguments).
pub fn block_in_current_thread() -> io::Result<()> {
    // SAFETY: all-zero is a valid sigset_t to initialise with sigemptyset.
    let mut set: libc::sigset_t = unsafe { std::mem::zeroed() };
    // SAFETY: `set` is a live sigset_t; the two signal numbers are valid; a null old-mask
    // pointer is allowed.
    let rc = unsafe {
        libc::sigemptyset(&mut set);
        for sig in HANDLED {
            libc::sigaddset(&mut set, sig);
        }
        libc::pthread_sigmask(libc::SIG_BLOCK, &set, std::ptr::null_mut())
    };
    // pthread_sigmask returns the error number itself.
    if rc == 0 { Ok(()) } else { Err(io::Error::from_raw_os_error(rc)) }
}
