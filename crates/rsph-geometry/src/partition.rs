//! Domain decomposition for distributed runs (`docs/scaling.md`): the particles are ordered
//! along a Morton (Z-order) curve of the box and cut into contiguous pieces of equal work, the
//! work of a particle being `1 + ` its number of neighbours (one pair loop visits each
//! neighbour once). Each piece is owned by one rank, which also keeps *halo* copies of the
//! particles within `depth` neighbour hops of what it owns.
//!
//! Why hops and not a distance: the scheme's right-hand side at `i` reads its neighbours `j`
//! (one hop); the pair vectors `A_ij` read `B_j`, and the MUSCL slopes of `j` read `j`'s
//! neighbours, both two hops from `i`. A halo of two hops lets each rank compute everything its
//! own particles need from positions and states alone, with one exchange of the states per
//! stage. Hops follow the neighbour lists, so a halo crosses the seams of a periodic box exactly
//! where the pairs do.
//!
//! ```
//! use rsph_geometry::{Decomposition, Distribution, Domain, NeighborList};
//! use glam::DVec2;
//!
//! let domain = Domain::<DVec2>::unit_periodic();
//! let set = Distribution::Lattice.generate(&domain, &[16, 16])?;
//! let list = NeighborList::build(&domain, set.positions(), 2.0 * set.spacing() * 0.999)?;
//! let d = Decomposition::new(&domain, set.positions(), &list, 4)?;
//! let local = d.local(1, &list, 2);
//! // Rank 1 owns a quarter of the work; what it owns and its halo are listed in global order.
//! assert_eq!(local.owned.iter().filter(|&&o| o).count(), d.owned(1).len());
//! assert!(local.global.windows(2).all(|w| w[0] < w[1]));
//! # Ok::<(), rsph_geometry::GeometryError>(())
//! ```

use crate::{Domain, GeometryError, NeighborList, Vector};

/// Which rank owns each particle: contiguous pieces of a Morton curve, of equal work.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Decomposition {
    ranks: usize,
    owner: Vec<u32>,
    /// Per rank, the particles it owns in ascending index (CSR over `owned`).
    starts: Vec<usize>,
    owned: Vec<u32>,
    /// Per rank, `Σ (1 + neighbours)` over what it owns.
    work: Vec<u64>,
}

/// One rank's share of a [`Decomposition`]: the particles it holds (owned and halo) in
/// ascending global index, and the lists of the halo exchange.
///
/// Local numbering keeps the global order, so a neighbour list built on the local particles
/// lists every owned particle's neighbours in the order of the global list (ascending index,
/// whatever the cells of either search: [`NeighborList`]), and every sum over them is bitwise
/// the global one.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct LocalSet {
    /// The global index of each local particle, ascending.
    pub global: Vec<u32>,
    /// Whether the rank owns each local particle.
    pub owned: Vec<bool>,
    /// Per source rank (ascending), the local indices whose states it sends, in ascending
    /// order.
    pub receive: Vec<(usize, Vec<u32>)>,
    /// Per destination rank (ascending), the local indices of owned particles whose states go
    /// there, in ascending order (the receiver's order).
    pub send: Vec<(usize, Vec<u32>)>,
}

impl LocalSet {
    /// Number of local particles (owned and halo).
    pub fn len(&self) -> usize {
        self.global.len()
    }
    /// Whether the rank holds no particle.
    pub fn is_empty(&self) -> bool {
        self.global.is_empty()
    }
    /// Number of owned particles.
    pub fn owned_len(&self) -> usize {
        self.owned.iter().filter(|&&o| o).count()
    }
}

/// Bits per axis of the Morton key: `⌊63 / d⌋`.
fn bits(dim: usize) -> u32 {
    63 / dim as u32
}

/// The Morton key of `x` in the box: each coordinate quantised to `⌊63/d⌋` bits, the bits
/// interleaved (axis 0 lowest).
pub fn morton_key<V: Vector>(domain: &Domain<V>, x: V) -> u64 {
    let b = bits(V::DIM);
    let cells = (1u64 << b) as f64;
    let (lo, len) = (domain.lower(), domain.length());
    let mut q = [0u64; 3];
    for a in 0..V::DIM {
        let s = ((x.get(a) - lo.get(a)) / len.get(a) * cells).floor();
        // Positions on the upper face (bounded axes) fall in the last cell; NaN in the first.
        q[a] = if s >= cells {
            (1u64 << b) - 1
        } else if s > 0.0 {
            s as u64
        } else {
            0
        };
    }
    let mut key = 0u64;
    for bit in 0..b {
        for a in 0..V::DIM {
            key |= ((q[a] >> bit) & 1) << (bit as usize * V::DIM + a);
        }
    }
    key
}

