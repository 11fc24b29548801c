#!/usr/bin/env python3
"""Accuracy at equal tolerances: sncircuit against ngspice, one run, same decks.

  sec5-sweep  Algorithm 1 between v1 and v4 on the section V network written
              with B-sources and SPICE's default tolerances (no .options),
              401 points on [-100, 100], against the closed form
              zeta = sum_k (mu/w_k)^(1/alpha_k) of the series chain e1-e3 (the
              rest of the network hangs off that path and carries no current).
              ngspice gets the deck from `sncircuit export --ngspice
              --linearize 1e-3` (power laws linearised for |v| < 1e-3, the
              surgery ngspice needs at zero tension) and `.dc`.
  rc-step     1 ohm / 1 F step response from y(0) = 0, .tran 0.1 10, against
              1 - exp(-t) at every time point each tool prints.
  random N    the random power-law networks of bench/run.py (`gen random
              --nodes N --seed 1`, average degree 3, two sources), op, the
              201-point sweep and the transient, both tools at the deck's
              SPICE default tolerances, against a sncircuit run at reltol
              1e-10 (op, sweep) and --tran-ref-reltol (transient); the
              errors are relative to the largest reference value (run.py's
              measure). ngspice gets the deck exported with --linearize 1e-3.

Errors: the largest relative error |mu - exact| / |exact| over the nonzero
sweep points; the largest absolute error for the RC step (the exact value is
at most 1).

  python3 bench/accuracy.py [--bin target/release/sncircuit] [--work DIR]
                            [--random 300,1000] [--tran-ref-reltol 1e-7]
"""

import argparse
import math
import os
import shutil
import subprocess
import sys
import tempfile

W = [(3.0, 0.4), (2.0, 0.5), (4.0, 0.2)]
EDGES = [("v1", "v2", 3, 0.4), ("v2", "v3", 2, 0.5), ("v3", "v4", 4, 0.2),
         ("v1", "v5", 1, 0.8), ("v5", "v6", 2, 0.4), ("v6", "v7", 1, 0.4),
         ("v7", "v1", 3, 0.5), ("v1", "v6", 2, 0.5), ("v3", "v8", 2, 0.5),
         ("v8", "v9", 1, 0.6), ("v9", "v10", 1, 0.8), ("v10", "v3", 1, 0.2),
         ("v4", "v11", 2, 0.5)]


def series_zeta(mu):
    s = 1.0 if mu >= 0 else -1.0
    return s * sum((abs(mu) / w) ** (1.0 / a) for w, a in W)


def exact_mu(z):
    if z == 0:
        return 0.0
    lo, hi = -1.0, 1.0
    while series_zeta(lo) > z:
        lo *= 2
    while series_zeta(hi) < z:
        hi *= 2
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if mid in (lo, hi):
            break
        if series_zeta(mid) < z:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def sec5_deck():
    lines = ["section V with B-sources, SPICE default tolerances"]
    for k, (a, b, w, al) in enumerate(EDGES, 1):
        lines.append(f"B{k} {a} {b} I={w}*pwr(V({a},{b}),{al})")
    for k in range(1, 12):
        lines.append(f"C{k} v{k} 0 1")
    lines.append(".end")
    return "\n".join(lines) + "\n"


RC = "RC step response\nV1 in 0 1\nR1 in a 1\nC1 a 0 1\n.ic V(a)=0\n.tran 0.1 10\n.end\n"


def read_csv(path):
    rows = []
    with open(path) as f:
        head = f.readline().strip().split(",")
        for line in f:
            if line.startswith("#") or not line.strip():
                continue
            rows.append([float(x) for x in line.strip().split(",")])
    return head, rows


