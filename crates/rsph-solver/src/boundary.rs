//! Boundary conditions on the faces of the box (`docs/theory.md` §12).
//!
//! Each face that is not periodic gets a [`Condition`]; particle `i` near a face gets its
//! boundary vector `b_i` (`rsph_operators::BoundaryVectors`) and the **boundary bracket**
//!
//! `β_i = |b_i| [M(n_b)(u_i + ĝ_i) − |M(n_b)|(ĝ_i − u_i)]`,   `n_b = b_i/|b_i|`,
//!
//! is added to `R_i`, with `M` and `ĝ_i` at the foot of the perpendicular from `x_i` on the
//! face, and `u_i` there (with MUSCL, `u_i + (x_b − x_i)·∇u_i`, bounded by the local range). Reflections (walls, PEC, traction free, …) reflect across `n_b`, which makes every
//! entry dissipative and lets no mass through a wall even where `n_b` is not the face normal (at
//! edges and corners).

use crate::SolverError;
use crate::muscl::Slopes;
use rayon::prelude::*;
use rsph_geometry::{Domain, Face, Vector};
use rsph_models::{Condition, Model, State};
use rsph_operators::{BoundaryVectors, MIN_LEN};

/// Boundary data `g(x, t)` of a characteristic condition.
pub type BoundaryData<V, const P: usize> = Box<dyn Fn(V, f64) -> State<P> + Send + Sync>;

/// The conditions on the faces of a box.
pub struct Boundary<V: Vector, const P: usize> {
    faces: Vec<(Face, Condition, Option<BoundaryData<V, P>>)>,
}

impl<V: Vector, const P: usize> Default for Boundary<V, P> {
    fn default() -> Self {
        Self::new()
    }
}

impl<V: Vector, const P: usize> Boundary<V, P> {
    /// No conditions yet.
    pub fn new() -> Self {
        Self { faces: Vec::new() }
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
    /// The condition of each face.
    pub(crate) kinds: Vec<Condition>,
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
        let ghosts = slots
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
        Ok(Self {
            ghosts,
            kinds,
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

    /// `out_i −= β_i` for every particle next to a face, and the totals of this evaluation
    /// (parallel over the boundary particles, summed in particle order: the same bits for any
    /// thread count).
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn apply<M: Model<V, P>>(
        &mut self,
        model: &M,
        vectors: &BoundaryVectors<V>,
        slopes: Option<&Slopes<V, P>>,
        t: f64,
        (positions, volumes): (&[V], &[f64]),
        u: &[State<P>],
        out: &mut [State<P>],
    ) -> BoundaryFlux<P> {
        if self.scratch.is_empty() {
            self.scratch = (0..vectors.len())
                .filter(|&i| !vectors.of(i).is_empty())
                .map(|i| (i, [0.0; P]))
                .collect();
        }
        let mut scratch = std::mem::take(&mut self.scratch);
        let this = &*self;
        scratch
            .par_iter_mut()
            .with_min_len(MIN_LEN / 8)
            .for_each(|(i, beta)| {
                *beta = [0.0; P];
                for e in vectors.of(*i) {
                    // The interior state at the boundary point: u_i, or its MUSCL
                    // reconstruction there.
                    let ui = match slopes {
                        None => u[*i],
                        Some(s) => s.at_point(*i, e.point - positions[*i], &u[*i]),
                    };
                    let n = e.b * (1.0 / e.len);
                    let g = this.ghost(model, e.face, e.point, t, n, &ui);
                    let sum: State<P> = std::array::from_fn(|k| ui[k] + g[k]);
                    let jump: State<P> = std::array::from_fn(|k| g[k] - ui[k]);
                    let f = model.pair_flux(e.point, t, e.b, e.len, 1.0 / e.len, &sum, &jump);
                    for k in 0..P {
                        beta[k] += f[k];
                    }
                }
            });
        let mut total = BoundaryFlux::default();
        for (i, beta) in &scratch {
            let (i, w, ui) = (*i, volumes[*i], u[*i]);
            let mut centred = 0.0;
            for e in vectors.of(i) {
                let mu = model.normal_flux(e.point, t, e.b, &ui);
                centred += (0..P).map(|k| ui[k] * mu[k]).sum::<f64>();
            }
            for k in 0..P {
                out[i][k] -= beta[k];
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
    i: usize,
) -> (f64, f64) {
    vectors.of(i).iter().fold((0.0, 0.0f64), |(l, s), e| {
        (
            l + e.len,
            s.max(model.max_speed(e.point, t, e.b * (1.0 / e.len))),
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
