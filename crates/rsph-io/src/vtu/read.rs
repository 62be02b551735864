//! Reading `.vtu` (and `.vtp`) files through vtkio, with checks that name the array at fault.

use std::path::Path;

use base64::Engine as _;
use base64::engine::general_purpose::STANDARD as BASE64;

use crate::error::{IoError, Result, VtuProblem};

/// A point-data array read from a `.vtu` file, converted to `f64`.
#[derive(Clone, Debug, PartialEq)]
pub struct VtuArray {
    /// Array name.
    pub name: String,
    /// Components per point.
    pub components: usize,
    /// `points × components` values, point after point. Integers above 2^53 lose precision.
    pub values: Vec<f64>,
}

/// The points and point-data arrays of a `.vtu` file.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct VtuData {
    /// Point coordinates.
    pub points: Vec<[f64; 3]>,
    /// Point-data arrays in file order.
    pub arrays: Vec<VtuArray>,
}

impl VtuData {
    /// The array called `name`, if any.
    pub fn array(&self, name: &str) -> Option<&VtuArray> {
        self.arrays.iter().find(|a| a.name == name)
    }

    /// Number of points.
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// Whether there are no points.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }
}

/// Points and attributes of one piece, before merging.
struct RawPiece {
    points: vtkio::IOBuffer,
    attributes: Vec<vtkio::model::Attribute>,
}

/// Reads the points and the point-data arrays of a serial `.vtu` file (an unstructured grid; a
/// `.vtp` poly-data file is accepted too) as written by rsph, ParaView/VTK or meshio: ASCII,
/// inline or appended base64 binary, uncompressed or zlib/LZ4 compressed (not LZMA), `UInt32`
/// or `UInt64` headers. Cells are ignored. Several pieces are
/// concatenated; an array is kept only if every piece has it with the same component count.
///
/// # Errors
/// [`IoError::NotFound`] / [`IoError::Io`] if the file cannot be read; [`IoError::Vtu`] with
/// [`VtuProblem::Parse`] if it is not valid VTK XML, [`VtuProblem::NotUnstructured`] for another
/// data-set type, [`VtuProblem::ExternalPiece`] for a parallel file,
/// [`VtuProblem::Undecodable`], [`VtuProblem::LengthMismatch`] or
/// [`VtuProblem::UnsupportedType`] naming a bad array.
pub fn read_vtu(path: impl AsRef<Path>) -> Result<VtuData> {
    use vtkio::model::{DataSet, Piece};
    let path = path.as_ref();
    let mut bytes = std::fs::read(path).map_err(|e| IoError::io(path, "open", e))?;
    let parse_error = |message: String| IoError::vtu(path, VtuProblem::Parse { message });
    // vtkio leaves out point-data arrays it cannot decode, and does not check that binary
    // arrays are complete: a first pass over the XML records the declared arrays and checks.
    let (declared, patches) =
        declared_point_arrays(&bytes).map_err(|problem| IoError::vtu(path, problem))?;
    for (offset, text) in patches {
        bytes[offset..offset + text.len()].copy_from_slice(&text);
    }
    // The parser is third-party code fed with untrusted bytes: a panic inside it on a malformed
    // file is turned into an ordinary error.
    let parsed = std::panic::catch_unwind(|| vtkio::Vtk::parse_xml(bytes.as_slice()));
    let vtk = match parsed {
        Ok(Ok(vtk)) => vtk,
        Ok(Err(e)) => return Err(parse_error(e.to_string())),
        Err(_) => return Err(parse_error("malformed data (the parser gave up)".into())),
    };
    let pieces: Vec<RawPiece> = match vtk.data {
        DataSet::UnstructuredGrid { pieces, .. } => pieces
            .into_iter()
            .map(|p| match p {
                Piece::Inline(p) => Ok(RawPiece {
                    points: p.points,
                    attributes: p.data.point,
                }),
                _ => Err(IoError::vtu(path, VtuProblem::ExternalPiece)),
            })
            .collect::<Result<_>>()?,
        DataSet::PolyData { pieces, .. } => pieces
            .into_iter()
            .map(|p| match p {
                Piece::Inline(p) => Ok(RawPiece {
                    points: p.points,
                    attributes: p.data.point,
                }),
                _ => Err(IoError::vtu(path, VtuProblem::ExternalPiece)),
            })
            .collect::<Result<_>>()?,
        _ => return Err(IoError::vtu(path, VtuProblem::NotUnstructured)),
    };
    for (piece, names) in pieces.iter().zip(&declared) {
        for name in names {
            if !piece.attributes.iter().any(|a| a.name() == name) {
                return Err(IoError::vtu(
                    path,
                    VtuProblem::Undecodable {
                        array: name.clone(),
                    },
                ));
            }
        }
    }
    merge_pieces(path, pieces)
}

