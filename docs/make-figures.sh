#!/bin/sh
# Regenerates the pictures of docs/tutorial.md (docs/img/*.png) with the
# tutorial's own commands. Run from anywhere: sh docs/make-figures.sh
set -eu
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"
# SNCIRCUIT=path/to/sncircuit uses that binary; else the workspace's own build.
if [ -z "${SNCIRCUIT:-}" ]; then
    cargo build -q
    SNCIRCUIT="$root/target/debug/sncircuit"
fi
B=$(cd "$(dirname "$SNCIRCUIT")" && pwd)/$(basename "$SNCIRCUIT")
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
ln -s "$root/netlists" "$work/netlists"
ln -s "$root/docs" "$work/docs"
cd "$work"
"$B" -q tran netlists/paper/sec5.cir -o sec5.csv --plot sec5-tran.png
"$B" -q dc sweep v1 v4 -100 100 netlists/paper/sec5.cir -o fe.csv --plot fe.png
"$B" -q tran docs/examples/sec5-attack.cir -o attack.csv --plot attack.png
cp sec5-tran.png "$root/docs/img/sec5-tran.png"
cp fe.png "$root/docs/img/sec5-sweep.png"
cp attack.png "$root/docs/img/sec5-attack.png"
echo "wrote docs/img/sec5-tran.png docs/img/sec5-sweep.png docs/img/sec5-attack.png"
