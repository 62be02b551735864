//! The sparse Cholesky solver of the multipliers (`docs/theory.md` §11, "Solvers"): the
//! assembly of `K = G Ω Gᵀ` (lower triangle, compressed columns, `λ_0 = 0` pinned), a geometric
//! nested-dissection elimination order, faer's `LLᵀ` factorisation and the solve with iterative
//! refinement by the matrix-free residual. The factorisation and the ordering also serve the
//! coarsest level of the two-level solver.

use crate::CorrectionError;
use crate::system::{System, unit_and};
use rsph_geometry::Vector;
use rsph_operators::Particles;

/// Sparse Cholesky factor of the assembled system (lower triangle, CSC, `λ_0 = 0` pinned),
/// in the nested-dissection order of [`dissection_order`].
pub(crate) fn factor<V: Vector>(sys: &System<'_, '_, V>) -> Result<Factor, CorrectionError> {
    let d = V::DIM;
    let bs = 1 + d;
    let p = sys.p;
    let n = p.len();
    let dofs = n * bs;
    // Column pointers: per particle j, bs columns with (bs − b) diagonal-block rows plus
    // bs rows per neighbour i > j.
    let upper: Vec<usize> = (0..n)
        .map(|j| {
            p.neighbors
                .neighbors(j)
                .iter()
                .filter(|&&i| i as usize > j)
                .count()
        })
        .collect();
    let mut col_ptr = Vec::with_capacity(dofs + 1);
    col_ptr.push(0usize);
    for j in 0..n {
        for b in 0..bs {
            let len = if j == 0 && b == 0 {
                1
            } else {
                (bs - b) + bs * upper[j]
            };
            col_ptr.push(col_ptr.last().copied().unwrap_or(0) + len);
        }
    }
    let nnz = *col_ptr.last().unwrap_or(&0);
    let mut row_idx = vec![0usize; nnz];
    let mut values = vec![0.0f64; nnz];
    let mut sorted: Vec<(usize, usize)> = Vec::new();
    for j in 0..n {
        let xj = p.positions[j];
        sorted.clear();
        sorted.extend(
            p.neighbors
                .range(j)
                .zip(p.neighbors.neighbors(j))
                .filter(|&(_, &i)| i as usize > j)
                .map(|(k, &i)| (i as usize, k)),
        );
        sorted.sort_unstable();
        // Diagonal block of particle j.
        let mut diag = [0.0; 16];
        for (k, &i) in p.neighbors.range(j).zip(p.neighbors.neighbors(j)) {
            let s = p.domain.displacement(p.positions[i as usize], xj);
            let v = unit_and(s);
            for x in 0..bs {
                for y in 0..bs {
                    diag[x * 4 + y] += sys.omega[k] * v[x] * v[y];
                }
            }
        }
        for b in 0..bs {
            let col = j * bs + b;
            let mut at = col_ptr[col];
            if col == 0 {
                row_idx[at] = 0;
                values[at] = 1.0;
                continue;
            }
            for a in b..bs {
                row_idx[at] = j * bs + a;
                values[at] = diag[a * 4 + b];
                at += 1;
            }
            // Block (row i, column j) = ω (1, s_ij)(−1, s_ij)ᵀ with s_ij = x_j − x_i
            // = −s_ji, s_ji = x_i − x_j.
            for &(i, k) in &sorted {
                let s_ji = p.domain.displacement(p.positions[i], xj);
                let v = unit_and(-s_ji);
                let mut u = unit_and(-s_ji);
                u[0] = -1.0;
                for a in 0..bs {
                    row_idx[at] = i * bs + a;
                    values[at] = sys.omega[k] * v[a] * u[b];
                    at += 1;
                }
            }
        }
    }
    let forward: Vec<usize> = dissection_order(p)
        .iter()
        .flat_map(|&i| (0..bs).map(move |b| i * bs + b))
        .collect();
    factorize(dofs, col_ptr, row_idx, values, forward)
}

