//! The specification file of `conicity simulate-fleet` (TOML; docs/fleet.md,
//! "Simulated fleet"):
//!
//! ```toml
//! [fleet]
//! vehicles = 10                # a count (V01 … V10) or a list of names
//! bogies = 1                   # recordings per vehicle-day, one per bogie (default 1)
//! days = 20                    # recording days per vehicle
//! start_date = "2026-01-05"    # the first recording day (YYYY-MM-DD)
//! days_between = 7             # days from one recording day to the next (default 7)
//! km_per_day = 1500.0          # mileage per calendar day (km)
//! seed = 1                     # wear draws and recording seeds (default 0)
//! duration_s = 30.0            # length of each recording (s, default 30)
//! scenario = "fleet-tangent.toml"   # base scenario (relative to this file) or a paper scenario name
//!
//! [wear]
//! conicity_start = 0.18        # tanγe(3 mm) at mileage 0 …
//! conicity_end = 0.35          # … and of the most worn wheelset on the last day
//! # depth_start_mm = 0.0       # or the hollow depths themselves (mm)
//! # depth_end_mm = 0.75
//! initial_mileage_km = 0.0     # each wheelset's mileage at the first day: uniform 0 … this (default 0)
//! rate_spread = 0.0            # each wheelset's wear rate: uniform (1 − spread … 1) × the fastest (default 0)
//! half_width_mm = 30.0         # half-width of the worn band (default 30)
//! centre_mm = 0.0              # its centre, from the taping line (default 0)
//! ```
//!
//! Unknown keys are refused; every error names the file, the line and the
//! dotted key (`fleet.toml:4: field `fleet.days`: must be an integer in
//! 1…3660, got 0`), the form of the scenario and configuration files.

use std::fmt;
use std::path::{Path, PathBuf};

use serde::Deserialize;
use toml::Spanned;

use crate::error::{Result, ToolError};

/// The most recordings one fleet may have (vehicles × bogies × days).
pub const MAX_RECORDINGS: usize = 100_000;

/// The deepest hollow the wear model is used for (mm): the S1002/60E1 1:40
/// scan of docs/fleet.md shows tanγe(3 mm) rising smoothly up to 1.2 mm at
/// the default band; beyond about 2 mm a worn band this narrow is not a
/// profile one meets in service.
pub const MAX_DEPTH_MM: f64 = 2.0;

/// A calendar date (proleptic Gregorian), for the recording days.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub struct Date {
    /// Days since 1970-01-01.
    days: i64,
}

impl Date {
    /// Parses `YYYY-MM-DD` (years 1000–9999, a real day of the month).
    ///
    /// # Errors
    /// A message saying what is wrong.
    ///
    /// ```
    /// use conicity::fleet_spec::Date;
    /// let d = Date::parse("2024-02-28").unwrap();
    /// assert_eq!(d.plus_days(1).to_string(), "2024-02-29");
    /// assert_eq!(d.plus_days(2).to_string(), "2024-03-01");
    /// assert!(Date::parse("2023-02-29").is_err());
    /// ```
    pub fn parse(text: &str) -> std::result::Result<Date, String> {
        let bad = || format!("expected a date YYYY-MM-DD, got `{text}`");
        let b = text.as_bytes();
        if b.len() != 10 || b[4] != b'-' || b[7] != b'-' {
            return Err(bad());
        }
        let num = |r: std::ops::Range<usize>| -> std::result::Result<i64, String> {
            let part = &text[r];
            if part.bytes().all(|c| c.is_ascii_digit()) {
                part.parse().map_err(|_| bad())
            } else {
                Err(bad())
            }
        };
        let (y, m, d) = (num(0..4)?, num(5..7)?, num(8..10)?);
        if y < 1000 || !(1..=12).contains(&m) || d < 1 || d > days_in_month(y, m) {
            return Err(format!("`{text}` is not a calendar date"));
        }
        Ok(Date {
            days: days_from_civil(y, m, d),
        })
    }

    /// Days since 1970-01-01 (negative before).
    pub fn days_since_epoch(self) -> i64 {
        self.days
    }

    /// The date `n` days later.
    pub fn plus_days(self, n: i64) -> Date {
        Date {
            days: self.days + n,
        }
    }

    /// (year, month, day).
    pub fn ymd(self) -> (i64, i64, i64) {
        civil_from_days(self.days)
    }
}

