//! Particle volumes computed from the positions (`docs/theory.md` §2): alternatives to the
//! generator's volumes on disordered sets, where `h^d` volumes are not a partition of the box.

use crate::{Exterior, OperatorError, Particles};
use rayon::prelude::*;
use rsph_geometry::{Domain, NeighborList, Region, Vector};
use rsph_kernels::Kernel;

/// The kernel-sum estimate `w_i = 1 / Σ_j ζ^ε(x_i − x_j)`, the self term `ζ^ε(0)` included
/// (with the pair lengths `ε_ij` under per-particle widths):
/// the inverse of the SPH number density. On a lattice it equals `h^d` up to the kernel's
/// quadrature error; it does not need the volumes of `particles`.
pub fn kernel_sum_volumes<V: Vector>(particles: &Particles<'_, V>) -> Vec<f64> {
    kernel_sum_volumes_with_exterior(particles, None)
}

/// [`kernel_sum_volumes`] in a box with faces: the mirror images of `exterior` (rebuilt for
/// `particles`) join the sum, `Σ_j ζ(x_i − x_j) + Σ_k ζ(x_i − y_k)`, so that next to a face the
/// density is that of the particles continued across it (`docs/theory.md` §12), not half of it.
pub fn kernel_sum_volumes_with_exterior<V: Vector>(
    particles: &Particles<'_, V>,
    exterior: Option<&Exterior<V>>,
) -> Vec<f64> {
    (0..particles.len())
        .into_par_iter()
        .with_min_len(512)
        .map(|i| {
            let xi = particles.positions[i];
            let density: f64 = particles.kernel_value(i, i, 0.0)
                + particles
                    .neighbors
                    .neighbors(i)
                    .iter()
                    .map(|&j| {
                        let j = j as usize;
                        let r = particles.domain.displacement(xi, particles.positions[j]);
                        particles.kernel_value(i, j, r.norm())
                    })
                    .sum::<f64>()
                + exterior.map_or(0.0, |e| e.kernel_sum(particles, i));
            1.0 / density
        })
        .collect()
}

/// Exact Voronoi cells of a 1D set: `w_i = (x_{i+1} − x_{i−1}) / 2` for the sorted neighbours
/// (minimum image on a periodic axis, so the cells tile the box and `Σ w_i = L`); on a closed
/// interval the end cells reach the walls. `None` when two particles coincide.
pub fn voronoi_volumes_1d(domain: &Domain<f64>, positions: &[f64]) -> Option<Vec<f64>> {
    Some(
        cells_1d(domain, positions)?
            .iter()
            .map(|c| c.area)
            .collect(),
    )
}

/// The 1D Voronoi cells `[left, right]`: their lengths and squared reaches.
fn cells_1d(domain: &Domain<f64>, positions: &[f64]) -> Option<Vec<Cell>> {
    let n = positions.len();
    if n == 0 {
        return Some(Vec::new());
    }
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&a, &b| positions[a].total_cmp(&positions[b]));
    let (lo, len) = (domain.lower(), domain.length());
    let periodic = domain.is_periodic(0);
    if order.windows(2).any(|p| positions[p[0]] == positions[p[1]]) {
        return None;
    }
    let mut w = vec![Cell::default(); n];
    for k in 0..n {
        let x = positions[order[k]];
        let left = if k > 0 {
            0.5 * (x + positions[order[k - 1]])
        } else if periodic {
            0.5 * (x + positions[order[n - 1]] - len)
        } else {
            lo
        };
        let right = if k + 1 < n {
            0.5 * (x + positions[order[k + 1]])
        } else if periodic {
            0.5 * (x + positions[order[0]] + len)
        } else {
            lo + len
        };
        if !(right > left) {
            return None;
        }
        let reach = (x - left).max(right - x);
        w[order[k]] = Cell {
            area: right - left,
            reach_squared: reach * reach,
        };
    }
    Some(w)
}

/// Exact Voronoi cells `w_i = |V_i|`, `V_i = {y ∈ Ω : |y − x_i| ≤ |y − x_j| for all j}` (minimum
/// image on periodic axes, so the cells tile the box and `Σ w_i = |Ω|`), in 1D and 2D
/// (`docs/theory.md` §2). In 2D each cell is the box clipped by the bisector half-planes of the
/// neighbours within a radius `R`; it is exact once its farthest vertex lies within `R/2` of
/// `x_i`, since a particle beyond `R` cannot cut it. `R` starts at three mean spacings and is
/// doubled for the cells that are not yet certified, up to half the periodic box.
///
/// # Errors
/// - [`OperatorError::CoincidentParticles`] when two particles share a position;
/// - [`OperatorError::VoronoiCell`] when a cell reaches farther than a quarter of the periodic
///   box (a set with a hole that large);
/// - [`OperatorError::InvalidOption`] in 3D.
pub fn voronoi_volumes<V: Vector>(
    domain: &Domain<V>,
    positions: &[V],
) -> Result<Vec<f64>, OperatorError> {
    Ok(voronoi_cells(domain, positions, None)?
        .iter()
        .map(|c| c.area)
        .collect())
}

/// The Voronoi cells of [`voronoi_volumes`] clipped by a region (`docs/theory.md` §13,
/// "Filling"): `w_i = |V_i ∩ Ω|`, exact for the shapes of [`Region`], so that `Σ w_i = |Ω|`
/// to round-off; the search radius grows until the farthest point of every clipped cell is
/// certified.
///
/// # Errors
/// As [`voronoi_volumes`], and [`OperatorError::InvalidOption`] naming the first particle
/// outside the region.
pub fn voronoi_volumes_in<V: Vector>(
    region: &Region<V>,
    positions: &[V],
) -> Result<Vec<f64>, OperatorError> {
    Ok(voronoi_cells(region.domain(), positions, Some(region))?
        .iter()
        .map(|c| c.area)
        .collect())
}

