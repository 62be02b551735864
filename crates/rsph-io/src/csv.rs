//! CSV output: a diagnostics time series written row by row, and particle data.
//!
//! Numbers are written in their shortest exact decimal form: reading a value back with any
//! correct decimal parser gives exactly the `f64` that was written. NaN is written `NaN`.

use std::fs::{File, OpenOptions};
use std::io::{BufRead, BufReader, BufWriter, Write};
use std::path::{Path, PathBuf};

use crate::error::{IoError, Result};
use crate::util::{push_f64, write_atomically, write_str};
use crate::vtu::{ArrayValues, PointData};

/// Checks that a column name can stand unquoted in a CSV header.
fn check_column(name: &str) -> Result<()> {
    if name.is_empty() {
        return Err(IoError::invalid("CSV column", "empty column name"));
    }
    if name.chars().any(|c| c == ',' || c == '"' || c.is_control()) {
        return Err(IoError::invalid(
            format!("CSV column {name:?}"),
            "commas, quotes and control characters are not allowed in column names",
        ));
    }
    Ok(())
}

/// A CSV time series (one row per step, e.g. `step,time,dt,mass_q,energy,l2_error`) written as
/// the rows come: every row is flushed to the operating system before [`write_row`] returns, so
/// the file is readable while the run goes on and stays readable if the process dies.
///
/// [`write_row`]: CsvSeriesWriter::write_row
#[derive(Debug)]
pub struct CsvSeriesWriter {
    path: PathBuf,
    columns: Vec<String>,
    out: BufWriter<File>,
    line: String,
}

impl CsvSeriesWriter {
    /// Creates (or truncates) the file at `path` and writes the header `columns` (joined by
    /// commas).
    ///
    /// # Errors
    /// [`IoError::InvalidInput`] for no columns, an empty name, a duplicate, or a name with a
    /// comma, quote or control character; [`IoError::Io`] if the file cannot be written.
    pub fn create<S: AsRef<str>>(path: impl AsRef<Path>, columns: &[S]) -> Result<Self> {
        let path = path.as_ref();
        let columns = Self::check_header(columns)?;
        let file = File::create(path).map_err(|e| IoError::io(path, "create", e))?;
        let mut writer = CsvSeriesWriter {
            path: path.to_path_buf(),
            columns,
            out: BufWriter::new(file),
            line: String::new(),
        };
        let header = writer.columns.join(",");
        writer.emit(&header)?;
        Ok(writer)
    }

    /// Opens an existing series to add rows after its last line (e.g. when a run is restarted);
    /// creates it with the header when it does not exist.
    ///
    /// # Errors
    /// As [`create`](Self::create); plus [`IoError::InvalidInput`] when the existing file's first
    /// line is not exactly this header.
    pub fn append<S: AsRef<str>>(path: impl AsRef<Path>, columns: &[S]) -> Result<Self> {
        let path = path.as_ref();
        let columns = Self::check_header(columns)?;
        let header = columns.join(",");
        match File::open(path) {
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
                return Self::create(path, &columns);
            }
            Err(e) => return Err(IoError::io(path, "open", e)),
            Ok(f) => {
                let mut first = String::new();
                BufReader::new(f)
                    .read_line(&mut first)
                    .map_err(|e| IoError::io(path, "read", e))?;
                let found = first.trim_end_matches(['\n', '\r']);
                if found != header {
                    return Err(IoError::invalid(
                        format!("CSV series {}", path.display()),
                        format!("existing header `{found}` differs from `{header}`"),
                    ));
                }
            }
        }
        let file = OpenOptions::new()
            .append(true)
            .open(path)
            .map_err(|e| IoError::io(path, "open", e))?;
        Ok(CsvSeriesWriter {
            path: path.to_path_buf(),
            columns,
            out: BufWriter::new(file),
            line: String::new(),
        })
    }

    /// Continues an existing series from a given row, e.g. when a run is restarted from a
    /// checkpoint of step `last`: keeps the header and the rows up to the first one whose
    /// value in the first column exceeds `last`, drops that row and every later one (rewriting
    /// the file atomically), and opens the series to add rows after the kept ones. Creates the
    /// file with the header when it does not exist.
    ///
    /// # Errors
    /// As [`append`](Self::append); plus [`IoError::InvalidInput`] naming the line when a kept
    /// row's first field is not a number or the file is not UTF-8 text.
    pub fn resume<S: AsRef<str>>(path: impl AsRef<Path>, columns: &[S], last: f64) -> Result<Self> {
        let path = path.as_ref();
        let columns = Self::check_header(columns)?;
        let header = columns.join(",");
        let bytes = match std::fs::read(path) {
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
                return Self::create(path, &columns);
            }
            Err(e) => return Err(IoError::io(path, "open", e)),
            Ok(bytes) => bytes,
        };
        let what = || format!("CSV series {}", path.display());
        let text = std::str::from_utf8(&bytes)
            .map_err(|_| IoError::invalid(what(), "the file is not UTF-8 text"))?;
        let mut lines = text.lines();
        let found = lines.next().unwrap_or("");
        if found != header {
            return Err(IoError::invalid(
                what(),
                format!("existing header `{found}` differs from `{header}`"),
            ));
        }
        let mut kept = String::with_capacity(text.len());
        kept.push_str(&header);
        kept.push('\n');
        for (k, line) in lines.enumerate() {
            if line.trim().is_empty() {
                continue;
            }
            let first = line.split(',').next().unwrap_or("").trim();
            let value: f64 = first.parse().map_err(|_| {
                IoError::invalid(what(), format!("line {}: `{first}` is not a number", k + 2))
            })?;
            if !(value <= last) {
                break;
            }
            kept.push_str(line);
            kept.push('\n');
        }
        if kept.len() != text.len() {
            write_atomically(path, true, |w| write_str(w, &kept))?;
        }
        Self::append(path, &columns)
    }

    fn check_header<S: AsRef<str>>(columns: &[S]) -> Result<Vec<String>> {
        if columns.is_empty() {
            return Err(IoError::invalid("CSV header", "no columns"));
        }
        let names: Vec<String> = columns.iter().map(|c| c.as_ref().to_owned()).collect();
        for (k, name) in names.iter().enumerate() {
            check_column(name)?;
            if names[..k].contains(name) {
                return Err(IoError::invalid(
                    format!("CSV column `{name}`"),
                    "the name is used twice",
                ));
            }
        }
        Ok(names)
    }

    fn emit(&mut self, line: &str) -> Result<()> {
        let path = &self.path;
        (|| {
            self.out.write_all(line.as_bytes())?;
            self.out.write_all(b"\n")?;
            self.out.flush()
        })()
        .map_err(|e| IoError::io(path, "write", e))
    }

    /// Writes one row: exactly one value per column, in header order. Integral values (such as a
    /// step number below 2^53) are written without a decimal point.
    ///
    /// # Errors
    /// [`IoError::InvalidInput`] if `values.len()` differs from the number of columns (nothing
    /// is written); [`IoError::Io`] if the write fails.
    pub fn write_row(&mut self, values: &[f64]) -> Result<()> {
        if values.len() != self.columns.len() {
            return Err(IoError::invalid(
                format!("CSV row for {}", self.path.display()),
                format!("{} values for {} columns", values.len(), self.columns.len()),
            ));
        }
        let mut line = std::mem::take(&mut self.line);
        line.clear();
        for (k, &v) in values.iter().enumerate() {
            if k > 0 {
                line.push(',');
            }
            push_f64(&mut line, v);
        }
        let result = self.emit(&line);
        self.line = line;
        result
    }

    /// The header columns.
    pub fn columns(&self) -> &[String] {
        &self.columns
    }

    /// Path of the file.
    pub fn path(&self) -> &Path {
        &self.path
    }
}

