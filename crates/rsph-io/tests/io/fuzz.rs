//! Property-based fuzzing of the readers (CSV and VTU/VTP particle sets, checkpoints): arbitrary
//! bytes, and valid files damaged by bit flips, overwritten bytes, truncations, deletions,
//! repeats and insertions of bytes or of tokens the formats care about (numbers, NaN, tags,
//! attributes). Every input must give `Ok` or an `Err` whose message names the file — never a
//! panic, and never take longer than [`LIMIT`] (a watchdog thread).
//!
//! 256 cases per reader by default (a few seconds in a debug build); `PROPTEST_CASES=N` sets
//! another count. Failures are kept in `fuzz.proptest-regressions` next to this file and
//! replayed first.

use crate::mutate::{apply, mutation};
use proptest::prelude::*;
use rsph_io::{Checkpoint, Encoding, PointArray, PointData, read_particles, write_vtu};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::mpsc;
use std::time::Duration;

/// The longest a reader may take on one input: far above the milliseconds any of these
/// inputs needs, so only a hang (or a pathological blow-up) reaches it.
const LIMIT: Duration = Duration::from_secs(10);

/// Strings the formats give meaning to.
const TOKENS: &[&str] = &[
    "0",
    "-1",
    "1e999",
    "-0",
    "NaN",
    "inf",
    "-inf",
    "1e-320",
    "18446744073709551616",
    "4294967296",
    ",",
    "\n",
    "\r\n",
    "\"",
    "=",
    "[",
    "]",
    "{",
    "}",
    "<",
    ">",
    "/>",
    "</",
    "&",
    "\u{feff}",
    "\u{0}",
    "volume",
    "x,y,z,volume",
    "x,volume",
    "<DataArray ",
    "</DataArray>",
    "<Piece ",
    "NumberOfPoints=\"",
    "NumberOfPoints=\"99999999999999\"",
    "NumberOfComponents=\"",
    "NumberOfComponents=\"0\"",
    "format=\"appended\"",
    "format=\"binary\"",
    "format=\"ascii\"",
    "offset=\"",
    "type=\"Float32\"",
    "type=\"UInt64\"",
    "header_type=\"UInt64\"",
    "compressor=\"vtkZLibDataCompressor\"",
    "compressor=\"vtkLZ4DataCompressor\"",
    "<AppendedData encoding=\"raw\">_",
    "<AppendedData encoding=\"base64\">_",
    "AAAA",
    "////",
    "_",
    "<![CDATA[",
    "]]>",
    "<!--",
    "-->",
    "type=\"PolyData\"",
    "type=\"StructuredGrid\"",
    "Source=\"other.vtu\"",
];

/// Arbitrary bytes (one case in five) or a damaged seed, with the seed's index (`None` for
/// arbitrary bytes).
fn inputs(seeds: Vec<Vec<u8>>) -> impl Strategy<Value = (Option<usize>, Vec<u8>)> {
    let n = seeds.len();
    prop_oneof![
        1 => prop::collection::vec(any::<u8>(), 0..2048).prop_map(|b| (None, b)),
        4 => (0..n, prop::collection::vec(mutation(TOKENS.len()), 1..8))
            .prop_map(move |(k, m)| (Some(k), apply(&seeds[k], &m, TOKENS))),
    ]
}

/// `f()` on a watchdog thread: its value, or a test failure if it panics or takes longer
/// than [`LIMIT`].
fn within<T: Send + 'static>(what: &str, f: impl FnOnce() -> T + Send + 'static) -> T {
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        let _ = tx.send(f());
    });
    match rx.recv_timeout(LIMIT) {
        Ok(v) => v,
        Err(mpsc::RecvTimeoutError::Timeout) => panic!("{what}: no answer within {LIMIT:?}"),
        Err(mpsc::RecvTimeoutError::Disconnected) => panic!("{what}: the reader panicked"),
    }
}

fn scratch() -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("rsph-io-fuzz");
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// A fresh file name with extension `ext` holding `bytes`.
fn file(ext: &str, bytes: &[u8]) -> PathBuf {
    static NEXT: AtomicUsize = AtomicUsize::new(0);
    let k = NEXT.fetch_add(1, Ordering::Relaxed);
    let path = scratch().join(format!("case-{}-{k}.{ext}", std::process::id()));
    std::fs::write(&path, bytes).unwrap();
    path
}

