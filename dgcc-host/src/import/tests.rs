//! Tests of `dgcc import` on logs generated here: straight flights (so
//! every range and truth value is known exactly), tags with their own
//! phases (asynchronous, sequential two-way ranging), two tags per UAV.

use std::fmt::Write as _;

use super::*;
use crate::dataset::{AltRow, UbRow, UuRow};

/// The logger's time of the flight's start, s.
const T0: f64 = 5000.0;
/// Tags of UAVs 0, 1, 2; stations 0..6 have log ids 100..106.
const TAGS: [&[u64]; 3] = [&[11, 12], &[21, 22], &[31]];
const IDS: &str = "\
# the test flight's id map
[[uav]]
uav = 0
tags = [11, 12]

[[uav]]
uav = 1
tags = [21, 22]

[[uav]]
uav = 2
tags = [31]

[[station]]
station = 0
log_id = 100
[[station]]
station = 1
log_id = 101
[[station]]
station = 2
log_id = 102
[[station]]
station = 3
log_id = 103
[[station]]
station = 4
log_id = 104
[[station]]
station = 5
log_id = 105
";

fn site_csv() -> String {
    let mut s = String::from("station,e_m,n_m,u_m,reference\n");
    for (i, p) in dgcc_core::SPEC_SITE_ENU.iter().enumerate() {
        let _ = writeln!(s, "{i},{},{},{},{}", p[0], p[1], p[2], u8::from(i == 0));
    }
    s
}

/// UAV `uav`'s position at time `t`: a straight line, 90 m/s east, 10 m/s north.
fn pos(uav: usize, t: f64) -> [f64; 3] {
    let d = t - T0;
    let u = uav as f64;
    [
        -3000.0 + 400.0 * u + 90.0 * d,
        2000.0 - 700.0 * u + 10.0 * d,
        1500.0 + 50.0 * u,
    ]
}

const VEL: [f64; 3] = [90.0, 10.0, 0.0];

fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

fn uav_of(tag: u64) -> usize {
    TAGS.iter().position(|t| t.contains(&tag)).unwrap()
}

/// The exact range between two log ids at `t`.
fn range(a: u64, b: u64, t: f64) -> f64 {
    let at = |id: u64| {
        if id >= 100 {
            dgcc_core::SPEC_SITE_ENU[(id - 100) as usize]
        } else {
            pos(uav_of(id), t)
        }
    };
    dist(at(a), at(b))
}

/// A log under construction: lines `t,from,to,range`.
#[derive(Default)]
struct Log(String);

impl Log {
    fn new() -> Log {
        Log(String::from("t_s,from,to,range_m\n"))
    }
    /// An exact measurement.
    fn m(&mut self, t: f64, from: u64, to: u64) {
        let _ = writeln!(self.0, "{t},{from},{to},{}", range(from, to, t));
    }
    fn raw(&mut self, line: &str) {
        self.0.push_str(line);
        self.0.push('\n');
    }
}

fn sources<'a>(log: &'a str, ids: &'a str, site: &'a str) -> Sources<'a> {
    Sources {
        ranges: Input {
            name: "log.csv",
            text: log,
        },
        ids: Input {
            name: "ids.toml",
            text: ids,
        },
        site: Input {
            name: "site.csv",
            text: site,
        },
        truth: None,
        height: None,
    }
}

fn opts(rate_hz: f64) -> ImportOptions {
    ImportOptions {
        name: "test".into(),
        rate_hz,
        start_s: Some(T0),
        ..ImportOptions::default()
    }
}

#[track_caller]
fn assert_ub_rows(got: &[UbRow], want: &[UbRow]) {
    assert_eq!(got.len(), want.len(), "number of U-B rows");
    for (g, w) in got.iter().zip(want) {
        assert_eq!(
            (g.epoch, g.uav, g.station),
            (w.epoch, w.uav, w.station),
            "{g:?} vs {w:?}"
        );
        assert_eq!(g.t_s, w.t_s, "{g:?}");
        assert!((g.range_m - w.range_m).abs() <= 1e-9, "{g:?} vs {w:?}");
        let (gt, wt) = (g.t_meas_s.unwrap(), w.t_meas_s.unwrap());
        assert!((gt - wt).abs() <= 1e-9, "{g:?} vs {w:?}");
    }
}

#[track_caller]
fn assert_uu_rows(got: &[UuRow], want: &[UuRow]) {
    assert_eq!(got.len(), want.len(), "number of U-U rows");
    for (g, w) in got.iter().zip(want) {
        assert_eq!(
            (g.epoch, g.uav, g.peer),
            (w.epoch, w.uav, w.peer),
            "{g:?} vs {w:?}"
        );
        assert_eq!(g.t_s, w.t_s, "{g:?}");
        assert!((g.range_m - w.range_m).abs() <= 1e-9, "{g:?} vs {w:?}");
        let (gt, wt) = (g.t_meas_s.unwrap(), w.t_meas_s.unwrap());
        assert!((gt - wt).abs() <= 1e-9, "{g:?} vs {w:?}");
    }
}

/// The 100 Hz log of [`hundred_hz`]: every tag ranges to every station
/// every 10 ms, sequentially (0.1 ms per station), each tag with its own
/// phase; three U-U links. `n` in `0..=10 * epochs_after_0`.
struct Hundred {
    log: String,
    ub: Vec<UbRow>,
    uu: Vec<UuRow>,
    lines: usize,
}

/// Phases, s: tags 11 and 12 1 ms apart (merged), 21 and 22 4.5 ms apart
/// (not merged), 31 alone.
const PHASE: [(u64, f64); 5] = [
    (11, 0.001),
    (12, 0.002),
    (21, 0.0005),
    (22, 0.005),
    (31, 0.004),
];
/// U-U links (initiator tag, responder tag, phase).
const UU_LINKS: [(u64, u64, f64); 3] = [(11, 21, 0.0035), (21, 31, 0.0045), (31, 12, 0.0025)];

fn t_of(n: u32, phase: f64, station: usize) -> f64 {
    T0 + f64::from(n) * 0.01 + phase + 0.0001 * station as f64
}

