//! The contact solution over a fine grid of lateral displacements.

use serde::{Deserialize, Serialize};

use super::assembly::TrackAssembly;
use super::solver::ContactSolution;
use super::wheel_side::WheelSide;
use crate::conicity::DeltaRFunction;
use crate::error::{RailError, Result};

/// Grid and jump detection of a [`ContactSweep`].
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SweepOptions {
    /// The sweep covers −y_max … +y_max, mm, or as far as the wheels stay on
    /// their rails' profiles.
    pub y_max_mm: f64,
    /// Lateral step, mm.
    pub step_mm: f64,
    /// A contact point that moves by more than this on the wheel profile
    /// between neighbouring displacements has jumped, mm.
    pub jump_threshold_mm: f64,
}

impl Default for SweepOptions {
    fn default() -> Self {
        SweepOptions {
            y_max_mm: 15.0,
            step_mm: 0.01,
            jump_threshold_mm: 1.0,
        }
    }
}

/// A contact point jump between two neighbouring lateral displacements: the
/// contact changes from one local minimum of the gap to another (two-point
/// contact in between).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ContactJump {
    /// The wheel whose contact point jumps.
    pub side: WheelSide,
    /// Displacement before the jump, mm.
    pub y_before_mm: f64,
    /// Displacement after the jump, mm.
    pub y_after_mm: f64,
    /// Position on the wheel profile (S, mm) before.
    pub wheel_before_mm: f64,
    /// Position on the wheel profile (S, mm) after.
    pub wheel_after_mm: f64,
    /// Position on the rail profile (u, mm) before.
    pub rail_before_mm: f64,
    /// Position on the rail profile (u, mm) after.
    pub rail_after_mm: f64,
}

/// Rigid contact solutions on a uniform grid of lateral displacements, with
/// the contact jumps found along it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ContactSweep {
    step_mm: f64,
    solutions: Vec<ContactSolution>,
    jumps: Vec<ContactJump>,
    /// Why the sweep stopped short of −y_max and +y_max, if it did.
    limits: [Option<String>; 2],
}

impl ContactSweep {
    /// Solves the contact at y = k·step for |y| ≤ y_max, marching outwards
    /// from the centre (each solution starts from its neighbour's roll). A
    /// side stops where no solution exists (the wheel would leave the
    /// profiles); [`ContactSweep::limits`] says why.
    ///
    /// ```
    /// use models_rail::contact::{AssemblyParameters, ContactSweep, SweepOptions, TrackAssembly};
    /// let track = TrackAssembly::s1002_60e1(AssemblyParameters::default())?;
    /// let options = SweepOptions { y_max_mm: 3.0, step_mm: 0.05, ..SweepOptions::default() };
    /// let sweep = ContactSweep::compute(&track, &options)?;
    /// assert_eq!(sweep.y_range_mm(), (-3.0, 3.0));
    /// let dr = sweep.delta_r()?; // Δr(y) for the conicity methods
    /// assert!(dr.eval_mm(2.0).unwrap() > 0.0);
    /// # Ok::<(), models_rail::RailError>(())
    /// ```
    pub fn compute(assembly: &TrackAssembly, options: &SweepOptions) -> Result<ContactSweep> {
        let o = options;
        if !(o.step_mm.is_finite() && o.step_mm > 0.0 && o.step_mm <= 1.0) {
            return Err(RailError::invalid(
                "sweep.step_mm",
                format!("must be in (0, 1] mm, got {}", o.step_mm),
            ));
        }
        if !(o.y_max_mm.is_finite() && o.y_max_mm >= o.step_mm) {
            return Err(RailError::invalid(
                "sweep.y_max_mm",
                format!("must be at least one step, got {}", o.y_max_mm),
            ));
        }
        if !(o.jump_threshold_mm.is_finite() && o.jump_threshold_mm > 0.0) {
            return Err(RailError::invalid(
                "sweep.jump_threshold_mm",
                format!("must be positive, got {}", o.jump_threshold_mm),
            ));
        }
        let n = (o.y_max_mm / o.step_mm + 1e-9).floor() as usize;
        let centre = assembly.solve_from(0.0, 0.0)?;
        let mut limits = [None, None];
        let mut sides: [Vec<ContactSolution>; 2] = [Vec::new(), Vec::new()];
        for (d, direction) in [-1.0_f64, 1.0].into_iter().enumerate() {
            let branch = &mut sides[d];
            let (mut prev, mut prev2) = (centre.roll_rad, centre.roll_rad);
            for k in 1..=n {
                let y = direction * k as f64 * o.step_mm;
                let guess = 2.0 * prev - prev2;
                match assembly.solve_from(y, guess) {
                    Ok(s) => {
                        prev2 = prev;
                        prev = s.roll_rad;
                        branch.push(s);
                    }
                    Err(e) => {
                        limits[d] = Some(format!("stopped at y = {y:.3} mm: {e}"));
                        break;
                    }
                }
            }
        }
        let [left, right] = sides;
        let mut solutions: Vec<ContactSolution> = left.into_iter().rev().collect();
        solutions.push(centre);
        solutions.extend(right);
        let jumps = find_jumps(&solutions, o.jump_threshold_mm);
        Ok(ContactSweep {
            step_mm: o.step_mm,
            solutions,
            jumps,
            limits,
        })
    }

    /// The solutions, ordered by increasing displacement.
    pub fn solutions(&self) -> &[ContactSolution] {
        &self.solutions
    }

    /// Lateral step, mm.
    pub fn step_mm(&self) -> f64 {
        self.step_mm
    }

    /// First and last displacement solved, mm.
    pub fn y_range_mm(&self) -> (f64, f64) {
        (
            self.solutions[0].y_mm,
            self.solutions[self.solutions.len() - 1].y_mm,
        )
    }

    /// The contact jumps, ordered by displacement.
    pub fn jumps(&self) -> &[ContactJump] {
        &self.jumps
    }

    /// Why the sweep stopped before −y_max (index 0) and +y_max (index 1).
    pub fn limits(&self) -> &[Option<String>; 2] {
        &self.limits
    }

    /// Δr(y) of the sweep as a table for the conicity methods.
    pub fn delta_r(&self) -> Result<DeltaRFunction> {
        DeltaRFunction::new(
            self.solutions.iter().map(|s| s.y_mm).collect(),
            self.solutions.iter().map(|s| s.delta_r_mm()).collect(),
        )
    }
}

fn find_jumps(solutions: &[ContactSolution], threshold_mm: f64) -> Vec<ContactJump> {
    let mut jumps = Vec::new();
    for w in solutions.windows(2) {
        for side in [WheelSide::Right, WheelSide::Left] {
            let (a, b) = (w[0].contact(side), w[1].contact(side));
            if (a.wheel_lateral_mm - b.wheel_lateral_mm).abs() > threshold_mm {
                jumps.push(ContactJump {
                    side,
                    y_before_mm: w[0].y_mm,
                    y_after_mm: w[1].y_mm,
                    wheel_before_mm: a.wheel_lateral_mm,
                    wheel_after_mm: b.wheel_lateral_mm,
                    rail_before_mm: a.rail_lateral_mm,
                    rail_after_mm: b.rail_lateral_mm,
                });
            }
        }
    }
    jumps
}
