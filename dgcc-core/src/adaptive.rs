//! The adaptive noise recursion of spec §5.1: one scalar recursion per
//! group, run by the unified layout (one group, D-AKF / DCC-AKF) and the
//! grouped layout (U-U and U-B, DG-AKF / DGCC-AKF), with or without the
//! bounded CI-compensation factor lambda.

use crate::config::Params;
use crate::real::Real;

/// The recursion state of one group. Before its first observation the group
/// is *unstarted*; a group without observations at an epoch keeps its state.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Group<T> {
    /// EMA of the innovation power per observation `s_k`, m^2.
    pub s: T,
    /// Raw noise estimate per observation `r_k` (may be negative), m^2.
    pub r: T,
    /// Compensation coefficient `lambda_k` (1 for uncompensated variants).
    pub lambda: T,
    /// The group has had observations since initialisation.
    pub started: bool,
}

impl<T: Real> Default for Group<T> {
    fn default() -> Self {
        Group {
            s: T::zero(),
            r: T::zero(),
            lambda: T::one(),
            started: false,
        }
    }
}

/// One epoch's input to a group.
#[derive(Clone, Copy, Debug)]
pub struct GroupInput<T> {
    /// Observations in the group, `m >= 1`.
    pub m: usize,
    /// `v_g^T v_g`, m^2.
    pub vtv: T,
    /// `tr(H_g P- H_g^T)`, m^2.
    pub tr_hph: T,
    /// The start value of `r`: `c_g s0_g` (grouped) or `tr(R0)/m` (unified), m^2.
    pub prior: T,
    /// Structure factor `c_g` (2 for single differences, 1 otherwise).
    pub c: T,
    /// Variance floor, m^2: `eta s0_g`, or `eta min(s0_uu, 2 s0_ub)` (unified).
    pub floor: T,
    /// Use the bounded lambda (compensated variants).
    pub compensate: bool,
}

/// What a group step produced.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct GroupStep<T> {
    /// Innovation power per observation `q`, m^2.
    pub q: T,
    /// Propagated state variance per observation `h_k`, m^2.
    pub h: T,
    /// `lambda_k`.
    pub lambda: T,
    /// The per-link variance used in R, m^2 (`>= floor`).
    pub var: T,
    /// The floor was binding (`r_k / c_g < floor`).
    pub floored: bool,
}

/// Below this `h_k` (m^2) lambda is not re-estimated (spec §5.1 guard).
const H_GUARD: f64 = 1e-12;

impl<T: Real> Group<T> {
    /// Advances the recursion by one epoch (spec §5.1, in order):
    /// `q = v^T v / m`, `s_k = (1-a) s_{k-1} + a q`, `h = tr(HPH^T)/m`,
    /// `lambda0 = (s_k - r_{k-1}) / h`, `lambda_k = clamp(g lambda0 + (1-g)
    /// lambda_{k-1})`, `r_k = s_k - lambda_k h`, `var = max(floor, r_k / c)`.
    ///
    /// Returns `None`, leaving the state unchanged, when an input is not
    /// finite or `m == 0`.
    pub fn advance(&mut self, inp: &GroupInput<T>, p: &Params<T>) -> Option<GroupStep<T>> {
        if inp.m == 0 || !(inp.vtv.finite() && inp.tr_hph.finite() && inp.prior.finite()) {
            return None;
        }
        let m = T::lit(inp.m as f64);
        let q = inp.vtv / m;
        let h = inp.tr_hph / m;
        let (s_prev, r_prev, l_prev) = if self.started {
            (self.s, self.r, self.lambda)
        } else {
            (inp.prior + h, inp.prior, T::one())
        };
        let s = (T::one() - p.alpha) * s_prev + p.alpha * q;
        let lambda = if inp.compensate {
            let lambda0 = if h > T::lit(H_GUARD) {
                (s - r_prev) / h
            } else {
                l_prev
            };
            let l = p.gamma * lambda0 + (T::one() - p.gamma) * l_prev;
            // clamp, written so that a NaN (impossible with finite inputs) lands on the bound.
            if l >= p.lambda_max {
                p.lambda_max
            } else if l >= p.lambda_min {
                l
            } else {
                p.lambda_min
            }
        } else {
            T::one()
        };
        let r = s - lambda * h;
        if !(s.finite() && r.finite()) {
            return None;
        }
        let per_link = r / inp.c;
        // `r` is finite here, so the comparison is total.
        let floored = per_link < inp.floor;
        let var = if floored { inp.floor } else { per_link };
        self.s = s;
        self.r = r;
        self.lambda = lambda;
        self.started = true;
        Some(GroupStep {
            q,
            h,
            lambda,
            var,
            floored,
        })
    }
}

