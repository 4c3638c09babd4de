//! The simulator's response to a single-wavelength rail alignment against
//! the frequency response of the linear model, (jωI − A)⁻¹ B u with the
//! trailing wheelset's input delayed by 2 l_w / v: two independent code
//! paths (force-by-force RK4 and the matrices) on the same physics.

use std::f64::consts::PI;

use faer::Mat;
use faer::linalg::solvers::Solve;
use models_rail::simulator::{ConicitySpec, ContactSpec, Scenario, Simulator};
use models_rail::track::{ErriLevel, IrregularitySpec};
use models_rail::vehicle::{N_DYNAMIC, State, half_vehicle};

const LAMBDA: f64 = 0.178;

/// Complex response (re, im) of every dynamic state to a unit alignment
/// cos(ω t) at the leading wheelset.
fn linear_response(s: &Scenario, omega: f64) -> Vec<(f64, f64)> {
    let a = half_vehicle::state_matrix(&s.vehicle, s.speed_mps, [LAMBDA, LAMBDA]).unwrap();
    let b =
        half_vehicle::irregularity_input_matrix(&s.vehicle, s.speed_mps, [LAMBDA, LAMBDA]).unwrap();
    let tau = 2.0 * s.vehicle.l_w_m / s.speed_mps;
    let (ur, ui) = ([1.0, (omega * tau).cos()], [0.0, -(omega * tau).sin()]);
    let n = N_DYNAMIC;
    // [−A −ωI; ωI −A] [xr; xi] = [B ur; B ui]
    let m = Mat::from_fn(2 * n, 2 * n, |r, c| {
        let (rb, cb) = (r / n, c / n);
        let (ri, ci) = (r % n, c % n);
        match (rb, cb) {
            (0, 0) | (1, 1) => -a[(ri, ci)],
            (0, 1) => {
                if ri == ci {
                    -omega
                } else {
                    0.0
                }
            }
            _ => {
                if ri == ci {
                    omega
                } else {
                    0.0
                }
            }
        }
    });
    let rhs = Mat::from_fn(2 * n, 1, |r, _| {
        let (u, ri) = if r < n { (&ur, r) } else { (&ui, r - n) };
        b[(ri, 0)] * u[0] + b[(ri, 1)] * u[1]
    });
    let x = m.partial_piv_lu().solve(&rhs);
    (0..n).map(|i| (x[(i, 0)], x[(i + n, 0)])).collect()
}

#[test]
fn single_wavelength_response_matches_the_linear_model() {
    let mut base = Scenario::paper("tangent-1in40").unwrap();
    base.contact = ContactSpec::Linear {
        conicity: ConicitySpec::Both(LAMBDA),
    };
    base.sensors.accel_noise_mps2 = 0.0;
    base.sensors.gyro_noise_radps = 0.0;
    let v = base.speed_mps;
    // Around the bogie mode (17.4 m at this conicity), shorter and longer.
    for wavelength in [8.0, 17.4, 40.0, 120.0] {
        let mut s = base.clone();
        let mut irr = IrregularitySpec::new(ErriLevel::Low);
        irr.components = 1;
        irr.min_wavelength_m = wavelength;
        irr.max_wavelength_m = wavelength * (1.0 + 1e-9);
        s.irregularity = Some(irr);
        let omega = 2.0 * PI / wavelength * v;
        let period = 2.0 * PI / omega;
        // Transients (damping ≥ 1.7 1/s) have decayed by 6 s; fit 12 periods.
        let t0 = 6.0;
        let periods = 12.0;
        s.duration_s = t0 + periods * period + 0.01;
        let samples: Vec<_> = Simulator::new(&s)
            .unwrap()
            .collect::<Result<_, _>>()
            .unwrap();
        let fit: Vec<_> = samples
            .iter()
            .filter(|x| x.time_s >= t0 && x.time_s < t0 + periods * period)
            .collect();
        // Complex amplitudes by projection on e^{−jωt} (trapezoid-free: whole periods).
        let project = |f: &dyn Fn(&models_rail::simulator::Sample) -> f64| {
            let (mut re, mut im) = (0.0, 0.0);
            for x in &fit {
                let y = f(x);
                re += y * (omega * x.time_s).cos();
                im -= y * (omega * x.time_s).sin();
            }
            (re, im)
        };
        let (ar, ai) = project(&|x| x.truth.alignment_m[0]);
        let h = linear_response(&s, omega);
        for st in [
            State::YW1,
            State::YW2,
            State::PSIW1,
            State::YB,
            State::PSIB,
            State::YCB,
        ] {
            let (yr, yi) = project(&|x| x.truth.state[st.index()]);
            // Simulated transfer = Y / A (complex division).
            let den = ar * ar + ai * ai;
            let (gr, gi) = ((yr * ar + yi * ai) / den, (yi * ar - yr * ai) / den);
            let (wr, wi) = h[st.index()];
            let mag = (wr * wr + wi * wi).sqrt();
            let err = ((gr - wr).powi(2) + (gi - wi).powi(2)).sqrt() / mag;
            eprintln!(
                "{wavelength:>5} m {:>10}: |H| simulated {:.5e}, linear {mag:.5e}, complex error {err:.1e}",
                st.csv_name(),
                (gr * gr + gi * gi).sqrt()
            );
            assert!(err < 0.01, "{wavelength} m, {st:?}: {err}");
        }
    }
}
