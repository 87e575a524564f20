//! Observation noise models (spec §4): the structured R of the single
//! differences and the trace-uniform R of the unified layout.

use crate::observation::Rows;
use crate::real::Real;
use nalgebra::SMatrix;

/// `blkdiag(var_uu I_muu, var_ub (I_mub + 1 1^T))` over the epoch's rows
/// (leading `m x m` block; the rest zero). `var_*` are per-link variances, m^2.
pub(crate) fn structured<T: Real, const M: usize>(
    rows: &Rows<T, M>,
    var_uu: T,
    var_ub: T,
) -> SMatrix<T, M, M> {
    let mut r = SMatrix::<T, M, M>::zeros();
    for i in 0..rows.m_uu {
        r[(i, i)] = var_uu;
    }
    for i in rows.m_uu..rows.m {
        for j in rows.m_uu..rows.m {
            r[(i, j)] = var_ub;
        }
        r[(i, i)] = var_ub + var_ub;
    }
    r
}

/// `var I_m` (the unified layout's trace-uniform identity).
pub(crate) fn uniform<T: Real, const M: usize>(m: usize, var: T) -> SMatrix<T, M, M> {
    let mut r = SMatrix::<T, M, M>::zeros();
    for i in 0..m {
        r[(i, i)] = var;
    }
    r
}

/// The per-link standard deviations implied by an R over the epoch's rows,
/// as docs/formats.md defines them for `estimates.csv`: `sigma_uu =
/// sqrt(mean diag over U-U rows)`, `sigma_ub = sqrt(mean diag over the
/// single differences / 2)`; `None` for a group without rows.
pub(crate) fn implied_sigmas<T: Real, const M: usize>(
    rows: &Rows<T, M>,
    r: &SMatrix<T, M, M>,
) -> (Option<T>, Option<T>) {
    let mean = |lo: usize, hi: usize| {
        let mut s = T::zero();
        for i in lo..hi {
            s += r[(i, i)];
        }
        s / T::lit((hi - lo) as f64)
    };
    let uu = (rows.m_uu > 0).then(|| mean(0, rows.m_uu).sqrt());
    let ub = (rows.m > rows.m_uu).then(|| (mean(rows.m_uu, rows.m) * T::lit(0.5)).sqrt());
    (uu, ub)
}
