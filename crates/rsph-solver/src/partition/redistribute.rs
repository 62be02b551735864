//! Moving particles in distributed runs (`docs/scaling.md`, "Moving particles"): when the
//! neighbour lists are rebuilt, each rank re-forms its share around the particles' new
//! positions.
//!
//! Ownership follows the Morton curve by key ranges: rank `r` owns the keys in
//! `[cut_r, cut_{r+1})`. A particle whose key leaves its owner's range *migrates* to the rank
//! whose range holds it. When the work `Σ (1 + |neighbours|)` of the ranks drifts apart
//! (max/mean past [`REPARTITION_IMBALANCE`], or a rank left without particles), the ranges are
//! cut again by a parallel bisection of the keys: one sum over the ranks per bit of the key.
//!
//! The halo is re-formed from the new positions: every rank learns the bounding box of what the
//! others own, sends each of them its particles within two search radii of that box along
//! every axis (a superset of the two neighbour hops: each hop is shorter than the radius), and
//! keeps of what it receives the particles within [`HALO_DEPTH`] hops of its own, through the
//! lists of the new positions. Which rank owns what changes nothing in the results: the local
//! numbering keeps the global order, so every owned particle still sees the serial run's
//! numbers in the serial order.

use super::{HALO_DEPTH, Part};
use rsph_geometry::{Domain, GeometryError, LocalSet, NeighborList, Vector, morton_key};

/// The imbalance `max_r W_r / mean_r W_r` of the work over the ranks past which a
/// redistribution cuts the Morton curve again; below it, particles only migrate. 1.1: a rank
/// at most 10 % above the mean costs at most 10 % of a step, and a re-cut costs 64 reductions
/// of `ranks − 1` values, once per neighbour rebuild at most.
pub const REPARTITION_IMBALANCE: f64 = 1.1;

/// What one rank sends to or receives from each other rank: flat records.
type Mail = Vec<Vec<f64>>;

impl Part {
    /// Re-forms this share around the new positions of its owned particles.
    ///
    /// `records` holds one record of `stride` values per owned particle, in local order: the
    /// global index, the position used by the neighbour search (`V::DIM` values, wrapped into
    /// the box), then whatever the caller carries; `work[k]` is the work of the `k`-th owned
    /// particle. Returns the records of the new local particles (owned and halo) in the new
    /// local order; the exchange lists follow them. Collective.
    ///
    /// # Errors
    /// [`GeometryError::Decomposition`] when a rank would own no particle even after the
    /// ranges are cut again (more ranks than distinct Morton keys).
    pub(crate) fn redistribute<V: Vector>(
        &mut self,
        domain: &Domain<V>,
        radius: f64,
        records: &[f64],
        stride: usize,
        work: &[u64],
    ) -> Result<Vec<f64>, GeometryError> {
        let start = std::time::Instant::now();
        let out = self.reform(domain, radius, records, stride, work);
        self.redistribution_time += start.elapsed();
        out
    }

