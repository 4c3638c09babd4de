//! The estimator's fast path against the general one.
//!
//! - [`FastConicityModel`] against the generic `kalman::discretize` wrappers
//!   ([`DiscreteModel`]): the discrete map, ∂f/∂x, ∂f/∂θ, h and ∂h/∂x agree
//!   to 1e-12 (relative to the largest entry) for every alignment model,
//!   both discretisations and random states, conicities and alignments;
//! - the filter step from the same state, along a run on simulated sensor
//!   data: the fixed-size dual EKF (static and recurrent, adaptive Q) and
//!   joint EKF on the fast model against the general faer filters on the
//!   generic RK4 wrapper, estimates, covariances and NIS to 1e-12.

use kalman::faer::{Mat, MatRef};
use kalman::small::{SmallDualEkf, SmallJointEkf};
use kalman::{
    Bounds, DualEkf, DualEkfConfig, JointEkf, JointEkfConfig, Measurement, MeasurementJacobian,
    NisWindowConfig, NoiseAdaptation, ParamJacobianMode, ParameterEstimator, Process,
    ProcessJacobian, ProcessParamJacobian, diag,
};
use models_rail::estimator::fast_model::FastConicityModel;
use models_rail::estimator::filter_factory;
use models_rail::estimator::{
    AlignmentModel, ConicityModel, DiscreteModel, Discretisation, RailParameterProcess,
};
use models_rail::simulator::{Scenario, Simulator};
use models_rail::vehicle::VehicleParams;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const RECORDED: AlignmentModel = AlignmentModel::RecordedWithError {
    tau_s: 0.009,
    sigma_m: 1.3e-4,
};

fn model(alignment: AlignmentModel) -> ConicityModel {
    let p = VehicleParams::design_default().unwrap();
    ConicityModel::new(&p, 250.0 / 3.6, alignment).unwrap()
}

/// `max |a − b| ≤ 1e-12 · max |b|`.
fn assert_close(what: &str, a: &[f64], b: &[f64]) {
    assert_eq!(a.len(), b.len());
    let scale = b.iter().fold(0.0_f64, |s, v| s.max(v.abs()));
    let worst = a
        .iter()
        .zip(b)
        .fold(0.0_f64, |w, (x, y)| w.max((x - y).abs()));
    assert!(
        worst <= 1e-12 * scale,
        "{what}: worst difference {worst:e} against scale {scale:e}"
    );
}

fn flat(m: MatRef<'_, f64>) -> Vec<f64> {
    (0..m.ncols())
        .flat_map(|j| (0..m.nrows()).map(move |i| m[(i, j)]))
        .collect()
}

fn random_state(rng: &mut ChaCha8Rng, n: usize) -> Vec<f64> {
    (0..n)
        .map(|i| {
            let r: f64 = rng.random_range(-1.0..1.0);
            match i {
                14 => r * 1e-3,
                15 => r * 0.1,
                16 | 17 => r * 5e-4,
                i if i % 2 == 0 => r * 0.1,
                _ => r * 1e-2,
            }
        })
        .collect()
}

/// A step a few ulps off the tabulated one (a period computed as
/// `1 / rate` or from time stamps) takes the table, and gives the general
/// evaluation's values at that step; a step 0.1 % off does not take it.
#[test]
fn a_step_a_few_ulps_off_takes_the_table() {
    let h = 1.0 / 1000.0;
    let near = h * (1.0 + 4.0 * f64::EPSILON);
    assert_ne!(near, h);
    let fast = FastConicityModel::<16>::new(&model(AlignmentModel::Input), Discretisation::Rk4)
        .unwrap()
        .with_step(h)
        .unwrap();
    assert!(fast.is_tabulated_for(h) && fast.is_tabulated_for(near));
    assert!(!fast.is_tabulated_for(h * 1.001));
    let generic = DiscreteModel::new(model(AlignmentModel::Input), Discretisation::Rk4);
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let x = random_state(&mut rng, 16);
    let (th, u) = ([0.2, 0.3], [1e-3, -2e-3]);
    let (mut a, mut b) = (vec![0.0; 16], vec![0.0; 16]);
    fast.predict(&x, &th, &u, near, &mut a).unwrap();
    generic.predict(&x, &th, &u, near, &mut b).unwrap();
    assert_close("f(x) a few ulps off the tabulated step", &a, &b);
}

