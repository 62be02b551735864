//! The frames of a run: at each output time a `.vtu` file (listed in `frames.pvd`) and, when
//! asked for, a particle CSV file, with the unknowns, their errors against the exact solution,
//! the volumes, the kernel widths and the particle ids.

use super::observer::{FrameTimes, Observer};
use super::outdir::numbered;
use crate::config::{Compression, RunConfig};
use anyhow::{Context, Result};
use rsph_models::{Variable, VariableKind};
use rsph_solver::DynSimulation;
use std::borrow::Cow;
use std::path::{Path, PathBuf};

/// Writes the frames of a run into its output directory.
pub(crate) struct Frames {
    dir: PathBuf,
    pvd: Option<rsph_io::PvdWriter>,
    encoding: rsph_io::Encoding,
    csv_particles: bool,
    /// Whether frames are written as `.vtu` (`output.vtu`).
    vtu: bool,
    variables: Vec<Variable>,
    /// The number of the next frame.
    next: usize,
}

/// The name of frame `k` (0 for the initial state).
pub(crate) fn frame_name(k: usize) -> String {
    format!("frame_{k:05}.vtu")
}

/// The name of rank `r`'s piece of frame `k` in a distributed run (listed in
/// `frame_<k>.pvtu`).
pub(crate) fn piece_name(k: usize, r: usize) -> String {
    format!("frame_{k:05}_p{r:04}.vtu")
}

/// Where a restart continues the frames: at time `time`, in a directory that holds the frames
/// of the run it continues (`continued`) or none.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Resume {
    pub time: f64,
    pub continued: bool,
}

impl Frames {
    /// The frame writer of `c` in `dir`. Frame `k` is the state at the `k`-th output time of
    /// `schedule` (0 the initial state). A restart continues the collection: it keeps the
    /// frames up to the checkpoint's time, removes the later ones (their files too) and numbers
    /// the next frames after the kept ones.
    ///
    /// # Errors
    /// The collection of the continued run cannot be read, or a file cannot be written or
    /// removed.
    ///
    /// In a distributed run every rank writes its piece of each frame and only the `root`
    /// rank the collection, the indices, and the removals of a restart.
    pub(crate) fn open(
        c: &RunConfig,
        dir: &Path,
        schedule: &FrameTimes,
        variables: Vec<Variable>,
        resume: Option<Resume>,
        root: bool,
    ) -> Result<Self> {
        let path = dir.join("frames.pvd");
        let mut kept = Vec::new();
        let mut next = 0;
        if let Some(r) = resume {
            // The first output time after the checkpoint's, numbered as in the schedule.
            next = 1 + schedule.iter().take_while(|&t| t <= r.time).count();
            if r.continued && path.exists() {
                kept = rsph_io::read_pvd(&path)
                    .with_context(|| format!("reading {} to continue it", path.display()))?;
                kept.retain(|e| e.time <= r.time);
                kept.sort_by(|a, b| a.time.total_cmp(&b.time));
                if let Some(last) = kept.iter().filter_map(|e| numbered(&e.file)).max() {
                    next = next.max(last + 1);
                }
            }
            if r.continued && root {
                remove_frames_from(dir, next)?;
            }
            if !c.output.vtu && path.exists() && root {
                // Frames are no longer written: the collection keeps those before the restart.
                rsph_io::PvdWriter::with_entries(&path, kept.clone())
                    .with_context(|| format!("writing {}", path.display()))?;
            }
        }
        let pvd = if c.output.vtu && root {
            Some(
                rsph_io::PvdWriter::with_entries(&path, kept)
                    .with_context(|| format!("writing {}", path.display()))?,
            )
        } else {
            None
        };
        Ok(Self {
            dir: dir.to_owned(),
            pvd,
            encoding: match c.output.compression {
                Compression::None => rsph_io::Encoding::Binary,
                Compression::Zlib => rsph_io::Encoding::Zlib,
            },
            csv_particles: c.output.csv_particles,
            vtu: c.output.vtu,
            variables,
            next,
        })
    }

