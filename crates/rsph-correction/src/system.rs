//! The constraint system `G Ω Gᵀ λ = r` of one particle set, matrix-free (`docs/theory.md` §11,
//! "The Lagrange system"): the weights `ω_ij = |C_ij|`, the right-hand sides (the defect of the
//! pair vectors), the product, the residual norms and dot products of the conjugate gradient,
//! the block-Jacobi preconditioner, and the correction `δ_ij` the multipliers give.

use crate::BoundaryTargets;
use crate::CorrectionError;
use rayon::prelude::*;
use rsph_geometry::{Matrix, Vector};
use rsph_operators::{Pairs, Particles, Renormalization, split_by_particle};

/// Particles per parallel task (fixed, so that partial sums do not depend on the thread count).
pub(crate) const CHUNK: usize = 1024;

/// The system `G Ω Gᵀ λ = r` of one particle set, matrix-free.
pub(crate) struct System<'a, 'p, V: Vector> {
    /// The particle set.
    pub(crate) p: &'a Particles<'p, V>,
    /// `ω_ij = |C_ij|` per directed pair.
    pub(crate) omega: Vec<f64>,
    /// Right-hand sides `r^α` (layout of the multipliers).
    pub(crate) rhs: Vec<f64>,
    /// Per-row scales of the residual: `Σ_j |C_ij|` (zero order), `w_i` (first order).
    scale0: Vec<f64>,
    /// Inverse diagonal blocks, `(1+d) × (1+d)` row-major, one after the other.
    precond: Vec<f64>,
    /// The relative max-norm of the first right-hand sides (the defect of `A`).
    pub(crate) initial_residual: f64,
    /// The boundary's terms in the constraints (`docs/theory.md` §13).
    targets: Option<&'a BoundaryTargets<V>>,
    /// With the rows tied (no pair across a seam, [`BoundaryTargets`]): the inverse Gram
    /// matrix of the null vectors `(λ = 1, μ = 0)` and `(λ_i = 2 x^β_i, μ_i = e_β)`, which the
    /// conjugate gradient projects out of its directions ([`System::project`]).
    null_gram: Option<Vec<f64>>,
    /// The centroid of the positions (for the null vectors).
    centre: V,
}