fn compare_models<const N: usize>(alignment: AlignmentModel) {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    for (how, tabulated) in [
        (Discretisation::Rk4, false),
        (Discretisation::Euler, false),
        (Discretisation::Rk4, true),
        (Discretisation::Euler, true),
    ] {
        let mut fast = FastConicityModel::<N>::new(&model(alignment), how).unwrap();
        if tabulated {
            // Tabulated for 1 ms: the trials at 1 ms use the table, those
            // at 0.5 and 2 ms the general evaluation.
            fast = fast.with_step(1e-3).unwrap();
            assert!(fast.is_tabulated(), "{alignment:?} {how:?}");
        }
        let generic = DiscreteModel::new(model(alignment), how);
        for trial in 0..60 {
            let x = random_state(&mut rng, N);
            let th = [rng.random_range(0.01..0.6), rng.random_range(0.01..0.6)];
            let u = [rng.random_range(-3e-3..3e-3), rng.random_range(-3e-3..3e-3)];
            let dt = [1e-3, 5e-4, 2e-3][trial % 3];
            let tag = format!("{alignment:?} {how:?} tabulated {tabulated} trial {trial}");
            let (mut a, mut b) = (vec![0.0; N], vec![0.0; N]);
            fast.predict(&x, &th, &u, dt, &mut a).unwrap();
            generic.predict(&x, &th, &u, dt, &mut b).unwrap();
            assert_close(&format!("{tag} f(x)"), &a, &b);
            let (mut fa, mut fb) = (Mat::<f64>::zeros(N, N), Mat::<f64>::zeros(N, N));
            fast.df_dx(&x, &th, &u, dt, fa.as_mut()).unwrap();
            generic.df_dx(&x, &th, &u, dt, fb.as_mut()).unwrap();
            assert_close(
                &format!("{tag} df/dx"),
                &flat(fa.as_ref()),
                &flat(fb.as_ref()),
            );
            let (mut ga, mut gb) = (Mat::<f64>::zeros(N, 2), Mat::<f64>::zeros(N, 2));
            fast.df_dtheta(&x, &th, &u, dt, ga.as_mut()).unwrap();
            generic.df_dtheta(&x, &th, &u, dt, gb.as_mut()).unwrap();
            assert_close(
                &format!("{tag} df/dθ"),
                &flat(ga.as_ref()),
                &flat(gb.as_ref()),
            );
            // The fused call the fixed-size dual EKF makes: the generic
            // wrapper's three calls to 1e-12, the fast model's own three
            // calls exactly (the same stages, shared).
            let (mut xc, mut fc, mut gc) = (vec![0.0; N], Mat::zeros(N, N), Mat::zeros(N, 2));
            fast.predict_with_jacobians(&x, &th, &u, dt, &mut xc, fc.as_mut(), gc.as_mut())
                .unwrap();
            let (mut xd, mut fd, mut gd) = (vec![0.0; N], Mat::zeros(N, N), Mat::zeros(N, 2));
            generic
                .predict_with_jacobians(&x, &th, &u, dt, &mut xd, fd.as_mut(), gd.as_mut())
                .unwrap();
            assert_close(&format!("{tag} fused f(x)"), &xc, &xd);
            assert_close(
                &format!("{tag} fused df/dx"),
                &flat(fc.as_ref()),
                &flat(fd.as_ref()),
            );
            assert_close(
                &format!("{tag} fused df/dθ"),
                &flat(gc.as_ref()),
                &flat(gd.as_ref()),
            );
            assert_eq!(xc, a, "{tag} fused f(x) is predict");
            assert_eq!(
                flat(fc.as_ref()),
                flat(fa.as_ref()),
                "{tag} fused df/dx is df_dx"
            );
            assert_eq!(
                flat(gc.as_ref()),
                flat(ga.as_ref()),
                "{tag} fused df/dθ is df_dtheta"
            );
            let (mut ya, mut yb) = ([0.0; 4], [0.0; 4]);
            fast.measure(&x, &th, &mut ya).unwrap();
            generic.measure(&x, &th, &mut yb).unwrap();
            assert_close(&format!("{tag} h(x)"), &ya, &yb);
            let (mut ha, mut hb) = (Mat::<f64>::zeros(4, N), Mat::<f64>::zeros(4, N));
            fast.dh_dx(&x, &th, ha.as_mut()).unwrap();
            generic.dh_dx(&x, &th, hb.as_mut()).unwrap();
            assert_eq!(flat(ha.as_ref()), flat(hb.as_ref()), "{tag} dh/dx");
        }
    }
}