fn hundred(last_epoch: u32) -> Hundred {
    let mut log = Log::new();
    let mut lines = 0;
    for n in 0..=10 * last_epoch {
        for (tag, phase) in PHASE {
            for s in 0..6 {
                log.m(t_of(n, phase, s), tag, 100 + s as u64);
                lines += 1;
            }
        }
        for (a, b, phase) in UU_LINKS {
            log.m(t_of(n, phase, 0), a, b);
            lines += 1;
        }
    }
    // The rows by the design of the phases: epoch k's nearest measurement is
    // number n = 10 k of each tag (its offset is the phase, below 5 ms).
    let mut ub = Vec::new();
    let mut uu = Vec::new();
    for k in 0..=last_epoch {
        let t_s = T0 + f64::from(k) / 10.0;
        let n = 10 * k;
        for uav in 0..3 {
            for s in 0..6 {
                let st = 100 + s as u64;
                let (t_meas, r) = match uav {
                    0 => {
                        // tags 11 and 12, 1 ms apart: their mean
                        let (ta, tb) = (t_of(n, 0.001, s), t_of(n, 0.002, s));
                        (
                            (ta + tb) / 2.0,
                            (range(11, st, ta) + range(12, st, tb)) / 2.0,
                        )
                    }
                    1 => {
                        let t = t_of(n, 0.0005, s);
                        (t, range(21, st, t))
                    }
                    _ => {
                        let t = t_of(n, 0.004, s);
                        (t, range(31, st, t))
                    }
                };
                ub.push(UbRow {
                    epoch: k,
                    t_s,
                    uav,
                    station: s,
                    range_m: r,
                    t_meas_s: Some(t_meas),
                });
            }
        }
        for (a, b, phase) in UU_LINKS {
            let t = t_of(n, phase, 0);
            uu.push(UuRow {
                epoch: k,
                t_s,
                uav: uav_of(a),
                peer: uav_of(b),
                range_m: range(a, b, t),
                t_meas_s: Some(t),
            });
        }
    }
    ub.sort_by_key(|r| (r.epoch, r.uav, r.station));
    uu.sort_by_key(|r| (r.epoch, r.uav, r.peer));
    Hundred {
        log: log.0,
        ub,
        uu,
        lines,
    }
}

#[test]
fn hundred_hz_log_two_tags_nearest_and_merged_rows() {
    let h = hundred(20);
    let site = site_csv();
    let imp = import(&sources(&h.log, IDS, &site), &opts(10.0)).unwrap();
    let ds = &imp.dataset;
    assert_eq!(ds.meta.uavs, 3);
    assert_eq!(ds.meta.rate_hz, 10.0);
    assert_eq!(ds.meta.format_version, 3);
    assert_ub_rows(&ds.ub, &h.ub);
    assert_uu_rows(&ds.uu, &h.uu);
    assert!(ds.truth.is_none() && ds.init.is_none() && ds.alt.is_none());

    let r = &imp.report;
    assert_eq!(r.epochs.count, 21);
    assert_eq!(r.log_lines, h.lines);
    assert_eq!(r.log_lines, 201 * (5 * 6 + 3));
    assert_eq!(r.ub_rows, 21 * 18);
    assert_eq!(r.uu_rows, 21 * 3);
    // UAV 0's six links merge two tags in every epoch.
    assert_eq!(r.merged_rows, 21 * 6);
    assert_eq!(r.merged_measurements, 21 * 12);
    assert_eq!(r.used, r.ub_rows + r.uu_rows + r.merged_rows);
    // Every usable line is a candidate; those not used are superseded.
    assert_eq!(r.candidates, r.log_lines);
    assert_eq!(r.dropped(DropReason::Superseded), r.candidates - r.used);
    for reason in &DropReason::ALL[..5] {
        assert_eq!(r.dropped(*reason), 0, "{reason:?}");
    }
    // Offsets: UAV 0's mean time is 1.5 ms + 0.1 ms per station after t_s.
    assert_eq!(r.offsets.n, r.ub_rows + r.uu_rows);
    assert!((r.offsets.max_s - 0.0045).abs() < 1e-9, "{:?}", r.offsets);
    assert_eq!(r.offsets.hist, [r.offsets.n, 0, 0, 0, 0]);
    assert_eq!(r.links.len(), 18 + 3);
    let l = &r.links[0];
    assert_eq!(l.link, Link::Ub { uav: 0, station: 0 });
    assert_eq!((l.rows, l.merged_rows), (21, 21));
    assert!((l.max_offset_s - 0.0015).abs() < 1e-9);
}

#[test]
fn one_hz_log_fills_only_the_nearest_epochs() {
    // Tag 11 ranges to station 1 once a second at +15 ms (epoch 10 n), tag 31
    // to station 2 at +75 ms (nearer epoch 10 n + 1, 25 ms before it).
    let mut log = Log::new();
    for n in 0..5u32 {
        log.m(T0 + f64::from(n) + 0.015, 11, 101);
        log.m(T0 + f64::from(n) + 0.075, 31, 102);
    }
    let site = site_csv();
    let imp = import(&sources(&log.0, IDS, &site), &opts(10.0)).unwrap();
    let ds = &imp.dataset;
    let mut want = Vec::new();
    for n in 0..5u32 {
        let t1 = T0 + f64::from(n) + 0.015;
        let t2 = T0 + f64::from(n) + 0.075;
        want.push(UbRow {
            epoch: 10 * n,
            t_s: T0 + f64::from(10 * n) / 10.0,
            uav: 0,
            station: 1,
            range_m: range(11, 101, t1),
            t_meas_s: Some(t1),
        });
        want.push(UbRow {
            epoch: 10 * n + 1,
            t_s: T0 + f64::from(10 * n + 1) / 10.0,
            uav: 2,
            station: 2,
            range_m: range(31, 102, t2),
            t_meas_s: Some(t2),
        });
    }
    assert_ub_rows(&ds.ub, &want);
    let r = &imp.report;
    // The last time, T0 + 4.075, is in epoch 41's window.
    assert_eq!(r.epochs.count, 42);
    assert_eq!(r.dropped(DropReason::Superseded), 0);
    assert!((r.offsets.max_s - 0.025).abs() < 1e-9);
    assert!((r.offsets.median_s - 0.02).abs() < 1e-9, "{:?}", r.offsets);
    assert_eq!(r.offsets.hist, [0, 5, 5, 0, 0]);
}

