//! What a dataset lets the filters see, per UAV-epoch (spec §9, revised
//! trajectory paragraph): how many of the site's stations are above an
//! elevation mask by geometry, and how many single differences the U-B rows
//! actually present give.
//!
//! * **Stations above the mask** (geometry, not rows present): for UAV `i` at
//!   epoch `k`, the number of the dataset's stations whose elevation
//!   ([`super::site::elevation`]: of the UAV's true position above the
//!   station's horizon) is at least `mask_deg`; a station exactly at the mask
//!   counts (the simulator's Exp. 4 keeps such a row too).
//! * **Single differences present**: with `n` the number of distinct
//!   stations that have a U-B row of UAV `i` at epoch `k`, `n - 1` when
//!   `n >= 2`, else 0 (the differences against one reference station that
//!   the local update of §3 can form).
//!
//! Both are counted over every UAV of the truth at every truth epoch from
//! `from_epoch` on (a UAV-epoch without U-B rows has 0 single differences);
//! [`Visibility::of`] needs `truth`.

use std::collections::BTreeSet;
use std::fmt;

use crate::dataset::{Dataset, TruthRow};

use super::SimError;
use super::site::elevation;
use super::{Scenario, SimConfig, simulate_on_truth};

/// The elevation mask of the spec's revised route criterion and of Exp. 4, degrees.
pub const MASK_DEG: f64 = 10.0;
/// The first epoch counted by `dgcc simulate` and `dgcc reproduce` (30 s,
/// the start of the `post-convergence` period).
pub const FROM_EPOCH: u32 = 300;

/// Errors of [`Visibility::of`].
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum VisibilityError {
    /// The dataset has no `truth.csv`: geometry cannot be evaluated.
    #[error("the visibility histogram needs the dataset's truth")]
    NoTruth,
    /// No truth epoch at or after the first epoch counted.
    #[error("no UAV-epoch at or after epoch {0}")]
    NoEpochs(u32),
    /// The mask is not a finite angle in [-90, 90] degrees.
    #[error("elevation mask {0} deg is outside [-90, 90]")]
    BadMask(f64),
    /// The scenario could not be simulated.
    #[error(transparent)]
    Sim(#[from] SimError),
}

/// A histogram of a per-UAV-epoch count: `counts[v]` UAV-epochs had value `v`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Histogram {
    /// Bin `v` holds the UAV-epochs with value `v`, for `v` in `0..counts.len()`.
    pub counts: Vec<u64>,
}

impl Histogram {
    /// An empty histogram with bins `0..=max`.
    pub fn new(max: usize) -> Self {
        Self {
            counts: vec![0; max + 1],
        }
    }

    fn add(&mut self, v: usize) {
        if v >= self.counts.len() {
            self.counts.resize(v + 1, 0);
        }
        self.counts[v] += 1;
    }

    /// Number of UAV-epochs counted.
    pub fn total(&self) -> u64 {
        self.counts.iter().sum()
    }

    /// Fraction of the UAV-epochs in each bin (all 0 when empty).
    pub fn fractions(&self) -> Vec<f64> {
        let n = self.total().max(1) as f64;
        self.counts.iter().map(|&c| c as f64 / n).collect()
    }

    /// Fraction of the UAV-epochs with a value of at least `v`.
    pub fn fraction_at_least(&self, v: usize) -> f64 {
        let n = self.total();
        if n == 0 {
            return 0.0;
        }
        self.counts.iter().skip(v).sum::<u64>() as f64 / n as f64
    }

    /// Mean value (0 when empty).
    pub fn mean(&self) -> f64 {
        let n = self.total();
        if n == 0 {
            return 0.0;
        }
        let s: u64 = self
            .counts
            .iter()
            .enumerate()
            .map(|(v, &c)| v as u64 * c)
            .sum();
        s as f64 / n as f64
    }
}

/// The two histograms of the module docs for one dataset.
#[derive(Clone, Debug, PartialEq)]
pub struct Visibility {
    /// First epoch counted.
    pub from_epoch: u32,
    /// Elevation mask of the geometric count, degrees.
    pub mask_deg: f64,
    /// Stations of the dataset's site above the mask, bins `0..=stations`.
    pub stations: Histogram,
    /// Single differences present, bins `0..=stations - 1` (at least bin 0).
    pub single_differences: Histogram,
}