    fn reform<V: Vector>(
        &mut self,
        domain: &Domain<V>,
        radius: f64,
        records: &[f64],
        stride: usize,
        work: &[u64],
    ) -> Result<Vec<f64>, GeometryError> {
        let comm = self.comm.clone();
        let (size, me) = (comm.size(), comm.rank());
        self.redistributions += 1;
        let position = |r: &[f64]| V::from_fn(|a| r[1 + a]);
        let keys: Vec<u64> = records
            .chunks_exact(stride)
            .map(|r| morton_key(domain, position(r)))
            .collect();
        let mut shares = self.shares(&keys, work);
        let mean = shares.iter().sum::<f64>() / size as f64;
        let largest = shares.iter().copied().fold(0.0, f64::max);
        if self.cuts.len() + 1 != size
            || largest > REPARTITION_IMBALANCE * mean
            || shares.contains(&0.0)
        {
            self.cut(&keys, work, mean * size as f64);
            shares = self.shares(&keys, work);
            self.repartitions += 1;
        }
        if let Some(r) = shares.iter().position(|&w| w == 0.0) {
            return Err(GeometryError::Decomposition(format!(
                "rank {r} would own no particle once the particles moved: the {} particles \
                 fall into too few Morton cells for {size} ranks",
                self.total
            )));
        }
        self.imbalance = shares.iter().copied().fold(0.0, f64::max) / mean;

        // Migration: each owned particle goes to the rank whose range holds its key.
        let mut out: Mail = vec![Vec::new(); size];
        for (r, &k) in records.chunks_exact(stride).zip(&keys) {
            out[self.owner_of(k)].extend_from_slice(r);
        }
        let mut mine = std::mem::take(&mut out[me]);
        for received in all_to_all(&*comm, &out) {
            mine.extend(received);
        }
        let mut order: Vec<usize> = (0..mine.len() / stride).collect();
        order.sort_unstable_by_key(|&k| mine[k * stride] as u64);
        let owned: Vec<f64> = order
            .iter()
            .flat_map(|&k| mine[k * stride..(k + 1) * stride].iter().copied())
            .collect();

        // Halo candidates: what lies within two radii of each other rank's box.
        let (lo, hi) = self.boxes::<V>(&owned, stride);
        let reach = 2.0 * radius * (1.0 + 1e-9);
        let mut out: Mail = vec![Vec::new(); size];
        for r in owned.chunks_exact(stride) {
            let x = position(r);
            for q in (0..size).filter(|&q| q != me) {
                let near = (0..V::DIM).all(|a| {
                    let (l, h) = (lo[q * V::DIM + a], hi[q * V::DIM + a]);
                    l <= h && axis_distance(domain, a, x.get(a), l, h) <= reach
                });
                if near {
                    out[q].extend_from_slice(r);
                }
            }
        }
        let received = all_to_all(&*comm, &out);

        // Owned and candidates in global order, each with its owner.
        let mut held: Vec<(u64, usize, &[f64])> = owned
            .chunks_exact(stride)
            .map(|r| (r[0] as u64, me, r))
            .chain(
                received
                    .iter()
                    .enumerate()
                    .flat_map(|(q, m)| m.chunks_exact(stride).map(move |r| (r[0] as u64, q, r))),
            )
            .collect();
        held.sort_unstable_by_key(|h| h.0);
        let x: Vec<V> = held.iter().map(|h| position(h.2)).collect();
        let list = NeighborList::build(domain, &x, radius)?;
        let keep = closure(&list, &held, me);

        let kept: Vec<&(u64, usize, &[f64])> = held
            .iter()
            .zip(&keep)
            .filter_map(|(h, &k)| k.then_some(h))
            .collect();
        let global: Vec<u32> = kept.iter().map(|h| h.0 as u32).collect();
        let is_owned: Vec<bool> = kept.iter().map(|h| h.1 == me).collect();
        // Each halo particle is received from its owner; the owner learns which (in order).
        let mut from: Vec<Vec<u32>> = vec![Vec::new(); size];
        let mut requests: Mail = vec![Vec::new(); size];
        for (l, h) in kept.iter().enumerate().filter(|(_, h)| h.1 != me) {
            from[h.1].push(l as u32);
            requests[h.1].push(h.0 as f64);
        }
        let receive: Vec<(usize, Vec<u32>)> = from
            .into_iter()
            .enumerate()
            .filter(|(_, l)| !l.is_empty())
            .collect();
        let asked = all_to_all(&*comm, &requests);
        let mut send: Vec<(usize, Vec<u32>)> = Vec::new();
        for (q, ids) in asked.iter().enumerate().filter(|(_, m)| !m.is_empty()) {
            let local = ids
                .iter()
                .map(|&g| {
                    let l = global
                        .binary_search(&(g as u32))
                        .expect("a rank asks only for particles sent to it");
                    debug_assert!(is_owned[l]);
                    l as u32
                })
                .collect();
            send.push((q, local));
        }
        let records = kept.iter().flat_map(|h| h.2.iter().copied()).collect();
        let local = LocalSet {
            global,
            owned: is_owned,
            receive,
            send,
        };
        self.send = local.send.iter().map(|_| Vec::new()).collect();
        self.receive = local.receive.iter().map(|_| Vec::new()).collect();
        self.local = local;
        Ok(records)
    }

    /// The rank whose key range holds `key`.
    fn owner_of(&self, key: u64) -> usize {
        self.cuts.partition_point(|&c| c <= key)
    }

    /// The work `Σ (1 + |neighbours|)` each rank would own under the current key ranges, summed
    /// over the ranks (exact: integers below 2⁵³).
    fn shares(&self, keys: &[u64], work: &[u64]) -> Vec<f64> {
        let mut w = vec![0.0; self.comm.size()];
        if self.cuts.len() + 1 == w.len() {
            for (&k, &c) in keys.iter().zip(work) {
                w[self.owner_of(k)] += c as f64;
            }
        }
        self.comm.sum(&mut w);
        w
    }

