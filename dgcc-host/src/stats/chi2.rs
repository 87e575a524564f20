//! The chi-square distribution: distribution function, upper tail and
//! quantile, in double precision, as SciPy's `scipy.stats.chi2.cdf`, `.sf`
//! and `.ppf` (spec §11: the NEES band and the 95 % point).
//!
//! `P(k/2, x/2)`, the regularized lower incomplete gamma function, is the
//! power series for `x < a + 1` and Lentz's continued fraction for the
//! upper tail otherwise (Numerical Recipes §6.2), with `ln Gamma` from
//! `libm`; about 1e-13 relative for `k` up to a few hundred. The quantile
//! starts at the Wilson-Hilferty approximation and is refined by Newton
//! steps kept inside a shrinking bracket (bisection when a step leaves it),
//! solving on the lower tail below the median and on the upper tail above.

use super::StatsError;
use super::normal::ndtri;

/// The chi-square 95 % point for 3 degrees of freedom,
/// `scipy.stats.chi2.ppf(0.95, 3)` (spec §11's 7.815).
pub const CHI2_95_3DOF: f64 = 7.814_727_903_251_179;

const EPS: f64 = 1e-16;
const MAX_ITER: usize = 10_000;

/// `(ln of the prefactor x^a e^-x / Gamma(a))`.
fn log_prefactor(a: f64, x: f64) -> f64 {
    a * x.ln() - x - libm::lgamma(a)
}

/// Regularized lower incomplete gamma `P(a, x)` by its series (`x < a + 1`).
fn gamma_p_series(a: f64, x: f64) -> f64 {
    let mut term = 1.0 / a;
    let mut sum = term;
    let mut n = a;
    for _ in 0..MAX_ITER {
        n += 1.0;
        term *= x / n;
        sum += term;
        if term.abs() < sum.abs() * EPS {
            break;
        }
    }
    sum * log_prefactor(a, x).exp()
}

/// Regularized upper incomplete gamma `Q(a, x)` by its continued fraction
/// (`x >= a + 1`), modified Lentz.
fn gamma_q_fraction(a: f64, x: f64) -> f64 {
    const TINY: f64 = 1e-300;
    let mut b = x + 1.0 - a;
    let mut c = 1.0 / TINY;
    let mut d = 1.0 / b;
    let mut h = d;
    for i in 1..MAX_ITER {
        let an = -(i as f64) * (i as f64 - a);
        b += 2.0;
        d = an * d + b;
        if d.abs() < TINY {
            d = TINY;
        }
        c = b + an / c;
        if c.abs() < TINY {
            c = TINY;
        }
        d = 1.0 / d;
        let del = d * c;
        h *= del;
        if (del - 1.0).abs() < EPS {
            break;
        }
    }
    log_prefactor(a, x).exp() * h
}

/// `(P(a, x), Q(a, x))` for `a > 0`, `x >= 0`.
fn gamma_pq(a: f64, x: f64) -> (f64, f64) {
    if x <= 0.0 {
        return (0.0, 1.0);
    }
    if x.is_infinite() {
        return (1.0, 0.0);
    }
    if x < a + 1.0 {
        let p = gamma_p_series(a, x);
        (p, 1.0 - p)
    } else {
        let q = gamma_q_fraction(a, x);
        (1.0 - q, q)
    }
}

fn check_dof(k: f64) -> Result<(), StatsError> {
    if k.is_finite() && k > 0.0 {
        Ok(())
    } else {
        Err(StatsError::InvalidParameter {
            what: "degrees of freedom",
            value: k,
            expected: "finite and > 0",
        })
    }
}

/// `Pr(X <= x)` for `X ~ chi2(k)`; 0 for `x <= 0`.
pub fn chi2_cdf(x: f64, k: f64) -> Result<f64, StatsError> {
    check_dof(k)?;
    if x.is_nan() {
        return Err(StatsError::InvalidParameter {
            what: "x",
            value: x,
            expected: "a number",
        });
    }
    Ok(gamma_pq(0.5 * k, 0.5 * x).0)
}

