//! The few linear-algebra routines the filter needs, written for its structure.
//!
//! * H is sparse: every row holds a 3-vector `g` in the observing UAV's
//!   position block and, for a U-U row, `-g` in the peer's block
//!   ([`crate::observation::Rows`]). Products with H cost `O(n m)`, not `O(n^2 m)`.
//! * Matrices sized by the row capacity `M` are used only in their leading
//!   `m x m` (or `n x m`) part; loops run to the epoch's `m`, so an epoch
//!   with fewer rows costs less, and the unused part is never read.
//! * Covariances are symmetric: the Joseph update evaluates the upper
//!   triangle and mirrors it.
//!
//! Nothing here allocates or panics on data: a failed factorisation returns
//! `false` / `None`.

use crate::observation::Rows;
use crate::real::Real;
use nalgebra::{SMatrix, SVector};

/// `X H^T` for any `N x N` matrix `X` (the first `rows.m` columns; the rest zero).
pub(crate) fn xht<T: Real, const N: usize, const M: usize>(
    x: &SMatrix<T, N, N>,
    rows: &Rows<T, M>,
) -> SMatrix<T, N, M> {
    let mut out = SMatrix::<T, N, M>::zeros();
    let own = 3 * rows.own;
    for r in 0..rows.m {
        let g = rows.g[r];
        match rows.peer_block(r) {
            Some(pb) => {
                let pc = 3 * pb;
                for a in 0..N {
                    out[(a, r)] = g[0] * (x[(a, own)] - x[(a, pc)])
                        + g[1] * (x[(a, own + 1)] - x[(a, pc + 1)])
                        + g[2] * (x[(a, own + 2)] - x[(a, pc + 2)]);
                }
            }
            None => {
                for a in 0..N {
                    out[(a, r)] =
                        g[0] * x[(a, own)] + g[1] * x[(a, own + 1)] + g[2] * x[(a, own + 2)];
                }
            }
        }
    }
    out
}

/// `H A` for an `N x M` matrix `A`: the leading `m x m` block.
pub(crate) fn h_cols<T: Real, const N: usize, const M: usize>(
    rows: &Rows<T, M>,
    a: &SMatrix<T, N, M>,
) -> SMatrix<T, M, M> {
    let mut out = SMatrix::<T, M, M>::zeros();
    let own = 3 * rows.own;
    for r in 0..rows.m {
        let g = rows.g[r];
        let pb = rows.peer_block(r);
        for c in 0..rows.m {
            let mut v = g[0] * a[(own, c)] + g[1] * a[(own + 1, c)] + g[2] * a[(own + 2, c)];
            if let Some(pb) = pb {
                let pc = 3 * pb;
                v -= g[0] * a[(pc, c)] + g[1] * a[(pc + 1, c)] + g[2] * a[(pc + 2, c)];
            }
            out[(r, c)] = v;
        }
    }
    out
}

/// `H v` for a state-sized vector: the first `m` entries.
pub(crate) fn h_vec<T: Real, const N: usize, const M: usize>(
    rows: &Rows<T, M>,
    v: &SVector<T, N>,
) -> SVector<T, M> {
    let mut out = SVector::<T, M>::zeros();
    let own = 3 * rows.own;
    for r in 0..rows.m {
        let g = rows.g[r];
        let mut s = g[0] * v[own] + g[1] * v[own + 1] + g[2] * v[own + 2];
        if let Some(pb) = rows.peer_block(r) {
            let pc = 3 * pb;
            s -= g[0] * v[pc] + g[1] * v[pc + 1] + g[2] * v[pc + 2];
        }
        out[r] = s;
    }
    out
}

/// In-place lower Cholesky factor of the leading `m x m` block of `a`
/// (only its lower triangle is read). `false` if that block is not
/// symmetric positive definite to working precision (a pivot not finite
/// and positive); `a` is then garbage.
pub(crate) fn cholesky_m<T: Real, const M: usize>(a: &mut SMatrix<T, M, M>, m: usize) -> bool {
    for j in 0..m {
        let mut d = a[(j, j)];
        for k in 0..j {
            d -= a[(j, k)] * a[(j, k)];
        }
        if !(d.finite() && d > T::zero()) {
            return false;
        }
        let d = d.sqrt();
        a[(j, j)] = d;
        for i in (j + 1)..m {
            let mut s = a[(i, j)];
            for k in 0..j {
                s -= a[(i, k)] * a[(j, k)];
            }
            a[(i, j)] = s / d;
        }
    }
    true
}

