#!/usr/bin/env python3
"""sncircuit against ngspice on `sncircuit gen random` networks.

For each size it generates a random power-law network (average degree 3,
two grounded voltage sources, random .ic, .tran 0.1 10), then times, in the
same run and on the same machine:

  op     sncircuit op        vs  ngspice .op on the exported deck
  sweep  sncircuit dc sweep  vs  ngspice .dc of a source between the terminals
         (Algorithm 1, 201 points on [-10, 10])
  tran   sncircuit tran      vs  ngspice .tran 0.1 10 uic

Both tools run at the deck's tolerances (SPICE defaults: reltol 1e-3,
abstol 1e-12, vntol 1e-6). ngspice cannot evaluate w*pwr(v, alpha) with
alpha < 1 at zero tension ("out of range for pwr"), so it gets the deck
exported with --linearize 1e-3 (the edges linearised for |v| < 1e-3, the
hand surgery the issue describes); the deck without it is tried too and
reported. Accuracy is the maximum error of sampled quantities against a
sncircuit run at reltol 1e-10 (the reference). Peak memory is the maximum
resident set size from /usr/bin/time. ngspice runs are killed after
--timeout seconds and reported as such.

Usage: python3 bench/run.py [--sizes 10000,100000] [--timeout 600]
                            [--families power] [--out bench/out]
Writes bench/out/results.json and prints a Markdown table.
"""

import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
BIN = os.path.join(ROOT, "target", "release", "sncircuit")
TIGHT = ["--reltol", "1e-10", "--vntol", "1e-13", "--abstol", "1e-15"]


def timed(cmd, timeout, cwd=None):
    """Runs cmd under /usr/bin/time -v; returns (seconds, peak_MB, rc, stdout, stderr)."""
    full = ["/usr/bin/time", "-v"] + cmd
    t0 = time.perf_counter()
    try:
        p = subprocess.run(full, capture_output=True, text=True, timeout=timeout, cwd=cwd)
    except subprocess.TimeoutExpired as e:
        out = e.stdout.decode() if isinstance(e.stdout, bytes) else (e.stdout or "")
        return timeout, None, "timeout", out, ""
    dt = time.perf_counter() - t0
    m = re.search(r"Maximum resident set size \(kbytes\): (\d+)", p.stderr)
    mb = int(m.group(1)) / 1024 if m else None
    return dt, mb, p.returncode, p.stdout, p.stderr


def sn(args, timeout=None):
    return timed([BIN] + args, timeout or 24 * 3600)


def read_csv(path):
    with open(path) as f:
        rows = [l.strip().split(",") for l in f if l.strip()]
    head = rows[0]
    return head, [[float(x) for x in r] for r in rows[1:]]


def ngspice_deck(src, dst, control, linearize):
    cmd = [BIN, "export", "--ngspice", src, "-o", dst]
    if linearize:
        cmd += ["--linearize", str(linearize)]
    subprocess.run(cmd, check=True, capture_output=True)
    text = open(dst).read()
    text = text.replace("\n.end\n", "\n" + control + "\n.end\n")
    open(dst, "w").write(text)


def ng_values(stdout):
    """`name = value` lines printed by ngspice's print."""
    vals = {}
    for m in re.finditer(r"^([a-z0-9_().#]+) = ([-+0-9.e]+)\s*$", stdout, re.M | re.I):
        vals[m.group(1).lower()] = float(m.group(2))
    return vals


def wrdata(path):
    """ngspice wrdata file: columns x y [x y ...]."""
    rows = []
    for l in open(path):
        p = l.split()
        if p:
            rows.append([float(x) for x in p])
    return rows


