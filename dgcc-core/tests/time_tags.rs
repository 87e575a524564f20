//! Time-tagged ranges through `Node` (docs/algorithm.md §3): ranges taken
//! off the epoch, from the core tests' moving truth, with and without their
//! tags; P stays SPD for any tag within the bound; bad tags are dropped and
//! reported; f32 agrees with f64.

mod common;
use common::{Msg3, Node3, Rng, cast_ub, cast_uu, initial, site, truth};
use dgcc_core::{
    Algorithm, ConfigError, DropReason, Error, Kinematic, LinkStatus, Node, Params, Real, UbRange,
    UuRange,
};
use dgcc_test_support::dist;
use nalgebra::SMatrix;
use proptest::prelude::*;

const SITE: [[f64; 3]; 6] = dgcc_core::SPEC_SITE_ENU;

/// One epoch's ranges of all three UAVs, each taken at `t_k + dt` with
/// `dt = offset(rng)` drawn per range (then its noise), U-U from both UAVs'
/// truth at that one time. `tags`: the ranges carry their `dt`; otherwise
/// the same ranges are given as taken at the epoch.
#[allow(clippy::type_complexity)]
fn observe(
    k: u32,
    rng: &mut Rng,
    offset: &mut dyn FnMut(&mut Rng) -> f64,
    tags: bool,
) -> ([Vec<UuRange<f64>>; 3], [Vec<UbRange<f64>>; 3]) {
    let t = f64::from(k) * 0.1;
    let mut uu: [Vec<UuRange<f64>>; 3] = Default::default();
    let mut ub: [Vec<UbRange<f64>>; 3] = Default::default();
    for i in 0..3 {
        for j in (0..3).filter(|&j| j != i) {
            let dt = offset(rng);
            let r = dist(truth(i, t + dt).pos, truth(j, t + dt).pos) + 1.5 * rng.normal();
            uu[i].push(UuRange::at(j, r, if tags { dt } else { 0.0 }));
        }
        for (b, s) in SITE.iter().enumerate() {
            let dt = offset(rng);
            let r = dist(truth(i, t + dt).pos, *s) + 2.0 * rng.normal();
            ub[i].push(UbRange::at(b, r, if tags { dt } else { 0.0 }));
        }
    }
    (uu, ub)
}

/// The three-UAV swarm over `epochs` epochs (perfect link); per epoch and
/// UAV its estimate of itself, in f64.
fn run<T: Real>(
    algo: Algorithm,
    epochs: u32,
    seed: u64,
    offset: &mut dyn FnMut(&mut Rng) -> f64,
    tags: bool,
) -> Vec<[[f64; 3]; 3]> {
    let mut rng = Rng::new(seed);
    let init = initial::<T>();
    let mut nodes: Vec<Node3<T>> = (0..3)
        .map(|i| Node3::<T>::new(i, algo, Params::default(), site::<T>(), &init).unwrap())
        .collect();
    let mut out = Vec::new();
    for k in 0..epochs {
        let (uu, ub) = observe(k, &mut rng, offset, tags);
        let mut msgs: Vec<Msg3<T>> = Vec::new();
        for (i, n) in nodes.iter_mut().enumerate() {
            n.predict(k, T::lit(f64::from(k) * 0.1)).unwrap();
            n.update(&cast_uu(&uu[i]), &cast_ub(&ub[i])).unwrap();
            msgs.push(n.message().expect("posterior is SPD"));
        }
        let mut row = [[0.0; 3]; 3];
        for (i, n) in nodes.iter_mut().enumerate() {
            n.fuse(&msgs).unwrap();
            row[i] = core::array::from_fn(|a| n.estimate().state.pos[a].to_f64());
        }
        out.push(row);
    }
    out
}

/// Mean 3D position error over epochs 50.. (after the 5 s of convergence)
/// and all UAVs, m.
fn mean_error(out: &[[[f64; 3]; 3]]) -> f64 {
    let mut sum = 0.0;
    let mut n = 0.0;
    for (k, row) in out.iter().enumerate().skip(50) {
        for (u, p) in row.iter().enumerate() {
            sum += dist(*p, truth(u, k as f64 * 0.1).pos);
            n += 1.0;
        }
    }
    sum / n
}

