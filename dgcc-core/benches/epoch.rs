//! One UAV-epoch: predict + local update + own message + Fast CI with the
//! neighbours' messages, for every algorithm at L = 3, B = 6 (f64 and f32),
//! and DGCC-AKF at L = 2, 3, 4, 8, 16 (f64). The node is brought to a
//! steady state first (40 epochs of a noisy swarm); every measured
//! iteration starts from a clone of that snapshot (setup not timed).
//!
//! Run: `cargo bench -p dgcc-core --bench epoch`

use criterion::{BatchSize, Criterion, criterion_group, criterion_main};
use dgcc_core::{Algorithm, Kinematic, Message, Node, Params, Real, Site, UbRange, UuRange};
use std::hint::black_box;

const SITE: [[f64; 3]; 6] = dgcc_core::SPEC_SITE_ENU;

/// The shared deterministic stream (`dgcc-test-support`), Box-Muller normals.
use dgcc_test_support::Rng;

fn truth(u: usize, t: f64) -> [f64; 3] {
    let a = 0.015 * t + u as f64 * 0.7;
    [
        -2000.0 + 6000.0 * a.cos() + 900.0 * u as f64,
        1000.0 + 6000.0 * a.sin(),
        4500.0 + 15.0 * u as f64,
    ]
}

fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

type Obs<T> = (Vec<UuRange<T>>, Vec<UbRange<T>>);

fn observe<T: Real>(i: usize, l: usize, t: f64, rng: &mut Rng) -> Obs<T> {
    let p = truth(i, t);
    let uu = (0..l)
        .filter(|&j| j != i)
        .map(|j| UuRange::new(j, T::lit(dist(p, truth(j, t)) + 1.5 * rng.normal())))
        .collect();
    let ub = SITE
        .iter()
        .enumerate()
        .map(|(b, s)| UbRange::new(b, T::lit(dist(p, *s) + 2.0 * rng.normal())))
        .collect();
    (uu, ub)
}

/// A steady-state node 0, its observations for the next epoch and the
/// neighbours' messages of that epoch.
fn setup<T: Real, const L: usize, const N: usize, const M: usize>(
    algo: Algorithm,
) -> (Node<T, L, N, 6, M>, Obs<T>, Vec<Message<T, N>>, u32) {
    let site = Site::<T, 6>::new(&SITE.map(|s| s.map(T::lit)), 0).unwrap();
    let init: Vec<Kinematic<T>> = (0..L)
        .map(|u| {
            let (p0, p1) = (truth(u, 0.0), truth(u, 0.1));
            Kinematic {
                pos: p0.map(|v| T::lit(v + 3.0)),
                vel: core::array::from_fn(|a| T::lit((p1[a] - p0[a]) * 10.0)),
            }
        })
        .collect();
    let mut nodes: Vec<Node<T, L, N, 6, M>> = (0..L)
        .map(|i| Node::new(i, algo, Params::default(), site.clone(), &init).unwrap())
        .collect();
    let mut rng = Rng::new(11);
    let steady = 40u32;
    for k in 0..=steady {
        let t = k as f64 * 0.1;
        let mut msgs = Vec::new();
        for (i, n) in nodes.iter_mut().enumerate() {
            n.predict(k, T::lit(t)).unwrap();
            let (uu, ub) = observe::<T>(i, L, t, &mut rng);
            n.update(&uu, &ub).unwrap();
            msgs.push(n.message().unwrap());
        }
        if k == steady {
            break;
        }
        for n in nodes.iter_mut() {
            n.fuse(&msgs).unwrap();
        }
    }
    // Epoch `steady` is local-updated; fuse node 0's neighbours to make the
    // snapshot, then prepare epoch steady + 1.
    let k = steady + 1;
    let t = k as f64 * 0.1;
    let mut msgs = Vec::new();
    for n in nodes.iter_mut() {
        let own = n.message().unwrap();
        n.fuse(&[own]).unwrap();
    }
    let mut next = nodes.clone();
    let mut obs0 = None;
    for (i, n) in next.iter_mut().enumerate() {
        n.predict(k, T::lit(t)).unwrap();
        let o = observe::<T>(i, L, t, &mut rng);
        n.update(&o.0, &o.1).unwrap();
        if i == 0 {
            obs0 = Some(o);
        } else {
            msgs.push(n.message().unwrap());
        }
    }
    let node0 = nodes.swap_remove(0);
    (node0, obs0.unwrap(), msgs, k)
}

