//! Boundary conditions on the faces of the box (`docs/theory.md` §12).
//!
//! Each face that is not periodic gets a [`Condition`]; particle `i` near a face gets its
//! boundary vector `b_i` (`rsph_operators::BoundaryVectors`) and the **boundary bracket**
//!
//! `β_i = |b_i| [M(n_b)(u_i + ĝ_i) − |M(n_b)|(ĝ_i − u_i)]`,   `n_b = b_i/|b_i|`,
//!
//! is added to `R_i`, with `M` and `ĝ_i` at the foot of the perpendicular from `x_i` on the
//! face. Reflections (walls, PEC, traction free, …) reflect across `n_b`, which makes every
//! entry dissipative and lets no mass through a wall even where `n_b` is not the face normal (at
//! edges and corners). With MUSCL the mirror images are neighbours of their own instead, with
//! states reconstructed at the pairs' midpoints (`docs/theory.md` §12, "With MUSCL").

use crate::SolverError;
use crate::muscl::Slopes;
use rayon::prelude::*;
use rsph_geometry::{Domain, Face, Matrix, Region, Vector};
use rsph_models::{Condition, Model, State};
use rsph_operators::{BoundaryVector, BoundaryVectors, Exterior, ImageVector, MIN_LEN};

/// Boundary data `g(x, t)` of a characteristic condition.
pub type BoundaryData<V, const P: usize> = Box<dyn Fn(V, f64) -> State<P> + Send + Sync>;

/// The conditions on the faces of a box and on the tagged curves of a region
/// (`docs/theory.md` §13).
pub struct Boundary<V: Vector, const P: usize> {
    faces: Vec<(Face, Condition, Option<BoundaryData<V, P>>)>,
    region: Option<Region<V>>,
    tags: Vec<(String, Condition, Option<BoundaryData<V, P>>)>,
}

impl<V: Vector, const P: usize> Default for Boundary<V, P> {
    fn default() -> Self {
        Self::new()
    }
}

impl<V: Vector, const P: usize> Boundary<V, P> {
    /// No conditions yet.
    pub fn new() -> Self {
        Self {
            faces: Vec::new(),
            region: None,
            tags: Vec::new(),
        }
    }

    /// The particles fill `region` (a box cut by shapes, [`Region`]): its curves get their
    /// conditions by tag ([`Boundary::with_tag`]).
    pub fn in_region(mut self, region: Region<V>) -> Self {
        self.region = Some(region);
        self
    }

    /// Adds `condition` on the curves tagged `tag`, with its data when the condition takes
    /// data.
    pub fn with_tag(
        mut self,
        tag: &str,
        condition: Condition,
        data: Option<BoundaryData<V, P>>,
    ) -> Self {
        self.tags.push((tag.to_owned(), condition, data));
        self
    }

    /// The region, if any.
    pub fn region(&self) -> Option<&Region<V>> {
        self.region.as_ref()
    }

    /// Adds `condition` on `face`, with its data when the condition takes data.
    pub fn with(
        mut self,
        face: Face,
        condition: Condition,
        data: Option<BoundaryData<V, P>>,
    ) -> Self {
        self.faces.push((face, condition, data));
        self
    }

    /// The faces and their conditions, in the order given.
    pub fn faces(&self) -> impl Iterator<Item = (Face, Condition)> + '_ {
        self.faces.iter().map(|(f, c, _)| (*f, *c))
    }
}

/// The ghost state of one face.
enum Ghost<V: Vector, const P: usize> {
    Data(BoundaryData<V, P>),
    Zero,
    Model(Condition),
}

/// The checked conditions of a run, in the order of `Domain::faces`, with the scratch of the
/// boundary pass.
pub(crate) struct Conditions<V: Vector, const P: usize> {
    ghosts: Vec<Ghost<V, P>>,
    /// The condition of each face, then of each tag of the region.
    pub(crate) kinds: Vec<Condition>,
    /// The name of each face, then each tag.
    pub(crate) names: Vec<String>,
    /// The region with curves, if any.
    pub(crate) region: Option<Region<V>>,
    /// The number of box faces (the tags' ghosts follow theirs).
    faces: usize,
    /// Per boundary particle: `(i, β_i)`.
    scratch: Vec<(usize, State<P>)>,
}

