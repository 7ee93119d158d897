//! Small numeric CSV tables: the sample and point files people write by hand or export from a
//! spreadsheet (`docs/formats.md`).
//!
//! The format: UTF-8 text, one record per line, fields separated by commas, no quoting. The
//! first line that is not blank and not a comment (`#` first) is the header naming the columns;
//! columns are found by name, in any order, and columns nobody asked for are ignored. Every
//! other non-blank, non-comment line is a data row whose fields are finite numbers.

use std::path::{Path, PathBuf};

/// Errors of reading a numeric CSV table. Each names the file; row errors the line (1-based,
/// counting every line of the file) and the column (1-based, with its header name).
#[derive(Debug, thiserror::Error)]
pub enum CsvError {
    /// The file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// What the operating system said.
        source: std::io::Error,
    },
    /// No header line.
    #[error("{path}: empty file, expected a header line naming the columns ({expected})")]
    NoHeader {
        /// The file.
        path: PathBuf,
        /// The columns expected, comma-separated.
        expected: String,
    },
    /// A required column is not in the header.
    #[error(
        "{path}: line {line}: no column `{column}` in the header (expected columns: {expected})"
    )]
    MissingColumn {
        /// The file.
        path: PathBuf,
        /// Line of the header.
        line: usize,
        /// The missing column.
        column: String,
        /// All required columns, comma-separated.
        expected: String,
    },
    /// A column name appears twice in the header.
    #[error("{path}: line {line}: column `{column}` appears twice in the header")]
    DuplicateColumn {
        /// The file.
        path: PathBuf,
        /// Line of the header.
        line: usize,
        /// The repeated column.
        column: String,
    },
    /// A data row has another number of fields than the header.
    #[error("{path}: line {line}: {found} fields, but the header has {expected} columns")]
    FieldCount {
        /// The file.
        path: PathBuf,
        /// Line of the row.
        line: usize,
        /// Fields in the header.
        expected: usize,
        /// Fields in this row.
        found: usize,
    },
    /// A field is not a finite number.
    #[error("{path}: line {line}, column {column} (`{name}`): `{text}` is not a finite number")]
    Value {
        /// The file.
        path: PathBuf,
        /// Line of the row.
        line: usize,
        /// Column number, 1-based.
        column: usize,
        /// Column name from the header.
        name: String,
        /// The text found.
        text: String,
    },
    /// A field is a number, but not one the table allows.
    #[error("{path}: line {line}, column {column} (`{name}`): {problem}")]
    Invalid {
        /// The file.
        path: PathBuf,
        /// Line of the row.
        line: usize,
        /// Column number, 1-based.
        column: usize,
        /// Column name from the header.
        name: String,
        /// What is wrong with the value.
        problem: String,
    },
    /// A header but no data rows.
    #[error("{path}: no data rows after the header")]
    NoRows {
        /// The file.
        path: PathBuf,
    },
}

/// One data row: the values of the requested columns.
#[derive(Debug, Clone, PartialEq)]
pub struct CsvRow {
    /// Line number in the file (1-based), for later error messages.
    pub line: usize,
    /// Values of the required columns, in the order they were asked for.
    pub required: Vec<f64>,
    /// Values of the optional columns, in the order asked for; `None` when the file lacks that
    /// column.
    pub optional: Vec<Option<f64>>,
}

/// A table read by [`read_numeric`].
#[derive(Debug, Clone, PartialEq)]
pub struct CsvTable {
    /// The file.
    pub path: PathBuf,
    /// The header's column names, in file order.
    pub header: Vec<String>,
    /// The data rows.
    pub rows: Vec<CsvRow>,
}

impl CsvTable {
    /// An error about the value in column `name` of the row at `line`, for checks beyond
    /// "is a number" (ranges, consistency).
    #[must_use]
    pub fn invalid(&self, line: usize, name: &str, problem: impl Into<String>) -> CsvError {
        CsvError::Invalid {
            path: self.path.clone(),
            line,
            column: self
                .header
                .iter()
                .position(|h| h == name)
                .map_or(0, |i| i + 1),
            name: name.to_owned(),
            problem: problem.into(),
        }
    }
}