/// Solves `K λ = r` with the factor, then refines with the matrix-free residual. Returns (refinement steps, factor
/// entries, bytes).
pub(crate) fn solve<V: Vector>(
    sys: &System<'_, '_, V>,
    lambda: &mut [f64],
    f: &Factor,
) -> Result<(usize, usize, usize), CorrectionError> {
    use faer::Mat;

    let d = V::DIM;
    let bs = 1 + d;
    let m = d * bs;
    let n = sys.p.len();
    let dofs = n * bs;
    let bytes = f.bytes + dofs * d * 8 + n * m * 8 * 2;
    // Solve K λ = r, then refine with the matrix-free residual.
    let mut r = sys.rhs.clone();
    let mut rhs = Mat::<f64>::zeros(dofs, d);
    let mut steps = 0;
    let mut best = f64::INFINITY;
    loop {
        for i in 0..n {
            for al in 0..d {
                for c in 0..bs {
                    rhs[(i * bs + c, al)] = r[i * m + al * bs + c];
                }
            }
        }
        rhs[(0, 0)] = 0.0;
        for al in 1..d {
            rhs[(0, al)] = 0.0;
        }
        f.solve_in_place(rhs.as_mut())?;
        for i in 0..n {
            for al in 0..d {
                for c in 0..bs {
                    lambda[i * m + al * bs + c] += rhs[(i * bs + c, al)];
                }
            }
        }
        sys.true_residual(lambda, &mut r);
        let res = sys.residual_norm(&r).into_iter().fold(0.0, f64::max);
        if steps >= 2 || !(res < 0.5 * best) || res < 1e-14 {
            break;
        }
        best = res;
        steps += 1;
    }
    Ok((steps, f.entries(), bytes))
}

/// The sparse Cholesky factor of the multiplier system, kept across the refinement rounds
/// (the matrix does not change between them).
pub(crate) struct Factor {
    symbolic: faer::sparse::linalg::cholesky::SymbolicCholesky<usize>,
    values: Vec<f64>,
    bytes: usize,
}

impl Factor {
    /// Heap bytes of the factor and of the assembled matrix it came from.
    pub(crate) fn bytes(&self) -> usize {
        self.bytes
    }

    /// Stored entries of the factor.
    pub(crate) fn entries(&self) -> usize {
        self.symbolic.len_val()
    }

    /// `rhs ← L⁻ᵀ L⁻¹ rhs`, every column.
    pub(crate) fn solve_in_place(&self, rhs: faer::MatMut<'_, f64>) -> Result<(), CorrectionError> {
        use faer::dyn_stack::{MemBuffer, MemStack};
        let par = faer::Par::Seq;
        let mut mem = MemBuffer::try_new(
            self.symbolic
                .solve_in_place_scratch::<f64>(rhs.ncols(), par),
        )
        .map_err(|_| {
            CorrectionError::CholeskyFailed("out of memory for the solve workspace".into())
        })?;
        faer::sparse::linalg::cholesky::LltRef::<usize, f64>::new(&self.symbolic, &self.values)
            .solve_in_place_with_conj(faer::Conj::No, rhs, par, MemStack::new(&mut mem));
        Ok(())
    }
}

/// Sparse `LLᵀ` of the symmetric matrix given by its lower triangle (CSC), with the
/// elimination order `forward` (`forward[k]` is the unknown eliminated `k`-th).
pub(crate) fn factorize(
    dofs: usize,
    col_ptr: Vec<usize>,
    row_idx: Vec<usize>,
    values: Vec<f64>,
    forward: Vec<usize>,
) -> Result<Factor, CorrectionError> {
    use faer::dyn_stack::{MemBuffer, MemStack};
    use faer::linalg::cholesky::llt::factor::LltRegularization;
    use faer::perm::PermRef;
    use faer::sparse::linalg::cholesky::{SymmetricOrdering, factorize_symbolic_cholesky};
    use faer::sparse::{SparseColMat, SymbolicSparseColMat};
    use faer::{Par, Side};

    let fail = |what: String| CorrectionError::CholeskyFailed(what);
    let nnz = values.len();
    let symbolic = SymbolicSparseColMat::new_checked(dofs, dofs, col_ptr, None, row_idx);
    let mat = SparseColMat::new(symbolic, values);
    let mut inverse = vec![0usize; dofs];
    for (k, &f) in forward.iter().enumerate() {
        inverse[f] = k;
    }
    let sym = factorize_symbolic_cholesky(
        mat.symbolic(),
        Side::Lower,
        SymmetricOrdering::Custom(PermRef::new_checked(&forward, &inverse, dofs)),
        Default::default(),
    )
    .map_err(|e| fail(format!("symbolic factorisation: {e:?}")))?;
    let par = Par::Seq;
    let mut l_values = vec![0.0f64; sym.len_val()];
    let mut mem =
        MemBuffer::try_new(sym.factorize_numeric_llt_scratch::<f64>(par, Default::default()))
            .map_err(|_| fail("out of memory for the factorisation workspace".into()))?;
    sym.factorize_numeric_llt::<f64>(
        &mut l_values,
        mat.as_ref(),
        Side::Lower,
        LltRegularization::default(),
        par,
        MemStack::new(&mut mem),
        Default::default(),
    )
    .map_err(|e| {
        fail(format!(
            "numeric factorisation: {e:?} (the system is too ill-conditioned for a direct \
             factorisation in double precision — its condition number grows like N^6 in 1D, \
             docs/theory.md §11 — use the two-level solver)"
        ))
    })?;
    let bytes = nnz * 16 + sym.len_val() * 8 + mem.len();
    Ok(Factor {
        symbolic: sym,
        values: l_values,
        bytes,
    })
}