#[test]
fn default_start_is_the_first_log_time_and_end_s_cuts() {
    let mut log = Log::new();
    log.m(T0 + 0.5, 31, 100);
    log.m(T0 + 0.25, 31, 101); // the first time, out of order
    log.m(T0 + 0.85, 31, 102);
    let site = site_csv();
    let mut o = opts(10.0);
    o.start_s = None;
    let imp = import(&sources(&log.0, IDS, &site), &o).unwrap();
    assert_eq!(imp.report.epochs.start_s, T0 + 0.25);
    assert_eq!(imp.report.epochs.count, 7);
    let got: Vec<(u32, usize)> = imp
        .dataset
        .ub
        .iter()
        .map(|r| (r.epoch, r.station))
        .collect();
    assert_eq!(got, [(0, 1), (3, 0), (6, 2)]);
    assert_eq!(imp.dataset.ub[0].t_s, T0 + 0.25);

    // --end-s T0 + 0.6: epochs 0..=6 from T0; T0 + 0.85 (epoch 8) is outside.
    let mut o = opts(10.0);
    o.end_s = Some(T0 + 0.6);
    let imp = import(&sources(&log.0, IDS, &site), &o).unwrap();
    assert_eq!(imp.report.epochs.count, 7);
    assert_eq!(imp.dataset.ub.len(), 2);
    assert_eq!(imp.report.dropped(DropReason::OutsideEpochs), 1);
}

#[test]
fn window_edges_are_half_open() {
    // At 8 Hz from T0 (times exact in binary): T0 + 0.0625 is half-way
    // between epochs 0 and 1 and belongs to epoch 1.
    let e = Epochs {
        start_s: T0,
        rate_hz: 8.0,
        count: 3,
    };
    assert_eq!(e.index(T0 - 0.0625), Some(0));
    assert_eq!(e.index(T0 + 0.062_499), Some(0));
    assert_eq!(e.index(T0 + 0.0625), Some(1));
    assert_eq!(e.index(T0 - 0.062_501), None);
    assert_eq!(e.index(T0 + 0.3125), None); // epoch 3 of 0..3
    assert_eq!(e.index(f64::NAN), None);
    assert_eq!(e.index(1e300), None);
    assert_eq!(e.time(2), T0 + 0.25);
}

#[test]
fn drops_are_counted_by_reason() {
    let mut log = Log::new();
    log.m(T0, 11, 100); // kept
    log.raw("5000.001,11,999,1200"); // unknown id 999
    log.raw("5000.001,998,999,1200"); // unknown ids 998 and 999
    log.raw("5000.002,11,11,1"); // self-range
    log.raw("5000.003,11,12,0.3"); // two tags of UAV 0
    log.raw("5000.004,100,101,10000"); // station to station
    log.raw("5000.005,21,100,nan");
    log.raw("5000.006,21,100,inf");
    log.raw("5000.007,21,100,0");
    log.raw("5000.008,21,100,-3");
    log.m(T0 - 0.06, 21, 100); // before epoch 0's window
    log.m(T0 + 0.01, 11, 100); // superseded by the one at T0
    log.m(T0 + 0.1, 21, 100); // kept (epoch 1)
    let site = site_csv();
    let imp = import(&sources(&log.0, IDS, &site), &opts(10.0)).unwrap();
    let r = &imp.report;
    assert_eq!(r.log_lines, 13);
    let counts: Vec<usize> = DropReason::ALL.iter().map(|&d| r.dropped(d)).collect();
    assert_eq!(counts, [2, 2, 1, 4, 1, 1]);
    assert_eq!(
        r.unknown_ids
            .iter()
            .map(|(&k, &v)| (k, v))
            .collect::<Vec<_>>(),
        [(998, 1), (999, 2)]
    );
    assert_eq!(r.candidates, 3);
    assert_eq!((r.ub_rows, r.used), (2, 2));
    let md = r.markdown();
    assert!(
        md.contains("| non-positive or non-finite range | 4 |"),
        "{md}"
    );
    assert!(
        md.contains("| superseded by a nearer measurement | 1 |"),
        "{md}"
    );
    assert!(
        md.contains("Unknown ids: 998 (1 line), 999 (2 lines)."),
        "{md}"
    );
    let summary = r.summary();
    assert!(summary.contains("2 unknown id"), "{summary}");
    assert!(
        summary.lines().all(|l| l.starts_with("dgcc: ")),
        "{summary}"
    );
}

#[test]
fn same_time_tolerance_decides_the_merge() {
    // Tag 11 at T0 + 1 ms, tag 12 at T0 + 1 ms + d, both to station 3.
    let site = site_csv();
    let run = |d: f64, tol: f64| {
        let mut log = Log::new();
        log.m(T0 + 0.001, 11, 103);
        log.m(T0 + 0.001 + d, 12, 103);
        let mut o = opts(10.0);
        o.same_time_s = tol;
        let imp = import(&sources(&log.0, IDS, &site), &o).unwrap();
        assert_eq!(imp.dataset.ub.len(), 1);
        (imp.dataset.ub[0], imp.report)
    };
    let (row, rep) = run(0.0015, DEFAULT_SAME_TIME_S);
    let (ta, tb) = (T0 + 0.001, T0 + 0.001 + 0.0015);
    assert_eq!(row.range_m, (range(11, 103, ta) + range(12, 103, tb)) / 2.0);
    assert_eq!(row.t_meas_s, Some((ta + tb) / 2.0));
    assert_eq!((rep.merged_rows, rep.merged_measurements), (1, 2));
    // 2.5 ms apart: not the same time; the nearer (tag 11) alone.
    let (row, rep) = run(0.0025, DEFAULT_SAME_TIME_S);
    assert_eq!(row.t_meas_s, Some(ta));
    assert_eq!(row.range_m, range(11, 103, ta));
    assert_eq!(rep.dropped(DropReason::Superseded), 1);
    // Tolerance 0: only identical times merge.
    let (row, _) = run(0.0, 0.0);
    assert_eq!(row.range_m, (range(11, 103, ta) + range(12, 103, ta)) / 2.0);
    let (row, _) = run(1e-6, 0.0);
    assert_eq!(row.t_meas_s, Some(ta));
}

#[test]
fn a_second_range_of_the_same_tag_is_never_merged() {
    // Tag 31 twice 0.5 ms apart (the UAV has one tag): the nearer alone.
    let mut log = Log::new();
    log.m(T0 + 0.0015, 31, 100);
    log.m(T0 + 0.001, 31, 100);
    let site = site_csv();
    let imp = import(&sources(&log.0, IDS, &site), &opts(10.0)).unwrap();
    assert_eq!(imp.dataset.ub[0].t_meas_s, Some(T0 + 0.001));
    assert_eq!(imp.report.merged_rows, 0);
    assert_eq!(imp.report.dropped(DropReason::Superseded), 1);
}

#[test]
fn ties_go_to_the_earlier_measurement() {
    // At 8 Hz (exact binary times), 31.25 ms before and after epoch 1's
    // time T0 + 0.125: the earlier wins.
    let mut log = Log::new();
    log.m(T0 + 0.156_25, 31, 100);
    log.m(T0 + 0.093_75, 31, 100);
    let site = site_csv();
    let imp = import(&sources(&log.0, IDS, &site), &opts(8.0)).unwrap();
    assert_eq!(imp.dataset.ub.len(), 1);
    assert_eq!(imp.dataset.ub[0].epoch, 1);
    assert_eq!(imp.dataset.ub[0].t_meas_s, Some(T0 + 0.093_75));
}

