//! Distributed runs (`docs/scaling.md`): one [`Simulation`](crate::Simulation) per rank on the
//! particles it owns and their halo ([`rsph_geometry::Decomposition`]), the halo's states
//! exchanged before every stage, and every global quantity (the CFL step, the checks of a step,
//! the diagnostics) reduced over the owned particles.
//!
//! The transport is a [`Communicator`]: MPI in the `rsph` command line (feature `mpi`), threads
//! in the tests. Nothing here depends on either.
//!
//! Why the states of a rank's own particles are bitwise those of the serial run: the local
//! numbering keeps the global order, so a neighbour list built on the local particles lists
//! every owned particle's neighbours in the global order; a halo of two neighbour hops holds
//! every neighbour `j` of an owned particle with all of `j`'s neighbours, so `B_j`, the MUSCL
//! slopes and the local bounds of `j` are computed from the same numbers in the same order as
//! in the serial run; and the time step is a minimum, exact under any reduction order.

mod redistribute;
pub use redistribute::REPARTITION_IMBALANCE;

use rsph_geometry::{
    Decomposition, Domain, GeometryError, LocalSet, NeighborList, ParticleSet, Vector, morton_key,
};
use rsph_kernels::Kernel;
use rsph_models::State;
use std::sync::Arc;

/// The neighbour hops a rank's halo spans: the pair vectors of an owned particle's pairs read
/// `B_j` of its neighbours, and the MUSCL slopes of its neighbours read theirs
/// (module documentation).
pub const HALO_DEPTH: usize = 2;

/// Point-to-point exchanges and reductions between the ranks of a run.
///
/// Every rank calls every method in the same sequence (they are collective); the
/// implementation may block until the peers have called it too.
pub trait Communicator: Send + Sync {
    /// This rank, `0..size()`.
    fn rank(&self) -> usize;
    /// Number of ranks.
    fn size(&self) -> usize;
    /// Sends each `send[k].1` to rank `send[k].0` and fills each `receive[k].1` with what rank
    /// `receive[k].0` sends this one, the lengths agreeing with the peers'; returns once every
    /// receive is complete.
    fn exchange(&self, send: &[(usize, &[f64])], receive: &mut [(usize, &mut [f64])]);
    /// Replaces `values` by their sum over the ranks, entry by entry.
    fn sum(&self, values: &mut [f64]);
    /// Replaces `values` by their minimum over the ranks, entry by entry.
    fn min(&self, values: &mut [f64]);
    /// Replaces `values` by their maximum over the ranks, entry by entry.
    fn max(&self, values: &mut [f64]);
    /// On rank 0, every rank's `values` one after the other in rank order (the lengths may
    /// differ); empty on the other ranks.
    fn gather(&self, values: &[f64]) -> Vec<f64>;
}

/// One rank's share of a distributed run: its [`LocalSet`] and the [`Communicator`], with the
/// buffers of the halo exchange.
pub struct Part {
    local: LocalSet,
    comm: Arc<dyn Communicator>,
    send: Vec<Vec<f64>>,
    receive: Vec<Vec<f64>>,
    /// The work of each rank, for the imbalance.
    imbalance: f64,
    /// Particles of the whole run.
    total: usize,
    /// Halo exchanges so far, and the wall time spent in them (packing, transport, unpacking).
    exchanges: usize,
    exchange_time: std::time::Duration,
    /// The Morton keys where the ranks' ranges start, from rank 1 on (moving particles:
    /// `redistribute`); empty until known.
    cuts: Vec<u64>,
    /// Redistributions of moving particles so far, how many cut the ranges again, and the
    /// wall time they took.
    redistributions: usize,
    repartitions: usize,
    redistribution_time: std::time::Duration,
}

impl std::fmt::Debug for Part {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Part")
            .field("rank", &self.comm.rank())
            .field("size", &self.comm.size())
            .field("held", &self.local.len())
            .field("owned", &self.local.owned_len())
            .finish()
    }
}

