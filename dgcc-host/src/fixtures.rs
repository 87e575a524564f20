//! The committed fixtures under `fixtures/` and the command that
//! regenerates them bit for bit (`dgcc fixtures`).
//!
//! * `replay/`: the semi-physical replay dataset of spec §9,
//!   [`replay_dataset`] with [`ReplayConfig::default`] (4200 epochs, seed
//!   2026), written by [`write_dataset`];
//! * `replay-slice/`: epochs [`SLICE_EPOCHS`] of it (400 epochs, 40 s,
//!   around the start of the U-U fault on uav 2 at epoch 2500): the rows,
//!   truth and periods of the replay clipped to the window, epoch numbers and
//!   times kept, `init.csv` = the truth at the slice's first epoch (the
//!   replay's own init is at epoch 0); of the declared faults those whose
//!   windows meet the slice, kept whole (a fault's windows describe its
//!   injection: the composite ramp runs over the whole window, so a redraw
//!   of the slice gives the replay's values). Small enough for a firmware test.
//!
//! Every value is a pure function of the generator's code (its random
//! streams are counter-based), and the writer prints the shortest decimal
//! that reads back to the same `f64`, so regenerating gives identical bytes
//! on a machine whose `f64` `sin`/`cos`/`exp`/`ln` agree with the one that
//! made the fixture (the same Rust std on the same libm).

use std::path::{Path, PathBuf};

use crate::dataset::{Dataset, DatasetError, Period, write_dataset};
use crate::sim::SimError;
use crate::sim::replay::{ReplayConfig, replay_dataset};

/// The replay slice's half-open epoch window.
pub const SLICE_EPOCHS: [u32; 2] = [2300, 2700];

/// The fixture directories, relative to the fixtures root.
pub const FIXTURES: [&str; 2] = ["replay", "replay-slice"];

