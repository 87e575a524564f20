//! The height aid: the node's sequential height row and offset against a
//! dense joint update of the augmented state `[x; b]`, the noise each
//! algorithm gives the row, robustness, fusion and invariants.

mod common;

use common::{initial, observe, site, truth};
use dgcc_core::{
    Algorithm, FuseOutcome, HeightDrop, HeightObs, Kinematic, Node, Params, Site, UbRange,
    UpdateOutcome,
};
use dgcc_test_support::Rng;
use nalgebra::{SMatrix, SVector};

type M7 = SMatrix<f64, 7, 7>;
use proptest::prelude::*;

const STATIONS: [[f64; 3]; 2] = [[-1000.0, 0.0, 0.0], [0.0, -1000.0, 20.0]];

fn node(algo: Algorithm, params: Params<f64>) -> Node<f64, 1, 6, 2, 1> {
    let site = Site::<f64, 2>::new(&STATIONS, 0).unwrap();
    let start = [Kinematic {
        pos: [0.0, 0.0, 500.0],
        vel: [20.0, 5.0, 1.0],
    }];
    Node::new(0, algo, params, site, &start).unwrap()
}

/// The dense reference: augmented `[x (6); b]`, a joint update of the
/// single difference and the height row from the prior.
struct Dense {
    x: SVector<f64, 7>,
    p: M7,
}

impl Dense {
    fn new(params: &Params<f64>) -> Self {
        let mut x = SVector::<f64, 7>::zeros();
        x.as_mut_slice()[..6].copy_from_slice(&[0.0, 0.0, 500.0, 20.0, 5.0, 1.0]);
        let mut p = M7::zeros();
        for i in 0..3 {
            p[(i, i)] = params.sigma_p0.powi(2);
            p[(3 + i, 3 + i)] = params.sigma_v0.powi(2);
        }
        // The offset starts at its first observation (epoch 0 here).
        p[(6, 6)] = params.height.bias_std0_m.powi(2);
        Dense { x, p }
    }

    fn predict(&mut self, gap: f64, params: &Params<f64>) {
        let mut f = M7::identity();
        for i in 0..3 {
            f[(i, 3 + i)] = gap;
        }
        self.x = f * self.x;
        let mut q = M7::zeros();
        let scale = gap * params.rate_hz;
        for i in 0..3 {
            q[(i, i)] = params.sigma_qp.powi(2) * scale;
            q[(3 + i, 3 + i)] = params.sigma_qv.powi(2) * scale;
        }
        q[(6, 6)] = params.height.bias_rw.powi(2) * gap;
        self.p = f * self.p * f.transpose() + q;
    }

    /// Joint update with ranges `r` to the two stations (reference 0) and
    /// the height `z_h` of variance `r_h`.
    fn update(&mut self, r: [f64; 2], z_h: f64, r_h: f64, s0_ub: f64) {
        let pos = [self.x[0], self.x[1], self.x[2]];
        let rho = |s: [f64; 3]| {
            ((pos[0] - s[0]).powi(2) + (pos[1] - s[1]).powi(2) + (pos[2] - s[2]).powi(2)).sqrt()
        };
        let (r0, r1) = (rho(STATIONS[0]), rho(STATIONS[1]));
        let mut h = SMatrix::<f64, 2, 7>::zeros();
        for a in 0..3 {
            h[(0, a)] = (pos[a] - STATIONS[0][a]) / r0 - (pos[a] - STATIONS[1][a]) / r1;
        }
        h[(1, 2)] = 1.0;
        h[(1, 6)] = 1.0;
        let z = SVector::<f64, 2>::new((r[0] - r[1]) - (r0 - r1), z_h - (self.x[2] + self.x[6]));
        let mut rm = SMatrix::<f64, 2, 2>::zeros();
        rm[(0, 0)] = 2.0 * s0_ub;
        rm[(1, 1)] = r_h;
        let s = h * self.p * h.transpose() + rm;
        let k = self.p * h.transpose() * s.try_inverse().unwrap();
        self.x += k * z;
        let a = M7::identity() - k * h;
        self.p = a * self.p * a.transpose() + k * rm * k.transpose();
    }
}

