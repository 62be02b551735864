//! Parallel `.pvtu` files: the index of the pieces of one frame written by the ranks of a
//! distributed run (one `.vtu` each), read back as one data set.

use std::io::Write as _;
use std::path::Path;

use crate::error::{IoError, Result, VtuProblem};
use crate::util::write_atomically;
use crate::vtu::{PointData, VtuArray, VtuData, read_vtu};

/// Writes the `.pvtu` index of a frame made of the `.vtu` files `pieces` (paths relative to
/// the index's directory), each with the arrays of `data` (names, types, components: the
/// arrays of any one piece; the values are not read). ParaView and pyvista open it as one data
/// set; [`read_pvtu`] reads it back.
///
/// # Errors
/// [`IoError::InvalidInput`] for no piece or a piece name with a quote, `<`, `&` or a control
/// character; [`IoError::Io`] if the file cannot be written.
pub fn write_pvtu(path: impl AsRef<Path>, data: &PointData<'_>, pieces: &[String]) -> Result<()> {
    if pieces.is_empty() {
        return Err(IoError::invalid("parallel frame", "no piece"));
    }
    if let Some(p) = pieces
        .iter()
        .find(|p| p.is_empty() || p.chars().any(|c| c.is_control() || "\"<&".contains(c)))
    {
        return Err(IoError::invalid(
            "parallel frame",
            format!("piece name {p:?}"),
        ));
    }
    let mut xml = String::from(
        "<?xml version=\"1.0\"?>\n<VTKFile type=\"PUnstructuredGrid\" version=\"1.0\" \
         byte_order=\"LittleEndian\" header_type=\"UInt64\">\n  <PUnstructuredGrid \
         GhostLevel=\"0\">\n    <PPointData>\n",
    );
    for a in &data.arrays {
        xml.push_str(&format!(
            "      <PDataArray type=\"{}\" Name=\"{}\" NumberOfComponents=\"{}\"/>\n",
            a.values.vtk_type(),
            a.name,
            a.components
        ));
    }
    xml.push_str(
        "    </PPointData>\n    <PPoints>\n      <PDataArray type=\"Float64\" \
         NumberOfComponents=\"3\"/>\n    </PPoints>\n",
    );
    for p in pieces {
        xml.push_str(&format!("    <Piece Source=\"{p}\"/>\n"));
    }
    xml.push_str("  </PUnstructuredGrid>\n</VTKFile>\n");
    write_atomically(path.as_ref(), false, |w| w.write_all(xml.as_bytes()))
}

/// The piece files of a `.pvtu` index, in order (relative to its directory).
fn piece_sources(path: &Path) -> Result<Vec<String>> {
    use quick_xml::events::Event;
    let bytes = std::fs::read(path).map_err(|e| IoError::io(path, "open", e))?;
    let parse = |message: String| IoError::vtu(path, VtuProblem::Parse { message });
    let mut reader = quick_xml::Reader::from_reader(bytes.as_slice());
    let mut sources = Vec::new();
    loop {
        let event = reader
            .read_event()
            .map_err(|e| parse(format!("{e} (at byte {})", reader.error_position())))?;
        let element = match &event {
            Event::Start(e) | Event::Empty(e) => e,
            Event::Eof => break,
            _ => continue,
        };
        if element.local_name().as_ref() != b"Piece" {
            continue;
        }
        let source = element
            .try_get_attribute("Source")
            .map_err(|e| parse(e.to_string()))?
            .ok_or_else(|| parse("a <Piece> without `Source`".into()))?
            .unescape_value()
            .map_err(|e| parse(e.to_string()))?
            .into_owned();
        sources.push(source);
    }
    if sources.is_empty() {
        return Err(parse("no <Piece Source=...> element".into()));
    }
    Ok(sources)
}

/// Reads a `.pvtu` index and its pieces (serial `.vtu` files, [`read_vtu`]) as one data set:
/// the points of the pieces in order, and the arrays every piece has (same name and component
/// count), concatenated.
///
/// # Errors
/// As [`read_vtu`] for the index and each piece (the error names the file); a piece that
/// refers to pieces again is refused.
pub fn read_pvtu(path: impl AsRef<Path>) -> Result<VtuData> {
    let path = path.as_ref();
    let dir = path.parent().unwrap_or(Path::new(""));
    let mut out: Option<VtuData> = None;
    for source in piece_sources(path)? {
        let piece = read_vtu(dir.join(&source))?;
        out = Some(match out {
            None => piece,
            Some(mut all) => {
                all.arrays.retain(|a| {
                    piece
                        .array(&a.name)
                        .is_some_and(|b| b.components == a.components)
                });
                for a in &mut all.arrays {
                    let b: &VtuArray = piece.array(&a.name).expect("kept");
                    a.values.extend_from_slice(&b.values);
                }
                all.points.extend_from_slice(&piece.points);
                all
            }
        });
    }
    Ok(out.expect("at least one piece"))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vtu::{Encoding, PointArray, write_vtu};

    /// Two pieces and their index read back as the concatenation of the pieces; an array only
    /// one piece has is left out.
    #[test]
    fn an_index_reads_back_as_its_pieces_in_order() {
        let dir = std::env::temp_dir().join(format!("rsph-pvtu-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let (pa, pb) = ([[0.0, 1.0, 2.0], [3.0, 4.0, 5.0]], [[6.0, 7.0, 8.0]]);
        let (ua, ub) = ([0.5, -1.5], [2.5]);
        let (ia, ib) = ([3u32, 1], [2u32]);
        let a = PointData::new(&pa)
            .with(PointArray::scalar("u", &ua))
            .with(PointArray::ids("id", &ia))
            .with(PointArray::scalar("only_a", &ua));
        let b = PointData::new(&pb)
            .with(PointArray::scalar("u", &ub))
            .with(PointArray::ids("id", &ib));
        write_vtu(dir.join("f_p0.vtu"), &a, Encoding::Binary).unwrap();
        write_vtu(dir.join("f_p1.vtu"), &b, Encoding::Zlib).unwrap();
        let pieces = ["f_p0.vtu".to_owned(), "f_p1.vtu".to_owned()];
        write_pvtu(dir.join("f.pvtu"), &b, &pieces).unwrap();
        let text = std::fs::read_to_string(dir.join("f.pvtu")).unwrap();
        assert!(
            text.contains("<PDataArray type=\"UInt32\" Name=\"id\" NumberOfComponents=\"1\"/>")
        );
        assert!(text.contains("<Piece Source=\"f_p1.vtu\"/>"));
        let all = read_pvtu(dir.join("f.pvtu")).unwrap();
        assert_eq!(all.points, vec![pa[0], pa[1], pb[0]]);
        assert_eq!(all.array("u").unwrap().values, vec![0.5, -1.5, 2.5]);
        assert_eq!(all.array("id").unwrap().values, vec![3.0, 1.0, 2.0]);
        assert!(all.array("only_a").is_none());
        // A missing piece is an error naming it.
        std::fs::remove_file(dir.join("f_p1.vtu")).unwrap();
        let e = read_pvtu(dir.join("f.pvtu")).unwrap_err().to_string();
        assert!(e.contains("f_p1.vtu"), "{e}");
        assert!(write_pvtu(dir.join("g.pvtu"), &b, &[]).is_err());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
