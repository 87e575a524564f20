#!/usr/bin/env python3
"""Instructions per function from the icount plugin's profile=FILE histogram.

    profile.py ELF HISTOGRAM [--top N] [--outer]

Each executed address is attributed, through the ELF's debug information
(`arm-none-eabi-addr2line -f -i -C`), to the innermost function it was
compiled from (inlined code counts for the inlined function) or, with
--outer, to the function symbol that holds it. Prints the top N functions
(default 25) with their share of all counted instructions.
"""
import argparse
import bisect
import collections
import re
import subprocess


def short(name):
    # Strip generic arguments and the crate-hash suffix for a readable name.
    name = re.sub(r"::h[0-9a-f]{16}$", "", name)
    depth, out = 0, []
    for ch in name:
        if ch == "<":
            depth += 1
        elif ch == ">":
            depth -= 1
        elif depth == 0:
            out.append(ch)
    return "".join(out)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("elf")
    ap.add_argument("hist")
    ap.add_argument("--top", type=int, default=25)
    ap.add_argument("--outer", action="store_true")
    a = ap.parse_args()
    rows = [line.split() for line in open(a.hist)]
    addrs = [r[0] for r in rows]
    counts = [int(r[1]) for r in rows]
    if a.outer:
        report(outer_names(a.elf, addrs, counts), a.top)
        return
    args = ["arm-none-eabi-addr2line", "-e", a.elf, "-a", "-f", "-C"]
    args.append("-i")
    # With -a every answer starts with the queried address; then pairs of
    # (function, file:line) lines, innermost inlined frame first.
    q = "".join(f"0x{x}\n" for x in addrs)
    out = subprocess.run(args, input=q, capture_output=True, text=True, check=True).stdout
    first = {}
    cur = None
    lines = out.splitlines()
    i = 0
    while i < len(lines):
        if lines[i].startswith("0x") and (i + 1 >= len(lines) or not lines[i].endswith(":")):
            cur = int(lines[i], 16)
            first[cur] = short(lines[i + 1])
            i += 3
            while i < len(lines) and not lines[i].startswith("0x"):
                i += 2
            continue
        i += 1
    per = collections.Counter()
    for x, c in zip(addrs, counts):
        per[first.get(int(x, 16), "??")] += c
    report(per, a.top)


def outer_names(elf, addrs, counts):
    """Per function symbol (`nm`), inlined code included."""
    out = subprocess.run(["arm-none-eabi-nm", "-n", "-C", elf], capture_output=True,
                         text=True, check=True).stdout
    syms = []
    for line in out.splitlines():
        f = line.split(" ", 2)
        if len(f) == 3 and f[1] in "tTwW":
            syms.append((int(f[0], 16) & ~1, short(f[2])))
    starts = [x for x, _ in syms]
    per = collections.Counter()
    for x, c in zip(addrs, counts):
        k = bisect.bisect_right(starts, int(x, 16)) - 1
        per[syms[k][1] if k >= 0 else "??"] += c
    return per


def report(per, top):
    total = sum(per.values())
    print(f"{total} instructions counted")
    for fn, c in per.most_common(top):
        print(f"{c:>12} {100.0 * c / total:6.2f} %  {fn}")


if __name__ == "__main__":
    main()
