#!/usr/bin/env python3
"""Hematocrit series: 8, 16, 44 and 80 cells in both geometries (the paper's Fig. 9).

    cargo build --release
    python3 validation/hematocrit.py [--jobs 2] [--dx 0.5e-6] [--until 6e-3] [--k-b 3e-11]
        [--tau 1]

Runs cases/paper/{sym,asym}_hct{8,16,44,80}.ron through `rbcflow sweep` with the overrides
given (by default dx = 0.5 um, a fixed end time of 6 ms, k_b = 3e-11 J/m, since the paper's
3e-13 tears the membranes (see the README's "Membrane stiffness"), and springs allowed to 6
rest lengths before a run counts as diverged), plus the two empty
geometries at the same dx and end time, and tabulates against the hematocrit (cell area over
fluid area):
- the cell-free layer thickness in the parent channel (paper Fig. 9a: it decreases with Hct);
- the separation efficiency (the share of passed cells that took the branch with the larger
  flux; asymmetric geometry only; Fig. 9b: it decreases with Hct);
- the flow ratio, parent / smaller branch (paper: about 4:1 to 8:1 in the asymmetric geometry);
- the velocity profiles at the four stations against the empty geometry's (RMS difference over
  the empty profile's largest speed, from `rbcflow compare`).
Writes validation/hematocrit.md and hematocrit.csv; with a --tau or --until other than the
defaults, hematocrit_tau<T>_t<ms>ms.md and .csv (larger tau takes a larger time step, which
is what makes longer runs affordable: see validation/pareto.md).
"""
import argparse
import csv
import json
import os
import subprocess
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
EXE = os.environ.get("RBCFLOW", os.path.join(ROOT, "target", "release", "rbcflow"))
OUT_ROOT = os.path.join(ROOT, "out", "hematocrit")


