//! Writing `.vtu` frames: point data borrowed from the caller, streamed as inline raw, zlib or
//! ASCII data arrays.

use std::io::Write;
use std::path::Path;

use base64::Engine as _;
use base64::engine::general_purpose::STANDARD as BASE64;
use rayon::prelude::*;

use crate::error::{IoError, Result};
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
    /// Bytes, written as `UInt8` (e.g. VTK cell types).
    U8(&'a [u8]),
}

impl ArrayValues<'_> {
    /// Number of stored values (points × components).
    pub fn len(&self) -> usize {
        match self {
            ArrayValues::F64(v) => v.len(),
            ArrayValues::U32(v) => v.len(),
            ArrayValues::I64(v) => v.len(),
            ArrayValues::U8(v) => v.len(),
        }
    }

    /// Whether there are no values.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The VTK XML type name.
    pub(crate) fn vtk_type(&self) -> &'static str {
        match self {
            ArrayValues::F64(_) => "Float64",
            ArrayValues::U32(_) => "UInt32",
            ArrayValues::I64(_) => "Int64",
            ArrayValues::U8(_) => "UInt8",
        }
    }

    /// Size of one value in bytes.
    fn value_size(&self) -> usize {
        match self {
            ArrayValues::F64(_) | ArrayValues::I64(_) => 8,
            ArrayValues::U32(_) => 4,
            ArrayValues::U8(_) => 1,
        }
    }

    /// Appends the little-endian bytes of values `range` to `out`.
    fn extend_le_bytes(&self, range: std::ops::Range<usize>, out: &mut Vec<u8>) {
        match self {
            ArrayValues::F64(v) => put_le(out, &v[range], |x| x.to_le_bytes()),
            ArrayValues::U32(v) => put_le(out, &v[range], |x| x.to_le_bytes()),
            ArrayValues::I64(v) => put_le(out, &v[range], |x| x.to_le_bytes()),
            ArrayValues::U8(v) => out.extend_from_slice(&v[range]),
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
            ArrayValues::U8(v) => {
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
        validate_arrays(self.points.len(), &self.arrays, "points")
    }
}

/// Checks arrays of `n` items (points or cells) as [`PointData::validate`] does.
fn validate_arrays(n: usize, arrays: &[PointArray<'_>], items: &str) -> Result<()> {
    {
        for (k, a) in arrays.iter().enumerate() {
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
            if arrays[..k].iter().any(|b| b.name == a.name) {
                return Err(IoError::invalid(what(), "the name is used twice"));
            }
            if a.components == 0 {
                return Err(IoError::invalid(what(), "zero components"));
            }
            let expected = n.checked_mul(a.components).ok_or_else(|| {
                IoError::invalid(what(), format!("{items} × components overflows"))
            })?;
            if a.values.len() != expected {
                return Err(IoError::invalid(
                    what(),
                    format!(
                        "{} values for {n} {items} × {} components (expected {expected})",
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

    pub(crate) fn vtk_type(&self) -> &'static str {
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
    data.validate()?;
    let n = data.len();
    let cells = [
        ("connectivity", Source::Cells(Generated::Connectivity(n))),
        ("offsets", Source::Cells(Generated::Offsets(n))),
        ("types", Source::Cells(Generated::Types(n))),
    ];
    write_grid(path.as_ref(), data, n, &cells, &[], encoding)
}

/// Writes a validated unstructured grid: `data`'s points and point arrays, `cells` cells given
/// by their `connectivity`, `offsets` and `types` arrays, and `cell_arrays` (a `<CellData>`
/// element only when there are some).
fn write_grid(
    path: &Path,
    data: &PointData<'_>,
    cells: usize,
    cell_sources: &[(&str, Source<'_>); 3],
    cell_arrays: &[PointArray<'_>],
    encoding: Encoding,
) -> Result<()> {
    let n = data.len();
    // An empty zlib array would need zero blocks, which some readers reject.
    let encoding = if encoding == Encoding::Zlib && (n == 0 || cells == 0) {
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
                 <Piece NumberOfPoints=\"{n}\" NumberOfCells=\"{cells}\">\n      <PointData>\n"
            ),
        )?;
        let ind = "        ";
        let arrays = |w: &mut _, list: &[PointArray<'_>]| -> std::io::Result<()> {
            for a in list {
                write_data_array(
                    w,
                    ind,
                    a.name,
                    a.components,
                    Source::Given(a.values),
                    encoding,
                )?;
            }
            Ok(())
        };
        arrays(w, &data.arrays)?;
        write_str(w, "      </PointData>\n")?;
        if !cell_arrays.is_empty() {
            write_str(w, "      <CellData>\n")?;
            arrays(w, cell_arrays)?;
            write_str(w, "      </CellData>\n")?;
        }
        write_str(w, "      <Points>\n")?;
        let points = ArrayValues::F64(data.points.as_flattened());
        write_data_array(w, ind, "Points", 3, Source::Given(points), encoding)?;
        write_str(w, "      </Points>\n      <Cells>\n")?;
        for (name, source) in cell_sources {
            write_data_array(w, ind, name, 1, *source, encoding)?;
        }
        write_str(
            w,
            "      </Cells>\n    </Piece>\n  </UnstructuredGrid>\n</VTKFile>\n",
        )
    })
}

/// Writes a `.vtu` file of line segments (VTK_LINE cells, type 3) between the points of `data`:
/// curves such as a region's boundary, with the point arrays of `data` and `cell_arrays`, one
/// tuple per segment in the order of `segments`. ParaView, pyvista and meshio read it.
///
/// # Errors
/// [`IoError::InvalidInput`] for a segment whose end is not a point, or arrays that fail the
/// checks of [`PointData::validate`] (per segment for `cell_arrays`); [`IoError::Io`] if the
/// file cannot be written.
pub fn write_vtu_lines(
    path: impl AsRef<Path>,
    data: &PointData<'_>,
    segments: &[[u32; 2]],
    cell_arrays: &[PointArray<'_>],
    encoding: Encoding,
) -> Result<()> {
    write_cells(
        path.as_ref(),
        data,
        segments,
        3,
        "segment",
        cell_arrays,
        encoding,
    )
}

/// Writes a `.vtu` file of triangles (VTK_TRIANGLE cells, type 5) on the points of `data`:
/// surfaces such as a 3D region's boundary, with `cell_arrays` one tuple per triangle.
///
/// # Errors
/// As [`write_vtu_lines`], per triangle.
pub fn write_vtu_triangles(
    path: impl AsRef<Path>,
    data: &PointData<'_>,
    triangles: &[[u32; 3]],
    cell_arrays: &[PointArray<'_>],
    encoding: Encoding,
) -> Result<()> {
    write_cells(
        path.as_ref(),
        data,
        triangles,
        5,
        "triangle",
        cell_arrays,
        encoding,
    )
}

/// Cells of `K` points and VTK type `kind` (`what` names one in messages).
fn write_cells<const K: usize>(
    path: &Path,
    data: &PointData<'_>,
    cells: &[[u32; K]],
    kind: u8,
    what: &str,
    cell_arrays: &[PointArray<'_>],
    encoding: Encoding,
) -> Result<()> {
    data.validate()?;
    validate_arrays(cells.len(), cell_arrays, &format!("{what}s"))?;
    let n = data.len();
    if let Some((k, s)) = cells
        .iter()
        .enumerate()
        .find(|(_, s)| s.iter().any(|&e| e as usize >= n))
    {
        return Err(IoError::invalid(
            format!("{what} #{k}"),
            format!("vertices {s:?} are not among the {n} points"),
        ));
    }
    let m = cells.len();
    let connectivity: Vec<i64> = cells.iter().flatten().map(|&e| i64::from(e)).collect();
    let offsets: Vec<i64> = (1..=m as i64).map(|k| K as i64 * k).collect();
    let types = vec![kind; m];
    let sources = [
        (
            "connectivity",
            Source::Given(ArrayValues::I64(&connectivity)),
        ),
        ("offsets", Source::Given(ArrayValues::I64(&offsets))),
        ("types", Source::Given(ArrayValues::U8(&types))),
    ];
    write_grid(path, data, m, &sources, cell_arrays, encoding)
}
