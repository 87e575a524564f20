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

/// `X H^T` for any `N x N` matrix `X` (the first `rows.m` columns; the rest
/// zero): column `r` is `sum_k g_k (X[:, own + k] - X[:, peer + k])`.
pub(crate) fn xht<T: Real, const N: usize, const M: usize>(
    x: &SMatrix<T, N, N>,
    rows: &Rows<T, M>,
) -> SMatrix<T, N, M> {
    let mut out = SMatrix::<T, N, M>::zeros();
    let own = 3 * rows.own;
    for r in 0..rows.m {
        let g = rows.g[r];
        let col = col_mut(&mut out, r);
        for kk in 0..3 {
            axpy(col, g[kk], col_of(x, own + kk));
        }
        if let Some(pb) = rows.peer_block(r) {
            for kk in 0..3 {
                axpy(col, -g[kk], col_of(x, 3 * pb + kk));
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

/// The Kalman gain `K = P H^T S^-1` from `P H^T` and a Cholesky factor
/// `L` of `S` ([`cholesky_m`]): `K L L^T = P H^T` solved as `Y L^T = P H^T`
/// then `K L = Y`, column by column.
pub(crate) fn gain<T: Real, const N: usize, const M: usize>(
    pht: &SMatrix<T, N, M>,
    l: &SMatrix<T, M, M>,
    m: usize,
) -> SMatrix<T, N, M> {
    let mut k = *pht;
    // Forward: Y[:, c] = (pht[:, c] - sum_{d<c} L[c, d] Y[:, d]) / L[c, c].
    for c in 0..m {
        for d in 0..c {
            let f = -l[(c, d)];
            let (left, right) = k.as_mut_slice().split_at_mut(c * N);
            axpy(&mut right[..N], f, &left[d * N..(d + 1) * N]);
        }
        let inv = T::one() / l[(c, c)];
        for v in col_mut(&mut k, c) {
            *v *= inv;
        }
    }
    // Back: K[:, c] = (Y[:, c] - sum_{d>c} L[d, c] K[:, d]) / L[c, c].
    for c in (0..m).rev() {
        for d in (c + 1)..m {
            let f = -l[(d, c)];
            let (left, right) = k.as_mut_slice().split_at_mut(d * N);
            axpy(&mut left[c * N..(c + 1) * N], f, &right[..N]);
        }
        let inv = T::one() / l[(c, c)];
        for v in col_mut(&mut k, c) {
            *v *= inv;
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
/// at half the cost of forming both triangles. Column operations on the
/// column-major storage keep the inner loops contiguous.
pub(crate) fn joseph<T: Real, const N: usize, const M: usize>(
    p: &SMatrix<T, N, N>,
    pht: &SMatrix<T, N, M>,
    k: &SMatrix<T, N, M>,
    r: &SMatrix<T, M, M>,
    rows: &Rows<T, M>,
) -> SMatrix<T, N, N> {
    let m = rows.m;
    // X[:, b] = P[:, b] - sum_c pht[b, c] K[:, c]
    let mut x = *p;
    for b in 0..N {
        for c in 0..m {
            axpy(col_mut(&mut x, b), -pht[(b, c)], col_of(k, c));
        }
    }
    // G[:, c] = sum_d R[d, c] K[:, d] - (X H^T)[:, c]
    let mut g = xht(&x, rows);
    for c in 0..m {
        let gc = col_mut(&mut g, c);
        for v in gc.iter_mut() {
            *v = -*v;
        }
        for d in 0..m {
            axpy(gc, r[(d, c)], col_of(k, d));
        }
    }
    // Upper triangle: P+[0..=b, b] = X[0..=b, b] + sum_c K[b, c] G[0..=b, c]
    for b in 0..N {
        for c in 0..m {
            let s = k[(b, c)];
            axpy(&mut col_mut(&mut x, b)[..=b], s, &col_of(&g, c)[..=b]);
        }
    }
    mirror_upper(&mut x);
    x
}

/// Column `c` of a column-major matrix.
#[inline(always)]
pub(crate) fn col_of<T: Real, const R: usize, const C: usize>(
    a: &SMatrix<T, R, C>,
    c: usize,
) -> &[T] {
    &a.as_slice()[c * R..(c + 1) * R]
}

/// Column `c` of a column-major matrix, mutable.
#[inline(always)]
pub(crate) fn col_mut<T: Real, const R: usize, const C: usize>(
    a: &mut SMatrix<T, R, C>,
    c: usize,
) -> &mut [T] {
    &mut a.as_mut_slice()[c * R..(c + 1) * R]
}

/// Every value finite: `0 * v` is `0` for a finite `v` and NaN otherwise, so
/// one vectorisable sum answers for the whole slice.
#[inline]
pub(crate) fn all_finite<T: Real>(s: &[T]) -> bool {
    let z = T::zero();
    let mut acc = [z; 4];
    let mut c = s.chunks_exact(4);
    for x in &mut c {
        for i in 0..4 {
            acc[i] += x[i] * z;
        }
    }
    let mut t = (acc[0] + acc[1]) + (acc[2] + acc[3]);
    for x in c.remainder() {
        t += *x * z;
    }
    t == z
}

/// `y += a x` over the common length. Unrolled by four with indexed
/// accesses on re-sliced inputs, so the bounds checks fold away and the
/// loop body is four multiply-adds (the target has no SIMD; the host
/// vectorises it).
#[inline(always)]
pub(crate) fn axpy<T: Real>(y: &mut [T], a: T, x: &[T]) {
    let n = y.len().min(x.len());
    let (y, x) = (&mut y[..n], &x[..n]);
    let q = n - n % 4;
    let mut i = 0;
    while i < q {
        y[i] += a * x[i];
        y[i + 1] += a * x[i + 1];
        y[i + 2] += a * x[i + 2];
        y[i + 3] += a * x[i + 3];
        i += 4;
    }
    while i < n {
        y[i] += a * x[i];
        i += 1;
    }
}

/// Dot product over the common length, with four partial sums so that the
/// loop vectorises on the host and pipelines on the target (the summation
/// order is fixed, hence reproducible across platforms).
#[inline(always)]
fn dot<T: Real>(a: &[T], b: &[T]) -> T {
    let n = a.len().min(b.len());
    let (a, b) = (&a[..n], &b[..n]);
    let q = n - n % 4;
    let (mut s0, mut s1, mut s2, mut s3) = (T::zero(), T::zero(), T::zero(), T::zero());
    let mut i = 0;
    while i < q {
        s0 += a[i] * b[i];
        s1 += a[i + 1] * b[i + 1];
        s2 += a[i + 2] * b[i + 2];
        s3 += a[i + 3] * b[i + 3];
        i += 4;
    }
    let mut s = (s0 + s2) + (s1 + s3);
    while i < n {
        s += a[i] * b[i];
        i += 1;
    }
    s
}

/// Copies the upper triangle onto the lower one.
pub(crate) fn mirror_upper<T: Real, const N: usize>(a: &mut SMatrix<T, N, N>) {
    for b in 0..N {
        for i in (b + 1)..N {
            a[(i, b)] = a[(b, i)];
        }
    }
}

/// In-place upper Cholesky factor `U` (`A = U^T U`) of a symmetric `N x N`
/// matrix, reading its upper triangle; the strict lower triangle is zeroed.
/// `false` (and `a` garbage) if a pivot is not finite and positive, i.e.
/// `A` is not positive definite to working precision or holds a NaN.
/// Column-by-column (Cholesky-Crout): every inner loop is a dot product of
/// two contiguous column prefixes of the column-major storage.
pub(crate) fn cholesky<T: Real, const N: usize>(a: &mut SMatrix<T, N, N>) -> bool {
    let s = a.as_mut_slice();
    for j in 0..N {
        let (before, rest) = s.split_at_mut(j * N);
        let cj = &mut rest[..N];
        for i in 0..j {
            let ci = &before[i * N..i * N + N];
            cj[i] = (cj[i] - dot(&ci[..i], &cj[..i])) / ci[i];
        }
        let d = cj[j] - dot(&cj[..j], &cj[..j]);
        if !(d.finite() && d > T::zero()) {
            return false;
        }
        cj[j] = d.sqrt();
        for v in &mut cj[j + 1..] {
            *v = T::zero();
        }
    }
    true
}

/// `A^-1` from the factor `U` of [`cholesky`]: `V = U^-1` column by column
/// (back substitution by contiguous column updates), then `A^-1 = V V^T`
/// as a sum of outer products of `V`'s columns (upper triangle, mirrored).
pub(crate) fn inverse_from_cholesky<T: Real, const N: usize>(
    u: &SMatrix<T, N, N>,
) -> SMatrix<T, N, N> {
    let us = u.as_slice();
    let mut v = SMatrix::<T, N, N>::zeros();
    {
        let vs = v.as_mut_slice();
        for j in 0..N {
            let col = &mut vs[j * N..(j + 1) * N];
            col[j] = T::one();
            for k in (0..=j).rev() {
                let x = col[k] / us[k * N + k];
                col[k] = x;
                axpy(&mut col[..k], -x, &us[k * N..k * N + k]);
            }
        }
    }
    let vs = v.as_slice();
    let mut y = SMatrix::<T, N, N>::zeros();
    {
        let ys = y.as_mut_slice();
        for k in 0..N {
            let vk = &vs[k * N..k * N + k + 1];
            for b in 0..=k {
                axpy(&mut ys[b * N..b * N + b + 1], vk[b], &vk[..=b]);
            }
        }
    }
    mirror_upper(&mut y);
    y
}

/// Solves `U^T U x = b` with the factor of [`cholesky`].
pub(crate) fn cholesky_solve<T: Real, const N: usize>(
    u: &SMatrix<T, N, N>,
    b: &SVector<T, N>,
) -> SVector<T, N> {
    let us = u.as_slice();
    let mut x = *b;
    let xs = x.as_mut_slice();
    for j in 0..N {
        xs[j] = (xs[j] - dot(&us[j * N..j * N + j], &xs[..j])) / us[j * N + j];
    }
    for j in (0..N).rev() {
        let v = xs[j] / us[j * N + j];
        xs[j] = v;
        axpy(&mut xs[..j], -v, &us[j * N..j * N + j]);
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