#[test]
fn uu_rows_initiator_or_both() {
    // A station-initiated U-B range, and tag 21 initiating to tag 12.
    let mut log = Log::new();
    log.m(T0, 104, 21);
    log.m(T0 + 0.002, 21, 12);
    let site = site_csv();
    let r = range(21, 12, T0 + 0.002);
    let imp = import(&sources(&log.0, IDS, &site), &opts(10.0)).unwrap();
    let ds = &imp.dataset;
    assert_eq!((ds.ub[0].uav, ds.ub[0].station), (1, 4));
    let keys: Vec<(usize, usize, f64)> = ds.uu.iter().map(|u| (u.uav, u.peer, u.range_m)).collect();
    assert_eq!(keys, [(1, 0, r)]);
    let mut o = opts(10.0);
    o.uu_rows = UuRows::Both;
    let imp = import(&sources(&log.0, IDS, &site), &o).unwrap();
    let keys: Vec<(usize, usize, f64)> = imp
        .dataset
        .uu
        .iter()
        .map(|u| (u.uav, u.peer, u.range_m))
        .collect();
    assert_eq!(keys, [(0, 1, r), (1, 0, r)]);
    assert_eq!(imp.report.candidates, 3);
    assert!(imp.report.markdown().contains("both UAVs"));
}

#[test]
fn four_tag_pairs_of_one_uu_link_merge() {
    // UAV 0 (tags 11, 12) ranging to UAV 1 (tags 21, 22): four tag pairs
    // within 1.5 ms make one row, the mean of the four.
    let ts = [0.010, 0.0105, 0.011, 0.0115];
    let pairs = [(11, 21), (11, 22), (12, 21), (12, 22)];
    let mut log = Log::new();
    for (t, (a, b)) in ts.iter().zip(pairs) {
        log.m(T0 + t, a, b);
    }
    let site = site_csv();
    let imp = import(&sources(&log.0, IDS, &site), &opts(10.0)).unwrap();
    assert_eq!(imp.dataset.uu.len(), 1);
    let row = imp.dataset.uu[0];
    let mean_r: f64 = ts
        .iter()
        .zip(pairs)
        .map(|(t, (a, b))| range(a, b, T0 + t))
        .sum::<f64>()
        / 4.0;
    let mean_t: f64 = ts.iter().map(|t| T0 + t).sum::<f64>() / 4.0;
    assert!((row.range_m - mean_r).abs() < 1e-9);
    assert!((row.t_meas_s.unwrap() - mean_t).abs() < 1e-9);
    assert_eq!((row.uav, row.peer), (0, 1));
    assert_eq!(imp.report.merged_measurements, 4);
}