impl<'a, 'p, V: Vector> System<'a, 'p, V> {
    /// Stores `A_ij` into `a`, computes `ω`, the right-hand sides and the preconditioner.
    /// With `targets`, the constraints have the boundary's terms (`docs/theory.md` §13).
    pub(crate) fn with_targets(
        p: &'a Particles<'p, V>,
        b: &Renormalization<V>,
        a: &mut Vec<V>,
        targets: Option<&'a BoundaryTargets<V>>,
    ) -> Result<Self, CorrectionError> {
        let d = V::DIM;
        let bs = 1 + d;
        let m = d * bs;
        let n = p.len();
        // A_ij from the pair loop of the operators, then ω_ij = w_i w_j |A_ij|.
        *a = Pairs::new(*p, b).vectors();
        let mut omega = vec![0.0; a.len()];
        let offsets = p.neighbors.offsets();
        split_by_particle(p.neighbors, &mut omega)
            .into_par_iter()
            .for_each(|(range, o)| {
                let a = &a[offsets[range.start]..];
                let mut k = 0;
                for i in range {
                    let wi = p.volumes[i];
                    for &j in p.neighbors.neighbors(i) {
                        o[k] = (wi * p.volumes[j as usize]) * a[k].norm();
                        k += 1;
                    }
                }
            });
        connected(p, &omega)?;
        // Per particle: scales, preconditioner.
        let mut scale0 = vec![0.0; n];
        let mut precond = vec![0.0; n * bs * bs];
        let bad: Vec<Option<usize>> = scale0
            .par_chunks_mut(CHUNK)
            .zip(precond.par_chunks_mut(CHUNK * bs * bs))
            .enumerate()
            .map(|(c, (s0, pc))| {
                let mut bad = None;
                for (li, i) in (c * CHUNK..(c * CHUNK + s0.len())).enumerate() {
                    let xi = p.positions[i];
                    let mut diag = [0.0; 16];
                    let mut sum_abs = 0.0;
                    for (k, &j) in p.neighbors.range(i).zip(p.neighbors.neighbors(i)) {
                        let j = j as usize;
                        let s = p.domain.displacement(p.positions[j], xi);
                        let w = omega[k];
                        sum_abs += w;
                        let v = unit_and(s);
                        for x in 0..bs {
                            for y in 0..bs {
                                diag[x * 4 + y] += w * v[x] * v[y];
                            }
                        }
                    }
                    s0[li] = sum_abs;
                    match invert_spd(&diag, bs) {
                        Some(inv) if sum_abs > 0.0 => {
                            for x in 0..bs {
                                for y in 0..bs {
                                    pc[(li * bs + x) * bs + y] = inv[x * 4 + y];
                                }
                            }
                        }
                        _ => {
                            bad.get_or_insert(i);
                        }
                    }
                }
                bad
            })
            .collect();
        if let Some(i) = bad.into_iter().flatten().next() {
            return Err(CorrectionError::DegenerateNeighbourhood {
                particle: i,
                position: format!("{:?}", p.positions[i]),
                neighbors: p.neighbors.neighbors(i).len(),
            });
        }
        let mut sys = Self {
            p,
            omega,
            rhs: vec![0.0; n * m],
            scale0,
            precond,
            initial_residual: 0.0,
            targets,
            null_gram: None,
            centre: V::ZERO,
        };
        if targets.is_some_and(|t| t.tied) {
            sys.centre = p.positions.iter().fold(V::ZERO, |c, &x| c + x) * (1.0 / n.max(1) as f64);
            sys.null_gram = Some(sys.gram_of_null_vectors());
        }
        sys.set_defect(a);
        sys.initial_residual = sys.residual_norm(&sys.rhs).into_iter().fold(0.0, f64::max);
        Ok(sys)
    }

    /// The right-hand sides: the defect of the pair vectors `a` (`docs/theory.md` §11),
    /// `r^α_{i,0} = −Σ_j C^α_ij`, `r^α_{i,β} = w_i δ_αβ − Σ_j C^α_ij (x_j − x_i)^β` with
    /// `C_ij = w_i w_j a_ij`: of `A` for the first solve, of the corrected vectors for the
    /// refinement rounds; with boundary targets also `− w_i b^α_i` and `− w_i N^{αβ}_i`
    /// (`docs/theory.md` §13).
    pub(crate) fn set_defect(&mut self, a: &[V]) {
        let d = V::DIM;
        let bs = 1 + d;
        let m = d * bs;
        let p = self.p;
        let n = p.len();
        let targets = self.targets;
        self.rhs
            .par_chunks_mut(m * CHUNK)
            .enumerate()
            .for_each(|(c, r)| {
                for (li, i) in (c * CHUNK..(c * CHUNK + r.len() / m)).enumerate() {
                    let xi = p.positions[i];
                    let wi = p.volumes[i];
                    let r = &mut r[li * m..(li + 1) * m];
                    r.fill(0.0);
                    for al in 0..d {
                        r[al * bs + 1 + al] = wi;
                    }
                    if let Some(t) = targets {
                        let (b, n) = (t.zero[i], t.first[i]);
                        for al in 0..d {
                            r[al * bs] -= wi * b.get(al);
                            for be in 0..d {
                                r[al * bs + 1 + be] -= wi * n.get(al, be);
                            }
                        }
                    }
                    for (k, &j) in p.neighbors.range(i).zip(p.neighbors.neighbors(i)) {
                        let j = j as usize;
                        let s = p.domain.displacement(p.positions[j], xi);
                        let c = a[k] * (wi * p.volumes[j]);
                        for al in 0..d {
                            let ca = c.get(al);
                            r[al * bs] -= ca;
                            for be in 0..d {
                                r[al * bs + 1 + be] -= ca * s.get(be);
                            }
                        }
                    }
                }
            });
        // The zero-order right-hand sides sum to zero (C is antisymmetric) up to round-off:
        // remove the round-off so that the system is compatible.
        for al in 0..d {
            let mean = self.rhs.iter().skip(al * bs).step_by(m).sum::<f64>() / n as f64;
            self.rhs
                .iter_mut()
                .skip(al * bs)
                .step_by(m)
                .for_each(|x| *x -= mean);
        }
    }

