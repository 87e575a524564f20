//! The local-state mode (docs/algorithm.md "Local-state mode"): a hand
//! case of covariance intersection in the update, the consistency bound
//! against the optimal joint update under random cross-correlation, a
//! dense reference, hostile input, f32 against f64, and membership
//! (timeout, rejoin, a full table).

mod common;
use common::{Rng, cast_ub, cast_uu, observe, site, truth};
use dgcc_core::local::{CiRow, Weights, ci_update, split_ci_update};
use dgcc_core::{
    Algorithm, ConfigError, CoopOutcome, CoopSkip, Error, Kinematic, LocalMessage, LocalNode,
    Params, Real, UbRange, UuRange, local_node,
};
use nalgebra::{SMatrix, SVector};

/// The consistency test's joint: up to 4 neighbours (6 + 24 states), padded.
type J = SMatrix<f64, 30, 30>;
use proptest::prelude::*;

type Local<T> = local_node!(T, 4, 6);

fn start<T: Real>(u: usize, off: f64) -> Kinematic<T> {
    let k = truth(u, 0.0);
    Kinematic {
        pos: core::array::from_fn(|a| T::lit(k.pos[a] + off)),
        vel: core::array::from_fn(|a| T::lit(k.vel[a])),
    }
}

fn node<T: Real>(u: usize, algo: Algorithm) -> Local<T> {
    LocalNode::new(u as u8, algo, Params::default(), site(), start(u, 3.0)).unwrap()
}

fn spd(p: &SMatrix<f64, 6, 6>) -> bool {
    p.iter().all(|v| v.is_finite()) && nalgebra::Cholesky::new(*p).is_some()
}

/// A hand case in one dimension: own prior `P0 = diag(100 I, 25 I)` at the
/// first epoch (no U-B update), a neighbour 100 m east with position
/// variance 1 m^2, a range of 101 m, `s0_uu = 2.25`. With the own weight
/// `w` (the search's), the neighbour's is `1 - w` and by hand:
/// `S = 100 / w + 2.25 + 1 / (1 - w)`, `K = (100 / w) / S`, east moves by
/// `g K z = -K` (g = -1, z = 1), east variance `(100 / w)(1 - K)`, the
/// other axes `100 / w` and `25 / w` (no update, only the CI inflation).
#[test]
fn hand_derived_ci_update() {
    let p = Params::<f64>::default();
    let own = Kinematic {
        pos: [0.0, 0.0, 1000.0],
        vel: [0.0; 3],
    };
    let mut n: Local<f64> = LocalNode::new(0, Algorithm::DEkf, p, site(), own).unwrap();
    n.predict(0, 0.0).unwrap();
    n.update(&[]).unwrap();
    let mut pj = SMatrix::<f64, 6, 6>::identity() * 1.0;
    for i in 3..6 {
        pj[(i, i)] = 4.0;
    }
    let xj = SVector::<f64, 6>::from_column_slice(&[100.0, 0.0, 1000.0, 0.0, 0.0, 0.0]);
    let msg = LocalMessage::from_posterior(1, 0, &xj, &pj).unwrap();
    let rep = n.cooperate(&[UuRange::new(1, 101.0)], &[msg]).unwrap();
    assert_eq!(rep.outcome, CoopOutcome::Updated);
    assert_eq!(rep.rows, 1);
    let w = rep.w_own;
    assert!((rep.weights[0].1 - (1.0 - w)).abs() < 1e-15);
    let s = 100.0 / w + 2.25 + 1.0 / (1.0 - w);
    let k = (100.0 / w) / s;
    let x = n.state();
    let c = n.covariance();
    assert!((x[0] - (-k)).abs() < 1e-12, "{} vs {}", x[0], -k);
    assert!((x[1]).abs() < 1e-12 && (x[2] - 1000.0).abs() < 1e-12);
    assert!((c[(0, 0)] - (100.0 / w) * (1.0 - k)).abs() < 1e-9);
    assert!((c[(1, 1)] - 100.0 / w).abs() < 1e-9);
    assert!((c[(3, 3)] - 25.0 / w).abs() < 1e-9);
    // The search's w minimises the position trace
    // f(w) = (100/w)(1 - K(w)) + 200 / w (checked on a grid).
    let f = |w: f64| {
        let s = 100.0 / w + 2.25 + 1.0 / (1.0 - w);
        (100.0 / w) * (1.0 - (100.0 / w) / s) + 200.0 / w
    };
    let best = (1..1000)
        .map(|i| f(i as f64 / 1000.0))
        .fold(f64::INFINITY, f64::min);
    assert!(f(w) <= best + 1e-6, "f({w}) = {} > {best}", f(w));
    // And it is informative: below the prior's 300.
    assert!(f(w) < 300.0);
    // The same neighbour as uncertain as the own UAV gives nothing: CI
    // keeps the prior (the conservatism of CI).
    let mut n2: Local<f64> = LocalNode::new(0, Algorithm::DEkf, p, site::<f64>(), own).unwrap();
    n2.predict(0, 0.0).unwrap();
    n2.update(&[]).unwrap();
    let pj2 = SMatrix::<f64, 6, 6>::identity() * 100.0;
    let msg2 = LocalMessage::from_posterior(1, 0, &xj, &pj2).unwrap();
    let rep2 = n2.cooperate(&[UuRange::new(1, 101.0)], &[msg2]).unwrap();
    assert_eq!(rep2.outcome, CoopOutcome::Skipped(CoopSkip::NotInformative));
}

