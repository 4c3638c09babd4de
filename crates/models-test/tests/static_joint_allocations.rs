//! A counting global allocator shows that `SmallStaticJointEkf` allocates
//! nothing in its calls once it is built: steps (with missing components,
//! a mask, frozen parameters, gated outliers), separate predict and
//! update, the state-covariance reset, a new measurement noise every step
//! (R scaled by a decaying factor, as the railway estimator does after
//! releasing parameters) and failed calls (run without the test harness,
//! so no other thread allocates while we count).

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use kalman::discretize::Rk4;
use kalman::small::SmallStaticJointEkf;
use kalman::{JointEkfConfig, NisWindowConfig, Process, diag};
use models_test::KnotSpring;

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

/// Allocations made by `f`.
fn count(mut f: impl FnMut()) -> usize {
    let before = ALLOCATIONS.load(Ordering::SeqCst);
    f();
    ALLOCATIONS.load(Ordering::SeqCst) - before
}

/// The knot spring with `K` knots (P = K + 2), a boxed filter on it and
/// 2000 steps of its data; returns the allocations counted per call kind.
fn run<const P: usize, const Z: usize>(knots: usize) -> Vec<(String, usize)> {
    let model = Rk4::new(KnotSpring::new(1.0, -1.5, 1.5, knots).unwrap());
    let dt = 0.01;
    let mut theta: Vec<f64> = (0..knots)
        .map(|i| {
            let x = model.inner().knot(i);
            30.0 * x + 20.0 * x * x * x
        })
        .collect();
    theta.extend([0.6, 1.2]);
    // Data, made before counting.
    let (mut x, mut next, mut y) = ([0.2, 0.0], [0.0; 2], [0.0; 2]);
    let data: Vec<([f64; 1], [f64; 2])> = (0..2000)
        .map(|k| {
            let t = k as f64 * dt;
            let u = [25.0 * (1.3 * t).sin() + 12.0 * (3.1 * t).sin()];
            model.predict(&x, &theta, &u, dt, &mut next).unwrap();
            x = next;
            kalman::Measurement::measure(&model, &x, &theta, &mut y).unwrap();
            let mut yk = y;
            if k % 9 == 4 {
                yk[k % 2] = f64::NAN;
            }
            if k % 50 == 25 {
                yk[0] += 5.0; // gated
            }
            (u, yk)
        })
        .collect();
    let config = JointEkfConfig::new(
        vec![0.0, 0.0],
        diag(&[0.1, 0.1]),
        diag(&[1e-9, 1e-6]),
        diag(&[1e-6, 1e-2]),
        vec![0.0; P],
        diag(&[100.0; P]),
        diag(&[1e-8; P]),
    )
    .with_nis_window(NisWindowConfig::new(50));
    let mut f = Box::new(
        SmallStaticJointEkf::<_, _, 2, P, Z, 2>::new(model, config)
            .unwrap()
            .with_innovation_gate(9.21)
            .unwrap(),
    );
    let frozen: Vec<bool> = (0..P).map(|i| i % 3 == 0).collect();
    let thawed = vec![false; P];
    let reset = diag(&[0.1, 0.1]);
    // R times a factor from 300 down to 1 over the first 100 steps, into a
    // matrix made before counting; a wrong-sized R for a failed call.
    let r0 = f.measurement_noise().to_owned();
    let mut scaled = r0.clone();
    let wrong_size = diag(&[1e-6, 1e-2, 1.0]);
    // The first steps outside the count (nothing is lazy, but be fair).
    for (u, y) in &data[..10] {
        f.step(u, dt, y).unwrap();
    }
    let (mut gated, mut r_set) = (0, 0);
    let steps = count(|| {
        for (k, (u, y)) in data[10..].iter().enumerate() {
            if k == 500 {
                f.set_frozen_params(&frozen).unwrap();
            }
            if k == 900 {
                f.set_frozen_params(&thawed).unwrap();
            }
            if k <= 100 || k % 7 == 0 {
                let factor = 1.0 + 299.0 * (1.0 - k as f64 / 100.0).max(0.0);
                for j in 0..2 {
                    for i in 0..2 {
                        scaled[(i, j)] = factor * r0[(i, j)];
                    }
                }
                f.set_measurement_noise(scaled.as_ref()).unwrap();
                r_set += 1;
            }
            let r = match k % 4 {
                0 => {
                    f.predict(u, dt).unwrap();
                    f.update(y).unwrap()
                }
                1 => f.step_masked(u, dt, y, Some(&[true, false])).unwrap(),
                _ => f.step(u, dt, y).unwrap(),
            };
            gated += usize::from(r.gated);
        }
    });
    assert!(gated > 10, "the gate was exercised ({gated})");
    let others = count(|| {
        f.reset_state_covariance(reset.as_ref()).unwrap();
        assert!(f.step(&[f64::NAN], dt, &data[0].1).is_err());
        assert!(f.step(&data[0].0, dt, &[0.0; 3]).is_err());
        assert!(f.set_measurement_noise(wrong_size.as_ref()).is_err());
    });
    assert_eq!(f.measurement_noise(), r0.as_ref());
    vec![
        (format!("P = {P}: 1990 steps, R set in {r_set}"), steps),
        (format!("P = {P}: reset and failed calls"), others),
    ]
}

fn main() {
    let mut results = run::<16, 18>(14);
    results.extend(run::<70, 72>(68));
    let mut failures = Vec::new();
    for (name, n) in results {
        if n == 0 {
            println!("{name}: 0 allocations");
        } else {
            failures.push(format!("{name}: {n} allocations"));
        }
    }
    if !failures.is_empty() {
        eprintln!(
            "allocations in SmallStaticJointEkf calls:\n{}",
            failures.join("\n")
        );
        std::process::exit(1);
    }
}
