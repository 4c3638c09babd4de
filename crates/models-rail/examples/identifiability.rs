//! The identifiability runs of `docs/results.md`.
//!
//! 1. Steady curving does not identify the conicity: on the curve scenario
//!    with *linear* contact (λ = 0.178 known to the truth), the joint EKF
//!    without the excitation gate lets λ drift along λ·y = const, while the
//!    gate holds it.
//! 2. Unknown alignment biases the conicity on irregular track, exact or
//!    recorded alignment removes the bias (tangent-1in40, one seed).
//!
//! Run with `cargo run --release -p models-rail --example identifiability`.

use models_rail::estimator::{FilterKind, TrackGeometry};
use models_rail::simulator::{ConicitySpec, ContactSpec, Scenario};
use models_rail::study::paper::{self, RunGroup};
use models_rail::study::{RunMetrics, SimulatedRun, nominal_contact, run_on};

fn line(label: &str, m: &RunMetrics) {
    println!(
        "{label:58} final λ = [{:.4}, {:.4}] ± [{:.4}, {:.4}], RMS y error = [{:.2}, {:.2}] mm",
        m.final_estimate[0],
        m.final_estimate[1],
        m.final_std[0],
        m.final_std[1],
        m.rms_lateral_displacement_m[0] * 1e3,
        m.rms_lateral_displacement_m[1] * 1e3,
    );
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    // 1. Curving with linear contact.
    let mut curve = Scenario::paper("curves-s1002-1in40")?;
    curve.contact = ContactSpec::Linear {
        conicity: ConicitySpec::Both(0.178),
    };
    let run = SimulatedRun::simulate(&curve)?;
    println!("curves-s1002-1in40 with linear contact, true λ = 0.178, start 0.150:");
    for (gate, label) in [
        (0.0, "recurrent dual EKF, no excitation gate"),
        (25.0, "recurrent dual EKF, excitation gate 25"),
    ] {
        let mut c = paper::for_scenario(
            paper::tuned(FilterKind::DekfRecurrent, false),
            &curve,
            RunGroup::Best,
        );
        c.excitation_gate = gate;
        line(label, &run_on(&run, &c, None, 1000)?.metrics);
    }

    // 2. Track-geometry modes on irregular tangent track.
    let tangent = Scenario::paper("tangent-1in40")?;
    let nominal = nominal_contact(&tangent)?;
    let run = SimulatedRun::simulate(&tangent)?;
    println!("tangent-1in40 (ERRI low), true λ = 0.178, start 0.150, joint EKF, RK4:");
    for g in [
        TrackGeometry::Unknown,
        TrackGeometry::Recorded,
        TrackGeometry::Exact,
    ] {
        let mut c = paper::for_scenario(
            paper::tuned(FilterKind::Jekf, false),
            &tangent,
            RunGroup::Best,
        );
        c.track_geometry = g;
        line(
            &format!("track geometry {}", g.name()),
            &run_on(&run, &c, nominal.as_ref(), 1000)?.metrics,
        );
    }
    Ok(())
}
