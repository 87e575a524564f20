//! `dgcc simulate --uavs` end to end: swarm datasets are written, read and
//! run in the global-state mode up to its 8 UAVs; beyond, `dgcc run` fails
//! with one line that points to the local-state mode.

use std::fs;
use std::path::PathBuf;
use std::process::{Command, Output};

use dgcc_host::dataset::read_dataset;

fn dgcc(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_dgcc"))
        .args(args)
        .output()
        .expect("the dgcc binary runs")
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("dgcc-swarm-sim-{}-{name}", std::process::id()));
    let _ = fs::remove_dir_all(&d);
    d
}

#[track_caller]
fn ok(out: &Output) -> String {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

#[test]
fn swarm_datasets_and_the_global_mode_limit() {
    // L = 8: simulated, read back, and run by the global-state filter.
    let ds8 = tmp("formation-8");
    let out = ok(&dgcc(&[
        "simulate",
        "--scenario",
        "exp1",
        "--uavs",
        "8",
        "--pattern",
        "formation",
        "--epochs",
        "40",
        "--out",
        ds8.to_str().unwrap(),
    ]));
    assert!(
        out.contains("dgcc: wrote exp1-formation-8 (8 UAVs in formation pattern, U-U to the 6 nearest within 10000 m: 6.00 peers per UAV-epoch,"),
        "{out}"
    );
    let back = read_dataset(&ds8).unwrap();
    assert_eq!(back.meta.uavs, 8);
    assert_eq!(back.uu.len(), 40 * 8 * 6);
    let run8 = tmp("run-8");
    ok(&dgcc(&[
        "run",
        ds8.to_str().unwrap(),
        "--algo",
        "dgcc-akf",
        "--out",
        run8.to_str().unwrap(),
    ]));

    // L = 16, search, K = 3 within 3 km: read back; the global mode refuses it.
    let ds16 = tmp("search-16");
    let out = ok(&dgcc(&[
        "simulate",
        "--scenario",
        "exp1",
        "--uavs",
        "16",
        "--pattern",
        "search",
        "--uu-nearest",
        "3",
        "--uu-range-m",
        "3000",
        "--epochs",
        "40",
        "--out",
        ds16.to_str().unwrap(),
    ]));
    assert!(out.contains("U-U to the 3 nearest within 3000 m"), "{out}");
    let back = read_dataset(&ds16).unwrap();
    assert_eq!(back.meta.uavs, 16);
    assert!(back.uu.len() <= 40 * 16 * 3);
    let run16 = tmp("run-16");
    let out = dgcc(&[
        "run",
        ds16.to_str().unwrap(),
        "--out",
        run16.to_str().unwrap(),
    ]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(
        err.starts_with("dgcc: error: ")
            && err.contains("16 UAVs")
            && err.contains("global-state mode (the default) serves at most 8")
            && err.contains("--mode local"),
        "{err}"
    );

    // The swarm options need --uavs; --uavs takes 1..=32 and no --route.
    let bad = tmp("bad");
    for args in [
        vec!["--pattern", "search"],
        vec!["--uu-nearest", "3"],
        vec!["--uavs", "33"],
        vec!["--uavs", "0"],
        vec!["--uavs", "4", "--route", "east"],
        vec!["--uavs", "4", "--pattern", "vee"],
        vec!["--uavs", "4", "--uu-range-m", "-1"],
    ] {
        let mut a = vec!["simulate", "--scenario", "exp1", "--epochs", "10"];
        a.extend(args.iter().copied());
        a.extend(["--out", bad.to_str().unwrap()]);
        let out = dgcc(&a);
        assert!(!out.status.success(), "{args:?}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.starts_with("dgcc: error: "), "{args:?}: {err}");
    }
    for d in [ds8, run8, ds16, run16, bad] {
        let _ = fs::remove_dir_all(d);
    }
}
