//! Golden estimates (PX4's change-indicator idea): every algorithm, the
//! paper's eight and dgcc-robust, in `f64` with the default parameters over
//! two committed fixtures, against `tests/golden/<fixture>.csv`. A change
//! that moves any position, velocity or position std by more than 1e-9 (m,
//! m/s) fails here; when the change is intended, regenerate with
//!
//!     DGCC_BLESS=1 cargo test -p dgcc-host --test golden
//!
//! and commit the new files with the change that made them (the diff shows
//! which algorithms and epochs moved).

use dgcc_core::{Algorithm, Params};
use dgcc_host::dataset::read_dataset;
use dgcc_host::engine::{self, Prepared, Start};
use std::fmt::Write as _;
use std::path::PathBuf;

const TOL: f64 = 1e-9;
const HEADER: &str = "algo,epoch,uav,e_m,n_m,u_m,ve_mps,vn_mps,vu_mps,pos_std_m";

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// The estimates of every algorithm on `fixture`, every `stride`-th epoch
/// (and the last), as CSV with shortest round-trip floats.
fn estimates(fixture: &str, stride: usize) -> String {
    let ds = read_dataset(&root().join("fixtures").join(fixture)).expect("fixture reads");
    let prep = Prepared::new(&ds, None).expect("fixture prepares");
    let start = Start::from_dataset(&ds, &prep).expect("fixture has a start");
    let params = Params {
        rate_hz: ds.meta.rate_hz,
        ..Params::default()
    };
    let last = prep.epochs.len() - 1;
    let mut out = String::from(HEADER);
    out.push('\n');
    for algo in Algorithm::EXTENDED {
        engine::run(&prep, algo, &params, &start, &mut |o| {
            if o.index % stride != 0 && o.index != last {
                return;
            }
            let (s, p) = (&o.estimate.state, o.estimate.pos_std_m);
            writeln!(
                out,
                "{},{},{},{},{},{},{},{},{},{}",
                algo.name(),
                prep.epochs[o.index].epoch,
                o.uav,
                s.pos[0],
                s.pos[1],
                s.pos[2],
                s.vel[0],
                s.vel[1],
                s.vel[2],
                p
            )
            .expect("write to String");
        })
        .expect("fixture runs");
    }
    out
}

fn check(fixture: &str, stride: usize) {
    let got = estimates(fixture, stride);
    let path = root()
        .join("dgcc-host/tests/golden")
        .join(format!("{fixture}.csv"));
    if std::env::var_os("DGCC_BLESS").is_some() {
        std::fs::write(&path, &got).expect("write golden");
        println!("wrote {}", path.display());
        return;
    }
    let want = std::fs::read_to_string(&path)
        .unwrap_or_else(|e| panic!("{}: {e} (DGCC_BLESS=1 writes it)", path.display()));
    let (got, want): (Vec<&str>, Vec<&str>) = (got.lines().collect(), want.lines().collect());
    assert_eq!(want.first(), Some(&HEADER), "{}: header", path.display());
    assert_eq!(got.len(), want.len(), "{}: row count", path.display());
    let mut worst = (0.0f64, String::new());
    let mut moved = 0;
    for (g, w) in got.iter().zip(&want).skip(1) {
        let (gf, wf): (Vec<&str>, Vec<&str>) = (g.split(',').collect(), w.split(',').collect());
        assert_eq!(gf[..3], wf[..3], "{}: row keys", path.display());
        for (a, b) in gf[3..].iter().zip(&wf[3..]) {
            let (a, b): (f64, f64) = (a.parse().expect("float"), b.parse().expect("float"));
            // A NaN on either side counts as moved (and as the worst).
            let d = if a.is_nan() || b.is_nan() {
                f64::INFINITY
            } else {
                (a - b).abs()
            };
            if d > TOL {
                moved += 1;
            }
            if d > worst.0 {
                worst = (d, gf[..3].join(","));
            }
        }
    }
    println!(
        "{fixture}: {} rows, worst difference {:.3e} at {}",
        got.len() - 1,
        worst.0,
        worst.1
    );
    assert_eq!(
        moved, 0,
        "{fixture}: {moved} values moved by more than {TOL:e} (worst {:e} at {}); \
         if intended, DGCC_BLESS=1 cargo test -p dgcc-host --test golden",
        worst.0, worst.1
    );
}

/// 2 UAVs, 12 epochs of exact ranges: every epoch.
#[test]
fn tiny_matches_its_golden_estimates() {
    check("tiny", 1);
}

/// 3 UAVs, 400 epochs of the replay (a U-U fault inside): every 10th epoch.
#[test]
fn replay_slice_matches_its_golden_estimates() {
    check("replay-slice", 10);
}
