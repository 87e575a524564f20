//! Reader, writer and validator tests: every bad-input rule of docs/formats.md with
//! the file, line and column it must name, and write-then-read round trips.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

use proptest::prelude::*;
use rand::{Rng, RngExt, SeedableRng};

use super::*;

/// A scratch directory removed on drop.
struct Scratch(PathBuf);

impl Scratch {
    fn new() -> Self {
        static N: AtomicUsize = AtomicUsize::new(0);
        let dir = std::env::temp_dir().join(format!(
            "dgcc-dataset-test-{}-{}",
            std::process::id(),
            N.fetch_add(1, Ordering::Relaxed)
        ));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).expect("scratch dir");
        Scratch(dir)
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

const TOML: &str = r#"format_version = 1
name = "tiny"
rate_hz = 10.0
uavs = 2
frame = "local ENU, metres, origin at BS0"     # free text

[[period]]
name = "uu-fault"
uav = 1
epochs = [[1, 2]]

[[period]]
name = "all"
epochs = [[0, 1], [1, 3]]
"#;

const SITE_CSV: &str = "station,e_m,n_m,u_m,reference
0,0,0,52,1
1,8000,6000,47,0
2,-12000,17000,61,0
";

// Line 1 header, 2 comment, 3-5 epoch 0 (out of order), 6 blank, 7-8 epoch 1.
const UB_CSV: &str = "epoch,t_s,uav,station,range_m
# epoch 0
0,0,1,1,6000.25
0,0,0,2,7000
0,0,0,0,4500.5

1,0.1,0,0,4501
1,0.1,1,0,4502
";

const UU_CSV: &str = "epoch,t_s,uav,peer,range_m
0,0,1,0,3000
0,0,0,1,3000.5
1,0.1,0,1,3001
";

const INIT_CSV: &str = "uav,e_m,n_m,u_m,ve_mps,vn_mps,vu_mps
1,100,200,4500,90,0,0
0,-100,-200,4400,0,90,0.5
";

const TRUTH_CSV: &str = "epoch,t_s,uav,e_m,n_m,u_m,ve_mps,vn_mps,vu_mps
0,0,1,100,200,4500,90,0,0
0,0,0,-100,-200,4400,0,90,0.5
1,0.1,0,-100,-191,4400.05,0,90,0.5
";

const FILES: [(&str, &str); 6] = [
    ("dataset.toml", TOML),
    ("site.csv", SITE_CSV),
    ("ub.csv", UB_CSV),
    ("uu.csv", UU_CSV),
    ("init.csv", INIT_CSV),
    ("truth.csv", TRUTH_CSV),
];

/// Writes the base dataset with `file` replaced by `text` (`None`: left out).
fn write_base(dir: &Path, file: &str, text: Option<&str>) {
    for (name, base) in FILES {
        let content = if name == file { text } else { Some(base) };
        if let Some(c) = content {
            std::fs::write(dir.join(name), c).expect("write");
        }
    }
}

/// Reads the base dataset with one file replaced.
fn read_with(file: &str, text: Option<&str>) -> Result<Dataset, DatasetError> {
    let s = Scratch::new();
    write_base(&s.0, file, text);
    read_dataset(&s.0)
}

/// The error of reading the base dataset with one file replaced.
fn err_with(file: &str, text: &str) -> DatasetError {
    match read_with(file, Some(text)) {
        Ok(_) => panic!("{file} should be rejected:\n{text}"),
        Err(e) => e,
    }
}

/// Asserts the error's file, line, column and column name.
fn assert_at(
    e: &DatasetError,
    file: &str,
    line: Option<usize>,
    column: Option<usize>,
    name: Option<&str>,
) {
    let loc = e.location().unwrap_or_else(|| panic!("no location in {e}"));
    assert_eq!(
        (loc.file.as_str(), loc.line, loc.column, loc.name.as_deref()),
        (file, line, column, name),
        "{e}"
    );
}

/// The base dataset with line `line` (1-based) of `text` replaced.
fn replace_line(text: &str, line: usize, new: &str) -> String {
    let mut lines: Vec<&str> = text.split('\n').collect();
    lines[line - 1] = new;
    lines.join("\n")
}

fn ub_with(line: usize, new: &str) -> DatasetError {
    err_with("ub.csv", &replace_line(UB_CSV, line, new))
}

// ---------------------------------------------------------------- good input

#[test]
fn reads_the_base_dataset_sorted() {
    let ds = read_with("", None).expect("base dataset");
    assert_eq!(ds.meta.name, "tiny");
    assert_eq!(ds.meta.rate_hz, 10.0);
    assert_eq!(ds.meta.uavs, 2);
    assert_eq!(ds.meta.frame, "local ENU, metres, origin at BS0");
    assert_eq!(
        ds.meta.periods,
        vec![
            Period {
                name: "uu-fault".into(),
                uav: Some(1),
                epochs: vec![[1, 2]]
            },
            Period {
                name: "all".into(),
                uav: None,
                epochs: vec![[0, 1], [1, 3]]
            },
        ]
    );
    assert_eq!(ds.site.reference, 0);
    assert_eq!(ds.site.geodetic_origin, None);
    assert_eq!(
        ds.site.stations[2],
        Station {
            id: 2,
            enu: [-12000.0, 17000.0, 61.0]
        }
    );
    let keys: Vec<_> = ds.ub.iter().map(|r| (r.epoch, r.uav, r.station)).collect();
    assert_eq!(
        keys,
        [(0, 0, 0), (0, 0, 2), (0, 1, 1), (1, 0, 0), (1, 1, 0)]
    );
    assert_eq!(ds.ub[0].range_m, 4500.5);
    assert_eq!(ds.ub[3].t_s, 0.1);
    let keys: Vec<_> = ds
        .uu
        .iter()
        .map(|r| (r.epoch, r.uav, r.peer, r.range_m))
        .collect();
    assert_eq!(
        keys,
        [(0, 0, 1, 3000.5), (0, 1, 0, 3000.0), (1, 0, 1, 3001.0)]
    );
    let init = ds.init.as_ref().expect("init");
    assert_eq!(init[0].pos, [-100.0, -200.0, 4400.0]);
    assert_eq!(init[1].vel, [90.0, 0.0, 0.0]);
    let truth = ds.truth.as_ref().expect("truth");
    assert_eq!(
        truth.iter().map(|r| (r.epoch, r.uav)).collect::<Vec<_>>(),
        [(0, 0), (0, 1), (1, 0)]
    );
    assert_eq!(truth[2].state.pos, [-100.0, -191.0, 4400.05]);
    ds.validate().expect("read datasets validate");
}

#[test]
fn optional_files_may_be_absent() {
    let s = Scratch::new();
    for (name, text) in &FILES[..3] {
        std::fs::write(s.0.join(name), text).expect("write");
    }
    let ds = read_dataset(&s.0).expect("minimal dataset");
    assert!(ds.uu.is_empty() && ds.init.is_none() && ds.truth.is_none());
}

#[test]
fn header_columns_are_matched_by_name() {
    let text = "range_m,station,uav,t_s,epoch\n6000,1,1,0,0\n7000,2,0,0,0\n4500.5,0,0,0,0\n4501,0,0,0.1,1\n4502,0,1,0.1,1\n";
    let ds = read_with("ub.csv", Some(text)).expect("permuted header");
    let base = read_with("", None).expect("base");
    assert_eq!(ds.ub.len(), 5);
    assert_eq!(
        ds.ub[2],
        UbRow {
            t_meas_s: None,
            epoch: 0,
            t_s: 0.0,
            uav: 1,
            station: 1,
            range_m: 6000.0
        }
    );
    assert_eq!(ds.ub[0], base.ub[0]);
    // Errors name the file's column.
    let e = err_with("ub.csv", "range_m,station,uav,t_s,epoch\n-1,1,1,0,0\n");
    assert_at(&e, "ub.csv", Some(2), Some(1), Some("range_m"));
}

#[test]
fn bom_crlf_spaces_and_comments_are_accepted() {
    let text = "\u{feff}# logger v2\r\nepoch, t_s, uav, station, range_m\r\n  # note\r\n0, 0, 0, 0, 4500.5\r\n\r\n0,0,0,2,7000\r\n0,0,1,1,6000.25\r\n1,0.1,0,0,4501\r\n1,0.1,1,0,4502";
    let ds = read_with("ub.csv", Some(text)).expect("dialect");
    assert_eq!(ds.ub.len(), 5);
    assert_eq!(ds.ub[0].range_m, 4500.5);
    // Lines are counted as in the file: the bad row below is line 4.
    let e = err_with(
        "ub.csv",
        "# c\r\nepoch,t_s,uav,station,range_m\r\n\r\n0,0,0,0,x\r\n",
    );
    assert_at(&e, "ub.csv", Some(4), Some(5), Some("range_m"));
}

// ---------------------------------------------------------------- messages

#[test]
fn message_format() {
    let e = ub_with(3, "0,0,1,1,-3");
    assert_eq!(
        e.to_string(),
        "ub.csv:3:5 (range_m): expected a positive finite number, found \"-3\""
    );
}

// ---------------------------------------------------------------- columns

#[test]
fn missing_column_in_header() {
    let e = err_with("ub.csv", "epoch,t_s,uav,station\n0,0,0,0\n");
    assert!(matches!(e, DatasetError::Header { .. }), "{e}");
    assert_at(&e, "ub.csv", Some(1), Some(5), Some("range_m"));
    assert!(e.to_string().contains("missing column \"range_m\""), "{e}");
}

#[test]
fn extra_and_repeated_column_in_header() {
    let e = err_with("ub.csv", "epoch,t_s,uav,station,range_m,snr\n");
    assert!(matches!(e, DatasetError::Header { .. }), "{e}");
    assert_at(&e, "ub.csv", Some(1), Some(6), Some("snr"));
    let e = err_with("site.csv", "station,e_m,n_m,u_m,e_m,reference\n");
    assert_at(&e, "site.csv", Some(1), Some(5), Some("e_m"));
    assert!(e.to_string().contains("given twice"), "{e}");
}

#[test]
fn empty_file_has_no_header() {
    let e = err_with("uu.csv", "\n# only a comment\n");
    assert!(matches!(e, DatasetError::Header { .. }), "{e}");
    assert_at(&e, "uu.csv", Some(1), None, None);
}

#[test]
fn missing_and_extra_fields_in_a_row() {
    let e = ub_with(4, "0,0,0,2");
    assert!(
        matches!(
            e,
            DatasetError::FieldCount {
                expected: 5,
                found: 4,
                ..
            }
        ),
        "{e}"
    );
    assert_at(&e, "ub.csv", Some(4), Some(5), Some("range_m"));
    let e = ub_with(4, "0,0,0,2,7000,9");
    assert!(
        matches!(
            e,
            DatasetError::FieldCount {
                expected: 5,
                found: 6,
                ..
            }
        ),
        "{e}"
    );
    assert_at(&e, "ub.csv", Some(4), Some(6), None);
    let e = err_with(
        "truth.csv",
        &replace_line(TRUTH_CSV, 3, "0,0,0,-100,-200,4400,0,90"),
    );
    assert_at(&e, "truth.csv", Some(3), Some(9), Some("vu_mps"));
}

// ---------------------------------------------------------------- values

#[test]
fn non_numeric_values() {
    let e = ub_with(5, "0,0,0,0,4500.5m");
    assert!(matches!(e, DatasetError::Value { .. }), "{e}");
    assert_at(&e, "ub.csv", Some(5), Some(5), Some("range_m"));
    let e = ub_with(7, "1,,0,0,4501");
    assert_at(&e, "ub.csv", Some(7), Some(2), Some("t_s"));
    let e = err_with("site.csv", &replace_line(SITE_CSV, 3, "1,8000,north,47,0"));
    assert_at(&e, "site.csv", Some(3), Some(3), Some("n_m"));
    let e = err_with(
        "init.csv",
        &replace_line(INIT_CSV, 2, "1,100,200,4500,fast,0,0"),
    );
    assert_at(&e, "init.csv", Some(2), Some(5), Some("ve_mps"));
}

#[test]
fn non_finite_values() {
    for bad in ["inf", "-inf", "NaN", "1e400"] {
        let e = ub_with(7, &format!("1,{bad},0,0,4501"));
        assert_at(&e, "ub.csv", Some(7), Some(2), Some("t_s"));
        assert!(e.to_string().contains("expected a finite number"), "{e}");
    }
    let e = err_with(
        "truth.csv",
        &replace_line(TRUTH_CSV, 4, "1,0.1,0,-100,-191,nan,0,90,0.5"),
    );
    assert_at(&e, "truth.csv", Some(4), Some(6), Some("u_m"));
    let e = err_with("uu.csv", &replace_line(UU_CSV, 2, "0,0,1,0,inf"));
    assert_at(&e, "uu.csv", Some(2), Some(5), Some("range_m"));
}

#[test]
fn negative_or_zero_ranges() {
    for bad in ["-3", "0", "-0", "0.0"] {
        let e = ub_with(3, &format!("0,0,1,1,{bad}"));
        assert_at(&e, "ub.csv", Some(3), Some(5), Some("range_m"));
        assert!(
            e.to_string().contains("expected a positive finite number"),
            "{e}"
        );
    }
    let e = err_with("uu.csv", &replace_line(UU_CSV, 4, "1,0.1,0,1,-1"));
    assert_at(&e, "uu.csv", Some(4), Some(5), Some("range_m"));
}

#[test]
fn non_integer_ids_and_epochs() {
    for bad in ["1.0", "-1", "1e0", "one", "+1", ""] {
        let e = ub_with(3, &format!("0,0,{bad},1,6000"));
        assert!(matches!(e, DatasetError::Value { .. }), "{bad}: {e}");
        assert_at(&e, "ub.csv", Some(3), Some(3), Some("uav"));
    }
    let e = ub_with(3, "0,0,1,1.5,6000");
    assert_at(&e, "ub.csv", Some(3), Some(4), Some("station"));
    let e = ub_with(7, "0.5,0.1,0,0,4501");
    assert_at(&e, "ub.csv", Some(7), Some(1), Some("epoch"));
    let e = ub_with(7, "4294967296,0.1,0,0,4501");
    assert_at(&e, "ub.csv", Some(7), Some(1), Some("epoch"));
    let e = err_with("uu.csv", &replace_line(UU_CSV, 2, "0,0,1,0.0,3000"));
    assert_at(&e, "uu.csv", Some(2), Some(4), Some("peer"));
    let e = err_with(
        "site.csv",
        &replace_line(SITE_CSV, 4, "2.0,-12000,17000,61,0"),
    );
    assert_at(&e, "site.csv", Some(4), Some(1), Some("station"));
}

// ---------------------------------------------------------------- ids

#[test]
fn unknown_uav_ids() {
    let e = ub_with(4, "0,0,2,2,7000");
    assert!(
        matches!(e, DatasetError::UnknownUav { id: 2, uavs: 2, .. }),
        "{e}"
    );
    assert_at(&e, "ub.csv", Some(4), Some(3), Some("uav"));
    let e = err_with("uu.csv", &replace_line(UU_CSV, 3, "0,0,0,7,3000.5"));
    assert!(matches!(e, DatasetError::UnknownUav { id: 7, .. }), "{e}");
    assert_at(&e, "uu.csv", Some(3), Some(4), Some("peer"));
    let e = err_with(
        "init.csv",
        &replace_line(INIT_CSV, 3, "2,-100,-200,4400,0,90,0.5"),
    );
    assert_at(&e, "init.csv", Some(3), Some(1), Some("uav"));
    let e = err_with(
        "truth.csv",
        &replace_line(TRUTH_CSV, 2, "0,0,3,100,200,4500,90,0,0"),
    );
    assert_at(&e, "truth.csv", Some(2), Some(3), Some("uav"));
}

#[test]
fn unknown_station_ids() {
    let e = ub_with(8, "1,0.1,1,3,4502");
    assert!(
        matches!(e, DatasetError::UnknownStation { id: 3, .. }),
        "{e}"
    );
    assert_at(&e, "ub.csv", Some(8), Some(4), Some("station"));
    assert!(e.to_string().contains("(0, 1, 2)"), "{e}");
}

#[test]
fn a_uav_is_not_its_own_peer() {
    let e = err_with("uu.csv", &replace_line(UU_CSV, 4, "1,0.1,0,0,3001"));
    assert_at(&e, "uu.csv", Some(4), Some(4), Some("peer"));
}

// ---------------------------------------------------------------- epochs and time

#[test]
fn epochs_that_go_backwards() {
    let text = format!("{UB_CSV}0,0,1,2,6000\n");
    let e = err_with("ub.csv", &text);
    assert!(
        matches!(
            e,
            DatasetError::EpochBackwards {
                previous: 1,
                found: 0,
                ..
            }
        ),
        "{e}"
    );
    assert_at(&e, "ub.csv", Some(9), Some(1), Some("epoch"));
    let e = err_with("truth.csv", &format!("{TRUTH_CSV}0,0,1,0,0,0,0,0,0\n"));
    assert_at(&e, "truth.csv", Some(5), Some(1), Some("epoch"));
}

#[test]
fn duplicate_rows_for_one_link() {
    let e = ub_with(5, "0,0,1,1,6001");
    assert!(
        matches!(e, DatasetError::Duplicate { first_line: 3, .. }),
        "{e}"
    );
    assert_at(&e, "ub.csv", Some(5), Some(4), Some("station"));
    assert!(e.to_string().contains("epoch 0, uav 1, station 1"), "{e}");
    let e = err_with("uu.csv", &format!("{UU_CSV}1,0.1,0,1,3002\n"));
    assert!(
        matches!(e, DatasetError::Duplicate { first_line: 4, .. }),
        "{e}"
    );
    assert_at(&e, "uu.csv", Some(5), Some(4), Some("peer"));
    let e = err_with("truth.csv", &format!("{TRUTH_CSV}1,0.1,0,0,0,0,0,0,0\n"));
    assert_at(&e, "truth.csv", Some(5), Some(3), Some("uav"));
    let e = err_with("init.csv", &format!("{INIT_CSV}1,0,0,0,0,0,0\n"));
    assert!(
        matches!(e, DatasetError::Duplicate { first_line: 2, .. }),
        "{e}"
    );
    assert_at(&e, "init.csv", Some(4), Some(1), Some("uav"));
    let e = err_with("site.csv", &format!("{SITE_CSV}1,0,0,0,0\n"));
    assert_at(&e, "site.csv", Some(5), Some(1), Some("station"));
}

#[test]
fn t_s_differs_within_an_epoch() {
    let e = ub_with(4, "0,0.001,0,2,7000");
    assert!(matches!(e, DatasetError::Time { .. }), "{e}");
    assert_at(&e, "ub.csv", Some(4), Some(2), Some("t_s"));
    // Across files: a microsecond is tolerated, a millisecond is not.
    read_with(
        "truth.csv",
        Some(&replace_line(
            TRUTH_CSV,
            4,
            "1,0.1000005,0,-100,-191,4400.05,0,90,0.5",
        )),
    )
    .expect("within tolerance");
    let e = err_with(
        "truth.csv",
        &replace_line(TRUTH_CSV, 4, "1,0.101,0,-100,-191,4400.05,0,90,0.5"),
    );
    assert_at(&e, "truth.csv", Some(4), Some(2), Some("t_s"));
    assert!(e.to_string().contains("ub.csv:7"), "{e}");
}

#[test]
fn t_s_must_increase_with_the_epoch() {
    let e = ub_with(7, "1,0,0,0,4501");
    assert!(matches!(e, DatasetError::Time { .. }), "{e}");
    assert_at(&e, "ub.csv", Some(7), Some(2), Some("t_s"));
    // A new epoch in uu.csv between ub.csv's epochs must fit between their times.
    let e = err_with("uu.csv", &format!("{UU_CSV}5,0.05,0,1,3001\n"));
    assert_at(&e, "uu.csv", Some(5), Some(2), Some("t_s"));
}

// ---------------------------------------------------------------- site

#[test]
fn site_with_no_reference() {
    let text = SITE_CSV.replace("0,0,0,52,1", "0,0,0,52,0");
    let e = err_with("site.csv", &text);
    assert!(matches!(e, DatasetError::Reference { .. }), "{e}");
    assert_at(&e, "site.csv", Some(1), Some(5), Some("reference"));
    let e = err_with("site.csv", "station,e_m,n_m,u_m,reference\n");
    assert!(matches!(e, DatasetError::Reference { .. }), "{e}");
}

#[test]
fn site_with_several_references() {
    let text = replace_line(SITE_CSV, 4, "2,-12000,17000,61,1");
    let e = err_with("site.csv", &text);
    assert!(matches!(e, DatasetError::Reference { .. }), "{e}");
    assert_at(&e, "site.csv", Some(4), Some(5), Some("reference"));
    assert!(e.to_string().contains("station 0 (line 2)"), "{e}");
    let e = err_with("site.csv", &replace_line(SITE_CSV, 3, "1,8000,6000,47,yes"));
    assert_at(&e, "site.csv", Some(3), Some(5), Some("reference"));
}

#[test]
fn both_site_files_are_ambiguous() {
    let s = Scratch::new();
    write_base(&s.0, "", None);
    std::fs::write(
        s.0.join("site_geodetic.csv"),
        "station,lat_deg,lon_deg,h_m,reference\n",
    )
    .expect("write");
    let e = read_dataset(&s.0).expect_err("both site files");
    assert_at(&e, "site_geodetic.csv", None, None, None);
}

#[test]
fn geodetic_site_is_converted_about_the_reference() {
    let geo = "station,lat_deg,lon_deg,h_m,reference
0,31.0,121.0,10,0
1,31.009,121.0,10,1
2,31.0,121.01,110,0
";
    let s = Scratch::new();
    write_base(&s.0, "site.csv", None);
    std::fs::write(s.0.join("site_geodetic.csv"), geo).expect("write");
    let ds = read_dataset(&s.0).expect("geodetic site");
    assert_eq!(ds.site.reference, 1);
    assert_eq!(ds.site.geodetic_origin, Some([31.009, 121.0, 10.0]));
    assert_eq!(ds.site.stations[1].enu, [0.0, 0.0, 0.0]);
    let expect0 = geodetic::geodetic_to_enu([31.0, 121.0, 10.0], [31.009, 121.0, 10.0]);
    assert_eq!(ds.site.stations[0].enu, expect0);
    // 0.009 deg of latitude south is about 997.6 m (M = 6.3515e6 m at 31 deg).
    assert!(
        (expect0[1] + 997.6).abs() < 0.5 && expect0[0].abs() < 1e-6,
        "{expect0:?}"
    );
    // Write it back (as site_geodetic.csv) and read it again.
    let out = Scratch::new();
    write_dataset(&ds, &out.0).expect("write");
    assert!(out.0.join("site_geodetic.csv").exists() && !out.0.join("site.csv").exists());
    let back = read_dataset(&out.0).expect("read back");
    assert_eq!(back.site.geodetic_origin, ds.site.geodetic_origin);
    for (a, b) in back.site.stations.iter().zip(&ds.site.stations) {
        assert_eq!(a.id, b.id);
        for i in 0..3 {
            assert!((a.enu[i] - b.enu[i]).abs() < 1e-6, "{a:?} vs {b:?}");
        }
    }
    assert_eq!(back.ub, ds.ub);
    // Bad latitude.
    let bad = replace_line(geo, 3, "1,91,121.0,10,1");
    std::fs::write(s.0.join("site_geodetic.csv"), bad).expect("write");
    let e = read_dataset(&s.0).expect_err("latitude");
    assert_at(&e, "site_geodetic.csv", Some(3), Some(2), Some("lat_deg"));
}

// ---------------------------------------------------------------- init.csv

#[test]
fn init_needs_every_uav() {
    let e = err_with("init.csv", &replace_line(INIT_CSV, 3, ""));
    assert!(matches!(e, DatasetError::Invalid { .. }), "{e}");
    assert_at(&e, "init.csv", None, None, Some("uav"));
    assert!(e.to_string().contains("none for uav 0"), "{e}");
}

// ---------------------------------------------------------------- dataset.toml

fn toml_with(from: &str, to: &str) -> DatasetError {
    assert!(TOML.contains(from));
    err_with("dataset.toml", &TOML.replacen(from, to, 1))
}

#[test]
fn unknown_format_version() {
    let e = toml_with("format_version = 1", "format_version = 4");
    assert!(matches!(e, DatasetError::FormatVersion { .. }), "{e}");
    assert_at(
        &e,
        "dataset.toml",
        Some(1),
        Some(18),
        Some("format_version"),
    );
    assert_eq!(
        e.to_string(),
        "dataset.toml:1:18 (format_version): expected format_version 1, 2 or 3, found 4"
    );
    let e = toml_with("format_version = 1", "format_version = 0");
    assert!(matches!(e, DatasetError::FormatVersion { .. }), "{e}");
    // Version 3 (version 2 plus time tags) reads without any time tag.
    let ds = read_with(
        "dataset.toml",
        Some(&TOML.replace("format_version = 1", "format_version = 3")),
    )
    .expect("version 3");
    assert_eq!(ds.meta.format_version, 3);
    assert!(ds.ub.iter().all(|r| r.t_meas_s.is_none()));
    // Version 2 (version 1 plus [[fault]]) reads, with or without faults.
    let ds = read_with(
        "dataset.toml",
        Some(&TOML.replace("format_version = 1", "format_version = 2")),
    )
    .expect("version 2");
    assert_eq!(ds.meta.format_version, 2);
    assert!(ds.meta.faults.is_empty());
    // Reported even when the rest is of another layout.
    let e = err_with("dataset.toml", "format_version = \"2.0\"\nstations = 6\n");
    assert!(matches!(e, DatasetError::FormatVersion { .. }), "{e}");
    let e = toml_with("format_version = 1\n", "");
    assert!(matches!(e, DatasetError::Toml { .. }), "{e}");
    assert!(e.to_string().contains("format_version"), "{e}");
}

#[test]
fn toml_syntax_and_keys() {
    let e = toml_with("uavs = 2", "uavs = = 2");
    assert!(matches!(e, DatasetError::Toml { .. }), "{e}");
    assert_eq!(e.location().and_then(|l| l.line), Some(4), "{e}");
    let e = toml_with("uavs = 2", "uavs = 2\nuav_count = 2");
    assert!(matches!(e, DatasetError::Toml { .. }), "{e}");
    assert_eq!(e.location().and_then(|l| l.line), Some(5), "{e}");
    let e = toml_with("name = \"tiny\"\n", "");
    assert!(e.to_string().contains("name"), "{e}");
    let e = toml_with("rate_hz = 10.0", "rate_hz = \"10\"");
    assert_eq!(e.location().and_then(|l| l.line), Some(3), "{e}");
}

#[test]
fn meta_values() {
    let e = toml_with("uavs = 2", "uavs = 0");
    assert_at(&e, "dataset.toml", Some(4), Some(8), Some("uavs"));
    let e = toml_with("uavs = 2", "uavs = -1");
    assert_at(&e, "dataset.toml", Some(4), Some(8), Some("uavs"));
    let e = toml_with("uavs = 2", "uavs = 1000000000000000000");
    assert_at(&e, "dataset.toml", Some(4), Some(8), Some("uavs"));
    let e = toml_with("rate_hz = 10.0", "rate_hz = -10.0");
    assert_at(&e, "dataset.toml", Some(3), Some(11), Some("rate_hz"));
    let e = toml_with("rate_hz = 10.0", "rate_hz = nan");
    assert_at(&e, "dataset.toml", Some(3), Some(11), Some("rate_hz"));
    // An integer rate is a number too.
    let ds = read_with(
        "dataset.toml",
        Some(&TOML.replace("rate_hz = 10.0", "rate_hz = 10")),
    )
    .expect("int rate");
    assert_eq!(ds.meta.rate_hz, 10.0);
    // The frame is optional (empty when absent).
    let ds = read_with(
        "dataset.toml",
        Some(&TOML.replace("frame = ", "# frame = ")),
    )
    .expect("no frame");
    assert_eq!(ds.meta.frame, "");
}

#[test]
fn period_rules() {
    let e = toml_with("uav = 1", "uav = 2");
    assert!(matches!(e, DatasetError::UnknownUav { id: 2, .. }), "{e}");
    assert_at(&e, "dataset.toml", Some(9), Some(7), Some("period[0].uav"));
    let e = toml_with("epochs = [[1, 2]]", "epochs = [[2, 2]]");
    assert_at(
        &e,
        "dataset.toml",
        Some(10),
        Some(10),
        Some("period[0].epochs"),
    );
    let e = toml_with("epochs = [[1, 2]]", "epochs = [[-1, 2]]");
    assert_at(
        &e,
        "dataset.toml",
        Some(10),
        Some(10),
        Some("period[0].epochs"),
    );
    let e = toml_with("name = \"all\"", "name = \"uu-fault\"\nuav = 1");
    assert!(matches!(e, DatasetError::Invalid { .. }), "{e}");
    assert_eq!(
        e.location().and_then(|l| l.name.clone()).as_deref(),
        Some("period[1]")
    );
    let e = toml_with("uav = 1", "uavs = 1");
    assert!(matches!(e, DatasetError::Toml { .. }), "{e}");
}

// ---------------------------------------------------------------- [[fault]]

/// The base `dataset.toml` as format version 2 with one fault of every kind
/// (fault[0] composite, [1] step, [2] flaky, [3] nlos, [4] recorded).
fn faults_toml() -> String {
    TOML.replace("format_version = 1", "format_version = 2")
        + r#"
[[fault]]
rows = "ub"
uav = 1
station = 2
epochs = [[0, 2]]
kind = "composite"
bias_max_m = 2.0
sigma_m = 8.0
outlier_prob = 0.05
outlier_m = 20.0

[[fault]]
rows = "uu"
uav = 0
epochs = [[1, 2], [2, 3]]
kind = "step"
offset_m = 12

[[fault]]
rows = "uu"
uav = 1
peer = 0
epochs = [[0, 3]]
kind = "flaky"
prob = 0.1
error_m = 25.0
burst_epochs = 5
status = "dropped"

[[fault]]
rows = "ub"
uav = 0
station = 0
epochs = [[0, 1]]
kind = "nlos"
bias_min_m = 4.0
bias_max_m = 12.0
periods_epochs = [1000, 450, 200]
spike_prob = 0.03
spike_m = 25.0
status = "absent"

[[fault]]
rows = "ub"
uav = 0
station = 1
epochs = [[0, 3]]
kind = "recorded"
status = "injected"
"#
}

fn expected_faults() -> Vec<Fault> {
    vec![
        Fault {
            target: FaultTarget::Ub { uav: 1, station: 2 },
            epochs: vec![[0, 2]],
            kind: FaultKind::Composite(CompositeFault::default()),
            status: FaultStatus::Injected,
        },
        Fault {
            target: FaultTarget::Uu { uav: 0, peer: None },
            epochs: vec![[1, 2], [2, 3]],
            kind: FaultKind::Step { offset_m: 12.0 },
            status: FaultStatus::Injected,
        },
        Fault {
            target: FaultTarget::Uu {
                uav: 1,
                peer: Some(0),
            },
            epochs: vec![[0, 3]],
            kind: FaultKind::Flaky(FlakyFault {
                prob: 0.1,
                error_m: 25.0,
                burst_epochs: 5,
            }),
            status: FaultStatus::Dropped,
        },
        Fault {
            target: FaultTarget::Ub { uav: 0, station: 0 },
            epochs: vec![[0, 1]],
            kind: FaultKind::Nlos(NlosFault {
                bias_min_m: 4.0,
                bias_max_m: 12.0,
                periods_epochs: vec![1000, 450, 200],
                spike_prob: 0.03,
                spike_m: 25.0,
            }),
            status: FaultStatus::Absent,
        },
        Fault {
            target: FaultTarget::Ub { uav: 0, station: 1 },
            epochs: vec![[0, 3]],
            kind: FaultKind::Recorded,
            status: FaultStatus::Injected,
        },
    ]
}

#[test]
fn fault_entries_read_and_round_trip() {
    let text = faults_toml();
    let ds = read_with("dataset.toml", Some(&text)).expect("faults");
    assert_eq!(ds.meta.format_version, 2);
    assert_eq!(ds.meta.faults, expected_faults());
    assert_eq!(ds.meta.periods.len(), 2);
    // Written back: the same dataset, the documented keys, bytes stable.
    let s = Scratch::new();
    write_dataset(&ds, &s.0).expect("write");
    let written = std::fs::read_to_string(s.0.join("dataset.toml")).expect("toml");
    assert!(written.starts_with("format_version = 2\n"), "{written}");
    assert!(
        written.contains(
            "[[fault]]\nrows = \"uu\"\nuav = 0\nepochs = [[1, 2], [2, 3]]\nkind = \"step\"\noffset_m = 12.0\nstatus = \"injected\"\n"
        ),
        "{written}"
    );
    assert!(
        written.contains("periods_epochs = [1000, 450, 200]\nspike_prob = 0.03\n"),
        "{written}"
    );
    let back = read_dataset(&s.0).expect("read back");
    assert_eq!(back, ds);
    let s2 = Scratch::new();
    write_dataset(&back, &s2.0).expect("write again");
    assert_eq!(
        std::fs::read(s2.0.join("dataset.toml")).unwrap(),
        written.into_bytes()
    );
}

/// 1-based line of the `n`th (0-based) occurrence of `needle` in `text`.
fn line_of(text: &str, needle: &str, n: usize) -> usize {
    let at = text
        .match_indices(needle)
        .nth(n)
        .unwrap_or_else(|| panic!("{needle:?} #{n} not in the text"))
        .0;
    text[..at].matches('\n').count() + 1
}

/// The error of `faults_toml()` with the `n`th `from` replaced by `to`, and
/// the line of that replacement.
fn fault_err(from: &str, n: usize, to: &str) -> (DatasetError, usize) {
    let text = faults_toml();
    let (at, _) = text
        .match_indices(from)
        .nth(n)
        .unwrap_or_else(|| panic!("{from:?} #{n}"));
    let new = format!("{}{to}{}", &text[..at], &text[at + from.len()..]);
    let line = new[..at].matches('\n').count() + 1;
    (err_with("dataset.toml", &new), line)
}

#[track_caller]
fn assert_fault_at(e: &DatasetError, line: usize, name: &str) {
    let loc = e.location().unwrap_or_else(|| panic!("no location in {e}"));
    assert_eq!(
        (loc.file.as_str(), loc.line, loc.name.as_deref()),
        ("dataset.toml", Some(line), Some(name)),
        "{e}"
    );
}

#[test]
fn bad_fault_entries_are_located() {
    // Values of the entry's own keys.
    let (e, l) = fault_err("rows = \"ub\"", 0, "rows = \"xy\"");
    assert!(matches!(e, DatasetError::Value { .. }), "{e}");
    assert_fault_at(&e, l, "fault[0].rows");
    let (e, l) = fault_err("uav = 1\nstation = 2", 0, "uav = 5\nstation = 2");
    assert!(matches!(e, DatasetError::UnknownUav { id: 5, .. }), "{e}");
    assert_fault_at(&e, l, "fault[0].uav");
    let (e, l) = fault_err("uav = 1\nstation = 2", 0, "uav = -1\nstation = 2");
    assert!(matches!(e, DatasetError::Value { .. }), "{e}");
    assert_fault_at(&e, l, "fault[0].uav");
    // The station must be in the site (checked once site.csv is read).
    let (e, l) = fault_err("station = 2", 0, "station = 7");
    assert!(
        matches!(e, DatasetError::UnknownStation { id: 7, .. }),
        "{e}"
    );
    assert_fault_at(&e, l, "fault[0].station");
    let (e, l) = fault_err("station = 2", 0, "peer = 0");
    assert!(matches!(e, DatasetError::Invalid { .. }), "{e}");
    assert_fault_at(&e, l, "fault[0].peer");
    let (e, _) = fault_err("station = 2\n", 0, "");
    assert!(e.to_string().contains("needs station"), "{e}");
    let (e, l) = fault_err("peer = 0", 0, "peer = 1");
    assert!(matches!(e, DatasetError::Value { .. }), "{e}");
    assert_fault_at(&e, l, "fault[2].peer");
    let (e, l) = fault_err("peer = 0", 0, "station = 1");
    assert!(matches!(e, DatasetError::Invalid { .. }), "{e}");
    assert_fault_at(&e, l, "fault[2].station");
    // Windows: non-empty, ascending, not overlapping.
    for bad in ["[[1, 3], [2, 3]]", "[[2, 2]]", "[]", "[[-1, 2]]"] {
        let (e, l) = fault_err("[[1, 2], [2, 3]]", 0, bad);
        assert!(matches!(e, DatasetError::Value { .. }), "{bad}: {e}");
        assert_fault_at(&e, l, "fault[1].epochs");
    }
    // Kind and parameters.
    let (e, l) = fault_err("kind = \"composite\"", 0, "kind = \"ramp\"");
    assert!(matches!(e, DatasetError::Value { .. }), "{e}");
    assert_fault_at(&e, l, "fault[0].kind");
    let (e, _) = fault_err("sigma_m = 8.0\n", 0, "");
    assert!(matches!(e, DatasetError::Invalid { .. }), "{e}");
    assert!(e.to_string().contains("missing key sigma_m"), "{e}");
    assert_fault_at(
        &e,
        line_of(&faults_toml(), "kind = \"composite\"", 0),
        "fault[0].sigma_m",
    );
    let (e, l) = fault_err("offset_m = 12", 0, "offset_m = 12\nsigma_m = 1");
    assert!(matches!(e, DatasetError::Invalid { .. }), "{e}");
    assert!(e.to_string().contains("unexpected key sigma_m"), "{e}");
    assert_fault_at(&e, l + 1, "fault[1].sigma_m");
    let (e, l) = fault_err(
        "kind = \"recorded\"",
        0,
        "kind = \"recorded\"\noffset_m = 1",
    );
    assert!(e.to_string().contains("no parameters"), "{e}");
    assert_fault_at(&e, l + 1, "fault[4].offset_m");
    let (e, l) = fault_err("prob = 0.1", 0, "prob = 1.5");
    assert!(matches!(e, DatasetError::Value { .. }), "{e}");
    assert_fault_at(&e, l, "fault[2].prob");
    let (e, l) = fault_err("burst_epochs = 5", 0, "burst_epochs = 0");
    assert_fault_at(&e, l, "fault[2].burst_epochs");
    let (e, l) = fault_err("sigma_m = 8.0", 0, "sigma_m = -8.0");
    assert_fault_at(&e, l, "fault[0].sigma_m");
    let (e, l) = fault_err("bias_max_m = 12.0", 0, "bias_max_m = 3.0");
    assert_fault_at(&e, l, "fault[3].bias_max_m");
    let (e, l) = fault_err(
        "periods_epochs = [1000, 450, 200]",
        0,
        "periods_epochs = [1000, 0]",
    );
    assert_fault_at(&e, l, "fault[3].periods_epochs");
    let (e, l) = fault_err("status = \"dropped\"", 0, "status = \"gone\"");
    assert!(matches!(e, DatasetError::Value { .. }), "{e}");
    assert_fault_at(&e, l, "fault[2].status");
    // Unknown keys are TOML errors with their line.
    let (e, l) = fault_err("offset_m = 12", 0, "offset_m = 12\nramp = 1");
    assert!(matches!(e, DatasetError::Toml { .. }), "{e}");
    assert_eq!(e.location().and_then(|x| x.line), Some(l + 1), "{e}");
    // Faults need format version 2.
    let (e, _) = fault_err("format_version = 2", 0, "format_version = 1");
    assert!(matches!(e, DatasetError::Invalid { .. }), "{e}");
    assert!(e.to_string().contains("format_version = 2"), "{e}");
    assert_eq!(
        e.location().and_then(|x| x.name.as_deref()),
        Some("fault[0]"),
        "{e}"
    );
    assert!(e.location().and_then(|x| x.line).is_some(), "{e}");
}

#[test]
fn in_memory_fault_rules() {
    let mut ds = read_with("dataset.toml", Some(&faults_toml())).expect("faults");
    assert!(ds.validate().is_ok());
    let base = ds.clone();
    ds.meta.format_version = 1;
    let e = ds.validate().expect_err("version");
    assert_at(&e, "dataset.toml", None, None, Some("fault[0]"));
    let mut ds = base.clone();
    ds.meta.faults[4].target = FaultTarget::Ub { uav: 0, station: 9 };
    let e = ds.validate().expect_err("station");
    assert!(
        matches!(e, DatasetError::UnknownStation { id: 9, .. }),
        "{e}"
    );
    assert_at(&e, "dataset.toml", None, None, Some("fault[4].station"));
    let mut ds = base;
    ds.meta.faults[1].epochs = vec![[3, 4], [1, 2]];
    assert_at(
        &ds.validate().expect_err("windows"),
        "dataset.toml",
        None,
        None,
        Some("fault[1].epochs"),
    );
}

/// Random valid faults for a dataset of `uavs` UAVs and stations `ids`.
fn random_faults(rng: &mut impl Rng, uavs: usize, ids: &[usize]) -> Vec<Fault> {
    (0..rng.random_range(1..4))
        .map(|_| {
            let uav = rng.random_range(0..uavs);
            let target = if uavs > 1 && rng.random_bool(0.5) {
                let peer = (uav + rng.random_range(1..uavs)) % uavs;
                FaultTarget::Uu {
                    uav,
                    peer: rng.random_bool(0.5).then_some(peer),
                }
            } else {
                FaultTarget::Ub {
                    uav,
                    station: ids[rng.random_range(0..ids.len())],
                }
            };
            let mut epochs = Vec::new();
            let mut at = rng.random_range(0..1000u32);
            for _ in 0..rng.random_range(1..4) {
                let end = at + rng.random_range(1..500);
                epochs.push([at, end]);
                at = end + rng.random_range(0..100);
            }
            let kind = match rng.random_range(0..5) {
                0 => FaultKind::Composite(CompositeFault {
                    bias_max_m: any_finite(rng),
                    sigma_m: any_finite(rng).abs(),
                    outlier_prob: rng.random_range(0.0..=1.0),
                    outlier_m: any_finite(rng),
                }),
                1 => FaultKind::Step {
                    offset_m: any_finite(rng),
                },
                2 => {
                    let lo = any_finite(rng).abs();
                    FaultKind::Nlos(NlosFault {
                        bias_min_m: lo,
                        bias_max_m: lo.max(any_finite(rng).abs()),
                        periods_epochs: (0..rng.random_range(1..=8))
                            .map(|_| rng.random_range(1..=u32::MAX))
                            .collect(),
                        spike_prob: rng.random_range(0.0..=1.0),
                        spike_m: any_finite(rng),
                    })
                }
                3 => FaultKind::Flaky(FlakyFault {
                    prob: rng.random_range(0.0..=1.0),
                    error_m: any_finite(rng),
                    burst_epochs: rng.random_range(1..=u32::MAX),
                }),
                _ => FaultKind::Recorded,
            };
            let status = [
                FaultStatus::Injected,
                FaultStatus::Absent,
                FaultStatus::Dropped,
            ][rng.random_range(0..3)];
            Fault {
                target,
                epochs,
                kind,
                status,
            }
        })
        .collect()
}

// ---------------------------------------------------------------- files

#[test]
fn missing_required_files() {
    for file in ["dataset.toml", "site.csv", "ub.csv"] {
        let e = read_with(file, None).expect_err(file);
        match &e {
            DatasetError::MissingFile { file: f, .. } => assert_eq!(f, file),
            other => panic!("expected MissingFile, got {other}"),
        }
        assert!(
            e.to_string()
                .starts_with(&format!("{file}: required file is missing")),
            "{e}"
        );
    }
}

#[test]
fn non_utf8_is_rejected_with_its_line() {
    let s = Scratch::new();
    write_base(&s.0, "", None);
    let mut bytes = UB_CSV.as_bytes().to_vec();
    bytes.extend_from_slice(b"2,0.2,0,0,\xff\n");
    std::fs::write(s.0.join("ub.csv"), bytes).expect("write");
    let e = read_dataset(&s.0).expect_err("utf8");
    assert_at(&e, "ub.csv", Some(9), None, None);
}

// ---------------------------------------------------------------- validate and write

#[test]
fn validate_in_memory() {
    let base = read_with("", None).expect("base");
    let mut ds = base.clone();
    ds.ub.swap(0, 1);
    let e = ds.validate().expect_err("unsorted");
    assert!(matches!(e, DatasetError::Invalid { .. }), "{e}");
    assert_at(&e, "ub.csv", Some(3), None, None);

    let mut ds = base.clone();
    ds.ub[2].range_m = f64::NAN;
    assert_at(
        &ds.validate().expect_err("nan"),
        "ub.csv",
        Some(4),
        Some(5),
        Some("range_m"),
    );

    let mut ds = base.clone();
    ds.uu[1].peer = 5;
    assert_at(
        &ds.validate().expect_err("peer"),
        "uu.csv",
        Some(3),
        Some(4),
        Some("peer"),
    );

    let mut ds = base.clone();
    ds.ub[1].station = 9;
    assert_at(
        &ds.validate().expect_err("station"),
        "ub.csv",
        Some(3),
        Some(4),
        Some("station"),
    );

    let mut ds = base.clone();
    ds.ub.push(ds.ub[4]);
    let e = ds.validate().expect_err("duplicate");
    assert!(
        matches!(e, DatasetError::Duplicate { first_line: 6, .. }),
        "{e}"
    );

    let mut ds = base.clone();
    ds.site.stations.swap(0, 1);
    assert_at(
        &ds.validate().expect_err("site order"),
        "site.csv",
        Some(3),
        Some(1),
        Some("station"),
    );

    let mut ds = base.clone();
    ds.site.reference = 7;
    assert!(matches!(ds.validate(), Err(DatasetError::Reference { .. })));

    let mut ds = base.clone();
    ds.init.as_mut().expect("init").pop();
    assert_at(
        &ds.validate().expect_err("init"),
        "init.csv",
        None,
        None,
        None,
    );

    let mut ds = base.clone();
    ds.meta.format_version = 4;
    assert!(matches!(
        ds.validate(),
        Err(DatasetError::FormatVersion { .. })
    ));

    let mut ds = base.clone();
    ds.truth.as_mut().expect("truth")[2].t_s = 0.2;
    assert_at(
        &ds.validate().expect_err("time"),
        "truth.csv",
        Some(4),
        Some(2),
        Some("t_s"),
    );

    let mut ds = base;
    ds.site.geodetic_origin = Some([10.0, 20.0, 0.0]);
    ds.site.stations[0].enu = [1.0, 0.0, 0.0];
    assert!(matches!(ds.validate(), Err(DatasetError::Invalid { .. })));
}

#[test]
fn writer_refuses_invalid_and_writes_the_layout() {
    let base = read_with("", None).expect("base");
    let s = Scratch::new();
    let mut bad = base.clone();
    bad.ub[0].range_m = -1.0;
    assert!(write_dataset(&bad, &s.0.join("x")).is_err());
    assert!(
        !s.0.join("x").exists(),
        "nothing written for an invalid dataset"
    );

    let dir = s.0.join("nested").join("out");
    write_dataset(&base, &dir).expect("write");
    let ub = std::fs::read_to_string(dir.join("ub.csv")).expect("ub");
    assert_eq!(
        ub,
        "epoch,t_s,uav,station,range_m\n0,0,0,0,4500.5\n0,0,0,2,7000\n0,0,1,1,6000.25\n1,0.1,0,0,4501\n1,0.1,1,0,4502\n"
    );
    let site = std::fs::read_to_string(dir.join("site.csv")).expect("site");
    assert_eq!(site, SITE_CSV);
    let toml_text = std::fs::read_to_string(dir.join("dataset.toml")).expect("toml");
    assert!(
        toml_text.starts_with("format_version = 1\nname = \"tiny\"\nrate_hz = 10.0\nuavs = 2\n"),
        "{toml_text}"
    );
    assert!(
        toml_text.contains("[[period]]\nname = \"uu-fault\"\nuav = 1\nepochs = [[1, 2]]\n"),
        "{toml_text}"
    );
    assert_eq!(read_dataset(&dir).expect("read back"), base);

    // Stale optional files are removed.
    let mut less = base;
    less.truth = None;
    less.init = None;
    less.uu.clear();
    write_dataset(&less, &dir).expect("write");
    assert!(
        !dir.join("truth.csv").exists()
            && !dir.join("init.csv").exists()
            && !dir.join("uu.csv").exists()
    );
    assert_eq!(read_dataset(&dir).expect("read back"), less);
}

#[test]
fn tiny_fixture_reads() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../fixtures/tiny");
    let ds = read_dataset(&dir).expect("fixtures/tiny");
    assert_eq!(ds.meta.uavs, 2);
    assert_eq!(ds.site.stations.len(), 6);
    assert!(ds.truth.is_some() && ds.init.is_none());
    let fix = least_squares_init(&ds).expect("least-squares start");
    let truth = ds.truth.as_ref().expect("truth");
    for (uav, k) in fix.states.iter().enumerate() {
        let t = truth
            .iter()
            .find(|r| r.epoch == fix.epoch && r.uav == uav)
            .expect("truth at the start epoch");
        for i in 0..3 {
            assert!(
                (k.pos[i] - t.state.pos[i]).abs() < 0.01,
                "uav {uav}: {k:?} vs {t:?}"
            );
            assert!(
                (k.vel[i] - t.state.vel[i]).abs() < 0.01,
                "uav {uav}: {k:?} vs {t:?}"
            );
        }
    }
}