/// A random SPD matrix in the leading `n x n` block (identity beyond).
fn random_spd(rng: &mut Rng, n: usize, scale: f64) -> J {
    let a = J::from_fn(|i, j| if i < n && j < n { rng.normal() } else { 0.0 });
    let mut p = a * a.transpose() * (scale / n as f64);
    for i in 0..30 {
        p[(i, i)] += if i < n { 0.05 * scale } else { 1.0 };
    }
    p
}

fn unit(rng: &mut Rng) -> [f64; 3] {
    let v = [rng.normal(), rng.normal(), rng.normal()];
    let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    [v[0] / n, v[1] / n, v[2] / n]
}

/// Joint priors of the own 6-state and `n` neighbours' 6-states with
/// random cross-correlation; the optimal joint update with the range rows
/// `g^T (p_i - p_j)`; its own marginal must be dominated by CI's posterior
/// (min eigenvalue of the difference >= -eps), for the searched weights
/// and for fixed ones.
#[test]
fn ci_posterior_dominates_the_optimal_joint_update() {
    let mut rng = Rng::new(7);
    let mut worst: f64 = f64::INFINITY;
    let mut checked = 0;
    for case in 0..300 {
        let n = 1 + case % 4;
        let dim = 6 * (n + 1);
        let sc = 1.0 + 50.0 * rng.uniform();
        let sigma = random_spd(&mut rng, dim, sc);
        let var: Vec<f64> = (0..n).map(|_| 0.1 + 3.0 * rng.uniform()).collect();
        let gs: Vec<[f64; 3]> = (0..n).map(|_| unit(&mut rng)).collect();
        // Joint H: row j has g in the own position and -g in neighbour j's.
        let _ = dim;
        let mut h = SMatrix::<f64, 4, 30>::zeros();
        let mut r = SMatrix::<f64, 4, 4>::identity();
        for j in 0..n {
            for k in 0..3 {
                h[(j, k)] = gs[j][k];
                h[(j, 6 * (j + 1) + k)] = -gs[j][k];
            }
            r[(j, j)] = var[j];
        }
        let s = h * sigma * h.transpose() + r;
        let k = sigma * h.transpose() * s.try_inverse().unwrap();
        let post = sigma - k * h * sigma;
        let p_true = post.fixed_view::<6, 6>(0, 0).into_owned();
        let p_own = SMatrix::<f64, 6, 6>::from_fn(|a, b| sigma[(a, b)]);
        let rows: Vec<CiRow<f64>> = (0..n)
            .map(|j| {
                let o = 6 * (j + 1);
                let mut a = 0.0;
                for x in 0..3 {
                    for y in 0..3 {
                        a += gs[j][x] * sigma[(o + x, o + y)] * gs[j][y];
                    }
                }
                CiRow {
                    g: gs[j],
                    z: rng.normal(),
                    var: var[j],
                    a,
                }
            })
            .collect();
        let x0 = SVector::<f64, 6>::zeros();
        for w in [
            Weights::Search(24),
            Weights::Own(0.5),
            Weights::Own(0.1),
            Weights::Own(0.9),
        ] {
            let Ok(ci) = ci_update::<f64, 4>(&x0, &p_own, &rows, w) else {
                // Not informative: the prior itself, which dominates too.
                continue;
            };
            let d = ci.p - p_true;
            let d = (d + d.transpose()) * 0.5;
            let eig = d.symmetric_eigenvalues().min();
            let scale = p_true.trace();
            worst = worst.min(eig / scale);
            checked += 1;
            assert!(eig >= -1e-9 * scale, "case {case} {w:?}: min eig {eig:e}");
        }
    }
    eprintln!("{checked} checked; worst relative min eigenvalue of P_ci - P_true: {worst:e}");
    assert!(checked >= 600, "{checked}");
}

