//! Tests of the height aid (`--baro`, `alt.csv`), the time-tagged ranges
//! (`--jitter-ms`, `t_meas_s`) and the lowalt scenario.

use std::path::{Path, PathBuf};

use nalgebra::{Matrix3, Vector3};

use super::tests::check_invariants;
use super::*;
use crate::dataset::*;
use crate::sim::site::{STATIONS_ENU, distance};
use crate::sim::trajectory::{self, DEFAULT_EPOCHS, RATE_HZ, RoutePlan, UAVS};

/// A scratch directory removed on drop.
struct Scratch(PathBuf);

impl Scratch {
    fn new(name: &str) -> Self {
        let dir = std::env::temp_dir().join(format!("dgcc-aids-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        Scratch(dir)
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

fn files(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut v: Vec<(String, Vec<u8>)> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| {
            let e = e.unwrap();
            (
                e.file_name().to_string_lossy().into_owned(),
                std::fs::read(e.path()).unwrap(),
            )
        })
        .collect();
    v.sort();
    v
}

fn with(baro: Option<BaroModel>, jitter_ms: f64) -> SimConfig {
    SimConfig {
        baro,
        jitter_ms,
        ..SimConfig::default()
    }
}

fn mean_var(x: &[f64]) -> (f64, f64) {
    let n = x.len() as f64;
    let m = x.iter().sum::<f64>() / n;
    (
        m,
        x.iter().map(|e| (e - m) * (e - m)).sum::<f64>() / (n - 1.0),
    )
}

// ------------------------------------------------------------ switches off

/// With both switches off (the default), a dataset has no height rows, no
/// time tag and the format version of before; the other files do not move
/// when the barometer is switched on.
#[test]
fn the_barometer_changes_no_other_file() {
    let s = Scratch::new("baro-files");
    for sc in [
        Scenario::Exp1,
        Scenario::Exp3,
        Scenario::Exp4,
        Scenario::FaultsNlos,
    ] {
        let off = simulate_with(&SimConfig::default(), sc, 4, 2, 300).unwrap();
        assert!(off.alt.is_none(), "{sc}");
        assert!(off.ub.iter().all(|r| r.t_meas_s.is_none()), "{sc}");
        assert!(off.uu.iter().all(|r| r.t_meas_s.is_none()), "{sc}");
        let version = if sc.is_fault_family() { 2 } else { 1 };
        assert_eq!(off.meta.format_version, version, "{sc}");
        let on = simulate_with(&with(Some(BaroModel::default()), 0.0), sc, 4, 2, 300).unwrap();
        check_invariants(&on);
        assert_eq!(
            on.meta.format_version, version,
            "{sc}: alt.csv needs no version"
        );
        assert_eq!(on.alt.as_ref().map(Vec::len), Some(300 * UAVS), "{sc}");
        let (a, b) = (s.0.join(format!("{sc}-off")), s.0.join(format!("{sc}-on")));
        write_dataset(&off, &a).unwrap();
        write_dataset(&on, &b).unwrap();
        let mut fa = files(&a);
        let mut fb = files(&b);
        let alt = fb.iter().position(|f| f.0 == "alt.csv").expect("alt.csv");
        fb.remove(alt);
        assert_eq!(fa.len(), fb.len(), "{sc}");
        for (x, y) in fa.iter_mut().zip(&fb) {
            assert!(x == y, "{sc}: {} differs with --baro", x.0);
        }
        assert_eq!(read_dataset(&b).unwrap(), on, "{sc}: round trip");
        // Jitter 0 is off: the same bytes as the default.
        let zero = simulate_with(&with(None, 0.0), sc, 4, 2, 300).unwrap();
        assert_eq!(zero, off, "{sc}");
    }
}

// ------------------------------------------------------------ barometer

#[test]
fn barometer_rows_are_deterministic_and_shared_between_scenarios() {
    let cfg = with(Some(BaroModel::default()), 0.0);
    let a = simulate_with(&cfg, Scenario::Exp1, 5, 1, 200).unwrap();
    let b = simulate_with(&cfg, Scenario::Exp1, 5, 1, 200).unwrap();
    assert_eq!(a, b);
    // Common random numbers: another scenario on the same truth (Exp. 3
    // loses range rows, a fault family adds faults) has the same heights.
    for sc in [Scenario::Exp3, Scenario::Exp1Faults] {
        assert_eq!(
            simulate_with(&cfg, sc, 5, 1, 200).unwrap().alt,
            a.alt,
            "{sc}"
        );
    }
    // Another run or seed draws other heights.
    for (seed, run) in [(5, 2), (6, 1)] {
        let c = simulate_with(&cfg, Scenario::Exp1, seed, run, 200).unwrap();
        let (x, y) = (a.alt.as_ref().unwrap(), c.alt.as_ref().unwrap());
        assert!(
            x.iter().zip(y).all(|(p, q)| p.u_m != q.u_m),
            "seed {seed} run {run}"
        );
    }
    // Rows: every UAV at every epoch, at the epoch's time, std_m the noise's.
    let alt = a.alt.as_ref().unwrap();
    let truth = a.truth.as_ref().unwrap();
    assert_eq!(alt.len(), truth.len());
    for (h, t) in alt.iter().zip(truth) {
        assert_eq!((h.epoch, h.t_s, h.uav), (t.epoch, t.t_s, t.uav));
        assert_eq!(h.std_m, 1.0);
        assert!((h.u_m - t.state.pos[2]).abs() < 25.0, "{h:?} {t:?}");
    }
}

/// The barometer's statistics against its model (`BaroModel::default`: 3 m
/// initial bias, 0.05 m/sqrt(s) walk, 1 m noise), each bound about five
/// standard errors of the estimate for its sample size.
#[test]
fn barometer_bias_and_noise_statistics() {
    let m = BaroModel::default();
    let dt = 1.0 / RATE_HZ;
    let truth = trajectory::generate(&RoutePlan::paper(), 4000).unwrap();
    let err = |rows: &[AltRow], k: usize, i: usize| {
        rows[k * UAVS + i].u_m - truth[k * UAVS + i].state.pos[2]
    };

    // 1. White noise: e(k) - e(k-1) = walk increment + n(k) - n(k-1), of
    // variance 2 sigma^2 + walk^2 dt = 2.00025 m^2. An MA(1) series:
    // the sample variance over N has relative std sqrt(3 / N).
    let mut d = Vec::new();
    for run in 0..20 {
        let rows = alt_rows(&m, &truth, 11, run).unwrap();
        for i in 0..UAVS {
            for k in 1..4000 {
                d.push(err(&rows, k, i) - err(&rows, k - 1, i));
            }
        }
    }
    let want = 2.0 * m.noise_std_m.powi(2) + m.bias_walk_m_per_sqrt_s.powi(2) * dt;
    let (_, var) = mean_var(&d);
    let rel = 5.0 * (3.0 / d.len() as f64).sqrt();
    eprintln!("baro lag-1 variance {var:.4} (model {want:.5}, bound +-{rel:.4} relative)");
    assert!((var / want - 1.0).abs() < rel, "{var}");

    // 2. Initial bias plus noise at epoch 0: N(0, 3^2 + 1^2) over
    // 2000 runs x 3 UAVs; mean std sqrt(10 / N), variance relative std
    // sqrt(2 / (N - 1)).
    let first = &truth[..UAVS];
    let mut e0 = Vec::new();
    for run in 0..2000 {
        let rows = alt_rows(&m, first, 11, run).unwrap();
        e0.extend((0..UAVS).map(|i| rows[i].u_m - first[i].state.pos[2]));
    }
    let n = e0.len() as f64;
    let want = m.bias0_std_m.powi(2) + m.noise_std_m.powi(2);
    let (mean, var) = mean_var(&e0);
    eprintln!("baro epoch-0 error: mean {mean:.4}, variance {var:.3} (model 0, {want})");
    assert!(mean.abs() < 5.0 * (want / n).sqrt(), "{mean}");
    assert!(
        (var / want - 1.0).abs() < 5.0 * (2.0 / (n - 1.0)).sqrt(),
        "{var}"
    );

    // 3. Random walk: the mean error over epochs [L, L + W) minus that over
    // [0, W), W = 100, L = 3900. Increment j (into epoch j) enters every
    // epoch k >= j, so it weighs c_j = fB(j) - fA(j), f the share of the
    // window's epochs at or after j: variance walk^2 dt sum c_j^2, plus
    // 2 sigma^2 / W from the noise.
    let (w, l) = (100usize, 3900usize);
    let share = |j: usize, lo: usize| (lo + w).saturating_sub(j.max(lo)) as f64 / w as f64;
    let sum_c2: f64 = (1..l + w)
        .map(|j| (share(j, l) - share(j, 0)).powi(2))
        .sum();
    let want =
        m.bias_walk_m_per_sqrt_s.powi(2) * dt * sum_c2 + 2.0 * m.noise_std_m.powi(2) / w as f64;
    let mut diff = Vec::new();
    for run in 0..1000 {
        let rows = alt_rows(&m, &truth, 12, run).unwrap();
        for i in 0..UAVS {
            let mean_of =
                |lo: usize| (lo..lo + w).map(|k| err(&rows, k, i)).sum::<f64>() / w as f64;
            diff.push(mean_of(l) - mean_of(0));
        }
    }
    let n = diff.len() as f64;
    let (mean, var) = mean_var(&diff);
    eprintln!(
        "baro drift over {} s: mean {mean:.4}, variance {var:.4} (model 0, {want:.4}; sum c^2 = {sum_c2:.1})",
        l as f64 * dt
    );
    assert!(mean.abs() < 5.0 * (want / n).sqrt(), "{mean}");
    assert!(
        (var / want - 1.0).abs() < 5.0 * (2.0 / (n - 1.0)).sqrt(),
        "{var}"
    );
    // Without the walk the drift is the noise's alone.
    let still = BaroModel {
        bias_walk_m_per_sqrt_s: 0.0,
        ..m
    };
    let rows = alt_rows(&still, &truth, 12, 0).unwrap();
    let e = |k| err(&rows, k, 0);
    let bias_then = |lo: usize| (lo..lo + 4 * w).map(e).sum::<f64>() / (4 * w) as f64;
    assert!((bias_then(3600) - bias_then(0)).abs() < 5.0 * (2.0 / (4.0 * w as f64)).sqrt());
}

#[test]
fn barometer_model_domain() {
    let ok = BaroModel::default();
    assert!(ok.check().is_ok());
    for bad in [
        BaroModel {
            noise_std_m: 0.0,
            ..ok
        },
        BaroModel {
            noise_std_m: f64::NAN,
            ..ok
        },
        BaroModel {
            bias0_std_m: -1.0,
            ..ok
        },
        BaroModel {
            bias_walk_m_per_sqrt_s: f64::INFINITY,
            ..ok
        },
    ] {
        assert!(bad.check().is_err(), "{bad:?}");
        let cfg = with(Some(bad), 0.0);
        assert!(matches!(
            simulate_with(&cfg, Scenario::Exp1, 1, 0, 10),
            Err(SimError::BadParameter(_))
        ));
    }
    // Truth whose time does not increase for a UAV.
    let mut truth = trajectory::generate(&RoutePlan::paper(), 3).unwrap();
    truth[UAVS].t_s = truth[0].t_s;
    assert!(alt_rows(&ok, &truth, 1, 0).is_err());
}

// ------------------------------------------------------------ time tags

/// The true distance at `t` from UAV `i` to station position `s` (`Ok`) or
/// to UAV `j` (`Err(j)`), by an interpolant independent of the simulator's
/// ([`super::track`] interpolates positions): the cubic Hermite of the
/// scalar distance and its rate (from the epochs' positions and
/// velocities) over the truth interval holding `t`, or the nearest one. Both
/// are fourth order; inside the truth's span they agree to about 1e-6 m.
fn range_at(truth: &[TruthRow], t: f64, i: usize, other: Result<[f64; 3], usize>) -> f64 {
    let epochs = truth.len() / UAVS;
    let k0 = ((t * RATE_HZ).floor().max(0.0) as usize).min(epochs - 2);
    let dist_rate = |k: usize| {
        let a = &truth[k * UAVS + i].state;
        let (q, vq) = match other {
            Ok(s) => (s, [0.0; 3]),
            Err(j) => (truth[k * UAVS + j].state.pos, truth[k * UAVS + j].state.vel),
        };
        let dist = distance(&a.pos, &q);
        let rate = (0..3)
            .map(|x| (a.pos[x] - q[x]) * (a.vel[x] - vq[x]))
            .sum::<f64>()
            / dist;
        (dist, rate)
    };
    let (t0, t1) = (truth[k0 * UAVS].t_s, truth[(k0 + 1) * UAVS].t_s);
    let h = t1 - t0;
    let s = (t - t0) / h;
    let ((d0, r0), (d1, r1)) = (dist_rate(k0), dist_rate(k0 + 1));
    (2.0 * s.powi(3) - 3.0 * s * s + 1.0) * d0
        + (s.powi(3) - 2.0 * s * s + s) * h * r0
        + (-2.0 * s.powi(3) + 3.0 * s * s) * d1
        + (s.powi(3) - s * s) * h * r1
}

/// Every range tagged within J of its epoch, the offsets uniform on
/// [-J, +J] (mean 0 with std sqrt(J^2 / 3N), variance J^2 / 3 with std
/// sqrt(4 J^4 / 45 N); bounds five of them), format version 3, whatever
/// else the dataset declares.
#[test]
fn jitter_tags_every_range_uniformly_within_j() {
    let j_ms = 40.0;
    let ds = simulate_with(&with(None, j_ms), Scenario::Exp1, 3, 0, 400).unwrap();
    check_invariants(&ds);
    assert_eq!(ds.meta.format_version, TIME_TAGS_FORMAT_VERSION);
    let mut u = Vec::new();
    for (t_meas, t_s) in ds
        .ub
        .iter()
        .map(|r| (r.t_meas_s, r.t_s))
        .chain(ds.uu.iter().map(|r| (r.t_meas_s, r.t_s)))
    {
        let t = t_meas.expect("every row tagged");
        assert!((t - t_s).abs() <= j_ms / 1000.0, "{t} {t_s}");
        u.push((t - t_s) / (j_ms / 1000.0));
    }
    assert_eq!(u.len(), 400 * (18 + 6));
    let n = u.len() as f64;
    let (mean, var) = mean_var(&u);
    eprintln!("jitter / J: mean {mean:.4}, variance {var:.4} (model 0, 1/3) over {n} rows");
    assert!(mean.abs() < 5.0 * (1.0 / (3.0 * n)).sqrt(), "{mean}");
    assert!(
        (var - 1.0 / 3.0).abs() < 5.0 * (4.0 / (45.0 * n)).sqrt(),
        "{var}"
    );
    // The copies of one link have their own times.
    let t = |i, j| {
        ds.uu
            .iter()
            .find(|r| (r.epoch, r.uav, r.peer) == (7, i, j))
            .unwrap()
            .t_meas_s
    };
    assert_ne!(t(0, 1), t(1, 0));
    // A fault family with time tags is version 3 (which holds its faults).
    let f = simulate_with(&with(None, j_ms), Scenario::Exp1Faults, 3, 0, 50).unwrap();
    assert_eq!(f.meta.format_version, 3);
    assert!(!f.meta.faults.is_empty());
    f.validate().unwrap();
}

/// Without noise, a jittered range is the true distance at its own time:
/// within 1e-6 m of an independent interpolant inside the truth's span
/// (each is within 3.4e-7 m of the truth there, `super::track`), 1e-4 m
/// where both extrapolate (before the first and after the last epoch,
/// 2.2e-5 m each), while the jitter moved the ranges by metres (up to 95 m/s x
/// 0.1 s radially).
#[test]
fn jittered_ranges_are_the_truth_at_t_meas() {
    let cfg = SimConfig {
        sigma_ub_m: 0.0,
        sigma_uu_m: 0.0,
        ..with(None, 100.0)
    };
    let epochs = 1200;
    let ds = simulate_with(&cfg, Scenario::Exp1, 8, 0, epochs).unwrap();
    let truth = ds.truth.as_ref().unwrap();
    let t_end = truth.last().unwrap().t_s;
    let (mut worst, mut worst_edge) = (0.0f64, 0.0f64);
    let mut check = |t: f64, range: f64, want: f64| {
        let e = (range - want).abs();
        if (0.0..=t_end).contains(&t) {
            worst = worst.max(e);
        } else {
            worst_edge = worst_edge.max(e);
        }
    };
    for r in &ds.ub {
        let t = r.t_meas_s.unwrap();
        check(
            t,
            r.range_m,
            range_at(truth, t, r.uav, Ok(STATIONS_ENU[r.station])),
        );
    }
    for r in &ds.uu {
        let t = r.t_meas_s.unwrap();
        check(t, r.range_m, range_at(truth, t, r.uav, Err(r.peer)));
    }
    // How far the jitter moved the ranges from those at the epoch.
    let plain = simulate_with(
        &SimConfig {
            jitter_ms: 0.0,
            ..cfg
        },
        Scenario::Exp1,
        8,
        0,
        epochs,
    )
    .unwrap();
    let shift: Vec<f64> = ds
        .ub
        .iter()
        .zip(&plain.ub)
        .map(|(a, b)| (a.range_m - b.range_m).abs())
        .collect();
    let mean_shift = shift.iter().sum::<f64>() / shift.len() as f64;
    eprintln!(
        "jittered ranges vs an independent interpolant: worst {worst:.2e} m inside, {worst_edge:.2e} m at the ends; mean shift by the jitter {mean_shift:.2} m"
    );
    assert!(worst < 1e-6, "{worst}");
    assert!(worst_edge < 1e-4, "{worst_edge}");
    assert!(mean_shift > 1.0, "{mean_shift}");
}

/// The jitter changes the ranges' times only: the same rows (loss and
/// faults included), the same noise draw on each (range minus the true
/// distance at its time equals the untagged row's), the same truth,
/// init and heights; deterministic per (seed, run).
#[test]
fn jitter_keeps_rows_noise_and_truth() {
    for sc in [Scenario::Exp3, Scenario::Exp1Faults] {
        let base = with(Some(BaroModel::default()), 0.0);
        let jit = with(Some(BaroModel::default()), 25.0);
        let (a, b) = (
            simulate_with(&base, sc, 2, 3, 600).unwrap(),
            simulate_with(&jit, sc, 2, 3, 600).unwrap(),
        );
        assert_eq!(
            b,
            simulate_with(&jit, sc, 2, 3, 600).unwrap(),
            "{sc}: deterministic"
        );
        assert_eq!(
            (&a.truth, &a.init, &a.alt),
            (&b.truth, &b.init, &b.alt),
            "{sc}"
        );
        assert_eq!(a.meta.faults, b.meta.faults, "{sc}");
        assert_eq!(a.ub.len(), b.ub.len(), "{sc}");
        assert_eq!(a.uu.len(), b.uu.len(), "{sc}");
        let truth = a.truth.as_ref().unwrap();
        let mut worst = 0.0f64;
        for (x, y) in a.ub.iter().zip(&b.ub) {
            assert_eq!((x.epoch, x.uav, x.station), (y.epoch, y.uav, y.station));
            let s = Ok(STATIONS_ENU[x.station]);
            let noise_a = x.range_m - range_at(truth, x.t_s, x.uav, s);
            let noise_b = y.range_m - range_at(truth, y.t_meas(), y.uav, s);
            worst = worst.max((noise_a - noise_b).abs());
        }
        for (x, y) in a.uu.iter().zip(&b.uu) {
            assert_eq!((x.epoch, x.uav, x.peer), (y.epoch, y.uav, y.peer));
            let noise_a = x.range_m - range_at(truth, x.t_s, x.uav, Err(x.peer));
            let noise_b = y.range_m - range_at(truth, y.t_meas(), y.uav, Err(y.peer));
            worst = worst.max((noise_a - noise_b).abs());
        }
        assert!(worst < 1e-4, "{sc}: {worst}");
        // Another run draws other times.
        let c = simulate_with(&jit, sc, 2, 4, 600).unwrap();
        assert!(
            b.ub.iter()
                .zip(&c.ub)
                .all(|(x, y)| x.t_meas_s != y.t_meas_s),
            "{sc}"
        );
    }
}

#[test]
fn jitter_domain_and_the_replay_redraw() {
    for bad in [-1.0, 100.001, f64::NAN, f64::INFINITY] {
        assert!(
            matches!(
                simulate_with(&with(None, bad), Scenario::Exp1, 1, 0, 10),
                Err(SimError::BadParameter(_))
            ),
            "{bad}"
        );
    }
    // One epoch period is the largest jitter, and validates (the dataset
    // rule allows one period).
    let ds = simulate_with(&with(None, 100.0), Scenario::Exp1, 1, 0, 30).unwrap();
    ds.validate().unwrap();
    // The replay Monte Carlo's redraw of time-tagged U-U rows is the
    // simulator's: with the dataset's seed and run, bit for bit.
    let truth = ds.truth.as_ref().unwrap();
    let again = replay::redraw_uu(&ds, truth, 1, 0, &[]).unwrap();
    assert_eq!(again, ds.uu);
    let other = replay::redraw_uu(&ds, truth, 1, 1, &[]).unwrap();
    assert!(
        other
            .iter()
            .zip(&ds.uu)
            .all(|(a, b)| a.t_meas_s == b.t_meas_s && a.range_m != b.range_m)
    );
}

// ------------------------------------------------------------ lowalt

#[test]
fn lowalt_is_registered_beside_the_protocol() {
    assert_eq!(Scenario::from_name("lowalt"), Ok(Scenario::Lowalt));
    assert_eq!("lowalt".parse::<Scenario>(), Ok(Scenario::Lowalt));
    assert_eq!(Scenario::Lowalt.to_string(), "lowalt");
    for s in Scenario::REGISTERED {
        assert_eq!(Scenario::from_name(s.name()), Ok(s));
    }
    assert_eq!(Scenario::REGISTERED[..8], Scenario::ALL);
    assert!(!Scenario::ALL.contains(&Scenario::Lowalt));
    assert!(!Scenario::Lowalt.is_fault_family());
    assert!(!Scenario::Lowalt.has_loss() && !Scenario::Lowalt.has_mask());
    assert!(Scenario::Lowalt.faults(FaultModel::default()).is_empty());
    let e = Scenario::from_name("low").unwrap_err().to_string();
    assert!(e.contains("lowalt"), "{e}");
}

/// The site: six near-coplanar stations (heights 39-61 m, within 11 m of
/// 50 m, so within 20 m of one height); the UAVs 300-500 m above every
/// station throughout (paper route, 4200 epochs); the horizontal track,
/// velocities, noise and row set those of Exp. 1, bit for bit.
#[test]
fn lowalt_flies_low_over_a_flat_site() {
    let low = simulate(Scenario::Lowalt, 1, 0, DEFAULT_EPOCHS).unwrap();
    let e1 = simulate(Scenario::Exp1, 1, 0, DEFAULT_EPOCHS).unwrap();
    check_invariants(&low);
    assert_eq!(low.meta.name, "lowalt");
    assert_eq!(low.meta.format_version, 1);
    assert_eq!(low.site, e1.site);
    let h: Vec<f64> = low.site.stations.iter().map(|s| s.enu[2]).collect();
    let (lo, hi) = (
        h.iter().copied().fold(f64::MAX, f64::min),
        h.iter().copied().fold(f64::MIN, f64::max),
    );
    assert_eq!(h.len(), 6);
    assert!(hi - lo <= 40.0, "{h:?}");
    assert!(h.iter().all(|x| (x - 50.0).abs() <= 11.0), "{h:?}");
    let (mut above_min, mut above_max) = (f64::MAX, f64::MIN);
    for (r, q) in low
        .truth
        .as_ref()
        .unwrap()
        .iter()
        .zip(e1.truth.as_ref().unwrap())
    {
        assert_eq!((r.epoch, r.uav, r.t_s), (q.epoch, q.uav, q.t_s));
        assert_eq!(r.state.pos[..2], q.state.pos[..2]);
        assert_eq!(r.state.vel, q.state.vel);
        assert!((q.state.pos[2] - r.state.pos[2] - LOWALT_DROP_M).abs() < 1e-9);
        above_min = above_min.min(r.state.pos[2] - hi);
        above_max = above_max.max(r.state.pos[2] - lo);
    }
    eprintln!("lowalt: UAVs {above_min:.1}-{above_max:.1} m above the stations");
    assert!(
        above_min >= 300.0 && above_max <= 500.0,
        "{above_min} {above_max}"
    );
    // The rows of Exp. 1 (no loss, no mask), with Exp. 1's noise draws.
    assert_eq!(low.ub.len(), e1.ub.len());
    assert_eq!(low.uu.len(), e1.uu.len());
    assert_eq!(low.init.as_ref().unwrap().len(), UAVS);
    let noise = |ds: &Dataset, r: &UbRow| {
        let t = &ds.truth.as_ref().unwrap()[r.epoch as usize * UAVS + r.uav];
        r.range_m - distance(&t.state.pos, &STATIONS_ENU[r.station])
    };
    for (a, b) in low.ub.iter().zip(&e1.ub).step_by(97) {
        assert_eq!((a.epoch, a.uav, a.station), (b.epoch, b.uav, b.station));
        assert!((noise(&low, a) - noise(&e1, b)).abs() < 1e-6);
    }
    // The periods of Exp. 1.
    assert_eq!(low.meta.periods, e1.meta.periods);
}

/// Position dilution of the single differences of one UAV-epoch, unit
/// range noise, SD covariance `I + 1 1^T` (§3): (horizontal, vertical).
fn dop(p: &[f64; 3], site: &Site) -> (f64, f64) {
    let unit = |s: &[f64; 3]| {
        let d = Vector3::new(p[0] - s[0], p[1] - s[1], p[2] - s[2]);
        d / d.norm()
    };
    let refs = site
        .stations
        .iter()
        .find(|s| s.id == site.reference)
        .unwrap();
    let u0 = unit(&refs.enu);
    let rows: Vec<Vector3<f64>> = site
        .stations
        .iter()
        .filter(|s| s.id != site.reference)
        .map(|s| unit(&s.enu) - u0)
        .collect();
    let n = rows.len() as f64;
    // (I + 1 1^T)^-1 = I - 1 1^T / (1 + n).
    let sum: Vector3<f64> = rows.iter().sum();
    let mut info = Matrix3::zeros();
    for h in &rows {
        info += h * h.transpose();
    }
    info -= sum * sum.transpose() / (1.0 + n);
    let cov = info.try_inverse().unwrap();
    ((cov[(0, 0)] + cov[(1, 1)]).sqrt(), cov[(2, 2)].sqrt())
}

fn median(mut x: Vec<f64>) -> f64 {
    x.sort_by(f64::total_cmp);
    x[x.len() / 2]
}

/// Why lowalt is a height-aid study: from the ranges alone (one epoch's
/// single differences) its vertical dilution is about 40 times its
/// horizontal one (Exp. 1: 4 times), and about 10 times Exp. 1's, while
/// the horizontal stays as Exp. 1's (measured medians: HDOP 1.29 / 1.23,
/// VDOP 5.26 / 50.0; asserted with margin).
#[test]
fn lowalt_hides_the_vertical_from_the_ranges() {
    let truth = trajectory::generate(&RoutePlan::paper(), DEFAULT_EPOCHS).unwrap();
    let site = Scenario::Exp1.site();
    let measure = |sc: Scenario| {
        let flown = sc.fly(truth.clone());
        let (h, v): (Vec<f64>, Vec<f64>) = flown
            .iter()
            .filter(|r| r.epoch >= POST_CONVERGENCE_EPOCH)
            .map(|r| dop(&r.state.pos, &site))
            .unzip();
        (median(h), median(v))
    };
    let (h1, v1) = measure(Scenario::Exp1);
    let (hl, vl) = measure(Scenario::Lowalt);
    eprintln!(
        "single-difference DOP, median over UAV-epochs >= 300: exp1 HDOP {h1:.2} VDOP {v1:.2}; lowalt HDOP {hl:.2} VDOP {vl:.1}"
    );
    assert!(vl > 30.0 * hl && v1 < 6.0 * h1, "{h1} {v1} {hl} {vl}");
    assert!(vl > 7.0 * v1, "{v1} {vl}");
    assert!(hl < 1.2 * h1 && h1 < 1.2 * hl, "{h1} {hl}");
}

/// The Monte Carlo path: a task of lowalt on the shared route truth flies
/// low, and runs.
#[test]
fn lowalt_runs_in_the_monte_carlo() {
    use crate::montecarlo::{Candidate, McOptions, monte_carlo, scenario_task};
    let truth = trajectory::generate(&RoutePlan::paper(), 400).unwrap();
    let cfg = with(Some(BaroModel::default()), 20.0);
    let variants = vec![Candidate {
        name: "d-ekf".into(),
        algo: dgcc_core::Algorithm::DEkf,
        params: dgcc_core::Params::default(),
        mode: Default::default(),
    }];
    let task = scenario_task(Scenario::Lowalt, &truth, 5, cfg, variants).unwrap();
    assert_eq!(task.name, "lowalt");
    assert!(task.grid.truth.iter().all(|p| p[2] > 400.0 && p[2] < 500.0));
    // Run k is simulate_on_truth(cfg, lowalt, truth, seed, k): heights and
    // time tags included.
    let ds = simulate_on_truth(&cfg, Scenario::Lowalt, truth.clone(), 5, 1).unwrap();
    assert!(ds.alt.is_some() && ds.meta.format_version == 3);
    let opts = McOptions {
        runs: 2,
        jobs: 1,
        progress: false,
    };
    let accs = monte_carlo(std::slice::from_ref(&task), &opts, None).unwrap();
    assert_eq!(accs[0][0].runs, 2);
    assert!(accs[0][0].sum_sq.iter().all(|x| x.is_finite()));
}
