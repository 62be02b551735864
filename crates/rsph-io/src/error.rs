//! The error type of the crate.

use std::fmt;
use std::path::{Path, PathBuf};

/// Everything that can go wrong while writing or reading an rsph file.
///
/// Every variant that concerns a file carries its path; CSV problems also carry the 1-based line
/// number (the header is line 1), VTU problems the name of the array concerned, so that the
/// message alone tells a user what to fix.
#[derive(Debug, thiserror::Error)]
pub enum IoError {
    /// The file to read does not exist.
    #[error("{path}: file not found")]
    NotFound {
        /// The missing file.
        path: PathBuf,
    },
    /// The operating system refused an operation (open, read, write, rename, ...).
    #[error("{path}: cannot {action}: {source}")]
    Io {
        /// The file concerned.
        path: PathBuf,
        /// What was attempted, e.g. `"create"`, `"read"`, `"write"`.
        action: &'static str,
        /// The underlying error.
        source: std::io::Error,
    },
    /// A CSV file with a bad header or a bad row.
    #[error("{path}, line {line}: {problem}")]
    Csv {
        /// The file concerned.
        path: PathBuf,
        /// 1-based line number (the header is line 1).
        line: usize,
        /// What is wrong with that line.
        problem: CsvProblem,
    },
    /// A VTU file whose content cannot be used: not parseable, not an unstructured grid, or an
    /// array that is missing or wrong.
    #[error("{path}: {problem}")]
    Vtu {
        /// The file concerned.
        path: PathBuf,
        /// What is wrong.
        problem: VtuProblem,
    },
    /// A checkpoint file that is not a valid rsph checkpoint.
    #[error("{path}: invalid checkpoint: {problem}")]
    Checkpoint {
        /// The file concerned.
        path: PathBuf,
        /// What is wrong.
        problem: CheckpointProblem,
    },
    /// Data handed to a writer is inconsistent (wrong array length, bad dimension, bad name, ...).
    /// Nothing has been written when this is returned.
    #[error("invalid {what}: {reason}")]
    InvalidInput {
        /// The argument concerned, e.g. `"array `u`"` or `"checkpoint"`.
        what: String,
        /// Why it was rejected.
        reason: String,
    },
}

impl IoError {
    /// Wraps an operating-system error; a missing file becomes [`IoError::NotFound`].
    pub(crate) fn io(path: &Path, action: &'static str, source: std::io::Error) -> Self {
        if source.kind() == std::io::ErrorKind::NotFound && action == "open" {
            IoError::NotFound {
                path: path.to_path_buf(),
            }
        } else {
            IoError::Io {
                path: path.to_path_buf(),
                action,
                source,
            }
        }
    }

    pub(crate) fn invalid(what: impl Into<String>, reason: impl Into<String>) -> Self {
        IoError::InvalidInput {
            what: what.into(),
            reason: reason.into(),
        }
    }

    pub(crate) fn vtu(path: &Path, problem: VtuProblem) -> Self {
        IoError::Vtu {
            path: path.to_path_buf(),
            problem,
        }
    }

    pub(crate) fn csv(path: &Path, line: usize, problem: CsvProblem) -> Self {
        IoError::Csv {
            path: path.to_path_buf(),
            line,
            problem,
        }
    }

    pub(crate) fn checkpoint(path: &Path, problem: CheckpointProblem) -> Self {
        IoError::Checkpoint {
            path: path.to_path_buf(),
            problem,
        }
    }
}