/// The comma-separated fields of a line, trimmed.
fn fields(line: &str) -> Vec<&str> {
    line.split(',').map(str::trim).collect()
}

/// Reads a numeric CSV table, returning the `required` columns (an error when one is missing)
/// and the `optional` ones (when present) of every data row.
///
/// # Errors
/// [`CsvError`] naming the file, and for a bad row its line and column.
pub fn read_numeric(
    path: &Path,
    required: &[&str],
    optional: &[&str],
) -> Result<CsvTable, CsvError> {
    let text = std::fs::read_to_string(path).map_err(|source| CsvError::Io {
        path: path.to_owned(),
        source,
    })?;
    let expected = required.join(",");
    let mut lines = text
        .lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l.trim_start_matches('\u{feff}').trim()))
        .filter(|(_, l)| !l.is_empty() && !l.starts_with('#'));
    let Some((header_line, header)) = lines.next() else {
        return Err(CsvError::NoHeader {
            path: path.to_owned(),
            expected,
        });
    };
    let header = Header {
        path,
        line: header_line,
        names: fields(header),
    };
    header.check_unique()?;
    let columns = header.columns(required, optional, expected)?;
    let mut rows = Vec::new();
    for (line, text) in lines {
        rows.push(header.row(line, text, &columns)?);
    }
    if rows.is_empty() {
        return Err(CsvError::NoRows {
            path: path.to_owned(),
        });
    }
    Ok(CsvTable {
        path: path.to_owned(),
        header: header.names.iter().map(|n| (*n).to_owned()).collect(),
        rows,
    })
}

/// The header line of a table: its file, line and column names.
struct Header<'a> {
    path: &'a Path,
    line: usize,
    names: Vec<&'a str>,
}

/// Where the columns asked for are, by index into the header.
struct Columns {
    required: Vec<usize>,
    optional: Vec<Option<usize>>,
}

impl Header<'_> {
    /// An error when a (non-empty) column name appears twice.
    fn check_unique(&self) -> Result<(), CsvError> {
        let names = &self.names;
        for (i, name) in names.iter().enumerate() {
            if !name.is_empty() && names[..i].contains(name) {
                return Err(CsvError::DuplicateColumn {
                    path: self.path.to_owned(),
                    line: self.line,
                    column: (*name).to_owned(),
                });
            }
        }
        Ok(())
    }

    /// The indices of the `required` columns (an error naming the first missing one and the
    /// `expected` list) and of the `optional` ones present.
    fn columns(
        &self,
        required: &[&str],
        optional: &[&str],
        expected: String,
    ) -> Result<Columns, CsvError> {
        let index_of = |column: &str| self.names.iter().position(|n| *n == column);
        let mut required_idx = Vec::with_capacity(required.len());
        for column in required {
            let Some(i) = index_of(column) else {
                return Err(CsvError::MissingColumn {
                    path: self.path.to_owned(),
                    line: self.line,
                    column: (*column).to_owned(),
                    expected,
                });
            };
            required_idx.push(i);
        }
        Ok(Columns {
            required: required_idx,
            optional: optional.iter().map(|c| index_of(c)).collect(),
        })
    }

    /// The data row `text` at `line`: as many fields as the header, the `columns` asked for
    /// finite numbers.
    fn row(&self, line: usize, text: &str, columns: &Columns) -> Result<CsvRow, CsvError> {
        let names = &self.names;
        let values = fields(text);
        if values.len() != names.len() {
            return Err(CsvError::FieldCount {
                path: self.path.to_owned(),
                line,
                expected: names.len(),
                found: values.len(),
            });
        }
        let parse = |i: usize| -> Result<f64, CsvError> {
            match values[i].parse::<f64>() {
                Ok(v) if v.is_finite() => Ok(v),
                _ => Err(CsvError::Value {
                    path: self.path.to_owned(),
                    line,
                    column: i + 1,
                    name: names[i].to_owned(),
                    text: values[i].to_owned(),
                }),
            }
        };
        let required = columns
            .required
            .iter()
            .map(|&i| parse(i))
            .collect::<Result<Vec<_>, _>>()?;
        let optional = columns
            .optional
            .iter()
            .map(|i| i.map(parse).transpose())
            .collect::<Result<Vec<_>, _>>()?;
        Ok(CsvRow {
            line,
            required,
            optional,
        })
    }
}

