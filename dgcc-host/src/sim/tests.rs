//! Tests of the simulator's scenarios, rows, fault families and periods.

use super::*;
use crate::dataset::*;
use crate::sim::fault::in_window;
use crate::sim::rng::{Domain, Draws, Stream};
use crate::sim::site::{STATIONS_ENU, distance, elevation};
use crate::sim::trajectory::{self, RoutePlan};
use std::collections::{HashMap, HashSet};

const EPOCHS: u32 = 4000;

/// Structural invariants of a dataset (dataset/model.rs).
pub(crate) fn check_invariants(ds: &Dataset) {
    if let Err(e) = ds.validate() {
        panic!("simulated dataset {} fails validation: {e}", ds.meta.name);
    }
    let ids: Vec<usize> = ds.site.stations.iter().map(|s| s.id).collect();
    assert!(ids.windows(2).all(|w| w[0] < w[1]));
    assert!(ids.contains(&ds.site.reference));
    let key_ub: Vec<(u32, usize, usize)> =
        ds.ub.iter().map(|r| (r.epoch, r.uav, r.station)).collect();
    assert!(
        key_ub.windows(2).all(|w| w[0] < w[1]),
        "ub rows not strictly sorted"
    );
    let key_uu: Vec<(u32, usize, usize)> = ds.uu.iter().map(|r| (r.epoch, r.uav, r.peer)).collect();
    assert!(
        key_uu.windows(2).all(|w| w[0] < w[1]),
        "uu rows not strictly sorted"
    );
    for r in &ds.ub {
        assert!(r.range_m.is_finite() && r.range_m > 0.0);
        assert!(r.uav < ds.meta.uavs && ids.contains(&r.station));
        assert_eq!(r.t_s, f64::from(r.epoch) / 10.0);
    }
    for r in &ds.uu {
        assert!(r.range_m.is_finite() && r.range_m > 0.0);
        assert!(r.uav < ds.meta.uavs && r.peer < ds.meta.uavs && r.uav != r.peer);
        assert_eq!(r.t_s, f64::from(r.epoch) / 10.0);
    }
    for p in &ds.meta.periods {
        assert!(p.epochs.iter().all(|w| w[0] < w[1]));
    }
}

fn truth_map(ds: &Dataset) -> HashMap<(u32, usize), [f64; 3]> {
    ds.truth
        .as_ref()
        .unwrap()
        .iter()
        .map(|r| ((r.epoch, r.uav), r.state.pos))
        .collect()
}

fn ub_errors(ds: &Dataset) -> Vec<f64> {
    let t = truth_map(ds);
    ds.ub
        .iter()
        .map(|r| r.range_m - distance(&t[&(r.epoch, r.uav)], &STATIONS_ENU[r.station]))
        .collect()
}

fn uu_errors(ds: &Dataset) -> Vec<((u32, usize, usize), f64)> {
    let t = truth_map(ds);
    ds.uu
        .iter()
        .map(|r| {
            let d = distance(&t[&(r.epoch, r.uav)], &t[&(r.epoch, r.peer)]);
            ((r.epoch, r.uav, r.peer), r.range_m - d)
        })
        .collect()
}

fn mean_std(x: &[f64]) -> (f64, f64) {
    let n = x.len() as f64;
    let m = x.iter().sum::<f64>() / n;
    let v = x.iter().map(|e| (e - m) * (e - m)).sum::<f64>() / (n - 1.0);
    (m, v.sqrt())
}

#[test]
fn scenario_names_round_trip() {
    for s in Scenario::ALL {
        assert_eq!(Scenario::from_name(s.name()), Ok(s));
        assert_eq!(s.to_string().parse::<Scenario>(), Ok(s));
    }
    assert!(matches!(
        Scenario::from_name("exp5"),
        Err(SimError::UnknownScenario(_))
    ));
}

#[test]
fn exp1_rows_and_noise_statistics() {
    let ds = simulate(Scenario::Exp1, 42, 0, EPOCHS).unwrap();
    check_invariants(&ds);
    assert_eq!(ds.meta.name, "exp1");
    assert_eq!(ds.meta.rate_hz, 10.0);
    assert_eq!(ds.meta.uavs, 3);
    assert_eq!(ds.ub.len(), EPOCHS as usize * 3 * 6);
    assert_eq!(ds.uu.len(), EPOCHS as usize * 3 * 2);
    assert_eq!(
        ds.meta.periods,
        vec![Period {
            name: "post-convergence".into(),
            uav: None,
            epochs: vec![[300, EPOCHS]],
        }]
    );
    // 72000 U-B draws: std of the mean 2/sqrt(72000) = 0.0075 m, of the std ~0.0053 m.
    let (m, s) = mean_std(&ub_errors(&ds));
    assert!(m.abs() < 0.04, "ub mean {m}");
    assert!((s - 2.0).abs() < 0.03, "ub std {s}");
    // 24000 U-U draws: std of the mean 0.0097 m, of the std ~0.0069 m.
    let e: Vec<f64> = uu_errors(&ds).into_iter().map(|(_, e)| e).collect();
    let (m, s) = mean_std(&e);
    assert!(m.abs() < 0.05, "uu mean {m}");
    assert!((s - 1.5).abs() < 0.035, "uu std {s}");
    // The two copies of a link carry independent draws: their correlation is ~0.
    let mut by_key: HashMap<(u32, usize, usize), f64> = HashMap::new();
    for (k, e) in uu_errors(&ds) {
        by_key.insert(k, e);
    }
    let pairs: Vec<(f64, f64)> = by_key
        .iter()
        .filter(|(k, _)| k.1 < k.2)
        .map(|(k, e)| (*e, by_key[&(k.0, k.2, k.1)]))
        .collect();
    let corr = pairs.iter().map(|(a, b)| a * b).sum::<f64>() / (pairs.len() as f64 * 2.25);
    assert!(corr.abs() < 0.05, "copy correlation {corr}");
}

