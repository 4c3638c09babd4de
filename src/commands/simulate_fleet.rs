//! `conicity simulate-fleet SPEC.toml --out DIR`: a simulated fleet for
//! condition monitoring (issue 18; docs/fleet.md, "Simulated fleet").
//!
//! Vehicles × bogies × recording days, each bogie's two wheelsets wearing
//! hollow with mileage (`crate::hollow_wear`), so that the equivalent
//! conicity rises over the fleet's life. Every recording is a truth run of
//! the base scenario with profile contact of that day's worn wheels; the
//! command writes, under `DIR`:
//!
//! - `wheels/<id>_w1.csv`, `wheels/<id>_w2.csv`: the worn wheel profiles
//!   (point lists, the format of `conicity geometry --wheel FILE`);
//! - `scenarios/<id>.toml`: the recording's scenario (`conicity simulate` of
//!   it reproduces the recording byte for byte);
//! - `recordings/<id>.csv`: the measurement CSV of `conicity simulate`;
//! - `track/<id>.csv`: its recorded track geometry;
//! - `fleet_config.toml`: the `conicity estimate` configuration of the fleet
//!   (speed, sample rate, nominal vehicle and profiles);
//! - `truth.csv`: one row per recording and wheelset, mileage, hollow depth
//!   and the true tanγe(3 mm);
//! - `manifest.csv`: `recording,track_geometry,vehicle,bogie,date,config`,
//!   paths relative to `DIR`, written last.
//!
//! `<id>` is `<vehicle>_<bogie>_<date>`. Every file is written under a
//! temporary name and renamed when complete, the manifest after everything
//! it names, so an interrupted run leaves no manifest that points at a
//! missing or truncated file. Same spec and seed, same bytes: the draws come
//! from a counter-based hash of (seed, vehicle, bogie, wheelset or day), not
//! from the order in which the threads finish.

use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use models_rail::RailError;
use models_rail::contact::{ContactTable, TrackAssembly};
use models_rail::profile::{MeasuredProfile, PointListOptions, ProfileSource};
use models_rail::simulator::{
    ContactSpec, MeasurementCsvWriter, ProfileContactSpec, Scenario, Simulator,
    write_track_geometry_csv,
};
use rayon::prelude::*;

use crate::cli::SimulateFleetArgs;
use crate::error::{Result, ToolError};
use crate::fleet::MANIFEST_COLUMNS;
use crate::fleet_spec::{
    BaseScenario, Date, FleetSpec, MAX_DEPTH_MM, WearTarget, paper_scenario_text,
};
use crate::hollow_wear::{HollowShape, HollowWornS1002};
use crate::io::{AtomicFile, write_atomic};

/// Columns of the fleet's `truth.csv`: one row per recording and wheelset
/// (1 leading, 2 trailing, as the simulator's `tan_gamma_e_3mm_true_1/2`).
pub const TRUTH_COLUMNS: [&str; 8] = [
    "recording",
    "vehicle",
    "bogie",
    "date",
    "wheelset",
    "mileage_km",
    "hollow_depth_mm",
    "tan_gamma_e_3mm_true",
];

/// Point spacing of the written wheel profiles (mm): S1002 sampled this
/// finely gives the analytic profile's tanγe(3 mm) to 3e-4
/// (docs/simulator.md), and the truth is computed from the file itself.
pub const PROFILE_STEP_MM: f64 = 0.1;

/// The estimator configuration written next to the manifest.
pub const CONFIG_FILE: &str = "fleet_config.toml";

