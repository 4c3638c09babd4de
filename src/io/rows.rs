//! Row-at-a-time reading of a numeric table from a CSV file, a Parquet file
//! or a [`ColumnTable`] in memory: one reader under the measurement and
//! track-geometry readers, so the three give the same rows, the same
//! checks and the same located errors.
//!
//! The format of a file is chosen by its extension ([`TableFormat::of`]).
//! A Parquet file is read in record batches of [`BATCH_ROWS`] rows, only
//! the columns asked for, so memory does not grow with the recording.
//! Columnar rows are located as the CSV line they would be on (data row
//! k, counted from 0, is line k + 2), so that a recording converted from
//! CSV to Parquet reports a bad value at the same place.

use std::fs::File;
use std::io::Read;
use std::path::{Path, PathBuf};

use arrow_array::cast::AsArray;
use arrow_array::types::{Float32Type, Float64Type, Int32Type, Int64Type};
use arrow_array::{Array, RecordBatch};
use arrow_schema::DataType;
use parquet::arrow::ProjectionMask;
use parquet::arrow::arrow_reader::{ParquetRecordBatchReader, ParquetRecordBatchReaderBuilder};

use super::columns::ColumnTable;
use super::csv_error::csv_error;
use super::fields::{FieldValue, parse_number};
use crate::error::{Result, ToolError};

/// Rows per Parquet record batch, read or written.
pub const BATCH_ROWS: usize = 8192;

/// Where a table comes from: a file (CSV or Parquet by its extension), or
/// columns in memory with the name errors give it.
#[derive(Debug, Clone, Copy)]
pub enum Source<'a> {
    /// A CSV or Parquet file ([`TableFormat::of`]).
    File(&'a Path),
    /// Columns in memory; `name` stands where a file name would in errors.
    Table {
        /// The columns.
        table: &'a ColumnTable,
        /// The name errors give the table.
        name: &'a str,
    },
}

impl Source<'_> {
    /// The name errors give the source: the path, or the table's name.
    pub fn name(&self) -> PathBuf {
        match self {
            Source::File(p) => p.to_path_buf(),
            Source::Table { name, .. } => PathBuf::from(name),
        }
    }
}

/// A file format, chosen by the file's extension.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TableFormat {
    /// Comma-separated text with a header row (any extension but Parquet's).
    Csv,
    /// Apache Parquet (`.parquet`, `.pq`).
    Parquet,
}

impl TableFormat {
    /// The format of `path`: Parquet for the extensions `parquet` and `pq`
    /// (any case), CSV otherwise.
    ///
    /// ```
    /// use conicity::io::TableFormat;
    /// assert_eq!(TableFormat::of("run.parquet".as_ref()), TableFormat::Parquet);
    /// assert_eq!(TableFormat::of("run.PQ".as_ref()), TableFormat::Parquet);
    /// assert_eq!(TableFormat::of("run.csv".as_ref()), TableFormat::Csv);
    /// ```
    pub fn of(path: &Path) -> TableFormat {
        match path.extension().and_then(|e| e.to_str()) {
            Some(e) if e.eq_ignore_ascii_case("parquet") || e.eq_ignore_ascii_case("pq") => {
                TableFormat::Parquet
            }
            _ => TableFormat::Csv,
        }
    }
}

/// A Parquet error as a one-line [`ToolError`] naming the file.
pub(crate) fn parquet_error(path: &Path, e: impl std::fmt::Display) -> ToolError {
    ToolError::input(
        path,
        0,
        None,
        format!(
            "not a readable Parquet file: {}",
            e.to_string().replace('\n', " ")
        ),
    )
}

/// A row reader over the columns a caller asked for by name (its slots, in
/// the order asked).
pub(crate) struct Rows<R: Read> {
    path: PathBuf,
    inner: Inner<R>,
    /// Per slot, whether the source has the column.
    present: Vec<bool>,
    /// The source has no columns at all (an empty file).
    empty: bool,
}

enum Inner<R: Read> {
    Csv {
        reader: csv::Reader<R>,
        record: csv::StringRecord,
        /// Per slot, the CSV column.
        positions: Vec<Option<usize>>,
    },
    Columnar(Columnar),
}

/// Batches of columns: the present slots' values of `len` rows, NaN for a
/// null.
struct Columnar {
    batches: Batches,
    /// Per slot, the index into `values` (None: column absent).
    value_index: Vec<Option<usize>>,
    names: Vec<String>,
    values: Vec<Vec<f64>>,
    /// Row within the batch, of the current row (after `next`).
    at: usize,
    /// Rows read before the current batch.
    before: u64,
    started: bool,
}

