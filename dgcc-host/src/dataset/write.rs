//! Writing a dataset directory (docs/formats.md).
//!
//! Numbers are written with Rust's `{}` for `f64`, the shortest decimal that
//! reads back to the same `f64` (never an exponent; `3` for 3.0), so
//! write-then-read gives back the same values bit for bit. Columns are in the
//! documented order; `ub.csv` and `uu.csv` get the optional `t_meas_s`
//! column only when one of their rows has a time tag (a row without one
//! then has an empty field, which reads back as no tag). `dataset.toml`
//! holds `format_version`, `name`, `rate_hz`, `uavs`, `frame`, one
//! `[[period]]` table per period and one `[[fault]]` table per declared
//! fault (keys in the order of docs/formats.md; `peer` is omitted for a U-U
//! fault on every peer, `status` is always written).

use std::fmt::Write as _;
use std::fs;
use std::path::Path;

use super::error::DatasetError;
use super::geodetic::enu_to_geodetic;
use super::model::{Dataset, FaultKind, FaultTarget, Kinematic, Meta, Site};
use super::validate::*;

/// Writes `ds` into directory `dir` (created if needed), after
/// [`Dataset::validate`].
///
/// Writes `dataset.toml`, `ub.csv`, and `site.csv` — or, when
/// [`Site::geodetic_origin`] is set, `site_geodetic.csv` (the ENU stations
/// converted back to WGS-84 about that origin; the reference row is the origin
/// itself, so reading it back reproduces the ENU positions to about 1e-9 m).
/// `uu.csv` is written when there are U-U rows, `init.csv`, `truth.csv` and
/// `alt.csv` when present. `dataset.toml` states `ds.meta.format_version`
/// (validated to hold the content: see [`Dataset::lowest_format_version`]). Dataset files of this layout that `ds` does not have (e.g. a
/// `truth.csv` left from an earlier dataset, or the other site file) are
/// removed, so that the directory reads back as `ds`; other files are left
/// alone.
pub fn write_dataset(ds: &Dataset, dir: &Path) -> Result<(), DatasetError> {
    ds.validate()?;
    fs::create_dir_all(dir).map_err(|source| DatasetError::Io {
        path: dir.to_path_buf(),
        source,
    })?;
    let put = |file: &str, text: String| {
        let path = dir.join(file);
        fs::write(&path, text).map_err(|source| DatasetError::Io { path, source })
    };
    let remove = |file: &str| {
        let path = dir.join(file);
        match fs::remove_file(&path) {
            Ok(()) => Ok(()),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(()),
            Err(source) => Err(DatasetError::Io { path, source }),
        }
    };

    put(DATASET_TOML, meta_toml(&ds.meta))?;
    if ds.site.geodetic_origin.is_some() {
        put(SITE_GEODETIC_CSV, site_csv(&ds.site))?;
        remove(SITE_CSV)?;
    } else {
        put(SITE_CSV, site_csv(&ds.site))?;
        remove(SITE_GEODETIC_CSV)?;
    }

    let tags = ds.ub.iter().any(|r| r.t_meas_s.is_some());
    let mut t = header(range_cols(UB_COLS, tags));
    for r in &ds.ub {
        let _ = writeln!(
            t,
            "{},{},{},{},{}{}",
            r.epoch,
            r.t_s,
            r.uav,
            r.station,
            r.range_m,
            tag(tags, r.t_meas_s)
        );
    }
    put(UB_CSV, t)?;

    if ds.uu.is_empty() {
        remove(UU_CSV)?;
    } else {
        let tags = ds.uu.iter().any(|r| r.t_meas_s.is_some());
        let mut t = header(range_cols(UU_COLS, tags));
        for r in &ds.uu {
            let _ = writeln!(
                t,
                "{},{},{},{},{}{}",
                r.epoch,
                r.t_s,
                r.uav,
                r.peer,
                r.range_m,
                tag(tags, r.t_meas_s)
            );
        }
        put(UU_CSV, t)?;
    }

    match &ds.init {
        None => remove(INIT_CSV)?,
        Some(init) => {
            let mut t = header(INIT_COLS);
            for (uav, k) in init.iter().enumerate() {
                let _ = writeln!(t, "{uav},{}", kinematic(k));
            }
            put(INIT_CSV, t)?;
        }
    }

    match &ds.truth {
        None => remove(TRUTH_CSV)?,
        Some(truth) => {
            let mut t = header(TRUTH_COLS);
            for r in truth {
                let _ = writeln!(t, "{},{},{},{}", r.epoch, r.t_s, r.uav, kinematic(&r.state));
            }
            put(TRUTH_CSV, t)?;
        }
    }

    match &ds.alt {
        None => remove(ALT_CSV)?,
        Some(alt) => {
            let mut t = header(ALT_COLS);
            for r in alt {
                let _ = writeln!(t, "{},{},{},{},{}", r.epoch, r.t_s, r.uav, r.u_m, r.std_m);
            }
            put(ALT_CSV, t)?;
        }
    }
    Ok(())
}