    /// The null vector `k` of one right-hand side at particle `i`, entry `e` of its block
    /// (`e = 0` for `λ`, `1 + β` for `μ^β`), `x` relative to the centroid: `λ_i = c +
    /// 2 μ·x_i + x_iᵀ A x_i`, `μ_i = μ + A x_i` for `c = 1` (`k = 0`), `μ = e_β`
    /// (`k = 1 + β`), `A = e_β e_γᵀ + e_γ e_βᵀ` for `β < γ` and `e_β e_βᵀ` for `β = γ` (the
    /// pairs in order).
    fn null_entry(&self, k: usize, i: usize, e: usize) -> f64 {
        let d = V::DIM;
        let x = self.p.positions[i] - self.centre;
        if k == 0 {
            return f64::from(u8::from(e == 0));
        }
        if k <= d {
            let b = k - 1;
            return if e == 0 {
                2.0 * x.get(b)
            } else {
                f64::from(u8::from(e == k))
            };
        }
        let (b, g) = sym_pair(d, k - 1 - d);
        if e == 0 {
            if b == g {
                x.get(b) * x.get(b)
            } else {
                2.0 * x.get(b) * x.get(g)
            }
        } else {
            let r = e - 1;
            match (r == b, r == g) {
                (true, true) => x.get(b),
                (true, false) => x.get(g),
                (false, true) => x.get(b),
                (false, false) => 0.0,
            }
        }
    }

    /// The inverse of the Gram matrix `[n_k · n_l]` of the null vectors (row-major).
    fn gram_of_null_vectors(&self) -> Vec<f64> {
        let bs = 1 + V::DIM;
        let kk = null_count(V::DIM);
        let mut g = vec![0.0; kk * kk];
        for i in 0..self.p.len() {
            for k in 0..kk {
                for l in 0..kk {
                    g[k * kk + l] += (0..bs)
                        .map(|e| self.null_entry(k, i, e) * self.null_entry(l, i, e))
                        .sum::<f64>();
                }
            }
        }
        let mut inv = vec![0.0; kk * kk];
        for col in 0..kk {
            let mut unit = vec![0.0; kk];
            unit[col] = 1.0;
            let y = crate::curved::solve_dense(&mut g.clone(), unit, kk)
                .expect("the null vectors are independent");
            for row in 0..kk {
                inv[row * kk + col] = y[row];
            }
        }
        inv
    }

    /// Removes from `z` (every right-hand side) its components along the null vectors when
    /// the rows are tied, so that round-off cannot grow the multipliers along them (serial
    /// sums: the same bits for any thread count). The conjugate gradient projects the residual
    /// before the preconditioner and the preconditioned residual after it, which keeps the
    /// preconditioner symmetric (`Π M⁻¹ Π`).
    pub(crate) fn project(&self, z: &mut [f64]) {
        let Some(inv) = &self.null_gram else {
            return;
        };
        let d = V::DIM;
        let bs = 1 + d;
        let m = d * bs;
        let kk = null_count(d);
        for al in 0..d {
            let mut c = vec![0.0; kk];
            for i in 0..self.p.len() {
                for (k, ck) in c.iter_mut().enumerate() {
                    *ck += (0..bs)
                        .map(|e| self.null_entry(k, i, e) * z[i * m + al * bs + e])
                        .sum::<f64>();
                }
            }
            let coef: Vec<f64> = (0..kk)
                .map(|k| (0..kk).map(|l| inv[k * kk + l] * c[l]).sum())
                .collect();
            for i in 0..self.p.len() {
                for e in 0..bs {
                    z[i * m + al * bs + e] -= (0..kk)
                        .map(|k| coef[k] * self.null_entry(k, i, e))
                        .sum::<f64>();
                }
            }
        }
    }