/// `Pr(X > x)` for `X ~ chi2(k)`, accurate in the far upper tail.
pub fn chi2_sf(x: f64, k: f64) -> Result<f64, StatsError> {
    check_dof(k)?;
    if x.is_nan() {
        return Err(StatsError::InvalidParameter {
            what: "x",
            value: x,
            expected: "a number",
        });
    }
    Ok(gamma_pq(0.5 * k, 0.5 * x).1)
}

/// The `p` quantile of `chi2(k)`, `p` in `(0, 1)`.
pub fn chi2_quantile(p: f64, k: f64) -> Result<f64, StatsError> {
    check_dof(k)?;
    if !(p > 0.0 && p < 1.0) {
        return Err(StatsError::InvalidParameter {
            what: "probability",
            value: p,
            expected: "in (0, 1)",
        });
    }
    let a = 0.5 * k;
    // Solve on the tail that holds the smaller probability: g(y) = tail(y) - target,
    // y = x / 2, with g increasing (lower tail) or decreasing (upper tail).
    let upper = p > 0.5;
    let target = if upper { 1.0 - p } else { p };
    let g = |y: f64| {
        let (lo, hi) = gamma_pq(a, y);
        if upper { target - hi } else { lo - target }
    };
    // d/dy P(a, y) = y^(a-1) e^-y / Gamma(a), for both signs of g.
    let dg = |y: f64| ((a - 1.0) * y.ln() - y - libm::lgamma(a)).exp();
    // Wilson-Hilferty start.
    let h = 2.0 / (9.0 * k);
    let wh = k * (1.0 - h + ndtri(p) * h.sqrt()).powi(3);
    let mut y = if wh > 0.0 {
        0.5 * wh
    } else {
        0.5 * k * p.powf(2.0 / k)
    };
    // A bracket [lo, hi] with g(lo) <= 0 <= g(hi).
    let (mut lo, mut hi) = (0.0, y.max(1.0));
    while g(hi) < 0.0 {
        lo = hi;
        hi *= 2.0;
    }
    if !(y > lo && y < hi) {
        y = 0.5 * (lo + hi);
    }
    for _ in 0..200 {
        let gy = g(y);
        if gy == 0.0 {
            return Ok(2.0 * y);
        }
        if gy < 0.0 {
            lo = y;
        } else {
            hi = y;
        }
        let d = dg(y);
        let mut next = y - gy / d;
        if !(next > lo && next < hi && next.is_finite()) {
            next = 0.5 * (lo + hi);
        }
        if (next - y).abs() <= 4.0 * f64::EPSILON * y.abs() {
            return Ok(2.0 * next);
        }
        y = next;
    }
    Ok(2.0 * y)
}