// ---------------------------------------------------------------- round trip

/// A finite `f64` of a kind chosen at random: ordinary, integral, tiny,
/// subnormal, huge, or any finite bit pattern.
fn any_finite(rng: &mut impl Rng) -> f64 {
    match rng.random_range(0..6) {
        0 => rng.random_range(-1e5..1e5),
        1 => f64::from(rng.random_range(-1000..1000)),
        2 => rng.random_range(-1.0..1.0) * 1e-12,
        3 => f64::from_bits(rng.random_range(1..1u64 << 52)),
        4 => rng.random_range(-1.0..1.0) * 1e300,
        _ => loop {
            let x = f64::from_bits(rng.random());
            if x.is_finite() {
                break x;
            }
        },
    }
}

fn positive(rng: &mut impl Rng) -> f64 {
    loop {
        let x = any_finite(rng).abs();
        if x > 0.0 {
            break x;
        }
    }
}

fn any_text(rng: &mut impl Rng) -> String {
    const PIECES: [&str; 10] = [
        "a",
        "exp1-faults",
        " ",
        "\"",
        "\\",
        "\n",
        "é",
        "'",
        "\t",
        "#",
    ];
    (0..rng.random_range(0..8))
        .map(|_| PIECES[rng.random_range(0..PIECES.len())])
        .collect()
}

