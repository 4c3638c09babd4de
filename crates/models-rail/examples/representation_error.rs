//! How well a piecewise-linear Δr on uniform knots can represent each
//! service case's true contact, judged by the number the estimator reports:
//! tanγe(3 mm) by the EN 15302 kinematic method (docs/results.md,
//! "Service: what the representation allows").
//!
//! For each truth and knot spacing, Δr is sampled at the knots and
//! interpolated linearly between them, as the estimator's Δr is, with the
//! grid slid sideways by 0, 1/5, …, 4/5 of a spacing: where the knots fall
//! against a jump of Δr is not under the estimator's control (the sideways
//! shift the sensors cannot see moves the function against the grid). The
//! spread over the offsets is the best the parameterisation can promise
//! with perfectly learnt knots.
//!
//! Run with `cargo run --release -p models-rail --example representation_error`.

use models_rail::conicity::{DeltaRFunction, Method, tan_gamma_e};
use models_rail::contact::ContactTable;
use models_rail::study::service::ANNEX_E_DIR;

/// The truth's Δr sampled on knots `offset + k·step` within its range and
/// interpolated linearly.
fn on_knots(truth: &DeltaRFunction, step_mm: f64, offset_mm: f64) -> DeltaRFunction {
    let (lo, hi) = truth.range_mm();
    let first = ((lo - offset_mm) / step_mm).ceil() as i64;
    let last = ((hi - offset_mm) / step_mm).floor() as i64;
    let (y, v): (Vec<f64>, Vec<f64>) = (first..=last)
        .map(|k| offset_mm + k as f64 * step_mm)
        .filter_map(|y| truth.eval_mm(y).map(|v| (y, v)))
        .unzip();
    DeltaRFunction::new(y, v).expect("knots inside the truth's range are ordered")
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut cases: Vec<(String, DeltaRFunction)> = Vec::new();
    for n in [40.0, 30.0] {
        let table = ContactTable::s1002_60e1(n, 1435.0)?;
        cases.push((
            format!("S1002/60E1 1:{n}"),
            table.delta_r_function().clone(),
        ));
    }
    for e in [1, 3, 5, 9] {
        let f = DeltaRFunction::from_csv_file(format!("{ANNEX_E_DIR}/dr_E{e}.csv"))?;
        cases.push((format!("EN 15302 E{e}"), f));
    }
    println!(
        "tanγe(3 mm) of the truth sampled on knots, relative error for grid offsets 0, 0.2, 0.4, 0.6, 0.8 of the spacing"
    );
    println!("| truth | exact | spacing | error at each offset | largest |\n|---|---|---|---|---|");
    for (name, truth) in &cases {
        let exact = tan_gamma_e(truth, Method::Kinematic, 3.0)?;
        for step in [0.5, 0.25] {
            let mut errors = Vec::new();
            for i in 0..5 {
                let dr = on_knots(truth, step, 0.2 * i as f64 * step);
                // A representation whose kinematic oscillation has no
                // solution at 3 mm counts as unrepresentable (NaN).
                let e =
                    tan_gamma_e(&dr, Method::Kinematic, 3.0).map_or(f64::NAN, |v| v / exact - 1.0);
                errors.push(e);
            }
            let largest = errors.iter().fold(0.0_f64, |m, e| {
                if e.is_nan() {
                    f64::INFINITY
                } else {
                    m.max(e.abs())
                }
            });
            let list: Vec<String> = errors
                .iter()
                .map(|e| format!("{:+.1} %", 100.0 * e))
                .collect();
            println!(
                "| {name} | {exact:.4} | {step} mm | {} | {:.1} % |",
                list.join(", "),
                100.0 * largest
            );
        }
    }
    Ok(())
}
