//! Tests of the commands' helpers.

use super::sweep::*;
use super::*;

#[test]
fn set_param_knows_the_swept_names_and_refuses_others() {
    for (i, name) in SWEEP_PARAMS.iter().enumerate() {
        let mut p = Params::<f64>::default();
        let v = 0.123 + i as f64;
        set_param(&mut p, name, v).unwrap();
        let got = [p.alpha, p.gamma, p.lambda_min, p.eta, p.sigma_qp];
        assert_eq!(got[i], v, "{name}");
        assert_eq!(got.iter().filter(|&&g| g == v).count(), 1, "{name}");
    }
    let mut p = Params::<f64>::default();
    let e = set_param(&mut p, "sigma_qpp", 2.0).unwrap_err();
    assert!(e.to_string().contains("unknown sweep parameter"), "{e}");
    assert_eq!(p, Params::default());
    assert_eq!(
        sweep_variants().len(),
        4 * SWEEP_VALUES.len() + SIGMA_QP_VALUES.len()
    );
}

#[test]
fn algo_lists() {
    assert_eq!(parse_algos("all").unwrap().len(), 8);
    let ext = parse_algos("all,dgcc-robust").unwrap();
    assert_eq!(ext.len(), 9);
    assert_eq!(ext[8], Algorithm::DgccRobust);
    assert_eq!(
        parse_algos("dgcc-robust").unwrap(),
        vec![Algorithm::DgccRobust]
    );
    assert_eq!(
        parse_algos("dgcc-akf,S-EKF").unwrap(),
        vec![Algorithm::DgccAkf, Algorithm::SEkf]
    );
    assert!(
        parse_algos("kf")
            .unwrap_err()
            .to_string()
            .contains("unknown algorithm")
    );
}

/// Monte Carlo is bit-identical with 1 and 2 threads.
#[test]
fn monte_carlo_is_deterministic_across_thread_counts() {
    let truth = trajectory::generate(&RoutePlan::paper(), 120).unwrap();
    let run = |jobs| {
        let task = scenario_task(
            Scenario::Exp3,
            &truth,
            9,
            SimConfig::default(),
            variants_of(
                &[Algorithm::SEkf, Algorithm::DEkf, Algorithm::DgccAkf],
                Params::default(),
            ),
        )
        .unwrap();
        let opts = McOptions {
            runs: 5,
            jobs,
            progress: false,
        };
        let accs = montecarlo::monte_carlo(std::slice::from_ref(&task), &opts, None).unwrap();
        let rows = montecarlo::summarise(&task, &accs[0], "dgcc-akf", 9).unwrap();
        (
            report::summary_csv(&rows),
            report::runs_csv(&task, &accs[0]),
        )
    };
    let (a, b) = (run(1), run(2));
    assert_eq!(a, b);
    assert!(a.0.lines().count() > 3);
}
