#!/usr/bin/env python3
"""Aggregates pcprof PC lines (stdin or a file) by function, using
arm-none-eabi-addr2line with inlined frames.

    pcprof.py ELF PROFILE [--depth N] [--top K]

Prints, per innermost function, per outermost (non-inlined) function, and
per source line, the instructions executed and their share.
"""
import collections, subprocess, sys, re

def main():
    elf, prof = sys.argv[1], sys.argv[2]
    top = int(sys.argv[sys.argv.index('--top') + 1]) if '--top' in sys.argv else 25
    counts = {}
    for line in open(prof):
        if line.startswith('PC '):
            _, a, n = line.split()
            counts[int(a, 16)] = int(n)
    total = sum(counts.values())
    addrs = sorted(counts)
    p = subprocess.run(['arm-none-eabi-addr2line', '-f', '-i', '-C', '-a', '-e', elf],
                       input='\n'.join(hex(a) for a in addrs), capture_output=True, text=True)
    frames = collections.defaultdict(list)
    cur = None
    lines = p.stdout.splitlines()
    i = 0
    while i < len(lines):
        l = lines[i]
        if re.match(r'^0x[0-9a-f]+$', l):
            cur = int(l, 16); i += 1; continue
        fn, loc = l, lines[i + 1] if i + 1 < len(lines) else '?'
        frames[cur].append((fn, loc))
        i += 2
    inner = collections.Counter(); outer = collections.Counter(); src = collections.Counter()
    chain = collections.Counter()
    def short(fn):
        fn = re.sub(r'<[^<>]*>', '', fn); fn = re.sub(r'<[^<>]*>', '', fn)
        return fn
    for a, n in counts.items():
        fr = frames.get(a, [('?', '?')])
        inner[short(fr[0][0])] += n
        outer[short(fr[-1][0])] += n
        loc = fr[0][1]
        loc = re.sub(r'.*/(dgcc-core|dgcc-fw|nalgebra-[^/]*|postcard-[^/]*|crc-[^/]*|core|libm-[^/]*|serde[^/]*)/', r'\1/', loc)
        src[loc.split(' ')[0]] += n
        # first dgcc frame from the inside
        dg = next((short(f) for f, _ in fr if 'dgcc_core' in f), short(fr[-1][0]))
        chain[dg] += n
    print(f'total {total}')
    for title, c in (('innermost function', inner), ('innermost dgcc_core function', chain),
                     ('outermost function', outer), ('source line', src)):
        print(f'--- by {title}')
        for k, n in c.most_common(top):
            print(f'{n:12d} {100.0 * n / total:5.1f}%  {k}')

main()
