//! Child processes of the supervisor, the benchmark, the monitor's remote link and the
//! multi-process tests, in one place: started with their output in a log ([`Child::spawn`]),
//! signalled and stopped by their own pid only — never by name — ([`Child::stop`]: SIGTERM,
//! a grace period for the clean exit every stage documents, then SIGKILL and the reap), and
//! the machine-wide lock ([`Lock`]) that keeps two multi-process runs (a test pipeline, a
//! benchmark) from sharing the machine's cores.
//!
//! A signal goes only to a child that has not been reaped yet, so its pid cannot have been
//! given to another process meanwhile. Every wait is bounded.

use std::fs::File;
use std::io;
use std::os::fd::AsRawFd;
use std::path::{Path, PathBuf};
use std::process::{Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

/// How often a wait polls the child.
const POLL: Duration = Duration::from_millis(5);

/// How long a child is waited for after SIGKILL (it cannot ignore SIGKILL; this bounds a
/// process stuck in the kernel).
pub const KILL_WAIT: Duration = Duration::from_secs(5);

/// The grace of the stop when a [`Child`] still running is dropped.
pub const DROP_GRACE: Duration = Duration::from_secs(5);

/// Where a child's standard streams go.
#[derive(Debug, Clone, Copy)]
pub enum Output<'a> {
    /// The parent's stdin, stdout and stderr (a foreground process: the terminal).
    Inherit,
    /// stdin from /dev/null; stdout and stderr into this file, created or truncated.
    Create(&'a Path),
    /// stdin from /dev/null; stdout and stderr appended to this file (a restarted process
    /// continues its log).
    Append(&'a Path),
}

/// A child did not start.
#[derive(Debug, thiserror::Error)]
pub enum SpawnError {
    /// Its log could not be opened.
    #[error("log of {name} ({}): {source}", path.display())]
    Log {
        /// The child's name.
        name: String,
        /// The log file.
        path: PathBuf,
        /// Why.
        source: io::Error,
    },
    /// The program could not be started.
    #[error("starting {name} ({}): {source}", program.display())]
    Start {
        /// The child's name.
        name: String,
        /// The program.
        program: PathBuf,
        /// Why.
        source: io::Error,
    },
}

/// How [`Child::stop`] ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stop {
    /// It had exited before the stop: nothing was sent.
    AlreadyExited(ExitStatus),
    /// It exited within the grace after SIGTERM.
    Exited(ExitStatus),
    /// The grace ran out and SIGKILL was sent: its status once reaped (`None`: it was not,
    /// within [`KILL_WAIT`]).
    Killed(Option<ExitStatus>),
}

impl Stop {
    /// The exit status, if it was reaped.
    pub fn status(self) -> Option<ExitStatus> {
        match self {
            Self::AlreadyExited(s) | Self::Exited(s) => Some(s),
            Self::Killed(s) => s,
        }
    }

    /// Whether it was still running when the stop began.
    pub fn was_running(self) -> bool {
        !matches!(self, Self::AlreadyExited(_))
    }
}

/// A started child process and its name (for messages); stopped ([`Child::stop`] with
/// [`DROP_GRACE`]) when dropped while it runs.
#[derive(Debug)]
pub struct Child {
    name: String,
    child: std::process::Child,
    /// Its exit status, once reaped.
    status: Option<ExitStatus>,
}

impl Child {
    /// Starts `cmd` as `name`, its streams as `output` says. A caller that wants the child
    /// in a process group of its own (out of reach of a Ctrl-C at the terminal, and for
    /// [`Child::stop_group`]) sets `CommandExt::process_group(0)` on `cmd` first.
    pub fn spawn(name: &str, cmd: &mut Command, output: Output<'_>) -> Result<Self, SpawnError> {
        let log = |path: &Path, append: bool| {
            let file = std::fs::OpenOptions::new()
                .create(true)
                .write(true)
                .append(append)
                .truncate(!append)
                .open(path)
                .and_then(|out| Ok((out.try_clone()?, out)));
            file.map_err(|source| SpawnError::Log { name: name.to_owned(), path: path.to_owned(), source })
        };
        match output {
            Output::Inherit => {
                cmd.stdin(Stdio::inherit()).stdout(Stdio::inherit()).stderr(Stdio::inherit());
            }
            Output::Create(path) | Output::Append(path) => {
                let (out, err) = log(path, matches!(output, Output::Append(_)))?;
                cmd.stdin(Stdio::null()).stdout(out).stderr(err);
            }
        }
        let child = cmd.spawn().map_err(|source| SpawnError::Start {
            name: name.to_owned(),
            program: PathBuf::from(cmd.get_program()),
            source,
        })?;
        Ok(Self { name: name.to_owned(), child, status: None })
    }

    /// Its name.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// Its process id.
    pub fn pid(&self) -> u32 {
        self.child.id()
    }

    /// Its exit status as last seen (by [`Child::try_wait`] or a wait); no system call.
    pub fn status(&self) -> Option<ExitStatus> {
        self.status
    }

    /// Its exit status, reaping it if it has exited; `None` while it runs.
    pub fn try_wait(&mut self) -> Option<ExitStatus> {
        if self.status.is_none()
            && let Ok(Some(s)) = self.child.try_wait()
        {
            self.status = Some(s);
        }
        self.status
    }

    /// True while it runs.
    pub fn running(&mut self) -> bool {
        self.try_wait().is_none()
    }

    /// Sends `sig` to it (by pid, only while it is unreaped). False if it had been reaped
    /// or kill(2) failed.
    pub fn signal(&self, sig: i32) -> bool {
        // SAFETY: kill(2) on the pid of a child we started and have not reaped, so the pid
        // is still this child's.
        self.status.is_none() && unsafe { libc::kill(self.child.id() as libc::pid_t, sig) } == 0
    }

    /// Sends `sig` to the process group it leads (started with `process_group(0)`), so
    /// that its own children get it too. Only while it is unreaped: then the group's id
    /// is still its pid.
    pub fn signal_group(&self, sig: i32) -> bool {
        // SAFETY: kill(2) on the process group of an unreaped child of ours; for a child
        // that leads no group there is no group of that id and kill fails with ESRCH.
        self.status.is_none() && unsafe { libc::kill(-(self.child.id() as libc::pid_t), sig) } == 0
    }

    /// Waits for its exit, at most `timeout`; `None` if it still runs.
    pub fn wait_timeout(&mut self, timeout: Duration) -> Option<ExitStatus> {
        let deadline = Instant::now() + timeout;
        loop {
            if let Some(s) = self.try_wait() {
                return Some(s);
            }
            if Instant::now() >= deadline {
                return None;
            }
            std::thread::sleep(POLL);
        }
    }

    /// SIGTERM, a wait of at most `grace` for the exit, then SIGKILL and the reap (at most
    /// [`KILL_WAIT`]).
    pub fn stop(&mut self, grace: Duration) -> Stop {
        self.stop_inner(grace, false)
    }

    /// [`Child::stop`] for a child that leads a process group (`process_group(0)`): the
    /// SIGTERM goes to it (a leader such as stress-ng stops its workers itself), the SIGKILL
    /// after the grace to the whole group, so no worker outlives it.
    pub fn stop_group(&mut self, grace: Duration) -> Stop {
        self.stop_inner(grace, true)
    }

    fn stop_inner(&mut self, grace: Duration, group: bool) -> Stop {
        if let Some(s) = self.try_wait() {
            return Stop::AlreadyExited(s);
        }
        self.signal(libc::SIGTERM);
        let deadline = Instant::now() + grace;
        loop {
            if let Some(s) = self.try_wait() {
                return Stop::Exited(s);
            }
            if Instant::now() >= deadline {
                break;
            }
            std::thread::sleep(POLL);
        }
        if group {
            self.signal_group(libc::SIGKILL);
        } else {
            self.signal(libc::SIGKILL);
        }
        Stop::Killed(self.wait_timeout(KILL_WAIT))
    }
}

impl Drop for Child {
    fn drop(&mut self) {
        self.stop(DROP_GRACE);
    }
}

/// The machine-wide lock of the multi-process tests and the benchmark: one of them at a
/// time on the whole machine (two cores cannot host two real-time pipelines).
pub const LOCK_PATH: &str = "/tmp/exo-aan-multiprocess-tests.lock";

/// Set (to `1`) by a caller that already holds [`LOCK_PATH`] for its child — the benchmark's
/// smoke test — so that the child does not wait for a lock its own parent holds
/// ([`Lock::machine_unless_held`]): a flock belongs to an open file, not to a process tree.
pub const LOCK_HELD_ENV: &str = "EXO_BENCH_LOCK_HELD";

/// A lock could not be taken.
#[derive(Debug, thiserror::Error)]
pub enum LockError {
    /// The lock file could not be opened.
    #[error("{}: {source}", path.display())]
    Open {
        /// The lock file.
        path: PathBuf,
        /// Why.
        source: io::Error,
    },
    /// flock(2) failed (e.g. a signal while waiting).
    #[error("flock {}: {source}", path.display())]
    Flock {
        /// The lock file.
        path: PathBuf,
        /// Why.
        source: io::Error,
    },
}

/// An exclusive flock(2) on a file, held while this value lives (or nothing, see
/// [`Lock::none`]).
#[derive(Debug)]
pub struct Lock {
    file: Option<File>,
    waited: bool,
}

impl Lock {
    /// The machine-wide lock ([`LOCK_PATH`]): blocks until it is ours; when another holder
    /// has it, says `waiting` on stderr first.
    pub fn machine(waiting: Option<&str>) -> Result<Self, LockError> {
        Self::at(Path::new(LOCK_PATH), waiting)
    }

    /// [`Lock::machine`], unless [`LOCK_HELD_ENV`] is `1`: the parent holds it, and this
    /// holds nothing.
    pub fn machine_unless_held(waiting: Option<&str>) -> Result<Self, LockError> {
        Self::unless_held(std::env::var(LOCK_HELD_ENV).ok().as_deref(), Path::new(LOCK_PATH), waiting)
    }

    /// [`Lock::at`] unless `held_env` (the value of [`LOCK_HELD_ENV`]) is `1`.
    fn unless_held(held_env: Option<&str>, path: &Path, waiting: Option<&str>) -> Result<Self, LockError> {
        if held_env == Some("1") {
            return Ok(Self::none());
        }
        Self::at(path, waiting)
    }

    /// A lock that holds nothing (the caller chose not to lock).
    pub fn none() -> Self {
        Self { file: None, waited: false }
    }

    /// The lock of `path` (created if missing): blocks until it is ours; when another
    /// holder has it, says `waiting` on stderr first.
    pub fn at(path: &Path, waiting: Option<&str>) -> Result<Self, LockError> {
        let file = open(path)?;
        if flock(&file, libc::LOCK_EX | libc::LOCK_NB).is_ok() {
            return Ok(Self { file: Some(file), waited: false });
        }
        if let Some(msg) = waiting {
            eprintln!("{msg}");
        }
        flock(&file, libc::LOCK_EX).map_err(|source| LockError::Flock { path: path.to_owned(), source })?;
        Ok(Self { file: Some(file), waited: true })
    }

    /// The lock of `path` if it is free now; `None` if another holder has it.
    pub fn try_at(path: &Path) -> Result<Option<Self>, LockError> {
        let file = open(path)?;
        match flock(&file, libc::LOCK_EX | libc::LOCK_NB) {
            Ok(()) => Ok(Some(Self { file: Some(file), waited: false })),
            Err(e) if e.kind() == io::ErrorKind::WouldBlock => Ok(None),
            Err(source) => Err(LockError::Flock { path: path.to_owned(), source }),
        }
    }

    /// Whether this holds a lock (not [`Lock::none`]).
    pub fn held(&self) -> bool {
        self.file.is_some()
    }

    /// Whether taking it had to wait for another holder.
    pub fn waited(&self) -> bool {
        self.waited
    }
}

fn open(path: &Path) -> Result<File, LockError> {
    std::fs::OpenOptions::new()
        .create(true)
        .truncate(false)
        .write(true)
        .open(path)
        .map_err(|source| LockError::Open { path: path.to_owned(), source })
}

fn flock(file: &File, op: libc::c_int) -> io::Result<()> {
    // SAFETY: flock(2) on a descriptor `file` owns and keeps open for the call.
    if unsafe { libc::flock(file.as_raw_fd(), op) } == 0 { Ok(()) } else { Err(io::Error::last_os_error()) }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::os::unix::process::ExitStatusExt;
    use std::sync::Arc;
    use std::sync::atomic::{AtomicBool, Ordering};

    /// A generous bound on how long a test waits for a child that must end: a bound for a
    /// hung test, not a timing claim.
    const BOUND: Duration = Duration::from_secs(30);

    fn sh(name: &str, script: &str) -> Child {
        Child::spawn(name, Command::new("sh").args(["-c", script]), Output::Create(Path::new("/dev/null")))
            .expect("sh starts")
    }

    /// Waits until `path` exists (the child's script writes it once its trap is set).
    fn wait_for_file(path: &Path) {
        let deadline = Instant::now() + BOUND;
        while !path.exists() {
            assert!(Instant::now() < deadline, "{} never appeared", path.display());
            std::thread::sleep(POLL);
        }
    }

    fn temp(name: &str) -> PathBuf {
        std::env::temp_dir().join(format!("exo-shared-child-{}-{name}", std::process::id()))
    }

    #[test]
    fn a_child_that_ignores_sigterm_is_killed_after_the_grace() {
        let ready = temp("ignores");
        let _ = std::fs::remove_file(&ready);
        let mut c = sh("stubborn", &format!("trap '' TERM; touch {}; while :; do sleep 0.05; done", ready.display()));
        wait_for_file(&ready);
        let stop = c.stop(Duration::from_millis(200));
        let _ = std::fs::remove_file(&ready);
        let Stop::Killed(Some(st)) = stop else { panic!("not killed and reaped: {stop:?}") };
        assert_eq!(st.signal(), Some(libc::SIGKILL), "{st}");
        assert!(stop.was_running());
        assert!(!c.running());
        assert!(!c.signal(libc::SIGTERM), "a reaped child gets no signal");
    }

    #[test]
    fn a_child_that_exits_on_sigterm_is_reaped_with_its_status() {
        let ready = temp("exits");
        let _ = std::fs::remove_file(&ready);
        let mut c =
            sh("clean", &format!("trap 'exit 7' TERM; touch {}; while :; do sleep 0.05; done", ready.display()));
        wait_for_file(&ready);
        // The grace is the test's bound: the child exits at its next sleep's end.
        let stop = c.stop(BOUND);
        let _ = std::fs::remove_file(&ready);
        assert_eq!(stop.status().and_then(|s| s.code()), Some(7), "{stop:?}");
        assert!(matches!(stop, Stop::Exited(_)), "{stop:?}");
        assert_eq!(c.status(), stop.status());
    }

    #[test]
    fn stopping_a_child_that_has_exited_sends_nothing() {
        let mut c = sh("done", "exit 3");
        assert_eq!(c.wait_timeout(BOUND).and_then(|s| s.code()), Some(3));
        let stop = c.stop(BOUND);
        assert_eq!(stop, Stop::AlreadyExited(c.status().unwrap()));
        assert!(!stop.was_running());
    }

    #[test]
    fn a_group_stop_kills_the_leaders_children_too() {
        use std::os::unix::process::CommandExt;
        let pid_file = temp("group");
        let _ = std::fs::remove_file(&pid_file);
        // The leader ignores SIGTERM and starts a worker (which ignores it too) that
        // would outlive a SIGKILL of the leader alone.
        let script = format!(
            "trap '' TERM; sleep 1000 & echo $! > {p}.tmp; mv {p}.tmp {p}; while :; do sleep 0.05; done",
            p = pid_file.display()
        );
        let mut cmd = Command::new("sh");
        cmd.args(["-c", &script]).process_group(0);
        let mut c = Child::spawn("leader", &mut cmd, Output::Create(Path::new("/dev/null"))).expect("sh starts");
        wait_for_file(&pid_file);
        let worker: libc::pid_t = std::fs::read_to_string(&pid_file).unwrap().trim().parse().unwrap();
        let _ = std::fs::remove_file(&pid_file);
        let stop = c.stop_group(Duration::from_millis(200));
        assert_eq!(stop.status().and_then(|s| s.signal()), Some(libc::SIGKILL), "{stop:?}");
        // The worker, re-parented to init (or a subreaper), goes once SIGKILL arrives.
        // SAFETY: kill(2) with signal 0 only checks existence; the worker's pid cannot be
        // reused before it has been reaped by its new parent, after which ESRCH is right.
        let alive = || unsafe { libc::kill(worker, 0) } == 0 && !is_zombie(worker);
        let deadline = Instant::now() + BOUND;
        while alive() && Instant::now() < deadline {
            std::thread::sleep(POLL);
        }
        if alive() {
            // SAFETY: as above; the worker this test started, by pid, so it does not linger.
            unsafe { libc::kill(worker, libc::SIGKILL) };
            panic!("worker {worker} outlived the group stop");
        }
    }

    /// A killed process whose new parent has not reaped it yet still answers kill(pid, 0).
    fn is_zombie(pid: libc::pid_t) -> bool {
        std::fs::read_to_string(format!("/proc/{pid}/stat"))
            .is_ok_and(|s| s.rsplit(')').next().is_some_and(|rest| rest.trim_start().starts_with('Z')))
    }

    #[test]
    fn the_log_gets_stdout_and_stderr_and_append_continues_it() {
        let log = temp("log");
        let _ = std::fs::remove_file(&log);
        for (output, word) in [(Output::Create(&log), "first"), (Output::Append(&log), "second")] {
            let mut c = Child::spawn(
                "echo",
                Command::new("sh").args(["-c", &format!("echo {word}; echo {word}-err >&2")]),
                output,
            )
            .expect("sh starts");
            assert!(c.wait_timeout(BOUND).is_some_and(|s| s.success()));
        }
        let text = std::fs::read_to_string(&log).unwrap();
        let _ = std::fs::remove_file(&log);
        assert_eq!(text, "first\nfirst-err\nsecond\nsecond-err\n");
    }

    #[test]
    fn a_missing_program_names_the_child_and_the_program() {
        let e = Child::spawn("ghost", &mut Command::new("/nonexistent/exo-ghost"), Output::Inherit).unwrap_err();
        let msg = e.to_string();
        assert!(msg.starts_with("starting ghost (/nonexistent/exo-ghost): "), "{msg}");
    }

    #[test]
    fn the_lock_is_exclusive_between_two_holders() {
        let path = temp("lock");
        let a = Lock::at(&path, None).expect("first holder");
        assert!(a.held() && !a.waited());
        assert!(Lock::try_at(&path).expect("lock file").is_none(), "a second holder got the held lock");

        // A blocking second holder gets it only once the first lets go.
        let released = Arc::new(AtomicBool::new(false));
        let (p, r) = (path.clone(), released.clone());
        let b = std::thread::spawn(move || {
            let b = Lock::at(&p, Some("test: waiting for the first holder")).expect("second holder");
            (b.waited(), r.load(Ordering::SeqCst))
        });
        // Give the second holder time to try (and, were the lock not exclusive, succeed).
        std::thread::sleep(Duration::from_millis(100));
        released.store(true, Ordering::SeqCst);
        drop(a);
        let (waited, after_release) = b.join().expect("second holder thread");
        assert!(after_release, "the second holder got the lock while the first held it");
        assert!(waited, "the second holder did not have to wait");
        let c = Lock::try_at(&path).expect("lock file");
        assert!(c.is_some(), "the lock was not free after both holders let go");
        let _ = std::fs::remove_file(&path);
    }

    #[test]
    fn the_lock_held_by_the_parent_is_not_taken_again() {
        // A private path: the machine's lock may be held by a test run elsewhere.
        let path = temp("held");
        let skipped = Lock::unless_held(Some("1"), &path, None).expect("no lock taken");
        assert!(!skipped.held() && !skipped.waited());
        for env in [None, Some("0")] {
            let taken = Lock::unless_held(env, &path, None).expect("lock taken");
            assert!(taken.held(), "{env:?}");
            assert!(Lock::try_at(&path).expect("lock file").is_none(), "{env:?}: not exclusive");
        }
        let _ = std::fs::remove_file(&path);
    }
}
