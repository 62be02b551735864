//! The choice of the solver of the multipliers per refinement round (`docs/theory.md` §11,
//! "Solvers"), what a solver prepares once per build (the Cholesky factor, the coarse level of
//! the two-level solver) and what is kept across rebuilds (the coarse level, for moving
//! particles). The sparse Cholesky and the two-level solver exist with the `sparse-cholesky`
//! feature; without it they are an [`CorrectionError::InvalidOption`].

use crate::cg::conjugate_gradient;
#[cfg(feature = "sparse-cholesky")]
use crate::cholesky::{self, Factor};
#[cfg(feature = "sparse-cholesky")]
use crate::multilevel::{COARSE_RATIO, Coarse, Cycle};
use crate::system::System;
use crate::{CorrectionError, CorrectionOptions, CorrectionSolver};
use rsph_geometry::Vector;
#[cfg(feature = "sparse-cholesky")]
use std::sync::Arc;

impl CorrectionSolver {
    /// The solver of one refinement round: an iterative one stops at `floor` if that is above
    /// its tolerance, with the iterations `used` by earlier rounds taken from its limit.
    pub(crate) fn for_round(self, floor: f64, used: usize) -> Self {
        let round = |tolerance: f64, max_iterations: usize| {
            (
                tolerance.max(floor),
                max_iterations.saturating_sub(used).max(1),
            )
        };
        match self {
            Self::ConjugateGradient {
                tolerance,
                max_iterations,
            } => {
                let (tolerance, max_iterations) = round(tolerance, max_iterations);
                Self::ConjugateGradient {
                    tolerance,
                    max_iterations,
                }
            }
            Self::TwoLevel {
                tolerance,
                max_iterations,
            } => {
                let (tolerance, max_iterations) = round(tolerance, max_iterations);
                Self::TwoLevel {
                    tolerance,
                    max_iterations,
                }
            }
            Self::Cholesky => Self::Cholesky,
        }
    }
}

/// What one solve of `K λ = r` did.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct Round {
    /// Conjugate-gradient iterations, or refinement steps of the Cholesky solve.
    pub(crate) iterations: usize,
    /// Stored entries of the Cholesky factor (of the coarsest level for the two-level solver).
    pub(crate) factor_nonzeros: usize,
    /// Heap bytes of the solver's work arrays.
    pub(crate) workspace_bytes: usize,
    /// Whether a conjugate gradient ended where its true residual stalled.
    pub(crate) stalled: bool,
}

/// The coarse level of a two-level build, kept for the rebuilds of moving particles: a stale
/// coarse level still gives a symmetric positive definite preconditioner, so it is reused until
/// the iteration count doubles against the build that made it.
#[derive(Clone, Default)]
pub(crate) struct Kept {
    #[cfg(feature = "sparse-cholesky")]
    coarse: Option<KeptCoarse>,
}

#[cfg(feature = "sparse-cholesky")]
#[derive(Clone)]
struct KeptCoarse {
    coarse: Arc<Coarse>,
    particles: usize,
    iterations: usize,
}

impl std::fmt::Debug for Kept {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let mut s = f.debug_struct("Kept");
        #[cfg(feature = "sparse-cholesky")]
        if let Some(k) = &self.coarse {
            s.field("particles", &k.particles)
                .field("iterations", &k.iterations);
        }
        s.finish_non_exhaustive()
    }
}

/// What a solver prepares once per build and reuses in every refinement round (the matrix
/// does not change between rounds).
pub(crate) struct Prepared {
    setup: Option<Setup>,
    /// Whether the coarse level came from [`Kept`].
    reused: bool,
}

enum Setup {
    /// The factor of the whole system.
    #[cfg(feature = "sparse-cholesky")]
    Cholesky(Box<Factor>),
    /// The coarse level (`None` for a grid too small to have one).
    #[cfg(feature = "sparse-cholesky")]
    TwoLevel(Option<Arc<Coarse>>),
}

impl Prepared {
    /// Nothing prepared yet, except for a warm-started (`warm`) two-level build of `particles`
    /// particles, which takes the coarse level `kept` from an earlier build of as many.
    pub(crate) fn new(solver: CorrectionSolver, warm: bool, kept: &Kept, particles: usize) -> Self {
        #[cfg(feature = "sparse-cholesky")]
        if let (CorrectionSolver::TwoLevel { .. }, true, Some(k)) = (solver, warm, &kept.coarse)
            && k.particles == particles
        {
            return Self {
                setup: Some(Setup::TwoLevel(Some(k.coarse.clone()))),
                reused: true,
            };
        }
        #[cfg(not(feature = "sparse-cholesky"))]
        let _ = (solver, warm, kept, particles);
        Self {
            setup: None,
            reused: false,
        }
    }

    /// Whether the two-level solver reuses the coarse level of an earlier build.
    pub(crate) fn reused_coarse_level(&self) -> bool {
        self.reused
    }

    /// Grids of the coarse hierarchy (0 without a coarse level).
    pub(crate) fn coarse_levels(&self) -> usize {
        match &self.setup {
            #[cfg(feature = "sparse-cholesky")]
            Some(Setup::TwoLevel(Some(c))) => c.levels(),
            _ => 0,
        }
    }

