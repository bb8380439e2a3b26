//! The pipeline's stage objects composed in one process ([`StagedLoop`]): with every
//! command in time they are `exo-sim`'s loop bit for bit; lost commands make the plant
//! hold, then go safe, then re-arm; a command delayed by a cycle is late, never applied.

use exo_services::sim::ClosedLoop;
use exo_services::staged::{Cut, Fate, StagedLoop};
use exo_shared::params::Scenario;
use exo_shared::trace::{PlantMode, TraceRow};
use exo_shared::wire::MissKind;

fn scenario() -> Scenario {
    let mut s = Scenario::default();
    s.run.patient = 0.7;
    s
}

/// `n` cycles, the command of each cycle in `cut(k)`'s fate.
fn run(n: u64, cut: impl Fn(u64) -> Cut) -> (StagedLoop, Vec<TraceRow>) {
    let mut staged = StagedLoop::new(&scenario()).unwrap();
    let rows = (0..n).map(|k| staged.step(cut(k)).unwrap().1.row).collect();
    (staged, rows)
}

#[test]
fn with_every_command_in_time_the_stages_are_the_in_process_loop() {
    let (staged, rows) = run(300, |_| Cut::NONE);
    assert_eq!(staged.plant.counts().in_time, 300);
    assert_eq!(staged.plant.misses().total(), 0);
    assert!(rows.iter().all(|r| r.plant_mode == PlantMode::Tracking));
    assert_eq!(staged.plant.faults().by_grade(), [0, 0, 0]);
    // The envelope does not touch a nominal run: same bits as exo-sim's loop.
    let mut sim = ClosedLoop::new(&scenario()).unwrap();
    for (k, r) in rows.iter().enumerate() {
        let want = sim.step().unwrap();
        assert_eq!(r.values().map(f64::to_bits), want.values().map(f64::to_bits), "row {k}");
    }
}

#[test]
fn missing_commands_hold_then_go_safe_and_the_plant_rearms() {
    let lost = |k| Cut { command: if (100..110).contains(&k) { Fate::Drop } else { Fate::Deliver }, ..Cut::NONE };
    let (staged, rows) = run(600, lost);
    let modes: Vec<PlantMode> = rows.iter().map(|r| r.plant_mode).collect();
    assert_eq!(modes[100], PlantMode::Hold);
    assert_eq!(modes[101], PlantMode::Hold);
    assert_eq!(modes[102], PlantMode::Safe);
    // Fresh commands from 110 on: 100 of them re-arm at cycle 209.
    assert_eq!(modes[208], PlantMode::Safe);
    assert_eq!(modes[209], PlantMode::Tracking);
    let p = &staged.plant;
    assert_eq!(p.misses().get(MissKind::CommandMissing), 10);
    assert_eq!(p.counts().published, 600);
    assert_eq!(p.counts().in_time + p.misses().total(), 600);
    assert_eq!(p.policy().safe_entries(), 1);
    assert_eq!(p.policy().rearms(), 1);
    // Never a non-finite torque.
    assert!(rows.iter().all(|r| r.tau_con.iter().all(|v| v.is_finite())));
}

#[test]
fn a_command_one_cycle_late_is_reclassified_and_never_applied() {
    let late = |k| Cut { command: if k == 150 { Fate::Late } else { Fate::Deliver }, ..Cut::NONE };
    let (staged, rows) = run(300, late);
    let p = &staged.plant;
    assert_eq!(p.misses().get(MissKind::CommandLate), 1);
    assert_eq!(p.misses().get(MissKind::CommandMissing), 0, "re-classified when it came");
    assert_eq!(p.counts().in_time, 299);
    assert_eq!(rows[150].plant_mode, PlantMode::Hold, "cycle 150 held the last command");
    assert_eq!(rows[150].tau_con, rows[149].tau_con);
    assert_eq!(rows[151].plant_mode, PlantMode::Tracking);
}