    /// Writes the next frame.
    fn write_next(&mut self, sim: &dyn DynSimulation) -> Result<()> {
        let k = self.next;
        self.write(sim, k)?;
        self.next = k + 1;
        Ok(())
    }

    fn write(&mut self, sim: &dyn DynSimulation, k: usize) -> Result<()> {
        // A distributed run writes the particles a rank owns, with their global ids.
        let keep: Option<Vec<usize>> = sim
            .part()
            .map(|part| (0..sim.len()).filter(|&i| part.owned()[i]).collect());
        // A serial run writes its arrays as they are; a distributed one its owned rows.
        fn rows<'a>(keep: Option<&[usize]>, values: &'a [f64], per: usize) -> Cow<'a, [f64]> {
            match keep {
                None => values.into(),
                Some(keep) => keep
                    .iter()
                    .flat_map(|&i| values[i * per..(i + 1) * per].iter().copied())
                    .collect::<Vec<f64>>()
                    .into(),
            }
        }
        let keep_rows = keep.as_deref();
        let all_points = sim.positions();
        let points: Vec<[f64; 3]> = match &keep {
            None => all_points,
            Some(keep) => keep.iter().map(|&i| all_points[i]).collect(),
        };
        let ids: Vec<u32> = match (&keep, sim.part()) {
            (Some(keep), Some(part)) => keep.iter().map(|&i| part.global(i) as u32).collect(),
            _ => (0..sim.len() as u32).collect(),
        };
        let p = sim.components();
        let states = rows(keep_rows, sim.states(), p);
        let mut fields = columns(&self.variables, &states, p, "");
        if let Some(errors) = sim.errors() {
            fields.extend(columns(
                &self.variables,
                &rows(keep_rows, &errors, p),
                p,
                "error_",
            ));
        }
        let volumes = rows(keep_rows, sim.volumes(), 1);
        let widths = sim.kernel_widths().map(|w| rows(keep_rows, w, 1));
        let mut data = rsph_io::PointData::new(&points);
        for (n, comps, values) in &fields {
            data.arrays
                .push(rsph_io::PointArray::new(n, *comps, values.as_slice()));
        }
        data.arrays
            .push(rsph_io::PointArray::scalar("volume", &volumes));
        if let Some(w) = &widths {
            data.arrays
                .push(rsph_io::PointArray::scalar("kernel_width", w));
        }
        data.arrays.push(rsph_io::PointArray::ids("id", &ids));
        if let Some(part) = sim.part().filter(|_| self.vtu) {
            let size = part.communicator().size();
            let pieces: Vec<String> = (0..size).map(|r| piece_name(k, r)).collect();
            let piece = self.dir.join(&pieces[part.communicator().rank()]);
            rsph_io::write_vtu(&piece, &data, self.encoding)
                .with_context(|| format!("writing {}", piece.display()))?;
            if let Some(pvd) = self.pvd.as_mut() {
                let name = format!("frame_{k:05}.pvtu");
                let path = self.dir.join(&name);
                rsph_io::write_pvtu(&path, &data, &pieces)
                    .with_context(|| format!("writing {}", path.display()))?;
                pvd.add(sim.time(), &name)
                    .with_context(|| format!("writing {}", pvd.path().display()))?;
            }
        } else if let Some(pvd) = self.pvd.as_mut() {
            let name = frame_name(k);
            let path = self.dir.join(&name);
            rsph_io::write_vtu(&path, &data, self.encoding)
                .with_context(|| format!("writing {}", path.display()))?;
            pvd.add(sim.time(), &name)
                .with_context(|| format!("writing {}", pvd.path().display()))?;
        }
        if self.csv_particles {
            let path = self.dir.join(format!("particles_{k:05}.csv"));
            let write = |data: &rsph_io::PointData<'_>| {
                rsph_io::write_particles_csv(&path, sim.dimension(), data)
                    .with_context(|| format!("writing {}", path.display()))
            };
            match sim.part() {
                None => write(&data)?,
                // One file in global order, written by rank 0: the serial run's file.
                Some(part) => {
                    if let Some(whole) = Gathered::of(part.communicator().as_ref(), &data, &ids) {
                        write(&whole.data())?;
                    }
                }
            }
        }
        Ok(())
    }
}