/// Split CI's bound: joint prior = a randomly cross-correlated dependent
/// part + block-diagonal independent parts (uncorrelated across UAVs, as
/// split CI assumes); the split posterior dominates the optimal one.
#[test]
fn split_ci_posterior_dominates_the_optimal_joint_update() {
    let mut rng = Rng::new(17);
    let mut checked = 0;
    for case in 0..300 {
        let n = 1 + case % 4;
        let dim = 6 * (n + 1);
        let sc = 1.0 + 20.0 * rng.uniform();
        let mut dep = random_spd(&mut rng, dim, sc);
        if case % 5 == 0 {
            dep *= 1e-9; // nearly nothing exchanged yet
        }
        for i in dim..30 {
            dep[(i, i)] = 1.0;
        }
        let mut ind = J::zeros();
        for b in 0..=n {
            let bs = 1.0 + 10.0 * rng.uniform();
            let blk = random_spd(&mut rng, 6, bs);
            for i in 0..6 {
                for j in 0..6 {
                    ind[(6 * b + i, 6 * b + j)] = blk[(i, j)];
                }
            }
        }
        let sigma = dep + ind;
        let var: Vec<f64> = (0..n).map(|_| 0.1 + 3.0 * rng.uniform()).collect();
        let gs: Vec<[f64; 3]> = (0..n).map(|_| unit(&mut rng)).collect();
        let mut h = SMatrix::<f64, 4, 30>::zeros();
        let mut r = SMatrix::<f64, 4, 4>::identity();
        for j in 0..n {
            for k in 0..3 {
                h[(j, k)] = gs[j][k];
                h[(j, 6 * (j + 1) + k)] = -gs[j][k];
            }
            r[(j, j)] = var[j];
        }
        let s = h * sigma * h.transpose() + r;
        let k = sigma * h.transpose() * s.try_inverse().unwrap();
        let p_true = (sigma - k * h * sigma)
            .fixed_view::<6, 6>(0, 0)
            .into_owned();
        let q = |m: &J, o: usize, g: &[f64; 3]| {
            let mut a = 0.0;
            for x in 0..3 {
                for y in 0..3 {
                    a += g[x] * m[(o + x, o + y)] * g[y];
                }
            }
            a
        };
        let rows: Vec<CiRow<f64>> = (0..n)
            .map(|j| CiRow {
                g: gs[j],
                z: rng.normal(),
                var: var[j],
                a: q(&dep, 6 * (j + 1), &gs[j]),
            })
            .collect();
        let a_ind: Vec<f64> = (0..n).map(|j| q(&ind, 6 * (j + 1), &gs[j])).collect();
        let p_dep = SMatrix::<f64, 6, 6>::from_fn(|a, b| dep[(a, b)]);
        let p_ind = SMatrix::<f64, 6, 6>::from_fn(|a, b| ind[(a, b)]);
        let x0 = SVector::<f64, 6>::zeros();
        for w in [Weights::Search(24), Weights::Own(0.3), Weights::Own(0.8)] {
            let Ok(post) = split_ci_update::<f64, 4>(&x0, &p_dep, &p_ind, &rows, &a_ind, w) else {
                continue;
            };
            let d = post.p - p_true;
            let d = (d + d.transpose()) * 0.5;
            let eig = d.symmetric_eigenvalues().min();
            assert!(eig >= -1e-9 * p_true.trace(), "case {case} {w:?}: {eig:e}");
            // The independent part stays within the whole.
            let rest = post.p - post.p_ind;
            let rest = (rest + rest.transpose()) * 0.5;
            assert!(rest.symmetric_eigenvalues().min() >= -1e-9 * post.p.trace());
            checked += 1;
        }
    }
    assert!(checked >= 600, "{checked}");
}

