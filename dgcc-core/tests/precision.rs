//! f32 against f64 on the same scripted 300-epoch scenario (three UAVs,
//! six stations, noise, a U-U fault on UAV 2 in epochs [100, 150)): the
//! target runs f32, the host checks it against f64. dgcc-robust is held to
//! the 1 cm of its issue (its weights are continuous in the residuals, so
//! f32 and f64 take no different hard decisions).

mod common;
use common::{err, run_swarm};
use dgcc_core::{Algorithm, Params};

#[test]
fn f32_agrees_with_f64_over_300_epochs() {
    let mut lines = Vec::new();
    for algo in Algorithm::EXTENDED
        .into_iter()
        .filter(|a| *a != Algorithm::SEkf)
    {
        let a = run_swarm::<f64>(algo, Params::default(), 300, 42, true);
        let b = run_swarm::<f32>(algo, Params::default(), 300, 42, true);
        let mut worst: f64 = 0.0;
        let mut worst_err: f64 = 0.0;
        for k in 0..300 {
            for u in 0..3 {
                let d = (0..3)
                    .map(|c| (a[k][u][c] - b[k][u][c]).powi(2))
                    .sum::<f64>()
                    .sqrt();
                worst = worst.max(d);
                if k >= 50 {
                    worst_err = worst_err.max(err(&a, k, u));
                }
            }
        }
        lines.push(format!(
            "{:9} worst |f32 - f64| = {:.4} m (worst f64 error after 5 s {:.2} m)",
            algo.name(),
            worst,
            worst_err
        ));
        // An f32 step at 33 km is 4 mm; the filters agree to centimetres.
        assert!(worst < 0.02, "{}: {worst} m", algo.name());
        if algo == Algorithm::DgccRobust {
            assert!(worst < 0.01, "dgcc-robust: {worst} m");
        }
        assert!(worst_err < 15.0, "{}: f64 error {worst_err} m", algo.name());
    }
    println!("{}", lines.join("\n"));
}