/// Every range taken 50 ms after its epoch: at 90 m/s an untagged filter
/// tracks where the UAVs are 50 ms later, 4.5 m along the track; with the
/// tags the error is that of ranges taken at the epoch. Same seed, same
/// noise in all three runs.
#[test]
fn tags_remove_the_along_track_error_of_late_ranges() {
    let at_epoch = mean_error(&run::<f64>(Algorithm::DgccAkf, 300, 7, &mut |_| 0.0, true));
    let tagged = mean_error(&run::<f64>(Algorithm::DgccAkf, 300, 7, &mut |_| 0.05, true));
    let ignored = mean_error(&run::<f64>(
        Algorithm::DgccAkf,
        300,
        7,
        &mut |_| 0.05,
        false,
    ));
    println!(
        "mean error: at the epoch {at_epoch:.3} m, tagged {tagged:.3} m, tags ignored {ignored:.3} m"
    );
    // The tag removes the lag. What stays different is the filter's own
    // velocity error, which the tag brings in with a lever of dt (0.05 s x
    // about 1 m/s = 0.05 m; measured 1.397 m against 1.444 m), and the
    // constant-velocity extrapolation over 50 ms on the 6 km circle
    // (a dt^2 / 2 = 1.7 mm).
    assert!((tagged - at_epoch).abs() < 0.1, "{tagged} vs {at_epoch}");
    // Untagged, the 4.5 m lag adds to the noise-driven error (in quadrature
    // at best).
    assert!(
        ignored > (at_epoch * at_epoch + 4.0 * 4.0).sqrt(),
        "{ignored}"
    );
    assert!(ignored < 4.5 + at_epoch + 0.5, "{ignored}");
}

/// Offsets jittered over +-50 ms per range: with the tags the error stays
/// that of ranges at the epoch; without, the jitter is extra noise of up to
/// 4.5 m per range.
#[test]
fn tags_remove_the_jitter_of_ranges() {
    let jitter = |rng: &mut Rng| 0.1 * rng.uniform() - 0.05;
    let at_epoch = mean_error(&run::<f64>(
        Algorithm::DgccAkf,
        300,
        11,
        &mut |r| {
            let _ = jitter(r);
            0.0
        },
        true,
    ));
    let tagged = mean_error(&run::<f64>(
        Algorithm::DgccAkf,
        300,
        11,
        &mut { jitter },
        true,
    ));
    let ignored = mean_error(&run::<f64>(
        Algorithm::DgccAkf,
        300,
        11,
        &mut { jitter },
        false,
    ));
    println!(
        "mean error: at the epoch {at_epoch:.3} m, tagged {tagged:.3} m, tags ignored {ignored:.3} m"
    );
    // Measured: 1.402 m against 1.403 m at the epoch, 1.737 m untagged (the
    // jitter adds up to 90 m/s x 0.05 s = 4.5 m to a range, std 2.6 m
    // along the track).
    assert!((tagged - at_epoch).abs() < 0.1, "{tagged} vs {at_epoch}");
    assert!(ignored > at_epoch + 0.2, "{ignored} vs {at_epoch}");
}

/// f32 against f64 with jittered tags (the bound of `tests/precision.rs`).
#[test]
fn f32_agrees_with_f64_on_tagged_ranges() {
    let jitter = |rng: &mut Rng| 0.1 * rng.uniform() - 0.05;
    for algo in [Algorithm::DgccAkf, Algorithm::DEkf, Algorithm::DgccRobust] {
        let a = run::<f64>(algo, 300, 5, &mut { jitter }, true);
        let b = run::<f32>(algo, 300, 5, &mut { jitter }, true);
        let worst = (0..300)
            .flat_map(|k| (0..3).map(move |u| (k, u)))
            .map(|(k, u)| dist(a[k][u], b[k][u]))
            .fold(0.0, f64::max);
        println!("{:11} worst |f32 - f64| = {worst:.4} m", algo.name());
        assert!(worst < 0.02, "{}: {worst} m", algo.name());
    }
}