/// The boundary totals of one evaluation: `Σ_i w_i β_i` (mass leaving per unit time) and
/// `Σ_i w_i (u_i·β_i − |b_i| u_i·M(n_b) u_i)` (energy leaving per unit time, ≥ 0 for the
/// dissipative conditions: `docs/theory.md` §12).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BoundaryFlux<const P: usize> {
    /// Mass, per component.
    pub mass: State<P>,
    /// Energy `Σ w |u|²` (the diagnostics' energy, twice the quadratic form).
    pub energy: f64,
}

impl<const P: usize> Default for BoundaryFlux<P> {
    fn default() -> Self {
        Self {
            mass: [0.0; P],
            energy: 0.0,
        }
    }
}

impl<const P: usize> BoundaryFlux<P> {
    /// `a + s b`.
    pub(crate) fn add(&self, s: f64, b: &Self) -> Self {
        Self {
            mass: std::array::from_fn(|k| self.mass[k] + s * b.mass[k]),
            energy: self.energy + s * b.energy,
        }
    }

    /// `c a + (1 − c) b`.
    pub(crate) fn convex(c: f64, a: &Self, b: &Self) -> Self {
        Self {
            mass: std::array::from_fn(|k| c * a.mass[k] + (1.0 - c) * b.mass[k]),
            energy: c * a.energy + (1.0 - c) * b.energy,
        }
    }
}

/// The ghost state of `condition` on `what` (a face or a tag), checked against the model and
/// the data.
fn ghost_of<V: Vector, M: Model<V, P>, const P: usize>(
    model: &M,
    what: &str,
    condition: Condition,
    data: Option<BoundaryData<V, P>>,
) -> Result<Ghost<V, P>, SolverError> {
    let bad = |message: String| SolverError::BadOption {
        option: "boundary",
        message,
    };
    match (condition, data) {
        (Condition::Characteristic, Some(g)) => Ok(Ghost::Data(g)),
        (Condition::Characteristic, None) => Err(bad(format!(
            "{what}: condition '{condition}' needs data (the exact solution or a formula)"
        ))),
        (c, Some(_)) => Err(bad(format!("{what}: condition '{c}' takes no data"))),
        (Condition::Absorbing, None) => Ok(Ghost::Zero),
        (c, None) => {
            let n = V::from_fn(|a| f64::from(u8::from(a == 0)));
            if model.ghost_state(c, n, &[0.0; P]).is_none() {
                return Err(bad(format!(
                    "{what}: model '{}' has no condition '{c}'",
                    model.name()
                )));
            }
            Ok(Ghost::Model(c))
        }
    }
}

