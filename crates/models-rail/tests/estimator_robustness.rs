//! The rail estimator on imperfect data (issue 7): a failed step leaves it
//! exactly as it was, a missing sensor sample is predicted over, and the
//! windowed NIS test flags the wheelset whose accelerometer goes bad, and
//! only that one.

use models_rail::RailError;
use models_rail::estimator::{
    ConicityEstimator, EstimatorConfig, EstimatorSetup, StepEstimate, TrackGeometry,
};
use models_rail::simulator::{Sample, Scenario, Simulator};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

fn run(seconds: f64) -> (Scenario, Vec<Sample>) {
    run_seed(seconds, Scenario::paper("tangent-1in40").unwrap().seed)
}

fn run_seed(seconds: f64, seed: u64) -> (Scenario, Vec<Sample>) {
    let mut scenario = Scenario::paper("tangent-1in40").unwrap();
    scenario.duration_s = seconds;
    scenario.seed = seed;
    let samples = Simulator::new(&scenario)
        .unwrap()
        .skip(1)
        .collect::<Result<Vec<_>, _>>()
        .unwrap();
    (scenario, samples)
}

/// The default estimator (dual EKF, excitation gate on, NIS window of
/// `window` steps) with the true alignment as its input.
fn estimator(scenario: &Scenario, window: usize) -> ConicityEstimator {
    let config = EstimatorConfig {
        track_geometry: TrackGeometry::Exact,
        nis_window: window,
        ..EstimatorConfig::default()
    };
    ConicityEstimator::new(&config, EstimatorSetup::for_scenario(scenario)).unwrap()
}

/// Equal to the bit (`Debug` writes floats in shortest round-trip form and
/// shows a filling window's NaN alike on both sides).
fn same(a: &StepEstimate, b: &StepEstimate) -> bool {
    format!("{a:?}") == format!("{b:?}")
}

fn bits(v: &[f64]) -> Vec<u64> {
    v.iter().map(|x| x.to_bits()).collect()
}

#[test]
fn a_failed_step_leaves_the_estimator_as_it_was() {
    let (scenario, samples) = run(1.5);
    let mut failed = estimator(&scenario, 200);
    let mut twin = estimator(&scenario, 200);
    // A NaN alignment is refused by the filter. Fail at the first step,
    // where the excitation gate (its running mean square starts at zero)
    // decides to hold both conicities, and again later: a failed step must
    // neither move the gate's running means (a NaN there would disable the
    // gate for good) nor leave its held flags and the filter's frozen
    // parameters changed.
    for (k, s) in samples.iter().enumerate() {
        let y = s.measurement.to_array();
        if k == 0 || k == 900 {
            let err = failed
                .step_with_alignment(&y, [f64::NAN, s.truth.alignment_m[1]])
                .unwrap_err();
            assert!(
                matches!(
                    err,
                    RailError::Filter(kalman::KalmanError::NonFinite {
                        what: "input u",
                        index: 0
                    })
                ),
                "{err}"
            );
            assert_eq!(failed.steps(), twin.steps());
            assert_eq!(bits(failed.state()), bits(twin.state()));
        }
        let a = failed.step_with_alignment(&y, s.truth.alignment_m).unwrap();
        let b = twin.step_with_alignment(&y, s.truth.alignment_m).unwrap();
        if k == 0 {
            // The gate held (or the test would not see it corrupted).
            assert_eq!(b.conicity_held, [true, true]);
        }
        assert!(same(&a, &b), "step {k}: {a:?}\n{b:?}");
        assert_eq!(bits(failed.state()), bits(twin.state()), "step {k}");
    }
}