#[test]
fn initial_estimate_error_statistics() {
    let mut pos = Vec::new();
    let mut vel = Vec::new();
    for run in 0..400 {
        let ds = simulate(Scenario::Exp1, 9, run, 1).unwrap();
        let truth = ds.truth.as_ref().unwrap();
        for (i, k) in ds.init.as_ref().unwrap().iter().enumerate() {
            for ax in 0..3 {
                pos.push(k.pos[ax] - truth[i].state.pos[ax]);
                vel.push(k.vel[ax] - truth[i].state.vel[ax]);
            }
        }
    }
    // 3600 samples: std of the std ~1.2 %.
    let (mp, sp) = mean_std(&pos);
    let (mv, sv) = mean_std(&vel);
    assert!(mp.abs() < 0.6 && (sp - 10.0).abs() < 0.5, "{mp} {sp}");
    assert!(mv.abs() < 0.3 && (sv - 5.0).abs() < 0.25, "{mv} {sv}");
}

#[test]
fn determinism_and_run_dependence() {
    let a = simulate(Scenario::Exp3, 7, 3, 500).unwrap();
    let b = simulate(Scenario::Exp3, 7, 3, 500).unwrap();
    assert_eq!(a, b);
    let c = simulate(Scenario::Exp3, 7, 4, 500).unwrap();
    assert_eq!(a.truth, c.truth, "the truth does not depend on the run");
    assert_ne!(a.ub, c.ub);
    assert_ne!(a.uu, c.uu);
    assert_ne!(a.init, c.init);
    let d = simulate(Scenario::Exp3, 8, 3, 500).unwrap();
    assert_ne!(a.ub, d.ub);
    // Same draws from any thread.
    let e = std::thread::spawn(|| simulate(Scenario::Exp3, 7, 3, 500).unwrap())
        .join()
        .unwrap();
    assert_eq!(a, e);
}

#[test]
fn common_random_numbers_across_scenarios() {
    let e1 = simulate(Scenario::Exp1, 11, 5, EPOCHS).unwrap();
    let f = simulate(Scenario::Exp1Faults, 11, 5, EPOCHS).unwrap();
    assert_eq!(e1.init, f.init);
    assert_eq!(e1.ub.len(), f.ub.len());
    assert_eq!(e1.uu.len(), f.uu.len());
    let in_any = |k: u32, ws: &[[u32; 2]]| ws.iter().any(|w| in_window(k, *w));
    let mut differ_ub = 0;
    for (a, b) in e1.ub.iter().zip(&f.ub) {
        assert_eq!((a.epoch, a.uav, a.station), (b.epoch, b.uav, b.station));
        let faulty =
            a.uav == 2 && a.station == 1 && in_any(a.epoch, &[UB_FAULT_WINDOW, CONCURRENT_WINDOW]);
        if faulty {
            differ_ub += usize::from(a.range_m != b.range_m);
        } else {
            assert_eq!(a, b);
        }
    }
    assert_eq!(differ_ub, 1000);
    let mut differ_uu = 0;
    for (a, b) in e1.uu.iter().zip(&f.uu) {
        let faulty = a.uav == 2 && in_any(a.epoch, &[UU_FAULT_WINDOW, CONCURRENT_WINDOW]);
        if faulty {
            differ_uu += usize::from(a.range_m != b.range_m);
        } else {
            assert_eq!(a, b, "peer rows to UAV3 are not faulted");
        }
    }
    assert_eq!(differ_uu, 2000);
    // Exp. 2 and Exp. 3 rows are the same draws as Exp. 1's.
    let e1_ub: HashMap<(u32, usize, usize), f64> = e1
        .ub
        .iter()
        .map(|r| ((r.epoch, r.uav, r.station), r.range_m))
        .collect();
    for s in [Scenario::Exp2, Scenario::Exp3, Scenario::Exp4] {
        let ds = simulate(s, 11, 5, EPOCHS).unwrap();
        for r in &ds.ub {
            assert_eq!(r.range_m, e1_ub[&(r.epoch, r.uav, r.station)]);
        }
    }
}