/// The columns of `ub.csv` / `uu.csv`: with `t_meas_s` or without it.
fn range_cols(cols: &'static [&'static str], tags: bool) -> &'static [&'static str] {
    if tags { cols } else { &cols[..RANGE_REQUIRED] }
}

/// The `t_meas_s` field with its comma: nothing without the column, an
/// empty field for a row without a tag.
fn tag(column: bool, t_meas_s: Option<f64>) -> String {
    match (column, t_meas_s) {
        (false, _) => String::new(),
        (true, None) => ",".to_owned(),
        (true, Some(t)) => format!(",{t}"),
    }
}

fn header(cols: &[&str]) -> String {
    let mut t = cols.join(",");
    t.push('\n');
    t
}

fn kinematic(k: &Kinematic) -> String {
    format!(
        "{},{},{},{},{},{}",
        k.pos[0], k.pos[1], k.pos[2], k.vel[0], k.vel[1], k.vel[2]
    )
}

fn site_csv(site: &Site) -> String {
    let mut t = header(match site.geodetic_origin {
        Some(_) => SITE_GEODETIC_COLS,
        None => SITE_COLS,
    });
    for s in &site.stations {
        let is_ref = u8::from(s.id == site.reference);
        let c = match site.geodetic_origin {
            None => s.enu,
            Some(origin) if s.id == site.reference => origin,
            Some(origin) => enu_to_geodetic(s.enu, origin),
        };
        let _ = writeln!(t, "{},{},{},{},{is_ref}", s.id, c[0], c[1], c[2]);
    }
    t
}

/// A TOML string or float literal.
fn toml_value(v: toml::Value) -> String {
    v.to_string()
}

fn meta_toml(meta: &Meta) -> String {
    let mut t = String::new();
    let _ = writeln!(t, "format_version = {}", meta.format_version);
    let _ = writeln!(t, "name = {}", toml_value(meta.name.clone().into()));
    let _ = writeln!(t, "rate_hz = {}", toml_value(meta.rate_hz.into()));
    let _ = writeln!(t, "uavs = {}", meta.uavs);
    let _ = writeln!(t, "frame = {}", toml_value(meta.frame.clone().into()));
    if meta.replay != Meta::replay_by_default(&meta.periods) {
        let _ = writeln!(t, "replay = {}", meta.replay);
    }
    for p in &meta.periods {
        let _ = writeln!(t, "\n[[period]]");
        let _ = writeln!(t, "name = {}", toml_value(p.name.to_string().into()));
        if let Some(uav) = p.uav {
            let _ = writeln!(t, "uav = {uav}");
        }
        let windows: Vec<String> = p
            .epochs
            .iter()
            .map(|w| format!("[{}, {}]", w[0], w[1]))
            .collect();
        let _ = writeln!(t, "epochs = [{}]", windows.join(", "));
    }
    for f in &meta.faults {
        let _ = writeln!(t, "\n[[fault]]");
        match f.target {
            FaultTarget::Ub { uav, station } => {
                let _ = writeln!(t, "rows = \"ub\"\nuav = {uav}\nstation = {station}");
            }
            FaultTarget::Uu { uav, peer } => {
                let _ = writeln!(t, "rows = \"uu\"\nuav = {uav}");
                if let Some(peer) = peer {
                    let _ = writeln!(t, "peer = {peer}");
                }
            }
        }
        let windows: Vec<String> = f
            .epochs
            .iter()
            .map(|w| format!("[{}, {}]", w[0], w[1]))
            .collect();
        let _ = writeln!(t, "epochs = [{}]", windows.join(", "));
        let _ = writeln!(t, "kind = \"{}\"", f.kind.name());
        let num = |t: &mut String, key: &str, v: f64| {
            let _ = writeln!(t, "{key} = {}", toml_value(v.into()));
        };
        match &f.kind {
            FaultKind::Composite(c) => {
                num(&mut t, "bias_max_m", c.bias_max_m);
                num(&mut t, "sigma_m", c.sigma_m);
                num(&mut t, "outlier_prob", c.outlier_prob);
                num(&mut t, "outlier_m", c.outlier_m);
            }
            FaultKind::Step { offset_m } => num(&mut t, "offset_m", *offset_m),
            FaultKind::Nlos(n) => {
                num(&mut t, "bias_min_m", n.bias_min_m);
                num(&mut t, "bias_max_m", n.bias_max_m);
                let periods: Vec<String> =
                    n.periods_epochs.iter().map(ToString::to_string).collect();
                let _ = writeln!(t, "periods_epochs = [{}]", periods.join(", "));
                num(&mut t, "spike_prob", n.spike_prob);
                num(&mut t, "spike_m", n.spike_m);
            }
            FaultKind::Flaky(fl) => {
                num(&mut t, "prob", fl.prob);
                num(&mut t, "error_m", fl.error_m);
                let _ = writeln!(t, "burst_epochs = {}", fl.burst_epochs);
            }
            FaultKind::Recorded => {}
        }
        let _ = writeln!(t, "status = \"{}\"", f.status.name());
    }
    t
}
