//! The UKF on two standard nonlinear benchmarks, dumped to JSON for
//! `benches/filterpy_ukf_compare.py`, which runs FilterPy's
//! `UnscentedKalmanFilter` on the same data and compares every estimate:
//!
//! (a) the univariate non-stationary growth model (Kitagawa 1996; Gordon,
//!     Salmond & Smith 1993), `x_k = x/2 + 25 x/(1 + x²) + 8 cos(1.2 k) + w`,
//!     `y = x²/20 + v`, `Q = 10`, `R = 1`, with `8 cos(1.2 k)` as the input u;
//! (b) bearing-only tracking of a 2-D constant-velocity target from an
//!     observer that manoeuvres (two legs, a turn at the half-way step: with
//!     bearings alone the range is observable only after the observer turns),
//!     the observer's position passed as θ each step. The geometry keeps the
//!     target north-east of the observer, so every bearing (and every
//!     sigma point's) lies well inside (0, π/2), away from the ±π wrap; no
//!     residual hook is needed on either side. Units: km, s.
//!
//!     cargo run --release -p kalman --example ukf_dump -- out.json

use std::fmt::Write as _;

use kalman::{Dims, EkfConfig, Measurement, Process, Result, SigmaPoints, Ukf, diag};

/// The growth model; u = [8 cos(1.2 k)].
struct Growth;

impl Process<f64> for Growth {
    fn dims(&self) -> Dims {
        Dims {
            states: 1,
            params: 0,
            inputs: 1,
        }
    }
    fn predict(&self, x: &[f64], _: &[f64], u: &[f64], _: f64, o: &mut [f64]) -> Result<()> {
        o[0] = 0.5 * x[0] + 25.0 * x[0] / (1.0 + x[0] * x[0]) + u[0];
        Ok(())
    }
}

impl Measurement<f64> for Growth {
    fn measurement_dim(&self) -> usize {
        1
    }
    fn measure(&self, x: &[f64], _: &[f64], y: &mut [f64]) -> Result<()> {
        y[0] = x[0] * x[0] / 20.0;
        Ok(())
    }
}

/// Constant velocity `[p_x, v_x, p_y, v_y]`; the bearing from the observer
/// at θ = `[o_x, o_y]`.
struct Bearing;

impl Process<f64> for Bearing {
    fn dims(&self) -> Dims {
        Dims {
            states: 4,
            params: 2,
            inputs: 0,
        }
    }
    fn predict(&self, x: &[f64], _: &[f64], _: &[f64], dt: f64, o: &mut [f64]) -> Result<()> {
        o[0] = x[0] + dt * x[1];
        o[1] = x[1];
        o[2] = x[2] + dt * x[3];
        o[3] = x[3];
        Ok(())
    }
}

impl Measurement<f64> for Bearing {
    fn measurement_dim(&self) -> usize {
        1
    }
    fn measure(&self, x: &[f64], th: &[f64], y: &mut [f64]) -> Result<()> {
        y[0] = (x[2] - th[1]).atan2(x[0] - th[0]);
        Ok(())
    }
}

/// splitmix64 and Box–Muller: a few lines of reproducible Gaussian noise
/// (the data are written out, so the generator only has to be fixed).
struct Noise(u64);

impl Noise {
    fn uniform(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }
    fn gauss(&mut self) -> f64 {
        let u1 = self.uniform().max(1e-300);
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * self.uniform()).cos()
    }
}

fn json_vec(v: &[f64]) -> String {
    let items: Vec<String> = v.iter().map(|x| format!("{x:e}")).collect();
    format!("[{}]", items.join(","))
}

fn json_rows(rows: &[Vec<f64>]) -> String {
    let items: Vec<String> = rows.iter().map(|r| json_vec(r)).collect();
    format!("[{}]", items.join(","))
}

/// Every entry of P, column-major.
fn flat(p: kalman::faer::MatRef<'_, f64>) -> Vec<f64> {
    (0..p.ncols())
        .flat_map(|j| (0..p.nrows()).map(move |i| p[(i, j)]))
        .collect()
}

const SIGMA_GROWTH: (f64, f64, f64) = (1.0, 2.0, 2.0);
const SIGMA_BEARING: (f64, f64, f64) = (0.8, 2.0, 0.0);

