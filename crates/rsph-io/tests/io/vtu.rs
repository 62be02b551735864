//! `.vtu` output, checked against vtkio's independent XML parser.

use std::path::{Path, PathBuf};

use rsph_io::{
    Encoding, IoError, PointArray, PointData, VtuProblem, read_vtu, write_vtu, write_vtu_lines,
};
use vtkio::IOBuffer;
use vtkio::model::{Attribute, CellType, DataSet, Piece, UnstructuredGridPiece, VertexNumbers};

const ENCODINGS: [Encoding; 3] = [Encoding::Binary, Encoding::Zlib, Encoding::Ascii];

fn scratch(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join("rsph-io-vtu")
        .join(name);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Where sample files for external checks (meshio) are kept: `target/io-samples/`.
fn samples_dir() -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .parent()
        .unwrap()
        .join("io-samples");
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Deterministic test values including awkward ones: -0.0, subnormals, extremes, 1/3.
fn value(i: usize, salt: u64) -> f64 {
    const SPECIAL: [f64; 8] = [
        -0.0,
        5e-324,
        2.225_073_858_507_201e-308,
        f64::MAX,
        -f64::MIN_POSITIVE,
        1e-300,
        1.0 / 3.0,
        -1e300,
    ];
    if i % 97 < SPECIAL.len() {
        return SPECIAL[i % 97];
    }
    // A simple integer hash turned into a float in [-1, 1), with varied exponents.
    let mut h = (i as u64 ^ salt).wrapping_mul(0x9e37_79b9_7f4a_7c15);
    h ^= h >> 29;
    h = h.wrapping_mul(0xbf58_476d_1ce4_e5b9);
    h ^= h >> 32;
    let unit = (h >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0;
    unit * 10f64.powi((h % 7) as i32 - 3)
}

struct Sample {
    points: Vec<[f64; 3]>,
    velocity: Vec<[f64; 3]>,
    q: Vec<f64>,
    volume: Vec<f64>,
    stress: Vec<f64>,
    ids: Vec<u32>,
    tags: Vec<i64>,
}

impl Sample {
    fn new(n: usize) -> Self {
        Sample {
            points: (0..n)
                .map(|i| [value(3 * i, 1), value(3 * i + 1, 1), value(3 * i + 2, 1)])
                .collect(),
            velocity: (0..n)
                .map(|i| [value(i, 2), value(i, 3), value(i, 4)])
                .collect(),
            q: (0..n).map(|i| value(i, 5)).collect(),
            volume: (0..n).map(|i| 1.0 + i as f64 / 7.0).collect(),
            stress: (0..5 * n).map(|i| value(i, 6)).collect(),
            ids: (0..n as u32)
                .map(|i| i.wrapping_mul(2_654_435_761))
                .collect(),
            tags: (0..n as i64).map(|i| (i - 17) * 1_000_000_007).collect(),
        }
    }

    fn frame(&self) -> PointData<'_> {
        PointData::new(&self.points)
            .with(PointArray::vector("velocity", &self.velocity))
            .with(PointArray::scalar("q", &self.q))
            .with(PointArray::scalar("volume", &self.volume))
            .with(PointArray::new("stress <5>", 5, &self.stress))
            .with(PointArray::ids("id", &self.ids))
            .with(PointArray::new("tag", 1, &self.tags))
    }
}

/// Reads a file with vtkio and returns its single piece.
fn vtkio_piece(path: &Path) -> UnstructuredGridPiece {
    let vtk = vtkio::Vtk::import(path).expect("vtkio reads the file");
    let DataSet::UnstructuredGrid { pieces, .. } = vtk.data else {
        panic!("not an unstructured grid");
    };
    assert_eq!(pieces.len(), 1);
    let Piece::Inline(piece) = pieces.into_iter().next().unwrap() else {
        panic!("piece is not inline");
    };
    *piece
}

fn attribute<'p>(piece: &'p UnstructuredGridPiece, name: &str) -> (&'p IOBuffer, usize) {
    for a in &piece.data.point {
        if let Attribute::DataArray(a) = a {
            if a.name == name {
                return (&a.data, a.num_comp());
            }
        }
    }
    panic!("array {name} not found");
}

fn f64_bits(buf: &IOBuffer) -> Vec<u64> {
    match buf {
        IOBuffer::F64(v) => v.iter().map(|x| x.to_bits()).collect(),
        other => panic!("expected Float64, got {:?}", other.scalar_type()),
    }
}