impl Decomposition {
    /// Cuts the particles, ordered by Morton key (ties by index), into `ranks` contiguous
    /// pieces whose work `Σ (1 + |neighbours(i)|)` is as equal as the cuts between particles
    /// allow; every rank owns at least one particle.
    ///
    /// # Errors
    /// [`GeometryError::Decomposition`] for no rank, more ranks than particles, or a list that
    /// is not the one of `positions`.
    pub fn new<V: Vector>(
        domain: &Domain<V>,
        positions: &[V],
        neighbors: &NeighborList,
        ranks: usize,
    ) -> Result<Self, GeometryError> {
        let n = positions.len();
        if ranks == 0 || ranks > n {
            return Err(GeometryError::Decomposition(format!(
                "{n} particles cannot be shared by {ranks} ranks: every rank needs at least one \
                 particle (run on at most {n} ranks)"
            )));
        }
        if neighbors.len() != n || n > u32::MAX as usize {
            return Err(GeometryError::Decomposition(format!(
                "the neighbour list has {} particles, the set {n}",
                neighbors.len()
            )));
        }
        let mut order: Vec<(u64, u32)> = positions
            .iter()
            .enumerate()
            .map(|(i, &x)| (morton_key(domain, x), i as u32))
            .collect();
        order.sort_unstable();
        let work = |i: u32| 1 + neighbors.neighbors(i as usize).len() as u64;
        let total: u64 = (0..n as u32).map(work).sum();
        let mut owner = vec![0u32; n];
        let (mut rank, mut done, mut held) = (0usize, 0u64, 0usize);
        for (k, &(_, i)) in order.iter().enumerate() {
            // The next rank starts once this one holds its share (and one particle at least),
            // or when the particles left are just enough for one each of the ranks after it.
            let share_done = done as u128 * ranks as u128 >= (rank as u128 + 1) * total as u128;
            if rank + 1 < ranks && held > 0 && (share_done || n - k <= ranks - 1 - rank) {
                rank += 1;
                held = 0;
            }
            owner[i as usize] = rank as u32;
            done += work(i);
            held += 1;
        }
        let mut starts = vec![0usize; ranks + 1];
        for &o in &owner {
            starts[o as usize + 1] += 1;
        }
        for r in 0..ranks {
            starts[r + 1] += starts[r];
        }
        let mut fill = starts.clone();
        let mut owned = vec![0u32; n];
        let mut per_rank = vec![0u64; ranks];
        for (i, &o) in owner.iter().enumerate() {
            owned[fill[o as usize]] = i as u32;
            fill[o as usize] += 1;
            per_rank[o as usize] += work(i as u32);
        }
        Ok(Self {
            ranks,
            owner,
            starts,
            owned,
            work: per_rank,
        })
    }

    /// Number of ranks.
    pub fn ranks(&self) -> usize {
        self.ranks
    }
    /// The rank owning each particle.
    pub fn owner(&self) -> &[u32] {
        &self.owner
    }
    /// The particles owned by `rank`, ascending.
    pub fn owned(&self, rank: usize) -> &[u32] {
        &self.owned[self.starts[rank]..self.starts[rank + 1]]
    }
    /// The work `Σ (1 + |neighbours(i)|)` of each rank.
    pub fn work(&self) -> &[u64] {
        &self.work
    }
    /// The imbalance `max_r work_r / mean_r work_r ≥ 1`.
    pub fn imbalance(&self) -> f64 {
        let max = self.work.iter().copied().max().unwrap_or(0) as f64;
        let mean = self.work.iter().sum::<u64>() as f64 / self.ranks as f64;
        if mean > 0.0 { max / mean } else { 1.0 }
    }

    /// The particles within `depth` hops of `rank`'s, through `neighbors` (the list the
    /// decomposition was made with), without them: ascending.
    fn halo(&self, rank: usize, neighbors: &NeighborList, depth: usize) -> Vec<u32> {
        let mut seen = vec![false; self.owner.len()];
        let mut front: Vec<u32> = self.owned(rank).to_vec();
        for &i in &front {
            seen[i as usize] = true;
        }
        let mut halo = Vec::new();
        for _ in 0..depth {
            let mut next = Vec::new();
            for &i in &front {
                for &j in neighbors.neighbors(i as usize) {
                    if !seen[j as usize] {
                        seen[j as usize] = true;
                        next.push(j);
                    }
                }
            }
            halo.extend_from_slice(&next);
            front = next;
        }
        halo.sort_unstable();
        halo
    }

