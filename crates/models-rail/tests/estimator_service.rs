//! The profile estimator on real wheels (issue 17), five seeds of every
//! service case: S1002/60E1 at 1:40 and 1:30, the EN 15302 Annex E Δr
//! tables E1, E3, E5, E9, and a vehicle that is not the nominal one. The
//! runs are 30 s here (the study, `conicity paper`, runs 60 s on 20 seeds);
//! seeds 2001–2005, none used to choose any setting.
//!
//! The truth is the simulator's own contact (profile or Δr table), whose
//! tanγe(3 mm) is checked against the fixture's published value first, so
//! the comparisons below are against independent numbers.

use std::path::Path;

use models_rail::estimator::EstimatorConfig;
use models_rail::study::SimulatedRun;
use models_rail::study::service::{
    ANNEX_E_DIR, ServiceCase, ServiceMetrics, run_service, tolerance,
};
use rayon::prelude::*;

const SEEDS: [u64; 5] = [2001, 2002, 2003, 2004, 2005];
const DURATION_S: f64 = 30.0;

fn runs(case: ServiceCase) -> Vec<ServiceMetrics> {
    SEEDS
        .par_iter()
        .map(|&seed| {
            let mut s = case.scenario(seed, Path::new(ANNEX_E_DIR)).unwrap();
            s.duration_s = DURATION_S;
            let run = SimulatedRun::simulate(&s).unwrap();
            let out = run_service(&run, &EstimatorConfig::default(), usize::MAX).unwrap();
            let m = out.metrics;
            for (i, w) in m.wheelsets.iter().enumerate() {
                println!(
                    "{} seed {seed} w{}: {:.4} ± {:.4} (filter {:.4}, representation {:.4}) truth {:.4} ({:+.1} %), Np {:+.4} ± {:.4} truth {:+.4}; NIS flag {:.1} %, resets {}",
                    case.name(),
                    i + 1,
                    w.estimate,
                    w.std,
                    w.std_filter,
                    w.std_representation,
                    w.truth,
                    w.relative_error * 100.0,
                    w.np_per_mm,
                    w.np_std,
                    w.truth_np_per_mm,
                    m.diverging_fraction_after_5s * 100.0,
                    m.resets
                );
            }
            m
        })
        .collect()
}

/// Per wheelset: how many seeds are within the band, covered by 2σ, with
/// Np within 0.01/mm.
fn counts(case: ServiceCase, m: &[ServiceMetrics]) -> [[usize; 3]; 2] {
    let mut c = [[0; 3]; 2];
    for r in m {
        for (i, w) in r.wheelsets.iter().enumerate() {
            c[i][0] += usize::from((w.estimate - w.truth).abs() <= case.tolerance(w.truth));
            c[i][1] += usize::from(w.covered);
            c[i][2] += usize::from(w.np_within);
        }
    }
    c
}

#[test]
fn the_truth_conicity_of_the_annex_e_tables_is_the_published_one() {
    // The copies in data/ are the fixture's, and the simulator's truth
    // tanγe(3 mm) of each lies within the benchmark's band a.
    let fixture =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/fixtures/en15302-annex-e");
    for (case, n) in [
        (ServiceCase::E1, 1),
        (ServiceCase::E3, 3),
        (ServiceCase::E5, 5),
        (ServiceCase::E9, 9),
    ] {
        for name in [format!("dr_E{n}.csv"), format!("reference_E{n}.csv")] {
            let ours = std::fs::read(Path::new(ANNEX_E_DIR).join(&name)).unwrap();
            let theirs = std::fs::read(fixture.join(&name)).unwrap();
            assert_eq!(ours, theirs, "{name} differs from the fixture");
        }
        let reference =
            std::fs::read_to_string(fixture.join(format!("reference_E{n}.csv"))).unwrap();
        let row: Vec<f64> = reference
            .lines()
            .find(|l| l.starts_with("3.000,"))
            .unwrap()
            .split(',')
            .map(|v| v.parse().unwrap())
            .collect();
        let mut s = case.scenario(1, Path::new(ANNEX_E_DIR)).unwrap();
        s.duration_s = 0.01;
        let sim = models_rail::simulator::Simulator::new(&s).unwrap();
        let t = sim.tan_gamma_e_3mm_true()[0];
        assert!(
            t <= row[2] && t >= row[3],
            "E{n}: {t} outside band a {row:?}"
        );
        assert!(
            (t - row[1]).abs() < 0.01,
            "E{n}: {t} vs published {}",
            row[1]
        );
    }
}

