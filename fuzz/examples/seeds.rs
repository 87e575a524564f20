//! Writes seed corpora for both targets into `corpus/<target>/`:
//! `cargo run --example seeds` (from `fuzz/`).

use std::fs;
use std::path::Path;

use dgcc_core::Message;
use dgcc_core::wire::{self, Auth, Key};
use nalgebra::{SMatrix, SVector};

fn message<T: dgcc_core::Real>(sender: u8, epoch: u32) -> Message<T, 18> {
    let x = SVector::<T, 18>::from_fn(|i, _| T::lit(1000.0 * i as f64 + 0.25));
    let mut p = SMatrix::<T, 18, 18>::identity() * T::lit(4.0);
    p[(0, 1)] = T::lit(0.5);
    p[(1, 0)] = T::lit(0.5);
    Message::from_posterior(sender, epoch, &x, &p).unwrap()
}

fn main() {
    // `seeds [FUZZ_DIR]`: the fuzz crate's directory (default: this crate's).
    let fuzz_dir = std::env::args().nth(1).map_or_else(
        || Path::new(env!("CARGO_MANIFEST_DIR")).to_path_buf(),
        Into::into,
    );
    let root = fuzz_dir.join("corpus");
    let frames = root.join("frame_decode");
    fs::create_dir_all(&frames).unwrap();
    let key = Key::new(&[0x5A; 32]);
    let mut buf = [0u8; wire::max_frame_len(8, 18, Auth::HmacSha256)];
    let mut n = 0;
    let mut put = |name: String, bytes: Vec<u8>| {
        fs::write(frames.join(name), bytes).unwrap();
        n += 1;
    };
    for (sender, epoch) in [(0u8, 0u32), (1, 300), (2, 70_000)] {
        let m32 = message::<f32>(sender, epoch);
        let m64 = message::<f64>(sender, epoch);
        let l = wire::encode(&m32, &mut buf).unwrap();
        put(
            format!("f32-{sender}-{epoch}"),
            [&[0u8][..], &buf[..l]].concat(),
        );
        let l = wire::encode(&m64, &mut buf).unwrap();
        put(
            format!("f64-{sender}-{epoch}"),
            [&[0u8][..], &buf[..l]].concat(),
        );
        let l = wire::encode_signed(&m32, &key, u64::from(epoch) + 1, &mut buf).unwrap();
        put(
            format!("f32s-{sender}-{epoch}"),
            [&[0u8][..], &buf[..l]].concat(),
        );
        let l = wire::encode_signed(&m64, &key, u64::from(epoch) + 1, &mut buf).unwrap();
        put(
            format!("f64s-{sender}-{epoch}"),
            [&[0u8][..], &buf[..l]].concat(),
        );
    }
    // Content seeds for the CRC / tag fix-up modes: decode our own frames.
    for f in fs::read_dir(&frames).unwrap().collect::<Vec<_>>() {
        let f = f.unwrap();
        if f.file_name().to_string_lossy().starts_with("content") {
            continue;
        }
        let bytes = fs::read(f.path()).unwrap();
        let content = uncobs(&bytes[1..bytes.len() - 1]);
        let signed = f.file_name().to_string_lossy().contains('s');
        let cut = content.len() - 4 - if signed { 16 } else { 0 };
        let mode = if signed { 2u8 } else { 1u8 };
        let name = format!("content-{}", f.file_name().to_string_lossy());
        put(name, [&[mode][..], &content[..cut]].concat());
    }
    // Datasets: the first epochs of the replay slice, files joined by 0x00.
    let ds_dir = root.join("dataset_read");
    fs::create_dir_all(&ds_dir).unwrap();
    let slice = fuzz_dir.join("../fixtures/replay-slice");
    let head = |file: &str, lines: usize| -> Vec<u8> {
        let text = fs::read_to_string(slice.join(file)).unwrap();
        text.lines()
            .take(lines)
            .map(|l| format!("{l}\n"))
            .collect::<String>()
            .into_bytes()
    };
    let files = [
        fs::read(slice.join("dataset.toml")).unwrap(),
        fs::read(slice.join("site.csv")).unwrap(),
        head("ub.csv", 30),
        head("uu.csv", 13),
        fs::read(slice.join("init.csv")).unwrap(),
        head("truth.csv", 7),
    ];
    fs::write(ds_dir.join("slice-head"), files.join(&0u8)).unwrap();
    fs::write(
        ds_dir.join("slice-min"),
        [&files[0][..], &files[1][..], &files[2][..]].join(&0u8),
    )
    .unwrap();
    let geo = "station,lat_deg,lon_deg,h_m,reference\n0,47.0,8.0,500,1\n1,47.1,8.0,510,0\n";
    let mut g = files.clone();
    g[1] = Vec::new();
    let mut v = g.join(&0u8);
    v.push(0);
    v.extend_from_slice(geo.as_bytes());
    fs::write(ds_dir.join("slice-geodetic"), v).unwrap();
    // Version 3: time-tagged U-B rows (10 ms after t_s) and height rows
    // (alt.csv, the 8th piece, after an empty site_geodetic.csv).
    let text = |b: &[u8]| String::from_utf8(b.to_vec()).unwrap();
    let toml = text(&files[0]).replacen("format_version = 2", "format_version = 3", 1);
    let mut ub = String::new();
    for (i, l) in text(&files[2]).lines().enumerate() {
        if i == 0 {
            ub.push_str(&format!("{l},t_meas_s\n"));
        } else {
            let t: f64 = l.split(',').nth(1).unwrap().parse().unwrap();
            ub.push_str(&format!("{l},{}\n", t + 0.01));
        }
    }
    let mut alt = String::from("epoch,t_s,uav,u_m,std_m\n");
    for l in text(&files[5]).lines().skip(1) {
        let f: Vec<&str> = l.split(',').collect();
        alt.push_str(&format!("{},{},{},{},1\n", f[0], f[1], f[2], f[5]));
    }
    let mut aids = files.to_vec();
    aids[0] = toml.into_bytes();
    aids[2] = ub.into_bytes();
    aids.push(Vec::new());
    aids.push(alt.into_bytes());
    fs::write(ds_dir.join("slice-aids"), aids.join(&0u8)).unwrap();
    println!(
        "wrote {n} frame seeds and 4 dataset seeds under {}",
        root.display()
    );
}

fn uncobs(src: &[u8]) -> Vec<u8> {
    let mut out = Vec::new();
    let mut i = 0;
    while i < src.len() {
        let code = src[i] as usize;
        i += 1;
        out.extend_from_slice(&src[i..i + code - 1]);
        i += code - 1;
        if code < 0xFF && i < src.len() {
            out.push(0);
        }
    }
    out
}
