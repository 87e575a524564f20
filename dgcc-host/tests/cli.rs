//! The `dgcc` binary end to end (std::process::Command on the built binary).

use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use dgcc_host::dataset::write_dataset;
use dgcc_host::sim::{Scenario, SimConfig, Twin, simulate_with};

fn dgcc(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_dgcc"))
        .args(args)
        .output()
        .expect("the dgcc binary runs")
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("dgcc-cli-{}-{name}", std::process::id()));
    let _ = fs::remove_dir_all(&d);
    d
}

fn tiny() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../fixtures/tiny")
}

fn header(path: &Path) -> String {
    let text = fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    text.lines().next().unwrap_or_default().to_string()
}

/// One line on stderr, `dgcc: error: ...`, exit code != 0, no panic text.
#[track_caller]
fn assert_one_line_error(out: &Output) {
    assert!(!out.status.success(), "expected a failure");
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(err.lines().count(), 1, "stderr: {err}");
    assert!(err.starts_with("dgcc: error: "), "stderr: {err}");
    assert!(
        !err.contains("panicked") && !err.contains("RUST_BACKTRACE"),
        "{err}"
    );
}

#[test]
fn run_on_the_tiny_fixture_end_to_end() {
    let out_dir = tmp("tiny");
    let out = dgcc(&[
        "run",
        tiny().to_str().unwrap(),
        "--algo",
        "all",
        "--out",
        out_dir.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("least-squares start"), "{stdout}");
    assert_eq!(
        header(&out_dir.join("estimates.csv")),
        "algo,run,epoch,t_s,uav,e_m,n_m,u_m,ve_mps,vn_mps,vu_mps,pos_std_m,sigma_ub_m,sigma_uu_m,lambda_ub,lambda_uu,cov_ee_m2,cov_en_m2,cov_eu_m2,cov_nn_m2,cov_nu_m2,cov_uu_m2"
    );
    assert_eq!(
        header(&out_dir.join("runs.csv")),
        "algo,run,uav,period,rms3d_m"
    );
    assert_eq!(
        header(&out_dir.join("summary.csv")),
        "algo,uav,period,mean_m,p95_m,ci95_lo_m,ci95_hi_m,dz,effect,p_holm,significant,better_than_dgcc"
    );
    let est = fs::read_to_string(out_dir.join("estimates.csv")).unwrap();
    // 8 algorithms x 2 UAVs x the epochs from the start on (12 epochs, start at 9 or earlier).
    let rows: Vec<Vec<&str>> = est
        .lines()
        .skip(1)
        .map(|l| l.split(',').collect())
        .collect();
    assert!(
        !rows.is_empty() && rows.len().is_multiple_of(16),
        "{}",
        rows.len()
    );
    for r in &rows {
        assert_eq!(r.len(), 22);
        // The six covariance fields: 9 significant digits, and the NEES
        // recomputed from them is a finite non-negative number.
        let cov: Vec<f64> = r[16..22].iter().map(|v| v.parse().unwrap()).collect();
        assert!(
            r[16..22]
                .iter()
                .all(|v| *v == "0" || v.chars().filter(|c| c.is_ascii_digit()).count() >= 9),
            "{r:?}"
        );
        assert!(cov[0] > 0.0 && cov[3] > 0.0 && cov[5] > 0.0, "{r:?}");
        // pos_std_m is sqrt of the trace of the same block.
        let tr: f64 = cov[0] + cov[3] + cov[5];
        let std: f64 = r[11].parse().unwrap();
        assert!((tr.sqrt() - std).abs() <= 1e-6 * std.max(1.0), "{r:?}");
        // At least 6 decimals for metres.
        assert!(
            r[5].split('.').nth(1).is_some_and(|d| d.len() >= 6),
            "{r:?}"
        );
        // S-EKF has no U-U rows and no lambda; DGCC-AKF has lambda with 9 significant digits.
        if r[0] == "s-ekf" {
            assert!(
                r[13].is_empty() && r[14].is_empty() && r[15].is_empty(),
                "{r:?}"
            );
        }
        if r[0] == "dgcc-akf" && !r[14].is_empty() {
            let digits = r[14].chars().filter(|c| c.is_ascii_digit()).count();
            assert!(digits >= 9, "{r:?}");
        }
        if r[0] == "d-ekf" {
            assert!(r[14].is_empty() && r[15].is_empty(), "{r:?}");
        }
    }
    let summary = fs::read_to_string(out_dir.join("summary.csv")).unwrap();
    assert!(
        summary.lines().any(|l| l.starts_with("dgcc-akf,all,all,")),
        "{summary}"
    );
    assert_eq!(
        header(&out_dir.join("consistency.csv")),
        "algo,uav,period,anees,anees_lo95,anees_hi95,frac_nees_le_chi2_95"
    );
    let _ = fs::remove_dir_all(&out_dir);
}

/// `--ignore-time-tags` sets every range's offset to 0: on a dataset
/// without `t_meas_s` columns (the tiny fixture) the estimates are the same
/// bytes as without the flag, and the run says the tags were ignored.
#[test]
fn ignore_time_tags_on_an_untagged_dataset_changes_nothing() {
    let (with, without) = (tmp("tags-used"), tmp("tags-ignored"));
    let data = tiny();
    let run = |out: &Path, extra: &[&str]| {
        let mut args = vec!["run", data.to_str().unwrap(), "--algo", "dgcc-akf,s-ekf"];
        args.extend_from_slice(&["--out", out.to_str().unwrap()]);
        args.extend_from_slice(extra);
        let o = dgcc(&args);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        String::from_utf8_lossy(&o.stdout).into_owned()
    };
    let said = run(&with, &[]);
    assert!(!said.contains("time tags ignored"), "{said}");
    let said = run(&without, &["--ignore-time-tags"]);
    assert!(said.contains("time tags ignored"), "{said}");
    let read = |d: &Path| fs::read(d.join("estimates.csv")).unwrap();
    assert!(!read(&with).is_empty());
    assert_eq!(read(&with), read(&without));
    let _ = fs::remove_dir_all(&with);
    let _ = fs::remove_dir_all(&without);
}

#[test]
fn bad_input_is_one_line_and_a_failure() {
    let out_dir = tmp("bad");
    let o = out_dir.to_str().unwrap();
    assert_one_line_error(&dgcc(&["run", "/definitely/not/a/dataset", "--out", o]));
    assert_one_line_error(&dgcc(&[
        "run",
        tiny().to_str().unwrap(),
        "--algo",
        "kalman",
        "--out",
        o,
    ]));
    assert_one_line_error(&dgcc(&[
        "run",
        tiny().to_str().unwrap(),
        "--out",
        o,
        "--alpha",
        "2",
    ]));
    assert_one_line_error(&dgcc(&[
        "run",
        tiny().to_str().unwrap(),
        "--out",
        o,
        "--mc",
        "0",
    ]));
    assert_one_line_error(&dgcc(&["run", "--no-such-flag"]));
    assert_one_line_error(&dgcc(&["simulate", "--scenario", "exp9", "--out", o]));
    assert_one_line_error(&dgcc(&["reproduce", "--mc", "x"]));
    // A corrupted copy of the fixture: a non-numeric range.
    let bad = tmp("corrupt");
    fs::create_dir_all(&bad).unwrap();
    for f in ["dataset.toml", "site.csv", "ub.csv", "uu.csv", "truth.csv"] {
        fs::copy(tiny().join(f), bad.join(f)).unwrap();
    }
    let ub = fs::read_to_string(bad.join("ub.csv")).unwrap();
    let mut lines: Vec<String> = ub.lines().map(String::from).collect();
    let last = lines.len() - 1;
    let mut fields: Vec<String> = lines[last].split(',').map(String::from).collect();
    *fields.last_mut().unwrap() = "abc".into();
    lines[last] = fields.join(",");
    fs::write(bad.join("ub.csv"), lines.join("\n") + "\n").unwrap();
    let out = dgcc(&["run", bad.to_str().unwrap(), "--out", o]);
    assert_one_line_error(&out);
    assert!(String::from_utf8_lossy(&out.stderr).contains("ub.csv"));
    let _ = fs::remove_dir_all(&bad);
    let _ = fs::remove_dir_all(&out_dir);
}

#[test]
fn replay_monte_carlo_is_the_same_with_one_and_two_jobs() {
    let ds = tmp("mc-ds");
    let out = dgcc(&[
        "simulate",
        "--scenario",
        "exp1-faults",
        "--seed",
        "4",
        "--epochs",
        "150",
        "--out",
        ds.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let mut texts = Vec::new();
    for jobs in ["1", "2"] {
        let o = tmp(&format!("mc-{jobs}"));
        let out = dgcc(&[
            "run",
            ds.to_str().unwrap(),
            "--algo",
            "s-ekf,d-ekf,dgcc-akf",
            "--mc",
            "4",
            "--jobs",
            jobs,
            "--seed",
            "3",
            "--out",
            o.to_str().unwrap(),
        ]);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let read = |f: &str| fs::read_to_string(o.join(f)).unwrap();
        texts.push((read("estimates.csv"), read("runs.csv"), read("summary.csv")));
        let _ = fs::remove_dir_all(&o);
    }
    assert_eq!(texts[0], texts[1]);
    let (est, runs, summary) = &texts[0];
    // Runs 0..4 of three algorithms, 150 epochs, 3 UAVs.
    assert_eq!(est.lines().count(), 1 + 4 * 3 * 150 * 3);
    assert!(runs.lines().any(|l| l.starts_with("d-ekf,3,")));
    // S-EKF sees only the recorded U-B rows: the same in every run.
    let sekf: Vec<&str> = runs
        .lines()
        .map(|l| l.split(',').collect::<Vec<_>>())
        .filter(|f| f[0] == "s-ekf" && f[2] == "2" && f[3] == "all")
        .map(|f| f[4])
        .collect();
    assert_eq!(sekf.len(), 4);
    assert!(sekf.iter().all(|v| *v == sekf[0]), "{sekf:?}");
    // With 4 runs there are CIs and comparisons against DGCC-AKF.
    let d = summary
        .lines()
        .find(|l| l.starts_with("d-ekf,2,all,"))
        .unwrap();
    let f: Vec<&str> = d.split(',').collect();
    assert_eq!(f.len(), 12);
    assert!(f.iter().skip(3).all(|v| !v.is_empty()), "{d}");
    let _ = fs::remove_dir_all(&ds);
}

/// `simulate --route` picks the route and prints the visibility histograms
/// of epochs >= 300; an unknown route is a one-line error.
#[test]
fn simulate_prints_the_visibility_of_its_route() {
    let mut shares = Vec::new();
    for route in ["paper", "east"] {
        let ds = tmp(&format!("route-{route}"));
        let out = dgcc(&[
            "simulate",
            "--scenario",
            "exp4",
            "--route",
            route,
            "--out",
            ds.to_str().unwrap(),
        ]);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let stdout = String::from_utf8_lossy(&out.stdout).to_string();
        assert!(stdout.contains(&format!("(route {route},")), "{stdout}");
        assert!(
            stdout.contains("visibility per UAV-epoch from epoch 300 (11700 UAV-epochs)"),
            "{stdout}"
        );
        // The share with >= 4 stations above 10 deg, from the stations line.
        let line = stdout
            .lines()
            .find(|l| l.contains("stations above 10 deg (geometry)"))
            .unwrap();
        let share: f64 = line
            .rsplit(">= 4: ")
            .next()
            .and_then(|t| t.trim_end_matches(" %").parse().ok())
            .unwrap();
        shares.push(share);
        let _ = fs::remove_dir_all(&ds);
    }
    // Epochs 300-4200: the paper route is over the network from its first
    // 60-100 s on, the east route beside it.
    assert!(shares[0] > 80.0 && shares[1] < 60.0, "{shares:?}");
    let o = tmp("route-bad");
    assert_one_line_error(&dgcc(&[
        "simulate",
        "--scenario",
        "exp1",
        "--route",
        "west",
        "--out",
        o.to_str().unwrap(),
    ]));
}

#[test]
fn small_reproduce_writes_its_files() {
    let o = tmp("reproduce");
    let out = dgcc(&[
        "reproduce",
        "--mc",
        "3",
        "--epochs",
        "600",
        "--jobs",
        "2",
        "--out",
        o.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        stdout.contains("Table 4") && stdout.contains("Table 5"),
        "{stdout}"
    );
    for f in [
        "table4.md",
        "table5.md",
        "timing.md",
        "visibility.md",
        "verdict.md",
        "turns.md",
        "exp1/summary.csv",
        "exp4/runs.csv",
        "exp1-faults/summary.csv",
        "fig6_rms3d_exp1-4.png",
        "fig7_uav3_faults.svg",
        "fig8_uav3_periods.png",
    ] {
        let p = o.join(f);
        assert!(
            fs::metadata(&p).is_ok_and(|m| m.len() > 0),
            "{}",
            p.display()
        );
    }
    let t4 = fs::read_to_string(o.join("table4.md")).unwrap();
    assert!(
        t4.contains("| Exp. 1 | Mean (m) |") && t4.contains("(2.45)"),
        "{t4}"
    );
    let vis = fs::read_to_string(o.join("visibility.md")).unwrap();
    for name in ["exp1", "exp2", "exp3", "exp4", "exp1-faults"] {
        assert!(
            vis.contains(&format!("#### {name} (epochs >= 300, 900 UAV-epochs)")),
            "{vis}"
        );
    }
    assert!(vis.contains("(route paper)") && stdout.contains("(route paper)"));
    let s = fs::read_to_string(o.join("exp1-faults/summary.csv")).unwrap();
    assert!(s.lines().any(|l| l.starts_with("dgcc-akf,2,normal,")));
    assert!(s.lines().any(|l| l.starts_with("d-akf,2,all,")));
    let s = fs::read_to_string(o.join("exp2/summary.csv")).unwrap();
    assert!(
        s.lines()
            .any(|l| l.starts_with("vbakf,all,post-convergence,"))
    );
    for f in [
        "faults.md",
        "consistency.md",
        "exp1/consistency.csv",
        "exp1-faults/consistency.csv",
        "exp1-faults/fault_cost.csv",
        "exp1-faults/fault_cost.md",
        "faults-ref/fault_cost.csv",
        "faults-multi/fault_cost.csv",
        "faults-nlos/fault_cost.md",
    ] {
        let p = o.join(f);
        assert!(
            fs::metadata(&p).is_ok_and(|m| m.len() > 0),
            "{}",
            p.display()
        );
    }
    // The verdict (Exp. 1 and every family) and the turn table.
    let v = fs::read_to_string(o.join("verdict.md")).unwrap();
    for name in [
        "exp1",
        "exp1-faults",
        "faults-ref",
        "faults-multi",
        "faults-nlos",
    ] {
        assert!(
            v.contains(&format!("#### {name}: within 2 % of the best (3 MC runs)")),
            "{v}"
        );
    }
    assert!(
        v.contains("| dgcc-akf / best | dgcc-robust / best |"),
        "{v}"
    );
    assert!(
        v.contains("dgcc-robust: ") && v.contains(" cells within 2 % of the best."),
        "{v}"
    );
    let t = fs::read_to_string(o.join("turns.md")).unwrap();
    assert!(
        t.contains("#### exp1: turn epochs and straight legs (3 MC runs)"),
        "{t}"
    );
    let line = |a: &str| t.lines().any(|l| l.starts_with(&format!("| {a} | ")));
    for a in ["s-ekf", "d-akf", "mcc-ekf", "dgcc-akf", "dgcc-robust"] {
        assert!(line(a), "{a}: {t}");
    }
    let c = fs::read_to_string(o.join("exp3/consistency.csv")).unwrap();
    assert!(
        c.lines()
            .any(|l| l.starts_with("dgcc-akf,all,post-convergence,")),
        "{c}"
    );
    // Not a terminal: one progress line per finished task (4 scenarios, the
    // 4 fault families, and each family's two twins).
    let err = String::from_utf8_lossy(&out.stderr);
    let lines: Vec<&str> = err.lines().filter(|l| l.starts_with("dgcc: [")).collect();
    assert_eq!(lines.len(), 16, "{err}");
    assert!(
        lines[15].starts_with("dgcc: [16/16] faults-nlos-clairvoyant: 1 variant x 3 runs done in "),
        "{err}"
    );
    let _ = fs::remove_dir_all(&o);
}

/// Writes run 0 of exp1-faults (seed 2, `epochs` epochs) as simulated with `twin`.
fn write_exp1_faults(dir: &Path, epochs: u32, twin: Twin) {
    let cfg = SimConfig {
        twin,
        ..SimConfig::default()
    };
    let ds = simulate_with(&cfg, Scenario::Exp1Faults, 2, 0, epochs).unwrap();
    write_dataset(&ds, dir).unwrap();
}

fn csv_rows(path: &Path) -> Vec<Vec<String>> {
    fs::read_to_string(path)
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(String::from).collect())
        .collect()
}

/// `mean_m` of (algo, uav, period) in a summary.csv.
fn summary_mean(path: &Path, algo: &str, uav: &str, period: &str) -> f64 {
    let rows = csv_rows(path);
    let r = rows
        .iter()
        .find(|r| r[0] == algo && r[1] == uav && r[2] == period)
        .unwrap_or_else(|| panic!("no {algo},{uav},{period} in {}", path.display()));
    r[3].parse().unwrap()
}

/// `dgcc run --twin --clairvoyant` on a short exp1-faults (its U-U fault
/// window [1000, 1100)): fault_cost.csv holds, for each algorithm, UAV3's
/// uu-fault mean over the twin's D-EKF mean, with the twin's and the
/// clairvoyant's D-EKF means as `dgcc run` finds them on those datasets.
#[test]
fn run_with_twins_writes_the_fault_cost() {
    let base = tmp("twins");
    let (f, t, c) = (base.join("faulted"), base.join("twin"), base.join("clair"));
    write_exp1_faults(&f, 1100, Twin::Faulted);
    write_exp1_faults(&t, 1100, Twin::NoFaults);
    write_exp1_faults(&c, 1100, Twin::DropFaulty);
    let s = |p: &Path| p.to_str().unwrap().to_string();
    let run = |ds: &Path, algo: &str, out: &Path, extra: &[String]| {
        let mut args = vec![
            "run".to_string(),
            s(ds),
            "--algo".into(),
            algo.into(),
            "--out".into(),
            s(out),
        ];
        args.extend_from_slice(extra);
        let refs: Vec<&str> = args.iter().map(String::as_str).collect();
        let o = dgcc(&refs);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        o
    };
    let out = base.join("out");
    let o = run(
        &f,
        "d-ekf,dgcc-akf",
        &out,
        &["--twin".into(), s(&t), "--clairvoyant".into(), s(&c)],
    );
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("dgcc: [1/1] exp1-faults: 2 variants x 1 run done in ")
            && err.contains("dgcc: [2/2] exp1-faults (clairvoyant): 1 variant x 1 run done in "),
        "{err}"
    );
    assert_eq!(
        header(&out.join("fault_cost.csv")),
        "algo,uav,period,mean_m,twin_dekf_mean_m,fault_cost,clairvoyant_dekf_mean_m,clairvoyant_cost"
    );
    let rows = csv_rows(&out.join("fault_cost.csv"));
    // Fault periods are evaluated for every UAV (0-2) and the swarm ("all").
    assert_eq!(rows.len(), 8, "{rows:?}");
    // The twins on their own.
    let (ot, oc) = (base.join("out-twin"), base.join("out-clair"));
    run(&t, "d-ekf", &ot, &[]);
    run(&c, "d-ekf", &oc, &[]);
    for r in &rows {
        assert_eq!(r[2], "uu-fault", "{r:?}");
        let twin = summary_mean(&ot.join("summary.csv"), "d-ekf", &r[1], "uu-fault");
        let clair = summary_mean(&oc.join("summary.csv"), "d-ekf", &r[1], "uu-fault");
        let v: Vec<f64> = r[3..].iter().map(|x| x.parse().unwrap()).collect();
        let mean = summary_mean(&out.join("summary.csv"), &r[0], &r[1], "uu-fault");
        assert!((v[0] - mean).abs() < 1e-6, "{r:?} vs {mean}");
        assert!((v[1] - twin).abs() < 1e-6, "{r:?} vs {twin}");
        assert!((v[3] - clair).abs() < 1e-6, "{r:?} vs {clair}");
        assert!((v[2] - v[0] / v[1]).abs() < 1e-5, "{r:?}");
        assert!((v[4] - v[3] / v[1]).abs() < 1e-5, "{r:?}");
    }
    // The fault hurts D-EKF: its faulted mean is above the twin's.
    let dekf = rows
        .iter()
        .find(|r| r[0] == "d-ekf" && r[1] == "2")
        .unwrap();
    assert!(dekf[5].parse::<f64>().unwrap() > 1.0, "{dekf:?}");
    let md = fs::read_to_string(out.join("fault_cost.md")).unwrap();
    assert!(
        md.contains("| algorithm | uu-fault, UAV1 | uu-fault, UAV2 | uu-fault, UAV3 |"),
        "{md}"
    );
    assert!(md.contains("| clairvoyant d-ekf |"), "{md}");
    let cons = csv_rows(&out.join("consistency.csv"));
    assert!(
        cons.iter()
            .any(|r| r[0] == "dgcc-akf" && r[1] == "all" && r[2] == "all"),
        "{cons:?}"
    );
    // A twin with other epochs is refused in one line.
    let short = base.join("short");
    write_exp1_faults(&short, 1050, Twin::NoFaults);
    let o = dgcc(&[
        "run",
        &s(&f),
        "--algo",
        "d-ekf",
        "--out",
        &s(&base.join("out-bad")),
        "--twin",
        &s(&short),
    ]);
    assert_one_line_error(&o);
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("truth epochs differ"),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    // --clairvoyant needs --twin.
    assert!(
        !dgcc(&["run", &s(&f), "--out", &s(&out), "--clairvoyant", &s(&c)])
            .status
            .success()
    );
    let _ = fs::remove_dir_all(&base);
}

#[test]
fn simulate_writes_a_fault_family_and_its_twins() {
    let read = |d: &Path| dgcc_host::dataset::read_dataset(d).unwrap();
    let mut sets = Vec::new();
    for flag in [None, Some("--no-faults"), Some("--drop-faulty")] {
        let d = tmp(&format!("family-{}", flag.unwrap_or("faulted")));
        let mut args = vec![
            "simulate",
            "--scenario",
            "faults-multi",
            "--seed",
            "3",
            "--epochs",
            "1100",
            "--out",
            d.to_str().unwrap(),
        ];
        args.extend(flag);
        let out = dgcc(&args);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let toml = fs::read_to_string(d.join("dataset.toml")).unwrap();
        let status = match flag {
            None => "injected",
            Some("--no-faults") => "absent",
            _ => "dropped",
        };
        assert_eq!(toml.matches("[[fault]]").count(), 3, "{toml}");
        assert_eq!(
            toml.matches(&format!("status = \"{status}\"")).count(),
            3,
            "{toml}"
        );
        assert!(toml.starts_with("format_version = 2\n"), "{toml}");
        sets.push(read(&d));
        let _ = fs::remove_dir_all(&d);
    }
    // Epochs 1000..1100 of the +12/+18 m steps on UAV1-BS1/BS2: 200 rows.
    let (f, n, c) = (&sets[0], &sets[1], &sets[2]);
    let differ = f.ub.iter().zip(&n.ub).filter(|(a, b)| a != b).count();
    assert_eq!(differ, 200);
    assert_eq!(c.ub.len(), f.ub.len() - 200);
    assert_eq!(f.uu, n.uu);
    // The flags exclude each other, and need a scenario with faults.
    let o = tmp("family-bad");
    let o = o.to_str().unwrap();
    for args in [
        &["simulate", "--scenario", "exp1", "--no-faults", "--out", o][..],
        &[
            "simulate",
            "--scenario",
            "exp2",
            "--drop-faulty",
            "--out",
            o,
        ][..],
        &[
            "simulate",
            "--scenario",
            "faults-ref",
            "--no-faults",
            "--drop-faulty",
            "--out",
            o,
        ][..],
        &["simulate", "--scenario", "faults-none", "--out", o][..],
    ] {
        assert_one_line_error(&dgcc(args));
    }
}

/// `dgcc simulate --scenario lowalt --baro --jitter-ms J`: a version-3
/// dataset with time-tagged ranges and height rows, low over the site; a
/// jitter beyond one epoch period is refused in one line; without the
/// switches there is neither `alt.csv` nor a `t_meas_s` column; `dgcc run`
/// reads the new files.
#[test]
fn simulate_height_aids_and_time_tags() {
    let ds_dir = tmp("lowalt");
    let o = ds_dir.to_str().unwrap();
    let out = dgcc(&[
        "simulate",
        "--scenario",
        "lowalt",
        "--epochs",
        "60",
        "--baro",
        "--jitter-ms",
        "20",
        "--out",
        o,
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let stdout = String::from_utf8_lossy(&out.stdout).to_string();
    assert!(
        stdout.contains("dgcc: wrote lowalt (route paper"),
        "{stdout}"
    );
    assert!(
        stdout.contains("time-tagged within 20 ms, 180 height rows"),
        "{stdout}"
    );
    assert!(stdout.contains("format version 3"), "{stdout}");
    let ds = dgcc_host::dataset::read_dataset(&ds_dir).unwrap();
    assert_eq!(ds.meta.name, "lowalt");
    assert_eq!(ds.meta.format_version, 3);
    assert_eq!(
        header(&ds_dir.join("ub.csv")),
        "epoch,t_s,uav,station,range_m,t_meas_s"
    );
    assert_eq!(
        header(&ds_dir.join("uu.csv")),
        "epoch,t_s,uav,peer,range_m,t_meas_s"
    );
    assert_eq!(header(&ds_dir.join("alt.csv")), "epoch,t_s,uav,u_m,std_m");
    let alt = ds.alt.as_ref().unwrap();
    assert_eq!(alt.len(), 60 * 3);
    assert!(
        alt.iter()
            .all(|r| r.std_m == 1.0 && r.u_m > 400.0 && r.u_m < 520.0)
    );
    assert!(
        ds.ub
            .iter()
            .all(|r| r.t_meas_s.is_some_and(|t| (t - r.t_s).abs() <= 0.02))
    );
    let run_dir = tmp("lowalt-run");
    let out = dgcc(&[
        "run",
        o,
        "--algo",
        "d-ekf",
        "--out",
        run_dir.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );

    assert_one_line_error(&dgcc(&[
        "simulate",
        "--scenario",
        "exp1",
        "--jitter-ms",
        "150",
        "--out",
        o,
    ]));
    let plain = tmp("exp1-plain");
    let out = dgcc(&[
        "simulate",
        "--scenario",
        "exp1",
        "--epochs",
        "20",
        "--out",
        plain.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(!plain.join("alt.csv").exists());
    assert_eq!(
        header(&plain.join("ub.csv")),
        "epoch,t_s,uav,station,range_m"
    );
    let toml = fs::read_to_string(plain.join("dataset.toml")).unwrap();
    assert!(toml.starts_with("format_version = 1\n"), "{toml}");
    for d in [ds_dir, run_dir, plain] {
        let _ = fs::remove_dir_all(d);
    }
}
