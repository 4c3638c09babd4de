//! `conicity geometry`: the rigid wheel–rail contact of a profile pair (or a
//! Δr table) and its equivalent conicity by the three EN 15302 methods
//! (DESIGN.md §4, docs/geometry.md).

use models_rail::conicity::{DeltaRFunction, Method, nonlinearity_parameter, tan_gamma_e};
use serde::Serialize;

use std::fmt::Write as _;

use super::console::{emit, usage};
use crate::cli::GeometryArgs;
use crate::contact_setup::{ContactSetup, ProfileSource};
use crate::error::Result;
use crate::geometry_report::{GeometryCase, write_geometry_report};

/// A value by each method.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ByMethod {
    /// Harmonic linearisation.
    pub harmonic: f64,
    /// EN 15302 kinematic (wavelength) method.
    pub kinematic: f64,
    /// EN 15302 linear regression.
    pub regression: f64,
}

impl ByMethod {
    const ZERO: ByMethod = ByMethod {
        harmonic: 0.0,
        kinematic: 0.0,
        regression: 0.0,
    };

    fn compute(f: impl Fn(Method) -> models_rail::Result<f64>) -> Result<ByMethod> {
        Ok(ByMethod {
            harmonic: f(Method::Harmonic)?,
            kinematic: f(Method::Kinematic)?,
            regression: f(Method::Regression)?,
        })
    }
}

/// One amplitude of the conicity curve.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct CurvePoint {
    /// Amplitude ŷ (mm).
    pub amplitude_mm: f64,
    /// Harmonic linearisation.
    pub harmonic: f64,
    /// EN 15302 kinematic method.
    pub kinematic: f64,
    /// EN 15302 linear regression.
    pub regression: f64,
}

/// The JSON document of `geometry --json`.
#[derive(Debug, Clone, Serialize)]
pub struct GeometryJson {
    /// What was computed, e.g. `S1002/60E1 1:40, gauge 1435 mm`.
    pub label: String,
    /// The wheel profile (`S1002` or the file), absent for a Δr table.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub wheel: Option<String>,
    /// The rail profile.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rail: Option<String>,
    /// Rail inclination 1:N (null for vertical rails).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub inclination_n: Option<f64>,
    /// Track gauge (mm).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub gauge_mm: Option<f64>,
    /// Back-to-back distance (mm).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub back_to_back_mm: Option<f64>,
    /// The Δr table, if one was given instead of profiles.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub delta_r_file: Option<String>,
    /// tanγe at ŷ = 3 mm.
    pub tan_gamma_e_3mm: ByMethod,
    /// Nonlinearity parameter Np (slope of tanγe between 2 and 4 mm, 1/mm)
    /// by the kinematic method (the simulator's true conicity).
    pub np_per_mm: f64,
    /// Np by each method (1/mm).
    pub np_per_mm_by_method: ByMethod,
    /// Number of contact-point jumps in the sweep (absent for a Δr table).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub contact_jumps: Option<usize>,
    /// tanγe(ŷ) for ŷ = 0.5, 0.6, … 10 mm (as far as the table reaches).
    pub curve: Vec<CurvePoint>,
}

