#!/usr/bin/env bash
# CI for the firmware: install what is missing, build the icount plugin and
# the firmware, fly DGCC-AKF (L = 3) over the embedded slice under QEMU
# (twice: output and counts must be identical), compare the estimates with
# dgcc-core on the host (tests/tests/firmware.rs: bit-identical to host f32,
# within 1 cm of host f64), run the `sweep` build (the other seven
# algorithms, dgcc-robust, DGCC-AKF at L = 2 and 4; hashes checked against the host),
# check the exit codes of the panic/HardFault self-tests, print sizes, and
# run the M33 (an505) and M0 (thumbv6m; on an385, see README) builds.
# Works from a fresh clone on Debian 12 as root (CI=true, no stdin).
#
# Outputs: target/fw-output.txt (stdout of the main run), target/fw-icount.txt
# (its stderr: ICOUNT lines), target/fw-output-sweep.txt, target/fw-icount-sweep.txt.
# Env: DGCC_QEMU_TIMEOUT (default 120 s per QEMU run),
#      DGCC_FW_SWEEP=0 to skip the sweep build,
#      DGCC_FW_HOST_TEST=0 to skip the host agreement test,
#      DGCC_FW_OTHER_TARGETS=0 to skip the M0 and M33 builds.
set -euo pipefail
fw="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
root="$(dirname "$fw")"
export DGCC_QEMU_TIMEOUT="${DGCC_QEMU_TIMEOUT:-120}"
log() { printf '== dgcc-fw: %s\n' "$*"; }
unset DGCC_FW_EPOCHS DGCC_FW_BOARD # profiling / board overrides: never in CI