    /// What `rank` holds: its particles and those within `depth` hops of them (a halo), in
    /// ascending global index, with the exchange lists. `neighbors` must be the list the
    /// decomposition was made with (symmetric, as every [`NeighborList`] built by a search).
    pub fn local(&self, rank: usize, neighbors: &NeighborList, depth: usize) -> LocalSet {
        let halo = self.halo(rank, neighbors, depth);
        let mine = self.owned(rank);
        let mut global = Vec::with_capacity(mine.len() + halo.len());
        let (mut a, mut b) = (0, 0);
        while a < mine.len() || b < halo.len() {
            if b == halo.len() || (a < mine.len() && mine[a] < halo[b]) {
                global.push(mine[a]);
                a += 1;
            } else {
                global.push(halo[b]);
                b += 1;
            }
        }
        let owned: Vec<bool> = global
            .iter()
            .map(|&g| self.owner[g as usize] as usize == rank)
            .collect();
        let local_of = |g: u32| global.binary_search(&g).expect("held") as u32;
        // Receive from each owner of a halo particle what it owns there.
        let mut receive: Vec<(usize, Vec<u32>)> = Vec::new();
        let mut sources: Vec<usize> = halo
            .iter()
            .map(|&g| self.owner[g as usize] as usize)
            .collect();
        sources.sort_unstable();
        sources.dedup();
        for &q in &sources {
            let list = global
                .iter()
                .enumerate()
                .filter(|&(_, &g)| self.owner[g as usize] as usize == q)
                .map(|(l, _)| l as u32)
                .collect();
            receive.push((q, list));
        }
        // The ranks that need something of ours are the ranks we need something of (hops are
        // symmetric): send each the owned particles in its halo.
        let mut send = Vec::new();
        for &q in &sources {
            let list: Vec<u32> = self
                .halo(q, neighbors, depth)
                .into_iter()
                .filter(|&g| self.owner[g as usize] as usize == rank)
                .map(local_of)
                .collect();
            send.push((q, list));
        }
        LocalSet {
            global,
            owned,
            receive,
            send,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Distribution;
    use glam::{DVec2, DVec3};

    fn lattice(n: usize, periodic: bool) -> (Domain<DVec2>, Vec<DVec2>, NeighborList) {
        let domain = Domain::new(DVec2::ZERO, DVec2::ONE, [periodic; 3]).unwrap();
        let set = Distribution::Lattice.generate(&domain, &[n, n]).unwrap();
        let list =
            NeighborList::build(&domain, set.positions(), 2.0 * set.spacing() * 0.999).unwrap();
        (domain, set.positions().to_vec(), list)
    }

    /// The key interleaves the quantised coordinates: hand-computed for the corners of the
    /// first cells.
    #[test]
    fn morton_keys_interleave_the_bits() {
        let domain = Domain::new(DVec2::ZERO, DVec2::ONE, [true; 3]).unwrap();
        let cell = 1.0 / (1u64 << 31) as f64;
        let key =
            |i: f64, j: f64| morton_key(&domain, DVec2::new((i + 0.5) * cell, (j + 0.5) * cell));
        // (x, y) = (1, 0) → 0b01, (0, 1) → 0b10, (1, 1) → 0b11, (2, 0) → 0b100, (3, 2) → 0b1101.
        assert_eq!(
            [key(1., 0.), key(0., 1.), key(1., 1.), key(2., 0.)],
            [1, 2, 3, 4]
        );
        assert_eq!(key(3., 2.), 0b1101);
        let d3 = Domain::new(DVec3::ZERO, DVec3::ONE, [true; 3]).unwrap();
        let c3 = 1.0 / (1u64 << 21) as f64;
        assert_eq!(morton_key(&d3, DVec3::new(0.5, 1.5, 0.5) * c3), 2);
        assert_eq!(morton_key(&d3, DVec3::new(0.5, 0.5, 1.5) * c3), 4);
        // The upper corner is the largest key.
        assert_eq!(morton_key(&d3, DVec3::ONE), (1u64 << 63) - 1);
    }

    /// Every particle has one owner, every rank at least one particle, the work within one
    /// particle's share of equal, and a piece is contiguous along the curve.
    #[test]
    fn pieces_are_contiguous_and_balanced() {
        let (domain, x, list) = lattice(24, true);
        for ranks in 1..=7 {
            let d = Decomposition::new(&domain, &x, &list, ranks).unwrap();
            let mut order: Vec<usize> = (0..x.len()).collect();
            order.sort_by_key(|&i| (morton_key(&domain, x[i]), i));
            let owners: Vec<u32> = order.iter().map(|&i| d.owner()[i]).collect();
            assert!(owners.windows(2).all(|w| w[0] <= w[1]), "{ranks} ranks");
            assert_eq!(owners.last(), Some(&(ranks as u32 - 1)));
            let total: u64 = d.work().iter().sum();
            let largest = (1..x.len())
                .map(|i| 1 + list.neighbors(i).len() as u64)
                .max()
                .unwrap();
            for &w in d.work() {
                assert!(
                    w.abs_diff(total / ranks as u64) <= largest,
                    "{ranks}: {:?}",
                    d.work()
                );
            }
            let held: usize = (0..ranks).map(|r| d.owned(r).len()).sum();
            assert_eq!(held, x.len());
        }
    }

    /// The halo is exactly the particles within `depth` hops, by brute force over all pairs,
    /// and what a rank receives from `q` is what `q` sends it, in the same order.
    #[test]
    fn halos_are_the_particles_within_the_hops_and_exchanges_match() {
        let (domain, x, list) = lattice(20, true);
        let ranks = 4;
        let d = Decomposition::new(&domain, &x, &list, ranks).unwrap();
        let r2 = list.radius() * list.radius();
        let near =
            |i: usize, j: usize| i != j && domain.displacement(x[i], x[j]).norm_squared() < r2;
        let locals: Vec<LocalSet> = (0..ranks).map(|r| d.local(r, &list, 2)).collect();
        for (r, local) in locals.iter().enumerate() {
            // Hop distances by brute force.
            let mut dist = vec![usize::MAX; x.len()];
            for &i in d.owned(r) {
                dist[i as usize] = 0;
            }
            for hop in 1..=2 {
                let prev: Vec<usize> = (0..x.len()).filter(|&i| dist[i] == hop - 1).collect();
                for j in 0..x.len() {
                    if dist[j] == usize::MAX && prev.iter().any(|&i| near(i, j)) {
                        dist[j] = hop;
                    }
                }
            }
            let expected: Vec<u32> = (0..x.len() as u32)
                .filter(|&i| dist[i as usize] <= 2)
                .collect();
            assert_eq!(local.global, expected, "rank {r}");
            for (q, list) in &local.receive {
                let (_, sent) = locals[*q].send.iter().find(|(to, _)| *to == r).unwrap();
                let got: Vec<u32> = list.iter().map(|&l| local.global[l as usize]).collect();
                let gave: Vec<u32> = sent
                    .iter()
                    .map(|&l| locals[*q].global[l as usize])
                    .collect();
                assert_eq!(got, gave, "{q} → {r}");
                assert!(got.iter().all(|&g| d.owner()[g as usize] as usize == *q));
            }
            let halo = local.owned.iter().filter(|&&o| !o).count();
            let received: usize = local.receive.iter().map(|(_, l)| l.len()).sum();
            assert_eq!(halo, received);
        }
    }

    /// A periodic box: the halo wraps across the seam, a bounded one does not.
    #[test]
    fn halos_cross_periodic_seams_only() {
        for periodic in [true, false] {
            let (domain, x, list) = lattice(16, periodic);
            let d = Decomposition::new(&domain, &x, &list, 2).unwrap();
            let local = d.local(0, &list, 1);
            let far_side = local
                .global
                .iter()
                .zip(&local.owned)
                .filter(|&(&g, &o)| {
                    // Held, yet no owned particle within the radius without the minimum image.
                    !o && d
                        .owned(0)
                        .iter()
                        .all(|&m| (x[m as usize] - x[g as usize]).length() >= list.radius())
                })
                .count();
            assert_eq!(far_side > 0, periodic);
        }
    }

    #[test]
    fn more_ranks_than_particles_is_refused() {
        let (domain, x, list) = lattice(4, true);
        let e = Decomposition::new(&domain, &x, &list, 17).unwrap_err();
        assert!(
            e.to_string()
                .contains("16 particles cannot be shared by 17 ranks"),
            "{e}"
        );
        assert!(Decomposition::new(&domain, &x, &list, 0).is_err());
        // As many ranks as particles: one each.
        let d = Decomposition::new(&domain, &x, &list, 16).unwrap();
        assert!((0..16).all(|r| d.owned(r).len() == 1));
    }
}