def bench_size(n, args, work):
    res = {"nodes": n}
    deck = os.path.join(work, f"r{n}.cir")
    subprocess.run([BIN, "gen", "random", "--nodes", str(n), "--avg-degree", "3", "--seed", "1",
                    "--sources", "2", "--families", args.families, "-o", deck], check=True)
    q = f"n{n // 2}"
    sample = ["n1", q] + [f"n{k * n // 10 + 3}" for k in range(1, 9)]
    lin = 1e-3 if args.families != "linear" else None
    res["ngspice_linearize"] = lin

    # ---------- op ----------
    dt, mb, rc, out, err = sn(["op", deck, "--json"])
    op = json.loads(out)
    pot = dict(op["nodes"])
    dt_ref, _, _, out_ref, _ = sn(["op", deck, "--json"] + TIGHT)
    ref = dict(json.loads(out_ref)["nodes"])
    scale = max(abs(v) for v in ref.values())
    r = {"sncircuit": {"seconds": dt, "peak_mb": mb, "iterations": op["solution"]["iterations"],
                       "factorizations": op["solution"]["factorizations"],
                       "strategy": op["solution"]["strategy"],
                       "max_error": max(abs(pot[s] - ref[s]) for s in sample) / scale}}
    for linz in ([lin, None] if lin else [None]):
        ngd = os.path.join(work, f"op{n}-{linz}.cir")
        ctl = ".control\nop\nprint " + " ".join(f"v({s})" for s in sample) + "\n.endc"
        ngspice_deck(deck, ngd, ctl, linz)
        # The deck's .tran and .ic must not take part in the op benchmark.
        text = re.sub(r"^\.(tran|ic) .*$", "", open(ngd).read(), flags=re.M)
        open(ngd, "w").write(text)
        dt, mb, rc, out, err = timed(["ngspice", "-b", ngd], args.timeout)
        vals = ng_values(out)
        key = "ngspice" + ("" if linz else "_unmodified")
        # ngspice exits 1 in batch mode when a deck has no .print line even
        # after running its .control block: judge by the values it printed.
        ok = rc != "timeout" and all(f"v({s})" in vals for s in sample)
        r[key] = {"seconds": dt, "peak_mb": mb, "status": "ok" if ok else ("timeout" if rc == "timeout" else "failed")}
        if ok:
            r[key]["max_error"] = max(abs(vals[f"v({s})"] - ref[s]) for s in sample) / scale
    res["op"] = r

    # ---------- sweep (Algorithm 1) ----------
    csv = os.path.join(work, f"sw{n}.csv")
    dt, mb, rc, out, err = sn(["dc", "sweep", "n1", q, "-10", "10", "--points", "201", deck, "-o", csv, "--json"])
    js = json.loads(out)
    _, rows = read_csv(csv)
    csv_ref = os.path.join(work, f"sw{n}-ref.csv")
    sn(["dc", "sweep", "n1", q, "-10", "10", "--points", "201", deck, "-o", csv_ref] + TIGHT)
    _, rref = read_csv(csv_ref)
    mref = {round(z, 9): m for z, m in rref}
    mscale = max(abs(m) for _, m in rref)
    r = {"sncircuit": {"seconds": dt, "peak_mb": mb,
                       "iterations_per_point": js["iterations_per_point"],
                       "factorizations_per_point": js["factorizations_per_point"],
                       "max_error": max(abs(m - mref[round(z, 9)]) for z, m in rows) / mscale}}
    ngd = os.path.join(work, f"sw{n}-ng.cir")
    data = os.path.join(work, f"sw{n}-ng.dat")
    ctl = f".control\ndc vsweep -10 10 0.1\nwrdata {data} i(vsweep)\n.endc"
    ngspice_deck(deck, ngd, ctl, lin)
    text = re.sub(r"^\.(tran|ic) .*$", "", open(ngd).read(), flags=re.M)
    text = text.replace("\n.control", f"\nvsweep n1 {q} DC 0\n.control", 1)
    open(ngd, "w").write(text)
    dt, mb, rc, out, err = timed(["ngspice", "-b", ngd], args.timeout)
    ok = rc != "timeout" and os.path.exists(data) and len(wrdata(data)) >= 201
    r["ngspice"] = {"seconds": dt, "peak_mb": mb, "status": "ok" if ok else ("timeout" if rc == "timeout" else "failed")}
    if ok:
        # ngspice's i(vsweep) flows into the + terminal: mu = -i.
        d = wrdata(data)
        r["ngspice"]["max_error"] = max(abs(-row[1] - mref[round(row[0], 9)]) for row in d if round(row[0], 9) in mref) / mscale
    res["sweep"] = r

    # ---------- tran ----------
    csv = os.path.join(work, f"tr{n}.csv")
    nodes = ",".join(sample)
    dt, mb, rc, out, err = sn(["tran", deck, "--nodes", nodes, "-o", csv, "--json"])
    js = json.loads(out)
    head, rows = read_csv(csv)
    csv_ref = os.path.join(work, f"tr{n}-ref.csv")
    sn(["tran", deck, "--nodes", nodes, "-o", csv_ref] + TIGHT)
    _, rref = read_csv(csv_ref)
    tscale = max(abs(x) for row in rref for x in row[1:])
    terr = max(abs(a - b) for ra, rb in zip(rows, rref) for a, b in zip(ra[1:], rb[1:])) / tscale
    r = {"sncircuit": {"seconds": dt, "peak_mb": mb, "steps": js["stats"]["accepted"],
                       "rejected": js["stats"]["rejected"], "newton": js["stats"]["newton_iterations"],
                       "max_error": terr}}
    ngd = os.path.join(work, f"tr{n}-ng.cir")
    data = os.path.join(work, f"tr{n}-ng.dat")
    ctl = f".control\ntran 0.1 10 uic\nlinearize {' '.join(f'v({s})' for s in sample)}\nwrdata {data} {' '.join(f'v({s})' for s in sample)}\n.endc"
    ngspice_deck(deck, ngd, ctl, lin)
    text = re.sub(r"^\.tran.*$", "", open(ngd).read(), flags=re.M)
    open(ngd, "w").write(text)
    dt, mb, rc, out, err = timed(["ngspice", "-b", ngd], args.timeout)
    ok = rc != "timeout" and os.path.exists(data) and len(wrdata(data)) >= 101
    r["ngspice"] = {"seconds": dt, "peak_mb": mb, "status": "ok" if ok else ("timeout" if rc == "timeout" else "failed")}
    if ok:
        d = wrdata(data)
        refmap = {round(row[0], 6): row[1:] for row in rref}
        errs = []
        for row in d:
            t = round(row[0], 6)
            if t in refmap:
                vals = row[1::2]
                errs.extend(abs(a - b) for a, b in zip(vals, refmap[t]))
        if errs:
            r["ngspice"]["max_error"] = max(errs) / tscale
    res["tran"] = r
    return res


