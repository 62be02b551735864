//! The curved boundary of a region seen from the particles (`docs/theory.md` §13).
//!
//! The boundary `Γ` of a [`Region`] is integrated by its quadrature nodes `(y_q, ν_q, ω_q)`
//! ([`Region::surface`]). Particle `i` gets, per tag `t` whose nodes its support reaches,
//!
//! - the paper's boundary vector `b_i = B_i ∫_{Γ_t} ζ^ε(x_i − y) ν(y) dS(y)` (the discrete
//!   counterpart of the cut-off part of the kernel's support, `docs/theory.md` §13), or
//! - the **shared** boundary vector `b_i = ½ ∫_{Γ_t} φ_i(y) ν(y) dS(y)` with the Shepard
//!   functions `φ_i(y) = ζ^ε(x_i − y) / Σ_k w_k ζ^ε(x_k − y)`, whose sum
//!   `Σ_i w_i b_i = ½ ∫_Γ ν dS` vanishes on a closed boundary to round-off: the targets of the
//!   consistent pair coefficients (`docs/theory.md` §13, "Consistent pair coefficients").
//!
//! Both carry the closest point `p_i` of the tag's curves to `x_i`, where the ghost state is
//! evaluated.

use crate::{MIN_LEN, OperatorError, Particles, Renormalization};
use rayon::prelude::*;
use rsph_geometry::{Domain, Matrix, NeighborList, Region, SurfaceNode, Vector};

/// The curved boundary of a region and, once [`CurvedBoundary::rebuild`] has seen the
/// particles, the quadrature nodes within every particle's support.
#[derive(Clone, Debug, PartialEq)]
pub struct CurvedBoundary<V: Vector> {
    region: Region<V>,
    nodes: Vec<SurfaceNode<V>>,
    /// Per particle (CSR), the nodes within its support.
    offsets: Vec<usize>,
    near: Vec<u32>,
    /// Per node, `Σ_k w_k ζ^ε(x_k − y_q)`.
    density: Vec<f64>,
}

/// The boundary vector of one (particle, tag) pair on a curved boundary.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CurvedVector<V: Vector> {
    /// The tag index ([`Region::tags`]).
    pub tag: u16,
    /// `∫_{Γ_t} ζ^ε(x_i − y) ν dS` (without `B_i`).
    pub integral: V,
    /// `½ ∫_{Γ_t} φ_i ν dS`, the shared vector.
    pub shared: V,
    /// The closest point of the tag's curves.
    pub point: V,
}

impl<V: Vector> CurvedBoundary<V> {
    /// The boundary of `region` integrated on panels no longer than `panel` (4 Gauss nodes
    /// each: with `panel = h/2` about 24 nodes per support of radius `3h`).
    pub fn new(region: &Region<V>, panel: f64) -> Self {
        Self {
            region: region.clone(),
            nodes: region.surface(panel),
            offsets: Vec::new(),
            near: Vec::new(),
            density: Vec::new(),
        }
    }

    /// The region.
    pub fn region(&self) -> &Region<V> {
        &self.region
    }

    /// The quadrature nodes.
    pub fn nodes(&self) -> &[SurfaceNode<V>] {
        &self.nodes
    }

    /// Whether the region has no curved boundary.
    pub fn is_empty(&self) -> bool {
        self.nodes.is_empty()
    }

    /// Lists for every particle the nodes within its support (`κ ε s_i` with the widths of `p`)
    /// and the kernel sums at the nodes.
    ///
    /// # Errors
    /// [`OperatorError::InvalidOption`] naming the first node (its tag and position) that no
    /// particle's support reaches: the boundary there has no particle to carry it.
    pub fn rebuild(&mut self, p: &Particles<'_, V>) -> Result<(), OperatorError> {
        self.rebuild_unchecked(p)?;
        self.check_covered(&self.density)
    }

