//! The robust local update of [`crate::Algorithm::DgccRobust`] (spec §11,
//! \[design\]), each mechanism behind a switch of [`crate::RobustParams`]:
//!
//! * `links`: one variance per station (raw range) and per U-U peer. The
//!   single differences against reference `r` get
//!   `R = A diag(s) A^T`, i.e. `R[b, c] = s_r + [b = c] s_b`, which is the
//!   paper's `s (I + 1 1^T)` when every `s_b = s`. A link's variance
//!   follows the fading-memory (Sage-Husa) estimate `s <- (1 - a) s + a
//!   (e^2 - h P- h^T)` of its raw residual `e` (winsorised at `k1` predicted
//!   std) minus the predicted part (Mohamed and Schwarz 1999), bounded to
//!   `[link_floor s0, link_cap s0]`.
//! * `robust_weights`: raw-range residuals are reconstructed from the
//!   single differences up to their common constant, which is removed by
//!   the median over the stations (so a fault on the reference shows on
//!   the reference); each is standardised by its predicted std and given an
//!   IGG-III weight (Yang 2002), applied as `s_b / w_b`; the update is
//!   iterated a fixed number of times on the posterior residuals.
//! * `manoeuvre`: if the median of the squared standardised innovations of
//!   all rows is above `manoeuvre_median`, the model is wrong, not the
//!   links: the own UAV's 6-state block of the predicted covariance is
//!   inflated by `f = min(median / manoeuvre_median, manoeuvre_max)` as
//!   `D P D` (`D = sqrt(f)` on the own block: stays SPD), and the epoch
//!   does not feed the link variances.
//!
//! With every switch off the update is D-EKF's: the a-priori structured R
//! and one Kalman step.

use crate::config::Params;
use crate::kernels::{gain, joseph};
use crate::observation::{Rows, position};
use crate::real::Real;
use crate::site::Site;
use crate::update::{Posterior, Projection, SkipReason, dx_of, factor_s, finite_posterior};
use nalgebra::{SMatrix, SVector};

/// Per-link noise state of a robust node (`links`): variances per station
/// (raw range) and per U-U peer, m^2.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LinkNoise<T, const L: usize, const B: usize> {
    /// The per-station variance R is built from, m^2.
    pub station_var: [T; B],
    /// The station has fed the estimate at least once.
    pub station_seen: [bool; B],
    /// The per-peer variance, m^2.
    pub peer_var: [T; L],
    /// The peer link has fed the estimate at least once.
    pub peer_seen: [bool; L],
}

impl<T: Real, const L: usize, const B: usize> LinkNoise<T, L, B> {
    /// Every link at its a-priori variance.
    pub fn new(s0_uu: T, s0_ub: T) -> Self {
        LinkNoise {
            station_var: [s0_ub; B],
            station_seen: [false; B],
            peer_var: [s0_uu; L],
            peer_seen: [false; L],
        }
    }
}

/// What the robust update did at one epoch, per link.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct RobustReport<T, const L: usize, const B: usize> {
    /// Final IGG-III weight per station, in `[weight_floor, 1]` (1 for an
    /// unused station); the station's variance in R was divided by it.
    pub station_weight: [T; B],
    /// Per-station std of the link-noise model before weighting, m (0 for
    /// an unused station).
    pub station_sigma_m: [T; B],
    /// Final weight per U-U peer (1 for no row).
    pub peer_weight: [T; L],
    /// Per-peer std before weighting, m (0 for no row).
    pub peer_sigma_m: [T; L],
    /// The manoeuvre inflation factor of the own block of P- (1: none).
    pub inflation: T,
    /// The reference was moved to a healthier station (`links.reference`
    /// then names the new one).
    pub rebased: bool,
    /// The epoch fed the link-variance estimates.
    pub learned: bool,
}

impl<T: Real, const L: usize, const B: usize> Default for RobustReport<T, L, B> {
    fn default() -> Self {
        RobustReport {
            station_weight: [T::one(); B],
            station_sigma_m: [T::zero(); B],
            peer_weight: [T::one(); L],
            peer_sigma_m: [T::zero(); L],
            inflation: T::one(),
            rebased: false,
            learned: false,
        }
    }
}