    /// Whether the rows are tied (a bounded set with the boundary's terms): the system has
    /// the null vectors of [`System::project`] besides the constant.
    #[cfg(feature = "sparse-cholesky")]
    pub(crate) fn is_tied(&self) -> bool {
        self.null_gram.is_some()
    }

    /// Heap bytes of the weights, right-hand sides, scales and preconditioner.
    pub(crate) fn memory_bytes(&self) -> usize {
        self.omega.capacity() * 8
            + self.rhs.capacity() * 8
            + self.scale0.capacity() * 8
            + self.precond.capacity() * 8
    }

    /// Bytes of the block-Jacobi preconditioner, as a work array of the conjugate gradient.
    pub(crate) fn preconditioner_bytes(&self) -> usize {
        self.precond.len() * 8
    }

    /// `out = G Ω Gᵀ x`: for every particle, `Σ_j y_ij (1, s_ij)` with
    /// `y_ij = ω_ij (λ_i − λ_j + s_ij·(μ_i + μ_j))`, `s_ij = x_j − x_i`.
    pub(crate) fn apply(&self, x: &[f64], out: &mut [f64]) {
        self.apply_from(None, x, out);
    }

    /// `out = b − G Ω Gᵀ x` in the same sweep.
    pub(crate) fn residual_of(&self, b: &[f64], x: &[f64], out: &mut [f64]) {
        self.apply_from(Some(b), x, out);
    }

    fn apply_from(&self, b: Option<&[f64]>, x: &[f64], out: &mut [f64]) {
        match V::DIM {
            1 => self.apply_blocks::<1, 2>(b, x, out),
            2 => self.apply_blocks::<2, 6>(b, x, out),
            _ => self.apply_blocks::<3, 12>(b, x, out),
        }
    }

    /// [`System::apply`] (or `b −` it) with the dimension `D` and the block `M = D (1 + D)` as
    /// constants, so that the per-pair arithmetic is fully unrolled and the accumulators stay
    /// in registers.
    fn apply_blocks<const D: usize, const M: usize>(
        &self,
        b: Option<&[f64]>,
        x: &[f64],
        out: &mut [f64],
    ) {
        let bs = 1 + D;
        let p = self.p;
        out.par_chunks_mut(M * CHUNK)
            .enumerate()
            .for_each(|(c, o)| {
                for (li, i) in (c * CHUNK..c * CHUNK + o.len() / M).enumerate() {
                    let xi = p.positions[i];
                    let ui: &[f64; M] = x[i * M..(i + 1) * M].try_into().expect("a block");
                    let mut acc = [0.0; M];
                    for (k, &j) in p.neighbors.range(i).zip(p.neighbors.neighbors(i)) {
                        let w = self.omega[k];
                        let j = j as usize;
                        let sv = p.domain.displacement(p.positions[j], xi);
                        let s: [f64; D] = std::array::from_fn(|b| sv.get(b));
                        let uj: &[f64; M] = x[j * M..(j + 1) * M].try_into().expect("a block");
                        for al in 0..D {
                            let o = al * bs;
                            let mut y = ui[o] - uj[o];
                            for be in 0..D {
                                y += s[be] * (ui[o + 1 + be] + uj[o + 1 + be]);
                            }
                            y *= w;
                            acc[o] += y;
                            for be in 0..D {
                                acc[o + 1 + be] += y * s[be];
                            }
                        }
                    }
                    let o = &mut o[li * M..(li + 1) * M];
                    match b {
                        Some(b) => {
                            for ((o, b), a) in o.iter_mut().zip(&b[i * M..(i + 1) * M]).zip(&acc) {
                                *o = b - a;
                            }
                        }
                        None => o.copy_from_slice(&acc),
                    }
                }
            });
    }

