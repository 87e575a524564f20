//! Constant-velocity prediction (spec §2), exploiting the structure of Phi.
//!
//! With `x = [p; v]` (positions of all UAVs first) and
//! `Phi = [[I, g I], [0, I]]`, `P = [[A, C], [C^T, D]]`:
//! `Phi P Phi^T = [[A + g (C + C^T) + g^2 D, C + g D], [C^T + g D, D]]`,
//! formed in `O(n^2)` instead of two dense `n x n` products.

use crate::config::Params;
use crate::real::Real;
use nalgebra::{SMatrix, SVector};

/// Propagates `(x, P)` over `gap` seconds: `Phi` uses `gap`, `Q` is the
/// per-epoch Q scaled by `gap / dt` (spec §2 [choice]).
pub(crate) fn predict<T: Real, const N: usize>(
    x: &mut SVector<T, N>,
    p: &mut SMatrix<T, N, N>,
    gap: T,
    params: &Params<T>,
) {
    let h = N / 2;
    for i in 0..h {
        let v = x[h + i];
        x[i] += gap * v;
    }
    let g2 = gap * gap;
    // A += g (C + C^T) + g^2 D  (upper-left), reading C and D before they change.
    for j in 0..h {
        for i in 0..h {
            let add = gap * (p[(i, h + j)] + p[(h + i, j)]) + g2 * p[(h + i, h + j)];
            p[(i, j)] += add;
        }
    }
    // C += g D (upper-right) and C^T += g D (lower-left).
    for j in 0..h {
        for i in 0..h {
            let d = gap * p[(h + i, h + j)];
            p[(i, h + j)] += d;
            p[(h + i, j)] += d;
        }
    }
    let scale = gap * params.rate_hz;
    let qp = params.sigma_qp * params.sigma_qp * scale;
    let qv = params.sigma_qv * params.sigma_qv * scale;
    for i in 0..h {
        p[(i, i)] += qp;
        p[(h + i, h + i)] += qv;
    }
}