/// A random valid dataset. `flags`: 1 U-U rows, 2 init, 4 truth, 8 faults,
/// 16 time tags on U-B rows, 32 on U-U rows (each row tagged with
/// probability 0.8, within one epoch period), 64 height rows (`alt.csv`).
fn random_dataset(seed: u64, uavs: usize, n_stations: usize, epochs: usize, flags: u8) -> Dataset {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let rate_hz = positive(&mut rng);
    // A tag is within 1 / rate_hz of its t_s (capped: 1 / rate_hz may overflow).
    let period = (1.0 / rate_hz).min(1e6);
    let tag = |rng: &mut rand_chacha::ChaCha8Rng, on: bool, t: f64| {
        (on && rng.random_bool(0.8)).then(|| t + period * rng.random_range(-1.0..=1.0))
    };
    let mut ids: Vec<usize> = (0..20).collect();
    for i in 0..ids.len() {
        let j = rng.random_range(i..ids.len());
        ids.swap(i, j);
    }
    let mut ids = ids[..n_stations].to_vec();
    ids.sort_unstable();
    let stations: Vec<Station> = ids
        .iter()
        .map(|&id| Station {
            id,
            enu: [
                any_finite(&mut rng),
                any_finite(&mut rng),
                any_finite(&mut rng),
            ],
        })
        .collect();
    let reference = ids[rng.random_range(0..ids.len())];

    let mut epoch = 0u32;
    let mut t = any_finite(&mut rng).clamp(-1e6, 1e6);
    let (mut ub, mut uu, mut truth, mut alt) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for k in 0..epochs {
        if k > 0 {
            epoch += rng.random_range(1..5);
            t += rng.random_range(0.001..10.0);
        }
        for uav in 0..uavs {
            for &station in &ids {
                if rng.random_bool(0.7) {
                    ub.push(UbRow {
                        t_meas_s: tag(&mut rng, flags & 16 != 0, t),
                        epoch,
                        t_s: t,
                        uav,
                        station,
                        range_m: positive(&mut rng),
                    });
                }
            }
            for peer in 0..uavs {
                if peer != uav && rng.random_bool(0.6) {
                    uu.push(UuRow {
                        t_meas_s: tag(&mut rng, flags & 32 != 0, t),
                        epoch,
                        t_s: t,
                        uav,
                        peer,
                        range_m: positive(&mut rng),
                    });
                }
            }
            if rng.random_bool(0.8) {
                truth.push(TruthRow {
                    epoch,
                    t_s: t,
                    uav,
                    state: random_kinematic(&mut rng),
                });
            }
            if rng.random_bool(0.7) {
                alt.push(AltRow {
                    epoch,
                    t_s: t,
                    uav,
                    u_m: any_finite(&mut rng),
                    std_m: positive(&mut rng),
                });
            }
        }
    }
    let periods = (0..rng.random_range(0..4))
        .map(|i| Period {
            name: format!("{}{i}", any_text(&mut rng)).into(),
            uav: if rng.random_bool(0.5) {
                Some(rng.random_range(0..uavs))
            } else {
                None
            },
            epochs: (0..rng.random_range(0..3))
                .map(|_| {
                    let a = rng.random_range(0..u32::MAX - 1);
                    [a, rng.random_range(a + 1..=u32::MAX)]
                })
                .collect(),
        })
        .collect();
    let faults = if flags & 8 != 0 {
        random_faults(&mut rng, uavs, &ids)
    } else {
        Vec::new()
    };
    let uu = if flags & 1 != 0 { uu } else { Vec::new() };
    let tags = ub.iter().any(|r| r.t_meas_s.is_some()) || uu.iter().any(|r| r.t_meas_s.is_some());
    Dataset {
        alt: (flags & 64 != 0).then_some(alt),
        meta: Meta {
            format_version: match (tags, faults.is_empty()) {
                (true, _) => 3,
                (false, false) => 2,
                (false, true) => 1,
            },
            name: any_text(&mut rng),
            rate_hz,
            uavs,
            frame: any_text(&mut rng),
            replay: false,
            periods,
            faults,
        },
        site: Site {
            stations,
            reference,
            geodetic_origin: None,
        },
        ub,
        uu,
        init: (flags & 2 != 0).then(|| (0..uavs).map(|_| random_kinematic(&mut rng)).collect()),
        truth: (flags & 4 != 0).then_some(truth),
    }
}