/// [`voronoi_widths`] of the cells clipped by a region ([`voronoi_volumes_in`]), with the mean
/// spacing `h = (|Ω|/N)^{1/d}` of the region.
///
/// # Errors
/// As [`voronoi_volumes_in`].
pub fn voronoi_widths_in<V: Vector>(
    region: &Region<V>,
    positions: &[V],
) -> Result<Vec<f64>, OperatorError> {
    widths(
        region.area(),
        V::DIM,
        &voronoi_cells(region.domain(), positions, Some(region))?,
        positions.len(),
    )
}

/// `s_i = max(1, ℓ_i / (√d h))` from the cells' reaches.
fn widths(volume: f64, dim: usize, cells: &[Cell], n: usize) -> Result<Vec<f64>, OperatorError> {
    let h = (volume / n.max(1) as f64).powf(1.0 / dim as f64);
    let unit = (dim as f64).sqrt() * h;
    Ok(cells
        .iter()
        .map(|c| (2.0 * c.reach_squared.sqrt() / unit).max(1.0))
        .collect())
}

/// The Voronoi width factors `s_i = max(1, ℓ_i / (√d h))` of `docs/theory.md` §3, with
/// `ℓ_i = 2 max_{y ∈ V_i} |y − x_i|` the reach of the cell of [`voronoi_volumes`] doubled and
/// `h = (|Ω|/N)^{1/d}` the mean spacing: 1 on a square lattice, and large enough that every
/// Voronoi neighbour lies inside the pair support with `η ≥ 1.5`.
///
/// # Errors
/// As [`voronoi_volumes`].
pub fn voronoi_widths<V: Vector>(
    domain: &Domain<V>,
    positions: &[V],
) -> Result<Vec<f64>, OperatorError> {
    widths(
        domain.volume(),
        V::DIM,
        &voronoi_cells(domain, positions, None)?,
        positions.len(),
    )
}

/// Keeps the pairs of `neighbors` inside their own support `κ ε max(s_i, s_j)` (a list built
/// with the widest support, `κ ε max_i s_i`, holds them all): the lists for
/// [`Particles::with_widths`].
pub fn retain_widened_pairs<V: Vector>(
    neighbors: &mut NeighborList,
    domain: &Domain<V>,
    positions: &[V],
    kernel: &Kernel,
    widths: &[f64],
) {
    let support = kernel.support_radius();
    neighbors.retain(|i, j| {
        domain.displacement(positions[i], positions[j]).norm() < support * widths[i].max(widths[j])
    });
}

/// The cells of [`voronoi_volumes`]: areas and squared reaches.
fn voronoi_cells<V: Vector>(
    domain: &Domain<V>,
    positions: &[V],
    region: Option<&Region<V>>,
) -> Result<Vec<Cell>, OperatorError> {
    let region = region.filter(|r| !r.is_box());
    if let Some(r) = region
        && let Some(i) = positions.iter().position(|&x| !r.contains(x))
    {
        return Err(OperatorError::InvalidOption(format!(
            "particle {i} at {:?} is outside the region",
            positions[i].to_array3()
        )));
    }
    match V::DIM {
        1 => {
            let d1 = Domain::new(
                domain.lower().get(0),
                domain.length().get(0),
                domain.periodicity(),
            )
            .map_err(|e| OperatorError::InvalidOption(e.to_string()))?;
            let x: Vec<f64> = positions.iter().map(|p| p.get(0)).collect();
            cells_1d(&d1, &x).ok_or_else(|| {
                let mut order: Vec<usize> = (0..x.len()).collect();
                order.sort_by(|&a, &b| x[a].total_cmp(&x[b]));
                let k = order
                    .windows(2)
                    .position(|p| x[p[0]] == x[p[1]])
                    .unwrap_or(0);
                OperatorError::CoincidentParticles {
                    first: order[k].min(order[k + 1]),
                    second: order[k].max(order[k + 1]),
                }
            })
        }
        2 => voronoi_cells_2d(domain, positions, region),
        d => Err(OperatorError::InvalidOption(format!(
            "Voronoi volumes are computed in 1D and 2D, not in {d}D"
        ))),
    }
}