/// The two-sided 95 % band of the ANEES of `runs` Monte Carlo runs of a
/// 3-DoF NEES (spec §11): `[chi2_ppf(0.025, 3N), chi2_ppf(0.975, 3N)] / N`.
pub fn anees_band_3dof(runs: usize) -> Result<(f64, f64), StatsError> {
    if runs == 0 {
        return Err(StatsError::Empty { what: "runs" });
    }
    let n = runs as f64;
    Ok((
        chi2_quantile(0.025, 3.0 * n)? / n,
        chi2_quantile(0.975, 3.0 * n)? / n,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rel(a: f64, b: f64) -> f64 {
        if a == b { 0.0 } else { (a - b).abs() / b.abs() }
    }

    /// python3 -c "from scipy.stats import chi2; print([(x, k, repr(chi2.cdf(x, k)),
    ///   repr(chi2.sf(x, k))) for x, k in [(0.1, 3), (7.814727903251178, 3), (1.0, 1),
    ///   (30.0, 3), (250.0, 300), (340.0, 300), (1e-3, 2), (100.0, 5)]])"
    /// (scipy 1.17.1)
    #[test]
    fn cdf_and_sf_match_scipy() {
        let cases = [
            (0.1, 3.0, 0.00816257626812352, 0.9918374237318764),
            (7.814727903251178, 3.0, 0.95, 0.05),
            (1.0, 1.0, 0.6826894921370859, 0.31731050786291115),
            (30.0, 3.0, 0.9999986199429687, 1.3800570312932553e-06),
            (250.0, 300.0, 0.016197049792354958, 0.9838029502076451),
            (340.0, 300.0, 0.9443655686898067, 0.05563443131019331),
            (1e-3, 2.0, 0.0004998750208307296, 0.9995001249791693),
            (100.0, 5.0, 1.0, 5.285148360943219e-20),
        ];
        for (x, k, cdf, sf) in cases {
            let (c, s) = (chi2_cdf(x, k).unwrap(), chi2_sf(x, k).unwrap());
            assert!(rel(c, cdf) < 1e-12, "cdf({x}, {k}) = {c:e}, want {cdf:e}");
            assert!(rel(s, sf) < 1e-11, "sf({x}, {k}) = {s:e}, want {sf:e}");
        }
        assert_eq!(chi2_cdf(0.0, 3.0).unwrap(), 0.0);
        assert_eq!(chi2_cdf(-1.0, 3.0).unwrap(), 0.0);
        assert_eq!(chi2_sf(f64::INFINITY, 3.0).unwrap(), 0.0);
    }

    /// python3 -c "from scipy.stats import chi2; print([(p, k, repr(chi2.ppf(p, k)))
    ///   for p, k in [(0.95, 3), (1e-10, 3), (0.5, 3), (0.999999, 3), (0.5, 300),
    ///   (0.01, 1), (0.99, 60)]])" (scipy 1.17.1)
    #[test]
    fn quantile_matches_scipy() {
        let cases = [
            (0.95, 3.0, 7.814727903251179),
            (1e-10, 3.0, 5.20939762143448e-07),
            (0.5, 3.0, 2.3659738843753377),
            (0.999999, 3.0, 30.66484970615427),
            (0.5, 300.0, 299.33359734921805),
            (0.01, 1.0, 0.00015708785790970184),
            (0.99, 60.0, 88.37941890144937),
        ];
        for (p, k, want) in cases {
            let got = chi2_quantile(p, k).unwrap();
            assert!(
                rel(got, want) < 1e-11,
                "ppf({p}, {k}) = {got:e}, want {want:e}"
            );
        }
        assert!(rel(chi2_quantile(0.95, 3.0).unwrap(), CHI2_95_3DOF) < 1e-14);
        assert!(chi2_quantile(0.0, 3.0).is_err());
        assert!(chi2_quantile(1.0, 3.0).is_err());
        assert!(chi2_quantile(f64::NAN, 3.0).is_err());
        assert!(chi2_quantile(0.5, 0.0).is_err());
        assert!(chi2_cdf(1.0, -2.0).is_err());
    }

    /// The ANEES band for N runs: python3 -c "from scipy.stats import chi2;
    ///   print([(N, repr(chi2.ppf(0.025, 3*N)/N), repr(chi2.ppf(0.975, 3*N)/N))
    ///   for N in [1, 10, 100]])" (scipy 1.17.1)
    #[test]
    fn anees_band_matches_scipy() {
        let cases = [
            (1, 0.21579528262389785, 9.348403604496148),
            (10, 1.6790772265566631, 4.6979242243671155),
            (20, 2.0240874021420914, 4.16488374385866),
            (100, 2.5391232260248975, 3.4987446882991526),
        ];
        for (n, lo, hi) in cases {
            let (a, b) = anees_band_3dof(n).unwrap();
            assert!(rel(a, lo) < 1e-11, "N = {n}: lo {a}, want {lo}");
            assert!(rel(b, hi) < 1e-11, "N = {n}: hi {b}, want {hi}");
        }
        assert!(anees_band_3dof(0).is_err());
    }
}