def fmt_row(task, n, r):
    s, g = r["sncircuit"], r["ngspice"]
    gt = g["seconds"]
    status = g["status"]
    ratio = f"{gt / s['seconds']:.0f}×" if status == "ok" else f"> {gt / s['seconds']:.0f}× ({status} at {gt:.0f} s)"
    ge = f"{g['max_error']:.1e}" if "max_error" in g else "—"
    gm = f"{g['peak_mb']:.0f}" if g.get("peak_mb") else "—"
    extra = ""
    if task == "op":
        extra = f"{s['iterations']} it / {s['factorizations']} fact"
    elif task == "sweep":
        extra = f"{s['iterations_per_point']:.2f} it, {s['factorizations_per_point']:.2f} fact per point"
    else:
        extra = f"{s['steps']} steps ({s['rejected']} rejected), {s['newton']} Newton"
    gs = f"{gt:.2f}" if status == "ok" else "—"
    return f"| {task} | {n:,} | {s['seconds']:.2f} | {gs} | {ratio} | {s['max_error']:.1e} | {ge} | {s['peak_mb']:.0f} | {gm} | {extra} |"


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sizes", default="10000,100000")
    ap.add_argument("--timeout", type=float, default=600)
    ap.add_argument("--families", default="power")
    ap.add_argument("--out", default=os.path.join(ROOT, "bench", "out"))
    args = ap.parse_args()
    if not os.path.exists(BIN):
        subprocess.run(["cargo", "build", "--release"], cwd=ROOT, check=True)
    if shutil.which("ngspice") is None:
        sys.exit("ngspice not found: apt-get install -y ngspice")
    os.makedirs(args.out, exist_ok=True)
    work = tempfile.mkdtemp(prefix="sncbench-")
    results = {"families": args.families, "timeout": args.timeout,
               "ngspice": subprocess.run(["ngspice", "--version"], capture_output=True, text=True).stdout.split("\n")[1].strip(),
               "cpu": open("/proc/cpuinfo").read().split("model name")[1].split("\n")[0].strip(": "),
               "sizes": []}
    for n in [int(float(x)) for x in args.sizes.split(",")]:
        print(f"== {n} nodes", file=sys.stderr, flush=True)
        results["sizes"].append(bench_size(n, args, work))
        json.dump(results, open(os.path.join(args.out, f"results-{args.families}.json"), "w"), indent=2)
    print(f"\nfamilies={args.families}, ngspice: {results['ngspice']}, CPU: {results['cpu']}\n")
    print("| task | nodes | sncircuit s | ngspice s | ratio | sncircuit error | ngspice error | sncircuit MB | ngspice MB | sncircuit work |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for r in results["sizes"]:
        for task in ["op", "sweep", "tran"]:
            print(fmt_row(task, r["nodes"], r[task]))
    for r in results["sizes"]:
        u = r["op"].get("ngspice_unmodified")
        if u:
            print(f"\nngspice on the unmodified deck ({r['nodes']} nodes, op): {u['status']} after {u['seconds']:.1f} s")
    shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
