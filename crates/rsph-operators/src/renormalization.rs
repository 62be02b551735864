//! The renormalization matrices `E_i` and `B_i = E_i^{-1}` (Lanson & Vila 2005, eq. (2);
//! `docs/theory.md` §4), with a documented policy for singular or ill-conditioned `E_i`.

use crate::{Exterior, OperatorError, PairBlock, Particles};
use rayon::prelude::*;
use rsph_geometry::{Matrix, Vector};

/// What to do with a particle whose `E_i` is singular or ill-conditioned, i.e. whose reciprocal
/// condition number `1/(‖E_i‖₁ ‖E_i^{-1}‖₁)` is below [`RenormalizationOptions::min_rcond`]
/// (an isolated particle, all neighbours on a line in 2D, too few neighbours).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum SingularPolicy {
    /// Stop with [`OperatorError::SingularRenormalization`] naming the first such particle
    /// (the default: a silent fallback would change the scheme without telling).
    Error,
    /// Use `B_i = I` for that particle (the plain SPH gradient there).
    Identity,
    /// Use the Tikhonov-regularised inverse `B_i = (E_iᵀE_i + μ²I)^{-1} E_iᵀ` with
    /// `μ = lambda ‖E_i‖₁`; for a rank-deficient `E_i` this differentiates exactly along the
    /// directions the neighbours span and damps the others. `B_i = 0` when `E_i = 0`.
    Regularize {
        /// Relative regularisation λ > 0 (e.g. 1e-3).
        lambda: f64,
    },
}

/// Options of [`Renormalization::compute`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RenormalizationOptions {
    /// Threshold on the reciprocal condition number of `E_i` (1-norm) below which the policy
    /// applies. Default `1e-6`: beyond it `B_i` amplifies round-off and the kernel-sum error by
    /// more than 10^6. On a lattice `E_i = I` (rcond = 1); on jittered and random sets with
    /// η = 1.5 it stays above 1e-2.
    pub min_rcond: f64,
    /// The policy.
    pub policy: SingularPolicy,
}

impl RenormalizationOptions {
    /// Checks the ranges: `min_rcond` in `[0, 1)`, a finite `lambda > 0` for
    /// [`SingularPolicy::Regularize`].
    ///
    /// # Errors
    /// [`OperatorError::BadOption`] naming the field.
    pub fn validate(&self) -> Result<(), OperatorError> {
        if !(self.min_rcond.is_finite() && self.min_rcond >= 0.0 && self.min_rcond < 1.0) {
            return Err(OperatorError::BadOption {
                option: "min_rcond",
                message: format!("{} is outside [0, 1)", self.min_rcond),
            });
        }
        if let SingularPolicy::Regularize { lambda } = self.policy
            && !(lambda.is_finite() && lambda > 0.0)
        {
            return Err(OperatorError::BadOption {
                option: "lambda",
                message: format!("the regularisation {lambda} is not finite and > 0"),
            });
        }
        Ok(())
    }
}

impl Default for RenormalizationOptions {
    fn default() -> Self {
        Self {
            min_rcond: 1e-6,
            policy: SingularPolicy::Error,
        }
    }
}

/// How many particles needed the policy, and the worst conditioning seen.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RenormalizationReport {
    /// Number of particles with `rcond(E_i) < min_rcond` (treated by the policy).
    pub corrected: usize,
    /// The smallest `rcond(E_i)` over all particles (1 for an empty set).
    pub min_rcond: f64,
    /// The particle where it occurs.
    pub worst_particle: usize,
}

/// The per-particle matrices `B_i = E_i^{-1}`, with
///
/// `E_i^{αβ} = Σ_j w_j (x_j^β − x_i^β) ∂α ζ^ε(x_i − x_j)`   (Lanson & Vila 2005, eq. (2)).
///
/// For a radial kernel `E_i` is symmetric positive semi-definite and equals the identity on a
/// lattice in the continuum limit. Memory: one d × d matrix per particle (8 d² bytes).
#[derive(Clone, Debug)]
pub struct Renormalization<V: Vector> {
    b: Vec<V::Matrix>,
    report: RenormalizationReport,
}