fn spd<T: Real, const N: usize>(p: &SMatrix<T, N, N>) -> Result<(), String> {
    for i in 0..N {
        for j in 0..N {
            if !p[(i, j)].finite() {
                return Err(format!("P[{i},{j}] not finite"));
            }
            if p[(i, j)] != p[(j, i)] {
                return Err(format!("P not symmetric at {i},{j}"));
            }
        }
    }
    if nalgebra::Cholesky::new(*p).is_none() {
        return Err("P not positive definite".into());
    }
    Ok(())
}

/// 12 epochs of the swarm with a tag on every range drawn uniformly within
/// `+-bound`, and with probability `bad` a tag that is NaN, infinite or
/// beyond the bound. P is SPD after every update and fusion; exactly the
/// bad tags are reported as `TimeOffset`.
fn random_tags<T: Real>(seed: u64, algo: Algorithm, bound: f64, bad: f64) -> Result<(), String> {
    let mut rng = Rng::new(seed);
    let params = Params {
        max_time_offset_s: T::lit(bound),
        ..Params::default()
    };
    let init = initial::<T>();
    let mut nodes: Vec<Node3<T>> = (0..3)
        .map(|i| Node3::<T>::new(i, algo, params, site::<T>(), &init).unwrap())
        .collect();
    for k in 0..12u32 {
        let t = f64::from(k) * 0.1;
        let mut msgs: Vec<Msg3<T>> = Vec::new();
        for (i, n) in nodes.iter_mut().enumerate() {
            let tag = |rng: &mut Rng| -> (f64, bool) {
                if rng.uniform() < bad {
                    let v = [f64::NAN, f64::INFINITY, -f64::INFINITY, 1.5 * bound + 1e-3];
                    (v[(rng.next_u64() % 4) as usize], true)
                } else {
                    (bound * (2.0 * rng.uniform() - 1.0), false)
                }
            };
            let mut uu = Vec::new();
            let mut uu_bad = [false; 3];
            for j in (0..3).filter(|&j| j != i) {
                let (dt, is_bad) = tag(&mut rng);
                let dtm = if dt.is_finite() { dt } else { 0.0 };
                let r = dist(truth(i, t + dtm).pos, truth(j, t + dtm).pos) + 1.5 * rng.normal();
                uu.push(UuRange::at(j, T::lit(r), T::lit(dt)));
                uu_bad[j] = is_bad;
            }
            let mut ub = Vec::new();
            let mut ub_bad = [false; 6];
            for (b, s) in SITE.iter().enumerate() {
                let (dt, is_bad) = tag(&mut rng);
                let dtm = if dt.is_finite() { dt } else { 0.0 };
                let r = dist(truth(i, t + dtm).pos, *s) + 2.0 * rng.normal();
                ub.push(UbRange::at(b, T::lit(r), T::lit(dt)));
                ub_bad[b] = is_bad;
            }
            n.predict(k, T::lit(t)).map_err(|e| e.to_string())?;
            let rep = n.update(&uu, &ub).map_err(|e| e.to_string())?;
            spd(n.covariance()).map_err(|e| format!("epoch {k} uav {i} update: {e}"))?;
            let dropped = LinkStatus::Dropped(DropReason::TimeOffset);
            for j in (0..3).filter(|&j| j != i) {
                if (rep.links.peers[j] == dropped) != uu_bad[j] {
                    return Err(format!(
                        "epoch {k} uav {i} peer {j}: {:?}",
                        rep.links.peers[j]
                    ));
                }
            }
            for b in 0..6 {
                if (rep.links.stations[b] == dropped) != ub_bad[b] {
                    return Err(format!(
                        "epoch {k} uav {i} station {b}: {:?}",
                        rep.links.stations[b]
                    ));
                }
            }
            if let Some(m) = n.message() {
                msgs.push(m);
            }
        }
        for n in nodes.iter_mut() {
            n.fuse(&msgs).map_err(|e| e.to_string())?;
            spd(n.covariance()).map_err(|e| format!("epoch {k} fusion: {e}"))?;
            if !n.state().iter().all(|v| v.finite()) {
                return Err(format!("epoch {k}: state not finite"));
            }
        }
    }
    Ok(())
}