/// The node's U-U step against a dense reference written here: the joint
/// `[x_i (6); p_1 (3); ...; p_n (3)]` with prior `blkdiag(P_i / w_0,
/// P_j,pos / w_j)` (the weights the node reports), the range rows
/// linearised at the estimates, one Kalman update, the own marginal.
#[test]
fn node_matches_a_dense_joint_reference() {
    let mut rng = Rng::new(11);
    let p = Params::<f64>::default();
    let mut compared = 0;
    for case in 0..50 {
        let n_nb = 1 + case % 3;
        let own = start::<f64>(0, 0.0);
        let mut n: Local<f64> = LocalNode::new(0, Algorithm::DEkf, p, site(), own).unwrap();
        n.predict(0, 0.0).unwrap();
        let ub: Vec<UbRange<f64>> = common::SITE
            .iter()
            .enumerate()
            .map(|(b, s)| {
                UbRange::new(
                    b,
                    dgcc_test_support::dist(truth(0, 0.0).pos, *s) + 2.0 * rng.normal(),
                )
            })
            .collect();
        n.update(&ub).unwrap();
        let x_i = *n.state();
        let p_i = *n.covariance();
        let mut msgs = Vec::new();
        let mut uu = Vec::new();
        let mut nb_pos = Vec::new();
        let mut nb_cov = Vec::new();
        for j in 1..=n_nb {
            let tj = truth(j, 0.0);
            let xj = SVector::<f64, 6>::from_fn(|a, _| {
                if a < 3 {
                    tj.pos[a] + 3.0 * rng.normal()
                } else {
                    tj.vel[a - 3]
                }
            });
            let pj = SMatrix::<f64, 6, 6>::from_fn(|a, b| {
                let pj = random_spd(&mut Rng::new(100 + case as u64 * 10 + j as u64), 6, 0.3);
                pj[(a, b)]
            });
            msgs.push(LocalMessage::from_posterior(j as u8, 0, &xj, &pj).unwrap());
            let pinv = msgs.last().unwrap().info.try_inverse().unwrap();
            nb_pos.push([xj[0], xj[1], xj[2]]);
            nb_cov.push(pinv.fixed_view::<3, 3>(0, 0).into_owned());
            uu.push(UuRange::new(
                j,
                dgcc_test_support::dist(truth(0, 0.0).pos, tj.pos) + 1.5 * rng.normal(),
            ));
        }
        let rep = n.cooperate(&uu, &msgs).unwrap();
        if rep.outcome != CoopOutcome::Updated {
            continue;
        }
        let w0 = rep.w_own;
        compared += 1;
        // The joint, padded to 3 neighbours (unobserved unit blocks beyond).
        let mut prior = SMatrix::<f64, 15, 15>::identity();
        let mut h = SMatrix::<f64, 3, 15>::zeros();
        let mut z = SVector::<f64, 3>::zeros();
        for a in 0..6 {
            for b in 0..6 {
                prior[(a, b)] = p_i[(a, b)] / w0;
            }
        }
        for j in 0..n_nb {
            let (id, wj) = rep.weights[j];
            assert_eq!(id as usize, j + 1);
            let o = 6 + 3 * j;
            for a in 0..3 {
                for b in 0..3 {
                    prior[(o + a, o + b)] = nb_cov[j][(a, b)] / wj;
                }
            }
            let d: Vec<f64> = (0..3).map(|a| x_i[a] - nb_pos[j][a]).collect();
            let rho = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
            for a in 0..3 {
                h[(j, a)] = d[a] / rho;
                h[(j, o + a)] = -d[a] / rho;
            }
            z[j] = uu[j].range_m - rho;
        }
        let r = SMatrix::<f64, 3, 3>::identity() * p.s0_uu();
        let s = h * prior * h.transpose() + r;
        let k = prior * h.transpose() * s.try_inverse().unwrap();
        let dx = k * z;
        let post = prior - k * h * prior;
        let (x, c) = (n.state(), n.covariance());
        for a in 0..6 {
            assert!(
                (x[a] - (x_i[a] + dx[a])).abs() < 1e-9 * (1.0 + x[a].abs()),
                "case {case} x[{a}]"
            );
            for b in 0..6 {
                let e = (c[(a, b)] - post[(a, b)]).abs();
                assert!(
                    e < 1e-9 * (1.0 + post[(a, a)].abs()),
                    "case {case} P[{a},{b}]: {e:e}"
                );
            }
        }
    }
    eprintln!("{compared} of 50 compared");
    assert!(compared >= 25, "{compared}");
}

