//! The trace: one row per 1 ms control sample k (the state at t = k Δt and the command
//! computed from it), as CSV with a header row and every f64 written in its shortest
//! round-trip form (reading a trace back gives the exact bits).
//!
//! `exo-sim run`, the plant process and `exo-monitor record` all write this format.

use std::io::{self, BufRead, Write};
use std::path::Path;

/// The columns, in file order (rad, rad/s, N·m; `plant_mode` is a [`PlantMode`] code).
pub const COLUMNS: [&str; 26] = [
    "t_s",
    "q_d_hip",
    "q_d_knee",
    "q_h_hip",
    "q_h_knee",
    "dq_h_hip",
    "dq_h_knee",
    "q_e_hip",
    "q_e_knee",
    "dq_e_hip",
    "dq_e_knee",
    "q_ed_hip",
    "q_ed_knee",
    "tau_h_hip",
    "tau_h_knee",
    "tau_hat_hip",
    "tau_hat_knee",
    "tau_crt_hip",
    "tau_crt_knee",
    "tau_jhd_hip",
    "tau_jhd_knee",
    "tau_jh_hip",
    "tau_jh_knee",
    "tau_con_hip",
    "tau_con_knee",
    "plant_mode",
];

/// What the plant did with the motor torque of a sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
#[repr(u8)]
pub enum PlantMode {
    /// The controller's command of this sample was applied.
    #[default]
    Tracking = 0,
    /// The command was missing or late: the last good command was held.
    Hold = 1,
    /// Safe mode: the plant's own safe torque was applied.
    Safe = 2,
    /// Not armed yet: no controller torque applied.
    Disarmed = 3,
}

impl PlantMode {
    /// The code written in traces and on the wire.
    pub fn code(self) -> u8 {
        self as u8
    }

    /// From a code; unknown codes are `None`.
    pub fn from_code(c: u8) -> Option<Self> {
        [Self::Tracking, Self::Hold, Self::Safe, Self::Disarmed].into_iter().find(|m| m.code() == c)
    }
}

/// One trace row.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TraceRow {
    /// Simulated time t = k Δt, s.
    pub t_s: f64,
    /// Gait reference q_d, rad.
    pub q_d: [f64; 2],
    /// True human angles q_h, rad.
    pub q_h: [f64; 2],
    /// True human velocities q̇_h, rad/s.
    pub dq_h: [f64; 2],
    /// True exoskeleton angles q_e, rad.
    pub q_e: [f64; 2],
    /// True exoskeleton velocities q̇_e, rad/s.
    pub dq_e: [f64; 2],
    /// Target exoskeleton trajectory q_ed, rad.
    pub q_ed: [f64; 2],
    /// True patient torque τ_h, N·m.
    pub tau_h: [f64; 2],
    /// HTMO estimate T_o = τ̂_htotal, N·m.
    pub t_o: [f64; 2],
    /// Required torque τ_crt (controller's, nominal model), N·m.
    pub tau_crt: [f64; 2],
    /// Desired interaction torque τ_Jhd, N·m.
    pub tau_jhd: [f64; 2],
    /// True interaction torque τ_Jh, N·m.
    pub tau_jh: [f64; 2],
    /// Motor torque applied over [k, k+1), N·m.
    pub tau_con: [f64; 2],
    /// What the plant applied.
    pub plant_mode: PlantMode,
}

impl TraceRow {
    /// The row's values in [`COLUMNS`] order.
    pub fn values(&self) -> [f64; 26] {
        let mut v = [0.0; 26];
        v[0] = self.t_s;
        for (i, pair) in self.pairs().iter().enumerate() {
            v[1 + 2 * i] = pair[0];
            v[2 + 2 * i] = pair[1];
        }
        v[25] = f64::from(self.plant_mode.code());
        v
    }

    fn pairs(&self) -> [[f64; 2]; 12] {
        [
            self.q_d,
            self.q_h,
            self.dq_h,
            self.q_e,
            self.dq_e,
            self.q_ed,
            self.tau_h,
            self.t_o,
            self.tau_crt,
            self.tau_jhd,
            self.tau_jh,
            self.tau_con,
        ]
    }

