//! Every node's account of its run: what it sent, accepted, refused and
//! fused, and the link's account towards it.

use dgcc_core::Rejections;
use dgcc_core::wire::WireDrops;

use super::member::Fused;

/// What the link did on its way to one receiver (the air's account).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct LinkCounts {
    /// Frames the neighbours transmitted towards this receiver.
    pub offered: u32,
    /// Lost on the way.
    pub lost: u32,
    /// Arrived after their epoch's deadline (or would have, past the end).
    pub delayed: u32,
    /// Extra copies.
    pub duplicated: u32,
    /// Copies with flipped bits.
    pub corrupted: u32,
    /// Copies handed to the node (late ones included).
    pub delivered: u32,
    /// Late copies still in flight when the run ended.
    pub in_flight_at_end: u32,
}

/// One node's account of its run.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct NodeStats {
    /// The node's UAV id.
    pub uav: usize,
    /// Processed epochs.
    pub epochs: u32,
    /// Frames this node transmitted.
    pub sent: u32,
    /// Epochs at which it had no message to send (posterior not SPD).
    pub no_message: u32,
    /// Frames its receiver accepted.
    pub accepted: u32,
    /// Frames its receiver refused, by reason.
    pub wire: WireDrops,
    /// Frames it did not decode (local mode, [`super::SwarmConfig::decode_all`]
    /// off): from a peer that is not among its nearest neighbours of the
    /// epoch, of another epoch, or claiming its own id, as their first
    /// bytes say (`wire::peek`). Neither accepted nor refused: with `accepted`
    /// and `wire` they account for every frame delivered.
    pub skipped: u32,
    /// The most frames it decoded in one epoch (accepted or refused).
    pub max_decoded: u32,
    /// Decoded messages its filter refused to fuse, by reason.
    pub fusion: Rejections,
    /// Neighbour messages of an epoch that were not fused, whatever the
    /// reason (lost, late, corrupted, refused): `(L - 1) epochs - fused`.
    pub not_fused: u32,
    /// Epochs whose local update was skipped.
    pub update_skipped: u32,
    /// Epochs whose fusion fell back to the local posterior.
    pub fusion_fallback: u32,
    /// The link's account towards this node (framed runs only).
    pub link: LinkCounts,
}

/// Counts one fusion of a swarm of `uavs` UAVs into `stats`.
pub(super) fn count_fusion(stats: &mut NodeStats, uavs: usize, fused: &Fused) {
    let missing = uavs.saturating_sub(1 + fused.neighbours);
    stats.not_fused = stats.not_fused.saturating_add(missing as u32);
    stats.fusion_merge(&fused.rejected);
    if fused.fallback {
        stats.fusion_fallback += 1;
    }
}

impl NodeStats {
    fn fusion_merge(&mut self, r: &Rejections) {
        let f = &mut self.fusion;
        f.unknown_sender = f.unknown_sender.saturating_add(r.unknown_sender);
        f.stale = f.stale.saturating_add(r.stale);
        f.future = f.future.saturating_add(r.future);
        f.duplicate = f.duplicate.saturating_add(r.duplicate);
        f.non_finite = f.non_finite.saturating_add(r.non_finite);
        f.not_positive_definite = f
            .not_positive_definite
            .saturating_add(r.not_positive_definite);
    }
}