/// The rows of every rank's [`rsph_io::PointData`] in global order, on rank 0.
struct Gathered {
    points: Vec<[f64; 3]>,
    arrays: Vec<(String, usize, GatheredValues)>,
}

/// The values of one gathered array, in its own type.
enum GatheredValues {
    F64(Vec<f64>),
    U32(Vec<u32>),
}

impl Gathered {
    /// Collective: every rank passes its owned rows and their global `ids`; `None` on the
    /// ranks other than 0. Values travel as `f64`: exact for the `f64` and `u32` arrays that
    /// frames hold.
    fn of(
        comm: &dyn rsph_solver::Communicator,
        data: &rsph_io::PointData<'_>,
        ids: &[u32],
    ) -> Option<Self> {
        let width = 4 + data.arrays.iter().map(|a| a.components).sum::<usize>();
        let mut rows = Vec::with_capacity(ids.len() * width);
        for (i, (&id, p)) in ids.iter().zip(data.points).enumerate() {
            rows.push(f64::from(id));
            rows.extend_from_slice(p);
            for a in &data.arrays {
                let range = i * a.components..(i + 1) * a.components;
                match a.values {
                    rsph_io::ArrayValues::F64(v) => rows.extend_from_slice(&v[range]),
                    rsph_io::ArrayValues::U32(v) => {
                        rows.extend(v[range].iter().map(|&x| f64::from(x)))
                    }
                    rsph_io::ArrayValues::I64(v) => rows.extend(v[range].iter().map(|&x| x as f64)),
                    rsph_io::ArrayValues::U8(v) => {
                        rows.extend(v[range].iter().map(|&x| f64::from(x)))
                    }
                }
            }
        }
        let all = comm.gather(&rows);
        if comm.rank() != 0 {
            return None;
        }
        let n = all.len() / width;
        let mut order = vec![0; n];
        for (r, row) in all.chunks_exact(width).enumerate() {
            order[row[0] as usize] = r;
        }
        let row = |g: usize| &all[order[g] * width..(order[g] + 1) * width];
        let points = (0..n).map(|g| [row(g)[1], row(g)[2], row(g)[3]]).collect();
        let mut at = 4;
        let arrays = data
            .arrays
            .iter()
            .map(|a| {
                let columns = at..at + a.components;
                at += a.components;
                let values = (0..n).flat_map(|g| row(g)[columns.clone()].to_vec());
                let values = match a.values {
                    rsph_io::ArrayValues::U32(_) => {
                        GatheredValues::U32(values.map(|x| x as u32).collect())
                    }
                    _ => GatheredValues::F64(values.collect()),
                };
                (a.name.to_owned(), a.components, values)
            })
            .collect();
        Some(Self { points, arrays })
    }

    /// As point data.
    fn data(&self) -> rsph_io::PointData<'_> {
        let mut data = rsph_io::PointData::new(&self.points);
        for (name, components, values) in &self.arrays {
            data.push(match values {
                GatheredValues::F64(v) => rsph_io::PointArray::new(name, *components, &v[..]),
                GatheredValues::U32(v) => rsph_io::PointArray::new(name, *components, &v[..]),
            });
        }
        data
    }
}

