//! The CSV files of `dgcc swarm --out`: `estimates.csv` and `drops.csv`.

use super::{EstimateRow, NodeStats};

fn opt(v: Option<f64>, prec: usize) -> String {
    v.map_or(String::new(), |v| format!("{v:.prec$}"))
}

/// `estimates.csv` of docs/formats.md (the header and covariance fields of
/// `dgcc run`'s, [`crate::montecarlo::ESTIMATES_HEADER`]).
pub fn estimates_csv(rows: &[EstimateRow]) -> String {
    let mut s = String::from(crate::montecarlo::ESTIMATES_HEADER);
    s.push('\n');
    use std::fmt::Write as _;
    for r in rows {
        let (p, v) = (r.state.pos, r.state.vel);
        let _ = writeln!(
            s,
            "{},{},{},{:.6},{},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{},{},{},{}{}",
            r.algo.name(),
            r.run,
            r.epoch,
            r.t_s,
            r.uav,
            p[0],
            p[1],
            p[2],
            v[0],
            v[1],
            v[2],
            r.pos_std_m,
            opt(r.sigma_ub_m, 6),
            opt(r.sigma_uu_m, 6),
            opt(r.lambda_ub, 9),
            opt(r.lambda_uu, 9),
            crate::montecarlo::cov_fields(&r.pos_cov_m2),
        );
    }
    s
}

/// `drops.csv`: one row per node, every counter of [`NodeStats`].
pub fn drops_csv(nodes: &[NodeStats]) -> String {
    use std::fmt::Write as _;
    let mut s = String::from(
        "uav,epochs,sent,no_message,accepted,not_fused,update_skipped,fusion_fallback,\
link_offered,link_lost,link_delayed,link_duplicated,link_corrupted,link_delivered,link_in_flight_at_end,\
wire_bad_framing,wire_bad_crc,wire_wrong_format,wire_wrong_dimension,wire_bad_tag,wire_unknown_sender,\
wire_unknown_key_id,wire_retired_key,wire_replayed,wire_non_finite,wire_not_positive_definite,wire_stale,wire_duplicate,\
fuse_unknown_sender,fuse_stale,fuse_future,fuse_duplicate,fuse_non_finite,fuse_not_positive_definite,\
skipped,max_decoded\n",
    );
    for n in nodes {
        let (l, w, f) = (&n.link, &n.wire, &n.fusion);
        let _ = writeln!(
            s,
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
            n.uav,
            n.epochs,
            n.sent,
            n.no_message,
            n.accepted,
            n.not_fused,
            n.update_skipped,
            n.fusion_fallback,
            l.offered,
            l.lost,
            l.delayed,
            l.duplicated,
            l.corrupted,
            l.delivered,
            l.in_flight_at_end,
            w.bad_framing,
            w.bad_crc,
            w.wrong_format,
            w.wrong_dimension,
            w.bad_tag,
            w.unknown_sender,
            w.unknown_key_id,
            w.retired_key,
            w.replayed,
            w.non_finite,
            w.not_positive_definite,
            w.stale,
            w.duplicate,
            f.unknown_sender,
            f.stale,
            f.future,
            f.duplicate,
            f.non_finite,
            f.not_positive_definite,
            n.skipped,
            n.max_decoded,
        );
    }
    s
}
