//! Settings files and their validation: the one error type for a bad field, the checks every
//! `Config::validate` uses, and loading and saving any JSON settings file (presets, cell files,
//! safety limits) with errors that name the file and the field.

use serde::Serialize;
use std::path::{Path, PathBuf};

/// A bad value in one field of a configuration struct.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("field `{field}`: {problem}")]
pub struct FieldError {
    /// Dotted path of the field, e.g. `grouping.max_spacing_px`.
    pub field: String,
    /// What is wrong with the value.
    pub problem: String,
}

impl FieldError {
    /// Prefixes the field path with the name of the enclosing struct.
    #[must_use]
    pub fn within(self, section: &str) -> Self {
        Self {
            field: format!("{section}.{}", self.field),
            problem: self.problem,
        }
    }
}

/// A number for a message: plain where that reads well, in scientific notation where it is very
/// large or very small (`1e308`, not three hundred digits).
#[must_use]
pub fn show(value: f64) -> String {
    let a = value.abs();
    if a != 0.0 && a.is_finite() && !(1e-4..1e7).contains(&a) {
        format!("{value:e}")
    } else {
        format!("{value}")
    }
}

/// Small validation helpers used by every `Config::validate`.
pub struct Check;

impl Check {
    /// `value` must be finite and strictly positive.
    ///
    /// # Errors
    /// A [`FieldError`] naming `field`.
    pub fn positive(field: &str, value: f64) -> Result<(), FieldError> {
        if value.is_finite() && value > 0.0 {
            Ok(())
        } else {
            Err(FieldError {
                field: field.to_owned(),
                problem: format!("must be a positive number, got {}", show(value)),
            })
        }
    }

    /// `value` must be finite and zero or positive.
    ///
    /// # Errors
    /// A [`FieldError`] naming `field`.
    pub fn non_negative(field: &str, value: f64) -> Result<(), FieldError> {
        if value.is_finite() && value >= 0.0 {
            Ok(())
        } else {
            Err(FieldError {
                field: field.to_owned(),
                problem: format!("must be zero or a positive number, got {}", show(value)),
            })
        }
    }

    /// `value` must be positive and at most `max`.
    ///
    /// # Errors
    /// A [`FieldError`] naming `field`.
    pub fn positive_at_most(field: &str, value: f64, max: f64) -> Result<(), FieldError> {
        Self::positive(field, value)?;
        Self::at_most(field, value, max)
    }

    /// `value` must be zero or positive and at most `max`.
    ///
    /// # Errors
    /// A [`FieldError`] naming `field`.
    pub fn non_negative_at_most(field: &str, value: f64, max: f64) -> Result<(), FieldError> {
        Self::non_negative(field, value)?;
        Self::at_most(field, value, max)
    }

    fn at_most(field: &str, value: f64, max: f64) -> Result<(), FieldError> {
        if value <= max {
            Ok(())
        } else {
            Err(FieldError {
                field: field.to_owned(),
                problem: format!("must be at most {}, got {}", show(max), show(value)),
            })
        }
    }

    /// `value` must be finite.
    ///
    /// # Errors
    /// A [`FieldError`] naming `field`.
    pub fn finite(field: &str, value: f64) -> Result<(), FieldError> {
        if value.is_finite() {
            Ok(())
        } else {
            Err(FieldError {
                field: field.to_owned(),
                problem: format!("must be a finite number, got {}", show(value)),
            })
        }
    }

    /// `value` must lie in `[min, max]`.
    ///
    /// # Errors
    /// A [`FieldError`] naming `field`.
    pub fn range(field: &str, value: f64, min: f64, max: f64) -> Result<(), FieldError> {
        if value.is_finite() && (min..=max).contains(&value) {
            Ok(())
        } else {
            Err(FieldError {
                field: field.to_owned(),
                problem: format!("must lie between {min} and {max}, got {}", show(value)),
            })
        }
    }

    /// `low` must not exceed `high`.
    ///
    /// # Errors
    /// A [`FieldError`] naming `high_field`.
    pub fn ordered(
        low_field: &str,
        low: f64,
        high_field: &str,
        high: f64,
    ) -> Result<(), FieldError> {
        if low <= high {
            Ok(())
        } else {
            Err(FieldError {
                field: high_field.to_owned(),
                problem: format!(
                    "must not be smaller than `{low_field}` ({}), got {}",
                    show(low),
                    show(high)
                ),
            })
        }
    }
}

/// Errors of loading or saving a file of settings (a preset or a cell file).
#[derive(Debug, thiserror::Error)]
pub enum ConfigFileError {
    /// The file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// What the operating system said.
        source: std::io::Error,
    },
    /// The file is not valid JSON of the format.
    #[error("{path}: {message}")]
    Parse {
        /// The file.
        path: PathBuf,
        /// The parser's message, with line and column.
        message: String,
    },
    /// A field holds a value that cannot be used.
    #[error("{path}: {error}")]
    Invalid {
        /// The file.
        path: PathBuf,
        /// The field and the problem.
        error: FieldError,
    },
}

/// Errors of loading or saving a preset.
pub type ParamsError = ConfigFileError;

/// Reads a JSON settings file and validates it; errors name the file (and the field).
///
/// # Errors
/// [`ConfigFileError`] when the file cannot be read, parsed or validated.
pub fn load_config<T: serde::de::DeserializeOwned>(
    path: &Path,
    validate: impl Fn(&T) -> Result<(), FieldError>,
) -> Result<T, ConfigFileError> {
    let text = std::fs::read_to_string(path).map_err(|source| ConfigFileError::Io {
        path: path.to_owned(),
        source,
    })?;
    let value: T = serde_json::from_str(&text).map_err(|e| ConfigFileError::Parse {
        path: path.to_owned(),
        message: e.to_string(),
    })?;
    validate(&value).map_err(|error| ConfigFileError::Invalid {
        path: path.to_owned(),
        error,
    })?;
    Ok(value)
}

/// Validates and writes a JSON settings file atomically (temporary file, then rename).
///
/// # Errors
/// [`ConfigFileError`] when the values are invalid or the file cannot be written.
pub fn save_config<T: Serialize>(
    value: &T,
    path: &Path,
    validate: impl Fn(&T) -> Result<(), FieldError>,
) -> Result<(), ConfigFileError> {
    validate(value).map_err(|error| ConfigFileError::Invalid {
        path: path.to_owned(),
        error,
    })?;
    let text = crate::fsutil::pretty_json(value).map_err(|e| ConfigFileError::Parse {
        path: path.to_owned(),
        message: e.to_string(),
    })?;
    crate::fsutil::write_atomically(path, format!("{text}\n").as_bytes()).map_err(|source| {
        ConfigFileError::Io {
            path: path.to_owned(),
            source,
        }
    })
}