impl<V: Vector, const P: usize> Conditions<V, P> {
    /// Checks `boundary` against the box and the model: one condition per face of
    /// `Domain::faces` and none on a periodic axis, data exactly where the condition takes
    /// data, and a condition the model has.
    ///
    /// # Errors
    /// [`SolverError::BadOption`] under `boundary`, naming the face.
    pub(crate) fn new<M: Model<V, P>>(
        boundary: Boundary<V, P>,
        domain: &Domain<V>,
        model: &M,
    ) -> Result<Self, SolverError> {
        let bad = |message: String| SolverError::BadOption {
            option: "boundary",
            message,
        };
        let faces = domain.faces();
        let mut slots: Vec<Option<Ghost<V, P>>> = faces.iter().map(|_| None).collect();
        let mut kinds = vec![Condition::Absorbing; faces.len()];
        for (face, condition, data) in boundary.faces {
            if face.axis >= V::DIM {
                return Err(bad(format!("no face '{face}' in {}D", V::DIM)));
            }
            let Some(k) = faces.iter().position(|&f| f == face) else {
                return Err(bad(format!(
                    "face '{face}' is on a periodic axis: a periodic axis has no faces \
                     (set domain.periodic to false on axis {} to give it a condition)",
                    face.axis
                )));
            };
            if slots[k].is_some() {
                return Err(bad(format!("face '{face}' has two conditions")));
            }
            let ghost = match (condition, data) {
                (Condition::Characteristic, Some(g)) => Ghost::Data(g),
                (Condition::Characteristic, None) => {
                    return Err(bad(format!(
                        "face '{face}': condition '{condition}' needs data (the exact solution \
                         or a formula)"
                    )));
                }
                (c, Some(_)) => {
                    return Err(bad(format!("face '{face}': condition '{c}' takes no data")));
                }
                (Condition::Absorbing, None) => Ghost::Zero,
                (c, None) => {
                    let n = face.normal::<V>();
                    if model.ghost_state(c, n, &[0.0; P]).is_none() {
                        return Err(bad(format!(
                            "face '{face}': model '{}' has no condition '{c}'",
                            model.name()
                        )));
                    }
                    Ghost::Model(c)
                }
            };
            slots[k] = Some(ghost);
            kinds[k] = condition;
        }
        let mut ghosts = slots
            .into_iter()
            .zip(&faces)
            .map(|(g, f)| {
                g.ok_or_else(|| {
                    bad(format!(
                        "face '{f}' has no condition (every face of an axis that is not \
                         periodic needs one)"
                    ))
                })
            })
            .collect::<Result<Vec<_>, _>>()?;
        let mut names: Vec<String> = faces.iter().map(|f| f.to_string()).collect();
        let region = boundary.region.filter(|r| !r.is_box());
        let known: &[String] = region.as_ref().map_or(&[], |r| r.tags());
        let mut tagged: Vec<Option<(Ghost<V, P>, Condition)>> =
            known.iter().map(|_| None).collect();
        for (tag, condition, data) in boundary.tags {
            let Some(k) = known.iter().position(|t| *t == tag) else {
                return Err(bad(if known.is_empty() {
                    format!("tag '{tag}': the run has no region with tagged shapes")
                } else {
                    format!(
                        "no shape has the tag '{tag}' (the region's tags: {})",
                        known.join(", ")
                    )
                }));
            };
            if tagged[k].is_some() {
                return Err(bad(format!("tag '{tag}' has two conditions")));
            }
            let what = format!("tag '{tag}'");
            tagged[k] = Some((ghost_of(model, &what, condition, data)?, condition));
        }
        for (k, t) in tagged.into_iter().enumerate() {
            let Some((g, c)) = t else {
                return Err(bad(format!(
                    "tag '{}' has no condition (every tag of the region needs one)",
                    known[k]
                )));
            };
            ghosts.push(g);
            kinds.push(c);
            names.push(known[k].clone());
        }
        Ok(Self {
            ghosts,
            kinds,
            names,
            region,
            faces: faces.len(),
            scratch: Vec::new(),
        })
    }

    /// `ĝ` of face `face` for the interior state `u` at `x`, time `t`, normal `n`.
    #[inline]
    fn ghost<M: Model<V, P>>(
        &self,
        model: &M,
        face: usize,
        x: V,
        t: f64,
        n: V,
        u: &State<P>,
    ) -> State<P> {
        match &self.ghosts[face] {
            Ghost::Data(g) => g(x, t),
            Ghost::Zero => [0.0; P],
            Ghost::Model(c) => model
                .ghost_state(*c, n, u)
                .expect("condition checked at setup"),
        }
    }

    /// The boundary bracket `|b| [M(n_b)(u + ĝ) − |M(n_b)|(ĝ − u)]` of entry `e` for the state
    /// `u` at its point (`docs/theory.md` §12), `ĝ` the ghost of `u`.
    #[inline]
    fn bracket<M: Model<V, P>>(
        &self,
        model: &M,
        e: &BoundaryVector<V>,
        t: f64,
        u: &State<P>,
    ) -> State<P> {
        let n = e.b * (1.0 / e.len);
        let g = self.ghost(model, e.face, e.point, t, n, u);
        let sum: State<P> = std::array::from_fn(|k| u[k] + g[k]);
        let jump: State<P> = std::array::from_fn(|k| g[k] - u[k]);
        model.pair_flux(e.point, t, e.b, e.len, 1.0 / e.len, &sum, &jump)
    }

