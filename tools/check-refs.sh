#!/usr/bin/env bash
# The repository must be self-contained: no file may point at documents
# outside it, and every relative Markdown link must resolve.
#
#   bash tools/check-refs.sh        exit 0: clean; exit 1: prints the offending lines
#
# 1. No file (tracked, or new and not ignored) refers to the developers'
#    private notes: a parent-directory "shared" tree, its spec or notes
#    folders, or the spec, formats and toolchain notes by their file names.
#    The project's own documents are docs/algorithm.md, docs/formats.md,
#    docs/wire.md and docs/firmware.md.
# 2. Every relative link `[text](target)` or `[label]: target` in a Markdown
#    file resolves to an existing file or directory (fenced code blocks and
#    inline code are skipped; URLs and in-page anchors are not checked).
#
# tests/tests/refs.rs makes the same checks under `cargo test`.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"

# Written so that this file does not match its own patterns.
forbidden='[.][.]/shared|shared/(spec|notes)|DGCC-AKF[.]md|FORMATS[.]md|toolchain[.]md'

if git rev-parse --is-inside-work-tree >/dev/null 2>&1; then
    mapfile -d '' files < <(git ls-files -z --cached --others --exclude-standard)
else
    mapfile -d '' files < <(find . \( -name .git -o -name target \) -prune -o -type f -print0 \
        | sed -z 's|^\./||')
fi

fail=0

# --- 1. references outside the repository ---------------------------------
for f in "${files[@]}"; do
    [[ -f "$f" ]] || continue # deleted in the work tree
    if hits="$(grep -nIE "$forbidden" -- "$f")"; then
        while IFS= read -r line; do
            printf '%s:%s\n' "$f" "$line"
        done <<<"$hits"
        fail=1
    fi
done
if [[ $fail -ne 0 ]]; then
    echo "check-refs: the lines above point outside the repository; use docs/*.md" >&2
fi

# --- 2. relative Markdown links ----------------------------------------------
# Prints "LINE<TAB>TARGET" for every link of a Markdown file, outside fenced
# code blocks and inline code spans.
md_links() {
    awk '
        /^[ \t]*(```|~~~)/ { fence = !fence; next }
        fence { next }
        {
            line = $0
            gsub(/`[^`]*`/, "", line)
            if (match(line, /^[ \t]*\[[^]]+\]:[ \t]*[^ \t]+/)) {
                t = line
                sub(/^[ \t]*\[[^]]+\]:[ \t]*/, "", t)
                sub(/[ \t].*$/, "", t)
                print NR "\t" t
            }
            while (match(line, /\]\([^) \t]+/)) {
                t = substr(line, RSTART + 2, RLENGTH - 2)
                print NR "\t" t
                line = substr(line, RSTART + RLENGTH)
            }
        }
    ' "$1"
}

bad_links=0
for f in "${files[@]}"; do
    [[ "$f" == *.md && -f "$f" ]] || continue
    dir="$(dirname "$f")"
    while IFS=$'\t' read -r n target; do
        target="${target#<}"
        target="${target%>}"
        case "$target" in
            http://* | https://* | mailto:* | '#'*) continue ;;
        esac
        path="${target%%#*}"
        [[ -n "$path" ]] || continue
        if [[ "$path" == /* ]]; then
            resolved="$root$path"
        else
            resolved="$dir/$path"
        fi
        if [[ ! -e "$resolved" ]]; then
            printf '%s:%s: broken link: %s\n' "$f" "$n" "$target"
            bad_links=1
        fi
    done < <(md_links "$f")
done
if [[ $bad_links -ne 0 ]]; then
    echo "check-refs: the Markdown links above do not resolve" >&2
    fail=1
fi

if [[ $fail -eq 0 ]]; then
    echo "check-refs: ok (${#files[@]} files; no reference outside the repository, every relative Markdown link resolves)"
fi
exit "$fail"