/// A tiny deterministic generator for the asynchronous log.
struct Lcg(u64);
impl Lcg {
    /// Uniform in [0, 1).
    fn next(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
}

#[test]
fn asynchronous_jittered_log_keeps_one_row_per_epoch_and_link() {
    // Every tag ranges to every station and to one tag of every other UAV,
    // with its own rate between 7 and 40 Hz and a jitter of +-30 % of its
    // period; 20 s at 10 Hz epochs, and 1 % of the lines corrupted.
    let mut rng = Lcg(7);
    let mut log = Log::new();
    let all_tags: Vec<u64> = TAGS.iter().flat_map(|t| t.iter().copied()).collect();
    let mut bad = 0;
    for &tag in &all_tags {
        let mut targets: Vec<u64> = (100..106).collect();
        targets.extend(
            TAGS.iter()
                .enumerate()
                .filter(|(u, _)| *u != uav_of(tag))
                .map(|(_, t)| t[0]),
        );
        for target in targets {
            let period = 1.0 / (7.0 + 33.0 * rng.next());
            let mut t = T0 + period * rng.next();
            while t < T0 + 20.0 {
                let tm = t + period * 0.6 * (rng.next() - 0.5);
                if rng.next() < 0.01 {
                    log.raw(&format!("{tm},{tag},{target},nan"));
                    bad += 1;
                } else {
                    log.m(tm, tag, target);
                }
                t += period;
            }
        }
    }
    let site = site_csv();
    let mut o = opts(10.0);
    o.start_s = None;
    let imp = import(&sources(&log.0, IDS, &site), &o).unwrap();
    let (ds, r) = (&imp.dataset, &imp.report);
    let e = r.epochs;
    let dt = e.dt();
    // Every row's measurement time is in its epoch's window, and its range is
    // the true range at that time (merged rows: to the curvature over 1 ms).
    for row in &ds.ub {
        let t = row.t_meas_s.unwrap();
        assert!((t - row.t_s).abs() <= dt / 2.0 + 1e-9, "{row:?}");
        let truth = dist(pos(row.uav, t), dgcc_core::SPEC_SITE_ENU[row.station]);
        assert!((row.range_m - truth).abs() < 1e-5, "{row:?}: {truth}");
    }
    for row in &ds.uu {
        let t = row.t_meas_s.unwrap();
        assert!((t - row.t_s).abs() <= dt / 2.0 + 1e-9, "{row:?}");
        let truth = dist(pos(row.uav, t), pos(row.peer, t));
        assert!((row.range_m - truth).abs() < 1e-5, "{row:?}: {truth}");
    }
    // One row per (epoch, link) that has a usable measurement, and no other.
    let mut want = std::collections::BTreeSet::new();
    for l in log.0.lines().skip(1) {
        let f: Vec<&str> = l.split(',').collect();
        let (t, a, b, rr): (f64, u64, u64, f64) = (
            f[0].parse().unwrap(),
            f[1].parse().unwrap(),
            f[2].parse().unwrap(),
            f[3].parse().unwrap(),
        );
        if rr.is_nan() {
            continue;
        }
        let k = e.index(t).unwrap();
        want.insert(if b >= 100 {
            (
                k,
                Link::Ub {
                    uav: uav_of(a),
                    station: (b - 100) as usize,
                },
            )
        } else {
            (
                k,
                Link::Uu {
                    uav: uav_of(a),
                    peer: uav_of(b),
                },
            )
        });
    }
    let got: std::collections::BTreeSet<(u32, Link)> = ds
        .ub
        .iter()
        .map(|r| {
            (
                r.epoch,
                Link::Ub {
                    uav: r.uav,
                    station: r.station,
                },
            )
        })
        .chain(ds.uu.iter().map(|r| {
            (
                r.epoch,
                Link::Uu {
                    uav: r.uav,
                    peer: r.peer,
                },
            )
        }))
        .collect();
    assert_eq!(got, want);
    assert_eq!(got.len(), ds.ub.len() + ds.uu.len());
    // The books balance.
    assert_eq!(r.dropped(DropReason::BadRange), bad);
    assert_eq!(r.log_lines, bad + r.candidates);
    assert_eq!(r.candidates, r.used + r.dropped(DropReason::Superseded));
    assert_eq!(
        r.used,
        r.ub_rows + r.uu_rows - r.merged_rows + r.merged_measurements
    );
    assert!(
        r.merged_rows > 0 && r.dropped(DropReason::Superseded) > 0,
        "{r:?}"
    );
    assert!(r.offsets.max_s <= dt / 2.0 && r.offsets.p95_s <= r.offsets.max_s);
    assert_eq!(r.offsets.hist.iter().sum::<usize>(), r.offsets.n);
}

// ---------------------------------------------------------------- truth, heights

fn truth_log(times: &[f64], uavs: usize, f: impl Fn(usize, f64) -> [f64; 3]) -> String {
    let mut s = String::from("t_s,uav,e_m,n_m,u_m\n");
    for &t in times {
        for u in 0..uavs {
            let p = f(u, t);
            let _ = writeln!(s, "{t},{u},{},{},{}", p[0], p[1], p[2]);
        }
    }
    s
}

#[test]
fn straight_truth_is_interpolated_exactly_and_gives_init() {
    // Truth at 4 Hz, epochs at 10 Hz: positions and velocities exact.
    let h = hundred(10);
    let times: Vec<f64> = (0..=5).map(|i| T0 + 0.25 * f64::from(i)).collect();
    let truth = truth_log(&times, 3, pos);
    let site = site_csv();
    let mut src = sources(&h.log, IDS, &site);
    src.truth = Some(Input {
        name: "truth.csv",
        text: &truth,
    });
    let imp = import(&src, &opts(10.0)).unwrap();
    let rows = imp.dataset.truth.as_ref().unwrap();
    assert_eq!(rows.len(), 11 * 3);
    for r in rows {
        let want = pos(r.uav, r.t_s);
        for a in 0..3 {
            assert!((r.state.pos[a] - want[a]).abs() < 1e-9, "{r:?}");
            assert!((r.state.vel[a] - VEL[a]).abs() < 1e-9, "{r:?}");
        }
    }
    let init = imp.dataset.init.as_ref().unwrap();
    assert_eq!(init.len(), 3);
    assert_eq!(init[1].pos, pos(1, T0));
    assert_eq!(imp.report.init, InitSource::Truth { epoch: 0 });
    let c = imp.report.truth.as_ref().unwrap();
    assert_eq!(
        c[2],
        TruthCoverage {
            samples: 6,
            gaps: 0,
            epochs: 11,
            before: 0,
            after: 0,
            in_gaps: 0
        }
    );
}

#[test]
fn truth_velocities_central_inside_one_sided_at_ends_and_gaps() {
    // Quadratic motion e = t'^2 (t' = t - T0) sampled every 0.5 s, with the
    // samples at 2.0 and 2.5 s missing (a 1.5 s gap, above a 1 s limit).
    let f = |_: usize, t: f64| {
        let d = t - T0;
        [d * d, 0.0, 100.0]
    };
    let times: Vec<f64> = [0.0, 0.5, 1.0, 1.5, 3.0, 3.5, 4.0]
        .iter()
        .map(|d| T0 + d)
        .collect();
    let truth = truth_log(&times, 3, f);
    let mut log = Log::new();
    log.m(T0 - 0.4, 11, 100); // epoch 0, before the truth
    log.m(T0 + 4.4, 11, 100); // epoch 10, after it
    let site = site_csv();
    let mut src = sources(&log.0, IDS, &site);
    src.truth = Some(Input {
        name: "truth.csv",
        text: &truth,
    });
    let mut o = opts(2.0);
    o.start_s = Some(T0 - 0.5);
    o.truth_gap_s = 1.0;
    let imp = import(&src, &o).unwrap();
    // Epochs every 0.5 s from T0 - 0.5 to T0 + 4.5 (the last time's window).
    assert_eq!(imp.report.epochs.count, 11);
    let rows: Vec<(u32, f64, f64)> = imp
        .dataset
        .truth
        .as_ref()
        .unwrap()
        .iter()
        .filter(|r| r.uav == 0)
        .map(|r| (r.epoch, r.state.pos[0], r.state.vel[0]))
        .collect();
    // Hand-derived: central differences of t'^2 are exact (2 t'); at the
    // ends of a run the one-sided ones are 2 t' +- 0.5: at t' = 0 forward
    // (0.25 - 0) / 0.5 = 0.5, at 1.5 backward (2.25 - 1) / 0.5 = 2.5, at 3.0
    // forward (12.25 - 9) / 0.5 = 6.5, at 4.0 backward (16 - 12.25) / 0.5 = 7.5.
    assert_eq!(
        rows,
        [
            (1, 0.0, 0.5),
            (2, 0.25, 1.0),
            (3, 1.0, 2.0),
            (4, 2.25, 2.5),
            (7, 9.0, 6.5),
            (8, 12.25, 7.0),
            (9, 16.0, 7.5),
        ]
    );
    let c = imp.report.truth.as_ref().unwrap()[0];
    assert_eq!(
        c,
        TruthCoverage {
            samples: 7,
            gaps: 1,
            epochs: 7,
            before: 1,
            after: 1,
            in_gaps: 2
        }
    );
    // The first epoch with a row is 0, before the truth: no init.csv.
    assert!(imp.dataset.init.is_none());
    assert!(
        matches!(&imp.report.init, InitSource::LeastSquares { reason } if reason.contains("epoch 0"))
    );
}

#[test]
fn truth_between_samples_is_linear() {
    // Samples at T0 and T0 + 1 of e = t'^2: at T0 + 0.3 the chord, 0.3.
    let times = [T0, T0 + 1.0];
    let truth = truth_log(&times, 3, |_, t| [(t - T0).powi(2), 0.0, 0.0]);
    let mut log = Log::new();
    log.m(T0 + 0.3, 11, 100);
    let site = site_csv();
    let mut src = sources(&log.0, IDS, &site);
    src.truth = Some(Input {
        name: "truth.csv",
        text: &truth,
    });
    let mut o = opts(10.0);
    o.start_s = Some(T0 + 0.3);
    let imp = import(&src, &o).unwrap();
    let r = imp.dataset.truth.as_ref().unwrap()[0];
    assert!((r.state.pos[0] - 0.3).abs() < 1e-12);
    // Both samples are run ends: one-sided velocity 1, interpolated 1.
    assert!((r.state.vel[0] - 1.0).abs() < 1e-12);
}

#[test]
fn heights_nearest_sample_per_epoch() {
    let mut log = Log::new();
    log.m(T0, 11, 100);
    log.m(T0 + 0.3, 11, 100);
    let heights = "t_s,uav,u_m,std_m\n\
        5000.02,0,1500.5,0.5\n\
        5000.01,0,1500.4,0.5\n\
        5000.0,1,1550,1\n\
        5000.1,1,nan,1\n\
        5000.2,1,1551,0\n\
        5000.2,2,1600,2\n\
        5005,2,1600,2\n\
        4999.9,2,1600,2\n";
    let site = site_csv();
    let mut src = sources(&log.0, IDS, &site);
    src.height = Some(Input {
        name: "height.csv",
        text: heights,
    });
    let imp = import(&src, &opts(10.0)).unwrap();
    let alt = imp.dataset.alt.as_ref().unwrap();
    let want = [
        AltRow {
            epoch: 0,
            t_s: T0,
            uav: 0,
            u_m: 1500.4,
            std_m: 0.5,
        },
        AltRow {
            epoch: 0,
            t_s: T0,
            uav: 1,
            u_m: 1550.0,
            std_m: 1.0,
        },
        AltRow {
            epoch: 2,
            t_s: T0 + 0.2,
            uav: 2,
            u_m: 1600.0,
            std_m: 2.0,
        },
    ];
    assert_eq!(alt.as_slice(), want);
    let h = imp.report.height.as_ref().unwrap();
    assert_eq!(
        (h.samples, h.rows, h.invalid, h.outside, h.superseded),
        (8, 3, 2, 2, 1)
    );
    assert!((h.offsets.max_s - 0.01).abs() < 1e-9);
}

#[test]
fn geodetic_site_is_converted_about_its_reference() {
    let geo = "station,lat_deg,lon_deg,h_m,reference\n\
        0,47.0,8.0,500,1\n\
        1,47.05,8.1,520,0\n\
        3,46.95,7.9,480,0\n";
    let site = parse_site("site_geodetic.csv", geo).unwrap();
    assert_eq!(site.reference, 0);
    assert_eq!(site.geodetic_origin, Some([47.0, 8.0, 500.0]));
    assert_eq!(site.stations[0].enu, [0.0, 0.0, 0.0]);
    let want = crate::dataset::geodetic::geodetic_to_enu([46.95, 7.9, 480.0], [47.0, 8.0, 500.0]);
    assert_eq!(site.stations[2].id, 3);
    assert_eq!(site.stations[2].enu, want);
    assert!(want[0] < -7000.0 && want[1] < -5000.0, "{want:?}");
}

#[test]
fn geodetic_site_import_keeps_the_origin_and_the_enu_ranges() {
    let geo = "station,lat_deg,lon_deg,h_m,reference\n\
        0,47.0,8.0,500,1\n\
        1,47.05,8.1,520,0\n\
        3,46.95,7.9,480,0\n";
    let ids = "[[uav]]\nuav = 0\ntags = [11]\n[[station]]\nstation = 3\nlog_id = 7\n";
    let log = "t_s,from,to,range_m\n5000,11,7,9000.5\n";
    let mut src = sources(log, ids, geo);
    src.site.name = "site_geodetic.csv";
    let imp = import(&src, &opts(10.0)).unwrap();
    let ds = &imp.dataset;
    assert_eq!(ds.site, parse_site("site_geodetic.csv", geo).unwrap());
    assert_eq!(ds.site.geodetic_origin, Some([47.0, 8.0, 500.0]));
    assert!(
        ds.meta.frame.contains("reference station 0"),
        "{}",
        ds.meta.frame
    );
    assert_eq!((ds.ub[0].station, ds.ub[0].range_m), (3, 9000.5));
}

// ---------------------------------------------------------------- bad input

/// The error of importing with one input replaced.
fn import_err(log: &str, ids: &str, site: &str, o: &ImportOptions) -> ImportError {
    import(&sources(log, ids, site), o).unwrap_err()
}

#[track_caller]
fn assert_located(e: &ImportError, at: &str, words: &str) {
    let msg = e.to_string();
    assert!(msg.starts_with(at), "expected {at:?}: {msg}");
    assert!(msg.contains(words), "expected {words:?} in: {msg}");
    assert!(e.location().is_some(), "{e:?}");
}

fn good_log() -> String {
    let mut log = Log::new();
    log.m(T0, 11, 100);
    log.m(T0 + 0.1, 21, 101);
    log.0
}

#[test]
fn bad_range_logs_are_located_errors() {
    let site = site_csv();
    let o = opts(10.0);
    let cases: [(&str, &str, &str); 11] = [
        (
            "",
            "log.csv:1: expected the header t_s,from,to,range_m",
            "found no header line",
        ),
        (
            "# only a comment\n\n",
            "log.csv:1: ",
            "found no header line",
        ),
        (
            "t_s,from,range_m\n",
            "log.csv:1:3 (to): missing column",
            "expected the columns t_s,from,to,range_m",
        ),
        (
            "t_s,from,to,range_m,snr\n",
            "log.csv:1:5 (snr): unexpected column",
            "\"snr\"",
        ),
        (
            "t_s,from,to,from\n",
            "log.csv:1:4 (from): column \"from\" given twice",
            "first as column 2",
        ),
        (
            "t_s,from,to,range_m\n5000,11,100\n",
            "log.csv:2:4 (range_m): expected 4 fields",
            "found 3",
        ),
        (
            "# log\nt_s,from,to,range_m\n\n5000,11,100,1,2\n",
            "log.csv:4:5: expected 4 fields",
            "found 5",
        ),
        (
            "t_s,from,to,range_m\nnoon,11,100,1200\n",
            "log.csv:2:1 (t_s): expected a finite number",
            "\"noon\"",
        ),
        (
            "t_s,from,to,range_m\ninf,11,100,1200\n",
            "log.csv:2:1 (t_s): expected a finite number",
            "\"inf\"",
        ),
        (
            "t_s,from,to,range_m\n5000,11.0,100,1200\n",
            "log.csv:2:2 (from): expected a non-negative integer log id",
            "\"11.0\"",
        ),
        (
            "t_s,from,to,range_m\n5000,11,100,far\n",
            "log.csv:2:4 (range_m): expected a number",
            "\"far\"",
        ),
    ];
    for (log, at, words) in cases {
        assert_located(&import_err(log, IDS, &site, &o), at, words);
    }
    // Columns in another order, spaces, CRLF, a BOM and comments are fine,
    // and lines are counted as an editor shows them.
    let log = "\u{feff}# flight 7\r\n  to , t_s,range_m,from\r\n\r\n100, 5000 ,1200,11\r\n  # pause\r\n101,5000.1,1300,-2\r\n";
    assert_located(
        &import_err(log, IDS, &site, &o),
        "log.csv:6:4 (from): expected a non-negative integer log id",
        "\"-2\"",
    );
    let log = "to,t_s,range_m,from\n100, 5000 ,1200,11\n";
    let imp = import(&sources(log, IDS, &site), &o).unwrap();
    assert_eq!(imp.dataset.ub[0].range_m, 1200.0);
    // A stray time stamp: too many epochs, located at its line.
    let mut log = good_log();
    log.push_str("5000000,21,101,1300\n");
    assert_located(
        &import_err(&log, IDS, &site, &o),
        "log.csv:4: ",
        "(the log's times run from 5000 at line 2 to 5000000 at line 4): a stray time?",
    );
    // Nothing usable.
    let log = "t_s,from,to,range_m\n5000,11,999,1\n5000,11,100,-1\n";
    assert_located(
        &import_err(log, IDS, &site, &o),
        "log.csv: expected at least one usable range",
        "1 unknown id",
    );
    assert_located(
        &import_err("t_s,from,to,range_m\n", IDS, &site, &o),
        "log.csv: expected at least one range line",
        "none",
    );
}

#[test]
fn id_map_errors_are_located() {
    let site = site_csv();
    let log = good_log();
    let o = opts(10.0);
    let cases: [(&str, &str, &str); 11] = [
        ("[[uav]\nuav = 0\n", "ids.toml:1:7: ", "expected `]`"),
        (
            "[[uav]]\nuav = 0\ntags = [1]\ncolour = \"red\"\n",
            "ids.toml:4:1",
            "unknown field `colour`",
        ),
        (
            "[[station]]\nstation = 0\nlog_id = 100\n",
            "ids.toml (uav): expected at least one [[uav]]",
            "tags",
        ),
        ("[[uav]]\nuav = 0\n", "ids.toml:1:1", "missing field `tags`"),
        (
            "[[uav]]\nuav = 0\ntags = [1]\n[[uav]]\nuav = 2\ntags = [2]\n",
            "ids.toml:5:7 (uav[1].uav): expected a UAV id in 0..2",
            "\"2\"",
        ),
        (
            "[[uav]]\nuav = 0\ntags = [1]\n[[uav]]\nuav = 0\ntags = [2]\n",
            "ids.toml:5:7 (uav[1].uav): duplicate uav 0",
            "first given at line 2",
        ),
        (
            "[[uav]]\nuav = 0\ntags = []\n",
            "ids.toml:3:8 (uav[0].tags): expected at least one tag id",
            "uav 0",
        ),
        (
            "[[uav]]\nuav = 0\ntags = [1, -4]\n",
            "ids.toml:3:12 (uav[0].tags): expected a non-negative integer log id",
            "\"-4\"",
        ),
        (
            "[[uav]]\nuav = 0\ntags = [1, 2]\n[[station]]\nstation = 0\nlog_id = 2\n",
            "ids.toml:6:10 (station[0].log_id): duplicate log id 2",
            "first given at line 3",
        ),
        (
            "[[uav]]\nuav = 0\ntags = [1]\n[[station]]\nstation = -1\nlog_id = 2\n",
            "ids.toml:5:11 (station[0].station): expected a non-negative integer station id",
            "\"-1\"",
        ),
        (
            "[[uav]]\nuav = 0\ntags = [1]\n[[station]]\nstation = 9\nlog_id = 2\n",
            "ids.toml:5:11 (station[0].station): expected a station id listed in the site (0, 1, 2, 3, 4, 5)",
            "\"9\"",
        ),
    ];
    for (ids, at, words) in cases {
        assert_located(&import_err(&log, ids, &site, &o), at, words);
    }
    let ok = IdMap::parse("ids.toml", IDS).unwrap();
    assert_eq!(ok.uavs, 3);
    assert_eq!(ok.tags_of(1), [21, 22]);
    assert_eq!(ok.node(105), Some(Node::Station { station: 5 }));
    assert_eq!(ok.node(12), Some(Node::Tag { uav: 0 }));
    assert_eq!(ok.node(13), None);
}

#[test]
fn site_errors_are_located() {
    let log = good_log();
    let o = opts(10.0);
    let cases: [(&str, &str, &str); 6] = [
        (
            "station,e_m,n_m,u_m,reference\n0,0,0,0,0\n1,1,1,1,0\n",
            "site.csv (reference): expected exactly one station with reference = 1",
            "found none among 2",
        ),
        (
            "station,e_m,n_m,u_m,reference\n0,0,0,0,1\n1,1,1,1,1\n",
            "site.csv:3:5 (reference): expected exactly one",
            "station 1 as well as station 0 (line 2)",
        ),
        (
            "station,e_m,n_m,u_m,reference\n0,0,0,0,1\n0,1,1,1,0\n",
            "site.csv:3:1 (station): duplicate station 0",
            "first given at line 2",
        ),
        (
            "station,e_m,n_m,u_m,reference\n0,0,0,0,yes\n",
            "site.csv:2:5 (reference): expected 0 or 1",
            "\"yes\"",
        ),
        (
            "station,lat_deg,lon_deg,h_m,reference\n0,91,0,0,1\n",
            "site.csv:2:2 (lat_deg): expected a latitude in [-90, 90] degrees",
            "\"91\"",
        ),
        (
            "station,lat_deg,lon_deg,u_m,reference\n0,1,0,0,1\n",
            "site.csv:1:4 (u_m): unexpected column",
            "h_m",
        ),
    ];
    for (site, at, words) in cases {
        assert_located(&import_err(&log, IDS, site, &o), at, words);
    }
}

#[test]
fn truth_and_height_errors_are_located() {
    let log = good_log();
    let site = site_csv();
    let o = opts(10.0);
    let with = |truth: Option<&str>, height: Option<&str>| {
        let mut src = sources(&log, IDS, &site);
        src.truth = truth.map(|text| Input {
            name: "truth.csv",
            text,
        });
        src.height = height.map(|text| Input {
            name: "height.csv",
            text,
        });
        import(&src, &o).unwrap_err()
    };
    let t = "t_s,uav,e_m,n_m,u_m\n5000,0,1,2,3\n5000,3,1,2,3\n";
    assert_located(
        &with(Some(t), None),
        "truth.csv:3:2 (uav): expected a UAV id below 3 (the id map's UAVs)",
        "\"3\"",
    );
    let t = "t_s,uav,e_m,n_m,u_m\n5000,0,1,2,3\n5001,0,1,2,3\n5000,0,1,2,4\n";
    assert_located(
        &with(Some(t), None),
        "truth.csv:4:1 (t_s): duplicate truth sample of uav 0 at t_s 5000",
        "first given at line 2",
    );
    let t = "t_s,uav,e_m,n_m,u_m\n5000,0,1,nan,3\n";
    assert_located(
        &with(Some(t), None),
        "truth.csv:2:4 (n_m): expected a finite number",
        "\"nan\"",
    );
    let h = "t_s,uav,u_m,std_m\n5000,7,1,1\n";
    assert_located(
        &with(None, Some(h)),
        "height.csv:2:2 (uav): expected a UAV id below 3",
        "\"7\"",
    );
    let h = "t_s,uav,u_m,std_m\n5000,0,1,one\n";
    assert_located(
        &with(None, Some(h)),
        "height.csv:2:4 (std_m): expected a number",
        "\"one\"",
    );
}

#[test]
fn options_out_of_range_are_refused() {
    let log = good_log();
    let site = site_csv();
    let check = |f: &dyn Fn(&mut ImportOptions), words: &str| {
        let mut o = opts(10.0);
        f(&mut o);
        let e = import_err(&log, IDS, &site, &o);
        assert!(matches!(e, ImportError::Option { .. }), "{e:?}");
        assert!(e.to_string().contains(words), "{words:?}: {e}");
    };
    check(
        &|o| o.rate_hz = 0.0,
        "--rate-hz: expected a rate in (0, 1000] Hz, found 0",
    );
    check(&|o| o.rate_hz = f64::NAN, "--rate-hz");
    check(
        &|o| o.same_time_s = 0.05,
        "--same-time-s: expected a tolerance in [0, 0.05) s",
    );
    check(&|o| o.same_time_s = -1.0, "--same-time-s");
    check(
        &|o| o.end_s = Some(T0 - 1.0),
        "--end-s: expected a time >= --start-s 5000",
    );
    check(
        &|o| o.start_s = Some(T0 + 10.0),
        "--start-s: expected a start at or before the log's last time 5000.1",
    );
    check(&|o| o.truth_gap_s = 0.0, "--truth-gap-s");
    check(&|o| o.end_s = Some(T0 + 1e7), "--end-s: the epochs");
}

// ---------------------------------------------------------------- files

/// `dir/name` with `text`.
fn put(dir: &std::path::Path, name: &str, text: &str) -> std::path::PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

fn tmp(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("dgcc-import-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn files_are_named_by_their_paths_and_missing_ones_are_io_errors() {
    let dir = tmp("paths");
    let paths = ImportPaths {
        ranges: put(&dir, "flight.csv", "t_s,from,to,range_m\n5000,11,100,x\n"),
        ids: put(&dir, "ids.toml", IDS),
        site: put(&dir, "site.csv", &site_csv()),
        truth: None,
        height: Some(dir.join("missing.csv")),
    };
    let e = import_files(&paths, &opts(10.0)).unwrap_err();
    assert!(matches!(e, ImportError::Io { .. }), "{e:?}");
    assert!(e.to_string().contains("missing.csv"), "{e}");
    let paths = ImportPaths {
        height: None,
        ..paths
    };
    let e = import_files(&paths, &opts(10.0)).unwrap_err();
    let at = format!(
        "{}:2:4 (range_m): expected a number",
        dir.join("flight.csv").display()
    );
    assert!(e.to_string().starts_with(&at), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// Round trip through the files: generated log -> import -> write ->
/// `read_dataset` -> the rows expected by the log's design (1e-9), truth,
/// init and heights included. Needs the reader and writer of `t_meas_s`
/// and `alt.csv` (format version 3).
#[test]
fn round_trip_generated_log_to_dataset_files() {
    let h = hundred(30);
    let times: Vec<f64> = (0..=31).map(|i| T0 - 0.05 + 0.1 * f64::from(i)).collect();
    let truth = truth_log(&times, 3, pos);
    let mut heights = String::from("t_s,uav,u_m,std_m\n");
    for k in 0..=30u32 {
        for u in 0..3 {
            let t = T0 + f64::from(k) * 0.1 + 0.003;
            let _ = writeln!(heights, "{t},{u},{},0.5", pos(u, t)[2]);
        }
    }
    let dir = tmp("round-trip");
    let input = dir.join("in");
    std::fs::create_dir_all(&input).unwrap();
    let paths = ImportPaths {
        ranges: put(&input, "flight.csv", &h.log),
        ids: put(&input, "ids.toml", IDS),
        site: put(&input, "site.csv", &site_csv()),
        truth: Some(put(&input, "truth_log.csv", &truth)),
        height: Some(put(&input, "height_log.csv", &heights)),
    };
    let imp = import_files(&paths, &opts(10.0)).unwrap();
    let out = dir.join("dataset");
    write_imported(&imp, &out).unwrap();
    let md = std::fs::read_to_string(out.join(REPORT_FILE)).unwrap();
    assert!(md.starts_with("# Import report: test"), "{md}");
    let back = crate::dataset::read_dataset(&out).unwrap();
    assert_eq!(back.meta.format_version, 3);
    assert_eq!(back.meta.uavs, 3);
    assert_ub_rows(&back.ub, &h.ub);
    assert_uu_rows(&back.uu, &h.uu);
    let truth = back.truth.as_ref().unwrap();
    assert_eq!(truth.len(), 31 * 3);
    for r in truth {
        let p = pos(r.uav, r.t_s);
        assert!(
            (0..3)
                .all(|a| (r.state.pos[a] - p[a]).abs() < 1e-9
                    && (r.state.vel[a] - VEL[a]).abs() < 1e-9),
            "{r:?}"
        );
    }
    let init = back.init.as_ref().unwrap();
    assert!((0..3).all(|u| (0..3).all(|a| (init[u].pos[a] - pos(u, T0)[a]).abs() < 1e-9)));
    let alt = back.alt.as_ref().unwrap();
    assert_eq!(alt.len(), 31 * 3);
    assert!(
        alt.iter()
            .all(|a| a.std_m == 0.5 && (a.u_m - pos(a.uav, a.t_s)[2]).abs() < 1e-9)
    );
    assert_eq!(back, imp.dataset);
    let _ = std::fs::remove_dir_all(&dir);
}
