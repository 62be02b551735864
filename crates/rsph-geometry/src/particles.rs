//! Particle sets: positions and volumes (weights), and the generators of spec §2 and §8.

use crate::{Domain, GeometryError, Vector};
use rand_xoshiro::Xoshiro256PlusPlus;
use rand_xoshiro::rand_core::{Rng, SeedableRng};
use std::f64::consts::PI;

/// Positions `x_i` and volumes (weights) `w_i > 0` of a particle set, in structure-of-arrays form.
#[derive(Clone, Debug, PartialEq)]
pub struct ParticleSet<V: Vector> {
    positions: Vec<V>,
    volumes: Vec<f64>,
}

impl<V: Vector> ParticleSet<V> {
    /// A particle set from its positions and volumes.
    ///
    /// # Errors
    /// [`GeometryError::InvalidParticles`] when the lengths differ, a position is not finite or a
    /// volume is not finite and positive; the message names the first bad particle.
    pub fn new(positions: Vec<V>, volumes: Vec<f64>) -> Result<Self, GeometryError> {
        if positions.len() != volumes.len() {
            return Err(GeometryError::InvalidParticles(format!(
                "{} positions but {} volumes",
                positions.len(),
                volumes.len()
            )));
        }
        if let Some(i) = positions.iter().position(|x| !x.is_finite_vector()) {
            return Err(GeometryError::InvalidParticles(format!(
                "particle {i}: position {:?} is not finite",
                positions[i]
            )));
        }
        if let Some(i) = volumes.iter().position(|w| !(w.is_finite() && *w > 0.0)) {
            return Err(GeometryError::InvalidParticles(format!(
                "particle {i}: volume {} is not finite and positive",
                volumes[i]
            )));
        }
        Ok(Self { positions, volumes })
    }

    /// Number of particles N.
    pub fn len(&self) -> usize {
        self.positions.len()
    }
    /// Whether the set is empty.
    pub fn is_empty(&self) -> bool {
        self.positions.is_empty()
    }
    /// Positions `x_i`.
    pub fn positions(&self) -> &[V] {
        &self.positions
    }
    /// Volumes `w_i`.
    pub fn volumes(&self) -> &[f64] {
        &self.volumes
    }
    /// Mutable access to positions and volumes together (for moving particles). The caller keeps
    /// positions finite and volumes positive.
    pub fn parts_mut(&mut self) -> (&mut [V], &mut [f64]) {
        (&mut self.positions, &mut self.volumes)
    }
    /// Takes the set apart into `(positions, volumes)`.
    pub fn into_parts(self) -> (Vec<V>, Vec<f64>) {
        (self.positions, self.volumes)
    }
    /// `Σ_i w_i`.
    pub fn total_volume(&self) -> f64 {
        self.volumes.iter().sum()
    }
    /// The characteristic inter-particle distance `h = (Σ_i w_i / N)^{1/d}` (the lattice spacing on
    /// a lattice, the reference-lattice spacing on a mapped lattice). Zero for an empty set.
    pub fn spacing(&self) -> f64 {
        if self.is_empty() {
            return 0.0;
        }
        (self.total_volume() / self.len() as f64).powf(1.0 / V::DIM as f64)
    }
}

/// Two particles at the same position once wrapped into `domain` (exact equality of the
/// wrapped coordinates, so zero minimum-image distance), as `(smaller index, larger index)`;
/// the first such pair in the lexicographic order of the positions. `O(N log N)`: the
/// positions are sorted, and coincident ones are then adjacent.
pub fn coincident_particles<V: Vector>(
    domain: &Domain<V>,
    positions: &[V],
) -> Option<(usize, usize)> {
    // `+ 0.0` turns −0 into +0, which total_cmp would order apart.
    let key = |i: usize| {
        let x = domain.wrap(positions[i]);
        std::array::from_fn::<f64, 3, _>(|a| if a < V::DIM { x.get(a) + 0.0 } else { 0.0 })
    };
    let keys: Vec<[f64; 3]> = (0..positions.len()).map(key).collect();
    let mut order: Vec<usize> = (0..positions.len()).collect();
    order.sort_unstable_by(|&i, &j| {
        let (a, b) = (&keys[i], &keys[j]);
        a[0].total_cmp(&b[0])
            .then(a[1].total_cmp(&b[1]))
            .then(a[2].total_cmp(&b[2]))
            .then(i.cmp(&j))
    });
    order
        .windows(2)
        .find(|w| keys[w[0]] == keys[w[1]])
        .map(|w| (w[0].min(w[1]), w[0].max(w[1])))
}

