//! What a restart may change: the configuration stored in a checkpoint (or beside an earlier
//! run's files, `config.toml`) against the configuration of the run that continues it, key by
//! key.
//!
//! A restart continues the same computation, so every key that shapes it — the box, the
//! particles, the kernel, the model, the initial condition, the scheme, the CFL number, the
//! integrator, the boundary conditions — must be the one the checkpoint was written with. Only
//! [`RESTART_MAY_CHANGE`] may differ: the final time (to run further) and what is written
//! (`output.*`). The number of threads is not part of the configuration.

use super::RunConfig;
use std::collections::BTreeMap;
use std::fmt;

/// The keys (or `prefix.` for a whole table) a restart may change.
pub const RESTART_MAY_CHANGE: &[&str] = &["time.final", "output."];

/// Whether a restart may change the dotted key `key`.
pub fn restart_may_change(key: &str) -> bool {
    RESTART_MAY_CHANGE
        .iter()
        .any(|allowed| key == *allowed || (allowed.ends_with('.') && key.starts_with(allowed)))
}

/// A key whose value differs between two configurations (`None`: the key is absent, i.e. left
/// to its default).
#[derive(Clone, Debug, PartialEq)]
pub struct KeyDifference {
    /// The dotted key, e.g. `model.c0` or `boundary[1].condition`.
    pub key: String,
    /// The value in the stored configuration, as TOML.
    pub stored: Option<String>,
    /// The value in this run's configuration, as TOML.
    pub current: Option<String>,
}

impl fmt::Display for KeyDifference {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let show = |v: &Option<String>| match v {
            Some(v) if v.chars().count() > 40 => {
                format!("{}…", v.chars().take(40).collect::<String>())
            }
            Some(v) => v.clone(),
            None => "absent".to_owned(),
        };
        write!(
            f,
            "{} ({} before, {} now)",
            self.key,
            show(&self.stored),
            show(&self.current)
        )
    }
}

impl RunConfig {
    /// The keys that differ between `stored` (the TOML text of an earlier run's configuration,
    /// as [`RunConfig::to_toml`] writes it) and this configuration, except those a restart may
    /// change ([`RESTART_MAY_CHANGE`]); empty when this run may continue the stored one.
    ///
    /// Values are compared as written: a key given in one configuration and left to its
    /// default in the other differs. `particles.file` is compared as the file it names.
    ///
    /// # Errors
    /// The stored text is not TOML.
    pub fn restart_differences(&self, stored: &str) -> Result<Vec<KeyDifference>, String> {
        let stored: toml::Table = stored.parse().map_err(|e: toml::de::Error| e.to_string())?;
        let current: toml::Table = self
            .to_toml()
            .parse()
            .map_err(|e: toml::de::Error| e.to_string())?;
        let (mut a, mut b) = (BTreeMap::new(), BTreeMap::new());
        flatten("", &toml::Value::Table(stored), &mut a);
        flatten("", &toml::Value::Table(current), &mut b);
        let mut keys: Vec<&String> = a.keys().chain(b.keys()).collect();
        keys.sort();
        keys.dedup();
        Ok(keys
            .into_iter()
            .filter(|k| !restart_may_change(k))
            .filter(|k| !same(k, a.get(*k), b.get(*k)))
            .map(|k| KeyDifference {
                key: k.clone(),
                stored: a.get(k).map(toml::Value::to_string),
                current: b.get(k).map(toml::Value::to_string),
            })
            .collect())
    }
}