impl Dense {
    /// Joint update with the single difference alone (an epoch without a
    /// height row): `b` is not observed but moves through `Cov(x, b)`.
    fn update_ranges(&mut self, r: [f64; 2], s0_ub: f64) {
        let pos = [self.x[0], self.x[1], self.x[2]];
        let rho = |s: [f64; 3]| {
            ((pos[0] - s[0]).powi(2) + (pos[1] - s[1]).powi(2) + (pos[2] - s[2]).powi(2)).sqrt()
        };
        let (r0, r1) = (rho(STATIONS[0]), rho(STATIONS[1]));
        let mut h = SMatrix::<f64, 1, 7>::zeros();
        for a in 0..3 {
            h[(0, a)] = (pos[a] - STATIONS[0][a]) / r0 - (pos[a] - STATIONS[1][a]) / r1;
        }
        let z = (r[0] - r[1]) - (r0 - r1);
        let rm = 2.0 * s0_ub;
        let s = (h * self.p * h.transpose())[(0, 0)] + rm;
        let k = self.p * h.transpose() / s;
        self.x += k * z;
        let a = M7::identity() - k * h;
        self.p = a * self.p * a.transpose() + k * k.transpose() * rm;
    }
}

fn ranges(k: usize) -> [f64; 2] {
    // A truth slightly off the start, so the innovations are not zero.
    let t = 0.1 * k as f64;
    let pos = [3.0 + 20.0 * t, -2.0 + 5.0 * t, 504.0 + t];
    let rho = |s: [f64; 3]| {
        ((pos[0] - s[0]).powi(2) + (pos[1] - s[1]).powi(2) + (pos[2] - s[2]).powi(2)).sqrt()
    };
    [rho(STATIONS[0]) + 0.3, rho(STATIONS[1]) - 0.2]
}

fn ub(r: [f64; 2]) -> [UbRange<f64>; 2] {
    [UbRange::new(0, r[0]), UbRange::new(1, r[1])]
}

fn assert_matches(n: &Node<f64, 1, 6, 2, 1>, d: &Dense, tol: f64, what: &str) {
    let (b, s) = n.height_offset().unwrap();
    let c = n.height_cross_covariance().unwrap();
    for i in 0..6 {
        assert!(
            (n.state()[i] - d.x[i]).abs() <= tol,
            "{what}: x[{i}] {} vs {}",
            n.state()[i],
            d.x[i]
        );
        assert!(
            (c[i] - d.p[(i, 6)]).abs() <= tol,
            "{what}: c[{i}] {} vs {}",
            c[i],
            d.p[(i, 6)]
        );
        for j in 0..6 {
            assert!(
                (n.covariance()[(i, j)] - d.p[(i, j)]).abs() <= tol,
                "{what}: P[{i},{j}] {} vs {}",
                n.covariance()[(i, j)],
                d.p[(i, j)]
            );
        }
    }
    assert!((b - d.x[6]).abs() <= tol, "{what}: b {b} vs {}", d.x[6]);
    assert!(
        (s - d.p[(6, 6)]).abs() <= tol,
        "{what}: s {s} vs {}",
        d.p[(6, 6)]
    );
}

/// Fixed-R (D-EKF): the sequential height row after the single difference,
/// with the offset beside the state, equals the joint update of the
/// augmented state, over prediction and three epochs.
#[test]
fn sequential_row_equals_the_joint_augmented_update() {
    let params = Params::default();
    let mut n = node(Algorithm::DEkf, params);
    let mut d = Dense::new(&params);
    let heights = [507.5, 508.1, 506.9];
    for k in 0..3 {
        if k > 0 {
            d.predict(0.1, &params);
        }
        n.predict(k as u32, 0.1 * k as f64).unwrap();
        let h = HeightObs {
            u_m: heights[k],
            std_m: 1.5,
        };
        let rep = n.update_with_height(&[], &ub(ranges(k)), Some(h)).unwrap();
        assert_eq!(rep.outcome, UpdateOutcome::Updated);
        let hr = rep.height.unwrap();
        assert_eq!(hr.dropped, None);
        assert_eq!(hr.sigma_m, 1.5);
        d.update(ranges(k), heights[k], 2.25, params.s0_ub());
        assert_matches(&n, &d, 1e-9, &format!("epoch {k}"));
        n.fuse(&[]).unwrap();
    }
}