    /// With MUSCL (`docs/theory.md` §12), the faces (bit `f` for face `f`) whose mirror images
    /// have states for the gradients: the faces with data and the reflecting ones (not outflow
    /// and absorbing, whose images carry the continued state of the particle).
    pub(crate) fn valued_faces(&self) -> u8 {
        self.ghosts
            .iter()
            .take(self.faces)
            .enumerate()
            .filter(|(_, g)| match g {
                Ghost::Data(_) => true,
                Ghost::Zero => false,
                Ghost::Model(c) => *c != Condition::Outflow,
            })
            .fold(0, |m, (f, _)| m | (1 << f))
    }

    /// Whether the image lies beyond an outflow or absorbing face (the states continued).
    #[inline]
    fn is_outflow(&self, m: &ImageVector<V>) -> bool {
        m.faces().iter().any(|&f| {
            matches!(
                self.ghosts[f as usize],
                Ghost::Model(Condition::Outflow) | Ghost::Zero
            )
        })
    }

    /// Whether the image lies beyond a face with data.
    #[inline]
    fn has_data(&self, m: &ImageVector<V>) -> bool {
        m.faces()
            .iter()
            .any(|&f| matches!(self.ghosts[f as usize], Ghost::Data(_)))
    }

    /// The state of the image `m` (beyond the faces `m.faces()`) at `y`: the data there if one
    /// of its faces has data, else `u` (the source's state) reflected across each face.
    #[inline]
    fn image_state<M: Model<V, P>>(
        &self,
        model: &M,
        exterior: &Exterior<V>,
        m: &ImageVector<V>,
        y: V,
        t: f64,
        u: &State<P>,
    ) -> State<P> {
        for &f in m.faces() {
            if let Ghost::Data(g) = &self.ghosts[f as usize] {
                return g(y, t);
            }
        }
        self.reflect(model, exterior, m, u)
    }

    /// `u` reflected across the faces of `m` by their conditions (for images of reflecting
    /// faces only).
    #[inline]
    fn reflect<M: Model<V, P>>(
        &self,
        model: &M,
        exterior: &Exterior<V>,
        m: &ImageVector<V>,
        u: &State<P>,
    ) -> State<P> {
        let mut v = *u;
        for &f in m.faces() {
            let n = exterior.faces()[f as usize].normal::<V>();
            if let Ghost::Model(c) = &self.ghosts[f as usize] {
                v = model
                    .ghost_state(*c, n, &v)
                    .expect("condition checked at setup");
            }
        }
        v
    }

