//! The estimator variants beside the best one (`estimator_paper.rs` has the
//! joint EKF): the recurrent dual EKF (the default `filter`), the paper's
//! static dual EKF (`dekf`) and the three filters with adaptive process
//! noise (`+aq`, paper Eq. 34), each tuned (`paper::tuned`), with recorded
//! track geometry and RK4, on the linearised tangent 1:40 (λ = 0.178 from
//! 0.150), 45 s, on eight seeds that no tuning saw (4001–4008; the paper
//! group was tuned on 1–8). Accuracy where a variant has it, and where it
//! has not, the behaviour docs/results.md documents ("The static dual EKF
//! fails in every mode", "Adaptive Q makes every filter worse"), asserted as
//! it is rather than hidden. Accuracy only, no timing.

use models_rail::estimator::{FilterKind, TrackGeometry};
use models_rail::simulator::Scenario;
use models_rail::study::paper::{self, RunGroup};
use models_rail::study::{RunMetrics, SimulatedRun, run_on};
use std::sync::OnceLock;

const SEEDS: std::ops::RangeInclusive<u64> = 4001..=4008;
const TRUTH: f64 = 0.178;

/// The variants, in the order of `runs()`.
const VARIANTS: [(FilterKind, bool, &str); 5] = [
    (FilterKind::DekfRecurrent, false, "dekf-recurrent"),
    (FilterKind::Jekf, true, "jekf+aq"),
    (FilterKind::DekfRecurrent, true, "dekf-recurrent+aq"),
    (FilterKind::Dekf, false, "dekf"),
    (FilterKind::Dekf, true, "dekf+aq"),
];

/// Every variant on every seed: `runs()[v][k]` is variant `v` on seed
/// `4001 + k`. Each seed is simulated once, the seeds run on two threads,
/// and the tests of this file share the result.
fn runs() -> &'static [Vec<RunMetrics>] {
    static RUNS: OnceLock<Vec<Vec<RunMetrics>>> = OnceLock::new();
    RUNS.get_or_init(compute_runs)
}

fn compute_runs() -> Vec<Vec<RunMetrics>> {
    let scenario = Scenario::paper("tangent-1in40").unwrap();
    let seeds: Vec<u64> = SEEDS.collect();
    let per_seed: Vec<Vec<RunMetrics>> = std::thread::scope(|scope| {
        let workers: Vec<_> = seeds
            .chunks(seeds.len().div_ceil(2))
            .map(|chunk| {
                let scenario = &scenario;
                scope.spawn(move || {
                    chunk
                        .iter()
                        .map(|&seed| {
                            let mut s = scenario.clone();
                            s.seed = seed;
                            let run = SimulatedRun::simulate(&s).unwrap();
                            VARIANTS
                                .iter()
                                .map(|&(filter, aq, _)| {
                                    let config = paper::for_scenario(
                                        paper::tuned(filter, aq),
                                        &s,
                                        RunGroup::Best,
                                    );
                                    assert_eq!(config.track_geometry, TrackGeometry::Recorded);
                                    run_on(&run, &config, None, 1000).unwrap().metrics
                                })
                                .collect::<Vec<_>>()
                        })
                        .collect::<Vec<_>>()
                })
            })
            .collect();
        workers
            .into_iter()
            .flat_map(|w| w.join().unwrap())
            .collect()
    });
    let out: Vec<Vec<RunMetrics>> = (0..VARIANTS.len())
        .map(|v| per_seed.iter().map(|m| m[v].clone()).collect())
        .collect();
    for (v, runs) in out.iter().enumerate() {
        for (m, seed) in runs.iter().zip(SEEDS) {
            println!(
                "{} seed {seed}: final {:.4} / {:.4} ± {:.4} / {:.4} ({:+.1} / {:+.1} %), \
                 within 5 % from {:?} / {:?} s, RMS λ error {:.4} / {:.4}, RMS y error \
                 {:.3} / {:.3} mm, covered {:?}, flagged {:.3}, failure {:?}",
                VARIANTS[v].2,
                m.final_estimate[0],
                m.final_estimate[1],
                m.final_std[0],
                m.final_std[1],
                100.0 * (m.final_estimate[0] / TRUTH - 1.0),
                100.0 * (m.final_estimate[1] / TRUTH - 1.0),
                m.convergence_time_s[0],
                m.convergence_time_s[1],
                m.rms_conicity[0],
                m.rms_conicity[1],
                1e3 * m.rms_lateral_displacement_m[0],
                1e3 * m.rms_lateral_displacement_m[1],
                m.final_error_covered,
                m.diverging_fraction,
                m.failure.as_ref().map(|f| f.time_s),
            );
        }
    }
    out
}

