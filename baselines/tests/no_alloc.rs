//! The controllers' hot paths allocate nothing (STYLE.md rule 7): the SMC as the base controller
//! of a residual-mode env step, and a policy acting on a vector env, counted with a wrapping
//! global allocator. `harness = false` (see Cargo.toml): a plain `main`, so no test-harness thread
//! allocates while it counts.

#![allow(clippy::unwrap_used, clippy::expect_used)] // a failing test panics
#![allow(unsafe_code)] // a GlobalAlloc impl is unsafe by definition; it only forwards to System

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use bekker_baselines::config::ControllerConfig;
use bekker_baselines::policy::Policy;
use bekker_env_core::env::Env;
use bekker_env_core::scenario::{ActionMode, ScenarioConfig};
use bekker_env_core::vec_env::{AutoresetMode, VecEnv};

struct Counting;

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

// SAFETY: forwards every call to the system allocator unchanged; only counts.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::SeqCst);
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
    residual_steps_with_the_smc_allocate_nothing();
    println!("test residual_steps_with_the_smc_allocate_nothing ... ok");
    policies_on_a_vector_env_allocate_nothing();
    println!("test policies_on_a_vector_env_allocate_nothing ... ok");
}

fn residual_steps_with_the_smc_allocate_nothing() {
    for name in ["paper-slope", "paper-ditch"] {
        let mut sc = ScenarioConfig::builtin(name).unwrap();
        sc.control.action_mode = ActionMode::Residual;
        let smc = ControllerConfig::by_name("smc").unwrap().build().unwrap();
        let mut env = Env::with_base_controller(sc, smc).unwrap();
        let mut obs = vec![0.0; env.observation_spec().len()];
        env.reset(Some(0), &mut obs).unwrap();
        for _ in 0..50 {
            env.step(&[0.0; 3], &mut obs).unwrap();
        }
        let before = ALLOCATIONS.load(Ordering::SeqCst);
        for _ in 0..200 {
            env.step(&[0.01, -0.01, 0.0], &mut obs).unwrap();
        }
        let count = ALLOCATIONS.load(Ordering::SeqCst) - before;
        assert_eq!(
            count, 0,
            "{name}: {count} allocations in 200 residual steps"
        );
    }
}

fn policies_on_a_vector_env_allocate_nothing() {
    let sc = ScenarioConfig::builtin("paper-ditch").unwrap();
    for name in ControllerConfig::NAMES {
        let mut venv = VecEnv::new(sc.clone(), 64, 2, AutoresetMode::NextStep).unwrap();
        let mut policy = Policy::new(ControllerConfig::by_name(name).unwrap().build().unwrap());
        venv.reset(Some(0), None).unwrap();
        let mut obs = venv.observations().to_vec();
        let mut actions = vec![0.0; 64 * 3];
        // The first call sizes the policy's per-sub-env controllers; the first steps also let the
        // pool's work-stealing deques reach their working size (a one-off growth inside rayon).
        for _ in 0..60 {
            obs.copy_from_slice(venv.observations());
            policy.act_batch(&venv, &obs, &mut actions).unwrap();
            venv.step(&actions).unwrap();
        }
        let (mut in_policy, mut in_step) = (0, 0);
        for _ in 0..100 {
            obs.copy_from_slice(venv.observations());
            let before = ALLOCATIONS.load(Ordering::SeqCst);
            policy.act_batch(&venv, &obs, &mut actions).unwrap();
            let between = ALLOCATIONS.load(Ordering::SeqCst);
            venv.step(&actions).unwrap();
            in_policy += between - before;
            in_step += ALLOCATIONS.load(Ordering::SeqCst) - between;
        }
        // The policy's and the vector step's own code allocate nothing (bekker-env-core's no_alloc
        // test); both run on the vector env's rayon pool, which does, rarely: one small
        // allocation every ~63 parallel calls here, whatever the controller (its work-stealing
        // deques' epoch-based garbage collection).
        assert!(
            in_policy <= 2,
            "{name}: {in_policy} allocations in 100 policy calls"
        );
        assert!(
            in_step <= 2,
            "{name}: {in_step} allocations in 100 vector steps"
        );
    }
}
