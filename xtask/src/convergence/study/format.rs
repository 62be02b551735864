//! The study file as serde reads it (its layout is documented in the parent module), and the
//! rules serde cannot express. Every message names the file and the dotted key at fault.

use super::{BUILT_IN, Band, DistributionSpec, ErrorKind, Generator, Study, Variant};
use anyhow::{Result, anyhow};
use serde::Deserialize;
use std::collections::BTreeMap;
use std::fmt::Display;

/// The top level of a study file.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct StudyFile {
    name: String,
    description: String,
    resolutions: Vec<usize>,
    distributions: Vec<String>,
    check: Option<ErrorKind>,
    quick: QuickTable,
    #[serde(default)]
    distribution: BTreeMap<String, DistributionTable>,
    variant: Vec<VariantTable>,
    run: toml::Table,
}

/// `[quick]`.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct QuickTable {
    resolutions: Vec<usize>,
}

/// `[distribution.<label>]`.
#[derive(Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct DistributionTable {
    #[serde(default)]
    set: toml::Table,
    per_level: Option<toml::Table>,
    generate: Option<GenerateTable>,
}

/// `generate = { kind = …, jitter = …, seed = … }`.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct GenerateTable {
    kind: GeneratorKind,
    jitter: f64,
    #[serde(default = "default_seed")]
    seed: u64,
}

/// The generators xtask writes, as named by `generate.kind`.
#[derive(Clone, Copy, Deserialize)]
#[serde(rename_all = "kebab-case")]
enum GeneratorKind {
    JitteredVoronoi,
}

fn default_seed() -> u64 {
    1
}

/// `[[variant]]`.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct VariantTable {
    name: String,
    /// For the reader of the file: it must be a string, and nothing uses it.
    #[serde(default, rename = "description")]
    _description: Option<String>,
    #[serde(default)]
    set: toml::Table,
    distributions: Option<Vec<String>>,
    /// `[low, high]`; a `[f64; 2]` would not do, as the `toml` deserializer lets it drop
    /// the values after the second.
    #[serde(default)]
    bands: BTreeMap<String, Vec<f64>>,
}

