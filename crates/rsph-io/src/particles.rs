//! Reading particle sets (positions and volumes) from CSV and VTU files.

use std::path::Path;

use crate::error::{CsvProblem, IoError, Result, VtuProblem};
use crate::vtu::read_vtu;

/// A particle set read from a file: positions and the volume (quadrature weight) of each
/// particle.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ParticleData {
    /// Space dimension, 1, 2 or 3.
    pub dim: usize,
    /// Positions, zero-padded to three coordinates (coordinates beyond `dim` are 0).
    pub positions: Vec<[f64; 3]>,
    /// Volumes, one per particle, all finite and positive.
    pub volumes: Vec<f64>,
}

impl ParticleData {
    /// Number of particles.
    pub fn len(&self) -> usize {
        self.volumes.len()
    }

    /// Whether there are no particles (never the case for data returned by the readers).
    pub fn is_empty(&self) -> bool {
        self.volumes.is_empty()
    }

    /// Positions as one flat vector of `len() × dim` coordinates, particle after particle.
    pub fn flat_positions(&self) -> Vec<f64> {
        self.positions
            .iter()
            .flat_map(|p| p[..self.dim].iter().copied())
            .collect()
    }
}

fn check_dim(expected_dim: Option<usize>) -> Result<()> {
    match expected_dim {
        Some(d) if !(1..=3).contains(&d) => Err(IoError::invalid(
            "expected dimension",
            format!("{d} (must be 1, 2 or 3)"),
        )),
        _ => Ok(()),
    }
}

/// Reads a particle set from `path`, choosing the format by extension: `.csv` (see
/// [`read_particles_csv`]), or `.vtu` / `.vtp` (see [`read_particles_vtu`], which reads poly
/// data too), case-insensitively.
///
/// # Errors
/// [`IoError::InvalidInput`] for another extension or an expected dimension outside 1..=3; the
/// errors of the format's reader otherwise.
pub fn read_particles(path: impl AsRef<Path>, expected_dim: Option<usize>) -> Result<ParticleData> {
    let path = path.as_ref();
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    match ext.as_deref() {
        Some("csv") => read_particles_csv(path, expected_dim),
        Some("vtu" | "vtp") => read_particles_vtu(path, expected_dim),
        _ => Err(IoError::invalid(
            format!("particle file {}", path.display()),
            "unknown extension (expected .csv, .vtu or .vtp)",
        )),
    }
}

/// The accepted headers, by dimension.
const HEADERS: [&[&str]; 3] = [
    &["x", "volume"],
    &["x", "y", "volume"],
    &["x", "y", "z", "volume"],
];

/// Reads a particle set from a CSV file whose header is exactly `x,volume`, `x,y,volume` or
/// `x,y,z,volume` (the dimension follows from it), followed by one row per particle. Spaces
/// around fields, `\r\n` line ends and blank lines are tolerated; quoting is not.
///
/// If `expected_dim` is given, a header of another dimension is an error.
///
/// # Errors
/// [`IoError::NotFound`] / [`IoError::Io`] if the file cannot be read; [`IoError::Csv`] with the
/// file, the 1-based line number and a [`CsvProblem`]: empty file, bad header, wrong dimension,
/// wrong column count, non-numeric value, non-finite value, non-positive volume, or no rows.
pub fn read_particles_csv(
    path: impl AsRef<Path>,
    expected_dim: Option<usize>,
) -> Result<ParticleData> {
    let path = path.as_ref();
    check_dim(expected_dim)?;
    let bytes = std::fs::read(path).map_err(|e| IoError::io(path, "open", e))?;
    let mut lines = bytes
        .split(|&b| b == b'\n')
        .enumerate()
        .map(|(k, line)| (k + 1, line))
        .filter(|(_, line)| !line.iter().all(u8::is_ascii_whitespace));
    fn text<'b>(path: &Path, number: usize, line: &'b [u8]) -> Result<&'b str> {
        std::str::from_utf8(line).map_err(|_| IoError::csv(path, number, CsvProblem::NotText))
    }

    let Some((header_line, header)) = lines.next() else {
        return Err(IoError::csv(path, 1, CsvProblem::Empty));
    };
    let header = text(path, header_line, header)?;
    // A UTF-8 byte-order mark, as some spreadsheets write, is not part of the first name.
    let header = header.strip_prefix('\u{feff}').unwrap_or(header).trim();
    let names: Vec<&str> = header.split(',').map(str::trim).collect();
    let dim = HEADERS
        .iter()
        .position(|h| *h == names.as_slice())
        .map(|k| k + 1)
        .ok_or_else(|| {
            IoError::csv(
                path,
                header_line,
                CsvProblem::BadHeader {
                    found: header.to_owned(),
                },
            )
        })?;
    if let Some(expected) = expected_dim {
        if expected != dim {
            return Err(IoError::csv(
                path,
                header_line,
                CsvProblem::WrongDimension {
                    expected,
                    found: dim,
                },
            ));
        }
    }

    let mut out = ParticleData {
        dim,
        positions: Vec::new(),
        volumes: Vec::new(),
    };
    let mut row = [0.0; 4];
    for (number, line) in lines {
        let line = text(path, number, line)?;
        let fields: Vec<&str> = line.trim().split(',').map(str::trim).collect();
        if fields.len() != names.len() {
            return Err(IoError::csv(
                path,
                number,
                CsvProblem::ColumnCount {
                    expected: names.len(),
                    found: fields.len(),
                },
            ));
        }
        for (k, field) in fields.iter().enumerate() {
            let value: f64 = field.parse().map_err(|_| {
                IoError::csv(
                    path,
                    number,
                    CsvProblem::NotNumeric {
                        column: names[k].to_owned(),
                        value: (*field).to_owned(),
                    },
                )
            })?;
            if !value.is_finite() {
                return Err(IoError::csv(
                    path,
                    number,
                    CsvProblem::NonFinite {
                        column: names[k].to_owned(),
                        value: (*field).to_owned(),
                    },
                ));
            }
            row[k] = value;
        }
        let volume = row[dim];
        if volume <= 0.0 {
            return Err(IoError::csv(
                path,
                number,
                CsvProblem::NonPositiveVolume { value: volume },
            ));
        }
        let mut p = [0.0; 3];
        p[..dim].copy_from_slice(&row[..dim]);
        out.positions.push(p);
        out.volumes.push(volume);
    }
    if out.volumes.is_empty() {
        return Err(IoError::csv(path, header_line, CsvProblem::NoParticles));
    }
    Ok(out)
}