#[test]
fn algorithms_without_a_local_form_are_refused() {
    for algo in Algorithm::EXTENDED {
        let r: Result<Local<f64>, Error> =
            LocalNode::new(0, algo, Params::default(), site(), start(0, 0.0));
        let ok = matches!(
            algo,
            Algorithm::DEkf | Algorithm::DgAkf | Algorithm::DgccAkf | Algorithm::DgccRobust
        );
        match r {
            Ok(_) => assert!(ok, "{}", algo.name()),
            Err(e) => {
                assert!(!ok);
                assert_eq!(e, Error::Config(ConfigError::NotInLocalMode));
            }
        }
    }
}

/// One synchronous round of a three-UAV swarm in local mode; `heard(k, j)`
/// says whether UAV j's message of epoch k reaches the others.
fn run_local<T: Real>(
    algo: Algorithm,
    epochs: u32,
    seed: u64,
    heard: impl Fn(u32, usize) -> bool,
    each: impl FnMut(u32, usize, &dgcc_core::CoopReport<T, 4>),
) -> Vec<[[f64; 3]; 3]> {
    run_local_with(algo, Params::default(), epochs, seed, heard, each).0
}

/// [`run_local`] with parameters (split CI sends the independent parts
/// too); also the NEES of every UAV-epoch.
fn run_local_with<T: Real>(
    algo: Algorithm,
    params: Params<T>,
    epochs: u32,
    seed: u64,
    heard: impl Fn(u32, usize) -> bool,
    mut each: impl FnMut(u32, usize, &dgcc_core::CoopReport<T, 4>),
) -> (Vec<[[f64; 3]; 3]>, Vec<f64>) {
    let mut rng = Rng::new(seed);
    let mut nodes: Vec<Local<T>> = (0..3)
        .map(|u| LocalNode::new(u as u8, algo, params, site(), start(u, 3.0)).unwrap())
        .collect();
    let mut out = Vec::new();
    let mut nees = Vec::new();
    for k in 0..epochs {
        let obs = observe(k, &mut rng, 2.0, 1.5, false);
        let t = T::lit(k as f64 * 0.1);
        let mut msgs = Vec::new();
        let mut ind = Vec::new();
        for (u, n) in nodes.iter_mut().enumerate() {
            n.predict(k, t).unwrap();
            n.update(&cast_ub::<T>(&obs.ub[u])).unwrap();
            if heard(k, u) {
                msgs.extend(n.message());
                ind.extend(n.independent_message());
            }
        }
        let mut row = [[0.0; 3]; 3];
        for (u, n) in nodes.iter_mut().enumerate() {
            let rep = n
                .cooperate_split(&cast_uu::<T>(&obs.uu[u]), &msgs, &ind)
                .unwrap();
            each(k, u, &rep);
            let e = n.estimate();
            row[u] = core::array::from_fn(|a| e.state.pos[a].to_f64());
            let tr = truth(u, k as f64 * 0.1).pos;
            let d = SVector::<f64, 3>::from_fn(|a, _| row[u][a] - tr[a]);
            let c = n.covariance();
            let c3 = SMatrix::<f64, 3, 3>::from_fn(|a, b| c[(a, b)].to_f64());
            nees.push((d.transpose() * c3.try_inverse().unwrap() * d)[0]);
        }
        out.push(row);
    }
    (out, nees)
}

fn mean_error(out: &[[[f64; 3]; 3]], from: usize) -> f64 {
    let mut s = 0.0;
    let mut n = 0;
    for (k, row) in out.iter().enumerate().skip(from) {
        for (u, p) in row.iter().enumerate() {
            s += dgcc_test_support::dist(*p, truth(u, k as f64 * 0.1).pos);
            n += 1;
        }
    }
    s / n as f64
}

/// Split CI finds what plain CI cannot between equally accurate UAVs: the
/// estimates are independent until they exchange information, and only
/// the dependent parts are weighted. Measured here: the error and the
/// ANEES of both over the same 600 epochs.
#[test]
fn split_ci_against_plain_ci() {
    for algo in [Algorithm::DEkf, Algorithm::DgccAkf] {
        let mut p = Params::<f64>::default();
        let (plain, nees_plain) = run_local_with(algo, p, 600, 3, |_, _| true, |_, _, _| {});
        p.local.split = true;
        let mut updated = 0;
        let (split, nees_split) = run_local_with(
            algo,
            p,
            600,
            3,
            |_, _| true,
            |_, _, r| {
                if r.outcome == CoopOutcome::Updated {
                    updated += 1;
                }
            },
        );
        let anees = |v: &[f64]| v[150..].iter().sum::<f64>() / (v.len() - 150) as f64;
        eprintln!(
            "{}: plain {:.3} m ANEES {:.2}; split {:.3} m ANEES {:.2}, {updated} of 1800 updated",
            algo.name(),
            mean_error(&plain, 50),
            anees(&nees_plain),
            mean_error(&split, 50),
            anees(&nees_split)
        );
    }
}

