//! Hot paths allocate nothing (STYLE.md rule 7): a rover step and a vector-env step, counted with
//! a wrapping global allocator. Built with `harness = false` (see Cargo.toml): a plain `main`, so
//! no test-harness thread allocates while it counts.

#![allow(clippy::unwrap_used, clippy::expect_used)] // a failing test panics
#![allow(unsafe_code)] // a GlobalAlloc impl is unsafe by definition; it only forwards to System

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};

use bekker_env_core::drive::SpeedHold;
use bekker_env_core::rover::{Rover, RoverConfig};
use bekker_env_core::scenario::ScenarioConfig;
use bekker_env_core::terrain::TerrainConfig;
use bekker_env_core::vec_env::{AutoresetMode, VecEnv};

struct Counting;

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);
static SIZES: [AtomicUsize; 16] = [const { AtomicUsize::new(0) }; 16];

// SAFETY: forwards every call to the system allocator unchanged; only counts.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let k = ALLOCATIONS.fetch_add(1, Ordering::SeqCst);
        SIZES[k % 16].store(layout.size(), Ordering::SeqCst);
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: same contract as the caller's.
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn main() {
    stepping_the_rover_allocates_nothing();
    println!("test stepping_the_rover_allocates_nothing ... ok");
    a_split_step_allocates_nothing();
    println!("test a_split_step_allocates_nothing ... ok");
    a_vector_step_of_256_sub_envs_allocates_nothing();
    println!("test a_vector_step_of_256_sub_envs_allocates_nothing ... ok");
    async_send_and_recv_allocate_nothing();
    println!("test async_send_and_recv_allocate_nothing ... ok");
}

