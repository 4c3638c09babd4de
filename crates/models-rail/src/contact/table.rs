//! A precomputed contact-geometry lookup for the truth simulator.

use std::path::Path;

use super::assembly::{AssemblyParameters, TrackAssembly};
use super::sweep::{ContactSweep, SweepOptions};
use crate::conicity::{ConicityFunction, DeltaRFunction, Method};
use crate::error::{RailError, Result};
use crate::profile::text_table::{header_fields, read_two_columns};

/// Name of the optional contact-angle column of a Δr table file.
pub const DELTA_GAMMA_COLUMN: &str = "delta_gamma_rad";

/// Amplitude step of the tabulated conicity function, mm.
const CONICITY_STEP_MM: f64 = 0.05;
/// Largest tabulated amplitude, mm (the issue's range is 0.5–10 mm).
const CONICITY_MAX_MM: f64 = 10.0;
/// The end slopes used for extrapolation are fitted over this width, mm.
const END_FIT_MM: f64 = 0.5;

/// Contact geometry as functions of the wheelset's lateral displacement
/// relative to the track, for fast lookup inside a time integration: the
/// rolling radius difference Δr, the contact angle difference γ_R − γ_L and
/// the wheelset roll angle, tabulated (from a full contact solution or a
/// given Δr table) and interpolated linearly; plus the equivalent conicity
/// function λ(ŷ) and its slope dλ/dŷ.
///
/// Outside the tabulated range the functions are continued linearly with the
/// slope of their last 0.5 mm (beyond flange contact Δr keeps rising steeply;
/// holding it constant would remove the flange's restoring effect).
///
/// The conicity function is the **EN 15302 kinematic** one unless
/// [`ContactTable::with_conicity_method`] chooses another; it is the "true
/// conicity" the simulator reports.
///
/// ```
/// use models_rail::contact::ContactTable;
/// let table = ContactTable::s1002_60e1(40.0, 1435.0)?; // 1:40, gauge 1435 mm
/// let dr = table.delta_r_m(0.003);                        // Δr at y = 3 mm, in m
/// assert!(dr > 0.0 && (table.delta_r_m(-0.003) + dr).abs() < 1e-9);
/// let lambda = table.equivalent_conicity_fn();
/// assert!((lambda.tan_gamma_e(0.003) - 0.178).abs() < 0.02);
/// # Ok::<(), models_rail::RailError>(())
/// ```
#[derive(Clone, Debug, PartialEq)]
pub struct ContactTable {
    y_m: Vec<f64>,
    /// Uniform spacing of `y_m`, m, or 0 if the grid is not uniform.
    uniform_step_m: f64,
    delta_r_m: Vec<f64>,
    contact_angle_difference_rad: Vec<f64>,
    roll_rad: Vec<f64>,
    has_contact_angles: bool,
    delta_r: DeltaRFunction,
    conicity: ConicityFunction,
}

impl ContactTable {
    /// S1002 wheels on 60E1 rails inclined 1:`inclination_n`, gauge
    /// `gauge_mm`, the other assembly values standard
    /// ([`AssemblyParameters::default`]); contact solved on ±15 mm at 0.01 mm.
    pub fn s1002_60e1(inclination_n: f64, gauge_mm: f64) -> Result<ContactTable> {
        let track = TrackAssembly::s1002_60e1(AssemblyParameters::with_inclination_and_gauge(
            inclination_n,
            gauge_mm,
        ))?;
        let sweep = ContactSweep::compute(&track, &SweepOptions::default())?;
        ContactTable::from_sweep(&sweep)
    }

