//! The time integration of a [`Simulation`]: advancing to a time with the CFL step, explicit
//! Euler (the paper's integrator, Lanson & Vila 2005, eq. (8) with the corrections of
//! `docs/theory.md` §6) and the SSP Runge–Kutta schemes as convex combinations of Euler steps.

use super::{GROWTH_LIMIT, Simulation, Stage, largest, rebuild_due, refresh_geometry};
use crate::boundary::BoundaryFlux;
use crate::partition::Part;
use crate::{Integrator, PairCorrection, SolverError, scheme};
use rayon::prelude::*;
use rsph_geometry::{Domain, Vector};
use rsph_models::Model;
use rsph_operators::MIN_LEN;

impl<V: Vector, M: Model<V, P>, const P: usize> Simulation<V, M, P> {
    /// Advances to `t_end` with `Δt = (t_end − t) / ceil((t_end − t) / Δt_cfl)` re-evaluated at
    /// each step, so the final time is hit exactly; `on_step` runs after every step.
    /// Models where nothing propagates and nothing moves need [`SolverOptions::max_dt`].
    ///
    /// # Errors
    /// [`SolverError::NonFinite`] when a step produces a NaN or infinity, and
    /// [`SolverError::Growth`] when it makes the state grow past [`crate::GROWTH_LIMIT`] times
    /// its initial size (the state is left at the last good step in both cases), geometry errors for moving particles, and
    /// [`SolverError::InvalidOption`] for `t_end` before the current time.
    pub fn advance_to(
        &mut self,
        t_end: f64,
        on_step: impl FnMut(&Self),
    ) -> Result<(), SolverError> {
        self.advance_steps(t_end, usize::MAX, on_step).map(|_| ())
    }

    /// As [`Simulation::advance_to`], but takes at most `max_steps` steps; returns the number
    /// taken. The step sizes are the same as those of an uninterrupted `advance_to`.
    ///
    /// # Errors
    /// As [`Simulation::advance_to`].
    pub fn advance_steps(
        &mut self,
        t_end: f64,
        max_steps: usize,
        mut on_step: impl FnMut(&Self),
    ) -> Result<usize, SolverError> {
        if !(t_end.is_finite() && t_end >= self.time) {
            return Err(SolverError::InvalidOption(format!(
                "final time {t_end} is before the current time {}",
                self.time
            )));
        }
        let mut taken = 0;
        while self.time < t_end && taken < max_steps {
            let remaining = t_end - self.time;
            let dt_cfl = self.stable_time_step().min(self.options.max_dt);
            if !(dt_cfl.is_finite() && dt_cfl > 0.0) {
                return Err(SolverError::InvalidOption(format!(
                    "no finite time step at t = {}: nothing propagates; set a maximum time step",
                    self.time
                )));
            }
            // Tolerance 1e-9 so that round-off in `remaining` never adds a step.
            let steps_left = ((remaining / dt_cfl) - 1e-9).ceil().max(1.0);
            let dt = remaining / steps_left;
            self.step(dt)?;
            if steps_left <= 1.0 {
                self.time = t_end;
                self.last.time = t_end;
            }
            taken += 1;
            on_step(self);
        }
        Ok(taken)
    }