/// What is wrong with one line of a particle CSV file.
#[derive(Debug, Clone, PartialEq)]
pub enum CsvProblem {
    /// The file has no header line at all.
    Empty,
    /// The header is not one of `x,volume`, `x,y,volume`, `x,y,z,volume`.
    BadHeader {
        /// The header line as found (trimmed).
        found: String,
    },
    /// The header's dimension differs from the one the caller expects.
    WrongDimension {
        /// Dimension the caller asked for.
        expected: usize,
        /// Dimension given by the header.
        found: usize,
    },
    /// A row has a different number of fields than the header.
    ColumnCount {
        /// Number of columns of the header.
        expected: usize,
        /// Number of fields in this row.
        found: usize,
    },
    /// A field is not a number.
    NotNumeric {
        /// Column name from the header.
        column: String,
        /// The offending text.
        value: String,
    },
    /// A field is NaN or infinite.
    NonFinite {
        /// Column name from the header.
        column: String,
        /// The offending text.
        value: String,
    },
    /// A volume that is zero or negative.
    NonPositiveVolume {
        /// The offending volume.
        value: f64,
    },
    /// A header but no particle rows.
    NoParticles,
    /// A line that is not valid UTF-8 text.
    NotText,
}

impl fmt::Display for CsvProblem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            CsvProblem::Empty => write!(f, "empty file (expected a header such as `x,y,volume`)"),
            CsvProblem::BadHeader { found } => write!(
                f,
                "bad header `{found}` (expected exactly `x,volume`, `x,y,volume` or `x,y,z,volume`)"
            ),
            CsvProblem::WrongDimension { expected, found } => write!(
                f,
                "header describes {found}-dimensional positions but {expected} dimensions are expected"
            ),
            CsvProblem::ColumnCount { expected, found } => {
                write!(f, "wrong column count: {found} fields, expected {expected}")
            }
            CsvProblem::NotNumeric { column, value } => {
                write!(f, "column `{column}`: `{value}` is not a number")
            }
            CsvProblem::NonFinite { column, value } => {
                write!(f, "column `{column}`: `{value}` is not a finite number")
            }
            CsvProblem::NonPositiveVolume { value } => {
                write!(f, "column `volume`: {value} is not a positive volume")
            }
            CsvProblem::NoParticles => write!(f, "header found but no particle rows"),
            CsvProblem::NotText => write!(f, "line is not valid UTF-8 text"),
        }
    }
}

/// What is wrong with a VTU file.
#[derive(Debug, Clone, PartialEq)]
pub enum VtuProblem {
    /// The XML could not be parsed or decoded (the message comes from the VTK parser).
    Parse {
        /// The parser's message.
        message: String,
    },
    /// The file holds another kind of VTK data set than an unstructured grid (or poly data).
    NotUnstructured,
    /// The file refers to pieces stored in other files (a parallel data set), which is not read.
    ExternalPiece,
    /// A required point-data array is absent.
    MissingArray {
        /// The array looked for.
        array: String,
    },
    /// An array's length does not match the number of points.
    LengthMismatch {
        /// The array concerned (`Points` for the coordinates).
        array: String,
        /// Number of values expected.
        expected: usize,
        /// Number of values found.
        found: usize,
    },
    /// An array's number of components differs from what is required.
    WrongComponents {
        /// The array concerned.
        array: String,
        /// Components required.
        expected: usize,
        /// Components found.
        found: usize,
    },
    /// An array the file declares but whose data cannot be decoded (corrupt data, or a length
    /// that does not match the point count).
    Undecodable {
        /// The array concerned.
        array: String,
    },
    /// An array whose values cannot be represented as `f64` (e.g. a bit array).
    UnsupportedType {
        /// The array concerned.
        array: String,
    },
    /// A NaN or infinite value.
    NonFinite {
        /// The array concerned.
        array: String,
        /// Index of the point whose value is bad.
        point: usize,
    },
    /// A volume that is zero or negative.
    NonPositiveVolume {
        /// Index of the point whose volume is bad.
        point: usize,
        /// The offending value.
        value: f64,
    },
    /// Coordinates beyond the expected dimension are not zero.
    WrongDimension {
        /// Dimension the caller asked for.
        expected: usize,
        /// Index of the first point with a non-zero extra coordinate.
        point: usize,
    },
    /// The file has no points.
    NoParticles,
}