    /// Per right-hand side, the relative max-norm of a residual vector.
    pub(crate) fn residual_norm(&self, r: &[f64]) -> [f64; 3] {
        let d = V::DIM;
        let bs = 1 + d;
        let m = d * bs;
        let p = self.p;
        r.par_chunks(m * CHUNK)
            .enumerate()
            .map(|(c, r)| {
                let mut out = [0.0f64; 3];
                for (li, i) in (c * CHUNK..c * CHUNK + r.len() / m).enumerate() {
                    for al in 0..d {
                        let o = li * m + al * bs;
                        let mut v = r[o].abs() / self.scale0[i];
                        for be in 0..d {
                            v = v.max(r[o + 1 + be].abs() / p.volumes[i]);
                        }
                        out[al] = out[al].max(v);
                    }
                }
                out
            })
            .reduce(|| [0.0; 3], |a, b| std::array::from_fn(|k| a[k].max(b[k])))
    }

    /// Per right-hand side, `Σ_i a_i·b_i` over the particles (fixed chunks summed in order:
    /// bitwise independent of the thread count).
    pub(crate) fn dots(&self, a: &[f64], b: &[f64]) -> [f64; 3] {
        let d = V::DIM;
        let bs = 1 + d;
        let m = d * bs;
        let partial: Vec<[f64; 3]> = a
            .par_chunks(m * CHUNK)
            .zip(b.par_chunks(m * CHUNK))
            .map(|(a, b)| {
                let mut s = [0.0; 3];
                for (x, y) in a.chunks_exact(m).zip(b.chunks_exact(m)) {
                    for al in 0..d {
                        for c in 0..bs {
                            s[al] += x[al * bs + c] * y[al * bs + c];
                        }
                    }
                }
                s
            })
            .collect();
        partial
            .iter()
            .fold([0.0; 3], |acc, s| std::array::from_fn(|k| acc[k] + s[k]))
    }

    /// `z = M⁻¹ r` with the inverse diagonal blocks.
    pub(crate) fn precondition(&self, r: &[f64], z: &mut [f64]) {
        self.precondition_to(r, None, z);
    }

    /// `z = M⁻¹ r`, or `z += c M⁻¹ r` in the same sweep with `add = Some(c)`.
    pub(crate) fn precondition_to(&self, r: &[f64], add: Option<f64>, z: &mut [f64]) {
        match V::DIM {
            1 => self.precondition_blocks::<1, 2>(r, add, z),
            2 => self.precondition_blocks::<2, 6>(r, add, z),
            _ => self.precondition_blocks::<3, 12>(r, add, z),
        }
    }

    fn precondition_blocks<const D: usize, const M: usize>(
        &self,
        r: &[f64],
        add: Option<f64>,
        z: &mut [f64],
    ) {
        let bs = 1 + D;
        z.par_chunks_mut(M * CHUNK)
            .zip(r.par_chunks(M * CHUNK))
            .zip(self.precond.par_chunks(bs * bs * CHUNK))
            .for_each(|((z, r), inv)| {
                for ((zi, ri), inv) in z
                    .chunks_exact_mut(M)
                    .zip(r.chunks_exact(M))
                    .zip(inv.chunks_exact(bs * bs))
                {
                    for al in 0..D {
                        for x in 0..bs {
                            let mut s = 0.0;
                            for y in 0..bs {
                                s += inv[x * bs + y] * ri[al * bs + y];
                            }
                            match add {
                                Some(c) => zi[al * bs + x] += c * s,
                                None => zi[al * bs + x] = s,
                            }
                        }
                    }
                }
            });
    }

    /// `r = rhs − K λ`.
    pub(crate) fn true_residual(&self, lambda: &[f64], r: &mut [f64]) {
        self.residual_of(&self.rhs, lambda, r);
    }