impl fmt::Display for Date {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let (y, m, d) = self.ymd();
        write!(f, "{y:04}-{m:02}-{d:02}")
    }
}

fn is_leap(y: i64) -> bool {
    (y % 4 == 0 && y % 100 != 0) || y % 400 == 0
}

fn days_in_month(y: i64, m: i64) -> i64 {
    match m {
        2 if is_leap(y) => 29,
        2 => 28,
        4 | 6 | 9 | 11 => 30,
        _ => 31,
    }
}

// H. Hinnant's `days_from_civil` / `civil_from_days` (public domain
// algorithms, exact for the proleptic Gregorian calendar).
fn days_from_civil(y: i64, m: i64, d: i64) -> i64 {
    let y = if m <= 2 { y - 1 } else { y };
    let era = y.div_euclid(400);
    let yoe = y - era * 400;
    let mp = (m + 9) % 12;
    let doy = (153 * mp + 2) / 5 + d - 1;
    let doe = yoe * 365 + yoe / 4 - yoe / 100 + doy;
    era * 146_097 + doe - 719_468
}

fn civil_from_days(z: i64) -> (i64, i64, i64) {
    let z = z + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    (y, m, d)
}

/// The paper scenario of that name as shipped in `scenarios/`, if it is one.
pub fn paper_scenario_text(name: &str) -> Option<&'static str> {
    match name {
        "tangent-1in40" => Some(include_str!("../scenarios/tangent-1in40.toml")),
        "tangent-1in30" => Some(include_str!("../scenarios/tangent-1in30.toml")),
        "curves-s1002-1in40" => Some(include_str!("../scenarios/curves-s1002-1in40.toml")),
        _ => None,
    }
}

/// Where the base scenario comes from.
#[derive(Debug, Clone, PartialEq)]
pub enum BaseScenario {
    /// A scenario file (resolved against the spec's folder).
    File(PathBuf),
    /// One of the paper's scenarios shipped with the tool, by name.
    Paper(String),
}

/// How the wear law's end points are given.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum WearTarget {
    /// tanγe(3 mm) at mileage 0 and of the fleet's most worn wheelset on
    /// the last recording day; mapped to hollow depths by solving the
    /// contact (docs/fleet.md).
    Conicity {
        /// At mileage 0.
        start: f64,
        /// At the end.
        end: f64,
    },
    /// The hollow depths themselves (mm).
    Depth {
        /// At mileage 0.
        start_mm: f64,
        /// At the end.
        end_mm: f64,
    },
}

/// The `[wear]` table, validated.
#[derive(Debug, Clone, PartialEq)]
pub struct WearSpec {
    /// The wear law's end points.
    pub target: WearTarget,
    /// Lines of the two target keys in the spec (for errors found when the
    /// conicity is mapped to depths).
    pub target_lines: [usize; 2],
    /// Each wheelset's mileage at the first recording day is drawn
    /// uniformly from 0 … this (km).
    pub initial_mileage_km: f64,
    /// Each wheelset's wear rate is (1 − u · spread) × the fastest, u
    /// uniform in [0, 1).
    pub rate_spread: f64,
    /// Half-width of the worn band (mm).
    pub half_width_mm: f64,
    /// Centre of the worn band from the taping line, negative towards the
    /// flange (mm).
    pub centre_mm: f64,
}

/// A validated fleet specification.
#[derive(Debug, Clone, PartialEq)]
pub struct FleetSpec {
    /// The spec file.
    pub source: PathBuf,
    /// Vehicle names (file-name safe, unique).
    pub vehicles: Vec<String>,
    /// Bogies per vehicle (one recording each per recording day).
    pub bogies: usize,
    /// Recording days per vehicle.
    pub days: usize,
    /// The first recording day.
    pub start_date: Date,
    /// Calendar days from one recording day to the next.
    pub days_between: i64,
    /// Mileage per calendar day (km).
    pub km_per_day: f64,
    /// Seed of the wear draws and of every recording's scenario seed.
    pub seed: u64,
    /// Length of each recording (s).
    pub duration_s: f64,
    /// The base scenario.
    pub scenario: BaseScenario,
    /// The line of `fleet.scenario` (for errors loading it).
    pub scenario_line: usize,
    /// The wear model.
    pub wear: WearSpec,
}