fn random_kinematic(rng: &mut impl Rng) -> Kinematic {
    Kinematic {
        pos: [any_finite(rng), any_finite(rng), any_finite(rng)],
        vel: [any_finite(rng), any_finite(rng), any_finite(rng)],
    }
}

/// Compares bit patterns too (so that -0.0 and 0.0 would differ).
fn same_bits(a: &Dataset, b: &Dataset) -> bool {
    let f = |d: &Dataset| -> Vec<u64> {
        let mut v = vec![d.meta.rate_hz.to_bits()];
        v.extend(d.site.stations.iter().flat_map(|s| s.enu.map(f64::to_bits)));
        v.extend(
            d.ub.iter()
                .flat_map(|r| [r.t_s.to_bits(), r.range_m.to_bits()]),
        );
        v.extend(
            d.uu.iter()
                .flat_map(|r| [r.t_s.to_bits(), r.range_m.to_bits()]),
        );
        v.extend(d.ub.iter().filter_map(|r| r.t_meas_s.map(f64::to_bits)));
        v.extend(d.uu.iter().filter_map(|r| r.t_meas_s.map(f64::to_bits)));
        v.extend(
            d.alt
                .iter()
                .flatten()
                .flat_map(|r| [r.t_s.to_bits(), r.u_m.to_bits(), r.std_m.to_bits()]),
        );
        v
    };
    f(a) == f(b)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]

    #[test]
    fn write_then_read_gives_the_same_dataset(
        seed in any::<u64>(),
        uavs in 1usize..=4,
        stations in 2usize..=8,
        epochs in 0usize..8,
        flags in 0u8..128,
    ) {
        let ds = random_dataset(seed, uavs, stations, epochs, flags);
        prop_assert!(ds.validate().is_ok(), "{:?}", ds.validate());
        prop_assert_eq!(ds.lowest_format_version(), ds.meta.format_version);
        let s = Scratch::new();
        write_dataset(&ds, &s.0).map_err(|e| TestCaseError::fail(e.to_string()))?;
        if std::env::var_os("DGCC_SHOW_ROUNDTRIP").is_some() {
            eprintln!("{}", std::fs::read_to_string(s.0.join("dataset.toml")).unwrap_or_default());
            eprintln!("{}", std::fs::read_to_string(s.0.join("site.csv")).unwrap_or_default());
        }
        let back = read_dataset(&s.0).map_err(|e| TestCaseError::fail(e.to_string()))?;
        prop_assert_eq!(&back, &ds);
        prop_assert!(same_bits(&back, &ds));
        // Writing what was read gives the same bytes.
        let s2 = Scratch::new();
        write_dataset(&back, &s2.0).map_err(|e| TestCaseError::fail(e.to_string()))?;
        for file in ["dataset.toml", "site.csv", "ub.csv", "uu.csv", "truth.csv", "alt.csv"] {
            let a = std::fs::read(s.0.join(file)).ok();
            let b = std::fs::read(s2.0.join(file)).ok();
            prop_assert_eq!(a, b, "{}", file);
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(300))]

    /// Mangled input never panics, and whatever loads validates.
    #[test]
    fn mangled_files_never_panic(
        file in 0usize..6,
        edits in prop::collection::vec((any::<prop::sample::Index>(), 0usize..16), 1..6),
    ) {
        const CHARS: [&str; 16] = [",", ".", "-", "0", "1", "9", "\n", "#", "e", "inf", " ", "", "=", "[", "\"", "7e9"];
        let (name, base) = FILES[file];
        let mut text = base.to_owned();
        for (at, c) in edits {
            let chars: Vec<char> = text.chars().collect();
            let i = at.index(chars.len().max(1)).min(chars.len());
            let mut s: String = chars[..i].iter().collect();
            s.push_str(CHARS[c]);
            s.extend(chars.get(i + 1..).unwrap_or(&[]));
            text = s;
        }
        if let Ok(ds) = read_with(name, Some(&text)) {
            prop_assert!(ds.validate().is_ok(), "{:?}", ds.validate());
        }
    }
}

