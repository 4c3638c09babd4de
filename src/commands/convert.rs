//! `conicity convert IN OUT`: a numeric table (a measurement recording, a
//! track geometry, estimates) from CSV to Parquet or back, the formats
//! chosen by the extensions. Values are carried bit for bit; an empty CSV
//! field is a Parquet null and back.

use crate::cli::ConvertArgs;
use crate::error::Result;
use crate::io::{read_table, write_table};

/// Runs the command.
///
/// # Errors
/// [`crate::error::ToolError::Input`] naming file, line and column for a
/// value that is not a number; [`crate::error::ToolError::Io`] for files
/// that cannot be read or written.
pub fn run(args: &ConvertArgs) -> Result<()> {
    let table = read_table(&args.input)?;
    write_table(&args.output, &table)?;
    eprintln!(
        "convert: {} rows × {} columns from {} into {}",
        table.rows(),
        table.names().len(),
        args.input.display(),
        args.output.display()
    );
    Ok(())
}