/// Parses a study from TOML text; `origin` names it in messages.
pub fn parse(text: &str, origin: &str) -> Result<Study> {
    // Read from the text rather than from a parsed `toml::Value`, which would turn dates in
    // `run` or `set` into strings; messages keep toml's message without its excerpt of the file.
    let de = toml::de::Deserializer::parse(text)
        .map_err(|e| anyhow!("{origin}: not valid TOML: {e}"))?;
    let file: StudyFile = serde_path_to_error::deserialize(de).map_err(|e| {
        let key = e.path().to_string();
        let message = e.into_inner();
        let message = message.message();
        if key == "." {
            anyhow!("{origin}: {message}")
        } else {
            anyhow!("{origin}: key `{key}`: {message}")
        }
    })?;
    let o = Origin(origin);
    let StudyFile {
        name,
        description,
        resolutions,
        distributions: labels,
        check,
        quick,
        distribution: mut tables,
        variant,
        run,
    } = file;
    if name.is_empty()
        || !name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_')
    {
        return Err(o.err(
            "name",
            format!("'{name}' must be non-empty ASCII letters, digits, '-' or '_'"),
        ));
    }
    o.levels("resolutions", &resolutions)?;
    o.levels("quick.resolutions", &quick.resolutions)?;
    o.labels("distributions", &labels)?;
    if let Some(k) = tables.keys().find(|k| !labels.contains(k)) {
        return Err(o.err(
            &format!("distribution.{k}"),
            format!("'{k}' is not listed in `distributions`"),
        ));
    }

    let mut distributions = Vec::new();
    for label in &labels {
        let key = format!("distribution.{label}");
        let table = tables.remove(label).unwrap_or_default();
        let set = o.overrides(&format!("{key}.set"), &table.set)?;
        let per_level = match &table.per_level {
            Some(p) => o.per_level(
                &format!("{key}.per_level"),
                p,
                &resolutions,
                &quick.resolutions,
            )?,
            None => Vec::new(),
        };
        let generate = table
            .generate
            .map(|g| o.generator(&format!("{key}.generate"), g))
            .transpose()?;
        let sets_generator = set.iter().any(|(k, _)| k == "particles.distribution");
        if generate.is_none() && !sets_generator && !BUILT_IN.contains(&label.as_str()) {
            return Err(o.err(
                "distributions",
                format!(
                    "'{label}' is not a built-in distribution ({}): give it a table \
                     [distribution.{label}] with set = {{ \"particles.distribution\" = … }} or a generate table",
                    BUILT_IN.join(", ")
                ),
            ));
        }
        distributions.push(DistributionSpec {
            label: label.clone(),
            set,
            per_level,
            generate,
        });
    }

    if variant.is_empty() {
        return Err(o.err("variant", "at least one [[variant]] is required"));
    }
    let mut variants: Vec<Variant> = Vec::new();
    for (k, v) in variant.into_iter().enumerate() {
        let key = format!("variant[{k}]");
        let name = v.name;
        if name.is_empty() || name.contains(['/', ',', '|']) {
            return Err(o.err(
                &format!("{key}.name"),
                format!("'{name}' must be non-empty without '/', ',' or '|'"),
            ));
        }
        if variants.iter().any(|other| other.name == name) {
            return Err(o.err(
                &format!("{key}.name"),
                format!("variant '{name}' is defined twice"),
            ));
        }
        let set = o.overrides(&format!("{key}.set"), &v.set)?;
        let dists = match v.distributions {
            None => labels.clone(),
            Some(d) => {
                let dkey = format!("{key}.distributions");
                o.labels(&dkey, &d)?;
                if let Some(bad) = d.iter().find(|l| !labels.contains(l)) {
                    return Err(o.err(
                        &dkey,
                        format!(
                            "'{bad}' is not listed in `distributions` ({})",
                            labels.join(", ")
                        ),
                    ));
                }
                d
            }
        };
        let mut bands = BTreeMap::new();
        for (label, band) in v.bands {
            let bkey = format!("{key}.bands.{label}");
            if !dists.contains(&label) {
                return Err(o.err(
                    &bkey,
                    format!("variant '{name}' does not run on distribution '{label}'"),
                ));
            }
            let [lo, hi] = band[..] else {
                return Err(o.err(
                    &bkey,
                    format!("expected two numbers [low, high], found {}", band.len()),
                ));
            };
            if !(lo.is_finite() && hi.is_finite() && lo < hi) {
                return Err(o.err(
                    &bkey,
                    format!("[{lo}, {hi}] is not a finite interval with low < high"),
                ));
            }
            bands.insert(label, Band { lo, hi });
        }
        variants.push(Variant {
            name,
            set,
            distributions: dists,
            bands,
        });
    }
    Ok(Study {
        name,
        description,
        origin: origin.to_owned(),
        text: text.to_owned(),
        run,
        resolutions,
        quick_resolutions: quick.resolutions,
        distributions,
        variants,
        check: check.unwrap_or(ErrorKind::Final),
    })
}

/// The file a study is read from, for messages naming a key.
struct Origin<'a>(&'a str);

