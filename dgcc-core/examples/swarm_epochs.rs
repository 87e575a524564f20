//! Runs a 3-UAV DGCC-AKF swarm (f64 or f32) for N epochs on a noisy circle
//! scenario and prints the final estimate: a deterministic workload for
//! instruction counting on the host, e.g.
//! `valgrind --tool=callgrind target/release/examples/swarm_epochs 1000 f64`.

use dgcc_core::{Algorithm, Kinematic, Params, Real, Site, UbRange, UuRange, node};

const SITE: [[f64; 3]; 6] = dgcc_core::SPEC_SITE_ENU;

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

fn run<T: Real>(epochs: u32) -> [f64; 3] {
    let site = Site::<T, 6>::new(&SITE.map(|s| s.map(T::lit)), 0).unwrap();
    let init: Vec<Kinematic<T>> = (0..3)
        .map(|u| {
            let (p0, p1) = (truth(u, 0.0), truth(u, 0.1));
            Kinematic {
                pos: p0.map(|v| T::lit(v + 3.0)),
                vel: core::array::from_fn(|a| T::lit((p1[a] - p0[a]) * 10.0)),
            }
        })
        .collect();
    let mut nodes: Vec<node!(T, 3, 6)> = (0..3)
        .map(|i| {
            dgcc_core::Node::new(
                i,
                Algorithm::DgccAkf,
                Params::default(),
                site.clone(),
                &init,
            )
            .unwrap()
        })
        .collect();
    let mut seed = 1u64;
    let mut noise = move || {
        seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 3.0
    };
    for k in 0..epochs {
        let t = k as f64 * 0.1;
        let mut msgs = Vec::with_capacity(3);
        for (i, n) in nodes.iter_mut().enumerate() {
            let p = truth(i, t);
            let uu: Vec<UuRange<T>> = (0..3)
                .filter(|&j| j != i)
                .map(|j| UuRange::new(j, T::lit(dist(p, truth(j, t)) + noise())))
                .collect();
            let ub: Vec<UbRange<T>> = (0..6)
                .map(|b| UbRange::new(b, T::lit(dist(p, SITE[b]) + noise())))
                .collect();
            n.predict(k, T::lit(t)).unwrap();
            n.update(&uu, &ub).unwrap();
            msgs.push(n.message().unwrap());
        }
        for n in nodes.iter_mut() {
            n.fuse(&msgs).unwrap();
        }
    }
    let e = nodes[0].estimate();
    e.state.pos.map(|v| v.to_f64())
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let epochs = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(1000);
    let p = if args.get(2).map(String::as_str) == Some("f32") {
        run::<f32>(epochs)
    } else {
        run::<f64>(epochs)
    };
    println!(
        "{epochs} epochs, UAV0 at {:.3} {:.3} {:.3}",
        p[0], p[1], p[2]
    );
}
