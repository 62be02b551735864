//! Property-based fuzzing of the configuration reader: arbitrary text, the examples damaged by
//! flipped, overwritten, deleted, repeated or inserted bytes and TOML tokens, and arbitrary
//! `--set` overrides. Every input must give a configuration or an error with a message —
//! never a panic, and never take longer than [`LIMIT`] (a watchdog thread). A configuration
//! that is accepted must also give its warnings and its TOML text.
//!
//! 256 cases per property by default; `PROPTEST_CASES=N` sets another count. Failures are kept
//! in `fuzz.proptest-regressions` next to this file and replayed first.

#[path = "../../crates/rsph-io/tests/io/mutate.rs"]
mod mutate;

use super::RunConfig;
use mutate::{apply, mutation};
use proptest::prelude::*;
use std::sync::mpsc;
use std::time::Duration;

/// Far above the milliseconds a configuration takes to read.
const LIMIT: Duration = Duration::from_secs(10);

/// Strings TOML and rsph's keys give meaning to.
const TOKENS: &[&str] = &[
    "=",
    "[",
    "]",
    "[[",
    "]]",
    "{",
    "}",
    ",",
    ".",
    "\"",
    "'",
    "\"\"\"",
    "#",
    "\n",
    "\\",
    "0",
    "-1",
    "1e999",
    "nan",
    "inf",
    "-inf",
    "1e-320",
    "18446744073709551616",
    "true",
    "false",
    "1979-05-27T07:32:00Z",
    "[domain]",
    "[particles]",
    "[kernel]",
    "[model]",
    "[initial]",
    "[time]",
    "[scheme]",
    "[output]",
    "[[boundary]]",
    "dimension = 4",
    "per_side = 0",
    "per_side = 4294967296",
    "distribution = \"file\"",
    "file = \"/dev/null\"",
    "pair_correction = \"consistent\"",
    "volumes = \"voronoi\"",
    "reconstruction = \"muscl\"",
    "jitter = 0.7",
    "final = -1",
    "interval = 1e-300",
    "cfl = 2",
    "modes = []",
    "formula = [\"x\"]",
    "solution = \"formula\"",
    "periodic = [false, false, false]",
];

fn seeds() -> Vec<Vec<u8>> {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("examples");
    let mut files: Vec<_> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    files.sort();
    files.iter().map(|p| std::fs::read(p).unwrap()).collect()
}

fn inputs() -> impl Strategy<Value = Vec<u8>> {
    let seeds = seeds();
    let n = seeds.len();
    prop_oneof![
        1 => prop::collection::vec(any::<u8>(), 0..2048),
        4 => (0..n, prop::collection::vec(mutation(TOKENS.len()), 1..8))
            .prop_map(move |(k, m)| apply(&seeds[k], &m, TOKENS)),
    ]
}

/// Reads `text` with `overrides` on a watchdog thread: `Err` holds the message.
fn read(text: String, overrides: Vec<String>) -> Result<(), String> {
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        let r = RunConfig::from_toml(&text, "fuzz.toml", &overrides).map(|c| {
            let _ = c.warnings();
            let _ = c.to_toml();
        });
        let _ = tx.send(r.map_err(|e| e.to_string()));
    });
    match rx.recv_timeout(LIMIT) {
        Ok(r) => r,
        Err(mpsc::RecvTimeoutError::Timeout) => panic!("no answer within {LIMIT:?}"),
        Err(mpsc::RecvTimeoutError::Disconnected) => panic!("the reader panicked"),
    }
}

/// A `--set` argument: a key of the examples or an arbitrary one, `=`, a token or any text.
fn override_arg() -> impl Strategy<Value = String> {
    let keys = prop_oneof![
        Just("particles.per_side".to_owned()),
        Just("domain.length".to_owned()),
        Just("model.c0".to_owned()),
        Just("scheme".to_owned()),
        Just("time.final.x".to_owned()),
        Just("initial.modes".to_owned()),
        Just("boundary".to_owned()),
        "[a-z_.\\[\\]]{0,20}",
    ];
    let values = prop_oneof![
        (0..TOKENS.len()).prop_map(|k| TOKENS[k].to_owned()),
        ".{0,24}",
    ];
    (keys, values, any::<bool>()).prop_map(|(k, v, eq)| {
        if eq {
            format!("{k}={v}")
        } else {
            format!("{k}{v}")
        }
    })
}

proptest! {
    #[test]
    fn configurations_never_panic(bytes in inputs()) {
        if let Err(message) = read(String::from_utf8_lossy(&bytes).into_owned(), Vec::new()) {
            prop_assert!(!message.is_empty());
        }
    }

    #[test]
    fn overrides_never_panic(set in prop::collection::vec(override_arg(), 1..4)) {
        let text = String::from_utf8_lossy(&seeds()[0]).into_owned();
        if let Err(message) = read(text, set) {
            prop_assert!(!message.is_empty());
        }
    }
}