/// Writes `boundary.vtu`: the boundary points of `sim` (where the boundary vectors act) with
/// `normal`, `area`, `particle`, `face` (0 for `x-`, 1 for `x+`, … 5 for `z+`, `6 + k` for the
/// `k`-th tag of the `[[shape]]` entries in order of first appearance) and `condition`
/// (the index in `rsph_models::Condition::ALL`: 0 characteristic, 1 absorbing, 2 outflow,
/// 3 wall, 4 pressure-release, 5 pec, 6 pmc, 7 traction-free, 8 clamped). For moving particles
/// the file shows the initial state.
pub(crate) fn write_boundary(dir: &Path, sim: &dyn DynSimulation, c: &RunConfig) -> Result<()> {
    let Some(mut b) = sim.boundary_points() else {
        return Ok(());
    };
    if let Some(part) = sim.part() {
        // The entries of the particles this rank owns, by their global index.
        let keep: Vec<usize> = (0..b.particles.len())
            .filter(|&e| part.owned()[b.particles[e] as usize])
            .collect();
        b = rsph_solver::BoundaryPoints {
            points: keep.iter().map(|&e| b.points[e]).collect(),
            normals: keep.iter().map(|&e| b.normals[e]).collect(),
            areas: keep.iter().map(|&e| b.areas[e]).collect(),
            particles: keep
                .iter()
                .map(|&e| part.global(b.particles[e] as usize) as u32)
                .collect(),
            faces: keep.iter().map(|&e| b.faces[e].clone()).collect(),
            conditions: keep.iter().map(|&e| b.conditions[e]).collect(),
        };
    }
    let tags: Vec<&str> = c.shape.iter().map(|s| s.tag.as_str()).collect();
    let face: Vec<u32> = b
        .faces
        .iter()
        .map(|f| match rsph_geometry::Face::parse(f, 3) {
            Ok(face) => 2 * face.axis as u32 + u32::from(f.ends_with('+')),
            // Tags: 6 + their index in order of first appearance in [[shape]].
            Err(_) => {
                let mut seen: Vec<&str> = Vec::new();
                for t in &tags {
                    if !seen.contains(t) {
                        seen.push(t);
                    }
                }
                6 + seen.iter().position(|t| t == f).unwrap_or(0) as u32
            }
        })
        .collect();
    let condition: Vec<u32> = b
        .conditions
        .iter()
        .map(|c| {
            rsph_models::Condition::ALL
                .iter()
                .position(|k| k == c)
                .unwrap_or(0) as u32
        })
        .collect();
    let data = rsph_io::PointData::new(&b.points)
        .with(rsph_io::PointArray::vector("normal", &b.normals))
        .with(rsph_io::PointArray::scalar("area", &b.areas))
        .with(rsph_io::PointArray::ids("particle", &b.particles))
        .with(rsph_io::PointArray::ids("face", &face))
        .with(rsph_io::PointArray::ids("condition", &condition));
    let encoding = match c.output.compression {
        Compression::None => rsph_io::Encoding::Binary,
        Compression::Zlib => rsph_io::Encoding::Zlib,
    };
    if let Some(part) = sim.part() {
        // One piece per rank and their index.
        let comm = part.communicator();
        let pieces: Vec<String> = (0..comm.size())
            .map(|r| format!("boundary_p{r:04}.vtu"))
            .collect();
        let path = dir.join(&pieces[comm.rank()]);
        rsph_io::write_vtu(&path, &data, encoding)
            .with_context(|| format!("writing {}", path.display()))?;
        if part.is_root() {
            let path = dir.join("boundary.pvtu");
            rsph_io::write_pvtu(&path, &data, &pieces)
                .with_context(|| format!("writing {}", path.display()))?;
        }
        return Ok(());
    }
    let path = dir.join("boundary.vtu");
    rsph_io::write_vtu(&path, &data, encoding)
        .with_context(|| format!("writing {}", path.display()))
}

/// Segments per full circle in `boundary_curves.vtu`: the chords depart from the circle by
/// `r (1 − cos(π/256)) < 7.6e-5 r`.
const CIRCLE_SEGMENTS: usize = 256;