#[test]
fn exp2_uses_four_stations() {
    let ds = simulate(Scenario::Exp2, 1, 0, 200).unwrap();
    check_invariants(&ds);
    let ids: Vec<usize> = ds.site.stations.iter().map(|s| s.id).collect();
    assert_eq!(ids, vec![0, 1, 2, 3]);
    assert_eq!(ds.ub.len(), 200 * 3 * 4);
    assert!(ds.ub.iter().all(|r| r.station <= 3));
}

#[test]
fn exp3_loses_a_fifth_of_the_rows() {
    let ds = simulate(Scenario::Exp3, 3, 1, EPOCHS).unwrap();
    check_invariants(&ds);
    let ub_frac = 1.0 - ds.ub.len() as f64 / f64::from(EPOCHS * 18);
    let uu_frac = 1.0 - ds.uu.len() as f64 / f64::from(EPOCHS * 6);
    // Binomial std: 0.0015 (U-B), 0.0026 (U-U).
    assert!((ub_frac - 0.2).abs() < 0.008, "ub loss {ub_frac}");
    assert!((uu_frac - 0.2).abs() < 0.012, "uu loss {uu_frac}");
}

#[test]
fn exp4_masks_low_elevations() {
    let ds = simulate(Scenario::Exp4, 3, 1, EPOCHS).unwrap();
    check_invariants(&ds);
    let t = truth_map(&ds);
    let mask = 10f64.to_radians();
    for r in &ds.ub {
        assert!(elevation(&STATIONS_ENU[r.station], &t[&(r.epoch, r.uav)]) >= mask);
    }
    // Every masked-out link is really below the mask, and the mask bites.
    let kept = ds.ub.len();
    let expected = ds
        .truth
        .as_ref()
        .unwrap()
        .iter()
        .map(|r| {
            STATIONS_ENU
                .iter()
                .filter(|s| elevation(s, &r.state.pos) >= mask)
                .count()
        })
        .sum::<usize>();
    assert_eq!(kept, expected);
    assert!(
        kept < EPOCHS as usize * 18 * 9 / 10,
        "mask removed too little: {kept}"
    );
    assert!(
        kept > EPOCHS as usize * 3 * 2,
        "mask removed too much: {kept}"
    );
    assert_eq!(ds.uu.len(), EPOCHS as usize * 6);
}

#[test]
fn fault_ramp_and_statistics() {
    let m = FaultModel::default();
    assert_eq!(m.bias(1000, UU_FAULT_WINDOW), 0.0);
    assert_eq!(m.bias(1125, UU_FAULT_WINDOW), 1.0);
    assert_eq!(m.bias(1250, UU_FAULT_WINDOW), 2.0);
    assert_eq!(m.bias(1499, UU_FAULT_WINDOW), 2.0);
    assert_eq!(m.bias(1500, UU_FAULT_WINDOW), 0.0);
    assert_eq!(m.bias(3050, CONCURRENT_WINDOW), 0.4);
    // UAV3's U-U rows, second half of [1000, 1500), pooled over runs:
    // mean 2 + 0.05 * 20 = 3 m, std sqrt(1.5^2 + 8^2 + 0.0475 * 400) = 9.2 m.
    let mut second_half = Vec::new();
    let mut first_half = Vec::new();
    let mut ub_fault = Vec::new();
    for run in 0..4 {
        let ds = simulate(Scenario::Exp1Faults, 5, run, EPOCHS).unwrap();
        check_invariants(&ds);
        for ((k, i, _), e) in uu_errors(&ds) {
            if i == 2 && (1250..1500).contains(&k) {
                second_half.push(e);
            }
            if i == 2 && (1000..1250).contains(&k) {
                first_half.push(e);
            }
        }
        let t = truth_map(&ds);
        for r in ds.ub.iter().filter(|r| r.uav == 2 && r.station == 1) {
            if (2250..2500).contains(&r.epoch) {
                ub_fault.push(r.range_m - distance(&t[&(r.epoch, 2)], &STATIONS_ENU[1]));
            }
        }
    }
    // 2000 samples each: std of the mean 0.21 m.
    let (mean2, std2) = mean_std(&second_half);
    assert!((mean2 - 3.0).abs() < 0.75, "second-half mean {mean2}");
    assert!((std2 - 9.2).abs() < 0.8, "second-half std {std2}");
    // First half: mean ramp 1 m + 1 m outliers = 2 m.
    let (mean1, _) = mean_std(&first_half);
    assert!((mean1 - 2.0).abs() < 0.75, "first-half mean {mean1}");
    // U-B fault: 1000 samples, std of the mean 0.3 m.
    let (meanb, stdb) = mean_std(&ub_fault);
    assert!((meanb - 3.0).abs() < 1.0, "ub fault mean {meanb}");
    assert!((stdb - 9.2).abs() < 1.0, "ub fault std {stdb}");
    // Outliers exist: the fault error exceeds 20 m sometimes.
    assert!(second_half.iter().filter(|e| **e > 25.0).count() > 10);
}