    /// With MUSCL: the gradients of the particles next to a face with their mirror images
    /// (`∇u_i = T_i ∇u_i^int + U_i Σ_k w_k (û_k − u_i) ∇ζ(x_i − y_k)`,
    /// `rsph_operators::GradientMatrices`), and their ranges widened by the images' states.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn reconstruct<M: Model<V, P>>(
        &self,
        model: &M,
        exterior: &Exterior<V>,
        vectors: &BoundaryVectors<V>,
        slopes: &mut Slopes<V, P>,
        t: f64,
        (positions, volumes): (&[V], &[f64]),
        u: &[State<P>],
    ) {
        let s = &*slopes;
        let new: Vec<([V; P], State<P>, State<P>)> = vectors
            .gradients()
            .par_iter()
            .with_min_len(MIN_LEN / 8)
            .map(|g| {
                let i = g.particle as usize;
                let ui = u[i];
                let (mut lo, mut hi) = (ui, ui);
                let mut ext = [V::ZERO; P];
                for m in vectors.images_of(i) {
                    if !self.has_data(m) && self.is_outflow(m) {
                        continue;
                    }
                    let k = m.source as usize;
                    let y = positions[i] - m.r;
                    let v = self.image_state(model, exterior, m, y, t, &u[k]);
                    let w = volumes[k];
                    for c in 0..P {
                        ext[c] += m.gradient * (w * (v[c] - ui[c]));
                        lo[c] = lo[c].min(v[c]);
                        hi[c] = hi[c].max(v[c]);
                    }
                }
                let interior = s.gradient(i);
                let grad = std::array::from_fn(|c| g.t.mul_vec(interior[c]) + g.u.mul_vec(ext[c]));
                (grad, lo, hi)
            })
            .collect();
        for (g, (grad, lo, hi)) in vectors.gradients().iter().zip(new) {
            let i = g.particle as usize;
            slopes.set(i, grad, &u[i], &lo, &hi);
        }
    }

    /// `out_i −= β_i` for every particle next to a face, and the totals of this evaluation
    /// (parallel over the boundary particles, summed in particle order: the same bits for any
    /// thread count). With MUSCL the images are neighbours of their own (`docs/theory.md`
    /// §12): pair states reconstructed at the pair's midpoint, the image's side the data, or
    /// the source's state reflected, or (outflow, absorbing) the state of `i` continued; an
    /// absorbing face adds `−2|b_i| M⁻(n_b) u_b`.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn apply<M: Model<V, P>>(
        &mut self,
        model: &M,
        exterior: &Exterior<V>,
        vectors: &BoundaryVectors<V>,
        slopes: Option<&Slopes<V, P>>,
        t: f64,
        (positions, volumes): (&[V], &[f64]),
        u: &[State<P>],
        out: &mut [State<P>],
        owned: Option<&[bool]>,
    ) -> BoundaryFlux<P> {
        if self.scratch.is_empty() {
            self.scratch = (0..vectors.len())
                .filter(|&i| !vectors.of(i).is_empty() || !vectors.images_of(i).is_empty())
                .map(|i| (i, [0.0; P]))
                .collect();
        }
        let mut scratch = std::mem::take(&mut self.scratch);
        let this = &*self;
        let constant = model.constant_flux();
        scratch
            .par_iter_mut()
            .with_min_len(MIN_LEN / 8)
            .for_each(|(i, beta)| {
                let i = *i;
                *beta = [0.0; P];
                let (xi, ui) = (positions[i], u[i]);
                let Some(s) = slopes else {
                    // The paper's scheme: one bracket per face.
                    for e in vectors.of(i) {
                        let f = this.bracket(model, e, t, &ui);
                        for k in 0..P {
                            beta[k] += f[k];
                        }
                    }
                    return;
                };
                // Curved boundaries (docs/theory.md §13): the bracket of the state
                // reconstructed at the boundary point and its ghost.
                for e in vectors.of(i).iter().filter(|e| vectors.is_curved(e)) {
                    let f = this.bracket(model, e, t, &s.at_point(i, e.point - xi, &ui));
                    for k in 0..P {
                        beta[k] += f[k];
                    }
                }
                // Absorbing faces: the images carry the continued state (below), and the
                // bracket keeps the condition, |b| (|M(n_b)| − M(n_b)) u_b = −2|b| M⁻(n_b) u_b.
                for e in vectors.of(i).iter().filter(|e| !vectors.is_curved(e)) {
                    if matches!(this.ghosts[e.face], Ghost::Zero) {
                        let ub = s.at_point(i, e.point - xi, &ui);
                        let minus: State<P> = std::array::from_fn(|k| -ub[k]);
                        let f =
                            model.pair_flux(e.point, t, e.b, e.len, 1.0 / e.len, &minus, &minus);
                        for k in 0..P {
                            beta[k] += f[k];
                        }
                    }
                }
                for m in vectors.images_of(i) {
                    if m.len == 0.0 {
                        continue;
                    }
                    let k = m.source as usize;
                    let mid = xi - m.r * 0.5;
                    let (x, ul, ur) = if this.has_data(m) {
                        let y = xi - m.r;
                        let g = this.image_state(model, exterior, m, y, t, &u[k]);
                        let ul = s.toward(i, -m.r, &ui, &g);
                        let ur = this.image_state(model, exterior, m, mid, t, &u[k]);
                        (mid, ul, ur)
                    } else if this.is_outflow(m) {
                        // Outflow: the interior state continued to the midpoint on both sides
                        // (ĝ = u; only the outgoing part of the flux remains).
                        let ul = s.at_point(i, -m.r * 0.5, &ui);
                        (mid, ul, ul)
                    } else {
                        // The pair seen from k, towards the image of i, reflected back.
                        let mirrored = this.reflect(model, exterior, m, &ui);
                        let source = this.reflect(model, exterior, m, &u[k]);
                        let ul = s.toward(i, -m.r, &ui, &source);
                        let towards = exterior.mirror(m.r, m.faces());
                        let rk = s.toward(k, towards, &u[k], &mirrored);
                        let x = if constant {
                            xi
                        } else {
                            exterior.reflect(mid, m.faces())
                        };
                        (x, ul, this.reflect(model, exterior, m, &rk))
                    };
                    let sum: State<P> = std::array::from_fn(|c| ul[c] + ur[c]);
                    let jump: State<P> = std::array::from_fn(|c| ur[c] - ul[c]);
                    let f = model.pair_flux(x, t, m.a, m.len, 1.0 / m.len, &sum, &jump);
                    let w = volumes[k];
                    for c in 0..P {
                        beta[c] += w * f[c];
                    }
                }
            });
        let mut total = BoundaryFlux::default();
        for (i, beta) in &scratch {
            let (i, w, ui) = (*i, volumes[*i], u[*i]);
            let mut centred = 0.0;
            // The brackets' centred part with one bracket per face, the images' with MUSCL
            // (which add up to it, `docs/theory.md` §12).
            for e in vectors
                .of(i)
                .iter()
                .filter(|e| !vectors.with_images() || vectors.is_curved(e))
            {
                let mu = model.normal_flux(e.point, t, e.b, &ui);
                centred += (0..P).map(|k| ui[k] * mu[k]).sum::<f64>();
            }
            for m in vectors.images_of(i) {
                let mu = model.normal_flux(positions[i], t, m.a * volumes[m.source as usize], &ui);
                centred += (0..P).map(|k| ui[k] * mu[k]).sum::<f64>();
            }
            for k in 0..P {
                out[i][k] -= beta[k];
            }
            if owned.is_some_and(|o| !o[i]) {
                continue;
            }
            for k in 0..P {
                total.mass[k] += w * beta[k];
            }
            total.energy += 2.0 * w * ((0..P).map(|k| ui[k] * beta[k]).sum::<f64>() - centred);
        }
        self.scratch = scratch;
        total
    }

    /// Resets the list of boundary particles (after the boundary vectors were rebuilt).
    pub(crate) fn invalidate(&mut self) {
        self.scratch.clear();
    }
}