/// Voronoi cells clipped by a region and measured on a sample grid, in any dimension (the
/// volumes of 3D regions, `docs/theory.md` §13, "Filling"): `w_i = δ^d · #{s ∈ S ∩ Ω : x_i is
/// the particle nearest to s}` for the grid `S` of points `lower + (k + ½) δ_a` with
/// `δ_a = L_a / round(m L_a / h)` (about `h / m`, `m = per_spacing`; ties go to the lower
/// index). Every sample point of `Ω` belongs to exactly one cell, so the volumes partition the
/// sampled region: `Σ w_i = δ^d #(S ∩ Ω)`, which differs from `|Ω|` by the samples of the
/// shell of width `√d δ/2` around the boundary only. On a lattice of spacing `h` with even
/// `m` no sample is equidistant from two particles and the uncut cells are exactly `h^d`.
/// Cells are searched within `2h` of their particle: a sample point farther than that from
/// every particle is an error.
///
/// # Errors
/// [`OperatorError::InvalidOption`] for a spacing that is not positive, `per_spacing = 0`, a
/// particle outside the region, a cell that holds no sample point (naming the particle), a
/// sample point of `Ω` farther than `2h` from every particle; the neighbour search's errors.
pub fn sampled_voronoi_volumes_in<V: Vector>(
    region: &Region<V>,
    positions: &[V],
    spacing: f64,
    per_spacing: usize,
) -> Result<Vec<f64>, OperatorError> {
    let bad = |m: String| Err(OperatorError::InvalidOption(m));
    if !(spacing > 0.0 && spacing.is_finite()) || per_spacing == 0 {
        return bad(format!(
            "sampled Voronoi volumes need a positive spacing and at least one sample per spacing (spacing {spacing}, {per_spacing} per spacing)"
        ));
    }
    if let Some(i) = positions.iter().position(|&x| !region.contains(x)) {
        return bad(format!(
            "particle {i} at {:?} is outside the region",
            positions[i].to_array3()
        ));
    }
    let domain = region.domain();
    let (lo, len) = (domain.lower(), domain.length());
    let mut count = [1usize; 3];
    let mut delta = [1.0f64; 3];
    for a in 0..V::DIM {
        count[a] = ((len.get(a) * per_spacing as f64 / spacing).round() as usize).max(1);
        delta[a] = len.get(a) / count[a] as f64;
    }
    let cell_measure: f64 = delta[..V::DIM].iter().product();
    let rho = 2.0 * spacing;
    let list = NeighborList::build(domain, positions, 2.0 * rho)
        .map_err(|e| OperatorError::InvalidOption(e.to_string()))?;
    let sample = |k: [i64; 3]| {
        V::from_fn(|a| {
            let n = count[a] as i64;
            lo.get(a) + (k[a].rem_euclid(n) as f64 + 0.5) * delta[a]
        })
    };
    let d2 = |s: V, x: V| {
        let r = domain.displacement(s, x);
        r.dot(r)
    };
    let counts: Vec<u64> = (0..positions.len())
        .into_par_iter()
        .with_min_len(64)
        .map(|i| {
            let x = positions[i];
            let near = !region.is_box() && region.closest(x).is_some_and(|c| c.distance < rho);
            let mut by_distance: Vec<(f64, u32)> = list
                .neighbors(i)
                .iter()
                .map(|&j| (d2(positions[j as usize], x), j))
                .collect();
            by_distance.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
            let mut range = [(0i64, 0i64); 3];
            for (a, r) in range.iter_mut().enumerate().take(V::DIM) {
                let t = (x.get(a) - lo.get(a)) / delta[a] - 0.5;
                let reach = rho / delta[a];
                let (mut first, mut last) = ((t - reach).ceil() as i64, (t + reach).floor() as i64);
                if !domain.is_periodic(a) {
                    first = first.max(0);
                    last = last.min(count[a] as i64 - 1);
                }
                *r = (first, last);
            }
            let mut mine = 0u64;
            for k0 in range[0].0..=range[0].1 {
                for k1 in range[1].0..=range[1].1 {
                    for k2 in range[2].0..=range[2].1 {
                        let s = sample([k0, k1, k2]);
                        let di = d2(s, x);
                        if di >= rho * rho {
                            continue;
                        }
                        // A particle j nearer to s than x_i lies within 2|s − x_i| of x_i.
                        let taken = by_distance.iter().take_while(|(q, _)| *q <= 4.0 * di).any(
                            |&(_, j)| {
                                let dj = d2(s, positions[j as usize]);
                                dj < di || (dj == di && (j as usize) < i)
                            },
                        );
                        if !taken && (!near || region.contains(s)) {
                            mine += 1;
                        }
                    }
                }
            }
            mine
        })
        .collect();
    if let Some(i) = counts.iter().position(|&c| c == 0) {
        return bad(format!(
            "the sampled Voronoi cell of particle {i} at {:?} holds no sample point: another particle is too close to it for {per_spacing} samples per spacing",
            positions[i].to_array3()
        ));
    }
    let total = sample_points_in(region, &count, &delta, per_spacing);
    let covered: u64 = counts.iter().sum();
    if covered != total {
        return bad(format!(
            "{} of the {total} sample points of the region are farther than 2h = {:.3e} from every particle: the set has holes wider than 4h",
            total - covered,
            2.0 * rho
        ));
    }
    Ok(counts.iter().map(|&c| c as f64 * cell_measure).collect())
}

/// `#(S ∩ Ω)` for the sample grid of [`sampled_voronoi_volumes_in`], by blocks of `m^d`
/// points: a block farther from the boundary than its half-diagonal is wholly in or out.
fn sample_points_in<V: Vector>(
    region: &Region<V>,
    count: &[usize; 3],
    delta: &[f64; 3],
    m: usize,
) -> u64 {
    let lo = region.domain().lower();
    if region.is_box() {
        return count.iter().map(|&c| c as u64).product();
    }
    let blocks = [0, 1, 2].map(|a| count[a].div_ceil(m));
    let at = |k: [usize; 3]| V::from_fn(|a| lo.get(a) + (k[a] as f64 + 0.5) * delta[a]);
    (0..blocks[0] * blocks[1] * blocks[2])
        .into_par_iter()
        .map(|b| {
            let bk = [
                b % blocks[0],
                (b / blocks[0]) % blocks[1],
                b / (blocks[0] * blocks[1]),
            ];
            let first = [0, 1, 2].map(|a| bk[a] * m);
            let last = [0, 1, 2].map(|a| ((bk[a] + 1) * m).min(count[a]));
            let centre = V::from_fn(|a| lo.get(a) + 0.5 * (first[a] + last[a]) as f64 * delta[a]);
            let half: f64 = (0..V::DIM)
                .map(|a| (0.5 * (last[a] - first[a]) as f64 * delta[a]).powi(2))
                .sum::<f64>()
                .sqrt();
            let size = (0..3).map(|a| (last[a] - first[a]) as u64).product::<u64>();
            if region.closest(centre).is_some_and(|c| c.distance > half) {
                return if region.contains(centre) { size } else { 0 };
            }
            let mut n = 0;
            for k0 in first[0]..last[0] {
                for k1 in first[1]..last[1] {
                    for k2 in first[2]..last[2] {
                        n += u64::from(region.contains(at([k0, k1, k2])));
                    }
                }
            }
            n
        })
        .sum()
}