#[test]
fn fault_periods() {
    let p = periods(Scenario::Exp1Faults, EPOCHS);
    let get = |n: &str| p.iter().find(|x| x.name.as_str() == n).unwrap().clone();
    assert_eq!(get("uu-fault").epochs, vec![[1000, 1500]]);
    assert_eq!(get("ub-fault").epochs, vec![[2000, 2500]]);
    assert_eq!(get("concurrent").epochs, vec![[3000, 3500]]);
    assert_eq!(
        get("normal").epochs,
        vec![[0, 1000], [1500, 2000], [2500, 3000], [3500, 4000]]
    );
    for n in ["uu-fault", "ub-fault", "concurrent", "normal"] {
        assert_eq!(get(n).uav, None, "evaluated for every UAV");
    }
    assert_eq!(get("post-convergence").epochs, vec![[300, 4000]]);
    assert_eq!(get("post-convergence").uav, None);
    // Clipped to short datasets; empty periods omitted.
    let short = periods(Scenario::Exp1Faults, 1200);
    let names: Vec<&str> = short.iter().map(|x| x.name.as_str()).collect();
    assert_eq!(names, vec!["normal", "uu-fault", "post-convergence"]);
    assert_eq!(short[1].epochs, vec![[1000, 1200]]);
    assert!(periods(Scenario::Exp2, 300).is_empty());
}

