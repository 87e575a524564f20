//! The filter workload: a swarm of `L` dgcc-core `Node`s in `f32` flown
//! over the embedded slice, one epoch in the order of spec §6a:
//!
//! 1. every UAV `i` (ascending): `predict` -> `update` with its own ranges
//!    -> `message` -> `wire::encode` into its frame buffer;
//! 2. every UAV `i` (ascending): decode (and check) the other UAVs' frames
//!    with its own `wire::Receiver`, `fuse` its own message (in memory)
//!    followed by the others by ascending sender id, `estimate`.
//!
//! Each phase is a measured region (`meter::region`), per configuration.
//! The nodes, messages and frames live in [`run`]'s frame; the stack an
//! epoch needs beyond them is measured by re-painting below it.

use crate::link;
use crate::mem;
use crate::meter::{Meter, region};
use crate::slice::{MAX_UAVS, Slice};
use dgcc_core::{Algorithm, Checked, Kinematic, Node, Params, Site};
use semihosting::println;

/// Number of stations (the slice's) and the site type.
pub const B: usize = 6;

/// One configuration of the sweep.
#[derive(Debug, Clone, Copy)]
pub struct Config {
    /// Index into `CONFIGS` (region ids `5 cfg ..`); `run_config::<CFG>`
    /// takes it as a const.
    #[allow(dead_code)]
    pub cfg: usize,
    pub algo: Algorithm,
    pub uavs: usize,
    /// Printed in `COST`, `CHECK`, `UAVEPOCH` lines: `<algorithm>@<L>`.
    pub name: &'static str,
}

/// Per configuration: the SysTick estimate of a whole UAV-epoch and a hash
/// of every estimate.
#[derive(Debug, Default, Clone, Copy)]
pub struct Summary {
    pub uav_epochs: u32,
    pub total: u64,
    pub max: u32,
    pub max_epoch: u32,
    pub max_uav: u32,
    pub hash: u32,
    /// Stack used by the epochs below the state in `run`'s frame, bytes.
    pub epoch_stack: usize,
    /// Bytes of the run's state: nodes + messages + frames.
    pub state_bytes: usize,
}

/// FNV-1a over the estimates' f32 bits (the host test computes the same).
fn fnv(h: &mut u32, v: [f32; 3]) {
    for c in v {
        for b in c.to_bits().to_le_bytes() {
            *h ^= b as u32;
            *h = h.wrapping_mul(0x0100_0193);
        }
    }
}
const FNV_INIT: u32 = 0x811C_9DC5;

/// Why a run stopped: the exit code is 2.
pub fn fail(what: &str, epoch: u32, uav: usize) -> i32 {
    println!("ERROR {} at epoch {} uav {}", what, epoch, uav);
    2
}

fn site(s: &Slice) -> Result<Site<f32, B>, i32> {
    Site::new(&s.site(), s.reference).map_err(|_| fail("site", 0, 0))
}

/// What one UAV spent in one epoch (SysTick estimates).
#[derive(Debug, Default, Clone, Copy)]
struct UavCost {
    predict: u32,
    update: u32,
    message: u32,
    wire: u32,
    fusion: u32,
}

impl UavCost {
    fn total(&self) -> u32 {
        self.predict + self.update + self.message + self.wire + self.fusion
    }
}

fn account(sum: &mut Summary, c: &UavCost, epoch: u32, uav: usize) {
    let t = c.total();
    sum.uav_epochs += 1;
    sum.total += u64::from(t);
    if t > sum.max {
        sum.max = t;
        sum.max_epoch = epoch;
        sum.max_uav = uav as u32;
    }
}