def short(reason):
    """A stop reason's first clause."""
    return reason.split(":")[0].split(";")[0]


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--dx", type=float, default=0.5e-6)
    ap.add_argument("--until", type=float, default=6e-3)
    ap.add_argument("--k-b", type=float, default=3e-11)
    ap.add_argument("--max-stretch", type=float, default=6.0)
    ap.add_argument("--tau", type=float, default=1.0)
    ap.add_argument("--reuse", action="store_true",
                    help="only retabulate the runs already in out/ (rbcflow sweep --collect)")
    a = ap.parse_args()
    default = a.tau == 1.0 and a.until == 6e-3
    tag = "" if default else f"_tau{a.tau:g}_t{a.until * 1e3:g}ms"
    if not os.path.exists(EXE):
        sys.exit("build first: cargo build --release")
    OUT = OUT_ROOT + tag
    # Only a tau other than the cases' own becomes an axis (and a part of the point names).
    tau_axis = "" if a.tau == 1.0 else f", tau: [{a.tau!r}]"
    os.makedirs(OUT, exist_ok=True)
    # Sweep points are named after their spec file: hct_<geometry>_<cells>, empty_<geometry>.
    specs = {}
    for g in ["sym", "asym"]:
        for n in [8, 16, 44, 80]:
            # The shipped case with springs allowed to 6 rest lengths (as in
            # paper_tables_stretch6_*.md) and no VTK output.
            src = open(os.path.join(ROOT, "cases", "paper", f"{g}_hct{n}.ron")).read()
            src = src.replace("    observe: (", f"    monitor: (max_stretch: {a.max_stretch}),\n"
                              "    observe: (", 1).replace("    output: (", "    // output: (", 1)
            case = os.path.join(OUT, f"{g}_hct{n}_case.ron")
            open(case, "w").write("// written by validation/hematocrit.py\n" + src)
            specs[f"hct_{g}_{n}"] = (f"Sweep(base: {json.dumps(case)}, vary: (dx_m: [{a.dx:e}], "
                                     f"until_s: [{a.until:e}], k_b: [{a.k_b:e}]{tau_axis}))")
        empty = os.path.join(ROOT, "cases", f"empty_{'symmetric' if g == 'sym' else 'asymmetric'}.ron")
        specs[f"empty_{g}"] = (f"Sweep(base: {json.dumps(empty)}, vary: (dx_m: [{a.dx:e}], "
                               f"until_s: [{a.until:e}]{tau_axis}))")
    files = []
    for name, text in specs.items():
        p = os.path.join(OUT, f"{name}.ron")
        open(p, "w").write("// written by validation/hematocrit.py\n" + text + "\n")
        files.append(p)
    d = os.path.join(OUT, "runs")
    # A diverged point makes the sweep exit non-zero; it is recorded in the index like any.
    subprocess.run([EXE, "sweep", *files, "--collect" if a.reuse else "--out", d, "--jobs",
                    str(a.jobs), "--threads", str(a.jobs)])
    idx = list(csv.DictReader(open(os.path.join(d, "index.csv"))))
    geom = lambda r: r["case"].split("_")[1]
    empty = {geom(r): r for r in idx if r["case"].startswith("empty_")}
    rows = []
    for r in idx:
        if not r["case"].startswith("hct_"):
            continue
        g = geom(r)
        summ = json.load(open(os.path.join(d, r["case"], "summary.json")))
        cells = summ.get("cells") or {}
        prof = {}
        # A run that stopped before its first profile sample has nothing to compare.
        if g in empty and os.path.exists(os.path.join(d, r["case"], "profiles.csv")):
            c = json.loads(subprocess.run(
                [EXE, "compare", os.path.join(d, empty[g]["case"]), os.path.join(d, r["case"]),
                 "--json"], check=True, capture_output=True, text=True).stdout)
            prof = {s["station"]: s for s in c["stations"]}
        num = lambda v: float(v) if v not in ("", None) else None
        rows.append({
            "geometry": g, "cells": int(r["cells"] or 0), "hematocrit": cells.get("hematocrit"),
            "status": r["status"], "reason": r["reason"], "time_s": num(r["time_s"]),
            "upper": r["upper"], "lower": r["lower"], "pending": r["pending"],
            "cfl_thickness_um": (num(r["cfl_thickness_m"]) or 0) * 1e6 if r["cfl_thickness_m"] else None,
            # rbcflow's summary counts every cell (pending ones too); this counts passed ones.
            "separation_efficiency_all": num(r["separation_efficiency"]),
            "separation_efficiency": (
                int(r["lower"]) / max(1, int(r["upper"]) + int(r["lower"]))
                if g == "asym" and r["upper"] != "" and int(r["upper"]) + int(r["lower"]) > 0
                else None),
            "flow_ratio": num(r["flow_ratio"]),
            "empty_flow_ratio": num(empty[g]["flow_ratio"]) if g in empty else None,
            **{f"profile_{k}": v["l2_rel"] for k, v in prof.items()},
            "wall_s": num(r["wall_s"]),
        })
    rows.sort(key=lambda r: (r["geometry"], r["cells"]))
    keys = sorted({k for r in rows for k in r}, key=lambda k: list(rows[0]).index(k)
                  if k in rows[0] else 99)
    with open(os.path.join(HERE, f"hematocrit{tag}.csv"), "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=keys)
        w.writeheader()
        w.writerows(rows)
    stations = sorted({k[8:] for r in rows for k in r if k.startswith("profile_")})
    f = lambda v, p="{:.3g}": "" if v is None else p.format(v)
    L = ["# Hematocrit series (paper Fig. 9)", "",
         f"Generated by `cargo build --release && python3 validation/hematocrit.py --dx {a.dx:g} "
         f"--until {a.until:g} --k-b {a.k_b:g} --max-stretch {a.max_stretch:g}"
         + ("" if a.tau == 1.0 else f" --tau {a.tau:g}") + "` (raw numbers in "
         f"`hematocrit{tag}.csv`).", "",
         f"dx = {a.dx * 1e6:g} um, TRT, tau = {a.tau:g}, cosine kernel, k_b = {a.k_b:g} J/m (the paper "
         "writes 3e-13; see the README's \"Membrane stiffness\"), springs allowed to "
         f"{a.max_stretch:g} rest lengths, every run to the same end time "
         f"t = {a.until * 1e3:g} ms. Cell-free layer: parent channel, second half of the run. "
         "Separation efficiency: share of the passed cells that took the branch with the larger "
         "flux (the lower one; asymmetric only); in brackets rbcflow's `separation_efficiency`, "
         "which divides by all cells, pending ones included. Profile columns: RMS difference from the empty geometry's profile at "
         "that station, over the empty profile's largest speed.", "",
         "| geometry | cells | Hct | status | upper/lower (pending) | cell-free layer (um) | "
         "separation efficiency | flow ratio (empty) |"
         + "".join(f" profile {s} |" for s in stations),
         "|" + "---|" * (8 + len(stations))]
    for r in rows:
        L.append(f"| {r['geometry']} | {r['cells']} | {f(r['hematocrit'], '{:.1%}')} | "
                 + (r["status"] if r["status"] == "completed" else
                    f"{r['status']} at {f(r['time_s'] and r['time_s'] * 1e3)} ms ({short(r['reason'])})")
                 + f" | {r['upper']}/{r['lower']} ({r['pending']}) | "
                 f"{f(r['cfl_thickness_um'])} | "
                 + (f"{f(r['separation_efficiency'])} ({f(r['separation_efficiency_all'])})"
                    if r["separation_efficiency"] is not None else "")
                 + " | "
                 f"{f(r['flow_ratio'], '{:.3f}')} ({f(r['empty_flow_ratio'], '{:.3f}')}) |"
                 + "".join(f" {f(r.get(f'profile_{s}'))} |" for s in stations))
    L += [""]
    for g in ["sym", "asym"]:
        for key, what, unit in [("cfl_thickness_um", "the cell-free layer", " um"),
                                ("separation_efficiency", "the separation efficiency", "")]:
            v = [r[key] for r in rows if r["geometry"] == g and r[key] is not None
                 and r["status"] == "completed"]
            if len(v) >= 2:
                trend = ("decreases" if all(b < a_ for a_, b in zip(v, v[1:]))
                         else "decreases or stays level" if all(b <= a_ for a_, b in zip(v, v[1:]))
                         else "does not decrease monotonically")
                L.append(f"- {g}: {what} {trend} with Hct ({', '.join(f(x) for x in v)}{unit}).")
    bad = [r for r in rows if r["status"] != "completed"]
    if bad:
        L.append(f"- {len(bad)} of {len(rows)} runs stopped early (status column), and "
                 + ("it is" if len(bad) == 1 else "they are") + " left out of the trends above: "
                 "the counts and layers are those at the stop, and a membrane that blew up can "
                 "throw its centroid across the station.")
    done = [r for r in rows if r["status"] == "completed"]
    if any(r["pending"] not in ("", "0") for r in done):
        L.append("- Runs end at the same time, so at higher Hct more cells are still pending: the "
                 "passed cells are the leading ones of each file, and the partition counts are "
                 "theirs.")
    elif done:
        L.append("- Every completed run had every cell through the station by the end time.")
    open(os.path.join(HERE, f"hematocrit{tag}.md"), "w").write("\n".join(L) + "\n")
    print("\n".join(L))


if __name__ == "__main__":
    main()