#[test]
fn datasets_round_trip_through_the_files() {
    let dir = std::env::temp_dir().join(format!("dgcc-sim-test-{}", std::process::id()));
    for s in [Scenario::Exp1Faults, Scenario::Exp2, Scenario::FaultsNlos] {
        let ds = simulate(s, 3, 2, 400).unwrap();
        let sub = dir.join(s.name());
        crate::dataset::write_dataset(&ds, &sub).unwrap();
        let back = crate::dataset::read_dataset(&sub).unwrap();
        assert_eq!(back, ds);
    }
    // A twin's fault declarations round-trip too.
    let cfg = SimConfig {
        twin: Twin::DropFaulty,
        ..SimConfig::default()
    };
    let ds = simulate_with(&cfg, Scenario::FaultsMulti, 3, 2, 1200).unwrap();
    let sub = dir.join("faults-multi-drop");
    crate::dataset::write_dataset(&ds, &sub).unwrap();
    assert_eq!(crate::dataset::read_dataset(&sub).unwrap(), ds);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bad_arguments_are_errors() {
    assert!(matches!(
        simulate(Scenario::Exp1, 0, 0, 0),
        Err(SimError::BadEpochs(0))
    ));
    let cfg = SimConfig {
        loss_prob: 1.5,
        ..SimConfig::default()
    };
    assert!(simulate_with(&cfg, Scenario::Exp3, 0, 0, 10).is_err());
    let cfg = SimConfig {
        sigma_ub_m: -1.0,
        ..SimConfig::default()
    };
    assert!(simulate_with(&cfg, Scenario::Exp1, 0, 0, 10).is_err());
    let mut truth = trajectory::generate(&RoutePlan::paper(), 10).unwrap();
    truth.swap(3, 4);
    assert!(simulate_on_truth(&SimConfig::default(), Scenario::Exp1, truth, 0, 0).is_err());
}

// ------------------------------------------------------------ fault families

/// (scenario, seed, run, U-B?, epoch, uav, station|peer, error in m):
/// range minus true distance, computed before the fault families were
/// added (the values depend on the noise draws only, not on the route).
#[allow(clippy::type_complexity)]
const PINNED_ERRORS: [(Scenario, u64, u32, bool, u32, usize, usize, f64); 30] = [
    (Scenario::Exp1, 1, 0, true, 1200, 2, 1, 0.237354895),
    (Scenario::Exp1, 1, 0, true, 2200, 2, 1, 2.530144208),
    (Scenario::Exp1, 1, 0, true, 3400, 2, 1, 4.922761880),
    (Scenario::Exp1, 1, 0, true, 2200, 0, 1, -2.994205595),
    (Scenario::Exp1, 1, 0, true, 2200, 2, 0, -2.250866851),
    (Scenario::Exp1, 1, 0, false, 1200, 2, 0, -0.534473576),
    (Scenario::Exp1, 1, 0, false, 1300, 2, 1, -1.294352806),
    (Scenario::Exp1, 1, 0, false, 3200, 2, 0, 1.793277503),
    (Scenario::Exp1, 1, 0, false, 1200, 0, 2, 1.349070016),
    (Scenario::Exp1, 1, 0, false, 2200, 2, 0, 0.028777281),
    (Scenario::Exp1Faults, 1, 0, true, 1200, 2, 1, 0.237354895),
    (Scenario::Exp1Faults, 1, 0, true, 2200, 2, 1, -0.437107364),
    (Scenario::Exp1Faults, 1, 0, true, 3400, 2, 1, 29.678207094),
    (Scenario::Exp1Faults, 1, 0, true, 2200, 0, 1, -2.994205595),
    (Scenario::Exp1Faults, 1, 0, true, 2200, 2, 0, -2.250866851),
    (Scenario::Exp1Faults, 1, 0, false, 1200, 2, 0, 24.910000896),
    (Scenario::Exp1Faults, 1, 0, false, 1300, 2, 1, 0.653608179),
    (Scenario::Exp1Faults, 1, 0, false, 3200, 2, 0, -1.297860255),
    (Scenario::Exp1Faults, 1, 0, false, 1200, 0, 2, 1.349070016),
    (Scenario::Exp1Faults, 1, 0, false, 2200, 2, 0, 0.028777281),
    (Scenario::Exp1Faults, 7, 3, true, 1200, 2, 1, -3.132641467),
    (Scenario::Exp1Faults, 7, 3, true, 2200, 2, 1, 3.070413223),
    (Scenario::Exp1Faults, 7, 3, true, 3400, 2, 1, -4.817339690),
    (Scenario::Exp1Faults, 7, 3, true, 2200, 0, 1, 3.464939858),
    (Scenario::Exp1Faults, 7, 3, true, 2200, 2, 0, 0.194886449),
    (Scenario::Exp1Faults, 7, 3, false, 1200, 2, 0, 4.753289118),
    (Scenario::Exp1Faults, 7, 3, false, 1300, 2, 1, 0.632224489),
    (Scenario::Exp1Faults, 7, 3, false, 3200, 2, 0, -2.927400260),
    (Scenario::Exp1Faults, 7, 3, false, 1200, 0, 2, 0.317461148),
    (Scenario::Exp1Faults, 7, 3, false, 2200, 2, 0, 1.402647389),
];

#[test]
fn exp1_and_exp1_faults_are_unchanged() {
    for (sc, seed, run) in [
        (Scenario::Exp1, 1, 0),
        (Scenario::Exp1Faults, 1, 0),
        (Scenario::Exp1Faults, 7, 3),
    ] {
        let ds = simulate(sc, seed, run, EPOCHS).unwrap();
        let t = truth_map(&ds);
        for p in PINNED_ERRORS
            .iter()
            .filter(|p| (p.0, p.1, p.2) == (sc, seed, run))
        {
            let (_, _, _, ub, k, i, j, want) = *p;
            let got = if ub {
                let r = ds
                    .ub
                    .iter()
                    .find(|r| (r.epoch, r.uav, r.station) == (k, i, j));
                r.unwrap().range_m - distance(&t[&(k, i)], &STATIONS_ENU[j])
            } else {
                let r = ds.uu.iter().find(|r| (r.epoch, r.uav, r.peer) == (k, i, j));
                r.unwrap().range_m - distance(&t[&(k, i)], &t[&(k, j)])
            };
            assert!((got - want).abs() < 1e-6, "{sc} {p:?}: {got}");
        }
        // Bit for bit, every row: the pre-family formula from the raw draws.
        let d = |s| Draws::new(Domain::MonteCarlo, seed, run, s);
        let (mut ub_n, mut uu_n) = (d(Stream::UbNoise), d(Stream::UuNoise));
        let (mut ub_fn, mut ub_fo) = (d(Stream::UbFaultNoise), d(Stream::UbFaultOutlier));
        let (mut uu_fn, mut uu_fo) = (d(Stream::UuFaultNoise), d(Stream::UuFaultOutlier));
        let faulted = sc == Scenario::Exp1Faults;
        let window = |k: u32, ws: &[[u32; 2]]| ws.iter().copied().find(|w| in_window(k, *w));
        let paper = |k: u32, w: [u32; 2], n: &mut Draws, o: &mut Draws, i, j| {
            let half = f64::from(w[1] - w[0]) / 2.0;
            let bias = 2.0 * (f64::from(k - w[0]) / half).min(1.0);
            let mut e = bias + 8.0 * n.normal(k, i, j);
            if o.uniform(k, i, j) < 0.05 {
                e += 20.0;
            }
            e
        };
        assert_eq!(ds.ub.len(), EPOCHS as usize * 18);
        for r in &ds.ub {
            let (k, i, b) = (r.epoch, r.uav, r.station);
            let mut want = distance(&t[&(k, i)], &STATIONS_ENU[b]) + 2.0 * ub_n.normal(k, i, b);
            if let Some(w) = window(k, &[UB_FAULT_WINDOW, CONCURRENT_WINDOW])
                && faulted
                && (i, b) == (2, 1)
            {
                want += paper(k, w, &mut ub_fn, &mut ub_fo, i, b);
            }
            assert_eq!(r.range_m.to_bits(), want.to_bits(), "{sc} {r:?}");
        }
        assert_eq!(ds.uu.len(), EPOCHS as usize * 6);
        for r in &ds.uu {
            let (k, i, j) = (r.epoch, r.uav, r.peer);
            let mut want = distance(&t[&(k, i)], &t[&(k, j)]) + 1.5 * uu_n.normal(k, i, j);
            if let Some(w) = window(k, &[UU_FAULT_WINDOW, CONCURRENT_WINDOW])
                && faulted
                && i == 2
            {
                want += paper(k, w, &mut uu_fn, &mut uu_fo, i, j);
            }
            assert_eq!(r.range_m.to_bits(), want.to_bits(), "{sc} {r:?}");
        }
    }
    // Exp. 1 stays a format-1 dataset without faults.
    let e1 = simulate(Scenario::Exp1, 1, 0, 10).unwrap();
    assert_eq!(e1.meta.format_version, 1);
    assert!(e1.meta.faults.is_empty());
}

fn twin(sc: Scenario, twin: Twin, seed: u64, run: u32) -> Dataset {
    let cfg = SimConfig {
        twin,
        ..SimConfig::default()
    };
    simulate_with(&cfg, sc, seed, run, EPOCHS).unwrap()
}

/// Whether a row (U-B: `link` = station; U-U: peer) is targeted by one of
/// `faults` at `epoch` (`None`: not), and whether every such fault is flaky.
fn targeted(faults: &[Fault], ub: bool, epoch: u32, uav: usize, link: usize) -> Option<bool> {
    faults
        .iter()
        .filter(|f| {
            let hit = if ub {
                f.target.hits_ub(uav, link)
            } else {
                f.target.hits_uu(uav, link)
            };
            hit && f.window_at(epoch).is_some()
        })
        .map(|f| matches!(f.kind, FaultKind::Flaky(_)))
        .reduce(|a, b| a && b)
}

/// The rows of `faulted` that differ from `clean` (same row set, same
/// order): each must be targeted, and every targeted non-flaky row must
/// differ.
fn faulty_rows<R: PartialEq + Copy + std::fmt::Debug>(
    faulted: &[R],
    clean: &[R],
    key: impl Fn(&R) -> (u32, usize, usize),
    is_targeted: impl Fn(u32, usize, usize) -> Option<bool>,
) -> Vec<R> {
    assert_eq!(faulted.len(), clean.len());
    let mut out = Vec::new();
    for (a, b) in faulted.iter().zip(clean) {
        let (k, i, j) = key(a);
        assert_eq!(key(a), key(b), "same row set");
        match is_targeted(k, i, j) {
            None => assert_eq!(a, b, "untargeted row changed"),
            Some(flaky) if a == b => assert!(flaky, "{a:?} not faulted"),
            Some(_) => out.push(*a),
        }
    }
    out
}

/// Spec §11's twins, for every fault family and two runs: the fault-free
/// twin differs from the faulted data only on the targeted rows inside
/// the fault windows (every non-flaky targeted row differs; flaky ones in
/// their bad blocks), with the same row set; the clairvoyant twin is the
/// faulted data minus exactly the differing rows.
#[test]
fn twins_differ_only_on_the_faulty_rows() {
    for sc in Scenario::FAULT_FAMILIES {
        for run in [0, 7] {
            let f = twin(sc, Twin::Faulted, 11, run);
            let n = twin(sc, Twin::NoFaults, 11, run);
            let d = twin(sc, Twin::DropFaulty, 11, run);
            for ds in [&f, &n, &d] {
                check_invariants(ds);
            }
            let faults = sc.faults(FaultModel::default());
            assert!(!faults.is_empty());
            assert_eq!((&f.init, &f.truth), (&n.init, &n.truth));
            assert_eq!((&f.init, &f.truth), (&d.init, &d.truth));
            assert_eq!(f.meta.periods, n.meta.periods);
            assert_eq!(f.meta.periods, d.meta.periods);
            for (ds, status) in [
                (&f, FaultStatus::Injected),
                (&n, FaultStatus::Absent),
                (&d, FaultStatus::Dropped),
            ] {
                assert_eq!(ds.meta.format_version, 2);
                let want: Vec<Fault> = faults
                    .iter()
                    .map(|x| Fault {
                        status,
                        ..x.clone()
                    })
                    .collect();
                assert_eq!(ds.meta.faults, want);
            }
            let faulty_ub = faulty_rows(
                &f.ub,
                &n.ub,
                |r| (r.epoch, r.uav, r.station),
                |k, i, j| targeted(&faults, true, k, i, j),
            );
            let drop: HashSet<(u32, usize, usize)> = faulty_ub
                .iter()
                .map(|r| (r.epoch, r.uav, r.station))
                .collect();
            let kept: Vec<UbRow> =
                f.ub.iter()
                    .filter(|r| !drop.contains(&(r.epoch, r.uav, r.station)))
                    .copied()
                    .collect();
            assert_eq!(d.ub, kept, "{sc} run {run}: clairvoyant U-B rows");
            let faulty_uu = faulty_rows(
                &f.uu,
                &n.uu,
                |r| (r.epoch, r.uav, r.peer),
                |k, i, j| targeted(&faults, false, k, i, j),
            );
            let drop: HashSet<(u32, usize, usize)> =
                faulty_uu.iter().map(|r| (r.epoch, r.uav, r.peer)).collect();
            let kept: Vec<UuRow> =
                f.uu.iter()
                    .filter(|r| !drop.contains(&(r.epoch, r.uav, r.peer)))
                    .copied()
                    .collect();
            assert_eq!(d.uu, kept, "{sc} run {run}: clairvoyant U-U rows");
            // The faulty row counts of each family (flaky: its bad blocks).
            let (ub_want, uu_want) = match sc {
                Scenario::Exp1Faults => (1000, Some(2000)),
                Scenario::FaultsRef => (500, Some(0)),
                Scenario::FaultsMulti => (1000, Some(1000)),
                _ => (800, None),
            };
            assert_eq!(faulty_ub.len(), ub_want, "{sc} run {run}");
            match uu_want {
                Some(w) => assert_eq!(faulty_uu.len(), w, "{sc} run {run}"),
                // 160 blocks of 5 epochs, p = 0.1, 2 copies: 2 * 5 * Bin(160, 0.1)
                // rows, 160 +- 114 (3 sigma).
                None => assert!(
                    (50..=280).contains(&faulty_uu.len()),
                    "{sc} run {run}: {}",
                    faulty_uu.len()
                ),
            }
        }
    }
    // The twins of a scenario without faults are the scenario itself.
    let e = twin(Scenario::Exp3, Twin::Faulted, 2, 1);
    assert_eq!(twin(Scenario::Exp3, Twin::NoFaults, 2, 1), e);
    assert_eq!(twin(Scenario::Exp3, Twin::DropFaulty, 2, 1), e);
}

type Errors<R> = Vec<(R, f64)>;

/// Faulted minus fault-free range (the injected fault error, to
/// rounding) of the rows where they differ.
fn fault_errors(sc: Scenario, seed: u64, run: u32) -> (Errors<UbRow>, Errors<UuRow>) {
    let f = twin(sc, Twin::Faulted, seed, run);
    let n = twin(sc, Twin::NoFaults, seed, run);
    let ub =
        f.ub.iter()
            .zip(&n.ub)
            .filter(|(a, b)| a != b)
            .map(|(a, b)| (*a, a.range_m - b.range_m))
            .collect();
    let uu =
        f.uu.iter()
            .zip(&n.uu)
            .filter(|(a, b)| a != b)
            .map(|(a, b)| (*a, a.range_m - b.range_m))
            .collect();
    (ub, uu)
}

#[test]
fn fault_magnitudes_match_their_kinds() {
    let (mut ref_late, mut uu_late, mut nlos) = (Vec::new(), Vec::new(), Vec::new());
    let mut flaky_epochs = 0usize;
    let runs = 4;
    for run in 0..runs {
        // faults-ref: the paper's composite fault on UAV3-BS0 only.
        let (ub, uu) = fault_errors(Scenario::FaultsRef, 3, run);
        assert!(uu.is_empty());
        assert!(ub.iter().all(|(r, _)| (r.uav, r.station) == (2, 0)));
        ref_late.extend(ub.iter().filter(|(r, _)| r.epoch >= 2250).map(|x| x.1));
        // faults-multi: exact steps on UAV1-BS1/BS2; composite on UAV2's U-U rows.
        let (ub, uu) = fault_errors(Scenario::FaultsMulti, 3, run);
        assert_eq!(ub.len(), 1000);
        for (r, e) in &ub {
            assert!((1000..1500).contains(&r.epoch) && r.uav == 0);
            let step = if r.station == 1 { 12.0 } else { 18.0 };
            assert!((e - step).abs() < 1e-8, "{r:?} {e}");
        }
        assert!(
            uu.iter()
                .all(|(r, _)| r.uav == 1 && (2500..3000).contains(&r.epoch))
        );
        uu_late.extend(uu.iter().filter(|(r, _)| r.epoch >= 2750).map(|x| x.1));
        // faults-nlos.
        let (ub, uu) = fault_errors(Scenario::FaultsNlos, 3, run);
        assert_eq!(ub.len(), 800);
        assert!(ub.iter().all(|(r, _)| (r.uav, r.station) == (1, 5)));
        nlos.push(ub.iter().map(|x| x.1).collect::<Vec<f64>>());
        let mut bad: HashMap<(u32, usize), f64> = HashMap::new();
        for (r, e) in &uu {
            assert!((e - 25.0).abs() < 1e-8, "{r:?} {e}");
            assert!((2400..3200).contains(&r.epoch));
            assert!([(0, 2), (2, 0)].contains(&(r.uav, r.peer)), "{r:?}");
            bad.insert((r.epoch, r.uav), *e);
        }
        for &(k, i) in bad.keys() {
            // Both copies together, in whole blocks of 5 from the window start.
            assert!(bad.contains_key(&(k, 2 - i)), "copy of {k} {i}");
            let start = 2400 + (k - 2400) / 5 * 5;
            assert!((start..start + 5).all(|e| bad.contains_key(&(e, i))));
        }
        flaky_epochs += bad.len() / 2;
    }
    // Composite, second half of the window: mean 2 + 0.05 * 20 = 3 m, std
    // sqrt(8^2 + 0.0475 * 20^2) = 9.1 m; 1000 samples: std of the mean 0.29 m.
    let (m, s) = mean_std(&ref_late);
    assert!(
        (m - 3.0).abs() < 1.0 && (s - 9.1).abs() < 0.8,
        "ref {m} {s}"
    );
    assert!(
        ref_late.iter().filter(|e| **e > 25.0).count() > 5,
        "outliers"
    );
    let (m, s) = mean_std(&uu_late);
    assert!((m - 3.0).abs() < 1.0 && (s - 9.1).abs() < 0.8, "uu {m} {s}");
    // NLOS: the bias within [4, 12] m, slowly varying and varying; spikes
    // +25 m on top at 3 % (3200 epochs: std of the rate 0.003).
    let mut spikes = 0usize;
    for e in &nlos {
        let bias: Vec<f64> = e.iter().copied().filter(|x| *x < 20.0).collect();
        spikes += e.len() - bias.len();
        assert!(bias.iter().all(|b| (4.0 - 1e-8..=12.0 + 1e-8).contains(b)));
        let lo = bias.iter().copied().fold(f64::MAX, f64::min);
        let hi = bias.iter().copied().fold(f64::MIN, f64::max);
        assert!(hi - lo > 1.0, "the bias changes: {lo} {hi}");
        for x in e.iter().filter(|x| **x >= 20.0) {
            assert!((29.0 - 1e-8..=37.0 + 1e-8).contains(x), "spike {x}");
        }
        // Consecutive epochs without spikes: at most 0.046 m apart.
        for w in e.windows(2) {
            if w[0] < 20.0 && w[1] < 20.0 {
                assert!((w[1] - w[0]).abs() < 0.047, "{w:?}");
            }
        }
    }
    let rate = spikes as f64 / (800.0 * f64::from(runs));
    assert!((rate - 0.03).abs() < 0.012, "spike rate {rate}");
    // Flaky: 10 % of the epochs in 640 blocks: std of the rate 0.012.
    let rate = flaky_epochs as f64 / (800.0 * f64::from(runs));
    assert!((rate - 0.1).abs() < 0.04, "flaky rate {rate}");
}

#[test]
fn fault_family_periods_and_names() {
    assert_eq!(
        Scenario::FAULT_FAMILIES.map(Scenario::name),
        ["exp1-faults", "faults-ref", "faults-multi", "faults-nlos"]
    );
    assert_eq!(Scenario::ALL[4..], Scenario::FAULT_FAMILIES);
    for s in Scenario::ALL {
        assert_eq!(s.is_fault_family(), !s.fault_windows().is_empty());
        assert_eq!(
            s.is_fault_family(),
            !s.faults(FaultModel::default()).is_empty()
        );
    }
    let spelled = |s: Scenario| -> Vec<String> {
        s.fault_periods().iter().map(ToString::to_string).collect()
    };
    assert_eq!(spelled(Scenario::FaultsRef), ["f-ref"]);
    assert_eq!(spelled(Scenario::FaultsMulti), ["f-2st", "f-uu"]);
    assert_eq!(spelled(Scenario::FaultsNlos), ["f-nlos", "f-link"]);
    assert_eq!(
        spelled(Scenario::Exp1Faults),
        ["uu-fault", "ub-fault", "concurrent"]
    );
    for s in Scenario::FAULT_FAMILIES {
        let ws = s.fault_windows();
        // >= 500 epochs, after epoch 600, inside 4000, in order, not overlapping.
        for (i, (_, w)) in ws.iter().enumerate() {
            assert!(
                w[1] - w[0] >= 500 && w[0] >= 600 && w[1] <= 4000,
                "{s} {w:?}"
            );
            if i > 0 {
                assert!(ws[i - 1].1[1] <= w[0], "{s}");
            }
        }
        // Every fault lies inside a named window.
        for f in s.faults(FaultModel::default()) {
            for w in &f.epochs {
                assert!(ws.iter().any(|(_, n)| n[0] <= w[0] && w[1] <= n[1]), "{s}");
            }
        }
        let p = periods(s, EPOCHS);
        let names: Vec<&str> = p.iter().map(|x| x.name.as_str()).collect();
        let fault_periods = spelled(s);
        let mut want = vec!["normal"];
        want.extend(fault_periods.iter().map(String::as_str));
        want.push("post-convergence");
        assert_eq!(names, want, "{s}");
        assert!(p.iter().all(|x| x.uav.is_none()));
        // normal is the complement of the fault windows.
        for k in 0..EPOCHS {
            let in_fault = ws.iter().any(|(_, w)| in_window(k, *w));
            let in_normal = p[0].epochs.iter().any(|w| in_window(k, *w));
            assert_eq!(in_normal, !in_fault, "{s} {k}");
        }
    }
    let p = periods(Scenario::FaultsNlos, EPOCHS);
    assert_eq!(p[0].epochs, vec![[0, 1000], [1800, 2400], [3200, 4000]]);
    // The Monte Carlo's list of fault period names is the families'.
    let names: Vec<PeriodName> = Scenario::FAULT_FAMILIES
        .iter()
        .flat_map(|s| s.fault_periods())
        .collect();
    assert_eq!(names, PeriodName::FAULT_WINDOWS);
    // The reference station of faults-ref is the dataset's reference.
    let ds = simulate(Scenario::FaultsRef, 1, 0, 10).unwrap();
    assert_eq!(ds.site.reference, REF_FAULT_STATION);
}
