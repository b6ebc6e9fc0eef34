//! Criterion benchmarks of the wheel–soil kernels: one wheel's force evaluation (fast path, with
//! its partials, and the converged rule), the static sinkage solve, and a 100 000-element batch (rayon, global pool).

#![allow(clippy::unwrap_used, clippy::expect_used)] // a failing benchmark may panic

use std::hint::black_box;

use bekker_env_core::{SoilParams, Wheel, WongReece};
use criterion::{BatchSize, Criterion, Throughput, criterion_group, criterion_main};

fn single_wheel(c: &mut Criterion) {
    let fast = WongReece::fast(Wheel::default(), SoilParams::default()).unwrap();
    let conv = WongReece::converged(Wheel::default(), SoilParams::default()).unwrap();
    let mut group = c.benchmark_group("wheel_forces");
    // The rover's operating point: ~10 mm sinkage at 32.4 N, slip 0.3 (and a braking state).
    for (name, slip) in [("driving", 0.3), ("braking", -0.3)] {
        group.bench_function(format!("fast_8pt/{name}"), |b| {
            b.iter(|| fast.forces_unchecked(black_box(0.0102), black_box(slip)))
        });
    }
    group.bench_function("fast_8pt_with_partials/driving", |b| {
        b.iter(|| fast.forces_and_partials_unchecked(black_box(0.0102), black_box(0.3)))
    });
    group.bench_function("converged_256pt/driving", |b| {
        b.iter(|| conv.forces_unchecked(black_box(0.0102), black_box(0.3)))
    });
    group.finish();

    c.bench_function("solve_sinkage/fast_8pt", |b| {
        b.iter(|| fast.solve_sinkage(black_box(32.4), black_box(0.3)).unwrap())
    });
}

fn batch(c: &mut Criterion) {
    const N: usize = 100_000;
    let model = WongReece::fast(Wheel::default(), SoilParams::default()).unwrap();
    // A deterministic spread over the operating box: z in (0, 0.5 r], slip in [-0.9, 0.99].
    let z: Vec<f64> = (0..N)
        .map(|i| 0.075 * ((i * 7919 % N) as f64 + 1.0) / N as f64)
        .collect();
    let s: Vec<f64> = (0..N)
        .map(|i| -0.9 + 1.89 * ((i * 104_729 % N) as f64) / N as f64)
        .collect();
    let mut group = c.benchmark_group("batch_100k");
    group.throughput(Throughput::Elements(N as u64));
    group.sample_size(20);
    group.bench_function("forces_many", |b| {
        b.iter_batched(
            || (),
            |()| model.forces_many(&z, &s).unwrap(),
            BatchSize::SmallInput,
        )
    });
    group.finish();
}

criterion_group!(benches, single_wheel, batch);
criterion_main!(benches);
