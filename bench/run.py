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

When ngspice's op times out, its sweep is not run (its first point is that
op) and the op's timeout is reported as the sweep's lower bound.

With --peer none / --peer only the two tools run in separate invocations
(started side by side on a two-core machine when ngspice needs a long
timeout); --table merges their result files into one table.

Usage: python3 bench/run.py [--sizes 10000,100000] [--timeout 600]
                            [--families power] [--ref-reltol 1e-10]
                            [--tran-ref-reltol R | --no-tran-ref]
                            [--peer both|none|only] [--tasks op,sweep,tran] [--out bench/out]
       python3 bench/run.py --table bench/out/results-*.json
Writes bench/out/results-FAMILIES-SIZES[-PEER][-TASKS].json and prints a Markdown table.
"""

import argparse
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
BIN = os.path.join(ROOT, "target", "release", "sncircuit")
TIGHT = ["--reltol", "1e-10", "--vntol", "1e-13", "--abstol", "1e-15"]


def tight(reltol):
    """Reference tolerances: reltol, with vntol/abstol scaled as in TIGHT."""
    return ["--reltol", f"{reltol:g}", "--vntol", f"{reltol * 1e-3:g}", "--abstol", f"{reltol * 1e-5:g}"]


def timed(cmd, timeout, cwd=None):
    """Runs cmd under /usr/bin/time -v; returns (seconds, peak_MB, rc, stdout, stderr)."""
    full = ["/usr/bin/time", "-v"] + cmd
    t0 = time.perf_counter()
    # A session of its own, so that a timeout kills the timed program too and
    # not only /usr/bin/time (an orphaned ngspice would load the machine
    # during the runs that follow).
    p = subprocess.Popen(full, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                         cwd=cwd, start_new_session=True)
    try:
        out, err = p.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(p.pid, signal.SIGKILL)
        out, _ = p.communicate()
        return timeout, None, "timeout", out or "", ""
    dt = time.perf_counter() - t0
    m = re.search(r"Maximum resident set size \(kbytes\): (\d+)", err)
    mb = int(m.group(1)) / 1024 if m else None
    return dt, mb, p.returncode, out, err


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
    """One network size. args.peer: "both" (default), "none" (sncircuit
    only) or "only" (ngspice only, timings without accuracy: for running the
    two sides concurrently on two cores when ngspice needs a long timeout)."""
    res = {"nodes": n, "reference_reltol": args.ref_reltol,
           "tran_reference_reltol": args.tran_ref_reltol or args.ref_reltol, "peer": args.peer}
    ours, peer = args.peer != "only", args.peer != "none"
    TIGHT = tight(args.ref_reltol)
    deck = os.path.join(work, f"r{n}.cir")
    subprocess.run([BIN, "gen", "random", "--nodes", str(n), "--avg-degree", "3", "--seed", "1",
                    "--sources", "2", "--families", args.families, "-o", deck], check=True)
    q = f"n{n // 2}"
    sample = ["n1", q] + [f"n{k * n // 10 + 3}" for k in range(1, 9)]
    lin = 1e-3 if args.families != "linear" else None
    res["ngspice_linearize"] = lin

    def peer_status(rc, ok):
        return "ok" if ok else ("timeout" if rc == "timeout" else "failed")

    # ---------- op ----------
    r = {}
    ref = None
    if ours and "op" in args.tasks:
        dt, mb, rc, out, err = sn(["op", deck, "--json"])
        op = json.loads(out)
        pot = dict(op["nodes"])
        _, _, _, out_ref, _ = sn(["op", deck, "--json"] + TIGHT)
        ref = dict(json.loads(out_ref)["nodes"])
        scale = max(abs(v) for v in ref.values())
        r["sncircuit"] = {"seconds": dt, "peak_mb": mb, "iterations": op["solution"]["iterations"],
                          "factorizations": op["solution"]["factorizations"],
                          "strategy": op["solution"]["strategy"],
                          "max_error": max(abs(pot[s] - ref[s]) for s in sample) / scale}
    for linz in ([lin, None] if lin else [None]) if peer and "op" in args.tasks else []:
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
        r[key] = {"seconds": dt, "peak_mb": mb, "status": peer_status(rc, ok)}
        if ok and ref:
            r[key]["max_error"] = max(abs(vals[f"v({s})"] - ref[s]) for s in sample) / scale
    res["op"] = r

    # ---------- sweep (Algorithm 1) ----------
    r = {}
    mref = None
    if ours and "sweep" in args.tasks:
        csv = os.path.join(work, f"sw{n}.csv")
        dt, mb, rc, out, err = sn(["dc", "sweep", "n1", q, "-10", "10", "--points", "201", deck, "-o", csv, "--json"])
        js = json.loads(out)
        _, rows = read_csv(csv)
        csv_ref = os.path.join(work, f"sw{n}-ref.csv")
        sn(["dc", "sweep", "n1", q, "-10", "10", "--points", "201", deck, "-o", csv_ref] + TIGHT)
        _, rref = read_csv(csv_ref)
        mref = {round(z, 9): m for z, m in rref}
        mscale = max(abs(m) for _, m in rref)
        r["sncircuit"] = {"seconds": dt, "peak_mb": mb,
                          "iterations_per_point": js["iterations_per_point"],
                          "factorizations_per_point": js["factorizations_per_point"],
                          "max_error": max(abs(m - mref[round(z, 9)]) for z, m in rows) / mscale}
    if peer and "sweep" in args.tasks:
        ngd = os.path.join(work, f"sw{n}-ng.cir")
        data = os.path.join(work, f"sw{n}-ng.dat")
        ctl = f".control\ndc vsweep -10 10 0.1\nwrdata {data} i(vsweep)\n.endc"
        ngspice_deck(deck, ngd, ctl, lin)
        text = re.sub(r"^\.(tran|ic) .*$", "", open(ngd).read(), flags=re.M)
        text = text.replace("\n.control", f"\nvsweep n1 {q} DC 0\n.control", 1)
        open(ngd, "w").write(text)
        if res["op"].get("ngspice", {}).get("status") == "timeout":
            # Every .dc point is an operating point warm-started from the
            # last one, the first from scratch: the sweep cannot take less
            # than the op that already timed out. Report that bound instead
            # of burning another timeout.
            r["ngspice"] = {"seconds": res["op"]["ngspice"]["seconds"], "peak_mb": None,
                            "status": "timeout",
                            "note": "not run: its first point alone is the op that timed out"}
        else:
            dt, mb, rc, out, err = timed(["ngspice", "-b", ngd], args.timeout)
            ok = rc != "timeout" and os.path.exists(data) and len(wrdata(data)) >= 201
            r["ngspice"] = {"seconds": dt, "peak_mb": mb, "status": peer_status(rc, ok)}
            if ok and mref:
                # ngspice's i(vsweep) flows into the + terminal: mu = -i.
                d = wrdata(data)
                r["ngspice"]["max_error"] = max(abs(-row[1] - mref[round(row[0], 9)])
                                                for row in d if round(row[0], 9) in mref) / mscale
    res["sweep"] = r

    # ---------- tran ----------
    r = {}
    rref = None
    nodes = ",".join(sample)
    if ours and "tran" in args.tasks:
        csv = os.path.join(work, f"tr{n}.csv")
        dt, mb, rc, out, err = sn(["tran", deck, "--nodes", nodes, "-o", csv, "--json"])
        js = json.loads(out)
        head, rows = read_csv(csv)
        r["sncircuit"] = {"seconds": dt, "peak_mb": mb, "steps": js["stats"]["accepted"],
                          "rejected": js["stats"]["rejected"], "newton": js["stats"]["newton_iterations"]}
        if not args.no_tran_ref:
            csv_ref = os.path.join(work, f"tr{n}-ref.csv")
            sn(["tran", deck, "--nodes", nodes, "-o", csv_ref] + tight(args.tran_ref_reltol or args.ref_reltol))
            _, rref = read_csv(csv_ref)
            tscale = max(abs(x) for row in rref for x in row[1:])
            r["sncircuit"]["max_error"] = max(abs(a - b) for ra, rb in zip(rows, rref)
                                              for a, b in zip(ra[1:], rb[1:])) / tscale
    if peer and "tran" in args.tasks:
        ngd = os.path.join(work, f"tr{n}-ng.cir")
        data = os.path.join(work, f"tr{n}-ng.dat")
        ctl = (f".control\ntran 0.1 10 uic\nlinearize {' '.join(f'v({s})' for s in sample)}\n"
               f"wrdata {data} {' '.join(f'v({s})' for s in sample)}\n.endc")
        ngspice_deck(deck, ngd, ctl, lin)
        text = re.sub(r"^\.tran.*$", "", open(ngd).read(), flags=re.M)
        open(ngd, "w").write(text)
        dt, mb, rc, out, err = timed(["ngspice", "-b", ngd], args.timeout)
        ok = rc != "timeout" and os.path.exists(data) and len(wrdata(data)) >= 101
        r["ngspice"] = {"seconds": dt, "peak_mb": mb, "status": peer_status(rc, ok)}
        if ok and rref:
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
    if g.get("note"):
        g = dict(g, status="op timeout")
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
    se = f"{s['max_error']:.1e}" if "max_error" in s else "not measured"
    return f"| {task} | {n:,} | {s['seconds']:.2f} | {gs} | {ratio} | {se} | {ge} | {s['peak_mb']:.0f} | {gm} | {extra} |"


def print_table(results):
    """Markdown table of a list of result files' sizes, merging the
    sncircuit and ngspice halves of --peer none / --peer only runs."""
    merged = {}
    for res in results:
        for r in res["sizes"]:
            m = merged.setdefault(r["nodes"], {"nodes": r["nodes"]})
            for task in ["op", "sweep", "tran"]:
                m.setdefault(task, {}).update(r.get(task, {}))
    print("| task | nodes | sncircuit s | ngspice s | ratio | sncircuit error | ngspice error | sncircuit MB | ngspice MB | sncircuit work |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for n in sorted(merged):
        for task in ["op", "sweep", "tran"]:
            t = merged[n][task]
            if "sncircuit" in t and "ngspice" in t:
                print(fmt_row(task, n, t))
    for n in sorted(merged):
        u = merged[n]["op"].get("ngspice_unmodified")
        if u:
            print(f"\nngspice on the unmodified deck ({n} nodes, op): {u['status']} after {u['seconds']:.1f} s")


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sizes", default="10000,100000")
    ap.add_argument("--timeout", type=float, default=600)
    ap.add_argument("--tasks", default="op,sweep,tran", type=lambda v: v.split(","),
                    help="comma-separated subset of op,sweep,tran to run")
    ap.add_argument("--families", default="power")
    ap.add_argument("--ref-reltol", type=float, default=1e-10,
                    help="reltol of the sncircuit reference run (vntol, abstol scaled alike)")
    ap.add_argument("--peer", choices=["both", "none", "only"], default="both",
                    help="run both tools (default), sncircuit only, or ngspice only")
    ap.add_argument("--no-tran-ref", action="store_true",
                    help="skip the transient reference run (no transient accuracy)")
    ap.add_argument("--tran-ref-reltol", type=float, default=None,
                    help="reltol of the transient reference (default: --ref-reltol); the step count "
                         "grows like reltol^(-1/2), so large networks need a looser one")
    ap.add_argument("--out", default=os.path.join(ROOT, "bench", "out"))
    ap.add_argument("--table", nargs="+", metavar="JSON",
                    help="print the merged table of earlier result files and exit")
    args = ap.parse_args()
    if args.table:
        print_table([json.load(open(f)) for f in args.table])
        return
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
        json.dump(results, open(os.path.join(args.out, f"results-{args.families}-{args.sizes.replace(',', '-')}"
                                                 + ("" if args.peer == "both" else f"-{args.peer}")
                                                 + ("" if len(args.tasks) == 3 else "-" + "-".join(args.tasks))
                                                 + ".json"), "w"), indent=2)
    print(f"\nfamilies={args.families}, ngspice: {results['ngspice']}, CPU: {results['cpu']}\n")
    if args.peer == "both":
        print_table([results])
    shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