/// The curves of a region as points and segments, in each curve's direction (the region on
/// their left), with each segment's outward unit normal (the right normal of its tangent) and
/// the index of its tag ([`rsph_geometry::Region::tags`]).
pub(crate) struct CurveSegments {
    pub points: Vec<[f64; 3]>,
    pub segments: Vec<[u32; 2]>,
    pub normals: Vec<[f64; 3]>,
    pub lengths: Vec<f64>,
    pub tags: Vec<u32>,
}

pub(crate) fn curve_segments(
    region: &rsph_geometry::Region<rsph_geometry::DVec2>,
) -> CurveSegments {
    let mut out = CurveSegments {
        points: Vec::new(),
        segments: Vec::new(),
        normals: Vec::new(),
        lengths: Vec::new(),
        tags: Vec::new(),
    };
    for (curve, tag) in region.curves() {
        let vertices = curve.vertices(CIRCLE_SEGMENTS);
        let first = out.points.len() as u32;
        let n = vertices.len();
        for (k, v) in vertices.iter().enumerate() {
            let w = vertices[(k + 1) % n];
            let (tx, ty) = (w[0] - v[0], w[1] - v[1]);
            let len = tx.hypot(ty);
            out.points.push([v[0], v[1], 0.0]);
            out.segments
                .push([first + k as u32, first + ((k + 1) % n) as u32]);
            out.normals.push([ty / len, -tx / len, 0.0]);
            out.lengths.push(len);
            out.tags.push(u32::from(*tag));
        }
    }
    out
}

/// Polar rings of a sphere in `boundary_surfaces.vtu` (`2 × 64` points per ring).
const SPHERE_RINGS: usize = 64;

/// The surfaces of a 3D region as triangles oriented along the outward normal, with each
/// triangle's outward unit normal, area and tag index.
pub(crate) struct SurfaceTriangles {
    pub points: Vec<[f64; 3]>,
    pub triangles: Vec<[u32; 3]>,
    pub normals: Vec<[f64; 3]>,
    pub areas: Vec<f64>,
    pub tags: Vec<u32>,
}

pub(crate) fn surface_triangles(
    region: &rsph_geometry::Region<rsph_geometry::DVec3>,
) -> SurfaceTriangles {
    let mut out = SurfaceTriangles {
        points: Vec::new(),
        triangles: Vec::new(),
        normals: Vec::new(),
        areas: Vec::new(),
        tags: Vec::new(),
    };
    for (surface, tag) in region.surfaces() {
        let (v, t) = surface.triangulation(SPHERE_RINGS);
        let first = out.points.len() as u32;
        for tri in &t {
            let [a, b, c] = tri.map(|i| rsph_geometry::DVec3::from_array(v[i as usize]));
            let n = (b - a).cross(c - a);
            out.triangles.push(tri.map(|i| first + i));
            out.normals.push((n / n.length()).to_array());
            out.areas.push(0.5 * n.length());
            out.tags.push(u32::from(*tag));
        }
        out.points.extend(v);
    }
    out
}

