//! Wheel and rail profiles on their track, as the `geometry` command and the
//! `[contact]` table of the `estimate` configuration name them: the
//! built-in S1002 wheel and 60E1 rail, or measured point lists; rail
//! inclination 1:N, gauge and back-to-back distance.

use models_rail::conicity::ConicityFunction;
use models_rail::contact::{
    AssemblyParameters, ContactSweep, ContactTable, SweepOptions, TrackAssembly,
};
/// A profile: a built-in one or a point-list file (the library's, shared
/// with the simulator's scenario files).
pub use models_rail::profile::ProfileSource;

use crate::error::Result;

/// Profiles and their assembly.
#[derive(Debug, Clone, PartialEq)]
pub struct ContactSetup {
    /// The wheel profile (both wheels).
    pub wheel: ProfileSource,
    /// The rail profile (both rails).
    pub rail: ProfileSource,
    /// Rail inclination 1:N (N = 40 is 1:40; `inf` for vertical rails).
    pub inclination_n: f64,
    /// Track gauge (mm).
    pub gauge_mm: f64,
    /// Wheelset back-to-back distance (mm).
    pub back_to_back_mm: f64,
}

impl Default for ContactSetup {
    /// S1002 on 60E1, 1:40, gauge 1435 mm, back-to-back 1360 mm
    /// (DESIGN.md §4).
    fn default() -> Self {
        let p = AssemblyParameters::default();
        ContactSetup {
            wheel: ProfileSource::S1002,
            rail: ProfileSource::Rail60E1,
            inclination_n: p.inclination_n,
            gauge_mm: p.gauge_mm,
            back_to_back_mm: p.back_to_back_mm,
        }
    }
}

impl ContactSetup {
    /// Checks the numbers; on failure returns the setting at fault
    /// (`inclination`, `gauge_mm`, `back_to_back_mm`) and what is wrong, for
    /// the caller to name as a command-line option or a TOML key.
    pub fn check(&self) -> std::result::Result<(), (&'static str, String)> {
        let n = self.inclination_n;
        if n.is_nan() || n <= 1.0 {
            return Err((
                "inclination",
                format!(
                    "rail inclination 1:N needs N > 1 (40 means 1:40; inf for vertical rails), got {n}"
                ),
            ));
        }
        let g = self.gauge_mm;
        if !(g.is_finite() && (1000.0..=2000.0).contains(&g)) {
            return Err((
                "gauge_mm",
                format!("track gauge must lie in 1000…2000 mm, got {g}"),
            ));
        }
        let b = self.back_to_back_mm;
        if !(b.is_finite() && b > 0.0 && b < g) {
            return Err((
                "back_to_back_mm",
                format!("back-to-back must be positive and below the gauge ({g} mm), got {b}"),
            ));
        }
        Ok(())
    }

    /// The assembly parameters (other values DESIGN.md §4 defaults).
    pub fn params(&self) -> AssemblyParameters {
        AssemblyParameters {
            back_to_back_mm: self.back_to_back_mm,
            ..AssemblyParameters::with_inclination_and_gauge(self.inclination_n, self.gauge_mm)
        }
    }

    /// Loads the profiles and places them.
    ///
    /// # Errors
    /// Profile-file errors (file and line), invalid assembly values.
    pub fn assembly(&self) -> Result<TrackAssembly> {
        Ok(TrackAssembly::symmetric(
            self.params(),
            self.wheel.load()?,
            self.rail.load()?,
        )?)
    }

    /// The contact solution over ±15 mm at 0.01 mm (the library default, the
    /// same grid the simulator's contact table uses).
    ///
    /// # Errors
    /// As [`ContactSetup::assembly`]; contact-solution failures.
    pub fn sweep(&self) -> Result<ContactSweep> {
        Ok(ContactSweep::compute(
            &self.assembly()?,
            &SweepOptions::default(),
        )?)
    }

    /// The nominal conicity function λ(ŷ) (EN 15302 kinematic), for paper
    /// Eq. 35: the same function the simulator reports as the true conicity
    /// for these profiles.
    ///
    /// # Errors
    /// As [`ContactSetup::sweep`].
    pub fn conicity_function(&self) -> Result<ConicityFunction> {
        let table = ContactTable::from_sweep(&self.sweep()?)?;
        Ok(table.equivalent_conicity_fn().clone())
    }

    /// A legend label, e.g. `S1002/60E1 1:40, gauge 1435 mm`.
    pub fn label(&self) -> String {
        format!(
            "{}/{} 1:{}, gauge {} mm",
            self.wheel.name(),
            self.rail.name(),
            self.inclination_n,
            self.gauge_mm
        )
    }

    /// A file-name stem, e.g. `s1002_60e1_1in40_g1435`.
    pub fn slug(&self) -> String {
        let clean = |s: String| {
            s.chars()
                .map(|c| {
                    if c.is_ascii_alphanumeric() {
                        c.to_ascii_lowercase()
                    } else {
                        '_'
                    }
                })
                .collect::<String>()
        };
        format!(
            "{}_{}_1in{}_g{}",
            clean(self.wheel.name()),
            clean(self.rail.name()),
            self.inclination_n,
            self.gauge_mm
        )
    }
}