/// The largest search radius the neighbour list accepts: just under half the shortest periodic
/// edge (no limit on closed axes).
fn largest_radius<V: Vector>(domain: &Domain<V>) -> f64 {
    (0..V::DIM)
        .filter(|&a| domain.is_periodic(a))
        .map(|a| 0.5 * domain.length().get(a) * (1.0 - 1e-9))
        .fold(f64::INFINITY, f64::min)
}

fn voronoi_cells_2d<V: Vector>(
    domain: &Domain<V>,
    positions: &[V],
    region: Option<&Region<V>>,
) -> Result<Vec<Cell>, OperatorError> {
    let n = positions.len();
    let mut w: Vec<Option<Cell>> = vec![None; n];
    if n == 0 {
        return Ok(Vec::new());
    }
    let max_radius = largest_radius(domain);
    let mut radius = (3.0 * (domain.volume() / n as f64).sqrt()).min(max_radius);
    let mut pending: Vec<usize> = (0..n).collect();
    loop {
        let neighbors = NeighborList::build(domain, positions, radius)
            .map_err(|e| OperatorError::InvalidOption(e.to_string()))?;
        let cells: Vec<Result<Cell, OperatorError>> = pending
            .par_iter()
            .with_min_len(256)
            .map_init(
                || (Vec::with_capacity(16), Vec::with_capacity(16)),
                |(poly, scratch), &i| {
                    cell_2d(domain, positions, &neighbors, i, region, poly, scratch)
                },
            )
            .collect();
        let mut next = Vec::new();
        for (&i, cell) in pending.iter().zip(cells) {
            let cell = cell?;
            if 4.0 * cell.reach_squared <= radius * radius {
                w[i] = Some(cell);
            } else if radius >= max_radius {
                return Err(OperatorError::VoronoiCell {
                    particle: i,
                    position: format!("{:?}", positions[i].to_array3()),
                    reach: cell.reach_squared.sqrt(),
                    radius,
                });
            } else {
                next.push(i);
            }
        }
        if next.is_empty() {
            return Ok(w.into_iter().flatten().collect());
        }
        pending = next;
        radius = (2.0 * radius).min(max_radius);
    }
}

/// A clipped cell: its area and the squared distance from `x_i` to its farthest vertex.
#[derive(Clone, Copy, Default)]
struct Cell {
    area: f64,
    reach_squared: f64,
}

/// The cell of particle `i` among its listed neighbours, in coordinates relative to `x_i`:
/// the square `[−R, R]²` cut by the walls of closed axes, then by every bisector half-plane
/// `y·s ≤ |s|²/2`, `s = x_j − x_i` (Sutherland–Hodgman on a convex polygon); with a region,
/// its area and reach are those of the cell's part inside the region.
fn cell_2d<V: Vector>(
    domain: &Domain<V>,
    positions: &[V],
    neighbors: &NeighborList,
    i: usize,
    region: Option<&Region<V>>,
    poly: &mut Vec<[f64; 2]>,
    scratch: &mut Vec<[f64; 2]>,
) -> Result<Cell, OperatorError> {
    let xi = positions[i];
    let r = neighbors.radius();
    let mut lo = [-r; 2];
    let mut hi = [r; 2];
    for a in 0..2 {
        if !domain.is_periodic(a) {
            lo[a] = lo[a].max(domain.lower().get(a) - xi.get(a));
            hi[a] = hi[a].min(domain.upper().get(a) - xi.get(a));
        }
    }
    poly.clear();
    poly.extend([
        [lo[0], lo[1]],
        [hi[0], lo[1]],
        [hi[0], hi[1]],
        [lo[0], hi[1]],
    ]);
    let mut reach_squared = reach(poly);
    for &j in neighbors.neighbors(i) {
        let d = domain.displacement(positions[j as usize], xi);
        let s = [d.get(0), d.get(1)];
        let s2 = s[0] * s[0] + s[1] * s[1];
        if s2 == 0.0 {
            let j = j as usize;
            return Err(OperatorError::CoincidentParticles {
                first: i.min(j),
                second: i.max(j),
            });
        }
        // A bisector at distance |s|/2 cannot cut a cell that lies within it.
        if s2 >= 4.0 * reach_squared {
            continue;
        }
        clip(poly, scratch, s, 0.5 * s2);
        std::mem::swap(poly, scratch);
        reach_squared = reach(poly);
    }
    if let Some(r) = region
        && r.closest(xi)
            .is_some_and(|c| c.distance * c.distance < reach_squared)
    {
        let x = [xi.get(0), xi.get(1)];
        let cell: Vec<[f64; 2]> = poly.iter().map(|v| [v[0] + x[0], v[1] + x[1]]).collect();
        return Ok(Cell {
            area: r.area_in(&cell),
            reach_squared: r.reach_squared_in(&cell, x),
        });
    }
    Ok(Cell {
        area: area(poly),
        reach_squared,
    })
}