/// Reads `bytes` as a particle file of extension `ext`: `Ok`, or an error naming the file.
fn particles_hold(ext: &str, bytes: &[u8]) -> Result<(), TestCaseError> {
    let path = file(ext, bytes);
    let p = path.clone();
    let result = within(&format!("{ext} reader"), move || {
        read_particles(&p, None)
            .map(|_| ())
            .map_err(|e| e.to_string())
    });
    let _ = std::fs::remove_file(&path);
    if let Err(message) = result {
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        prop_assert!(
            message.contains(&name),
            "message without the file: {message}"
        );
    }
    Ok(())
}

fn csv_seeds() -> Vec<Vec<u8>> {
    [
        "x,volume\n0.25,0.5\n0.75,0.5\n",
        "x,y,volume\n0.25,0.25,0.25\n0.75,0.25,0.25\n0.25,0.75,0.25\n0.75,0.75,0.25\n",
        "\u{feff}x, y, z, volume\r\n0.5, 0.5, 0.5, 1e0\r\n\r\n0.1,0.2,0.3,2.5e-1\r\n",
    ]
    .iter()
    .map(|s| s.as_bytes().to_vec())
    .collect()
}

fn vtu_seeds() -> Vec<Vec<u8>> {
    let points: Vec<[f64; 3]> = (0..12)
        .map(|i| [i as f64 / 12.0, (i % 3) as f64 / 3.0, 0.0])
        .collect();
    let volume = vec![1.0 / 12.0; 12];
    let velocity: Vec<[f64; 3]> = points.iter().map(|p| [p[1], -p[0], 0.5]).collect();
    let ids: Vec<u32> = (0..12).collect();
    let mut seeds = Vec::new();
    for encoding in [Encoding::Binary, Encoding::Zlib, Encoding::Ascii] {
        let frame = PointData::new(&points)
            .with(PointArray::scalar("volume", &volume))
            .with(PointArray::vector("velocity", &velocity))
            .with(PointArray::ids("id", &ids));
        let path = scratch().join(format!("seed-{}-{encoding:?}.vtu", std::process::id()));
        write_vtu(&path, &frame, encoding).unwrap();
        seeds.push(std::fs::read(&path).unwrap());
        let _ = std::fs::remove_file(&path);
    }
    let data = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data");
    let mut fixtures: Vec<PathBuf> = std::fs::read_dir(&data)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    fixtures.sort();
    seeds.extend(fixtures.iter().map(|p| std::fs::read(p).unwrap()));
    seeds.push(crate::VTP_THREE_POINTS.as_bytes().to_vec());
    seeds
}

