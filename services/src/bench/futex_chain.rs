//! Floor (d)'s transport: one bare futex word per edge in a shared-memory file, with the
//! latest sample beside it — the least a cross-process wake-up with a sample can cost,
//! without iceoryx2 (no service, no port bookkeeping, no event-id bit set).
//!
//! Each edge is a file `/dev/shm/exo_bench_<prefix>_<edge>` holding a [`Slot`]: a
//! sequence lock around the payload (`version`: odd while the writer writes), the futex
//! word `seq` (incremented after each sample) and `sleepers` (the reader inside
//! `FUTEX_WAIT`: the writer skips `FUTEX_WAKE` when nobody sleeps). One writer and one
//! reader per edge, latest-value semantics. The futex calls are the ones of
//! [`exo_shared::futex::sys`], which the pipeline's futex event variant uses.
//!
//! Hot-path calls ([`Sender::send`], [`Receiver::wait`], [`Receiver::latest`]) do not
//! allocate. The file is removed by the [`Edge`] that created it, when dropped.

use crate::bench::uds::Pod;
use exo_shared::futex::sys::{self, FutexWait};
use exo_shared::ipc::IpcError;
use exo_shared::rt::Wait;
use exo_shared::transport::{Receiver, Sender};
use std::cell::Cell;
use std::io;
use std::os::fd::AsRawFd;
use std::sync::atomic::{AtomicU32, AtomicU64, Ordering};

/// Payload bytes of a slot (the largest pipeline payload fits).
const PAYLOAD: usize = 256;

/// The shared part of an edge.
#[repr(C, align(64))]
struct Slot {
    version: AtomicU64,
    seq: AtomicU32,
    sleepers: AtomicU32,
    payload: [AtomicU64; PAYLOAD / 8],
}

/// One edge, mapped (either end).
#[derive(Debug)]
pub struct Edge {
    slot: *const Slot,
    path: String,
    owner: bool,
    /// The reader's last consumed `seq` and payload version.
    seen_seq: Cell<u32>,
    seen_version: Cell<u64>,
}

impl Edge {
    /// The file of edge `name` of the run `prefix`.
    pub fn path(prefix: &str, name: &str) -> String {
        format!("/dev/shm/exo_bench_{prefix}_{name}")
    }

    /// Creates (`create`, the reader: it exists before anything is sent to it) or opens
    /// the edge's file and maps it; an opener retries until the file exists or
    /// `timeout_ms` passed.
    pub fn open(prefix: &str, name: &str, create: bool, timeout_ms: u64) -> io::Result<Self> {
        let path = Self::path(prefix, name);
        let size = size_of::<Slot>();
        let file = if create {
            let f = std::fs::OpenOptions::new().read(true).write(true).create_new(true).open(&path)?;
            {
                use std::os::unix::fs::PermissionsExt;
                f.set_permissions(std::fs::Permissions::from_mode(0o600))?;
            }
            f.set_len(size as u64)?;
            f
        } else {
            let mut waited = 0;
            loop {
                match std::fs::OpenOptions::new().read(true).write(true).open(&path) {
                    Ok(f) if f.metadata()?.len() >= size as u64 => break f,
                    Ok(_) | Err(_) if waited < timeout_ms => {
                        std::thread::sleep(std::time::Duration::from_millis(10));
                        waited += 10;
                    }
                    Ok(_) => return Err(io::Error::other(format!("{path}: too short"))),
                    Err(e) => return Err(e),
                }
            }
        };
        // SAFETY: mapping `size` bytes of a file at least that long, shared, read/write;
        // the mapping outlives the descriptor (closed when `file` drops) and is unmapped
        // in Drop.
        let p = unsafe {
            libc::mmap(
                std::ptr::null_mut(),
                size,
                libc::PROT_READ | libc::PROT_WRITE,
                libc::MAP_SHARED,
                file.as_raw_fd(),
                0,
            )
        };
        if p == libc::MAP_FAILED {
            return Err(io::Error::last_os_error());
        }
        // A new file is zero-filled: every atomic starts at 0, a valid Slot.
        Ok(Self { slot: p.cast(), path, owner: create, seen_seq: Cell::new(0), seen_version: Cell::new(0) })
    }

    fn slot(&self) -> &Slot {
        // SAFETY: mapped for the lifetime of self (unmapped in Drop only); every field is
        // an atomic, so shared access from both processes is sound.
        unsafe { &*self.slot }
    }

    /// Reads the payload as a `T` under the sequence lock; `None` when nothing new since
    /// the last read, or nothing was ever written.
    fn read<T: Pod>(&self) -> Option<T> {
        const { assert!(size_of::<T>() <= PAYLOAD) };
        let s = self.slot();
        loop {
            let v0 = s.version.load(Ordering::Acquire);
            if v0 == 0 || v0 == self.seen_version.get() {
                return None;
            }
            if v0 % 2 == 1 {
                std::hint::spin_loop();
                continue;
            }
            let mut words = [0u64; PAYLOAD / 8];
            for (w, a) in words.iter_mut().zip(&s.payload) {
                *w = a.load(Ordering::Relaxed);
            }
            std::sync::atomic::fence(Ordering::Acquire);
            if s.version.load(Ordering::Relaxed) == v0 {
                self.seen_version.set(v0);
                // SAFETY: `words` holds PAYLOAD ≥ size_of::<T>() initialised bytes, aligned
                // for u64 (T's alignment is at most 8: repr(C) of u64/f64/u32); every bit
                // pattern is a valid T (`Pod`).
                return Some(unsafe { std::ptr::read(words.as_ptr().cast::<T>()) });
            }
        }
    }
}

