//! Cheap per-step diagnostics (`docs/theory.md` §8): mass `Σ_i w_i u_i` per component, energy
//! `Σ_i w_i |u_i|²`, min/max per component and, with an exact solution, the discrete L2 error
//! `sqrt(Σ_i w_i |u_i − u(x_i, t)|²)`.
//!
//! Sums are taken over fixed blocks of particles in parallel and the block sums added in order,
//! so every figure is bitwise the same for any thread count.

use crate::partition::Part;
use rayon::prelude::*;
use rsph_geometry::Vector;
use rsph_models::State;

/// Particles per summation block (fixed: it defines the summation order).
const BLOCK: usize = 4096;

/// An exact solution `u(x, t)`, for error norms.
pub type ExactFn<'a, V, const P: usize> = &'a (dyn Fn(V, f64) -> State<P> + Sync);

/// The diagnostics of one state.
#[derive(Clone, Debug, PartialEq)]
pub struct Diagnostics<const P: usize> {
    /// Step number.
    pub step: usize,
    /// Time.
    pub time: f64,
    /// `Σ_i w_i u_i`, per component (conserved when `S = 0`, `B0 = 0`).
    pub mass: State<P>,
    /// `Σ_i w_i |u_i|²`.
    pub energy: f64,
    /// Minimum over particles, per component.
    pub min: State<P>,
    /// Maximum over particles, per component.
    pub max: State<P>,
    /// `sqrt(Σ_i w_i |u_i − u(x_i, t)|²)` when an exact solution is given.
    pub l2_error: Option<f64>,
    /// `Σ_i w_i |u_i − u(x_i, t)|²` (the square of `l2_error`), for the space–time error.
    pub l2_error_squared: Option<f64>,
}

#[derive(Clone, Copy)]
struct Partial<const P: usize> {
    mass: State<P>,
    energy: f64,
    min: State<P>,
    max: State<P>,
    err2: f64,
    first_bad: Option<usize>,
}

impl<const P: usize> Partial<P> {
    fn empty() -> Self {
        Self {
            mass: [0.0; P],
            energy: 0.0,
            min: [f64::INFINITY; P],
            max: [f64::NEG_INFINITY; P],
            err2: 0.0,
            first_bad: None,
        }
    }
    fn merge(mut self, o: &Self) -> Self {
        for k in 0..P {
            self.mass[k] += o.mass[k];
            self.min[k] = self.min[k].min(o.min[k]);
            self.max[k] = self.max[k].max(o.max[k]);
        }
        self.energy += o.energy;
        self.err2 += o.err2;
        self.first_bad = self.first_bad.or(o.first_bad);
        self
    }
}

/// Computes the diagnostics; also returns the first particle with a non-finite state, if any.
/// With `owned`, over the particles it flags only (a rank's share of a distributed run, to be
/// added up over the ranks with [`reduce`]).
pub(crate) fn compute<V: Vector, const P: usize>(
    step: usize,
    time: f64,
    (positions, volumes): (&[V], &[f64]),
    u: &[State<P>],
    exact: Option<ExactFn<'_, V, P>>,
    owned: Option<&[bool]>,
) -> (Diagnostics<P>, Option<usize>) {
    let parts: Vec<Partial<P>> = u
        .par_chunks(BLOCK)
        .enumerate()
        .map(|(b, chunk)| {
            let mut p = Partial::empty();
            for (k, ui) in chunk.iter().enumerate() {
                let i = b * BLOCK + k;
                if owned.is_some_and(|o| !o[i]) {
                    continue;
                }
                let w = volumes[i];
                if p.first_bad.is_none() && !ui.iter().all(|c| c.is_finite()) {
                    p.first_bad = Some(i);
                }
                for c in 0..P {
                    p.mass[c] += w * ui[c];
                    p.energy += w * ui[c] * ui[c];
                    p.min[c] = p.min[c].min(ui[c]);
                    p.max[c] = p.max[c].max(ui[c]);
                }
                if let Some(f) = exact {
                    let e = f(positions[i], time);
                    p.err2 += w * (0..P).map(|c| (ui[c] - e[c]).powi(2)).sum::<f64>();
                }
            }
            p
        })
        .collect();
    let total = parts.iter().fold(Partial::empty(), |acc, p| acc.merge(p));
    let err2 = exact.map(|_| total.err2);
    (
        Diagnostics {
            step,
            time,
            mass: total.mass,
            energy: total.energy,
            min: total.min,
            max: total.max,
            l2_error: err2.map(f64::sqrt),
            l2_error_squared: err2,
        },
        total.first_bad,
    )
}

/// The diagnostics of a distributed run from each rank's share of them: sums added up over the
/// ranks (in an order that depends on the decomposition: equal to the serial sums up to
/// round-off), extremes exact.
pub(crate) fn reduce<const P: usize>(d: &mut Diagnostics<P>, part: &Part) {
    let mut sum: Vec<f64> = d.mass.to_vec();
    sum.push(d.energy);
    sum.push(d.l2_error_squared.unwrap_or(0.0));
    crate::partition::reduce(Some(part), &mut sum, &mut d.min, &mut d.max);
    d.mass.copy_from_slice(&sum[..P]);
    d.energy = sum[P];
    if d.l2_error_squared.is_some() {
        d.l2_error_squared = Some(sum[P + 1]);
        d.l2_error = Some(sum[P + 1].sqrt());
    }
}
