//! The failure mode of MCC-EKF (Appendix B) under weak geometry, on small
//! hand-made cases (docs/mcc-weak-geometry.md explains the finding).
//!
//! Appendix B whitens the observation residual with the Cholesky factor of
//! the nominal R only, `e_y = B_r^-1 (z - H dx)`, and weights each whitened
//! component by `g = max(exp(-e^2 / (2 sigma_k^2)), 1e-10)`, `sigma_k = 2`.
//! The weight reaches its floor at `|e| = sigma_k sqrt(2 ln 1e10) = 13.57`;
//! a floored component has its variance in `R~` multiplied by 1e10, which
//! removes it from the update. Because P does not enter `e_y`, a prior that
//! is known to be poor cannot bring the rows back: once every row that sees
//! the error is floored, the state is no longer corrected (the runaway of
//! Exp. 2 and Exp. 4 on the eastern routes).
//!
//! For three single differences, `R = 4 (I + 1 1^T)` m^2 and its lower
//! factor has `B_r[2][2] = sqrt(16/3) = 2.309` m, so a residual seen only by
//! the third single difference is floored above 13.57 * 2.309 = 31.3 m.
//! Implied per-link std reported for the U-B group (docs/formats.md:
//! `sqrt(mean diag R~ / 2)`): all three floored: `sqrt(1e10 * 8 / 2)` =
//! 2e5 m; only the third: `sqrt((8 + 8 + 2/3 + 2 + (16/3) 1e10) / 6)` =
//! 94281 m (the values `estimates.csv` shows in Exp. 2).

use dgcc_core::{Algorithm, Kinematic, Node, Params, SPEC_SITE_ENU, Site, UbRange, UpdateOutcome};

/// Exp. 2's stations BS0-BS3 (BS0 the reference).
const STATIONS: [[f64; 3]; 4] = [
    SPEC_SITE_ENU[0],
    SPEC_SITE_ENU[1],
    SPEC_SITE_ENU[2],
    SPEC_SITE_ENU[3],
];
/// A UAV where Exp. 2 loses MCC-EKF: east of the network, 4500 m up, at rest.
const TRUTH: [f64; 3] = [23_000.0, -2_000.0, 4_500.0];

type Node1 = Node<f64, 1, 6, 4, 3>;

fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

fn unit(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    let d = dist(a, b);
    [(a[0] - b[0]) / d, (a[1] - b[1]) / d, (a[2] - b[2]) / d]
}

/// Noise-free ranges from the truth; `fault` is added to station 3's range.
fn ranges(fault: f64) -> Vec<UbRange<f64>> {
    (0..4)
        .map(|b| {
            UbRange::new(
                b,
                dist(TRUTH, STATIONS[b]) + if b == 3 { fault } else { 0.0 },
            )
        })
        .collect()
}

fn node(algo: Algorithm, offset: [f64; 3], sigma_p0: f64) -> Node1 {
    let site = Site::new(&STATIONS, 0).unwrap();
    let start = [Kinematic {
        pos: [
            TRUTH[0] + offset[0],
            TRUTH[1] + offset[1],
            TRUTH[2] + offset[2],
        ],
        vel: [0.0; 3],
    }];
    let params = Params {
        sigma_p0,
        ..Params::default()
    };
    Node::new(0, algo, params, site, &start).unwrap()
}

fn error(n: &Node1) -> f64 {
    dist(n.estimate().state.pos, TRUTH)
}

/// Runs `epochs` epochs of predict + update (no fusion partner) and returns
/// the position error after each, and the last U-B sigma the update reported.
fn run(n: &mut Node1, epochs: u32, fault: f64) -> (Vec<f64>, f64) {
    let mut errs = Vec::new();
    let mut sigma = f64::NAN;
    for k in 0..epochs {
        n.predict(k, f64::from(k) * 0.1).unwrap();
        let rep = n.update(&[], &ranges(fault)).unwrap();
        assert_eq!(rep.outcome, UpdateOutcome::Updated, "epoch {k}");
        sigma = rep.ub.unwrap().sigma_m;
        n.fuse(&[]).unwrap();
        errs.push(error(n));
    }
    (errs, sigma)
}

fn close(got: f64, want: f64, rel: f64) -> bool {
    (got - want).abs() <= rel * want.abs()
}