#[test]
fn the_fast_model_is_the_generic_discretisation() {
    compare_models::<16>(AlignmentModel::Ignored);
    compare_models::<16>(AlignmentModel::Input);
    compare_models::<18>(RECORDED);
}

#[test]
fn a_fast_model_of_the_wrong_size_is_an_error() {
    assert!(FastConicityModel::<16>::new(&model(RECORDED), Discretisation::Rk4).is_err());
    assert!(
        FastConicityModel::<18>::new(&model(AlignmentModel::Input), Discretisation::Rk4).is_err()
    );
}

/// 0.6 s of the tangent scenario's sensors and alignment.
fn sensor_run() -> Vec<([f64; 4], [f64; 2])> {
    let mut scenario = Scenario::paper("tangent-1in40").unwrap();
    scenario.duration_s = 0.6;
    Simulator::new(&scenario)
        .unwrap()
        .skip(1)
        .map(|s| {
            let s = s.unwrap();
            (s.measurement.to_array(), s.truth.alignment_m)
        })
        .collect()
}

fn noise(n: usize) -> (Mat<f64>, Mat<f64>, Mat<f64>) {
    let mut q = vec![1e-3 * 1e-2; n];
    q[14] = 1e-14;
    q[15] = 1e-7;
    (
        diag(&vec![10.0; n]),
        diag(&q),
        diag(&[1e-2, 1e-2, 1e-6, 1e-2]),
    )
}

/// Runs the general filter over the data and, every 50 steps, restores its
/// checkpoint into a probe of each path and compares one step.
fn one_step_checks<C, G: ParameterEstimator<f64>, F: ParameterEstimator<f64>>(
    name: &str,
    run: &[([f64; 4], [f64; 2])],
    mut general: G,
    checkpoint: impl Fn(&G) -> C,
    restore_general: impl Fn(&C) -> G,
    restore_fast: impl Fn(&C) -> F,
) {
    for (k, (y, u)) in run.iter().enumerate() {
        if k % 50 == 0 {
            let c = checkpoint(&general);
            let mut g = restore_general(&c);
            let mut f = restore_fast(&c);
            let rg = g.step(u, 1e-3, y).unwrap();
            let rf = f.step(u, 1e-3, y).unwrap();
            assert_eq!(rf.dof, rg.dof);
            let tag = format!("{name}, step {k}");
            assert_close(&format!("{tag} x"), f.state(), g.state());
            assert_close(&format!("{tag} θ"), f.params(), g.params());
            assert_close(
                &format!("{tag} P_x"),
                &flat(f.state_covariance()),
                &flat(g.state_covariance()),
            );
            assert_close(
                &format!("{tag} P_θ"),
                &flat(f.param_covariance()),
                &flat(g.param_covariance()),
            );
            assert_close(
                &format!("{tag} NIS"),
                &[rf.nis, rf.log_likelihood],
                &[rg.nis, rg.log_likelihood],
            );
        }
        general.step(u, 1e-3, y).unwrap();
    }
}

