//! Local measurement updates: the Joseph-form Kalman update of spec §5, the
//! variational-Bayes update of Appendix A (VBAKF) and the maximum-correntropy
//! update of Appendix B (MCC-EKF). All work in error-state form on the
//! sparse rows of [`crate::observation::Rows`]; the caller injects `dx`.

use crate::config::Params;
use crate::kernels::{cholesky_m, gain, h_cols, h_vec, joseph, symmetrize, xht};
use crate::observation::Rows;
use crate::real::Real;
use nalgebra::{SMatrix, SVector};

/// Why an update was not applied (the prior is kept).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[non_exhaustive]
pub enum SkipReason {
    /// No rows at this epoch.
    NoObservations,
    /// The innovation covariance S was not positive definite.
    InnovationNotPositiveDefinite,
    /// The prior covariance was not positive definite (MCC needs its factor).
    PriorNotPositiveDefinite,
    /// The update produced a non-finite value; it was discarded.
    NonFinite,
    /// The posterior covariance was not positive definite (rounding under
    /// extreme geometry or noise); it was discarded.
    PosteriorNotPositiveDefinite,
}

/// A posterior in error-state form (its covariance is written into the
/// caller's buffer).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Posterior<T, const N: usize, const M: usize> {
    pub dx: SVector<T, N>,
    /// The R the (last) gain used; its leading block.
    pub r: SMatrix<T, M, M>,
}

/// `P H^T` and `H P H^T` of the prior: shared by the adaptive recursion and the update.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Projection<T, const N: usize, const M: usize> {
    pub pht: SMatrix<T, N, M>,
    pub hph: SMatrix<T, M, M>,
}

impl<T: Real, const N: usize, const M: usize> Projection<T, N, M> {
    pub fn new(p: &SMatrix<T, N, N>, rows: &Rows<T, M>) -> Self {
        // Built in place: `P H^T` is written into the returned value.
        let mut proj = Projection {
            pht: SMatrix::zeros(),
            hph: SMatrix::zeros(),
        };
        crate::kernels::xht_into(p, rows, &mut proj.pht);
        proj.hph = h_cols(rows, &proj.pht);
        proj
    }
}

/// Cholesky factor of `S = H P H^T + R` (leading block).
pub(crate) fn factor_s<T: Real, const M: usize>(
    hph: &SMatrix<T, M, M>,
    r: &SMatrix<T, M, M>,
    m: usize,
) -> Option<SMatrix<T, M, M>> {
    let mut s = *hph;
    for j in 0..m {
        for i in 0..m {
            // Symmetrise while forming: H P H^T is symmetric only to rounding.
            s[(i, j)] = (hph[(i, j)] + hph[(j, i)]) * T::lit(0.5) + r[(i, j)];
        }
    }
    cholesky_m(&mut s, m).then_some(s)
}

pub(crate) fn dx_of<T: Real, const N: usize, const M: usize>(
    k: &SMatrix<T, N, M>,
    z: &[T; M],
    m: usize,
) -> SVector<T, N> {
    let mut dx = SVector::<T, N>::zeros();
    for a in 0..N {
        let mut s = T::zero();
        for c in 0..m {
            s += k[(a, c)] * z[c];
        }
        dx[a] = s;
    }
    dx
}

pub(crate) fn finite_posterior<T: Real, const N: usize>(
    dx: &SVector<T, N>,
    p: &SMatrix<T, N, N>,
) -> bool {
    crate::kernels::all_finite(dx.as_slice())
        && crate::kernels::all_finite(p.as_slice())
        && (0..N).all(|i| p[(i, i)] > T::zero())
}

/// Spec §5: `S = H P H^T + R`, `K = P H^T S^-1` by Cholesky, `dx = K z`,
/// Joseph form (the posterior covariance into `p_new`, garbage on an
/// error). `proj` must be of `p`.
pub(crate) fn kalman<T: Real, const N: usize, const M: usize>(
    p: &SMatrix<T, N, N>,
    proj: &Projection<T, N, M>,
    rows: &Rows<T, M>,
    r: &SMatrix<T, M, M>,
    p_new: &mut SMatrix<T, N, N>,
) -> Result<Posterior<T, N, M>, SkipReason> {
    let m = rows.m;
    if m == 0 {
        return Err(SkipReason::NoObservations);
    }
    let l = factor_s(&proj.hph, r, m).ok_or(SkipReason::InnovationNotPositiveDefinite)?;
    let k = gain(&proj.pht, &l, m);
    let dx = dx_of(&k, &rows.z, m);
    joseph(p, &proj.pht, &k, r, rows, p_new);
    if !finite_posterior(&dx, p_new) {
        return Err(SkipReason::NonFinite);
    }
    Ok(Posterior { dx, r: *r })
}

