//! What an import did: rows written, measurements merged, the offsets
//! `|t_meas_s - t_s|`, what was dropped and why, the truth's coverage and
//! the start; as a short summary ([`ImportReport::summary`]) and as
//! `import_report.md` ([`ImportReport::markdown`]).

use std::collections::BTreeMap;
use std::fmt::Write as _;

use super::epochs::Epochs;
use super::ranges::{DropReason, Link, UuRows};
use super::truth::TruthCoverage;

/// The name of the report file in the output directory.
pub const REPORT_FILE: &str = "import_report.md";

/// The distribution of time offsets (s), e.g. `|t_meas_s - t_s|` over the
/// written rows.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Offsets {
    /// Number of offsets.
    pub n: usize,
    /// Mean, s (0 when `n = 0`, as are the others).
    pub mean_s: f64,
    /// Median (linear interpolation), s.
    pub median_s: f64,
    /// 95th percentile (linear interpolation), s.
    pub p95_s: f64,
    /// Largest, s (at most half an epoch period).
    pub max_s: f64,
    /// Counts in the bins `[0, 0.1 dt)`, `[0.1 dt, 0.2 dt)`, ...,
    /// `[0.4 dt, 0.5 dt]` (a value above `0.5 dt`, impossible by the window
    /// rule, would count in the last bin).
    pub hist: [usize; 5],
}

impl Offsets {
    /// The distribution of `values` (reordered), non-negative, for epoch
    /// period `dt` s.
    pub fn of(values: &mut [f64], dt: f64) -> Offsets {
        let n = values.len();
        if n == 0 {
            return Offsets::default();
        }
        values.sort_by(f64::total_cmp);
        let q = |p: f64| {
            let x = p * (n - 1) as f64;
            let lo = x.floor() as usize;
            let hi = (lo + 1).min(n - 1);
            values[lo] + (x - lo as f64) * (values[hi] - values[lo])
        };
        let mut hist = [0; 5];
        for &v in values.iter() {
            let bin = ((v / dt) * 10.0).floor();
            hist[if bin >= 4.0 { 4 } else { bin.max(0.0) as usize }] += 1;
        }
        Offsets {
            n,
            mean_s: values.iter().sum::<f64>() / n as f64,
            median_s: q(0.5),
            p95_s: q(0.95),
            max_s: values[n - 1],
            hist,
        }
    }
}

/// Rows of one link.
#[derive(Clone, Debug, PartialEq)]
pub struct LinkStat {
    /// The link (row key).
    pub link: Link,
    /// Rows written.
    pub rows: usize,
    /// Of which means of two or more measurements.
    pub merged_rows: usize,
    /// Largest `|t_meas_s - t_s|` of its rows, s.
    pub max_offset_s: f64,
}

/// Where the filters' initial state will come from.
#[derive(Clone, Debug, PartialEq)]
pub enum InitSource {
    /// `init.csv` from the truth at this epoch (the first with a row).
    Truth {
        /// The epoch.
        epoch: u32,
    },
    /// No `init.csv`: `dgcc run` uses the least-squares start (spec §9).
    LeastSquares {
        /// Why there is no `init.csv`.
        reason: String,
    },
}

/// The height log's samples and rows.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct HeightReport {
    /// Data lines of the height log.
    pub samples: usize,
    /// `alt.csv` rows written.
    pub rows: usize,
    /// Dropped: `u_m` not finite or `std_m` not positive and finite.
    pub invalid: usize,
    /// Dropped: outside every epoch window.
    pub outside: usize,
    /// Dropped: another sample of the UAV was nearer the epoch time.
    pub superseded: usize,
    /// `|t - t_s|` of the rows' samples.
    pub offsets: Offsets,
}