/// Writes the boundary of the `[[shape]]` entries, if any: `boundary_curves.vtu` in 2D (the
/// region's curves as line segments) or `boundary_surfaces.vtu` in 3D (its surfaces as
/// triangles), with the cell arrays `normal` (outward unit normal), `length` (2D) or `area`
/// (3D), `face` (`6 + k` for the `k`-th tag, as in `boundary.vtu`) and `condition` (as in
/// `boundary.vtu`).
pub(crate) fn write_curves(dir: &Path, c: &RunConfig) -> Result<()> {
    if c.shape.is_empty() {
        return Ok(());
    }
    let lower = c.domain.lower();
    let length = c.domain.length();
    // Per piece, `face` (6 + its tag index) and `condition` (as in boundary.vtu).
    let faces_and_conditions = |tags: &[String], of: &[u32]| -> (Vec<u32>, Vec<u32>) {
        let condition_of = |tag: &str| -> u32 {
            c.boundary
                .iter()
                .find(|b| b.tags.iter().any(|t| t == tag))
                .and_then(|b| rsph_models::Condition::parse(&b.condition))
                .and_then(|k| rsph_models::Condition::ALL.iter().position(|a| *a == k))
                .map_or(u32::MAX, |k| k as u32)
        };
        (
            of.iter().map(|&t| 6 + t).collect(),
            of.iter()
                .map(|&t| condition_of(&tags[t as usize]))
                .collect(),
        )
    };
    let encoding = match c.output.compression {
        Compression::None => rsph_io::Encoding::Binary,
        Compression::Zlib => rsph_io::Encoding::Zlib,
    };
    if c.domain.dimension == 3 {
        let domain = rsph_geometry::Domain::new(
            rsph_geometry::DVec3::new(lower[0], lower[1], lower[2]),
            rsph_geometry::DVec3::new(length[0], length[1], length[2]),
            c.domain.periodic(),
        )
        .context("key `domain`")?;
        let region = super::setup::region(c, &domain)?;
        let s = surface_triangles(&region);
        let (face, condition) = faces_and_conditions(region.tags(), &s.tags);
        let path = dir.join("boundary_surfaces.vtu");
        return rsph_io::write_vtu_triangles(
            &path,
            &rsph_io::PointData::new(&s.points),
            &s.triangles,
            &[
                rsph_io::PointArray::vector("normal", &s.normals),
                rsph_io::PointArray::scalar("area", &s.areas),
                rsph_io::PointArray::ids("face", &face),
                rsph_io::PointArray::ids("condition", &condition),
            ],
            encoding,
        )
        .with_context(|| format!("writing {}", path.display()));
    }
    let domain = rsph_geometry::Domain::new(
        rsph_geometry::DVec2::new(lower[0], lower[1]),
        rsph_geometry::DVec2::new(length[0], length[1]),
        c.domain.periodic(),
    )
    .context("key `domain`")?;
    let region = super::setup::region(c, &domain)?;
    let curves = curve_segments(&region);
    let (face, condition) = faces_and_conditions(region.tags(), &curves.tags);
    let path = dir.join("boundary_curves.vtu");
    rsph_io::write_vtu_lines(
        &path,
        &rsph_io::PointData::new(&curves.points),
        &curves.segments,
        &[
            rsph_io::PointArray::vector("normal", &curves.normals),
            rsph_io::PointArray::scalar("length", &curves.lengths),
            rsph_io::PointArray::ids("face", &face),
            rsph_io::PointArray::ids("condition", &condition),
        ],
        encoding,
    )
    .with_context(|| format!("writing {}", path.display()))
}

/// Per variable, `(prefix + name, components, values)` from the flat `N × p` array `u`: scalars
/// as they are, vectors padded to 3 components with zeros.
fn columns(
    variables: &[Variable],
    u: &[f64],
    p: usize,
    prefix: &str,
) -> Vec<(String, usize, Vec<f64>)> {
    variables
        .iter()
        .map(|v| {
            let comps = if v.kind == VariableKind::Scalar { 1 } else { 3 };
            let mut data = Vec::with_capacity(u.len() / p * comps);
            for s in u.chunks_exact(p) {
                for k in 0..comps {
                    data.push(if k < v.len { s[v.offset + k] } else { 0.0 });
                }
            }
            (format!("{prefix}{}", v.name), comps, data)
        })
        .collect()
}

/// Removes the frame files (`frame_<k>.vtu`, `particles_<k>.csv`) numbered `first` or more
/// from `dir`: those of a continued run after its checkpoint.
fn remove_frames_from(dir: &Path, first: usize) -> Result<()> {
    for name in super::outdir::owned_files(dir)? {
        if numbered(&name).is_some_and(|k| k >= first) {
            let path = dir.join(&name);
            std::fs::remove_file(&path).with_context(|| format!("removing {}", path.display()))?;
        }
    }
    Ok(())
}