# --- tools -----------------------------------------------------------------
missing=()
command -v qemu-system-arm >/dev/null || missing+=(qemu-system-arm)
command -v arm-none-eabi-size >/dev/null || missing+=(binutils-arm-none-eabi)
command -v gcc >/dev/null || missing+=(gcc)
command -v timeout >/dev/null || missing+=(coreutils)
if [[ ${#missing[@]} -gt 0 ]]; then
    log "installing ${missing[*]}"
    export DEBIAN_FRONTEND=noninteractive
    sudo=""; [[ $(id -u) -eq 0 ]] || sudo="sudo"
    $sudo apt-get update -qq
    $sudo apt-get install -y -qq --no-install-recommends "${missing[@]}" </dev/null
fi
targets=(thumbv7em-none-eabihf thumbv6m-none-eabi thumbv8m.main-none-eabihf)
if command -v rustup >/dev/null; then
    # rust-toolchain.toml lists them; adding is a no-op when present.
    (cd "$fw" && rustup target add "${targets[@]}" >/dev/null)
fi

# --- icount plugin -----------------------------------------------------------
log "building the icount plugin"
bash "$root/tools/qemu-icount-plugin/build.sh"

cd "$fw"
elf=target/thumbv7em-none-eabihf/release/dgcc-fw
out="$(mktemp -d)"
trap 'rm -rf "$out"' EXIT

# run NAME EXPECTED_CODE [cargo args...]: cargo run (release unless the
# args name a profile), stdout/stderr to $out.
run() {
    local name="$1" want="$2"; shift 2
    local rc=0
    local profile=(--release)
    [[ " $* " == *" --profile "* ]] && profile=()
    cargo run "${profile[@]}" -q "$@" >"$out/$name.out" 2>"$out/$name.err" </dev/null || rc=$?
    if [[ $rc -ne $want ]]; then
        log "FAIL: $name exited $rc, expected $want"
        tail -n 20 "$out/$name.out" "$out/$name.err" >&2
        exit 1
    fi
    if ! grep -qx "DONE $want" "$out/$name.out"; then
        log "FAIL: $name printed no 'DONE $want'"; exit 1
    fi
    log "ok: $name exited $rc"
}

# --- M4F: build, run twice, compare ----------------------------------------
log "building the firmware (release)"
cargo build --release -q </dev/null
run m4-a 0
run m4-b 0
grep -vE '^(EST|EPC|REGION) ' "$out/m4-a.out" || true
cat "$out/m4-a.err"
grep -q '^ICOUNT ' "$out/m4-a.err" || { log "FAIL: no ICOUNT lines from the plugin"; exit 1; }
[[ $(grep -c '^EST ' "$out/m4-a.out") -eq 900 ]] || { log "FAIL: expected 900 EST lines"; exit 1; }
cmp -s "$out/m4-a.out" "$out/m4-b.out" || { log "FAIL: firmware output differs between runs"; diff "$out/m4-a.out" "$out/m4-b.out" | head; exit 1; }
cmp -s "$out/m4-a.err" "$out/m4-b.err" || { log "FAIL: instruction counts differ between runs"; diff "$out/m4-a.err" "$out/m4-b.err"; exit 1; }
diff <(grep -E '^(COST|UAVEPOCH) ' "$out/m4-a.out"; grep '^ICOUNT' "$out/m4-a.err") \
     <(grep -E '^(COST|UAVEPOCH) ' "$out/m4-b.out"; grep '^ICOUNT' "$out/m4-b.err") >/dev/null
log "ok: two runs gave identical output and instruction counts (COST/UAVEPOCH/ICOUNT lines equal)"
cp "$out/m4-a.out" target/fw-output.txt
cp "$out/m4-a.err" target/fw-icount.txt
# The plugin must count the calibration region exactly.
read -r _ cal_id cal_n < <(grep '^CALIB ' "$out/m4-a.out")
grep -q "^ICOUNT $cal_id 1 $cal_n $cal_n $cal_n\$" "$out/m4-a.err" \
    || { log "FAIL: plugin calibration: expected $cal_n instructions in region $cal_id"; exit 1; }
log "ok: plugin counted the $cal_n-instruction calibration region exactly"

log "sizes (opt-level 3 / opt-level s)"
arm-none-eabi-size "$elf"
cargo build --profile release-s -q </dev/null
arm-none-eabi-size target/thumbv7em-none-eabihf/release-s/dgcc-fw

# --- sweep: the other algorithms and swarm sizes ----------------------------
if [[ "${DGCC_FW_SWEEP:-1}" != 0 ]]; then
    log "sweep build (8 algorithms and dgcc-robust at L = 3, DGCC-AKF at L = 2 and 4)"
    run sweep 0 --features sweep
    grep -E '^(UAVEPOCH|CHECK|RUNSTACK) ' "$out/sweep.out"
    [[ "$(grep '^EST ' "$out/sweep.out" | md5sum)" == "$(grep '^EST ' "$out/m4-a.out" | md5sum)" ]] \
        || { log "FAIL: the sweep's DGCC-AKF estimates differ from the main run's"; exit 1; }
    cp "$out/sweep.out" target/fw-output-sweep.txt
    cp "$out/sweep.err" target/fw-icount-sweep.txt
    arm-none-eabi-size target/thumbv7em-none-eabihf/release/dgcc-fw
fi

# --- agreement with dgcc-core on the host ------------------------------------
if [[ "${DGCC_FW_HOST_TEST:-1}" != 0 ]]; then
    log "host agreement test (tests/tests/firmware.rs)"
    (cd "$root" && DGCC_FW_OUTPUT="$fw/target/fw-output.txt" \
        cargo test -q -p dgcc-tests --test firmware -- --nocapture </dev/null)
    if [[ -f target/fw-output-sweep.txt && "${DGCC_FW_SWEEP:-1}" != 0 ]]; then
        (cd "$root" && DGCC_FW_OUTPUT="$fw/target/fw-output-sweep.txt" \
            cargo test -q -p dgcc-tests --test firmware -- --nocapture target_agrees </dev/null)
    fi
    log "ok: target estimates bit-identical to host f32, within 1 cm of host f64"
fi

# --- failure paths must exit non-zero ---------------------------------------
run panic 101 --profile selftest --features selftest-panic
grep -q '^PANIC ' "$out/panic.out" || { log "FAIL: no PANIC line"; exit 1; }
run hardfault 3 --profile selftest --features selftest-fault
grep -q '^FAULT ' "$out/hardfault.out" || { log "FAIL: no FAULT line"; exit 1; }

# --- other cores: M33 on mps2-an505, M0 (thumbv6m) -------------------------
# The M0 build does not fit the microbit's 16 KiB of RAM (three L = 3 nodes,
# messages and frames are ~22 KB, an epoch needs ~18 KB of stack more): it
# is linked for the microbit only to report its size, and run on mps2-an385
# (a Cortex-M3 with 4 MiB of RAM executing the same Thumb-1 code, so the
# instruction counts are the M0's; no hint markers on thumbv6m: COST and
# ICOUNT_TOTAL only).
if [[ "${DGCC_FW_OTHER_TARGETS:-1}" != 0 ]]; then
    ref="$(grep '^EST ' "$out/m4-a.out" | md5sum)"
    t=thumbv8m.main-none-eabihf
    run "$t" 0 --target "$t"
    [[ "$(grep '^EST ' "$out/$t.out" | md5sum)" == "$ref" ]] \
        || { log "FAIL: $t estimates differ from the M4F's"; exit 1; }
    grep -E '^(UAVEPOCH|COST|STACK|RUNSTACK|STATIC) ' "$out/$t.out"
    grep '^ICOUNT' "$out/$t.err" || true
    arm-none-eabi-size "target/$t/release/dgcc-fw"
    t=thumbv6m-none-eabi
    log "$t: size as linked for the microbit (not run: RAM does not fit)"
    # A size report: an image beyond the microbit's 256 KiB of flash is
    # reported with the linker's overflow, any other build error fails.
    if DGCC_FW_BOARD=microbit cargo build --release -q --target "$t" </dev/null 2>"$out/$t-microbit.err"; then
        arm-none-eabi-size "target/$t/release/dgcc-fw"
    else
        over="$(grep -o "region 'FLASH': overflowed by [0-9]* bytes" "$out/$t-microbit.err" | head -n 1)"
        [[ -n "$over" ]] || { cat "$out/$t-microbit.err" >&2; log "FAIL: $t microbit build"; exit 1; }
        log "$t: does not fit the microbit's 256 KiB of flash either ($over)"
    fi
    log "$t: run on mps2-an385 (Cortex-M3, same Thumb-1 code)"
    DGCC_FW_BOARD=an385 cargo build --release -q --target "$t" </dev/null
    rc=0
    DGCC_ICOUNT=off ./qemu-run.sh --machine mps2-an385 --cpu cortex-m3 "target/$t/release/dgcc-fw" \
        >"$out/$t.out" 2>"$out/$t.err" </dev/null || rc=$?
    [[ $rc -eq 0 ]] && grep -qx 'DONE 0' "$out/$t.out" \
        || { log "FAIL: $t on an385 exited $rc"; tail -n 20 "$out/$t.out" "$out/$t.err" >&2; exit 1; }
    [[ "$(grep '^EST ' "$out/$t.out" | md5sum)" == "$ref" ]] \
        || { log "FAIL: $t estimates differ from the M4F's"; exit 1; }
    grep -E '^(UAVEPOCH|COST|STACK|RUNSTACK|STATIC) ' "$out/$t.out"
    arm-none-eabi-size "target/$t/release/dgcc-fw"
    log "ok: M33 and M0 estimates are bit-identical to the M4F's"
fi
log "all checks passed"
