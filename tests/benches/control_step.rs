//! One full control step of the in-process loop: plant (25 RK4 sub-steps, 100
//! right-hand-side evaluations) + HTMO + controller, per law. The goal is ≥ 100 000
//! steps/s per core (≤ 10 µs per step); the README reports the measured figure.
//!
//!   cargo bench -p exo-tests --bench control_step

use criterion::{Criterion, criterion_group, criterion_main};
use exo_services::sim::ClosedLoop;
use exo_shared::params::ControllerKind;
use exo_tests::scenario;
use std::hint::black_box;

fn control_step(c: &mut Criterion) {
    let mut g = c.benchmark_group("control_step");
    for kind in [ControllerKind::Apc, ControllerKind::Lqr, ControllerKind::Aansmc] {
        let mut lp = ClosedLoop::new(&scenario(kind, 0.7, 10.0)).unwrap();
        // Past the start-up ramp: steady gait.
        for _ in 0..1500 {
            lp.step().unwrap();
        }
        g.bench_function(kind.name(), |b| b.iter(|| black_box(lp.step().unwrap())));
    }
    g.finish();
}

criterion_group!(benches, control_step);
criterion_main!(benches);
