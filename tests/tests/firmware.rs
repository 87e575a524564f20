//! Agreement of the firmware (dgcc-fw on the emulated Cortex-M4F) with
//! dgcc-core on the host, on the embedded slice `dgcc-fw/data/slice.bin`.
//!
//! * The slice regenerates bit for bit (`cargo run -p dgcc-tests --example
//!   fw_slice` writes it).
//! * Host `f32` and host `f64` replays of the firmware's call order agree
//!   (worst position difference under 1 cm), with and without the wire.
//! * With `DGCC_FW_OUTPUT=<file>` (the firmware's stdout, as `dgcc-fw/ci.sh`
//!   writes it to `dgcc-fw/target/fw-output.txt`): every `EST` line equals
//!   the host `f32` replay bit for bit, and is within 1 cm of the host
//!   `f64` one; every `CHECK <config> <hash>` line (the `sweep` firmware)
//!   equals the hash of the host `f32` replay of that configuration.
//!
//! ```sh
//! cargo test -p dgcc-tests --test firmware -- --nocapture
//! DGCC_FW_OUTPUT=dgcc-fw/target/fw-output.txt cargo test -p dgcc-tests --test firmware
//! ```

#[path = "../fw_slice/mod.rs"]
mod fw_slice;

use dgcc_core::Algorithm;
use fw_slice::{Slice, Track, replay, replay_sekf, track_hash};
use std::path::PathBuf;

fn slice_path() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../dgcc-fw/data/slice.bin")
}

fn slice() -> Slice {
    let bytes =
        std::fs::read(slice_path()).expect("dgcc-fw/data/slice.bin (run the fw_slice example)");
    fw_slice::parse(&bytes)
}

/// The main configuration: DGCC-AKF, L = 3, through the wire.
fn main_f32(s: &Slice) -> Track<f32> {
    replay::<f32, 3, 18, 6, 7>(s, Algorithm::DgccAkf, true)
}
fn main_f64(s: &Slice) -> Track<f64> {
    replay::<f64, 3, 18, 6, 7>(s, Algorithm::DgccAkf, true)
}

/// Worst position difference (m) between an f32 track and an f64 one, and where.
fn worst_diff(a: &Track<f32>, b: &Track<f64>) -> (f64, usize, usize) {
    let mut w = (0.0, 0, 0);
    for (k, (ra, rb)) in a.iter().zip(b).enumerate() {
        for (u, (pa, pb)) in ra.iter().zip(rb).enumerate() {
            let d = (0..3)
                .map(|i| (pa[i] as f64 - pb[i]).powi(2))
                .sum::<f64>()
                .sqrt();
            if d > w.0 {
                w = (d, k, u);
            }
        }
    }
    w
}

/// RMS and worst error against the truth over epochs 50.. (m).
fn track_error(t: &Track<f64>) -> (f64, f64) {
    let (mut ss, mut n, mut worst) = (0.0, 0.0, 0.0f64);
    for (k, row) in t.iter().enumerate().skip(50) {
        for (u, p) in row.iter().enumerate() {
            let truth = fw_slice::truth(u, k as f64 * 0.1).pos;
            let e = (0..3).map(|i| (p[i] - truth[i]).powi(2)).sum::<f64>();
            ss += e;
            n += 1.0;
            worst = worst.max(e.sqrt());
        }
    }
    ((ss / n).sqrt(), worst)
}