    /// One step of size `dt` of the chosen integrator.
    ///
    /// # Errors
    /// [`SolverError::NonFinite`], [`SolverError::Growth`] (the state stays at the last good
    /// step); geometry and
    /// renormalization errors when particles move.
    pub fn step(&mut self, dt: f64) -> Result<(), SolverError> {
        if !(dt.is_finite() && dt > 0.0) {
            return Err(SolverError::InvalidOption(format!(
                "time step {dt} is not finite and positive"
            )));
        }
        if matches!(self.options.pair_correction, PairCorrection::Consistent(_))
            && self.geometry.pairs.is_none()
        {
            let message = match (0..V::DIM).find(|&a| !self.domain.is_periodic(a)) {
                Some(axis) => format!(
                    "the consistent pair coefficients of a box whose axis {axis} is not \
                     periodic need the conditions on its faces (Simulation::with_boundary)"
                ),
                None => "no pair of particles reaches across a seam of the periodic box: the \
                         set is bounded, and its consistent pair coefficients need the \
                         conditions on its boundary (Simulation::with_boundary with a region)"
                    .to_owned(),
            };
            return Err(SolverError::BadOption {
                option: "pair_correction",
                message,
            });
        }
        let t = self.time;
        let err2_now = self.last.l2_error_squared;
        match self.options.integrator {
            Integrator::Euler => {
                self.euler(Src::State, t, dt)?;
                self.commit(dt)?;
            }
            Integrator::SspRk2 => {
                // u1 = E(u^n); u^{n+1} = ½ u^n + ½ E(u1)   (Shu & Osher's SSP-RK2).
                self.euler(Src::State, t, dt)?;
                self.stages.swap(0, 1);
                self.euler(Src::Stage1, t + dt, dt)?;
                self.combine(0.5, dt)?;
            }
            Integrator::SspRk3 => {
                // u1 = E(u^n); u2 = ¾ u^n + ¼ E(u1); u^{n+1} = ⅓ u^n + ⅔ E(u2)   (SSP-RK3).
                self.euler(Src::State, t, dt)?;
                self.stages.swap(0, 1);
                self.euler(Src::Stage1, t + dt, dt)?;
                self.combine_into_stage1(0.75);
                self.euler(Src::Stage1, t + 0.5 * dt, dt)?;
                self.combine(1.0 / 3.0, dt)?;
            }
        }
        if let Some(e2) = err2_now {
            self.spacetime_error_squared += dt * e2;
        }
        self.time = t + dt;
        self.step += 1;
        self.refresh_diagnostics();
        Ok(())
    }

