//! `conicity estimate`: the conicity estimator on a measurement table
//! ([`crate::estimation`], which also serves the fleet and the Python
//! package), and what the command prints on stderr.

use models_rail::estimator::ContactModel;

use crate::cli::EstimateArgs;
use crate::error::Result;
pub use crate::estimation::{
    EstimateSummary, Source, TableEstimate, estimate, estimate_table, estimate_table_columns,
    estimate_with_summary, period_from_interval,
};

/// Runs the command.
///
/// # Errors
/// [`ToolError::Input`](crate::error::ToolError::Input) naming file, line
/// and field for bad input; [`ToolError::Failed`](crate::error::ToolError::Failed)
/// naming the line when a filter step fails.
pub fn run(args: &EstimateArgs) -> Result<()> {
    let summary = estimate_with_summary(
        &args.measurements,
        args.track_geometry.as_deref(),
        args.config.as_deref(),
        &args.out,
        args.summary.as_deref(),
    )?;
    eprintln!(
        "estimate: {} rows, {} steps ({} bridging gaps) at {} Hz into {}",
        summary.rows,
        summary.steps,
        summary.gap_steps,
        1.0 / summary.sample_period_s,
        args.out.display()
    );
    eprintln!(
        "final conicity ({}): leading {:.4}, trailing {:.4}; windowed NIS flagged divergence on {} steps",
        match summary.contact {
            ContactModel::Linear => "linear contact, λ",
            ContactModel::Profile => "profile contact, tanγe(3 mm)",
        },
        summary.conicity[0],
        summary.conicity[1],
        summary.diverging_steps
    );
    for (name, note) in ["leading", "trailing"].iter().zip(&summary.notes) {
        if let Some(note) = note {
            eprintln!("warning: {name} wheelset: {note}");
        }
    }
    Ok(())
}