/// `replay` in `dataset.toml`: absent, it means "has a `first-200s`
/// period"; stated, it wins over the periods; the writer writes it only when
/// it differs from that default, so files without it write back unchanged.
#[test]
fn replay_is_stated_or_follows_the_first_200s_period() {
    let base = read_with("dataset.toml", Some(TOML)).expect("base");
    assert!(!base.meta.replay);
    let first_200s = TOML.replace("name = \"all\"", "name = \"first-200s\"");
    let legacy = read_with("dataset.toml", Some(&first_200s)).expect("legacy");
    assert!(legacy.meta.replay);
    let with_key = |value: &str, toml: &str| {
        toml.replacen("uavs = 2\n", &format!("uavs = 2\nreplay = {value}\n"), 1)
    };
    let stated = read_with("dataset.toml", Some(&with_key("true", TOML))).expect("true");
    assert!(stated.meta.replay);
    let denied = read_with("dataset.toml", Some(&with_key("false", &first_200s))).expect("false");
    assert!(!denied.meta.replay);
    for (ds, key) in [
        (&base, None),
        (&legacy, None),
        (&stated, Some("replay = true\n")),
        (&denied, Some("replay = false\n")),
    ] {
        let s = Scratch::new();
        write_dataset(ds, &s.0).expect("write");
        let written = std::fs::read_to_string(s.0.join("dataset.toml")).expect("toml");
        assert_eq!(written.contains("replay"), key.is_some(), "{written}");
        if let Some(k) = key {
            assert!(written.contains(k), "{written}");
        }
        assert_eq!(&read_dataset(&s.0).expect("read back"), ds);
    }
    assert!(read_with("dataset.toml", Some(&with_key("\"yes\"", TOML))).is_err());
}

