#!/usr/bin/env bash
# Cargo runner: boots a firmware ELF under QEMU and returns the firmware's
# exit code (semihosting exit); 124 means the run timed out.
#
#   qemu-run.sh [--machine M] [--cpu C] ELF [extra qemu args]
#
# Defaults: mps2-an386 / cortex-m4 (the emulated Cortex-M4F board).
# -icount shift=0 advances the virtual clock exactly 1 ns per instruction, so
# SysTick on the 25 MHz core clock ticks every 40 instructions, repeatably.
#
# Environment:
#   DGCC_QEMU_TIMEOUT  seconds before the run is killed (default 120)
#   DGCC_ICOUNT        path of the icount TCG plugin; default
#                      ../tools/qemu-icount-plugin/libicount.so when it has
#                      been built; "off" disables it. The plugin's ICOUNT
#                      lines go to stderr, the firmware's lines to stdout.
#   DGCC_ICOUNT_ARGS   extra plugin arguments, e.g. "verbose=on"
set -euo pipefail
machine=mps2-an386
cpu=cortex-m4
while [[ $# -gt 0 ]]; do
    case "$1" in
        --machine) machine="$2"; shift 2 ;;
        --cpu) cpu="$2"; shift 2 ;;
        *) break ;;
    esac
done
if [[ $# -lt 1 ]]; then
    echo "usage: $0 [--machine M] [--cpu C] ELF [qemu args]" >&2
    exit 2
fi
elf="$1"; shift
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
plugin="${DGCC_ICOUNT:-$here/../tools/qemu-icount-plugin/libicount.so}"
plugin_args=()
if [[ "$plugin" != off && -f "$plugin" ]]; then
    opt="$plugin"
    if [[ -n "${DGCC_ICOUNT_ARGS:-}" ]]; then opt="$opt,$DGCC_ICOUNT_ARGS"; fi
    plugin_args=(-plugin "$opt" -d plugin)
fi
exec timeout --kill-after=5 "${DGCC_QEMU_TIMEOUT:-120}" \
    qemu-system-arm -machine "$machine" -cpu "$cpu" \
    -nographic -monitor none -serial none \
    -semihosting-config enable=on,target=native \
    -icount shift=0,align=off,sleep=off \
    "${plugin_args[@]}" \
    -kernel "$elf" "$@"
