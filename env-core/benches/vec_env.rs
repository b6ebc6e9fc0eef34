//! Criterion benchmark of one vector-env step (10 physics substeps per sub-env) of `paper-slope`,
//! for N = 1, 64, 256, 1024 sub-envs on 1 and 2 threads.

#![allow(clippy::unwrap_used, clippy::expect_used)] // a failing benchmark may panic

use bekker_env_core::scenario::ScenarioConfig;
use bekker_env_core::vec_env::{AutoresetMode, VecEnv};
use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};

fn vector_step(c: &mut Criterion) {
    let sc = ScenarioConfig::builtin("paper-slope").unwrap();
    let mut group = c.benchmark_group("vec_env_step");
    group.sample_size(10);
    for n in [1usize, 64, 256, 1024] {
        for threads in [1usize, 2] {
            let mut v = VecEnv::new(sc.clone(), n, threads, AutoresetMode::NextStep).unwrap();
            v.reset(Some(0), None).unwrap();
            let actions = vec![0.6; n * 3];
            group.throughput(Throughput::Elements(n as u64));
            group.bench_with_input(
                BenchmarkId::new(format!("{threads}_threads"), n),
                &n,
                |b, _| b.iter(|| v.step(&actions).unwrap()),
            );
        }
    }
    group.finish();
}

criterion_group!(benches, vector_step);
criterion_main!(benches);
