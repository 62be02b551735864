//! Reading particle sets from CSV and VTU files, good and bad.

use std::path::{Path, PathBuf};

use rsph_io::{
    CsvProblem, Encoding, IoError, PointArray, PointData, VtuProblem, read_particles,
    read_particles_csv, read_particles_vtu, write_particles_csv, write_vtu,
};

fn scratch(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join("rsph-io-particles")
        .join(name);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(name)
}

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    path
}

#[test]
fn csv_accepts_the_three_headers() {
    let dir = scratch("headers");
    let p1 = write(&dir, "d1.csv", "x,volume\n0.25,0.5\n0.75,0.5\n");
    let p2 = write(
        &dir,
        "d2.csv",
        "x,y,volume\r\n0,1,0.25\r\n\r\n-2.5e-3, 4 ,1e-9\r\n",
    );
    let p3 = write(&dir, "d3.csv", "x,y,z,volume\n1,2,3,4\n");

    let s1 = read_particles_csv(&p1, None).unwrap();
    assert_eq!(s1.dim, 1);
    assert_eq!(s1.positions, vec![[0.25, 0.0, 0.0], [0.75, 0.0, 0.0]]);
    assert_eq!(s1.volumes, vec![0.5, 0.5]);

    let s2 = read_particles_csv(&p2, Some(2)).unwrap();
    assert_eq!(s2.dim, 2);
    assert_eq!(s2.positions, vec![[0.0, 1.0, 0.0], [-2.5e-3, 4.0, 0.0]]);
    assert_eq!(s2.volumes, vec![0.25, 1e-9]);
    assert_eq!(s2.flat_positions(), vec![0.0, 1.0, -2.5e-3, 4.0]);

    let s3 = read_particles(&p3, Some(3)).unwrap();
    assert_eq!(
        (s3.dim, s3.positions.clone(), s3.volumes.clone()),
        (3, vec![[1.0, 2.0, 3.0]], vec![4.0])
    );
}

/// Each bad file gives an error naming the file, the line and the problem.
#[test]
fn csv_rejects_bad_input_with_file_and_line() {
    let dir = scratch("bad");
    let cases: &[(&str, &str, Option<usize>, usize, &str)] = &[
        ("empty.csv", "", None, 1, "empty file"),
        ("blank.csv", "\n  \n", None, 1, "empty file"),
        (
            "header.csv",
            "x,y,w\n1,2,3\n",
            None,
            1,
            "bad header `x,y,w`",
        ),
        ("order.csv", "y,x,volume\n1,2,3\n", None, 1, "bad header"),
        (
            "extra.csv",
            "x,y,volume,id\n1,2,3,4\n",
            None,
            1,
            "bad header",
        ),
        (
            "dim.csv",
            "x,y,volume\n1,2,3\n",
            Some(3),
            1,
            "2-dimensional positions but 3",
        ),
        (
            "few.csv",
            "x,y,volume\n1,2,3\n1,2\n",
            None,
            3,
            "wrong column count: 2 fields, expected 3",
        ),
        (
            "many.csv",
            "x,volume\n\n1,2,3\n",
            None,
            3,
            "wrong column count: 3 fields, expected 2",
        ),
        (
            "word.csv",
            "x,y,volume\n1,2,3\n4,five,6\n",
            None,
            3,
            "column `y`: `five` is not a number",
        ),
        (
            "blankfield.csv",
            "x,volume\n,1\n",
            None,
            2,
            "column `x`: `` is not a number",
        ),
        (
            "nan.csv",
            "x,y,z,volume\n1,2,NaN,1\n",
            None,
            2,
            "column `z`: `NaN` is not a finite",
        ),
        (
            "inf.csv",
            "x,volume\n1,inf\n",
            None,
            2,
            "column `volume`: `inf` is not a finite",
        ),
        (
            "zero.csv",
            "x,volume\n1,1\n2,0\n",
            None,
            3,
            "0 is not a positive volume",
        ),
        (
            "negative.csv",
            "x,volume\n1,-0.5\n",
            None,
            2,
            "-0.5 is not a positive volume",
        ),
        ("rows.csv", "x,volume\n", None, 1, "no particle rows"),
    ];
    for &(name, text, dim, line, message) in cases {
        let path = write(&dir, name, text);
        let err = read_particles_csv(&path, dim).unwrap_err();
        let IoError::Csv { line: got, .. } = &err else {
            panic!("{name}: expected a CSV error, got {err}");
        };
        assert_eq!(*got, line, "{name}: {err}");
        let text = err.to_string();
        assert!(text.contains(&path.display().to_string()), "{name}: {text}");
        assert!(text.contains(&format!("line {line}:")), "{name}: {text}");
        assert!(text.contains(message), "{name}: {text}");
    }

    let path = dir.join("latin1.csv");
    std::fs::write(&path, b"x,volume\n1,\xe9\n").unwrap();
    let err = read_particles_csv(&path, None).unwrap_err();
    assert!(
        matches!(
            err,
            IoError::Csv {
                line: 2,
                problem: CsvProblem::NotText,
                ..
            }
        ),
        "{err}"
    );

    let err = read_particles_csv(dir.join("absent.csv"), None).unwrap_err();
    assert!(matches!(err, IoError::NotFound { .. }), "{err}");
    assert!(
        err.to_string().contains("absent.csv: file not found"),
        "{err}"
    );

    let ok = write(&dir, "ok.csv", "x,volume\n1,1\n");
    assert!(matches!(
        read_particles_csv(&ok, Some(4)),
        Err(IoError::InvalidInput { .. })
    ));
    assert!(matches!(
        read_particles(dir.join("set.txt"), None),
        Err(IoError::InvalidInput { .. })
    ));
}

