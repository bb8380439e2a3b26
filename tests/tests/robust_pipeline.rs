//! The device-grade APC (`apc-robust`) in the supervised real-time pipeline (issue 10):
//! a 30 s run with encoder sensing, and a 60 s run in which the observer and the
//! controller are each killed five times. Both through `exo-supervisor` (what
//! `services/supervise` runs) with the shipped declaration, one pipeline at a time
//! (the machine-wide lock), a unique prefix each, every wait bounded, only the
//! supervisor this test started (and, by the pid the supervisor reported, its stages)
//! ever signalled.
//!
//! Nothing here depends on the tuning of `[controller.apc_robust]` or `[estimator]`:
//! the scenario sets only the sensing, and the assertions are the pipeline's
//! properties (no safe mode, no allocation, no budget overrun, no rejected command,
//! restarts and re-arms, tracking afterwards).

use exo_shared::params::{ControllerKind, Scenario, VelocitySource};
use exo_shared::trace::{PlantMode, TraceRow, read_trace};
use exo_tests::{Supervised, serial, wait_until};
use std::time::{Duration, Instant};

/// The encoder sensing: 1e-4 rad angle noise, a 16-bit encoder, velocities by
/// the dirty derivative of the measured angles. Every other key is the binaries'
/// default (so the colleague's tuning is whatever it is when the test runs).
const ENCODER_SENSING: &str = "\
[sensor]
angle_noise_std_rad = 1e-4
encoder_counts_per_rev = 65536
velocity = \"dirty-derivative\"
";

/// A budget overrun of the controller is a host stall on this shared 2-vCPU machine,
/// not a property of the law; a handful is tolerated, more is a real cost problem.
const MAX_CONTROLLER_OVERRUNS: u64 = 5;

/// Tracking error RMS (q_e − q_ed, per joint) that counts as "tracking", rad: the
/// supervisor test's bound for a healthy run, ≈ 3°.
const TRACKING_RMS_RAD: f64 = 0.05;

/// SIGKILL to `pid` if it is the stage `binary` (checked in /proc, so a recycled pid is
/// never signalled). True if sent.
fn kill_stage(pid: u32, binary: &str) -> bool {
    let comm = std::fs::read_to_string(format!("/proc/{pid}/comm")).unwrap_or_default();
    // /proc/<pid>/comm holds at most 15 characters of the name.
    let want: String = binary.chars().take(15).collect();
    if comm.trim() != want {
        return false;
    }
    // SAFETY: kill(2) on the pid of a stage the supervisor started for this test's run
    // (its own prefix), verified by name just above.
    unsafe { libc::kill(pid as libc::pid_t, libc::SIGKILL) == 0 }
}

fn u64_at(v: &serde_json::Value, pointer: &str) -> u64 {
    v.pointer(pointer).and_then(serde_json::Value::as_u64).unwrap_or_else(|| panic!("no {pointer} in {v}"))
}

fn pair_at(v: &serde_json::Value, pointer: &str) -> Option<[f64; 2]> {
    let a = v.pointer(pointer)?.as_array()?;
    Some([a.first()?.as_f64()?, a.get(1)?.as_f64()?])
}

/// RMS of q_e − q_ed over `rows`, per joint.
fn exo_err_rms(rows: &[TraceRow]) -> [f64; 2] {
    let mut s = [0.0; 2];
    for r in rows {
        for j in 0..2 {
            s[j] += (r.q_e[j] - r.q_ed[j]).powi(2);
        }
    }
    s.map(|x| (x / rows.len().max(1) as f64).sqrt())
}

/// Maximal runs of cycles not in tracking: (first cycle, first tracking cycle after it
/// or `rows.len()`, whether safe mode was reached).
fn outages(rows: &[TraceRow]) -> Vec<(usize, usize, bool)> {
    let mut out = Vec::new();
    let mut k = 0;
    while k < rows.len() {
        if rows[k].plant_mode != PlantMode::Tracking {
            let a = k;
            let mut safe = false;
            while k < rows.len() && rows[k].plant_mode != PlantMode::Tracking {
                safe |= rows[k].plant_mode == PlantMode::Safe;
                k += 1;
            }
            out.push((a, k, safe));
        } else {
            k += 1;
        }
    }
    out
}