/// The adaptive state of a filter: both layouts' groups (only the ones its
/// variant uses ever start).
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Adaptive<T> {
    /// Grouped layout, U-U group.
    pub uu: Group<T>,
    /// Grouped layout, U-B (single-difference) group.
    pub ub: Group<T>,
    /// Unified layout, the one group.
    pub unified: Group<T>,
}

impl<T: Real> Default for Adaptive<T> {
    fn default() -> Self {
        Adaptive {
            uu: Group::default(),
            ub: Group::default(),
            unified: Group::default(),
        }
    }
}

/// One epoch's innovation sums by observation type, the input of both layouts.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct Sums<T> {
    /// U-U rows.
    pub m_uu: usize,
    /// Single-difference rows.
    pub m_ub: usize,
    /// `v^T v` over the U-U rows, m^2.
    pub vtv_uu: T,
    /// `v^T v` over the single differences, m^2.
    pub vtv_ub: T,
    /// `tr(H P- H^T)` over the U-U rows, m^2.
    pub tr_uu: T,
    /// `tr(H P- H^T)` over the single differences, m^2.
    pub tr_ub: T,
}

/// The grouped layout's result: a step per group that had rows.
pub type GroupedSteps<T> = (Option<GroupStep<T>>, Option<GroupStep<T>>);

impl<T: Real> Adaptive<T> {
    /// The unified layout (D-AKF, DCC-AKF): one group over all rows, a-priori
    /// value `tr(R0)/m`, floor `eta min(s0_uu, 2 s0_ub)` over the types
    /// present, structure `I_m`. `None` (state unchanged) without rows or
    /// with a non-finite input.
    pub fn step_unified(
        &mut self,
        s: &Sums<T>,
        compensate: bool,
        p: &Params<T>,
    ) -> Option<GroupStep<T>> {
        let m = s.m_uu + s.m_ub;
        if m == 0 {
            return None;
        }
        let (s0_uu, s0_ub) = (p.s0_uu(), p.s0_ub());
        let two = T::lit(2.0);
        let floor_base = match (s.m_uu > 0, s.m_ub > 0) {
            (true, true) => s0_uu.min(two * s0_ub),
            (true, false) => s0_uu,
            _ => two * s0_ub,
        };
        let m_uu = T::lit(s.m_uu as f64);
        let m_ub = T::lit(s.m_ub as f64);
        let inp = GroupInput {
            m,
            vtv: s.vtv_uu + s.vtv_ub,
            tr_hph: s.tr_uu + s.tr_ub,
            prior: (m_uu * s0_uu + two * m_ub * s0_ub) / T::lit(m as f64),
            c: T::one(),
            floor: p.eta * floor_base,
            compensate,
        };
        self.unified.advance(&inp, p)
    }

    /// The grouped layout (DG-AKF, DGCC-AKF): the U-U group (`c = 1`, floor
    /// `eta s0_uu`) and the U-B group (`c = 2`, floor `eta s0_ub`), each
    /// advanced only when it has rows. `None` if a group with rows could not
    /// advance (non-finite input); the other group's state may have advanced.
    pub fn step_grouped(
        &mut self,
        s: &Sums<T>,
        compensate: bool,
        p: &Params<T>,
    ) -> Option<GroupedSteps<T>> {
        let (s0_uu, s0_ub) = (p.s0_uu(), p.s0_ub());
        let two = T::lit(2.0);
        let mut out = (None, None);
        if s.m_uu > 0 {
            let inp = GroupInput {
                m: s.m_uu,
                vtv: s.vtv_uu,
                tr_hph: s.tr_uu,
                prior: s0_uu,
                c: T::one(),
                floor: p.eta * s0_uu,
                compensate,
            };
            out.0 = Some(self.uu.advance(&inp, p)?);
        }
        if s.m_ub > 0 {
            let inp = GroupInput {
                m: s.m_ub,
                vtv: s.vtv_ub,
                tr_hph: s.tr_ub,
                prior: two * s0_ub,
                c: two,
                floor: p.eta * s0_ub,
                compensate,
            };
            out.1 = Some(self.ub.advance(&inp, p)?);
        }
        Some(out)
    }
}