    fn from_values(v: &[f64; 26]) -> Option<Self> {
        let p = |i: usize| [v[1 + 2 * i], v[2 + 2 * i]];
        let mode = v[25];
        let plant_mode = if mode.fract() == 0.0 && (0.0..=255.0).contains(&mode) {
            PlantMode::from_code(mode as u8)?
        } else {
            return None;
        };
        Some(Self {
            t_s: v[0],
            q_d: p(0),
            q_h: p(1),
            dq_h: p(2),
            q_e: p(3),
            dq_e: p(4),
            q_ed: p(5),
            tau_h: p(6),
            t_o: p(7),
            tau_crt: p(8),
            tau_jhd: p(9),
            tau_jh: p(10),
            tau_con: p(11),
            plant_mode,
        })
    }
}

/// Writes a trace: header first, then rows.
#[derive(Debug)]
pub struct TraceWriter<W: Write> {
    out: W,
    line: String,
}

impl<W: Write> TraceWriter<W> {
    /// Writes the header row.
    pub fn new(mut out: W) -> io::Result<Self> {
        writeln!(out, "{}", COLUMNS.join(","))?;
        Ok(Self { out, line: String::with_capacity(26 * 24) })
    }

    /// Writes one row (shortest round-trip f64 text; mode as an integer).
    pub fn write(&mut self, row: &TraceRow) -> io::Result<()> {
        self.line.clear();
        let mut buf = ryu::Buffer::new();
        let v = row.values();
        for x in &v[..25] {
            // ryu prints finite values exactly; non-finite ones as NaN / inf / -inf.
            self.line.push_str(if x.is_finite() { buf.format_finite(*x) } else { non_finite(*x) });
            self.line.push(',');
        }
        self.line.push_str(itoa_u8(row.plant_mode.code()));
        self.line.push('\n');
        self.out.write_all(self.line.as_bytes())
    }

    /// Flushes and returns the sink.
    pub fn finish(mut self) -> io::Result<W> {
        self.out.flush()?;
        Ok(self.out)
    }
}

fn non_finite(x: f64) -> &'static str {
    if x.is_nan() {
        "NaN"
    } else if x > 0.0 {
        "inf"
    } else {
        "-inf"
    }
}

fn itoa_u8(c: u8) -> &'static str {
    ["0", "1", "2", "3"].get(c as usize).copied().unwrap_or("255")
}

/// Writes a whole trace to a file.
pub fn write_trace(path: &Path, rows: &[TraceRow]) -> io::Result<()> {
    let file = std::fs::File::create(path)?;
    let mut w = TraceWriter::new(io::BufWriter::new(file))?;
    for r in rows {
        w.write(r)?;
    }
    w.finish()?;
    Ok(())
}

/// Writes a trace from a real-time thread: rows go into a wait-free ring (no
/// allocation, no system call), a background thread formats and writes them. A full
/// ring (the writer more than `capacity` rows behind) drops the row and counts it.
#[derive(Debug)]
pub struct TraceSink {
    tx: rtrb::Producer<TraceRow>,
    dropped: u64,
    stop: std::sync::Arc<std::sync::atomic::AtomicBool>,
    thread: Option<std::thread::JoinHandle<io::Result<u64>>>,
}

impl TraceSink {
    /// Creates `path` (header written at once) and starts the writer thread with room
    /// for `capacity` rows in flight.
    pub fn create(path: &Path, capacity: usize) -> io::Result<Self> {
        let file = std::fs::File::create(path)?;
        let mut writer = TraceWriter::new(io::BufWriter::new(file))?;
        let (tx, mut rx) = rtrb::RingBuffer::<TraceRow>::new(capacity);
        let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
        let stop_t = stop.clone();
        // Off the loop's CPU and policy when the loop thread has been placed already.
        let thread = crate::rt::spawn_helper("trace-writer".into(), move || {
            let mut written = 0u64;
            loop {
                let done = stop_t.load(std::sync::atomic::Ordering::Acquire);
                let mut any = false;
                while let Ok(row) = rx.pop() {
                    writer.write(&row)?;
                    written += 1;
                    any = true;
                }
                if done {
                    break;
                }
                if !any {
                    std::thread::sleep(std::time::Duration::from_millis(5));
                }
            }
            writer.finish()?;
            Ok(written)
        })?;
        Ok(Self { tx, dropped: 0, stop, thread: Some(thread) })
    }

    /// Queues a row (wait-free).
    #[inline]
    pub fn push(&mut self, row: TraceRow) {
        if self.tx.push(row).is_err() {
            self.dropped += 1;
        }
    }

    /// Rows dropped because the ring was full.
    pub fn dropped(&self) -> u64 {
        self.dropped
    }

