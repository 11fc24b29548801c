#!/usr/bin/env python3
"""The cost of `dc sweep --certify` against the plain sweep (issue 11).

Runs, alternately and REPEAT times each, on two decks:

  sec5    dc sweep v1 v4 -100 100 --points 401 netlists/paper/sec5.cir
          (one "run" = LOOP invocations, the deck is tiny)
  r10000  dc sweep n1 n5000 -10 10 --points 201 r10000.cir, the deck of
          `gen random --nodes 10000 --avg-degree 3 --seed 1 --sources 2
          --families power`

three commands: the baseline binary's plain sweep (BASE, optional), this
binary's plain sweep and this binary's `--certify`. It prints the median
user CPU seconds (children's rusage, which the machine's load inflates less
than wall time), the ratios certify/plain and plain/baseline, the load
average before and after, and the median and max relative width
(mu_hi - mu_lo)/|mu| of the certified intervals.

Usage: python3 bench/certify.py NEW_BIN [--base OLD_BIN] [--repeat 5]
                                [--loop 20] [--work /tmp/certify-bench]
"""

import argparse
import csv
import os
import resource
import statistics
import subprocess
import sys


def user_cpu(cmd, times=1):
    """User CPU seconds of `times` runs of cmd (stdout discarded)."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN).ru_utime
    for _ in range(times):
        p = subprocess.run(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        if p.returncode != 0:
            sys.exit(f"{' '.join(cmd)} exited {p.returncode}: {p.stderr.decode()[-500:]}")
    return resource.getrusage(resource.RUSAGE_CHILDREN).ru_utime - before


def widths(path):
    with open(path) as f:
        rows = list(csv.reader(f))
    h = rows[0]
    i_mu, i_lo, i_hi = h.index("mu"), h.index("mu_lo"), h.index("mu_hi")
    w = []
    for r in rows[1:]:
        mu, lo, hi = float(r[i_mu]), float(r[i_lo]), float(r[i_hi])
        if mu != 0.0:
            w.append((hi - lo) / abs(mu))
    w.sort()
    return w[len(w) // 2], w[-1]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("new")
    ap.add_argument("--base")
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--loop", type=int, default=20)
    ap.add_argument("--work", default="/tmp/certify-bench")
    ap.add_argument("--decks", default="sec5,r10000")
    a = ap.parse_args()
    os.makedirs(a.work, exist_ok=True)
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    sec5 = os.path.join(root, "netlists", "paper", "sec5.cir")
    r10k = os.path.join(a.work, "r10000.cir")
    if not os.path.exists(r10k):
        subprocess.run([a.new, "gen", "random", "--nodes", "10000", "--avg-degree", "3",
                        "--seed", "1", "--sources", "2", "--families", "power", "-o", r10k],
                       check=True, stderr=subprocess.DEVNULL)
    decks = {
        "sec5": (["dc", "sweep", "v1", "v4", "-100", "100", sec5, "--points", "401"], a.loop),
        "r10000": (["dc", "sweep", "n1", "n5000", "-10", "10", "--points", "201", r10k], 1),
    }
    print(f"load average before: {os.getloadavg()}")
    for name in a.decks.split(","):
        args, loop = decks[name]
        csv_path = os.path.join(a.work, f"{name}-cert.csv")
        cmds = {
            "plain": [a.new, "-q"] + args + ["-o", os.devnull],
            "certify": [a.new, "-q"] + args + ["--certify", "-o", csv_path],
        }
        if a.base:
            cmds["base"] = [a.base, "-q"] + args + ["-o", os.devnull]
        t = {k: [] for k in cmds}
        for _ in range(a.repeat):
            for k, c in cmds.items():
                t[k].append(user_cpu(c, loop) / loop)
        med = {k: statistics.median(v) for k, v in t.items()}
        wm, wx = widths(csv_path)
        line = (f"{name}: plain {med['plain']:.4f} s, certify {med['certify']:.4f} s "
                f"(user CPU per run, median of {a.repeat}), ratio {med['certify'] / med['plain']:.2f}")
        if a.base:
            line += f"; baseline plain {med['base']:.4f} s, plain/baseline {med['plain'] / med['base']:.2f}"
        line += f"; relative width median {wm:.2e}, max {wx:.2e}"
        print(line, flush=True)
        for k, v in t.items():
            print(f"  {k}: " + " ".join(f"{x:.4f}" for x in v))
    print(f"load average after: {os.getloadavg()}")


if __name__ == "__main__":
    main()