/// Buffer size for medians over all rows (`B + L - 1 <= 63`).
const BUF: usize = 64;

/// IGG-III equivalent weight of a standardised residual `t` (Yang 2002):
/// 1 for `|t| <= k0`, `(k0 / |t|) ((k1 - |t|) / (k1 - k0))^2` between, 0
/// above `k1`; floored at `floor`. Continuous in `t`; a non-finite `t`
/// gets the floor.
pub fn igg3<T: Real>(t: T, k0: T, k1: T, floor: T) -> T {
    let a = t.abs();
    let w = if !a.finite() {
        T::zero()
    } else if a <= k0 {
        T::one()
    } else if a < k1 {
        let r = (k1 - a) / (k1 - k0);
        (k0 / a) * r * r
    } else {
        T::zero()
    };
    if w >= floor { w } else { floor }
}

/// Median of `v` (sorted in place; the mean of the two middle values for an
/// even count; 0 for none). Insertion sort: no panic on NaN, O(n^2) for
/// the few rows of an epoch.
pub(crate) fn median<T: Real>(v: &mut [T]) -> T {
    for i in 1..v.len() {
        let mut j = i;
        while j > 0 && v[j - 1] > v[j] {
            v.swap(j - 1, j);
            j -= 1;
        }
    }
    let n = v.len();
    if n == 0 {
        T::zero()
    } else if n % 2 == 1 {
        v[n / 2]
    } else {
        (v[n / 2 - 1] + v[n / 2]) * T::lit(0.5)
    }
}

fn dot3<T: Real>(a: [T; 3], b: [T; 3]) -> T {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// The raw-range view of the epoch's single differences: per station (the
/// reference first, then the single-difference stations in row order) its
/// id, line-of-sight unit vector and raw innovation up to the common
/// constant (`0` for the reference, `-z_b` for the others).
struct Raw<T, const B: usize> {
    n: usize,
    station: [usize; B],
    u: [[T; 3]; B],
    v: [T; B],
}

impl<T: Real, const B: usize> Raw<T, B> {
    fn of<const N: usize, const M: usize>(
        rows: &Rows<T, M>,
        x: &SVector<T, N>,
        site: &Site<T, B>,
    ) -> Self {
        let mut raw = Raw {
            n: 0,
            station: [0; B],
            u: [[T::zero(); 3]; B],
            v: [T::zero(); B],
        };
        let Some(r) = rows.reference.map(usize::from) else {
            return raw;
        };
        let (Some(p_r), true) = (site.position(r), rows.m > rows.m_uu) else {
            return raw;
        };
        let p = position(x, rows.own);
        let d = [p[0] - p_r[0], p[1] - p_r[1], p[2] - p_r[2]];
        let rho = dot3(d, d).sqrt();
        if !(rho.finite() && rho > T::zero()) {
            return raw;
        }
        let u_ref = [d[0] / rho, d[1] / rho, d[2] / rho];
        raw.station[0] = r;
        raw.u[0] = u_ref;
        raw.n = 1;
        for i in rows.m_uu..rows.m {
            if raw.n >= B {
                break;
            }
            let g = rows.g[i];
            raw.station[raw.n] = rows.link[i] as usize;
            raw.u[raw.n] = [u_ref[0] - g[0], u_ref[1] - g[1], u_ref[2] - g[2]];
            raw.v[raw.n] = -rows.z[i];
            raw.n += 1;
        }
        raw
    }
}

/// The own 3x3 position block of `p`.
fn own_block<T: Real, const N: usize>(p: &SMatrix<T, N, N>, own: usize) -> [[T; 3]; 3] {
    let mut b = [[T::zero(); 3]; 3];
    for (i, row) in b.iter_mut().enumerate() {
        for (j, v) in row.iter_mut().enumerate() {
            *v = p[(3 * own + i, 3 * own + j)];
        }
    }
    b
}

fn quad<T: Real>(u: [T; 3], a: &[[T; 3]; 3]) -> T {
    let mut s = T::zero();
    for i in 0..3 {
        for j in 0..3 {
            s += u[i] * a[i][j] * u[j];
        }
    }
    s
}

/// Median-centred raw residuals `e_k = v_k - med(v)` into `out`.
fn centre<T: Real, const B: usize>(v: &[T; B], n: usize, out: &mut [T; B]) {
    let mut buf = *v;
    let c = median(&mut buf[..n]);
    for k in 0..n {
        out[k] = v[k] - c;
    }
}

/// The R of the epoch's rows from per-link effective variances:
/// U-U rows `diag(s_j)`, single differences `s_ref + [b = c] s_b`.
fn build_r<T: Real, const L: usize, const B: usize, const M: usize>(
    rows: &Rows<T, M>,
    st_eff: &[T; B],
    pe_eff: &[T; L],
) -> SMatrix<T, M, M> {
    let mut r = SMatrix::<T, M, M>::zeros();
    for i in 0..rows.m_uu {
        r[(i, i)] = pe_eff
            .get(rows.link[i] as usize)
            .copied()
            .unwrap_or(T::one());
    }
    let s_ref = rows
        .reference
        .and_then(|b| st_eff.get(b as usize).copied())
        .unwrap_or(T::one());
    for i in rows.m_uu..rows.m {
        for j in rows.m_uu..rows.m {
            r[(i, j)] = s_ref;
        }
        r[(i, i)] = s_ref
            + st_eff
                .get(rows.link[i] as usize)
                .copied()
                .unwrap_or(T::one());
    }
    r
}

/// Everything [`update`] needs besides the filter state.
pub(crate) struct Context<'a, T, const B: usize> {
    pub own: usize,
    pub site: &'a Site<T, B>,
    pub params: &'a Params<T>,
}