/// The first height row on a prior with no ranges, by hand: P_uu = 100,
/// s = 25, R = 1: S = 126, the state moves by 100/126 of the innovation,
/// the offset by 25/126, and Cov(u, b) = -100 * 25 / 126.
#[test]
fn height_alone_by_hand() {
    let mut n = node(Algorithm::DEkf, Params::default());
    n.predict(0, 0.0).unwrap();
    let rep = n
        .update_with_height(
            &[],
            &[],
            Some(HeightObs {
                u_m: 512.6,
                std_m: 1.0,
            }),
        )
        .unwrap();
    assert_eq!(rep.outcome, UpdateOutcome::Updated);
    let nu = 12.6;
    assert!((rep.height.unwrap().innovation_m - nu).abs() < 1e-12);
    assert!((n.state()[2] - (500.0 + 100.0 / 126.0 * nu)).abs() < 1e-12);
    let (b, s) = n.height_offset().unwrap();
    assert!((b - 25.0 / 126.0 * nu).abs() < 1e-12);
    assert!((s - (25.0 - 625.0 / 126.0)).abs() < 1e-12);
    assert!((n.covariance()[(2, 2)] - (100.0 - 1e4 / 126.0)).abs() < 1e-12);
    assert!((n.height_cross_covariance().unwrap()[2] + 2500.0 / 126.0).abs() < 1e-12);
    // The horizontal and the velocity are untouched (no correlation yet).
    assert_eq!(n.state()[0], 0.0);
    assert_eq!(n.covariance()[(0, 0)], 100.0);
    // Without an offset model the same row is a plain scalar update.
    let mut p = Params::default();
    p.height.bias_std0_m = 0.0;
    p.height.bias_rw = 0.0;
    let mut m = node(Algorithm::DEkf, p);
    m.predict(0, 0.0).unwrap();
    m.update_with_height(
        &[],
        &[],
        Some(HeightObs {
            u_m: 512.6,
            std_m: 1.0,
        }),
    )
    .unwrap();
    assert!((m.state()[2] - (500.0 + 100.0 / 101.0 * nu)).abs() < 1e-12);
    assert_eq!(m.height_offset(), Some((0.0, 0.0)));
}

/// Bad height values are dropped and reported; an epoch with nothing else
/// is then a skip, as without the row.
#[test]
fn bad_heights_are_dropped() {
    for (u, std, why) in [
        (f64::NAN, 1.0, HeightDrop::NonFinite),
        (500.0, f64::INFINITY, HeightDrop::NonFinite),
        (500.0, 0.0, HeightDrop::Implausible),
        (500.0, -1.0, HeightDrop::Implausible),
        (2e6, 1.0, HeightDrop::Implausible),
    ] {
        let mut n = node(Algorithm::DgccAkf, Params::default());
        n.predict(0, 0.0).unwrap();
        let before = *n.covariance();
        let rep = n
            .update_with_height(&[], &[], Some(HeightObs { u_m: u, std_m: std }))
            .unwrap();
        assert_eq!(rep.height.unwrap().dropped, Some(why), "{u} {std}");
        assert!(matches!(rep.outcome, UpdateOutcome::Skipped(_)));
        assert_eq!(*n.covariance(), before);
        assert_eq!(n.height_offset(), None);
    }
}