/// Process-level checks common to both runs: the three summaries exist; prints every
/// process's hot-loop allocations and misses and the controller's compute time, and
/// returns (the controller's budget overruns, the hot-loop allocations per process).
fn check_processes(sv: &Supervised) -> (u64, Vec<(&'static str, u64)>) {
    let mut hot_allocations = Vec::new();
    for name in ["observer", "controller", "plant"] {
        let p = sv.process(name);
        let hot = u64_at(&p, "/hot_allocations");
        println!(
            "{name}: hot_allocations {hot}, iceoryx2_loan_allocations {}, cycles {}, misses {}",
            p["iceoryx2_loan_allocations"], p["cycles"], p["misses"]
        );
        hot_allocations.push((name, hot));
    }
    let c = sv.process("controller");
    assert_eq!(c["controller"], "apc-robust", "{c}");
    let us = |k: &str| u64_at(&c, &format!("/compute_ns/{k}")) as f64 / 1e3;
    println!(
        "controller compute time: p50 {:.1} µs, p99 {:.1} µs, p99.9 {:.1} µs, max {:.1} µs",
        us("p50"),
        us("p99"),
        us("p999"),
        us("max")
    );
    let overruns = u64_at(&c, "/misses/budget_overrun");
    let o = sv.process("observer");
    println!(
        "budget overruns: controller {overruns} (of {} samples), observer {}",
        c["cycles"], o["misses"]["budget_overrun"]
    );
    (overruns, hot_allocations)
}

/// Issue 10, real time with encoder sensing: `services/supervise --controller
/// apc-robust --scenario <encoder sensing> --duration-s 30` completes (exit 0), the
/// plant never enters safe mode, no process allocates in its hot loop, the run does
/// not diverge, and the controller overruns its budget at most a handful of times.
/// Prints the controller's compute time and the run's tracking and chatter metrics.
#[test]
fn apc_robust_with_encoder_sensing_runs_30_s_in_real_time_without_safe_mode() {
    let _l = serial();
    let mut sv = Supervised::new("robust-encoder");
    let scenario = sv.scenario(ENCODER_SENSING);
    let sp = scenario.display().to_string();
    sv.start(&["--controller", "apc-robust", "--scenario", &sp, "--duration-s", "30"]);
    let code = sv.wait(Duration::from_secs(150));
    let s = sv.summary();
    println!(
        "exit {code} ({}), cycles {}, in time {}, misses {}, safe-mode entries {}, rearms {}, faults {}",
        s["exit"], s["cycles"], s["in_time"], s["misses"], s["safe_mode_entries"], s["rearms"], s["faults"]
    );
    println!("metrics: {}", s["metrics"]);
    println!(
        "exo_err_rms {:?} rad, tau_con_step_rms {:?} N·m, sense→actuate p99 {} ns",
        pair_at(&s, "/metrics/exo_err_rms"),
        pair_at(&s, "/metrics/tau_con_step_rms"),
        s["sense_to_actuate_ns"]["p99"]
    );
    let (overruns, hot_allocations) = check_processes(&sv);
    assert_eq!(code, 0, "the run did not complete\n{}", sv.logs());
    assert_eq!(s["exit"], "completed", "{s}");
    assert_eq!(s["cycles"], 30_000, "{s}");
    // The sensing really was the encoder's (the effective scenario every process read).
    let eff = Scenario::from_file(&sv.out.join("scenario.toml")).expect("the effective scenario reads back");
    assert_eq!(eff.run.controller, ControllerKind::ApcRobust);
    assert!(eff.estimator_active(ControllerKind::ApcRobust), "the estimator is off: {:?}", eff.estimator);
    assert_eq!(eff.sensor.encoder_counts_per_rev, 65_536);
    assert_eq!(eff.sensor.angle_noise_std_rad, 1e-4);
    assert_eq!(eff.sensor.velocity, VelocitySource::DirtyDerivative);
    // No divergence: no diverged fault, no fatal fault, the metrics measured and finite.
    assert_eq!(u64_at(&s, "/faults/by_kind/diverged"), 0, "{s}");
    assert_eq!(u64_at(&s, "/faults/fatal"), 0, "{s}");
    assert!(s["metrics"]["diverged_at_s"].is_null(), "{}", s["metrics"]);
    let err = pair_at(&s, "/metrics/exo_err_rms").unwrap_or_else(|| panic!("no exo_err_rms: {}", s["metrics"]));
    assert!(err.iter().all(|e| e.is_finite()), "{err:?}");
    let rows = read_trace(&sv.out.join("trace.csv")).unwrap();
    assert_eq!(rows.len(), 30_000);
    assert!(
        rows.iter().all(|r| r.q_e.iter().chain(&r.dq_e).chain(&r.tau_con).all(|v| v.is_finite())),
        "a non-finite state or torque in the trace"
    );
    assert_eq!(
        u64_at(&s, "/safe_mode_entries"),
        0,
        "the plant entered safe mode (faults {}; outages {:?})\n{}",
        s["faults"],
        outages(&rows).iter().take(10).map(|(a, b, _)| (rows[*a].t_s, b - a)).collect::<Vec<_>>(),
        sv.logs()
    );
    for (name, hot) in hot_allocations {
        assert_eq!(hot, 0, "{name} allocated {hot} times in its hot loop");
    }
    assert!(
        overruns <= MAX_CONTROLLER_OVERRUNS,
        "the controller overran its budget {overruns} times (at most {MAX_CONTROLLER_OVERRUNS})"
    );
}

/// Issue 10, faults: a 60 s real-time `apc-robust` run with encoder sensing in which the
/// observer and the controller are each killed (SIGKILL) five times, alternating every
/// 5.5 s from 3 s on — the shipped declaration allows exactly five restarts per 60 s
/// window. The plant never receives a command outside `safety.command_range_nm` (none
/// invalid, none rejected), the ten restarts happen, the plant re-arms after every
/// outage and tracks again (within 0.05 rad RMS over the last second before the next
/// outage and over the last 2 s), and the run completes (exit 0) with no fatal fault.
/// Issue 10's fault requirement. Measured: 10 outages, 0 commands outside the range
/// (the paper's APC in the same run: 175), 0 over-speeds, tracking within 26 mrad RMS
/// in the last second before each next outage. Before the target was held at the
/// exoskeleton's pose in safe mode and its re-approach speed-limited, 400–1300 commands
/// were rejected and three over-speeds stopped the plant at ≈ 8.8 s.
#[test]
fn apc_robust_survives_five_kills_each_of_observer_and_controller_without_rejected_commands() {
    const KILLS_EACH: usize = 5;
    const FIRST_KILL_S: f64 = 3.0;
    const SPACING_S: f64 = 5.5;
    let _l = serial();
    let mut sv = Supervised::new("robust-kills");
    let scenario = sv.scenario(ENCODER_SENSING);
    let sp = scenario.display().to_string();
    sv.start(&["--controller", "apc-robust", "--scenario", &sp, "--duration-s", "60"]);
    assert!(wait_until(Duration::from_secs(60), || sv.log().contains("loop running")), "{}", sv.logs());
    let t0 = Instant::now();
    let mut killed = Vec::new(); // (wall s since the loop started, name, pid, rearms logged before)
    for i in 0..2 * KILLS_EACH {
        let name = if i % 2 == 0 { "observer" } else { "controller" };
        let at = Duration::from_secs_f64(FIRST_KILL_S + SPACING_S * i as f64);
        if let Some(left) = at.checked_sub(t0.elapsed()) {
            std::thread::sleep(left);
        }
        if !sv.running() {
            break;
        }
        // The previous kill of this stage has been answered by a restart (bounded wait).
        let before = killed.iter().filter(|(_, n, _, _)| *n == name).count();
        let restarted = wait_until(Duration::from_secs(10), || sv.restarts_logged(name) >= before);
        assert!(restarted, "{name} was not restarted after kill {before}\n{}", sv.logs());
        let pid = sv.pid_of(name).unwrap_or_else(|| panic!("no pid for {name}\n{}", sv.logs()));
        let binary = format!("exo-{name}");
        let rearms = sv.stage_log("plant").matches("re-armed").count();
        if kill_stage(pid, &binary) {
            killed.push((t0.elapsed().as_secs_f64(), name, pid, rearms));
        }
    }
    let code = sv.wait(Duration::from_secs(120));
    let s = sv.summary();
    for (t, name, pid, rearms) in &killed {
        println!("killed {name} (pid {pid}) at {t:.2} s after the loop started; plant re-arms logged before: {rearms}");
    }
    let plant = &s["processes"]["plant"];
    let invalid = u64_at(&s, "/misses/command_invalid");
    let rejected = u64_at(&s, "/faults/by_kind/command_rejected");
    let (entries, rearms) = (u64_at(&s, "/safe_mode_entries"), u64_at(&s, "/rearms"));
    println!(
        "exit {code} ({}), cycles {}, misses {}, faults {}, restarts {}, safe-mode entries {entries}, rearms {rearms}",
        s["exit"], s["cycles"], s["misses"], s["faults"], s["restarts"]
    );
    println!("commands outside the command range: command_invalid {invalid}, command_rejected {rejected}");
    println!("metrics: {}", s["metrics"]);
    let rows = read_trace(&sv.out.join("trace.csv")).unwrap_or_default();
    let outs = outages(&rows);
    // Per outage: the tracking that follows it, up to the next outage: its first second
    // (the re-arm transient, printed) and its last second (tracking resumed, asserted).
    let mut after = Vec::new();
    for (n, (a, b, safe)) in outs.iter().enumerate() {
        let next = outs.get(n + 1).map_or(rows.len(), |o| o.0);
        let first = (*b < next).then(|| exo_err_rms(&rows[*b..next.min(b + 1000)]));
        let last = (next - b >= 1000).then(|| exo_err_rms(&rows[next - 1000..next]));
        println!(
            "outage {n}: {:.3}–{:.3} s ({} cycles, safe {safe}); then {} cycles of tracking, error RMS over its first second {first:?}, over its last second {last:?} rad",
            rows[*a].t_s,
            rows.get(*b).map_or(f64::NAN, |r| r.t_s),
            b - a,
            next.saturating_sub(*b)
        );
        after.push((n, *a, *b, last));
    }
    let tail = &rows[rows.len().saturating_sub(2000)..];
    let tail_rms = exo_err_rms(tail);
    println!("tracking error RMS over the last 2 s: {tail_rms:?} rad");
    assert_eq!(
        (invalid, rejected),
        (0, 0),
        "the plant received commands beyond the command range or non-finite (invalid, rejected)\n{}",
        sv.logs()
    );
    assert_eq!(code, 0, "the run did not end cleanly\n{}", sv.logs());
    assert_eq!(s["exit"], "completed", "{s}");
    assert_eq!(s["cycles"], 60_000, "{s}");
    assert_eq!(u64_at(&s, "/faults/fatal"), 0, "{}", s["faults"]);
    assert_eq!(killed.len(), 2 * KILLS_EACH, "not every kill was made\n{}", sv.logs());
    assert_eq!(u64_at(&s, "/restarts/observer"), KILLS_EACH as u64, "{}", s["restarts"]);
    assert_eq!(u64_at(&s, "/restarts/controller"), KILLS_EACH as u64, "{}", s["restarts"]);
    assert!(entries >= 2 * KILLS_EACH as u64, "{entries} safe-mode entries for {} kills", 2 * KILLS_EACH);
    assert!(rearms >= entries, "re-armed {rearms} times after {entries} safe-mode entries");
    assert_eq!(rows.len(), 60_000);
    assert!(rows.iter().all(|r| r.tau_con.iter().all(|v| v.is_finite())), "a non-finite applied torque");
    let safe_outages = outs.iter().filter(|o| o.2).count();
    assert!(safe_outages >= 2 * KILLS_EACH, "{safe_outages} outages reached safe mode for {} kills", 2 * KILLS_EACH);
    for (n, a, b, last) in &after {
        assert!(*b < rows.len(), "outage {n} from {} s never ended", rows[*a].t_s);
        // Tracking resumed: over the last second before the next outage (where the plant
        // tracked for at least a second in between).
        if let Some(rms) = last {
            assert!(
                rms.iter().all(|e| *e < TRACKING_RMS_RAD),
                "tracking error RMS {rms:?} rad over the last second of the tracking after outage {n} (re-armed at {} s)",
                rows[*b].t_s
            );
        }
    }
    assert!(tail.iter().all(|r| r.plant_mode == PlantMode::Tracking), "not tracking over the last 2 s");
    assert!(tail_rms.iter().all(|e| *e < TRACKING_RMS_RAD), "tracking error RMS {tail_rms:?} over the last 2 s");
    // Printed, not asserted here: a stage that dies and comes back makes its surviving
    // peers allocate in their loops (measured with the paper's APC too: one observer
    // kill → controller 60, plant 137), a property of the IPC layer, not of the law;
    // the allocation-free loop is asserted by the 30 s run above.
    check_processes(&sv);
    assert_eq!(plant["exit"], "completed", "{plant}");
}