/// `out = poly ∩ {y : y·s ≤ c}` for a convex polygon listed counter-clockwise.
fn clip(poly: &[[f64; 2]], out: &mut Vec<[f64; 2]>, s: [f64; 2], c: f64) {
    out.clear();
    let Some(&last) = poly.last() else {
        return;
    };
    let mut a = last;
    let mut fa = a[0] * s[0] + a[1] * s[1] - c;
    for &b in poly {
        let fb = b[0] * s[0] + b[1] * s[1] - c;
        if (fa <= 0.0) != (fb <= 0.0) {
            let t = fa / (fa - fb);
            out.push([a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])]);
        }
        if fb <= 0.0 {
            out.push(b);
        }
        (a, fa) = (b, fb);
    }
}

/// The squared distance from the origin to the farthest vertex.
fn reach(poly: &[[f64; 2]]) -> f64 {
    poly.iter()
        .map(|v| v[0] * v[0] + v[1] * v[1])
        .fold(0.0, f64::max)
}

/// The shoelace formula `½ Σ_k v_k × v_{k+1}`.
fn area(poly: &[[f64; 2]]) -> f64 {
    let Some(&last) = poly.last() else {
        return 0.0;
    };
    let mut a = last;
    let mut twice = 0.0;
    for &b in poly {
        twice += a[0] * b[1] - a[1] * b[0];
        a = b;
    }
    0.5 * twice
}

#[cfg(test)]
mod tests {
    use super::*;
    use rsph_geometry::{DVec2, Distribution, NeighborList};
    use rsph_kernels::{Kernel, KernelKind};

    #[test]
    fn voronoi_cells_tile_the_interval() {
        let d = Domain::<f64>::unit_periodic();
        // Hand-computed: points 0.1, 0.3, 0.9 on the unit circle: midpoints 0.2, 0.6, 1.0 (≡ 0).
        let w = voronoi_volumes_1d(&d, &[0.3, 0.9, 0.1]).unwrap();
        for (a, b) in w.iter().zip([0.4, 0.4, 0.2]) {
            assert!((a - b).abs() < 1e-15);
        }
        // Reaches 0.3, 0.3, 0.1 against h = 1/3: widths 1.8, 1.8 and max(1, 0.6) = 1.
        let s = voronoi_widths(&d, &[0.3, 0.9, 0.1]).unwrap();
        for (a, b) in s.iter().zip([1.8, 1.8, 1.0]) {
            assert!((a - b).abs() < 1e-14, "{s:?}");
        }
        let closed = Domain::new(0.0, 1.0, [false; 3]).unwrap();
        let w = voronoi_volumes_1d(&closed, &[0.3, 0.9, 0.1]).unwrap();
        for (a, b) in w.iter().zip([0.4, 0.4, 0.2]) {
            assert!((a - b).abs() < 1e-15, "{w:?}");
        }
        let set = Distribution::Jittered {
            amplitude: 0.4,
            seed: 2,
        }
        .generate(&d, &[100])
        .unwrap();
        let w = voronoi_volumes_1d(&d, set.positions()).unwrap();
        assert!((w.iter().sum::<f64>() - 1.0).abs() < 1e-13);
        assert!(voronoi_volumes_1d(&d, &[0.5, 0.5]).is_none());
    }

    #[test]
    fn kernel_sums_in_a_closed_box_count_the_mirror_images() {
        // On a lattice the images complete the closed box's lattice into the periodic one, so
        // the kernel-sum volumes with the exterior are those of the periodic box (to the
        // round-off of the sums, 1e-14 relative); without the images a corner particle sees a
        // quarter of its support besides itself, and its volume is 1.78 times too large.
        let periodic = Domain::<DVec2>::unit_periodic();
        let closed = Domain::new(DVec2::ZERO, DVec2::ONE, [false; 3]).unwrap();
        let x = set_2d(Distribution::Lattice, &periodic, 16);
        let w = vec![1.0 / 256.0; x.len()];
        let kernel = Kernel::new(KernelKind::WendlandC2, 2, 1.5 / 16.0).unwrap();
        let volumes = |d: &Domain<DVec2>, images: bool| {
            let list = NeighborList::build(d, &x, kernel.support_radius()).unwrap();
            let p = Particles::new(d, &x, &w, &list, &kernel);
            let mut e = Exterior::new(d);
            e.rebuild(&p).unwrap();
            kernel_sum_volumes_with_exterior(&p, images.then_some(&e))
        };
        let reference = volumes(&periodic, false);
        let with = volumes(&closed, true);
        let without = volumes(&closed, false);
        for i in 0..x.len() {
            assert!(
                (with[i] - reference[i]).abs() < 1e-14 * reference[i],
                "particle {i}"
            );
        }
        let corner = (0..x.len())
            .find(|&i| x[i].x < 0.1 && x[i].y < 0.1)
            .unwrap();
        assert!(
            without[corner] > 1.5 * reference[corner],
            "{}",
            without[corner]
        );
    }

    /// Positions of a 2D set as `DVec2`s.
    fn set_2d(dist: Distribution, domain: &Domain<DVec2>, n: usize) -> Vec<DVec2> {
        dist.generate(domain, &[n, n]).unwrap().positions().to_vec()
    }

