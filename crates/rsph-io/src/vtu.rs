//! VTK XML unstructured-grid (`.vtu`) output and input.
//!
//! A frame is a cloud of points, each carried by one `VTK_VERTEX` cell, with any number of named
//! point-data arrays. Files are written by a streaming writer of this crate (inline data arrays,
//! `UInt64` block headers, little-endian) and read with `vtkio`.

use std::io::Write;
use std::path::Path;

use base64::Engine as _;
use base64::engine::general_purpose::STANDARD as BASE64;
use rayon::prelude::*;

use crate::error::{IoError, Result, VtuProblem};
use crate::util::{push_f64, write_atomically, write_str, xml_escape};

/// Values of one point-data array, borrowed from the caller.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ArrayValues<'a> {
    /// Floating-point values, written as `Float64`.
    F64(&'a [f64]),
    /// Unsigned 32-bit integers (e.g. particle ids), written as `UInt32`.
    U32(&'a [u32]),
    /// Signed 64-bit integers, written as `Int64`.
    I64(&'a [i64]),
}

impl ArrayValues<'_> {
    /// Number of stored values (points × components).
    pub fn len(&self) -> usize {
        match self {
            ArrayValues::F64(v) => v.len(),
            ArrayValues::U32(v) => v.len(),
            ArrayValues::I64(v) => v.len(),
        }
    }

    /// Whether there are no values.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The VTK XML type name.
    fn vtk_type(&self) -> &'static str {
        match self {
            ArrayValues::F64(_) => "Float64",
            ArrayValues::U32(_) => "UInt32",
            ArrayValues::I64(_) => "Int64",
        }
    }

    /// Size of one value in bytes.
    fn value_size(&self) -> usize {
        match self {
            ArrayValues::F64(_) | ArrayValues::I64(_) => 8,
            ArrayValues::U32(_) => 4,
        }
    }

    /// Appends the little-endian bytes of values `range` to `out`.
    fn extend_le_bytes(&self, range: std::ops::Range<usize>, out: &mut Vec<u8>) {
        match self {
            ArrayValues::F64(v) => put_le(out, &v[range], |x| x.to_le_bytes()),
            ArrayValues::U32(v) => put_le(out, &v[range], |x| x.to_le_bytes()),
            ArrayValues::I64(v) => put_le(out, &v[range], |x| x.to_le_bytes()),
        }
    }

    /// Appends value `i` as text to `out` (shortest exact form for floats).
    fn push_text(&self, i: usize, out: &mut String) {
        use std::fmt::Write as _;
        match self {
            ArrayValues::F64(v) => push_f64(out, v[i]),
            ArrayValues::U32(v) => {
                let _ = write!(out, "{}", v[i]);
            }
            ArrayValues::I64(v) => {
                let _ = write!(out, "{}", v[i]);
            }
        }
    }
}

/// Appends the `N`-byte little-endian encodings of `values` to `out`.
fn put_le<I, const N: usize>(out: &mut Vec<u8>, values: I, encode: impl Fn(I::Item) -> [u8; N])
where
    I: IntoIterator,
    I::IntoIter: ExactSizeIterator,
{
    let values = values.into_iter();
    let start = out.len();
    out.resize(start + values.len() * N, 0);
    for (dst, x) in out[start..].chunks_exact_mut(N).zip(values) {
        dst.copy_from_slice(&encode(x));
    }
}

impl<'a> From<&'a [f64]> for ArrayValues<'a> {
    fn from(v: &'a [f64]) -> Self {
        ArrayValues::F64(v)
    }
}

impl<'a> From<&'a [u32]> for ArrayValues<'a> {
    fn from(v: &'a [u32]) -> Self {
        ArrayValues::U32(v)
    }
}

impl<'a> From<&'a [i64]> for ArrayValues<'a> {
    fn from(v: &'a [i64]) -> Self {
        ArrayValues::I64(v)
    }
}

impl<'a> From<&'a Vec<f64>> for ArrayValues<'a> {
    fn from(v: &'a Vec<f64>) -> Self {
        ArrayValues::F64(v)
    }
}

impl<'a> From<&'a Vec<u32>> for ArrayValues<'a> {
    fn from(v: &'a Vec<u32>) -> Self {
        ArrayValues::U32(v)
    }
}