def sweep_error(pairs):
    worst, at = 0.0, None
    for z, m in pairs:
        if z == 0:
            continue
        e = abs(m - exact_mu(z)) / abs(exact_mu(z))
        if e > worst:
            worst, at = e, z
    return worst, at


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--bin", default=os.path.join(os.path.dirname(__file__), "..", "target", "release", "sncircuit"))
    ap.add_argument("--work", default=None)
    ap.add_argument("--random", default="300,1000",
                    help="sizes of the random power-law networks (empty: none)")
    ap.add_argument("--tran-ref-reltol", type=float, default=1e-7,
                    help="reltol of the transient reference on the random networks")
    ap.add_argument("--timeout", type=float, default=900, help="ngspice timeout per run (s)")
    args = ap.parse_args()
    work = args.work or tempfile.mkdtemp(prefix="sncircuit-acc-")
    os.makedirs(work, exist_ok=True)
    sn = os.path.abspath(args.bin)
    ng = shutil.which("ngspice")
    rows = []

    # --- section V sweep ---
    deck = os.path.join(work, "sec5b.cir")
    open(deck, "w").write(sec5_deck())
    out = os.path.join(work, "sec5b.csv")
    subprocess.run([sn, "dc", "sweep", "v1", "v4", "-100", "100", "--points", "401", deck, "-o", out],
                   check=True, stderr=subprocess.DEVNULL)
    _, r = read_csv(out)
    e_sn = sweep_error([(x[0], x[1]) for x in r])
    e_ng = None
    if ng:
        text = subprocess.run([sn, "export", "--ngspice", deck, "--linearize", "1e-3"], check=True,
                              capture_output=True, text=True).stdout
        data = os.path.join(work, "sec5b-ng.txt")
        ctl = f"vsweep v1 v4 DC 0\nvref v4 0 DC 0\n.control\ndc vsweep -100 100 0.5\nwrdata {data} i(vsweep)\n.endc\n"
        text = text.replace("\n.end", "\n" + ctl + ".end", 1) if "\n.end" in text else text + ctl + ".end\n"
        ngdeck = os.path.join(work, "sec5b-ng.cir")
        open(ngdeck, "w").write(text)
        subprocess.run([ng, "-b", ngdeck], capture_output=True, timeout=600)
        pairs = []
        for line in open(data):
            t = line.split()
            # ngspice's i(vsweep) flows into the + terminal: mu = -i.
            pairs.append((round(float(t[0]), 9), -float(t[1])))
        e_ng = sweep_error(pairs)
    rows.append(("sec5 sweep v1-v4, 401 points, default tolerances", e_sn, e_ng, "relative, vs closed form"))

    # --- RC step ---
    deck = os.path.join(work, "rc.cir")
    open(deck, "w").write(RC)
    out = os.path.join(work, "rc.csv")
    subprocess.run([sn, "tran", deck, "-o", out], check=True, stderr=subprocess.DEVNULL)
    head, r = read_csv(out)
    ia = head.index("V(a)")
    e_sn = (max(abs(x[ia] - (1 - math.exp(-x[0]))) for x in r), len(r))
    e_ng = None
    if ng:
        data = os.path.join(work, "rc-ng.txt")
        ngdeck = os.path.join(work, "rc-ng.cir")
        open(ngdeck, "w").write(RC.replace(".tran 0.1 10", f".tran 0.1 10 uic\n.control\nrun\nwrdata {data} v(a)\n.endc"))
        subprocess.run([ng, "-b", ngdeck], capture_output=True, timeout=600)
        pts = [tuple(map(float, l.split())) for l in open(data)]
        e_ng = (max(abs(v - (1 - math.exp(-t))) for t, v in pts), len(pts))
    rows.append(("RC step 1 ohm / 1 F, .tran 0.1 10", e_sn, e_ng, "absolute, vs 1 - exp(-t)"))

    # --- random power-law networks (bench/run.py's decks and measure) ---
    random_rows = []
    sizes = [int(float(x)) for x in args.random.split(",") if x.strip()]
    if sizes and ng:
        sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
        import run as bench_run

        bench_run.BIN = sn
        ns = argparse.Namespace(peer="both", ref_reltol=1e-10, tran_ref_reltol=args.tran_ref_reltol,
                                families="power", tasks=["op", "sweep", "tran"], timeout=args.timeout,
                                no_tran_ref=False)
        for n in sizes:
            res = bench_run.bench_size(n, ns, work)
            for task in ["op", "sweep", "tran"]:
                s_, g_ = res[task]["sncircuit"], res[task].get("ngspice", {})
                random_rows.append((n, task, s_.get("max_error"), g_.get("max_error"), g_.get("status")))

    print(f"work directory: {work}")
    print("| deck | sncircuit error | ngspice error | measure |")
    print("|---|---|---|---|")
    for name, a, b, what in rows:
        fa = f"{a[0]:.2e} (at {a[1]})" if "sweep" in name else f"{a[0]:.2e} ({a[1]} points)"
        if b is None:
            fb = "ngspice not installed"
        else:
            fb = f"{b[0]:.2e} (at {b[1]})" if "sweep" in name else f"{b[0]:.2e} ({b[1]} points)"
        print(f"| {name} | {fa} | {fb} | {what} |")
    for n, task, a, b, status in random_rows:
        fb = f"{b:.2e}" if b is not None else f"— (ngspice: {status})"
        fa = f"{a:.2e}" if a is not None else "—"
        print(f"| random power law, {n} nodes, {task} | {fa} | {fb} | relative to the largest reference value |")


if __name__ == "__main__":
    main()