/// Which R each algorithm gives the row: the a-priori variance for the
/// fixed, unified, VBAKF and MCC-EKF filters; the adaptive group for
/// DG-AKF and DGCC-AKF (its first step from the prior: s = (1 - a)(prior +
/// h) + a q, r = s - h, for DG-AKF); dgcc-robust an inlier's adaptive value.
#[test]
fn each_algorithm_gives_the_row_its_noise() {
    let obs = HeightObs {
        u_m: 503.0,
        std_m: 2.0,
    };
    let p = Params::default();
    for algo in Algorithm::ALL {
        let mut n = node(algo, p);
        n.predict(0, 0.0).unwrap();
        let rep = n.update_with_height(&[], &[], Some(obs)).unwrap();
        let hr = rep.height.unwrap();
        // h = P_uu + s = 100 + 25, q = 9.
        let (h, q) = (125.0, 9.0);
        let adaptive = ((1.0 - p.alpha) * (4.0 + h) + p.alpha * q - h).max(p.eta * 4.0);
        let want = match algo {
            Algorithm::DgAkf | Algorithm::DgccAkf => adaptive.sqrt(),
            _ => 2.0,
        };
        assert!(
            (hr.sigma_m - want).abs() < 1e-12,
            "{algo:?}: {} vs {want}",
            hr.sigma_m
        );
    }
    let mut n = node(Algorithm::DgccRobust, p);
    n.predict(0, 0.0).unwrap();
    let hr = n
        .update_with_height(&[], &[], Some(obs))
        .unwrap()
        .height
        .unwrap();
    assert_eq!(hr.weight, 1.0);
    let (h, q) = (125.0, 9.0);
    let want = ((1.0 - p.alpha) * (4.0 + h) + p.alpha * q - h).max(p.eta * 4.0);
    assert!((hr.sigma_m - want.sqrt()).abs() < 1e-12);
}

/// dgcc-robust: a 60 m spike (5.4 sigma of the innovation) gets the
/// IGG-III floor weight 1e-4, so R = 1e4 and the state moves by 100 * 60 /
/// (125 + 1e4) = 0.593 m; D-EKF takes 100/126 of it.
#[test]
fn robust_height_rejects_a_spike() {
    let p = Params::default();
    let mut r = node(Algorithm::DgccRobust, p);
    let mut e = node(Algorithm::DEkf, p);
    for n in [&mut r, &mut e] {
        n.predict(0, 0.0).unwrap();
        n.update_with_height(
            &[],
            &[],
            Some(HeightObs {
                u_m: 560.0,
                std_m: 1.0,
            }),
        )
        .unwrap();
    }
    let (rx, ex) = (r.state()[2] - 500.0, e.state()[2] - 500.0);
    assert!((rx - 6000.0 / 10125.0).abs() < 1e-9, "robust moved {rx}");
    assert!((ex - 6000.0 / 126.0).abs() < 1e-9, "D-EKF moved {ex}");
}

/// A swarm with a biased barometer on every UAV: the offset is learnt
/// (within 3 of its own sigma) and the vertical error is smaller than
/// without the aid, for DGCC-AKF and dgcc-robust; P stays SPD.
#[test]
fn the_offset_is_learnt_in_a_swarm() {
    for algo in [Algorithm::DgccAkf, Algorithm::DgccRobust, Algorithm::DEkf] {
        let bias = [4.0, -3.0, 2.5];
        let (with, offsets) = vertical_error(algo, Some(bias), 600, 7);
        let (without, _) = vertical_error(algo, None, 600, 7);
        for u in 0..3 {
            let (b, s) = offsets[u];
            assert!(
                (b - bias[u]).abs() < 3.0 * s.sqrt() + 0.2,
                "{algo:?} uav {u}: {b} +- {}",
                s.sqrt()
            );
        }
        assert!(
            with < 0.7 * without,
            "{algo:?}: vertical {with} with vs {without} without"
        );
    }
}