/// Everything an import did.
#[derive(Clone, Debug, PartialEq)]
pub struct ImportReport {
    /// The dataset's name.
    pub name: String,
    /// The inputs, `(role, name)`: `range log`, `id map`, `site`, `truth`,
    /// `heights`.
    pub inputs: Vec<(&'static str, String)>,
    /// The epoch grid.
    pub epochs: Epochs,
    /// The same-time tolerance, s.
    pub same_time_s: f64,
    /// Who holds U-U rows.
    pub uu_holder: UuRows,
    /// Data lines of the range log.
    pub log_lines: usize,
    /// Dropped lines per reason (every reason present); for
    /// [`DropReason::Superseded`], candidates (a U-U line is two candidates
    /// with [`UuRows::Both`]).
    pub dropped: BTreeMap<DropReason, usize>,
    /// The unknown log ids and how many lines name each.
    pub unknown_ids: BTreeMap<u64, usize>,
    /// Candidates: usable lines, U-U lines twice with [`UuRows::Both`];
    /// `candidates = used + superseded`.
    pub candidates: usize,
    /// Candidates that went into a row.
    pub used: usize,
    /// `ub.csv` rows.
    pub ub_rows: usize,
    /// `uu.csv` rows.
    pub uu_rows: usize,
    /// Rows that are the mean of two or more measurements.
    pub merged_rows: usize,
    /// Measurements in those rows.
    pub merged_measurements: usize,
    /// `|t_meas_s - t_s|` over the rows written.
    pub offsets: Offsets,
    /// Per link, in dataset order.
    pub links: Vec<LinkStat>,
    /// Per UAV, when a truth log was given.
    pub truth: Option<Vec<TruthCoverage>>,
    /// The start.
    pub init: InitSource,
    /// When a height log was given.
    pub height: Option<HeightReport>,
}

fn ms(s: f64) -> String {
    format!("{:.3}", s * 1e3)
}

fn link_name(l: &Link) -> String {
    match *l {
        Link::Ub { uav, station } => format!("U-B uav {uav} - station {station}"),
        Link::Uu { uav, peer } => format!("U-U uav {uav} -> peer {peer}"),
    }
}

impl ImportReport {
    /// Dropped lines (candidates for [`DropReason::Superseded`]) of `r`.
    pub fn dropped(&self, r: DropReason) -> usize {
        self.dropped.get(&r).copied().unwrap_or(0)
    }

    /// A few lines for the terminal (each starting with `dgcc: `).
    pub fn summary(&self) -> String {
        let mut s = String::new();
        let e = &self.epochs;
        let _ = writeln!(
            s,
            "dgcc: imported {}: {} epochs at {} Hz from t_s {}; {} U-B and {} U-U rows ({} merged from {} measurements) from {} log lines",
            self.name,
            e.count,
            e.rate_hz,
            e.start_s,
            self.ub_rows,
            self.uu_rows,
            self.merged_rows,
            self.merged_measurements,
            self.log_lines
        );
        let o = &self.offsets;
        let _ = writeln!(
            s,
            "dgcc: |t_meas_s - t_s|: median {} ms, p95 {} ms, max {} ms (half an epoch: {} ms)",
            ms(o.median_s),
            ms(o.p95_s),
            ms(o.max_s),
            ms(e.dt() / 2.0)
        );
        let drops: Vec<String> = DropReason::ALL
            .iter()
            .map(|&r| format!("{} {}", self.dropped(r), r.describe()))
            .collect();
        let _ = writeln!(s, "dgcc: dropped: {}", drops.join(", "));
        if !self.unknown_ids.is_empty() {
            let _ = writeln!(s, "dgcc: unknown ids: {}", self.unknown_id_list());
        }
        if let Some(t) = &self.truth {
            let with: Vec<String> = t.iter().map(|c| c.epochs.to_string()).collect();
            let _ = writeln!(
                s,
                "dgcc: truth: epochs with a truth row per UAV: {} of {}",
                with.join(", "),
                e.count
            );
        }
        if let Some(h) = &self.height {
            let _ = writeln!(
                s,
                "dgcc: heights: {} alt.csv rows from {} samples ({} invalid, {} outside, {} superseded)",
                h.rows, h.samples, h.invalid, h.outside, h.superseded
            );
        }
        let _ = writeln!(s, "dgcc: start: {}", self.init_text());
        s
    }

    fn unknown_id_list(&self) -> String {
        self.unknown_ids
            .iter()
            .map(|(id, n)| format!("{id} ({n} line{})", if *n == 1 { "" } else { "s" }))
            .collect::<Vec<_>>()
            .join(", ")
    }

    fn init_text(&self) -> String {
        match &self.init {
            InitSource::Truth { epoch } => {
                format!("init.csv from the truth at epoch {epoch} (the first with a row)")
            }
            InitSource::LeastSquares { reason } => {
                format!("no init.csv ({reason}): dgcc run uses the least-squares start")
            }
        }
    }