    /// Any profiles on their track ([`TrackAssembly`]): the contact solved
    /// on ±15 mm at 0.01 mm ([`SweepOptions::default`]), as
    /// [`ContactTable::s1002_60e1`] does for the built-in profiles.
    ///
    /// # Errors
    /// Contact-solution failures.
    ///
    /// # Example
    /// ```
    /// use models_rail::contact::{AssemblyParameters, ContactTable, TrackAssembly};
    /// use models_rail::profile::ProfileSource;
    /// let params = AssemblyParameters { back_to_back_mm: 1358.0, ..AssemblyParameters::default() };
    /// let track = TrackAssembly::symmetric(
    ///     params,
    ///     ProfileSource::S1002.load()?,
    ///     ProfileSource::Rail60E1.load()?,
    /// )?;
    /// let table = ContactTable::from_assembly(&track)?;
    /// assert!(table.has_contact_angles() && table.delta_r_m(0.003) > 0.0);
    /// # Ok::<(), models_rail::RailError>(())
    /// ```
    pub fn from_assembly(track: &TrackAssembly) -> Result<ContactTable> {
        let sweep = ContactSweep::compute(track, &SweepOptions::default())?;
        ContactTable::from_sweep(&sweep)
    }

    /// From a contact sweep (Δr, contact angles and roll all known).
    pub fn from_sweep(sweep: &ContactSweep) -> Result<ContactTable> {
        let s = sweep.solutions();
        let delta_r = sweep.delta_r()?;
        ContactTable::build(
            s.iter().map(|c| c.y_mm * 1e-3).collect(),
            s.iter().map(|c| c.delta_r_mm() * 1e-3).collect(),
            s.iter().map(|c| c.contact_angle_difference_rad()).collect(),
            s.iter().map(|c| c.roll_rad).collect(),
            true,
            delta_r,
        )
    }

    /// From a Δr table alone. A Δr table carries no contact angles or roll:
    /// [`ContactTable::contact_angle_difference_rad`] and
    /// [`ContactTable::roll_angle_rad`] then return 0 and
    /// [`ContactTable::has_contact_angles`] is false.
    pub fn from_delta_r_table(delta_r: &DeltaRFunction) -> Result<ContactTable> {
        let n = delta_r.y_mm().len();
        ContactTable::build(
            delta_r.y_mm().iter().map(|y| y * 1e-3).collect(),
            delta_r.delta_r_mm().iter().map(|d| d * 1e-3).collect(),
            vec![0.0; n],
            vec![0.0; n],
            false,
            delta_r.clone(),
        )
    }

    /// From a Δr table and the contact-angle difference γ_R − γ_L (rad) at
    /// each of its points (linear in between, like Δr). The roll angle is
    /// not known: [`ContactTable::roll_angle_rad`] returns 0;
    /// [`ContactTable::has_contact_angles`] is true.
    ///
    /// # Errors
    /// [`RailError::InvalidParameter`] if the lengths differ or an angle is
    /// not finite (`delta_gamma[i]`).
    ///
    /// # Example
    /// ```
    /// use models_rail::conicity::DeltaRFunction;
    /// use models_rail::contact::ContactTable;
    /// let y: Vec<f64> = (-50..=50).map(|i| i as f64 * 0.2).collect(); // ±10 mm
    /// let dr = DeltaRFunction::new(y.clone(), y.iter().map(|v| 0.3 * v).collect())?;
    /// let gamma: Vec<f64> = y.iter().map(|v| 0.01 * v).collect(); // 0.01 rad per mm
    /// let t = ContactTable::from_delta_r_and_angles(&dr, &gamma)?;
    /// assert!((t.contact_angle_difference_rad(0.0025) - 0.025).abs() < 1e-12);
    /// assert!(t.has_contact_angles());
    /// # Ok::<(), models_rail::RailError>(())
    /// ```
    pub fn from_delta_r_and_angles(
        delta_r: &DeltaRFunction,
        delta_gamma_rad: &[f64],
    ) -> Result<ContactTable> {
        let n = delta_r.y_mm().len();
        if delta_gamma_rad.len() != n {
            return Err(RailError::invalid(
                "delta_gamma",
                format!(
                    "{} contact-angle values for {n} Δr points",
                    delta_gamma_rad.len()
                ),
            ));
        }
        if let Some(i) = delta_gamma_rad.iter().position(|g| !g.is_finite()) {
            return Err(RailError::invalid(
                format!("delta_gamma[{i}]"),
                format!("must be finite, got {}", delta_gamma_rad[i]),
            ));
        }
        ContactTable::build(
            delta_r.y_mm().iter().map(|y| y * 1e-3).collect(),
            delta_r.delta_r_mm().iter().map(|d| d * 1e-3).collect(),
            delta_gamma_rad.to_vec(),
            vec![0.0; n],
            true,
            delta_r.clone(),
        )
    }

