//! A counting global allocator shows that the filter steps allocate
//! nothing once the filter is built (run without the test harness, so no
//! other thread allocates while we count).

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use kalman::{
    DualEkf, Ekf, EkfConfig, JointEkf, NisWindowConfig, NoiseAdaptation, NumericJacobians,
    ParamJacobianMode, diag,
};
use models_test::ConstantVelocity;

mod common;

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

fn main() {
    let p = common::msd_problem(2.0, 7);
    let ys = &p.traj.measurements;
    let adaptive = NoiseAdaptation::AdaptiveQR { alpha: 0.975 };
    let window = NisWindowConfig::new(100);
    let mut failures = Vec::new();
    let mut check = |name: &str, n: usize| {
        if n == 0 {
            println!("{name}: 0 allocations over {} steps", ys.len());
        } else {
            failures.push(format!("{name}: {n} allocations"));
        }
    };

    // EKF on the constant-velocity model, with NaN gaps, adaptation and the
    // NIS window, and the same with numeric Jacobians.
    let cv = ConstantVelocity::new(2).unwrap();
    let config = EkfConfig::new(
        vec![0.0; 4],
        diag(&[1.0; 4]),
        cv.process_noise(0.01, 0.1),
        diag(&[0.01, 0.01]),
    )
    .with_noise_adaptation(adaptive)
    .with_nis_window(window);
    let mut ekf = Ekf::new(cv, config.clone()).unwrap();
    let mut numeric = Ekf::new(NumericJacobians::new(cv), config.clone()).unwrap();
    let repair = kalman::CovarianceRepair::EigenvalueFloor { min_variance: 1e-3 };
    let mut repaired = Ekf::new(cv, config.with_covariance_repair(repair)).unwrap();
    let y_cv = |k: usize| {
        let t = k as f64 * 0.01;
        if k.is_multiple_of(17) {
            [f64::NAN, t]
        } else {
            [t, 0.5 * t]
        }
    };
    check(
        "ekf",
        count(|| {
            for k in 0..ys.len() {
                ekf.step(&[], 0.01, &y_cv(k)).unwrap();
            }
        }),
    );
    check(
        "ekf (numeric Jacobians)",
        count(|| {
            for k in 0..ys.len() {
                numeric.step(&[], 0.01, &y_cv(k)).unwrap();
            }
        }),
    );

    check(
        "ekf (covariance repair on: an eigendecomposition per step)",
        count(|| {
            for k in 0..ys.len() {
                repaired.step(&[], 0.01, &y_cv(k)).unwrap();
            }
        }),
    );

    // Dual EKF (both variants) and joint EKF on the mass–spring–damper.
    for mode in [ParamJacobianMode::Static, ParamJacobianMode::Recurrent] {
        let config = common::msd_dual_config(&p)
            .with_param_jacobian(mode)
            .with_noise_adaptation(adaptive)
            .with_nis_window(window);
        let mut dual = DualEkf::new(common::msd_model(), config).unwrap();
        check(
            &format!("dual ekf ({mode:?})"),
            count(|| {
                for (k, y) in ys.iter().enumerate() {
                    dual.step(&common::msd_force(k, p.dt), p.dt, y).unwrap();
                }
            }),
        );
    }
    let config = common::msd_joint_config(&p)
        .with_noise_adaptation(adaptive)
        .with_nis_window(window);
    let mut joint = JointEkf::new(common::msd_model(), config).unwrap();
    check(
        "joint ekf",
        count(|| {
            for (k, y) in ys.iter().enumerate() {
                joint.step(&common::msd_force(k, p.dt), p.dt, y).unwrap();
            }
        }),
    );

    // The sigma-point filters (paths written out so the imports above stay
    // as they are): the UKF on both backends with NaN gaps and the NIS
    // window, predict and update called apart, and the joint and dual UKF
    // on the mass–spring–damper.
    let sp = |n| kalman::SigmaPoints::new(n, 1.0, 2.0, 0.0).unwrap();
    let config = EkfConfig::new(
        vec![0.0; 4],
        diag(&[1.0; 4]),
        cv.process_noise(0.01, 0.1),
        diag(&[0.01, 0.01]),
    )
    .with_nis_window(window);
    let mut ukf = kalman::Ukf::new(cv, config.clone(), sp(4)).unwrap();
    let mut small_ukf = kalman::SmallUkf::<f64, _, 4, 2>::new(cv, config, sp(4)).unwrap();
    check(
        "ukf",
        count(|| {
            for k in 0..ys.len() {
                ukf.step(&[], 0.01, &y_cv(k)).unwrap();
                ukf.predict(&[], 0.01).unwrap();
                ukf.update_masked(&y_cv(k), Some(&[true, false])).unwrap();
            }
        }),
    );
    check(
        "small ukf",
        count(|| {
            for k in 0..ys.len() {
                small_ukf.step(&[], 0.01, &y_cv(k)).unwrap();
            }
        }),
    );
    let config = common::msd_joint_config(&p).with_nis_window(window);
    let mut joint_ukf = kalman::JointUkf::new(common::msd_model(), config, sp(4)).unwrap();
    check(
        "joint ukf",
        count(|| {
            for (k, y) in ys.iter().enumerate() {
                joint_ukf
                    .step(&common::msd_force(k, p.dt), p.dt, y)
                    .unwrap();
            }
        }),
    );
    let config = common::msd_dual_config(&p).with_nis_window(window);
    let mut dual_ukf = kalman::DualUkf::new(common::msd_model(), config, sp(2), sp(2)).unwrap();
    check(
        "dual ukf",
        count(|| {
            for (k, y) in ys.iter().enumerate() {
                dual_ukf.step(&common::msd_force(k, p.dt), p.dt, y).unwrap();
            }
        }),
    );

    if !failures.is_empty() {
        eprintln!("allocations in filter steps:\n{}", failures.join("\n"));
        std::process::exit(1);
    }
}
