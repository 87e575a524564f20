//! Diagnostic trace of one cooperative algorithm (default MCC-EKF) over a
//! three-UAV dataset, for studies of the local update (docs/mcc-weak-geometry.md).
//!
//! Drives the nodes exactly as `dgcc run` does (spec §6a, perfect link,
//! `init.csv` start) and, for every processed epoch in `[from, to)` and every
//! UAV, writes one record: the prior `x-` and `P-` the local update saw (after
//! prediction), the epoch's raw ranges, the update's outcome and iteration
//! account, the local posterior `x+`, `P+` (before fusion) and the fused
//! estimate's position. An independent implementation of the update can be
//! fed the prior and the ranges and compared with the posterior.
//!
//! ```text
//! cargo run --release -p dgcc-host --example mcc_trace -- DATASET FROM TO OUT.txt [ALGO] [MCC_SIGMA]
//! ```
//!
//! Record layout (one token list per line, `f64` in `{:e}` round-trip form):
//! `rec EPOCH UAV OUTCOME ITERS CONVERGED REFERENCE`, `xprior` 18 values,
//! `pprior` 324 values (column-major), `uu` (peer range)*, `ub` (station
//! range)*, `xpost` 18, `ppost` 324, `fused` 3 (own position after fusion).

use std::fmt::Write as _;
use std::io::Write as _;
use std::path::Path;

use dgcc_core::{Algorithm, Kinematic, Params, UpdateOutcome};
use dgcc_host::dataset::read_dataset;
use dgcc_host::dispatch::HostNode;
use dgcc_host::engine::{Prepared, Start};

fn push_all(s: &mut String, tag: &str, v: &[f64]) {
    s.push_str(tag);
    for x in v {
        let _ = write!(s, " {x:e}");
    }
    s.push('\n');
}

fn main() -> Result<(), String> {
    let args: Vec<String> = std::env::args().collect();
    if args.len() < 5 {
        return Err("usage: mcc_trace DATASET FROM TO OUT.txt [ALGO] [MCC_SIGMA]".into());
    }
    let ds = read_dataset(Path::new(&args[1])).map_err(|e| e.to_string())?;
    let from: u32 = args[2].parse().map_err(|_| "FROM: an epoch")?;
    let to: u32 = args[3].parse().map_err(|_| "TO: an epoch")?;
    let algo = match args.get(5) {
        Some(name) => Algorithm::ALL
            .into_iter()
            .find(|a| a.name() == name)
            .ok_or("ALGO: a cooperative algorithm name")?,
        None => Algorithm::MccEkf,
    };
    let mut params = Params::<f64> {
        rate_hz: ds.meta.rate_hz,
        ..Params::default()
    };
    if let Some(s) = args.get(6) {
        params.mcc_sigma = s.parse().map_err(|_| "MCC_SIGMA: a number")?;
    }
    if ds.meta.uavs != 3 || algo == Algorithm::SEkf {
        return Err("this trace serves three-UAV datasets and cooperative algorithms".into());
    }
    let prep = Prepared::new(&ds, None).map_err(|e| e.to_string())?;
    let start = Start::from_dataset(&ds, &prep).map_err(|e| e.to_string())?;
    let initial: Vec<Kinematic<f64>> = start.states.clone();
    let mut nodes: Vec<HostNode<f64, 3, 18, 9>> = (0..3)
        .map(|i| HostNode::new(i, algo, params, prep.site.clone(), &initial))
        .collect::<Result<_, _>>()
        .map_err(|e| format!("{e:?}"))?;
    let file = std::fs::File::create(&args[4]).map_err(|e| e.to_string())?;
    let mut out = std::io::BufWriter::new(file);
    for e in prep.first_at(start.epoch)..prep.epochs.len() {
        let ep = &prep.epochs[e];
        let keep = ep.epoch >= from && ep.epoch < to;
        let mut recs = Vec::new();
        let mut messages = Vec::new();
        for (uav, node) in nodes.iter_mut().enumerate() {
            node.predict(ep.epoch, ep.t_s)
                .map_err(|e| format!("{e:?}"))?;
            let mut s = String::new();
            if keep {
                push_all(&mut s, "xprior", node.state().as_slice());
                push_all(&mut s, "pprior", node.covariance().as_slice());
            }
            let (uu, ub) = (prep.uu(e, uav), prep.ub(e, uav));
            let rep = node.update(uu, ub).map_err(|e| format!("{e:?}"))?;
            if keep {
                let it = rep
                    .iterations
                    .map_or((0, false), |i| (i.count, i.converged));
                let outcome = match rep.outcome {
                    UpdateOutcome::Updated => "updated".to_string(),
                    UpdateOutcome::Skipped(r) => format!("{r:?}"),
                    other => format!("{other:?}"),
                };
                let reference = rep
                    .links
                    .reference
                    .map_or("-".to_string(), |r| r.to_string());
                let head = format!(
                    "rec {} {uav} {outcome} {} {} {reference}\n",
                    ep.epoch, it.0, it.1
                );
                s.insert_str(0, &head);
                s.push_str("uu");
                for r in uu {
                    let _ = write!(s, " {} {:e}", r.peer, r.range_m);
                }
                s.push_str("\nub");
                for r in ub {
                    let _ = write!(s, " {} {:e}", r.station, r.range_m);
                }
                s.push('\n');
                push_all(&mut s, "xpost", node.state().as_slice());
                push_all(&mut s, "ppost", node.covariance().as_slice());
            }
            recs.push(s);
            if let Some(m) = node.message() {
                messages.push(m);
            }
        }
        for (uav, node) in nodes.iter_mut().enumerate() {
            node.fuse(&messages).map_err(|e| format!("{e:?}"))?;
            if keep {
                push_all(&mut recs[uav], "fused", &node.estimate().state.pos);
                out.write_all(recs[uav].as_bytes())
                    .map_err(|e| e.to_string())?;
            }
        }
    }
    out.flush().map_err(|e| e.to_string())
}