/// Writes a numeric table atomically (`fsutil::write_atomically`): the header, then one line
/// per row. Numbers are written in Rust's shortest form that reads back to the same `f64`, so
/// a table written and read again holds exactly the same values.
///
/// # Errors
/// [`CsvError::Io`] when the file cannot be written.
pub fn write_numeric(path: &Path, header: &[&str], rows: &[Vec<f64>]) -> Result<(), CsvError> {
    let mut text = header.join(",");
    text.push('\n');
    for row in rows {
        let line: Vec<String> = row.iter().map(f64::to_string).collect();
        text.push_str(&line.join(","));
        text.push('\n');
    }
    crate::fsutil::write_atomically(path, text.as_bytes()).map_err(|source| CsvError::Io {
        path: path.to_owned(),
        source,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_columns_by_name_and_round_trips() {
        let dir = crate::fsutil::test_dir("csvfile");
        let path = dir.join("t.csv");
        std::fs::write(
            &path,
            "# a comment\n\u{feff}b, note, a\n\n2.5, 7, -1e-3\r\n# mid comment\n3,8,0.1\n",
        )
        .unwrap();
        let table = read_numeric(&path, &["a", "b"], &["c", "note"]).unwrap();
        let msg = table.invalid(4, "a", "must be positive").to_string();
        assert!(
            msg.contains("line 4, column 3 (`a`): must be positive"),
            "{msg}"
        );
        let rows = table.rows;
        assert_eq!(rows.len(), 2);
        assert_eq!(rows[0].line, 4);
        assert_eq!(rows[0].required, vec![-1e-3, 2.5]);
        assert_eq!(rows[0].optional, vec![None, Some(7.0)]);
        assert_eq!(rows[1].line, 6);

        let values = vec![vec![0.1 + 0.2, -1.0 / 3.0], vec![1e-300, 12345.678]];
        write_numeric(&path, &["x", "y"], &values).unwrap();
        let rows = read_numeric(&path, &["x", "y"], &[]).unwrap().rows;
        let back: Vec<Vec<f64>> = rows.into_iter().map(|r| r.required).collect();
        assert_eq!(back, values);
    }

    #[test]
    fn errors_name_file_line_and_column() {
        let dir = crate::fsutil::test_dir("csvfile-errors");
        let path = dir.join("bad.csv");
        let err = |text: &str| {
            std::fs::write(&path, text).unwrap();
            read_numeric(&path, &["a", "b"], &[])
                .unwrap_err()
                .to_string()
        };
        let msg = err("a,b\n1,2\n3,x\n");
        assert!(
            msg.contains("bad.csv")
                && msg.contains("line 3, column 2 (`b`)")
                && msg.contains("`x`"),
            "{msg}"
        );
        let msg = err("a,b\n1,nan\n");
        assert!(msg.contains("line 2, column 2"), "{msg}");
        let msg = err("a,c\n1,2\n");
        assert!(msg.contains("no column `b`"), "{msg}");
        let msg = err("a,b\n1,2,3\n");
        assert!(msg.contains("line 2: 3 fields"), "{msg}");
        let msg = err("a,b,a\n1,2,3\n");
        assert!(msg.contains("twice"), "{msg}");
        let msg = err("# only a comment\n");
        assert!(msg.contains("empty file"), "{msg}");
        let msg = err("a,b\n");
        assert!(msg.contains("no data rows"), "{msg}");
        let msg = read_numeric(&dir.join("missing.csv"), &["a"], &[])
            .unwrap_err()
            .to_string();
        assert!(msg.contains("missing.csv"), "{msg}");
    }
}
