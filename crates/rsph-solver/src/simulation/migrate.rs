//! Moving particles in distributed runs: the share re-formed around the particles' new
//! positions whenever the neighbour lists are rebuilt (`crate::partition`, "Moving particles"
//! in `docs/scaling.md`), and after a restart.

use super::step::Src;
use super::{Simulation, Snapshot, Stage};
use crate::muscl::Slopes;
use crate::{Integrator, Reconstruction, SolverError};
use rsph_geometry::Vector;
use rsph_models::{Model, State};

impl<V: Vector, M: Model<V, P>, const P: usize> Simulation<V, M, P> {
    /// Before the lists of stage `src` are rebuilt: the owned particles migrate to the ranks
    /// whose ranges hold them, and the halo is formed again around the positions of `src`. The
    /// state and, from the second stage of a Runge–Kutta step, the stage being read travel with
    /// their particles; the other buffers are scratch and only change size.
    pub(super) fn redistribute(&mut self, src: Src) -> Result<(), SolverError> {
        let Some(part) = self.part.as_mut() else {
            return Ok(());
        };
        let buffers: Vec<&Stage<V, P>> = match src {
            Src::State => vec![&self.state],
            Src::Stage1 => vec![&self.state, &self.stages[1]],
        };
        let d = V::DIM;
        let stride = 1 + d + buffers.len() * (d + 1 + P);
        let from = buffers[buffers.len() - 1];
        let (mut records, mut work) = (Vec::new(), Vec::new());
        for i in (0..from.x.len()).filter(|&i| part.owned()[i]) {
            records.push(part.global(i) as f64);
            records.extend((0..d).map(|a| from.x[i].get(a)));
            for b in &buffers {
                pack(&mut records, b.x[i], b.w[i], &b.u[i]);
            }
            work.push(1 + self.geometry.neighbors.neighbors(i).len() as u64);
        }
        let count = buffers.len();
        let radius = self.geometry.radius;
        let records = part.redistribute(&self.domain, radius, &records, stride, &work)?;
        let targets: Vec<&mut Stage<V, P>> = match src {
            Src::State => vec![&mut self.state],
            Src::Stage1 => {
                let [_, s1] = &mut self.stages;
                vec![&mut self.state, s1]
            }
        };
        for (k, b) in targets.into_iter().enumerate().take(count) {
            let at = 1 + d + k * (d + 1 + P);
            unpack(&records, stride, at, b);
        }
        self.resize_scratch(records.len() / stride, src);
        Ok(())
    }

    /// The per-particle scratch buffers, for `n` local particles: the stage buffers that
    /// `src` does not read, the right-hand side and the MUSCL slopes.
    fn resize_scratch(&mut self, n: usize, src: Src) {
        for (k, s) in self.stages.iter_mut().enumerate() {
            let read = matches!(src, Src::Stage1) && k == 1;
            // Explicit Euler has no second buffer.
            let unused = k == 1 && self.options.integrator == Integrator::Euler;
            if read || unused {
                continue;
            }
            s.x.resize(n, V::ZERO);
            s.w.resize(n, 0.0);
            s.u.resize(n, [0.0; P]);
        }
        self.rhs.resize(n, [0.0; P]);
        if let Reconstruction::Muscl { limiter, bounded } = self.options.reconstruction {
            self.slopes = Some(Slopes::new(n, limiter, bounded));
        }
    }

    /// The part of the whole run's snapshot `snap` that this rank holds once the share is formed
    /// again around its reference positions (where the restored run builds its lists); the
    /// buffers take the new size.
    pub(super) fn redistribute_snapshot(
        &mut self,
        snap: Snapshot<V, P>,
    ) -> Result<Snapshot<V, P>, SolverError> {
        let Some(part) = self.part.as_mut() else {
            return Ok(snap);
        };
        // The record's search position is the reference position.
        let d = V::DIM;
        let stride = 1 + d + (d + 1 + P);
        let (mut records, mut work) = (Vec::new(), Vec::new());
        for i in (0..part.local().len()).filter(|&i| part.owned()[i]) {
            let g = part.global(i);
            records.push(g as f64);
            records.extend((0..d).map(|a| snap.reference_positions[g].get(a)));
            pack(
                &mut records,
                snap.positions[g],
                snap.volumes[g],
                &snap.states[g],
            );
            work.push(1 + self.geometry.neighbors.neighbors(i).len() as u64);
        }
        let radius = self.geometry.radius;
        let records = part.redistribute(&self.domain, radius, &records, stride, &work)?;
        let mut local = Stage {
            x: Vec::new(),
            w: Vec::new(),
            u: Vec::new(),
            flux: snap.boundary_flux,
        };
        unpack(&records, stride, 1 + d, &mut local);
        let reference = records
            .chunks_exact(stride)
            .map(|r| V::from_fn(|a| r[1 + a]))
            .collect();
        // `restore` replaces the state; the scratch buffers follow its new size.
        self.resize_scratch(local.x.len(), Src::State);
        Ok(Snapshot {
            positions: local.x,
            volumes: local.w,
            states: local.u,
            reference_positions: reference,
            ..snap
        })
    }
}

/// Appends one particle's `(x, w, u)` to a record.
pub(super) fn pack<V: Vector, const P: usize>(records: &mut Vec<f64>, x: V, w: f64, u: &State<P>) {
    records.extend((0..V::DIM).map(|a| x.get(a)));
    records.push(w);
    records.extend_from_slice(u);
}

/// Fills `s` with the `(x, w, u)` that start at value `at` of each record.
fn unpack<V: Vector, const P: usize>(
    records: &[f64],
    stride: usize,
    at: usize,
    s: &mut Stage<V, P>,
) {
    let d = V::DIM;
    let rows = records.chunks_exact(stride);
    s.x = rows.clone().map(|r| V::from_fn(|a| r[at + a])).collect();
    s.w = rows.clone().map(|r| r[at + d]).collect();
    s.u = rows
        .map(|r| std::array::from_fn::<f64, P, _>(|c| r[at + d + 1 + c]))
        .collect();
}