    /// Overwrites `A_ij` by `Ã_ij = A_ij + δ_ij / (w_i w_j)`; returns `max |C_ij|` and
    /// `max |δ_ij|`.
    pub(crate) fn apply_correction(&self, lambda: &[f64], a: &mut [V]) -> (f64, f64) {
        let d = V::DIM;
        let bs = 1 + d;
        let m = d * bs;
        let p = self.p;
        split_by_particle(p.neighbors, a)
            .into_par_iter()
            .map(|(range, a)| {
                let mut max_c = 0.0f64;
                let mut max_delta = 0.0f64;
                let mut k = 0;
                for i in range {
                    let xi = p.positions[i];
                    let wi = p.volumes[i];
                    let ui = &lambda[i * m..(i + 1) * m];
                    for (kk, &j) in p.neighbors.range(i).zip(p.neighbors.neighbors(i)) {
                        let w = self.omega[kk];
                        max_c = max_c.max(w);
                        if w != 0.0 {
                            let j = j as usize;
                            let s = p.domain.displacement(p.positions[j], xi);
                            let uj = &lambda[j * m..(j + 1) * m];
                            let ww = wi * p.volumes[j];
                            let delta = V::from_fn(|al| {
                                let o = al * bs;
                                let mut y = ui[o] - uj[o];
                                for be in 0..d {
                                    y += s.get(be) * (ui[o + 1 + be] + uj[o + 1 + be]);
                                }
                                w * y
                            });
                            max_delta = max_delta.max(delta.norm());
                            a[k] += delta * (1.0 / ww);
                        }
                        k += 1;
                    }
                }
                (max_c, max_delta)
            })
            .reduce(|| (0.0, 0.0), |a, b| (a.0.max(b.0), a.1.max(b.1)))
    }

    /// The true constraint residuals of the corrected pairs (zero order, first order).
    pub(crate) fn residuals(&self, a: &[V]) -> (f64, f64) {
        let d = V::DIM;
        let p = self.p;
        (0..p.len())
            .into_par_iter()
            .with_min_len(CHUNK)
            .map(|i| {
                let xi = p.positions[i];
                let wi = p.volumes[i];
                let (mut zero, mut first) = match self.targets {
                    Some(t) => (t.zero[i] * wi, t.first[i] * wi),
                    None => (V::ZERO, V::Matrix::ZERO),
                };
                for (k, &j) in p.neighbors.range(i).zip(p.neighbors.neighbors(i)) {
                    let j = j as usize;
                    let s = p.domain.displacement(p.positions[j], xi);
                    let ww = wi * p.volumes[j];
                    let c = a[k] * ww;
                    zero += c;
                    first += c.outer(s);
                }
                let z = (0..d).map(|al| zero.get(al).abs()).fold(0.0, f64::max) / self.scale0[i];
                let mut f = 0.0f64;
                for x in 0..d {
                    for y in 0..d {
                        let target = if x == y { wi } else { 0.0 };
                        f = f.max((first.get(x, y) - target).abs());
                    }
                }
                (z, f / wi)
            })
            .reduce(|| (0.0, 0.0), |a, b| (a.0.max(b.0), a.1.max(b.1)))
    }
}

/// The number of null vectors per right-hand side of a tied system: `1 + d + d(d+1)/2`.
fn null_count(d: usize) -> usize {
    1 + d + d * (d + 1) / 2
}

/// The pair `(β, γ)`, `β ≤ γ`, of index `k` in the order (0,0), (0,1), …, (1,1), ….
fn sym_pair(d: usize, k: usize) -> (usize, usize) {
    let mut k = k;
    for b in 0..d {
        if k < d - b {
            return (b, b + k);
        }
        k -= d - b;
    }
    unreachable!("pair index beyond d(d+1)/2")
}

/// Checks that the pairs with `ω_ij > 0` connect all particles (union–find over the pairs).
fn connected<V: Vector>(p: &Particles<'_, V>, omega: &[f64]) -> Result<(), CorrectionError> {
    let n = p.len();
    let mut parent: Vec<u32> = (0..n as u32).collect();
    fn root(parent: &mut [u32], mut i: u32) -> u32 {
        while parent[i as usize] != i {
            let up = parent[parent[i as usize] as usize];
            parent[i as usize] = up;
            i = up;
        }
        i
    }
    for i in 0..n {
        for (k, &j) in p.neighbors.range(i).zip(p.neighbors.neighbors(i)) {
            if omega[k] > 0.0 {
                let (a, b) = (root(&mut parent, i as u32), root(&mut parent, j));
                if a != b {
                    parent[a.max(b) as usize] = a.min(b);
                }
            }
        }
    }
    let roots: Vec<u32> = (0..n as u32).map(|i| root(&mut parent, i)).collect();
    let components = roots
        .iter()
        .enumerate()
        .filter(|&(i, &r)| r == i as u32)
        .count();
    match roots.iter().position(|&r| r != roots[0]) {
        Some(i) => Err(CorrectionError::DisconnectedPairs {
            components,
            particle: i,
            position: format!("{:?}", p.positions[i]),
        }),
        None => Ok(()),
    }
}