impl<'a> From<&'a Vec<i64>> for ArrayValues<'a> {
    fn from(v: &'a Vec<i64>) -> Self {
        ArrayValues::I64(v)
    }
}

/// One named point-data array: `components` values per point, stored point after point
/// (`values[i * components + c]` is component `c` of point `i`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PointArray<'a> {
    /// Array name as it appears in ParaView (non-empty, unique within a frame).
    pub name: &'a str,
    /// Number of components per point (1 for a scalar, 3 for a vector; any n ≥ 1 is allowed).
    pub components: usize,
    /// The values, `points × components` of them.
    pub values: ArrayValues<'a>,
}

impl<'a> PointArray<'a> {
    /// An array with `components` values per point.
    pub fn new(name: &'a str, components: usize, values: impl Into<ArrayValues<'a>>) -> Self {
        PointArray {
            name,
            components,
            values: values.into(),
        }
    }

    /// A scalar array: one value per point.
    pub fn scalar(name: &'a str, values: &'a [f64]) -> Self {
        Self::new(name, 1, values)
    }

    /// A 3-component vector array (pad lower-dimensional vectors with zeros).
    pub fn vector(name: &'a str, values: &'a [[f64; 3]]) -> Self {
        Self::new(name, 3, values.as_flattened())
    }

    /// An integer id per point.
    pub fn ids(name: &'a str, values: &'a [u32]) -> Self {
        Self::new(name, 1, values)
    }
}

/// A frame to write: points (always three coordinates, zero-padded in 1-D and 2-D) plus named
/// point-data arrays.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PointData<'a> {
    /// Point coordinates.
    pub points: &'a [[f64; 3]],
    /// Point-data arrays, each with `points.len() × components` values.
    pub arrays: Vec<PointArray<'a>>,
}

impl<'a> PointData<'a> {
    /// A frame with the given points and no arrays yet.
    pub fn new(points: &'a [[f64; 3]]) -> Self {
        PointData {
            points,
            arrays: Vec::new(),
        }
    }

    /// Adds an array (builder style).
    pub fn with(mut self, array: PointArray<'a>) -> Self {
        self.arrays.push(array);
        self
    }

    /// Adds an array.
    pub fn push(&mut self, array: PointArray<'a>) {
        self.arrays.push(array);
    }

    /// Number of points.
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// Whether the frame has no points.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// Checks the frame: every array has a non-empty, unique name without control characters,
    /// at least one component and exactly `points × components` values.
    ///
    /// # Errors
    /// [`IoError::InvalidInput`] naming the first offending array.
    pub fn validate(&self) -> Result<()> {
        let n = self.points.len();
        for (k, a) in self.arrays.iter().enumerate() {
            let what = || format!("array `{}`", a.name);
            if a.name.is_empty() {
                return Err(IoError::invalid(format!("array #{k}"), "the name is empty"));
            }
            if a.name.chars().any(char::is_control) {
                return Err(IoError::invalid(
                    what(),
                    "the name contains control characters",
                ));
            }
            if self.arrays[..k].iter().any(|b| b.name == a.name) {
                return Err(IoError::invalid(what(), "the name is used twice"));
            }
            if a.components == 0 {
                return Err(IoError::invalid(what(), "zero components"));
            }
            let expected = n
                .checked_mul(a.components)
                .ok_or_else(|| IoError::invalid(what(), "points × components overflows"))?;
            if a.values.len() != expected {
                return Err(IoError::invalid(
                    what(),
                    format!(
                        "{} values for {n} points × {} components (expected {expected})",
                        a.values.len(),
                        a.components
                    ),
                ));
            }
        }
        Ok(())
    }
}

/// How the data arrays of a `.vtu` file are encoded.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum Encoding {
    /// Base64-encoded raw little-endian values (the VTK "binary" format). Fast and exact.
    #[default]
    Binary,
    /// Like `Binary`, but each array is zlib-compressed in 32 KiB blocks (level 1, the fastest;
    /// level 6 gains under 2 % on simulation data at twice the cost) before encoding, the
    /// blocks in parallel. Smaller, slower to write, exact. A frame without points is written
    /// uncompressed.
    Zlib,
    /// Decimal text, one point per line; every `f64` is written in its shortest form that reads
    /// back to the same value. Large and slow; meant for small files and inspection.
    Ascii,
}

