//! Reading two numeric columns from CSV or whitespace-separated text, with
//! the line number of every value kept for error messages.

use crate::error::{RailError, Result};

/// One data row: its 1-based line number and the two selected values.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Row {
    pub line: usize,
    pub values: [f64; 2],
}

/// Splits a line into fields: on commas or semicolons if it has any,
/// otherwise on whitespace.
fn fields(line: &str) -> Vec<&str> {
    if line.contains(',') || line.contains(';') {
        line.split([',', ';']).map(str::trim).collect()
    } else {
        line.split_whitespace().collect()
    }
}

/// The fields of the header line, if the text has one: the first line that
/// is neither blank nor a comment, when it does not start with a number
/// (the rule of [`read_two_columns`]).
pub(crate) fn header_fields(text: &str) -> Option<Vec<String>> {
    for raw in text.lines() {
        let content = raw
            .split('#')
            .next()
            .unwrap_or("")
            .trim_start_matches('\u{feff}');
        if content.trim().is_empty() {
            continue;
        }
        let f = fields(content);
        return if f.first().is_none_or(|v| v.parse::<f64>().is_err()) {
            Some(f.into_iter().map(str::to_owned).collect())
        } else {
            None
        };
    }
    None
}

/// Reads two numeric columns.
///
/// - Blank lines and everything after `#` are ignored.
/// - If the first remaining line does not start with a number it is a header.
///   With `names` given, the columns are looked up by those names
///   (case-insensitive) and a header is required to contain both; without,
///   the header is skipped and the first two columns are used.
/// - Every value must parse and be finite; errors name the line and column.
pub(crate) fn read_two_columns(
    text: &str,
    source_name: &str,
    names: Option<[&str; 2]>,
    default_labels: [&str; 2],
) -> Result<Vec<Row>> {
    let mut rows = Vec::new();
    let mut columns = [0usize, 1usize];
    let mut labels = [default_labels[0].to_owned(), default_labels[1].to_owned()];
    let mut first = true;
    for (index, raw) in text.lines().enumerate() {
        let line_no = index + 1;
        let content = raw
            .split('#')
            .next()
            .unwrap_or("")
            .trim_start_matches('\u{feff}');
        if content.trim().is_empty() {
            continue;
        }
        let f = fields(content);
        if first {
            first = false;
            if f.first().is_none_or(|v| v.parse::<f64>().is_err()) {
                if let Some(wanted) = names {
                    for (k, name) in wanted.iter().enumerate() {
                        let pos = f.iter().position(|h| h.eq_ignore_ascii_case(name));
                        match pos {
                            Some(p) => columns[k] = p,
                            None => {
                                return Err(RailError::parse(
                                    source_name,
                                    line_no,
                                    Some(name),
                                    format!(
                                        "header has no column `{name}` (found: {})",
                                        f.join(", ")
                                    ),
                                ));
                            }
                        }
                        labels[k] = (*name).to_owned();
                    }
                }
                continue;
            }
        }
        let mut values = [0.0; 2];
        for k in 0..2 {
            let label = labels[k].as_str();
            let field = f.get(columns[k]).ok_or_else(|| {
                RailError::parse(
                    source_name,
                    line_no,
                    Some(label),
                    format!(
                        "expected at least {} columns, found {}",
                        columns[k] + 1,
                        f.len()
                    ),
                )
            })?;
            let v: f64 = field.parse().map_err(|_| {
                RailError::parse(
                    source_name,
                    line_no,
                    Some(label),
                    format!("`{field}` is not a number"),
                )
            })?;
            if !v.is_finite() {
                return Err(RailError::parse(
                    source_name,
                    line_no,
                    Some(label),
                    format!("`{field}` is not finite"),
                ));
            }
            values[k] = v;
        }
        rows.push(Row {
            line: line_no,
            values,
        });
    }
    Ok(rows)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_csv_whitespace_comments_and_header() {
        let text = "# measured\ny_mm;delta_r_mm\n1.0; 2.0\n\n 3 4 # not used as csv\n";
        // Line 5 has no comma: whitespace split.
        let rows =
            read_two_columns(text, "t.csv", Some(["y_mm", "delta_r_mm"]), ["a", "b"]).unwrap();
        assert_eq!(
            rows,
            vec![
                Row {
                    line: 3,
                    values: [1.0, 2.0]
                },
                Row {
                    line: 5,
                    values: [3.0, 4.0]
                },
            ]
        );
    }

    #[test]
    fn header_columns_by_name() {
        let text = "delta_r_mm,y_mm\n0.5,1.0\n";
        let rows = read_two_columns(text, "t", Some(["y_mm", "delta_r_mm"]), ["a", "b"]).unwrap();
        assert_eq!(rows[0].values, [1.0, 0.5]);
    }

    #[test]
    fn errors_name_line_and_field() {
        let err =
            read_two_columns("1,2\n3,x\n", "p.csv", None, ["lateral", "vertical"]).unwrap_err();
        assert_eq!(
            err.to_string(),
            "p.csv:2: field `vertical`: `x` is not a number"
        );
        let err = read_two_columns("1,2\n3\n", "p.csv", None, ["lateral", "vertical"]).unwrap_err();
        assert!(
            err.to_string().starts_with("p.csv:2: field `vertical`"),
            "{err}"
        );
        let err = read_two_columns("1,NaN\n", "p.csv", None, ["lateral", "vertical"]).unwrap_err();
        assert!(err.to_string().contains("not finite"), "{err}");
        let err = read_two_columns(
            "y,dr\n1,2\n",
            "d.csv",
            Some(["y_mm", "delta_r_mm"]),
            ["a", "b"],
        )
        .unwrap_err();
        assert!(
            err.to_string().starts_with("d.csv:1: field `y_mm`"),
            "{err}"
        );
    }
}