/// Computes the geometry case and its summary.
///
/// # Errors
/// Usage errors for out-of-range settings; profile and table errors naming
/// the file and line; contact failures.
pub fn compute(args: &GeometryArgs) -> Result<(GeometryCase, GeometryJson)> {
    let (case, mut json) = match &args.delta_r {
        Some(path) => {
            let dr = DeltaRFunction::from_csv_file(path)?;
            let name = path
                .file_stem()
                .map_or_else(|| "delta_r".into(), |s| s.to_string_lossy().into_owned());
            let case = GeometryCase::from_delta_r(format!("Δr table {name}"), name, dr)?;
            let json = GeometryJson {
                label: case.label.clone(),
                wheel: None,
                rail: None,
                inclination_n: None,
                gauge_mm: None,
                back_to_back_mm: None,
                delta_r_file: Some(path.display().to_string()),
                tan_gamma_e_3mm: ByMethod::ZERO,
                np_per_mm: 0.0,
                np_per_mm_by_method: ByMethod::ZERO,
                contact_jumps: None,
                curve: Vec::new(),
            };
            (case, json)
        }
        None => {
            let setup = ContactSetup {
                wheel: ProfileSource::wheel(&args.wheel),
                rail: ProfileSource::rail(&args.rail),
                inclination_n: args.inclination,
                gauge_mm: args.gauge,
                back_to_back_mm: args.back_to_back,
            };
            setup.check().map_err(|(key, message)| {
                let argument = match key {
                    "inclination" => "--inclination",
                    "gauge_mm" => "--gauge",
                    _ => "--back-to-back",
                };
                usage(argument, message)
            })?;
            let label = format!(
                "{}, back-to-back {} mm",
                setup.label(),
                setup.back_to_back_mm
            );
            let case = GeometryCase::from_sweep(label, setup.slug(), setup.sweep()?)?;
            let json = GeometryJson {
                label: case.label.clone(),
                wheel: Some(setup.wheel.name()),
                rail: Some(setup.rail.name()),
                inclination_n: setup
                    .inclination_n
                    .is_finite()
                    .then_some(setup.inclination_n),
                gauge_mm: Some(setup.gauge_mm),
                back_to_back_mm: Some(setup.back_to_back_mm),
                delta_r_file: None,
                tan_gamma_e_3mm: ByMethod::ZERO,
                np_per_mm: 0.0,
                np_per_mm_by_method: ByMethod::ZERO,
                contact_jumps: case.sweep.as_ref().map(|s| s.jumps().len()),
                curve: Vec::new(),
            };
            (case, json)
        }
    };
    let dr = &case.delta_r;
    json.tan_gamma_e_3mm = ByMethod::compute(|m| tan_gamma_e(dr, m, 3.0))?;
    json.np_per_mm_by_method = ByMethod::compute(|m| nonlinearity_parameter(dr, m))?;
    json.np_per_mm = json.np_per_mm_by_method.kinematic;
    let c = &case.curve;
    json.curve = (0..c.amplitude_mm.len())
        .map(|i| CurvePoint {
            amplitude_mm: c.amplitude_mm[i],
            harmonic: c.harmonic[i],
            kinematic: c.kinematic[i],
            regression: c.regression[i],
        })
        .collect();
    Ok((case, json))
}

/// Runs the command.
///
/// # Errors
/// As [`compute`]; file errors writing `--out`.
pub fn run(args: &GeometryArgs) -> Result<()> {
    let (case, json) = compute(args)?;
    if args.json {
        let text =
            serde_json::to_string_pretty(&json).map_err(|e| usage("--json", e.to_string()))?;
        emit(&format!("{text}\n"))?;
    } else {
        emit(&text_report(&json))?;
    }
    if let Some(dir) = &args.out {
        let written = write_geometry_report(dir, std::slice::from_ref(&case))?;
        eprintln!("wrote {} files into {}", written.len(), dir.display());
    }
    Ok(())
}

fn text_report(j: &GeometryJson) -> String {
    let mut out = String::new();
    let _ = writeln!(out, "{}", j.label);
    if let Some(n) = j.contact_jumps {
        let _ = writeln!(out, "contact-point jumps in ±15 mm: {n}");
    }
    let t = &j.tan_gamma_e_3mm;
    let _ = writeln!(
        out,
        "equivalent conicity tanγe(3 mm): kinematic {:.4}, harmonic {:.4}, regression {:.4}",
        t.kinematic, t.harmonic, t.regression
    );
    let n = &j.np_per_mm_by_method;
    let _ = writeln!(
        out,
        "nonlinearity parameter Np (2–4 mm): kinematic {:+.4} 1/mm, harmonic {:+.4} 1/mm, regression {:+.4} 1/mm",
        n.kinematic, n.harmonic, n.regression
    );
    out.push('\n');
    let _ = writeln!(
        out,
        "{:>14}  {:>10}  {:>10}  {:>10}",
        "amplitude (mm)", "kinematic", "harmonic", "regression"
    );
    for p in &j.curve {
        let _ = writeln!(
            out,
            "{:>14.1}  {:>10.4}  {:>10.4}  {:>10.4}",
            p.amplitude_mm, p.kinematic, p.harmonic, p.regression
        );
    }
    out
}
