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
    let ks = k.as_mut_slice();
    // Forward: Y[:, c] = (pht[:, c] - sum_{d<c} L[c, d] Y[:, d]) / L[c, c].
    for c in 0..m {
        let (left, right) = ks.split_at_mut(c * N);
        let col = &mut right[..N];
        combine::<T, N>(col, left, 0..c, N, |d| -l[(c, d)]);
        let inv = T::one() / l[(c, c)];
        for v in col.iter_mut() {
            *v *= inv;
        }
    }
    // Back: K[:, c] = (Y[:, c] - sum_{d>c} L[d, c] K[:, d]) / L[c, c].
    for c in (0..m).rev() {
        let (left, right) = ks.split_at_mut((c + 1) * N);
        let col = &mut left[c * N..];
        combine::<T, N>(col, right, 0..(m - c - 1), N, |e| -l[(c + 1 + e, c)]);
        let inv = T::one() / l[(c, c)];
        for v in col.iter_mut() {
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
    out: &mut SMatrix<T, N, N>,
) {
    let m = rows.m;
    let ks = k.as_slice();
    // X[:, b] = P[:, b] - sum_c pht[b, c] K[:, c], written into `out`.
    {
        let (ps, xs) = (p.as_slice(), out.as_mut_slice());
        for b in 0..N {
            let col = &mut xs[b * N..(b + 1) * N];
            col.copy_from_slice(&ps[b * N..(b + 1) * N]);
            combine::<T, N>(col, ks, 0..m, N, |c| -pht[(b, c)]);
        }
    }
    // G[:, c] = sum_d R[d, c] K[:, d] - (X H^T)[:, c]
    let mut g = xht(out, rows);
    {
        let gs = g.as_mut_slice();
        for c in 0..m {
            let gc = &mut gs[c * N..(c + 1) * N];
            for v in gc.iter_mut() {
                *v = -*v;
            }
            combine::<T, N>(gc, ks, 0..m, N, |d| r[(d, c)]);
        }
    }
    // Upper triangle: P+[0..=b, b] = X[0..=b, b] + sum_c K[b, c] G[0..=b, c]
    // (whole row chunks: the rows below the diagonal that a chunk also
    // covers are overwritten by the mirror).
    {
        let (gs, xs) = (g.as_slice(), out.as_mut_slice());
        for b in 0..N {
            let col = &mut xs[b * N..b * N + chunk_end::<N>(b + 1)];
            combine::<T, N>(col, gs, 0..m, N, |c| k[(b, c)]);
        }
    }
    mirror_upper(out);
}

/// Rows of the register chunks of [`combine`]. The state dimension
/// `N = 6 L` is a multiple of it, which the chunked kernels require
/// (checked at compile time).
const CHUNK: usize = 6;

/// The end of the chunks of [`combine`] that cover rows `0..n`.
#[inline(always)]
fn chunk_end<const N: usize>(n: usize) -> usize {
    (n.div_ceil(CHUNK) * CHUNK).min(N)
}

/// `acc + sum_{c in cols} f(c) xs[c * stride + r0..][..CHUNK]`: one chunk
/// of rows whose partial sums stay in registers across the whole sum (one
/// load and one multiply-add per term), terms in the order of `cols`.
#[inline(always)]
fn chunk_sum<T: Real>(
    xs: &[T],
    stride: usize,
    mut acc: [T; CHUNK],
    r0: usize,
    cols: core::ops::Range<usize>,
    f: impl Fn(usize) -> T,
) -> [T; CHUNK] {
    for c in cols {
        let a = f(c);
        let x = &xs[c * stride + r0..c * stride + r0 + CHUNK];
        for i in 0..CHUNK {
            acc[i] += a * x[i];
        }
    }
    acc
}

/// `y += sum_{c in cols} f(c) x_c` with `x_c = xs[c * stride..][..y.len()]`,
/// by chunks of [`CHUNK`] rows ([`chunk_sum`]); `y.len()` is a multiple of
/// [`CHUNK`] (a trailing partial chunk is left untouched).
#[inline(always)]
pub(crate) fn combine<T: Real, const N: usize>(
    y: &mut [T],
    xs: &[T],
    cols: core::ops::Range<usize>,
    stride: usize,
    f: impl Fn(usize) -> T,
) {
    const {
        assert!(
            N.is_multiple_of(CHUNK) && N > 0,
            "dgcc-core: N must be a multiple of 6"
        )
    };
    for (q, yc) in y.chunks_exact_mut(CHUNK).enumerate() {
        let mut acc = [T::zero(); CHUNK];
        acc.copy_from_slice(yc);
        let acc = chunk_sum(xs, stride, acc, q * CHUNK, cols.clone(), &f);
        yc.copy_from_slice(&acc);
    }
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
    mirror_slice::<T, N>(a.as_mut_slice());
}

/// In-place lower Cholesky factor `L` (`A = L L^T`) of a symmetric `N x N`
/// matrix, reading its upper triangle (a received matrix is judged on the
/// triangle the factorisation reads); `L` is written into the lower
/// triangle and the diagonal, the strict upper triangle is left garbage (no
/// consumer of the factor reads it). `false` (and `a` garbage) if a pivot
/// is not finite and positive, i.e. `A` is not positive definite to working
/// precision or holds a NaN (a success therefore implies a finite upper
/// triangle: every entry reaches a later pivot).
pub(crate) fn cholesky<T: Real, const N: usize>(a: &mut SMatrix<T, N, N>) -> bool {
    cholesky_impl::<T, N>(None, a.as_mut_slice())
}

/// [`cholesky`] of `a` into `l` (`a` untouched).
pub(crate) fn cholesky_into<T: Real, const N: usize>(
    a: &SMatrix<T, N, N>,
    l: &mut SMatrix<T, N, N>,
) -> bool {
    cholesky_impl::<T, N>(Some(a.as_slice()), l.as_mut_slice())
}

/// Left-looking, column by column: `L[j.., j] = (A[j, j..]^T - sum_{k<j}
/// L[j, k] L[j.., k]) / L[j, j]`, the sum by register chunks of rows
/// ([`chunk_sum`]) over contiguous columns of `L`. Column `j` of the input's
/// upper triangle is read before any of it is overwritten (in place: `L`
/// fills rows `>= j` of column `j` only).
fn cholesky_impl<T: Real, const N: usize>(src: Option<&[T]>, s: &mut [T]) -> bool {
    const {
        assert!(
            N.is_multiple_of(CHUNK) && N > 0,
            "dgcc-core: N must be a multiple of 6"
        )
    };
    let s = &mut s[..N * N];
    for j in 0..N {
        let mut col = [T::zero(); N];
        let mut r0 = (j / CHUNK) * CHUNK;
        while r0 < N {
            let mut init = [T::zero(); CHUNK];
            {
                let a: &[T] = match src {
                    Some(a) => a,
                    None => s,
                };
                for (i, v) in init.iter_mut().enumerate() {
                    let r = r0 + i;
                    if r >= j {
                        *v = a[r * N + j];
                    }
                }
            }
            let acc = chunk_sum(s, N, init, r0, 0..j, |k| -s[k * N + j]);
            col[r0..r0 + CHUNK].copy_from_slice(&acc);
            r0 += CHUNK;
        }
        let d = col[j];
        if !(d.finite() && d > T::zero()) {
            return false;
        }
        let d = d.sqrt();
        let out = &mut s[j * N + j..(j + 1) * N];
        out[0] = d;
        for (o, c) in out[1..].iter_mut().zip(&col[j + 1..]) {
            *o = *c / d;
        }
    }
    true
}

/// `A^-1` from the factor `L` of [`cholesky`] (its lower triangle), into
/// `out` (fully written, symmetric).
pub(crate) fn inverse_from_cholesky<T: Real, const N: usize>(
    u: &SMatrix<T, N, N>,
    out: &mut SMatrix<T, N, N>,
) {
    inverse_impl::<T, N>(Some(u.as_slice()), out.as_mut_slice());
}

/// [`inverse_from_cholesky`] in place: `a` holds `L` in its lower triangle
/// and becomes `A^-1`.
pub(crate) fn invert_cholesky<T: Real, const N: usize>(a: &mut SMatrix<T, N, N>) {
    inverse_impl::<T, N>(None, a.as_mut_slice());
}

/// `A^-1 = V V^T` with the upper triangular `V = L^-T = U^-1` (`U = L^T`), both by column
/// combinations in register chunks ([`chunk_sum`]): `V[:, j] = (e_j -
/// sum_{k<j} U[k, j] V[:, k]) / U[j, j]` into the upper triangle of `s`
/// (its strict lower triangle zeroed first), then `A^-1[:, j] = sum_{k>=j}
/// V[j, k] V[:, k]` (rows `0..=j`) over column `j` of `V`, which no later
/// column needs, and mirrored. `L` is read from `src`; in place, it is
/// first moved into the upper triangle as `U` (column `j` of `U` is then read
/// before `V[:, j]` replaces it).
fn inverse_impl<T: Real, const N: usize>(src: Option<&[T]>, s: &mut [T]) {
    const {
        assert!(
            N.is_multiple_of(CHUNK) && N > 0,
            "dgcc-core: N must be a multiple of 6"
        )
    };
    let s = &mut s[..N * N];
    for b in 0..N {
        let (left, right) = s.split_at_mut((b + 1) * N);
        let col = &mut left[b * N + b + 1..];
        for (e, v) in col.iter_mut().enumerate() {
            if src.is_none() {
                right[e * N + b] = *v;
            }
            *v = T::zero();
        }
    }
    for j in 0..N {
        let mut u = [T::zero(); N];
        match src {
            // U[k, j] = L[j, k]
            Some(l) => {
                for (k, v) in u[..=j].iter_mut().enumerate() {
                    *v = l[k * N + j];
                }
            }
            None => u[..=j].copy_from_slice(&s[j * N..j * N + j + 1]),
        }
        let inv = T::one() / u[j];
        let mut r0 = 0;
        while r0 <= j {
            let mut init = [T::zero(); CHUNK];
            if j < r0 + CHUNK {
                init[j - r0] = T::one();
            }
            let acc = chunk_sum(s, N, init, r0, r0..j, |k| -u[k]);
            for (d, a) in s[j * N + r0..j * N + r0 + CHUNK].iter_mut().zip(acc) {
                *d = a * inv;
            }
            r0 += CHUNK;
        }
    }
    for j in 0..N {
        let mut r0 = 0;
        while r0 <= j {
            let acc = chunk_sum(s, N, [T::zero(); CHUNK], r0, j..N, |k| s[k * N + j]);
            s[j * N + r0..j * N + r0 + CHUNK].copy_from_slice(&acc);
            r0 += CHUNK;
        }
    }
    mirror_slice::<T, N>(s);
}

/// Copies the upper triangle onto the lower one (column-major `N x N`).
#[inline(always)]
fn mirror_slice<T: Real, const N: usize>(s: &mut [T]) {
    let s = &mut s[..N * N];
    for b in 0..N {
        let (left, right) = s.split_at_mut((b + 1) * N);
        let col = &mut left[b * N + b + 1..];
        for (e, v) in col.iter_mut().enumerate() {
            *v = right[e * N + b];
        }
    }
}

/// Solves `L L^T x = b` with the factor of [`cholesky`] (its lower
/// triangle): forward by contiguous column updates, back by dot products
/// with contiguous columns.
pub(crate) fn cholesky_solve<T: Real, const N: usize>(
    l: &SMatrix<T, N, N>,
    b: &SVector<T, N>,
) -> SVector<T, N> {
    let ls = l.as_slice();
    let mut x = *b;
    let xs = x.as_mut_slice();
    for j in 0..N {
        let v = xs[j] / ls[j * N + j];
        xs[j] = v;
        axpy(&mut xs[j + 1..], -v, &ls[j * N + j + 1..(j + 1) * N]);
    }
    for j in (0..N).rev() {
        xs[j] = (xs[j] - dot(&ls[j * N + j + 1..(j + 1) * N], &xs[j + 1..])) / ls[j * N + j];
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
