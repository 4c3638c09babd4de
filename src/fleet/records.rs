//! What makes a fleet run resumable: each recording's trend rows are
//! written to their own small file (`records/<name>.json`, atomically) as
//! soon as the recording is done, so an interrupted run loses nothing
//! written and a rerun estimates only the recordings without a record.

use std::path::{Path, PathBuf};

use super::manifest::ManifestRow;
use super::trend::{TrendRow, safe_name};
use crate::error::{Result, ToolError};
use crate::io::write_atomic;

/// One recording's record: the manifest row it was estimated from and its
/// trend rows.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
struct Record {
    /// The manifest row, without its line (a row moved within the manifest
    /// is still done).
    manifest: [String; 6],
    rows: Vec<TrendRow>,
}

/// The folder of per-recording records under a fleet's output folder.
#[derive(Debug, Clone)]
pub struct RecordStore {
    dir: PathBuf,
}

fn key(row: &ManifestRow) -> [String; 6] {
    [
        row.recording.clone(),
        row.track_geometry.clone(),
        row.vehicle.clone(),
        row.bogie.clone(),
        row.date.clone(),
        row.config.clone(),
    ]
}

/// FNV-1a, 64 bit: a stable hash (unlike `std`'s, fixed across Rust
/// versions) to tell apart recordings whose safe names collide.
fn fnv1a(parts: &[String]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for p in parts {
        for b in p.bytes().chain([0]) {
            h ^= u64::from(b);
            h = h.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
    h
}

impl RecordStore {
    /// The store in `out/records`, created if needed.
    ///
    /// # Errors
    /// [`ToolError::Io`] if the folder cannot be created.
    pub fn open(out: &Path) -> Result<RecordStore> {
        let dir = out.join("records");
        std::fs::create_dir_all(&dir).map_err(|e| ToolError::io(&dir, e))?;
        Ok(RecordStore { dir })
    }

    /// The record file of `row`: its recording's safe name and a hash of
    /// the whole manifest row, so a changed track geometry, configuration
    /// or date is a new record.
    pub fn path(&self, row: &ManifestRow) -> PathBuf {
        let k = key(row);
        let stem = safe_name(&row.recording);
        self.dir.join(format!("{stem}-{:016x}.json", fnv1a(&k)))
    }

    /// The trend rows recorded for `row`, if a record of exactly this
    /// manifest row exists and it did not fail (a failed recording is
    /// tried again). A record that cannot be read is ignored (estimated
    /// again).
    pub fn done(&self, row: &ManifestRow) -> Option<Vec<TrendRow>> {
        let text = std::fs::read_to_string(self.path(row)).ok()?;
        let record: Record = serde_json::from_str(&text).ok()?;
        (record.manifest == key(row) && record.rows.iter().all(|r| r.error.is_empty()))
            .then_some(record.rows)
    }

    /// Records `rows` for `row` (atomically).
    ///
    /// # Errors
    /// [`ToolError::Io`] naming the file.
    pub fn save(&self, row: &ManifestRow, rows: &[TrendRow]) -> Result<()> {
        let record = Record {
            manifest: key(row),
            rows: rows.to_vec(),
        };
        let path = self.path(row);
        let text = serde_json::to_string_pretty(&record)
            .map_err(|e| ToolError::io(&path, std::io::Error::other(e.to_string())))?;
        write_atomic(&path, text.as_bytes()).map(|_| ())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_record_is_found_only_for_the_same_row_and_only_when_it_succeeded() {
        let dir = tempfile::tempdir().unwrap();
        let store = RecordStore::open(dir.path()).unwrap();
        let row = ManifestRow {
            line: 2,
            recording: "rec/a b.csv".into(),
            track_geometry: String::new(),
            vehicle: "v".into(),
            bogie: "1".into(),
            date: "2026-01-05".into(),
            config: String::new(),
        };
        let trend = TrendRow {
            vehicle: "v".into(),
            bogie: "1".into(),
            date: "2026-01-05".into(),
            recording: row.recording.clone(),
            wheelset: 1,
            conicity: Some(0.2),
            conicity_std: Some(0.01),
            np_per_mm: None,
            converged_s: Some(1.5),
            nis_flagged_fraction: Some(0.0),
            error: String::new(),
        };
        assert_eq!(store.done(&row), None);
        store.save(&row, std::slice::from_ref(&trend)).unwrap();
        assert_eq!(store.done(&row), Some(vec![trend.clone()]));
        // Moved in the manifest: still done. Another date: not.
        assert!(
            store
                .done(&ManifestRow {
                    line: 9,
                    ..row.clone()
                })
                .is_some()
        );
        let other = ManifestRow {
            date: "2026-01-06".into(),
            ..row.clone()
        };
        assert_eq!(store.done(&other), None);
        // A failed recording is tried again.
        let failed = TrendRow {
            error: "x".into(),
            ..trend
        };
        store.save(&row, &[failed]).unwrap();
        assert_eq!(store.done(&row), None);
    }
}