impl Origin<'_> {
    fn err(&self, key: &str, message: impl Display) -> anyhow::Error {
        anyhow!("{}: key `{key}`: {message}", self.0)
    }

    /// Levels of `particles.per_side`: at least two, positive and strictly increasing.
    fn levels(&self, key: &str, levels: &[usize]) -> Result<()> {
        if let Some(k) = levels.iter().position(|&n| n == 0) {
            return Err(self.err(&format!("{key}[{k}]"), "0 is not a positive integer"));
        }
        if levels.len() < 2 {
            return Err(self.err(key, "needs at least two levels"));
        }
        if levels.windows(2).any(|w| w[0] >= w[1]) {
            return Err(self.err(key, "levels must be strictly increasing"));
        }
        Ok(())
    }

    /// Labels: at least one, each non-empty and listed once.
    fn labels(&self, key: &str, labels: &[String]) -> Result<()> {
        for (k, s) in labels.iter().enumerate() {
            if s.is_empty() {
                return Err(self.err(&format!("{key}[{k}]"), "is empty"));
            }
            if labels[..k].contains(s) {
                return Err(self.err(&format!("{key}[{k}]"), format!("'{s}' is listed twice")));
            }
        }
        if labels.is_empty() {
            return Err(self.err(key, "is empty"));
        }
        Ok(())
    }

    /// A table of overrides: dotted keys (`"scheme.renormalize" = false`) or nested tables
    /// (`scheme.renormalize = false`), flattened to dotted keys in the iteration order of
    /// `toml::Table`, which is sorted by key (the `preserve_order` feature of `toml` is off).
    fn overrides(&self, key: &str, t: &toml::Table) -> Result<Vec<(String, toml::Value)>> {
        fn walk(prefix: &str, t: &toml::Table, out: &mut Vec<(String, toml::Value)>) {
            for (k, v) in t {
                let path = if prefix.is_empty() {
                    k.clone()
                } else {
                    format!("{prefix}.{k}")
                };
                match v {
                    toml::Value::Table(inner) => walk(&path, inner, out),
                    other => out.push((path, other.clone())),
                }
            }
        }
        let mut out = Vec::new();
        walk("", t, &mut out);
        if let Some((k, _)) = out.iter().find(|(k, _)| k.split('.').any(str::is_empty)) {
            return Err(self.err(key, format!("override key '{k}' has an empty part")));
        }
        if let Some((k, _)) = out.iter().find(|(k, _)| k == "particles.per_side") {
            return Err(self.err(
                key,
                format!("'{k}' is set by the study's resolutions and cannot be overridden"),
            ));
        }
        Ok(out)
    }

    /// Per-level overrides: each key has one value per level of `resolutions`, and the
    /// `--quick` levels must be among them.
    fn per_level(
        &self,
        key: &str,
        t: &toml::Table,
        resolutions: &[usize],
        quick: &[usize],
    ) -> Result<Vec<(String, Vec<toml::Value>)>> {
        let mut out = Vec::new();
        for (k, v) in self.overrides(key, t)? {
            let values = match v {
                toml::Value::Array(a) => a,
                other => {
                    return Err(self.err(
                        &format!("{key}.{k}"),
                        format!(
                            "expected an array with one value per level, found {}",
                            other.type_str()
                        ),
                    ));
                }
            };
            if values.len() != resolutions.len() {
                return Err(self.err(
                    &format!("{key}.{k}"),
                    format!(
                        "{} values for the {} levels of `resolutions`",
                        values.len(),
                        resolutions.len()
                    ),
                ));
            }
            out.push((k, values));
        }
        if let Some(n) = quick.iter().find(|n| !resolutions.contains(n)) {
            return Err(self.err(
                key,
                format!(
                    "the quick level {n} is not among `resolutions`, so it has no per-level value"
                ),
            ));
        }
        Ok(out)
    }

    fn generator(&self, key: &str, g: GenerateTable) -> Result<Generator> {
        match g.kind {
            GeneratorKind::JitteredVoronoi => {
                if !(0.0..0.5).contains(&g.jitter) {
                    return Err(self.err(
                        &format!("{key}.jitter"),
                        format!("{} is outside [0, 0.5)", g.jitter),
                    ));
                }
                Ok(Generator::JitteredVoronoi {
                    jitter: g.jitter,
                    seed: g.seed,
                })
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::tests::{TINY, err};
    use super::*;

    #[test]
    fn serde_errors_name_the_dotted_key() {
        let e = err(&TINY.replace("name = \"plain\"", "name = \"plain\"\ncolour = 1"));
        assert!(
            e.contains(
                "bad.toml: key `variant[1].colour`: unknown field `colour`, expected one of \
                 `name`, `description`, `set`, `distributions`, `bands`"
            ),
            "{e}"
        );
        let e = err(&TINY.replace("lattice = [0.5, 1.2]", "lattice = [0.5, \"high\"]"));
        assert!(
            e.contains(
                "bad.toml: key `variant[0].bands.lattice[1]`: invalid type: string \"high\""
            ),
            "{e}"
        );
        for band in ["[0.5, 1.2, 3.0]", "[0.5]"] {
            let e = err(&TINY.replace("lattice = [0.5, 1.2]", &format!("lattice = {band}")));
            assert!(
                e.contains("bad.toml: key `variant[0].bands.lattice`: expected two numbers"),
                "{e}"
            );
        }
        let e = err(&TINY.replace("resolutions = [20, 40, 80]", "resolutions = [20, -40, 80]"));
        assert!(
            e.contains("bad.toml: key `resolutions[1]`: invalid value"),
            "{e}"
        );
        let e = err(&TINY.replace("resolutions = [20, 40, 80]", "resolutions = [0, 40, 80]"));
        assert!(
            e.contains("bad.toml: key `resolutions[0]`: 0 is not"),
            "{e}"
        );
        let e = err(&TINY.replace("seed = 5 }", "seed = -5 }"));
        assert!(
            e.contains("bad.toml: key `distribution.voronoi.generate.seed`: invalid value"),
            "{e}"
        );
        let e = err(&TINY.replace("[quick]\nresolutions = [20, 40]\n", ""));
        assert!(e.contains("bad.toml: missing field `quick`"), "{e}");
    }

    #[test]
    fn keywords_list_the_accepted_values() {
        let e = err(&TINY.replace("[quick]", "check = \"linf\"\n[quick]"));
        assert!(
            e.contains(
                "bad.toml: key `check`: unknown variant `linf`, expected one of `l2`, \
                 `spacetime`, `l1`"
            ),
            "{e}"
        );
        let e = err(&TINY.replace("kind = \"jittered-voronoi\"", "kind = \"sobol\""));
        assert!(
            e.contains(
                "bad.toml: key `distribution.voronoi.generate.kind`: unknown variant `sobol`, \
                 expected `jittered-voronoi`"
            ),
            "{e}"
        );
        for kind in [ErrorKind::Final, ErrorKind::SpaceTime, ErrorKind::L1] {
            let text = TINY.replace("[quick]", &format!("check = \"{}\"\n[quick]", kind.label()));
            assert_eq!(parse(&text, "tiny.toml").unwrap().check, kind);
        }
    }

    #[test]
    fn integers_are_read_as_numbers() {
        let text = TINY
            .replace("lattice = [0.5, 1.2]", "lattice = [0, 2]")
            .replace("jitter = 0.25, seed", "jitter = 0, seed");
        let s = parse(&text, "tiny.toml").unwrap();
        assert_eq!(s.variants[0].bands["lattice"], Band { lo: 0.0, hi: 2.0 });
        assert_eq!(
            s.distributions[2].generate,
            Some(Generator::JitteredVoronoi {
                jitter: 0.0,
                seed: 5
            })
        );
    }

    #[test]
    fn overrides_are_flattened_in_key_order() {
        let text = TINY.replace(
            "set = { \"scheme.renormalize\" = false }",
            "set = { time = { integrator = \"ssp-rk3\", cfl = 0.4 }, \"scheme.renormalize\" = false }",
        );
        let s = parse(&text, "tiny.toml").unwrap();
        let keys: Vec<&str> = s.variants[1].set.iter().map(|(k, _)| k.as_str()).collect();
        assert_eq!(keys, ["scheme.renormalize", "time.cfl", "time.integrator"]);
    }
}