fn bits(v: &[f64]) -> Vec<u64> {
    v.iter().map(|x| x.to_bits()).collect()
}

fn check_with_vtkio(path: &Path, s: &Sample) {
    let n = s.points.len();
    let piece = vtkio_piece(path);
    assert_eq!(f64_bits(&piece.points), bits(s.points.as_flattened()));
    let (v, c) = attribute(&piece, "velocity");
    assert_eq!((f64_bits(v), c), (bits(s.velocity.as_flattened()), 3));
    let (v, c) = attribute(&piece, "q");
    assert_eq!((f64_bits(v), c), (bits(&s.q), 1));
    let (v, c) = attribute(&piece, "volume");
    assert_eq!((f64_bits(v), c), (bits(&s.volume), 1));
    let (v, c) = attribute(&piece, "stress <5>");
    assert_eq!((f64_bits(v), c), (bits(&s.stress), 5));
    let (v, c) = attribute(&piece, "id");
    assert_eq!((v, c), (&IOBuffer::U32(s.ids.clone()), 1));
    let (v, c) = attribute(&piece, "tag");
    assert_eq!((v, c), (&IOBuffer::I64(s.tags.clone()), 1));
    assert_eq!(piece.data.point.len(), 6);
    // One vertex cell per point.
    assert_eq!(piece.cells.types, vec![CellType::Vertex; n]);
    let VertexNumbers::XML {
        connectivity,
        offsets,
    } = &piece.cells.cell_verts
    else {
        panic!("expected XML cell arrays");
    };
    assert_eq!(*connectivity, (0..n as u64).collect::<Vec<_>>());
    assert_eq!(*offsets, (1..=n as u64).collect::<Vec<_>>());
}

#[test]
fn round_trip_through_vtkio_is_bitwise_for_every_encoding() {
    let dir = scratch("round_trip");
    // 9000 points: the zlib arrays span several blocks with a partial last one, and the larger
    // arrays are base64-encoded in several chunks.
    let s = Sample::new(9000);
    for encoding in ENCODINGS {
        let path = dir.join(format!("{encoding:?}.vtu"));
        write_vtu(&path, &s.frame(), encoding).unwrap();
        check_with_vtkio(&path, &s);
        assert!(!dir.join(format!("{encoding:?}.vtu.tmp")).exists());
    }
}

#[test]
fn zlib_array_of_exactly_whole_blocks_round_trips() {
    // 4096 points: 32 KiB scalar arrays and 96 KiB point arrays, whole blocks only.
    let dir = scratch("whole_blocks");
    let s = Sample::new(4096);
    let path = dir.join("whole.vtu");
    write_vtu(&path, &s.frame(), Encoding::Zlib).unwrap();
    check_with_vtkio(&path, &s);
}

#[test]
fn zlib_is_smaller_than_binary_and_ascii_is_text() {
    let dir = scratch("sizes");
    let points: Vec<[f64; 3]> = (0..20_000).map(|i| [i as f64 * 0.5, 0.0, 0.0]).collect();
    let ones = vec![1.0; points.len()];
    let frame = PointData::new(&points).with(PointArray::scalar("one", &ones));
    let size = |e: Encoding| {
        let path = dir.join(format!("{e:?}.vtu"));
        write_vtu(&path, &frame, e).unwrap();
        std::fs::metadata(&path).unwrap().len()
    };
    assert!(size(Encoding::Zlib) * 4 < size(Encoding::Binary));
    size(Encoding::Ascii);
    let text = std::fs::read_to_string(dir.join("Ascii.vtu")).unwrap();
    assert!(text.contains("format=\"ascii\""));
    assert!(text.contains("9999.5 0 0\n"));
}

#[test]
fn read_vtu_returns_what_was_written() {
    let dir = scratch("read_back");
    let s = Sample::new(300);
    for encoding in ENCODINGS {
        let path = dir.join(format!("{encoding:?}.vtu"));
        write_vtu(&path, &s.frame(), encoding).unwrap();
        let data = read_vtu(&path).unwrap();
        assert_eq!(
            bits(data.points.as_flattened()),
            bits(s.points.as_flattened())
        );
        let names: Vec<&str> = data.arrays.iter().map(|a| a.name.as_str()).collect();
        assert_eq!(
            names,
            ["velocity", "q", "volume", "stress <5>", "id", "tag"]
        );
        let stress = data.array("stress <5>").unwrap();
        assert_eq!(
            (stress.components, bits(&stress.values)),
            (5, bits(&s.stress))
        );
        let ids = data.array("id").unwrap();
        let expected: Vec<f64> = s.ids.iter().map(|&i| f64::from(i)).collect();
        assert_eq!(ids.values, expected);
    }
}