enum Batches {
    /// The whole table as one batch, already in `values`.
    Table,
    Parquet(ParquetRecordBatchReader),
}

impl Rows<File> {
    /// Opens `source` for the columns `names`.
    ///
    /// # Errors
    /// [`ToolError::Io`] if a file cannot be opened; [`ToolError::Input`]
    /// for an unreadable Parquet file or a column that is not numeric.
    pub(crate) fn open(source: Source<'_>, names: &[&str]) -> Result<Rows<File>> {
        match source {
            Source::File(path) => match TableFormat::of(path) {
                TableFormat::Csv => {
                    let file = File::open(path).map_err(|e| ToolError::io(path, e))?;
                    Rows::csv(file, path, names)
                }
                TableFormat::Parquet => Rows::parquet(path, names),
            },
            Source::Table { table, name } => {
                let index: Vec<Option<usize>> = names
                    .iter()
                    .map(|n| table.names().iter().position(|h| h == n))
                    .collect();
                let mut values = Vec::new();
                let mut value_index = Vec::with_capacity(names.len());
                for i in &index {
                    value_index.push(i.map(|c| {
                        values.push(table.column_at(c).to_vec());
                        values.len() - 1
                    }));
                }
                Ok(Rows {
                    path: PathBuf::from(name),
                    present: index.iter().map(Option::is_some).collect(),
                    empty: table.names().is_empty(),
                    inner: Inner::Columnar(Columnar {
                        batches: Batches::Table,
                        value_index,
                        names: names.iter().map(|&n| n.to_owned()).collect(),
                        values,
                        at: 0,
                        before: 0,
                        started: false,
                    }),
                })
            }
        }
    }

    fn parquet(path: &Path, names: &[&str]) -> Result<Rows<File>> {
        let file = File::open(path).map_err(|e| ToolError::io(path, e))?;
        let builder =
            ParquetRecordBatchReaderBuilder::try_new(file).map_err(|e| parquet_error(path, e))?;
        let schema = builder.schema().clone();
        let mut roots = Vec::new();
        let mut present = Vec::with_capacity(names.len());
        for &name in names {
            match schema.index_of(name) {
                Ok(i) => {
                    let dt = schema.field(i).data_type();
                    if !numeric(dt) {
                        return Err(ToolError::input(
                            path,
                            1,
                            Some(name),
                            format!("the column's type is {dt}; a number is required"),
                        ));
                    }
                    roots.push(i);
                    present.push(true);
                }
                Err(_) => present.push(false),
            }
        }
        let mask = ProjectionMask::roots(builder.parquet_schema(), roots);
        let reader = builder
            .with_projection(mask)
            .with_batch_size(BATCH_ROWS)
            .build()
            .map_err(|e| parquet_error(path, e))?;
        let mut value_index = Vec::with_capacity(names.len());
        let mut k = 0;
        for &p in &present {
            value_index.push(p.then(|| {
                k += 1;
                k - 1
            }));
        }
        Ok(Rows {
            path: path.to_owned(),
            empty: schema.fields().is_empty(),
            inner: Inner::Columnar(Columnar {
                batches: Batches::Parquet(reader),
                value_index,
                names: names.iter().map(|&n| n.to_owned()).collect(),
                values: vec![Vec::with_capacity(BATCH_ROWS); k],
                at: 0,
                before: 0,
                started: false,
            }),
            present,
        })
    }
}

pub(crate) fn numeric(dt: &DataType) -> bool {
    matches!(
        dt,
        DataType::Float64 | DataType::Float32 | DataType::Int64 | DataType::Int32
    )
}

/// `array`'s values as f64 into `out` (cleared first), NaN for a null.
pub(crate) fn to_f64(array: &dyn Array, out: &mut Vec<f64>) {
    out.clear();
    let nulls = array.logical_nulls();
    let valid = |i: usize| nulls.as_ref().is_none_or(|n| n.is_valid(i));
    macro_rules! extend {
        ($t:ty) => {{
            let a = array.as_primitive::<$t>();
            out.extend(
                a.values()
                    .iter()
                    .enumerate()
                    .map(|(i, &v)| if valid(i) { v as f64 } else { f64::NAN }),
            );
        }};
    }
    match array.data_type() {
        DataType::Float64 => extend!(Float64Type),
        DataType::Float32 => extend!(Float32Type),
        DataType::Int64 => extend!(Int64Type),
        DataType::Int32 => extend!(Int32Type),
        // Checked when the file was opened.
        _ => out.resize(array.len(), f64::NAN),
    }
}