    #[test]
    fn widened_pairs_are_those_inside_their_own_support() {
        // Against the O(N²) test |x_i − x_j| < κ ε max(s_i, s_j) on a random 2D set with its
        // Voronoi widths.
        let d = Domain::<DVec2>::unit_periodic();
        let x = set_2d(Distribution::Random { seed: 4 }, &d, 24);
        let s = voronoi_widths(&d, &x).unwrap();
        let kernel = Kernel::new(KernelKind::WendlandC2, 2, 1.5 / 24.0).unwrap();
        let widest = s.iter().copied().fold(1.0, f64::max);
        let mut list = NeighborList::build(&d, &x, kernel.support_radius() * widest).unwrap();
        retain_widened_pairs(&mut list, &d, &x, &kernel, &s);
        for i in 0..x.len() {
            let mut got = list.neighbors(i).to_vec();
            got.sort_unstable();
            let expected: Vec<u32> = (0..x.len())
                .filter(|&j| {
                    j != i
                        && d.displacement(x[i], x[j]).length()
                            < kernel.support_radius() * s[i].max(s[j])
                })
                .map(|j| j as u32)
                .collect();
            assert_eq!(got, expected, "particle {i}");
        }
    }

    #[test]
    fn voronoi_cells_of_lattices_are_the_spacing() {
        // Square lattice: squares h²; hexagonal lattice: regular hexagons of area (√3/2) a²,
        // which the generator's volumes state as |Ω| / N.
        let d = Domain::<DVec2>::unit_periodic();
        let w = voronoi_volumes(&d, &set_2d(Distribution::Lattice, &d, 20)).unwrap();
        assert!(
            w.iter().all(|&wi| (wi - 1.0 / 400.0).abs() < 1e-15),
            "{w:?}"
        );
        let s = voronoi_widths(&d, &set_2d(Distribution::Lattice, &d, 20)).unwrap();
        assert!(s.iter().all(|&si| (si - 1.0).abs() < 1e-12), "{s:?}");
        let hex = Distribution::Hexagonal.generate(&d, &[16, 16]).unwrap();
        let w = voronoi_volumes(&d, hex.positions()).unwrap();
        for (a, b) in w.iter().zip(hex.volumes()) {
            assert!((a / b - 1.0).abs() < 1e-12, "{a} vs {b}");
        }
    }

    #[test]
    fn voronoi_cells_tile_the_box() {
        // Σ_i |V_i| = |Ω| is independent of how each cell was clipped: an overlap or a gap
        // left by a missed neighbour shows at O(h²), far above the 1e-12 round-off band.
        let periodic = Domain::<DVec2>::unit_periodic();
        let closed = Domain::new(DVec2::new(-1.0, 0.5), DVec2::new(2.0, 0.75), [false; 3]).unwrap();
        for dist in [
            Distribution::Jittered {
                amplitude: 0.4,
                seed: 3,
            },
            Distribution::Random { seed: 4 },
        ] {
            for d in [periodic, closed] {
                let w = voronoi_volumes(&d, &set_2d(dist, &d, 40)).unwrap();
                let total: f64 = w.iter().sum();
                assert!(
                    (total - d.volume()).abs() < 1e-12,
                    "{dist:?} periodic {}: {total} vs {}",
                    d.is_periodic(0),
                    d.volume()
                );
                assert!(w.iter().all(|&wi| wi > 0.0));
            }
        }
    }

    #[test]
    fn voronoi_cells_match_nearest_particle_counts() {
        // Independent of clipping: colour a fine grid of sample points by their nearest
        // particle (brute force, minimum image) and compare each count × dx² with |V_i|. Only
        // samples within dx/√2 of a cell edge can be miscounted, so the error is at most
        // √2 dx × perimeter ≤ √2 dx × 4 (a convex cell in the unit square).
        let m = 1000;
        let dx = 1.0 / m as f64;
        let tolerance = 4.0 * std::f64::consts::SQRT_2 * dx;
        for periodic in [true, false] {
            let d = Domain::new(DVec2::ZERO, DVec2::ONE, [periodic; 3]).unwrap();
            let x = set_2d(Distribution::Random { seed: 9 }, &d, 8);
            let w = voronoi_volumes(&d, &x).unwrap();
            let s = voronoi_widths(&d, &x).unwrap();
            let mut count = vec![0usize; x.len()];
            // The farthest sample of each cell: within dx/√2 below the reach ℓ_i/2 (a vertex
            // lies within half a pixel diagonal of a sample of its cell), never above it.
            let mut far = vec![0.0f64; x.len()];
            for a in 0..m {
                for b in 0..m {
                    let y = DVec2::new((a as f64 + 0.5) * dx, (b as f64 + 0.5) * dx);
                    let nearest = (0..x.len())
                        .min_by(|&i, &j| {
                            let di = d.displacement(y, x[i]).length_squared();
                            let dj = d.displacement(y, x[j]).length_squared();
                            di.total_cmp(&dj)
                        })
                        .unwrap();
                    count[nearest] += 1;
                    far[nearest] = far[nearest].max(d.displacement(y, x[nearest]).length());
                }
            }
            // ℓ_i = √2 h s_i where s_i > 1 (h = 1/8).
            for (i, (&si, &fi)) in s.iter().zip(&far).enumerate() {
                let reach = 0.5 * si * std::f64::consts::SQRT_2 / 8.0;
                assert!(
                    si >= 1.0 && fi <= reach + 1e-12,
                    "particle {i}: {fi} > {reach}"
                );
                // Sharp corners keep their nearest samples up to a few pixels away.
                if si > 1.0 {
                    assert!(fi >= reach - 10.0 * dx, "particle {i}: {fi} ≪ {reach}");
                }
            }
            for (i, (&wi, &c)) in w.iter().zip(&count).enumerate() {
                let sampled = c as f64 * dx * dx;
                assert!(
                    (wi - sampled).abs() < tolerance,
                    "periodic {periodic}, particle {i}: {wi} vs sampled {sampled}"
                );
            }
        }
    }

