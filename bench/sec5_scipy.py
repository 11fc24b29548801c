#!/usr/bin/env python3
"""The section V network (11 nodes, 13 power-law edges): sncircuit tran
against SciPy's solve_ivp (BDF and LSODA), in the same run.

The ODE is ẏ = −E ψ(Eᵀ y), ψ_k(v) = w_k sgn(v)|v|^α_k, y(0) = x(0) of the
paper, t ∈ [0, 40], outputs every 0.01 s. The edges and parameters are
read from `sncircuit check --json` on netlists/paper/sec5.cir, so both
tools integrate the same network. SciPy gets the exact Jacobian
(−E diag(ψ') Eᵀ, with ψ' capped at |v| = 1e-12 where it is infinite).

Accuracy: the maximum error over all outputs against a reference computed
by sncircuit at reltol 1e-11, checked against sncircuit at 1e-10 and
against SciPy's Radau at rtol 1e-10 (when Radau gets there: SciPy's
steppers crawl into finite-time consensus, where the Jacobian is
unbounded; runs slower than --limit seconds are stopped and reported).
Each tool runs at several tolerances; the table pairs runs of matched
accuracy. Times are the best of --repeat runs; sncircuit's is the wall time
of the whole command (process start, parsing, integration, CSV output),
SciPy's the solve_ivp call alone.

Usage: python3 bench/sec5_scipy.py [--repeat 5] [--limit 60]
Needs numpy and scipy (pip install scipy).
"""

import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
import time

import numpy as np
from scipy.integrate import solve_ivp

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
BIN = os.path.join(ROOT, "target", "release", "sncircuit")
NET = os.path.join(ROOT, "netlists", "paper", "sec5.cir")
T_END, DT = 40.0, 0.01


def network():
    out = subprocess.run([BIN, "check", "--json", NET], capture_output=True, text=True, check=True).stdout
    j = json.loads(out)
    names = j["node_names"]
    idx = {n: i for i, n in enumerate(names)}
    edges = []
    for e in j["edge_list"]:
        m = re.match(r"power\(w=([-0-9.e]+) alpha=([-0-9.e]+)\)", e["function"])
        edges.append((idx[e["a"]], idx[e["b"]], float(m.group(1)), float(m.group(2))))
    x0 = [20, 4, -14, -22, 3, 8, 15, 13, 6, 1, -12]
    return names, edges, np.array(x0, float)


def rhs_jac(n, edges):
    a = np.array([e[0] for e in edges])
    b = np.array([e[1] for e in edges])
    w = np.array([e[2] for e in edges])
    al = np.array([e[3] for e in edges])

    def f(t, y):
        v = y[a] - y[b]
        i = w * np.sign(v) * np.abs(v) ** al
        dy = np.zeros(n)
        np.add.at(dy, a, -i)
        np.add.at(dy, b, i)
        return dy

    def jac(t, y):
        v = np.abs(y[a] - y[b])
        g = w * al * np.maximum(v, 1e-12) ** (al - 1.0)
        J = np.zeros((n, n))
        for k in range(len(edges)):
            J[a[k], a[k]] -= g[k]
            J[b[k], b[k]] -= g[k]
            J[a[k], b[k]] += g[k]
            J[b[k], a[k]] += g[k]
        return J

    return f, jac


def run_sncircuit(reltol, repeat, work):
    out = os.path.join(work, f"sn-{reltol}.csv")
    cmd = [BIN, "tran", NET, "--tstop", str(T_END), "--tstep", str(DT), "--reltol", str(reltol),
           "--vntol", str(reltol * 1e-3), "-o", out, "-q"]
    best = 1e9
    for _ in range(repeat):
        t0 = time.perf_counter()
        subprocess.run(cmd, check=True)
        best = min(best, time.perf_counter() - t0)
    rows = np.loadtxt(out, delimiter=",", skiprows=1)
    return best, rows[:, 1:]


class Deadline(Exception):
    pass


