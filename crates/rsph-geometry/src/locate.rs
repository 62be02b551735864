//! Arbitrary point queries (probes, sampling the solution on lines or grids): the nearest
//! particle to any point, with an R*-tree (rstar). The fixed-radius neighbour lists of the hot
//! loop use the cell list of [`crate::neighbors`] instead, which is several times faster there.

use crate::{Domain, Vector};
use rstar::RTree;
use rstar::primitives::GeomWithData;

type Entry = GeomWithData<[f64; 3], u32>;

/// Nearest-particle queries on a fixed particle set, minimum image on periodic axes.
#[derive(Clone, Debug)]
pub struct PointLocator<V: Vector> {
    domain: Domain<V>,
    tree: RTree<Entry>,
}

impl<V: Vector> PointLocator<V> {
    /// Builds the tree in O(N log N) (bulk load). Points are stored padded to 3D with zeros,
    /// which leaves distances unchanged.
    pub fn new(domain: Domain<V>, positions: &[V]) -> Self {
        let entries = positions
            .iter()
            .enumerate()
            .map(|(i, &x)| GeomWithData::new(domain.wrap(x).to_array3(), i as u32))
            .collect();
        Self {
            domain,
            tree: RTree::bulk_load(entries),
        }
    }

    /// The index of the particle nearest to `x` and its distance; `None` for an empty set.
    ///
    /// On a periodic box the nearest particle under the minimum image is the nearest, in the
    /// plain metric, to one of the images of `x` shifted by `−L, 0, +L` along periodic axes;
    /// all `3^(periodic axes)` images are queried.
    pub fn nearest(&self, x: V) -> Option<(usize, f64)> {
        let x = self.domain.wrap(x);
        let len = self.domain.length();
        let mut best: Option<(usize, f64)> = None;
        let images = 3usize.pow(V::DIM as u32);
        for k in 0..images {
            let mut code = k;
            let mut skip = false;
            let shift = V::from_fn(|a| {
                let s = (code % 3) as f64 - 1.0;
                code /= 3;
                if s != 0.0 && !self.domain.is_periodic(a) {
                    skip = true;
                }
                s * len.get(a)
            });
            if skip {
                continue;
            }
            if let Some(e) = self.tree.nearest_neighbor((x + shift).to_array3()) {
                let i = e.data as usize;
                let p = V::from_fn(|a| e.geom()[a]);
                let dist = self.domain.displacement(x, p).norm();
                if best.is_none_or(|(bi, bd)| dist < bd || (dist == bd && i < bi)) {
                    best = Some((i, dist));
                }
            }
        }
        best
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Distribution;
    use glam::DVec2;

    #[test]
    fn nearest_matches_brute_force_across_the_periodic_seam() {
        let d = Domain::<DVec2>::unit_periodic();
        let set = Distribution::Random { seed: 5 }
            .generate(&d, &[300, 1])
            .unwrap();
        let loc = PointLocator::new(d, set.positions());
        let probes = Distribution::Random { seed: 6 }
            .generate(&d, &[200, 1])
            .unwrap();
        for &q in probes
            .positions()
            .iter()
            .chain([DVec2::new(0.999, 0.001), DVec2::new(-0.2, 1.3)].iter())
        {
            let (i, dist) = loc.nearest(q).unwrap();
            let best = set
                .positions()
                .iter()
                .map(|&p| d.displacement(q, p).norm())
                .fold(f64::INFINITY, f64::min);
            assert!((dist - best).abs() < 1e-15, "probe {q:?}: {dist} vs {best}");
            assert!((d.displacement(q, set.positions()[i]).norm() - best).abs() < 1e-15);
        }
        assert!(
            PointLocator::<DVec2>::new(d, &[])
                .nearest(DVec2::ZERO)
                .is_none()
        );
    }
}
