//! Writes the firmware's data slice, deterministically (same bytes on every
//! run and platform; `tests/firmware.rs` checks it):
//!
//! ```sh
//! cargo run -p dgcc-tests --example fw_slice            # -> dgcc-fw/data/slice.bin
//! cargo run -p dgcc-tests --example fw_slice -- OUT.bin
//! ```
//!
//! The format and the scenario are documented in `tests/fw_slice/mod.rs`.

#[path = "../fw_slice/mod.rs"]
mod fw_slice;

fn main() {
    let path = std::env::args_os().nth(1).map_or_else(
        || std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../dgcc-fw/data/slice.bin"),
        std::path::PathBuf::from,
    );
    let bytes = fw_slice::generate();
    std::fs::write(&path, &bytes).unwrap_or_else(|e| panic!("write {}: {e}", path.display()));
    println!("wrote {} ({} bytes)", path.display(), bytes.len());
}