def run_scipy(method, rtol, f, jac, x0, repeat, limit):
    """Best time of `repeat` solve_ivp runs; a run that exceeds `limit`
    seconds is stopped (SciPy's steppers crawl into finite-time consensus,
    where the Jacobian is unbounded) and reported as such."""
    t_eval = np.arange(0, T_END + DT / 2, DT)
    best = 1e9
    sol = None
    for _ in range(repeat):
        t0 = time.perf_counter()

        def fd(t, y):
            if time.perf_counter() - t0 > limit:
                raise Deadline()
            return f(t, y)

        kw = {"jac": jac} if method in ("BDF", "Radau", "LSODA") else {}
        try:
            sol = solve_ivp(fd, (0, T_END), x0, method=method, t_eval=t_eval, rtol=rtol,
                            atol=rtol * 1e-3, **kw)
        except Deadline:
            return limit, None, f"stopped after {limit:.0f} s"
        best = min(best, time.perf_counter() - t0)
        if not sol.success:
            return best, None, sol.message
    return best, sol, ""


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--limit", type=float, default=60,
                    help="seconds after which a SciPy run is stopped and reported as failed")
    args = ap.parse_args()
    if not os.path.exists(BIN):
        subprocess.run(["cargo", "build", "--release"], cwd=ROOT, check=True)
    names, edges, x0 = network()
    f, jac = rhs_jac(len(names), edges)
    work = tempfile.mkdtemp(prefix="sec5-")
    _, ref = run_sncircuit(1e-11, 1, work)
    scale = np.max(np.abs(ref))
    _, ref10 = run_sncircuit(1e-10, 1, work)
    print(f"reference: sncircuit reltol 1e-11; against reltol 1e-10: max difference "
          f"{np.max(np.abs(ref10 - ref)) / scale:.1e} (relative to max|y| = {scale:g})")
    _, rad, msg = run_scipy("Radau", 1e-10, f, jac, x0, 1, args.limit)
    if rad is not None:
        print(f"cross-check: SciPy Radau rtol 1e-10: max difference {np.max(np.abs(rad.y.T - ref)) / scale:.1e}")
    else:
        print(f"cross-check: SciPy Radau rtol 1e-10 gave no answer ({msg})")
    rows = []
    for rt in [1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8]:
        t, y = run_sncircuit(rt, args.repeat, work)
        rows.append(("sncircuit tran", rt, t, np.max(np.abs(y - ref)) / scale, ""))
    for method in ["BDF", "LSODA"]:
        for rt in [1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8]:
            t, sol, msg = run_scipy(method, rt, f, jac, x0, args.repeat, args.limit)
            if sol is None or sol.y.shape[1] != ref.shape[0]:
                rows.append((f"scipy {method}", rt, t, None, msg or "incomplete output"))
                continue
            rows.append((f"scipy {method}", rt, t, np.max(np.abs(sol.y.T - ref)) / scale, ""))
    print("\n| solver | rtol | max error (rel. to max|y|) | best time (ms) |")
    print("|---|---|---|---|")
    for name, rt, t, err, msg in rows:
        e = f"{err:.1e}" if err is not None else f"failed: {msg}"
        print(f"| {name} | {rt:.0e} | {e} | {t * 1e3:.1f} |")
    # Matched accuracy: for each sncircuit run, the fastest SciPy run of each
    # method whose error is at least as small.
    print("\nMatched accuracy (each SciPy method's fastest run with error ≤ sncircuit's):\n")
    print("| sncircuit rtol | sncircuit error | sncircuit ms | BDF ms (error) | ratio | LSODA ms (error) | ratio |")
    print("|---|---|---|---|---|---|---|")
    for name, rt, t, err, _ in rows:
        if name != "sncircuit tran":
            continue
        cells = []
        for method in ["BDF", "LSODA"]:
            ok = [r for r in rows if r[0] == f"scipy {method}" and r[3] is not None and r[3] <= err]
            if ok:
                b = min(ok, key=lambda r: r[2])
                cells += [f"{b[2] * 1e3:.1f} ({b[3]:.1e})", f"{b[2] / t:.1f}×"]
            else:
                cells += ["none as accurate", "—"]
        print(f"| {rt:.0e} | {err:.1e} | {t * 1e3:.1f} | " + " | ".join(cells) + " |")

if __name__ == "__main__":
    main()