/// Particles per leaf of [`dissection_order`].
const DISSECTION_LEAF: usize = 64;

/// Geometric nested dissection of the neighbour graph (`docs/theory.md` §11, "Solvers"): the
/// box is halved along its longest axis and the particles of a slab `[c, c + R)` one search
/// radius `R` wide (plus the slab at the seam, on an axis that still wraps around) separate
/// the two halves, since no pair spans more than `R`. The halves are ordered first, recursively,
/// and the separator last, so that the Cholesky fill stays within the fronts of the separators:
/// `O(N log N)` entries in 2D, against the `O(N^{1.2…1.3})` measured with minimum degree.
fn dissection_order<V: Vector>(p: &Particles<'_, V>) -> Vec<usize> {
    let d = V::DIM;
    let (lower, length) = (p.domain.lower(), p.domain.length());
    // Coordinates in [0, L) on periodic axes, relative to the lower corner elsewhere.
    let u: Vec<[f64; 3]> = p
        .positions
        .iter()
        .map(|&x| {
            let x = p.domain.wrap(x);
            let mut c = [0.0; 3];
            for a in 0..d {
                c[a] = x.get(a) - lower.get(a);
            }
            c
        })
        .collect();
    let mut lo = [0.0; 3];
    let mut hi = [0.0; 3];
    let mut wraps = [false; 3];
    for a in 0..d {
        (lo[a], hi[a]) = (
            u.iter().map(|c| c[a]).fold(f64::INFINITY, f64::min),
            u.iter().map(|c| c[a]).fold(f64::NEG_INFINITY, f64::max),
        );
        wraps[a] = p.domain.is_periodic(a);
        if wraps[a] {
            (lo[a], hi[a]) = (0.0, length.get(a));
        }
    }
    let mut idx: Vec<usize> = (0..p.len()).collect();
    let mut order = Vec::with_capacity(p.len());
    dissect(
        &u,
        d,
        p.neighbors.radius(),
        &mut idx,
        lo,
        hi,
        wraps,
        &mut order,
    );
    order
}

/// One level of [`dissection_order`] on the particles `idx` inside `[lo, hi)`.
#[allow(clippy::too_many_arguments)]
pub(crate) fn dissect(
    u: &[[f64; 3]],
    d: usize,
    r: f64,
    idx: &mut [usize],
    lo: [f64; 3],
    hi: [f64; 3],
    wraps: [bool; 3],
    order: &mut Vec<usize>,
) {
    // The longest axis that leaves two non-empty halves beside the separator slab(s).
    let width = |a: usize| hi[a] - lo[a] - if wraps[a] { 2.0 * r } else { r };
    let axis = (0..d)
        .filter(|&a| width(a) > 2.0 * r)
        .max_by(|&a, &b| width(a).total_cmp(&width(b)));
    let Some(a) = axis else {
        order.extend_from_slice(idx);
        return;
    };
    if idx.len() <= DISSECTION_LEAF {
        order.extend_from_slice(idx);
        return;
    }
    let start = if wraps[a] { lo[a] + r } else { lo[a] };
    let cut = 0.5 * (start + hi[a] - r);
    // 0: lower half [start, cut), 1: upper half [cut + r, hi), 2: separator.
    let side = |i: usize| {
        let c = u[i][a];
        if c >= start && c < cut {
            0
        } else if c >= cut + r && c < hi[a] + if wraps[a] { 0.0 } else { f64::INFINITY } {
            1
        } else {
            2
        }
    };
    idx.sort_by_key(|&i| side(i));
    let n0 = idx.partition_point(|&i| side(i) == 0);
    let n1 = idx.partition_point(|&i| side(i) <= 1);
    let (lower_half, rest) = idx.split_at_mut(n0);
    let (upper_half, separator) = rest.split_at_mut(n1 - n0);
    let mut no_wrap = wraps;
    no_wrap[a] = false;
    let (mut hi0, mut lo1) = (hi, lo);
    (hi0[a], lo1[a]) = (cut, cut + r);
    let mut lo0 = lo;
    lo0[a] = start;
    dissect(u, d, r, lower_half, lo0, hi0, no_wrap, order);
    dissect(u, d, r, upper_half, lo1, hi, no_wrap, order);
    order.extend_from_slice(separator);
}
