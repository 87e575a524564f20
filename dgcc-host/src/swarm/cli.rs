//! `dgcc swarm DATASET ...`: the framed swarm from the command line.

use std::path::{Path, PathBuf};
use std::time::Duration;

use dgcc_core::Algorithm;

use super::{
    Coarse, KeyMode, LinkModel, MemberEvent, NodeStats, SwarmConfig, SwarmError, SwarmOutput,
    TimingSummary, drops_csv, estimates_csv, rms3d_per_uav, run_swarm,
};
use crate::dataset::read_dataset;
use crate::engine::Mode;

/// The filter's scalar type.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Scalar {
    F32,
    F64,
}

/// Runs a dataset's swarm with one thread per UAV, the filters exchanging
/// only wire frames over a seeded lossy link; prints per-node drop counters
/// and per-node epoch times against the budget.
#[derive(Clone, Debug, clap::Args)]
pub struct SwarmArgs {
    /// Dataset directory (docs/formats.md).
    pub dataset: PathBuf,
    /// Algorithm (any cooperative one; docs/formats.md names).
    #[arg(long, default_value = "dgcc-akf")]
    pub algo: String,
    /// Scalar type of the filters and of the frames.
    #[arg(long, value_enum, default_value = "f64")]
    pub scalar: Scalar,
    /// Seed of the link model.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Probability that a frame is lost (per sender-receiver pair).
    #[arg(long, default_value_t = 0.0)]
    pub loss: f64,
    /// Probability that a frame misses its epoch's deadline.
    #[arg(long, default_value_t = 0.0)]
    pub latency: f64,
    /// Largest delay of a late frame, epochs.
    #[arg(long, default_value_t = 1)]
    pub max_latency: u32,
    /// Probability that a frame arrives twice.
    #[arg(long, default_value_t = 0.0)]
    pub duplicate: f64,
    /// Probability that a copy has flipped bits.
    #[arg(long, default_value_t = 0.0)]
    pub corrupt: f64,
    /// Bits flipped in a corrupted copy.
    #[arg(long, default_value_t = 1)]
    pub corrupt_bits: u32,
    /// Sign frames with this swarm key, or the master of the members' keys
    /// (64 hex digits).
    #[arg(long)]
    pub key: Option<String>,
    /// Whose key signs a frame: one swarm key, or every member its own
    /// (derived from --key; receivers verify each frame with the key of the
    /// member it claims to be from).
    #[arg(long, value_enum, default_value = "swarm")]
    pub keys: KeyMode,
    /// Rotate every member to key id 1 at this dataset epoch (receivers
    /// hold key 1 from the start; needs --key).
    #[arg(long)]
    pub rotate_at: Option<u32>,
    /// Epochs after --rotate-at at which receivers retire key id 0.
    #[arg(long, default_value_t = 3)]
    pub retire_after: u32,
    /// Give these UAVs a wrong key (comma separated ids; needs --key).
    #[arg(long, value_delimiter = ',')]
    pub wrong_key: Vec<usize>,
    /// Impostors IMPOSTOR:VICTIM (comma separated): the impostor sends its
    /// message under the victim's id, signed with its own key.
    #[arg(long, value_delimiter = ',', value_parser = parse_pair)]
    pub impersonate: Vec<(usize, usize)>,
    /// global: the paper's nodes (every UAV's state, Fast CI; up to 8
    /// UAVs); local: every UAV its own 6-state, U-U by covariance
    /// intersection in the update, a one-UAV message (any swarm size,
    /// docs/algorithm.md §13).
    #[arg(long, default_value = "global", value_parser = parse_mode)]
    pub mode: Mode,
    /// Local mode: decode every frame that arrives (by default a node
    /// decodes only the frames of the neighbours it uses, and counts the
    /// others as skipped); the estimates are the same.
    #[arg(long)]
    pub decode_all: bool,
    /// Membership changes (comma separated or repeated): join:UAV@EPOCH
    /// (absent before, coarse start at it), leave:UAV@EPOCH (absent from
    /// it on), restart:UAV@EPOCH (memory lost, replay state persisted),
    /// reboot:UAV@EPOCH (both lost). Needs truth.csv.
    #[arg(long = "event", value_delimiter = ',', value_parser = MemberEvent::parse)]
    pub events: Vec<MemberEvent>,
    /// Position error of a coarse start (per axis, one sigma), m.
    #[arg(long, default_value_t = 100.0)]
    pub coarse_pos_std: f64,
    /// Velocity error of a coarse start (per axis, one sigma), m/s.
    #[arg(long, default_value_t = 10.0)]
    pub coarse_vel_std: f64,
    /// Write estimates.csv, drops.csv and timing.csv into this directory.
    #[arg(long, short)]
    pub out: Option<PathBuf>,
    /// Per-node epoch budget, milliseconds.
    #[arg(long, default_value_t = 100.0)]
    pub budget_ms: f64,
}