/// Uncompressed size of one zlib block.
const ZLIB_BLOCK: usize = 32 * 1024;
/// zlib compression level of [`Encoding::Zlib`].
const ZLIB_LEVEL: u32 = 1;
/// Raw bytes encoded at a time by the streaming base64 encoder (a multiple of 3).
const B64_CHUNK: usize = 3 * 64 * 1024;

/// Streams bytes into base64 text, in chunks, without holding the whole array in memory.
struct Base64Stream<'w, W: Write> {
    out: &'w mut W,
    pending: Vec<u8>,
    text: Vec<u8>,
}

impl<'w, W: Write> Base64Stream<'w, W> {
    fn new(out: &'w mut W) -> Self {
        Base64Stream {
            out,
            pending: Vec::with_capacity(B64_CHUNK + 64),
            text: vec![0; B64_CHUNK / 3 * 4 + 8],
        }
    }

    /// Encodes every complete 3-byte group held in `pending`.
    fn drain(&mut self, all: bool) -> std::io::Result<()> {
        let take = if all {
            self.pending.len()
        } else {
            self.pending.len() / 3 * 3
        };
        if take == 0 {
            return Ok(());
        }
        let need = take.div_ceil(3) * 4;
        if self.text.len() < need {
            self.text.resize(need, 0);
        }
        let written = BASE64
            .encode_slice(&self.pending[..take], &mut self.text)
            .map_err(std::io::Error::other)?;
        self.out.write_all(&self.text[..written])?;
        self.pending.drain(..take);
        Ok(())
    }

    /// Gives access to the raw-byte buffer; call [`Self::flush_if_full`] afterwards.
    fn buffer(&mut self) -> &mut Vec<u8> {
        &mut self.pending
    }

    fn flush_if_full(&mut self) -> std::io::Result<()> {
        if self.pending.len() >= B64_CHUNK {
            self.drain(false)?;
        }
        Ok(())
    }

    fn write_bytes(&mut self, bytes: &[u8]) -> std::io::Result<()> {
        for chunk in bytes.chunks(B64_CHUNK) {
            self.pending.extend_from_slice(chunk);
            self.flush_if_full()?;
        }
        Ok(())
    }

    /// Encodes what is left, with padding.
    fn finish(mut self) -> std::io::Result<()> {
        self.drain(true)
    }
}

/// The arrays of the `<Cells>` element: connectivity `0..n`, offsets `1..=n`, types all 1.
#[derive(Clone, Copy)]
enum Generated {
    Connectivity(usize),
    Offsets(usize),
    Types(usize),
}

/// Everything the writer writes as a `DataArray`: caller arrays, points, generated cell arrays.
#[derive(Clone, Copy)]
enum Source<'a> {
    Given(ArrayValues<'a>),
    Cells(Generated),
}

impl Source<'_> {
    fn len(&self) -> usize {
        match self {
            Source::Given(v) => v.len(),
            Source::Cells(
                Generated::Connectivity(n) | Generated::Offsets(n) | Generated::Types(n),
            ) => *n,
        }
    }

    fn vtk_type(&self) -> &'static str {
        match self {
            Source::Given(v) => v.vtk_type(),
            Source::Cells(Generated::Types(_)) => "UInt8",
            Source::Cells(_) => "Int64",
        }
    }

    fn value_size(&self) -> usize {
        match self {
            Source::Given(v) => v.value_size(),
            Source::Cells(Generated::Types(_)) => 1,
            Source::Cells(_) => 8,
        }
    }

    fn extend_le_bytes(&self, range: std::ops::Range<usize>, out: &mut Vec<u8>) {
        match self {
            Source::Given(v) => v.extend_le_bytes(range, out),
            Source::Cells(Generated::Connectivity(_)) => {
                put_le(out, range, |i| (i as i64).to_le_bytes())
            }
            Source::Cells(Generated::Offsets(_)) => {
                put_le(out, range, |i| (i as i64 + 1).to_le_bytes())
            }
            Source::Cells(Generated::Types(_)) => out.resize(out.len() + range.len(), 1u8),
        }
    }

    fn push_text(&self, i: usize, out: &mut String) {
        use std::fmt::Write as _;
        match self {
            Source::Given(v) => v.push_text(i, out),
            Source::Cells(Generated::Connectivity(_)) => {
                let _ = write!(out, "{i}");
            }
            Source::Cells(Generated::Offsets(_)) => {
                let _ = write!(out, "{}", i + 1);
            }
            Source::Cells(Generated::Types(_)) => out.push('1'),
        }
    }

    /// All values as little-endian bytes.
    fn to_le_bytes(self) -> Vec<u8> {
        let n = self.len();
        let mut out = Vec::with_capacity(n * self.value_size());
        self.extend_le_bytes(0..n, &mut out);
        out
    }
}

