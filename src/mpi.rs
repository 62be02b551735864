//! The MPI transport of distributed runs (cargo feature `mpi`, through the `mpi` crate over
//! the system's MPI library): `mpirun -np 4 rsph run config.toml` runs one rank per process
//! (`docs/scaling.md`).
//!
//! The halo exchange posts every receive and every send at once (non-blocking) and waits for
//! all of them; the reductions are `MPI_Allreduce`, the gather of a checkpoint
//! `MPI_Gatherv` to rank 0.

use mpi::collective::SystemOperation;
use mpi::datatype::PartitionMut;
use mpi::environment::Universe;
use mpi::topology::SimpleCommunicator;
use mpi::traits::*;
use mpi::{Count, Threading};
use rsph_solver::Communicator as Transport;
use std::sync::{Arc, Mutex};

/// The MPI world as a [`rsph_solver::Communicator`]. MPI is initialised with
/// `MPI_THREAD_SERIALIZED` and every call goes through one lock, so calls from any thread
/// never overlap: that is what makes sharing it between threads sound.
pub struct Mpi {
    world: Mutex<SimpleCommunicator>,
    rank: usize,
    size: usize,
}

// SAFETY: the communicator handle is only used under the lock, and MPI was initialised with
// (at least) `Threading::Serialized`, which allows calls from any thread one at a time.
unsafe impl Send for Mpi {}
// SAFETY: as for `Send`: every use goes through the mutex.
unsafe impl Sync for Mpi {}

/// An initialised MPI environment: finalised when dropped.
pub struct Environment {
    _universe: Universe,
    /// The world communicator.
    pub world: Arc<Mpi>,
}

/// Initialises MPI.
///
/// # Errors
/// MPI was initialised already, or the library does not provide `MPI_THREAD_SERIALIZED`.
pub fn initialize() -> anyhow::Result<Environment> {
    let (universe, threading) = mpi::initialize_with_threading(Threading::Serialized)
        .ok_or_else(|| anyhow::anyhow!("MPI is initialised already"))?;
    if threading < Threading::Serialized {
        anyhow::bail!(
            "the MPI library provides the threading level {threading:?}; rsph needs \
             `Serialized` (MPI_THREAD_SERIALIZED) or above"
        );
    }
    let world = universe.world();
    let (rank, size) = (world.rank() as usize, world.size() as usize);
    Ok(Environment {
        _universe: universe,
        world: Arc::new(Mpi {
            world: Mutex::new(world),
            rank,
            size,
        }),
    })
}

impl Mpi {
    fn world(&self) -> std::sync::MutexGuard<'_, SimpleCommunicator> {
        // A panic while holding the lock leaves the handle as it was: keep using it.
        self.world.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Ends every process of the run with `code` (after an error on this rank).
    pub fn abort(&self, code: i32) -> ! {
        self.world().abort(code)
    }

    fn reduce(&self, values: &mut [f64], op: SystemOperation) {
        let send = values.to_vec();
        self.world().all_reduce_into(&send[..], values, op);
    }
}

impl Transport for Mpi {
    fn rank(&self) -> usize {
        self.rank
    }
    fn size(&self) -> usize {
        self.size
    }
    fn exchange(&self, send: &[(usize, &[f64])], receive: &mut [(usize, &mut [f64])]) {
        let world = self.world();
        mpi::request::scope(|scope| {
            let mut pending = Vec::with_capacity(send.len() + receive.len());
            for (from, buf) in receive.iter_mut() {
                let p = world.process_at_rank(*from as i32);
                pending.push(p.immediate_receive_into(scope, &mut buf[..]));
            }
            for (to, data) in send {
                let p = world.process_at_rank(*to as i32);
                pending.push(p.immediate_send(scope, *data));
            }
            for r in pending {
                r.wait();
            }
        });
    }
    fn sum(&self, values: &mut [f64]) {
        self.reduce(values, SystemOperation::sum());
    }
    fn min(&self, values: &mut [f64]) {
        self.reduce(values, SystemOperation::min());
    }
    fn max(&self, values: &mut [f64]) {
        self.reduce(values, SystemOperation::max());
    }
    fn gather(&self, values: &[f64]) -> Vec<f64> {
        let world = self.world();
        let root = world.process_at_rank(0);
        let count = values.len() as Count;
        if self.rank != 0 {
            root.gather_into(&count);
            root.gather_varcount_into(values);
            return Vec::new();
        }
        let mut counts = vec![0 as Count; self.size];
        root.gather_into_root(&count, &mut counts[..]);
        let displs: Vec<Count> = counts
            .iter()
            .scan(0, |acc, &c| {
                let at = *acc;
                *acc += c;
                Some(at)
            })
            .collect();
        let mut all = vec![0.0; counts.iter().map(|&c| c as usize).sum()];
        {
            let mut partition = PartitionMut::new(&mut all[..], counts, &displs[..]);
            root.gather_varcount_into_root(values, &mut partition);
        }
        all
    }
}
