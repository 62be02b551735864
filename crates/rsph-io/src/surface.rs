//! Triangulated surfaces read from files, for the 3D shapes of a region (`docs/io.md`,
//! "Boundary files").

use std::path::Path;

use crate::error::{IoError, Result};

/// A triangulated surface as a file gives it: vertices and triangles (indices into the
/// vertices). STL files list each triangle's corners separately; the vertices are welded
/// (equal coordinates, one vertex) on reading.
#[derive(Clone, Debug, PartialEq)]
pub struct SurfaceMesh {
    /// The vertices.
    pub vertices: Vec<[f64; 3]>,
    /// The triangles.
    pub triangles: Vec<[u32; 3]>,
}

/// Reads a triangulated surface:
///
/// - `.stl`, ASCII or binary (through the `stl_io` crate; coordinates are single precision
///   in the format), vertices welded;
/// - `.vtp` (VTK poly data, as ParaView or meshio write it): its points and its `Polys`, which
///   must be triangles (apply ParaView's *Triangulate* filter first).
///
/// Whether the surface is closed is not checked here (see `rsph_geometry::Mesh::new`).
///
/// # Errors
/// [`IoError::NotFound`] / [`IoError::Io`] if the file cannot be read;
/// [`IoError::InvalidInput`] naming the file and, where it applies, the facet, cell or point:
/// a file the STL reader rejects, no triangles, a non-finite coordinate, a `.vtp` cell that is
/// not a triangle, a point index out of range, triangle strips, an unknown extension; the
/// parse errors of the VTK reader.
pub fn read_surface(path: impl AsRef<Path>) -> Result<SurfaceMesh> {
    let path = path.as_ref();
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    let what = format!("surface file {}", path.display());
    let mesh = match ext.as_deref() {
        Some("stl") => {
            let file = std::fs::File::open(path).map_err(|e| IoError::io(path, "open", e))?;
            let mut reader = std::io::BufReader::new(file);
            let stl = stl_io::read_stl(&mut reader).map_err(|e| {
                IoError::invalid(
                    &what,
                    format!("not a valid STL file (ASCII or binary): {e}"),
                )
            })?;
            SurfaceMesh {
                vertices: stl.vertices.iter().map(|v| v.0.map(f64::from)).collect(),
                triangles: stl
                    .faces
                    .iter()
                    .map(|f| f.vertices.map(|i| i as u32))
                    .collect(),
            }
        }
        Some("vtp") => read_vtp(path, &what)?,
        _ => {
            return Err(IoError::invalid(
                what,
                "unknown extension (expected .stl or .vtp)",
            ));
        }
    };
    if mesh.triangles.is_empty() {
        return Err(IoError::invalid(what, "the file holds no triangles"));
    }
    if let Some(k) = mesh
        .vertices
        .iter()
        .position(|v| v.iter().any(|x| !x.is_finite()))
    {
        return Err(IoError::invalid(
            format!("{what} point {k}"),
            format!("{:?} is not a finite point", mesh.vertices[k]),
        ));
    }
    Ok(mesh)
}