/// Mean |vertical error| over epochs >= 100 of a 3-UAV run, and each
/// node's final offset.
fn vertical_error(
    algo: Algorithm,
    bias: Option<[f64; 3]>,
    epochs: u32,
    seed: u64,
) -> (f64, [(f64, f64); 3]) {
    type N3 = dgcc_core::node!(f64, 3, 6);
    let init = initial::<f64>();
    let mut nodes: Vec<N3> = (0..3)
        .map(|u| Node::new(u, algo, Params::default(), site(), &init).unwrap())
        .collect();
    let mut rng = Rng::new(seed);
    let mut sum = 0.0;
    let mut count = 0.0;
    for k in 0..epochs {
        let t = 0.1 * k as f64;
        let obs = observe(k, &mut rng, 2.0, 1.5, false);
        let mut msgs = Vec::new();
        for (u, n) in nodes.iter_mut().enumerate() {
            n.predict(k, t).unwrap();
            let h = bias.map(|b| HeightObs {
                u_m: truth(u, t).pos[2] + b[u] + rng.normal(),
                std_m: 1.0,
            });
            n.update_with_height(&obs.uu[u], &obs.ub[u], h).unwrap();
            msgs.push(n.message().unwrap());
        }
        for (u, n) in nodes.iter_mut().enumerate() {
            let rep = n.fuse(&msgs).unwrap();
            assert_eq!(rep.outcome, FuseOutcome::Fused);
            assert!(nalgebra::Cholesky::new(*n.covariance()).is_some());
            if k >= 100 {
                sum += (n.state()[3 * u + 2] - truth(u, t).pos[2]).abs();
                count += 1.0;
            }
        }
    }
    let off = |u: usize| nodes[u].height_offset().unwrap_or((0.0, 0.0));
    (sum / count, [off(0), off(1), off(2)])
}

/// The augmented covariance `[[P, c], [c^T, s]]` is positive semi-definite
/// whatever the neighbours send: fusion keeps only the own term's share.
fn augmented_psd(n: &dgcc_core::node!(f64, 3, 6)) -> bool {
    let (_, s) = n.height_offset().unwrap();
    let c = n.height_cross_covariance().unwrap();
    let p: SMatrix<f64, 18, 18> = *n.covariance();
    let Some(ch) = nalgebra::Cholesky::new(p) else {
        return false;
    };
    let d = ch.solve(c);
    s - c.dot(&d) >= -1e-9 * s.max(1.0)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    /// Random noise, heights, biases and losses: every node's P stays SPD,
    /// the augmented covariance PSD and every value finite.
    #[test]
    fn covariances_stay_valid(seed in 0u64..1_000_000, loss in 0.0f64..0.9, bias in -20.0f64..20.0, std in 0.1f64..10.0, spike in 0.0f64..200.0, algo_i in 0usize..9) {
        let algo = [Algorithm::DEkf, Algorithm::DAkf, Algorithm::DccAkf, Algorithm::DgAkf, Algorithm::DgccAkf, Algorithm::Vbakf, Algorithm::MccEkf, Algorithm::DgccRobust, Algorithm::DgccRobust][algo_i];
        type N3 = dgcc_core::node!(f64, 3, 6);
        let init = initial::<f64>();
        let mut nodes: Vec<N3> = (0..3).map(|u| Node::new(u, algo, Params::default(), site(), &init).unwrap()).collect();
        let mut rng = Rng::new(seed);
        for k in 0..60u32 {
            let t = 0.1 * f64::from(k);
            let obs = observe(k, &mut rng, 2.0, 1.5, k % 7 == 3);
            let mut msgs = Vec::new();
            for (u, n) in nodes.iter_mut().enumerate() {
                n.predict(k, t).unwrap();
                let keep = |r: &mut Rng| r.uniform() >= loss;
                let ubs: Vec<_> = obs.ub[u].iter().copied().filter(|_| keep(&mut rng)).collect();
                let uus: Vec<_> = obs.uu[u].iter().copied().filter(|_| keep(&mut rng)).collect();
                let h = keep(&mut rng).then(|| HeightObs {
                    u_m: truth(u, t).pos[2] + bias + std * rng.normal() + if k % 11 == 5 { spike } else { 0.0 },
                    std_m: std,
                });
                n.update_with_height(&uus, &ubs, h).unwrap();
                if let Some(m) = n.message() { msgs.push(m); }
            }
            for n in nodes.iter_mut() {
                n.fuse(&msgs).unwrap();
                prop_assert!(nalgebra::Cholesky::new(*n.covariance()).is_some());
                prop_assert!(n.state().iter().all(|v| v.is_finite()));
                if n.height_offset().is_some() {
                    prop_assert!(augmented_psd(n));
                }
            }
        }
    }
}

