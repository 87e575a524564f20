//! `dgcc import`: a recorded range log (with its id map, site, and optional
//! truth and height logs) to a docs/formats.md dataset (docs/import.md).

use super::*;
use crate::import::{
    DEFAULT_SAME_TIME_S, DEFAULT_TRUTH_GAP_S, ImportOptions, ImportPaths, REPORT_FILE, UuRows,
    import_files, write_imported,
};

/// `dgcc import`.
#[derive(Debug, Args)]
pub struct ImportArgs {
    /// The range log, CSV `t_s,from,to,range_m`: one range per line at its
    /// measurement time, between log ids of the id map.
    #[arg(long)]
    pub ranges: PathBuf,
    /// The id map (TOML): `[[uav]]` tables (`uav`, `tags`) and `[[station]]`
    /// tables (`station`, `log_id`).
    #[arg(long)]
    pub ids: PathBuf,
    /// Station coordinates: a site.csv (ENU) or site_geodetic.csv (WGS-84)
    /// file, told apart by its columns.
    #[arg(long)]
    pub site: PathBuf,
    /// Truth log, CSV `t_s,uav,e_m,n_m,u_m`: interpolated to the epochs
    /// (truth.csv, and init.csv at the first epoch with a row).
    #[arg(long)]
    pub truth: Option<PathBuf>,
    /// Height log, CSV `t_s,uav,u_m,std_m`: the nearest sample per UAV and
    /// epoch (alt.csv).
    #[arg(long)]
    pub height: Option<PathBuf>,
    /// Epoch rate of the dataset, Hz.
    #[arg(long)]
    pub rate_hz: f64,
    /// Output dataset directory.
    #[arg(long)]
    pub out: PathBuf,
    /// Dataset name (default: the output directory's name).
    #[arg(long)]
    pub name: Option<String>,
    /// Time of epoch 0, s, in the log's time base (default: the range log's
    /// first time).
    #[arg(long, allow_negative_numbers = true)]
    pub start_s: Option<f64>,
    /// Time of the last epoch, s (default: the range log's last time).
    #[arg(long, allow_negative_numbers = true)]
    pub end_s: Option<f64>,
    /// Ranges of one link from different tags within this many seconds of
    /// the nearest one are merged (mean range, mean time).
    #[arg(long, default_value_t = DEFAULT_SAME_TIME_S)]
    pub same_time_s: f64,
    /// Who holds the U-U row of a tag-to-tag range: `initiator` (the
    /// `from` UAV) or `both` (two rows of the one measurement).
    #[arg(long, default_value_t = UuRows::Initiator)]
    pub uu_rows: UuRows,
    /// Truth samples further apart than this, s, are not interpolated across.
    #[arg(long, default_value_t = DEFAULT_TRUTH_GAP_S)]
    pub truth_gap_s: f64,
}

pub(super) fn cmd_import(a: &ImportArgs) -> Result<(), Error> {
    let name = a.name.clone().unwrap_or_else(|| {
        a.out.file_name().map_or_else(
            || "imported".to_owned(),
            |n| n.to_string_lossy().into_owned(),
        )
    });
    let opts = ImportOptions {
        name,
        rate_hz: a.rate_hz,
        start_s: a.start_s,
        end_s: a.end_s,
        same_time_s: a.same_time_s,
        uu_rows: a.uu_rows,
        truth_gap_s: a.truth_gap_s,
    };
    let paths = ImportPaths {
        ranges: a.ranges.clone(),
        ids: a.ids.clone(),
        site: a.site.clone(),
        truth: a.truth.clone(),
        height: a.height.clone(),
    };
    let imported = import_files(&paths, &opts)?;
    write_imported(&imported, &a.out)?;
    print!("{}", imported.report.summary());
    println!(
        "dgcc: wrote the dataset and {REPORT_FILE} to {}",
        a.out.display()
    );
    Ok(())
}