#[test]
fn a_prior_500_m_off_is_never_corrected_even_when_p_covers_it() {
    // 500 m north: whitened residuals (-65, -42, 116), every one floored.
    let offset = [0.0, 500.0, 0.0];
    let e0 = 500.0;
    for sigma_p0 in [10.0, 1000.0] {
        let mut mcc = node(Algorithm::MccEkf, offset, sigma_p0);
        let (errs, sigma_ub) = run(&mut mcc, 100, 0.0);
        // Every single difference is floored: R~ = 1e10 R, sigma = 2 m / sqrt(1e-10).
        assert!(
            close(sigma_ub, 2.0e5, 1e-6),
            "sigma_p0 {sigma_p0}: {sigma_ub}"
        );
        // The update moves the state by less than a centimetre per epoch;
        // after 10 s the error is still the initial one.
        for (k, e) in errs.iter().enumerate() {
            assert!(
                (e - e0).abs() < 0.01 * (k + 1) as f64,
                "epoch {k}: {e} vs {e0}"
            );
        }
        // ... while the filter's own position std grows (from 17 m or 1.7 km):
        // P plays no part in the rejection.
        assert!(mcc.estimate().pos_std_m > sigma_p0 * 3f64.sqrt());

        // D-EKF on the same rows converges.
        let mut ekf = node(Algorithm::DEkf, offset, sigma_p0);
        let (errs, _) = run(&mut ekf, 100, 0.0);
        assert!(
            errs[99] < 0.05 * e0,
            "sigma_p0 {sigma_p0}: D-EKF error {}",
            errs[99]
        );
    }
}

/// The direction seen by the third single difference only: orthogonal to the
/// first two rows `u_ref - u_1`, `u_ref - u_2` (at the truth).
fn blind_direction() -> ([f64; 3], f64) {
    let ur = unit(TRUTH, STATIONS[0]);
    let h: Vec<[f64; 3]> = (1..4)
        .map(|b| {
            let u = unit(TRUTH, STATIONS[b]);
            [ur[0] - u[0], ur[1] - u[1], ur[2] - u[2]]
        })
        .collect();
    let c = [
        h[0][1] * h[1][2] - h[0][2] * h[1][1],
        h[0][2] * h[1][0] - h[0][0] * h[1][2],
        h[0][0] * h[1][1] - h[0][1] * h[1][0],
    ];
    let norm = dist(c, [0.0; 3]);
    let d = [c[0] / norm, c[1] / norm, c[2] / norm];
    // Residual of the third row per metre along d.
    let h3 = h[2][0] * d[0] + h[2][1] * d[1] + h[2][2] * d[2];
    (d, h3)
}

#[test]
fn the_one_row_that_sees_a_weakly_observed_error_is_rejected_like_a_fault() {
    let (d, h3) = blind_direction();
    // Scale so that the third single difference's residual is -60 m
    // (whitened 60 / 2.309 = 26, weight exp(-84) -> floor); the first two
    // see (to first order) nothing.
    let s = 60.0 / h3;
    let offset = [s * d[0], s * d[1], s * d[2]];
    let e0 = s.abs();

    let mut mcc = node(Algorithm::MccEkf, offset, 10.0);
    let (errs, sigma_ub) = run(&mut mcc, 50, 0.0);
    // Only the third component is floored.
    assert!(close(sigma_ub, 94_281.0, 1e-4), "{sigma_ub}");
    assert!(errs.iter().all(|&e| e > 0.99 * e0), "{errs:?} vs {e0}");

    let mut ekf = node(Algorithm::DEkf, offset, 10.0);
    let (errs_ekf, _) = run(&mut ekf, 50, 0.0);
    // (Its velocity takes up part of the correction, so the error then
    // overshoots; what matters is that the row is used.)
    let best = errs_ekf.iter().copied().fold(f64::INFINITY, f64::min);
    assert!(best < 0.05 * e0, "D-EKF {best} vs {e0}");

    // The same residual from a correct prior and a +60 m fault on station
    // 3's range: the kernel sees the same whitened residuals and rejects the
    // row in the same way, which is what it is for.
    let mut faulted = node(Algorithm::MccEkf, [0.0; 3], 10.0);
    let (errs_f, sigma_f) = run(&mut faulted, 50, 60.0);
    assert!(close(sigma_f, 94_281.0, 1e-4), "{sigma_f}");
    assert!(errs_f.iter().all(|&e| e < 0.5), "{errs_f:?}");
}

#[test]
fn a_small_prior_error_is_corrected_like_d_ekf() {
    // 5 m off: whitened residuals well inside the kernel, weights near 1.
    let offset = [3.0, -3.0, 2.5];
    let mut mcc = node(Algorithm::MccEkf, offset, 10.0);
    let mut ekf = node(Algorithm::DEkf, offset, 10.0);
    let (errs_m, sigma_ub) = run(&mut mcc, 50, 0.0);
    let (errs_e, _) = run(&mut ekf, 50, 0.0);
    assert!(sigma_ub < 2.1, "{sigma_ub}");
    assert!(
        errs_m[49] < 1.0 && errs_e[49] < 1.0,
        "{} {}",
        errs_m[49],
        errs_e[49]
    );
}
