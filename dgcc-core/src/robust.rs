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
//! * `joint_test` (with `robust_weights`, the default): the weights come
//!   instead from Baarda's w-test of each link on the whole innovation
//!   vector (`S = H P- H^T + R`, the other links at their current weights),
//!   searched one link per round (data snooping), so that the other rows
//!   and the prediction say what a link should have read and two faults do
//!   not hide each other; no posterior reweighting.
//! * `persistent` (with `joint_test`): each link's weight is capped by a
//!   test of the fading-memory mean of its w-statistics, computed against
//!   the other links of the epoch (the own position's prediction counted
//!   at 1/100 of its information), so that a bias too small for one epoch
//!   is seen over many.
//! * `markov` (with `joint_test`, the default): each link carries the
//!   probability that it is faulty, a two-state hidden Markov chain observed
//!   through its w-statistic (`N(0, 1)` healthy, `N(0, fault_scale^2)`
//!   faulty), which caps its weight at `(1 - p) + p / fault_scale^2`
//!   (`fault_persists`: `(1 - p) + p fault_end / fault_scale^2`, floored), so a
//!   fault of a few sigma stays out for as long as it lasts. With
//!   `markov_bias` the faulty state's `w` is the even mixture of that
//!   `N(0, fault_scale^2)` and `N(mu, 1 + a / (2 - a))`, `mu` the link's
//!   fading-memory mean of its joint w (a mean shift, so that a bias of one
//!   or two sigma that repeats itself is held as a fault). With
//!   `markov_gate` (the default) a link's statistic feeds its chain only
//!   when the epoch's other full-weight links alone fix the own position
//!   (three single differences besides it, `IDENTIFIABLE_SDS`); the reference
//!   station stays with the epoch-by-epoch test.
//! * `manoeuvre` (off by default): if the median of the squared standardised innovations of
//!   all rows is above `manoeuvre_median`, the model is wrong, not the
//!   links: the own UAV's 6-state block of the predicted covariance is
//!   inflated by `f = min(median / manoeuvre_median, manoeuvre_max)` as
//!   `D P D` (`D = sqrt(f)` on the own block: stays SPD), and the epoch
//!   does not feed the link variances.
//!
//! With every switch off the update is D-EKF's: the a-priori structured R
//! and one Kalman step.

use crate::config::Params;
use crate::kernels::{cholesky_solve_m, gain, joseph};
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
    /// `persistent`: per station, the exponentially weighted mean of its
    /// w-test statistic (each epoch's value winsorised at `k1`), the
    /// evidence of a persistent bias (dimensionless).
    pub station_bias: [T; B],
    /// `persistent`: the same per U-U peer.
    pub peer_bias: [T; L],
    /// `markov`: per station, the posterior probability that it is faulty.
    pub station_fault: [T; B],
    /// `markov`: the same per U-U peer.
    pub peer_fault: [T; L],
    /// `markov_bias`: per station, the fading-memory mean of its joint w
    /// over the epochs that fed its chain (dimensionless, within `+-k1`).
    pub station_wmean: [T; B],
    /// `markov_bias`: the same per U-U peer.
    pub peer_wmean: [T; L],
    /// `sticky_reference`: the station the last successful update ended
    /// with as its reference (after any move away from a suspect one).
    pub reference: Option<u8>,
}