/// Reads a particle set from a `.vtu` file (see [`read_vtu`]): the points, and the volumes from
/// the scalar point-data array named `volume` (any numeric type; other arrays are ignored).
///
/// The dimension is `expected_dim` when given — then every coordinate beyond it must be 0 —
/// and otherwise the smallest d such that all coordinates beyond d are 0 (so a planar set in
/// the plane z = 0 is read as 2-D, one on the x axis as 1-D).
///
/// # Errors
/// The errors of [`read_vtu`]; [`IoError::Vtu`] naming the array with
/// [`VtuProblem::MissingArray`] (no `volume`), [`VtuProblem::WrongComponents`],
/// [`VtuProblem::NonFinite`] (points or volumes), [`VtuProblem::NonPositiveVolume`],
/// [`VtuProblem::WrongDimension`] or [`VtuProblem::NoParticles`].
pub fn read_particles_vtu(
    path: impl AsRef<Path>,
    expected_dim: Option<usize>,
) -> Result<ParticleData> {
    let path = path.as_ref();
    check_dim(expected_dim)?;
    let mut data = read_vtu(path)?;
    let fail = |problem| IoError::vtu(path, problem);
    if data.points.is_empty() {
        return Err(fail(VtuProblem::NoParticles));
    }
    let index = data
        .arrays
        .iter()
        .position(|a| a.name == "volume")
        .ok_or_else(|| {
            fail(VtuProblem::MissingArray {
                array: "volume".into(),
            })
        })?;
    let volume = data.arrays.swap_remove(index);
    if volume.components != 1 {
        return Err(fail(VtuProblem::WrongComponents {
            array: "volume".into(),
            expected: 1,
            found: volume.components,
        }));
    }
    if let Some(point) = data
        .points
        .iter()
        .position(|p| p.iter().any(|x| !x.is_finite()))
    {
        return Err(fail(VtuProblem::NonFinite {
            array: "Points".into(),
            point,
        }));
    }
    for (point, &value) in volume.values.iter().enumerate() {
        if !value.is_finite() {
            return Err(fail(VtuProblem::NonFinite {
                array: "volume".into(),
                point,
            }));
        }
        if value <= 0.0 {
            return Err(fail(VtuProblem::NonPositiveVolume { point, value }));
        }
    }
    let extra_nonzero = |d: usize| {
        data.points
            .iter()
            .position(|p| p[d..].iter().any(|&x| x != 0.0))
    };
    let dim = match expected_dim {
        Some(d) => {
            if let Some(point) = extra_nonzero(d) {
                return Err(fail(VtuProblem::WrongDimension { expected: d, point }));
            }
            d
        }
        None => (1..=3).find(|&d| extra_nonzero(d).is_none()).unwrap_or(3),
    };
    Ok(ParticleData {
        dim,
        positions: data.points,
        volumes: volume.values,
    })
}