fn epoch<T: Real, const L: usize, const N: usize, const M: usize>(
    n: &mut Node<T, L, N, 6, M>,
    obs: &Obs<T>,
    neighbours: &[Message<T, N>],
    k: u32,
) {
    n.predict(k, T::lit(k as f64 * 0.1)).unwrap();
    n.update(&obs.0, &obs.1).unwrap();
    // The own message is sent and also passed to the own fusion (which
    // recognises it and does not invert again).
    let own = n.message().unwrap();
    let mut inbox: heapless::Vec<Message<T, N>, 16> = heapless::Vec::new();
    let _ = inbox.push(own);
    for m in neighbours.iter().take(15) {
        let _ = inbox.push(*m);
    }
    black_box(n.fuse(&inbox).unwrap());
}

fn bench_one<T: Real, const L: usize, const N: usize, const M: usize>(
    c: &mut Criterion,
    name: &str,
    algo: Algorithm,
) {
    let (node, obs, msgs, k) = setup::<T, L, N, M>(algo);
    c.bench_function(name, |b| {
        b.iter_batched_ref(
            || node.clone(),
            |n| epoch(n, &obs, &msgs, k),
            BatchSize::SmallInput,
        )
    });
}

fn algorithms(c: &mut Criterion) {
    for algo in Algorithm::EXTENDED {
        if algo == Algorithm::SEkf {
            // S-EKF: one 6-state filter, U-B rows only, no fusion.
            for (prec, f) in [
                ("f64", s_ekf::<f64> as fn(&mut Criterion, &str)),
                ("f32", s_ekf::<f32>),
            ] {
                f(c, &format!("uav-epoch/L3/{prec}/{}", algo.name()));
            }
            continue;
        }
        bench_one::<f64, 3, 18, 7>(c, &format!("uav-epoch/L3/f64/{}", algo.name()), algo);
        bench_one::<f32, 3, 18, 7>(c, &format!("uav-epoch/L3/f32/{}", algo.name()), algo);
    }
}

fn s_ekf<T: Real>(c: &mut Criterion, name: &str) {
    let site = Site::<T, 6>::new(&SITE.map(|s| s.map(T::lit)), 0).unwrap();
    let p0 = truth(0, 0.0);
    let init = [Kinematic {
        pos: p0.map(|v| T::lit(v + 3.0)),
        vel: [T::zero(); 3],
    }];
    let mut n: Node<T, 1, 6, 6, 5> =
        Node::new(0, Algorithm::SEkf, Params::default(), site, &init).unwrap();
    let mut rng = Rng::new(5);
    for k in 0..40u32 {
        n.predict(k, T::lit(k as f64 * 0.1)).unwrap();
        let (_, ub) = observe::<T>(0, 1, k as f64 * 0.1, &mut rng);
        n.update(&[], &ub).unwrap();
        n.fuse(&[]).unwrap();
    }
    let (_, ub) = observe::<T>(0, 1, 4.0, &mut rng);
    c.bench_function(name, |b| {
        b.iter_batched_ref(
            || n.clone(),
            |n| {
                n.predict(40, T::lit(4.0)).unwrap();
                black_box(n.update(&[], &ub).unwrap());
            },
            BatchSize::SmallInput,
        )
    });
}

fn scaling(c: &mut Criterion) {
    bench_one::<f64, 2, 12, 6>(c, "dgcc-akf/L2/f64", Algorithm::DgccAkf);
    bench_one::<f64, 3, 18, 7>(c, "dgcc-akf/L3/f64", Algorithm::DgccAkf);
    bench_one::<f64, 4, 24, 8>(c, "dgcc-akf/L4/f64", Algorithm::DgccAkf);
    bench_one::<f64, 8, 48, 12>(c, "dgcc-akf/L8/f64", Algorithm::DgccAkf);
    bench_one::<f64, 16, 96, 20>(c, "dgcc-akf/L16/f64", Algorithm::DgccAkf);
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(40).measurement_time(std::time::Duration::from_secs(2)).warm_up_time(std::time::Duration::from_millis(500));
    targets = algorithms, scaling
}
criterion_main!(benches);
