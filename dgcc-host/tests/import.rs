//! `dgcc import` end to end through the binary: a recorded-style flight log
//! (asynchronous ranges of two tags per UAV, with noise and junk lines)
//! generated from the simulator's paper route, imported, then run.

use std::fmt::Write as _;
use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use dgcc_host::dataset::read_dataset;
use dgcc_host::sim::trajectory::{self, RoutePlan};

/// The logger's time of the route's t = 0, s (a Unix-like time base).
const T0: f64 = 1_700_000_000.0;

fn dgcc(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_dgcc"))
        .args(args)
        .output()
        .expect("the dgcc binary runs")
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("dgcc-import-e2e-{}-{name}", std::process::id()));
    let _ = fs::remove_dir_all(&d);
    fs::create_dir_all(&d).unwrap();
    d
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// Uniform [0, 1) and standard normal draws (a fixed LCG, Box-Muller).
struct Rng(u64);
impl Rng {
    fn uniform(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
    fn normal(&mut self) -> f64 {
        let u = self.uniform().max(1e-300);
        (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * self.uniform()).cos()
    }
}

/// The input files of a 40 s flight of the paper's three UAVs.
struct Flight {
    dir: PathBuf,
    log: PathBuf,
    ids: PathBuf,
    site: PathBuf,
    truth: PathBuf,
    height: PathBuf,
}

fn flight(name: &str) -> Flight {
    let epochs = 400;
    let truth = trajectory::generate(&RoutePlan::paper(), epochs).unwrap();
    let uavs = trajectory::UAVS;
    // Position of `uav` at route time `t` (s): linear between the 10 Hz rows.
    let at = |uav: usize, t: f64| -> [f64; 3] {
        let x = (t * 10.0).clamp(0.0, f64::from(epochs - 1) - 1e-9);
        let k = x.floor() as usize;
        let w = x - k as f64;
        let (a, b) = (
            truth[k * uavs + uav].state.pos,
            truth[(k + 1) * uavs + uav].state.pos,
        );
        [0, 1, 2].map(|i| a[i] + w * (b[i] - a[i]))
    };
    let stations = dgcc_core::SPEC_SITE_ENU;
    let dist = |a: [f64; 3], b: [f64; 3]| {
        ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
    };
    let mut rng = Rng(42);
    let mut log = String::from("# logger 3, flight 12\nt_s,from,to,range_m\n");
    let t_end = f64::from(epochs - 1) / 10.0 - 0.2;
    // Tags 10 i + 1 and 10 i + 2 on UAV i; stations' log ids 200 + s.
    for uav in 0..uavs {
        for tag in [10 * uav as u64 + 1, 10 * uav as u64 + 2] {
            // Each tag: a ~10 Hz TWR cycle over the stations and the first tag
            // of each peer, 2 ms per exchange. UAVs 0 and 1 range with both
            // tags in lockstep (the second 1 ms after the first: same-time
            // pairs); UAV 2's tags each have their own period and phase.
            let lockstep = uav < 2;
            let period = if lockstep {
                0.1
            } else {
                0.1 * (1.0 + 0.013 * tag as f64)
            };
            let mut t = if lockstep {
                0.05 + 0.001 * f64::from(tag % 10 == 2)
            } else {
                0.05 + 0.03 * rng.uniform()
            };
            while t < t_end {
                for st in 0..stations.len() {
                    let tm = t + 0.002 * st as f64;
                    let r = dist(at(uav, tm), stations[st]) + 0.5 * rng.normal();
                    let _ = writeln!(log, "{},{tag},{},{r}", T0 + tm, 200 + st);
                }
                if tag % 10 == 1 {
                    for peer in (0..uavs).filter(|&p| p != uav) {
                        let tm = t + 0.012 + 0.002 * peer as f64;
                        let r = dist(at(uav, tm), at(peer, tm)) + 0.3 * rng.normal();
                        let _ = writeln!(log, "{},{tag},{},{r}", T0 + tm, 10 * peer + 1);
                    }
                }
                t += period;
            }
        }
    }
    // Junk a logger writes: an unknown tag, a failed exchange, a self-range.
    let _ = writeln!(log, "{},99,200,1234.5", T0 + 1.0);
    let _ = writeln!(log, "{},1,201,nan", T0 + 1.5);
    let _ = writeln!(log, "{},1,2,0.4", T0 + 2.0);

    let mut ids = String::from("# flight 12: two tags per UAV\n");
    for uav in 0..uavs {
        let _ = writeln!(
            ids,
            "[[uav]]\nuav = {uav}\ntags = [{}, {}]\n",
            10 * uav + 1,
            10 * uav + 2
        );
    }
    for st in 0..stations.len() {
        let _ = writeln!(ids, "[[station]]\nstation = {st}\nlog_id = {}\n", 200 + st);
    }
    let mut site = String::from("station,e_m,n_m,u_m,reference\n");
    for (st, p) in stations.iter().enumerate() {
        let _ = writeln!(
            site,
            "{st},{},{},{},{}",
            p[0],
            p[1],
            p[2],
            u8::from(st == 0)
        );
    }
    let mut truth_log = String::from("t_s,uav,e_m,n_m,u_m\n");
    for r in &truth {
        let p = r.state.pos;
        let _ = writeln!(
            truth_log,
            "{},{},{},{},{}",
            T0 + r.t_s,
            r.uav,
            p[0],
            p[1],
            p[2]
        );
    }
    let mut height = String::from("t_s,uav,u_m,std_m\n");
    for k in 0..(epochs / 2) {
        for uav in 0..uavs {
            let t = f64::from(k) * 0.2 + 0.007;
            let _ = writeln!(
                height,
                "{},{uav},{},2",
                T0 + t,
                at(uav, t)[2] + 2.0 * rng.normal()
            );
        }
    }
    let dir = tmp(name);
    let put = |file: &str, text: &str| {
        let p = dir.join(file);
        fs::write(&p, text).unwrap();
        p
    };
    Flight {
        log: put("flight.csv", &log),
        ids: put("ids.toml", &ids),
        site: put("site.csv", &site),
        truth: put("truth_log.csv", &truth_log),
        height: put("height_log.csv", &height),
        dir,
    }
}

/// `dgcc import` of a generated flight, then `dgcc run` on the dataset.
/// Needs the dataset reader of `t_meas_s` / `alt.csv` (format version 3).
#[test]
fn import_then_run_a_generated_flight() {
    let f = flight("run");
    let ds = f.dir.join("dataset");
    let out = dgcc(&[
        "import",
        "--ranges",
        s(&f.log),
        "--ids",
        s(&f.ids),
        "--site",
        s(&f.site),
        "--truth",
        s(&f.truth),
        "--height",
        s(&f.height),
        "--rate-hz",
        "10",
        "--out",
        s(&ds),
        "--name",
        "flight-12",
    ]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{}\n{stdout}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(stdout.contains("dgcc: imported flight-12: "), "{stdout}");
    assert!(
        stdout.contains("1 unknown id (not in the id map)"),
        "{stdout}"
    );
    assert!(
        stdout.contains("1 non-positive or non-finite range"),
        "{stdout}"
    );
    assert!(stdout.contains("1 self-range"), "{stdout}");
    assert!(
        stdout.contains("init.csv from the truth at epoch 0"),
        "{stdout}"
    );
    let report = fs::read_to_string(ds.join("import_report.md")).unwrap();
    assert!(report.contains("| `ub.csv` rows |"), "{report}");

    let d = read_dataset(&ds).unwrap();
    assert_eq!(d.meta.name, "flight-12");
    assert_eq!(
        (d.meta.uavs, d.meta.rate_hz, d.meta.format_version),
        (3, 10.0, 3)
    );
    // Every UAV ranges to every station about every 0.1 s; UAVs 0 and 1's
    // U-B rows are means of their two tags; every row is within half an
    // epoch of its epoch.
    assert!(d.ub.len() > 300 * 18, "{}", d.ub.len());
    let merged = report
        .lines()
        .find_map(|l| {
            l.strip_prefix("| merged rows (mean of same-time measurements of several tags) | ")
        })
        .and_then(|l| l.split(' ').next())
        .and_then(|n| n.parse::<usize>().ok())
        .unwrap_or_else(|| panic!("{report}"));
    assert!(merged > 300 * 12, "{merged}\n{report}");
    assert!(d.uu.len() > 300 * 6, "{}", d.uu.len());
    for r in &d.ub {
        assert!((r.t_meas() - r.t_s).abs() <= 0.05 + 1e-6, "{r:?}");
        assert!(r.t_meas_s.is_some());
    }
    assert!(d.init.is_some() && d.truth.is_some() && d.alt.is_some());
    assert!(d.ub[0].t_s >= T0 && d.ub[0].t_s < T0 + 0.1, "{:?}", d.ub[0]);

    let run = f.dir.join("run");
    let out = dgcc(&["run", s(&ds), "--algo", "d-ekf,dgcc-akf", "--out", s(&run)]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{}\n{stdout}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        stdout.contains("initial state from init.csv at epoch 0"),
        "{stdout}"
    );
    let summary = fs::read_to_string(run.join("summary.csv")).unwrap();
    let mean = |algo: &str| -> f64 {
        let line = summary
            .lines()
            .find(|l| l.starts_with(&format!("{algo},all,all,")))
            .unwrap_or_else(|| panic!("{algo}: {summary}"));
        line.split(',').nth(3).unwrap().parse().unwrap()
    };
    // 0.5 m U-B and 0.3 m U-U noise over the network: metre-level errors.
    for algo in ["d-ekf", "dgcc-akf"] {
        let m = mean(algo);
        assert!(
            m.is_finite() && m > 0.0 && m < 10.0,
            "{algo}: {m}\n{summary}"
        );
    }
    let _ = fs::remove_dir_all(&f.dir);
}

#[test]
fn import_errors_are_one_located_line() {
    let f = flight("bad");
    let ds = f.dir.join("dataset");
    let ids = f.dir.join("bad_ids.toml");
    fs::write(&ids, "[[uav]]\nuav = 0\ntags = [1, 1]\n").unwrap();
    let out = dgcc(&[
        "import",
        "--ranges",
        s(&f.log),
        "--ids",
        s(&ids),
        "--site",
        s(&f.site),
        "--rate-hz",
        "10",
        "--out",
        s(&ds),
    ]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(err.lines().count(), 1, "{err}");
    let want = format!(
        "dgcc: error: {}:3:12 (uav[0].tags): duplicate log id 1",
        ids.display()
    );
    assert!(err.starts_with(&want), "{err}");
    assert!(!ds.exists(), "nothing is written on error");

    let out = dgcc(&[
        "import",
        "--ranges",
        s(&f.log),
        "--ids",
        s(&f.ids),
        "--site",
        s(&f.site),
        "--rate-hz",
        "0",
        "--out",
        s(&ds),
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && err.contains("--rate-hz: expected a rate"),
        "{err}"
    );
    let out = dgcc(&[
        "import",
        "--ranges",
        s(&f.log),
        "--ids",
        s(&f.ids),
        "--site",
        s(&f.site),
        "--rate-hz",
        "10",
        "--out",
        s(&ds),
        "--uu-rows",
        "responder",
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && err.contains("expected initiator or both"),
        "{err}"
    );
    let _ = fs::remove_dir_all(&f.dir);
}