/// How particles are placed in a box: the generators of spec §2 and §8.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Distribution {
    /// Cell-centred lattice `ξ = lower + (k + ½) h` per axis; volumes `Π h^α`.
    Lattice,
    /// Lattice with every coordinate moved by `U(−δ, δ) h^α`, `0 ≤ δ < ½`; volumes stay `Π h^α`
    /// (which is *not* a partition of the box: spec §8).
    Jittered {
        /// δ, the jitter as a fraction of the spacing.
        amplitude: f64,
        /// Seed of the portable xoshiro256++ generator.
        seed: u64,
    },
    /// N points uniformly distributed in the box; volumes `|box| / N`.
    Random {
        /// Seed of the portable xoshiro256++ generator.
        seed: u64,
    },
    /// 2D only: a hexagonal (triangular) lattice, every other row shifted by half a spacing. The
    /// row count is the even number closest to `L_y / (h √3/2)` so that the box stays periodic;
    /// volumes `L_x L_y / N`.
    Hexagonal,
    /// Smoothly mapped lattice `x^α = ξ^α + a (L^α / 2π) sin(2π (ξ^α − lower^α) / L^α)` with Jacobian
    /// volumes `w = Π_α h^α (1 + a cos(2π (ξ^α − lower^α) / L^α))`, `|a| < 1` (spec §8: the kind of
    /// set the convergence theorem is about).
    Mapped {
        /// a, the amplitude of the map.
        amplitude: f64,
    },
}

impl Distribution {
    /// Generates the set in `domain` with `per_axis[α]` particles along axis α (a length-d slice;
    /// for [`Distribution::Random`] the product is the particle count, for
    /// [`Distribution::Hexagonal`] `per_axis[0]` sets the spacing and `per_axis[1]` is ignored).
    ///
    /// Seeded distributions give the same set on every machine.
    ///
    /// # Errors
    /// [`GeometryError::InvalidDistribution`] for a slice of the wrong length, a zero count, an
    /// out-of-range amplitude, or a hexagonal lattice outside 2D.
    pub fn generate<V: Vector>(
        &self,
        domain: &Domain<V>,
        per_axis: &[usize],
    ) -> Result<ParticleSet<V>, GeometryError> {
        let bad = |m: String| Err(GeometryError::InvalidDistribution(m));
        if per_axis.len() != V::DIM {
            return bad(format!(
                "{} counts given for a {}D box",
                per_axis.len(),
                V::DIM
            ));
        }
        if let Some(a) = per_axis.iter().position(|&n| n == 0) {
            return bad(format!("zero particles along axis {a}"));
        }
        let lower = domain.lower();
        let h = V::from_fn(|a| domain.length().get(a) / per_axis[a] as f64);
        let cell_volume: f64 = (0..V::DIM).map(|a| h.get(a)).product();
        match *self {
            Distribution::Lattice => {
                let positions = lattice_points(lower, h, per_axis);
                let n = positions.len();
                ParticleSet::new(positions, vec![cell_volume; n])
            }
            Distribution::Jittered { amplitude, seed } => {
                if !(0.0..0.5).contains(&amplitude) {
                    return bad(format!("jitter amplitude {amplitude} outside [0, 0.5)"));
                }
                let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
                let positions: Vec<V> = lattice_points(lower, h, per_axis)
                    .into_iter()
                    .map(|x| {
                        let dx =
                            V::from_fn(|a| amplitude * h.get(a) * (2.0 * unit_f64(&mut rng) - 1.0));
                        domain.wrap(x + dx)
                    })
                    .collect();
                let n = positions.len();
                ParticleSet::new(positions, vec![cell_volume; n])
            }
            Distribution::Random { seed } => {
                let n: usize = per_axis.iter().product();
                let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
                let len = domain.length();
                let positions: Vec<V> = (0..n)
                    .map(|_| domain.wrap(lower + V::from_fn(|a| len.get(a) * unit_f64(&mut rng))))
                    .collect();
                ParticleSet::new(positions, vec![domain.volume() / n as f64; n])
            }
            Distribution::Hexagonal => {
                if V::DIM != 2 {
                    return bad(format!(
                        "a hexagonal lattice exists in 2D only, not in {}D",
                        V::DIM
                    ));
                }
                let nx = per_axis[0];
                let (lx, ly) = (domain.length().get(0), domain.length().get(1));
                let a = lx / nx as f64;
                let rows = ((ly / (a * 3f64.sqrt() / 2.0) / 2.0).round() as usize).max(1) * 2;
                let dy = ly / rows as f64;
                let mut positions = Vec::with_capacity(nx * rows);
                for r in 0..rows {
                    let shift = if r % 2 == 1 { 0.5 } else { 0.0 };
                    for k in 0..nx {
                        let mut x = lower;
                        x.set(0, lower.get(0) + (k as f64 + 0.25 + shift) * a);
                        x.set(1, lower.get(1) + (r as f64 + 0.5) * dy);
                        positions.push(domain.wrap(x));
                    }
                }
                let n = positions.len();
                ParticleSet::new(positions, vec![lx * ly / n as f64; n])
            }
            Distribution::Mapped { amplitude } => {
                if !(amplitude.abs() < 1.0) {
                    return bad(format!(
                        "map amplitude {amplitude} outside (−1, 1): the map would fold"
                    ));
                }
                let len = domain.length();
                let mut volumes = Vec::new();
                let positions: Vec<V> = lattice_points(lower, h, per_axis)
                    .into_iter()
                    .map(|xi| {
                        let mut jac = cell_volume;
                        let x = V::from_fn(|a| {
                            let theta = 2.0 * PI * (xi.get(a) - lower.get(a)) / len.get(a);
                            jac *= 1.0 + amplitude * theta.cos();
                            xi.get(a) + amplitude * len.get(a) / (2.0 * PI) * theta.sin()
                        });
                        volumes.push(jac);
                        x
                    })
                    .collect();
                ParticleSet::new(positions, volumes)
            }
        }
    }
}