/// Runs the command.
///
/// # Errors
/// Spec and base-scenario errors naming the file, line and key (exit 2);
/// file errors; simulation failures naming the recording.
pub fn run(args: &SimulateFleetArgs) -> Result<()> {
    let spec = FleetSpec::from_file(&args.spec)?;
    let base = BaseRun::load(&spec)?;
    let (depth_start, depth_end) = wear_depths(&spec, &base)?;
    let plan = plan(&spec, depth_start, depth_end);

    let dir = &args.out;
    for sub in ["", "wheels", "scenarios", "recordings", "track"] {
        let d = dir.join(sub);
        std::fs::create_dir_all(&d).map_err(|e| ToolError::io(&d, e))?;
    }
    let started = std::time::Instant::now();
    let bar = super::console::progress_bar(plan.len() as u64, "recordings");
    let results: Vec<Result<[f64; 2]>> = plan
        .par_iter()
        .map(|rec| {
            let r = simulate_recording(&spec, &base, rec, dir);
            bar.inc(1);
            r
        })
        .collect();
    bar.finish_and_clear();
    let mut truth = Vec::with_capacity(plan.len());
    for r in results {
        truth.push(r?);
    }

    write_atomic(&dir.join(CONFIG_FILE), base.config_toml(&spec)?.as_bytes())?;
    let mut t = csv_line(&TRUTH_COLUMNS.map(String::from));
    let mut m = csv_line(&MANIFEST_COLUMNS.map(String::from));
    for (rec, tge) in plan.iter().zip(&truth) {
        for (i, w) in rec.wheelsets.iter().enumerate() {
            t.push_str(&csv_line(&[
                rec.recording_path(),
                spec.vehicles[rec.vehicle].clone(),
                rec.bogie_label(),
                rec.date.to_string(),
                (i + 1).to_string(),
                format!("{}", w.mileage_km),
                format!("{}", w.depth_mm),
                format!("{}", tge[i]),
            ]));
        }
        m.push_str(&csv_line(&[
            rec.recording_path(),
            rec.track_path(),
            spec.vehicles[rec.vehicle].clone(),
            rec.bogie_label(),
            rec.date.to_string(),
            CONFIG_FILE.to_owned(),
        ]));
    }
    let truth_path = write_atomic(&dir.join("truth.csv"), t.as_bytes())?;
    let manifest_path = write_atomic(&dir.join("manifest.csv"), m.as_bytes())?;

    let range = |values: &mut dyn Iterator<Item = f64>| {
        values.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
            (lo.min(v), hi.max(v))
        })
    };
    let (lo, hi) = range(&mut truth.iter().flatten().copied());
    let (dlo, dhi) = range(&mut plan.iter().flat_map(|r| r.wheelsets.map(|w| w.depth_mm)));
    eprintln!(
        "simulated fleet `{}`: {} recordings ({} vehicles × {} bogies × {} days, {} s each) in {:.1} s; \
         hollow depth {dlo:.3}…{dhi:.3} mm, true tanγe(3 mm) {lo:.4}…{hi:.4}; into {}",
        spec.source.display(),
        plan.len(),
        spec.vehicles.len(),
        spec.bogies,
        spec.days,
        spec.duration_s,
        started.elapsed().as_secs_f64(),
        dir.display()
    );
    super::console::emit(&format!(
        "{}\n{}\n",
        manifest_path.display(),
        truth_path.display()
    ))
}

/// One CSV line; fields are quoted when they need it (vehicle names cannot
/// contain commas, but a path might).
fn csv_line(fields: &[String]) -> String {
    let quoted: Vec<String> = fields
        .iter()
        .map(|f| {
            if f.contains([',', '"', '\n', '\r']) {
                format!("\"{}\"", f.replace('"', "\"\""))
            } else {
                f.clone()
            }
        })
        .collect();
    format!("{}\n", quoted.join(","))
}

/// The base scenario: its text as a TOML table (each recording's scenario
/// file is this table with its own contact, seed and duration), the loaded
/// scenario, and the rail side of the contact the worn wheels run on.
struct BaseRun {
    /// Where it came from (file or `scenarios/<paper name>.toml`).
    name: String,
    table: toml::Table,
    scenario: Scenario,
    /// The rail, inclination, gauge, back-to-back and contact-angle setting
    /// (the wheel is replaced by each worn wheel).
    contact: ProfileContactSpec,
}