impl Part {
    /// Decomposes the whole particle set (every rank passes the same one) over the ranks of
    /// `comm` and returns this rank's particles, owned and halo, with its share. The pieces are
    /// weighted by the number of neighbours within `kernel`'s support (the list the run
    /// builds for fixed particles of uniform width).
    ///
    /// # Errors
    /// [`GeometryError::Decomposition`] for more ranks than particles, and the errors of the
    /// neighbour search.
    pub fn split<V: Vector>(
        domain: &Domain<V>,
        kernel: &Kernel,
        set: &ParticleSet<V>,
        comm: Arc<dyn Communicator>,
    ) -> Result<(ParticleSet<V>, Self), GeometryError> {
        let x: Vec<V> = set.positions().iter().map(|&x| domain.wrap(x)).collect();
        let list = NeighborList::build(domain, &x, kernel.support_radius())?;
        Self::split_with_list(domain, set, &list, comm)
    }

    /// As [`Part::split`], with the neighbour lists `list` of the whole set: the pieces are
    /// weighted by its pair counts and the halo spans [`HALO_DEPTH`] hops of it, so it must
    /// hold every pair the run's lists hold (with per-particle kernel widths, the widened
    /// pairs).
    ///
    /// # Errors
    /// [`GeometryError::Decomposition`] for more ranks than particles.
    pub fn split_with_list<V: Vector>(
        domain: &Domain<V>,
        set: &ParticleSet<V>,
        list: &NeighborList,
        comm: Arc<dyn Communicator>,
    ) -> Result<(ParticleSet<V>, Self), GeometryError> {
        let x: Vec<V> = set.positions().iter().map(|&x| domain.wrap(x)).collect();
        let d = Decomposition::new(domain, &x, list, comm.size())?;
        let local = d.local(comm.rank(), list, HALO_DEPTH);
        let positions = local
            .global
            .iter()
            .map(|&g| set.positions()[g as usize])
            .collect();
        let volumes = local
            .global
            .iter()
            .map(|&g| set.volumes()[g as usize])
            .collect();
        let mut part = Self::new(local, comm, d.imbalance(), x.len());
        // Where each rank's piece starts along the curve: the ranges moving particles keep.
        part.cuts = (1..d.ranks())
            .map(|r| {
                let first = d
                    .owned(r)
                    .iter()
                    .map(|&g| morton_key(domain, x[g as usize]));
                first.min().expect("every rank owns a particle")
            })
            .collect();
        Ok((ParticleSet::new(positions, volumes)?, part))
    }

    /// The share `local` of this rank (`comm.rank()`) of a run of `total` particles, with its
    /// transport; `imbalance` is the decomposition's ([`Decomposition::imbalance`]).
    pub fn new(local: LocalSet, comm: Arc<dyn Communicator>, imbalance: f64, total: usize) -> Self {
        Self {
            total,
            exchanges: 0,
            exchange_time: std::time::Duration::ZERO,
            send: local.send.iter().map(|_| Vec::new()).collect(),
            receive: local.receive.iter().map(|_| Vec::new()).collect(),
            local,
            comm,
            imbalance,
            cuts: Vec::new(),
            redistributions: 0,
            repartitions: 0,
            redistribution_time: std::time::Duration::ZERO,
        }
    }

    /// This rank's particles and exchange lists.
    pub fn local(&self) -> &LocalSet {
        &self.local
    }
    /// Whether each local particle is owned by this rank.
    pub fn owned(&self) -> &[bool] {
        &self.local.owned
    }
    /// The transport.
    pub fn communicator(&self) -> &Arc<dyn Communicator> {
        &self.comm
    }
    /// Particles of the whole run.
    pub fn total(&self) -> usize {
        self.total
    }
    /// Whether this is rank 0, which writes what is written once.
    pub fn is_root(&self) -> bool {
        self.comm.rank() == 0
    }
    /// The global index of local particle `i`.
    pub fn global(&self, i: usize) -> usize {
        self.local.global[i] as usize
    }
    /// `max_r work_r / mean_r work_r` of the decomposition (for moving particles, of the last
    /// redistribution).
    pub fn imbalance(&self) -> f64 {
        self.imbalance
    }
    /// Bytes sent and messages per halo exchange of `P` components, from this rank.
    pub fn halo_traffic(&self, components: usize) -> (usize, usize) {
        let values: usize = self.local.send.iter().map(|(_, l)| l.len()).sum();
        (values * components * 8, self.local.send.len())
    }