#[test]
fn slice_regenerates_bit_for_bit() {
    let committed = std::fs::read(slice_path()).expect("dgcc-fw/data/slice.bin");
    let dir = std::env::temp_dir().join(format!("dgcc-fw-slice-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let tmp = dir.join("slice.bin");
    std::fs::write(&tmp, fw_slice::generate()).unwrap();
    let again = std::fs::read(&tmp).unwrap();
    std::fs::remove_dir_all(&dir).ok();
    assert_eq!(
        again.len(),
        committed.len(),
        "regenerated slice length differs: run `cargo run -p dgcc-tests --example fw_slice`"
    );
    assert!(
        again == committed,
        "regenerated slice differs from dgcc-fw/data/slice.bin"
    );
    let s = fw_slice::parse(&committed);
    assert_eq!((s.epochs, s.uavs, s.stations), (300, 4, 6));
    // The fault window and the outage are in the file.
    let fault: f64 = (100..150)
        .map(|k| {
            let p = fw_slice::truth(2, k as f64 * 0.1).pos;
            let q = fw_slice::truth(0, k as f64 * 0.1).pos;
            let d = (0..3).map(|i| (p[i] - q[i]).powi(2)).sum::<f64>().sqrt();
            s.records[k].uu[2][0] as f64 - d
        })
        .sum::<f64>()
        / 50.0;
    assert!(
        fault > 10.0,
        "mean U-U bias of UAV 3 in the fault window: {fault}"
    );
    assert!(s.records[210].ub[1][0].is_nan());
}

#[test]
fn host_f32_agrees_with_host_f64() {
    let s = slice();
    let a = main_f32(&s);
    let b = main_f64(&s);
    let (d, k, u) = worst_diff(&a, &b);
    let (rms, worst) = track_error(&b);
    println!(
        "dgcc-akf@3: host f32 vs f64 worst position difference {:.3} mm (epoch {k}, uav {u}); \
         f64 error vs truth rms {rms:.3} m, worst {worst:.3} m",
        d * 1e3
    );
    assert!(d < 0.01, "f32 vs f64: {d} m at epoch {k} uav {u}");
    assert!(
        rms < 3.0 && worst < 15.0,
        "tracking: rms {rms}, worst {worst}"
    );
    // The wire round trip is exact: the same f32 track without it.
    let direct = replay::<f32, 3, 18, 6, 7>(&s, Algorithm::DgccAkf, false);
    assert!(a == direct, "wire changed the f32 track");
}

/// The host f32 track of every configuration of the firmware's sweep
/// (names as in its `CONFIG` lines), and its f64 twin's worst difference.
fn sweep_hashes(s: &Slice) -> Vec<(&'static str, u32, f64)> {
    let mut out = Vec::new();
    let d = |a: &Track<f32>, b: &Track<f64>| worst_diff(a, b).0;
    let coop3 = |algo| {
        let a = replay::<f32, 3, 18, 6, 7>(s, algo, true);
        let b = replay::<f64, 3, 18, 6, 7>(s, algo, true);
        (track_hash(&a), d(&a, &b))
    };
    let sekf = {
        let a = replay_sekf::<f32>(s, 3);
        (track_hash(&a), d(&a, &replay_sekf::<f64>(s, 3)))
    };
    out.push(("s-ekf@3", sekf.0, sekf.1));
    for (name, algo) in [
        ("dgcc-akf@3", Algorithm::DgccAkf),
        ("d-ekf@3", Algorithm::DEkf),
        ("d-akf@3", Algorithm::DAkf),
        ("dcc-akf@3", Algorithm::DccAkf),
        ("dg-akf@3", Algorithm::DgAkf),
        ("vbakf@3", Algorithm::Vbakf),
        ("mcc-ekf@3", Algorithm::MccEkf),
        ("dgcc-robust@3", Algorithm::DgccRobust),
    ] {
        let (h, w) = coop3(algo);
        out.push((name, h, w));
    }
    let a = replay::<f32, 2, 12, 6, 6>(s, Algorithm::DgccAkf, true);
    let b = replay::<f64, 2, 12, 6, 6>(s, Algorithm::DgccAkf, true);
    out.push(("dgcc-akf@2", track_hash(&a), d(&a, &b)));
    let a = replay::<f32, 4, 24, 6, 8>(s, Algorithm::DgccAkf, true);
    let b = replay::<f64, 4, 24, 6, 8>(s, Algorithm::DgccAkf, true);
    out.push(("dgcc-akf@4", track_hash(&a), d(&a, &b)));
    out
}

#[test]
fn target_agrees_with_host() {
    let Some(path) = std::env::var_os("DGCC_FW_OUTPUT") else {
        println!(
            "DGCC_FW_OUTPUT is not set: the target comparison was NOT run \
             (dgcc-fw/ci.sh sets it; host-only checks ran in the other tests)"
        );
        return;
    };
    // cargo runs tests in the package directory: a relative path is taken
    // from the workspace root when it does not exist from there.
    let mut path = PathBuf::from(path);
    if path.is_relative() && !path.exists() {
        path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
            .join("..")
            .join(path);
    }
    let text = std::fs::read_to_string(&path)
        .unwrap_or_else(|e| panic!("DGCC_FW_OUTPUT={}: {e}", path.display()));
    assert!(
        text.lines().any(|l| l == "DONE 0"),
        "the firmware run did not end with DONE 0"
    );
    let s = slice();
    let host32 = main_f32(&s);
    let host64 = main_f64(&s);
    let hex = |v: &str| f32::from_bits(u32::from_str_radix(v, 16).expect("hex f32 bits"));
    let mut target: Track<f32> = vec![vec![[f32::NAN; 3]; 3]; s.epochs as usize];
    let mut n = 0;
    for l in text.lines().filter(|l| l.starts_with("EST ")) {
        let f: Vec<&str> = l.split(' ').collect();
        assert_eq!(f.len(), 6, "EST line: {l}");
        let (k, u): (usize, usize) = (f[1].parse().unwrap(), f[2].parse().unwrap());
        target[k][u] = [hex(f[3]), hex(f[4]), hex(f[5])];
        n += 1;
    }
    assert_eq!(n, 3 * s.epochs as usize, "EST lines");
    let mut mismatches = 0;
    for (k, (rt, rh)) in target.iter().zip(&host32).enumerate() {
        for (u, (pt, ph)) in rt.iter().zip(rh).enumerate() {
            let bt = pt.map(f32::to_bits);
            let bh = ph.map(f32::to_bits);
            if bt != bh {
                if mismatches < 10 {
                    println!("epoch {k} uav {u}: target {pt:?} host f32 {ph:?}");
                }
                mismatches += 1;
            }
        }
    }
    let (d, k, u) = worst_diff(&target, &host64);
    println!(
        "target vs host f32: {} of {} estimates bit-identical; \
         target vs host f64: worst position difference {:.3} mm (epoch {k}, uav {u})",
        n - mismatches,
        n,
        d * 1e3
    );
    assert_eq!(mismatches, 0, "target and host f32 estimates differ");
    assert!(d < 0.01, "target vs f64: {d} m");

    let checks: Vec<(&str, u32)> = text
        .lines()
        .filter_map(|l| l.strip_prefix("CHECK "))
        .map(|l| {
            let (name, h) = l.split_once(' ').expect("CHECK <config> <hash>");
            (name, u32::from_str_radix(h, 16).expect("hex hash"))
        })
        .collect();
    assert!(
        checks.iter().any(|(n, _)| *n == "dgcc-akf@3"),
        "no CHECK line for dgcc-akf@3"
    );
    let need_sweep = checks.len() > 1;
    let host = if need_sweep {
        sweep_hashes(&s)
    } else {
        vec![("dgcc-akf@3", track_hash(&host32), d)]
    };
    for (name, h) in &checks {
        let (_, hh, w) = host
            .iter()
            .find(|(n, _, _)| n == name)
            .unwrap_or_else(|| panic!("unknown configuration {name}"));
        println!(
            "{name:13} target hash {h:08x} host f32 {hh:08x} {}; host f32 vs f64 worst {:.3} mm",
            if h == hh { "identical" } else { "DIFFER" },
            w * 1e3
        );
        // MCC-EKF's kernel calls `exp`: the host's std (glibc `expf`) and the
        // target's `libm::expf` may differ in the last bit, so its f32 track
        // is not expected to be bit-identical (the other seven use only +,
        // -, *, / and correctly rounded sqrt; dgcc-robust's exp and ln are
        // `libm`'s on both sides, `Real::exp_portable`).
        assert!(*w < 0.01, "{name}: host f32 vs f64 {w} m");
        if *name == "mcc-ekf@3" {
            continue;
        }
        assert_eq!(h, hh, "{name}: target and host f32 tracks differ");
    }
}
