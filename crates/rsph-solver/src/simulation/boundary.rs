//! Boundary conditions of a [`Simulation`] (`docs/theory.md` §12): setting them up on the faces
//! of the box, and what the run reports of them.

use super::Simulation;
use crate::PairCorrection;
use crate::SolverError;
use crate::boundary::{Boundary, BoundaryFlux, Conditions};
use rsph_geometry::Vector;
use rsph_models::Model;
use rsph_operators::{BoundaryVectors, CurvedBoundary, Exterior};

impl<V: Vector, M: Model<V, P>, const P: usize> Simulation<V, M, P> {
    /// Puts boundary conditions on the faces of the box (`docs/theory.md` §12): the particles
    /// near a face are mirrored across it, the renormalization gains the exterior part of `E_i`
    /// from the images, the particles next to a face get their boundary vectors, and the step
    /// adds the boundary brackets. Every face of
    /// [`Domain::faces`] needs exactly one condition.
    ///
    /// # Errors
    /// [`SolverError::BadOption`] (option `boundary`) for a face without a condition, a
    /// condition on a periodic axis, data missing or given where the condition takes none, a
    /// condition the model does not have, moving particles whose transport field crosses a
    /// face, or the consistent pair coefficients with both box faces and a curved boundary;
    /// renormalization errors. In a distributed run with the consistent pair coefficients
    /// they are solved again on the whole set, with the boundary ([`Simulation::new_distributed`]).
    pub fn with_boundary(mut self, boundary: Boundary<V, P>) -> Result<Self, SolverError> {
        let conditions = Conditions::new(boundary, &self.domain, &self.model)?;
        let bad = |message: String| SolverError::BadOption {
            option: "boundary",
            message,
        };
        if let Some(region) = &conditions.region {
            if self.moving {
                return Err(bad(
                    "moving particles in a region with curved boundaries are not available: \
                     the particles must be fixed"
                        .into(),
                ));
            }
            if let Some(i) = self.state.x.iter().position(|&x| !region.contains(x)) {
                return Err(bad(format!(
                    "particle {i} at {:?} is outside the region",
                    self.state.x[i].to_array3()
                )));
            }
            if matches!(self.options.pair_correction, PairCorrection::Consistent(_))
                && !self.domain.faces().is_empty()
            {
                return Err(bad(
                    "the consistent pair coefficients with both box faces and curved \
                     boundaries are not available: make the box periodic (the shapes then \
                     bound the region) or use the paper's pair vectors"
                        .into(),
                ));
            }
            self.geometry.curved = Some(CurvedBoundary::new(
                region,
                self.kernel.smoothing_length() / 3.0,
            ));
        }
        let mut exterior = Exterior::new(&self.domain);
        if self.slopes.is_some() {
            exterior = exterior.with_image_neighbours(conditions.valued_faces());
        }
        // A share of a distributed run with the consistent coefficients: they are solved on
        // the whole set again, now with the boundary, as the serial run solves them.
        let whole = match &self.whole_set {
            Some(set) => Some(super::Geometry::whole(
                &self.domain,
                &self.kernel,
                set,
                &self.options,
                self.moving,
                Some((exterior.clone(), self.geometry.curved.clone())),
            )?),
            None => None,
        };
        self.geometry.boundary = Some((exterior, BoundaryVectors::default()));
        self.renormalize_with(whole.as_ref())?;
        if self.moving {
            self.check_tangential_transport()?;
        }
        self.conditions = Some(conditions);
        self.fixed_geometry();
        Ok(self)
    }

    /// Moving particles with boundaries: the transport field must be tangential at the
    /// boundary points (checked at the current time).
    fn check_tangential_transport(&self) -> Result<(), SolverError> {
        let Some((exterior, vectors)) = &self.geometry.boundary else {
            return Ok(());
        };
        for e in vectors.entries().iter().filter(|e| !vectors.is_curved(e)) {
            let face = exterior.faces()[e.face];
            if let Some((a, _)) = self.model.transport(e.point, self.time) {
                let an = a.get(face.axis);
                if an.abs() > 1e-12 * a.norm().max(1.0) {
                    return Err(SolverError::BadOption {
                        option: "boundary",
                        message: format!(
                            "the particles move across face '{face}' (transport {a:?} at {:?}): moving particles need a transport field tangential to every face",
                            e.point
                        ),
                    });
                }
            }
        }
        Ok(())
    }

    /// What has left the box through its faces since `t = 0`: `∫ Σ_i w_i β_i dt` per
    /// component (so that `Σ_i w_i u_i` plus it is conserved when `S = 0`, `B0 = 0`) and the
    /// energy, integrated by the time integrator of the run; `None` without boundaries.
    pub fn boundary_flux(&self) -> Option<BoundaryFlux<P>> {
        self.conditions.as_ref().map(|_| self.state.flux)
    }

    /// The boundary points with their normals, areas and conditions, for output; `None`
    /// without boundaries.
    pub fn boundary_points(&self) -> Option<crate::BoundaryPoints> {
        let (_, vectors) = self.geometry.boundary.as_ref()?;
        let kinds = &self.conditions.as_ref()?.kinds;
        let mut out = crate::BoundaryPoints::default();
        for (i, e) in vectors.particles().zip(vectors.entries()) {
            out.points.push(e.point.to_array3());
            out.normals.push((e.b * (1.0 / e.len)).to_array3());
            out.areas.push(2.0 * self.state.w[i] * e.len);
            out.particles.push(i as u32);
            out.faces
                .push(self.conditions.as_ref()?.names[e.face].clone());
            out.conditions.push(kinds[e.face]);
        }
        Some(out)
    }

    /// The boundary vectors in use, with boundaries.
    pub fn boundary_vectors(&self) -> Option<&BoundaryVectors<V>> {
        self.geometry.boundary.as_ref().map(|(_, v)| v)
    }
}