impl Visibility {
    /// The histograms of `ds` over every truth UAV-epoch with epoch >=
    /// `from_epoch`, with the geometric count at `mask_deg` degrees.
    ///
    /// Errors: no truth, no truth epoch from `from_epoch` on, or a mask
    /// outside [-90, 90] deg.
    pub fn of(ds: &Dataset, from_epoch: u32, mask_deg: f64) -> Result<Self, VisibilityError> {
        if !(-90.0..=90.0).contains(&mask_deg) {
            return Err(VisibilityError::BadMask(mask_deg));
        }
        let truth = ds.truth.as_ref().ok_or(VisibilityError::NoTruth)?;
        let mask = mask_deg.to_radians();
        let n_st = ds.site.stations.len();
        let mut stations = Histogram::new(n_st);
        let mut sds = Histogram::new(n_st.saturating_sub(1));
        // Distinct (epoch, uav, station) of the U-B rows counted.
        let rows: BTreeSet<(u32, usize, usize)> = ds
            .ub
            .iter()
            .filter(|r| r.epoch >= from_epoch)
            .map(|r| (r.epoch, r.uav, r.station))
            .collect();
        let mut per_uav_epoch: std::collections::HashMap<(u32, usize), usize> =
            std::collections::HashMap::new();
        for &(k, i, _) in &rows {
            *per_uav_epoch.entry((k, i)).or_default() += 1;
        }
        let mut any = false;
        for r in truth.iter().filter(|r| r.epoch >= from_epoch) {
            any = true;
            let above = ds
                .site
                .stations
                .iter()
                .filter(|s| elevation(&s.enu, &r.state.pos) >= mask)
                .count();
            stations.add(above);
            let n = per_uav_epoch.get(&(r.epoch, r.uav)).copied().unwrap_or(0);
            sds.add(n.saturating_sub(1));
        }
        if !any {
            return Err(VisibilityError::NoEpochs(from_epoch));
        }
        Ok(Self {
            from_epoch,
            mask_deg,
            stations,
            single_differences: sds,
        })
    }

    /// [`Visibility::of`] with the spec's mask ([`MASK_DEG`]) from [`FROM_EPOCH`].
    pub fn post_convergence(ds: &Dataset) -> Result<Self, VisibilityError> {
        Self::of(ds, FROM_EPOCH, MASK_DEG)
    }

    /// The header line and the two rows of a Markdown table: one column per
    /// value, each cell `count (percent)`, and a last column with the share
    /// of UAV-epochs with >= 4 stations above the mask / >= 3 single
    /// differences (the minimum for a 3D single-epoch fix).
    pub fn markdown_table(&self) -> String {
        let bins = self
            .stations
            .counts
            .len()
            .max(self.single_differences.counts.len());
        let mut s = String::from("| per UAV-epoch |");
        for v in 0..bins {
            s.push_str(&format!(" {v} |"));
        }
        s.push_str(" share >= 4 stations / >= 3 SD | mean |\n|---|");
        for _ in 0..bins {
            s.push_str("---|");
        }
        s.push_str("---|---|\n");
        let row = |name: String, h: &Histogram, at_least: usize| {
            let f = h.fractions();
            let mut r = format!("| {name} |");
            for v in 0..bins {
                match h.counts.get(v) {
                    Some(&c) => r.push_str(&format!(" {c} ({:.1} %) |", 100.0 * f[v])),
                    None => r.push_str(" - |"),
                }
            }
            r.push_str(&format!(
                " {:.1} % | {:.2} |\n",
                100.0 * h.fraction_at_least(at_least),
                h.mean()
            ));
            r
        };
        s.push_str(&row(
            format!("stations above {} deg (geometry)", self.mask_deg),
            &self.stations,
            4,
        ));
        s.push_str(&row(
            "single differences present".into(),
            &self.single_differences,
            3,
        ));
        s
    }
}

/// Plain text: one line per histogram, `value:count (percent)` per bin.
impl fmt::Display for Visibility {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let line = |f: &mut fmt::Formatter<'_>, name: &str, h: &Histogram, at_least: usize| {
            write!(f, "  {name:<34}")?;
            for (v, (c, p)) in h.counts.iter().zip(h.fractions()).enumerate() {
                write!(f, " {v}:{c} ({:.1} %)", 100.0 * p)?;
            }
            writeln!(
                f,
                "; >= {at_least}: {:.1} %",
                100.0 * h.fraction_at_least(at_least)
            )
        };
        writeln!(
            f,
            "visibility per UAV-epoch from epoch {} ({} UAV-epochs):",
            self.from_epoch,
            self.stations.total()
        )?;
        line(
            f,
            &format!("stations above {} deg (geometry)", self.mask_deg),
            &self.stations,
            4,
        )?;
        line(f, "single differences present", &self.single_differences, 3)
    }
}

