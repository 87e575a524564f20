//! Spec §5.1 over a scripted innovation sequence, for the four AKF layouts,
//! against values computed by an independent implementation of the spec
//! text (`tests/reference/adaptive.py`; the literals below are its output).

use dgcc_core::Params;
use dgcc_core::adaptive::{Adaptive, Sums};

/// (m_uu, m_ub, vtv_uu, vtv_ub, tr_uu, tr_ub): start, steady, no U-U rows,
/// a U-U fault, no U-B rows, a changed row count.
const SCRIPT: [(usize, usize, f64, f64, f64, f64); 6] = [
    (2, 5, 4.5, 30.0, 60.0, 40.0),
    (2, 5, 3.0, 25.0, 8.0, 6.0),
    (0, 4, 0.0, 18.0, 0.0, 4.0),
    (2, 5, 200.0, 22.0, 3.0, 2.5),
    (2, 0, 2.0, 0.0, 2.0, 0.0),
    (1, 5, 1.0, 60.0, 1.5, 2.0),
];

fn sums(e: usize) -> Sums<f64> {
    let (m_uu, m_ub, vtv_uu, vtv_ub, tr_uu, tr_ub) = SCRIPT[e];
    Sums {
        m_uu,
        m_ub,
        vtv_uu,
        vtv_ub,
        tr_uu,
        tr_ub,
    }
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-12 * b.abs().max(1.0)
}

#[test]
fn unified_uncompensated_d_akf() {
    let want = [
        1.6428571428571406,
        10.349999999999998,
        8.994999999999997,
        15.725071428571423,
        10.857549999999996,
        10.766951666666662,
    ];
    let p = Params::<f64>::default();
    let mut a = Adaptive::default();
    for (e, w) in want.iter().enumerate() {
        let s = a.step_unified(&sums(e), false, &p).unwrap();
        assert!(close(s.var, *w), "epoch {e}: {} vs {w}", s.var);
        assert_eq!(s.lambda, 1.0);
    }
}

#[test]
fn unified_compensated_dcc_akf() {
    let want = [
        (3.057142857142857, 0.9009999999999999),
        (10.349999999999998, 1.0),
        (9.401499999999997, 0.5934999999999998),
        (15.725071428571423, 1.0),
        (11.357549999999996, 0.5),
        (11.05861833333333, 0.5),
    ];
    let p = Params::<f64>::default();
    let mut a = Adaptive::default();
    for (e, (var, lambda)) in want.iter().enumerate() {
        let s = a.step_unified(&sums(e), true, &p).unwrap();
        assert!(close(s.var, *var), "epoch {e}: var {} vs {var}", s.var);
        assert!(
            close(s.lambda, *lambda),
            "epoch {e}: lambda {} vs {lambda}",
            s.lambda
        );
    }
    // Epoch 4 clamps at lambda_min.
    assert_eq!(a.unified.lambda, 0.5);
}

type Want = [(Option<(f64, f64)>, Option<(f64, f64)>); 6];

fn grouped(compensate: bool, want: &Want) {
    let p = Params::<f64>::default();
    let mut a = Adaptive::default();
    for (e, (wu, wb)) in want.iter().enumerate() {
        let before = a;
        let (su, sb) = a.step_grouped(&sums(e), compensate, &p).unwrap();
        for (got, want, name) in [(su, wu, "uu"), (sb, wb, "ub")] {
            match (got, want) {
                (Some(g), Some((var, lambda))) => {
                    assert!(
                        close(g.var, *var),
                        "epoch {e} {name}: var {} vs {var}",
                        g.var
                    );
                    assert!(
                        close(g.lambda, *lambda),
                        "epoch {e} {name}: lambda {} vs {lambda}",
                        g.lambda
                    );
                }
                (None, None) => {}
                _ => panic!("epoch {e} {name}: got {got:?}, want {want:?}"),
            }
        }
        // A group without rows keeps its state exactly.
        if su.is_none() {
            assert_eq!(a.uu, before.uu);
        }
        if sb.is_none() {
            assert_eq!(a.ub, before.ub);
        }
    }
}

#[test]
fn grouped_uncompensated_dg_akf() {
    grouped(
        false,
        &[
            (Some((1.125, 1.0)), Some((2.5, 1.0))),
            (Some((12.724999999999998, 1.0)), Some((4.7, 1.0))),
            (None, Some((3.885, 1.0))),
            (Some((40.207499999999996, 1.0)), Some((3.4795, 1.0))),
            (Some((28.495249999999995, 1.0)), None),
            (
                Some((19.446674999999995, 1.0)),
                Some((4.210649999999999, 1.0)),
            ),
        ],
    );
}

#[test]
fn grouped_compensated_dgcc_akf() {
    grouped(
        true,
        &[
            (Some((1.125, 0.9099999999999999)), Some((2.95, 0.8875))),
            (Some((12.724999999999998, 1.0)), Some((4.7, 1.0))),
            (None, Some((4.1295, 0.5109999999999997))),
            (Some((40.207499999999996, 1.0)), Some((3.6045, 0.5))),
            (Some((28.995249999999995, 0.5)), None),
            (
                Some((20.196674999999995, 0.5)),
                Some((4.210649999999999, 1.0)),
            ),
        ],
    );
}

#[test]
fn grouping_isolates_a_uu_fault() {
    // Epoch 3's U-U fault inflates the U-U variance of the grouped layout
    // (12.7 -> 40.2 m^2, 2.5x the unified 15.7) while its U-B variance stays near
    // nominal (3.6 m^2); the unified layout spreads it over every row.
    let p = Params::<f64>::default();
    let mut g = Adaptive::default();
    let mut u = Adaptive::default();
    let mut last = None;
    for e in 0..4 {
        last = Some((
            g.step_grouped(&sums(e), true, &p).unwrap(),
            u.step_unified(&sums(e), true, &p).unwrap(),
        ));
    }
    let ((uu, ub), unified) = last.unwrap();
    assert!(uu.unwrap().var > 2.5 * unified.var);
    assert!(ub.unwrap().var < 1.0 * p.s0_ub());
    assert!(unified.var > 3.0 * p.s0_ub());
}

#[test]
fn non_finite_input_leaves_the_state_unchanged() {
    let p = Params::<f64>::default();
    let mut a = Adaptive::default();
    a.step_grouped(&sums(0), true, &p).unwrap();
    let before = a;
    let mut bad = sums(1);
    bad.vtv_uu = f64::NAN;
    assert!(a.step_grouped(&bad, true, &p).is_none());
    assert_eq!(a.uu, before.uu);
    let mut bad = sums(1);
    bad.tr_ub = f64::INFINITY;
    assert!(a.step_unified(&bad, true, &p).is_none());
    assert_eq!(a.unified, before.unified);
}