impl FleetSpec {
    /// Number of recordings: vehicles × bogies × days.
    pub fn recordings(&self) -> usize {
        self.vehicles.len() * self.bogies * self.days
    }

    /// Reads and validates a spec file.
    ///
    /// # Errors
    /// [`ToolError::Io`] if it cannot be read; [`ToolError::Input`] naming
    /// the line and the dotted key otherwise.
    pub fn from_file(path: &Path) -> Result<FleetSpec> {
        let text = std::fs::read_to_string(path).map_err(|e| ToolError::io(path, e))?;
        FleetSpec::from_toml_str(&text, path)
    }

    /// Parses spec text; errors name `path`, and a relative scenario path is
    /// taken relative to `path`'s folder.
    ///
    /// # Errors
    /// As [`FleetSpec::from_file`].
    ///
    /// ```
    /// use conicity::fleet_spec::FleetSpec;
    /// let text = "[fleet]\nvehicles = 2\ndays = 0\nstart_date = \"2026-01-05\"\nkm_per_day = 1000\nscenario = \"tangent-1in40\"\n[wear]\nconicity_start = 0.2\nconicity_end = 0.3\n";
    /// let e = FleetSpec::from_toml_str(text, "f.toml".as_ref()).unwrap_err();
    /// assert_eq!(e.to_string(), "f.toml:3: field `fleet.days`: must be an integer in 1…3660, got 0");
    /// ```
    pub fn from_toml_str(text: &str, path: &Path) -> Result<FleetSpec> {
        let raw: RawSpec = toml::from_str(text).map_err(|e| {
            let line = e.span().map_or(0, |s| line_of(text, s.start));
            ToolError::input(path, line, None, e.message().trim().replace('\n', " "))
        })?;
        let at = |span: std::ops::Range<usize>, field: &str, message: String| {
            ToolError::input(path, line_of(text, span.start), Some(field), message)
        };
        let f = &raw.fleet;

        let vehicles = match f.vehicles.get_ref() {
            VehiclesToml::Count(n) => {
                if !(1..=1000).contains(n) {
                    return Err(at(
                        f.vehicles.span(),
                        "fleet.vehicles",
                        format!("a count must lie in 1…1000, got {n}"),
                    ));
                }
                let width = n.to_string().len().max(2);
                (1..=*n).map(|i| format!("V{i:0width$}")).collect()
            }
            VehiclesToml::Names(names) => {
                if names.is_empty() || names.len() > 1000 {
                    return Err(at(
                        f.vehicles.span(),
                        "fleet.vehicles",
                        format!("the list must have 1…1000 names, got {}", names.len()),
                    ));
                }
                for (i, name) in names.iter().enumerate() {
                    let safe = !name.is_empty()
                        && name.len() <= 64
                        && name
                            .bytes()
                            .all(|c| c.is_ascii_alphanumeric() || c == b'-' || c == b'_');
                    if !safe {
                        return Err(at(
                            f.vehicles.span(),
                            &format!("fleet.vehicles[{i}]"),
                            format!(
                                "`{name}`: a vehicle name is 1–64 letters, digits, `-` or `_` (it is part of file names)"
                            ),
                        ));
                    }
                    if names[..i].contains(name) {
                        return Err(at(
                            f.vehicles.span(),
                            &format!("fleet.vehicles[{i}]"),
                            format!("`{name}` is named twice"),
                        ));
                    }
                }
                names.clone()
            }
        };
        let int_in = |v: &Spanned<i64>, field: &str, lo: i64, hi: i64| -> Result<i64> {
            let x = *v.get_ref();
            if (lo..=hi).contains(&x) {
                Ok(x)
            } else {
                Err(at(
                    v.span(),
                    field,
                    format!("must be an integer in {lo}…{hi}, got {x}"),
                ))
            }
        };
        let bogies = match &f.bogies {
            Some(b) => int_in(b, "fleet.bogies", 1, 8)? as usize,
            None => 1,
        };
        let days = int_in(&f.days, "fleet.days", 1, 3660)? as usize;
        let days_between = match &f.days_between {
            Some(d) => int_in(d, "fleet.days_between", 1, 366)?,
            None => 7,
        };
        let start_date = Date::parse(f.start_date.get_ref())
            .map_err(|m| at(f.start_date.span(), "fleet.start_date", m))?;
        let km_per_day = *f.km_per_day.get_ref();
        if !(km_per_day.is_finite() && (0.0..=5000.0).contains(&km_per_day)) {
            return Err(at(
                f.km_per_day.span(),
                "fleet.km_per_day",
                format!("must lie in 0…5000 km, got {km_per_day}"),
            ));
        }
        let seed = match &f.seed {
            Some(s) => int_in(s, "fleet.seed", 0, i64::MAX)? as u64,
            None => 0,
        };
        let duration_s = match &f.duration_s {
            Some(d) => {
                let v = *d.get_ref();
                if !(v.is_finite() && v > 0.0 && v <= 3600.0) {
                    return Err(at(
                        d.span(),
                        "fleet.duration_s",
                        format!("must be positive and at most 3600 s, got {v}"),
                    ));
                }
                v
            }
            None => 30.0,
        };
        let name = f.scenario.get_ref();
        if name.trim().is_empty() {
            return Err(at(
                f.scenario.span(),
                "fleet.scenario",
                "the base scenario is empty".into(),
            ));
        }
        let scenario = if paper_scenario_text(name).is_some() {
            BaseScenario::Paper(name.clone())
        } else {
            let p = Path::new(name);
            let dir = path.parent().unwrap_or(Path::new(""));
            BaseScenario::File(if p.is_relative() {
                dir.join(p)
            } else {
                p.to_owned()
            })
        };
        let recordings = vehicles.len() * bogies * days;
        if recordings > MAX_RECORDINGS {
            return Err(at(
                f.days.span(),
                "fleet.days",
                format!(
                    "vehicles × bogies × days = {recordings} recordings, more than {MAX_RECORDINGS}"
                ),
            ));
        }
        let wear = wear_spec(&raw.wear, text, path)?;
        Ok(FleetSpec {
            source: path.to_owned(),
            vehicles,
            bogies,
            days,
            start_date,
            days_between,
            km_per_day,
            seed,
            duration_s,
            scenario,
            scenario_line: line_of(text, f.scenario.span().start),
            wear,
        })
    }
}

