#!/usr/bin/env python3
"""Old binary against new binary on the 10^4-node rows of docs/benchmarks.md.

A layout change (issue 10) must not cost speed. This script runs two builds of
sncircuit side by side, in the same run, on the benchmark's 10^4-node random
power-law network (`gen random --nodes 10000 --avg-degree 3 --seed 7
--sources 2`, the deck bench/run.py uses):

  op     sncircuit op DECK
  sweep  sncircuit dc sweep n1 n5000 -10 10 --points 201 DECK
  tran   sncircuit tran DECK  (the deck's .tran)

Runs alternate old/new REPEAT times so that drift of a noisy machine hits
both; the table reports the median wall time of each, the ratio new/old, and
whether the two outputs are byte-identical (they must be: the layout change
keeps behaviour).

Usage: python3 bench/layout.py OLD_BIN NEW_BIN [--repeat 5] [--nodes 10000]
                               [--work /tmp/layout-bench]
"""

import argparse
import hashlib
import os
import statistics
import subprocess
import sys
import time


def run(cmd, out_path):
    t0 = time.perf_counter()
    with open(out_path, "wb") as f:
        p = subprocess.run(cmd, stdout=f, stderr=subprocess.PIPE)
    dt = time.perf_counter() - t0
    if p.returncode != 0:
        sys.exit(f"{' '.join(cmd)} exited {p.returncode}: {p.stderr.decode()[-500:]}")
    return dt


def digest(path):
    with open(path, "rb") as f:
        return hashlib.sha256(f.read()).hexdigest()


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("old")
    ap.add_argument("new")
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--nodes", type=int, default=10000)
    ap.add_argument("--work", default="/tmp/layout-bench")
    a = ap.parse_args()
    os.makedirs(a.work, exist_ok=True)
    deck = os.path.join(a.work, f"r{a.nodes}.cir")
    subprocess.run(
        [a.new, "gen", "random", "--nodes", str(a.nodes), "--avg-degree", "3",
         "--seed", "7", "--sources", "2", "-o", deck],
        check=True,
    )
    far = f"n{a.nodes // 2}"
    tasks = {
        "op": ["op", deck],
        "sweep": ["dc", "sweep", "n1", far, "-10", "10", "--points", "201", deck],
        "tran": ["tran", deck],
    }
    rows = []
    for name, args in tasks.items():
        times = {"old": [], "new": []}
        outs = {}
        for i in range(a.repeat):
            order = ("old", "new") if i % 2 == 0 else ("new", "old")
            for who in order:
                binary = a.old if who == "old" else a.new
                out = os.path.join(a.work, f"{name}-{who}.out")
                times[who].append(run([binary] + args, out))
                outs[who] = digest(out)
        mo = statistics.median(times["old"])
        mn = statistics.median(times["new"])
        same = "yes" if outs["old"] == outs["new"] else "NO"
        rows.append((name, mo, mn, mn / mo, same))
    print(f"| task ({a.nodes} nodes) | old median s | new median s | new/old | output identical |")
    print("|---|---|---|---|---|")
    for name, mo, mn, r, same in rows:
        print(f"| {name} | {mo:.3f} | {mn:.3f} | {r:.3f} | {same} |")
    print(f"\n{a.repeat} alternating runs each; old = {a.old}, new = {a.new}")


if __name__ == "__main__":
    main()
