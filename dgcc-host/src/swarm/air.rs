//! The simulated air: the radio medium and the epoch clock between the
//! swarm's node threads. Per slot it collects every node's frame, applies
//! the [`LinkModel`] to each (sender, receiver) pair and delivers what
//! arrives by the slot's deadline.

use std::collections::BTreeMap;
use std::sync::mpsc;

use super::{LinkCounts, LinkModel, SwarmError};
use crate::engine::ProcessedEpoch;

/// A node's transmission in one slot.
pub(super) enum Up {
    Frame {
        slot: usize,
        sender: usize,
        frame: Option<Vec<u8>>,
    },
    /// The node stopped (error or panic); the air stops the run.
    Failed,
}

/// What arrives at a node by the deadline of one slot.
pub(super) struct Down {
    /// The slot (index of the processed epoch).
    pub slot: usize,
    /// Late frames of earlier slots first, in order of sending, then this
    /// slot's.
    pub frames: Vec<Vec<u8>>,
}

/// A copy of a frame on its way to one receiver.
struct InFlight {
    receiver: usize,
    sent_slot: usize,
    sender: usize,
    copy: usize,
    bytes: Vec<u8>,
}

/// The medium and the clock: collects a slot's frames, applies the link,
/// delivers what arrives by the slot's deadline.
pub(super) fn air(
    epochs: &[ProcessedEpoch],
    l: usize,
    link: &LinkModel,
    up: mpsc::Receiver<Up>,
    downs: Vec<mpsc::Sender<Down>>,
) -> Result<Vec<LinkCounts>, SwarmError> {
    let mut counts = vec![LinkCounts::default(); l];
    let mut pending: BTreeMap<usize, Vec<InFlight>> = Default::default();
    let gone = || SwarmError::Thread("a node stopped".into());
    for (slot, &ProcessedEpoch { epoch, .. }) in epochs.iter().enumerate() {
        let mut frames: Vec<Option<Vec<u8>>> = vec![None; l];
        for _ in 0..l {
            match up.recv() {
                Ok(Up::Frame {
                    slot: s,
                    sender,
                    frame,
                }) if s == slot && sender < l => frames[sender] = frame,
                _ => return Err(gone()),
            }
        }
        for (sender, frame) in frames.iter().enumerate() {
            let Some(frame) = frame else { continue };
            for (receiver, c) in counts.iter_mut().enumerate() {
                if receiver == sender {
                    continue;
                }
                c.offered += 1;
                let fate = link.fate(epoch, sender, receiver, frame.len());
                if fate.lost {
                    c.lost += 1;
                    continue;
                }
                c.delayed += u32::from(fate.delay > 0);
                c.duplicated += fate.copies.len() as u32 - 1;
                for copy in 0..fate.copies.len() {
                    c.corrupted += u32::from(!fate.copies[copy].is_empty());
                    pending
                        .entry(slot + fate.delay as usize)
                        .or_default()
                        .push(InFlight {
                            receiver,
                            sent_slot: slot,
                            sender,
                            copy,
                            bytes: fate.apply(copy, frame),
                        });
                }
            }
        }
        let mut now = pending.remove(&slot).unwrap_or_default();
        now.sort_by_key(|f| (f.receiver, f.sent_slot, f.sender, f.copy));
        let mut per: Vec<Vec<Vec<u8>>> = vec![Vec::new(); l];
        for f in now {
            counts[f.receiver].delivered += 1;
            per[f.receiver].push(f.bytes);
        }
        for (down, frames) in downs.iter().zip(per) {
            down.send(Down { slot, frames }).map_err(|_| gone())?;
        }
    }
    for f in pending.values().flatten() {
        counts[f.receiver].in_flight_at_end += 1;
    }
    Ok(counts)
}