// ---------------------------------------------------------------- time tags and alt.csv

/// The base `dataset.toml` at format version 3.
fn toml_v3() -> String {
    TOML.replace("format_version = 1", "format_version = 3")
}

/// Reads the base dataset with `dataset.toml` replaced by `toml` and the
/// files `extra` added or replaced.
fn read_extra(toml: &str, extra: &[(&str, &str)]) -> Result<Dataset, DatasetError> {
    let s = Scratch::new();
    write_base(&s.0, "dataset.toml", Some(toml));
    for (name, text) in extra {
        std::fs::write(s.0.join(name), text).expect("write");
    }
    read_dataset(&s.0)
}

fn err_extra(toml: &str, extra: &[(&str, &str)]) -> DatasetError {
    match read_extra(toml, extra) {
        Ok(_) => panic!("should be rejected: {extra:?}"),
        Err(e) => e,
    }
}

// Line 1 header; 2-4 epoch 0 (out of order, one row without a tag); 5-6 epoch 1.
// Line 5 is exactly one epoch period (0.1 s at 10 Hz) after its t_s.
const UB_TAGGED: &str = "epoch,t_s,uav,station,range_m,t_meas_s
0,0,1,1,6000.25,0.013
0,0,0,2,7000,
0,0,0,0,4500.5,-0.05
1,0.1,0,0,4501,0.2
1,0.1,1,0,4502,0.1
";

