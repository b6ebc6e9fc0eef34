//! Criterion benchmarks of the simulator: one physics substep, and a 70 s slope climb under the
//! speed hold at the default 5 ms step (14 000 substeps).

#![allow(clippy::unwrap_used, clippy::expect_used)] // a failing benchmark may panic

use std::hint::black_box;
use std::sync::Arc;

use bekker_env_core::drive::SpeedHold;
use bekker_env_core::rover::{Rover, RoverConfig};
use bekker_env_core::terrain::TerrainConfig;
use criterion::{Criterion, criterion_group, criterion_main};

const DT: f64 = 0.005;

fn slope_rover() -> Rover {
    let cfg: TerrainConfig = serde_json::from_str(
        r#"{"profile": {"family": "slope", "run_in_m": 1.0, "angle_deg": 8.0}}"#,
    )
    .unwrap();
    Rover::new(RoverConfig::default(), Arc::new(cfg.build(0).unwrap()), 0.0).unwrap()
}

fn substep(c: &mut Criterion) {
    let mut rover = slope_rover();
    let mut hold = SpeedHold::paper(5.0);
    // Get rolling first so the substep is a typical one.
    for _ in 0..2000 {
        let u = hold.torques(rover.outputs(), DT);
        rover.step(&u, DT).unwrap();
    }
    // Keep climbing under the speed hold: every iteration is one ordinary substep.
    c.bench_function("rover/substep", |b| {
        b.iter(|| {
            let u = hold.torques(rover.outputs(), DT);
            rover.step(black_box(&u), DT).unwrap();
        })
    });
}

fn episode(c: &mut Criterion) {
    let mut group = c.benchmark_group("rover");
    group.sample_size(10);
    group.bench_function("episode_70s_slope", |b| {
        b.iter(|| {
            let mut rover = slope_rover();
            let mut hold = SpeedHold::paper(5.0);
            for _ in 0..14_000 {
                let u = hold.torques(rover.outputs(), DT);
                rover.step(&u, DT).unwrap();
            }
            black_box(rover.state().pose.x_m)
        })
    });
    group.finish();
}

criterion_group!(benches, substep, episode);
criterion_main!(benches);
