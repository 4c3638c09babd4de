//! Integration accuracy and reproducibility of the truth simulator.

use models_rail::simulator::{ConicitySpec, ContactSpec, Sample, Scenario, Simulator};
use models_rail::vehicle::{N_DYNAMIC, State};

fn run(s: &Scenario) -> Vec<Sample> {
    Simulator::new(s)
        .unwrap()
        .collect::<Result<Vec<_>, _>>()
        .unwrap()
}

/// Largest difference of each dynamic state between two runs, relative to
/// the state's RMS in the first.
fn worst_relative_difference(a: &[Sample], b: &[Sample]) -> (State, f64) {
    assert_eq!(a.len(), b.len());
    let mut worst = (State::DYW1, 0.0);
    for st in &State::ALL[..N_DYNAMIC] {
        let i = st.index();
        let rms = (a.iter().map(|x| x.truth.state[i].powi(2)).sum::<f64>() / a.len() as f64).sqrt();
        let max_diff = a
            .iter()
            .zip(b)
            .map(|(x, y)| (x.truth.state[i] - y.truth.state[i]).abs())
            .fold(0.0, f64::max);
        let rel = max_diff / rms;
        if rel > worst.1 {
            worst = (*st, rel);
        }
    }
    worst
}

/// Runs `s` at the RK4 substeps h, h/2, h/4 and returns the observed order
/// of convergence log2(e(h)/e(h/2)), with e(h) the largest difference between
/// the runs at h and h/2 (of any dynamic state, relative to its RMS), and
/// e(h/2) that between h/2 and h/4.
fn observed_order(what: &str, s: &mut Scenario, h: f64) -> (f64, f64, f64) {
    let mut runs = Vec::new();
    for k in 0..3 {
        s.simulation.substep_s = h / f64::from(1 << k);
        runs.push(run(s));
    }
    let (st1, e1) = worst_relative_difference(&runs[0], &runs[1]);
    let (st2, e2) = worst_relative_difference(&runs[1], &runs[2]);
    let order = (e1 / e2).log2();
    eprintln!(
        "{what}: h = {h:.2e} s: e(h) = {e1:.3e} ({st1:?}), e(h/2) = {e2:.3e} ({st2:?}), \
         observed order {order:.2}"
    );
    (e1, e2, order)
}

/// The truth simulator's RK4 converges at its order: halving the substep
/// divides the difference between successive runs by 2⁴ = 16 (observed
/// order 4 ± 0.2). A first-order integrator (Euler), or an input held or
/// evaluated at the wrong time inside the substep, gives order 1–2 here.
///
/// - Smooth input (no irregularity, a 1 mm initial offset): order 4 at the
///   default substep (0.1 ms) and below.
/// - Irregular tangent and the curve entry with its kinks in curvature:
///   order 4 from the coarsest substep (1 ms, one per sample).
/// - Irregular tangent at the default substep: the alignment is a cubic
///   Hermite interpolant on a 0.05 m grid (`track::irregularity`), C¹ with
///   jumps in its second derivative at the knots, so once the O(h⁴) error
///   has fallen to about 1e-9 the knots' O(h³) share shows (observed
///   3.2; the bound is 3). What matters there is the size: the difference
///   from halving the default substep is below 1e-8 of each state's RMS.
#[test]
fn rk4_converges_at_fourth_order() {
    let mut s = Scenario::paper("tangent-1in40").unwrap();
    s.duration_s = 3.0;
    let mut smooth = s.clone();
    smooth.irregularity = None;
    smooth.initial_state[State::YW1.index()] = 1e-3;
    let (_, _, order) = observed_order("smooth tangent", &mut smooth, 1e-4);
    assert!((3.8..4.2).contains(&order), "smooth tangent: order {order}");

    // Irregular tangent track (the estimator's main case), 3 s.
    let (_, _, order) = observed_order("tangent", &mut s, 1e-3);
    assert!((3.8..4.2).contains(&order), "tangent: order {order}");
    let (e_default, _, order) = observed_order("tangent", &mut s, 1e-4);
    assert!(order > 3.0, "tangent at the default substep: order {order}");
    assert!(e_default < 1e-8, "tangent: {e_default:e} of the RMS");

    // Curve entry with its kinks in curvature (linear contact), 450 m.
    let mut s = Scenario::paper("curves-s1002-1in40").unwrap();
    s.contact = ContactSpec::Linear {
        conicity: ConicitySpec::Both(0.178),
    };
    s.start_distance_m = 450.0;
    s.duration_s = 450.0 / s.speed_mps;
    let (_, _, order) = observed_order("curve entry", &mut s, 1e-3);
    assert!((3.8..4.2).contains(&order), "curve entry: order {order}");
}