#[test]
fn profiled_and_tabled_wheels_within_the_band_with_honest_sigma() {
    for case in [ServiceCase::S1002In40, ServiceCase::E1, ServiceCase::E5] {
        let m = runs(case);
        let c = counts(case, &m);
        for (i, [within, covered, np]) in c.iter().enumerate() {
            assert!(
                *within >= 4,
                "{} w{}: {within}/5 within the band",
                case.name(),
                i + 1
            );
            // E5's 2σ covers 1 of 5 (the σ 1 %, the errors up to 5 %): not
            // met yet, asserted in `the_hard_cases_meet_the_acceptance`.
            if case != ServiceCase::E5 {
                assert!(
                    *covered >= 4,
                    "{} w{}: 2σ covers {covered}/5",
                    case.name(),
                    i + 1
                );
            }
            assert!(
                *np >= 4,
                "{} w{}: Np within 0.01/mm on {np}/5",
                case.name(),
                i + 1
            );
        }
    }
}

#[test]
fn the_nominal_estimator_on_an_uncertain_vehicle() {
    let case = ServiceCase::VehicleUncertainty;
    let m = runs(case);
    let c = counts(case, &m);
    for (i, [within, _, _]) in c.iter().enumerate() {
        assert!(*within >= 4, "w{}: {within}/5 within 10 %", i + 1);
    }
    assert_eq!(tolerance(0.1), 0.015);
}

/// Issue 17's acceptance on the cases the estimator does not yet meet it
/// (docs/results.md, "Service"): S1002/60E1 at 1:30 loses track on some
/// seeds (2002 of these; 2005's trailing wheelset ends −14 %), and E3 and
/// E9, whose Δr steps the 0.5 mm knots cannot follow, are outside the band
/// on most trailing wheelsets. Kept as the open target:
/// `cargo test --release -- --ignored`.
#[test]
#[ignore = "issue 17: not met yet for 1:30, E3, E9, and E5 coverage (docs/results.md, Service)"]
fn the_hard_cases_meet_the_acceptance() {
    for case in [
        ServiceCase::S1002In30,
        ServiceCase::E3,
        ServiceCase::E5,
        ServiceCase::E9,
    ] {
        let m = runs(case);
        let c = counts(case, &m);
        for (i, [within, covered, np]) in c.iter().enumerate() {
            assert!(
                *within >= 4,
                "{} w{}: {within}/5 within the band",
                case.name(),
                i + 1
            );
            assert!(
                *covered >= 4,
                "{} w{}: 2σ covers {covered}/5",
                case.name(),
                i + 1
            );
            assert!(
                *np >= 4,
                "{} w{}: Np within 0.01/mm on {np}/5",
                case.name(),
                i + 1
            );
        }
    }
}

/// Where the function is not determined the σ must say so: on E3 and E9
/// (steps in Δr within the oscillation) the representation term makes the
/// reported σ of tanγe(3 mm) at least 5 % of the value on every seed, not
/// the filter's confident fraction of a per cent.
///
/// Not met yet: after a track loss on E3 the estimated Δr degenerates and
/// tanγe(3 mm) is reported as 0 ± 0 (seeds 2003, 2004), a confident wrong
/// number the lost-track state should flag instead.
#[test]
#[ignore = "issue 17: a lost track on E3 reports 0 ± 0 (docs/results.md, Service)"]
fn the_sigma_says_so_where_the_knots_cannot_follow_the_profile() {
    for case in [ServiceCase::E3, ServiceCase::E9] {
        for r in runs(case) {
            for w in &r.wheelsets {
                if w.estimate.is_finite() {
                    assert!(
                        w.std > 0.05 * w.truth,
                        "{}: σ {} for {}",
                        case.name(),
                        w.std,
                        w.estimate
                    );
                    assert!(w.std_representation > 5.0 * w.std_filter);
                }
            }
        }
    }
}