#[test]
fn particle_csv_writer_output_reads_back_exactly() {
    let dir = scratch("csv_round_trip");
    let points = [
        [0.1, -0.0, 0.0],
        [1.0 / 3.0, 5e-324, 0.0],
        [1e300, -2.5e-7, 0.0],
    ];
    let volumes = [1e-12, 0.5, 7.0];
    let frame = PointData::new(&points).with(PointArray::scalar("volume", &volumes));
    let path = dir.join("set.csv");
    write_particles_csv(&path, 2, &frame).unwrap();
    assert!(
        std::fs::read_to_string(&path)
            .unwrap()
            .starts_with("x,y,volume\n")
    );
    let set = read_particles_csv(&path, Some(2)).unwrap();
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(
        bits(set.positions.as_flattened()),
        bits(points.as_flattened())
    );
    assert_eq!(bits(&set.volumes), bits(&volumes));
}

#[test]
fn vtu_particle_sets_from_rsph_files() {
    let dir = scratch("vtu");
    let points = [[0.0, 0.5, 0.0], [1.0, 0.25, 0.0], [0.5, 0.75, 0.0]];
    let volume = [0.1, 0.2, 0.3];
    let other = [1.0, 2.0, 3.0];
    for encoding in [Encoding::Binary, Encoding::Zlib, Encoding::Ascii] {
        let path = dir.join(format!("set-{encoding:?}.vtu"));
        let frame = PointData::new(&points)
            .with(PointArray::scalar("q", &other))
            .with(PointArray::scalar("volume", &volume));
        write_vtu(&path, &frame, encoding).unwrap();
        let set = read_particles(&path, None).unwrap();
        assert_eq!(set.dim, 2);
        assert_eq!(set.positions, points);
        assert_eq!(set.volumes, volume);
        assert_eq!(read_particles_vtu(&path, Some(3)).unwrap().dim, 3);
        let err = read_particles_vtu(&path, Some(1)).unwrap_err();
        assert!(
            matches!(
                err,
                IoError::Vtu {
                    problem: VtuProblem::WrongDimension {
                        expected: 1,
                        point: 0
                    },
                    ..
                }
            ),
            "{err}"
        );
    }
}

#[test]
fn vtu_particle_sets_from_meshio_files() {
    // As the fixtures were made: volume = (1 / 12) * (1 + i / 10).
    let expected: Vec<f64> = (0..12)
        .map(|i| (1.0 / 12.0) * (1.0 + i as f64 / 10.0))
        .collect();
    for name in ["meshio-zlib.vtu", "meshio-raw.vtu", "meshio-ascii.vtu"] {
        let set = read_particles_vtu(fixture(name), None).unwrap();
        assert_eq!(set.dim, 2, "{name}");
        assert_eq!(set.len(), 12, "{name}");
        for (i, p) in set.positions.iter().enumerate() {
            assert_eq!(
                *p,
                [(i % 4) as f64 * 0.25, (i / 4) as f64 * 0.25, 0.0],
                "{name}"
            );
        }
        for (v, e) in set.volumes.iter().zip(&expected) {
            // meshio's ASCII output keeps 12 significant digits; its binary output is exact.
            let tolerance = if name.contains("ascii") {
                1e-11 * e
            } else {
                0.0
            };
            assert!((v - e).abs() <= tolerance, "{name}: {v} vs {e}");
        }
    }
    let err = read_particles_vtu(fixture("meshio-no-volume.vtu"), None).unwrap_err();
    assert!(
        matches!(&err, IoError::Vtu { problem: VtuProblem::MissingArray { array }, .. } if array == "volume"),
        "{err}"
    );
    let text = err.to_string();
    assert!(
        text.contains("meshio-no-volume.vtu") && text.contains("array `volume`"),
        "{text}"
    );
}

