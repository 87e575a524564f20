//! The dataset reader: the input is split at 0x00 bytes into up to eight
//! files of one dataset directory, in the order of [`FILES`] (a missing or
//! empty piece is a missing file, so that a later piece can be given
//! without an earlier one: `site_geodetic.csv` without `site.csv`,
//! `alt.csv` without `site_geodetic.csv`), written into a scratch
//! directory and read with `read_dataset`. It must never panic; a dataset
//! it accepts must validate, and (ENU sites) write and read back to itself.
#![no_main]

use std::path::PathBuf;
use std::sync::OnceLock;

use dgcc_host::dataset::{read_dataset, write_dataset};
use libfuzzer_sys::fuzz_target;

const FILES: [&str; 8] = [
    "dataset.toml",
    "site.csv",
    "ub.csv",
    "uu.csv",
    "init.csv",
    "truth.csv",
    "site_geodetic.csv",
    "alt.csv",
];

fn scratch() -> &'static (PathBuf, PathBuf) {
    static DIRS: OnceLock<(PathBuf, PathBuf)> = OnceLock::new();
    DIRS.get_or_init(|| {
        let base = if std::path::Path::new("/dev/shm").is_dir() {
            PathBuf::from("/dev/shm")
        } else {
            std::env::temp_dir()
        };
        let root = base.join(format!("dgcc-fuzz-dataset-{}", std::process::id()));
        let (a, b) = (root.join("in"), root.join("out"));
        std::fs::create_dir_all(&a).unwrap();
        std::fs::create_dir_all(&b).unwrap();
        (a, b)
    })
}

fuzz_target!(|data: &[u8]| {
    let (dir, out) = scratch();
    let mut pieces = data.split(|&b| b == 0);
    for name in FILES {
        let path = dir.join(name);
        match pieces.next() {
            Some(p) if !p.is_empty() => std::fs::write(&path, p).unwrap(),
            _ => {
                let _ = std::fs::remove_file(&path);
            }
        }
    }
    if let Ok(ds) = read_dataset(dir) {
        ds.validate()
            .expect("a dataset the reader accepts validates");
        if ds.site.geodetic_origin.is_none() {
            write_dataset(&ds, out).expect("a valid dataset writes");
            let back = read_dataset(out).expect("a written dataset reads back");
            assert_eq!(back, ds, "write-then-read round trip");
        }
    }
});
