//! The configuration file of `conicity estimate` (TOML, every key
//! optional; `docs/user-guide.md` describes it):
//!
//! ```toml
//! speed_kmh = 250.0          # running speed (default 250 km/h)
//! sample_rate_hz = 1000.0    # default: from the first two rows of time_s
//! start_distance_m = 0.0     # bogie distance at t = 0 if the CSV has no distance_m
//!
//! [vehicle]                  # VehicleParams keys (docs/vehicle.md)
//! c_yaw_ns_per_m = 600e3
//!
//! [contact]                  # nominal profiles for paper Eq. 35
//! wheel = "s1002"            # or a point-list file (relative to this file)
//! rail = "60e1"
//! inclination = 40.0         # 1:40
//! gauge_mm = 1435.0
//! back_to_back_mm = 1360.0
//!
//! [estimator]                # models_rail::estimator::EstimatorConfig
//! filter = "jekf"
//! ```
//!
//! Unknown keys and values of the wrong type are rejected; every error names
//! the file, the line and the key.

use std::path::{Path, PathBuf};

use models_rail::RailError;
use models_rail::estimator::EstimatorConfig;
use models_rail::vehicle::VehicleParams;
use serde::Deserialize;

use crate::contact_setup::{ContactSetup, ProfileSource};
use crate::error::{Result, ToolError};

/// The default running speed (km/h): the paper's (DESIGN.md §5).
pub const DEFAULT_SPEED_KMH: f64 = 250.0;

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawConfig {
    speed_kmh: Option<f64>,
    sample_rate_hz: Option<f64>,
    start_distance_m: Option<f64>,
    record_offset_m: Option<toml::Value>,
    vehicle: Option<toml::Table>,
    contact: Option<RawContact>,
    estimator: Option<EstimatorConfig>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawContact {
    wheel: Option<String>,
    rail: Option<String>,
    inclination: Option<f64>,
    gauge_mm: Option<f64>,
    back_to_back_mm: Option<f64>,
}

/// Where the track-geometry record lies against the recording's distance
/// (`record_offset_m`): a feature at distance s of the recording is in the
/// record at s + d.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum RecordOffset {
    /// Searched from the data before the filter runs (the default;
    /// `models_rail::estimator::search_record_offset`), 0 when the data
    /// cannot place the record.
    Search,
    /// Given (m); 0 when the record is known to be aligned.
    Fixed(f64),
}

/// A resolved configuration of `conicity estimate`.
#[derive(Debug, Clone)]
pub struct EstimateConfig {
    /// The file it came from (`None`: the defaults).
    pub source: Option<PathBuf>,
    /// Running speed (km/h).
    pub speed_kmh: f64,
    /// Whether the file sets `speed_kmh` (rather than the default).
    pub speed_explicit: bool,
    /// Sample rate (Hz), if configured.
    pub sample_rate_hz: Option<f64>,
    /// Bogie distance at t = 0 (m), for distance = start + speed × time.
    pub start_distance_m: f64,
    /// The track-geometry record's offset (`record_offset_m`).
    pub record_offset: RecordOffset,
    /// The vehicle.
    pub vehicle: VehicleParams,
    /// The nominal contact for paper Eq. 35, if configured.
    pub contact: Option<ContactSetup>,
    /// The estimator.
    pub estimator: EstimatorConfig,
    /// Whether `[estimator]` sets `track_geometry` explicitly (otherwise it
    /// follows from whether a track-geometry file is given).
    pub track_geometry_explicit: bool,
    /// Whether `[estimator]` sets `contact` explicitly (otherwise `estimate`
    /// runs the profile estimator when the track geometry is known, the
    /// linear one when it is not).
    pub contact_explicit: bool,
}

/// 1-based line of `key` inside `[table]` (`""`: top level), 0 if not found.
pub fn key_line(text: &str, table: &str, key: &str) -> usize {
    let mut current = String::new();
    for (i, line) in text.lines().enumerate() {
        let t = line.split('#').next().unwrap_or("").trim();
        if t.starts_with('[') {
            current = t.trim_matches(|c| c == '[' || c == ']').trim().to_owned();
            continue;
        }
        if current == table
            && let Some(rest) = t.strip_prefix(key)
            && rest.trim_start().starts_with('=')
        {
            return i + 1;
        }
    }
    0
}

