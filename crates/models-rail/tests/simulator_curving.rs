//! Steady curving in the arc of `curves-s1002-1in40` with linear contact:
//! the truth simulator against the linear model's static solution, and the
//! sensors against the uncompensated lateral acceleration and −vκ.

use models_rail::simulator::{ConicitySpec, ContactSpec, Sample, Scenario, Simulator};
use models_rail::vehicle::{State, half_vehicle};

const LAMBDA: f64 = 0.178;

/// The curve scenario with linear contact, run from the end of the first
/// tangent (400 m) until the bogie is 950 m into... the arc's last 100 m.
fn arc_samples() -> (Scenario, Vec<Sample>) {
    let mut s = Scenario::paper("curves-s1002-1in40").unwrap();
    s.contact = ContactSpec::Linear {
        conicity: ConicitySpec::Both(LAMBDA),
    };
    s.start_distance_m = 400.0;
    // Arc from 750 m to 1250 m; stop with the leading wheelset still in it.
    s.duration_s = (1240.0 - s.start_distance_m) / s.speed_mps;
    let samples = Simulator::new(&s)
        .unwrap()
        .collect::<Result<Vec<_>, _>>()
        .unwrap();
    (s, samples)
}

#[test]
fn arc_equilibrium_matches_the_linear_static_solution() {
    let (s, samples) = arc_samples();
    let p = &s.vehicle;
    let kappa = 1.0 / 2850.0;
    let phi = (160.0_f64 / 1500.0).asin();
    let want =
        half_vehicle::static_solution(p, s.speed_mps, [LAMBDA, LAMBDA], kappa, phi, [0.0, 0.0])
            .unwrap();
    // The last 100 m: 5 s after entering the arc; both wheelsets well inside.
    let tail: Vec<&Sample> = samples.iter().filter(|x| x.distance_m > 1140.0).collect();
    assert!(tail.len() > 1000);
    for st in [
        State::YW1,
        State::PSIW1,
        State::YW2,
        State::PSIW2,
        State::YB,
        State::PSIB,
        State::YCB,
    ] {
        let got = tail.iter().map(|x| x.truth.state[st.index()]).sum::<f64>() / tail.len() as f64;
        let w = want[st.index()];
        let err = (got - w) / w;
        eprintln!(
            "{:>10}: simulated {got:+.6e}, static {w:+.6e}, error {err:+.2e}",
            st.csv_name()
        );
        assert!(err.abs() < 0.02, "{st:?}: {got} vs {w}");
        // And it is steady: no drift over the last 100 m.
        let first = tail[0].truth.state[st.index()];
        let last = tail[tail.len() - 1].truth.state[st.index()];
        assert!(
            ((last - first) / w).abs() < 0.005,
            "{st:?} drifts: {first} -> {last}"
        );
    }
}

#[test]
fn sensors_read_the_uncompensated_acceleration_and_the_track_yaw_rate() {
    let (s, samples) = arc_samples();
    let v = s.speed_mps;
    let kappa = 1.0 / 2850.0;
    let phi = (160.0_f64 / 1500.0).asin();
    // DESIGN.md §2: a = ÿ − (v²κ − gφ); steady: −(v²κ − gφ) ≈ −0.64 m/s².
    let want_a = -(v * v * kappa - s.vehicle.g_mps2 * phi);
    assert!((want_a + 0.644).abs() < 0.001, "{want_a}");
    let tail: Vec<&Sample> = samples.iter().filter(|x| x.distance_m > 1140.0).collect();
    let n = tail.len() as f64;
    let mean = |f: &dyn Fn(&Sample) -> f64| tail.iter().map(|x| f(x)).sum::<f64>() / n;
    for (name, got) in [
        ("accel w1", mean(&|x| x.measurement.accel_wheelset1_mps2)),
        ("accel w2", mean(&|x| x.measurement.accel_wheelset2_mps2)),
        ("accel bogie", mean(&|x| x.measurement.accel_bogie_mps2)),
    ] {
        eprintln!("{name}: {got:+.5} m/s² (want {want_a:+.5})");
        // Noise 0.1 m/s² averaged over > 1000 samples: < 0.01 m/s².
        assert!((got - want_a).abs() < 0.01, "{name}: {got} vs {want_a}");
    }
    for x in &tail {
        let c = &x.truth.measurement_clean;
        for a in [
            c.accel_wheelset1_mps2,
            c.accel_wheelset2_mps2,
            c.accel_bogie_mps2,
        ] {
            assert!((a - want_a).abs() < 1e-3 * want_a.abs(), "{a} vs {want_a}");
        }
        assert!(
            (c.gyro_bogie_radps + v * kappa).abs() < 1e-3 * v * kappa,
            "{}",
            c.gyro_bogie_radps
        );
    }
    let gyro = mean(&|x| x.measurement.gyro_bogie_radps);
    eprintln!("gyro: {gyro:+.6} rad/s (want {:+.6})", -v * kappa);
    assert!((gyro + v * kappa).abs() < 1e-4);
    // The truth columns report the arc.
    let last = tail[tail.len() - 1];
    assert_eq!(last.truth.curvature_per_m, kappa);
    assert!((last.truth.cant_rad - phi).abs() < 1e-15);
}