/// `(1, s)` padded to four entries.
#[inline]
pub(crate) fn unit_and<V: Vector>(s: V) -> [f64; 4] {
    let mut v = [0.0; 4];
    v[0] = 1.0;
    for be in 0..V::DIM {
        v[1 + be] = s.get(be);
    }
    v
}

/// Inverse of a symmetric positive definite `n × n` matrix (row-major in a 4 × 4 array) by
/// Cholesky; `None` when a pivot falls below `1e-12` of the largest diagonal entry after
/// scaling to unit diagonal (the block is singular: the neighbours do not span R^d affinely).
fn invert_spd(a: &[f64; 16], n: usize) -> Option<[f64; 16]> {
    // Symmetric diagonal scaling to unit diagonal, so the pivot test is scale-free.
    let mut sc = [0.0; 4];
    for i in 0..n {
        if !(a[i * 4 + i] > 0.0) || !a[i * 4 + i].is_finite() {
            return None;
        }
        sc[i] = 1.0 / a[i * 4 + i].sqrt();
    }
    let mut l = [0.0; 16];
    for i in 0..n {
        for j in 0..=i {
            let mut s = a[i * 4 + j] * sc[i] * sc[j];
            for k in 0..j {
                s -= l[i * 4 + k] * l[j * 4 + k];
            }
            if i == j {
                if !(s > 1e-12) {
                    return None;
                }
                l[i * 4 + i] = s.sqrt();
            } else {
                l[i * 4 + j] = s / l[j * 4 + j];
            }
        }
    }
    // inv(L) by forward substitution, then inv(A_scaled) = inv(L)ᵀ inv(L).
    let mut li = [0.0; 16];
    for c in 0..n {
        for i in c..n {
            let mut s = if i == c { 1.0 } else { 0.0 };
            for k in c..i {
                s -= l[i * 4 + k] * li[k * 4 + c];
            }
            li[i * 4 + c] = s / l[i * 4 + i];
        }
    }
    let mut inv = [0.0; 16];
    for i in 0..n {
        for j in 0..n {
            let mut s = 0.0;
            for k in i.max(j)..n {
                s += li[k * 4 + i] * li[k * 4 + j];
            }
            inv[i * 4 + j] = s * sc[i] * sc[j];
        }
    }
    Some(inv)
}

#[cfg(test)]
mod tests {
    use crate::testing::{dot, pseudo_random, with_random_system};

    #[test]
    fn the_system_is_at_most_twice_its_block_diagonal() {
        // xᵀ K x ≤ 2 xᵀ D x, the bound behind the smoother's damping: with x = D⁻¹ y,
        // xᵀ D x = yᵀ x. Also not loose by much: some vector gets above 1.
        with_random_system(20, |sys| {
            let len = sys.p.len() * 6;
            let (mut z, mut kz) = (vec![0.0; len], vec![0.0; len]);
            let mut largest = 0.0f64;
            for seed in 0..20 {
                let y = pseudo_random(len, seed);
                sys.precondition(&y, &mut z);
                sys.apply(&z, &mut kz);
                let ratio = dot(&z, &kz) / dot(&y, &z);
                assert!(ratio <= 2.0 * (1.0 + 1e-12), "seed {seed}: {ratio}");
                largest = largest.max(ratio);
            }
            // A random vector is rough, so it sees the top of the spectrum.
            assert!(largest > 1.0, "{largest}");
        });
    }
}
