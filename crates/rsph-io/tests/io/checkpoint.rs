//! Checkpoint files: bitwise round trip and detection of damaged files.

use std::path::{Path, PathBuf};

use rsph_io::{CHECKPOINT_VERSION, Checkpoint, CheckpointProblem, IoError};

fn scratch(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join("rsph-io-checkpoint")
        .join(name);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn sample(n: usize, dim: usize, components: usize) -> Checkpoint {
    let special = [
        -0.0,
        5e-324,
        1e-310,
        -f64::MIN_POSITIVE,
        f64::MAX,
        0.1,
        -1.0 / 3.0,
    ];
    let mut k = 0usize;
    let mut next = || {
        k += 1;
        if k % 5 == 0 {
            special[k / 5 % special.len()]
        } else {
            (k as f64).sin() * 10f64.powi((k % 9) as i32 - 4)
        }
    };
    Checkpoint {
        dim,
        components,
        step: 123_456_789_012,
        time: 0.1 + 0.2,
        positions: (0..n * dim).map(|_| next()).collect(),
        volumes: (0..n).map(|i| 1.0 / (i as f64 + 3.0)).collect(),
        states: (0..n * components).map(|_| next()).collect(),
        reference_positions: (0..n * dim).map(|_| next()).collect(),
        spacetime_error_squared: 1.0 / 7.0,
        boundary_flux: (0..components + 1).map(|_| next()).collect(),
        configuration: "[model]\nname = \"acoustics\"\n# ünïcödé ✓\n".to_owned(),
    }
}

fn bits(v: &[f64]) -> Vec<u64> {
    v.iter().map(|x| x.to_bits()).collect()
}

fn assert_bitwise_equal(a: &Checkpoint, b: &Checkpoint) {
    assert_eq!((a.dim, a.components, a.step), (b.dim, b.components, b.step));
    assert_eq!(a.time.to_bits(), b.time.to_bits());
    assert_eq!(bits(&a.positions), bits(&b.positions));
    assert_eq!(bits(&a.volumes), bits(&b.volumes));
    assert_eq!(bits(&a.states), bits(&b.states));
    assert_eq!(bits(&a.reference_positions), bits(&b.reference_positions));
    assert_eq!(
        a.spacetime_error_squared.to_bits(),
        b.spacetime_error_squared.to_bits()
    );
    assert_eq!(bits(&a.boundary_flux), bits(&b.boundary_flux));
    assert_eq!(a.configuration, b.configuration);
}

#[test]
fn round_trip_is_bitwise() {
    let dir = scratch("round_trip");
    for (n, dim, p) in [(1000, 2, 3), (7, 1, 1), (50, 3, 6), (0, 3, 4)] {
        let c = sample(n, dim, p);
        let path = dir.join(format!("c-{n}-{dim}-{p}.rsph"));
        c.write(&path).unwrap();
        assert!(!dir.join(format!("c-{n}-{dim}-{p}.rsph.tmp")).exists());
        // Header, data, checksum: nothing else.
        let size = std::fs::metadata(&path).unwrap().len() as usize;
        assert_eq!(
            size,
            64 + 8 * n * (2 * dim + 1 + p) + 8 * (p + 1) + c.configuration.len() + 8
        );
        let back = Checkpoint::read(&path).unwrap();
        assert_bitwise_equal(&c, &back);
    }
}

#[test]
fn header_is_little_endian_as_documented() {
    let path = scratch("layout").join("c.rsph");
    let c = sample(3, 2, 1);
    c.write(&path).unwrap();
    let bytes = std::fs::read(&path).unwrap();
    assert_eq!(&bytes[..8], b"RSPHCKPT");
    assert_eq!(bytes[8..12], CHECKPOINT_VERSION.to_le_bytes());
    assert_eq!(bytes[12..16], 2u32.to_le_bytes());
    assert_eq!(bytes[16..20], 1u32.to_le_bytes());
    assert_eq!(bytes[24..32], 123_456_789_012u64.to_le_bytes());
    assert_eq!(bytes[32..40], (0.1f64 + 0.2).to_bits().to_le_bytes());
    assert_eq!(bytes[40..48], 3u64.to_le_bytes());
    assert_eq!(bytes[48..56], (1.0f64 / 7.0).to_bits().to_le_bytes());
    let m = c.configuration.len() as u64;
    assert_eq!(bytes[56..64], m.to_le_bytes());
    assert_eq!(bytes[64..72], c.positions[0].to_bits().to_le_bytes());
    // The reference positions follow the states, the configuration text closes the body.
    let refs = 64 + 8 * (3 * 2 + 3 + 3);
    assert_eq!(
        bytes[refs..refs + 8],
        c.reference_positions[0].to_bits().to_le_bytes()
    );
    assert_eq!(
        &bytes[bytes.len() - 8 - m as usize..bytes.len() - 8],
        c.configuration.as_bytes()
    );
}

fn read_err(path: &Path) -> (IoError, CheckpointProblem) {
    let err = Checkpoint::read(path).unwrap_err();
    match &err {
        IoError::Checkpoint { problem, .. } => {
            let problem = problem.clone();
            assert!(
                err.to_string().contains(&path.display().to_string()),
                "{err}"
            );
            (err, problem)
        }
        other => panic!("expected a checkpoint error, got {other}"),
    }
}

#[test]
fn every_corrupted_byte_is_detected() {
    let dir = scratch("corrupt");
    let good = dir.join("good.rsph");
    sample(20, 2, 2).write(&good).unwrap();
    let bytes = std::fs::read(&good).unwrap();
    let bad = dir.join("bad.rsph");
    for at in 0..bytes.len() {
        let mut damaged = bytes.clone();
        damaged[at] ^= 0x10;
        std::fs::write(&bad, &damaged).unwrap();
        let (_, problem) = read_err(&bad);
        if (64..bytes.len() - 8).contains(&at) {
            // Data bytes: only the checksum can tell.
            assert!(
                matches!(problem, CheckpointProblem::ChecksumMismatch { .. }),
                "byte {at}: {problem}"
            );
        }
    }
    // The message says what happened.
    let mut damaged = bytes.clone();
    damaged[100] ^= 1;
    std::fs::write(&bad, &damaged).unwrap();
    let (err, _) = read_err(&bad);
    assert!(err.to_string().contains("corrupt file: checksum"), "{err}");
}

#[test]
fn truncated_and_foreign_files_are_detected() {
    let dir = scratch("truncated");
    let good = dir.join("good.rsph");
    let c = sample(10, 3, 2);
    c.write(&good).unwrap();
    let bytes = std::fs::read(&good).unwrap();
    let path = dir.join("cut.rsph");
    for len in [
        0,
        5,
        8,
        11,
        30,
        56,
        64,
        65,
        bytes.len() / 2,
        bytes.len() - 1,
    ] {
        std::fs::write(&path, &bytes[..len]).unwrap();
        let (err, problem) = read_err(&path);
        assert!(
            matches!(problem, CheckpointProblem::Truncated { .. }),
            "length {len}: {err}"
        );
        assert!(err.to_string().contains("truncated"), "{err}");
    }
    let mut longer = bytes.clone();
    longer.push(0);
    std::fs::write(&path, &longer).unwrap();
    assert!(matches!(
        read_err(&path).1,
        CheckpointProblem::TrailingBytes { .. }
    ));

    std::fs::write(&path, b"x,volume\n1,1\n").unwrap();
    assert_eq!(read_err(&path).1, CheckpointProblem::BadMagic);

    let mut newer = bytes.clone();
    newer[8..12].copy_from_slice(&4u32.to_le_bytes());
    std::fs::write(&path, &newer).unwrap();
    let (err, problem) = read_err(&path);
    assert_eq!(
        problem,
        CheckpointProblem::UnsupportedVersion {
            found: 4,
            supported: 3
        }
    );
    assert!(
        err.to_string().contains("version 4 is not supported"),
        "{err}"
    );
    // A version-1 file (its metadata held the restart state as text) is named as older.
    let mut older = bytes.clone();
    older[8..12].copy_from_slice(&1u32.to_le_bytes());
    std::fs::write(&path, &older).unwrap();
    let (err, _) = read_err(&path);
    assert!(
        err.to_string()
            .contains("version 1 was written by an older rsph"),
        "{err}"
    );

    // A particle count so large that the announced size overflows.
    let mut huge = bytes.clone();
    huge[40..48].copy_from_slice(&u64::MAX.to_le_bytes());
    std::fs::write(&path, &huge).unwrap();
    assert!(matches!(
        read_err(&path).1,
        CheckpointProblem::BadHeader { .. }
    ));

    let err = Checkpoint::read(dir.join("absent.rsph")).unwrap_err();
    assert!(matches!(err, IoError::NotFound { .. }), "{err}");
}

#[test]
fn inconsistent_checkpoints_are_not_written() {
    let path = scratch("invalid").join("c.rsph");
    let good = sample(4, 2, 3);
    let mut cases = Vec::new();
    let mut c = good.clone();
    c.dim = 4;
    cases.push((c, "dimension 4"));
    let mut c = good.clone();
    c.components = 0;
    cases.push((c, "0 components"));
    let mut c = good.clone();
    c.positions.pop();
    cases.push((c, "7 position coordinates for 4 particles"));
    let mut c = good.clone();
    c.states.push(1.0);
    cases.push((c, "13 state values for 4 particles × 3 components"));
    let mut c = good.clone();
    c.reference_positions.push(1.0);
    cases.push((c, "9 reference position coordinates for 4 particles"));
    let mut c = good.clone();
    c.boundary_flux.pop();
    cases.push((c, "3 boundary flux values for 3 components"));
    for (c, message) in cases {
        let err = c.write(&path).unwrap_err();
        assert!(
            matches!(err, IoError::InvalidInput { .. }) && err.to_string().contains(message),
            "{err}"
        );
        assert!(!path.exists());
    }
}

/// FNV-1a 64-bit, as the format specifies (for patching a header in a test).
fn fnv1a(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, &b| {
        (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

#[test]
fn version_2_files_read_as_checkpoints_without_boundary_fluxes() {
    // A version-2 file is a version-3 file with no boundary fluxes and the version field 2.
    let dir = scratch("version2");
    let mut c = sample(5, 2, 3);
    c.boundary_flux.clear();
    let path = dir.join("v3.rsph");
    c.write(&path).unwrap();
    let mut bytes = std::fs::read(&path).unwrap();
    bytes[8..12].copy_from_slice(&2u32.to_le_bytes());
    let end = bytes.len() - 8;
    let sum = fnv1a(&bytes[..end]);
    bytes[end..].copy_from_slice(&sum.to_le_bytes());
    let old = dir.join("v2.rsph");
    std::fs::write(&old, &bytes).unwrap();
    assert_bitwise_equal(&Checkpoint::read(&old).unwrap(), &c);
    // Version 2 had no fluxes: a count there is a bad header.
    bytes[20..24].copy_from_slice(&4u32.to_le_bytes());
    let sum = fnv1a(&bytes[..end]);
    bytes[end..].copy_from_slice(&sum.to_le_bytes());
    std::fs::write(&old, &bytes).unwrap();
    assert!(Checkpoint::read(&old).is_err());
}
