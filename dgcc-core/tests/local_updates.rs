//! VBAKF (App. A) and MCC-EKF (App. B) local updates against an independent
//! dense NumPy implementation of the appendices
//! (`tests/reference/vb_mcc.py`; the literals are its output).

use dgcc_core::{Algorithm, Kinematic, Node, Params, Site, UbRange, UpdateOutcome};

const STATIONS: [[f64; 3]; 3] = [[0.0, 0.0, 0.0], [1000.0, 0.0, 0.0], [0.0, 1000.0, 0.0]];
const TRUTH: [f64; 3] = [100.0, 200.0, 300.0];
/// Range errors per station; station 1 carries a 12 m outlier.
const ERR: [f64; 3] = [0.3, 12.0, -0.4];

fn ranges() -> Vec<UbRange<f64>> {
    (0..3)
        .map(|b| {
            let d: f64 = (0..3)
                .map(|a| (TRUTH[a] - STATIONS[b][a]).powi(2))
                .sum::<f64>()
                .sqrt();
            UbRange::new(b, d + ERR[b])
        })
        .collect()
}

fn node(algo: Algorithm) -> Node<f64, 1, 6, 3, 2> {
    let site = Site::new(&STATIONS, 0).unwrap();
    let start = [Kinematic {
        pos: [104.0, 197.0, 302.0],
        vel: [1.0, -2.0, 0.5],
    }];
    Node::new(0, algo, Params::default(), site, &start).unwrap()
}

fn assert_close(got: f64, want: f64, what: &str) {
    assert!(
        (got - want).abs() <= 1e-9 * want.abs().max(1.0),
        "{what}: {got} vs {want}"
    );
}

#[test]
fn vbakf_two_epochs_match_the_reference() {
    let mut n = node(Algorithm::Vbakf);
    n.predict(0, 0.0).unwrap();
    let rep = n.update(&[], &ranges()).unwrap();
    assert_eq!(rep.outcome, UpdateOutcome::Updated);
    assert_eq!(rep.iterations.unwrap().count, 10);
    let want_x = [
        90.72995755818674,
        201.84165454533186,
        298.9009705666413,
        1.0,
        -2.0,
        0.5,
    ];
    let want_pd = [
        13.17676333660633,
        9.325382782764601,
        84.7694960373875,
        25.0,
        25.0,
        25.0,
    ];
    for i in 0..6 {
        assert_close(n.state()[i], want_x[i], "epoch 0 x");
        assert_close(n.covariance()[(i, i)], want_pd[i], "epoch 0 P diag");
    }
    assert_close(n.covariance()[(0, 1)], 7.815436988109771, "epoch 0 P01");
    // The reported sigma is from the last R~: sqrt(mean diag / 2).
    let want_sigma = ((7.994278507454007 + 7.884078180592554) / 4.0f64).sqrt();
    assert_close(rep.ub.unwrap().sigma_m, want_sigma, "sigma_ub");
    assert_close(n.vb_state().u, 6.945053083333797, "u");

    // Same layout next epoch: the statistics carry over.
    n.fuse(&[]).unwrap();
    n.predict(1, 0.1).unwrap();
    n.update(&[], &ranges()).unwrap();
    let want_x = [
        90.4715398678697,
        201.76984587265272,
        298.7870712679164,
        0.8201683541460099,
        -1.9245262547794513,
        0.4587721032447748,
    ];
    let want_pd = [
        11.80921321022353,
        7.972966202612436,
        85.1300957428199,
        24.618145385589287,
        24.388961134158347,
        25.13191576821241,
    ];
    for i in 0..6 {
        assert_close(n.state()[i], want_x[i], "epoch 1 x");
        assert_close(n.covariance()[(i, i)], want_pd[i], "epoch 1 P diag");
    }
}

#[test]
fn mcc_ekf_matches_the_reference() {
    let mut n = node(Algorithm::MccEkf);
    n.predict(0, 0.0).unwrap();
    let rep = n.update(&[], &ranges()).unwrap();
    assert_eq!(rep.outcome, UpdateOutcome::Updated);
    let it = rep.iterations.unwrap();
    assert_eq!((it.count, it.converged), (8, true));
    let want_x = [
        90.49888010012799,
        201.61897439769174,
        299.6322426361401,
        1.0,
        -2.0,
        0.5,
    ];
    let want_pd = [
        13.198712430566673,
        9.408083319217948,
        85.03573060122794,
        25.0,
        25.0,
        25.0,
    ];
    for i in 0..6 {
        assert_close(n.state()[i], want_x[i], "x");
        assert_close(n.covariance()[(i, i)], want_pd[i], "P diag");
    }
    assert_close(n.covariance()[(0, 1)], 7.893680030958993, "P01");
    let want_sigma = ((8.039628458265781 + 8.022194468020265) / 4.0f64).sqrt();
    assert_close(rep.ub.unwrap().sigma_m, want_sigma, "sigma_ub");
}

#[test]
fn vbakf_restarts_its_statistics_when_the_layout_changes() {
    let mut n = node(Algorithm::Vbakf);
    n.predict(0, 0.0).unwrap();
    n.update(&[], &ranges()).unwrap();
    let u0 = n.vb_state().u;
    n.fuse(&[]).unwrap();
    // An epoch without observations counts as a change.
    n.predict(1, 0.1).unwrap();
    n.update(&[], &[]).unwrap();
    assert_eq!(n.vb_state().layout, None);
    n.fuse(&[]).unwrap();
    n.predict(2, 0.2).unwrap();
    n.update(&[], &ranges()).unwrap();
    // Restarted: u = rho * tau + m + 2, the same as after the first epoch.
    assert_eq!(n.vb_state().u, u0);
    let p = Params::<f64>::default();
    assert_close(u0, p.vb_rho * p.vb_tau + 2.0 + 2.0, "u after restart");
}
