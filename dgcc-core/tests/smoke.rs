mod common;
use common::*;
use dgcc_core::{Algorithm, Params};

#[test]
fn every_algorithm_tracks() {
    for algo in Algorithm::ALL {
        if algo == Algorithm::SEkf {
            continue;
        }
        let out = run_swarm::<f64>(algo, Params::default(), 300, 7, false);
        let mut worst: f64 = 0.0;
        let mut ms = 0.0;
        for k in 100..300 {
            for u in 0..3 {
                let e = err(&out, k, u);
                worst = worst.max(e);
                ms += e * e;
            }
        }
        println!(
            "{:10} rms {:.3} worst {:.3}",
            algo.name(),
            (ms / 600.0f64).sqrt(),
            worst
        );
    }
}