    /// Redistributions of moving particles so far (one per neighbour rebuild), how many of
    /// them cut the Morton curve again ([`REPARTITION_IMBALANCE`]), and the wall time they
    /// took on this rank, seconds (waiting for the peers included).
    pub fn redistributions(&self) -> (usize, usize, f64) {
        (
            self.redistributions,
            self.repartitions,
            self.redistribution_time.as_secs_f64(),
        )
    }

    /// Halo exchanges so far and the wall time they took on this rank, seconds (waiting for
    /// the peers included).
    pub fn exchange_time(&self) -> (usize, f64) {
        (self.exchanges, self.exchange_time.as_secs_f64())
    }

    /// Overwrites the halo's states with their owners'.
    pub(crate) fn exchange<const P: usize>(&mut self, u: &mut [State<P>]) {
        let start = std::time::Instant::now();
        for ((_, list), buf) in self.local.send.iter().zip(&mut self.send) {
            buf.clear();
            buf.extend(list.iter().flat_map(|&l| u[l as usize]));
        }
        for ((_, list), buf) in self.local.receive.iter().zip(&mut self.receive) {
            buf.resize(list.len() * P, 0.0);
        }
        let send: Vec<(usize, &[f64])> = self
            .local
            .send
            .iter()
            .zip(&self.send)
            .map(|((q, _), b)| (*q, &b[..]))
            .collect();
        let mut receive: Vec<(usize, &mut [f64])> = self
            .local
            .receive
            .iter()
            .zip(&mut self.receive)
            .map(|((q, _), b)| (*q, &mut b[..]))
            .collect();
        self.comm.exchange(&send, &mut receive);
        for ((_, list), buf) in self.local.receive.iter().zip(&self.receive) {
            for (&l, v) in list.iter().zip(buf.chunks_exact(P)) {
                u[l as usize].copy_from_slice(v);
            }
        }
        self.exchanges += 1;
        self.exchange_time += start.elapsed();
    }

    pub(crate) fn sum(&self, x: f64) -> f64 {
        let mut v = [x];
        self.comm.sum(&mut v);
        v[0]
    }
    pub(crate) fn min(&self, x: f64) -> f64 {
        let mut v = [x];
        self.comm.min(&mut v);
        v[0]
    }
    pub(crate) fn max(&self, x: f64) -> f64 {
        let mut v = [x];
        self.comm.max(&mut v);
        v[0]
    }

    /// The smallest global index of the particles flagged on any rank (local indices), if any.
    pub(crate) fn first(&self, local: Option<usize>) -> Option<usize> {
        let g = self.min(local.map_or(f64::INFINITY, |i| self.global(i) as f64));
        g.is_finite().then_some(g as usize)
    }

    /// The position of global particle `g` (held by its owner), on every rank.
    pub(crate) fn position_of<V: Vector>(&self, g: usize, positions: &[V]) -> [f64; 3] {
        let mut x = [0.0; 3];
        if let Ok(i) = self.local.global.binary_search(&(g as u32))
            && self.local.owned[i]
        {
            x = positions[i].to_array3();
        }
        self.comm.sum(&mut x);
        x
    }
}

/// The particles within one hop of the `owned` ones in `list`, themselves included: where a
/// stage needs the MUSCL slopes, since the right-hand side is computed on the owned particles
/// only (the halo's would be discarded: the next exchange overwrites its states). The lists are
/// symmetric, so the gather `owned_j ∨ ∃ i ∈ N(j): owned_i` is that set.
pub(crate) fn near(owned: &[bool], list: &NeighborList) -> Vec<bool> {
    use rayon::prelude::*;
    (0..owned.len())
        .into_par_iter()
        .with_min_len(rsph_operators::MIN_LEN)
        .map(|j| owned[j] || list.neighbors(j).iter().any(|&i| owned[i as usize]))
        .collect()
}

/// One rank's part of a global reduction: `sum` adds up over the ranks, `min` and `max` take
/// the extremes.
pub(crate) fn reduce(part: Option<&Part>, sum: &mut [f64], min: &mut [f64], max: &mut [f64]) {
    if let Some(p) = part {
        p.comm.sum(sum);
        p.comm.min(min);
        p.comm.max(max);
    }
}