/// Solves `L L^T y = b` in place for the leading `m` entries of `b`,
/// `L` a factor from [`cholesky_m`].
pub(crate) fn chol_solve_m<T: Real, const M: usize>(
    l: &SMatrix<T, M, M>,
    b: &mut [T; M],
    m: usize,
) {
    for i in 0..m {
        let mut s = b[i];
        for k in 0..i {
            s -= l[(i, k)] * b[k];
        }
        b[i] = s / l[(i, i)];
    }
    for i in (0..m).rev() {
        let mut s = b[i];
        for k in (i + 1)..m {
            s -= l[(k, i)] * b[k];
        }
        b[i] = s / l[(i, i)];
    }
}

/// The Kalman gain `K = P H^T S^-1` from `P H^T` and a Cholesky factor of `S`.
pub(crate) fn gain<T: Real, const N: usize, const M: usize>(
    pht: &SMatrix<T, N, M>,
    l: &SMatrix<T, M, M>,
    m: usize,
) -> SMatrix<T, N, M> {
    let mut k = SMatrix::<T, N, M>::zeros();
    let mut row = [T::zero(); M];
    for a in 0..N {
        for c in 0..m {
            row[c] = pht[(a, c)];
        }
        chol_solve_m(l, &mut row, m);
        for c in 0..m {
            k[(a, c)] = row[c];
        }
    }
    k
}

/// Joseph-form covariance update for any gain `K`:
/// `P+ = (I - K H) P (I - K H)^T + K R K^T`, in the factored order
/// `X = (I - K H) P = P - K (H P)`, then `P+ = X - (X H^T) K^T + (K R) K^T`
/// with the sparse `X H^T`. `P` must be symmetric (`H P = (P H^T)^T`,
/// `pht = P H^T`). Only the upper triangle of `P+` is evaluated and it is
/// mirrored: the result is exactly symmetric (the spec's symmetrisation),
/// at half the cost of forming both triangles.
pub(crate) fn joseph<T: Real, const N: usize, const M: usize>(
    p: &SMatrix<T, N, N>,
    pht: &SMatrix<T, N, M>,
    k: &SMatrix<T, N, M>,
    r: &SMatrix<T, M, M>,
    rows: &Rows<T, M>,
) -> SMatrix<T, N, N> {
    let m = rows.m;
    let mut x = *p;
    for b in 0..N {
        for a in 0..N {
            let mut s = T::zero();
            for c in 0..m {
                s += k[(a, c)] * pht[(b, c)];
            }
            x[(a, b)] -= s;
        }
    }
    // G = K R - X H^T.
    let xh = xht(&x, rows);
    let mut g = SMatrix::<T, N, M>::zeros();
    for a in 0..N {
        for c in 0..m {
            let mut s = -xh[(a, c)];
            for d in 0..m {
                s += k[(a, d)] * r[(d, c)];
            }
            g[(a, c)] = s;
        }
    }
    for b in 0..N {
        for a in 0..=b {
            let mut s = x[(a, b)];
            for c in 0..m {
                s += g[(a, c)] * k[(b, c)];
            }
            x[(a, b)] = s;
        }
    }
    for b in 0..N {
        for a in (b + 1)..N {
            x[(a, b)] = x[(b, a)];
        }
    }
    x
}

/// `(A + A^T) / 2` in place.
pub(crate) fn symmetrize<T: Real, const N: usize>(a: &mut SMatrix<T, N, N>) {
    let half = T::lit(0.5);
    for j in 0..N {
        for i in 0..j {
            let v = (a[(i, j)] + a[(j, i)]) * half;
            a[(i, j)] = v;
            a[(j, i)] = v;
        }
    }
}

/// Symmetric positive definite to working precision: every entry finite and
/// a Cholesky factorisation succeeds (it reads the lower triangle).
pub(crate) fn is_spd<T: Real, const N: usize>(a: &SMatrix<T, N, N>) -> bool {
    a.iter().all(|v| v.finite()) && nalgebra::Cholesky::new(*a).is_some()
}
