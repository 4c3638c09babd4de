//! A whole numeric table read from or written to a file, CSV or Parquet by
//! the extension: for converting recordings between the two formats
//! (`conicity convert`) and for programs that hold a recording in memory.
//! `estimate` itself streams ([`super::MeasurementReader`]).

use std::fs::File;
use std::path::Path;

use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;

use super::atomic::AtomicFile;
use super::columns::ColumnTable;
use super::csv_error::csv_error;
use super::fields::fmt_f64;
use super::parquet_out::ParquetSink;
use super::parse_number;
use super::rows::{BATCH_ROWS, TableFormat, numeric, parquet_error, to_f64};
use crate::error::{Result, ToolError};

/// Reads every column of a numeric CSV or Parquet file; an empty field (or
/// null) becomes NaN.
///
/// # Errors
/// [`ToolError::Io`] if the file cannot be read; [`ToolError::Input`]
/// naming line and column for a field that is not a number, a Parquet
/// column that is not numeric, or two columns of one name.
///
/// ```
/// use conicity::io::{ColumnTable, read_table, write_table};
/// let dir = std::env::temp_dir().join(format!("conicity-table-doc-{}", std::process::id()));
/// std::fs::create_dir_all(&dir)?;
/// let mut t = ColumnTable::new();
/// t.push("time_s", vec![0.0, 0.001])?;
/// t.push("accel_bogie_mps2", vec![0.1, f64::NAN])?;
/// for name in ["t.csv", "t.parquet"] {
///     write_table(&dir.join(name), &t)?;
///     let back = read_table(&dir.join(name))?;
///     assert_eq!(back.column("time_s"), t.column("time_s"));
///     assert!(back.column("accel_bogie_mps2").unwrap()[1].is_nan());
/// }
/// # std::fs::remove_dir_all(&dir)?;
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub fn read_table(path: &Path) -> Result<ColumnTable> {
    match TableFormat::of(path) {
        TableFormat::Csv => read_csv(path),
        TableFormat::Parquet => read_parquet(path),
    }
}

fn read_csv(path: &Path) -> Result<ColumnTable> {
    let file = File::open(path).map_err(|e| ToolError::io(path, e))?;
    let mut reader = csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .from_reader(std::io::BufReader::new(file));
    let headers = reader.headers().map_err(|e| csv_error(path, e))?.clone();
    let mut columns: Vec<Vec<f64>> = vec![Vec::new(); headers.len()];
    let mut record = csv::StringRecord::new();
    while reader
        .read_record(&mut record)
        .map_err(|e| csv_error(path, e))?
    {
        let line = record.position().map_or(0, |p| p.line() as usize);
        for ((c, name), field) in columns.iter_mut().zip(&headers).zip(&record) {
            let v = parse_number(field).map_err(|m| ToolError::input(path, line, Some(name), m))?;
            c.push(v.number().unwrap_or(f64::NAN));
        }
    }
    let mut table = ColumnTable::new();
    for (name, c) in headers.iter().zip(columns) {
        table
            .push(name, c)
            .map_err(|e| ToolError::input(path, 1, Some(name), e.to_string()))?;
    }
    Ok(table)
}

fn read_parquet(path: &Path) -> Result<ColumnTable> {
    let file = File::open(path).map_err(|e| ToolError::io(path, e))?;
    let builder =
        ParquetRecordBatchReaderBuilder::try_new(file).map_err(|e| parquet_error(path, e))?;
    let schema = builder.schema().clone();
    for f in schema.fields() {
        if !numeric(f.data_type()) {
            return Err(ToolError::input(
                path,
                1,
                Some(f.name()),
                format!(
                    "the column's type is {}; a number is required",
                    f.data_type()
                ),
            ));
        }
    }
    let reader = builder
        .with_batch_size(BATCH_ROWS)
        .build()
        .map_err(|e| parquet_error(path, e))?;
    let mut columns: Vec<Vec<f64>> = vec![Vec::new(); schema.fields().len()];
    let mut buffer = Vec::with_capacity(BATCH_ROWS);
    for batch in reader {
        let batch = batch.map_err(|e| parquet_error(path, e))?;
        for (c, array) in columns.iter_mut().zip(batch.columns()) {
            to_f64(array.as_ref(), &mut buffer);
            c.extend_from_slice(&buffer);
        }
    }
    let mut table = ColumnTable::new();
    for (f, c) in schema.fields().iter().zip(columns) {
        table
            .push(f.name(), c)
            .map_err(|e| ToolError::input(path, 1, Some(f.name()), e.to_string()))?;
    }
    Ok(table)
}

/// Writes `table` to `path`, CSV or Parquet by the extension, under a
/// temporary name until complete. Numbers are written in shortest
/// round-trip form (CSV) or as `Float64` (Parquet), NaN as an empty field
/// or a null, so [`read_table`] gives the same values back bit for bit.
///
/// # Errors
/// [`ToolError::Io`] naming the file.
pub fn write_table(path: &Path, table: &ColumnTable) -> Result<()> {
    let mut out = AtomicFile::create(path)?;
    match TableFormat::of(path) {
        TableFormat::Csv => {
            use std::io::Write as _;
            let io = |e| ToolError::io(path, e);
            let mut line = table.names().join(",");
            line.push('\n');
            out.write_all(line.as_bytes()).map_err(io)?;
            let columns: Vec<&[f64]> = table.iter().map(|(_, c)| c).collect();
            for row in 0..table.rows() {
                line.clear();
                for (i, c) in columns.iter().enumerate() {
                    if i > 0 {
                        line.push(',');
                    }
                    fmt_f64(&mut line, c[row]);
                }
                line.push('\n');
                out.write_all(line.as_bytes()).map_err(io)?;
            }
            out.commit().map(|_| ())
        }
        TableFormat::Parquet => {
            let names = table.names().to_vec();
            let mut sink = ParquetSink::new(out, &names)?;
            let columns: Vec<&[f64]> = table.iter().map(|(_, c)| c).collect();
            sink.push_columns(&columns)?;
            sink.finish().map(|_| ())
        }
    }
}
