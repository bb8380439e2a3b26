//! The trust boundary is the user: every iceoryx2 file of a run is owner-only (the one
//! exception, iceoryx2's 16-byte per-prefix node counter, is documented), and the
//! monitor is read-only by construction — attaching it adds subscribers, never a
//! publisher.

use exo_shared::ipc::Ipc;
use exo_shared::params::ControllerKind;
use exo_shared::services::{COMMAND, ESTIMATE, HEALTH, STATE, TRUTH};
use exo_shared::wire::{Health, JointState, PlantTruth, TorqueCommand, TorqueEstimate};
use exo_tests::{Run, scenario, wait_until};
use std::os::unix::fs::PermissionsExt;
use std::time::Duration;

fn counts(ipc: &Ipc) -> [(usize, usize); 5] {
    [
        ipc.port_counts::<JointState>(&STATE).unwrap(),
        ipc.port_counts::<TorqueEstimate>(&ESTIMATE).unwrap(),
        ipc.port_counts::<TorqueCommand>(&COMMAND).unwrap(),
        ipc.port_counts::<PlantTruth>(&TRUTH).unwrap(),
        ipc.port_counts::<Health>(&HEALTH).unwrap(),
    ]
}

#[test]
fn run_files_are_owner_only_and_the_monitor_adds_no_publisher() {
    let s = scenario(ControllerKind::Apc, 0.7, 120.0);
    let mut run = Run::new("trust");
    let sp = run.scenario_file(&s).display().to_string();
    run.start("exo-observer", "observer", &["--scenario", &sp, "--log", "warn"]);
    run.start("exo-controller", "controller", &["--scenario", &sp, "--log", "warn"]);
    run.start("exo-plant", "plant", &["--scenario", &sp, "--log", "warn", "--lockstep"]);
    assert!(wait_until(Duration::from_secs(20), || run.files().len() > 10), "{}", run.logs());
    std::thread::sleep(Duration::from_millis(500));

    for f in run.files() {
        let mode = std::fs::metadata(&f).unwrap().permissions().mode() & 0o777;
        if f.ends_with("global_mgmt") {
            // iceoryx2 0.10 creates its per-prefix node counter world-readable/writable;
            // it holds a 16-byte counter, no data (documented in the README).
            continue;
        }
        assert_eq!(mode & 0o077, 0, "{f} has mode {mode:o}: not owner-only");
    }

    let probe = Ipc::new(&run.prefix, "exo-test-probe").unwrap();
    let before = counts(&probe);
    assert_eq!(before[0].0, 1, "one state publisher (the plant)");
    run.start("exo-monitor", "monitor", &["--headless", "--duration-s", "30"]);
    let attached = wait_until(Duration::from_secs(10), || counts(&probe)[3].1 > before[3].1);
    assert!(attached, "the monitor did not attach\n{}", run.logs());
    let during = counts(&probe);
    for (i, (b, d)) in before.iter().zip(&during).enumerate() {
        assert_eq!(b.0, d.0, "service {i}: the monitor added a publisher");
        assert!(d.1 >= b.1, "service {i}: subscribers");
    }
}
