//! The committed fixtures are exactly what the generator makes.

use std::path::PathBuf;

use dgcc_host::dataset::read_dataset;
use dgcc_host::fixtures::{
    FIXTURES, FixturesArgs, SLICE_EPOCHS, check_fixtures, replay_fixture, replay_slice_fixture,
    run_cli, write_fixtures,
};
use dgcc_host::sim::replay::{redraw_all, replay_uu_fault};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../fixtures")
}

#[test]
fn committed_fixtures_regenerate_bit_for_bit() {
    let diffs = check_fixtures(&root()).unwrap();
    assert!(
        diffs.is_empty(),
        "regenerate with `dgcc fixtures`: {diffs:#?}"
    );
    run_cli(&FixturesArgs {
        dir: root(),
        check: true,
    })
    .unwrap();
}

#[test]
fn committed_fixtures_read_back_as_generated() {
    let replay = replay_fixture().unwrap();
    assert_eq!(read_dataset(&root().join(FIXTURES[0])).unwrap(), replay);
    let slice = read_dataset(&root().join(FIXTURES[1])).unwrap();
    assert_eq!(slice, replay_slice_fixture(&replay));
    let epochs: std::collections::BTreeSet<u32> = slice.ub.iter().map(|r| r.epoch).collect();
    assert_eq!(epochs.len(), (SLICE_EPOCHS[1] - SLICE_EPOCHS[0]) as usize);
    assert_eq!(*epochs.first().unwrap(), SLICE_EPOCHS[0]);
    let fault = slice
        .meta
        .periods
        .iter()
        .find(|p| p.name.as_str() == "uu-fault")
        .unwrap();
    assert_eq!(
        (fault.uav, fault.epochs.clone()),
        (Some(2), vec![[2500, SLICE_EPOCHS[1]]])
    );
    // The slice declares the replay's U-U fault, whole (the U-B anomaly at
    // [1200, 1300) lies outside it), and its redraw is the slice's own rows.
    assert_eq!(slice.meta.faults, vec![replay_uu_fault()]);
    assert_eq!(redraw_all(&slice, 2026, 0).unwrap(), slice.uu);
}

#[test]
fn a_changed_fixture_is_reported() {
    let dir = std::env::temp_dir().join(format!("dgcc-fixtures-test-{}", std::process::id()));
    write_fixtures(&dir).unwrap();
    assert!(check_fixtures(&dir).unwrap().is_empty());
    let ub = dir.join("replay-slice/ub.csv");
    let mut text = std::fs::read_to_string(&ub).unwrap();
    text.push_str("# a comment the generator does not write\n");
    std::fs::write(&ub, text).unwrap();
    std::fs::remove_file(dir.join("replay/init.csv")).unwrap();
    let diffs = check_fixtures(&dir).unwrap();
    std::fs::remove_dir_all(&dir).unwrap();
    assert_eq!(diffs.len(), 2, "{diffs:?}");
    assert!(diffs.iter().any(|d| d.contains("replay-slice/ub.csv")));
    assert!(diffs.iter().any(|d| d.contains("init.csv")));
}

/// `cargo test -p dgcc-host --test fixtures -- --ignored regenerate` rewrites
/// the committed fixtures (as `dgcc fixtures` does).
#[test]
#[ignore]
fn regenerate() {
    run_cli(&FixturesArgs {
        dir: root(),
        check: false,
    })
    .unwrap();
}