/// f32 and f64 agree on a height-aided run (the target runs f32).
#[test]
fn f32_tracks_f64_with_the_height_aid() {
    let bias = [4.0, -3.0, 2.5];
    let (v64, o64) = vertical_error(Algorithm::DgccAkf, Some(bias), 300, 3);
    let (v32, o32) = vertical_error_f32(Algorithm::DgccAkf, bias, 300, 3);
    assert!((v64 - v32).abs() < 0.05, "{v64} vs {v32}");
    for u in 0..3 {
        assert!(
            (o64[u].0 - o32[u].0).abs() < 0.05,
            "uav {u}: {} vs {}",
            o64[u].0,
            o32[u].0
        );
    }
}

fn vertical_error_f32(
    algo: Algorithm,
    bias: [f64; 3],
    epochs: u32,
    seed: u64,
) -> (f64, [(f64, f64); 3]) {
    type N3 = dgcc_core::node!(f32, 3, 6);
    let init = initial::<f32>();
    let mut nodes: Vec<N3> = (0..3)
        .map(|u| Node::new(u, algo, Params::<f64>::default().cast(), site(), &init).unwrap())
        .collect();
    let mut rng = Rng::new(seed);
    let (mut sum, mut count) = (0.0, 0.0);
    for k in 0..epochs {
        let t = 0.1 * k as f64;
        let obs = observe(k, &mut rng, 2.0, 1.5, false);
        let mut msgs = Vec::new();
        for (u, n) in nodes.iter_mut().enumerate() {
            n.predict(k, t as f32).unwrap();
            let h = HeightObs {
                u_m: (truth(u, t).pos[2] + bias[u] + rng.normal()) as f32,
                std_m: 1.0f32,
            };
            n.update_with_height(
                &common::cast_uu(&obs.uu[u]),
                &common::cast_ub(&obs.ub[u]),
                Some(h),
            )
            .unwrap();
            msgs.push(n.message().unwrap());
        }
        for (u, n) in nodes.iter_mut().enumerate() {
            n.fuse(&msgs).unwrap();
            if k >= 100 {
                sum += (f64::from(n.state()[3 * u + 2]) - truth(u, t).pos[2]).abs();
                count += 1.0;
            }
        }
    }
    let off = |u: usize| {
        let (b, s) = nodes[u].height_offset().unwrap();
        (f64::from(b), f64::from(s))
    };
    (sum / count, [off(0), off(1), off(2)])
}

/// `s - c^T P^-1 c` of a 3-UAV node (the augmented covariance's Schur
/// complement; `None` before the offset starts).
fn schur(n: &dgcc_core::node!(f64, 3, 6)) -> Option<f64> {
    let (_, s) = n.height_offset()?;
    let c = n.height_cross_covariance()?;
    let ch = nalgebra::Cholesky::new(*n.covariance())?;
    Some(s - c.dot(&ch.solve(c)))
}