/// The robust local update (module docs). `p` is the predicted covariance
/// (inflated in place by the manoeuvre mechanism), `rows` may be re-formed
/// against another reference. The posterior covariance goes into `p_new`
/// (garbage on an error); `links` advances only on success.
#[allow(clippy::too_many_arguments)]
pub(crate) fn update<T: Real, const L: usize, const N: usize, const B: usize, const M: usize>(
    ctx: &Context<'_, T, B>,
    x: &SVector<T, N>,
    p: &mut SMatrix<T, N, N>,
    rows: &mut Rows<T, M>,
    links: &mut LinkNoise<T, L, B>,
    p_new: &mut SMatrix<T, N, N>,
    report: &mut RobustReport<T, L, B>,
) -> Result<Posterior<T, N, M>, SkipReason> {
    let m = rows.m;
    if m == 0 {
        return Err(SkipReason::NoObservations);
    }
    let pa = ctx.params;
    let rp = &pa.robust;
    let (s0_uu, s0_ub) = (pa.s0_uu(), pa.s0_ub());
    let muu = rows.m_uu;
    let own = ctx.own;
    let raw = Raw::of(rows, x, ctx.site);
    let n_st = raw.n;

    // Link variances (before this epoch's residuals).
    let mut st_var = [s0_ub; B];
    let mut pe_var = [s0_uu; L];
    if rp.links {
        st_var = links.station_var;
        pe_var = links.peer_var;
    }

    // Prior innovations: raw stations (median-centred) and U-U rows.
    let mut e_st = [T::zero(); B];
    centre(&raw.v, n_st, &mut e_st);
    let mut proj = Projection::new(p, rows);
    let mut poo = own_block(p, own);
    let std_st =
        |k: usize, poo: &[[T; 3]; 3]| (quad(raw.u[k], poo) + st_var[raw.station[k] % B]).sqrt();

    // Manoeuvre: the median squared standardised innovation of all rows.
    if rp.manoeuvre {
        let mut buf = [T::zero(); BUF];
        let mut n = 0;
        for k in 0..n_st.min(BUF) {
            let t = e_st[k] / std_st(k, &poo);
            buf[n] = t * t;
            n += 1;
        }
        for i in 0..muu {
            if n < BUF {
                let t2 = rows.z[i] * rows.z[i]
                    / (proj.hph[(i, i)] + pe_var[(rows.link[i] as usize) % L]);
                buf[n] = t2;
                n += 1;
            }
        }
        let med = median(&mut buf[..n]);
        if med.finite() && med > rp.manoeuvre_median {
            let f = med / rp.manoeuvre_median;
            let f = if f < rp.manoeuvre_max {
                f
            } else {
                rp.manoeuvre_max
            };
            inflate_own(p, own, f);
            report.inflation = f;
            proj = Projection::new(p, rows);
            poo = own_block(p, own);
        }
    }

    // Initial weights from the prior innovations.
    let weigh = |t: T| {
        if rp.robust_weights {
            igg3(t, rp.k0, rp.k1, rp.weight_floor)
        } else {
            T::one()
        }
    };
    let mut w_st = [T::one(); B];
    let mut w_pe = [T::one(); L];
    for k in 0..n_st {
        w_st[raw.station[k] % B] = weigh(e_st[k] / std_st(k, &poo));
    }
    for i in 0..muu {
        let j = (rows.link[i] as usize) % L;
        w_pe[j] = weigh(rows.z[i] / (proj.hph[(i, i)] + pe_var[j]).sqrt());
    }

    // Reference for conditioning: the station of least effective variance
    // when the current one's is more than 4x larger (R = A diag(s) A^T makes
    // the update the same in exact arithmetic whatever the reference).
    if n_st >= 2 {
        let eff = |k: usize| st_var[raw.station[k] % B] / w_st[raw.station[k] % B];
        let mut best = 0;
        for k in 1..n_st {
            if eff(k) < eff(best) {
                best = k;
            }
        }
        let four = T::lit(4.0);
        if eff(0) > four * eff(best) && rows.rebase(raw.station[best] as u8) {
            report.rebased = true;
            proj = Projection::new(p, rows);
        }
    }

    // Iteratively reweighted updates (fixed count).
    let iters = if rp.robust_weights { rp.iterations } else { 1 };
    let mut k = SMatrix::<T, N, M>::zeros();
    let mut dx = SVector::<T, N>::zeros();
    let mut r = SMatrix::<T, M, M>::zeros();
    for it in 0..iters {
        let mut st_eff = st_var;
        let mut pe_eff = pe_var;
        for b in 0..B {
            st_eff[b] /= w_st[b];
        }
        for j in 0..L {
            pe_eff[j] /= w_pe[j];
        }
        r = build_r(rows, &st_eff, &pe_eff);
        let l = factor_s(&proj.hph, &r, m).ok_or(SkipReason::InnovationNotPositiveDefinite)?;
        k = gain(&proj.pht, &l, m);
        dx = dx_of(&k, &rows.z, m);
        if it + 1 == iters {
            break;
        }
        // Posterior residuals, standardised by sqrt(s + h P+ h^T) with
        // h P+ h^T = h P h^T - (h K)(H P h^T).
        let dxo = [dx[3 * own], dx[3 * own + 1], dx[3 * own + 2]];
        let mut v_post = [T::zero(); B];
        for kk in 0..n_st {
            v_post[kk] = raw.v[kk] - dot3(raw.u[kk], dxo);
        }
        let mut e_post = [T::zero(); B];
        centre(&v_post, n_st, &mut e_post);
        for kk in 0..n_st {
            let u = raw.u[kk];
            let mut h = quad(u, &poo);
            for c in 0..m {
                let hk = dot3(
                    u,
                    [k[(3 * own, c)], k[(3 * own + 1, c)], k[(3 * own + 2, c)]],
                );
                let hp = dot3(
                    u,
                    [
                        proj.pht[(3 * own, c)],
                        proj.pht[(3 * own + 1, c)],
                        proj.pht[(3 * own + 2, c)],
                    ],
                );
                h -= hk * hp;
            }
            let h = if h > T::zero() { h } else { T::zero() };
            let b = raw.station[kk] % B;
            w_st[b] = weigh(e_post[kk] / (h + st_var[b]).sqrt());
        }
        for i in 0..muu {
            let g = rows.g[i];
            let pb = rows.peer_block(i);
            let hrow = |c: usize, a: &SMatrix<T, N, M>| {
                let mut s = dot3(
                    g,
                    [a[(3 * own, c)], a[(3 * own + 1, c)], a[(3 * own + 2, c)]],
                );
                if let Some(pb) = pb {
                    s -= dot3(g, [a[(3 * pb, c)], a[(3 * pb + 1, c)], a[(3 * pb + 2, c)]]);
                }
                s
            };
            let mut hdx = dot3(g, dxo);
            if let Some(pb) = pb {
                hdx -= dot3(g, [dx[3 * pb], dx[3 * pb + 1], dx[3 * pb + 2]]);
            }
            let mut h = proj.hph[(i, i)];
            for c in 0..m {
                h -= hrow(c, &k) * proj.hph[(i, c)];
            }
            let h = if h > T::zero() { h } else { T::zero() };
            let j = (rows.link[i] as usize) % L;
            w_pe[j] = weigh((rows.z[i] - hdx) / (h + pe_var[j]).sqrt());
        }
    }
    joseph(p, &proj.pht, &k, &r, rows, p_new);
    if !finite_posterior(&dx, p_new) {
        return Err(SkipReason::NonFinite);
    }

    // Report, then learn the link variances from the prior residuals
    // (winsorised at k1 predicted std), unless the epoch was a manoeuvre.
    for kk in 0..n_st {
        let b = raw.station[kk] % B;
        report.station_weight[b] = w_st[b];
        report.station_sigma_m[b] = st_var[b].sqrt();
    }
    for i in 0..muu {
        let j = (rows.link[i] as usize) % L;
        report.peer_weight[j] = w_pe[j];
        report.peer_sigma_m[j] = pe_var[j].sqrt();
    }
    if rp.links && report.inflation == T::one() {
        // Sage-Husa / Mohamed-Schwarz: var <- (1 - a) var + a (e^2 - h P h^T),
        // bounded to [eta s0, cap s0] (the bound is stored, so a long run
        // of small residuals cannot drive the memory far below the floor).
        let learn = |var: &mut T, seen: &mut bool, e: T, h: T, s0: T| {
            let lim = rp.k1 * rp.k1 * (h + *var);
            let e2 = e * e;
            let e2 = if e2 < lim { e2 } else { lim };
            *seen = true;
            let v = (T::one() - rp.link_alpha) * *var + rp.link_alpha * (e2 - h);
            let (lo, hi) = (rp.link_floor * s0, rp.link_cap * s0);
            if v.finite() {
                *var = if v < lo {
                    lo
                } else if v > hi {
                    hi
                } else {
                    v
                };
            }
        };
        for kk in 0..n_st {
            let b = raw.station[kk] % B;
            let h = quad(raw.u[kk], &poo);
            learn(
                &mut links.station_var[b],
                &mut links.station_seen[b],
                e_st[kk],
                h,
                s0_ub,
            );
        }
        for i in 0..muu {
            let j = (rows.link[i] as usize) % L;
            let h = proj.hph[(i, i)];
            learn(
                &mut links.peer_var[j],
                &mut links.peer_seen[j],
                rows.z[i],
                h,
                s0_uu,
            );
        }
        report.learned = true;
    }
    Ok(Posterior { dx, r })
}

/// `P <- D P D` with `D = sqrt(f)` on UAV `own`'s position and velocity
/// indices and 1 elsewhere (symmetric positive definite stays so).
pub(crate) fn inflate_own<T: Real, const N: usize>(p: &mut SMatrix<T, N, N>, own: usize, f: T) {
    let h = N / 2;
    let sf = f.sqrt();
    let is_own = |i: usize| (i / 3 == own && i < h) || (i >= h && (i - h) / 3 == own);
    for j in 0..N {
        for i in 0..N {
            let a = if is_own(i) { sf } else { T::one() };
            let b = if is_own(j) { sf } else { T::one() };
            if a != T::one() || b != T::one() {
                p[(i, j)] = p[(i, j)] * a * b;
            }
        }
    }
}