const UU_TAGGED: &str = "epoch,t_s,uav,peer,range_m,t_meas_s
0,0,1,0,3000,0.02
0,0,0,1,3000.5,-0.02
1,0.1,0,1,3001,0.1
";

#[test]
fn time_tags_read_and_round_trip() {
    let ds = read_extra(&toml_v3(), &[("ub.csv", UB_TAGGED)]).expect("tagged ub");
    let tags: Vec<_> = ds
        .ub
        .iter()
        .map(|r| ((r.epoch, r.uav, r.station), r.t_meas_s))
        .collect();
    assert_eq!(
        tags,
        [
            ((0, 0, 0), Some(-0.05)),
            ((0, 0, 2), None),
            ((0, 1, 1), Some(0.013)),
            ((1, 0, 0), Some(0.2)),
            ((1, 1, 0), Some(0.1)),
        ]
    );
    assert_eq!(ds.ub[0].t_meas(), -0.05);
    assert_eq!(ds.ub[1].t_meas(), 0.0, "no tag: taken at t_s");
    assert!(ds.uu.iter().all(|r| r.t_meas_s.is_none()));
    assert_eq!(ds.lowest_format_version(), 3);
    ds.validate().expect("read datasets validate");

    let s = Scratch::new();
    write_dataset(&ds, &s.0).expect("write");
    let ub = std::fs::read_to_string(s.0.join("ub.csv")).expect("ub");
    assert_eq!(
        ub,
        "epoch,t_s,uav,station,range_m,t_meas_s\n0,0,0,0,4500.5,-0.05\n0,0,0,2,7000,\n0,0,1,1,6000.25,0.013\n1,0.1,0,0,4501,0.2\n1,0.1,1,0,4502,0.1\n"
    );
    // uu.csv has no tag, so no column.
    let uu = std::fs::read_to_string(s.0.join("uu.csv")).expect("uu");
    assert!(uu.starts_with("epoch,t_s,uav,peer,range_m\n"), "{uu}");
    let toml_text = std::fs::read_to_string(s.0.join("dataset.toml")).expect("toml");
    assert!(toml_text.starts_with("format_version = 3\n"), "{toml_text}");
    assert_eq!(read_dataset(&s.0).expect("read back"), ds);

    // Matched by name like every column; U-U rows carry tags the same way.
    let permuted = "t_meas_s,range_m,station,uav,t_s,epoch\n0.013,6000.25,1,1,0,0\n,7000,2,0,0,0\n-0.05,4500.5,0,0,0,0\n0.2,4501,0,0,0.1,1\n0.1,4502,0,1,0.1,1\n";
    let both = read_extra(&toml_v3(), &[("ub.csv", permuted), ("uu.csv", UU_TAGGED)])
        .expect("permuted, tagged uu");
    assert_eq!(both.ub, ds.ub);
    let uu_tags: Vec<_> = both.uu.iter().map(|r| r.t_meas_s).collect();
    assert_eq!(uu_tags, [Some(-0.02), Some(0.02), Some(0.1)]);

    // A version-3 file with an empty column has no tag, and is written
    // without the column (the version stays what the dataset states).
    let empty = "epoch,t_s,uav,station,range_m,t_meas_s\n0,0,0,0,4500.5,\n1,0.1,0,0,4501,\n";
    let ds = read_extra(&toml_v3(), &[("ub.csv", empty)]).expect("empty column");
    assert!(ds.ub.iter().all(|r| r.t_meas_s.is_none()));
    assert_eq!(ds.lowest_format_version(), 1);
    let s = Scratch::new();
    write_dataset(&ds, &s.0).expect("write");
    let ub = std::fs::read_to_string(s.0.join("ub.csv")).expect("ub");
    assert_eq!(
        ub,
        "epoch,t_s,uav,station,range_m\n0,0,0,0,4500.5\n1,0.1,0,0,4501\n"
    );
    assert_eq!(read_dataset(&s.0).expect("read back"), ds);
}

#[test]
fn time_tags_need_format_version_3() {
    // The header decides: a version-1 or -2 file with the column is refused
    // at the column, even when every field is empty.
    let e = err_extra(TOML, &[("ub.csv", UB_TAGGED)]);
    assert!(matches!(e, DatasetError::Invalid { .. }), "{e}");
    assert_at(&e, "ub.csv", Some(1), Some(6), Some("t_meas_s"));
    assert!(
        e.to_string()
            .contains("t_meas_s needs format_version = 3, found format_version = 1"),
        "{e}"
    );
    let v2 = TOML.replace("format_version = 1", "format_version = 2");
    let e = err_extra(&v2, &[("uu.csv", UU_TAGGED)]);
    assert_at(&e, "uu.csv", Some(1), Some(6), Some("t_meas_s"));
    let e = err_extra(
        TOML,
        &[(
            "ub.csv",
            "t_meas_s,epoch,t_s,uav,station,range_m\n,0,0,0,0,4500.5\n",
        )],
    );
    assert_at(&e, "ub.csv", Some(1), Some(1), Some("t_meas_s"));

    // In memory: the first row with a tag, in the column the writer writes.
    let base = read_with("", None).expect("base");
    let mut ds = base.clone();
    ds.ub[3].t_meas_s = Some(0.1);
    let e = ds.validate().expect_err("tag in version 1");
    assert!(matches!(e, DatasetError::Invalid { .. }), "{e}");
    assert_at(&e, "ub.csv", Some(5), Some(6), Some("t_meas_s"));
    assert_eq!(ds.lowest_format_version(), 3);
    ds.meta.format_version = 3;
    ds.validate().expect("tag in version 3");
    let mut ds = base;
    ds.meta.format_version = 2;
    ds.uu[2].t_meas_s = Some(0.1);
    assert_at(
        &ds.validate().expect_err("uu tag in version 2"),
        "uu.csv",
        Some(4),
        Some(6),
        Some("t_meas_s"),
    );
}