#[test]
fn f32_agrees_with_f64_over_a_short_run() {
    for algo in [Algorithm::DEkf, Algorithm::DgccAkf, Algorithm::DgccRobust] {
        let a = run_local::<f64>(algo, 200, 5, |_, _| true, |_, _, _| {});
        let b = run_local::<f32>(algo, 200, 5, |_, _| true, |_, _, _| {});
        let mut worst: f64 = 0.0;
        let mut err: f64 = 0.0;
        for k in 0..200 {
            for u in 0..3 {
                let d = (0..3)
                    .map(|c| (a[k][u][c] - b[k][u][c]).powi(2))
                    .sum::<f64>();
                worst = worst.max(d.sqrt());
                let t = truth(u, k as f64 * 0.1).pos;
                if k >= 50 {
                    err = err.max(dgcc_test_support::dist(a[k][u], t));
                }
            }
        }
        eprintln!(
            "{}: worst |f32 - f64| {worst:.4} m, worst error {err:.2} m",
            algo.name()
        );
        assert!(worst < 0.05, "{}: {worst}", algo.name());
        assert!(err < 15.0, "{}: {err}", algo.name());
    }
}

/// UAV 1 goes silent for epochs 50..80 (3 s, beyond the 1 s timeout):
/// the others drop it once, then add it again when it is heard.
#[test]
fn a_silent_neighbour_times_out_and_rejoins() {
    let mut dropped = [0usize; 3];
    let mut added = [0usize; 3];
    let mut unheard_rows = 0;
    let out = run_local::<f64>(
        Algorithm::DgccAkf,
        150,
        9,
        |k, j| !(j == 1 && (50..80).contains(&k)),
        |k, u, rep| {
            for &id in &rep.timed_out {
                assert_eq!(id, 1);
                // Last heard at epoch 49 (4.9 s); dropped at the first
                // epoch more than 1 s later.
                assert_eq!(k, 60);
                dropped[u] += 1;
            }
            for &id in &rep.added {
                if k > 0 {
                    assert_eq!((id, k), (1, 80));
                    added[u] += 1;
                }
            }
            if u != 1 && (50..80).contains(&k) {
                assert_eq!(rep.rows, 1);
                unheard_rows += 1;
            }
        },
    );
    assert_eq!(dropped, [1, 0, 1]);
    assert_eq!(added, [1, 0, 1]);
    assert_eq!(unheard_rows, 60);
    for u in 0..3 {
        let t = truth(u, 14.9).pos;
        assert!(dgcc_test_support::dist(out[149][u], t) < 10.0);
    }
}

#[test]
fn hostile_messages_are_rejected_by_reason() {
    let mut n: Local<f64> = node(0, Algorithm::DgccAkf);
    let mut others: Vec<Local<f64>> = (1..3).map(|u| node(u, Algorithm::DgccAkf)).collect();
    n.predict(0, 0.0).unwrap();
    n.update(&[]).unwrap();
    let mut good = Vec::new();
    for o in &mut others {
        o.predict(0, 0.0).unwrap();
        o.update(&[]).unwrap();
        good.push(o.message().unwrap());
    }
    let mut own = n.message().unwrap();
    own.x[0] += 1.0;
    let mut nan = good[0];
    nan.info[(0, 0)] = f64::NAN;
    let mut asym = good[1];
    asym.info[(0, 1)] += 0.5 * asym.info[(0, 0)];
    let mut notpd = good[1];
    notpd.info[(0, 0)] = -1.0;
    let mut stale = good[0];
    stale.epoch = 5;
    let before = *n.covariance();
    let msgs = [
        own, nan, asym, notpd, stale, good[0], good[0], good[1], good[1],
    ];
    let rep = n
        .cooperate(
            &[
                UuRange::new(1, f64::NAN),
                UuRange::new(2, 2500.0),
                UuRange::new(7, 100.0),
                UuRange::new(0, 100.0),
            ],
            &msgs,
        )
        .unwrap();
    let r = rep.rejected;
    assert_eq!(r.own_id, 1);
    assert_eq!(r.non_finite, 1);
    assert_eq!(r.asymmetric, 1);
    assert_eq!(r.not_positive_definite, 1);
    assert_eq!(r.future, 1);
    assert_eq!(r.duplicate, 2);
    assert_eq!(rep.added.as_slice(), &[1, 2]);
    assert_eq!(rep.unheard, 1);
    assert_eq!(rep.dropped, 2);
    assert!(rep.rows <= 1);
    assert!(spd(n.covariance()));
    let _ = before;
    // A second U-U step in one epoch is out of order.
    assert_eq!(n.cooperate(&[], &[]).unwrap_err(), Error::OutOfOrder);
}

