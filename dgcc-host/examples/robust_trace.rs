//! Diagnostic trace of dgcc-robust's fault chain (or of another cooperative
//! algorithm, `algo=NAME`) over a three-UAV dataset: per processed epoch in
//! `[from, to)`, for one UAV, a line with the epoch, its prior position std
//! (`sdp`: the root of the trace of its 3x3 block of P-, m), the reference
//! station, then for dgcc-robust the manoeuvre inflation and per link
//! (stations `st`, then peers `pe`) `id:weight/fault probability`, then the
//! east, north, up error (m, against `truth.csv`) of its local posterior
//! (`local`) and of its fused estimate (`err`).
//!
//! ```text
//! cargo run --release -p dgcc-host --example robust_trace -- DATASET UAV FROM TO [nogate] [algo=NAME]
//! ```

use std::path::Path;

use dgcc_core::{Algorithm, Kinematic, Params};
use dgcc_host::dataset::read_dataset;
use dgcc_host::dispatch::HostNode;
use dgcc_host::engine::{Prepared, Start};

fn main() -> Result<(), String> {
    let args: Vec<String> = std::env::args().collect();
    if args.len() < 5 {
        return Err("usage: robust_trace DATASET UAV FROM TO [nogate] [algo=NAME]".into());
    }
    let ds = read_dataset(Path::new(&args[1])).map_err(|e| e.to_string())?;
    let who: usize = args[2].parse().map_err(|_| "UAV: 0-based")?;
    let from: u32 = args[3].parse().map_err(|_| "FROM: an epoch")?;
    let to: u32 = args[4].parse().map_err(|_| "TO: an epoch")?;
    let mut params = Params::<f64> {
        rate_hz: ds.meta.rate_hz,
        ..Params::default()
    };
    params.robust.markov_gate = !args.iter().any(|a| a == "nogate");
    if ds.meta.uavs != 3 {
        return Err("this trace serves three-UAV datasets".into());
    }
    let prep = Prepared::new(&ds, None).map_err(|e| e.to_string())?;
    let start = Start::from_dataset(&ds, &prep).map_err(|e| e.to_string())?;
    let initial: Vec<Kinematic<f64>> = start.states.clone();
    let algo = args
        .iter()
        .find_map(|a| a.strip_prefix("algo="))
        .map_or(Some(Algorithm::DgccRobust), Algorithm::from_name)
        .ok_or("algo=NAME: an algorithm name")?;
    let mut nodes: Vec<HostNode<f64, 3, 18, 9>> = (0..3)
        .map(|i| HostNode::new(i, algo, params, prep.site.clone(), &initial))
        .collect::<Result<_, _>>()
        .map_err(|e| format!("{e:?}"))?;
    let truth = |epoch: u32| {
        ds.truth
            .iter()
            .flatten()
            .find(|t| t.epoch == epoch && t.uav == who)
            .map(|t| t.state.pos)
    };
    for e in prep.first_at(start.epoch)..prep.epochs.len() {
        let ep = &prep.epochs[e];
        let keep = ep.epoch >= from && ep.epoch < to;
        let mut messages = Vec::new();
        let mut line = String::new();
        for (uav, node) in nodes.iter_mut().enumerate() {
            node.predict(ep.epoch, ep.t_s)
                .map_err(|e| format!("{e:?}"))?;
            let sd_prior = (0..3)
                .map(|a| node.covariance()[(3 * uav + a, 3 * uav + a)])
                .sum::<f64>()
                .sqrt();
            let (uu, ub) = (prep.uu(e, uav), prep.ub(e, uav));
            let rep = node.update(uu, ub).map_err(|e| format!("{e:?}"))?;
            if keep && uav == who {
                let ln = node.link_noise();
                line.push_str(&format!(
                    "{} sdp {:.2} ref {:?}",
                    ep.epoch, sd_prior, rep.links.reference
                ));
                if let Some(r) = rep.robust {
                    line.push_str(&format!(" infl {:.2} st", r.inflation));
                    for b in ub {
                        let s = b.station;
                        line.push_str(&format!(
                            " {}:{:.2}/{:.2}",
                            s, r.station_weight[s], ln.station_fault[s]
                        ));
                    }
                    line.push_str(" pe");
                    for u in uu {
                        let j = u.peer;
                        line.push_str(&format!(
                            " {}:{:.2}/{:.2}",
                            j, r.peer_weight[j], ln.peer_fault[j]
                        ));
                    }
                }
            }
            if keep && uav == who {
                let acc = node.input_estimate().acceleration(uav);
                line.push_str(&format!(" acc {:.2} {:.2}", acc[0], acc[1]));
                if let Some(t) = truth(ep.epoch) {
                    let x = node.state();
                    line.push_str(&format!(
                        " local {:.2} {:.2} {:.2}",
                        x[3 * uav] - t[0],
                        x[3 * uav + 1] - t[1],
                        x[3 * uav + 2] - t[2]
                    ));
                }
            }
            if let Some(m) = node.message() {
                messages.push(m);
            }
        }
        for (uav, node) in nodes.iter_mut().enumerate() {
            node.fuse(&messages).map_err(|e| format!("{e:?}"))?;
            if keep && uav == who {
                let p = node.estimate().state.pos;
                if let Some(t) = truth(ep.epoch) {
                    let d = [p[0] - t[0], p[1] - t[1], p[2] - t[2]];
                    println!("{line} err {:.2} {:.2} {:.2}", d[0], d[1], d[2]);
                }
            }
        }
    }
    Ok(())
}
