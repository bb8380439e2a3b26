//! The second transport of the benchmark: the pipeline's samples as Unix-domain datagrams,
//! what a socket middleware does.
//!
//! Every receiving port binds one `SOCK_DGRAM` socket in the abstract namespace (no file
//! to clean up: the name disappears with the socket) under `exo-bench/<prefix>/<port>`;
//! senders `sendto` the same `#[repr(C)]` payloads the iceoryx2 services carry, as their
//! bytes, one datagram per sample and receiver (a socket middleware copies once per
//! subscriber, as here). Sends never block (`MSG_DONTWAIT`): a receiver whose queue is
//! full loses the new sample, the writer goes on — latest-value semantics as far as a
//! socket allows (iceoryx2's safe overflow drops the oldest instead). Receivers drain the
//! queue and keep the newest, like a subscriber with a buffer of 1.
//!
//! Hot-path calls ([`Dgram::send`], [`Dgram::recv`], [`Dgram::latest`]) do not allocate.

use exo_shared::ipc::IpcError;
use exo_shared::rt::{self, Wait};
use exo_shared::transport::{Receiver, Sender};
use exo_shared::wire::{JointState, TorqueCommand, TorqueEstimate};
use std::io;
use std::mem::MaybeUninit;
use std::os::fd::{AsRawFd, FromRawFd, OwnedFd, RawFd};

/// A payload that may travel as raw bytes.
///
/// # Safety
/// The type must be `#[repr(C)]` and `Copy`, without pointers, and every bit pattern of
/// its size must be a valid value (plain integers and floats only: no `bool`, no enum, no
/// reference), so that bytes received from another process can be read as one.
pub unsafe trait Pod: Copy + 'static {}

// SAFETY: #[repr(C)] structs of u64, u32 and f64 fields only (shared/src/wire/): every bit
// pattern is a valid value.
unsafe impl Pod for JointState {}
// SAFETY: as above.
unsafe impl Pod for TorqueEstimate {}
// SAFETY: as above.
unsafe impl Pod for TorqueCommand {}

/// An abstract-namespace Unix socket address.
#[derive(Clone, Copy)]
pub struct Addr {
    sa: libc::sockaddr_un,
    len: libc::socklen_t,
}

impl std::fmt::Debug for Addr {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Addr").field("len", &self.len).finish_non_exhaustive()
    }
}

impl Addr {
    /// The abstract address `\0exo-bench/<prefix>/<port>`.
    pub fn new(prefix: &str, port: &str) -> io::Result<Self> {
        let name = format!("exo-bench/{prefix}/{port}");
        // SAFETY: sockaddr_un is plain data for which all-zero is valid.
        let mut sa: libc::sockaddr_un = unsafe { std::mem::zeroed() };
        sa.sun_family = libc::AF_UNIX as libc::sa_family_t;
        // sun_path[0] stays 0: the abstract namespace; the name follows, not terminated.
        if name.len() + 1 > sa.sun_path.len() {
            return Err(io::Error::new(io::ErrorKind::InvalidInput, format!("socket name too long: {name}")));
        }
        for (dst, &b) in sa.sun_path[1..].iter_mut().zip(name.as_bytes()) {
            *dst = b as libc::c_char;
        }
        let len = (std::mem::offset_of!(libc::sockaddr_un, sun_path) + 1 + name.len()) as libc::socklen_t;
        Ok(Self { sa, len })
    }
}

/// A non-blocking Unix datagram socket.
#[derive(Debug)]
pub struct Dgram {
    fd: OwnedFd,
}

fn socket() -> io::Result<OwnedFd> {
    // SAFETY: plain socket(2) call; the descriptor is owned by the OwnedFd below.
    let fd = unsafe { libc::socket(libc::AF_UNIX, libc::SOCK_DGRAM | libc::SOCK_CLOEXEC | libc::SOCK_NONBLOCK, 0) };
    if fd < 0 {
        return Err(io::Error::last_os_error());
    }
    // SAFETY: `fd` is a fresh descriptor that nothing else owns.
    Ok(unsafe { OwnedFd::from_raw_fd(fd) })
}

impl Dgram {
    /// A socket bound to `addr` (a receiving port).
    pub fn bind(addr: &Addr) -> io::Result<Self> {
        let fd = socket()?;
        // SAFETY: `addr.sa` is a valid sockaddr_un of `addr.len` meaningful bytes.
        let rc = unsafe { libc::bind(fd.as_raw_fd(), (&raw const addr.sa).cast(), addr.len) };
        if rc != 0 {
            return Err(io::Error::last_os_error());
        }
        Ok(Self { fd })
    }

    /// An unbound socket (a sending port).
    pub fn unbound() -> io::Result<Self> {
        Ok(Self { fd: socket()? })
    }

    /// The descriptor: readable when a datagram is queued.
    pub fn fd(&self) -> RawFd {
        self.fd.as_raw_fd()
    }

