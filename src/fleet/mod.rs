//! Fleet condition monitoring (issue 18): a manifest of recordings, each
//! estimated on its own ([`estimate_recording`], the function a
//! distributed engine maps over the manifest), results kept per recording
//! so an interrupted run resumes ([`RecordStore`]), and the trend table and
//! figures a railway watches as its wheels wear ([`TrendRow`]).
//! `conicity fleet` (`crate::commands::fleet`) runs it on all cores.

mod manifest;
mod recording;
mod records;
mod trend;

pub use manifest::{MANIFEST_COLUMNS, ManifestRow, days_from_iso_date, read_manifest};
pub use recording::{converged_after_s, estimate_recording};
pub use records::RecordStore;
pub use trend::{TREND_COLUMNS, TrendRow, draw_trends, safe_name, write_trend};