fn config() -> ProptestConfig {
    ProptestConfig {
        cases: std::env::var("PROPTEST_CASES")
            .ok()
            .and_then(|v| v.parse().ok())
            .unwrap_or(32),
        failure_persistence: Some(Box::new(
            proptest::test_runner::FileFailurePersistence::WithSource("proptest-regressions"),
        )),
        ..ProptestConfig::default()
    }
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn random_tags_within_the_bound_keep_p_spd(
        seed in any::<u64>(),
        algo in 1usize..9,
        bound in 0.01f64..0.5,
        bad in 0.0f64..0.3,
    ) {
        let algo = Algorithm::EXTENDED[algo];
        let r = random_tags::<f64>(seed, algo, bound, bad);
        prop_assert!(r.is_ok(), "f64 {}: {:?}", algo.name(), r);
        let r = random_tags::<f32>(seed, algo, bound, bad);
        prop_assert!(r.is_ok(), "f32 {}: {:?}", algo.name(), r);
    }

    /// Any bit pattern as a tag: no panic, and a finite tag within the
    /// bound is never what drops a link.
    #[test]
    fn arbitrary_tags_never_panic(tags in proptest::collection::vec(any::<u64>(), 8)) {
        let mut n = Node3::<f64>::new(0, Algorithm::DgccAkf, Params::default(), site::<f64>(), &initial::<f64>()).unwrap();
        n.predict(0, 0.0).unwrap();
        let dt = |i: usize| f64::from_bits(tags[i]);
        let p0 = truth(0, 0.0).pos;
        let uu = [1, 2].map(|j| UuRange::at(j, dist(p0, truth(j, 0.0).pos), dt(j - 1)));
        let ub: Vec<_> = (0..6).map(|b| UbRange::at(b, dist(p0, SITE[b]), dt(b + 2))).collect();
        let rep = n.update(&uu, &ub).unwrap();
        prop_assert!(spd(n.covariance()).is_ok());
        for j in [1, 2] {
            let ok = dt(j - 1).is_finite() && dt(j - 1).abs() <= 0.5;
            prop_assert_eq!(rep.links.peers[j] == LinkStatus::Dropped(DropReason::TimeOffset), !ok);
        }
        for b in 0..6 {
            let ok = dt(b + 2).is_finite() && dt(b + 2).abs() <= 0.5;
            prop_assert_eq!(rep.links.stations[b] == LinkStatus::Dropped(DropReason::TimeOffset), !ok);
        }
    }
}

/// `max_time_offset_s` must be finite and not negative; 0 accepts only
/// ranges at the epoch.
#[test]
fn the_bound_is_validated() {
    let state = [Kinematic {
        pos: [1000.0, 2000.0, 4500.0],
        vel: [90.0, 0.0, 0.0],
    }];
    let site = dgcc_core::Site::<f64, 6>::new(&SITE, 0).unwrap();
    for bad in [-0.1, f64::NAN, f64::INFINITY] {
        let p = Params {
            max_time_offset_s: bad,
            ..Params::default()
        };
        assert_eq!(p.validate(), Err(ConfigError::TimeOffset));
        let n = Node::<f64, 1, 6, 6, 5>::new(0, Algorithm::SEkf, p, site.clone(), &state);
        assert_eq!(n.err(), Some(Error::Config(ConfigError::TimeOffset)));
    }
    assert_eq!(Params::<f64>::default().max_time_offset_s, 0.5);
    let p = Params {
        max_time_offset_s: 0.0,
        ..Params::default()
    };
    let mut n = Node::<f64, 1, 6, 6, 5>::new(0, Algorithm::SEkf, p, site, &state).unwrap();
    n.predict(0, 0.0).unwrap();
    let r = |b: usize| dist(state[0].pos, SITE[b]);
    let rep = n
        .update(
            &[],
            &[
                UbRange::new(0, r(0)),
                UbRange::at(1, r(1), 1e-9),
                UbRange::at(2, r(2), -0.0),
                UbRange::new(3, r(3)),
            ],
        )
        .unwrap();
    assert_eq!(
        rep.links.stations[..4],
        [
            LinkStatus::Reference,
            LinkStatus::Dropped(DropReason::TimeOffset),
            LinkStatus::Used,
            LinkStatus::Used
        ]
    );
}
