//! Facts about the machine: how busy each CPU was (/proc/stat), the report's machine
//! description, and which tools are present (a headless `exo-monitor`, stress-ng).

use serde_json::{Value, json};
use std::path::Path;
use std::process::{Command, Stdio};

/// Per-CPU (busy, total, steal) jiffies from /proc/stat (busy includes steal: time the
/// hypervisor gave the vCPU to someone else).
pub(super) fn cpu_times() -> Vec<(u64, u64, u64)> {
    let text = std::fs::read_to_string("/proc/stat").unwrap_or_default();
    text.lines()
        .filter(|l| l.starts_with("cpu") && l.as_bytes().get(3).is_some_and(u8::is_ascii_digit))
        .map(|l| {
            let v: Vec<u64> = l.split_whitespace().skip(1).filter_map(|x| x.parse().ok()).collect();
            let total: u64 = v.iter().take(8).sum();
            let idle = v.get(3).copied().unwrap_or(0) + v.get(4).copied().unwrap_or(0);
            (total - idle, total, v.get(7).copied().unwrap_or(0))
        })
        .collect()
}

/// Per-CPU (busy %, steal %) between two readings.
pub(super) fn busy_pct(a: &[(u64, u64, u64)], b: &[(u64, u64, u64)]) -> (Vec<f64>, Vec<f64>) {
    let pct = |part: u64, t: u64| if t == 0 { 0.0 } else { 100.0 * part as f64 / t as f64 };
    a.iter()
        .zip(b)
        .map(|(x, y)| {
            let t = y.1.saturating_sub(x.1);
            (pct(y.0.saturating_sub(x.0), t), pct(y.2.saturating_sub(x.2), t))
        })
        .unzip()
}

/// Whether `exo-monitor` in `bin_dir` has `--headless` (else the bench node attaches).
pub(super) fn monitor_has_headless(bin_dir: &Path) -> bool {
    Command::new(bin_dir.join("exo-monitor"))
        .arg("--help")
        .stdin(Stdio::null())
        .output()
        .is_ok_and(|o| o.status.success() && String::from_utf8_lossy(&o.stdout).contains("--headless"))
}

/// Whether stress-ng is installed and runs.
pub(super) fn stress_ng_runs() -> bool {
    Command::new("stress-ng")
        .arg("--version")
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success())
}

/// Facts about the machine for the report.
pub fn machine() -> Value {
    let read = |p: &str| std::fs::read_to_string(p).map(|s| s.trim().to_owned()).ok();
    let model = read("/proc/cpuinfo").and_then(|t| {
        t.lines().find(|l| l.starts_with("model name")).and_then(|l| l.split(':').nth(1)).map(|s| s.trim().to_owned())
    });
    let preempt = read("/sys/kernel/debug/sched/preempt").and_then(|t| {
        t.split_whitespace().find(|w| w.starts_with('(')).map(|w| w.trim_matches(|c| c == '(' || c == ')').to_owned())
    });
    json!({
        "nproc": exo_shared::rt::online_cpus(),
        "kernel": read("/proc/sys/kernel/osrelease"),
        "kernel_version": read("/proc/sys/kernel/version"),
        "cpu_model": model,
        "preemption": preempt,
        "loadavg_at_start": read("/proc/loadavg"),
        // SAFETY: geteuid has no arguments and cannot fail.
        "root": (unsafe { libc::geteuid() }) == 0,
        "sched_rt_runtime_us": read("/proc/sys/kernel/sched_rt_runtime_us"),
    })
}