/// The leaves of a TOML value under dotted keys; arrays of tables are indexed
/// (`boundary[0].faces`), other arrays are leaves.
fn flatten(prefix: &str, value: &toml::Value, out: &mut BTreeMap<String, toml::Value>) {
    match value {
        toml::Value::Table(t) => {
            for (k, v) in t {
                let key = if prefix.is_empty() {
                    k.clone()
                } else {
                    format!("{prefix}.{k}")
                };
                flatten(&key, v, out);
            }
        }
        toml::Value::Array(items) if !items.is_empty() && items.iter().all(|v| v.is_table()) => {
            for (i, v) in items.iter().enumerate() {
                flatten(&format!("{prefix}[{i}]"), v, out);
            }
        }
        leaf => {
            out.insert(prefix.to_owned(), leaf.clone());
        }
    }
}

/// Whether two values of `key` are the same setting.
fn same(key: &str, a: Option<&toml::Value>, b: Option<&toml::Value>) -> bool {
    match (a, b) {
        (Some(toml::Value::String(x)), Some(toml::Value::String(y))) if key == "particles.file" => {
            x == y
                || match (std::fs::canonicalize(x), std::fs::canonicalize(y)) {
                    (Ok(x), Ok(y)) => x == y,
                    _ => false,
                }
        }
        (a, b) => a == b,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const BASE: &str = r#"
        [domain]
        dimension = 1
        [particles]
        distribution = "lattice"
        per_side = 50
        [model]
        name = "acoustics"
        c0 = 1.0
        [initial]
        solution = "plane-wave"
        [time]
        final = 0.5
        [output]
        interval = 0.1
    "#;

    fn config(overrides: &[&str]) -> RunConfig {
        let o: Vec<String> = overrides.iter().map(|s| (*s).to_owned()).collect();
        RunConfig::from_toml(BASE, "test", &o).unwrap()
    }

    #[test]
    fn the_final_time_and_the_output_may_change_nothing_else() {
        let stored = config(&[]).to_toml();
        assert_eq!(config(&[]).restart_differences(&stored).unwrap(), []);
        let free = config(&[
            "time.final=2",
            "output.interval=0.3",
            "output.vtu=false",
            "output.checkpoint=true",
            "output.compression=zlib",
        ]);
        assert_eq!(free.restart_differences(&stored).unwrap(), []);
        let other = config(&[
            "model.c0=2",
            "particles.distribution=random",
            "kernel.name=gaussian",
            "time.cfl=0.25",
        ]);
        let keys: Vec<String> = other
            .restart_differences(&stored)
            .unwrap()
            .into_iter()
            .map(|d| d.key)
            .collect();
        assert_eq!(
            keys,
            [
                "kernel.name",
                "model.c0",
                "particles.distribution",
                "time.cfl"
            ]
        );
    }

    #[test]
    fn a_difference_names_the_key_and_both_values() {
        let stored = config(&[]).to_toml();
        let d = config(&["model.c0=2", "particles.seed=3"])
            .restart_differences(&stored)
            .unwrap();
        assert_eq!(d.len(), 2);
        assert_eq!(d[0].to_string(), "model.c0 (1.0 before, 2.0 now)");
        assert_eq!(d[1].to_string(), "particles.seed (absent before, 3 now)");
        assert!(config(&[]).restart_differences("not toml [").is_err());
    }

    #[test]
    fn boundary_entries_are_compared_one_key_at_a_time() {
        let bounded = |condition: &str| {
            config(&[
                "domain.periodic=[false]",
                &format!(
                    "boundary=[{{faces=[\"x-\"], condition=\"wall\"}}, {{faces=[\"x+\"], condition=\"{condition}\"}}]"
                ),
            ])
        };
        let stored = bounded("wall").to_toml();
        let d = bounded("absorbing").restart_differences(&stored).unwrap();
        assert_eq!(d.len(), 1, "{d:?}");
        assert_eq!(d[0].key, "boundary[1].condition");
    }

    #[test]
    fn allowed_keys() {
        for k in ["time.final", "output.interval", "output.vtu"] {
            assert!(restart_may_change(k), "{k}");
        }
        for k in ["time.cfl", "time.final_x", "outputs.x", "model.name"] {
            assert!(!restart_may_change(k), "{k}");
        }
    }
}