#[test]
fn a_missing_sensor_sample_is_predicted_over() {
    let (scenario, samples) = run(10.0);
    let mut gappy = estimator(&scenario, 200);
    let mut whole = estimator(&scenario, 200);
    let mut last = None;
    for (k, s) in samples.iter().enumerate() {
        let mut y = s.measurement.to_array();
        // Every sensor drops out now and then (one sample in 11 misses one
        // sensor), and all four for 20 samples.
        if k % 11 == 0 {
            y[k % 4] = f64::NAN;
        }
        if (5000..5020).contains(&k) {
            y = [f64::NAN; 4];
        }
        let e = gappy.step_with_alignment(&y, s.truth.alignment_m).unwrap();
        let full = whole
            .step_with_alignment(&s.measurement.to_array(), s.truth.alignment_m)
            .unwrap();
        let missing = y.iter().filter(|v| v.is_nan()).count();
        assert_eq!(e.report.dof, 4 - missing, "step {k}");
        assert!(e.conicity.iter().all(|c| c.is_finite()));
        last = Some((e, full));
    }
    // The gaps slow the convergence from the start (at 2 s the estimates
    // still differ by 0.1), but once converged they cost little: after
    // 10 s both are within 1 % of the conicity (0.178) of the gap-free run
    // (the run gives 2·10⁻⁴).
    let (e, full) = last.unwrap();
    for i in 0..2 {
        assert!(
            (e.conicity[i] - full.conicity[i]).abs() < 0.01 * 0.178,
            "{:?} vs {:?}",
            e.conicity,
            full.conicity
        );
    }
}

/// Steps counted once a fault fills a whole window, and how many of them
/// each run flagged: `flagged[run][wheelset]`, `whole_flagged[run]`
/// (the whole-innovation test), run 0 clean, run 1 faulty.
struct FaultCounts {
    counted: usize,
    flagged: [[usize; 2]; 2],
    whole_flagged: [usize; 2],
}

/// Runs the estimator on clean data and on the same data with the leading
/// wheelset's accelerometer given unit-variance noise from step `start`
/// (ten times what the filter assumes), side by side; `each_clean` sees
/// every clean step.
fn clean_and_faulty(
    scenario: &Scenario,
    samples: &[Sample],
    window: usize,
    start: usize,
    mut each_clean: impl FnMut(usize, &StepEstimate),
) -> FaultCounts {
    let mut clean = estimator(scenario, window);
    let mut faulty = estimator(scenario, window);
    let fault = Normal::new(0.0, 1.0).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let mut counts = FaultCounts {
        counted: 0,
        flagged: [[0; 2]; 2],
        whole_flagged: [0; 2],
    };
    for (k, s) in samples.iter().enumerate() {
        let y = s.measurement.to_array();
        let mut y_bad = y;
        if k >= start {
            y_bad[0] += fault.sample(&mut rng);
        }
        let c = clean.step_with_alignment(&y, s.truth.alignment_m).unwrap();
        let f = faulty
            .step_with_alignment(&y_bad, s.truth.alignment_m)
            .unwrap();
        each_clean(k, &c);
        // Count once the fault fills a whole window.
        if k >= start + window {
            counts.counted += 1;
            for (n, e) in counts.flagged.iter_mut().zip([&c, &f]) {
                for (m, flag) in n.iter_mut().zip(e.diverging_wheelset) {
                    *m += usize::from(flag);
                }
            }
            for (n, e) in counts.whole_flagged.iter_mut().zip([&c, &f]) {
                *n += usize::from(e.report.nis_window.is_some_and(|w| w.diverging()));
            }
        }
    }
    counts
}