impl BaseRun {
    fn load(spec: &FleetSpec) -> Result<BaseRun> {
        let (text, name, base_dir) = match &spec.scenario {
            BaseScenario::Paper(n) => (
                paper_scenario_text(n).unwrap_or_default().to_owned(),
                format!("scenarios/{n}.toml"),
                PathBuf::new(),
            ),
            BaseScenario::File(p) => {
                let text = std::fs::read_to_string(p).map_err(|e| {
                    ToolError::input(
                        &spec.source,
                        spec.scenario_line,
                        Some("fleet.scenario"),
                        format!("cannot read the base scenario `{}`: {e}", p.display()),
                    )
                })?;
                let dir = p.parent().unwrap_or(Path::new("")).to_owned();
                (text, p.display().to_string(), dir)
            }
        };
        let scenario = Scenario::from_toml_str_in(&text, &name, &base_dir)?;
        let table: toml::Table = toml::from_str(&text)
            .map_err(|e| ToolError::input(&name, 0, None, e.message().trim().replace('\n', " ")))?;
        // The rails of a profile base scenario; S1002/60E1 1:40 otherwise
        // (a linear or Δr-table base has no rail to take).
        let contact = match &scenario.contact {
            ContactSpec::Profile(p) if p.delta_r_table.is_none() => ProfileContactSpec {
                wheel: ProfileSource::S1002,
                ..p.clone()
            },
            _ => ProfileContactSpec::default(),
        };
        Ok(BaseRun {
            name,
            table,
            scenario,
            contact,
        })
    }

    /// The rail as a scenario or configuration names it: the built-in name
    /// or the file's absolute path (the written files live elsewhere).
    fn rail_name(&self) -> Result<String> {
        Ok(match &self.contact.rail {
            ProfileSource::File(p) => std::fs::canonicalize(p)
                .map_err(|e| ToolError::io(p, e))?
                .display()
                .to_string(),
            ProfileSource::S1002 => "s1002".into(),
            ProfileSource::Rail60E1 => "60e1".into(),
        })
    }

    /// A `[contact]` table for the wheel file `wheel` (as the scenario file
    /// names it).
    fn contact_table(&self, wheel: &str) -> Result<toml::Table> {
        let c = &self.contact;
        let mut t = toml::Table::new();
        t.insert("model".into(), "profile".into());
        t.insert("wheel".into(), wheel.into());
        t.insert("rail".into(), self.rail_name()?.into());
        t.insert("inclination".into(), c.inclination.into());
        t.insert("gauge_mm".into(), c.gauge_mm.into());
        t.insert("back_to_back_mm".into(), c.back_to_back_mm.into());
        t.insert(
            "contact_angle_effects".into(),
            c.contact_angle_effects.into(),
        );
        Ok(t)
    }

    /// The `conicity estimate` configuration of the fleet: the base
    /// scenario's speed, sample rate and nominal vehicle, and the new S1002
    /// on its rails as the nominal profiles.
    fn config_toml(&self, spec: &FleetSpec) -> Result<String> {
        let s = &self.scenario;
        let mut t = toml::Table::new();
        t.insert("speed_kmh".into(), (s.speed_mps * 3.6).into());
        t.insert("sample_rate_hz".into(), s.simulation.sample_rate_hz.into());
        let mut contact = self.contact_table("s1002")?;
        contact.remove("model");
        contact.remove("contact_angle_effects");
        t.insert("contact".into(), contact.into());
        let vehicle: toml::Table = toml::from_str(&s.vehicle.to_toml_string()?)
            .map_err(|e| ToolError::input("<vehicle>", 0, None, e.to_string()))?;
        t.insert("vehicle".into(), vehicle.into());
        let body = toml::to_string(&t)
            .map_err(|e| ToolError::input(CONFIG_FILE, 0, None, e.to_string()))?;
        Ok(format!(
            "# `conicity estimate` configuration of the simulated fleet {}:\n\
             # the base scenario's speed, sample rate and nominal vehicle, and the\n\
             # new S1002 on its rails as the nominal profiles.\n{body}",
            file_label(&spec.source)
        ))
    }
}

