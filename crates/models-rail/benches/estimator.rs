//! Cost of one step of the conicity estimator.
//!
//! - `rail_step/{dekf,dekf-recurrent,jekf}[+aq]/{rk4,euler}`: one
//!   `ConicityEstimator::step_with_alignment` (16 states, exact track
//!   geometry, 4 sensors, 2 conicities) as the tool runs it — the fast
//!   filter (`estimator::fast_model` on `kalman::small`, at the detected SIMD
//!   level) plus the estimator's excitation gate, divergence monitors and
//!   output;
//! - `rail_filter/{fast,general}/{dekf,dekf-recurrent,jekf}/{rk4,euler}`:
//!   the bare filter step on both paths with one configuration: `fast` is
//!   what `estimator::filter_factory` builds (fixed-size filter on
//!   `FastConicityModel`), `general` the faer filters on the generic
//!   `DiscreteModel` wrapper — the ratio of the two is the fast path's gain.
//!
//! Every step is timed on real data from a converged filter: 2 s of the
//! tangent scenario converge a fresh filter (not timed), the next 8 s are
//! timed step by step, then a fresh filter is converged again. (Cycling
//! over a short record instead would feed the filter a jump at every wrap;
//! after a million wraps adaptive Q does not survive that.)
//!
//! Run: `cargo bench -p models-rail --bench estimator`.

use std::hint::black_box;
use std::time::{Duration, Instant};

use criterion::{Criterion, criterion_group, criterion_main};
use kalman::{Bounds, DualEkf, DualEkfConfig, JointEkf, JointEkfConfig, ParamJacobianMode, diag};
use models_rail::estimator::filter_factory::{self, BoxedFilter};
use models_rail::estimator::{
    AlignmentModel, ConicityEstimator, ConicityModel, ContactModel, DiscreteModel, Discretisation,
    EstimatorConfig, EstimatorSetup, FilterKind, RailParameterProcess, TrackGeometry,
};
use models_rail::simulator::{Scenario, Simulator};

/// One sample: the four sensors and the alignment at the two wheelsets.
type Sample = ([f64; 4], [f64; 2]);

/// Samples that converge a fresh filter before timing starts (2 s).
const WARM: usize = 2000;

fn samples(scenario: &Scenario) -> Vec<Sample> {
    Simulator::new(scenario)
        .expect("simulator")
        .skip(1)
        .map(|s| {
            let s = s.expect("sample");
            (s.measurement.to_array(), s.truth.alignment_m)
        })
        .collect()
}

/// Times `step` on `data[WARM..]` in order, building and converging a
/// fresh state with `make` on `data[..WARM]` (untimed) whenever the data
/// run out.
fn bench_stream<S>(
    group: &mut criterion::BenchmarkGroup<'_, criterion::measurement::WallTime>,
    id: &str,
    data: &[Sample],
    make: impl Fn() -> S,
    mut step: impl FnMut(&mut S, &Sample),
) {
    let mut state: Option<S> = None;
    let mut k = data.len();
    group.bench_function(id, |b| {
        b.iter_custom(|iters| {
            let mut total = Duration::ZERO;
            let mut done = 0u64;
            while done < iters {
                if k == data.len() {
                    let mut s = make();
                    for d in &data[..WARM] {
                        step(&mut s, d);
                    }
                    state = Some(s);
                    k = WARM;
                }
                let s = state.as_mut().expect("state");
                let n = ((iters - done) as usize).min(data.len() - k);
                let t = Instant::now();
                for d in &data[k..k + n] {
                    step(s, black_box(d));
                }
                total += t.elapsed();
                k += n;
                done += n as u64;
            }
            total
        })
    });
}

