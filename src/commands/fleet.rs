//! `conicity fleet MANIFEST --out DIR`: every recording of a fleet
//! estimated in parallel, into one trend table and a figure per vehicle
//! (docs/fleet.md).
//!
//! Each recording runs on one core (the estimator is sequential in time);
//! recordings are spread over `--threads` cores with rayon. Every finished
//! recording is recorded at once ([`RecordStore`]), so a killed run loses
//! nothing written and a rerun estimates only what is left. A recording
//! that fails is reported in the trend table's `error` column and does not
//! stop the others.

use std::path::Path;
use std::sync::atomic::{AtomicUsize, Ordering};

use rayon::prelude::*;

use crate::cli::FleetArgs;
use crate::error::{Result, ToolError};
use crate::fleet::{
    ManifestRow, RecordStore, TrendRow, draw_trends, estimate_recording, read_manifest, write_trend,
};

/// What a fleet run did.
#[derive(Debug, Clone, PartialEq)]
pub struct FleetSummary {
    /// Recordings in the manifest.
    pub recordings: usize,
    /// Recordings estimated by this run.
    pub estimated: usize,
    /// Recordings skipped because a record of them existed.
    pub skipped: usize,
    /// Recordings that failed (their `error` is in the trend).
    pub failed: usize,
    /// The trend rows, in manifest order (leading, trailing per recording).
    pub trend: Vec<TrendRow>,
}

/// Runs the command.
///
/// # Errors
/// [`ToolError::Input`] for a bad manifest; [`ToolError::Io`] for output
/// that cannot be written. A bad recording is not an error of the command.
pub fn run(args: &FleetArgs) -> Result<()> {
    let summary = fleet(&args.manifest, &args.out, args.threads)?;
    eprintln!(
        "fleet: {} recordings ({} estimated, {} already done, {} failed) into {}",
        summary.recordings,
        summary.estimated,
        summary.skipped,
        summary.failed,
        args.out.display()
    );
    if summary.failed > 0 {
        eprintln!(
            "warning: {} recordings failed; the trend table's `error` column says why",
            summary.failed
        );
    }
    Ok(())
}

/// The fleet run of [`run`] as a function: `threads` cores (`None`: all).
///
/// # Errors
/// As [`run`].
pub fn fleet(manifest: &Path, out: &Path, threads: Option<usize>) -> Result<FleetSummary> {
    let rows = read_manifest(manifest)?;
    let base = manifest.parent().unwrap_or(Path::new(""));
    std::fs::create_dir_all(out).map_err(|e| ToolError::io(out, e))?;
    let store = RecordStore::open(out)?;
    let todo: Vec<&ManifestRow> = rows.iter().filter(|r| store.done(r).is_none()).collect();
    let skipped = rows.len() - todo.len();

    let mut pool = rayon::ThreadPoolBuilder::new()
        // The estimator's fixed-size filters are large; room for them on
        // every worker.
        .stack_size(16 << 20);
    if let Some(n) = threads {
        pool = pool.num_threads(n);
    }
    let pool = pool
        .build()
        .map_err(|e| super::console::usage("--threads", e.to_string()))?;
    let bar = super::console::progress_bar(todo.len() as u64, "recordings");
    let failed = AtomicUsize::new(0);
    let saved: Vec<Result<()>> = pool.install(|| {
        todo.par_iter()
            .map(|row| {
                let trend = estimate_recording(row, base);
                if trend.iter().any(|t| !t.error.is_empty()) {
                    failed.fetch_add(1, Ordering::Relaxed);
                }
                let saved = store.save(row, &trend);
                bar.inc(1);
                saved
            })
            .collect()
    });
    bar.finish_and_clear();
    saved.into_iter().collect::<Result<()>>()?;

    let mut trend = Vec::with_capacity(2 * rows.len());
    for row in &rows {
        let rows = match store.done(row) {
            Some(r) => r,
            // Failed this time (its record holds the error), or a record
            // that could not be read back.
            None => read_failed(&store, row)?,
        };
        trend.extend(rows);
    }
    write_trend(&out.join("trend.csv"), &trend)?;
    write_trend(&out.join("trend.parquet"), &trend)?;
    let figures = out.join("figures");
    std::fs::create_dir_all(&figures).map_err(|e| ToolError::io(&figures, e))?;
    draw_trends(&figures, &trend)?;
    Ok(FleetSummary {
        recordings: rows.len(),
        estimated: todo.len(),
        skipped,
        failed: trend
            .chunks(2)
            .filter(|c| c.iter().any(|t| !t.error.is_empty()))
            .count(),
        trend,
    })
}

/// The rows of a recording whose record holds an error.
fn read_failed(store: &RecordStore, row: &ManifestRow) -> Result<Vec<TrendRow>> {
    let path = store.path(row);
    let text = std::fs::read_to_string(&path).map_err(|e| ToolError::io(&path, e))?;
    let value: serde_json::Value = serde_json::from_str(&text)
        .map_err(|e| ToolError::input(&path, e.line(), None, e.to_string()))?;
    serde_json::from_value(value["rows"].clone())
        .map_err(|e| ToolError::input(&path, 0, Some("rows"), e.to_string()))
}