    #[test]
    fn voronoi_cells_need_no_more_than_the_certified_radius() {
        // A hole forces larger search radii for the cells around it; clipping every cell by
        // all other particles (O(N²), from the box-sized square) must give the same areas.
        let d = Domain::<DVec2>::unit_periodic();
        let x: Vec<DVec2> = set_2d(
            Distribution::Jittered {
                amplitude: 0.3,
                seed: 5,
            },
            &d,
            24,
        )
        .into_iter()
        .filter(|p| (*p - DVec2::splat(0.5)).length() > 0.2)
        .collect();
        let w = voronoi_volumes(&d, &x).unwrap();
        let (mut poly, mut scratch) = (Vec::new(), Vec::new());
        for (i, &wi) in w.iter().enumerate() {
            poly.clear();
            poly.extend([[-0.5, -0.5], [0.5, -0.5], [0.5, 0.5], [-0.5, 0.5]]);
            for (j, &xj) in x.iter().enumerate() {
                if j != i {
                    let s = d.displacement(xj, x[i]);
                    clip(&poly, &mut scratch, [s.x, s.y], 0.5 * s.length_squared());
                    std::mem::swap(&mut poly, &mut scratch);
                }
            }
            assert!(
                (wi - area(&poly)).abs() < 1e-14,
                "particle {i}: {wi} vs {}",
                area(&poly)
            );
        }
        let big = w.iter().cloned().fold(0.0, f64::max);
        // The hole's area π 0.2² shared among its ~30 rim particles: cells ≳ 4 h².
        assert!(
            big > 4.0 / 576.0,
            "the hole's neighbours have large cells: {big}"
        );
    }