/// Number of base64 characters that encode `bytes` bytes (with padding).
fn base64_len(bytes: usize) -> Option<usize> {
    bytes.div_ceil(3).checked_mul(4)
}

/// The first `count` header integers of `size` bytes (little- or big-endian) of raw `bytes`.
fn raw_numbers(bytes: &[u8], count: usize, size: usize, big: bool) -> Option<Vec<u64>> {
    let raw = bytes.get(..count.checked_mul(size)?)?;
    Some(
        raw.chunks_exact(size)
            .map(|c| {
                let mut b = [0u8; 8];
                if big {
                    b[8 - size..].copy_from_slice(c);
                    u64::from_be_bytes(b)
                } else {
                    b[..size].copy_from_slice(c);
                    u64::from_le_bytes(b)
                }
            })
            .collect(),
    )
}

/// The largest ratio of a block's size to its compressed size that zlib (1032 for deflate) and
/// LZ4 (about 255) can reach, with a margin.
const MAX_RATIO: u64 = 1100;

/// Whether the header `[nb, nu, np, c_1 … c_nb]` of a compressed array announces a size its
/// compressed bytes can hold. vtkio allocates the `nu (nb − 1) + np` bytes before it
/// decompresses anything, so a damaged header must be refused before it gets there (a size of
/// terabytes aborts the process).
fn compressed_size_is_plausible(header: &[u64]) -> bool {
    let (nb, nu, np) = (header[0], header[1], header[2]);
    if nb == 0 {
        return nu == 0 && np == 0;
    }
    let Some(compressed) = header[3..].iter().try_fold(0u64, |a, &c| a.checked_add(c)) else {
        return false;
    };
    let size = nu.checked_mul(nb - 1).and_then(|s| s.checked_add(np));
    size.is_some_and(|size| {
        usize::try_from(size).is_ok()
            && size <= MAX_RATIO.saturating_mul(compressed.saturating_add(nb))
    })
}

/// Decodes the first `count` header integers at the start of base64 `text`.
fn header_numbers(text: &[u8], count: usize, size: usize) -> Option<Vec<u64>> {
    header_numbers_in(text, count, size, false)
}

/// [`header_numbers`] in either byte order.
fn header_numbers_in(text: &[u8], count: usize, size: usize, big: bool) -> Option<Vec<u64>> {
    use base64::engine::{GeneralPurpose, general_purpose::PAD};
    let lenient = GeneralPurpose::new(
        &base64::alphabet::STANDARD,
        PAD.with_decode_allow_trailing_bits(true),
    );
    let need = base64_len(count.checked_mul(size)?)?;
    let decoded = lenient.decode(text.get(..need)?).ok()?;
    raw_numbers(&decoded, count, size, big)
}

/// Whether the inline base64 `text` of a `format="binary"` array is long enough for the sizes
/// its own header announces (headers of `size` bytes, big-endian with `big`; compressed or
/// not), and for a compressed array whether the size it announces is plausible
/// ([`compressed_size_is_plausible`]).
fn binary_text_is_complete(text: &[u8], size: usize, compressed: bool, big: bool) -> bool {
    let Some(first) = header_numbers_in(text, 1, size, big) else {
        return false;
    };
    let Ok(first) = usize::try_from(first[0]) else {
        return false;
    };
    if !compressed {
        return size
            .checked_add(first)
            .and_then(base64_len)
            .is_some_and(|need| text.len() >= need);
    }
    let Some(count) = first.checked_add(3) else {
        return false;
    };
    let Some(header_chars) = count.checked_mul(size).and_then(base64_len) else {
        return false;
    };
    if text.len() < header_chars {
        return false;
    }
    let Some(header) = header_numbers_in(text, count, size, big) else {
        return false;
    };
    if !compressed_size_is_plausible(&header) {
        return false;
    }
    let total = header[3..]
        .iter()
        .try_fold(0usize, |acc, &c| acc.checked_add(usize::try_from(c).ok()?));
    total
        .and_then(base64_len)
        .and_then(|data_chars| data_chars.checked_add(header_chars))
        .is_some_and(|need| text.len() >= need)
}

