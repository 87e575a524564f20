//! Standard normal distribution function and its inverse, in double
//! precision, as SciPy's `scipy.special.ndtr` and `scipy.special.ndtri`.
//!
//! `erf`/`erfc` come from the `libm` crate (a port of musl/FreeBSD msun,
//! accurate to about 1 ulp); the inverse is Acklam's rational approximation
//! (relative error < 1.2e-9) refined by one Halley step on the accurate
//! distribution function, which brings it to about 1e-15 relative.

use std::f64::consts::{FRAC_1_SQRT_2, PI};

/// Standard normal cumulative distribution function `Phi(x)`, with the
/// branches of Cephes' `ndtr` (which SciPy uses): `0.5 + 0.5 erf(x/sqrt 2)`
/// near 0, `0.5 erfc(|x|/sqrt 2)` in the tails so that tiny tail
/// probabilities keep their relative accuracy. `ndtr(-inf) = 0`,
/// `ndtr(inf) = 1`, `ndtr(NaN) = NaN`.
pub fn ndtr(x: f64) -> f64 {
    let t = x * FRAC_1_SQRT_2;
    let z = t.abs();
    if z < FRAC_1_SQRT_2 {
        0.5 + 0.5 * libm::erf(t)
    } else {
        let y = 0.5 * libm::erfc(z);
        if t > 0.0 { 1.0 - y } else { y }
    }
}

/// Upper tail `1 - Phi(x) = Phi(-x)`, accurate for large `x`.
pub fn normal_sf(x: f64) -> f64 {
    ndtr(-x)
}

/// Inverse of [`ndtr`]: the `x` with `Phi(x) = p`, for `p` in `[0, 1]`.
/// `ndtri(0) = -inf`, `ndtri(1) = inf`, `ndtri(0.5) = 0`; NaN outside
/// `[0, 1]` (as SciPy).
pub fn ndtri(p: f64) -> f64 {
    if p.is_nan() || !(0.0..=1.0).contains(&p) {
        return f64::NAN;
    }
    if p == 0.0 {
        return f64::NEG_INFINITY;
    }
    if p == 1.0 {
        return f64::INFINITY;
    }
    if p == 0.5 {
        return 0.0;
    }
    if p < 0.5 {
        ndtri_lower(p)
    } else {
        // 1 - p is exact for p in [0.5, 1] (Sterbenz).
        -ndtri_lower(1.0 - p)
    }
}

/// `ndtri` for `0 < p < 0.5` (result negative).
fn ndtri_lower(p: f64) -> f64 {
    const A: [f64; 6] = [
        -3.969_683_028_665_376e1,
        2.209_460_984_245_205e2,
        -2.759_285_104_469_687e2,
        1.383_577_518_672_69e2,
        -3.066_479_806_614_716e1,
        2.506_628_277_459_239,
    ];
    const B: [f64; 5] = [
        -5.447_609_879_822_406e1,
        1.615_858_368_580_409e2,
        -1.556_989_798_598_866e2,
        6.680_131_188_771_972e1,
        -1.328_068_155_288_572e1,
    ];
    const C: [f64; 6] = [
        -7.784_894_002_430_293e-3,
        -3.223_964_580_411_365e-1,
        -2.400_758_277_161_838,
        -2.549_732_539_343_734,
        4.374_664_141_464_968,
        2.938_163_982_698_783,
    ];
    const D: [f64; 4] = [
        7.784_695_709_041_462e-3,
        3.224_671_290_700_398e-1,
        2.445_134_137_142_996,
        3.754_408_661_907_416,
    ];
    const P_LOW: f64 = 0.02425;

    let x0 = if p < P_LOW {
        let q = (-2.0 * p.ln()).sqrt();
        (((((C[0] * q + C[1]) * q + C[2]) * q + C[3]) * q + C[4]) * q + C[5])
            / ((((D[0] * q + D[1]) * q + D[2]) * q + D[3]) * q + 1.0)
    } else {
        let q = p - 0.5;
        let r = q * q;
        (((((A[0] * r + A[1]) * r + A[2]) * r + A[3]) * r + A[4]) * r + A[5]) * q
            / (((((B[0] * r + B[1]) * r + B[2]) * r + B[3]) * r + B[4]) * r + 1.0)
    };
    // One Halley step on f(x) = Phi(x) - p.
    let e = ndtr(x0) - p;
    let u = e * (2.0 * PI).sqrt() * (0.5 * x0 * x0).exp();
    x0 - u / (1.0 + 0.5 * x0 * u)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rel(a: f64, b: f64) -> f64 {
        if a == b { 0.0 } else { (a - b).abs() / b.abs() }
    }

    /// python3 -c "from scipy.special import ndtr; print([repr(ndtr(x)) for x in
    ///   [-40, -10, -3.5, -1.959963984540054, -0.5, 0, 0.3, 0.7, 1, 2.5, 8]])"
    /// (scipy 1.17.1)
    #[test]
    fn ndtr_matches_scipy() {
        let cases = [
            (-40.0, 0.0), // underflows to 0 in f64
            (-10.0, 7.61985302416047e-24),
            (-3.5, 0.00023262907903552502),
            (-1.959963984540054, 0.025),
            (-0.5, 0.3085375387259869),
            (0.0, 0.5),
            (0.3, 0.6179114221889526),
            (0.7, 0.758036347776927),
            (1.0, 0.8413447460685429),
            (2.5, 0.9937903346742238),
            (8.0, 0.9999999999999993),
        ];
        for (x, want) in cases {
            let got = ndtr(x);
            assert!(rel(got, want) < 1e-13, "ndtr({x}) = {got:e}, want {want:e}");
        }
        assert_eq!(ndtr(f64::NEG_INFINITY), 0.0);
        assert_eq!(ndtr(f64::INFINITY), 1.0);
        assert!(ndtr(f64::NAN).is_nan());
        assert!(rel(normal_sf(10.0), 7.61985302416047e-24) < 1e-13);
    }

    /// python3 -c "from scipy.special import ndtri; print([repr(ndtri(p)) for p in
    ///   [1e-300, 1e-20, 1e-6, 0.00025, 0.01, 0.025, 0.02425, 0.1, 0.3, 0.4999,
    ///    0.5001, 0.7, 0.975, 0.99999]])"
    /// (scipy 1.17.1)
    #[test]
    fn ndtri_matches_scipy() {
        let cases = [
            (1e-300, -37.0470962993612),
            (1e-20, -9.262340089798409),
            (1e-6, -4.753424308822899),
            (0.00025, -3.480756404346212),
            (0.01, -2.3263478740408408),
            (0.025, -1.9599639845400545),
            (0.02425, -1.972961051311885),
            (0.1, -1.2815515655446004),
            (0.3, -0.5244005127080409),
            (0.4999, -0.0002506628300880075),
            (0.5001, 0.0002506628300880075),
            (0.7, 0.5244005127080407),
            (0.975, 1.959963984540054),
            (0.99999, 4.264890793923841),
        ];
        for (p, want) in cases {
            let got = ndtri(p);
            assert!(
                rel(got, want) < 1e-12,
                "ndtri({p}) = {got:e}, want {want:e}"
            );
        }
        assert_eq!(ndtri(0.5), 0.0);
        assert_eq!(ndtri(0.0), f64::NEG_INFINITY);
        assert_eq!(ndtri(1.0), f64::INFINITY);
        assert!(ndtri(1.5).is_nan());
        assert!(ndtri(f64::NAN).is_nan());
    }
}