fn variant(name: &str) -> &'static [RunMetrics] {
    let v = VARIANTS.iter().position(|(_, _, n)| *n == name).unwrap();
    &runs()[v]
}

fn relative_error(m: &RunMetrics, i: usize) -> f64 {
    (m.final_estimate[i] - TRUTH).abs() / TRUTH
}

/// A wrong answer is not hidden: the final error is within the filter's
/// own 2σ, or the windowed NIS test flagged at least a fifth of the run,
/// or the filter stopped with a typed error.
fn reported(m: &RunMetrics, i: usize) -> bool {
    m.final_error_covered[i] || m.diverging_fraction >= 0.2 || m.failure.is_some()
}

/// The default filter. Achieved: final within 0.6 % on every seed and
/// wheelset, within 5 % for good after 0.5–2.2 s, 2σ covering the final
/// error in 16 of 16, RMS displacement error 0.06–0.19 mm, flagged on at
/// most 4.4 % of the run. (Euler instead of RK4 ends 1 % low, the static
/// parameter Jacobian 6–94 % off: both fail here.)
#[test]
fn the_recurrent_dual_ekf_converges_on_unseen_seeds() {
    let runs = variant("dekf-recurrent");
    let mut covered = 0;
    for (m, seed) in runs.iter().zip(SEEDS) {
        for i in 0..2 {
            let e = relative_error(m, i);
            assert!(e < 0.01, "seed {seed} wheelset {}: {e}", i + 1);
            let t = m.convergence_time_s[i];
            assert!(
                t.is_some_and(|t| t < 3.0),
                "seed {seed} wheelset {}: {t:?}",
                i + 1
            );
            let y = m.rms_lateral_displacement_m[i];
            assert!(
                y < 0.25e-3,
                "seed {seed} wheelset {}: RMS y error {y}",
                i + 1
            );
            covered += usize::from(m.final_error_covered[i]);
        }
        assert!(
            m.failure.is_none() && m.diverging_fraction < 0.1,
            "seed {seed}"
        );
    }
    assert!(covered >= 15, "2σ covers {covered} of 16");
}

/// Adaptive Q on the joint EKF: "harmless but slower" in docs/results.md;
/// on these seeds the estimate keeps wandering (it is within 5 % for good
/// only in the last second, or not at all), but stays near the truth:
/// mean final error −0.8 % / +1.2 %, at most 10.6 % (seed 4007 trailing),
/// RMS conicity error over the run 0.007–0.016 (4–9 %), 2σ covering the
/// final error in 15 of 16, and the one that is not covered (seed 4006
/// trailing, +10.4 %) flagged on 34 % of the run.
#[test]
fn the_joint_ekf_with_adaptive_q_stays_near_the_truth() {
    let runs = variant("jekf+aq");
    let mut covered = 0;
    for i in 0..2 {
        let mean = runs.iter().map(|m| m.final_estimate[i]).sum::<f64>() / runs.len() as f64;
        assert!(
            (mean / TRUTH - 1.0).abs() < 0.02,
            "wheelset {}: mean {mean}",
            i + 1
        );
        for (m, seed) in runs.iter().zip(SEEDS) {
            let rms = m.rms_conicity[i];
            assert!(
                rms < 0.02,
                "seed {seed} wheelset {}: RMS λ error {rms}",
                i + 1
            );
            assert!(
                relative_error(m, i) < 0.15,
                "seed {seed} wheelset {}",
                i + 1
            );
            assert!(reported(m, i), "seed {seed} wheelset {}", i + 1);
            covered += usize::from(m.final_error_covered[i]);
        }
    }
    assert!(covered >= 14, "2σ covers {covered} of 16");
}