/// Cell-centred lattice points, axis 0 fastest.
fn lattice_points<V: Vector>(lower: V, h: V, per_axis: &[usize]) -> Vec<V> {
    let n: usize = per_axis.iter().product();
    (0..n)
        .map(|mut k| {
            V::from_fn(|a| {
                let ka = k % per_axis[a];
                k /= per_axis[a];
                lower.get(a) + (ka as f64 + 0.5) * h.get(a)
            })
        })
        .collect()
}

/// A uniform sample of `[0, 1)` from the top 53 bits of the generator (portable).
fn unit_f64(rng: &mut Xoshiro256PlusPlus) -> f64 {
    (rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::{DVec2, DVec3};

    #[test]
    fn coincident_particles_are_found_after_wrapping() {
        let domain = Domain::<DVec2>::unit_periodic();
        let set = Distribution::Random { seed: 3 }
            .generate(&domain, &[2000, 1])
            .unwrap();
        let mut x = set.positions().to_vec();
        assert_eq!(coincident_particles(&domain, &x), None);
        // Particle 17 again, one box length away on both axes: the same point once wrapped.
        x.insert(1200, x[17] + DVec2::new(1.0, -1.0));
        let found = coincident_particles(&domain, &x).unwrap();
        // The insertion shifted nothing before index 1200: particle 17 keeps its index.
        assert_eq!(found, (17, 1200));
        // −0 and +0 on a bounded axis are the same coordinate.
        let bounded = Domain::new(DVec2::ZERO, DVec2::ONE, [false; 3]).unwrap();
        let y = [
            DVec2::new(-0.0, 0.5),
            DVec2::new(-0.0, 0.7),
            DVec2::new(0.0, 0.5),
        ];
        assert_eq!(coincident_particles(&bounded, &y), Some((0, 2)));
        assert_eq!(coincident_particles(&bounded, &y[..2]), None);
    }

    fn rel(a: f64, b: f64) -> f64 {
        (a - b).abs() / b.abs()
    }

    #[test]
    fn volumes_sum_to_the_box() {
        let d2 = Domain::new(DVec2::new(-1.0, 0.5), DVec2::new(2.0, 3.0), [true; 3]).unwrap();
        for dist in [
            Distribution::Lattice,
            Distribution::Jittered {
                amplitude: 0.3,
                seed: 7,
            },
            Distribution::Random { seed: 1 },
            Distribution::Hexagonal,
            Distribution::Mapped { amplitude: 0.4 },
        ] {
            let set = dist.generate(&d2, &[20, 30]).unwrap();
            // Σ cos(2π(k + ½)/n) = 0 for n ≥ 2, so even the mapped volumes sum to |box| exactly
            // in exact arithmetic; 1e-12 allows for round-off over 600 terms.
            assert!(
                rel(set.total_volume(), 6.0) < 1e-12,
                "{dist:?}: {}",
                set.total_volume()
            );
            assert!(
                set.positions()
                    .iter()
                    .all(|&x| d2.contains(x) && x.x < 1.0 && x.y < 3.5),
                "{dist:?}"
            );
        }
        let d3 = Domain::<DVec3>::unit_periodic();
        let set = Distribution::Mapped { amplitude: -0.5 }
            .generate(&d3, &[6, 7, 8])
            .unwrap();
        assert_eq!(set.len(), 336);
        assert!(rel(set.total_volume(), 1.0) < 1e-12);
    }

    #[test]
    fn lattice_spacing_and_positions() {
        let d = Domain::<f64>::unit_periodic();
        let set = Distribution::Lattice.generate(&d, &[4]).unwrap();
        assert_eq!(set.positions(), &[0.125, 0.375, 0.625, 0.875]);
        assert_eq!(set.spacing(), 0.25);
    }

    #[test]
    fn mapped_positions_follow_the_map() {
        // n = 4, a = 0.5 on [0, 1): ξ = 0.125 → x = 0.125 + 0.5/(2π) sin(π/4).
        let d = Domain::<f64>::unit_periodic();
        let set = Distribution::Mapped { amplitude: 0.5 }
            .generate(&d, &[4])
            .unwrap();
        let expected = 0.125 + 0.5 / (2.0 * PI) * (PI / 4.0).sin();
        assert!((set.positions()[0] - expected).abs() < 1e-15);
        assert!((set.volumes()[0] - 0.25 * (1.0 + 0.5 * (PI / 4.0).cos())).abs() < 1e-15);
    }

    #[test]
    fn seeded_sets_are_reproducible() {
        let d = Domain::<DVec2>::unit_periodic();
        let a = Distribution::Jittered {
            amplitude: 0.4,
            seed: 42,
        }
        .generate(&d, &[8, 8])
        .unwrap();
        let b = Distribution::Jittered {
            amplitude: 0.4,
            seed: 42,
        }
        .generate(&d, &[8, 8])
        .unwrap();
        let c = Distribution::Jittered {
            amplitude: 0.4,
            seed: 43,
        }
        .generate(&d, &[8, 8])
        .unwrap();
        assert_eq!(a, b);
        assert_ne!(a, c);
        // The jitter stays within ±δh of the lattice point (h = 1/8).
        let lat = Distribution::Lattice.generate(&d, &[8, 8]).unwrap();
        for (x, y) in a.positions().iter().zip(lat.positions()) {
            let r = d.displacement(*x, *y);
            assert!(r.x.abs() <= 0.4 / 8.0 && r.y.abs() <= 0.4 / 8.0);
        }
    }

    #[test]
    fn rejects_bad_parameters() {
        let d = Domain::<DVec3>::unit_periodic();
        assert!(Distribution::Hexagonal.generate(&d, &[4, 4, 4]).is_err());
        assert!(Distribution::Lattice.generate(&d, &[4, 4]).is_err());
        assert!(Distribution::Lattice.generate(&d, &[4, 0, 4]).is_err());
        assert!(
            Distribution::Jittered {
                amplitude: 0.5,
                seed: 0
            }
            .generate(&d, &[4, 4, 4])
            .is_err()
        );
        assert!(
            Distribution::Mapped { amplitude: 1.0 }
                .generate(&d, &[4, 4, 4])
                .is_err()
        );
        assert!(ParticleSet::new(vec![0.0, 1.0], vec![1.0]).is_err());
        let err = ParticleSet::new(vec![0.0, 1.0], vec![1.0, -1.0]).unwrap_err();
        assert!(err.to_string().contains("particle 1"), "{err}");
    }
}
