//! Polygons read from files, for the shapes of a region (`docs/io.md`, "Boundary files").

use std::path::Path;

use crate::error::{IoError, Result};

/// Reads the vertices of a 2D polygon, in order (the closing edge is implied):
///
/// - `.csv`: a header `x,y`, then one vertex per line (spaces around fields, `\r\n` line ends,
///   blank lines and `#` comment lines are tolerated);
/// - `.vtp` (VTK poly data, as ParaView or meshio write a polyline): its points in order,
///   with `z = 0`.
///
/// # Errors
/// [`IoError::NotFound`] / [`IoError::Io`] if the file cannot be read;
/// [`IoError::InvalidInput`] naming the file and line (or point) for a bad header, a field
/// that is not a finite number, a point off the plane `z = 0`, fewer than 3 vertices or an
/// unknown extension; the errors of [`crate::read_vtu`].
pub fn read_polygon(path: impl AsRef<Path>) -> Result<Vec<[f64; 2]>> {
    let path = path.as_ref();
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    let what = |line: usize| format!("polygon file {} line {line}", path.display());
    let vertices = match ext.as_deref() {
        Some("csv") => {
            let text = std::fs::read_to_string(path).map_err(|e| IoError::io(path, "open", e))?;
            let mut lines = text
                .lines()
                .enumerate()
                .map(|(k, l)| (k + 1, l.trim()))
                .filter(|(_, l)| !l.is_empty() && !l.starts_with('#'));
            let Some((n, header)) = lines.next() else {
                return Err(IoError::invalid(
                    what(1),
                    "the file is empty (expected a header x,y)",
                ));
            };
            let names: Vec<&str> = header.split(',').map(str::trim).collect();
            if names != ["x", "y"] {
                return Err(IoError::invalid(
                    what(n),
                    format!("the header is '{header}', expected 'x,y'"),
                ));
            }
            let mut v = Vec::new();
            for (n, line) in lines {
                let fields: Vec<&str> = line.split(',').map(str::trim).collect();
                if fields.len() != 2 {
                    return Err(IoError::invalid(
                        what(n),
                        format!("{} fields, expected 2 (x,y)", fields.len()),
                    ));
                }
                let mut p = [0.0; 2];
                for (c, (f, name)) in fields.iter().zip(["x", "y"]).enumerate() {
                    p[c] = f
                        .parse::<f64>()
                        .ok()
                        .filter(|x| x.is_finite())
                        .ok_or_else(|| {
                            IoError::invalid(
                                what(n),
                                format!("{name} = '{f}' is not a finite number"),
                            )
                        })?;
                }
                v.push(p);
            }
            v
        }
        Some("vtp") => {
            let data = crate::read_vtu(path)?;
            let mut v = Vec::with_capacity(data.len());
            for (k, p) in data.points.iter().enumerate() {
                if p[2] != 0.0 || !(p[0].is_finite() && p[1].is_finite()) {
                    return Err(IoError::invalid(
                        format!("polygon file {} point {k}", path.display()),
                        format!("{p:?} is not a finite point of the plane z = 0"),
                    ));
                }
                v.push([p[0], p[1]]);
            }
            v
        }
        _ => {
            return Err(IoError::invalid(
                format!("polygon file {}", path.display()),
                "unknown extension (expected .csv or .vtp)",
            ));
        }
    };
    if vertices.len() < 3 {
        return Err(IoError::invalid(
            format!("polygon file {}", path.display()),
            format!("{} vertices, a polygon needs at least 3", vertices.len()),
        ));
    }
    Ok(vertices)
}
