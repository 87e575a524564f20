//! The framed swarm with per-sender keys, key rotation and impostors
//! (`dgcc swarm --keys per-sender --rotate-at E --impersonate C:V`).

use std::process::Command;

use dgcc_host::dataset::{Dataset, write_dataset};
use dgcc_host::sim::{Scenario, simulate};
use dgcc_host::swarm::{
    KeyMode, LinkModel, NodeStats, SwarmConfig, SwarmError, SwarmOutput, member_key, run_in_memory,
    run_swarm,
};

const MASTER: [u8; 32] = [0x5C; 32];

fn exp1(epochs: u32) -> Dataset {
    simulate(Scenario::Exp1, 11, 0, epochs).unwrap()
}

fn keyed(keys: KeyMode, rotate_at: Option<u32>, retire_after: u32) -> SwarmConfig {
    SwarmConfig {
        key: Some(MASTER),
        keys,
        rotate_at,
        retire_after,
        ..SwarmConfig::default()
    }
}

/// Every estimate, bit for bit.
fn assert_bit_identical(a: &SwarmOutput, b: &SwarmOutput) {
    assert_eq!(a.estimates.len(), b.estimates.len());
    for (x, y) in a.estimates.iter().zip(&b.estimates) {
        assert_eq!((x.epoch, x.uav), (y.epoch, y.uav));
        for k in 0..3 {
            assert_eq!(x.state.pos[k].to_bits(), y.state.pos[k].to_bits());
            assert_eq!(x.state.vel[k].to_bits(), y.state.vel[k].to_bits());
        }
        assert_eq!(x.pos_std_m.to_bits(), y.pos_std_m.to_bits());
    }
}

/// delivered = accepted + refused on the wire; accepted = fused + refused
/// by fusion (as in tests/swarm.rs).
fn assert_accounting(n: &NodeStats, uavs: u32) {
    assert_eq!(n.link.delivered, n.accepted + n.wire.total(), "{n:?}");
    assert_eq!(
        n.accepted,
        (uavs - 1) * n.epochs - n.not_fused + n.fusion.total(),
        "{n:?}"
    );
}

#[test]
fn member_keys_are_distinct_and_the_swarm_key_is_the_master() {
    let k = |mode, m, id| member_key(&MASTER, mode, m, id);
    assert_eq!(k(KeyMode::Swarm, 0, 0), MASTER);
    assert_eq!(k(KeyMode::Swarm, 2, 0), MASTER);
    assert_eq!(k(KeyMode::Swarm, 0, 1), k(KeyMode::Swarm, 2, 1));
    let mut all = vec![MASTER, k(KeyMode::Swarm, 0, 1)];
    for m in 0..3 {
        for id in 0..2 {
            all.push(k(KeyMode::PerSender, m, id));
        }
    }
    let n = all.len();
    all.sort();
    all.dedup();
    assert_eq!(all.len(), n, "a key repeats");
    // The derivation is SHA-256 of the label, the master, member and id.
    use sha2::{Digest, Sha256};
    let want: [u8; 32] = Sha256::new()
        .chain_update(b"dgcc member key")
        .chain_update(MASTER)
        .chain_update([2u8, 1])
        .finalize()
        .into();
    assert_eq!(k(KeyMode::PerSender, 2, 1), want);
}

#[test]
fn per_sender_keys_and_a_rotation_change_nothing_on_a_perfect_link() {
    let ds = exp1(300);
    let mem = run_in_memory::<f64>(&ds, &SwarmConfig::default()).unwrap();
    for cfg in [
        keyed(KeyMode::PerSender, None, 3),
        keyed(KeyMode::PerSender, Some(100), 3),
        keyed(KeyMode::Swarm, Some(100), 0),
    ] {
        let out = run_swarm::<f64>(&ds, &cfg).unwrap();
        assert_bit_identical(&mem, &out);
        for n in &out.nodes {
            assert_eq!((n.sent, n.accepted, n.not_fused), (300, 600, 0), "{cfg:?}");
            assert_eq!(n.wire.total() + n.fusion.total(), 0, "{cfg:?}");
            assert_accounting(n, 3);
        }
    }
}

/// A rotation on a link with late frames: the key-0 frames that arrive
/// after key 0 is retired are counted as retired keys, and only when the
/// retirement comes sooner than the link's largest delay.
#[test]
fn a_rotation_under_latency_counts_late_frames_of_the_retired_key() {
    let ds = exp1(400);
    let link = LinkModel {
        seed: 8,
        loss: 0.05,
        latency: 0.3,
        max_latency_epochs: 3,
        duplicate: 0.1,
        corrupt: 0.02,
        corrupt_bits: 1,
    };
    let run = |retire_after| {
        let cfg = SwarmConfig {
            link,
            ..keyed(KeyMode::PerSender, Some(200), retire_after)
        };
        run_swarm::<f32>(&ds, &cfg).unwrap()
    };
    let early = run(1);
    let patient = run(3);
    let mut retired = 0;
    for (e, p) in early.nodes.iter().zip(&patient.nodes) {
        for n in [e, p] {
            assert_accounting(n, 3);
            let w = &n.wire;
            assert_eq!(w.unknown_key_id + w.unknown_sender, 0, "{n:?}");
            // Every corrupted copy is caught; no intact frame has a bad tag.
            assert_eq!(
                w.bad_framing + w.bad_crc + w.bad_tag,
                n.link.corrupted,
                "{n:?}"
            );
        }
        // Same link draws: the same frames arrive in both runs.
        assert_eq!(e.link, p.link);
        assert_eq!(p.wire.retired_key, 0, "{p:?}");
        retired += e.wire.retired_key;
        // A frame refused as retired would otherwise have been fresh or a
        // replay: the sum is the same.
        assert_eq!(
            e.wire.retired_key + e.wire.replayed + e.accepted,
            p.wire.replayed + p.accepted,
            "{e:?} {p:?}"
        );
    }
    assert!(retired > 0, "no late key-0 frame met the early retirement");
    print!("{}", dgcc_host::swarm::drops_table(&early.nodes));
}