    /// Reads a Δr table file: `y_mm,delta_r_mm` as
    /// [`DeltaRFunction::from_csv_file`] reads it, and the contact-angle
    /// difference γ_R − γ_L (rad) if the header has a
    /// [`DELTA_GAMMA_COLUMN`] (`delta_gamma_rad`) column
    /// ([`ContactTable::from_delta_r_and_angles`]); without it, as
    /// [`ContactTable::from_delta_r_table`].
    ///
    /// # Errors
    /// [`RailError::Io`] if the file cannot be read; as
    /// [`ContactTable::from_csv_str`] otherwise.
    pub fn from_csv_file(path: impl AsRef<Path>) -> Result<ContactTable> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|source| RailError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        ContactTable::from_csv_str(&text, &path.display().to_string())
    }

    /// Parses a Δr table (see [`ContactTable::from_csv_file`]);
    /// `source_name` labels errors.
    ///
    /// # Errors
    /// [`RailError::Parse`] naming `source_name`, the line and the column
    /// for malformed rows, non-increasing y, too few rows.
    ///
    /// # Example
    /// ```
    /// use models_rail::contact::ContactTable;
    /// let text = "y_mm,delta_r_mm,delta_gamma_rad\n-4,-1.6,-0.04\n0,0,0\n4,1.6,0.04\n";
    /// let t = ContactTable::from_csv_str(text, "cone.csv")?;
    /// assert!((t.delta_r_m(0.002) - 0.8e-3).abs() < 1e-15);
    /// assert!((t.contact_angle_difference_rad(0.002) - 0.02).abs() < 1e-15);
    /// let e = ContactTable::from_csv_str("y_mm,delta_r_mm\n0,0\n1,x\n", "bad.csv").unwrap_err();
    /// assert!(e.to_string().starts_with("bad.csv:3: field `delta_r_mm`"), "{e}");
    /// # Ok::<(), models_rail::RailError>(())
    /// ```
    pub fn from_csv_str(text: &str, source_name: &str) -> Result<ContactTable> {
        let delta_r = DeltaRFunction::from_csv_str(text, source_name)?;
        let has_angles = header_fields(text)
            .is_some_and(|h| h.iter().any(|f| f.eq_ignore_ascii_case(DELTA_GAMMA_COLUMN)));
        if !has_angles {
            return ContactTable::from_delta_r_table(&delta_r);
        }
        let rows = read_two_columns(
            text,
            source_name,
            Some(["y_mm", DELTA_GAMMA_COLUMN]),
            ["y_mm", DELTA_GAMMA_COLUMN],
        )?;
        let gamma: Vec<f64> = rows.iter().map(|r| r.values[1]).collect();
        ContactTable::from_delta_r_and_angles(&delta_r, &gamma)
    }

    fn build(
        y_m: Vec<f64>,
        delta_r_m: Vec<f64>,
        angles: Vec<f64>,
        roll: Vec<f64>,
        has_contact_angles: bool,
        delta_r: DeltaRFunction,
    ) -> Result<ContactTable> {
        let n = y_m.len();
        if n < 3 {
            return Err(RailError::invalid(
                "contact_table",
                "needs at least 3 points",
            ));
        }
        let step = (y_m[n - 1] - y_m[0]) / (n - 1) as f64;
        let uniform = y_m
            .iter()
            .enumerate()
            .all(|(i, &y)| (y - (y_m[0] + i as f64 * step)).abs() <= 1e-9 * step);
        let conicity = ConicityFunction::compute(
            &delta_r,
            Method::Kinematic,
            CONICITY_MAX_MM,
            CONICITY_STEP_MM,
        )?;
        Ok(ContactTable {
            y_m,
            uniform_step_m: if uniform { step } else { 0.0 },
            delta_r_m,
            contact_angle_difference_rad: angles,
            roll_rad: roll,
            has_contact_angles,
            delta_r,
            conicity,
        })
    }

    /// The same table with the conicity function computed by `method`.
    pub fn with_conicity_method(mut self, method: Method) -> Result<ContactTable> {
        self.conicity =
            ConicityFunction::compute(&self.delta_r, method, CONICITY_MAX_MM, CONICITY_STEP_MM)?;
        Ok(self)
    }

    /// Tabulated range of the displacement, m.
    pub fn y_range_m(&self) -> (f64, f64) {
        (self.y_m[0], self.y_m[self.y_m.len() - 1])
    }

    /// Whether contact angles are known (false for a table built from Δr
    /// alone). The roll angle is known only for a table from a contact
    /// sweep; from a Δr table it is 0.
    pub fn has_contact_angles(&self) -> bool {
        self.has_contact_angles
    }

    /// The underlying Δr table (mm).
    pub fn delta_r_function(&self) -> &DeltaRFunction {
        &self.delta_r
    }

    /// Linear interpolation of `values` at `y_m`, linear extrapolation
    /// outside.
    fn lookup(&self, values: &[f64], y_m: f64) -> f64 {
        let n = self.y_m.len();
        let (lo, hi) = self.y_range_m();
        if y_m.is_nan() {
            return f64::NAN;
        }
        if y_m < lo || y_m > hi {
            // Slope over the last END_FIT_MM (or the whole table if shorter).
            let (a, b) = if y_m < lo {
                (
                    0,
                    self.y_m
                        .partition_point(|&y| y < lo + END_FIT_MM * 1e-3)
                        .clamp(1, n - 1),
                )
            } else {
                (
                    self.y_m
                        .partition_point(|&y| y <= hi - END_FIT_MM * 1e-3)
                        .min(n - 2),
                    n - 1,
                )
            };
            let slope = (values[b] - values[a]) / (self.y_m[b] - self.y_m[a]);
            let (y_end, v_end) = if y_m < lo {
                (lo, values[0])
            } else {
                (hi, values[n - 1])
            };
            return v_end + slope * (y_m - y_end);
        }
        let k = if self.uniform_step_m > 0.0 {
            (((y_m - lo) / self.uniform_step_m) as usize).min(n - 2)
        } else {
            self.y_m.partition_point(|&y| y <= y_m).clamp(1, n - 1) - 1
        };
        let t = (y_m - self.y_m[k]) / (self.y_m[k + 1] - self.y_m[k]);
        values[k] + t * (values[k + 1] - values[k])
    }

    /// Rolling radius difference Δr = r_right − r_left, m, for the wheelset
    /// displaced `y_m` (m, positive to the right) relative to the track.
    pub fn delta_r_m(&self, y_m: f64) -> f64 {
        self.lookup(&self.delta_r_m, y_m)
    }

    /// Contact angle difference γ_right − γ_left, rad, at displacement `y_m`.
    pub fn contact_angle_difference_rad(&self, y_m: f64) -> f64 {
        self.lookup(&self.contact_angle_difference_rad, y_m)
    }

    /// Wheelset roll angle, rad (positive right wheel up), at displacement
    /// `y_m`.
    pub fn roll_angle_rad(&self, y_m: f64) -> f64 {
        self.lookup(&self.roll_rad, y_m)
    }

    /// The equivalent conicity function λ(ŷ) (kinematic by default) with
    /// its slope dλ/dŷ.
    pub fn equivalent_conicity_fn(&self) -> &ConicityFunction {
        &self.conicity
    }
}