    /// Cuts the key ranges again so that each rank's work is as close to `total / ranks` as the
    /// keys allow: `cut_r` is the smallest key `K` with `W(key < K) ≥ r total / ranks`, found
    /// for every `r` at once by bisection on the 63 bits of the keys.
    fn cut(&mut self, keys: &[u64], work: &[u64], total: f64) {
        let size = self.comm.size();
        let mut sorted: Vec<(u64, u64)> = keys.iter().copied().zip(work.iter().copied()).collect();
        sorted.sort_unstable();
        let mut below = vec![0u64; sorted.len() + 1];
        for (k, &(_, w)) in sorted.iter().enumerate() {
            below[k + 1] = below[k] + w;
        }
        let target: Vec<f64> = (1..size).map(|r| r as f64 * total / size as f64).collect();
        let (mut lo, mut hi) = (vec![0u64; size - 1], vec![1u64 << 63; size - 1]);
        // Every rank sees the same sums, hence the same intervals and the same loop count.
        while lo.iter().zip(&hi).any(|(l, h)| l < h) {
            let mid: Vec<u64> = lo.iter().zip(&hi).map(|(&l, &h)| l + (h - l) / 2).collect();
            let mut w: Vec<f64> = mid
                .iter()
                .map(|&m| below[sorted.partition_point(|s| s.0 < m)] as f64)
                .collect();
            self.comm.sum(&mut w);
            for r in 0..size - 1 {
                if lo[r] < hi[r] {
                    if w[r] >= target[r] {
                        hi[r] = mid[r];
                    } else {
                        lo[r] = mid[r] + 1;
                    }
                }
            }
        }
        self.cuts = lo;
    }

    /// The bounding box of every rank's owned positions (empty boxes have `lo > hi`), on every
    /// rank: `V::DIM` values per rank.
    fn boxes<V: Vector>(&self, owned: &[f64], stride: usize) -> (Vec<f64>, Vec<f64>) {
        let (size, me, d) = (self.comm.size(), self.comm.rank(), V::DIM);
        let mut lo = vec![f64::INFINITY; size * d];
        let mut hi = vec![f64::NEG_INFINITY; size * d];
        for r in owned.chunks_exact(stride) {
            for a in 0..d {
                lo[me * d + a] = lo[me * d + a].min(r[1 + a]);
                hi[me * d + a] = hi[me * d + a].max(r[1 + a]);
            }
        }
        self.comm.min(&mut lo);
        self.comm.max(&mut hi);
        (lo, hi)
    }
}

/// The distance along axis `a` from the coordinate `c` to the interval `[l, h]` (across the
/// seam on a periodic axis).
fn axis_distance<V: Vector>(domain: &Domain<V>, a: usize, c: f64, l: f64, h: f64) -> f64 {
    if (l..=h).contains(&c) {
        return 0.0;
    }
    if domain.is_periodic(a) {
        let len = domain.length().get(a);
        (l - c).rem_euclid(len).min((c - h).rem_euclid(len))
    } else if c < l {
        l - c
    } else {
        c - h
    }
}

/// Which of `held` (global order, with their owners) lie within [`HALO_DEPTH`] hops of the
/// particles owned by `me`, themselves included.
fn closure(list: &NeighborList, held: &[(u64, usize, &[f64])], me: usize) -> Vec<bool> {
    let mut keep: Vec<bool> = held.iter().map(|h| h.1 == me).collect();
    let mut front: Vec<usize> = (0..held.len()).filter(|&i| keep[i]).collect();
    for _ in 0..HALO_DEPTH {
        let mut next = Vec::new();
        for &i in &front {
            for &j in list.neighbors(i) {
                if !keep[j as usize] {
                    keep[j as usize] = true;
                    next.push(j as usize);
                }
            }
        }
        front = next;
    }
    keep
}

/// Sends `out[q]` to every rank `q` but this one and returns what each sends this one (empty
/// for this rank): the lengths first, then the records between the ranks that have some.
fn all_to_all(comm: &dyn super::Communicator, out: &[Vec<f64>]) -> Mail {
    let (size, me) = (comm.size(), comm.rank());
    let peers: Vec<usize> = (0..size).filter(|&q| q != me).collect();
    let lengths: Vec<[f64; 1]> = peers.iter().map(|&q| [out[q].len() as f64]).collect();
    let mut incoming = vec![[0.0f64; 1]; peers.len()];
    {
        let send: Vec<(usize, &[f64])> = peers
            .iter()
            .zip(&lengths)
            .map(|(&q, l)| (q, &l[..]))
            .collect();
        let mut receive: Vec<(usize, &mut [f64])> = peers
            .iter()
            .zip(&mut incoming)
            .map(|(&q, l)| (q, &mut l[..]))
            .collect();
        comm.exchange(&send, &mut receive);
    }
    let mut mail: Mail = vec![Vec::new(); size];
    for (&q, l) in peers.iter().zip(&incoming) {
        mail[q] = vec![0.0; l[0] as usize];
    }
    let send: Vec<(usize, &[f64])> = peers
        .iter()
        .filter(|&&q| !out[q].is_empty())
        .map(|&q| (q, &out[q][..]))
        .collect();
    let mut receive: Vec<(usize, &mut [f64])> = mail
        .iter_mut()
        .enumerate()
        .filter(|(q, m)| *q != me && !m.is_empty())
        .map(|(q, m)| (q, &mut m[..]))
        .collect();
    comm.exchange(&send, &mut receive);
    mail
}