#[test]
fn empty_frame_is_valid_in_every_encoding() {
    let dir = scratch("empty");
    let points: Vec<[f64; 3]> = Vec::new();
    let q: Vec<f64> = Vec::new();
    let frame = PointData::new(&points).with(PointArray::scalar("q", &q));
    for encoding in ENCODINGS {
        let path = dir.join(format!("{encoding:?}.vtu"));
        write_vtu(&path, &frame, encoding).unwrap();
        let data = read_vtu(&path).unwrap();
        assert!(data.is_empty());
        assert_eq!(data.array("q").map(|a| a.values.len()), Some(0));
    }
}

#[test]
fn inconsistent_frames_are_rejected_before_writing() {
    let dir = scratch("invalid");
    let path = dir.join("never.vtu");
    let points = [[0.0; 3]; 4];
    let three = [1.0; 3];
    let twelve = [1.0; 12];
    let cases: Vec<(PointData<'_>, &str)> = vec![
        (
            PointData::new(&points).with(PointArray::scalar("q", &three)),
            "3 values for 4 points",
        ),
        (
            PointData::new(&points).with(PointArray::new("v", 2, &twelve[..])),
            "12 values for 4 points × 2 components",
        ),
        (
            PointData::new(&points).with(PointArray::new("z", 0, &twelve[..0])),
            "zero components",
        ),
        (
            PointData::new(&points).with(PointArray::scalar("", &twelve[..4])),
            "name is empty",
        ),
        (
            PointData::new(&points)
                .with(PointArray::scalar("q", &twelve[..4]))
                .with(PointArray::scalar("q", &twelve[4..8])),
            "used twice",
        ),
    ];
    for (frame, message) in cases {
        let err = write_vtu(&path, &frame, Encoding::Binary).unwrap_err();
        assert!(matches!(err, IoError::InvalidInput { .. }), "{err}");
        assert!(err.to_string().contains(message), "{err}");
        assert!(!path.exists());
    }
}

#[test]
fn unwritable_path_is_an_io_error() {
    let points = [[0.0; 3]];
    let err = write_vtu(
        "/nonexistent-dir-rsph/x.vtu",
        &PointData::new(&points),
        Encoding::Binary,
    )
    .unwrap_err();
    assert!(matches!(err, IoError::Io { .. }), "{err}");
    assert!(
        err.to_string().contains("/nonexistent-dir-rsph/x.vtu.tmp"),
        "{err}"
    );
}

#[test]
fn damaged_files_give_errors_not_panics() {
    let dir = scratch("damaged");
    let s = Sample::new(200);
    for encoding in ENCODINGS {
        let good = dir.join(format!("{encoding:?}.vtu"));
        write_vtu(&good, &s.frame(), encoding).unwrap();
        let bytes = std::fs::read(&good).unwrap();

        let truncated = dir.join(format!("{encoding:?}-truncated.vtu"));
        std::fs::write(&truncated, &bytes[..bytes.len() / 2]).unwrap();
        let err = read_vtu(&truncated).unwrap_err();
        // Cut inside an array's text (that array is named) or inside the markup.
        assert!(
            matches!(
                err,
                IoError::Vtu {
                    problem: VtuProblem::Parse { .. } | VtuProblem::Undecodable { .. },
                    ..
                }
            ),
            "{err}"
        );
        assert!(err.to_string().contains("truncated.vtu"), "{err}");

        // Cut the text of the `q` array short: the array no longer matches the point count.
        let text = String::from_utf8(bytes.clone()).unwrap();
        let start = text.find("Name=\"q\"").unwrap();
        let open = start + text[start..].find('>').unwrap() + 1;
        let close = start + text[start..].find("</DataArray>").unwrap();
        let mut short = text.clone();
        short.replace_range(open + (close - open) / 2..close, "");
        let path = dir.join(format!("{encoding:?}-short.vtu"));
        std::fs::write(&path, short).unwrap();
        let err = read_vtu(&path).unwrap_err();
        assert!(err.to_string().contains("array `q`"), "{encoding:?}: {err}");
        assert!(
            err.to_string().contains("-short.vtu"),
            "{encoding:?}: {err}"
        );
    }
    let err = read_vtu(dir.join("absent.vtu")).unwrap_err();
    assert!(matches!(err, IoError::NotFound { .. }), "{err}");
    assert!(err.to_string().contains("absent.vtu"), "{err}");
}