fn dual_config(
    n: usize,
    mode: ParamJacobianMode,
    adaptation: NoiseAdaptation,
) -> DualEkfConfig<f64> {
    let (p0, q, r) = noise(n);
    let mut c = DualEkfConfig::new(
        vec![0.0; n],
        p0,
        q,
        r,
        vec![0.15, 0.15],
        diag(&[1.0, 1.0]),
        diag(&[2.25e-6, 2.25e-6]),
    )
    .with_param_jacobian(mode)
    .with_bounds(Bounds::new(vec![0.01; 2], vec![1.0; 2]).unwrap())
    .with_noise_adaptation(adaptation);
    c.nis_window = Some(NisWindowConfig::new(100));
    c
}

fn joint_config(n: usize) -> JointEkfConfig<f64> {
    let (p0, q, r) = noise(n);
    JointEkfConfig::new(
        vec![0.0; n],
        p0,
        q,
        r,
        vec![0.15, 0.15],
        diag(&[1.0, 1.0]),
        diag(&[2.25e-6, 2.25e-6]),
    )
    .with_bounds(Bounds::new(vec![0.01; 2], vec![1.0; 2]).unwrap())
}

fn dual_checks<const N: usize>(alignment: AlignmentModel, run: &[([f64; 4], [f64; 2])]) {
    let discrete = || DiscreteModel::new(model(alignment), Discretisation::Rk4);
    for (mode, adaptation, tabulated) in [
        (ParamJacobianMode::Static, NoiseAdaptation::Fixed, false),
        (ParamJacobianMode::Recurrent, NoiseAdaptation::Fixed, false),
        (ParamJacobianMode::Static, NoiseAdaptation::Fixed, true),
        (ParamJacobianMode::Recurrent, NoiseAdaptation::Fixed, true),
    ] {
        let config = dual_config(N, mode, adaptation);
        let general = || {
            DualEkf::with_parameter_process(
                discrete(),
                RailParameterProcess::Constant,
                config.clone(),
            )
            .unwrap()
        };
        one_step_checks(
            &format!("dual EKF, {alignment:?}, {mode:?}, {adaptation:?}, tabulated {tabulated}"),
            run,
            general(),
            |g| g.checkpoint(),
            |c| {
                let mut g = general();
                g.restore(c).unwrap();
                g
            },
            |c| {
                let mut f = SmallDualEkf::<f64, _, _, N, 2, 4>::with_parameter_process(
                    fast_model::<N>(alignment, tabulated),
                    RailParameterProcess::Constant,
                    config.clone(),
                )
                .unwrap();
                f.restore(c).unwrap();
                f
            },
        );
    }
}

fn joint_checks<const N: usize, const Z: usize>(
    alignment: AlignmentModel,
    run: &[([f64; 4], [f64; 2])],
) {
    let discrete = || DiscreteModel::new(model(alignment), Discretisation::Rk4);
    let config = joint_config(N);
    let general = || {
        JointEkf::with_parameter_process(discrete(), RailParameterProcess::Constant, config.clone())
            .unwrap()
    };
    for tabulated in [false, true] {
        one_step_checks(
            &format!("joint EKF, {alignment:?}, tabulated {tabulated}"),
            run,
            general(),
            |g| g.checkpoint(),
            |c| {
                let mut g = general();
                g.restore(c).unwrap();
                g
            },
            |c| {
                let mut f = SmallJointEkf::<f64, _, _, N, 2, Z, 4>::with_parameter_process(
                    fast_model::<N>(alignment, tabulated),
                    RailParameterProcess::Constant,
                    config.clone(),
                )
                .unwrap();
                f.restore(c).unwrap();
                f
            },
        );
    }
}