fn wear_spec(raw: &Spanned<RawWear>, text: &str, path: &Path) -> Result<WearSpec> {
    let at = |span: std::ops::Range<usize>, field: &str, message: String| {
        ToolError::input(path, line_of(text, span.start), Some(field), message)
    };
    let w = raw.get_ref();
    let value = |v: &Spanned<f64>| *v.get_ref();
    let line = |v: &Spanned<f64>| line_of(text, v.span().start);
    let (target, target_lines) = match (
        &w.conicity_start,
        &w.conicity_end,
        &w.depth_start_mm,
        &w.depth_end_mm,
    ) {
        (Some(s), Some(e), None, None) => {
            for (v, key) in [(s, "wear.conicity_start"), (e, "wear.conicity_end")] {
                if !(value(v).is_finite() && value(v) > 0.0 && value(v) <= 1.0) {
                    return Err(at(
                        v.span(),
                        key,
                        format!("tanγe(3 mm) must lie in (0, 1], got {}", value(v)),
                    ));
                }
            }
            if value(e) < value(s) {
                return Err(at(
                    e.span(),
                    "wear.conicity_end",
                    format!(
                        "hollow wear only raises the conicity: must be at least conicity_start = {}, got {}",
                        value(s),
                        value(e)
                    ),
                ));
            }
            (
                WearTarget::Conicity {
                    start: value(s),
                    end: value(e),
                },
                [line(s), line(e)],
            )
        }
        (None, None, Some(s), Some(e)) => {
            for (v, key) in [(s, "wear.depth_start_mm"), (e, "wear.depth_end_mm")] {
                if !(value(v).is_finite() && (0.0..=MAX_DEPTH_MM).contains(&value(v))) {
                    return Err(at(
                        v.span(),
                        key,
                        format!(
                            "hollow depth must lie in 0…{MAX_DEPTH_MM} mm, got {}",
                            value(v)
                        ),
                    ));
                }
            }
            if value(e) < value(s) {
                return Err(at(
                    e.span(),
                    "wear.depth_end_mm",
                    format!(
                        "wear only deepens the hollow: must be at least depth_start_mm = {}, got {}",
                        value(s),
                        value(e)
                    ),
                ));
            }
            (
                WearTarget::Depth {
                    start_mm: value(s),
                    end_mm: value(e),
                },
                [line(s), line(e)],
            )
        }
        _ => {
            return Err(at(
                raw.span(),
                "wear",
                "give either conicity_start and conicity_end, or depth_start_mm and depth_end_mm"
                    .into(),
            ));
        }
    };
    let initial_mileage_km = match &w.initial_mileage_km {
        Some(v) if !(value(v).is_finite() && (0.0..=1e7).contains(&value(v))) => {
            return Err(at(
                v.span(),
                "wear.initial_mileage_km",
                format!("must lie in 0…1e7 km, got {}", value(v)),
            ));
        }
        Some(v) => value(v),
        None => 0.0,
    };
    let rate_spread = match &w.rate_spread {
        Some(v) if !(value(v).is_finite() && (0.0..1.0).contains(&value(v))) => {
            return Err(at(
                v.span(),
                "wear.rate_spread",
                format!(
                    "must lie in 0 ≤ spread < 1 (0.3: rates 0.7…1 × the fastest), got {}",
                    value(v)
                ),
            ));
        }
        Some(v) => value(v),
        None => 0.0,
    };
    let half_width_mm = match &w.half_width_mm {
        Some(v) if !(value(v).is_finite() && (10.0..=45.0).contains(&value(v))) => {
            return Err(at(
                v.span(),
                "wear.half_width_mm",
                format!("must lie in 10…45 mm, got {}", value(v)),
            ));
        }
        Some(v) => value(v),
        None => 30.0,
    };
    let centre_mm = w.centre_mm.as_ref().map_or(0.0, value);
    let shape = crate::hollow_wear::HollowShape {
        depth_mm: 0.0,
        half_width_mm,
        centre_mm,
    };
    if let Err(models_rail::RailError::InvalidParameter { message, .. }) = shape.validate() {
        let span = w
            .centre_mm
            .as_ref()
            .map(Spanned::span)
            .or_else(|| w.half_width_mm.as_ref().map(Spanned::span))
            .unwrap_or_else(|| raw.span());
        let key = if w.centre_mm.is_some() {
            "wear.centre_mm"
        } else {
            "wear.half_width_mm"
        };
        return Err(at(span, key, message));
    }
    Ok(WearSpec {
        target,
        target_lines,
        initial_mileage_km,
        rate_spread,
        half_width_mm,
        centre_mm,
    })
}