/// `global` or `local`.
fn parse_mode(s: &str) -> Result<Mode, String> {
    Mode::from_name(s).ok_or_else(|| format!("{s:?}: expected global or local"))
}

/// `C:V` as `(C, V)`.
fn parse_pair(s: &str) -> Result<(usize, usize), String> {
    let bad = || format!("{s:?}: expected IMPOSTOR:VICTIM, two UAV ids");
    let (c, v) = s.split_once(':').ok_or_else(bad)?;
    Ok((
        c.trim().parse().map_err(|_| bad())?,
        v.trim().parse().map_err(|_| bad())?,
    ))
}

fn parse_key(hex: &str) -> Result<[u8; 32], SwarmError> {
    let hex = hex.trim();
    let bad = || SwarmError::Config("--key expects 64 hex digits".into());
    if hex.len() != 64 || !hex.is_ascii() {
        return Err(bad());
    }
    let mut k = [0u8; 32];
    for (i, b) in k.iter_mut().enumerate() {
        *b = u8::from_str_radix(&hex[2 * i..2 * i + 2], 16).map_err(|_| bad())?;
    }
    Ok(k)
}

impl SwarmArgs {
    /// The run's configuration.
    pub fn config(&self) -> Result<SwarmConfig, SwarmError> {
        let algorithm = Algorithm::from_name(&self.algo)
            .ok_or_else(|| SwarmError::Config(format!("unknown algorithm {:?}", self.algo)))?;
        Ok(SwarmConfig {
            algorithm,
            link: LinkModel {
                seed: self.seed,
                loss: self.loss,
                latency: self.latency,
                max_latency_epochs: self.max_latency,
                duplicate: self.duplicate,
                corrupt: self.corrupt,
                corrupt_bits: self.corrupt_bits,
            },
            key: self.key.as_deref().map(parse_key).transpose()?,
            keys: self.keys,
            rotate_at: self.rotate_at,
            retire_after: self.retire_after,
            wrong_key: self.wrong_key.clone(),
            impersonate: self.impersonate.clone(),
            events: self.events.clone(),
            mode: self.mode,
            decode_all: self.decode_all,
            coarse: Coarse {
                pos_std_m: self.coarse_pos_std,
                vel_std_m_s: self.coarse_vel_std,
                seed: self.seed,
            },
        })
    }
}

fn write(dir: &Path, file: &str, text: &str) -> Result<(), SwarmError> {
    std::fs::create_dir_all(dir).map_err(|source| SwarmError::Io {
        path: dir.to_path_buf(),
        source,
    })?;
    let path = dir.join(file);
    std::fs::write(&path, text).map_err(|source| SwarmError::Io { path, source })
}

fn ms(d: Duration) -> f64 {
    d.as_secs_f64() * 1e3
}

/// The drop table printed by the command.
pub fn drops_table(nodes: &[NodeStats]) -> String {
    use std::fmt::Write as _;
    let mut s = String::from(
        "uav  epochs  sent  accepted  skipped  not_fused | link: lost late dup corrupt | wire: framing crc tag keyid retired dim replay stale dup other | fuse: stale dup other\n",
    );
    for n in nodes {
        let (l, w, f) = (&n.link, &n.wire, &n.fusion);
        let wire_other = w.wrong_format + w.unknown_sender + w.non_finite + w.not_positive_definite;
        let fuse_other = f.unknown_sender + f.future + f.non_finite + f.not_positive_definite;
        let _ = writeln!(
            s,
            "{:>3}  {:>6}  {:>4}  {:>8}  {:>7}  {:>9} | {:>10} {:>4} {:>3} {:>7} | {:>13} {:>3} {:>3} {:>5} {:>7} {:>3} {:>6} {:>5} {:>3} {:>5} | {:>11} {:>3} {:>5}",
            n.uav,
            n.epochs,
            n.sent,
            n.accepted,
            n.skipped,
            n.not_fused,
            l.lost,
            l.delayed,
            l.duplicated,
            l.corrupted,
            w.bad_framing,
            w.bad_crc,
            w.bad_tag,
            w.unknown_key_id,
            w.retired_key,
            w.wrong_dimension,
            w.replayed,
            w.stale,
            w.duplicate,
            wire_other,
            f.stale,
            f.duplicate,
            fuse_other,
        );
    }
    s
}

