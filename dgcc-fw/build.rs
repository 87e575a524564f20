//! Puts the emulated board's memory map where the linker (via cortex-m-rt's
//! `link.x`) finds it as `memory.x` (mps2-an386 for the M4F, mps2-an505 for
//! the M33 build, microbit for the M0 build), and
//! tells the code whether the target has 32-bit Thumb-2 hint instructions
//! (the region markers of `meter.rs`).
use std::{env, fs, path::PathBuf};

fn main() {
    let target = env::var("TARGET").unwrap_or_default();
    // DGCC_FW_BOARD=an385 links any build for mps2-an385 (Cortex-M3, 4 MiB
    // RAM): the M0 (thumbv6m) build needs more RAM than the microbit's 16 KiB.
    println!("cargo:rerun-if-env-changed=DGCC_FW_BOARD");
    let forced = env::var("DGCC_FW_BOARD").ok().filter(|b| !b.is_empty());
    let board = if let Some(b) = forced.as_deref() {
        match b {
            "an385" | "an386" | "an505" | "microbit" => b,
            _ => panic!("DGCC_FW_BOARD must be an385, an386, an505 or microbit"),
        }
    } else if target.starts_with("thumbv8m.main") {
        "an505"
    } else if target.starts_with("thumbv6m") {
        "microbit"
    } else {
        "an386"
    };
    let memory = format!("memory-{board}.x");
    let out = PathBuf::from(env::var_os("OUT_DIR").expect("OUT_DIR"));
    fs::copy(&memory, out.join("memory.x")).expect("copy memory map");
    println!("cargo:rustc-link-search={}", out.display());
    println!("cargo:rerun-if-changed={memory}");
    println!("cargo:rerun-if-changed=build.rs");

    println!("cargo::rustc-check-cfg=cfg(thumb1_only)");
    println!(
        "cargo::rustc-check-cfg=cfg(dgcc_board, values(\"an385\", \"an386\", \"an505\", \"microbit\"))"
    );
    println!("cargo:rustc-cfg=dgcc_board=\"{board}\"");
    if target.starts_with("thumbv6m") || target.starts_with("thumbv8m.base") {
        println!("cargo:rustc-cfg=thumb1_only");
    }
}