#[test]
fn bad_time_tags_are_located() {
    let v3 = toml_v3();
    let ub =
        |line: usize, new: &str| err_extra(&v3, &[("ub.csv", &replace_line(UB_TAGGED, line, new))]);
    for bad in ["inf", "nan", "abc", "0.1s"] {
        let e = ub(3, &format!("0,0,0,2,7000,{bad}"));
        assert!(matches!(e, DatasetError::Value { .. }), "{e}");
        assert_at(&e, "ub.csv", Some(3), Some(6), Some("t_meas_s"));
    }
    // More than one epoch period (0.1 s, plus 1e-6 s for rounding) away,
    // on either side.
    let e = ub(3, "0,0,0,2,7000,0.1000011");
    assert!(matches!(e, DatasetError::Time { .. }), "{e}");
    assert_at(&e, "ub.csv", Some(3), Some(6), Some("t_meas_s"));
    assert!(e.to_string().contains("expected t_meas_s within"), "{e}");
    let e = ub(6, "1,0.1,1,0,4502,-0.0000011");
    assert!(matches!(e, DatasetError::Time { .. }), "{e}");
    assert_at(&e, "ub.csv", Some(6), Some(6), Some("t_meas_s"));
    // Within the rounding allowance: accepted.
    read_extra(
        &v3,
        &[(
            "ub.csv",
            &replace_line(UB_TAGGED, 3, "0,0,0,2,7000,0.1000009"),
        )],
    )
    .expect("within 1 period + 1e-6 s");
    // The limit follows the rate: at 1 Hz, half a second is fine.
    let slow = v3.replace("rate_hz = 10.0", "rate_hz = 1.0");
    read_extra(
        &slow,
        &[("ub.csv", &replace_line(UB_TAGGED, 3, "0,0,0,2,7000,0.5"))],
    )
    .expect("0.5 s at 1 Hz");
    // A row of a tagged file with the field missing, a column given twice.
    let e = ub(3, "0,0,0,2,7000");
    assert!(
        matches!(
            e,
            DatasetError::FieldCount {
                expected: 6,
                found: 5,
                ..
            }
        ),
        "{e}"
    );
    assert_at(&e, "ub.csv", Some(3), Some(6), Some("t_meas_s"));
    let e = ub(1, "epoch,t_s,uav,station,range_m,t_meas_s,t_meas_s");
    assert!(e.to_string().contains("given twice"), "{e}");
    assert_at(&e, "ub.csv", Some(1), Some(7), Some("t_meas_s"));
    // U-U rows follow the same rules.
    let e = err_extra(
        &v3,
        &[("uu.csv", &replace_line(UU_TAGGED, 2, "0,0,1,0,3000,0.5"))],
    );
    assert!(matches!(e, DatasetError::Time { .. }), "{e}");
    assert_at(&e, "uu.csv", Some(2), Some(6), Some("t_meas_s"));

    // In memory.
    let base = read_extra(&v3, &[("ub.csv", UB_TAGGED)]).expect("tagged");
    let mut ds = base.clone();
    ds.ub[2].t_meas_s = Some(f64::NAN);
    let e = ds.validate().expect_err("nan");
    assert!(matches!(e, DatasetError::Value { .. }), "{e}");
    assert_at(&e, "ub.csv", Some(4), Some(6), Some("t_meas_s"));
    let mut ds = base;
    ds.uu[1].t_meas_s = Some(ds.uu[1].t_s + 1.0);
    let e = ds.validate().expect_err("too far");
    assert!(matches!(e, DatasetError::Time { .. }), "{e}");
    assert_at(&e, "uu.csv", Some(3), Some(6), Some("t_meas_s"));
}

// Line 1 header, 2-3 epoch 0 (out of order), 4 epoch 1, 5 epoch 2 (no range
// rows then: like uu.csv, alt.csv may hold epochs of its own).
const ALT: &str = "epoch,t_s,uav,u_m,std_m
0,0,1,4499,1.5
0,0,0,4401.25,1
1,0.1,1,4501.5,1
2,0.2,0,4400.75,2
";

#[test]
fn alt_rows_read_and_round_trip() {
    // Any format version: the base is version 1.
    let ds = read_extra(TOML, &[("alt.csv", ALT)]).expect("alt.csv");
    let alt = ds.alt.as_ref().expect("alt rows");
    let rows: Vec<_> = alt
        .iter()
        .map(|r| (r.epoch, r.t_s, r.uav, r.u_m, r.std_m))
        .collect();
    assert_eq!(
        rows,
        [
            (0, 0.0, 0, 4401.25, 1.0),
            (0, 0.0, 1, 4499.0, 1.5),
            (1, 0.1, 1, 4501.5, 1.0),
            (2, 0.2, 0, 4400.75, 2.0),
        ]
    );
    assert_eq!(ds.lowest_format_version(), 1);
    ds.validate().expect("read datasets validate");
    let s = Scratch::new();
    write_dataset(&ds, &s.0).expect("write");
    let text = std::fs::read_to_string(s.0.join("alt.csv")).expect("alt");
    assert_eq!(
        text,
        "epoch,t_s,uav,u_m,std_m\n0,0,0,4401.25,1\n0,0,1,4499,1.5\n1,0.1,1,4501.5,1\n2,0.2,0,4400.75,2\n"
    );
    assert_eq!(read_dataset(&s.0).expect("read back"), ds);
    // Without the file: None; a header-only file: no rows.
    assert_eq!(read_with("", None).expect("base").alt, None);
    let empty = read_extra(TOML, &[("alt.csv", "epoch,t_s,uav,u_m,std_m\n")]).expect("empty");
    assert_eq!(empty.alt, Some(vec![]));
    // Columns by name.
    let permuted = "std_m,u_m,uav,t_s,epoch\n1.5,4499,1,0,0\n1,4401.25,0,0,0\n1,4501.5,1,0.1,1\n2,4400.75,0,0.2,2\n";
    assert_eq!(
        read_extra(TOML, &[("alt.csv", permuted)])
            .expect("permuted")
            .alt,
        ds.alt
    );
    // Writing a dataset without height rows removes a stale alt.csv; an
    // empty list writes the header only.
    let mut none = ds.clone();
    none.alt = None;
    write_dataset(&none, &s.0).expect("write");
    assert!(!s.0.join("alt.csv").exists());
    let mut no_rows = ds;
    no_rows.alt = Some(vec![]);
    write_dataset(&no_rows, &s.0).expect("write");
    assert_eq!(read_dataset(&s.0).expect("read back"), no_rows);
}

#[test]
fn bad_alt_rows_are_located() {
    let alt =
        |line: usize, new: &str| err_extra(TOML, &[("alt.csv", &replace_line(ALT, line, new))]);
    for bad in ["0", "-1", "inf", "x"] {
        let e = alt(3, &format!("0,0,0,4401.25,{bad}"));
        assert!(matches!(e, DatasetError::Value { .. }), "{e}");
        assert_at(&e, "alt.csv", Some(3), Some(5), Some("std_m"));
    }
    for bad in ["nan", "-inf", ""] {
        let e = alt(3, &format!("0,0,0,{bad},1"));
        assert!(matches!(e, DatasetError::Value { .. }), "{e}");
        assert_at(&e, "alt.csv", Some(3), Some(4), Some("u_m"));
    }
    let e = alt(3, "0,0,2,4401.25,1");
    assert!(
        matches!(e, DatasetError::UnknownUav { id: 2, uavs: 2, .. }),
        "{e}"
    );
    assert_at(&e, "alt.csv", Some(3), Some(3), Some("uav"));
    // At most one row per (epoch, uav).
    let e = alt(3, "0,0,1,4401.25,1");
    assert!(
        matches!(e, DatasetError::Duplicate { first_line: 2, .. }),
        "{e}"
    );
    assert_at(&e, "alt.csv", Some(3), Some(3), Some("uav"));
    // Epochs ascend within the file.
    let e = alt(5, "0,0,0,4400.75,2");
    assert!(
        matches!(
            e,
            DatasetError::EpochBackwards {
                previous: 1,
                found: 0,
                ..
            }
        ),
        "{e}"
    );
    assert_at(&e, "alt.csv", Some(5), Some(1), Some("epoch"));
    // The time rule across files: ub.csv gives epoch 1 t_s 0.1.
    let e = alt(4, "1,0.2,1,4501.5,1");
    assert!(matches!(e, DatasetError::Time { .. }), "{e}");
    assert_at(&e, "alt.csv", Some(4), Some(2), Some("t_s"));
    read_extra(
        TOML,
        &[("alt.csv", &replace_line(ALT, 4, "1,0.1000005,1,4501.5,1"))],
    )
    .expect("within 1e-6 s of ub.csv's t_s");
    let e = alt(5, "2,0.1,0,4400.75,2");
    assert!(matches!(e, DatasetError::Time { .. }), "{e}");
    // Header rules.
    let e = alt(1, "epoch,t_s,uav,u_m");
    assert!(matches!(e, DatasetError::Header { .. }), "{e}");
    assert_at(&e, "alt.csv", Some(1), Some(5), Some("std_m"));
    let e = alt(1, "epoch,t_s,uav,u_m,std_m,sensor");
    assert_at(&e, "alt.csv", Some(1), Some(6), Some("sensor"));
    let e = alt(2, "0,0,1,4499");
    assert!(matches!(e, DatasetError::FieldCount { .. }), "{e}");

    // In memory.
    let base = read_extra(TOML, &[("alt.csv", ALT)]).expect("alt");
    let mut ds = base.clone();
    ds.alt.as_mut().expect("alt").swap(0, 1);
    let e = ds.validate().expect_err("unsorted");
    assert!(matches!(e, DatasetError::Invalid { .. }), "{e}");
    assert_at(&e, "alt.csv", Some(3), None, None);
    let mut ds = base.clone();
    ds.alt.as_mut().expect("alt")[1].std_m = f64::NAN;
    assert_at(
        &ds.validate().expect_err("nan std"),
        "alt.csv",
        Some(3),
        Some(5),
        Some("std_m"),
    );
    let mut ds = base.clone();
    ds.alt.as_mut().expect("alt")[3].u_m = f64::INFINITY;
    assert_at(
        &ds.validate().expect_err("inf u"),
        "alt.csv",
        Some(5),
        Some(4),
        Some("u_m"),
    );
    let mut ds = base;
    ds.alt.as_mut().expect("alt")[3].uav = 7;
    assert!(matches!(
        ds.validate(),
        Err(DatasetError::UnknownUav { id: 7, .. })
    ));
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]

    /// Mangled time-tagged ranges and height rows never panic, and whatever
    /// loads validates.
    #[test]
    fn mangled_tags_and_heights_never_panic(
        file in 0usize..3,
        edits in prop::collection::vec((any::<prop::sample::Index>(), 0usize..16), 1..6),
    ) {
        const CHARS: [&str; 16] = [",", ".", "-", "0", "1", "9", "\n", "#", "e", "inf", " ", "", "=", "[", "\"", "7e9"];
        let (name, base) = [("ub.csv", UB_TAGGED), ("uu.csv", UU_TAGGED), ("alt.csv", ALT)][file];
        let mut text = base.to_owned();
        for (at, c) in edits {
            let chars: Vec<char> = text.chars().collect();
            let i = at.index(chars.len().max(1)).min(chars.len());
            let mut s: String = chars[..i].iter().collect();
            s.push_str(CHARS[c]);
            s.extend(chars.get(i + 1..).unwrap_or(&[]));
            text = s;
        }
        if let Ok(ds) = read_extra(&toml_v3(), &[(name, &text)]) {
            prop_assert!(ds.validate().is_ok(), "{:?}", ds.validate());
        }
    }
}