fn read_vtp(path: &Path, what: &str) -> Result<SurfaceMesh> {
    use vtkio::model::{DataSet, Piece};
    let bytes = std::fs::read(path).map_err(|e| IoError::io(path, "open", e))?;
    let bad = |m: String| IoError::invalid(what, m);
    // Third-party parser on untrusted bytes: a panic becomes an ordinary error.
    let vtk = match std::panic::catch_unwind(|| vtkio::Vtk::parse_xml(bytes.as_slice())) {
        Ok(Ok(vtk)) => vtk,
        Ok(Err(e)) => return Err(bad(format!("not valid VTK XML: {e}"))),
        Err(_) => return Err(bad("malformed VTK XML (the parser gave up)".into())),
    };
    let DataSet::PolyData { pieces, .. } = vtk.data else {
        return Err(bad(
            "not VTK poly data (expected a PolyData data set)".into()
        ));
    };
    let mut mesh = SurfaceMesh {
        vertices: Vec::new(),
        triangles: Vec::new(),
    };
    for (p, piece) in pieces.into_iter().enumerate() {
        let Piece::Inline(piece) = piece else {
            return Err(bad(format!("piece {p} is stored in another file")));
        };
        if piece.strips.as_ref().is_some_and(|s| s.num_cells() > 0) {
            return Err(bad(format!(
                "piece {p} has triangle strips: convert them to triangles (ParaView's Triangulate filter)"
            )));
        }
        let coords: Vec<f64> = piece
            .points
            .cast_into::<f64>()
            .ok_or_else(|| bad(format!("piece {p}: the points are not numbers")))?;
        let base = mesh.vertices.len();
        let n = coords.len() / 3;
        mesh.vertices
            .extend(coords.chunks_exact(3).map(|c| [c[0], c[1], c[2]]));
        let Some(polys) = piece.polys else {
            continue;
        };
        let (connectivity, offsets) = polys.into_xml();
        let offsets: Vec<u64> = if offsets.first() == Some(&0) {
            offsets[1..].to_vec()
        } else {
            offsets
        };
        let mut start = 0u64;
        for (c, &end) in offsets.iter().enumerate() {
            if end < start || end as usize > connectivity.len() {
                return Err(bad(format!(
                    "piece {p} cell {c}: offset {end} is outside the connectivity ({} entries)",
                    connectivity.len()
                )));
            }
            let cell = &connectivity[start as usize..end as usize];
            if cell.len() != 3 {
                return Err(bad(format!(
                    "piece {p} cell {c} has {} vertices: only triangles are read (apply ParaView's Triangulate filter)",
                    cell.len()
                )));
            }
            if let Some(&i) = cell.iter().find(|&&i| i as usize >= n) {
                return Err(bad(format!(
                    "piece {p} cell {c} refers to point {i}, beyond the {n} points of the piece"
                )));
            }
            mesh.triangles
                .push([0, 1, 2].map(|k| (base + cell[k] as usize) as u32));
            start = end;
        }
    }
    Ok(mesh)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn octahedron() -> (Vec<[f32; 3]>, Vec<[usize; 3]>) {
        (
            vec![
                [1.0, 0.0, 0.0],
                [-1.0, 0.0, 0.0],
                [0.0, 1.0, 0.0],
                [0.0, -1.0, 0.0],
                [0.0, 0.0, 1.0],
                [0.0, 0.0, -1.0],
            ],
            vec![
                [0, 2, 4],
                [2, 1, 4],
                [1, 3, 4],
                [3, 0, 4],
                [2, 0, 5],
                [1, 2, 5],
                [3, 1, 5],
                [0, 3, 5],
            ],
        )
    }

    fn ascii_stl() -> String {
        let (v, t) = octahedron();
        let mut s = String::from("solid octahedron\n");
        for f in &t {
            s.push_str("  facet normal 0 0 0\n    outer loop\n");
            for &i in f {
                s.push_str(&format!(
                    "      vertex {} {} {}\n",
                    v[i][0], v[i][1], v[i][2]
                ));
            }
            s.push_str("    endloop\n  endfacet\n");
        }
        s.push_str("endsolid octahedron\n");
        s
    }

    /// The binary layout written by hand: an 80-byte header, the count, 50 bytes per facet.
    fn binary_stl() -> Vec<u8> {
        let (v, t) = octahedron();
        let mut b = vec![0u8; 80];
        b.extend((t.len() as u32).to_le_bytes());
        for f in &t {
            b.extend([0f32; 3].iter().flat_map(|x| x.to_le_bytes()));
            for &i in f {
                b.extend(v[i].iter().flat_map(|x| x.to_le_bytes()));
            }
            b.extend([0u8; 2]);
        }
        b
    }

    fn vtp(cells: &[&[usize]]) -> String {
        let (v, _) = octahedron();
        let points: Vec<String> = v
            .iter()
            .map(|p| format!("{} {} {}", p[0], p[1], p[2]))
            .collect();
        let conn: Vec<String> = cells
            .iter()
            .flat_map(|c| c.iter().map(|i| i.to_string()))
            .collect();
        let mut end = 0;
        let offsets: Vec<String> = cells
            .iter()
            .map(|c| {
                end += c.len();
                end.to_string()
            })
            .collect();
        format!(
            r#"<?xml version="1.0"?>
<VTKFile type="PolyData" version="1.0" byte_order="LittleEndian">
  <PolyData>
    <Piece NumberOfPoints="{}" NumberOfVerts="0" NumberOfLines="0" NumberOfStrips="0" NumberOfPolys="{}">
      <Points>
        <DataArray type="Float64" NumberOfComponents="3" format="ascii">{}</DataArray>
      </Points>
      <Polys>
        <DataArray type="Int64" Name="connectivity" format="ascii">{}</DataArray>
        <DataArray type="Int64" Name="offsets" format="ascii">{}</DataArray>
      </Polys>
    </Piece>
  </PolyData>
</VTKFile>
"#,
            v.len(),
            cells.len(),
            points.join(" "),
            conn.join(" "),
            offsets.join(" ")
        )
    }

    /// The triangles as sets of corner coordinates, for comparing meshes whatever their
    /// vertex numbering.
    fn corners(m: &SurfaceMesh) -> Vec<[[f64; 3]; 3]> {
        m.triangles
            .iter()
            .map(|t| t.map(|i| m.vertices[i as usize]))
            .collect()
    }

    #[test]
    fn ascii_binary_and_vtp_give_the_same_surface() {
        let dir = std::env::temp_dir().join(format!("rsph-surface-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let (a, b, c) = (dir.join("o.stl"), dir.join("ob.STL"), dir.join("o.vtp"));
        std::fs::write(&a, ascii_stl()).unwrap();
        std::fs::write(&b, binary_stl()).unwrap();
        let (_, t) = octahedron();
        let cells: Vec<&[usize]> = t.iter().map(|c| c.as_slice()).collect();
        std::fs::write(&c, vtp(&cells)).unwrap();
        let ma = read_surface(&a).unwrap();
        let mb = read_surface(&b).unwrap();
        let mc = read_surface(&c).unwrap();
        assert_eq!(ma.vertices.len(), 6, "welded");
        assert_eq!(ma.triangles.len(), 8);
        let (v, _) = octahedron();
        let expected: Vec<[[f64; 3]; 3]> =
            t.iter().map(|f| f.map(|i| v[i].map(f64::from))).collect();
        assert_eq!(corners(&ma), expected);
        assert_eq!(corners(&mb), expected);
        assert_eq!(corners(&mc), expected);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn bad_surface_files_are_named() {
        let dir = std::env::temp_dir().join(format!("rsph-surface-bad-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let check = |name: &str, bytes: &[u8], want: &str| {
            let p = dir.join(name);
            std::fs::write(&p, bytes).unwrap();
            let e = read_surface(&p).unwrap_err().to_string();
            assert!(e.contains(name) && e.contains(want), "{name}: {e}");
        };
        check(
            "quad.vtp",
            vtp(&[&[0, 2, 4], &[0, 2, 1, 3]]).as_bytes(),
            "cell 1 has 4 vertices",
        );
        check(
            "range.vtp",
            vtp(&[&[0, 2, 9]]).as_bytes(),
            "refers to point 9",
        );
        check("garbage.vtp", b"<VTKFile", "VTK XML");
        let mut short = binary_stl();
        short.truncate(84 + 50 * 3);
        check("short.stl", &short, "not a valid STL");
        check("empty.stl", b"solid e\nendsolid e\n", "no triangles");
        check("part.obj", b"v 0 0 0", "unknown extension");
        let missing = read_surface(dir.join("missing.stl"))
            .unwrap_err()
            .to_string();
        assert!(missing.contains("missing.stl"), "{missing}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