fn async_send_and_recv_allocate_nothing() {
    let sc = ScenarioConfig::builtin("paper-ditch")
        .unwrap()
        .with_overrides(r#"{"episode": {"time_limit_s": 1.0}}"#)
        .unwrap();
    for mode in [AutoresetMode::NextStep, AutoresetMode::SameStep] {
        let (n, batch) = (256, 128);
        let mut v = VecEnv::new(sc.clone(), n, 2, mode).unwrap();
        v.async_reset(Some(0)).unwrap();
        let actions: Vec<f64> = (0..batch * 3).map(|k| (k % 7) as f64 / 7.0).collect();
        let mut ids = Vec::with_capacity(batch);
        let cycle = |v: &mut VecEnv, ids: &mut Vec<usize>| {
            let got = v.recv(batch).unwrap();
            ids.clear();
            ids.extend_from_slice(got.env_ids);
            v.send(&actions, ids).unwrap();
        };
        // Warm up: the worker's first batches, the pool's threads, and two autoresets of every
        // sub-env (an episode is 20 steps, two cycles a step), so that the one-off growth of the
        // pool's work queues under this load pattern is behind us.
        for _ in 0..80 {
            cycle(&mut v, &mut ids);
        }
        let before = ALLOCATIONS.load(Ordering::SeqCst);
        for _ in 0..80 {
            cycle(&mut v, &mut ids);
        }
        let after = ALLOCATIONS.load(Ordering::SeqCst);
        // The worker thread is not one of the pool's, so each batch it steps enters the pool as
        // one job pushed on rayon's injector queue (crossbeam's `Injector`), a list of blocks of
        // 63 slots: one 1.5 KB block is allocated every 63 batches (traced with a backtrace in
        // the allocator). Nothing else may allocate: at most one block per 63 cycles, rounded up.
        let injector_blocks = 80_usize.div_ceil(63);
        assert!(
            after - before <= injector_blocks,
            "{mode:?}: {} allocations in 80 send/recv cycles (rayon's injector: at most {})",
            after - before,
            injector_blocks
        );
    }
}

/// The allocations `f` makes.
fn allocations_in(f: impl FnOnce()) -> usize {
    let before = ALLOCATIONS.load(Ordering::SeqCst);
    f();
    ALLOCATIONS.load(Ordering::SeqCst) - before
}

fn stepping_the_rover_allocates_nothing() {
    for json in [
        r#"{"profile": {"family": "slope", "angle_deg": 8.0}}"#,
        r#"{"profile": {"family": "ditch", "start_m": 0.8, "depth_m": 0.1, "top_width_m": 0.6, "wall_angle_deg": 30}}"#,
        r#"{"profile": {"family": "rough", "length_m": 10.0}}"#,
        r#"{"profile": {"family": "step", "start_m": 0.8, "height_m": 0.06, "face_angle_deg": 90, "rigid": true}}"#,
        r#"{"profile": {"family": "rough", "length_m": 10.0, "rocks_per_m": 2.0, "rigid_rock_fraction": 0.5}}"#,
    ] {
        for (ruts, sinks) in [(false, false), (true, false), (false, true), (true, true)] {
            let mut value: serde_json::Value = serde_json::from_str(json).unwrap();
            if sinks {
                value["soil"] = serde_json::json!({"slip_sinkage_exponent": 0.78});
            }
            let cfg: TerrainConfig = serde_json::from_value(value).unwrap();
            let rover_cfg = RoverConfig {
                ruts,
                ..RoverConfig::default()
            };
            let mut rover = Rover::new(rover_cfg, Arc::new(cfg.build(3).unwrap()), 0.0).unwrap();
            let mut hold = SpeedHold::paper(5.0);
            let allocations = allocations_in(|| {
                for _ in 0..4000 {
                    let u = hold.torques(rover.outputs(), 0.005);
                    rover.step(&u, 0.005).unwrap();
                }
            });
            assert_eq!(
                allocations, 0,
                "{json} (ruts {ruts}, slip-sinkage {sinks}): {allocations} allocations in 4000 steps"
            );
            assert!(rover.state().pose.x_m > 0.1, "it drove");
        }
    }
}

/// The step control's split steps allocate nothing either: on soil twenty times softer than
/// `lunar-nominal` under random reversing torques (the case of `tests/rover.rs`'s
/// `split_steps_hold_deep_contacts_under_reversing_torques`), where steps are split.
fn a_split_step_allocates_nothing() {
    use rand::{RngExt, SeedableRng};
    let cfg: TerrainConfig = serde_json::from_str(
        r#"{"profile": {"family": "flat"}, "soil": {"k_c": 70.0, "k_phi": 41000.0}}"#,
    )
    .unwrap();
    let terrain = Arc::new(cfg.build(0).unwrap());
    let mut split = 0;
    for seed in 0..24 {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let mut rover = Rover::new(RoverConfig::default(), Arc::clone(&terrain), 0.0).unwrap();
        let mut u = [0.0; 3];
        let allocations = allocations_in(|| {
            for k in 0..4000 {
                if k % 100 == 0 {
                    u = [0; 3].map(|_| rng.random_range(-5.0..=5.0));
                }
                rover.step(&u, 0.005).unwrap();
            }
        });
        assert_eq!(allocations, 0, "seed {seed}: {allocations} allocations");
        split += rover.split_steps();
    }
    assert!(split > 0, "no step was split");
}

fn a_vector_step_of_256_sub_envs_allocates_nothing() {
    // Short episodes so autoresets happen inside the counted steps, in every mode.
    let sc = ScenarioConfig::builtin("paper-ditch")
        .unwrap()
        .with_overrides(r#"{"episode": {"time_limit_s": 1.0}}"#)
        .unwrap();
    for mode in [AutoresetMode::NextStep, AutoresetMode::SameStep] {
        let mut v = VecEnv::new(sc.clone(), 256, 2, mode).unwrap();
        v.reset(Some(0), None).unwrap();
        let actions: Vec<f64> = (0..256 * 3).map(|k| (k % 7) as f64 / 7.0).collect();
        // Warm up through three episode ends of every sub-env, so that the pool's threads have
        // each stepped, reset and stolen work (rayon's and crossbeam's per-thread state is made
        // on first use, when the machine's load happens to hand a thread its first job).
        for _ in 0..60 {
            v.step(&actions).unwrap();
        }
        let mut episode_ends = 0;
        let before = ALLOCATIONS.load(Ordering::SeqCst);
        for _ in 0..60 {
            v.step(&actions).unwrap();
            episode_ends += v.truncated().iter().filter(|&&t| t).count();
        }
        let after = ALLOCATIONS.load(Ordering::SeqCst);
        // 1 s episodes of 20 steps: the 60 steps cross two or three ends of every sub-env.
        assert!(
            episode_ends >= 2 * 256,
            "{mode:?}: only {episode_ends} ends"
        );
        let sizes: Vec<usize> = (before..after)
            .map(|k| SIZES[k % 16].load(Ordering::SeqCst))
            .collect();
        // The caller is not one of the pool's threads, so each step enters the pool as one job
        // on rayon's injector queue, a list of 63-slot blocks: one 1.5 KB block every 63 steps
        // (as in the asynchronous test below). Nothing else may allocate.
        let injector_blocks = 60_usize.div_ceil(63);
        assert!(
            after - before <= injector_blocks,
            "{mode:?}: {} allocations in 60 steps, sizes {sizes:?} (rayon's injector: at most \
             {injector_blocks})",
            after - before
        );
    }
}