/// The file name of `path` for the written files' comments: not the path
/// as typed, so the bytes do not depend on where the command ran from.
fn file_label(path: &Path) -> String {
    comment_text(&path.file_name().map_or_else(
        || path.display().to_string(),
        |n| n.to_string_lossy().into_owned(),
    ))
}

/// `text` on one comment line.
fn comment_text(text: &str) -> String {
    text.chars()
        .map(|c| if c.is_control() { ' ' } else { c })
        .collect()
}

/// The worn wheel of depth `depth_mm` with the spec's band.
fn worn_wheel(spec: &FleetSpec, depth_mm: f64) -> Result<HollowWornS1002> {
    Ok(HollowWornS1002::new(HollowShape {
        depth_mm,
        half_width_mm: spec.wear.half_width_mm,
        centre_mm: spec.wear.centre_mm,
    })?)
}

/// tanγe(3 mm) (EN 15302 kinematic) of the wheel of depth `depth_mm` as the
/// simulator will see it: its point list read back as a measured profile,
/// solved on the base contact's rails.
fn tan_gamma_e_3mm(spec: &FleetSpec, base: &BaseRun, depth_mm: f64) -> Result<f64> {
    let text = worn_wheel(spec, depth_mm)?.point_list(PROFILE_STEP_MM, "")?;
    let wheel = MeasuredProfile::from_text(&text, "worn wheel", &PointListOptions::default())?;
    let track = TrackAssembly::symmetric(
        base.contact.assembly_parameters(),
        Arc::new(wheel),
        base.contact.rail.load()?,
    )?;
    let table = ContactTable::from_assembly(&track)?;
    Ok(table.equivalent_conicity_fn().tan_gamma_e_mm(3.0))
}

/// The hollow depths at the ends of the wear law (mm): given, or found from
/// the conicities by solving tanγe(3 mm)(d) = target on 0 … MAX_DEPTH_MM
/// (tanγe rises with d there; docs/fleet.md).
fn wear_depths(spec: &FleetSpec, base: &BaseRun) -> Result<(f64, f64)> {
    let (start, end) = match spec.wear.target {
        WearTarget::Depth { start_mm, end_mm } => return Ok((start_mm, end_mm)),
        WearTarget::Conicity { start, end } => (start, end),
    };
    let (f0, fmax) = rayon::join(
        || tan_gamma_e_3mm(spec, base, 0.0),
        || tan_gamma_e_3mm(spec, base, MAX_DEPTH_MM),
    );
    let (f0, fmax) = (f0?, fmax?);
    let rails = rail_label(&base.contact);
    let field = |i: usize| {
        if i == 0 {
            "wear.conicity_start"
        } else {
            "wear.conicity_end"
        }
    };
    for (i, target) in [start, end].into_iter().enumerate() {
        if target < f0 {
            return Err(ToolError::input(
                &spec.source,
                spec.wear.target_lines[i],
                Some(field(i)),
                format!(
                    "the new S1002 has tanγe(3 mm) = {f0:.4} on {rails} and hollow wear only raises it; got {target}"
                ),
            ));
        }
        if target > fmax {
            return Err(ToolError::input(
                &spec.source,
                spec.wear.target_lines[i],
                Some(field(i)),
                format!(
                    "hollow wear of this band reaches tanγe(3 mm) = {fmax:.4} on {rails} at the deepest modelled hollow, {MAX_DEPTH_MM} mm; got {target}"
                ),
            ));
        }
    }
    let solve = |target: f64| -> Result<f64> {
        if target == f0 {
            return Ok(0.0);
        }
        solve_depth(
            |d| tan_gamma_e_3mm(spec, base, d),
            target,
            (0.0, f0),
            (MAX_DEPTH_MM, fmax),
        )
    };
    let (a, b) = rayon::join(|| solve(start), || solve(end));
    Ok((a?, b?))
}