impl Observer for Frames {
    fn start(&mut self, sim: &dyn DynSimulation, restarted: bool) -> Result<()> {
        if restarted {
            return Ok(());
        }
        self.write_next(sim)
    }
    fn frame(&mut self, sim: &dyn DynSimulation, _k: usize, _last: bool) -> Result<()> {
        self.write_next(sim)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn curve_segments_close_the_boundary_with_outward_normals() {
        use rsph_geometry::{DVec2, Domain, Region, Role, Shape, TaggedShape};
        // A periodic box [0, 2]² with a disk hole and a square hole: every curve closes
        // (Σ length ν = 0) and ½ Σ length (ν · midpoint) is minus the area each hole's chords
        // enclose (ν points out of the region, into the holes).
        let domain = Domain::new(DVec2::ZERO, DVec2::splat(2.0), [true; 3]).unwrap();
        let r = 0.3;
        let shapes = vec![
            TaggedShape {
                shape: Shape::Disk {
                    center: [0.6, 0.6],
                    radius: r,
                },
                role: Role::Outside,
                tag: "cylinder".into(),
            },
            TaggedShape {
                shape: Shape::Polygon {
                    vertices: vec![[1.2, 1.2], [1.7, 1.2], [1.7, 1.7], [1.2, 1.7]],
                },
                role: Role::Outside,
                tag: "pillar".into(),
            },
        ];
        let region = Region::new(domain, shapes).unwrap();
        let c = super::curve_segments(&region);
        assert_eq!(c.segments.len(), super::CIRCLE_SEGMENTS + 4);
        for tag in 0..2u32 {
            let (mut sum, mut flux) = ([0.0f64; 2], 0.0);
            for (k, s) in c
                .segments
                .iter()
                .enumerate()
                .filter(|(k, _)| c.tags[*k] == tag)
            {
                let (a, b) = (c.points[s[0] as usize], c.points[s[1] as usize]);
                let len = (b[0] - a[0]).hypot(b[1] - a[1]);
                assert!((len - c.lengths[k]).abs() < 1e-15);
                let n = c.normals[k];
                sum[0] += len * n[0];
                sum[1] += len * n[1];
                flux += 0.5 * len * (n[0] * 0.5 * (a[0] + b[0]) + n[1] * 0.5 * (a[1] + b[1]));
            }
            let n = super::CIRCLE_SEGMENTS as f64;
            let hole = if tag == 0 {
                0.5 * n * r * r * (std::f64::consts::TAU / n).sin()
            } else {
                0.25
            };
            assert!(
                sum[0].abs() < 1e-14 && sum[1].abs() < 1e-14,
                "tag {tag}: {sum:?}"
            );
            assert!(
                (flux + hole).abs() < 1e-13,
                "tag {tag}: {flux} against −{hole}"
            );
        }
        // On the rightmost point of the circle the outward normal points into the hole (−x).
        let k = (0..super::CIRCLE_SEGMENTS)
            .max_by(|&a, &b| c.points[a][0].total_cmp(&c.points[b][0]))
            .unwrap();
        let m = c.normals[k][0]
            + c.normals[(k + super::CIRCLE_SEGMENTS - 1) % super::CIRCLE_SEGMENTS][0];
        assert!(m < -1.9, "{m}");
    }

    #[test]
    fn vector_variables_are_padded_to_three_components() {
        let vars = [
            Variable {
                name: "q",
                offset: 0,
                len: 1,
                kind: VariableKind::Scalar,
            },
            Variable {
                name: "v",
                offset: 1,
                len: 2,
                kind: VariableKind::Vector,
            },
        ];
        // Two particles of three unknowns.
        let u = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0];
        let c = columns(&vars, &u, 3, "error_");
        assert_eq!(c[0], ("error_q".to_owned(), 1, vec![1.0, 4.0]));
        assert_eq!(
            c[1],
            ("error_v".to_owned(), 3, vec![2.0, 3.0, 0.0, 5.0, 6.0, 0.0])
        );
    }
}