impl<V: Vector> Renormalization<V> {
    /// Computes `B_i` for every particle (parallel, gather form).
    ///
    /// # Errors
    /// [`OperatorError::SingularRenormalization`] under [`SingularPolicy::Error`] for the first
    /// (lowest-index) particle whose `E_i` fails the criterion;
    /// [`OperatorError::InvalidOption`] for a non-positive threshold or λ.
    pub fn compute(
        particles: &Particles<'_, V>,
        options: RenormalizationOptions,
    ) -> Result<Self, OperatorError> {
        let mut r = Self {
            b: Vec::new(),
            report: RenormalizationReport::default(),
        };
        r.recompute(particles, options)?;
        Ok(r)
    }

    /// Recomputes in place, reusing the buffer (moving particles).
    ///
    /// # Errors
    /// As [`Renormalization::compute`].
    pub fn recompute(
        &mut self,
        particles: &Particles<'_, V>,
        options: RenormalizationOptions,
    ) -> Result<(), OperatorError> {
        self.recompute_with_exterior(particles, options, None)
    }

    /// As [`Renormalization::compute`], with the exterior part of `E_i` next to the faces of a
    /// box (`docs/theory.md` §12; [`Exterior::moment`]).
    ///
    /// # Errors
    /// As [`Renormalization::compute`].
    pub fn compute_with_exterior(
        particles: &Particles<'_, V>,
        options: RenormalizationOptions,
        exterior: Option<&Exterior<V>>,
    ) -> Result<Self, OperatorError> {
        let mut r = Self {
            b: Vec::new(),
            report: RenormalizationReport::default(),
        };
        r.recompute_with_exterior(particles, options, exterior)?;
        Ok(r)
    }

    /// [`Renormalization::recompute`] with the exterior part of `E_i`.
    ///
    /// # Errors
    /// As [`Renormalization::compute`].
    pub fn recompute_with_exterior(
        &mut self,
        particles: &Particles<'_, V>,
        options: RenormalizationOptions,
        exterior: Option<&Exterior<V>>,
    ) -> Result<(), OperatorError> {
        self.recompute_checked(particles, options, exterior, None)
    }

    /// [`Renormalization::recompute_with_exterior`] where only the particles with
    /// `checked[i]` count in the report and the [`SingularPolicy::Error`] check (all of them
    /// with `None`). For a rank's share of a distributed set: its halo particles at the edge of
    /// what it holds see part of their neighbours only, and their `B_i` is never used there.
    ///
    /// # Errors
    /// As [`Renormalization::compute`], for the checked particles.
    pub fn recompute_checked(
        &mut self,
        particles: &Particles<'_, V>,
        options: RenormalizationOptions,
        exterior: Option<&Exterior<V>>,
        checked: Option<&[bool]>,
    ) -> Result<(), OperatorError> {
        options.validate()?;
        let n = particles.len();
        self.b.resize(n, V::Matrix::ZERO);
        let rconds: Vec<f64> = self
            .b
            .par_iter_mut()
            .enumerate()
            .map(|(i, b)| {
                let mut e = correction_matrix(particles, i);
                if let Some(x) = exterior {
                    e += x.moment(particles, i);
                }
                let rc = e.reciprocal_condition();
                *b = if rc >= options.min_rcond && rc > 0.0 {
                    e.inverse()
                } else {
                    match options.policy {
                        SingularPolicy::Error | SingularPolicy::Identity => V::Matrix::IDENTITY,
                        SingularPolicy::Regularize { lambda } => {
                            regularized_inverse::<V>(&e, lambda)
                        }
                    }
                };
                rc
            })
            .collect();
        let mut report = RenormalizationReport {
            corrected: 0,
            min_rcond: 1.0,
            worst_particle: 0,
        };
        let mut first_bad = None;
        for (i, &rc) in rconds.iter().enumerate() {
            if checked.is_some_and(|c| !c[i]) {
                continue;
            }
            if rc < options.min_rcond || rc == 0.0 {
                report.corrected += 1;
                first_bad.get_or_insert(i);
            }
            if rc < report.min_rcond {
                report.min_rcond = rc;
                report.worst_particle = i;
            }
        }
        if let (Some(i), SingularPolicy::Error) = (first_bad, options.policy) {
            return Err(OperatorError::SingularRenormalization {
                particle: i,
                position: format!("{:?}", particles.positions[i]),
                neighbors: particles.neighbors.neighbors(i).len(),
                rcond: rconds[i],
                threshold: options.min_rcond,
                count: report.corrected,
            });
        }
        self.report = report;
        Ok(())
    }