    /// After a build of `particles` particles in `iterations` iterations: keeps a coarse level
    /// built by it, or drops a reused one whose iteration count has doubled against the build
    /// that made it.
    pub(crate) fn keep(&self, kept: &mut Kept, particles: usize, iterations: usize) {
        #[cfg(feature = "sparse-cholesky")]
        match (&self.setup, self.reused, &kept.coarse) {
            (Some(Setup::TwoLevel(Some(c))), false, _) => {
                kept.coarse = Some(KeptCoarse {
                    coarse: c.clone(),
                    particles,
                    iterations,
                })
            }
            (_, true, Some(k)) if iterations > 2 * k.iterations => kept.coarse = None,
            _ => {}
        }
        #[cfg(not(feature = "sparse-cholesky"))]
        let _ = (kept, particles, iterations);
    }

    /// One solve of `K λ = r` by the chosen solver, from `lambda`, preparing the solver on the
    /// first call.
    pub(crate) fn solve_round<V: Vector>(
        &mut self,
        sys: &System<'_, '_, V>,
        options: &CorrectionOptions,
        lambda: &mut [f64],
    ) -> Result<Round, CorrectionError> {
        match options.solver {
            CorrectionSolver::ConjugateGradient {
                tolerance,
                max_iterations,
            } => {
                let cg =
                    conjugate_gradient(sys, lambda, tolerance, max_iterations, &mut |_, _| Ok(()))?;
                Ok(Round {
                    iterations: cg.iterations,
                    factor_nonzeros: 0,
                    // r, z, p, q and the preconditioner.
                    workspace_bytes: 4 * lambda.len() * 8 + sys.preconditioner_bytes(),
                    stalled: cg.stalled,
                })
            }
            CorrectionSolver::TwoLevel {
                tolerance,
                max_iterations,
            } => self.two_level(sys, tolerance, max_iterations, lambda),
            CorrectionSolver::Cholesky => self.cholesky(sys, lambda),
        }
    }

    /// The conjugate gradient preconditioned by the two-level cycle.
    #[cfg(feature = "sparse-cholesky")]
    fn two_level<V: Vector>(
        &mut self,
        sys: &System<'_, '_, V>,
        tolerance: f64,
        max_iterations: usize,
        lambda: &mut [f64],
    ) -> Result<Round, CorrectionError> {
        if self.setup.is_none() {
            self.setup = Some(Setup::TwoLevel(
                Coarse::build(sys, COARSE_RATIO)?.map(Arc::new),
            ));
        }
        let coarse = match self.setup.as_ref() {
            Some(Setup::TwoLevel(c)) => c.as_deref(),
            _ => None,
        };
        let mut scratch = coarse.map(|c| (c.scratch(), Cycle::new(lambda.len())));
        let cg = conjugate_gradient(sys, lambda, tolerance, max_iterations, &mut |r, z| match (
            coarse,
            scratch.as_mut(),
        ) {
            (Some(c), Some((s, cycle))) => cycle.apply(sys, c, s, r, z),
            _ => Ok(()),
        })?;
        let bytes = coarse.map_or(0, |c| c.memory_bytes() + lambda.len() * 8);
        Ok(Round {
            iterations: cg.iterations,
            factor_nonzeros: coarse.map_or(0, |c| c.factor_entries()),
            workspace_bytes: 4 * lambda.len() * 8 + sys.preconditioner_bytes() + bytes,
            stalled: cg.stalled,
        })
    }

    #[cfg(not(feature = "sparse-cholesky"))]
    fn two_level<V: Vector>(
        &mut self,
        _sys: &System<'_, '_, V>,
        _tolerance: f64,
        _max_iterations: usize,
        _lambda: &mut [f64],
    ) -> Result<Round, CorrectionError> {
        Err(CorrectionError::InvalidOption(
            "the two-level correction solver needs the `sparse-cholesky` feature of \
             rsph-correction; use the conjugate gradient"
                .into(),
        ))
    }

    /// The sparse Cholesky solve, the factor computed on the first call.
    #[cfg(feature = "sparse-cholesky")]
    fn cholesky<V: Vector>(
        &mut self,
        sys: &System<'_, '_, V>,
        lambda: &mut [f64],
    ) -> Result<Round, CorrectionError> {
        if self.setup.is_none() {
            self.setup = Some(Setup::Cholesky(Box::new(cholesky::factor(sys)?)));
        }
        let (steps, factor_nonzeros, workspace_bytes) = match self.setup.as_ref() {
            Some(Setup::Cholesky(f)) => cholesky::solve(sys, lambda, f)?,
            _ => unreachable!("the factor was just built"),
        };
        Ok(Round {
            iterations: steps,
            factor_nonzeros,
            workspace_bytes,
            stalled: false,
        })
    }

    #[cfg(not(feature = "sparse-cholesky"))]
    fn cholesky<V: Vector>(
        &mut self,
        _sys: &System<'_, '_, V>,
        _lambda: &mut [f64],
    ) -> Result<Round, CorrectionError> {
        Err(CorrectionError::InvalidOption(
            "the Cholesky correction solver needs the `sparse-cholesky` feature of \
             rsph-correction; use the conjugate gradient"
                .into(),
        ))
    }
}