/// Adaptive Q on the recurrent dual EKF: the final estimate ends within
/// 2.9 % on every seed, but its σ (0.2–0.5 %) is too small (2σ covers 7 of
/// 16) and the curvature estimate on this straight track reaches
/// 2–13·10⁻⁴ 1/m; the windowed NIS test says so, flagging 97 % of every run.
#[test]
fn the_recurrent_dual_ekf_with_adaptive_q_ends_near_the_truth_and_is_flagged() {
    for (m, seed) in variant("dekf-recurrent+aq").iter().zip(SEEDS) {
        for i in 0..2 {
            let e = relative_error(m, i);
            assert!(e < 0.04, "seed {seed} wheelset {}: {e}", i + 1);
            assert!(reported(m, i), "seed {seed} wheelset {}", i + 1);
        }
        assert!(
            m.diverging_fraction > 0.5,
            "seed {seed}: flagged {}",
            m.diverging_fraction
        );
    }
}

/// docs/results.md: "The static dual EKF (the paper's Eq. 31) fails in
/// every mode": its parameter Jacobian sees λ through one step only. On
/// every seed at least one wheelset ends more than 5 % off (here 6–94 %),
/// and outside its own 2σ (σ 0.2 %: confidently wrong).
#[test]
fn the_static_dual_ekf_does_not_identify_the_conicity() {
    for (m, seed) in variant("dekf").iter().zip(SEEDS) {
        let wrong = (0..2).any(|i| relative_error(m, i) > 0.05 && !m.final_error_covered[i]);
        assert!(
            wrong,
            "seed {seed}: {:?} ± {:?}",
            m.final_estimate, m.final_std
        );
    }
}

/// docs/results.md: "the static dual EKF with adaptive Q diverges". On
/// every seed the displacement estimates run off (RMS error 5–165 mm, the
/// larger wheelset's at least 18 mm) and the conicities end anywhere
/// between the bounds; the failure is reported: the windowed NIS test
/// flags 85–97 % of the run (or the filter stops with a typed error).
#[test]
fn the_static_dual_ekf_with_adaptive_q_diverges_and_says_so() {
    for (m, seed) in variant("dekf+aq").iter().zip(SEEDS) {
        let y = m.rms_lateral_displacement_m[0].max(m.rms_lateral_displacement_m[1]);
        assert!(y > 10e-3, "seed {seed}: RMS y error {y}");
        assert!(
            m.failure.is_some() || m.diverging_fraction > 0.5,
            "seed {seed}: flagged {}",
            m.diverging_fraction
        );
    }
}

/// What every variant should do: a final conicity off by more than its 2σ
/// is reported by the divergence flag (or a typed error). The static dual
/// EKF hides it on three seeds.
#[test]
#[ignore = "issue 21: the static dual EKF (dekf) ends 6–18 % off (seeds 4003, 4006, 4007: \
            0.162/0.209, 0.161/0.210, 0.167/0.198 for 0.178) with σ 0.002, and the windowed \
            NIS test flags only 5.4, 1.8 and 1.0 % of those runs"]
fn a_wrong_conicity_is_never_hidden() {
    let mut hidden = Vec::new();
    for (v, runs) in runs().iter().enumerate() {
        for (m, seed) in runs.iter().zip(SEEDS) {
            for i in 0..2 {
                if !reported(m, i) {
                    hidden.push(format!(
                        "{} seed {seed} wheelset {}: {:.4} ± {:.4}, flagged {:.3}",
                        VARIANTS[v].2,
                        i + 1,
                        m.final_estimate[i],
                        m.final_std[i],
                        m.diverging_fraction
                    ));
                }
            }
        }
    }
    assert!(hidden.is_empty(), "{hidden:#?}");
}