#[test]
fn same_seed_is_bit_identical_and_different_seeds_differ() {
    let mut s = Scenario::paper("tangent-1in30").unwrap();
    s.duration_s = 1.0;
    let a = run(&s);
    let b = run(&s);
    let bits = |x: &Sample| {
        let mut v: Vec<u64> = x.truth.state.iter().map(|f| f.to_bits()).collect();
        v.extend(x.measurement.to_array().iter().map(|f| f.to_bits()));
        v.extend(x.truth.alignment_m.iter().map(|f| f.to_bits()));
        v
    };
    assert!(a.iter().zip(&b).all(|(x, y)| bits(x) == bits(y)));
    let ra = Simulator::new(&s)
        .unwrap()
        .recorded_track_geometry()
        .unwrap();
    let rb = Simulator::new(&s)
        .unwrap()
        .recorded_track_geometry()
        .unwrap();
    assert!(
        ra.iter()
            .zip(&rb)
            .all(|(x, y)| x.alignment_m.to_bits() == y.alignment_m.to_bits())
    );

    s.seed = 2;
    let c = run(&s);
    // A different irregularity, not merely different noise.
    let differ = a
        .iter()
        .zip(&c)
        .filter(|(x, y)| (x.truth.alignment_m[0] - y.truth.alignment_m[0]).abs() > 1e-4)
        .count();
    assert!(
        differ > a.len() / 2,
        "only {differ} of {} samples differ",
        a.len()
    );
    assert_ne!(
        a[10].measurement.accel_bogie_mps2,
        c[10].measurement.accel_bogie_mps2
    );
}

#[test]
fn trailing_wheelset_sees_the_track_2_lw_over_v_later() {
    let mut s = Scenario::paper("tangent-1in40").unwrap();
    s.duration_s = 1.0;
    let x = run(&s);
    let lag = 2.0 * s.vehicle.l_w_m / s.speed_mps; // 36.9 ms
    let k = (lag * 1000.0).round() as usize;
    // At 1 kHz the lag is 36.86 samples: compare with the time shift by
    // interpolating between samples k and k+1.
    let frac = lag * 1000.0 - k as f64;
    for i in 0..900 {
        let w2 =
            x[i + k].truth.alignment_m[1] * (1.0 - frac) + x[i + k + 1].truth.alignment_m[1] * frac;
        assert!((w2 - x[i].truth.alignment_m[0]).abs() < 2e-6, "sample {i}");
    }
}

#[test]
fn the_rk4_step_is_the_sample_period_divided_evenly() {
    let mut s = Scenario::paper("tangent-1in40").unwrap();
    s.duration_s = 0.01;
    s.simulation.substep_s = 3e-4;
    let sim = Simulator::new(&s).unwrap();
    assert!((sim.substep_s() - 0.25e-3).abs() < 1e-15);
    s.simulation.substep_s = 2e-3;
    assert!(Simulator::new(&s).is_err());
}

#[test]
fn divergence_is_reported_not_hidden() {
    // Far above the critical speed (600 km/h at conicity 0.35 the bogie mode
    // grows at 5.9 1/s) from an enormous start, the state overflows within
    // about 3 s: the simulator must return a numerical error naming the
    // state and the time, not infinities.
    let mut s = Scenario::paper("tangent-1in40").unwrap();
    s.speed_mps = 600.0 / 3.6;
    s.contact = ContactSpec::Linear {
        conicity: ConicitySpec::Both(0.35),
    };
    s.irregularity = None;
    s.duration_s = 5.0;
    s.initial_state[State::YW1.index()] = 1e300;
    let mut sim = Simulator::new(&s).unwrap();
    let e = loop {
        match sim.next_sample() {
            Ok(Some(x)) => assert!(x.truth.state.iter().all(|v| v.is_finite())),
            Ok(None) => panic!("no divergence reported"),
            Err(e) => break e,
        }
    };
    assert!(matches!(e, models_rail::RailError::Numerical { .. }), "{e}");
    assert!(e.to_string().contains("not finite"), "{e}");
}