fn line_of(text: &str, pos: usize) -> usize {
    text[..pos.min(text.len())].matches('\n').count() + 1
}

impl EstimateConfig {
    /// The defaults: 250 km/h, the DESIGN.md §6 vehicle, no contact, the
    /// default estimator, sample rate from the data.
    ///
    /// # Errors
    /// As [`VehicleParams::design_default`].
    pub fn defaults() -> Result<EstimateConfig> {
        Ok(EstimateConfig {
            source: None,
            speed_kmh: DEFAULT_SPEED_KMH,
            speed_explicit: false,
            sample_rate_hz: None,
            start_distance_m: 0.0,
            record_offset: RecordOffset::Search,
            vehicle: VehicleParams::design_default()?,
            contact: None,
            estimator: EstimatorConfig::default(),
            track_geometry_explicit: false,
            contact_explicit: false,
        })
    }

    /// Reads a configuration file.
    ///
    /// # Errors
    /// [`ToolError::Io`] if it cannot be read; [`ToolError::Input`] naming
    /// the line and key for malformed TOML, an unknown key, a wrong type or
    /// an out-of-range value.
    pub fn from_file(path: &Path) -> Result<EstimateConfig> {
        let text = std::fs::read_to_string(path).map_err(|e| ToolError::io(path, e))?;
        Self::from_toml_str(&text, path)
    }

    /// Parses configuration text; errors name `path`.
    ///
    /// # Errors
    /// As [`EstimateConfig::from_file`].
    ///
    /// ```
    /// use conicity::config::EstimateConfig;
    /// let c = EstimateConfig::from_toml_str("speed_kmh = 160\n[estimator]\nfilter = \"jekf\"\n", "c.toml".as_ref())?;
    /// assert_eq!(c.speed_kmh, 160.0);
    /// let e = EstimateConfig::from_toml_str("speed_kmh = -5\n", "c.toml".as_ref()).unwrap_err();
    /// assert_eq!(e.to_string(), "c.toml:1: field `speed_kmh`: must be positive and at most 1000 km/h, got -5");
    /// # Ok::<(), conicity::error::ToolError>(())
    /// ```
    pub fn from_toml_str(text: &str, path: &Path) -> Result<EstimateConfig> {
        let at = |table: &str, key: &str, message: String| {
            let field = if table.is_empty() {
                key.to_owned()
            } else {
                format!("{table}.{key}")
            };
            ToolError::input(path, key_line(text, table, key), Some(&field), message)
        };
        if text.trim().is_empty() {
            return Err(ToolError::input(
                path,
                0,
                None,
                "the file is empty (leave out --config for the defaults)",
            ));
        }
        let raw: RawConfig = toml::from_str(text).map_err(|e| {
            let line = e.span().map_or(0, |s| line_of(text, s.start));
            ToolError::input(path, line, None, e.message().trim().replace('\n', " "))
        })?;
        let mut config = EstimateConfig::defaults()?;
        config.source = Some(path.to_owned());

        if let Some(v) = raw.speed_kmh {
            if !(v.is_finite() && v > 0.0 && v <= 1000.0) {
                return Err(at(
                    "",
                    "speed_kmh",
                    format!("must be positive and at most 1000 km/h, got {v}"),
                ));
            }
            config.speed_kmh = v;
            config.speed_explicit = true;
        }
        if let Some(v) = raw.sample_rate_hz {
            if !(v.is_finite() && v > 0.0) {
                return Err(at(
                    "",
                    "sample_rate_hz",
                    format!("must be positive, got {v}"),
                ));
            }
            config.sample_rate_hz = Some(v);
        }
        if let Some(v) = raw.start_distance_m {
            if !v.is_finite() {
                return Err(at(
                    "",
                    "start_distance_m",
                    format!("must be finite, got {v}"),
                ));
            }
            config.start_distance_m = v;
        }
        if let Some(v) = &raw.record_offset_m {
            config.record_offset = match v {
                toml::Value::String(s) if s == "search" => RecordOffset::Search,
                toml::Value::Float(f) if f.is_finite() && f.abs() <= 100.0 => {
                    RecordOffset::Fixed(*f)
                }
                toml::Value::Integer(i) if (-100..=100).contains(i) => {
                    RecordOffset::Fixed(*i as f64)
                }
                other => {
                    return Err(at(
                        "",
                        "record_offset_m",
                        format!(
                            "expected \"search\" or an offset in metres within ±100, got {other}"
                        ),
                    ));
                }
            };
        }
        if let Some(table) = &raw.vehicle {
            config.vehicle = vehicle_from_table(table, text, path)?;
        }
        if let Some(c) = raw.contact {
            let dir = path.parent().unwrap_or(Path::new(""));
            let mut setup = ContactSetup::default();
            if let Some(w) = c.wheel {
                setup.wheel = ProfileSource::wheel(&w).relative_to(dir);
            }
            if let Some(r) = c.rail {
                setup.rail = ProfileSource::rail(&r).relative_to(dir);
            }
            setup.inclination_n = c.inclination.unwrap_or(setup.inclination_n);
            setup.gauge_mm = c.gauge_mm.unwrap_or(setup.gauge_mm);
            setup.back_to_back_mm = c.back_to_back_mm.unwrap_or(setup.back_to_back_mm);
            setup.check().map_err(|(key, m)| at("contact", key, m))?;
            config.contact = Some(setup);
        }
        if let Some(e) = raw.estimator {
            e.validate().map_err(|err| match err {
                RailError::InvalidParameter { field, message } => {
                    let field = field.split('[').next().unwrap_or(&field).to_owned();
                    let (table, key) = field.rsplit_once('.').unwrap_or(("estimator", &field));
                    at(table, key, message)
                }
                other => other.into(),
            })?;
            config.estimator = e;
            config.track_geometry_explicit = key_line(text, "estimator", "track_geometry") > 0
                || text.contains("estimator.track_geometry");
            config.contact_explicit =
                key_line(text, "estimator", "contact") > 0 || text.contains("estimator.contact");
        }
        Ok(config)
    }

