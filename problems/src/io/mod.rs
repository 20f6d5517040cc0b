//! File formats (docs/robot-toml.md, docs/measurements.md): robot TOML and measurement CSV. Every error names the
//! file, the line and the field.

pub mod measurements_csv;
pub mod robot_toml;

use std::fmt;

/// The 1-based line of byte offset `at` of `text` (the end of the text beyond it): the
/// line of an error, counted once when the error is made.
pub fn line_of(text: &str, at: usize) -> usize {
    text.as_bytes()[..at.min(text.len())]
        .iter()
        .filter(|&&b| b == b'\n')
        .count()
        + 1
}

/// Bad input: where it is and what is wrong.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct InputError {
    /// File (or built-in name) the input came from.
    pub file: String,
    /// 1-based line, when known.
    pub line: Option<usize>,
    /// Column or field, when known.
    pub field: Option<String>,
    /// What is wrong.
    pub message: String,
}

impl InputError {
    /// An error in `file` with no line or field.
    pub fn file(file: &str, message: impl Into<String>) -> Self {
        InputError {
            file: file.to_string(),
            line: None,
            field: None,
            message: message.into(),
        }
    }

    /// An error at `line` (and `field`) of `file`.
    pub fn at(file: &str, line: usize, field: Option<&str>, message: impl Into<String>) -> Self {
        InputError {
            file: file.to_string(),
            line: Some(line),
            field: field.map(str::to_string),
            message: message.into(),
        }
    }
}

impl fmt::Display for InputError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.file)?;
        if let Some(line) = self.line {
            write!(f, ": line {line}")?;
        }
        if let Some(field) = &self.field {
            write!(f, ": field '{}'", printable(field))?;
        }
        write!(f, ": {}", printable(&self.message))
    }
}

impl std::error::Error for InputError {}

/// Text for a message: control characters (line ends, tabs) escaped, so that a message
/// quoting a file stays on its one line.
fn printable(text: &str) -> String {
    text.chars()
        .map(|c| {
            if c.is_control() {
                c.escape_default().to_string()
            } else {
                c.to_string()
            }
        })
        .collect()
}

/// A number as written in the files: shortest text that reads back to the same f64.
pub fn format_number(v: f64) -> String {
    format!("{v}")
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::builtin;

    #[test]
    fn messages_quoting_the_file_stay_on_one_line() {
        let robot = builtin::mrr1();
        let e =
            measurements_csv::parse("q1,q2,q3,x,y,z\n0,\"1\n2\",0.1,1,2,3\n", "m.csv", &robot).unwrap_err();
        assert_eq!(
            e.to_string(),
            "m.csv: line 2: field 'q2': '1\\n2' is not a number"
        );
        let header = "q1,q2,q3,x,\"y\r\nb\",z,\"y\r\nb\"\n";
        let e = measurements_csv::parse(header, "m.csv", &robot).unwrap_err();
        assert_eq!(
            e.to_string(),
            "m.csv: line 1: field 'y\\r\\nb': column appears twice"
        );
    }
}