/// 1-based line of byte offset `pos` in `text`.
fn line_of(text: &str, pos: usize) -> usize {
    text[..pos.min(text.len())].matches('\n').count() + 1
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSpec {
    fleet: RawFleet,
    wear: Spanned<RawWear>,
}

#[derive(Deserialize)]
#[serde(untagged)]
enum VehiclesToml {
    Count(i64),
    Names(Vec<String>),
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawFleet {
    vehicles: Spanned<VehiclesToml>,
    bogies: Option<Spanned<i64>>,
    days: Spanned<i64>,
    start_date: Spanned<String>,
    days_between: Option<Spanned<i64>>,
    km_per_day: Spanned<f64>,
    seed: Option<Spanned<i64>>,
    duration_s: Option<Spanned<f64>>,
    scenario: Spanned<String>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawWear {
    conicity_start: Option<Spanned<f64>>,
    conicity_end: Option<Spanned<f64>>,
    depth_start_mm: Option<Spanned<f64>>,
    depth_end_mm: Option<Spanned<f64>>,
    initial_mileage_km: Option<Spanned<f64>>,
    rate_spread: Option<Spanned<f64>>,
    half_width_mm: Option<Spanned<f64>>,
    centre_mm: Option<Spanned<f64>>,
}

#[cfg(test)]
mod tests {
    use super::*;

    const GOOD: &str = "[fleet]\nvehicles = 3\nbogies = 2\ndays = 4\nstart_date = \"2026-01-05\"\ndays_between = 3\nkm_per_day = 1000.0\nseed = 9\nduration_s = 5.0\nscenario = \"base.toml\"\n[wear]\nconicity_start = 0.2\nconicity_end = 0.3\ninitial_mileage_km = 5000\nrate_spread = 0.2\n";

    fn parse(text: &str) -> Result<FleetSpec> {
        FleetSpec::from_toml_str(text, Path::new("/data/f.toml"))
    }

    #[test]
    fn a_good_spec_is_read_with_its_defaults() {
        let s = parse(GOOD).unwrap();
        assert_eq!(s.vehicles, ["V01", "V02", "V03"]);
        assert_eq!((s.bogies, s.days, s.days_between, s.seed), (2, 4, 3, 9));
        assert_eq!(s.recordings(), 24);
        assert_eq!(s.scenario, BaseScenario::File("/data/base.toml".into()));
        assert_eq!(s.scenario_line, 10);
        assert_eq!(s.wear.target_lines, [12, 13]);
        assert_eq!((s.wear.half_width_mm, s.wear.centre_mm), (30.0, 0.0));
        let named = GOOD.replace("vehicles = 3", "vehicles = [\"ICE-1\", \"ICE_2\"]");
        assert_eq!(parse(&named).unwrap().vehicles, ["ICE-1", "ICE_2"]);
        let paper = GOOD.replace("\"base.toml\"", "\"tangent-1in40\"");
        assert_eq!(
            parse(&paper).unwrap().scenario,
            BaseScenario::Paper("tangent-1in40".into())
        );
    }

    #[test]
    fn bad_values_are_located() {
        let msg = |from: &str, to: &str| parse(&GOOD.replace(from, to)).unwrap_err().to_string();
        assert_eq!(
            msg("bogies = 2", "bogies = 9"),
            "/data/f.toml:3: field `fleet.bogies`: must be an integer in 1…8, got 9"
        );
        assert_eq!(
            msg("\"2026-01-05\"", "\"2026-02-30\""),
            "/data/f.toml:5: field `fleet.start_date`: `2026-02-30` is not a calendar date"
        );
        assert_eq!(
            msg("conicity_end = 0.3", "conicity_end = 0.1"),
            "/data/f.toml:13: field `wear.conicity_end`: hollow wear only raises the conicity: must be at least conicity_start = 0.2, got 0.1"
        );
        assert_eq!(
            msg("vehicles = 3", "vehicles = [\"a\", \"b/c\"]"),
            "/data/f.toml:2: field `fleet.vehicles[1]`: `b/c`: a vehicle name is 1–64 letters, digits, `-` or `_` (it is part of file names)"
        );
        assert!(
            msg("conicity_start = 0.2\n", "depth_start_mm = 0.2\n")
                .starts_with("/data/f.toml:11: field `wear`: give either")
        );
        assert!(
            msg("seed = 9", "sede = 9").starts_with("/data/f.toml:8: unknown field `sede`"),
            "{}",
            msg("seed = 9", "sede = 9")
        );
        assert_eq!(
            msg("rate_spread = 0.2", "rate_spread = 1.0"),
            "/data/f.toml:15: field `wear.rate_spread`: must lie in 0 ≤ spread < 1 (0.3: rates 0.7…1 × the fastest), got 1"
        );
        assert_eq!(
            msg("[wear]", "[wear]\ncentre_mm = 35.0"),
            "/data/f.toml:12: field `wear.centre_mm`: the worn band 5…65 mm must lie on the tread, -35…60 mm from the taping line"
        );
    }

    #[test]
    fn dates_step_across_months_and_leap_years() {
        let d = Date::parse("2023-12-30").unwrap();
        assert_eq!(d.plus_days(2).to_string(), "2024-01-01");
        assert_eq!(
            Date::parse("2024-02-29")
                .unwrap()
                .plus_days(365)
                .to_string(),
            "2025-02-28"
        );
        assert_eq!(Date::parse("1970-01-01").unwrap().days, 0);
        assert_eq!(Date::parse("2000-03-01").unwrap().days, 11_017);
        for bad in [
            "2026-1-05",
            "2026/01/05",
            "2026-13-01",
            "2100-02-29",
            "0999-01-01",
            "+026-01-05",
        ] {
            assert!(Date::parse(bad).is_err(), "{bad}");
        }
        // Round trip over 3000 consecutive days.
        let start = Date::parse("2019-11-03").unwrap();
        let mut prev = start.to_string();
        for n in 1..3000 {
            let s = start.plus_days(n).to_string();
            assert_eq!(Date::parse(&s).unwrap(), start.plus_days(n));
            assert!(s > prev, "{s} after {prev}");
            prev = s;
        }
    }
}