#[test]
fn a_full_table_reports_the_unknown_sender() {
    type Small = local_node!(f64, 2, 6);
    let mk = |u: usize| -> Small {
        LocalNode::new(
            u as u8,
            Algorithm::DEkf,
            Params::default(),
            site(),
            start(u % 3, 0.0),
        )
        .unwrap()
    };
    let mut n = mk(0);
    let mut others: Vec<Small> = (1..5).map(mk).collect();
    n.predict(0, 0.0).unwrap();
    n.update(&[]).unwrap();
    let msgs: Vec<LocalMessage<f64>> = others
        .iter_mut()
        .map(|o| {
            o.predict(0, 0.0).unwrap();
            o.update(&[]).unwrap();
            o.message().unwrap()
        })
        .collect();
    let rep = n.cooperate(&[], &msgs).unwrap();
    assert_eq!(rep.added.as_slice(), &[1, 2]);
    assert_eq!(rep.rejected.table_full, 2);
    assert_eq!(n.neighbours().len(), 2);
}

fn hostile_case<T: Real>(seed: u64, loss: f64, algo: Algorithm, epochs: u32) -> Result<(), String> {
    let mut rng = Rng::new(seed);
    let mut nodes: Vec<Local<T>> = (0..3).map(|u| node(u, algo)).collect();
    for k in 0..epochs {
        let s_ub = 2.0 + 20.0 * rng.uniform();
        let obs = observe(k, &mut rng, s_ub, 1.5, true);
        let t = T::lit(k as f64 * 0.1);
        let mut msgs = Vec::new();
        for (u, n) in nodes.iter_mut().enumerate() {
            n.predict(k, t).map_err(|e| format!("{e:?}"))?;
            let ub: Vec<_> = cast_ub::<T>(&obs.ub[u])
                .into_iter()
                .filter(|_| rng.uniform() > loss)
                .collect();
            n.update(&ub).map_err(|e| format!("{e:?}"))?;
            if rng.uniform() > loss
                && let Some(mut m) = n.message()
            {
                match (rng.next_u64() % 10) as u8 {
                    0 => m.info[(1, 1)] = T::lit(f64::NAN),
                    1 => m.info[(0, 2)] += T::lit(1e3),
                    2 => m.sender = 200,
                    3 => m.epoch += 1,
                    4 => m.x[0] = T::lit(f64::INFINITY),
                    _ => {}
                }
                msgs.push(m);
            }
        }
        for (u, n) in nodes.iter_mut().enumerate() {
            let mut uu = cast_uu::<T>(&obs.uu[u]);
            for r in uu.iter_mut() {
                match rng.next_u64() % 12 {
                    0 => r.range_m = T::lit(f64::NAN),
                    1 => r.peer = 99,
                    2 => r.range_m = T::lit(-5.0),
                    3 => r.dt_s = T::lit(f64::NAN),
                    _ => {}
                }
            }
            n.cooperate(&uu, &msgs).map_err(|e| format!("{e:?}"))?;
            let c = n.covariance();
            let c64 = SMatrix::<f64, 6, 6>::from_fn(|a, b| c[(a, b)].to_f64());
            if !spd(&c64) || !n.state().iter().all(|v| v.finite()) {
                return Err(format!("epoch {k} uav {u}: state invalid"));
            }
        }
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, ..ProptestConfig::default() })]

    #[test]
    fn local_state_stays_valid_under_hostile_input_f64(seed in any::<u64>(), loss in 0.0f64..0.6, a in 0usize..4) {
        let algo = [Algorithm::DEkf, Algorithm::DgAkf, Algorithm::DgccAkf, Algorithm::DgccRobust][a];
        let r = hostile_case::<f64>(seed, loss, algo, 40);
        prop_assert!(r.is_ok(), "{}: {:?}", algo.name(), r);
    }

    #[test]
    fn local_state_stays_valid_under_hostile_input_f32(seed in any::<u64>(), loss in 0.0f64..0.6, a in 0usize..4) {
        let algo = [Algorithm::DEkf, Algorithm::DgAkf, Algorithm::DgccAkf, Algorithm::DgccRobust][a];
        let r = hostile_case::<f32>(seed, loss, algo, 40);
        prop_assert!(r.is_ok(), "{}: {:?}", algo.name(), r);
    }

    #[test]
    fn ci_update_never_panics_and_stays_spd(
        seed in any::<u64>(), n in 1usize..6, bad in 0usize..6, w in prop::option::of(-0.5f64..1.5),
    ) {
        let mut rng = Rng::new(seed);
        let sc = 1.0 + 100.0 * rng.uniform();
        let p6 = random_spd(&mut rng, 6, sc);
        let p = SMatrix::<f64, 6, 6>::from_fn(|a, b| p6[(a, b)]);
        let mut rows: Vec<CiRow<f64>> = (0..n).map(|_| CiRow {
            g: unit(&mut rng), z: 5.0 * rng.normal(), var: 0.01 + 4.0 * rng.uniform(),
            a: 1e-6 + 50.0 * rng.uniform(),
        }).collect();
        match bad {
            0 => rows[0].z = f64::NAN,
            1 => rows[0].a = -1.0,
            2 => rows[0].var = 0.0,
            _ => {}
        }
        let weights = w.map_or(Weights::Search(24), Weights::Own);
        if let Ok(post) = ci_update::<f64, 4>(&SVector::zeros(), &p, &rows, weights) {
            prop_assert!(spd(&post.p));
            prop_assert!(post.x.iter().all(|v| v.is_finite()));
            let s: f64 = post.w_own + post.w.iter().sum::<f64>();
            prop_assert!((s - 1.0).abs() < 1e-12);
        } else {
            // Refused: a bad row, a weight outside (0, 1), or not informative.
            let refused_input = bad < 3 || w.is_some_and(|w| !(w > 0.0 && w < 1.0));
            prop_assert!(refused_input || w.is_none());
        }
    }
}