fn growth(out: &mut String) -> Result<()> {
    let (steps, q, r): (usize, f64, f64) = (200, 10.0, 1.0);
    let mut noise = Noise(20_251_225);
    let (mut x, mut us, mut ys) = (0.1_f64, Vec::new(), Vec::new());
    for k in 1..=steps {
        let u = 8.0 * (1.2 * k as f64).cos();
        x = 0.5 * x + 25.0 * x / (1.0 + x * x) + u + q.sqrt() * noise.gauss();
        us.push(u);
        ys.push(x * x / 20.0 + r.sqrt() * noise.gauss());
    }
    let (a, b, c) = SIGMA_GROWTH;
    let config = EkfConfig::new(vec![0.1], diag(&[1.0]), diag(&[q]), diag(&[r]));
    let mut ukf = Ukf::new(Growth, config, SigmaPoints::new(1, a, b, c)?)?;
    let (mut xs, mut ps) = (Vec::new(), Vec::new());
    for (u, y) in us.iter().zip(&ys) {
        ukf.predict(&[*u], 1.0)?;
        ukf.update(&[*y])?;
        xs.push(ukf.state().to_vec());
        ps.push(flat(ukf.covariance()));
    }
    write!(
        out,
        "\"growth\": {{\"alpha\": {a:e}, \"beta\": {b:e}, \"kappa\": {c:e}, \"x0\": [1e-1], \
         \"p0\": [1.0], \"q\": {q:e}, \"r\": {r:e}, \"u\": {}, \"y\": {}, \"x\": {}, \"P\": {}}}",
        json_vec(&us),
        json_vec(&ys),
        json_rows(&xs),
        json_rows(&ps)
    )
    .expect("write to a String");
    Ok(())
}

/// The observer (km): 10 m/s east for the first leg, then 10 m/s north.
fn observer(k: usize, turn: usize) -> [f64; 2] {
    let t = k as f64;
    if k <= turn {
        [0.01 * t, 0.0]
    } else {
        [0.01 * turn as f64, 0.01 * (t - turn as f64)]
    }
}

fn bearing(out: &mut String) -> Result<()> {
    // Kilometres and seconds, so that the covariance entries are of order
    // one (in metres they reach 6e4 m², where a 1e-9 absolute agreement
    // would ask for 1e-14 relative).
    let (steps, turn, dt, q_var, sigma_b): (usize, usize, f64, f64, f64) =
        (120, 60, 1.0, 1e-8, 0.01);
    let q = kalman::white_noise::discrete_white_noise::<f64>(2, 2, dt, q_var)?;
    let mut noise = Noise(19_970_101);
    let mut x = [4.0, -0.005, 5.0, 0.003];
    let (mut obs, mut ys) = (Vec::new(), Vec::new());
    for k in 1..=steps {
        let mut next = [0.0; 4];
        Bearing.predict(&x, &[], &[], dt, &mut next)?;
        // Process noise through the block's factor: a small velocity kick.
        next[1] += (q_var * dt).sqrt() * noise.gauss();
        next[3] += (q_var * dt).sqrt() * noise.gauss();
        x = next;
        let o = observer(k, turn);
        let mut b = [0.0];
        Bearing.measure(&x, &o, &mut b)?;
        obs.push(o.to_vec());
        ys.push(b[0] + sigma_b * noise.gauss());
    }
    let x0 = vec![4.2, -0.004, 4.8, 0.002];
    let p0 = diag(&[0.2f64.powi(2), 4e-6, 0.2f64.powi(2), 4e-6]);
    let (a, b, c) = SIGMA_BEARING;
    let config = EkfConfig::new(
        x0.clone(),
        p0.clone(),
        q.clone(),
        diag(&[sigma_b * sigma_b]),
    )
    .with_theta(vec![0.0, 0.0]);
    let mut ukf = Ukf::new(Bearing, config, SigmaPoints::new(4, a, b, c)?)?;
    let (mut xs, mut ps) = (Vec::new(), Vec::new());
    for (o, y) in obs.iter().zip(&ys) {
        ukf.predict(&[], dt)?;
        ukf.set_theta(o)?;
        ukf.update(&[*y])?;
        xs.push(ukf.state().to_vec());
        ps.push(flat(ukf.covariance()));
    }
    write!(
        out,
        "\"bearing\": {{\"alpha\": {a:e}, \"beta\": {b:e}, \"kappa\": {c:e}, \"dt\": {dt:e}, \
         \"x0\": {}, \"p0\": {}, \"q\": {}, \"r\": {:e}, \"obs\": {}, \"y\": {}, \"x\": {}, \"P\": {}}}",
        json_vec(&x0),
        json_vec(&flat(p0.as_ref())),
        json_vec(&flat(q.as_ref())),
        sigma_b * sigma_b,
        json_rows(&obs),
        json_vec(&ys),
        json_rows(&xs),
        json_rows(&ps)
    )
    .expect("write to a String");
    Ok(())
}

fn main() -> std::result::Result<(), Box<dyn std::error::Error>> {
    let path = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "ukf_dump.json".into());
    let mut out = String::from("{");
    growth(&mut out)?;
    out.push_str(", ");
    bearing(&mut out)?;
    out.push('}');
    std::fs::write(&path, out)?;
    println!("wrote {path}");
    Ok(())
}
