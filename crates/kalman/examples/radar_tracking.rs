//! The radar-tracking EKF of Roger Labbe's "Kalman and Bayesian Filters in
//! Python", chapter 11 (Extended Kalman Filters), with this library.
//!
//! An aircraft flies at constant altitude and speed; a ground radar
//! measures its slant range. State `x = [downrange position (m), velocity
//! (m/s), altitude (m)]`, `dt = 0.05 s`, `F = I + [[0,1,0],[0,0,0],[0,0,0]] dt`,
//! `h(x) = √(x₀² + x₂²)`. The process is linear, so the model is
//! [`LinearProcess`] (F alone) paired with the slant range. The model
//! code below, from `// model:` to `// end of model`, is 24 lines as
//! rustfmt leaves them, doc comment included: the measurement struct, its
//! two trait impls, and F.
//!
//! Two filters run on the same data:
//!
//! - **the book's** set-up, exactly (`P₀ = 50 I`, `R = 5²`, `Q` from
//!   `Q_discrete_white_noise(2, dt, 0.1)` and 0.1 for the altitude, the
//!   loop `update(z)`, then `predict()`); `benches/filterpy_radar_compare.py`
//!   runs FilterPy on the same ranges and compares every step;
//! - **a consistent** set-up: the same model with `P₀` covering the
//!   initial guess's error (σ = 100 m, 100 m/s, 1000 m) and `Q` equal to
//!   the simulated perturbations.
//!
//! For each, the estimate error against the simulated truth is compared
//! with 3σ of the filter's own covariance at every step, per component.
//! The book's `P₀ = 50 I` (σ ≈ 7) against an initial error of 100 m,
//! 100 m/s and 1000 m makes its σ far too small, and the example says so;
//! the consistent filter's error is inside 3σ on most steps, but not on
//! all (its first update linearises 1000 m off in altitude, and its
//! altitude σ can end too small by a factor of 2–3 on a given run), so
//! the example pools 100 simulated runs and asserts that every
//! component's error is inside 3σ on more than half of their steps.
//!
//! The aircraft is the book's `RadarSim`: each step the velocity and the
//! altitude take a random change of σ = 0.1 (m/s, m), then the position
//! advances by `vel·dt`. The range noise here is white with σ = 5 m, the
//! filter's R (the book's `RadarSim` draws `0.05·pos·randn()`, up to 100 m,
//! which no filter with R = 25 m² can be consistent with).
//!
//! Run with `cargo run --release -p kalman --example radar_tracking`
//! (simulates 400 steps, seed 1), `... -- SEED`, or
//! `... -- DATA.json [OUT.json]`: the ranges and truth from `DATA.json`
//! (`{"dt", "start": [pos, vel, alt], "z": [...], "truth": [[pos, vel, alt], ...]}`),
//! and every step's estimates and covariances of the book's filter written
//! to `OUT.json` (`{"x": [[3]...], "p": [[9, row-major]...]}`).

