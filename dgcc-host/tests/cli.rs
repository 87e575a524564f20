//! The `dgcc` binary end to end (std::process::Command on the built binary).

use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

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
        "algo,run,epoch,t_s,uav,e_m,n_m,u_m,ve_mps,vn_mps,vu_mps,pos_std_m,sigma_ub_m,sigma_uu_m,lambda_ub,lambda_uu"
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
        assert_eq!(r.len(), 16);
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
    let _ = fs::remove_dir_all(&out_dir);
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
    let _ = fs::remove_dir_all(&o);
}