/// UAV 2 sends its message as UAV 0's, signed with its own key. With one
/// swarm key the forgery passes (and UAV 0's own frame or the forgery,
/// whichever comes second, is a replay); with per-sender keys every
/// forgery is a bad tag and UAV 0's frames all pass.
#[test]
fn an_impostor_passes_with_a_swarm_key_and_not_with_per_sender_keys() {
    let e = 300;
    let ds = exp1(e);
    let impostor = |keys| SwarmConfig {
        impersonate: vec![(2, 0)],
        ..keyed(keys, None, 3)
    };
    let swarm = run_swarm::<f64>(&ds, &impostor(KeyMode::Swarm)).unwrap();
    let per = run_swarm::<f64>(&ds, &impostor(KeyMode::PerSender)).unwrap();
    for out in [&swarm, &per] {
        for n in &out.nodes {
            assert_accounting(n, 3);
            assert_eq!(n.sent, e);
        }
    }
    // Per-sender keys: UAV 1 refuses each forgery, and UAV 0 those that
    // claim to be itself; UAV 2's real identity never speaks.
    for u in [0, 1] {
        let n = &per.nodes[u];
        assert_eq!(n.wire.bad_tag, e, "{n:?}");
        assert_eq!(n.wire.total(), e, "{n:?}");
    }
    assert_eq!(per.nodes[1].accepted, e);
    assert_eq!(
        (per.nodes[2].accepted, per.nodes[2].wire.total()),
        (2 * e, 0)
    );
    // One swarm key: UAV 1 takes one of the two "UAV 0" frames per epoch
    // and refuses the other as a replay; nothing is a bad tag.
    let n = &swarm.nodes[1];
    assert_eq!(
        (n.accepted, n.wire.replayed, n.wire.bad_tag),
        (e, e, 0),
        "{n:?}"
    );
}

#[test]
fn key_options_without_a_key_or_a_bad_impostor_are_refused() {
    let ds = exp1(10);
    let bad = [
        SwarmConfig {
            keys: KeyMode::PerSender,
            ..SwarmConfig::default()
        },
        SwarmConfig {
            rotate_at: Some(3),
            ..SwarmConfig::default()
        },
        SwarmConfig {
            impersonate: vec![(1, 1)],
            ..SwarmConfig::default()
        },
        SwarmConfig {
            impersonate: vec![(0, 3)],
            ..SwarmConfig::default()
        },
    ];
    for cfg in &bad {
        assert!(
            matches!(run_swarm::<f64>(&ds, cfg), Err(SwarmError::Config(_))),
            "{cfg:?}"
        );
    }
    // An impostor without keys is allowed: anyone can forge unsigned frames.
    let open = SwarmConfig {
        impersonate: vec![(1, 0)],
        ..SwarmConfig::default()
    };
    assert!(run_swarm::<f64>(&ds, &open).is_ok());
}

#[test]
fn the_command_prints_the_key_drop_counts() {
    let dir = std::env::temp_dir().join(format!("dgcc-swarm-keys-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    write_dataset(&exp1(60), &dir).unwrap();
    let dgcc = |extra: &[&str]| {
        Command::new(env!("CARGO_BIN_EXE_dgcc"))
            .arg("swarm")
            .arg(&dir)
            .args(extra)
            .output()
            .unwrap()
    };
    let key = "5c".repeat(32);
    let out = dgcc(&[
        "--key",
        &key,
        "--keys",
        "per-sender",
        "--rotate-at",
        "20",
        "--retire-after",
        "2",
        "--impersonate",
        "2:0",
    ]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{text}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        text.contains(
            "signed frames (per-sender keys), key 1 from epoch 20, key 0 retired from epoch 22, uav 2 poses as uav 0"
        ),
        "{text}"
    );
    assert!(
        text.contains("wire: framing crc tag keyid retired dim"),
        "{text}"
    );
    // UAV 1 refuses each of UAV 2's 60 forgeries as a bad tag; no key id
    // is unknown, no frame comes late.
    let row = text
        .lines()
        .find(|l| l.trim_start().starts_with("1 "))
        .unwrap();
    // The wire columns after framing and crc: tag, keyid, retired.
    let wire: Vec<u32> = row
        .split('|')
        .nth(2)
        .unwrap()
        .split_whitespace()
        .skip(2)
        .take(3)
        .map(|v| v.parse().unwrap())
        .collect();
    assert_eq!(wire, [60, 0, 0], "{row}");
    for bad in [&["--impersonate", "2-0"][..], &["--keys", "per-sender"]] {
        let out = dgcc(bad);
        assert!(!out.status.success(), "{bad:?}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}