    #[test]
    fn voronoi_errors_name_the_particles() {
        let d = Domain::<DVec2>::unit_periodic();
        let x = [
            DVec2::new(0.1, 0.2),
            DVec2::new(0.7, 0.3),
            DVec2::new(0.1, 0.2),
        ];
        match voronoi_volumes(&d, &x) {
            Err(OperatorError::CoincidentParticles { first, second }) => {
                assert_eq!((first, second), (0, 2))
            }
            other => panic!("{other:?}"),
        }
        // Two particles in a periodic unit square: each cell reaches ~0.5 from its particle,
        // beyond what a radius under 1/2 certifies.
        let x = [DVec2::new(0.25, 0.5), DVec2::new(0.75, 0.5)];
        assert!(matches!(
            voronoi_volumes(&d, &x),
            Err(OperatorError::VoronoiCell { .. })
        ));
        let d3 = Domain::<rsph_geometry::DVec3>::unit_periodic();
        assert!(voronoi_volumes(&d3, &[rsph_geometry::DVec3::ZERO]).is_err());
        let d1 = Domain::<f64>::unit_periodic();
        match voronoi_volumes(&d1, &[0.3, 0.1, 0.3]) {
            Err(OperatorError::CoincidentParticles { first, second }) => {
                assert_eq!((first, second), (0, 2))
            }
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn kernel_sum_volumes_are_the_spacing_on_a_lattice() {
        // On a lattice Σ_j ζ(x_i − x_j) h^d is a quadrature of ∫ζ = 1; for Wendland C2 with
        // ε = 1.5h in 2D it is 1.0051 (the aliasing of ζ's Fourier transform at 2π/h), so the
        // volumes are h²/1.0051: the band is 1 %.
        let d = Domain::<rsph_geometry::DVec2>::unit_periodic();
        let set = Distribution::Lattice.generate(&d, &[32, 32]).unwrap();
        let k = Kernel::new(KernelKind::WendlandC2, 2, 1.5 * set.spacing()).unwrap();
        let nl = NeighborList::build(&d, set.positions(), k.support_radius()).unwrap();
        let p = Particles::new(&d, set.positions(), set.volumes(), &nl, &k);
        let w = kernel_sum_volumes(&p);
        let h2 = set.volumes()[0];
        assert!(
            w.iter().all(|&wi| (wi / h2 - 1.0).abs() < 1e-2),
            "{} vs {h2}",
            w[0]
        );
        // All equal on a lattice (translation invariance), to round-off.
        assert!(w.iter().all(|&wi| (wi - w[0]).abs() < 1e-15 * w[0] * 100.0));
    }
    /// The cells of `sampled_voronoi_volumes_in` by brute force: every sample point of the
    /// grid in `Ω`, its nearest particle over all of them (minimum image, ties to the lower
    /// index).
    fn brute_sampled<V: Vector>(region: &Region<V>, x: &[V], h: f64, m: usize) -> Vec<u64> {
        let d = region.domain();
        let mut count = [1usize; 3];
        let mut delta = [1.0; 3];
        for a in 0..V::DIM {
            count[a] = (d.length().get(a) * m as f64 / h).round() as usize;
            delta[a] = d.length().get(a) / count[a] as f64;
        }
        let mut c = vec![0u64; x.len()];
        for k0 in 0..count[0] {
            for k1 in 0..count[1] {
                for k2 in 0..count[2] {
                    let k = [k0, k1, k2];
                    let s = V::from_fn(|a| d.lower().get(a) + (k[a] as f64 + 0.5) * delta[a]);
                    if !region.contains(s) {
                        continue;
                    }
                    let mut best = (f64::INFINITY, 0);
                    for (j, &p) in x.iter().enumerate() {
                        let r = d.displacement(s, p);
                        if r.dot(r) < best.0 {
                            best = (r.dot(r), j);
                        }
                    }
                    c[best.1] += 1;
                }
            }
        }
        c
    }

    #[test]
    fn sampled_cells_are_the_nearest_particle_counts_and_tile_the_region() {
        use rsph_geometry::{DVec3, Mesh, Role, Shape, TaggedShape};
        use std::sync::Arc;
        let domain =
            Domain::new(DVec3::splat(-1.0), DVec3::splat(2.0), [true, false, true]).unwrap();
        let region = Region::new(
            domain,
            vec![
                TaggedShape {
                    shape: Shape::Ball {
                        center: [0.3, 0.0, 0.1],
                        radius: 0.35,
                    },
                    role: Role::Outside,
                    tag: "ball".into(),
                },
                TaggedShape {
                    shape: Shape::Solid {
                        mesh: Arc::new(Mesh::sphere([-0.45, 0.1, 0.0], 0.3, 1).unwrap()),
                    },
                    role: Role::Outside,
                    tag: "part".into(),
                },
            ],
        )
        .unwrap();
        for dist in [
            Distribution::Lattice,
            Distribution::Jittered {
                amplitude: 0.3,
                seed: 4,
            },
        ] {
            let set = dist.generate(&domain, &[10, 10, 10]).unwrap();
            let h = set.spacing();
            let set = region.clip(set, 0.25 * h).unwrap();
            let x = set.positions();
            for m in [2, 3] {
                let w = sampled_voronoi_volumes_in(&region, x, h, m).unwrap();
                let c = brute_sampled(&region, x, h, m);
                let cell = (h / m as f64).powi(3);
                for i in 0..x.len() {
                    assert!(
                        (w[i] - c[i] as f64 * cell).abs() < 1e-15,
                        "{dist:?} m = {m}: particle {i}: {} vs {} samples",
                        w[i] / cell,
                        c[i]
                    );
                }
                // The sampled region differs from Ω by the shell of half-width √3 δ/2 around
                // the two surfaces (areas 1.54 and 1.1), at most.
                let total: f64 = w.iter().sum();
                let shell = (4.0 * std::f64::consts::PI * 0.35f64.powi(2)
                    + 4.0 * std::f64::consts::PI * 0.09)
                    * 3f64.sqrt()
                    * h
                    / m as f64;
                assert!(
                    (total - region.area()).abs() < shell,
                    "{total} {}",
                    region.area()
                );
            }
        }
    }

    #[test]
    fn sampled_cells_of_lattices_are_the_spacing_and_approach_the_exact_cells() {
        use rsph_geometry::DVec3;
        let cube = Domain::<DVec3>::unit_periodic();
        let set = Distribution::Lattice
            .generate(&cube, &[12, 12, 12])
            .unwrap();
        let region = Region::new(cube, Vec::new()).unwrap();
        let w = sampled_voronoi_volumes_in(&region, set.positions(), set.spacing(), 4).unwrap();
        let h3 = set.spacing().powi(3);
        assert!(w.iter().all(|&v| (v - h3).abs() < 1e-15 * h3.max(1.0)));
        // 2D jittered set: the sampled cells approach the exact ones at the rate of the
        // sample spacing (mean error ∝ δ: at least 3× smaller from m = 4 to m = 16).
        let square = Domain::<DVec2>::unit_periodic();
        let x = set_2d(
            Distribution::Jittered {
                amplitude: 0.4,
                seed: 9,
            },
            &square,
            24,
        );
        let exact = voronoi_volumes(&square, &x).unwrap();
        let plane = Region::new(square, Vec::new()).unwrap();
        let h = 1.0 / 24.0;
        let error = |m: usize| {
            let w = sampled_voronoi_volumes_in(&plane, &x, h, m).unwrap();
            assert!((w.iter().sum::<f64>() - 1.0).abs() < 1e-12);
            w.iter()
                .zip(&exact)
                .map(|(a, b)| (a - b).abs())
                .sum::<f64>()
                / (x.len() as f64 * h * h)
        };
        let (coarse, fine) = (error(4), error(16));
        assert!(fine < 0.05 && fine * 3.0 < coarse, "{coarse} {fine}");
    }

    #[test]
    fn sampled_cells_refuse_holes_and_outsiders() {
        let square = Domain::<DVec2>::unit_periodic();
        let plane = Region::new(square, Vec::new()).unwrap();
        let h = 1.0 / 20.0;
        let x: Vec<DVec2> = set_2d(Distribution::Lattice, &square, 20)
            .into_iter()
            .filter(|p| (*p - DVec2::splat(0.5)).length() > 0.3)
            .collect();
        let e = sampled_voronoi_volumes_in(&plane, &x, h, 4)
            .unwrap_err()
            .to_string();
        assert!(e.contains("farther than 2h"), "{e}");
        let e = sampled_voronoi_volumes_in(&plane, &x, 0.0, 4)
            .unwrap_err()
            .to_string();
        assert!(e.contains("positive spacing"), "{e}");
        // A lattice point replaced by three particles 1e-4 apart: the middle one's cell is a
        // slab 1e-4 wide between sample columns 0.025 apart.
        let mut x = set_2d(Distribution::Lattice, &square, 20);
        let c = x[210] + DVec2::new(0.003, 0.0035);
        x[210] = c - DVec2::new(1e-4, 0.0);
        x.push(c);
        x.push(c + DVec2::new(1e-4, 0.0));
        let e = sampled_voronoi_volumes_in(&plane, &x, h, 2)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("particle 400") && e.contains("holds no sample point"),
            "{e}"
        );
    }
}