impl<T: Real, const L: usize, const B: usize> LinkNoise<T, L, B> {
    /// Every link at its a-priori variance.
    pub fn new(s0_uu: T, s0_ub: T) -> Self {
        LinkNoise {
            station_var: [s0_ub; B],
            station_seen: [false; B],
            peer_var: [s0_uu; L],
            peer_seen: [false; L],
            station_bias: [T::zero(); B],
            peer_bias: [T::zero(); L],
            station_fault: [T::zero(); B],
            peer_fault: [T::zero(); L],
            station_wmean: [T::zero(); B],
            peer_wmean: [T::zero(); L],
            reference: None,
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
    // `sticky_reference`: start from the reference the last epoch ended
    // with, so that a station moved away from stays a tested link (and
    // its fault chain learns) instead of returning as the reference,
    // whose statistic the chain leaves alone. A station absent from this
    // epoch leaves the rows as they are.
    if rp.sticky_reference
        && let Some(r) = links.reference
        && rows.reference.is_some_and(|cur| cur != r)
        && rows.rebase(r)
    {
        report.rebased = true;
    }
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

    // Weights: the joint w-test on the prior innovations (iterated inside),
    // or the marginal test of each raw residual (iterated below on the
    // posterior residuals).
    let weigh = |t: T| {
        if rp.robust_weights {
            igg3(t, rp.k0, rp.k1, rp.weight_floor)
        } else {
            T::one()
        }
    };
    let mut w_st = [T::one(); B];
    let mut w_pe = [T::one(); L];
    let joint = rp.robust_weights && rp.joint_test;
    let mut tests = Tests::<T, L, B>::default();
    // `markov`: this epoch's fault probabilities (stored after the update).
    let mut st_fault = links.station_fault;
    let mut pe_fault = links.peer_fault;
    let mut st_wmean = links.station_wmean;
    let mut pe_wmean = links.peer_wmean;
    if joint {
        let mut p_st = [T::one(); B];
        let mut p_pe = [T::one(); L];
        if rp.persistent {
            // The persistent-bias test: the mean of w over the memory has std
            // sqrt(a / (2 - a)) when the w are independent N(0, 1).
            // That std holds while the filter is consistent; when every link's
            // mean has moved (a wrong model, the convergence from a coarse
            // start) the spread of the means across the links is the scale
            // (median |mean| / 0.6745, the normal MAD), so a link is set aside
            // only for a bias of its own.
            let mut sd = (rp.bias_alpha / (T::lit(2.0) - rp.bias_alpha)).sqrt();
            let mut buf = [T::zero(); BUF];
            let mut n = 0;
            for (st, id) in links_of::<T, L, B, M>(rows).take(BUF) {
                buf[n] = if st {
                    links.station_bias[id]
                } else {
                    links.peer_bias[id]
                }
                .abs();
                n += 1;
            }
            let spread = median(&mut buf[..n]) / T::lit(0.6745);
            if spread > sd {
                sd = spread;
            }
            for b in 0..B {
                p_st[b] = igg3(
                    links.station_bias[b] / sd,
                    rp.joint_k0,
                    rp.k1,
                    rp.weight_floor,
                );
            }
            for j in 0..L {
                p_pe[j] = igg3(links.peer_bias[j] / sd, rp.joint_k0, rp.k1, rp.weight_floor);
            }
        }
        if rp.markov {
            // One epoch of the chain for every link (the reference's is
            // frozen: see markov_skip). A link the chain holds more likely
            // faulty than not (predicted p > 1/2) starts the w-test set
            // aside, at its cap; the others start at full weight, so the
            // search still takes them one at a time (a cap just below 1
            // would mark every link as set aside).
            let half = T::lit(0.5);
            for b in 0..B {
                if markov_skip::<T, M, B>(rows, b) {
                    continue;
                }
                st_fault[b] = markov_predict(st_fault[b], rp);
                if st_fault[b] > half {
                    lower_to(&mut p_st[b], markov_weight(st_fault[b], rp));
                }
            }
            for j in 0..L {
                pe_fault[j] = markov_predict(pe_fault[j], rp);
                if pe_fault[j] > half {
                    lower_to(&mut p_pe[j], markov_weight(pe_fault[j], rp));
                }
            }
        }
        tests = joint_weights(rows, &proj.hph, &st_var, &pe_var, rp, (&p_st, &p_pe))?;
        w_st = tests.w_st;
        w_pe = tests.w_pe;
        if rp.markov {
            // This epoch's joint w of each link updates its fault probability,
            // which caps its weight; with `markov_gate`, only where the
            // epoch's other links check the prediction (markov_identifiable).
            let full = full_weight_sds::<T, B, M>(rows, &tests.w_st);
            let step = ChainStep::new(rp);
            let fed = |own_full: bool| {
                !rp.markov_gate || full.saturating_sub(usize::from(own_full)) >= IDENTIFIABLE_SDS
            };
            for b in 0..B {
                if markov_skip::<T, M, B>(rows, b) {
                    continue;
                }
                if let (Some(t), true) = (tests.t_st[b], fed(tests.w_st[b] == T::one())) {
                    st_fault[b] = markov_update(st_fault[b], t, st_wmean[b], &step);
                    fade(&mut st_wmean[b], t, rp);
                }
                lower_to(&mut w_st[b], markov_weight(st_fault[b], rp));
            }
            for j in 0..L {
                if let (Some(t), true) = (tests.t_pe[j], fed(false)) {
                    pe_fault[j] = markov_update(pe_fault[j], t, pe_wmean[j], &step);
                    fade(&mut pe_wmean[j], t, rp);
                }
                lower_to(&mut w_pe[j], markov_weight(pe_fault[j], rp));
            }
        }
        // What feeds the persistent-bias means: each link against the
        // others (RELATIVE_SCALE), with the weights just found.
        if rp.persistent {
            let rel = hph_relative(rows, &proj.hph, &proj.pht, &poo, T::lit(RELATIVE_SCALE));
            if link_stats(rows, &rel, &st_var, &pe_var, &mut tests).is_err() {
                tests.t_st = [None; B];
                tests.t_pe = [None; L];
            }
        }
    } else {
        for k in 0..n_st {
            w_st[raw.station[k] % B] = weigh(e_st[k] / std_st(k, &poo));
        }
        for i in 0..muu {
            let j = (rows.link[i] as usize) % L;
            w_pe[j] = weigh(rows.z[i] / (proj.hph[(i, i)] + pe_var[j]).sqrt());
        }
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
    let iters = if rp.robust_weights && !joint {
        rp.iterations
    } else {
        1
    };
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
    if rp.sticky_reference {
        links.reference = rows.reference;
    }

    if joint && rp.markov && report.inflation == T::one() {
        links.station_fault = st_fault;
        links.peer_fault = pe_fault;
        links.station_wmean = st_wmean;
        links.peer_wmean = pe_wmean;
    }
    if joint && rp.persistent && report.inflation == T::one() {
        for b in 0..B {
            if let Some(t) = tests.t_st[b] {
                fade(&mut links.station_bias[b], t, rp);
            }
        }
        for j in 0..L {
            if let Some(t) = tests.t_pe[j] {
                fade(&mut links.peer_bias[j], t, rp);
            }
        }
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

/// The outcome of [`joint_weights`]: per link its weight and its last
/// w-test statistic (`None`: no row this epoch).
struct Tests<T, const L: usize, const B: usize> {
    w_st: [T; B],
    w_pe: [T; L],
    t_st: [Option<T>; B],
    t_pe: [Option<T>; L],
}

impl<T: Real, const L: usize, const B: usize> Default for Tests<T, L, B> {
    fn default() -> Self {
        Tests {
            w_st: [T::one(); B],
            w_pe: [T::one(); L],
            t_st: [None; B],
            t_pe: [None; L],
        }
    }
}

/// The joint weights of `joint_test` (module docs): Baarda's data
/// snooping on the prior innovations `rows.z`, in at most `rp.iterations`
/// rounds, each link's weight capped by its persistent-bias weight
/// `persist` (stations, peers). Each round tests every link; the links
/// already down-weighted get the IGG-III weight of their new statistic
/// (which may give a link caught in the shadow of a worse one its full
/// weight back), and of the links still at full weight only the one with
/// the largest `|w|`, if above `k0`, is down-weighted. So two simultaneous
/// faults are separated one round after the other instead of
/// contaminating each other's tests, and a round that changes nothing ends
/// the search.
///
/// For a link whose fault moves the rows by `c` (a U-U row or a
/// non-reference station: its own row; the reference station: every single
/// difference), with `S = H P- H^T + R_eff`, `a = c^T S^-1 v`,
/// `q = c^T S^-1 c` and `d = s_nominal - s_eff <= 0` of that link, the
/// statistic with the link itself at its nominal variance is
/// `w = a / sqrt(q (1 + d q))` (Sherman-Morrison on `S + d c c^T`, which is
/// SPD, so `1 + d q > 0`).
fn joint_weights<T: Real, const L: usize, const B: usize, const M: usize>(
    rows: &Rows<T, M>,
    hph: &SMatrix<T, M, M>,
    st_var: &[T; B],
    pe_var: &[T; L],
    rp: &crate::config::RobustParams<T>,
    persist: (&[T; B], &[T; L]),
) -> Result<Tests<T, L, B>, SkipReason> {
    let mut out = Tests::<T, L, B>::default();
    let cap = |w: T, p: T| if p < w { p } else { w };
    // Start from the persistent-bias weights of the links present.
    for (st, id) in links_of::<T, L, B, M>(rows) {
        if st {
            out.w_st[id] = persist.0[id];
        } else {
            out.w_pe[id] = persist.1[id];
        }
    }
    let weight = |t: T| igg3(t, rp.joint_k0, rp.k1, rp.weight_floor);
    for _ in 0..rp.iterations {
        link_stats(rows, hph, st_var, pe_var, &mut out)?;
        // Refresh the down-weighted links; find the worst full-weight one.
        let mut changed = false;
        let mut worst: Option<(bool, usize, T)> = None;
        let mut visit = |st: bool, id: usize, out: &mut Tests<T, L, B>| {
            let (w, t, p) = if st {
                (&mut out.w_st[id], out.t_st[id], persist.0[id])
            } else {
                (&mut out.w_pe[id], out.t_pe[id], persist.1[id])
            };
            let Some(t) = t else { return };
            if *w < T::one() {
                let nw = cap(weight(t), p);
                changed |= nw != *w;
                *w = nw;
            } else if t.abs() > rp.joint_k0 && worst.is_none_or(|(_, _, tw)| t.abs() > tw.abs()) {
                worst = Some((st, id, t));
            }
        };
        for (st, id) in links_of::<T, L, B, M>(rows) {
            visit(st, id, &mut out);
        }
        if let Some((st, id, t)) = worst {
            if st {
                out.w_st[id] = cap(weight(t), persist.0[id]);
            } else {
                out.w_pe[id] = cap(weight(t), persist.1[id]);
            }
            changed = true;
        }
        if !changed {
            break;
        }
    }
    Ok(out)
}

/// The links of an epoch as (is a station, id): one per row (U-U peers,
/// then the single-difference stations), then the reference station when
/// there are single differences.
fn links_of<T: Real, const L: usize, const B: usize, const M: usize>(
    rows: &Rows<T, M>,
) -> impl Iterator<Item = (bool, usize)> + '_ {
    let (m, muu) = (rows.m, rows.m_uu);
    let reference = rows.reference.filter(|_| m > muu);
    (0..m)
        .map(move |i| {
            let id = rows.link[i] as usize;
            if i < muu {
                (false, id % L)
            } else {
                (true, id % B)
            }
        })
        .chain(reference.map(|r| (true, r as usize % B)))
}

/// Every link's w-test statistic (module docs, [`joint_weights`]) on the
/// innovations `rows.z` with `S = hph + R_eff`, the link itself at its
/// nominal variance and the others at `out`'s weights, into `out.t_*`.
fn link_stats<T: Real, const L: usize, const B: usize, const M: usize>(
    rows: &Rows<T, M>,
    hph: &SMatrix<T, M, M>,
    st_var: &[T; B],
    pe_var: &[T; L],
    out: &mut Tests<T, L, B>,
) -> Result<(), SkipReason> {
    let (m, muu) = (rows.m, rows.m_uu);
    let mut st_eff = *st_var;
    let mut pe_eff = *pe_var;
    for b in 0..B {
        st_eff[b] /= out.w_st[b];
    }
    for j in 0..L {
        pe_eff[j] /= out.w_pe[j];
    }
    let r = build_r(rows, &st_eff, &pe_eff);
    let l = factor_s(hph, &r, m).ok_or(SkipReason::InnovationNotPositiveDefinite)?;
    let y = cholesky_solve_m(&l, &rows.z, m);
    let stat = |c: &[T; M], from: usize, d: T| {
        let a = (from..m).fold(T::zero(), |s, i| s + c[i] * y[i]);
        let q = forward_norm2(&l, c, from, m);
        let f = T::one() + d * q;
        let den = q * (if f > T::zero() { f } else { T::zero() });
        a / den.sqrt()
    };
    // Rows first, then the reference station (a fault of it moves every
    // single difference).
    let mut c = [T::zero(); M];
    for i in 0..m {
        c[i] = T::one();
        if i < muu {
            let j = (rows.link[i] as usize) % L;
            out.t_pe[j] = Some(stat(&c, i, pe_var[j] - pe_eff[j]));
        } else {
            let b = (rows.link[i] as usize) % B;
            out.t_st[b] = Some(stat(&c, i, st_var[b] - st_eff[b]));
        }
        c[i] = T::zero();
    }
    if let (Some(b), true) = (rows.reference.map(|r| usize::from(r) % B), m > muu) {
        for v in c.iter_mut().take(m).skip(muu) {
            *v = T::one();
        }
        out.t_st[b] = Some(stat(&c, muu, st_var[b] - st_eff[b]));
    }
    Ok(())
}

/// How much less the prediction of the own position counts in the
/// persistent-bias test than in the update: its covariance is scaled by
/// this (std x 10), so each link is judged against the other links of the
/// epoch rather than against a state that may have absorbed an error
/// (a test against the prediction confirms itself: a link set aside
/// cannot pull the state back, and then reads as biased).
const RELATIVE_SCALE: f64 = 100.0;

/// `H D P D H^T` with `D` scaling the own position by `sqrt(f)`, from
/// `hph = H P H^T`, `pht = P H^T` and the own position block `poo`:
/// with `A = G_o P_oo G_o^T` and `C = G_o (P H^T)_o`,
/// `hph + (f - 1) A + (sqrt f - 1) (C + C^T - 2 A)`.
fn hph_relative<T: Real, const N: usize, const M: usize>(
    rows: &Rows<T, M>,
    hph: &SMatrix<T, M, M>,
    pht: &SMatrix<T, N, M>,
    poo: &[[T; 3]; 3],
    f: T,
) -> SMatrix<T, M, M> {
    let m = rows.m;
    let o = 3 * rows.own;
    let sf = f.sqrt();
    let mut out = *hph;
    let cij = |i: usize, j: usize| {
        let g = rows.g[i];
        g[0] * pht[(o, j)] + g[1] * pht[(o + 1, j)] + g[2] * pht[(o + 2, j)]
    };
    for j in 0..m {
        for i in 0..m {
            let gi = rows.g[i];
            let gj = rows.g[j];
            let mut a = T::zero();
            for (x, row) in poo.iter().enumerate() {
                for (y, v) in row.iter().enumerate() {
                    a += gi[x] * *v * gj[y];
                }
            }
            out[(i, j)] = hph[(i, j)]
                + (f - T::one()) * a
                + (sf - T::one()) * (cij(i, j) + cij(j, i) - a - a);
        }
    }
    out
}

/// `markov` leaves the epoch's reference station alone: its statistic (the
/// fault direction is every single difference) is confounded with an error
/// of the predicted vertical, which moves every single difference alike when
/// the stations lie well below the UAV, and capping it takes every U-B row
/// at once; its faults stay with the joint test, epoch by epoch.
fn markov_skip<T: Real, const M: usize, const B: usize>(rows: &Rows<T, M>, b: usize) -> bool {
    rows.reference.is_some_and(|r| usize::from(r) % B == b)
}

/// `markov_gate`: how many single differences the epoch's other links
/// must have at full weight for a link's w-test to feed its fault chain:
/// three, the number that fixes the own position without the prediction.
/// The w-test judges a link against the prediction and the other rows; the
/// chain turns that judgement into a memory, which is only sound when the
/// prediction itself is checked. With fewer (a mask, lost stations, two
/// stations set aside), an error of the prediction along a direction the
/// other rows do not see (in a weak geometry the EKF is over-confident
/// there) reads as a fault of the one link that sees it, and the chain
/// would then hold that link out for as long as the state stays wrong.
/// U-U rows are not counted: a common error of the whole swarm does not
/// show in them.
const IDENTIFIABLE_SDS: usize = 3;

/// The epoch's single-difference stations (the reference excluded) whose
/// weight `w` is 1.
fn full_weight_sds<T: Real, const B: usize, const M: usize>(
    rows: &Rows<T, M>,
    w: &[T; B],
) -> usize {
    (rows.m_uu..rows.m)
        .filter(|&i| w[(rows.link[i] as usize) % B] == T::one())
        .count()
}

/// `*w = min(*w, c)`.
fn lower_to<T: Real>(w: &mut T, c: T) {
    if c < *w {
        *w = c;
    }
}

/// `markov`: the fault probability one epoch on,
/// `p (1 - fault_end) + (1 - p) fault_onset`.
fn markov_predict<T: Real>(p: T, rp: &crate::config::RobustParams<T>) -> T {
    p * (T::one() - rp.fault_end) + (T::one() - p) * rp.fault_onset
}

/// A fading-memory mean of w-statistics, `m <- (1 - a) m + a t` with
/// `a = bias_alpha` and `t` winsorised at `+-k1` (a single spike moves it
/// by at most `a k1`); a non-finite result leaves `m` as it was.
fn fade<T: Real>(m: &mut T, t: T, rp: &crate::config::RobustParams<T>) {
    let a = rp.bias_alpha;
    let t = if t > rp.k1 {
        rp.k1
    } else if t < -rp.k1 {
        -rp.k1
    } else {
        t
    };
    let v = (T::one() - a) * *m + a * t;
    if v.finite() {
        *m = v;
    }
}

/// `markov`: the constants of the chain's observation step, derived from
/// [`crate::config::RobustParams`] once per update instead of once per link
/// (each is a `libm` logarithm on the target).
struct ChainStep<T> {
    /// `c^2`, `c = fault_scale`.
    c2: T,
    /// `ln c`.
    ln_c: T,
    /// `markov_bias` (with `input`): the mean-shift term is on.
    shift: bool,
    /// The mean-shift term's variance `1 + a / (2 - a)` and half its log.
    var: T,
    half_ln_var: T,
}

impl<T: Real> ChainStep<T> {
    fn new(rp: &crate::config::RobustParams<T>) -> Self {
        let c = rp.fault_scale;
        let a = rp.bias_alpha;
        let var = T::one() + a / (T::lit(2.0) - a);
        ChainStep {
            c2: c * c,
            ln_c: c.ln_portable(),
            shift: rp.markov_bias && rp.input,
            var,
            half_ln_var: T::lit(0.5) * var.ln_portable(),
        }
    }
}

/// `markov`: the fault probability after a w-statistic `t`, by Bayes with
/// `t ~ N(0, 1)` (healthy) against `N(0, c^2)` (faulty, `c = fault_scale`):
/// log-odds `+= t^2 / 2 (1 - 1 / c^2) - ln c`. With `markov_bias` (and
/// `input`, whose prediction it needs: see `RobustParams::markov_bias`) the faulty
/// density is the even mixture of that and `N(mu, 1 + v)`, `mu` the link's
/// mean w before this epoch and `v = a / (2 - a)` its variance under no
/// fault; the log of the mixture is taken about its larger term, so
/// neither exponential overflows. The log-odds are bounded to +-15 (so
/// that a link is never certain either way, in `f32` too: `1 / (1 + e^-15)`
/// is below 1 there, `1 / (1 + e^-30)` is not);
/// `exp` and `ln` are `libm`'s, so the host's `f32` track is the target's bit
/// for bit.
fn markov_update<T: Real>(prior: T, t: T, mu: T, k: &ChainStep<T>) -> T {
    let lim = T::lit(15.0);
    let prior_odds = (prior / (T::one() - prior)).ln_portable();
    let odds = if k.shift {
        // Log-densities up to the common -ln sqrt(2 pi).
        let half = T::lit(0.5);
        let healthy = -half * t * t;
        let spread = -half * t * t / k.c2 - k.ln_c;
        let d = t - mu;
        let shifted = -half * d * d / k.var - k.half_ln_var;
        let (hi, lo) = if shifted > spread {
            (shifted, spread)
        } else {
            (spread, shifted)
        };
        let faulty = hi + (half * (T::one() + (lo - hi).exp_portable())).ln_portable();
        prior_odds + (faulty - healthy)
    } else {
        prior_odds + t * t * T::lit(0.5) * (T::one() - T::one() / k.c2) - k.ln_c
    };
    let odds = if odds > lim {
        lim
    } else if odds < -lim {
        -lim
    } else if odds.finite() {
        odds
    } else {
        return prior;
    };
    T::one() / (T::one() + (-odds).exp_portable())
}

/// `markov`: the weight cap of a link with fault probability `p`, the
/// posterior mean of its inverse variance ratio, `(1 - p) + p / c^2`; with
/// `fault_persists`, the faulty state's ratio is `c^2 / fault_end` (an
/// error that persists for `1 / fault_end` epochs on average), floored at
/// `weight_floor`: `(1 - p) + p max(fault_end / c^2, weight_floor)`.
fn markov_weight<T: Real>(p: T, rp: &crate::config::RobustParams<T>) -> T {
    let c = rp.fault_scale;
    if rp.fault_persists {
        let f = rp.fault_end / (c * c);
        let f = if f > rp.weight_floor {
            f
        } else {
            rp.weight_floor
        };
        (T::one() - p) + p * f
    } else {
        (T::one() - p) + p / (c * c)
    }
}

/// `|L^-1 c|^2 = c^T S^-1 c` for a `c` that is zero before row `from`
/// (the forward solve starts there).
fn forward_norm2<T: Real, const M: usize>(
    l: &SMatrix<T, M, M>,
    c: &[T; M],
    from: usize,
    m: usize,
) -> T {
    let mut t = [T::zero(); M];
    let mut q = T::zero();
    for i in from..m {
        let mut s = c[i];
        for k in from..i {
            s -= l[(i, k)] * t[k];
        }
        t[i] = s / l[(i, i)];
        q += t[i] * t[i];
    }
    q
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

#[cfg(test)]
mod tests {
    use super::*;

    /// The two-state chain's steps against values computed by hand (Python,
    /// the same formulas): one epoch of prediction, Bayes' rule on the
    /// log-odds with its +-30 bound, the weight cap.
    #[test]
    fn markov_steps_are_the_hand_values() {
        let rp = crate::config::RobustParams::<f64> {
            markov_bias: false,
            ..Default::default()
        };
        let step = ChainStep::new(&rp);
        let step32 = ChainStep::new(&rp.cast::<f32>());
        let close = |a: f64, b: f64| (a - b).abs() < 1e-12;
        assert!(close(markov_predict(0.2, &rp), 0.1988));
        assert!(close(
            markov_update(0.5, 0.0, 0.0, &step),
            0.0909090909090909
        ));
        assert!(close(
            markov_update(0.5, 3.0, 0.0, &step),
            0.8958942252836886
        ));
        assert!(close(
            markov_update(1e-3, 2.0, 0.0, &step),
            0.0007244740546330211
        ));
        assert!(close(
            markov_update(0.999, 0.5, 0.0, &step),
            0.9912326935414507
        ));
        // The bound: log-odds 15, not certainty (in f32 too); no NaN from p = 0.
        assert!(close(
            markov_update(0.5, 100.0, 0.0, &step),
            0.999999694097773
        ));
        assert!(markov_update(0.5f32, 100.0, 0.0, &step32) < 1.0);
        assert!(markov_update(0.0, 0.0, 0.0, &step) > 0.0);
        assert!(markov_update(0.5, f64::NAN, 0.0, &step) == 0.5);
        // The weight cap, white-noise faults: (1 - p) + p / c^2.
        let white = crate::config::RobustParams {
            fault_persists: false,
            ..rp
        };
        assert!(close(markov_weight(0.0, &white), 1.0));
        assert!(close(markov_weight(1.0, &white), 0.01));
        assert!(close(markov_weight(0.5, &white), 0.505));
        // Persistent faults: the faulty ratio c^2 / fault_end = 10^4, which
        // is the weight floor 1e-4 here; a shorter mean sojourn
        // (fault_end = 0.5) gives 0.005.
        let persist = crate::config::RobustParams {
            fault_persists: true,
            ..rp
        };
        assert!(close(markov_weight(0.0, &persist), 1.0));
        assert!(close(markov_weight(1.0, &persist), 1e-4));
        assert!(close(markov_weight(0.5, &persist), 0.50005));
        let short = crate::config::RobustParams {
            fault_end: 0.5,
            ..persist
        };
        assert!(close(markov_weight(1.0, &short), 0.005));
        let below = crate::config::RobustParams {
            fault_end: 1e-3,
            ..persist
        };
        assert!(close(markov_weight(1.0, &below), 1e-4));
        // f32 runs the same sequence.
        assert!((markov_update(0.5f32, 3.0, 0.0, &step32) - 0.8958942).abs() < 1e-6);
        assert!(markov_update(1e-3f32, 40.0, 0.0, &step32).is_finite());
    }

    /// `markov_bias`: the mixture's steps against values computed by hand
    /// (Python, `log(0.5 N(t; 0, c^2) + 0.5 N(t; mu, 1 + a / (2 - a)))`
    /// against `log N(t; 0, 1)`, c = 10, a = 0.1).
    #[test]
    fn the_mean_shift_chain_steps_are_the_hand_values() {
        let rp = crate::config::RobustParams::<f64>::default();
        assert!(rp.markov_bias);
        let step = ChainStep::new(&rp);
        let step32 = ChainStep::new(&rp.cast::<f32>());
        let close = |a: f64, b: f64| (a - b).abs() < 1e-12;
        // A w that repeats its mean: evidence for the fault (0.5 -> 0.623),
        // where the contaminated normal alone reads it as healthy (0.234).
        assert!(close(
            markov_update(0.5, 1.5, 1.5, &step),
            0.6231250383334762
        ));
        assert!(close(
            markov_update(0.5, 1.5, 0.0, &step),
            0.4004171254703514
        ));
        // No evidence either way costs the faulty state at most ln 2 a step.
        assert!(close(
            markov_update(0.5, 0.0, 0.0, &step),
            0.3495256846710384
        ));
        assert!(close(
            markov_update(1e-3, -1.5, -1.5, &step),
            0.0016523203122231352
        ));
        // A w on the other side of its mean.
        assert!(close(
            markov_update(0.5, -2.0, 1.5, &step),
            0.2715812999312417
        ));
        // A spike: the c^2 term, bounded as before; f32 finite.
        assert!(close(
            markov_update(0.5, 30.0, 0.0, &step),
            0.999999694097773
        ));
        assert!(markov_update(1e-3f32, 40.0, -4.9, &step32).is_finite());
        assert!((markov_update(0.5f32, 1.5, 1.5, &step32) - 0.623125).abs() < 1e-6);
        assert!(markov_update(0.5, f64::NAN, 0.0, &step) == 0.5);
    }

    /// A 2 U-U + 4 single-difference epoch of UAV 0 (peers 1 and 2,
    /// stations 1..=4 against reference 0) with a fixed SPD `H P H^T`.
    fn epoch() -> (Rows<f64, 7>, SMatrix<f64, 7, 7>) {
        let dirs: [([f64; 3], Option<u8>); 6] = [
            ([0.6, 0.8, 0.0], Some(1)),
            ([-0.8, 0.6, 0.1], Some(2)),
            ([0.3, -0.2, 0.5], None),
            ([-0.4, 0.1, 0.2], None),
            ([0.2, 0.6, -0.3], None),
            ([0.5, 0.5, 0.4], None),
        ];
        let mut rows = Rows::<f64, 7>::for_test(0, &dirs);
        rows.link = [1, 2, 1, 2, 3, 4, 0];
        rows.reference = Some(0);
        rows.z = [0.7, -1.9, 9.5, -0.4, 14.2, 1.1, 0.0];
        // H P H^T = A A^T + 0.5 I on the six rows.
        let mut a = SMatrix::<f64, 7, 7>::zeros();
        for i in 0..6 {
            for j in 0..6 {
                a[(i, j)] = ((i * 7 + j * 3) % 5) as f64 * 0.3 - 0.4;
            }
        }
        let mut hph = a * a.transpose();
        for i in 0..6 {
            hph[(i, i)] += 0.5;
        }
        for i in 0..7 {
            hph[(i, 6)] = 0.0;
            hph[(6, i)] = 0.0;
        }
        (rows, hph)
    }

    /// The w-test statistics written out densely: `S_b` formed with link b
    /// at its nominal variance, inverted by nalgebra (no Sherman-Morrison).
    #[test]
    fn w_statistics_match_a_dense_reference() {
        let (rows, hph) = epoch();
        let st_var = [4.0, 4.0, 4.0, 4.0, 4.0, 4.0];
        let pe_var = [2.25, 2.25, 2.25];
        let mut out = Tests::<f64, 3, 6> {
            w_st: [0.5, 0.02, 1.0, 0.3, 1.0, 1.0],
            w_pe: [1.0, 0.25, 1.0],
            ..Default::default()
        };
        link_stats(&rows, &hph, &st_var, &pe_var, &mut out).unwrap();
        const MM: usize = 6;
        let eff_st: [f64; 6] = core::array::from_fn(|b| st_var[b] / out.w_st[b]);
        let eff_pe: [f64; 3] = core::array::from_fn(|j| pe_var[j] / out.w_pe[j]);
        // (is a station, id, fault direction) per link: the six rows, then
        // the reference station (every single difference).
        let mut links = [(false, 0usize, SVector::<f64, MM>::zeros()); MM + 1];
        for (i, l) in links.iter_mut().enumerate().take(MM) {
            l.0 = i >= 2;
            l.1 = rows.link[i] as usize;
            l.2[i] = 1.0;
        }
        links[MM] = (true, 0, SVector::from([0.0, 0.0, 1.0, 1.0, 1.0, 1.0]));
        let v = SVector::<f64, MM>::from_fn(|i, _| rows.z[i]);
        for (st, id, c) in links {
            let var = |b: usize| if st && b == id { st_var[b] } else { eff_st[b] };
            let mut s = SMatrix::<f64, MM, MM>::from_fn(|i, j| hph[(i, j)]);
            for i in 0..2 {
                let j = rows.link[i] as usize;
                s[(i, i)] += if !st && j == id { pe_var[j] } else { eff_pe[j] };
            }
            for i in 2..MM {
                for j in 2..MM {
                    s[(i, j)] += var(0);
                }
                s[(i, i)] += var(rows.link[i] as usize);
            }
            let si = s.try_inverse().unwrap();
            let want = (c.transpose() * si * v)[0] / (c.transpose() * si * c)[0].sqrt();
            let got = if st { out.t_st[id] } else { out.t_pe[id] }.unwrap();
            assert!(
                (got - want).abs() < 1e-10 * (1.0 + want.abs()),
                "link ({st}, {id}): {got} vs {want}"
            );
        }
    }

    /// `hph_relative` equals `H D P D H^T` formed densely.
    #[test]
    fn relative_projection_matches_the_scaled_covariance() {
        const N: usize = 18;
        let dirs: [([f64; 3], Option<u8>); 4] = [
            ([0.6, 0.8, 0.0], Some(1)),
            ([-0.8, 0.6, 0.1], Some(2)),
            ([0.3, -0.2, 0.5], None),
            ([-0.4, 0.1, 0.2], None),
        ];
        let rows = Rows::<f64, 7>::for_test(0, &dirs);
        let mut a = SMatrix::<f64, N, N>::zeros();
        for i in 0..N {
            for j in 0..N {
                a[(i, j)] = ((i * 5 + j * 11) % 7) as f64 * 0.2 - 0.5;
            }
        }
        let mut p = a * a.transpose();
        for i in 0..N {
            p[(i, i)] += 1.0;
        }
        let proj = Projection::new(&p, &rows);
        let poo = own_block(&p, 0);
        let f = 100.0;
        let got = hph_relative(&rows, &proj.hph, &proj.pht, &poo, f);
        let mut dp = p;
        for i in 0..N {
            for j in 0..N {
                let s = |k: usize| if k < 3 { f.sqrt() } else { 1.0 };
                dp[(i, j)] *= s(i) * s(j);
            }
        }
        let want = Projection::new(&dp, &rows).hph;
        for i in 0..4 {
            for j in 0..4 {
                assert!(
                    (got[(i, j)] - want[(i, j)]).abs() < 1e-9 * (1.0 + want[(i, j)].abs()),
                    "({i}, {j}): {} vs {}",
                    got[(i, j)],
                    want[(i, j)]
                );
            }
        }
    }
}