    /// [`CurvedBoundary::rebuild`] without the check that every node is reached: for a
    /// rank's share of a distributed set, whose particles reach only part of the boundary
    /// (the check is then [`CurvedBoundary::check_covered`] on the densities' maximum over
    /// the ranks).
    ///
    /// # Errors
    /// Those of the neighbour search of the nodes.
    pub fn rebuild_unchecked(&mut self, p: &Particles<'_, V>) -> Result<(), OperatorError> {
        let n = p.len();
        let width = |i: usize| p.widths.map_or(1.0, |s| s[i]);
        let widest = p
            .widths
            .map_or(1.0, |w| w.iter().copied().fold(1.0, f64::max));
        let radius = p.kernel.support_radius() * widest;
        let points: Vec<V> = p
            .positions
            .iter()
            .copied()
            .chain(self.nodes.iter().map(|q| q.y))
            .collect();
        let domain: &Domain<V> = p.domain;
        let list = NeighborList::build(domain, &points, radius)
            .map_err(|e| OperatorError::InvalidOption(e.to_string()))?;
        let support = p.kernel.support_radius();
        let per: Vec<Vec<u32>> = (0..n)
            .into_par_iter()
            .with_min_len(MIN_LEN)
            .map(|i| {
                let x = p.positions[i];
                let r = support * width(i);
                list.neighbors(i)
                    .iter()
                    .filter(|&&k| k as usize >= n)
                    .map(|&k| k - n as u32)
                    .filter(|&q| domain.displacement(x, self.nodes[q as usize].y).norm() < r)
                    .collect()
            })
            .collect();
        self.offsets.clear();
        self.offsets.push(0);
        self.near.clear();
        for v in per {
            self.near.extend(v);
            self.offsets.push(self.near.len());
        }
        self.density = vec![0.0; self.nodes.len()];
        for i in 0..n {
            let x = p.positions[i];
            for &q in &self.near[self.offsets[i]..self.offsets[i + 1]] {
                let d = domain.displacement(x, self.nodes[q as usize].y).norm();
                self.density[q as usize] += p.volumes[i] * p.kernel.value_widened(d, width(i));
            }
        }
        Ok(())
    }

    /// Per node, `Σ_k w_k ζ^ε(x_k − y_q)` over the particles of the last rebuild.
    pub fn densities(&self) -> &[f64] {
        &self.density
    }

    /// Whether every node has a positive `density` (one value per node).
    ///
    /// # Errors
    /// [`OperatorError::InvalidOption`] naming the first node (its tag and position) without.
    pub fn check_covered(&self, density: &[f64]) -> Result<(), OperatorError> {
        if let Some(q) = density.iter().position(|&d| !(d > 0.0)) {
            let node = &self.nodes[q];
            return Err(OperatorError::InvalidOption(format!(
                "the boundary point {:?} of tag '{}' has no particle within a kernel support: \
                 fill the region closer to its boundary or widen the kernel",
                node.y.to_array3(),
                self.region.tags()[node.tag as usize]
            )));
        }
        Ok(())
    }

    /// The boundary vectors of particle `i`, one per tag its support reaches, in tag order
    /// (after [`CurvedBoundary::rebuild`] for `p`).
    pub fn vectors(&self, p: &Particles<'_, V>, i: usize) -> Vec<CurvedVector<V>> {
        if self.offsets.len() != p.len() + 1 {
            return Vec::new();
        }
        let s = p.widths.map_or(1.0, |w| w[i]);
        let x = p.positions[i];
        let mut out: Vec<CurvedVector<V>> = Vec::new();
        for &q in &self.near[self.offsets[i]..self.offsets[i + 1]] {
            let node = &self.nodes[q as usize];
            let d = p.domain.displacement(x, node.y).norm();
            let z = p.kernel.value_widened(d, s) * node.weight;
            let e = match out.iter_mut().find(|e| e.tag == node.tag) {
                Some(e) => e,
                None => {
                    out.push(CurvedVector {
                        tag: node.tag,
                        integral: V::ZERO,
                        shared: V::ZERO,
                        point: V::ZERO,
                    });
                    out.last_mut().expect("just pushed")
                }
            };
            e.integral += node.normal * z;
            e.shared += node.normal * (0.5 * z / self.density[q as usize]);
        }
        out.sort_by_key(|e| e.tag);
        for e in &mut out {
            e.point = self.region.closest_on(x, e.tag).map_or(x, |c| c.point);
        }
        out
    }

    /// The paper's boundary vectors `B_i ∫ ζ ν dS` of every particle (tag, vector, point).
    pub fn paper_vectors(
        &self,
        p: &Particles<'_, V>,
        b: &Renormalization<V>,
        i: usize,
    ) -> Vec<(u16, V, V)> {
        let bi = b.matrix(i);
        self.vectors(p, i)
            .into_iter()
            .map(|e| (e.tag, bi.mul_vec(e.integral), e.point))
            .collect()
    }
}
