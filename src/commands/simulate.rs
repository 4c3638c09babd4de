//! `conicity simulate SCENARIO.toml --out DIR`: the truth run of a scenario
//! file, its CSVs (DESIGN.md §8; docs/simulator.md) and the truth vehicle
//! (`vehicle_truth.toml`). Speed profiles (`[[speed]]`), sensor biases and
//! a track record in error (`[recording] offset_m`, `scale_error`) are the
//! scenario's (docs/simulator.md).
//!
//! The files are written into a staging directory inside `DIR` and renamed
//! into place when the run is complete, so an interrupted run leaves no
//! truncated file under a final name.

use models_rail::simulator::{Scenario, simulate_to_dir};

use crate::cli::SimulateArgs;
use crate::error::{Result, ToolError};

/// Runs the command.
///
/// # Errors
/// Scenario errors naming the file, line and key; file errors; simulation
/// failures.
pub fn run(args: &SimulateArgs) -> Result<()> {
    let scenario = Scenario::from_file(&args.scenario)?;
    let dir = &args.out;
    std::fs::create_dir_all(dir).map_err(|e| ToolError::io(dir, e))?;
    let staging = dir.join(format!(".simulate.partial-{}", std::process::id()));
    let result = simulate_to_dir(&scenario, &staging);
    let files = match result {
        Ok(files) => files,
        Err(e) => {
            let _ = std::fs::remove_dir_all(&staging);
            return Err(e.into());
        }
    };
    let mut written = Vec::new();
    for staged in [
        &files.measurements,
        &files.truth,
        &files.track_geometry_recorded,
        &files.vehicle_truth,
    ] {
        let name = staged.file_name().unwrap_or_default();
        let target = dir.join(name);
        std::fs::rename(staged, &target).map_err(|e| ToolError::io(&target, e))?;
        written.push(target);
    }
    let _ = std::fs::remove_dir(&staging);
    // With a speed profile, say the range of speeds the run covers.
    let speeds = if scenario.speed.is_empty() {
        String::new()
    } else {
        let (lo, hi) = scenario
            .speed
            .iter()
            .map(|s| s.end_speed_mps)
            .fold((scenario.speed_mps, scenario.speed_mps), |(lo, hi), v| {
                (lo.min(v), hi.max(v))
            });
        format!(", {:.0}–{:.0} km/h", lo * 3.6, hi * 3.6)
    };
    eprintln!(
        "simulated `{}`: {} samples ({:.1} s at {} Hz{speeds}) into {}",
        scenario.name,
        files.samples,
        scenario.duration_s,
        scenario.simulation.sample_rate_hz,
        dir.display()
    );
    let list: String = written
        .iter()
        .map(|w| format!("{}\n", w.display()))
        .collect();
    super::console::emit(&list)
}
