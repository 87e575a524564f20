#!/usr/bin/env bash
# Asserts that instantiating a Node with sizes that do not fit fails to build,
# with the size message (the assertion fires only when the type is built).
set -euo pipefail
cd "$(dirname "$0")/wrong-size"
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$(pwd)/../../../target/compile-fail}"
if cargo build --quiet 2>build.log; then
    echo "compile-fail: a wrong size built" >&2
    exit 1
fi
if grep -q "needs 1 <= L <= 32, 1 <= B <= 32, N = 6 L" build.log; then
    echo "compile-fail: wrong size rejected at compile time, as it must be"
    rm -f build.log
else
    echo "compile-fail: build failed for another reason:" >&2
    cat build.log >&2
    exit 1
fi
