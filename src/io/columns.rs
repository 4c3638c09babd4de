//! A table of named numeric columns held in memory: how a program (the
//! Python package, a test, a fleet worker) hands a recording to
//! `estimate` and gets the estimates back without files.

use crate::error::{Result, ToolError};

/// Named `f64` columns of equal length, in insertion order.
///
/// As input to [`crate::estimation::estimate_table`] a NaN in a
/// sensor column is a missing sample (an empty field of the CSV); a NaN in
/// `time_s` or a needed `distance_m` is an error there, as an empty field
/// is.
///
/// ```
/// use conicity::io::ColumnTable;
/// let mut t = ColumnTable::new();
/// t.push("time_s", vec![0.0, 0.001])?;
/// t.push("distance_m", vec![0.0, 0.07])?;
/// assert_eq!(t.rows(), 2);
/// assert_eq!(t.column("distance_m"), Some(&[0.0, 0.07][..]));
/// assert!(t.push("time_s", vec![1.0, 2.0]).is_err()); // a name once
/// assert!(t.push("speed_mps", vec![70.0]).is_err()); // every column as long
/// # Ok::<(), conicity::error::ToolError>(())
/// ```
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ColumnTable {
    names: Vec<String>,
    columns: Vec<Vec<f64>>,
}

impl ColumnTable {
    /// An empty table (no columns, no rows).
    pub fn new() -> ColumnTable {
        ColumnTable::default()
    }

    /// Appends the column `name`.
    ///
    /// # Errors
    /// [`ToolError::Usage`] (argument `name`) when the table already has a
    /// column of that name, or when `values` is not as long as the columns
    /// already there.
    pub fn push(&mut self, name: &str, values: Vec<f64>) -> Result<()> {
        if self.names.iter().any(|n| n == name) {
            return Err(ToolError::Usage {
                argument: name.to_owned(),
                message: "the table already has a column of that name".into(),
            });
        }
        if let Some(first) = self.columns.first()
            && first.len() != values.len()
        {
            return Err(ToolError::Usage {
                argument: name.to_owned(),
                message: format!(
                    "{} values, but the table's columns have {}",
                    values.len(),
                    first.len()
                ),
            });
        }
        self.names.push(name.to_owned());
        self.columns.push(values);
        Ok(())
    }

    /// The column names, in order.
    pub fn names(&self) -> &[String] {
        &self.names
    }

    /// The column called `name`.
    pub fn column(&self, name: &str) -> Option<&[f64]> {
        self.names
            .iter()
            .position(|n| n == name)
            .map(|i| self.columns[i].as_slice())
    }

    /// The columns as (name, values), in order.
    pub fn iter(&self) -> impl Iterator<Item = (&str, &[f64])> {
        self.names
            .iter()
            .map(String::as_str)
            .zip(self.columns.iter().map(Vec::as_slice))
    }

    /// The columns, in order, without copying.
    pub fn into_columns(self) -> Vec<(String, Vec<f64>)> {
        self.names.into_iter().zip(self.columns).collect()
    }

    /// The number of rows (0 without columns).
    pub fn rows(&self) -> usize {
        self.columns.first().map_or(0, Vec::len)
    }

    /// Columns by index, for the readers.
    pub(crate) fn column_at(&self, index: usize) -> &[f64] {
        &self.columns[index]
    }

    /// Appends `value` to column `index`: the estimates sink, which has
    /// created every column empty and appends whole rows.
    pub(crate) fn push_value(&mut self, index: usize, value: f64) {
        self.columns[index].push(value);
    }

    /// A table of empty columns called `names` (distinct), each with room
    /// for `capacity` rows.
    pub(crate) fn with_columns(names: &[String], capacity: usize) -> ColumnTable {
        ColumnTable {
            names: names.to_vec(),
            columns: names.iter().map(|_| Vec::with_capacity(capacity)).collect(),
        }
    }
}