/// FNV-1a 64, the checkpoint's checksum (docs/io.md), to reseal damaged bodies.
fn fnv1a(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, &b| {
        (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

fn checkpoint_seeds() -> Vec<Vec<u8>> {
    let n = 10;
    let ck = |dim: usize, components: usize, flux: usize| Checkpoint {
        dim,
        components,
        step: 42,
        time: 0.125,
        positions: (0..n * dim).map(|i| i as f64 / 20.0).collect(),
        volumes: vec![0.1; n],
        states: (0..n * components).map(|i| (i as f64).sin()).collect(),
        reference_positions: (0..n * dim).map(|i| i as f64 / 20.0).collect(),
        spacetime_error_squared: 1e-6,
        boundary_flux: vec![0.5; flux],
        configuration: "[model]\nname = \"acoustics\"\nc0 = 1.0\n".to_owned(),
    };
    [ck(1, 2, 0), ck(2, 3, 4), ck(3, 1, 0)]
        .iter()
        .map(|c| {
            let path = scratch().join(format!("seed-{}.rsphck", std::process::id()));
            c.write(&path).unwrap();
            let bytes = std::fs::read(&path).unwrap();
            let _ = std::fs::remove_file(&path);
            bytes
        })
        .collect()
}

proptest! {
    #[test]
    fn csv_particle_files_never_panic((_, bytes) in inputs(csv_seeds())) {
        particles_hold("csv", &bytes)?;
    }

    #[test]
    fn vtu_and_vtp_particle_files_never_panic((_, bytes) in inputs(vtu_seeds()), vtp in any::<bool>()) {
        particles_hold(if vtp { "vtp" } else { "vtu" }, &bytes)?;
    }

    /// Damaged checkpoints, half of them resealed with a valid checksum so that the header and
    /// body checks behind it are reached too.
    #[test]
    fn checkpoints_never_panic((seed, bytes) in inputs(checkpoint_seeds()), reseal in any::<bool>()) {
        let mut bytes = bytes;
        if reseal && seed.is_some() && bytes.len() >= 8 {
            let body = bytes.len() - 8;
            let sum = fnv1a(&bytes[..body]);
            bytes[body..].copy_from_slice(&sum.to_le_bytes());
        }
        let path = file("rsphck", &bytes);
        let p = path.clone();
        let result = within("checkpoint reader", move || {
            Checkpoint::read(&p).map(|_| ()).map_err(|e| e.to_string())
        });
        let _ = std::fs::remove_file(&path);
        if let Err(message) = result {
            let name = path.file_name().unwrap().to_string_lossy().into_owned();
            prop_assert!(message.contains(&name), "message without the file: {message}");
        }
    }
}

/// The seeds themselves are valid: the mutations start from files the readers accept.
#[test]
fn the_seeds_are_read() {
    for (k, s) in csv_seeds().iter().enumerate() {
        read_particles(file("csv", s), None).unwrap_or_else(|e| panic!("csv seed {k}: {e}"));
    }
    for (k, s) in vtu_seeds().iter().enumerate() {
        // meshio-no-volume.vtu has no volume array: a particle set it is not.
        if let Err(e) = read_particles(file("vtu", s), None) {
            assert!(e.to_string().contains("volume"), "vtu seed {k}: {e}");
        }
    }
    for (k, s) in checkpoint_seeds().iter().enumerate() {
        Checkpoint::read(file("rsphck", s)).unwrap_or_else(|e| panic!("checkpoint seed {k}: {e}"));
    }
}

/// A compressed array whose header announces 2^45 bytes (35 TB) in one block of 8 compressed
/// bytes: vtkio allocated them before decompressing and the process aborted (found by the
/// fuzzing above, in the cells of a damaged zlib file). Refused now, inline and appended.
#[test]
fn a_compressed_header_announcing_terabytes_is_refused() {
    use base64::Engine as _;
    let b64 = |b: &[u8]| base64::engine::general_purpose::STANDARD.encode(b);
    let header: Vec<u8> = [1u64, 1 << 45, 1 << 45, 8]
        .iter()
        .flat_map(|v| v.to_le_bytes())
        .collect();
    let head = r#"<?xml version="1.0"?>
<VTKFile type="UnstructuredGrid" version="1.0" byte_order="LittleEndian" header_type="UInt64" compressor="vtkZLibDataCompressor">
<UnstructuredGrid><Piece NumberOfPoints="1" NumberOfCells="0">
<PointData><DataArray type="Float64" Name="volume" format="ascii">1</DataArray></PointData>
<Points>"#;
    let inline = format!(
        "{head}<DataArray type=\"Float64\" NumberOfComponents=\"3\" format=\"binary\">{}{}</DataArray>\
         </Points></Piece></UnstructuredGrid></VTKFile>\n",
        b64(&header),
        b64(&[0; 8])
    );
    let mut appended = format!(
        "{head}<DataArray type=\"Float64\" NumberOfComponents=\"3\" format=\"appended\" offset=\"0\"/>\
         </Points></Piece></UnstructuredGrid><AppendedData encoding=\"raw\">_"
    )
    .into_bytes();
    appended.extend_from_slice(&header);
    appended.extend_from_slice(&[0; 8]);
    appended.extend_from_slice(b"</AppendedData></VTKFile>\n");
    for bytes in [inline.into_bytes(), appended] {
        let path = file("vtu", &bytes);
        let p = path.clone();
        let e = within("vtu reader", move || read_particles(&p, None).map(|_| ()))
            .unwrap_err()
            .to_string();
        assert!(e.contains("cannot be decoded"), "{e}");
    }
}