    /// One explicit Euler step of the full scheme from `src` at time `t`, written to
    /// `stages[0]` (Lanson & Vila 2005, eq. (8), corrected as in `docs/theory.md` §6):
    /// `x' = x + Δt a`, `w' = w (1 + Δt div a)`, `w' u' = w u + Δt w (−R + S − B0 u)`.
    fn euler(&mut self, src: Src, t: f64, dt: f64) -> Result<(), SolverError> {
        if let Some(part) = &mut self.part {
            // The halo's states are the owners': everything of an owned particle is then
            // computed from the serial run's numbers (`crate::partition`).
            part.exchange(match src {
                Src::State => &mut self.state.u,
                Src::Stage1 => &mut self.stages[1].u,
            });
        }
        if self.moving {
            let (domain, kernel, part) = (&self.domain, &self.kernel, self.part.as_ref());
            let rebuild = rebuild_due(
                domain,
                kernel,
                src.of(&self.state, &self.stages),
                &self.geometry,
                part,
            );
            if rebuild && self.part.is_some() {
                // The particles migrate and the halo follows them (`crate::partition`).
                self.redistribute(src)?;
            }
            refresh_geometry(
                &self.domain,
                &self.kernel,
                src.of(&self.state, &self.stages),
                &mut self.geometry,
                &self.options,
                (self.part.as_ref(), rebuild),
            )?;
        }
        if let Some(part) = &self.part
            && self.geometry.near.is_empty()
        {
            self.geometry.near = crate::partition::near(part.owned(), &self.geometry.neighbors);
        }
        let from = src.of(&self.state, &self.stages);
        let p = self.geometry.particles(&self.domain, &self.kernel, from);
        let fr = self.geometry.pairs(p);
        // A distributed stage computes the right-hand sides of the owned particles and the
        // slopes they read (`crate::partition::near`).
        let owned = self.part.as_ref().map(Part::owned);
        let near = owned.map(|_| &self.geometry.near[..]);
        let (model, out) = (&self.model, (&mut self.rhs[..], owned));
        if let Some(slopes) = &mut self.slopes {
            match &self.fixed_pairs {
                Some(fx) => fx.slopes(&fr, (&from.u, near), slopes),
                None => slopes.compute(&fr, (&from.u, near)),
            }
            if let (Some(c), Some((exterior, vectors))) =
                (&self.conditions, &self.geometry.boundary)
            {
                let particles = (&from.x[..], &from.w[..]);
                c.reconstruct(model, exterior, vectors, slopes, t, particles, &from.u);
            }
        }
        // The pair cache exists only for models without a closed form; the condition is a
        // constant, so the cache's loops are compiled for those models only.
        if M::CLOSED_FORM {
            match (&mut self.fixed_pairs, &self.slopes) {
                (Some(fx), None) => fx.rhs(&fr, model, &scheme::Constant, t, &from.u, out),
                (Some(fx), Some(slopes)) => fx.rhs(&fr, model, slopes, t, &from.u, out),
                (None, None) => scheme::rhs(&fr, model, &scheme::Constant, t, &from.u, out),
                (None, Some(slopes)) => scheme::rhs(&fr, model, slopes, t, &from.u, out),
            }
        } else {
            match (&self.pair_cache, &self.slopes) {
                (Some(cache), None) => cache.rhs(&fr, model, &scheme::Constant, t, &from.u, out),
                (None, None) => scheme::rhs(&fr, model, &scheme::Constant, t, &from.u, out),
                (Some(cache), Some(slopes)) => cache.rhs(&fr, model, slopes, t, &from.u, out),
                (None, Some(slopes)) => scheme::rhs(&fr, model, slopes, t, &from.u, out),
            }
        }
        let flux = match (&mut self.conditions, &self.geometry.boundary) {
            (Some(c), Some((exterior, vectors))) => {
                if self.moving {
                    // The boundary particles change with the boundary vectors.
                    c.invalidate();
                }
                let slopes = self.slopes.as_ref();
                let particles = (&from.x[..], &from.w[..]);
                Some(c.apply(
                    &self.model,
                    exterior,
                    vectors,
                    slopes,
                    t,
                    particles,
                    &from.u,
                    &mut self.rhs,
                    self.part.as_ref().map(Part::owned),
                ))
            }
            _ => None,
        };
        let flux = match (flux, &self.part) {
            (Some(mut f), Some(part)) => {
                f.energy = part.sum(f.energy);
                part.communicator().sum(&mut f.mass);
                Some(f)
            }
            (f, _) => f,
        };
        let (from, out) = match src {
            Src::State => (&self.state, &mut self.stages[0]),
            Src::Stage1 => {
                let [a, b] = &mut self.stages;
                (&*b, a)
            }
        };
        if let Some(f) = flux {
            out.flux = from.flux.add(dt, &f);
        }
        let model = &self.model;
        let domain = &self.domain;
        let rhs = &self.rhs;
        if !self.moving {
            // Fixed particles: every buffer holds the same x and w, only u changes.
            out.u
                .par_iter_mut()
                .with_min_len(MIN_LEN)
                .zip(&from.u)
                .zip(rhs)
                .for_each(|((u, ui), l)| *u = std::array::from_fn(|k| ui[k] + dt * l[k]));
            return Ok(());
        }
        out.u
            .par_iter_mut()
            .zip(out.x.par_iter_mut())
            .zip(out.w.par_iter_mut())
            .with_min_len(MIN_LEN)
            .enumerate()
            .for_each(|(i, ((u, x), w))| {
                let (xi, wi, ui) = (from.x[i], from.w[i], from.u[i]);
                let l = rhs[i];
                let mut factor = 1.0;
                if let Some((a, div)) = model.transport(xi, t) {
                    *x = domain.wrap(xi + a * dt);
                    factor = 1.0 + dt * div;
                } else {
                    *x = xi;
                }
                *w = wi * factor;
                // w' u' = w (u + Δt L)  ⇒  u' = (u + Δt L) / (1 + Δt div a).
                *u = std::array::from_fn(|k| (ui[k] + dt * l[k]) / factor);
            });
        Ok(())
    }

    /// `stages[1] ← c state + (1 − c) stages[0]` in the conserved variables `(x, w, w u)`.
    fn combine_into_stage1(&mut self, c: f64) {
        let [s0, s1] = &mut self.stages;
        convex(&self.domain, self.moving, c, &self.state, s0, s1);
    }

    /// `state ← c state + (1 − c) stages[0]`, checked as by [`Simulation::commit`].
    fn combine(&mut self, c: f64, dt: f64) -> Result<(), SolverError> {
        let [s0, s1] = &mut self.stages;
        convex(&self.domain, self.moving, c, &self.state, s0, s1);
        self.stages.swap(0, 1);
        self.commit(dt)
    }