use kalman::faer::{Mat, MatMut};
use kalman::white_noise::discrete_white_noise;
use kalman::{
    EkfConfig, KalmanError, LinearProcess, Measurement, MeasurementJacobian, Result, SmallEkf,
    Tolerance, check_state_model_jacobians, diag,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

// model:
/// Slant range `√(x₀² + x₂²)` from the radar to the aircraft.
struct SlantRange;
impl Measurement<f64> for SlantRange {
    fn measurement_dim(&self) -> usize {
        1
    }
    fn measure(&self, x: &[f64], _: &[f64], z: &mut [f64]) -> Result<()> {
        z[0] = (x[0] * x[0] + x[2] * x[2]).sqrt();
        Ok(())
    }
}
impl MeasurementJacobian<f64> for SlantRange {
    fn dh_dx(&self, x: &[f64], _: &[f64], mut h: MatMut<'_, f64>) -> Result<()> {
        let r = (x[0] * x[0] + x[2] * x[2]).sqrt();
        (h[(0, 0)], h[(0, 2)]) = (x[0] / r, x[2] / r);
        Ok(())
    }
}
fn radar(dt: f64) -> Result<LinearProcess<f64, SlantRange>> {
    let f = Mat::from_fn(3, 3, |i, j| {
        f64::from(i == j) + dt * f64::from((i, j) == (0, 1))
    });
    LinearProcess::new(f, SlantRange)
}
// end of model

/// The radar's data: ranges and the aircraft's true states after each move.
struct Data {
    dt: f64,
    start: [f64; 3],
    z: Vec<f64>,
    truth: Vec<[f64; 3]>,
}

/// The book's `RadarSim` (pos 0, vel 100 m/s, alt 1000 m), with 5 m range noise.
fn simulate(seed: u64, steps: usize) -> Data {
    let (dt, start) = (0.05, [0.0, 100.0, 1000.0]);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut n = || rng.sample::<f64, _>(StandardNormal);
    let [mut pos, mut vel, mut alt] = start;
    let (mut z, mut truth) = (Vec::new(), Vec::new());
    for _ in 0..steps {
        vel += 0.1 * n();
        alt += 0.1 * n();
        pos += vel * dt;
        z.push((pos * pos + alt * alt).sqrt() + 5.0 * n());
        truth.push([pos, vel, alt]);
    }
    Data {
        dt,
        start,
        z,
        truth,
    }
}

fn read(path: &str) -> std::result::Result<Data, Box<dyn std::error::Error>> {
    let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(path)?)?;
    let num = |v: &serde_json::Value| v.as_f64().ok_or("a number expected");
    let triple =
        |v: &serde_json::Value| -> std::result::Result<[f64; 3], Box<dyn std::error::Error>> {
            let a = v.as_array().ok_or("an array expected")?;
            if a.len() != 3 {
                return Err("three numbers expected".into());
            }
            Ok([num(&a[0])?, num(&a[1])?, num(&a[2])?])
        };
    let list = |k: &str| v[k].as_array().ok_or(format!("`{k}`: an array expected"));
    let data = Data {
        dt: num(&v["dt"])?,
        start: triple(&v["start"])?,
        z: list("z")?
            .iter()
            .map(num)
            .collect::<std::result::Result<_, _>>()?,
        truth: list("truth")?
            .iter()
            .map(triple)
            .collect::<std::result::Result<_, _>>()?,
    };
    if data.z.len() != data.truth.len() {
        return Err("`z` and `truth` differ in length".into());
    }
    Ok(data)
}

/// Every step's posterior: the estimate and the covariance (row-major).
struct Run {
    x: Vec<[f64; 3]>,
    p: Vec<[f64; 9]>,
}

/// The book's loop: `update(z)`, record, `predict()`.
fn run(data: &Data, config: EkfConfig<f64>) -> Result<Run> {
    let mut ekf: SmallEkf<f64, _, 3, 1> = SmallEkf::new(radar(data.dt)?, config)?;
    let mut out = Run {
        x: Vec::new(),
        p: Vec::new(),
    };
    for &z in &data.z {
        ekf.update(&[z])?;
        let (x, p) = (ekf.state(), ekf.covariance());
        out.x.push([x[0], x[1], x[2]]);
        out.p.push(std::array::from_fn(|k| p[(k / 3, k % 3)]));
        ekf.predict(&[], data.dt)?;
    }
    Ok(out)
}

/// Per component, the fraction of steps with |x̂ − x| ≤ 3σ.
fn coverage(run: &Run, truth: &[[f64; 3]]) -> [f64; 3] {
    std::array::from_fn(|i| {
        let inside = (run.x.iter().zip(&run.p).zip(truth))
            .filter(|((x, p), t)| (x[i] - t[i]).abs() <= 3.0 * p[4 * i].sqrt())
            .count();
        inside as f64 / truth.len() as f64
    })
}

/// Q with `q2` (2 × 2, position and velocity) and the altitude's `q_alt`.
fn q3(q2: &Mat<f64>, q_alt: f64) -> Mat<f64> {
    Mat::from_fn(3, 3, |i, j| match (i, j) {
        (2, 2) => q_alt,
        (0..=1, 0..=1) => q2[(i, j)],
        _ => 0.0,
    })
}