/// The layout of an observation set for VBAKF's statistics: peers, the
/// reference and the single-difference stations (spec §7).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Layout {
    /// Bit `j`: a U-U row to peer `j`.
    pub peers: u32,
    /// The reference station, if there are single differences.
    pub reference: Option<u8>,
    /// Bit `b`: a single difference with station `b`.
    pub stations: u32,
}

impl Layout {
    pub(crate) fn of<T: Real, const M: usize>(rows: &Rows<T, M>) -> Self {
        let mut l = Layout {
            peers: 0,
            reference: rows.reference,
            stations: 0,
        };
        for r in 0..rows.m {
            let bit = 1u32 << (rows.link[r] as u32 & 31);
            if r < rows.m_uu {
                l.peers |= bit;
            } else {
                l.stations |= bit;
            }
        }
        l
    }
}

/// VBAKF's inverse-Wishart statistics of R, kept per layout (Appendix A).
#[derive(Clone, Copy, Debug)]
pub struct VbState<T, const M: usize> {
    /// Degrees of freedom `u`.
    pub u: T,
    /// Scale matrix `U` (leading `m x m` block), m^2.
    pub big_u: SMatrix<T, M, M>,
    /// The layout `(u, U)` belong to; `None` before the first update or
    /// after an epoch without observations.
    pub layout: Option<Layout>,
}

impl<T: Real, const M: usize> Default for VbState<T, M> {
    fn default() -> Self {
        VbState {
            u: T::zero(),
            big_u: SMatrix::zeros(),
            layout: None,
        }
    }
}

/// Iteration account of an iterative local update.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Iterations {
    /// Iterations run.
    pub count: u8,
    /// The stopping rule was met before the bound (always `false` for VBAKF,
    /// which runs exactly its fixed count).
    pub converged: bool,
}

/// Appendix A: Huang et al. 2018, error-state form, `N = params.vb_iterations`.
/// `r0` is the structured a-priori R of the epoch's rows. On failure the
/// statistics are left as they were. The posterior covariance goes into
/// `pk` (garbage on an error). Never inlined: its temporaries stay out of
/// the stack frame of the node's update, which every algorithm uses.
#[inline(never)]
pub(crate) fn variational_bayes<T: Real, const N: usize, const M: usize>(
    p_prior: &SMatrix<T, N, N>,
    rows: &Rows<T, M>,
    r0: &SMatrix<T, M, M>,
    state: &mut VbState<T, M>,
    params: &Params<T>,
    pk: &mut SMatrix<T, N, N>,
) -> Result<(Posterior<T, N, M>, Iterations), SkipReason> {
    let m = rows.m;
    if m == 0 {
        state.layout = None;
        return Err(SkipReason::NoObservations);
    }
    let mf = T::lit(m as f64);
    let one = T::one();
    let tau = params.vb_tau;
    let layout = Layout::of(rows);
    let (u_prev, u_mat_prev) = if state.layout == Some(layout) {
        (state.u, state.big_u)
    } else {
        (mf + one + tau, *r0 * tau)
    };
    let t_hat_mat = *p_prior * tau;
    let u_hat = params.vb_rho * (u_prev - mf - one) + mf + one;
    let u_hat_mat = u_mat_prev * params.vb_rho;
    // t = t^ + 1 with t^ = n + tau + 1, so t - n - 1 = tau + 1.
    let t_den = one / (tau + one);
    let u = u_hat + one;
    let u_den = one / (u - mf - one);

    let mut dx = SVector::<T, N>::zeros();
    *pk = *p_prior;
    let mut u_mat = u_hat_mat;
    let mut r_tilde = SMatrix::<T, M, M>::zeros();
    let iterations = params.vb_iterations;
    for _ in 0..iterations {
        // P~ = (T^ + Pk + dx dx^T) / (t - n - 1)
        let mut p_tilde = (t_hat_mat + *pk + dx * dx.transpose()) * t_den;
        symmetrize(&mut p_tilde);
        // U = U^ + e e^T + H Pk H^T, e = z - H dx
        let hdx = h_vec(rows, &dx);
        let hpkh = h_cols(rows, &xht(pk, rows));
        for j in 0..m {
            for i in 0..m {
                let ei = rows.z[i] - hdx[i];
                let ej = rows.z[j] - hdx[j];
                u_mat[(i, j)] = u_hat_mat[(i, j)] + ei * ej + hpkh[(i, j)];
            }
        }
        for j in 0..m {
            for i in 0..m {
                r_tilde[(i, j)] = (u_mat[(i, j)] + u_mat[(j, i)]) * T::lit(0.5) * u_den;
            }
        }
        let proj = Projection::new(&p_tilde, rows);
        let l =
            factor_s(&proj.hph, &r_tilde, m).ok_or(SkipReason::InnovationNotPositiveDefinite)?;
        let k = gain(&proj.pht, &l, m);
        dx = dx_of(&k, &rows.z, m);
        joseph(&p_tilde, &proj.pht, &k, &r_tilde, rows, pk);
        if !finite_posterior(&dx, pk) {
            return Err(SkipReason::NonFinite);
        }
    }
    state.u = u;
    state.big_u = u_mat;
    state.layout = Some(layout);
    Ok((
        Posterior { dx, r: r_tilde },
        Iterations {
            count: iterations,
            converged: false,
        },
    ))
}