/// Per particle, the boundary's share of the CFL quantities (`docs/theory.md` §7, §12):
/// `Σ_faces |b_i|` added to `1/Δx_i`, and the largest `ρ(M(n_b))`.
pub(crate) fn cfl_share<V: Vector, M: Model<V, P>, const P: usize>(
    vectors: &BoundaryVectors<V>,
    model: &M,
    t: f64,
    (positions, volumes): (&[V], &[f64]),
    i: usize,
) -> (f64, f64) {
    let brackets = vectors
        .of(i)
        .iter()
        .filter(|e| !vectors.with_images() || vectors.is_curved(e))
        .fold((0.0, 0.0f64), |(l, s), e| {
            (
                l + e.len,
                s.max(model.max_speed(e.point, t, e.b * (1.0 / e.len))),
            )
        });
    vectors
        .images_of(i)
        .iter()
        .filter(|m| m.len > 0.0)
        .fold(brackets, |(l, s), m| {
            let x = positions[i] - m.r * 0.5;
            (
                l + volumes[m.source as usize] * m.len,
                s.max(model.max_speed(x, t, m.a * (1.0 / m.len))),
            )
        })
}

/// The boundary points of a run, flattened for output (`docs/io.md`): one entry per (particle,
/// face) pair with a boundary vector.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct BoundaryPoints {
    /// The points carrying the boundary vectors (feet of the perpendiculars), padded to 3D.
    pub points: Vec<[f64; 3]>,
    /// The unit normals `n_b = b_i/|b_i|`, padded to 3D.
    pub normals: Vec<[f64; 3]>,
    /// `2 w_i |b_i|`, the share of the face's area the entry stands for: the mass leaving
    /// through it is `2 w_i |b_i| F_Γ(u_i, ĝ_i; n_b)`, and `Σ 2 w_i b_i` over a planar face is
    /// its area times its normal (half the kernel's mass lies inside at a face point).
    pub areas: Vec<f64>,
    /// The particle of each entry.
    pub particles: Vec<u32>,
    /// The face name of each entry (`x-`, …).
    pub faces: Vec<String>,
    /// The condition of each entry.
    pub conditions: Vec<Condition>,
}