    /// Sends `v` as one datagram to `to` without blocking. False when it was not queued
    /// (no receiver bound yet, or its queue is full).
    #[inline]
    pub fn send<T: Pod>(&self, to: &Addr, v: &T) -> bool {
        // SAFETY: `v` is a live T of size_of::<T>() bytes, only read by the kernel (the bytes,
        // padding included, are copied as they are); `to.sa` is a valid address of `to.len`
        // bytes.
        let n = unsafe {
            libc::sendto(
                self.fd.as_raw_fd(),
                (v as *const T).cast(),
                size_of::<T>(),
                libc::MSG_DONTWAIT | libc::MSG_NOSIGNAL,
                (&raw const to.sa).cast(),
                to.len,
            )
        };
        n == size_of::<T>() as isize
    }

    /// One queued datagram of exactly `size_of::<T>()` bytes, without blocking; `None` when
    /// the queue is empty. Datagrams of another size are dropped.
    #[inline]
    pub fn recv<T: Pod>(&self) -> Option<T> {
        loop {
            let mut buf = MaybeUninit::<T>::uninit();
            // SAFETY: `buf` is writable for size_of::<T>() bytes; a longer datagram is
            // truncated by the kernel, and MSG_TRUNC makes recv return its real length, so
            // it is refused below.
            let n = unsafe {
                libc::recv(
                    self.fd.as_raw_fd(),
                    buf.as_mut_ptr().cast(),
                    size_of::<T>(),
                    libc::MSG_DONTWAIT | libc::MSG_TRUNC,
                )
            };
            if n < 0 {
                let e = io::Error::last_os_error();
                if e.kind() == io::ErrorKind::Interrupted {
                    continue;
                }
                return None;
            }
            if n as usize == size_of::<T>() {
                // SAFETY: all size_of::<T>() bytes were written by recv, and every bit
                // pattern is a valid T (`Pod`).
                return Some(unsafe { buf.assume_init() });
            }
        }
    }

    /// The newest queued datagram, consuming every queued one.
    #[inline]
    pub fn latest<T: Pod>(&self) -> Option<T> {
        let mut last = None;
        while let Some(v) = self.recv::<T>() {
            last = Some(v);
        }
        last
    }
}

/// A receiving port is a bound socket ([`exo_shared::transport`]): its queue is the
/// wake-up, so `latest`, `poll` and `drain` all consume it.
impl<T: Pod> Receiver<T> for Dgram {
    #[inline]
    fn wait(&self, until_ns: u64) -> Wait {
        rt::wait_readable_until(self.fd(), Some(until_ns))
    }

    #[inline]
    fn latest(&self) -> Result<Option<T>, IpcError> {
        Ok(Dgram::latest::<T>(self))
    }

    #[inline]
    fn poll(&self) -> Result<Option<T>, IpcError> {
        Ok(Dgram::latest::<T>(self))
    }

    #[inline]
    fn drain(&self, mut f: impl FnMut(&T)) -> Result<usize, IpcError> {
        let mut n = 0;
        while let Some(v) = self.recv::<T>() {
            f(&v);
            n += 1;
        }
        Ok(n)
    }
}

/// A sending port: an unbound socket and the receivers' addresses, one datagram per
/// receiver, in order.
#[derive(Debug)]
pub struct Fanout {
    socket: Dgram,
    to: Vec<Addr>,
}

impl Fanout {
    /// A port sending to `to`.
    pub fn new(to: Vec<Addr>) -> io::Result<Self> {
        Ok(Self { socket: Dgram::unbound()?, to })
    }
}

impl<T: Pod> Sender<T> for Fanout {
    /// `Ok(false)` when a receiver was not reached (not bound yet, or its queue full).
    #[inline]
    fn send(&self, v: &T) -> Result<bool, IpcError> {
        Ok(self.to.iter().fold(true, |ok, a| self.socket.send(a, v) & ok))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_sample_travels_bit_exact_and_the_newest_wins() {
        let prefix = format!("uds-test-{}", std::process::id());
        let addr = Addr::new(&prefix, "rx").unwrap();
        let rx = Dgram::bind(&addr).unwrap();
        let tx = Dgram::unbound().unwrap();
        assert!(rx.recv::<TorqueEstimate>().is_none());
        let mut e = TorqueEstimate {
            seq: 7,
            t_sim_s: 0.25,
            stamp_ns: 123,
            state_seq: 6,
            t_o_nm: [1.5, -2.5],
            compute_ns: 9,
            samples_since_start: 3,
        };
        assert!(tx.send(&addr, &e));
        e.seq = 8;
        assert!(tx.send(&addr, &e));
        let got = rx.latest::<TorqueEstimate>().unwrap();
        assert_eq!(got, e);
        assert!(rx.recv::<TorqueEstimate>().is_none());
        // A datagram of another type (size) is not read as this one.
        let s = JointState::new(1, 0.0, 0, &exo_shared::JointMeasurement::zero());
        assert!(tx.send(&addr, &s));
        assert!(rx.recv::<TorqueEstimate>().is_none());
    }

    #[test]
    fn sending_to_nobody_fails_without_blocking() {
        let tx = Dgram::unbound().unwrap();
        let addr = Addr::new(&format!("uds-none-{}", std::process::id()), "nobody").unwrap();
        let e = TorqueEstimate {
            seq: 0,
            t_sim_s: 0.0,
            stamp_ns: 0,
            state_seq: 0,
            t_o_nm: [0.0; 2],
            compute_ns: 0,
            samples_since_start: 0,
        };
        assert!(!tx.send(&addr, &e));
    }
}
