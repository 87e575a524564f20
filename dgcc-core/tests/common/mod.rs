//! A small, self-contained scripted scenario for the core's tests: the §9
//! site, three UAVs on gentle curved tracks at ~90 m/s and 4500 m, exact
//! geometry plus deterministic pseudo-random noise (no host crates).
#![allow(dead_code)]

use dgcc_core::{Algorithm, Kinematic, Params, Real, Site, UbRange, UuRange, node};

pub const SITE: [[f64; 3]; 6] = dgcc_core::SPEC_SITE_ENU;

pub type Node3<T> = node!(T, 3, 6);
pub type Msg3<T> = dgcc_core::message!(T, 3);

/// The shared deterministic stream (`dgcc-test-support`).
pub use dgcc_test_support::Rng;

/// Truth of UAV `u` at time `t` (s): a slow circle of radius 6 km, 90 m/s.
pub fn truth(u: usize, t: f64) -> Kinematic<f64> {
    let s = dgcc_test_support::truth(u, t);
    Kinematic {
        pos: s.pos,
        vel: s.vel,
    }
}

use dgcc_test_support::dist;

/// One epoch's observations for all three UAVs (f64), with noise std
/// `s_ub` / `s_uu`, plus a U-U bias fault on UAV 2 in [100, 150).
pub struct EpochObs {
    pub uu: [Vec<UuRange<f64>>; 3],
    pub ub: [Vec<UbRange<f64>>; 3],
}

pub fn observe(k: u32, rng: &mut Rng, s_ub: f64, s_uu: f64, fault: bool) -> EpochObs {
    let t = k as f64 * 0.1;
    let pos: Vec<[f64; 3]> = (0..3).map(|u| truth(u, t).pos).collect();
    let mut uu: [Vec<UuRange<f64>>; 3] = Default::default();
    let mut ub: [Vec<UbRange<f64>>; 3] = Default::default();
    for i in 0..3 {
        for j in 0..3 {
            if i != j {
                let mut r = dist(pos[i], pos[j]) + s_uu * rng.normal();
                if fault && i == 2 && (100..150).contains(&k) {
                    r += 15.0 + 8.0 * rng.normal();
                }
                uu[i].push(UuRange::new(j, r));
            }
        }
        for (b, p) in SITE.iter().enumerate() {
            ub[i].push(UbRange::new(b, dist(pos[i], *p) + s_ub * rng.normal()));
        }
    }
    EpochObs { uu, ub }
}

pub fn cast_uu<T: Real>(v: &[UuRange<f64>]) -> Vec<UuRange<T>> {
    v.iter().map(UuRange::cast).collect()
}
pub fn cast_ub<T: Real>(v: &[UbRange<f64>]) -> Vec<UbRange<T>> {
    v.iter().map(UbRange::cast).collect()
}

pub fn site<T: Real>() -> Site<T, 6> {
    let p: Vec<[T; 3]> = SITE
        .iter()
        .map(|s| [T::lit(s[0]), T::lit(s[1]), T::lit(s[2])])
        .collect();
    Site::new(&p, 0).unwrap()
}

/// Initial states: truth at t = 0 plus fixed offsets (metres, m/s).
pub fn initial<T: Real>() -> [Kinematic<T>; 3] {
    let off = [[6.0, -4.0, 3.0], [-5.0, 7.0, -2.0], [3.0, 3.0, -6.0]];
    core::array::from_fn(|u| {
        let k = truth(u, 0.0);
        Kinematic {
            pos: core::array::from_fn(|a| T::lit(k.pos[a] + off[u][a])),
            vel: core::array::from_fn(|a| T::lit(k.vel[a] + 0.5 * off[u][a])),
        }
    })
}

/// Runs the three-UAV swarm over `epochs` epochs with `algo`, perfect link;
/// returns per epoch and UAV the estimate of itself (f64) and the truth.
pub fn run_swarm<T: Real>(
    algo: Algorithm,
    params: Params<T>,
    epochs: u32,
    seed: u64,
    fault: bool,
) -> Vec<[[f64; 3]; 3]> {
    let mut rng = Rng::new(seed);
    let init = initial::<T>();
    let mut nodes: Vec<Node3<T>> = (0..3)
        .map(|i| Node3::<T>::new(i, algo, params, site::<T>(), &init).unwrap())
        .collect();
    let mut out = Vec::new();
    for k in 0..epochs {
        let obs = observe(k, &mut rng, 2.0, 1.5, fault);
        let t = T::lit(k as f64 * 0.1);
        let mut msgs: Vec<Msg3<T>> = Vec::new();
        for (i, n) in nodes.iter_mut().enumerate() {
            n.predict(k, t).unwrap();
            n.update(&cast_uu(&obs.uu[i]), &cast_ub(&obs.ub[i]))
                .unwrap();
            msgs.push(n.message().expect("posterior is SPD"));
        }
        let mut row = [[0.0; 3]; 3];
        for (i, n) in nodes.iter_mut().enumerate() {
            n.fuse(&msgs).unwrap();
            let e = n.estimate();
            row[i] = core::array::from_fn(|a| e.state.pos[a].to_f64());
        }
        out.push(row);
    }
    out
}

/// Position error norm of UAV `u` at epoch `k` for a run's output.
pub fn err(out: &[[[f64; 3]; 3]], k: usize, u: usize) -> f64 {
    dist(out[k][u], truth(u, k as f64 * 0.1).pos)
}