    /// Writes what is queued, closes the file, returns the rows written.
    pub fn finish(mut self) -> io::Result<u64> {
        self.stop.store(true, std::sync::atomic::Ordering::Release);
        match self.thread.take() {
            Some(t) => t.join().unwrap_or_else(|_| Err(io::Error::other("trace writer panicked"))),
            None => Ok(0),
        }
    }
}

/// A trace file could not be read.
#[derive(Debug, thiserror::Error)]
pub enum TraceError {
    /// I/O error.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The error.
        source: io::Error,
    },
    /// A required column is missing.
    #[error("{path}: the header has no column `{column}`")]
    MissingColumn {
        /// The file.
        path: String,
        /// The column.
        column: &'static str,
    },
    /// A value did not parse.
    #[error("{path}:{line}: cannot read `{text}` as a number")]
    BadValue {
        /// The file.
        path: String,
        /// 1-based line number.
        line: usize,
        /// The text.
        text: String,
    },
}

/// Reads a trace file written by [`TraceWriter`] (extra columns are ignored; a file
/// without `plant_mode` reads as all-tracking).
pub fn read_trace(path: &Path) -> Result<Vec<TraceRow>, TraceError> {
    let name = path.display().to_string();
    let io_err = |source| TraceError::Io { path: name.clone(), source };
    let file = std::fs::File::open(path).map_err(io_err)?;
    let mut lines = io::BufReader::new(file).lines();
    let header = lines.next().transpose().map_err(io_err)?.unwrap_or_default();
    let names: Vec<&str> = header.trim_end().split(',').collect();
    let mut index = [usize::MAX; 26];
    for (i, col) in COLUMNS.iter().enumerate() {
        match names.iter().position(|n| n == col) {
            Some(p) => index[i] = p,
            None if *col == "plant_mode" => {}
            None => {
                return Err(TraceError::MissingColumn { path: name.clone(), column: col });
            }
        }
    }
    let mut rows = Vec::new();
    for (n, line) in lines.enumerate() {
        let line = line.map_err(io_err)?;
        if line.trim().is_empty() {
            continue;
        }
        let fields: Vec<&str> = line.trim_end().split(',').collect();
        let mut v = [0.0; 26];
        for (i, &p) in index.iter().enumerate() {
            if p == usize::MAX {
                continue;
            }
            let text = fields.get(p).copied().unwrap_or("");
            v[i] = text.parse().map_err(|_| TraceError::BadValue {
                path: name.clone(),
                line: n + 2,
                text: text.to_owned(),
            })?;
        }
        let row = TraceRow::from_values(&v).ok_or_else(|| TraceError::BadValue {
            path: name.clone(),
            line: n + 2,
            text: format!("plant_mode {}", v[25]),
        })?;
        rows.push(row);
    }
    Ok(rows)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_trace_round_trips_bit_for_bit() {
        let rows: Vec<TraceRow> = (0..50)
            .map(|k| {
                let t = k as f64 * 1e-3;
                let x = |a: f64| [(a * t).sin() / 3.0, (a + t).cos() * 1e-7 + 1e5];
                TraceRow {
                    t_s: t,
                    q_d: x(1.0),
                    q_h: x(2.0),
                    dq_h: x(3.0),
                    q_e: x(4.0),
                    dq_e: x(5.0),
                    q_ed: x(6.0),
                    tau_h: x(7.0),
                    t_o: x(8.0),
                    tau_crt: x(9.0),
                    tau_jhd: x(10.0),
                    tau_jh: x(11.0),
                    tau_con: [f64::MIN_POSITIVE, -0.0],
                    plant_mode: if k % 7 == 0 { PlantMode::Safe } else { PlantMode::Tracking },
                }
            })
            .collect();
        let dir = std::env::temp_dir().join(format!("exo-trace-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("t.csv");
        write_trace(&path, &rows).unwrap();
        let back = read_trace(&path).unwrap();
        std::fs::remove_dir_all(&dir).unwrap();
        assert_eq!(back.len(), rows.len());
        for (a, b) in rows.iter().zip(&back) {
            assert_eq!(a.values().map(f64::to_bits), b.values().map(f64::to_bits));
        }
    }

    #[test]
    fn header_names_every_math_core_column() {
        let mut out = Vec::new();
        TraceWriter::new(&mut out).unwrap();
        let header = String::from_utf8(out).unwrap();
        assert!(header.starts_with("t_s,q_d_hip,q_d_knee,q_h_hip"));
        assert!(header.trim_end().ends_with("tau_con_hip,tau_con_knee,plant_mode"));
    }
}