/// Written by VTK 9.7 (`vtkXMLUnstructuredGridWriter`, zlib, inline binary): 64 × 64 points, so
/// every array fills its zlib blocks exactly and VTK marks the last block size as 0.
#[test]
fn vtu_particle_sets_from_vtk_files_with_whole_zlib_blocks() {
    let set = read_particles_vtu(fixture("vtk-zlib-whole-blocks.vtu"), Some(2)).unwrap();
    assert_eq!(set.len(), 4096);
    for (i, p) in set.positions.iter().enumerate() {
        assert_eq!(*p, [(i % 64) as f64 / 64.0, (i / 64) as f64 / 64.0, 0.0]);
    }
    assert!(set.volumes.iter().all(|&v| v == 1.0 / 4096.0));
}

/// Written by VTK 9.7 with LZ4 compression, appended base64 data and `UInt32` headers.
#[test]
fn vtu_particle_sets_from_vtk_lz4_appended_files() {
    let set = read_particles(fixture("vtk-lz4-appended.vtu"), None).unwrap();
    assert_eq!((set.dim, set.len()), (3, 16));
    for (i, (p, v)) in set.positions.iter().zip(&set.volumes).enumerate() {
        let expected = [
            (i % 4) as f64 * 0.25,
            (i / 4) as f64 * 0.25,
            (i % 2) as f64 * 0.5,
        ];
        assert_eq!((*p, *v), (expected, (1.0 + i as f64) / 64.0));
    }
}

/// A poly-data file as ParaView writes a point cloud (`.vtp`, vertex cells): read like a
/// `.vtu`, by extension through `read_particles`.
#[test]
fn vtp_poly_data_particle_sets_are_read() {
    let dir = scratch("vtp");
    let text = crate::VTP_THREE_POINTS;
    for name in ["cloud.vtp", "CLOUD.VTP"] {
        let path = write(&dir, name, text);
        let set = read_particles(&path, Some(1)).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(set.dim, 1);
        assert_eq!(set.volumes, [0.25, 0.5, 0.25]);
        assert_eq!(set.positions[1], [0.5, 0.0, 0.0]);
    }
    // Other extensions are still refused, and the message lists the accepted ones.
    let path = write(&dir, "cloud.vtk", text);
    let e = read_particles(&path, None).unwrap_err().to_string();
    assert!(e.contains("cloud.vtk") && e.contains(".vtp"), "{e}");
}

#[test]
fn vtu_particle_sets_reject_bad_arrays() {
    let dir = scratch("vtu_bad");
    let points = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]];
    let check = |name: &str, frame: PointData<'_>, message: &str| {
        let path = dir.join(name);
        write_vtu(&path, &frame, Encoding::Ascii).unwrap();
        let err = read_particles_vtu(&path, None).unwrap_err();
        let text = err.to_string();
        assert!(text.contains(name) && text.contains(message), "{text}");
    };
    check(
        "zero.vtu",
        PointData::new(&points).with(PointArray::scalar("volume", &[0.5, 0.0])),
        "non-positive volume 0 at point 1",
    );
    check(
        "nan.vtu",
        PointData::new(&points).with(PointArray::scalar("volume", &[f64::NAN, 1.0])),
        "array `volume`: non-finite value at point 0",
    );
    check(
        "vector.vtu",
        PointData::new(&points).with(PointArray::vector("volume", &[[1.0; 3]; 2])),
        "array `volume`: 3 components per point, expected 1",
    );
    let bad_points = [[0.0, f64::INFINITY, 0.0], [1.0, 0.0, 0.0]];
    check(
        "inf.vtu",
        PointData::new(&bad_points).with(PointArray::scalar("volume", &[1.0, 1.0])),
        "array `Points`: non-finite value at point 0",
    );
    check(
        "none.vtu",
        PointData::new(&[]).with(PointArray::scalar("volume", &[])),
        "no points",
    );

    // A hand-made file whose `volume` array is one value short of the point count.
    let text = std::fs::read_to_string(dir.join("zero.vtu")).unwrap();
    let short = text.replacen("  0.5\n", "", 1);
    assert_ne!(short, text);
    let path = dir.join("short.vtu");
    std::fs::write(&path, short).unwrap();
    let err = read_particles_vtu(&path, None).unwrap_err();
    assert!(
        err.to_string().contains("short.vtu") && err.to_string().contains("array `volume`"),
        "{err}"
    );
}