/// For a compressed array whose header gives 0 as the size of its last block — the convention of
/// VTK for "the last block is full", which vtkio reads as "the last block is empty" — the
/// base64 text of the same header with the true size, of the same length; `None` otherwise.
fn full_last_block_header(text: &[u8], size: usize) -> Option<Vec<u8>> {
    let blocks = usize::try_from(header_numbers(text, 1, size)?[0]).ok()?;
    let count = blocks.checked_add(3)?;
    let mut header = header_numbers(text, count, size)?;
    if blocks == 0 || header[2] != 0 {
        return None;
    }
    let encode = |numbers: &[u64]| {
        let raw: Vec<u8> = numbers
            .iter()
            .flat_map(|v| v.to_le_bytes()[..size].to_vec())
            .collect();
        BASE64.encode(raw).into_bytes()
    };
    // Only a header encoded on its own (with padding), as VTK writes it, can be replaced in place.
    let original = encode(&header);
    if text.get(..original.len()) != Some(&original[..]) {
        return None;
    }
    header[2] = header[1];
    Some(encode(&header))
}

/// What the scan of a file found: the point-data array names of each `<Piece>`, and header
/// replacements (byte offset, new text) for compressed arrays with a full last block.
type Scan = (Vec<Vec<String>>, Vec<(usize, Vec<u8>)>);

/// A scan of the XML text before it is handed to vtkio: the names of the point-data arrays of
/// each `<Piece>`, a check that every inline binary array holds as many bytes as its header
/// announces (vtkio does not check this itself), and the header fixes of
/// [`full_last_block_header`].
fn declared_point_arrays(bytes: &[u8]) -> std::result::Result<Scan, VtuProblem> {
    use quick_xml::events::{BytesStart, Event};
    let parse = |message: String| VtuProblem::Parse { message };
    let attribute =
        |e: &BytesStart<'_>, key: &str| -> std::result::Result<Option<String>, VtuProblem> {
            e.try_get_attribute(key)
                .map_err(|err| parse(err.to_string()))?
                .map(|a| a.unescape_value().map(|v| v.into_owned()))
                .transpose()
                .map_err(|err| parse(err.to_string()))
        };
    let mut reader = quick_xml::Reader::from_reader(bytes);
    let mut pieces: Vec<Vec<String>> = Vec::new();
    let mut patches = Vec::new();
    let mut in_point_data = false;
    let mut header_size = 4;
    let mut compressed = false;
    let mut little_endian = true;
    // The binary inline array being read: its name and whether text was seen.
    let mut open_binary: Option<(String, bool)> = None;
    // The appended arrays (name, offset), and where the appended data starts (after its `_`)
    // with whether it is raw.
    let mut appended: Vec<(String, usize)> = Vec::new();
    let mut appended_data: Option<(usize, bool)> = None;
    // Element nesting depth, and the depth of the content of the open binary array (VTK puts
    // `<InformationKey>` elements with text of their own inside some arrays).
    let mut depth = 0usize;
    let mut binary_depth = 0usize;
    loop {
        let event = reader
            .read_event()
            .map_err(|e| parse(format!("{e} (at byte {})", reader.error_position())))?;
        let (element, is_start) = match &event {
            Event::Start(e) => {
                depth += 1;
                (e, true)
            }
            Event::Empty(e) => (e, false),
            Event::Text(t) => {
                if let Some((name, seen)) = open_binary.as_mut().filter(|_| depth == binary_depth) {
                    let text = t.as_ref().trim_ascii();
                    if !text.is_empty() {
                        *seen = true;
                        if !binary_text_is_complete(text, header_size, compressed, !little_endian) {
                            return Err(VtuProblem::Undecodable {
                                array: std::mem::take(name),
                            });
                        }
                        let fix = (little_endian && compressed)
                            .then(|| full_last_block_header(text, header_size))
                            .flatten();
                        // The text is borrowed from `bytes`: its offset follows from the address.
                        let offset = (text.as_ptr() as usize).checked_sub(bytes.as_ptr() as usize);
                        if let (Some(fix), Some(offset)) = (fix, offset) {
                            if bytes.get(offset..offset + text.len()) == Some(text) {
                                patches.push((offset, fix));
                            }
                        }
                    }
                }
                continue;
            }
            Event::End(e) => {
                depth = depth.saturating_sub(1);
                match e.local_name().as_ref() {
                    b"PointData" => in_point_data = false,
                    b"DataArray" => {
                        if let Some((name, false)) = open_binary.take() {
                            return Err(VtuProblem::Undecodable { array: name });
                        }
                    }
                    _ => {}
                }
                continue;
            }
            Event::Eof => break,
            _ => continue,
        };
        match element.local_name().as_ref() {
            b"VTKFile" => {
                header_size = match attribute(element, "header_type")?.as_deref() {
                    Some("UInt64") => 8,
                    _ => 4,
                };
                compressed = attribute(element, "compressor")?.is_some_and(|c| !c.is_empty());
                little_endian = attribute(element, "byte_order")?.as_deref() != Some("BigEndian");
            }
            b"Piece" => pieces.push(Vec::new()),
            b"AppendedData" => {
                let raw = attribute(element, "encoding")?.as_deref() == Some("raw");
                let after = usize::try_from(reader.buffer_position()).unwrap_or(usize::MAX);
                let start = bytes
                    .get(after..)
                    .and_then(|rest| rest.iter().position(|&b| b == b'_'))
                    .map(|k| after + k + 1);
                appended_data = start.map(|s| (s, raw));
                // What follows is data (raw bytes, maybe), not XML.
                break;
            }
            b"PointData" => in_point_data = is_start,
            b"DataArray" => {
                let name = attribute(element, "Name")?.unwrap_or_default();
                let format = attribute(element, "format")?;
                let binary = format.as_deref() == Some("binary");
                if format.as_deref() == Some("appended") {
                    let offset = attribute(element, "offset")?;
                    if let Some(offset) = offset.and_then(|o| o.trim().parse::<usize>().ok()) {
                        appended.push((name.clone(), offset));
                    }
                }
                if binary {
                    if !is_start {
                        return Err(VtuProblem::Undecodable { array: name });
                    }
                    open_binary = Some((name.clone(), false));
                    binary_depth = depth;
                }
                if in_point_data {
                    if let Some(piece) = pieces.last_mut() {
                        piece.push(name);
                    }
                }
            }
            _ => {}
        }
    }
    if compressed && let Some((start, raw)) = appended_data {
        for (name, offset) in appended {
            let at = start.saturating_add(offset);
            let data = bytes.get(at..).unwrap_or_default();
            let big = !little_endian;
            let fine = if raw {
                raw_numbers(data, 1, header_size, big)
                    .and_then(|n| usize::try_from(n[0]).ok()?.checked_add(3))
                    .and_then(|count| {
                        let header = raw_numbers(data, count, header_size, big)?;
                        let total = header[3..]
                            .iter()
                            .try_fold(0u64, |a, &c| a.checked_add(c))?;
                        let need = (count * header_size) as u64 + total;
                        Some(compressed_size_is_plausible(&header) && need <= data.len() as u64)
                    })
                    .unwrap_or(false)
            } else {
                binary_text_is_complete(data, header_size, true, big)
            };
            if !fine {
                return Err(VtuProblem::Undecodable { array: name });
            }
        }
    }
    Ok((pieces, patches))
}