/// Errors of the fixtures command.
#[derive(Debug, thiserror::Error)]
pub enum FixtureError {
    #[error(transparent)]
    Sim(#[from] SimError),
    #[error(transparent)]
    Dataset(#[from] DatasetError),
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{0} fixture file(s) differ from a regeneration: {1}")]
    Mismatch(usize, String),
}

/// The `replay` fixture.
pub fn replay_fixture() -> Result<Dataset, FixtureError> {
    Ok(replay_dataset(&ReplayConfig::default())?)
}

/// `ds` cut to the half-open epoch window `[lo, hi)`: rows (with their
/// time tags), truth, height rows (`alt.csv`) and periods clipped, init =
/// truth at `lo` (`ds` must have truth there); the faults with a window
/// meeting `[lo, hi)` kept unclipped, the others left out; the format
/// version the lowest that holds what is left
/// ([`Dataset::lowest_format_version`]: 1 without faults and time tags).
/// A slice is not a replay ([`crate::dataset::Meta::replay`]): the paper's
/// Tables 6 and 7 are about the whole recording.
pub fn slice(ds: &Dataset, [lo, hi]: [u32; 2]) -> Dataset {
    let inside = |e: u32| (lo..hi).contains(&e);
    let truth = ds.truth.as_ref().map(|t| {
        t.iter()
            .filter(|r| inside(r.epoch))
            .copied()
            .collect::<Vec<_>>()
    });
    let init = truth.as_ref().map(|t| {
        let mut first: Vec<_> = t.iter().filter(|r| r.epoch == lo).collect();
        first.sort_by_key(|r| r.uav);
        first.iter().map(|r| r.state).collect()
    });
    let periods = ds
        .meta
        .periods
        .iter()
        .filter_map(|p| {
            let epochs: Vec<[u32; 2]> = p
                .epochs
                .iter()
                .filter_map(|w| {
                    let c = [w[0].max(lo), w[1].min(hi)];
                    (c[0] < c[1]).then_some(c)
                })
                .collect();
            (!epochs.is_empty()).then(|| Period {
                epochs,
                ..p.clone()
            })
        })
        .collect();
    let mut out = ds.clone();
    out.meta.name = format!("{}-slice-{lo}-{hi}", ds.meta.name);
    out.meta.periods = periods;
    out.meta.replay = false;
    out.meta
        .faults
        .retain(|f| f.epochs.iter().any(|w| w[0] < hi && lo < w[1]));
    out.ub.retain(|r| inside(r.epoch));
    out.uu.retain(|r| inside(r.epoch));
    if let Some(alt) = out.alt.as_mut() {
        alt.retain(|r| inside(r.epoch));
    }
    out.truth = truth;
    out.init = init;
    out.meta.format_version = out.lowest_format_version();
    out
}

/// The `replay-slice` fixture, cut from `replay`.
pub fn replay_slice_fixture(replay: &Dataset) -> Dataset {
    slice(replay, SLICE_EPOCHS)
}

/// Writes every fixture into `root/<name>/`; the directories written.
pub fn write_fixtures(root: &Path) -> Result<Vec<PathBuf>, FixtureError> {
    let replay = replay_fixture()?;
    let slice = replay_slice_fixture(&replay);
    let mut out = Vec::new();
    for (name, ds) in FIXTURES.iter().zip([&replay, &slice]) {
        let dir = root.join(name);
        write_dataset(ds, &dir)?;
        out.push(dir);
    }
    Ok(out)
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> FixtureError + '_ {
    move |source| FixtureError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// Sorted file names of a directory.
fn files(dir: &Path) -> Result<Vec<String>, FixtureError> {
    let mut v = Vec::new();
    for e in std::fs::read_dir(dir).map_err(io(dir))? {
        let e = e.map_err(io(dir))?;
        if e.file_type().map_err(io(dir))?.is_file() {
            v.push(e.file_name().to_string_lossy().into_owned());
        }
    }
    v.sort();
    Ok(v)
}

/// Regenerates every fixture into a fresh scratch directory and compares
/// it, byte for byte and file set for file set, with `root`; the
/// differences found (empty: identical). The scratch directory is removed.
pub fn check_fixtures(root: &Path) -> Result<Vec<String>, FixtureError> {
    let scratch = std::env::temp_dir().join(format!(
        "dgcc-fixtures-{}-{}",
        std::process::id(),
        std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_nanos())
    ));
    let result = (|| {
        write_fixtures(&scratch)?;
        let mut diffs = Vec::new();
        for name in FIXTURES {
            let (want, got) = (root.join(name), scratch.join(name));
            if !want.is_dir() {
                diffs.push(format!("{}: missing", want.display()));
                continue;
            }
            let (fw, fg) = (files(&want)?, files(&got)?);
            if fw != fg {
                diffs.push(format!("{name}: files {fw:?}, regenerated {fg:?}"));
            }
            for f in fg.iter().filter(|f| fw.contains(f)) {
                let a = std::fs::read(want.join(f)).map_err(io(&want))?;
                let b = std::fs::read(got.join(f)).map_err(io(&got))?;
                if a != b {
                    let at = a
                        .iter()
                        .zip(&b)
                        .position(|(x, y)| x != y)
                        .unwrap_or(a.len().min(b.len()));
                    diffs.push(format!(
                        "{name}/{f}: {} vs {} bytes, first difference at byte {at}",
                        a.len(),
                        b.len()
                    ));
                }
            }
        }
        Ok(diffs)
    })();
    let _ = std::fs::remove_dir_all(&scratch);
    result
}

/// Regenerates the committed fixtures (`fixtures/replay`, `fixtures/replay-slice`)
/// bit for bit, or with `--check` verifies that the committed files are
/// what the generator makes.
#[derive(Clone, Debug, clap::Args)]
pub struct FixturesArgs {
    /// The fixtures root directory.
    #[arg(long, default_value = "fixtures")]
    pub dir: PathBuf,
    /// Compare with a regeneration instead of writing; fails on any difference.
    #[arg(long)]
    pub check: bool,
}

/// `dgcc fixtures [--dir DIR] [--check]`.
pub fn run_cli(args: &FixturesArgs) -> Result<(), FixtureError> {
    if args.check {
        let diffs = check_fixtures(&args.dir)?;
        if !diffs.is_empty() {
            return Err(FixtureError::Mismatch(diffs.len(), diffs.join("; ")));
        }
        println!(
            "fixtures in {} are identical to a regeneration ({})",
            args.dir.display(),
            FIXTURES.join(", ")
        );
        return Ok(());
    }
    for dir in write_fixtures(&args.dir)? {
        let mut total = 0u64;
        for f in files(&dir)? {
            total += std::fs::metadata(dir.join(&f)).map_err(io(&dir))?.len();
        }
        println!("wrote {} ({total} bytes)", dir.display());
    }
    Ok(())
}