/// The depth d in [lo.0, hi.0] with f(d) = target, by the Illinois variant
/// of regula falsi (f is smooth and rising in the modelled range, so it
/// converges in a handful of contact solutions), to 1e-5 in tanγe or 1e-4
/// mm in depth.
fn solve_depth(
    f: impl Fn(f64) -> Result<f64>,
    target: f64,
    lo: (f64, f64),
    hi: (f64, f64),
) -> Result<f64> {
    let (mut a, mut fa) = (lo.0, lo.1 - target);
    let (mut b, mut fb) = (hi.0, hi.1 - target);
    for _ in 0..60 {
        let c = (a * fb - b * fa) / (fb - fa);
        let fc = f(c)? - target;
        if fc.abs() < 1e-5 || (b - a).abs() < 1e-4 {
            return Ok(c);
        }
        if fc * fb < 0.0 {
            (a, fa) = (b, fb);
        } else {
            // The end kept is halved (Illinois), so the bracket shrinks
            // from both sides.
            fa *= 0.5;
        }
        (b, fb) = (c, fc);
    }
    Ok(b)
}

/// `60E1 1:40, gauge 1435 mm` or the rail file's name.
fn rail_label(c: &ProfileContactSpec) -> String {
    let n = if c.inclination.is_infinite() {
        "vertical".to_owned()
    } else {
        format!("1:{}", c.inclination)
    };
    format!("{} {n}, gauge {} mm", c.rail.name(), c.gauge_mm)
}

/// A wheelset's state on a recording day.
#[derive(Debug, Clone, Copy, PartialEq)]
struct WheelsetDay {
    mileage_km: f64,
    depth_mm: f64,
}

/// One recording of the plan.
#[derive(Debug, Clone)]
struct PlannedRecording {
    id: String,
    vehicle: usize,
    bogie: usize,
    date: Date,
    seed: u64,
    wheelsets: [WheelsetDay; 2],
}

impl PlannedRecording {
    fn bogie_label(&self) -> String {
        (self.bogie + 1).to_string()
    }

    fn recording_path(&self) -> String {
        format!("recordings/{}.csv", self.id)
    }

    fn track_path(&self) -> String {
        format!("track/{}.csv", self.id)
    }
}

