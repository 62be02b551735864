//! ParaView collection (`.pvd`) files: a list of (time, file) pairs that makes ParaView and
//! pyvista open a whole output series at once.

use std::path::{Path, PathBuf};

use crate::error::{IoError, Result};
use crate::util::{fmt_f64, write_atomically, write_str, xml_escape};

/// One entry of a collection.
#[derive(Clone, Debug, PartialEq)]
pub struct PvdEntry {
    /// Simulated time of the frame.
    pub time: f64,
    /// File name of the frame, relative to the directory of the `.pvd` file, with `/` separators.
    pub file: String,
}

/// Writes a `.pvd` collection, rewriting it completely (atomically) after every added frame, so
/// that a run that stops at any point still leaves a valid collection of the frames written so
/// far.
///
/// ```
/// let dir = std::env::temp_dir().join(format!("rsph-io-pvd-doc-{}", std::process::id()));
/// std::fs::create_dir_all(&dir)?;
/// let mut pvd = rsph_io::PvdWriter::create(dir.join("run.pvd"))?;
/// pvd.add(0.0, "frame_000000.vtu")?;
/// pvd.add(0.5, "frame_000001.vtu")?;
/// let text = std::fs::read_to_string(dir.join("run.pvd"))?;
/// assert!(text.contains(r#"timestep="0.5""#));
/// # std::fs::remove_dir_all(&dir)?;
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
#[derive(Clone, Debug)]
pub struct PvdWriter {
    path: PathBuf,
    entries: Vec<PvdEntry>,
}

impl PvdWriter {
    /// Starts a new, empty collection at `path` (an existing file is replaced) and writes it.
    ///
    /// # Errors
    /// [`IoError::Io`] if the file cannot be written.
    pub fn create(path: impl AsRef<Path>) -> Result<Self> {
        let writer = PvdWriter {
            path: path.as_ref().to_path_buf(),
            entries: Vec::new(),
        };
        writer.write()?;
        Ok(writer)
    }

    /// Starts a collection at `path` that already lists `entries` (e.g. the frames written before
    /// a restart), and writes it.
    ///
    /// # Errors
    /// [`IoError::InvalidInput`] for a non-finite time or an empty file name; [`IoError::Io`] if
    /// the file cannot be written.
    pub fn with_entries(path: impl AsRef<Path>, entries: Vec<PvdEntry>) -> Result<Self> {
        for e in &entries {
            check_entry(e.time, &e.file)?;
        }
        let writer = PvdWriter {
            path: path.as_ref().to_path_buf(),
            entries,
        };
        writer.write()?;
        Ok(writer)
    }

    /// Adds a frame at `time` stored in `file` (relative to the `.pvd` file's directory) and
    /// rewrites the collection. Backslashes of Windows paths are turned into `/`.
    ///
    /// # Errors
    /// [`IoError::InvalidInput`] for a non-finite time, an empty or non-UTF-8 file name
    /// (nothing is added); [`IoError::Io`] if the file cannot be written (the entry stays added
    /// and is written by the next successful call).
    pub fn add(&mut self, time: f64, file: impl AsRef<Path>) -> Result<()> {
        let file = file.as_ref();
        let name = file
            .to_str()
            .ok_or_else(|| {
                IoError::invalid(
                    "collection entry",
                    format!("file name `{}` is not UTF-8", file.display()),
                )
            })?
            .replace('\\', "/");
        check_entry(time, &name)?;
        self.entries.push(PvdEntry { time, file: name });
        self.write()
    }

    /// The entries written so far, in the order they were added.
    pub fn entries(&self) -> &[PvdEntry] {
        &self.entries
    }

    /// Path of the `.pvd` file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The XML text of the collection.
    pub fn to_xml(&self) -> String {
        let mut s = String::from(
            "<?xml version=\"1.0\"?>\n\
             <VTKFile type=\"Collection\" version=\"0.1\" byte_order=\"LittleEndian\">\n  \
             <Collection>\n",
        );
        for e in &self.entries {
            s.push_str(&format!(
                "    <DataSet timestep=\"{}\" group=\"\" part=\"0\" file=\"{}\"/>\n",
                fmt_f64(e.time),
                xml_escape(&e.file)
            ));
        }
        s.push_str("  </Collection>\n</VTKFile>\n");
        s
    }

    fn write(&self) -> Result<()> {
        let xml = self.to_xml();
        write_atomically(&self.path, true, |w| write_str(w, &xml))
    }
}

/// Reads the entries of a `.pvd` collection (as written by [`PvdWriter`], ParaView or pyvista):
/// the `timestep` and `file` attributes of every `<DataSet>`, in file order.
///
/// ```
/// let dir = std::env::temp_dir().join(format!("rsph-io-pvd-read-{}", std::process::id()));
/// std::fs::create_dir_all(&dir)?;
/// let mut pvd = rsph_io::PvdWriter::create(dir.join("run.pvd"))?;
/// pvd.add(0.25, "frame_00001.vtu")?;
/// let entries = rsph_io::read_pvd(dir.join("run.pvd"))?;
/// assert_eq!(entries, pvd.entries());
/// # std::fs::remove_dir_all(&dir)?;
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
///
/// # Errors
/// [`IoError::NotFound`] / [`IoError::Io`] if the file cannot be read; [`IoError::InvalidInput`]
/// naming the file for XML that cannot be parsed, a `<DataSet>` without `timestep` or `file`,
/// or a time that is not a finite number.
pub fn read_pvd(path: impl AsRef<Path>) -> Result<Vec<PvdEntry>> {
    use quick_xml::events::Event;
    let path = path.as_ref();
    let bytes = std::fs::read(path).map_err(|e| IoError::io(path, "open", e))?;
    let bad = |reason: String| IoError::invalid(format!("collection {}", path.display()), reason);
    let mut reader = quick_xml::Reader::from_reader(bytes.as_slice());
    let mut entries = Vec::new();
    loop {
        let event = reader
            .read_event()
            .map_err(|e| bad(format!("{e} (at byte {})", reader.error_position())))?;
        let element = match &event {
            Event::Start(e) | Event::Empty(e) => e,
            Event::Eof => break,
            _ => continue,
        };
        if element.local_name().as_ref() != b"DataSet" {
            continue;
        }
        let attribute = |key: &str| -> Result<String> {
            element
                .try_get_attribute(key)
                .map_err(|e| bad(e.to_string()))?
                .ok_or_else(|| bad(format!("a <DataSet> without `{key}`")))?
                .unescape_value()
                .map(|v| v.into_owned())
                .map_err(|e| bad(e.to_string()))
        };
        let text = attribute("timestep")?;
        let time: f64 = text
            .trim()
            .parse()
            .ok()
            .filter(|t: &f64| t.is_finite())
            .ok_or_else(|| bad(format!("timestep `{text}` is not a finite number")))?;
        entries.push(PvdEntry {
            time,
            file: attribute("file")?,
        });
    }
    Ok(entries)
}

fn check_entry(time: f64, file: &str) -> Result<()> {
    if !time.is_finite() {
        return Err(IoError::invalid(
            "collection entry",
            format!("time {time} is not finite"),
        ));
    }
    if file.is_empty() {
        return Err(IoError::invalid("collection entry", "empty file name"));
    }
    if file.chars().any(char::is_control) {
        return Err(IoError::invalid(
            "collection entry",
            format!("file name {file:?} contains control characters"),
        ));
    }
    Ok(())
}