fn bench(c: &mut Criterion) {
    let mut scenario = Scenario::paper("tangent-1in40").expect("scenario");
    scenario.duration_s = 10.0;
    let data = samples(&scenario);
    assert!(data.len() > 2 * WARM);

    // The estimator as the tool runs it.
    let mut group = c.benchmark_group("rail_step");
    for filter in FilterKind::ALL {
        for (adaptive_q, discretisation) in [
            (false, Discretisation::Rk4),
            (false, Discretisation::Euler),
            (true, Discretisation::Rk4),
        ] {
            let config = EstimatorConfig {
                filter,
                adaptive_q,
                discretisation,
                track_geometry: TrackGeometry::Exact,
                ..Default::default()
            };
            let make = || {
                ConicityEstimator::new(&config, EstimatorSetup::for_scenario(&scenario))
                    .expect("estimator")
            };
            let id = format!("{}/{}", config.estimator_name(), discretisation.name());
            bench_stream(&mut group, &id, &data, make, |est, (y, a)| {
                black_box(est.step_with_alignment(y, *a).expect("step"));
            });
        }
    }
    // The profile estimator (issue 17): 18 states (22 with issue 21's four
    // sensor biases: `profile_bias`), 80 parameters, 6 rows, the EN 15302
    // refresh every 0.1 s included (exact geometry here, as the linear
    // runs above).
    for (id, sensor_bias) in [("profile/rk4", false), ("profile_bias/rk4", true)] {
        let mut config = EstimatorConfig {
            contact: ContactModel::Profile,
            track_geometry: TrackGeometry::Exact,
            ..Default::default()
        };
        config.profile.sensor_bias = sensor_bias;
        let make = || {
            ConicityEstimator::new(&config, EstimatorSetup::for_scenario(&scenario))
                .expect("estimator")
        };
        bench_stream(&mut group, id, &data, make, |est, (y, a)| {
            black_box(est.step_with_alignment(y, *a).expect("step"));
        });
    }
    group.finish();

    // The bare filters, fast and general, on one configuration (the
    // estimator's defaults for the tangent: P_x0 = 10 I, Q and R as its
    // process and sensor noise, P_θ0 = I, 1 % conicity noise, bounds).
    let n = 16;
    let mut q = vec![1e-5; n];
    q[14] = 1e-14;
    q[15] = 1e-7;
    let (p0, q, r) = (
        diag(&vec![10.0; n]),
        diag(&q),
        diag(&[1e-2, 1e-2, 1e-6, 1e-2]),
    );
    let bounds = Bounds::new(vec![0.01; 2], vec![1.0; 2]).expect("bounds");
    let (theta0, pt0, qt) = (
        vec![0.15, 0.15],
        diag(&[1.0, 1.0]),
        diag(&[2.25e-6, 2.25e-6]),
    );
    let dual_config = |mode| {
        DualEkfConfig::new(
            vec![0.0; n],
            p0.clone(),
            q.clone(),
            r.clone(),
            theta0.clone(),
            pt0.clone(),
            qt.clone(),
        )
        .with_param_jacobian(mode)
        .with_bounds(bounds.clone())
    };
    let joint_config = || {
        JointEkfConfig::new(
            vec![0.0; n],
            p0.clone(),
            q.clone(),
            r.clone(),
            theta0.clone(),
            pt0.clone(),
            qt.clone(),
        )
        .with_bounds(bounds.clone())
    };
    let model = |how| {
        let m = ConicityModel::new(&scenario.vehicle, scenario.speed_mps, AlignmentModel::Input)
            .expect("model");
        DiscreteModel::new(m, how)
    };
    let process = || RailParameterProcess::Constant;
    let mut group = c.benchmark_group("rail_filter");
    for how in [Discretisation::Rk4, Discretisation::Euler] {
        for (name, mode) in [
            ("dekf", Some(ParamJacobianMode::Static)),
            ("dekf-recurrent", Some(ParamJacobianMode::Recurrent)),
            ("jekf", None),
        ] {
            for path in ["fast", "general"] {
                let make = || -> BoxedFilter {
                    match (path, mode) {
                        ("fast", Some(mode)) => filter_factory::dual_filter(
                            model(how),
                            process(),
                            dual_config(mode),
                            1e-3,
                        )
                        .expect("filter"),
                        ("fast", None) => filter_factory::joint_filter(
                            model(how),
                            process(),
                            joint_config(),
                            1e-3,
                        )
                        .expect("filter"),
                        (_, Some(mode)) => Box::new(
                            DualEkf::with_parameter_process(
                                model(how),
                                process(),
                                dual_config(mode),
                            )
                            .expect("filter"),
                        ),
                        (_, None) => Box::new(
                            JointEkf::with_parameter_process(model(how), process(), joint_config())
                                .expect("filter"),
                        ),
                    }
                };
                let id = format!("{path}/{name}/{}", how.name());
                bench_stream(&mut group, &id, &data, make, |f, (y, a)| {
                    black_box(f.step(a, 1e-3, y).expect("step"));
                });
            }
        }
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
