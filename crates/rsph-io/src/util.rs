//! Small helpers shared by the writers: number formatting, XML escaping, atomic file replacement.

use std::fmt::Write as _;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use crate::error::{IoError, Result};

/// Appends `x` to `out` as the shortest decimal text that parses back to exactly the same `f64`.
///
/// Plain notation is used for moderate magnitudes (`0.25`, `12`, `-3.5`), scientific notation
/// (`1.5e-7`, `6.02e23`) otherwise, so that tiny and huge values stay short. NaN is written `NaN`,
/// infinities `inf` and `-inf`.
pub(crate) fn push_f64(out: &mut String, x: f64) {
    let a = x.abs();
    // `write!` into a `String` cannot fail.
    if x == 0.0 || (1e-5..1e16).contains(&a) || !x.is_finite() {
        let _ = write!(out, "{x}");
    } else {
        let _ = write!(out, "{x:e}");
    }
}

/// Formats one `f64` with [`push_f64`].
pub(crate) fn fmt_f64(x: f64) -> String {
    let mut s = String::new();
    push_f64(&mut s, x);
    s
}

/// Escapes the five XML special characters for use inside an attribute value.
pub(crate) fn xml_escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            c => out.push(c),
        }
    }
    out
}

/// The temporary sibling used while `path` is being written: `name.tmp` in the same directory
/// (so that the final rename stays on one file system).
fn temporary_path(path: &Path) -> PathBuf {
    let mut name = path
        .file_name()
        .map(|n| n.to_os_string())
        .unwrap_or_default();
    name.push(".tmp");
    path.with_file_name(name)
}

/// Writes a file atomically: `fill` writes the content into a buffered temporary file next to
/// `path`, which is then flushed, synced to the storage device if `durable`, and renamed over
/// `path`. On error the temporary file is removed and `path` is left as it was.
///
/// Without `durable`, readers still never see a partial file, but a power failure shortly after
/// the call may lose the new content; syncing costs about as much as the write itself for large
/// files, so it is reserved for checkpoints and small index files.
pub(crate) fn write_atomically<F>(path: &Path, durable: bool, fill: F) -> Result<()>
where
    F: FnOnce(&mut BufWriter<File>) -> std::io::Result<()>,
{
    if path.file_name().is_none() {
        return Err(IoError::invalid(
            "output path",
            format!("`{}` does not name a file", path.display()),
        ));
    }
    let tmp = temporary_path(path);
    let result = (|| {
        let file = File::create(&tmp).map_err(|e| IoError::io(&tmp, "create", e))?;
        let mut writer = BufWriter::with_capacity(1 << 20, file);
        fill(&mut writer).map_err(|e| IoError::io(&tmp, "write", e))?;
        let file = writer
            .into_inner()
            .map_err(|e| IoError::io(&tmp, "write", e.into_error()))?;
        if durable {
            file.sync_all().map_err(|e| IoError::io(&tmp, "sync", e))?;
        }
        drop(file);
        std::fs::rename(&tmp, path)
            .map_err(|e| IoError::io(path, "rename the temporary file onto", e))
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

/// Writes `bytes` to `w` (used where a plain `Write` is wanted).
pub(crate) fn write_str(w: &mut impl Write, s: &str) -> std::io::Result<()> {
    w.write_all(s.as_bytes())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shortest_round_trip_formatting() {
        for &x in &[
            0.0,
            -0.0,
            0.1,
            1.0 / 3.0,
            12.0,
            -3.5,
            1e-7,
            6.02e23,
            f64::MIN_POSITIVE,
            5e-324,
            f64::MAX,
            1e16,
            9.999_999_999_999_998e15,
        ] {
            let s = fmt_f64(x);
            let back: f64 = s.parse().expect("parse back");
            assert_eq!(back.to_bits(), x.to_bits(), "{x} -> {s}");
        }
        assert_eq!(fmt_f64(12.0), "12");
        assert_eq!(fmt_f64(0.25), "0.25");
        assert_eq!(fmt_f64(1.5e-7), "1.5e-7");
        assert_eq!(fmt_f64(f64::NAN), "NaN");
        assert_eq!(fmt_f64(f64::NEG_INFINITY), "-inf");
    }

    #[test]
    fn escapes_xml() {
        assert_eq!(xml_escape(r#"a<b>&"c'"#), "a&lt;b&gt;&amp;&quot;c&apos;");
    }
}