    /// The identity for every particle: turns every renormalized operator into the plain
    /// (difference-form) SPH one, for comparisons.
    pub fn identity(n: usize) -> Self {
        Self {
            b: vec![V::Matrix::IDENTITY; n],
            report: RenormalizationReport {
                corrected: 0,
                min_rcond: 1.0,
                worst_particle: 0,
            },
        }
    }

    /// Given matrices `B_i` (for instance those of a set and of its mirror images), with an
    /// empty report.
    pub fn from_matrices(b: Vec<V::Matrix>) -> Self {
        Self {
            b,
            report: RenormalizationReport {
                corrected: 0,
                min_rcond: 1.0,
                worst_particle: 0,
            },
        }
    }

    /// `B_i` of every particle.
    pub fn matrices(&self) -> &[V::Matrix] {
        &self.b
    }
    /// `B_i`.
    #[inline]
    pub fn matrix(&self, i: usize) -> V::Matrix {
        self.b[i]
    }
    /// The symmetrised `B_ij = (B_i + B_j)/2` (Lanson & Vila 2005, §2, before eq. (4)).
    #[inline]
    pub fn pair_matrix(&self, i: usize, j: usize) -> V::Matrix {
        (self.b[i] + self.b[j]) * 0.5
    }
    /// What the singular policy did.
    pub fn report(&self) -> RenormalizationReport {
        self.report
    }
}

/// `E_i` (Lanson & Vila 2005, eq. (2)): `Σ_j w_j ∇ζ(x_i − x_j) ⊗ (x_j − x_i)` (with the pair
/// lengths `ε_ij` of `docs/theory.md` §3 under per-particle widths).
pub fn correction_matrix<V: Vector>(p: &Particles<'_, V>, i: usize) -> V::Matrix {
    let mut e = V::Matrix::ZERO;
    p.for_each_kernel_block(i, &mut PairBlock::default(), |r, f, js| {
        for ((&r, &f), &j) in r.iter().zip(f).zip(js) {
            e += (r * f).outer(-r) * p.volumes[j as usize];
        }
    });
    e
}

/// `(EᵀE + μ²I)^{-1} Eᵀ` with `μ = λ ‖E‖₁`; zero for `E = 0`.
fn regularized_inverse<V: Vector>(e: &V::Matrix, lambda: f64) -> V::Matrix {
    let mu = lambda * e.norm_one();
    if mu == 0.0 || !mu.is_finite() {
        return V::Matrix::ZERO;
    }
    let et = e.transpose();
    let d = V::DIM;
    let ete = V::Matrix::from_fn(|r, c| (0..d).map(|k| et.get(r, k) * e.get(k, c)).sum::<f64>());
    let inv = (ete + V::Matrix::IDENTITY * (mu * mu)).inverse();
    V::Matrix::from_fn(|r, c| (0..d).map(|k| inv.get(r, k) * et.get(k, c)).sum::<f64>())
}