/// Writes one `<DataArray>` element.
fn write_data_array<W: Write>(
    w: &mut W,
    indent: &str,
    name: &str,
    components: usize,
    source: Source<'_>,
    encoding: Encoding,
) -> std::io::Result<()> {
    let format = match encoding {
        Encoding::Ascii => "ascii",
        Encoding::Binary | Encoding::Zlib => "binary",
    };
    let comps = if components == 1 {
        String::new()
    } else {
        format!(" NumberOfComponents=\"{components}\"")
    };
    write_str(
        w,
        &format!(
            "{indent}<DataArray type=\"{}\" Name=\"{}\"{comps} format=\"{format}\">",
            source.vtk_type(),
            xml_escape(name)
        ),
    )?;
    match encoding {
        Encoding::Binary => write_binary(w, source)?,
        Encoding::Zlib => write_zlib(w, source)?,
        Encoding::Ascii => {
            write_ascii(w, indent, components, source)?;
            write_str(w, indent)?;
        }
    }
    write_str(w, "</DataArray>\n")
}

/// Header (number of bytes, `UInt64`) and values, base64-encoded as one stream.
fn write_binary<W: Write>(w: &mut W, source: Source<'_>) -> std::io::Result<()> {
    let n = source.len();
    let bytes = (n * source.value_size()) as u64;
    let mut stream = Base64Stream::new(w);
    stream.write_bytes(&bytes.to_le_bytes())?;
    let per_chunk = (B64_CHUNK / source.value_size()).max(1);
    let mut start = 0;
    while start < n {
        let end = (start + per_chunk).min(n);
        source.extend_le_bytes(start..end, stream.buffer());
        stream.flush_if_full()?;
        start = end;
    }
    stream.finish()
}

/// zlib blocks: header `[blocks, block size, last block size, compressed sizes...]` (`UInt64`)
/// base64-encoded on its own, followed by the base64 of the concatenated compressed blocks.
fn write_zlib<W: Write>(w: &mut W, source: Source<'_>) -> std::io::Result<()> {
    use flate2::{Compression, write::ZlibEncoder};
    let bytes = source.to_le_bytes();
    let blocks: Vec<Vec<u8>> = bytes
        .par_chunks(ZLIB_BLOCK)
        .map(|block| {
            let mut enc = ZlibEncoder::new(
                Vec::with_capacity(block.len() / 2 + 64),
                Compression::new(ZLIB_LEVEL),
            );
            enc.write_all(block)?;
            enc.finish()
        })
        .collect::<std::io::Result<_>>()?;
    // The last block holds the remainder, or a full block when the size is an exact multiple.
    let last = bytes.len() - ZLIB_BLOCK * blocks.len().saturating_sub(1);
    let mut header = Vec::with_capacity(8 * (3 + blocks.len()));
    for v in [blocks.len(), ZLIB_BLOCK, last]
        .into_iter()
        .chain(blocks.iter().map(Vec::len))
    {
        header.extend_from_slice(&(v as u64).to_le_bytes());
    }
    w.write_all(BASE64.encode(&header).as_bytes())?;
    let mut stream = Base64Stream::new(w);
    for block in &blocks {
        stream.write_bytes(block)?;
    }
    stream.finish()
}

/// Decimal values, one tuple per line.
fn write_ascii<W: Write>(
    w: &mut W,
    indent: &str,
    components: usize,
    source: Source<'_>,
) -> std::io::Result<()> {
    let n = source.len();
    let mut line = String::new();
    let mut buf = String::with_capacity(1 << 16);
    buf.push('\n');
    for i in 0..n {
        if i % components == 0 {
            line.clear();
            line.push_str(indent);
            line.push_str("  ");
        } else {
            line.push(' ');
        }
        source.push_text(i, &mut line);
        if i % components == components - 1 {
            buf.push_str(&line);
            buf.push('\n');
            if buf.len() >= 1 << 16 {
                w.write_all(buf.as_bytes())?;
                buf.clear();
            }
        }
    }
    w.write_all(buf.as_bytes())
}