/// The book's initial guess with a `P₀` that covers its error, and the
/// simulation's perturbations (σ = 0.1 on the velocity and the altitude
/// each step, the position advanced by the new velocity) as `Q`.
fn consistent_config(dt: f64, s: [f64; 3]) -> EkfConfig<f64> {
    let x0 = vec![s[0] - 100.0, s[1] + 100.0, s[2] + 1000.0];
    let p0 = diag(&[100.0_f64.powi(2), 100.0_f64.powi(2), 1000.0_f64.powi(2)]);
    let q2 = Mat::from_fn(2, 2, |i, j| 0.01 * [[dt * dt, dt], [dt, 1.0]][i][j]);
    EkfConfig::new(x0, p0, q3(&q2, 0.01), diag(&[25.0]))
}

fn main() -> std::result::Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let data = match args.first() {
        None => simulate(1, 400),
        Some(a) => match a.parse::<u64>() {
            Ok(seed) => simulate(seed, 400),
            Err(_) => read(a)?,
        },
    };
    let (dt, s) = (data.dt, data.start);
    if data.z.is_empty() || !dt.is_finite() || dt <= 0.0 {
        return Err(KalmanError::InvalidConfig {
            field: "data",
            message: "no ranges, or dt not positive".into(),
        }
        .into());
    }
    let model = radar(dt)?;
    let report = check_state_model_jacobians(
        &model,
        &[300.0, 90.0, 1100.0],
        &[],
        dt,
        Tolerance::default(),
    )?;
    assert!(report.passed(), "{report}");

    // The book's set-up.
    let x0 = vec![s[0] - 100.0, s[1] + 100.0, s[2] + 1000.0];
    let q_book = q3(&discrete_white_noise(2, 1, dt, 0.1)?, 0.1);
    let book_config = EkfConfig::new(x0.clone(), diag(&[50.0; 3]), q_book, diag(&[25.0]));
    let book = run(&data, book_config)?;
    let consistent = run(&data, consistent_config(dt, s))?;

    let last = data.truth.len() - 1;
    let t = data.truth[last];
    println!(
        "{} steps of {dt} s; truth at the end: x = {:.2} m, vx = {:.3} m/s, alt = {:.2} m",
        last + 1,
        t[0],
        t[1],
        t[2]
    );
    for (name, r) in [("book's", &book), ("consistent", &consistent)] {
        let (x, p) = (r.x[last], r.p[last]);
        let c = coverage(r, &data.truth);
        println!(
            "{name:>10} filter: x = {:.2} ± {:.2} m, vx = {:.3} ± {:.3} m/s, alt = {:.2} ± {:.2} m; \
             steps within 3σ: {:.1} %, {:.1} %, {:.1} %",
            x[0],
            p[0].sqrt(),
            x[1],
            p[4].sqrt(),
            x[2],
            p[8].sqrt(),
            100.0 * c[0],
            100.0 * c[1],
            100.0 * c[2]
        );
    }
    let c = coverage(&book, &data.truth);
    if c.iter().any(|&f| f < 0.9) {
        println!(
            "the book's filter is overconfident: its P0 = 50 I (σ ≈ 7) is far smaller than the initial error (100 m, 100 m/s, 1000 m)"
        );
    }
    if args.first().is_none_or(|a| a.parse::<u64>().is_ok()) {
        // One run's coverage depends on its noise (the EKF's first
        // linearisation, 1000 m off in altitude); pool 100 simulated runs.
        let seed = args.first().map_or(Ok(1), |a| a.parse::<u64>())?;
        let (mut inside, mut total) = ([0.0; 3], 0.0);
        for k in 0..100 {
            let d = simulate(seed + k, 400);
            let r = run(&d, consistent_config(d.dt, d.start))?;
            let c = coverage(&r, &d.truth);
            (0..3).for_each(|i| inside[i] += c[i] * d.z.len() as f64);
            total += d.z.len() as f64;
        }
        let c = inside.map(|v| v / total);
        println!(
            "consistent filter, 100 runs (seeds {seed}..{}): steps within 3σ: {:.1} %, {:.1} %, {:.1} %",
            seed + 99,
            100.0 * c[0],
            100.0 * c[1],
            100.0 * c[2]
        );
        if c.iter().any(|&f| f <= 0.5) {
            return Err(format!(
                "the consistent filter's error is outside 3σ on most steps: {c:?}"
            )
            .into());
        }
    }
    if let Some(path) = args.get(1) {
        let json = serde_json::json!({ "x": book.x, "p": book.p });
        std::fs::write(path, serde_json::to_string(&json)?)?;
        println!("wrote every step of the book's filter to {path}");
    }
    Ok(())
}