impl Drop for Edge {
    fn drop(&mut self) {
        // SAFETY: the mapping made in `open`, of that size, no longer used.
        unsafe { libc::munmap(self.slot as *mut libc::c_void, size_of::<Slot>()) };
        if self.owner {
            let _ = std::fs::remove_file(&self.path);
        }
    }
}

impl<T: Pod> Sender<T> for Edge {
    #[inline]
    fn send(&self, v: &T) -> Result<bool, IpcError> {
        const { assert!(size_of::<T>() <= PAYLOAD) };
        let s = self.slot();
        let mut words = [0u64; PAYLOAD / 8];
        // SAFETY: `words` has room for size_of::<T>() bytes; T is plain data (`Pod`).
        unsafe {
            std::ptr::copy_nonoverlapping((v as *const T).cast::<u8>(), words.as_mut_ptr().cast::<u8>(), size_of::<T>())
        };
        let v0 = s.version.load(Ordering::Relaxed);
        s.version.store(v0 + 1, Ordering::Relaxed);
        std::sync::atomic::fence(Ordering::Release);
        for (a, w) in s.payload.iter().zip(words) {
            a.store(w, Ordering::Relaxed);
        }
        s.version.store(v0 + 2, Ordering::Release);
        s.seq.fetch_add(1, Ordering::SeqCst);
        if s.sleepers.load(Ordering::SeqCst) != 0 {
            sys::wake(&s.seq);
        }
        Ok(true)
    }
}

impl<T: Pod> Receiver<T> for Edge {
    #[inline]
    fn wait(&self, until_ns: u64) -> Wait {
        let s = self.slot();
        let seen = self.seen_seq.get();
        if s.seq.load(Ordering::SeqCst) != seen {
            return Wait::Readable;
        }
        s.sleepers.fetch_add(1, Ordering::SeqCst);
        let r = sys::wait_until(&s.seq, seen, Some(until_ns));
        s.sleepers.fetch_sub(1, Ordering::SeqCst);
        match r {
            FutexWait::Timeout => Wait::Timeout,
            FutexWait::Interrupted => Wait::Interrupted,
            FutexWait::Woken | FutexWait::Changed => Wait::Readable,
        }
    }

    #[inline]
    fn latest(&self) -> Result<Option<T>, IpcError> {
        self.seen_seq.set(self.slot().seq.load(Ordering::SeqCst));
        Ok(self.read())
    }

    #[inline]
    fn poll(&self) -> Result<Option<T>, IpcError> {
        Ok(self.read())
    }

    #[inline]
    fn drain(&self, mut f: impl FnMut(&T)) -> Result<usize, IpcError> {
        Ok(match Receiver::<T>::latest(self)? {
            Some(v) => {
                f(&v);
                1
            }
            None => 0,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use exo_shared::wire::TorqueEstimate;

    fn est(seq: u64) -> TorqueEstimate {
        TorqueEstimate {
            seq,
            t_sim_s: 0.5,
            stamp_ns: 1,
            state_seq: seq,
            t_o_nm: [1.0, -2.0],
            compute_ns: 0,
            samples_since_start: 0,
        }
    }

    #[test]
    fn a_sample_travels_and_wakes_and_nothing_new_times_out() {
        let prefix = format!("fxt{}", std::process::id());
        let rx = Edge::open(&prefix, "e", true, 0).unwrap();
        let tx = Edge::open(&prefix, "e", false, 1000).unwrap();
        let until = exo_shared::rt::now_ns() + 1_000_000;
        assert_eq!(Receiver::<TorqueEstimate>::wait(&rx, until), Wait::Timeout);
        assert!(exo_shared::rt::now_ns() >= until);
        assert!(Sender::send(&tx, &est(1)).unwrap());
        Sender::send(&tx, &est(2)).unwrap();
        assert_eq!(Receiver::<TorqueEstimate>::wait(&rx, exo_shared::rt::now_ns() + 1_000_000_000), Wait::Readable);
        assert_eq!(Receiver::<TorqueEstimate>::latest(&rx).unwrap(), Some(est(2)));
        assert_eq!(Receiver::<TorqueEstimate>::latest(&rx).unwrap(), None, "taken once");
        let until = exo_shared::rt::now_ns() + 1_000_000;
        assert_eq!(Receiver::<TorqueEstimate>::wait(&rx, until), Wait::Timeout);
        drop(tx);
        drop(rx);
        assert!(!std::path::Path::new(&Edge::path(&prefix, "e")).exists(), "the creator removes the file");
    }
}
