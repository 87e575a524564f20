#!/usr/bin/env bash
# Builds libicount.so next to this script.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")"
gcc -O2 -Wall -Wextra -shared -fPIC -o libicount.so icount.c