/// The local message is the wire's 6-state frame: constant size whatever
/// the swarm (docs/wire.md "Local-state mode"): at most 126 B unsigned and
/// 151 B signed in f32, 238 B / 264 B in f64; it decodes back bit for bit.
#[test]
fn the_local_message_is_a_constant_size_wire_frame() {
    use dgcc_core::wire::{self, Auth, Key, Receiver};
    assert_eq!(wire::max_frame_len(4, 6, Auth::None), 126);
    assert_eq!(wire::max_frame_len(4, 6, Auth::HmacSha256), 151);
    assert_eq!(wire::max_frame_len(8, 6, Auth::None), 238);
    assert_eq!(wire::max_frame_len(8, 6, Auth::HmacSha256), 264);
    let mut n: Local<f32> = node(2, Algorithm::DgccAkf);
    n.predict(0, 0.0).unwrap();
    n.update(&cast_ub::<f32>(
        &observe(0, &mut Rng::new(1), 2.0, 1.5, false).ub[2],
    ))
    .unwrap();
    let m = n.message().unwrap();
    let mut buf = [0u8; 256];
    let len = wire::encode(&m, &mut buf).unwrap();
    assert!((120..=126).contains(&len), "{len}");
    let key = Key::new(&[9u8; 32]);
    let signed = wire::encode_signed(&m, &key, 1, &mut buf[..]).unwrap();
    assert_eq!(signed, len + 25);
    let mut rx = Receiver::<4>::with_key(key);
    let got: LocalMessage<f32> = rx.receive(&buf[..signed]).unwrap();
    assert_eq!(got, m);
}

/// CI's conservatism, measured (docs/algorithm.md §13 [finding]): three
/// UAVs with the same station geometry, 600 epochs; the U-U step is never
/// informative (the local mode is then S-EKF per UAV). Split CI or another
/// rule that beats this must change this test.
#[test]
fn ci_finds_nothing_between_equally_accurate_uavs() {
    let (mut updated, mut total, mut rows) = (0, 0, 0);
    run_local::<f64>(
        Algorithm::DEkf,
        600,
        3,
        |_, _| true,
        |_, _, rep| {
            total += 1;
            rows += rep.rows as usize;
            if rep.outcome == CoopOutcome::Updated {
                updated += 1;
            }
        },
    );
    assert_eq!((updated, total, rows), (0, 1800, 3600));
}
