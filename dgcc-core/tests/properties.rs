//! Property tests over random geometry, noise, faults, link loss and
//! corrupted messages: after every predict, update and fuse the filter state
//! is finite and P is symmetric positive definite; lambda stays in its
//! bounds, adaptive variances above their floors, CI weights are a convex
//! combination; nothing panics, whatever the input (NaN, infinities, zero,
//! negative and huge ranges, coincident UAVs and stations, unknown ids,
//! duplicates).

mod common;
use common::{Msg3, Node3, Rng};
use dgcc_core::{
    Algorithm, FuseOutcome, Kinematic, Message, Node, NoiseModel, Params, Real, Site, UbRange,
    UpdateOutcome, UpdateReport, UuRange,
};
use nalgebra::SMatrix;
use proptest::prelude::*;

/// Cases per property; CI runs these (`PROPTEST_CASES` overrides).
const CASES: u32 = 192;

fn config() -> ProptestConfig {
    ProptestConfig {
        cases: std::env::var("PROPTEST_CASES")
            .ok()
            .and_then(|v| v.parse().ok())
            .unwrap_or(CASES),
        failure_persistence: Some(Box::new(
            proptest::test_runner::FileFailurePersistence::WithSource("proptest-regressions"),
        )),
        ..ProptestConfig::default()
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

/// A range that is sometimes garbage.
fn corrupt(rng: &mut Rng, truth: f64, fault_rate: f64) -> f64 {
    if rng.uniform() >= fault_rate {
        return truth + 2.0 * rng.normal();
    }
    match rng.next_u64() % 9 {
        0 => f64::NAN,
        1 => f64::INFINITY,
        2 => f64::NEG_INFINITY,
        3 => 0.0,
        4 => -truth,
        5 => 1e30,
        6 => f64::MIN_POSITIVE,
        7 => truth + 500.0 * rng.normal(),
        _ => truth * (1.0 + rng.uniform()),
    }
}

fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

struct World {
    stations: [[f64; 3]; 6],
    pos: [[f64; 3]; 3],
    vel: [[f64; 3]; 3],
}

fn world(rng: &mut Rng) -> World {
    let mut u = |lo: f64, hi: f64| lo + (hi - lo) * rng.uniform();
    let mut stations = [[0.0; 3]; 6];
    for s in stations.iter_mut() {
        *s = [u(-40e3, 40e3), u(-40e3, 40e3), u(0.0, 100.0)];
    }
    let mut pos = [[0.0; 3]; 3];
    let mut vel = [[0.0; 3]; 3];
    for i in 0..3 {
        pos[i] = [u(-30e3, 30e3), u(-30e3, 30e3), u(50.0, 6000.0)];
        vel[i] = [u(-95.0, 95.0), u(-95.0, 95.0), u(-5.0, 5.0)];
    }
    // Degenerate geometry now and then: coincident UAVs, a UAV on a station.
    match rng.next_u64() % 4 {
        0 => {
            pos[1] = pos[0];
            vel[1] = vel[0];
        }
        1 => pos[2] = stations[3],
        _ => {}
    }
    World { stations, pos, vel }
}

fn check_report<T: Real, const L: usize, const B: usize>(
    rep: &UpdateReport<T, L, B>,
    algo: Algorithm,
    p: &Params<T>,
) -> Result<(), String> {
    let floor_ok = |g: &dgcc_core::GroupReport<T>, floor: T| {
        g.sigma_m * g.sigma_m >= floor * T::lit(0.999_999)
    };
    for g in [rep.uu, rep.ub].into_iter().flatten() {
        if !g.sigma_m.finite() || g.sigma_m <= T::zero() {
            return Err("sigma not finite and positive".into());
        }
        if let Some(l) = g.lambda
            && !(l >= p.lambda_min && l <= p.lambda_max)
        {
            return Err(format!("lambda {l:?} out of bounds"));
        }
    }
    if rep.outcome == UpdateOutcome::Updated {
        match algo.variant().noise {
            NoiseModel::Grouped { .. } => {
                if rep.uu.is_some_and(|g| !floor_ok(&g, p.eta * p.s0_uu())) {
                    return Err("U-U variance below its floor".into());
                }
                if rep.ub.is_some_and(|g| !floor_ok(&g, p.eta * p.s0_ub())) {
                    return Err("U-B variance below its floor".into());
                }
            }
            NoiseModel::Unified { .. } => {
                // R = var I: sigma_uu^2 = var, sigma_ub^2 = var / 2.
                let floor = p.eta * p.s0_uu().min(T::lit(2.0) * p.s0_ub());
                let var = rep
                    .uu
                    .map(|g| g.sigma_m * g.sigma_m)
                    .or(rep.ub.map(|g| T::lit(2.0) * g.sigma_m * g.sigma_m));
                if var.is_some_and(|v| v < floor * T::lit(0.999_999)) {
                    return Err("unified variance below its floor".into());
                }
            }
            NoiseModel::Fixed => {}
        }
    }
    if let Some(rb) = rep.robust {
        let r = &p.robust;
        let w_ok = |w: T| w.finite() && w >= r.weight_floor && w <= T::one();
        if !(rb.station_weight.iter().all(|&w| w_ok(w)) && rb.peer_weight.iter().all(|&w| w_ok(w)))
        {
            return Err(format!("robust weights {rb:?}"));
        }
        if !(rb.inflation >= T::one() && rb.inflation <= r.manoeuvre_max) {
            return Err(format!("inflation {:?}", rb.inflation));
        }
        let s_ok = |s: T, s0: T| {
            s == T::zero()
                || (s * s >= r.link_floor * s0 * T::lit(0.999_99)
                    && s * s <= r.link_cap * s0 * T::lit(1.000_01))
        };
        if !(rb.station_sigma_m.iter().all(|&s| s_ok(s, p.s0_ub()))
            && rb.peer_sigma_m.iter().all(|&s| s_ok(s, p.s0_uu())))
        {
            return Err(format!("link sigmas out of bounds {rb:?}"));
        }
    } else if algo == Algorithm::DgccRobust && rep.outcome == UpdateOutcome::Updated {
        return Err("no robust report".into());
    }
    Ok(())
}

/// Runs `epochs` epochs of a random world through the cooperative swarm,
/// with message loss and corruption, checking every step.
fn swarm_case<T: Real>(
    seed: u64,
    algo: Algorithm,
    fault_rate: f64,
    loss: f64,
    epochs: u32,
) -> Result<(), String> {
    let mut rng = Rng::new(seed);
    let w = world(&mut rng);
    let st: Vec<[T; 3]> = w.stations.iter().map(|s| s.map(T::lit)).collect();
    let site = Site::<T, 6>::new(&st, (rng.next_u64() % 6) as usize).map_err(|e| e.to_string())?;
    let init: Vec<Kinematic<T>> = (0..3)
        .map(|i| Kinematic {
            pos: core::array::from_fn(|a| T::lit(w.pos[i][a] + 10.0 * rng.normal())),
            vel: core::array::from_fn(|a| T::lit(w.vel[i][a] + 5.0 * rng.normal())),
        })
        .collect();
    let mut params = Params::<T>::default();
    if algo == Algorithm::DgccRobust {
        // Every combination of the robust switches that default to a
        // choice (links and manoeuvre off, the fault chain, its gate and
        // the input estimation, the persistent fault cap, the sticky
        // reference and the mean-shift chain on, ICI off) over the cases,
        // from the seed's top nine bits.
        let bits = seed >> 60;
        params.robust.links = bits & 1 != 0;
        params.robust.manoeuvre = bits & 2 != 0;
        params.robust.markov = bits & 4 == 0;
        params.robust.markov_gate = bits & 8 == 0;
        params.robust.input = (seed >> 59) & 1 == 0;
        params.robust.ici = cfg!(feature = "ici") && (seed >> 58) & 1 == 1;
        params.robust.fault_persists = (seed >> 57) & 1 == 0;
        params.robust.sticky_reference = (seed >> 56) & 1 == 0;
        params.robust.markov_bias = (seed >> 55) & 1 == 0;
    }
    let mut nodes: Vec<Node3<T>> = (0..3)
        .map(|i| Node3::new(i, algo, params, site.clone(), &init).unwrap())
        .collect();
    let mut t = 0.0;
    for k in 0..epochs {
        // Gaps of one to three nominal epochs.
        if k > 0 {
            t += 0.1 * (1 + rng.next_u64() % 3) as f64;
        }
        let pos: Vec<[f64; 3]> = (0..3)
            .map(|i| core::array::from_fn(|a| w.pos[i][a] + w.vel[i][a] * t))
            .collect();
        let mut msgs: Vec<Msg3<T>> = Vec::new();
        for (i, n) in nodes.iter_mut().enumerate() {
            n.predict(k, T::lit(t)).map_err(|e| e.to_string())?;
            spd(n.covariance()).map_err(|e| format!("after predict: {e}"))?;
            let mut uu = Vec::new();
            let mut ub = Vec::new();
            for j in 0..3 {
                if j != i && rng.uniform() > loss {
                    uu.push(UuRange::new(
                        j,
                        T::lit(corrupt(&mut rng, dist(pos[i], pos[j]), fault_rate)),
                    ));
                }
            }
            for (b, s) in w.stations.iter().enumerate() {
                if rng.uniform() > loss {
                    ub.push(UbRange::new(
                        b,
                        T::lit(corrupt(&mut rng, dist(pos[i], *s), fault_rate)),
                    ));
                }
            }
            if rng.uniform() < fault_rate {
                // Unknown ids, self links and duplicates.
                uu.push(UuRange::new(9, T::lit(100.0)));
                uu.push(UuRange::new(i, T::lit(100.0)));
                ub.push(UbRange::new(17, T::lit(100.0)));
                if let Some(d) = ub.first().copied() {
                    ub.push(d);
                }
            }
            let rep = n.update(&uu, &ub).map_err(|e| e.to_string())?;
            spd(n.covariance()).map_err(|e| format!("after update: {e}"))?;
            check_report(&rep, algo, &params)?;
            if let Some(m) = n.message() {
                msgs.push(m);
            }
        }
        for n in nodes.iter_mut() {
            // Each node gets its own lossy, sometimes corrupted copy.
            let mut inbox: Vec<Msg3<T>> = Vec::new();
            for m in &msgs {
                if m.sender as usize != n.id() && rng.uniform() < loss {
                    continue;
                }
                let mut m = *m;
                if rng.uniform() < fault_rate {
                    match rng.next_u64() % 4 {
                        0 => m.x[3] = T::lit(f64::NAN),
                        1 => m.info[(2, 2)] = -m.info[(2, 2)],
                        2 => m.epoch = m.epoch.wrapping_sub(1),
                        _ => m.sender = 200,
                    }
                }
                inbox.push(m);
                if rng.uniform() < fault_rate {
                    inbox.push(m);
                }
            }
            let rep = n.fuse(&inbox).map_err(|e| e.to_string())?;
            spd(n.covariance()).map_err(|e| format!("after fuse: {e}"))?;
            if let Some(c) = rep.containment
                && c.iter().any(|&c| !(c >= T::zero() && c <= T::one()))
            {
                return Err(format!("containment factors {c:?}"));
            }
            if rep.outcome == FuseOutcome::Fused && params.robust.ici {
                // ICI reports each message's 1 - w and the own share, the
                // product of the steps' w: each in [0, 1], no sum rule.
                if rep
                    .weights
                    .iter()
                    .any(|&w| !(w >= T::zero() && w <= T::one()))
                {
                    return Err(format!("ICI weights {:?}", rep.weights));
                }
            } else if rep.outcome == FuseOutcome::Fused {
                let sum = rep.weights.iter().fold(T::zero(), |s, &w| s + w);
                if rep.weights.iter().any(|&w| w < T::zero())
                    || (sum - T::one()).abs() > T::lit(1e-5)
                {
                    return Err(format!("CI weights {:?}", rep.weights));
                }
            }
            if n.state().iter().any(|v| !v.finite()) {
                return Err("state not finite".into());
            }
        }
    }
    Ok(())
}

/// S-EKF: one 6-state filter per UAV, U-B rows only, arbitrary input.
fn s_ekf_case<T: Real>(seed: u64, fault_rate: f64, loss: f64, epochs: u32) -> Result<(), String> {
    let mut rng = Rng::new(seed);
    let w = world(&mut rng);
    let st: Vec<[T; 3]> = w.stations.iter().map(|s| s.map(T::lit)).collect();
    let site = Site::<T, 6>::new(&st, 0).map_err(|e| e.to_string())?;
    let init = [Kinematic {
        pos: w.pos[0].map(T::lit),
        vel: w.vel[0].map(T::lit),
    }];
    let mut n: Node<T, 1, 6, 6, 5> =
        Node::new(0, Algorithm::SEkf, Params::default(), site, &init).unwrap();
    for k in 0..epochs {
        let t = k as f64 * 0.1;
        let pos: [f64; 3] = core::array::from_fn(|a| w.pos[0][a] + w.vel[0][a] * t);
        n.predict(k, T::lit(t)).map_err(|e| e.to_string())?;
        let mut ub: Vec<UbRange<T>> = Vec::new();
        for b in 0..6 {
            if rng.uniform() > loss {
                ub.push(UbRange::new(
                    b,
                    T::lit(corrupt(&mut rng, dist(pos, w.stations[b]), fault_rate)),
                ));
            }
        }
        let uu = [UuRange::new(0, T::lit(5.0)), UuRange::new(1, T::lit(5.0))];
        n.update(&uu, &ub).map_err(|e| e.to_string())?;
        spd(n.covariance())?;
        let rep = n.fuse(&[]).map_err(|e| e.to_string())?;
        if rep.outcome != FuseOutcome::NotCooperative {
            return Err("S-EKF fused".into());
        }
    }
    Ok(())
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn swarm_state_stays_valid_f64(seed in any::<u64>(), algo in 1usize..8, fault in 0.0f64..0.4, loss in 0.0f64..0.6) {
        let r = swarm_case::<f64>(seed, Algorithm::ALL[algo], fault, loss, 12);
        prop_assert!(r.is_ok(), "{}: {:?}", Algorithm::ALL[algo].name(), r);
    }

    #[test]
    fn swarm_state_stays_valid_f32(seed in any::<u64>(), algo in 1usize..8, fault in 0.0f64..0.4, loss in 0.0f64..0.6) {
        let r = swarm_case::<f32>(seed, Algorithm::ALL[algo], fault, loss, 12);
        prop_assert!(r.is_ok(), "{}: {:?}", Algorithm::ALL[algo].name(), r);
    }

    #[test]
    fn robust_state_stays_valid(seed in any::<u64>(), fault in 0.0f64..0.4, loss in 0.0f64..0.6) {
        let r = swarm_case::<f64>(seed, Algorithm::DgccRobust, fault, loss, 12);
        prop_assert!(r.is_ok(), "f64: {:?}", r);
        let r = swarm_case::<f32>(seed, Algorithm::DgccRobust, fault, loss, 12);
        prop_assert!(r.is_ok(), "f32: {:?}", r);
    }

    #[test]
    fn s_ekf_state_stays_valid(seed in any::<u64>(), fault in 0.0f64..0.5, loss in 0.0f64..0.6) {
        prop_assert!(s_ekf_case::<f64>(seed, fault, loss, 12).is_ok());
        prop_assert!(s_ekf_case::<f32>(seed, fault, loss, 12).is_ok());
    }

    /// Arbitrary bit patterns as ranges, positions and messages.
    #[test]
    fn arbitrary_bits_never_panic(
        ranges in proptest::collection::vec(any::<u64>(), 0..24),
        ids in proptest::collection::vec(any::<usize>(), 0..24),
        words in proptest::collection::vec(any::<u64>(), 18 * 19 + 2),
    ) {
        for algo in [Algorithm::DgccAkf, Algorithm::DgccRobust] {
            let site = common::site::<f64>();
            let init = common::initial::<f64>();
            let mut n = Node3::<f64>::new(1, algo, Params::default(), site, &init).unwrap();
            n.predict(0, 0.0).unwrap();
            let uu: Vec<UuRange<f64>> = ranges.iter().zip(&ids).map(|(r, i)| UuRange::new(*i % 5, f64::from_bits(*r))).collect();
            let ub: Vec<UbRange<f64>> = ranges.iter().zip(ids.iter().rev()).map(|(r, i)| UbRange::new(*i % 9, f64::from_bits(r.rotate_left(7)))).collect();
            n.update(&uu, &ub).unwrap();
            prop_assert!(spd(n.covariance()).is_ok());
            let own = n.message().unwrap();
            let mut m: Msg3<f64> = own;
            m.sender = (words[0] % 4) as u8;
            m.trace_p = f64::from_bits(words[1]);
            for (i, w) in words[2..20].iter().enumerate() { m.x[i] = f64::from_bits(*w); }
            for (i, w) in words[20..].iter().enumerate() { m.info[(i / 18, i % 18)] = f64::from_bits(*w); }
            n.fuse(&[m, own]).unwrap();
            prop_assert!(spd(n.covariance()).is_ok());
            prop_assert!(n.state().iter().all(|v| v.is_finite()));
        }
    }
}

#[test]
fn a_bad_own_posterior_message_is_rejected_as_not_positive_definite() {
    let x = nalgebra::SVector::<f64, 18>::zeros();
    let mut p = SMatrix::<f64, 18, 18>::identity();
    p[(4, 4)] = -1.0;
    assert!(Message::from_posterior(0, 0, &x, &p).is_none());
    p[(4, 4)] = f64::NAN;
    assert!(Message::from_posterior(0, 0, &x, &p).is_none());
}