/// Writes `data` as one `.vtu` file (a VTK XML unstructured grid) at `path`.
///
/// Each point becomes one `VTK_VERTEX` cell; every array of `data` becomes a point-data array of
/// the same name, type and component count (`Float64`, `UInt32` or `Int64`). The points are a
/// 3-component `Float64` array. The file is written to `path.tmp` and renamed onto `path`, so a
/// reader never sees a half-written file (it is not synced to the device: frames are cheap to
/// lose, and syncing would double the write time). ParaView, pyvista, meshio and vtkio read all three
/// encodings.
///
/// # Errors
/// [`IoError::InvalidInput`] if the frame fails [`PointData::validate`] (nothing is written);
/// [`IoError::Io`] if the file cannot be created or written.
pub fn write_vtu(path: impl AsRef<Path>, data: &PointData<'_>, encoding: Encoding) -> Result<()> {
    let path = path.as_ref();
    data.validate()?;
    let n = data.len();
    // An empty zlib array would need zero blocks, which some readers reject.
    let encoding = if encoding == Encoding::Zlib && n == 0 {
        Encoding::Binary
    } else {
        encoding
    };
    write_atomically(path, false, |w| {
        let compressor = if encoding == Encoding::Zlib {
            " compressor=\"vtkZLibDataCompressor\""
        } else {
            ""
        };
        write_str(
            w,
            &format!(
                "<?xml version=\"1.0\"?>\n\
                 <VTKFile type=\"UnstructuredGrid\" version=\"1.0\" byte_order=\"LittleEndian\" \
                 header_type=\"UInt64\"{compressor}>\n  <UnstructuredGrid>\n    \
                 <Piece NumberOfPoints=\"{n}\" NumberOfCells=\"{n}\">\n      <PointData>\n"
            ),
        )?;
        let ind = "        ";
        for a in &data.arrays {
            write_data_array(
                w,
                ind,
                a.name,
                a.components,
                Source::Given(a.values),
                encoding,
            )?;
        }
        write_str(w, "      </PointData>\n      <Points>\n")?;
        let points = ArrayValues::F64(data.points.as_flattened());
        write_data_array(w, ind, "Points", 3, Source::Given(points), encoding)?;
        write_str(w, "      </Points>\n      <Cells>\n")?;
        for (name, generated) in [
            ("connectivity", Generated::Connectivity(n)),
            ("offsets", Generated::Offsets(n)),
            ("types", Generated::Types(n)),
        ] {
            write_data_array(w, ind, name, 1, Source::Cells(generated), encoding)?;
        }
        write_str(
            w,
            "      </Cells>\n    </Piece>\n  </UnstructuredGrid>\n</VTKFile>\n",
        )
    })
}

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

/// Decodes the first `count` header integers at the start of base64 `text`.
fn header_numbers(text: &[u8], count: usize, size: usize) -> Option<Vec<u64>> {
    use base64::engine::{GeneralPurpose, general_purpose::PAD};
    let lenient = GeneralPurpose::new(
        &base64::alphabet::STANDARD,
        PAD.with_decode_allow_trailing_bits(true),
    );
    let need = base64_len(count.checked_mul(size)?)?;
    let decoded = lenient.decode(text.get(..need)?).ok()?;
    let numbers = decoded
        .chunks_exact(size)
        .take(count)
        .map(|c| {
            let mut b = [0u8; 8];
            b[..size].copy_from_slice(c);
            u64::from_le_bytes(b)
        })
        .collect::<Vec<_>>();
    (numbers.len() == count).then_some(numbers)
}

/// Whether the inline base64 `text` of a `format="binary"` array is long enough for the sizes
/// its own header announces (little-endian headers of `size` bytes; compressed or not).
fn binary_text_is_complete(text: &[u8], size: usize, compressed: bool) -> bool {
    let Some(first) = header_numbers(text, 1, size) else {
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
    let Some(header) = header_numbers(text, count, size) else {
        return false;
    };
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
                        if little_endian && !binary_text_is_complete(text, header_size, compressed)
                        {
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
            b"PointData" => in_point_data = is_start,
            b"DataArray" => {
                let name = attribute(element, "Name")?.unwrap_or_default();
                let binary = attribute(element, "format")?.as_deref() == Some("binary");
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
