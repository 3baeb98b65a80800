#!/usr/bin/env bash
# Carry unfinished runs of a campaign from one machine to the next through the repository.
#
#   scripts/carry.sh save DEST FILE.h5...   # after SIGTERM: FILE.h5 -> DEST/FILE.h5.xz, DEST/SHA256SUMS
#   scripts/carry.sh restore DEST DIR       # DEST/*.h5.xz -> DIR/*.h5, checked against SHA256SUMS
#
# The run files of a campaign (outputs/, git-ignored) hold everything `squirm run --resume`
# and `squirm viscosity` need to continue a run bit for bit from its last complete step.  A
# session's machine may be new, so a run stopped mid-way is packed here (xz: 11.3 MB -> 6.2-6.8 MB for a 350-step 20 % run)
# and committed; the next session restores it and reruns the same `squirm viscosity` command.
# `restore` never overwrites a run file that is already there (it may be further on).
set -euo pipefail

usage() { echo "usage: $0 save DEST FILE.h5... | restore DEST DIR" >&2; exit 2; }
[ $# -ge 3 ] || usage
mode=$1 dest=$2; shift 2

case "$mode" in
save)
    mkdir -p "$dest"
    for f in "$@"; do
        [ -f "$f" ] || { echo "$0: no file $f" >&2; exit 1; }
        name=$(basename "$f")
        xz -6 -T1 -c "$f" > "$dest/$name.xz.tmp"
        mv "$dest/$name.xz.tmp" "$dest/$name.xz"
        sum=$(sha256sum "$f" | cut -d' ' -f1)
        touch "$dest/SHA256SUMS"
        grep -v "  $name\$" "$dest/SHA256SUMS" > "$dest/SHA256SUMS.tmp" || true
        echo "$sum  $name" >> "$dest/SHA256SUMS.tmp"
        mv "$dest/SHA256SUMS.tmp" "$dest/SHA256SUMS"
        echo "saved $f -> $dest/$name.xz ($(stat -c %s "$f") -> $(stat -c %s "$dest/$name.xz") bytes)"
    done
    ;;
restore)
    dir=$1
    mkdir -p "$dir"
    shopt -s nullglob
    for z in "$dest"/*.h5.xz; do
        name=$(basename "$z" .xz)
        if [ -e "$dir/$name" ]; then
            echo "kept $dir/$name (already there)"
            continue
        fi
        xz -d -T1 -c "$z" > "$dir/.$name.tmp"
        want=$(grep "  $name\$" "$dest/SHA256SUMS" | cut -d' ' -f1)
        got=$(sha256sum "$dir/.$name.tmp" | cut -d' ' -f1)
        if [ "$want" != "$got" ]; then
            rm -f "$dir/.$name.tmp"
            echo "$0: $z does not match its SHA256SUMS entry" >&2
            exit 1
        fi
        mv "$dir/.$name.tmp" "$dir/$name"
        echo "restored $dir/$name"
    done
    ;;
*) usage ;;
esac