    /// Makes `stages[0]`, the result of a step of size `dt`, the current state after checking
    /// that it is finite and has not grown past [`GROWTH_LIMIT`] times the initial state.
    fn commit(&mut self, dt: f64) -> Result<(), SolverError> {
        let s = &self.stages[0];
        let owned = self.part.as_ref().map(Part::owned);
        let mine = |i: usize| owned.is_none_or(|o| o[i]);
        let bad =
            s.u.par_iter()
                .enumerate()
                .position_first(|(i, ui)| mine(i) && !ui.iter().all(|c| c.is_finite()))
                .or_else(|| {
                    // Fixed particles keep the weights they were checked with at setup.
                    let weights = if self.moving { &s.w[..] } else { &[] };
                    weights
                        .par_iter()
                        .position_first(|w| !(w.is_finite() && *w > 0.0))
                });
        let bad = match &self.part {
            Some(part) => part.first(bad),
            None => bad,
        };
        if let Some(i) = bad {
            return Err(SolverError::NonFinite {
                step: self.step + 1,
                time: self.time,
                particle: i,
                position: self.position_of(i),
                cause: self.time_step_bounds().likely_cause(dt),
            });
        }
        let (magnitude, i) = largest(&s.u, self.part.as_ref());
        if self.scale == 0.0 {
            // Zero initial data: the first state that is not zero sets the scale.
            self.scale = magnitude;
        } else if magnitude > GROWTH_LIMIT * self.scale {
            return Err(SolverError::Growth {
                step: self.step + 1,
                time: self.time,
                particle: i,
                position: self.position_of(i),
                magnitude,
                reference: self.scale,
                cause: self.time_step_bounds().likely_cause(dt),
            });
        }
        std::mem::swap(&mut self.state, &mut self.stages[0]);
        Ok(())
    }

    /// The position of particle `i` (global index) before the step, for error messages.
    fn position_of(&self, i: usize) -> String {
        match &self.part {
            None => format!("{:?}", self.state.x[i]),
            Some(part) => {
                let x = part.position_of(i, &self.state.x);
                format!("{:?}", &x[..V::DIM])
            }
        }
    }
}

/// Which buffer an Euler stage starts from.
#[derive(Clone, Copy)]
pub(super) enum Src {
    State,
    Stage1,
}

impl Src {
    /// The buffer a stage from `self` reads: the state, or `stages[1]`.
    fn of<'a, V: Vector, const P: usize>(
        self,
        state: &'a Stage<V, P>,
        stages: &'a [Stage<V, P>; 2],
    ) -> &'a Stage<V, P> {
        match self {
            Src::State => state,
            Src::Stage1 => &stages[1],
        }
    }
}

/// `out ← c a + (1 − c) b` in `(x, w, w u)`; positions along the minimum image from `a`. Fixed
/// particles keep their `x` and `w` (the same in every buffer) exactly: `u ← c u_a + (1 − c) u_b`.
fn convex<V: Vector, const P: usize>(
    domain: &Domain<V>,
    moving: bool,
    c: f64,
    a: &Stage<V, P>,
    b: &Stage<V, P>,
    out: &mut Stage<V, P>,
) {
    out.flux = BoundaryFlux::convex(c, &a.flux, &b.flux);
    if !moving {
        out.u
            .par_iter_mut()
            .with_min_len(MIN_LEN)
            .zip(&a.u)
            .zip(&b.u)
            .for_each(|((u, ua), ub)| *u = std::array::from_fn(|k| c * ua[k] + (1.0 - c) * ub[k]));
        return;
    }
    out.u
        .par_iter_mut()
        .zip(out.x.par_iter_mut())
        .zip(out.w.par_iter_mut())
        .with_min_len(MIN_LEN)
        .enumerate()
        .for_each(|(i, ((u, x), w))| {
            let (wa, wb) = (a.w[i], b.w[i]);
            let wn = c * wa + (1.0 - c) * wb;
            *x = domain.wrap(a.x[i] + domain.displacement(b.x[i], a.x[i]) * (1.0 - c));
            *u = std::array::from_fn(|k| (c * wa * a.u[i][k] + (1.0 - c) * wb * b.u[i][k]) / wn);
            *w = wn;
        });
}