/// The timing table (per node and pooled) against `budget`.
pub fn timing_table(out: &SwarmOutput, budget: Duration) -> String {
    use std::fmt::Write as _;
    let mut s = format!(
        "per-node epoch time (predict..estimate, waits excluded), budget {:.1} ms\nuav  epochs    p50_ms    p99_ms    max_ms  over_budget\n",
        ms(budget)
    );
    let mut all = Vec::new();
    let mut line = |name: String, t: &TimingSummary| {
        let _ = writeln!(
            s,
            "{name:>3}  {:>6}  {:>8.4}  {:>8.4}  {:>8.4}  {:>11}",
            t.samples,
            ms(t.p50),
            ms(t.p99),
            ms(t.max),
            t.over_budget
        );
    };
    for t in &out.timing {
        all.extend_from_slice(&t.samples);
        if let Some(sum) = TimingSummary::of(&t.samples, budget) {
            line(t.uav.to_string(), &sum);
        }
    }
    if let Some(sum) = TimingSummary::of(&all, budget) {
        line("all".into(), &sum);
    }
    s
}

/// How the frames are signed, for the summary line.
fn frames_label(cfg: &SwarmConfig) -> String {
    if cfg.key.is_none() {
        return "unsigned frames".into();
    }
    let mut s = String::from(match cfg.keys {
        KeyMode::Swarm => "signed frames (swarm key)",
        KeyMode::PerSender => "signed frames (per-sender keys)",
    });
    if let Some(r) = cfg.rotate_at {
        s += &format!(
            ", key 1 from epoch {r}, key 0 retired from epoch {}",
            r.saturating_add(cfg.retire_after)
        );
    }
    for (c, v) in &cfg.impersonate {
        s += &format!(", uav {c} poses as uav {v}");
    }
    s
}

/// `dgcc swarm DATASET ...`.
pub fn run_cli(args: &SwarmArgs) -> Result<(), SwarmError> {
    let cfg = args.config()?;
    if !(args.budget_ms.is_finite() && args.budget_ms > 0.0) {
        return Err(SwarmError::Config("--budget-ms must be positive".into()));
    }
    let budget = Duration::from_secs_f64(args.budget_ms / 1e3);
    let ds = read_dataset(&args.dataset)?;
    let out = match args.scalar {
        Scalar::F32 => run_swarm::<f32>(&ds, &cfg)?,
        Scalar::F64 => run_swarm::<f64>(&ds, &cfg)?,
    };
    println!(
        "swarm: {} ({} UAVs, {} processed epochs), {} {:?}, link {:?}, {}",
        ds.meta.name,
        ds.meta.uavs,
        out.nodes.first().map_or(0, |n| n.epochs),
        cfg.algorithm.name(),
        args.scalar,
        cfg.link,
        frames_label(&cfg)
    );
    print!("{}", drops_table(&out.nodes));
    if let Some(truth) = &ds.truth {
        let rms = rms3d_per_uav(&out.estimates, truth, ds.meta.uavs, 0);
        let cells: Vec<String> = rms
            .iter()
            .enumerate()
            .map(|(u, r)| r.map_or(format!("uav {u}: -"), |r| format!("uav {u}: {r:.3} m")))
            .collect();
        println!("3D RMS against truth, all epochs: {}", cells.join(", "));
    }
    print!("{}", timing_table(&out, budget));
    if let Some(dir) = &args.out {
        write(dir, "estimates.csv", &estimates_csv(&out.estimates))?;
        write(dir, "drops.csv", &drops_csv(&out.nodes))?;
        let mut t = String::from("uav,epoch,time_us\n");
        for tm in &out.timing {
            // A node has one sample per epoch it was present, as its estimates.
            let epochs = out.estimates.iter().filter(|e| e.uav == tm.uav);
            for (d, epoch) in tm.samples.iter().zip(epochs.map(|e| e.epoch)) {
                t.push_str(&format!(
                    "{},{},{:.3}\n",
                    tm.uav,
                    epoch,
                    d.as_secs_f64() * 1e6
                ));
            }
        }
        write(dir, "timing.csv", &t)?;
        println!("wrote {}/{{estimates,drops,timing}}.csv", dir.display());
    }
    Ok(())
}