/// Writes particle data as CSV: columns `x[,y[,z]]` (the first `dim` coordinates of each point),
/// then one column per scalar array (named after it) and, for an array with n > 1 components,
/// columns `name_0 … name_{n-1}`. One row per point. A frame whose only array is a scalar
/// `volume` produces exactly the file that [`read_particles_csv`](crate::read_particles_csv)
/// reads. The file is written to `path.tmp` and renamed onto `path`.
///
/// # Errors
/// [`IoError::InvalidInput`] if `dim` is not 1, 2 or 3, if the frame fails
/// [`PointData::validate`], or if an array name is not a valid CSV column name; [`IoError::Io`]
/// if the file cannot be written.
pub fn write_particles_csv(path: impl AsRef<Path>, dim: usize, data: &PointData<'_>) -> Result<()> {
    let path = path.as_ref();
    if !(1..=3).contains(&dim) {
        return Err(IoError::invalid(
            "dimension",
            format!("{dim} (expected 1, 2 or 3)"),
        ));
    }
    data.validate()?;
    let mut header: Vec<String> = ["x", "y", "z"][..dim]
        .iter()
        .map(|s| s.to_string())
        .collect();
    for a in &data.arrays {
        check_column(a.name)?;
        if a.components == 1 {
            header.push(a.name.to_owned());
        } else {
            header.extend((0..a.components).map(|c| format!("{}_{c}", a.name)));
        }
    }
    for (k, name) in header.iter().enumerate() {
        if header[..k].contains(name) {
            return Err(IoError::invalid(
                format!("CSV column `{name}`"),
                "the column name occurs twice",
            ));
        }
    }
    write_atomically(path, false, |w| {
        write_str(w, &header.join(","))?;
        w.write_all(b"\n")?;
        let mut line = String::new();
        for (i, p) in data.points.iter().enumerate() {
            line.clear();
            for (c, &x) in p[..dim].iter().enumerate() {
                if c > 0 {
                    line.push(',');
                }
                push_f64(&mut line, x);
            }
            for a in &data.arrays {
                for c in 0..a.components {
                    line.push(',');
                    let k = i * a.components + c;
                    match a.values {
                        ArrayValues::F64(v) => push_f64(&mut line, v[k]),
                        ArrayValues::U32(v) => line.push_str(&v[k].to_string()),
                        ArrayValues::I64(v) => line.push_str(&v[k].to_string()),
                        ArrayValues::U8(v) => line.push_str(&v[k].to_string()),
                    }
                }
            }
            line.push('\n');
            w.write_all(line.as_bytes())?;
        }
        Ok(())
    })
}
