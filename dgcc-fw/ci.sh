#!/usr/bin/env bash
# CI for the firmware: install what is missing, build the icount plugin and
# the firmware, run it under QEMU (twice: counts must be identical), check the
# exit codes (also of the panic/HardFault self-tests), and print sizes.
# Works from a fresh clone on Debian 12 as root (CI=true, no stdin).
#
# Env: DGCC_QEMU_TIMEOUT (default 120 s per QEMU run),
#      DGCC_FW_OTHER_TARGETS=0 to skip the M0 (microbit) and M33 (an505) runs.
set -euo pipefail
fw="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
root="$(dirname "$fw")"
export DGCC_QEMU_TIMEOUT="${DGCC_QEMU_TIMEOUT:-120}"
log() { printf '== dgcc-fw: %s\n' "$*"; }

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

# run NAME EXPECTED_CODE [cargo args...]: cargo run, stdout/stderr to $out.
run() {
    local name="$1" want="$2"; shift 2
    local rc=0
    cargo run --release -q "$@" >"$out/$name.out" 2>"$out/$name.err" </dev/null || rc=$?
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
cat "$out/m4-a.out" | grep -v '^EST ' || true
cat "$out/m4-a.err"
grep -q '^ICOUNT ' "$out/m4-a.err" || { log "FAIL: no ICOUNT lines from the plugin"; exit 1; }
[[ $(grep -c '^EST ' "$out/m4-a.out") -gt 0 ]] || { log "FAIL: no EST lines"; exit 1; }
cmp -s "$out/m4-a.out" "$out/m4-b.out" || { log "FAIL: firmware output differs between runs"; diff "$out/m4-a.out" "$out/m4-b.out" | head; exit 1; }
cmp -s "$out/m4-a.err" "$out/m4-b.err" || { log "FAIL: instruction counts differ between runs"; diff "$out/m4-a.err" "$out/m4-b.err"; exit 1; }
log "ok: two runs gave identical output and instruction counts"
# The plugin must count the calibration region exactly.
read -r _ cal_id cal_n < <(grep '^CALIB ' "$out/m4-a.out")
grep -q "^ICOUNT $cal_id 1 $cal_n $cal_n $cal_n\$" "$out/m4-a.err" \
    || { log "FAIL: plugin calibration: expected $cal_n instructions in region $cal_id"; exit 1; }
log "ok: plugin counted the $cal_n-instruction calibration region exactly"

log "sizes (opt-level 3 / opt-level s)"
arm-none-eabi-size "$elf"
cargo build --profile release-s -q </dev/null
arm-none-eabi-size target/thumbv7em-none-eabihf/release-s/dgcc-fw

# --- failure paths must exit non-zero ---------------------------------------
run panic 101 --features selftest-panic
grep -q '^PANIC ' "$out/panic.out" || { log "FAIL: no PANIC line"; exit 1; }
run hardfault 3 --features selftest-fault
grep -q '^FAULT ' "$out/hardfault.out" || { log "FAIL: no FAULT line"; exit 1; }

# --- other cores: M0 on microbit, M33 on mps2-an505 --------------------------
if [[ "${DGCC_FW_OTHER_TARGETS:-1}" != 0 ]]; then
    ref="$(grep '^EST ' "$out/m4-a.out" | md5sum)"
    for t in thumbv6m-none-eabi thumbv8m.main-none-eabihf; do
        run "$t" 0 --target "$t"
        [[ "$(grep '^EST ' "$out/$t.out" | md5sum)" == "$ref" ]] \
            || { log "FAIL: $t estimates differ from the M4F's"; exit 1; }
        grep -E '^(COST|STACK|STATIC) ' "$out/$t.out"
        arm-none-eabi-size "target/$t/release/dgcc-fw"
    done
    log "ok: M0 and M33 estimates are bit-identical to the M4F's"
fi
log "all checks passed"
