//! `conicity stability`: the critical (hunting) speed of the linear half
//! vehicle against equivalent conicity (eigenvalues of DESIGN.md §3's
//! dynamic matrix; docs/vehicle.md).

use models_rail::vehicle::VehicleParams;
use models_rail::vehicle::stability::{CriticalSpeedSearch, critical_speed_curve};
use serde::Serialize;

use std::fmt::Write as _;

use super::console::{emit, usage};
use crate::cli::StabilityArgs;
use crate::error::Result;

/// The conicities of the curve: 0.025 to 0.50 in steps of 0.025 (the
/// scenarios use 0.05–0.35; beyond 0.4 is worn-wheel territory).
pub fn conicities() -> Vec<f64> {
    (1..=20).map(|k| k as f64 * 0.025).collect()
}

/// One point of the output.
#[derive(Debug, Clone, Serialize)]
pub struct StabilityPoint {
    /// Equivalent conicity (both wheelsets).
    pub conicity: f64,
    /// Critical speed (km/h); null if stable up to the search limit.
    pub critical_speed_kmh: Option<f64>,
    /// Whether the vehicle is stable at the operating speed.
    pub stable_at_speed: bool,
}

/// The JSON document of `stability --json`.
#[derive(Debug, Clone, Serialize)]
pub struct StabilityReport {
    /// The operating speed (km/h).
    pub speed_kmh: f64,
    /// The vehicle file, or `design_default`.
    pub vehicle: String,
    /// Upper end of the search (km/h): a null critical speed means stable
    /// up to here.
    pub search_max_kmh: f64,
    /// The curve.
    pub critical_speed_kmh: Vec<StabilityPoint>,
}

/// Computes the report.
///
/// # Errors
/// Usage errors for the speed; vehicle-file errors; eigenvalue failures.
pub fn report(args: &StabilityArgs) -> Result<StabilityReport> {
    let speed = args.speed;
    let search = CriticalSpeedSearch::default();
    let max_kmh = search.max_speed_mps * 3.6;
    if !(speed.is_finite() && speed > 0.0 && speed <= max_kmh) {
        return Err(usage(
            "--speed",
            format!("the speed must be positive and at most {max_kmh:.0} km/h, got {speed}"),
        ));
    }
    let (vehicle, name) = match &args.vehicle {
        Some(path) => (
            VehicleParams::from_toml_file(path)?,
            path.display().to_string(),
        ),
        None => (
            VehicleParams::design_default()?,
            "design_default".to_owned(),
        ),
    };
    let curve = critical_speed_curve(&vehicle, &conicities(), &search)?;
    Ok(StabilityReport {
        speed_kmh: speed,
        vehicle: name,
        search_max_kmh: max_kmh,
        critical_speed_kmh: curve
            .iter()
            .map(|p| StabilityPoint {
                conicity: p.conicity,
                critical_speed_kmh: p.critical_speed_kmh,
                stable_at_speed: p.critical_speed_kmh.is_none_or(|v| v > speed),
            })
            .collect(),
    })
}

/// Runs the command.
///
/// # Errors
/// As [`report`].
pub fn run(args: &StabilityArgs) -> Result<()> {
    let r = report(args)?;
    if args.json {
        let text = serde_json::to_string_pretty(&r).map_err(|e| usage("--json", e.to_string()))?;
        return emit(&format!("{text}\n"));
    }
    let mut out = String::new();
    let _ = writeln!(
        out,
        "Critical speed of the half vehicle ({}) against conicity",
        r.vehicle
    );
    let _ = writeln!(out, "operating speed {} km/h\n", r.speed_kmh);
    let _ = writeln!(
        out,
        "{:>10}  {:>22}  {:>16}",
        "conicity", "critical speed (km/h)", "at speed"
    );
    for p in &r.critical_speed_kmh {
        let v = p.critical_speed_kmh.map_or_else(
            || format!("> {:.0}", r.search_max_kmh),
            |v| format!("{v:.1}"),
        );
        let verdict = if p.stable_at_speed {
            "stable"
        } else {
            "UNSTABLE"
        };
        let _ = writeln!(out, "{:>10.3}  {v:>22}  {verdict:>16}", p.conicity);
    }
    let limit = r
        .critical_speed_kmh
        .iter()
        .take_while(|p| p.stable_at_speed)
        .last()
        .map(|p| p.conicity);
    let _ = match limit {
        Some(c) if c < r.critical_speed_kmh.last().map_or(0.0, |p| p.conicity) => writeln!(
            out,
            "\nstable at {} km/h up to a conicity of at least {c:.3}",
            r.speed_kmh
        ),
        Some(_) => writeln!(out, "\nstable at {} km/h over the whole range", r.speed_kmh),
        None => writeln!(
            out,
            "\nunstable at {} km/h already at the lowest conicity",
            r.speed_kmh
        ),
    };
    emit(&out)
}
