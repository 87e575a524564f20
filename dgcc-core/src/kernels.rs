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
    xht_into(x, rows, &mut out);
    out
}

/// [`xht`] into `out`, which must be zero (a caller's buffer, no copy).
pub(crate) fn xht_into<T: Real, const N: usize, const M: usize>(
    x: &SMatrix<T, N, N>,
    rows: &Rows<T, M>,
    out: &mut SMatrix<T, N, M>,
) {
    let own = 3 * rows.own;
    for r in 0..rows.m {
        let g = rows.g[r];
        let col = col_mut(out, r);
        for kk in 0..3 {
            axpy(col, g[kk], col_of(x, own + kk));
        }
        if let Some(pb) = rows.peer_block(r) {
            for kk in 0..3 {
                axpy(col, -g[kk], col_of(x, 3 * pb + kk));
            }
        }
    }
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

/// Solves `S x = v` on the leading `m x m` block with the factor `l` of
/// [`cholesky_m`] (forward, then back substitution); entries of `v` from
/// `m` on are returned unchanged.
pub(crate) fn cholesky_solve_m<T: Real, const M: usize>(
    l: &SMatrix<T, M, M>,
    v: &[T; M],
    m: usize,
) -> [T; M] {
    let mut y = *v;
    for i in 0..m {
        let mut s = y[i];
        for k in 0..i {
            s -= l[(i, k)] * y[k];
        }
        y[i] = s / l[(i, i)];
    }
    for i in (0..m).rev() {
        let mut s = y[i];
        for k in (i + 1)..m {
            s -= l[(k, i)] * y[k];
        }
        y[i] = s / l[(i, i)];
    }
    y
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
            combine_from::<T, N>(col, &ps[b * N..(b + 1) * N], ks, 0..m, N, |c| -pht[(b, c)]);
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
    acc: [T; CHUNK],
    r0: usize,
    cols: core::ops::Range<usize>,
    f: impl Fn(usize) -> T,
) -> [T; CHUNK] {
    chunk_sum_k::<T, CHUNK>(xs, stride, acc, r0, cols, f)
}

/// [`chunk_sum`] over a chunk of `K` rows (`K <= CHUNK`: the partial
/// chunk that lets a triangular kernel start its chunks at the diagonal).
#[inline(always)]
fn chunk_sum_k<T: Real, const K: usize>(
    xs: &[T],
    stride: usize,
    mut acc: [T; K],
    r0: usize,
    cols: core::ops::Range<usize>,
    f: impl Fn(usize) -> T,
) -> [T; K] {
    for c in cols {
        let a = f(c);
        let x = &xs[c * stride + r0..c * stride + r0 + K];
        for i in 0..K {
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

/// [`combine`] into `y` from the initial values `init` instead of `y`'s
/// own (`y = init + sum ...`, the same sums; `init` at least as long as `y`):
/// saves copying `init` into `y` first.
#[inline(always)]
pub(crate) fn combine_from<T: Real, const N: usize>(
    y: &mut [T],
    init: &[T],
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
    for (q, (yc, ic)) in y
        .chunks_exact_mut(CHUNK)
        .zip(init.chunks_exact(CHUNK))
        .enumerate()
    {
        let mut acc = [T::zero(); CHUNK];
        acc.copy_from_slice(ic);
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
/// ([`chunk_sum`]) over contiguous columns of `L`. The chunks of column `j`
/// start at the diagonal (a partial chunk of `(N - j) % 6` rows first, then
/// whole ones), so no work is spent above it, and the first chunk's pivot
/// is tested and its square root taken before the later chunks are summed
/// and stored already divided by it. Each entry's sum runs over `k`
/// ascending from its input value, so the factor does not depend on the
/// chunking. Row `j` of the input's upper triangle is read before column
/// `j` is written (in place: `L` fills rows `>= j` of column `j` only; the
/// strict upper triangle keeps the input).
fn cholesky_impl<T: Real, const N: usize>(src: Option<&[T]>, s: &mut [T]) -> bool {
    const {
        assert!(
            N.is_multiple_of(CHUNK) && N > 0,
            "dgcc-core: N must be a multiple of 6"
        )
    };
    let s = &mut s[..N * N];
    let src = src.map(|a| &a[..N * N]);
    for j in 0..N {
        let first = match (N - j) % CHUNK {
            0 => CHUNK,
            r => r,
        };
        let d = match first {
            1 => cholesky_first::<T, N, 1>(src, s, j),
            2 => cholesky_first::<T, N, 2>(src, s, j),
            3 => cholesky_first::<T, N, 3>(src, s, j),
            4 => cholesky_first::<T, N, 4>(src, s, j),
            5 => cholesky_first::<T, N, 5>(src, s, j),
            _ => cholesky_first::<T, N, CHUNK>(src, s, j),
        };
        let Some(d) = d else {
            return false;
        };
        let mut r0 = j + first;
        while r0 < N {
            let acc = cholesky_chunk::<T, N, CHUNK>(src, s, j, r0);
            for (o, a) in s[j * N + r0..j * N + r0 + CHUNK].iter_mut().zip(acc) {
                *o = a / d;
            }
            r0 += CHUNK;
        }
    }
    true
}

/// Rows `r0..r0 + K` of column `j` of [`cholesky_impl`] before the division
/// by the pivot: the input's upper triangle (row `j`) minus the sums.
#[inline(always)]
fn cholesky_chunk<T: Real, const N: usize, const K: usize>(
    src: Option<&[T]>,
    s: &[T],
    j: usize,
    r0: usize,
) -> [T; K] {
    let a: &[T] = match src {
        Some(a) => a,
        None => s,
    };
    let init: [T; K] = core::array::from_fn(|i| a[(r0 + i) * N + j]);
    chunk_sum_k::<T, K>(s, N, init, r0, 0..j, |k| -s[k * N + j])
}

/// The first chunk of column `j` (`K` rows from the diagonal): its pivot is
/// tested (`None` unless finite and positive), its square root stored on
/// the diagonal and returned, the chunk's other rows divided by it.
#[inline(always)]
fn cholesky_first<T: Real, const N: usize, const K: usize>(
    src: Option<&[T]>,
    s: &mut [T],
    j: usize,
) -> Option<T> {
    let acc = cholesky_chunk::<T, N, K>(src, s, j, j);
    let d = acc[0];
    if !(d.finite() && d > T::zero()) {
        return None;
    }
    let d = d.sqrt();
    let out = &mut s[j * N + j..j * N + j + K];
    out[0] = d;
    for (o, a) in out[1..].iter_mut().zip(&acc[1..]) {
        *o = *a / d;
    }
    Some(d)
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
    inverse_factor_impl::<T, N>(src, s);
    let s = &mut s[..N * N];
    for j in 0..N {
        // Whole chunks above the diagonal's, then the diagonal's chunk cut
        // at row j (the rows below it are the mirror's).
        let last = (j / CHUNK) * CHUNK;
        let mut r0 = 0;
        while r0 < last {
            vvt_chunk::<T, N, CHUNK>(s, j, r0);
            r0 += CHUNK;
        }
        match j - last {
            0 => vvt_chunk::<T, N, 1>(s, j, last),
            1 => vvt_chunk::<T, N, 2>(s, j, last),
            2 => vvt_chunk::<T, N, 3>(s, j, last),
            3 => vvt_chunk::<T, N, 4>(s, j, last),
            4 => vvt_chunk::<T, N, 5>(s, j, last),
            _ => vvt_chunk::<T, N, CHUNK>(s, j, last),
        }
    }
    mirror_slice::<T, N>(s);
}

/// Rows `r0..r0 + K` of column `j` of `A^-1 = V V^T` in [`inverse_impl`]:
/// `sum_{k >= j} V[r, k] V[j, k]`, over `k` ascending.
#[inline(always)]
fn vvt_chunk<T: Real, const N: usize, const K: usize>(s: &mut [T], j: usize, r0: usize) {
    let acc = chunk_sum_k::<T, K>(s, N, [T::zero(); K], r0, j..N, |k| s[k * N + j]);
    s[j * N + r0..j * N + r0 + K].copy_from_slice(&acc);
}

/// The first half of [`inverse_impl`]: `V = L^-T` into the upper triangle
/// of `s`, its strict lower triangle zeroed (`A^-1 = V V^T`).
fn inverse_factor_impl<T: Real, const N: usize>(src: Option<&[T]>, s: &mut [T]) {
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
    // Column j of V, chunk by chunk; `$u(k)` reads U[k, j]. In place,
    // U[.., j] sits in column j of `s` and chunk r0 overwrites rows
    // r0..r0+6 of it only after summing (later chunks read rows >= r0 + 6).
    macro_rules! v_column {
        ($j:expr, $u:expr) => {{
            let j = $j;
            let inv = T::one() / $u(j);
            let mut r0 = 0;
            while r0 <= j {
                let mut init = [T::zero(); CHUNK];
                if j < r0 + CHUNK {
                    init[j - r0] = T::one();
                }
                let acc = chunk_sum(s, N, init, r0, r0..j, |k| -$u(k));
                for (d, a) in s[j * N + r0..j * N + r0 + CHUNK].iter_mut().zip(acc) {
                    *d = a * inv;
                }
                r0 += CHUNK;
            }
        }};
    }
    match src {
        Some(l) => {
            // U[k, j] = L[j, k]
            let l = &l[..N * N];
            for j in 0..N {
                v_column!(j, |k: usize| l[k * N + j]);
            }
        }
        None => {
            for j in 0..N {
                v_column!(j, |k: usize| s[j * N + k]);
            }
        }
    }
}

/// `V = L^-T` in place from the factor `L` of [`cholesky`] (its lower
/// triangle): `a` becomes upper triangular with `A^-1 = V V^T`, so any entry
/// `A^-1[i, j] = sum_{k >= max(i, j)} V[i, k] V[j, k]` costs one short dot
/// product; half of [`invert_cholesky`] when only a few entries are needed.
pub(crate) fn inverse_factor_cholesky<T: Real, const N: usize>(a: &mut SMatrix<T, N, N>) {
    inverse_factor_impl::<T, N>(None, a.as_mut_slice());
}

/// The `K x K` block `A^-1[idx, idx]` (lower triangle and diagonal; the
/// strict upper triangle is left zero) from `V = L^-T` of
/// [`inverse_factor_cholesky`]: `sum_k V[idx_a, k] V[idx_b, k]` by
/// contiguous columns of `V` from the smallest index on (`V` is upper
/// triangular, so for a finite `V` the terms below `max(idx_a, idx_b)` are
/// exact zeros and every entry equals the short dot product bit for bit;
/// an infinite entry gives NaN here where the dot product may skip it).
/// Each index must be below `N`; a larger one reads nothing and gives zeros.
pub(crate) fn inverse_block_from_factor<T: Real, const N: usize, const K: usize>(
    v: &SMatrix<T, N, N>,
    idx: &[usize; K],
) -> SMatrix<T, K, K> {
    let mut out = SMatrix::<T, K, K>::zeros();
    let lo = idx.iter().copied().min().unwrap_or(N);
    let vs = v.as_slice();
    for k in lo..N {
        let col = &vs[k * N..(k + 1) * N];
        let g: [T; K] = core::array::from_fn(|a| col.get(idx[a]).copied().unwrap_or(T::zero()));
        let o = out.as_mut_slice();
        for b in 0..K {
            for a in b..K {
                o[b * K + a] += g[a] * g[b];
            }
        }
    }
    out
}

/// `out = L L^T` from the factor of [`cholesky`] (its lower triangle; the
/// strict upper triangle of `l` is not read), symmetric by construction.
pub(crate) fn product_llt<T: Real, const N: usize>(
    l: &SMatrix<T, N, N>,
    out: &mut SMatrix<T, N, N>,
) {
    for j in 0..N {
        for i in j..N {
            let mut s = T::zero();
            for k in 0..=j {
                s += l[(i, k)] * l[(j, k)];
            }
            out[(i, j)] = s;
            out[(j, i)] = s;
        }
    }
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

/// The kernels against nalgebra's dense `Cholesky`, inverse and products on
/// random symmetric positive definite matrices (well and ill conditioned),
/// in `f64` and `f32`; tolerances scale with the condition number.
#[cfg(test)]
mod tests {
    extern crate std;
    use super::*;
    use proptest::prelude::*;
    use std::vec::Vec;

    /// A random SPD matrix `Q diag(lambda) Q^T` with `lambda` spread
    /// log-uniformly over `[1 / cond, 1]` and `Q` a product of three
    /// Householder reflections of random vectors (orthogonal).
    fn spd<const N: usize>(seed: &[f64], cond: f64) -> SMatrix<f64, N, N> {
        let mut q = SMatrix::<f64, N, N>::identity();
        for r in 0..3 {
            let v = SVector::<f64, N>::from_fn(|i, _| {
                seed[(i * 5 + r * 11) % seed.len()] + 0.01 * (i + r) as f64
            });
            let h = SMatrix::<f64, N, N>::identity() - v * v.transpose() * (2.0 / v.norm_squared());
            q *= h;
        }
        let lam = SVector::<f64, N>::from_fn(|i, _| {
            let t = if N == 1 {
                0.0
            } else {
                i as f64 / (N - 1) as f64
            };
            cond.powf(-t)
        });
        let a = q * SMatrix::<f64, N, N>::from_diagonal(&lam) * q.transpose();
        (a + a.transpose()) * 0.5
    }

    fn rel<const R: usize, const C: usize>(a: &SMatrix<f64, R, C>, b: &SMatrix<f64, R, C>) -> f64 {
        (a - b).norm() / b.norm().max(f64::MIN_POSITIVE)
    }

    fn wide<T: Real, const R: usize, const C: usize>(a: &SMatrix<T, R, C>) -> SMatrix<f64, R, C> {
        a.map(|v| v.to_f64())
    }

    fn lower<const N: usize>(a: &SMatrix<f64, N, N>) -> SMatrix<f64, N, N> {
        SMatrix::from_fn(|i, j| if i >= j { a[(i, j)] } else { 0.0 })
    }

    /// Cholesky factor, inverse (in place and from the factor) and solve of
    /// one matrix in precision `T`, against nalgebra in f64 on the same
    /// (rounded) matrix; `eps` is `T`'s unit roundoff.
    fn check<T: Real, const N: usize>(a64: &SMatrix<f64, N, N>, cond: f64, eps: f64) {
        let a = a64.map(T::lit);
        let ad = wide(&a);
        let reference = ad.cholesky().expect("SPD by construction");
        let tol = 50.0 * N as f64 * cond * eps;
        // Factor: in place and into, identical; lower triangle = nalgebra's L
        // (the factor's forward error grows like sqrt(cond)).
        let mut l = a;
        assert!(cholesky(&mut l));
        let mut l2 = SMatrix::<T, N, N>::zeros();
        assert!(cholesky_into(&a, &mut l2));
        for j in 0..N {
            for i in j..N {
                assert_eq!(l[(i, j)], l2[(i, j)]);
            }
        }
        let e = rel(&lower(&wide(&l)), &reference.l());
        let tol_l = 50.0 * N as f64 * cond.sqrt() * eps;
        assert!(e <= tol_l, "L: {e:e} > {tol_l:e} (cond {cond:e})");
        // Inverse: symmetric, equal both ways, against nalgebra's.
        let mut inv = SMatrix::<T, N, N>::zeros();
        inverse_from_cholesky(&l, &mut inv);
        let mut inv2 = l;
        invert_cholesky(&mut inv2);
        assert_eq!(inv, inv2);
        assert_eq!(inv, inv.transpose());
        let mut back = SMatrix::<T, N, N>::zeros();
        product_llt(&l, &mut back);
        assert_eq!(back, back.transpose());
        let e = rel(&wide(&back), &ad);
        assert!(e <= 50.0 * N as f64 * eps, "L L^T: {e:e}");
        let e = rel(&wide(&inv), &reference.inverse());
        assert!(e <= tol, "inverse: {e:e} > {tol:e} (cond {cond:e})");
        // Solve: residual small relative to |A| |x| (backward stable).
        let b = SVector::<T, N>::from_fn(|i, _| T::lit(1.0 + i as f64 * 0.25));
        let x = wide(&cholesky_solve(&l, &b));
        let r = (ad * x - wide(&b)).norm() / (ad.norm() * x.norm());
        assert!(r <= 50.0 * N as f64 * eps, "solve residual {r:e}");
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]

        #[test]
        fn factor_inverse_solve_match_nalgebra(
            seed in proptest::collection::vec(-1.0f64..1.0, 37),
            log_cond in 0.0f64..8.0,
        ) {
            let cond = 10f64.powf(log_cond);
            check::<f64, 6>(&spd::<6>(&seed, cond), cond, f64::EPSILON);
            check::<f64, 12>(&spd::<12>(&seed, cond), cond, f64::EPSILON);
            check::<f64, 18>(&spd::<18>(&seed, cond), cond, f64::EPSILON);
            // f32: condition numbers up to 1e4 (beyond, f32 has few digits left).
            let c32 = 10f64.powf(log_cond / 2.0);
            check::<f32, 6>(&spd::<6>(&seed, c32), c32, f32::EPSILON as f64);
            check::<f32, 18>(&spd::<18>(&seed, c32), c32, f32::EPSILON as f64);
        }

        /// `V = L^-T` of [`inverse_factor_cholesky`]: upper triangular and
        /// `V V^T` is the inverse (to rounding of the full inverse).
        #[test]
        fn inverse_factor_gives_the_inverse(
            seed in proptest::collection::vec(-1.0f64..1.0, 37),
            log_cond in 0.0f64..6.0,
        ) {
            const N: usize = 18;
            let a = spd::<N>(&seed, 10f64.powf(log_cond));
            let mut l = a;
            prop_assert!(cholesky(&mut l));
            let mut v = l;
            inverse_factor_cholesky(&mut v);
            let mut full = l;
            invert_cholesky(&mut full);
            let want = a.try_inverse().unwrap();
            // The UAV blocks (positions u, velocities u) bit for bit as the dot products.
            for u in 0..3 {
                let idx = [3 * u, 3 * u + 1, 3 * u + 2, 9 + 3 * u, 10 + 3 * u, 11 + 3 * u];
                let blk = inverse_block_from_factor(&v, &idx);
                for a in 0..6 {
                    for b in 0..6 {
                        let (i, j) = (idx[a], idx[b]);
                        let mut e = 0.0;
                        for k in i.max(j)..N {
                            e += v[(i, k)] * v[(j, k)];
                        }
                        // Bit for bit below the diagonal, exact zeros above it.
                        let want = if a >= b { e } else { 0.0 };
                        prop_assert_eq!(blk[(a, b)].to_bits(), want.to_bits());
                    }
                }
            }
            for j in 0..N {
                for i in 0..N {
                    if i > j {
                        prop_assert_eq!(v[(i, j)], 0.0);
                    }
                    let mut e = 0.0;
                    for k in i.max(j)..N {
                        e += v[(i, k)] * v[(j, k)];
                    }
                    let tol = 1e-9 * want.norm();
                    prop_assert!((e - want[(i, j)]).abs() <= tol, "({}, {}): {} vs {}", i, j, e, want[(i, j)]);
                    prop_assert!((e - full[(i, j)]).abs() <= tol);
                }
            }
        }

        /// H products, the leading-block factor of the innovation
        /// covariance, the gain and the Joseph update against their dense
        /// formulas (rows beyond `m`: H zero, R identity).
        #[test]
        fn gain_and_joseph_match_the_dense_formulas(
            seed in proptest::collection::vec(-1.0f64..1.0, 37),
            dirs in proptest::collection::vec((-1.0f64..1.0, -1.0f64..1.0, -1.0f64..1.0), 7),
            peers in proptest::collection::vec(proptest::option::of(0u8..3), 7),
            m in 1usize..=7,
            own in 0usize..3,
        ) {
            const N: usize = 18;
            const M: usize = 7;
            let p = spd::<N>(&seed, 1e3) * 4.0;
            let spec: Vec<([f64; 3], Option<u8>)> = dirs
                .iter()
                .zip(&peers)
                .take(m)
                .map(|(&(a, b, c), &pe)| ([a, b, c + 1.5], pe.filter(|&q| q as usize != own)))
                .collect();
            let rows = Rows::<f64, M>::for_test(own, &spec);
            let mut h = SMatrix::<f64, M, N>::zeros();
            for r in 0..m {
                let mut row = [0.0; N];
                rows.h_row(r, &mut row);
                for (c, v) in row.iter().enumerate() {
                    h[(r, c)] = *v;
                }
            }
            let mut rmat = SMatrix::<f64, M, M>::identity();
            for i in 0..m {
                rmat[(i, i)] = 0.5 + i as f64 * 0.1;
                if i > 0 {
                    rmat[(i, i - 1)] = 0.1;
                    rmat[(i - 1, i)] = 0.1;
                }
            }
            let pht = xht(&p, &rows);
            prop_assert!(rel(&pht, &(p * h.transpose())) < 1e-13);
            let hph = h_cols(&rows, &pht);
            prop_assert!(rel(&hph, &(h * p * h.transpose())) < 1e-13);
            let sd = h * p * h.transpose() + rmat;
            // S's factor over the leading m x m block (rows beyond: identity).
            let mut s = hph + rmat;
            prop_assert!(cholesky_m(&mut s, m));
            let ls = sd.cholesky().unwrap().l();
            let mut lm = lower(&s);
            for i in m..M {
                for j in 0..M {
                    lm[(i, j)] = if i == j { 1.0 } else { 0.0 };
                }
            }
            prop_assert!(rel(&lm, &ls) < 1e-12);
            // K = P H^T S^-1.
            let k = gain(&pht, &s, m);
            let kr = pht * sd.try_inverse().unwrap();
            prop_assert!(rel(&k, &kr) < 1e-11);
            // Joseph: (I - K H) P (I - K H)^T + K R K^T, exactly symmetric.
            let mut out = SMatrix::<f64, N, N>::zeros();
            joseph(&p, &pht, &k, &rmat, &rows, &mut out);
            let a = SMatrix::<f64, N, N>::identity() - kr * h;
            let jr = a * p * a.transpose() + kr * rmat * kr.transpose();
            prop_assert!(rel(&out, &jr) < 1e-11);
            prop_assert_eq!(out, out.transpose());
        }
    }

    /// Not positive definite: an indefinite matrix, a zero pivot, a NaN, an
    /// infinity; the small leading-block factor likewise; and a hand case.
    #[test]
    fn factorisations_refuse_what_is_not_positive_definite() {
        let base = spd::<6>(&[0.3, -0.7, 0.1, 0.9, -0.2], 10.0);
        let mut indefinite = base;
        indefinite[(3, 3)] = -1.0;
        let mut singular = SMatrix::<f64, 6, 6>::identity();
        singular[(5, 5)] = 0.0;
        let mut nan = base;
        nan[(2, 4)] = f64::NAN;
        nan[(4, 2)] = f64::NAN;
        let mut inf = base;
        inf[(0, 0)] = f64::INFINITY;
        for bad in [indefinite, singular, nan, inf] {
            let mut a = bad;
            assert!(!cholesky(&mut a));
            let mut l = SMatrix::zeros();
            assert!(!cholesky_into(&bad, &mut l));
            let mut a = bad;
            assert!(!cholesky_m(&mut a, 6));
        }
        // Only the leading block counts for `cholesky_m`.
        let mut a = SMatrix::<f64, 6, 6>::identity();
        a[(4, 4)] = -1.0;
        assert!(cholesky_m(&mut a, 4));
        let mut a = SMatrix::<f64, 6, 6>::identity();
        a[(4, 4)] = -1.0;
        assert!(!cholesky_m(&mut a, 5));
        // [[4, 2], [2, 3]] in a 6x6 identity: L = [[2, 0], [1, sqrt 2]].
        let mut a = SMatrix::<f64, 6, 6>::identity();
        a[(0, 0)] = 4.0;
        a[(0, 1)] = 2.0;
        a[(1, 0)] = 2.0;
        a[(1, 1)] = 3.0;
        assert!(cholesky(&mut a));
        assert_eq!((a[(0, 0)], a[(1, 0)], a[(1, 1)]), (2.0, 1.0, 2f64.sqrt()));
    }
}
