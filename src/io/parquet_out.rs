//! Writing numeric columns to a Parquet file, a record batch at a time:
//! the estimates ([`super::EstimatesSink::Parquet`]) and any
//! [`ColumnTable`] ([`super::write_table`]).
//!
//! Every column is `Float64`, nullable, NaN written as a null (the CSV's
//! empty field); Snappy compression, no dictionary (measured and estimated
//! values are nearly all distinct, so a dictionary is built only to be
//! dropped); row groups of [`ROW_GROUP_ROWS`] rows so the writer's
//! memory stays bounded.

use std::sync::Arc;

use arrow_array::{ArrayRef, Float64Array, RecordBatch};
use arrow_schema::{DataType, Field, Schema, SchemaRef};
use parquet::arrow::ArrowWriter;
use parquet::basic::Compression;
use parquet::file::properties::WriterProperties;

use super::atomic::AtomicFile;
use super::rows::BATCH_ROWS;
use crate::error::{Result, ToolError};

/// Rows per Parquet row group: bounds what the writer holds in memory
/// (about 0.5 MB a column before compression).
pub const ROW_GROUP_ROWS: usize = 8 * BATCH_ROWS;

/// Rows buffered as columns and written as record batches.
pub(crate) struct ParquetSink {
    writer: ArrowWriter<AtomicFile>,
    schema: SchemaRef,
    buffers: Vec<Vec<f64>>,
    path: std::path::PathBuf,
}

impl ParquetSink {
    /// Starts a Parquet file of `Float64` columns `names` in `out`.
    ///
    /// # Errors
    /// [`ToolError::Failed`] if the writer cannot start.
    pub(crate) fn new(out: AtomicFile, names: &[String]) -> Result<ParquetSink> {
        let path = out.path().to_owned();
        let schema: SchemaRef = Arc::new(Schema::new(
            names
                .iter()
                .map(|n| Field::new(n, DataType::Float64, true))
                .collect::<Vec<_>>(),
        ));
        let props = WriterProperties::builder()
            .set_compression(Compression::SNAPPY)
            .set_dictionary_enabled(false)
            .set_max_row_group_row_count(Some(ROW_GROUP_ROWS))
            .build();
        let writer = ArrowWriter::try_new(out, schema.clone(), Some(props))
            .map_err(|e| write_error(&path, e))?;
        Ok(ParquetSink {
            writer,
            schema,
            buffers: vec![Vec::with_capacity(BATCH_ROWS); names.len()],
            path,
        })
    }

    /// Appends one row (one value per column).
    ///
    /// # Errors
    /// [`ToolError::Io`] if a batch cannot be written.
    pub(crate) fn push(&mut self, row: &[f64]) -> Result<()> {
        for (b, &v) in self.buffers.iter_mut().zip(row) {
            b.push(v);
        }
        if self.buffers.first().is_some_and(|b| b.len() >= BATCH_ROWS) {
            self.write_batch()?;
        }
        Ok(())
    }

    /// Appends whole columns (each as long as the others).
    ///
    /// # Errors
    /// As [`ParquetSink::push`].
    pub(crate) fn push_columns(&mut self, columns: &[&[f64]]) -> Result<()> {
        let rows = columns.first().map_or(0, |c| c.len());
        for start in (0..rows).step_by(BATCH_ROWS) {
            let end = (start + BATCH_ROWS).min(rows);
            for (b, c) in self.buffers.iter_mut().zip(columns) {
                b.extend_from_slice(&c[start..end]);
            }
            self.write_batch()?;
        }
        Ok(())
    }

    fn write_batch(&mut self) -> Result<()> {
        if self.buffers.first().is_none_or(Vec::is_empty) {
            return Ok(());
        }
        let arrays: Vec<ArrayRef> = self
            .buffers
            .iter_mut()
            .map(|b| {
                let a: Float64Array = b.iter().map(|&v| (!v.is_nan()).then_some(v)).collect();
                b.clear();
                Arc::new(a) as ArrayRef
            })
            .collect();
        let batch = RecordBatch::try_new(self.schema.clone(), arrays)
            .map_err(|e| write_error(&self.path, e))?;
        self.writer
            .write(&batch)
            .map_err(|e| write_error(&self.path, e))
    }

    /// Writes what is buffered and the footer, and renames the file to its
    /// final name.
    ///
    /// # Errors
    /// [`ToolError::Io`] naming the file.
    pub(crate) fn finish(mut self) -> Result<std::path::PathBuf> {
        self.write_batch()?;
        let path = self.path.clone();
        let out = self
            .writer
            .into_inner()
            .map_err(|e| write_error(&path, e))?;
        out.commit()
    }
}

/// A Parquet or Arrow write failure as an I/O error naming the file.
fn write_error(path: &std::path::Path, e: impl std::fmt::Display) -> ToolError {
    ToolError::io(
        path,
        std::io::Error::other(format!("writing Parquet: {e}").replace('\n', " ")),
    )
}