    /// `import_report.md`.
    pub fn markdown(&self) -> String {
        let mut s = String::new();
        let e = &self.epochs;
        let _ = writeln!(s, "# Import report: {}\n", self.name);
        let _ = writeln!(
            s,
            "Written by `dgcc import` (rules: docs/import.md in the dgcc repository).\n"
        );
        let _ = writeln!(s, "| input | file |\n|---|---|");
        for (role, name) in &self.inputs {
            let _ = writeln!(s, "| {role} | `{name}` |");
        }
        let _ = writeln!(
            s,
            "\n{} epochs (0 to {}) at {} Hz from t_s = {} s (epoch k at t_s + k / {}); each epoch's window is \
             +-{} ms about its time. Same-time tolerance: {} ms. U-U rows held by: {}.\n",
            e.count,
            e.count - 1,
            e.rate_hz,
            e.start_s,
            e.rate_hz,
            ms(e.dt() / 2.0),
            ms(self.same_time_s),
            match self.uu_holder {
                UuRows::Initiator => "the initiator (`from`)",
                UuRows::Both => "both UAVs (two rows of one measurement)",
            }
        );

        let _ = writeln!(s, "## Ranges\n\n| | count |\n|---|---|");
        let _ = writeln!(s, "| log lines | {} |", self.log_lines);
        let _ = writeln!(
            s,
            "| candidates (usable lines{}) | {} |",
            if self.uu_holder == UuRows::Both {
                ", U-U lines twice"
            } else {
                ""
            },
            self.candidates
        );
        let _ = writeln!(s, "| used in rows | {} |", self.used);
        let _ = writeln!(s, "| `ub.csv` rows | {} |", self.ub_rows);
        let _ = writeln!(s, "| `uu.csv` rows | {} |", self.uu_rows);
        let _ = writeln!(
            s,
            "| merged rows (mean of same-time measurements of several tags) | {} (from {} measurements) |",
            self.merged_rows, self.merged_measurements
        );

        let _ = writeln!(s, "\n## Dropped\n\n| reason | count |\n|---|---|");
        for r in DropReason::ALL {
            let _ = writeln!(s, "| {} | {} |", r.describe(), self.dropped(r));
        }
        if !self.unknown_ids.is_empty() {
            let _ = writeln!(s, "\nUnknown ids: {}.", self.unknown_id_list());
        }

        let o = &self.offsets;
        let _ = writeln!(
            s,
            "\n## Offsets `|t_meas_s - t_s|` of the rows\n\n| rows | mean ms | median ms | p95 ms | max ms |\n|---|---|---|---|---|\n| {} | {} | {} | {} | {} |",
            o.n,
            ms(o.mean_s),
            ms(o.median_s),
            ms(o.p95_s),
            ms(o.max_s)
        );
        s.push_str(&hist_md(o, e.dt()));

        let _ = writeln!(
            s,
            "\n## Rows per link\n\n| link | rows | merged | max offset ms |\n|---|---|---|---|"
        );
        for l in &self.links {
            let _ = writeln!(
                s,
                "| {} | {} | {} | {} |",
                link_name(&l.link),
                l.rows,
                l.merged_rows,
                ms(l.max_offset_s)
            );
        }

        if let Some(t) = &self.truth {
            let _ = writeln!(
                s,
                "\n## Truth\n\n| uav | samples | gaps | epochs with truth | before the first sample | after the last | in gaps |\n|---|---|---|---|---|---|---|"
            );
            for (uav, c) in t.iter().enumerate() {
                let _ = writeln!(
                    s,
                    "| {uav} | {} | {} | {} | {} | {} | {} |",
                    c.samples, c.gaps, c.epochs, c.before, c.after, c.in_gaps
                );
            }
        }
        if let Some(h) = &self.height {
            let _ = writeln!(
                s,
                "\n## Heights\n\n| samples | `alt.csv` rows | invalid | outside | superseded | max offset ms |\n|---|---|---|---|---|---|\n| {} | {} | {} | {} | {} | {} |",
                h.samples,
                h.rows,
                h.invalid,
                h.outside,
                h.superseded,
                ms(h.offsets.max_s)
            );
        }
        let _ = writeln!(s, "\n## Start\n\n{}.", self.init_text());
        s
    }
}

fn hist_md(o: &Offsets, dt: f64) -> String {
    let mut s = String::from("\n| offset ms | rows |\n|---|---|\n");
    for (b, n) in o.hist.iter().enumerate() {
        let (lo, hi) = (b as f64 * dt / 10.0, (b + 1) as f64 * dt / 10.0);
        let close = if b == 4 { "]" } else { ")" };
        let _ = writeln!(s, "| [{}, {}{close} | {n} |", ms(lo), ms(hi));
    }
    s
}
