//! The joint UKF (`filter = "ukf-joint"`, issue 19 item 4) on the paper's
//! tangent scenario against the truth simulator's conicity, and the
//! configurations it refuses.

use models_rail::RailError;
use models_rail::estimator::{ContactModel, EstimatorConfig, FilterKind, TrackGeometry};
use models_rail::simulator::Scenario;
use models_rail::study::paper::{self, RunGroup};
use models_rail::study::{RunMetrics, SimulatedRun, nominal_contact, run_on};

/// The linearised conicity of S1002 on 60E1 1:40 at 3 mm, the truth of
/// the scenario (its `contact.conicity`).
const TRUTH_1IN40: f64 = 0.178;

/// Seeds of this test: none of those the joint EKF's tests use (1–8 for
/// tuning, 4001–4020 in estimator_paper.rs), fixed before any run on them.
const SEEDS: [u64; 3] = [5101, 5102, 5103];

/// The tuned joint-EKF configuration of the tangent tests with the filter
/// swapped: the same model (RK4, recorded track geometry), priors and
/// noises.
fn ukf_config(scenario: &Scenario) -> EstimatorConfig {
    let config = paper::for_scenario(
        paper::tuned(FilterKind::UkfJoint, false),
        scenario,
        RunGroup::Best,
    );
    assert_eq!(config.track_geometry, TrackGeometry::Recorded);
    assert!(!config.adaptive_q);
    config
}

fn run(scenario: &Scenario, config: &EstimatorConfig, seed: u64) -> RunMetrics {
    let nominal = nominal_contact(scenario).unwrap();
    let mut s = scenario.clone();
    s.seed = seed;
    let sim = SimulatedRun::simulate(&s).unwrap();
    run_on(&sim, config, nominal.as_ref(), 1000)
        .unwrap()
        .metrics
}

/// On tangent-1in40 (45 s at 250 km/h) both wheelsets' final conicity
/// lies within 2 % of the truth, stays within 5 % after a convergence time
/// well inside the run, and its σ is honest: the error within 3 σ, and σ
/// itself below 1.5 % of the truth (so the 2 % is not met by an estimate
/// that says it knows nothing).
#[test]
fn joint_ukf_tangent_1in40_within_2_percent() {
    let scenario = Scenario::paper("tangent-1in40").unwrap();
    let config = ukf_config(&scenario);
    assert_eq!(config.filter.name(), "ukf-joint");
    // The joint EKF with the same configuration on the same seeds, printed
    // beside the UKF for docs/results.md (not asserted here: its own tests
    // are in estimator_paper.rs).
    let jekf = paper::for_scenario(
        paper::tuned(FilterKind::Jekf, false),
        &scenario,
        RunGroup::Best,
    );
    for seed in SEEDS {
        let e = run(&scenario, &jekf, seed);
        for i in 0..2 {
            println!(
                "seed {seed} wheelset {} jekf: final {:.4} ± {:.4} ({:.2} % off, {:.2} σ), \
                 within 5 % from {:?} s, {:.1} µs/step",
                i + 1,
                e.final_estimate[i],
                e.final_std[i],
                100.0 * (e.final_estimate[i] - TRUTH_1IN40).abs() / TRUTH_1IN40,
                e.final_normalised_error[i],
                e.convergence_time_s[i],
                1e-3 * e.ns_per_step
            );
        }
        let m = run(&scenario, &config, seed);
        assert!(m.failure.is_none(), "seed {seed}: {:?}", m.failure);
        for i in 0..2 {
            let est = m.final_estimate[i];
            let err = (est - TRUTH_1IN40).abs() / TRUTH_1IN40;
            let z = m.final_normalised_error[i];
            let t = m.convergence_time_s[i];
            println!(
                "seed {seed} wheelset {}: final {est:.4} ± {:.4} ({:.2} % off, {z:.2} σ), \
                 within 5 % from {t:?} s, {:.1} µs/step",
                i + 1,
                m.final_std[i],
                100.0 * err,
                1e-3 * m.ns_per_step
            );
            assert!(
                err < 0.02,
                "seed {seed} wheelset {}: {est} is {:.2} % off",
                i + 1,
                100.0 * err
            );
            assert!(
                z < 3.0 && m.final_std[i] < 0.015 * TRUTH_1IN40,
                "seed {seed} wheelset {}: error {err} is {z} σ, σ = {}",
                i + 1,
                m.final_std[i]
            );
            assert!(
                t.is_some_and(|t| t < 5.0),
                "seed {seed} wheelset {}: within 5 % from {t:?}",
                i + 1
            );
        }
    }
}

/// The UKF adapts no noise: asking for it is a configuration error that
/// names the field, not a run with fixed Q.
#[test]
fn joint_ukf_refuses_adaptive_q_by_name() {
    let err = EstimatorConfig::from_toml_str("filter = \"ukf-joint\"\nadaptive_q = true", "<t>")
        .unwrap_err();
    match &err {
        RailError::InvalidParameter { field, message } => {
            assert_eq!(field, "estimator.adaptive_q");
            assert!(message.contains("does not adapt"), "{message}");
        }
        other => panic!("expected InvalidParameter, got {other:?}"),
    }
    // The default (adaptive_q = false) is what a user writing only the
    // filter gets, and it is what they asked for.
    let c = EstimatorConfig::from_toml_str("filter = \"ukf-joint\"", "<t>").unwrap();
    assert_eq!(c.filter, FilterKind::UkfJoint);
    assert!(!c.adaptive_q);
    assert_eq!(c.estimator_name(), "ukf-joint");
}

/// The profile estimator is a joint EKF whatever the filter; `ukf-joint`
/// with profile contact is refused rather than silently run as the EKF.
#[test]
fn joint_ukf_refuses_profile_contact() {
    let c = EstimatorConfig {
        filter: FilterKind::UkfJoint,
        contact: ContactModel::Profile,
        ..EstimatorConfig::default()
    };
    match c.validate().unwrap_err() {
        RailError::InvalidParameter { field, .. } => assert_eq!(field, "estimator.filter"),
        other => panic!("expected InvalidParameter, got {other:?}"),
    }
}

/// `ALL` stays the paper's three EKFs: the paper study's tables do not
/// change with the UKF's arrival.
#[test]
fn paper_filters_do_not_include_the_ukf() {
    assert!(!FilterKind::ALL.contains(&FilterKind::UkfJoint));
    assert_eq!(FilterKind::ALL.len(), 3);
}