impl fmt::Display for VtuProblem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            VtuProblem::Parse { message } => write!(f, "cannot parse VTU file: {message}"),
            VtuProblem::NotUnstructured => {
                write!(f, "not an unstructured grid (or poly data) file")
            }
            VtuProblem::ExternalPiece => {
                write!(
                    f,
                    "pieces stored in other files (parallel data sets) are not supported"
                )
            }
            VtuProblem::MissingArray { array } => {
                write!(f, "array `{array}`: missing from the point data")
            }
            VtuProblem::LengthMismatch {
                array,
                expected,
                found,
            } => write!(
                f,
                "array `{array}`: mismatched array length: {found} values, expected {expected}"
            ),
            VtuProblem::WrongComponents {
                array,
                expected,
                found,
            } => write!(
                f,
                "array `{array}`: {found} components per point, expected {expected}"
            ),
            VtuProblem::Undecodable { array } => write!(
                f,
                "array `{array}`: data cannot be decoded (corrupt, or length not matching the points)"
            ),
            VtuProblem::UnsupportedType { array } => {
                write!(f, "array `{array}`: values cannot be read as numbers")
            }
            VtuProblem::NonFinite { array, point } => {
                write!(f, "array `{array}`: non-finite value at point {point}")
            }
            VtuProblem::NonPositiveVolume { point, value } => {
                write!(
                    f,
                    "array `volume`: non-positive volume {value} at point {point}"
                )
            }
            VtuProblem::WrongDimension { expected, point } => write!(
                f,
                "array `Points`: point {point} has a non-zero coordinate beyond dimension {expected}"
            ),
            VtuProblem::NoParticles => write!(f, "array `Points`: the file has no points"),
        }
    }
}

/// What is wrong with a checkpoint file.
#[derive(Debug, Clone, PartialEq)]
pub enum CheckpointProblem {
    /// The file does not start with the rsph checkpoint signature.
    BadMagic,
    /// The file was written by an incompatible format version.
    UnsupportedVersion {
        /// Version found in the file.
        found: u32,
        /// Version this library reads.
        supported: u32,
    },
    /// The file is shorter than its header announces.
    Truncated {
        /// Size in bytes the header announces.
        expected: u64,
        /// Actual size in bytes.
        found: u64,
    },
    /// The file is longer than its header announces.
    TrailingBytes {
        /// Size in bytes the header announces.
        expected: u64,
        /// Actual size in bytes.
        found: u64,
    },
    /// The stored checksum does not match the content: the file is corrupt.
    ChecksumMismatch {
        /// Checksum stored in the file.
        stored: u64,
        /// Checksum of the content as read.
        computed: u64,
    },
    /// A header field is out of range (dimension, component count, sizes).
    BadHeader {
        /// Which field, and why.
        reason: String,
    },
    /// The configuration block is not UTF-8 text.
    BadConfiguration,
}

impl fmt::Display for CheckpointProblem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            CheckpointProblem::BadMagic => write!(f, "not an rsph checkpoint (bad signature)"),
            CheckpointProblem::UnsupportedVersion { found, supported } if found < supported => {
                write!(
                    f,
                    "format version {found} was written by an older rsph (this build reads \
                     version {supported}, which stores the restart state in typed fields); \
                     rerun from the start"
                )
            }
            CheckpointProblem::UnsupportedVersion { found, supported } => write!(
                f,
                "format version {found} is not supported (this build reads version {supported})"
            ),
            CheckpointProblem::Truncated { expected, found } => write!(
                f,
                "truncated file: {found} bytes, the header announces {expected}"
            ),
            CheckpointProblem::TrailingBytes { expected, found } => write!(
                f,
                "unexpected trailing bytes: {found} bytes, the header announces {expected}"
            ),
            CheckpointProblem::ChecksumMismatch { stored, computed } => write!(
                f,
                "corrupt file: checksum {computed:#018x} does not match the stored {stored:#018x}"
            ),
            CheckpointProblem::BadHeader { reason } => write!(f, "bad header: {reason}"),
            CheckpointProblem::BadConfiguration => {
                write!(f, "the stored configuration is not valid UTF-8 text")
            }
        }
    }
}

/// Result type of the crate.
pub type Result<T, E = IoError> = std::result::Result<T, E>;