/// The regression of `covariances_stay_valid` (seed 738353, loss 0.87,
/// D-AKF): an epoch with ranges but no height row used to leave `c` at its
/// prior while P shrank (UAV 1 at epoch 1: the Schur complement went from
/// +15.0 after the prediction to -112 after the update). Every step of
/// the run now keeps it non-negative.
#[test]
fn a_range_update_without_a_height_row_moves_the_offset() {
    let (seed, loss, std) = (738_353u64, 0.872_217_029_278_109_4, 0.1);
    type N3 = dgcc_core::node!(f64, 3, 6);
    let init = initial::<f64>();
    let mut nodes: Vec<N3> = (0..3)
        .map(|u| Node::new(u, Algorithm::DAkf, Params::default(), site(), &init).unwrap())
        .collect();
    let mut rng = Rng::new(seed);
    let ok = |v: Option<f64>, s: f64| v.is_none_or(|v| v >= -1e-9 * s.max(1.0));
    let (mut without_height, mut checked) = (0, 0);
    for k in 0..60u32 {
        let t = 0.1 * f64::from(k);
        let obs = observe(k, &mut rng, 2.0, 1.5, k % 7 == 3);
        let mut msgs = Vec::new();
        for (u, n) in nodes.iter_mut().enumerate() {
            n.predict(k, t).unwrap();
            let keep = |r: &mut Rng| r.uniform() >= loss;
            let ubs: Vec<_> = obs.ub[u]
                .iter()
                .copied()
                .filter(|_| keep(&mut rng))
                .collect();
            let uus: Vec<_> = obs.uu[u]
                .iter()
                .copied()
                .filter(|_| keep(&mut rng))
                .collect();
            let h = keep(&mut rng).then(|| HeightObs {
                u_m: truth(u, t).pos[2] + std * rng.normal(),
                std_m: std,
            });
            let rep = n.update_with_height(&uus, &ubs, h).unwrap();
            let s = n.height_offset().map_or(1.0, |(_, s)| s);
            assert!(ok(schur(n), s), "epoch {k} uav {u}: update {:?}", schur(n));
            if h.is_none() && rep.outcome == UpdateOutcome::Updated && n.height_offset().is_some() {
                without_height += 1;
            }
            checked += 1;
            if let Some(m) = n.message() {
                msgs.push(m);
            }
        }
        for (u, n) in nodes.iter_mut().enumerate() {
            n.fuse(&msgs).unwrap();
            let s = n.height_offset().map_or(1.0, |(_, s)| s);
            assert!(ok(schur(n), s), "epoch {k} uav {u}: fusion {:?}", schur(n));
        }
    }
    assert!(without_height > 10, "{without_height} of {checked}");
}

/// An epoch with the single difference and no height row, between two
/// with both, against the dense joint update of `[x; b]`: the range row
/// moves `b`, `s` and `c` through the cross-covariance.
#[test]
fn range_rows_without_height_equal_the_joint_augmented_update() {
    let params = Params::default();
    for algo in [Algorithm::DEkf, Algorithm::DAkf] {
        let mut n = node(algo, params);
        let mut d = Dense::new(&params);
        let heights = [Some(507.5), None, Some(506.9), None];
        for (k, h) in heights.iter().enumerate() {
            if k > 0 {
                d.predict(0.1, &params);
            }
            n.predict(k as u32, 0.1 * k as f64).unwrap();
            let obs = h.map(|u_m| HeightObs { u_m, std_m: 1.5 });
            let rep = n.update_with_height(&[], &ub(ranges(k)), obs).unwrap();
            assert_eq!(rep.outcome, UpdateOutcome::Updated);
            match h {
                Some(z) => d.update(ranges(k), *z, 2.25, params.s0_ub()),
                None => d.update_ranges(ranges(k), params.s0_ub()),
            }
            if algo == Algorithm::DEkf {
                assert_matches(&n, &d, 1e-9, &format!("epoch {k}"));
            }
            let (_, s) = n.height_offset().unwrap();
            let c = n.height_cross_covariance().unwrap();
            let p6: SMatrix<f64, 6, 6> = *n.covariance();
            let ch = nalgebra::Cholesky::new(p6).unwrap();
            assert!(s - c.dot(&ch.solve(c)) >= -1e-9, "{algo:?} epoch {k}");
            n.fuse(&[]).unwrap();
        }
    }
}