/// Appendix B: Chen et al. 2017, error-state form. `proj` is of `p_prior`,
/// `r_nominal` the structured nominal R. The posterior covariance goes into
/// `p_new` (garbage on an error). Never inlined (see [`variational_bayes`]).
#[inline(never)]
pub(crate) fn correntropy<T: Real, const N: usize, const M: usize>(
    p_prior: &SMatrix<T, N, N>,
    proj: &Projection<T, N, M>,
    rows: &Rows<T, M>,
    r_nominal: &SMatrix<T, M, M>,
    params: &Params<T>,
    p_new: &mut SMatrix<T, N, N>,
) -> Result<(Posterior<T, N, M>, Iterations), SkipReason> {
    let m = rows.m;
    if m == 0 {
        return Err(SkipReason::NoObservations);
    }
    let bp = nalgebra::Cholesky::new(*p_prior)
        .ok_or(SkipReason::PriorNotPositiveDefinite)?
        .l();
    let mut br = *r_nominal;
    if !cholesky_m(&mut br, m) {
        return Err(SkipReason::InnovationNotPositiveDefinite);
    }
    let two_s2 = T::lit(2.0) * params.mcc_sigma * params.mcc_sigma;
    let g_floor = T::lit(1e-10);
    let kernel = |e: T| {
        let g = (-(e * e) / two_s2).exp();
        if g >= g_floor { g } else { g_floor }
    };
    let mut dx = SVector::<T, N>::zeros();
    let mut k = SMatrix::<T, N, M>::zeros();
    let mut r_tilde = *r_nominal;
    let mut count = 0u8;
    let mut converged = false;
    while count < params.mcc_max_iterations {
        count += 1;
        // e_x = B_p^-1 (-dx), forward substitution.
        let mut ex = -dx;
        for i in 0..N {
            let mut s = ex[i];
            for j in 0..i {
                s -= bp[(i, j)] * ex[j];
            }
            ex[i] = s / bp[(i, i)];
        }
        // e_y = B_r^-1 (z - H dx).
        let hdx = h_vec(rows, &dx);
        let mut ey = [T::zero(); M];
        for i in 0..m {
            let mut s = rows.z[i] - hdx[i];
            for j in 0..i {
                s -= br[(i, j)] * ey[j];
            }
            ey[i] = s / br[(i, i)];
        }
        // P~ = B_p diag(1/g_x) B_p^T (lower-triangular B_p).
        let mut inv_gx = SVector::<T, N>::zeros();
        for i in 0..N {
            inv_gx[i] = T::one() / kernel(ex[i]);
        }
        let mut p_tilde = SMatrix::<T, N, N>::zeros();
        for b in 0..N {
            for a in b..N {
                let mut s = T::zero();
                for c in 0..=b {
                    s += bp[(a, c)] * inv_gx[c] * bp[(b, c)];
                }
                p_tilde[(a, b)] = s;
                p_tilde[(b, a)] = s;
            }
        }
        let mut inv_gy = [T::zero(); M];
        for i in 0..m {
            inv_gy[i] = T::one() / kernel(ey[i]);
        }
        for b in 0..m {
            for a in b..m {
                let mut s = T::zero();
                for c in 0..=b {
                    s += br[(a, c)] * inv_gy[c] * br[(b, c)];
                }
                r_tilde[(a, b)] = s;
                r_tilde[(b, a)] = s;
            }
        }
        let pr = Projection::new(&p_tilde, rows);
        let l = factor_s(&pr.hph, &r_tilde, m).ok_or(SkipReason::InnovationNotPositiveDefinite)?;
        k = gain(&pr.pht, &l, m);
        let dx_new = dx_of(&k, &rows.z, m);
        if !crate::kernels::all_finite(dx_new.as_slice()) {
            return Err(SkipReason::NonFinite);
        }
        let change = (dx_new - dx).norm();
        let done = change == T::zero() || change <= params.mcc_tolerance * dx.norm();
        dx = dx_new;
        if done {
            converged = true;
            break;
        }
    }
    joseph(p_prior, &proj.pht, &k, r_nominal, rows, p_new);
    if !finite_posterior(&dx, p_new) {
        return Err(SkipReason::NonFinite);
    }
    Ok((
        Posterior { dx, r: r_tilde },
        Iterations { count, converged },
    ))
}