/// Writes sample files for external readers (`tests/meshio_check.py`) into `target/io-samples/`:
/// `sample-{binary,zlib,ascii}.vtu` with arrays velocity(3), q, volume, stress <5>(5), id, tag,
/// and `sample-whole-blocks-zlib.vtu` with 4096 points.
#[test]
fn writes_samples_for_external_readers() {
    let dir = samples_dir();
    let s = Sample::new(1000);
    for encoding in ENCODINGS {
        let name = format!("sample-{}.vtu", format!("{encoding:?}").to_lowercase());
        write_vtu(dir.join(name), &s.frame(), encoding).unwrap();
    }
    let s = Sample::new(4096);
    write_vtu(
        dir.join("sample-whole-blocks-zlib.vtu"),
        &s.frame(),
        Encoding::Zlib,
    )
    .unwrap();
    let mut pvd = rsph_io::PvdWriter::create(dir.join("sample.pvd")).unwrap();
    for (k, e) in ["binary", "zlib", "ascii"].iter().enumerate() {
        pvd.add(k as f64 * 0.5, format!("sample-{e}.vtu")).unwrap();
    }
}

#[test]
fn line_segments_round_trip_through_vtkio_with_their_cell_data() {
    // A closed triangle of three segments with a normal and a tag per segment.
    let dir = scratch("lines");
    let points = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]];
    let segments = [[0u32, 1], [1, 2], [2, 0]];
    let normals = [
        [0.0, -1.0, 0.0],
        [0.5f64.sqrt(), 0.5f64.sqrt(), 0.0],
        [-1.0, 0.0, 0.0],
    ];
    let tags = [6u32, 6, 7];
    for encoding in ENCODINGS {
        let path = dir.join(format!("lines-{encoding:?}.vtu"));
        write_vtu_lines(
            &path,
            &PointData::new(&points),
            &segments,
            &[
                PointArray::vector("normal", &normals),
                PointArray::ids("face", &tags),
            ],
            encoding,
        )
        .unwrap();
        let piece = vtkio_piece(&path);
        assert_eq!(f64_bits(&piece.points), bits(points.as_flattened()));
        assert_eq!(piece.cells.types, vec![CellType::Line; 3], "{encoding:?}");
        let VertexNumbers::XML {
            connectivity,
            offsets,
        } = &piece.cells.cell_verts
        else {
            panic!("expected XML cell arrays");
        };
        assert_eq!(*connectivity, vec![0, 1, 1, 2, 2, 0]);
        assert_eq!(*offsets, vec![2, 4, 6]);
        let cell = |name: &str| {
            piece
                .data
                .cell
                .iter()
                .find_map(|a| match a {
                    Attribute::DataArray(a) if a.name == name => {
                        Some((a.data.clone(), a.num_comp()))
                    }
                    _ => None,
                })
                .unwrap_or_else(|| panic!("cell array {name}"))
        };
        let (n, c) = cell("normal");
        assert_eq!((f64_bits(&n), c), (bits(normals.as_flattened()), 3));
        assert_eq!(cell("face"), (IOBuffer::U32(tags.to_vec()), 1));
    }
    // A segment that ends outside the points, and a cell array of the wrong length.
    let e = write_vtu_lines(
        dir.join("bad.vtu"),
        &PointData::new(&points),
        &[[0, 3]],
        &[],
        Encoding::Binary,
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("segment #0") && e.contains("not among the 3 points"),
        "{e}"
    );
    let e = write_vtu_lines(
        dir.join("bad.vtu"),
        &PointData::new(&points),
        &segments,
        &[PointArray::ids("face", &tags[..2])],
        Encoding::Binary,
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("face") && e.contains("3 segments"), "{e}");
    assert!(!dir.join("bad.vtu").exists());
}
