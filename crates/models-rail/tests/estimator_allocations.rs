//! A counting global allocator shows that a step of the conicity estimator
//! allocates nothing once it is built, for every filter (`dekf`,
//! `dekf-recurrent`, `jekf`), with and without adaptive Q, on the fast
//! path the estimator selects (run without the test harness, so no other
//! thread allocates while we count).

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use models_rail::estimator::{
    ConicityEstimator, Discretisation, EstimatorConfig, EstimatorSetup, FilterKind, TrackGeometry,
};
use models_rail::simulator::{Scenario, Simulator};

struct Counting;

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn main() {
    let mut scenario = Scenario::paper("tangent-1in40").expect("scenario");
    scenario.duration_s = 0.3;
    let samples: Vec<_> = Simulator::new(&scenario)
        .expect("simulator")
        .skip(1)
        .map(|s| {
            let s = s.expect("sample");
            (s.measurement.to_array(), s.truth.alignment_m)
        })
        .collect();
    let mut failures = Vec::new();
    for filter in FilterKind::ALL {
        for adaptive_q in [false, true] {
            for discretisation in [Discretisation::Rk4, Discretisation::Euler] {
                let config = EstimatorConfig {
                    filter,
                    adaptive_q,
                    discretisation,
                    track_geometry: TrackGeometry::Exact,
                    ..Default::default()
                };
                let setup = EstimatorSetup::for_scenario(&scenario);
                let mut est = ConicityEstimator::new(&config, setup).expect("estimator");
                // The first steps outside the count (nothing is lazy, but be fair).
                for (y, a) in &samples[..5] {
                    est.step_with_alignment(y, *a).expect("step");
                }
                let before = ALLOCATIONS.load(Ordering::SeqCst);
                for (y, a) in &samples[5..] {
                    std::hint::black_box(est.step_with_alignment(y, *a).expect("step"));
                }
                let n = ALLOCATIONS.load(Ordering::SeqCst) - before;
                let name = format!(
                    "{} ({}, {})",
                    config.estimator_name(),
                    discretisation.name(),
                    est.state_dim()
                );
                if n == 0 {
                    println!("{name}: 0 allocations over {} steps", samples.len() - 5);
                } else {
                    failures.push(format!("{name}: {n} allocations"));
                }
            }
        }
    }
    if !failures.is_empty() {
        eprintln!("allocations in estimator steps:\n{}", failures.join("\n"));
        std::process::exit(1);
    }
}