#[test]
fn a_bad_axle_box_accelerometer_is_flagged_on_its_wheelset_only() {
    // The estimator converges from its starting conicity (0.15) in about
    // 5 s, while every window is flagged; on this run the clean data are
    // flagged again only around 10 s (on the trailing wheelset) and not at
    // all after 11 s.
    let (scenario, samples) = run(16.0);
    let window = 500;
    // From 11 s on the leading wheelset's accelerometer reads with ten
    // times the noise the filter assumes (0.1 m/s²): a loose sensor mount.
    let FaultCounts {
        counted,
        flagged,
        whole_flagged,
    } = clean_and_faulty(&scenario, &samples, window, 11_000, |_, _| {});
    println!(
        "flagged steps of {counted}: clean {:?}, faulty {:?}; whole innovation: clean {}, faulty {}",
        flagged[0], flagged[1], whole_flagged[0], whole_flagged[1]
    );
    // The faulty wheelset is flagged throughout. The other wheelset shares
    // the filter's state, which the bad sensor pulls a little: it may be
    // flagged briefly, but for at most 1 % of the steps (this run: 5 of
    // 4500). (How often clean data are flagged is a rate, over seeds:
    // `false_alarms_and_a_bad_sensor_over_eight_seeds`.)
    assert_eq!(flagged[1][0], counted);
    assert!(flagged[1][1] * 100 <= counted, "{:?}", flagged[1]);
    // The whole-innovation test (the `diverging` column) sees the fault
    // too, without saying where.
    assert_eq!(whole_flagged[1], counted);
}

/// Eight seeds (4001–4008, not used to tune anything), 30 s each. The
/// estimator converges from its starting conicity (0.15) within 2–8 s,
/// while its windows are flagged; on clean data it is then flagged on
/// 0–3 % of the steps per seed and wheelset (pooled over the seeds from
/// 10 s: 1.7 % leading, 1.3 % trailing), which is what the windowed test
/// at 95 % two-sided confidence should do: its upper tail is 2.5 %. The
/// pooled false-alarm rate must stay at or below that nominal level.
///
/// From 20 s on, the leading wheelset's accelerometer reads with ten
/// times the noise the filter assumes (0.1 m/s²): a loose sensor mount.
/// Once the fault fills a whole window, that wheelset is flagged on every
/// step and on every seed, and so is the whole-innovation test (the
/// `diverging` column). The other wheelset shares the filter's state,
/// which the bad sensor pulls: over the eight seeds it is flagged on 2.6 %
/// of those steps against 1.0 % on clean data (on one seed, 4003, on
/// 8.2 % against 1.2 %); the excess, pooled, must stay below 2 % of the
/// steps, a fiftieth of the faulty wheelset's.
#[test]
fn false_alarms_and_a_bad_sensor_over_eight_seeds() {
    let window = 500;
    let settle = 10_000;
    let start = 20_000;
    let mut false_alarms = [0usize; 2];
    let mut clean_steps = 0usize;
    // The other (trailing) wheelset after the fault: flagged steps on the
    // clean and on the faulty data.
    let mut other = [0usize; 2];
    let mut fault_steps = 0usize;
    for seed in 4001..=4008 {
        let (scenario, samples) = run_seed(30.0, seed);
        let FaultCounts {
            counted,
            flagged,
            whole_flagged,
        } = clean_and_faulty(&scenario, &samples, window, start, |k, c| {
            if k >= settle {
                clean_steps += 1;
                for (n, flag) in false_alarms.iter_mut().zip(c.diverging_wheelset) {
                    *n += usize::from(flag);
                }
            }
        });
        println!(
            "seed {seed}: flagged steps of {counted} after the fault: clean {:?}, faulty {:?}; \
             whole innovation: clean {}, faulty {}",
            flagged[0], flagged[1], whole_flagged[0], whole_flagged[1]
        );
        assert_eq!(flagged[1][0], counted, "seed {seed}");
        assert_eq!(whole_flagged[1], counted, "seed {seed}");
        other[0] += flagged[0][1];
        other[1] += flagged[1][1];
        fault_steps += counted;
    }
    let rate = false_alarms.map(|n| n as f64 / clean_steps as f64);
    println!("false alarms on clean data from 10 s: {rate:.4?} of the steps (nominal 0.025)");
    for (i, r) in rate.iter().enumerate() {
        assert!(*r <= 0.025, "wheelset {}: false-alarm rate {r}", i + 1);
    }
    let excess = (other[1] as f64 - other[0] as f64) / fault_steps as f64;
    println!(
        "the other wheelset after the fault: flagged {} (faulty data) against {} (clean) of {fault_steps}",
        other[1], other[0]
    );
    assert!(excess < 0.02, "{excess}");
}