/// `visibility.md` of `dgcc reproduce`: per named dataset its two histograms.
pub fn report_md(entries: &[(String, Visibility)], route: &str) -> String {
    let mut s = format!(
        "### Visibility per UAV-epoch (route {route})\n\n\
         Run 0 of each scenario. Stations above the elevation mask by geometry \
         (of the scenario's site, whatever rows are present), and single differences \
         present in the U-B rows (stations with a row minus 1; 0 with fewer than 2), \
         per UAV-epoch; each cell: UAV-epochs (share).\n"
    );
    for (name, v) in entries {
        s.push_str(&format!(
            "\n#### {name} (epochs >= {}, {} UAV-epochs)\n\n",
            v.from_epoch,
            v.stations.total()
        ));
        s.push_str(&v.markdown_table());
    }
    s
}

/// [`Visibility::post_convergence`] of run 0 of every scenario
/// ([`Scenario::ALL`]: exp1-exp4, exp1-faults) on `truth` (laid out as
/// [`super::trajectory::generate`] makes it) with the spec's parameters and
/// `seed`, named by scenario.
pub fn scenarios(
    truth: &[TruthRow],
    seed: u64,
) -> Result<Vec<(String, Visibility)>, VisibilityError> {
    Scenario::ALL
        .into_iter()
        .map(|sc| {
            let ds = simulate_on_truth(&SimConfig::default(), sc, truth.to_vec(), seed, 0)?;
            Ok((sc.name().to_string(), Visibility::post_convergence(&ds)?))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dataset::{Kinematic, Meta, Site, Station, TruthRow, UbRow};

    /// Two stations at the origin and 10 km east (heights 0), one UAV.
    fn tiny(truth: &[(u32, [f64; 3])], ub: &[(u32, usize)]) -> Dataset {
        Dataset {
            alt: None,
            meta: Meta {
                format_version: 1,
                name: "tiny".into(),
                rate_hz: 10.0,
                uavs: 1,
                frame: "test".into(),
                replay: false,
                periods: vec![],
                faults: vec![],
            },
            site: Site {
                stations: vec![
                    Station {
                        id: 0,
                        enu: [0.0, 0.0, 0.0],
                    },
                    Station {
                        id: 1,
                        enu: [10_000.0, 0.0, 0.0],
                    },
                ],
                reference: 0,
                geodetic_origin: None,
            },
            ub: ub
                .iter()
                .map(|&(epoch, station)| UbRow {
                    t_meas_s: None,
                    epoch,
                    t_s: f64::from(epoch) / 10.0,
                    uav: 0,
                    station,
                    range_m: 1000.0,
                })
                .collect(),
            uu: vec![],
            init: None,
            truth: Some(
                truth
                    .iter()
                    .map(|&(epoch, pos)| TruthRow {
                        epoch,
                        t_s: f64::from(epoch) / 10.0,
                        uav: 0,
                        state: Kinematic { pos, vel: [0.0; 3] },
                    })
                    .collect(),
            ),
        }
    }

    #[test]
    fn hand_made_counts() {
        // Epoch 0 (not counted): anything. Epoch 1: 1000 m up over BS0, 11.3 km
        // from BS1 horizontally at 1000 m -> elevation 5.1 deg: only BS0 above
        // 10 deg. Epoch 2: midway at 2000 m: atan(2/5) = 21.8 deg, both.
        // Epoch 3: far away: none.
        let ds = tiny(
            &[
                (0, [0.0, 0.0, 5000.0]),
                (1, [-1000.0, 0.0, 1000.0]),
                (2, [5000.0, 0.0, 2000.0]),
                (3, [100_000.0, 0.0, 1000.0]),
            ],
            // Rows: epoch 0 both (not counted); epoch 1 both, duplicated BS1;
            // epoch 2 only BS1; epoch 3 none.
            &[(0, 0), (0, 1), (1, 0), (1, 1), (1, 1), (2, 1)],
        );
        let v = Visibility::of(&ds, 1, 10.0).unwrap();
        assert_eq!(v.stations.counts, vec![1, 1, 1]);
        assert_eq!(v.single_differences.counts, vec![2, 1]);
        assert_eq!(v.stations.total(), 3);
        assert!((v.stations.fraction_at_least(1) - 2.0 / 3.0).abs() < 1e-15);
        assert!((v.stations.mean() - 1.0).abs() < 1e-15);
        assert!((v.single_differences.mean() - 1.0 / 3.0).abs() < 1e-15);
        assert_eq!(v.single_differences.fractions(), vec![2.0 / 3.0, 1.0 / 3.0]);
        // From epoch 0: epoch 0 sees both (straight up over BS0: 90 deg; BS1:
        // atan(5/10) = 26.6 deg) and has 1 single difference.
        let v0 = Visibility::of(&ds, 0, 10.0).unwrap();
        assert_eq!(v0.stations.counts, vec![1, 1, 2]);
        assert_eq!(v0.single_differences.counts, vec![2, 2]);
        // A mask of 30 deg removes BS1 at epoch 0 and epoch 2 (21.8 deg);
        // BS0 at epoch 2: atan(2/5) = 21.8 deg too.
        let v30 = Visibility::of(&ds, 0, 30.0).unwrap();
        assert_eq!(v30.stations.counts, vec![2, 2, 0]);
        // The geometric count does not depend on the rows.
        let mut bare = ds.clone();
        bare.ub.clear();
        let vb = Visibility::of(&bare, 1, 10.0).unwrap();
        assert_eq!(vb.stations, v.stations);
        assert_eq!(vb.single_differences.counts, vec![3, 0]);
    }

    #[test]
    fn station_at_the_mask_counts() {
        // 1000 m up, 1000 m west of BS0: exactly 45 deg (BS1: 5.2 deg).
        let p = [-1000.0, 0.0, 1000.0];
        assert_eq!(elevation(&[0.0; 3], &p), std::f64::consts::FRAC_PI_4);
        assert_eq!(45f64.to_radians(), std::f64::consts::FRAC_PI_4);
        let ds = tiny(&[(0, p)], &[]);
        let v = Visibility::of(&ds, 0, 45.0).unwrap();
        assert_eq!(v.stations.counts, vec![0, 1, 0]);
        let v = Visibility::of(&ds, 0, 45.000_001).unwrap();
        assert_eq!(v.stations.counts, vec![1, 0, 0]);
    }

    #[test]
    fn errors_and_rendering() {
        let ds = tiny(&[(0, [0.0, 0.0, 1000.0])], &[(0, 0), (0, 1)]);
        assert_eq!(
            Visibility::of(&ds, 1, 10.0),
            Err(VisibilityError::NoEpochs(1))
        );
        assert_eq!(
            Visibility::of(&ds, 0, 91.0),
            Err(VisibilityError::BadMask(91.0))
        );
        assert!(Visibility::of(&ds, 0, f64::NAN).is_err());
        let mut nt = ds.clone();
        nt.truth = None;
        assert_eq!(Visibility::of(&nt, 0, 10.0), Err(VisibilityError::NoTruth));
        let v = Visibility::of(&ds, 0, 10.0).unwrap();
        let md = v.markdown_table();
        assert!(md.starts_with("| per UAV-epoch | 0 | 1 | 2 |"), "{md}");
        assert!(
            md.contains("| stations above 10 deg (geometry) | 0 (0.0 %) | 1 (100.0 %) | 0 (0.0 %) | 0.0 % | 1.00 |"),
            "{md}"
        );
        assert!(
            md.contains(
                "| single differences present | 0 (0.0 %) | 1 (100.0 %) | - | 0.0 % | 1.00 |"
            ),
            "{md}"
        );
        let text = v.to_string();
        assert!(text.contains("(1 UAV-epochs)"), "{text}");
        assert!(
            text.contains("0:0 (0.0 %) 1:1 (100.0 %) 2:0 (0.0 %); >= 4: 0.0 %"),
            "{text}"
        );
        let rep = report_md(&[("exp1".into(), v)], "paper");
        assert!(
            rep.contains("#### exp1 (epochs >= 0, 1 UAV-epochs)"),
            "{rep}"
        );
        assert!(rep.contains("(route paper)"), "{rep}");
    }
}