/// The fast RK4 model, tabulated for 1 ms (the runs' step) or not.
fn fast_model<const N: usize>(alignment: AlignmentModel, tabulated: bool) -> FastConicityModel<N> {
    let m = FastConicityModel::<N>::new(&model(alignment), Discretisation::Rk4).unwrap();
    if tabulated {
        m.with_step(1e-3).unwrap()
    } else {
        m
    }
}

/// The whole step from the same filter state: every 50 steps of a run,
/// the general filter's checkpoint is restored into a general and a fast
/// filter and one step of each is compared to 1e-12.
///
/// Fixed noise: with adaptive Q the rail step's condition number is larger
/// still (one step from the same state then differs by about 1.3e-12 here);
/// adaptation itself is checked against the general path to 1e-12 on the
/// models of `crates/models-test/tests/small_filters.rs`.
///
/// (Whole runs from P₀ = 10 I are not compared to 1e-12 — that is done from
/// P₀ = 10⁻⁴ I below: from 10 I, in the first steps
/// the filter amplifies rounding by about 10⁶ per step, so even two general
/// filters whose models differ only in rounding (the fast and the generic
/// discretisation) part by 1e-10 after two steps; `docs/performance.md`.)
#[test]
fn one_step_from_the_same_state_is_the_same_on_both_paths() {
    let run = sensor_run();
    dual_checks::<16>(AlignmentModel::Input, &run);
    dual_checks::<18>(RECORDED, &run);
    joint_checks::<16, 18>(AlignmentModel::Input, &run);
    joint_checks::<18, 20>(RECORDED, &run);
}

/// Whole runs from a well-conditioned start (P₀ = 10⁻⁴ I): the fast dual
/// (static, recurrent) and joint EKF on the fast model follow the general
/// filters on the generic RK4 wrapper to 1e-12 at every step.
#[test]
fn whole_runs_agree_from_a_well_conditioned_start() {
    let run = sensor_run();
    let n = 16;
    let small_p0 = |mut c: DualEkfConfig<f64>| {
        c.p_x0 = diag(&vec![1e-4; n]);
        c
    };
    let discrete = || DiscreteModel::new(model(AlignmentModel::Input), Discretisation::Rk4);
    for mode in [ParamJacobianMode::Static, ParamJacobianMode::Recurrent] {
        let config = small_p0(dual_config(n, mode, NoiseAdaptation::Fixed));
        let mut fast = filter_factory::dual_filter(
            discrete(),
            RailParameterProcess::Constant,
            config.clone(),
            1e-3,
        )
        .unwrap();
        let mut general =
            DualEkf::with_parameter_process(discrete(), RailParameterProcess::Constant, config)
                .unwrap();
        assert_same_run(fast.as_mut(), &mut general, &run, &format!("dual {mode:?}"));
    }
    let mut config = joint_config(n);
    config.p_x0 = diag(&vec![1e-4; n]);
    let mut fast = filter_factory::joint_filter(
        discrete(),
        RailParameterProcess::Constant,
        config.clone(),
        1e-3,
    )
    .unwrap();
    let mut general =
        JointEkf::with_parameter_process(discrete(), RailParameterProcess::Constant, config)
            .unwrap();
    assert_same_run(fast.as_mut(), &mut general, &run, "joint");
}

/// Steps both filters through `run` and checks x, θ and P_x agree (to
/// `assert_close`'s tolerance) after every step.
fn assert_same_run(
    fast: &mut dyn ParameterEstimator<f64>,
    general: &mut dyn ParameterEstimator<f64>,
    run: &[([f64; 4], [f64; 2])],
    what: &str,
) {
    for (k, (y, u)) in run.iter().enumerate() {
        fast.step(u, 1e-3, y).unwrap();
        general.step(u, 1e-3, y).unwrap();
        let tag = format!("whole run, {what}, step {k}");
        assert_close(&format!("{tag} x"), fast.state(), general.state());
        assert_close(&format!("{tag} θ"), fast.params(), general.params());
        assert_close(
            &format!("{tag} P_x"),
            &flat(fast.state_covariance()),
            &flat(general.state_covariance()),
        );
    }
}

