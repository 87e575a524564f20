//! The height log, `t_s,uav,u_m,std_m`: height observations of each UAV
//! (dataset UAV ids; `u` in the site's ENU frame, metres, with its a-priori
//! standard deviation in metres), turned into `alt.csv` rows.
//!
//! Per UAV and epoch the sample nearest the epoch time within the epoch's
//! window (half an epoch period, [`Epochs`]) is kept (ties: the earlier
//! time, then the earlier line); the others are superseded. A sample whose
//! `u_m` is not finite or whose `std_m` is not a positive finite number
//! (a sensor's `nan`) is dropped as invalid; text that is not a number is an
//! error.

use crate::dataset::AltRow;

use super::epochs::Epochs;
use super::error::{ImportError, value_error};
use super::report::{HeightReport, Offsets};
use super::table::Table;

const COLS: &[&str] = &["t_s", "uav", "u_m", "std_m"];

/// Reads the height log `text` (input `file`) of `uavs` UAVs and makes its
/// `alt.csv` rows at `epochs`, sorted by (epoch, uav).
pub(super) fn height_rows(
    file: &str,
    text: &str,
    uavs: usize,
    epochs: &Epochs,
) -> Result<(Vec<AltRow>, HeightReport), ImportError> {
    let table = Table::parse(file, text, COLS)?;
    let mut rep = HeightReport::default();
    // (epoch, uav, |t - t_k|, t, line, u, std)
    let mut cands: Vec<(u32, usize, f64, f64, usize, f64, f64)> = Vec::new();
    table.each(|r| {
        let t = r.finite(0)?;
        let uav: usize = r.int(1, "a non-negative integer UAV id")?;
        if uav >= uavs {
            return Err(value_error(
                r.loc(1),
                &format!("a UAV id below {uavs} (the id map's UAVs)"),
                uav,
            ));
        }
        let (u, std) = (r.number(2)?, r.number(3)?);
        rep.samples += 1;
        if !(u.is_finite() && std.is_finite() && std > 0.0) {
            rep.invalid += 1;
        } else if let Some(k) = epochs.index(t) {
            cands.push((k, uav, (t - epochs.time(k)).abs(), t, r.line, u, std));
        } else {
            rep.outside += 1;
        }
        Ok(())
    })?;
    cands.sort_by(|a, b| {
        (a.0, a.1)
            .cmp(&(b.0, b.1))
            .then(a.2.total_cmp(&b.2))
            .then(a.3.total_cmp(&b.3))
            .then(a.4.cmp(&b.4))
    });
    let mut rows = Vec::new();
    let mut offsets = Vec::new();
    for group in cands.chunk_by(|a, b| (a.0, a.1) == (b.0, b.1)) {
        let (epoch, uav, off, _, _, u_m, std_m) = group[0];
        rep.superseded += group.len() - 1;
        offsets.push(off);
        rows.push(AltRow {
            epoch,
            t_s: epochs.time(epoch),
            uav,
            u_m,
            std_m,
        });
    }
    rep.rows = rows.len();
    rep.offsets = Offsets::of(&mut offsets, epochs.dt());
    Ok((rows, rep))
}