    /// Running speed (m/s).
    pub fn speed_mps(&self) -> f64 {
        self.speed_kmh / 3.6
    }

    /// The file name for messages (`<defaults>` without a file).
    pub fn name(&self) -> String {
        self.source
            .as_ref()
            .map_or_else(|| "<defaults>".to_owned(), |p| p.display().to_string())
    }

    /// Where a key of the file is, for messages about it.
    pub fn locate(&self, table: &str, key: &str) -> (PathBuf, usize) {
        match &self.source {
            Some(p) => {
                let line = std::fs::read_to_string(p).map_or(0, |text| key_line(&text, table, key));
                (p.clone(), line)
            }
            None => (PathBuf::from("<defaults>"), 0),
        }
    }
}

/// The `[vehicle]` table: known keys with numeric values, validated by
/// [`VehicleParams::from_toml_str`], errors at their line in `text`.
fn vehicle_from_table(table: &toml::Table, text: &str, path: &Path) -> Result<VehicleParams> {
    let mut generated = String::new();
    for (key, value) in table {
        let line = key_line(text, "vehicle", key);
        let field = format!("vehicle.{key}");
        if !VehicleParams::FIELD_NAMES.contains(&key.as_str()) {
            return Err(ToolError::input(
                path,
                line,
                Some(&field),
                format!(
                    "unknown vehicle parameter; expected one of {}",
                    VehicleParams::FIELD_NAMES.join(", ")
                ),
            ));
        }
        let v = match value {
            toml::Value::Float(f) => *f,
            toml::Value::Integer(i) => *i as f64,
            other => {
                return Err(ToolError::input(
                    path,
                    line,
                    Some(&field),
                    format!("expected a number, found a {}", other.type_str()),
                ));
            }
        };
        generated.push_str(&format!("{key} = {v:?}\n"));
    }
    VehicleParams::from_toml_str(&generated, &path.display().to_string()).map_err(|e| match e {
        RailError::Parse {
            field: Some(f),
            message,
            ..
        } => {
            let key = f.rsplit('.').next().unwrap_or(&f).to_owned();
            ToolError::input(
                path,
                key_line(text, "vehicle", &key),
                Some(&format!("vehicle.{key}")),
                message,
            )
        }
        other => other.into(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<EstimateConfig> {
        EstimateConfig::from_toml_str(text, Path::new("c.toml"))
    }

    #[test]
    fn record_offset_is_searched_by_default_or_given_in_metres() {
        assert_eq!(
            parse("speed_kmh = 200\n").unwrap().record_offset,
            RecordOffset::Search
        );
        let c = parse("record_offset_m = \"search\"\n").unwrap();
        assert_eq!(c.record_offset, RecordOffset::Search);
        assert_eq!(
            parse("record_offset_m = -1.25\n").unwrap().record_offset,
            RecordOffset::Fixed(-1.25)
        );
        assert_eq!(
            parse("record_offset_m = 0\n").unwrap().record_offset,
            RecordOffset::Fixed(0.0)
        );
        // i64::MIN, whose absolute value overflows an i64: the range is
        // checked without taking it.
        for bad in ["\"auto\"", "150.0", "nan", "101", "-9223372036854775808"] {
            let e = parse(&format!("speed_kmh = 200\nrecord_offset_m = {bad}\n"))
                .unwrap_err()
                .to_string();
            assert!(
                e.starts_with("c.toml:2: field `record_offset_m`: expected"),
                "{e}"
            );
        }
    }

    #[test]
    fn unknown_keys_and_wrong_types_name_their_line() {
        let e = parse("speed_kmh = 250\n[estimator]\nfliter = \"jekf\"\n").unwrap_err();
        assert!(
            e.to_string()
                .starts_with("c.toml:3: unknown field `fliter`"),
            "{e}"
        );
        let e = parse("speed_kmh = \"fast\"\n").unwrap_err();
        assert!(e.to_string().starts_with("c.toml:1: invalid type"), "{e}");
        let e = parse("[vehicle]\nm_w_kg = \"heavy\"\n").unwrap_err();
        assert_eq!(
            e.to_string(),
            "c.toml:2: field `vehicle.m_w_kg`: expected a number, found a string"
        );
        let e = parse("[vehicle]\nmass = 3\n").unwrap_err();
        assert!(
            e.to_string()
                .starts_with("c.toml:2: field `vehicle.mass`: unknown"),
            "{e}"
        );
    }

    #[test]
    fn out_of_range_values_name_their_key() {
        let e = parse("[vehicle]\n\nm_w_kg = -1\n").unwrap_err();
        assert!(
            e.to_string()
                .starts_with("c.toml:3: field `vehicle.m_w_kg`:"),
            "{e}"
        );
        let e = parse("[contact]\ninclination = 0\n").unwrap_err();
        assert!(
            e.to_string()
                .starts_with("c.toml:2: field `contact.inclination`:"),
            "{e}"
        );
        let e = parse("[estimator]\ninitial_conicity = [0.2, -0.1]\n").unwrap_err();
        assert!(
            e.to_string()
                .starts_with("c.toml:2: field `estimator.initial_conicity`:"),
            "{e}"
        );
        let e = parse("[estimator.process_noise]\ncurvature = -1.0\n").unwrap_err();
        assert!(
            e.to_string()
                .starts_with("c.toml:2: field `estimator.process_noise.curvature`:"),
            "{e}"
        );
    }

    #[test]
    fn vehicle_overrides_apply_and_defaults_stay() {
        let c = parse("[vehicle]\nc_yaw_ns_per_m = 400e3\n").unwrap();
        let d = VehicleParams::design_default().unwrap();
        assert_eq!(c.vehicle.c_yaw_ns_per_m, 400e3);
        assert_eq!(c.vehicle.m_w_kg, d.m_w_kg);
        assert_eq!(c.vehicle.f11_n, d.f11_n);
        assert!(!c.track_geometry_explicit);
        let c = parse("[estimator]\ntrack_geometry = \"unknown\"\n").unwrap();
        assert!(c.track_geometry_explicit);
    }
}