/// Runs a cooperative configuration (`L` UAVs, `N = 6 L`, `M = L + B - 2`)
/// over the whole slice. `verbose`: print `EST` and `EPC` lines per epoch
/// and UAV (the main configuration).
#[inline(never)]
pub fn run<const CFG: usize, const L: usize, const N: usize, const M: usize, S: link::Slot<N>>(
    meter: &mut Meter,
    slice: &Slice,
    algo: Algorithm,
    verbose: bool,
) -> Result<Summary, i32> {
    const { assert!(L <= MAX_UAVS) };
    let site = site(slice)?;
    let mut init = [Kinematic::<f32>::default(); L];
    for (u, k) in init.iter_mut().enumerate() {
        *k = slice.initial(u);
    }
    let mut nodes: [Option<Node<f32, L, N, B, M>>; L] = [const { None }; L];
    for (i, n) in nodes.iter_mut().enumerate() {
        *n = Some(
            Node::new(i, algo, Params::default(), site.clone(), &init)
                .map_err(|_| fail("Node::new", 0, i))?,
        );
    }
    // Every message lives in a fixed slot and is written in place (the own
    // message by `Node::message_into`, the others by the decoder); fusion
    // takes references to the slots, so no 1.4 KB message is ever copied.
    let mut own = [Checked::<f32, N>::empty(); L];
    let mut decoded = [S::empty(); L];
    let mut frames = [link::Frame::EMPTY; L];
    let mut receivers = [const { dgcc_core::wire::Receiver::<L>::new() }; L];
    let mut sum = Summary {
        state_bytes: core::mem::size_of_val(&nodes)
            + core::mem::size_of_val(&own)
            + core::mem::size_of_val(&decoded)
            + core::mem::size_of_val(&frames)
            + core::mem::size_of_val(&receivers),
        hash: FNV_INIT,
        ..Summary::default()
    };

    let sp0 = mem::repaint(256);
    for k in 0..slice.epochs_to_run() {
        let t = slice.t(k);
        let mut cost = [UavCost::default(); L];
        // Phase 1: predict, update, message, encode.
        for i in 0..L {
            let Some(node) = nodes[i].as_mut() else {
                return Err(fail("no node", k, i));
            };
            let uu = slice.uu(k, i, L);
            let ub = slice.ub(k, i);
            let (r, n) = meter.measure_n(region::id(CFG, region::PREDICT), || node.predict(k, t));
            cost[i].predict = n;
            r.map_err(|_| fail("predict", k, i))?;
            let (r, n) = meter.measure_n(region::id(CFG, region::LOCAL_UPDATE), || {
                node.update(&uu, &ub)
            });
            cost[i].update = n;
            r.map_err(|_| fail("update", k, i))?;
            let slot = &mut own[i];
            let (has, n) =
                meter.measure_n(region::id(CFG, region::MESSAGE), || node.message_into(slot));
            cost[i].message = n;
            let frame = &mut frames[i];
            let m = &own[i];
            let (r, n) = meter.measure_n(region::id(CFG, region::ENCODE_DECODE), || {
                if has {
                    frame.encode(m.message())
                } else {
                    frame.clear();
                    Ok(())
                }
            });
            cost[i].wire = n;
            r.map_err(|e| {
                e.report();
                fail("encode", k, i)
            })?;
        }
        // Phase 2: decode the others' frames, fuse, estimate.
        for i in 0..L {
            let Some(node) = nodes[i].as_mut() else {
                return Err(fail("no node", k, i));
            };
            let rx = &mut receivers[i];
            let slots = &mut decoded;
            let (r, n) = meter.measure_n(region::id(CFG, region::ENCODE_DECODE), || {
                for (j, (f, slot)) in frames.iter().zip(slots.iter_mut()).enumerate() {
                    if j == i || f.is_empty() {
                        slot.clear();
                    } else {
                        // Decoded straight into its slot (no copy).
                        slot.decode(f, rx)?;
                    }
                }
                Ok::<(), link::LinkError>(())
            });
            cost[i].wire += n;
            r.map_err(|e| {
                e.report();
                fail("decode", k, i)
            })?;
            // The own message (if any) and the decoded ones, by reference.
            let mut inbox: heapless::Vec<&S, L> = heapless::Vec::new();
            for (j, m) in decoded.iter().enumerate() {
                if j != i && m.message().sender != u8::MAX {
                    let _ = inbox.push(m);
                }
            }
            let own_i = &own[i];
            let (r, n) = meter.measure_n(region::id(CFG, region::FUSION), || {
                S::fuse(node, own_i, &inbox)
            });
            cost[i].fusion = n;
            r.map_err(|_| fail("fuse", k, i))?;
            let p = node.estimate().state.pos;
            fnv(&mut sum.hash, p);
            account(&mut sum, &cost[i], k, i);
            if verbose {
                let c = &cost[i];
                println!(
                    "EST {} {} {:08x} {:08x} {:08x}",
                    k,
                    i,
                    p[0].to_bits(),
                    p[1].to_bits(),
                    p[2].to_bits()
                );
                println!(
                    "EPC {} {} {} {} {} {} {} {}",
                    k,
                    i,
                    c.predict,
                    c.update,
                    c.message,
                    c.wire,
                    c.fusion,
                    c.total()
                );
            }
        }
    }
    sum.epoch_stack = mem::stack_used_below(sp0);
    Ok(sum)
}

/// S-EKF: each of the first `l` UAVs runs its own `Node<f32, 1, 6, 6, 5>`
/// on its U-B ranges; no messages, no fusion.
#[inline(never)]
pub fn run_sekf<const CFG: usize, const L: usize>(
    meter: &mut Meter,
    slice: &Slice,
) -> Result<Summary, i32> {
    let site = site(slice)?;
    let mut nodes: [Option<Node<f32, 1, 6, B, 5>>; L] = [const { None }; L];
    for (i, n) in nodes.iter_mut().enumerate() {
        *n = Some(
            Node::new(
                0,
                Algorithm::SEkf,
                Params::default(),
                site.clone(),
                &[slice.initial(i)],
            )
            .map_err(|_| fail("Node::new", 0, i))?,
        );
    }
    let mut sum = Summary {
        state_bytes: core::mem::size_of_val(&nodes),
        hash: FNV_INIT,
        ..Summary::default()
    };
    let sp0 = mem::repaint(256);
    for k in 0..slice.epochs_to_run() {
        let t = slice.t(k);
        for (i, node) in nodes.iter_mut().enumerate() {
            let Some(node) = node.as_mut() else {
                return Err(fail("no node", k, i));
            };
            let ub = slice.ub(k, i);
            let mut cost = UavCost::default();
            let (r, n) = meter.measure_n(region::id(CFG, region::PREDICT), || node.predict(k, t));
            cost.predict = n;
            r.map_err(|_| fail("predict", k, i))?;
            let (r, n) = meter.measure_n(region::id(CFG, region::LOCAL_UPDATE), || {
                node.update(&[], &ub)
            });
            cost.update = n;
            r.map_err(|_| fail("update", k, i))?;
            fnv(&mut sum.hash, node.estimate().state.pos);
            account(&mut sum, &cost, k, i);
        }
    }
    sum.epoch_stack = mem::stack_used_below(sp0);
    Ok(sum)
}

/// Prints a configuration's summary lines.
pub fn report(c: &Config, s: &Summary) {
    println!(
        "UAVEPOCH {} {} {} {} {} {} {}",
        c.name,
        s.uav_epochs,
        s.total / u64::from(s.uav_epochs.max(1)),
        s.max,
        s.max_epoch,
        s.max_uav,
        s.total
    );
    println!("CHECK {} {:08x}", c.name, s.hash);
    println!("RUNSTACK {} {} {}", c.name, s.epoch_stack, s.state_bytes);
}