/// Converts and concatenates the pieces of a file.
fn merge_pieces(path: &Path, pieces: Vec<RawPiece>) -> Result<VtuData> {
    use vtkio::model::Attribute;
    let mut out = VtuData::default();
    let mut per_piece: Vec<Vec<VtuArray>> = Vec::with_capacity(pieces.len());
    for piece in pieces {
        let coords = piece.points.cast_into::<f64>().ok_or_else(|| {
            IoError::vtu(
                path,
                VtuProblem::UnsupportedType {
                    array: "Points".into(),
                },
            )
        })?;
        if coords.len() % 3 != 0 {
            return Err(IoError::vtu(
                path,
                VtuProblem::LengthMismatch {
                    array: "Points".into(),
                    expected: coords.len() / 3 * 3 + 3,
                    found: coords.len(),
                },
            ));
        }
        let n = coords.len() / 3;
        out.points
            .extend(coords.chunks_exact(3).map(|c| [c[0], c[1], c[2]]));
        let mut arrays = Vec::new();
        for attribute in piece.attributes {
            let Attribute::DataArray(a) = attribute else {
                continue;
            };
            let components = a.num_comp();
            let values = a.data.cast_into::<f64>().ok_or_else(|| {
                IoError::vtu(
                    path,
                    VtuProblem::UnsupportedType {
                        array: a.name.clone(),
                    },
                )
            })?;
            let expected = n * components;
            if values.len() != expected {
                return Err(IoError::vtu(
                    path,
                    VtuProblem::LengthMismatch {
                        array: a.name,
                        expected,
                        found: values.len(),
                    },
                ));
            }
            arrays.push(VtuArray {
                name: a.name,
                components,
                values,
            });
        }
        per_piece.push(arrays);
    }
    let mut pieces = per_piece.into_iter();
    let Some(first) = pieces.next() else {
        return Ok(out);
    };
    out.arrays = first;
    for arrays in pieces {
        let mut kept = Vec::with_capacity(out.arrays.len());
        for mut a in std::mem::take(&mut out.arrays) {
            if let Some(b) = arrays
                .iter()
                .find(|b| b.name == a.name && b.components == a.components)
            {
                a.values.extend_from_slice(&b.values);
                kept.push(a);
            }
        }
        out.arrays = kept;
    }
    Ok(out)
}