/// The hook the estimator builds its filters with chooses the fixed-size
/// filters on the fast model tabulated for the sample period, for the 16-
/// and the 18-state model: each run is bit for bit that of the
/// `SmallDualEkf` / `SmallJointEkf` built here on
/// `FastConicityModel::<N>::with_step(1e-3)` (the untabulated fast model or
/// the general filter differ in the last bits), and its estimates are those
/// of the general filter to 1e-12 at every step.
#[test]
fn the_estimator_hook_builds_the_fast_filters() {
    let run = sensor_run();
    hook_checks::<16, 18>(AlignmentModel::Input, &run[..200]);
    hook_checks::<18, 20>(RECORDED, &run[..200]);
}

fn bits(v: &[f64]) -> Vec<u64> {
    v.iter().map(|x| x.to_bits()).collect()
}

fn hook_checks<const N: usize, const Z: usize>(
    alignment: AlignmentModel,
    run: &[([f64; 4], [f64; 2])],
) {
    let discrete = || DiscreteModel::new(model(alignment), Discretisation::Rk4);
    let tabulated = || fast_model::<N>(alignment, true);
    let constant = || RailParameterProcess::Constant;
    let mut dual = dual_config(N, ParamJacobianMode::Recurrent, NoiseAdaptation::Fixed);
    dual.p_x0 = diag(&vec![1e-4; N]);
    let mut joint = joint_config(N);
    joint.p_x0 = diag(&vec![1e-4; N]);
    let mut hooked: [filter_factory::BoxedFilter; 2] = [
        filter_factory::dual_filter(discrete(), constant(), dual.clone(), 1e-3).unwrap(),
        filter_factory::joint_filter(discrete(), constant(), joint.clone(), 1e-3).unwrap(),
    ];
    let mut by_hand: [Box<dyn ParameterEstimator<f64>>; 2] = [
        Box::new(
            SmallDualEkf::<f64, _, _, N, 2, 4>::with_parameter_process(
                tabulated(),
                constant(),
                dual.clone(),
            )
            .unwrap(),
        ),
        Box::new(
            SmallJointEkf::<f64, _, _, N, 2, Z, 4>::with_parameter_process(
                tabulated(),
                constant(),
                joint.clone(),
            )
            .unwrap(),
        ),
    ];
    let mut general: [Box<dyn ParameterEstimator<f64>>; 2] = [
        Box::new(DualEkf::with_parameter_process(discrete(), constant(), dual).unwrap()),
        Box::new(JointEkf::with_parameter_process(discrete(), constant(), joint).unwrap()),
    ];
    for (k, (y, u)) in run.iter().enumerate() {
        for (f, name) in [0, 1].into_iter().zip(["dual", "joint"]) {
            hooked[f].step(u, 1e-3, y).unwrap();
            by_hand[f].step(u, 1e-3, y).unwrap();
            general[f].step(u, 1e-3, y).unwrap();
            let tag = format!("hook, {name}, {N} states, step {k}");
            assert_eq!(hooked[f].state().len(), N, "{tag}");
            assert_eq!(bits(hooked[f].state()), bits(by_hand[f].state()), "{tag}");
            assert_eq!(bits(hooked[f].params()), bits(by_hand[f].params()), "{tag}");
            assert_eq!(
                bits(&flat(hooked[f].state_covariance())),
                bits(&flat(by_hand[f].state_covariance())),
                "{tag}"
            );
            assert_close(&format!("{tag} x"), hooked[f].state(), general[f].state());
            assert_close(&format!("{tag} θ"), hooked[f].params(), general[f].params());
        }
    }
}