impl<R: Read> Rows<R> {
    /// A CSV from `inner` (header row first); errors name `path`.
    ///
    /// # Errors
    /// [`ToolError::Input`] for an unreadable header.
    pub(crate) fn csv(inner: R, path: &Path, names: &[&str]) -> Result<Rows<R>> {
        let mut reader = csv::ReaderBuilder::new()
            .trim(csv::Trim::All)
            .from_reader(inner);
        let headers = reader.headers().map_err(|e| csv_error(path, e))?.clone();
        let positions: Vec<Option<usize>> = names
            .iter()
            .map(|n| headers.iter().position(|h| h == *n))
            .collect();
        Ok(Rows {
            path: path.to_owned(),
            present: positions.iter().map(Option::is_some).collect(),
            empty: headers.iter().all(str::is_empty),
            inner: Inner::Csv {
                reader,
                record: csv::StringRecord::new(),
                positions,
            },
        })
    }

    /// The name errors give the source.
    pub(crate) fn path(&self) -> &Path {
        &self.path
    }

    /// Whether the source has the column of `slot`.
    pub(crate) fn has(&self, slot: usize) -> bool {
        self.present[slot]
    }

    /// Whether the source has no columns (an empty file).
    pub(crate) fn is_empty(&self) -> bool {
        self.empty
    }

    /// Moves to the next row; false at the end.
    ///
    /// # Errors
    /// [`ToolError::Input`] for a CSV row of the wrong length or a Parquet
    /// batch that cannot be decoded.
    pub(crate) fn next(&mut self) -> Result<bool> {
        match &mut self.inner {
            Inner::Csv { reader, record, .. } => reader
                .read_record(record)
                .map_err(|e| csv_error(&self.path, e)),
            Inner::Columnar(c) => c.next(&self.path),
        }
    }

    /// The current row's line (CSV line; columnar rows as the line they
    /// would be on in a CSV).
    pub(crate) fn line(&self) -> u64 {
        match &self.inner {
            Inner::Csv { record, .. } => record.position().map_or(0, csv::Position::line),
            Inner::Columnar(c) => c.before + c.at as u64 + 2,
        }
    }

    /// The current row's value in `slot`: a finite number, or empty (an
    /// empty CSV field, a null or NaN in a columnar source, an absent
    /// column).
    ///
    /// # Errors
    /// A message for text that is not a number and for infinite values (and
    /// NaN written out in a CSV).
    pub(crate) fn field(&self, slot: usize) -> std::result::Result<FieldValue, String> {
        match &self.inner {
            Inner::Csv {
                record, positions, ..
            } => match positions[slot] {
                Some(c) => parse_number(record.get(c).unwrap_or("")),
                None => Ok(FieldValue::Empty),
            },
            Inner::Columnar(c) => match c.value_index[slot] {
                Some(k) => {
                    let v = c.values[k][c.at];
                    if v.is_nan() {
                        Ok(FieldValue::Empty)
                    } else if v.is_finite() {
                        Ok(FieldValue::Number(v))
                    } else {
                        Err(format!(
                            "{v} is not a finite number; leave the value empty (NaN or null) \
                             for a missing sample"
                        ))
                    }
                }
                None => Ok(FieldValue::Empty),
            },
        }
    }
}

impl Columnar {
    fn next(&mut self, path: &Path) -> Result<bool> {
        if self.started {
            self.at += 1;
        }
        self.started = true;
        loop {
            let len = self.values.first().map_or(0, Vec::len);
            if self.at < len {
                return Ok(true);
            }
            // The table is one batch, loaded when it was opened.
            let Batches::Parquet(reader) = &mut self.batches else {
                return Ok(false);
            };
            let Some(batch) = reader.next() else {
                return Ok(false);
            };
            let batch = batch.map_err(|e| parquet_error(path, e))?;
            self.before += len as u64;
            self.at = 0;
            self.load(&batch);
            if self.values.is_empty() {
                return Ok(false);
            }
        }
    }

    fn load(&mut self, batch: &RecordBatch) {
        for (slot, k) in self.value_index.iter().enumerate() {
            if let Some(k) = *k
                && let Some(column) = batch.column_by_name(&self.names[slot])
            {
                to_f64(column.as_ref(), &mut self.values[k]);
            }
        }
    }
}