/// SplitMix64's output function: a bijective 64-bit mixer.
fn splitmix64(x: u64) -> u64 {
    let mut z = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// A hash of `parts`: each draw of the fleet is a function of (seed, what,
/// indices), so it does not depend on the order of evaluation, and adding
/// vehicles or days leaves the others' draws as they were.
fn hash(parts: &[u64]) -> u64 {
    parts
        .iter()
        .fold(0x243F_6A88_85A3_08D3, |h, &p| splitmix64(h ^ splitmix64(p)))
}

/// Uniform in [0, 1) from 53 bits of `x`.
fn unit(x: u64) -> f64 {
    (x >> 11) as f64 / (1u64 << 53) as f64
}

const WEAR_DRAW: u64 = 1;
const RECORDING_SEED: u64 = 2;

/// Every recording: the wheelsets' mileage and hollow depth on its day, and
/// its scenario seed. Wheelset k of (vehicle, bogie) starts at mileage
/// u₁ · initial_mileage_km and wears at a rate (1 − u₂ · rate_spread) × the
/// fastest; its depth is linear in mileage (wear volume proportional to
/// distance run), `depth_start` at mileage 0, and the fastest rate is the
/// one that brings the most worn wheelset of the fleet to `depth_end` on
/// its last recording day.
fn plan(spec: &FleetSpec, depth_start: f64, depth_end: f64) -> Vec<PlannedRecording> {
    let last_day_km = spec.km_per_day * (spec.days_between * (spec.days as i64 - 1)) as f64;
    // (initial mileage, relative rate) of each wheelset, by (vehicle, bogie).
    let draws: Vec<[(f64, f64); 2]> = (0..spec.vehicles.len())
        .flat_map(|v| (0..spec.bogies).map(move |b| (v, b)))
        .map(|(v, b)| {
            [0u64, 1].map(|w| {
                let key = hash(&[spec.seed, WEAR_DRAW, v as u64, b as u64, w]);
                (
                    unit(key) * spec.wear.initial_mileage_km,
                    1.0 - unit(hash(&[key, 1])) * spec.wear.rate_spread,
                )
            })
        })
        .collect();
    // Relative wear (rate × mileage) of the most worn wheelset on the last
    // day; 0 only if nothing wears (then every wheel has depth_start).
    let most_worn = draws
        .iter()
        .flatten()
        .map(|(m0, rate)| rate * (m0 + last_day_km))
        .fold(0.0, f64::max);
    let mut out = Vec::with_capacity(spec.recordings());
    for (v, vehicle) in spec.vehicles.iter().enumerate() {
        for b in 0..spec.bogies {
            let wheelset_draws = draws[v * spec.bogies + b];
            for day in 0..spec.days {
                let elapsed_days = spec.days_between * day as i64;
                let date = spec.start_date.plus_days(elapsed_days);
                let wheelsets = wheelset_draws.map(|(m0, rate)| {
                    let mileage_km = m0 + spec.km_per_day * elapsed_days as f64;
                    let worn = if most_worn > 0.0 {
                        rate * mileage_km / most_worn
                    } else {
                        0.0
                    };
                    WheelsetDay {
                        mileage_km,
                        depth_mm: depth_start + (depth_end - depth_start) * worn,
                    }
                });
                // Scenario seeds are TOML integers (i64): 63 bits.
                let seed = hash(&[spec.seed, RECORDING_SEED, v as u64, b as u64, day as u64]) >> 1;
                out.push(PlannedRecording {
                    id: format!("{vehicle}_{}_{date}", b + 1),
                    vehicle: v,
                    bogie: b,
                    date,
                    seed,
                    wheelsets,
                });
            }
        }
    }
    out
}

/// Writes one recording's wheels, scenario, measurements and track record;
/// returns its true tanγe(3 mm) per wheelset (the simulator's, from the
/// written profiles).
fn simulate_recording(
    spec: &FleetSpec,
    base: &BaseRun,
    rec: &PlannedRecording,
    dir: &Path,
) -> Result<[f64; 2]> {
    let mut table = base.table.clone();
    for (i, w) in rec.wheelsets.iter().enumerate() {
        let name = format!("{}_w{}.csv", rec.id, i + 1);
        let comment = format!(
            "Simulated fleet {}: vehicle {}, bogie {}, {}, wheelset {} ({}), mileage {} km",
            file_label(&spec.source),
            spec.vehicles[rec.vehicle],
            rec.bogie_label(),
            rec.date,
            i + 1,
            if i == 0 { "leading" } else { "trailing" },
            w.mileage_km
        );
        let text = worn_wheel(spec, w.depth_mm)?.point_list(PROFILE_STEP_MM, &comment)?;
        write_atomic(&dir.join("wheels").join(&name), text.as_bytes())?;
        let key = if i == 0 {
            "contact"
        } else {
            "trailing_contact"
        };
        table.insert(
            key.into(),
            base.contact_table(&format!("../wheels/{name}"))?.into(),
        );
    }
    table.insert("name".into(), rec.id.clone().into());
    table.insert(
        "description".into(),
        format!(
            "Simulated fleet {}: vehicle {}, bogie {}, {}; hollow depths {} and {} mm",
            file_label(&spec.source),
            spec.vehicles[rec.vehicle],
            rec.bogie_label(),
            rec.date,
            rec.wheelsets[0].depth_mm,
            rec.wheelsets[1].depth_mm
        )
        .into(),
    );
    table.insert("seed".into(), (rec.seed as i64).into());
    table.insert("duration_s".into(), spec.duration_s.into());
    let scenario_path = dir.join("scenarios").join(format!("{}.toml", rec.id));
    let body = toml::to_string(&table)
        .map_err(|e| ToolError::input(&scenario_path, 0, None, e.to_string()))?;
    let text = format!(
        "# Recording {} of the simulated fleet {}: the base scenario {}\n\
         # with this day's worn wheels (wheels/), its own seed and duration.\n\
         # `conicity simulate` of this file reproduces the recording.\n{body}",
        rec.id,
        file_label(&spec.source),
        file_label(Path::new(&base.name)),
    );
    write_atomic(&scenario_path, text.as_bytes())?;

    // The recording is the run of the file just written: what
    // `conicity simulate` of it gives.
    let failed = |source: RailError| ToolError::Failed {
        context: format!("recording {}", rec.id),
        source,
    };
    let scenario = Scenario::from_file(&scenario_path)?;
    let mut sim = Simulator::new(&scenario).map_err(failed)?;
    let track_path = dir.join(rec.track_path());
    let mut track = AtomicFile::create(&track_path)?;
    write_track_geometry_csv(&mut track, &sim.recorded_track_geometry().map_err(failed)?)
        .map_err(|e| io_or_failed(e, &track_path, &rec.id))?;
    track.commit()?;
    let rec_path = dir.join(rec.recording_path());
    let mut file = AtomicFile::create(&rec_path)?;
    {
        let mut w = MeasurementCsvWriter::new(&mut file)
            .map_err(|e| io_or_failed(e, &rec_path, &rec.id))?;
        while let Some(s) = sim.next_sample().map_err(failed)? {
            w.write(&s)
                .map_err(|e| io_or_failed(e, &rec_path, &rec.id))?;
        }
        w.flush().map_err(|e| io_or_failed(e, &rec_path, &rec.id))?;
    }
    file.flush().map_err(|e| ToolError::io(&rec_path, e))?;
    file.commit()?;
    Ok(sim.tan_gamma_e_3mm_true())
}

/// A writer's error: an I/O error names the file, anything else the
/// recording.
fn io_or_failed(e: RailError, path: &Path, id: &str) -> ToolError {
    match e {
        RailError::Io { source, .. } => ToolError::io(path, source),
        other => ToolError::Failed {
            context: format!("recording {id}"),
            source: other,
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_illinois_solver_finds_a_root_of_a_rising_function() {
        let f = |d: f64| Ok(0.18 + 0.1 * d + 0.2 * d * d);
        for target in [0.181, 0.25, 0.5, 0.97] {
            let d = solve_depth(f, target, (0.0, 0.18), (2.0, f(2.0).unwrap())).unwrap();
            // The closed-form root of 0.2 d² + 0.1 d + 0.18 − t = 0.
            let exact = (-0.1 + (0.01f64 + 0.8 * (target - 0.18)).sqrt()) / 0.4;
            assert!((d - exact).abs() < 1e-4, "{target}: {d} vs {exact}");
        }
    }

    #[test]
    fn draws_are_uniform_and_do_not_depend_on_each_other() {
        // Mean and variance of 20 000 hashed draws against U(0, 1):
        // 1/2 and 1/12, each within 4 standard errors.
        let n = 20_000;
        let xs: Vec<f64> = (0..n).map(|i| unit(hash(&[7, WEAR_DRAW, i]))).collect();
        let mean = xs.iter().sum::<f64>() / n as f64;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n as f64;
        assert!(
            (mean - 0.5).abs() < 4.0 * (1.0 / 12.0 / n as f64).sqrt(),
            "{mean}"
        );
        assert!(
            (var - 1.0 / 12.0).abs() < 4.0 * (1.0 / 180.0 / n as f64).sqrt(),
            "{var}"
        );
        assert!(xs.iter().all(|x| (0.0..1.0).contains(x)));
        // Keys differing in one part give different draws.
        assert_ne!(hash(&[1, 2, 3]), hash(&[1, 3, 2]));
        assert_ne!(hash(&[0, 1]), hash(&[1, 0]));
    }

    #[test]
    fn csv_fields_are_quoted_only_when_needed() {
        assert_eq!(csv_line(&["a".into(), "b c".into()]), "a,b c\n");
        assert_eq!(
            csv_line(&["x,y".into(), "say \"hi\"".into()]),
            "\"x,y\",\"say \"\"hi\"\"\"\n"
        );
    }
}
