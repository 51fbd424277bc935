#!/usr/bin/env python3
"""Tables 2 and 3 of the paper next to ours: the 18 cases of cases/paper/, 8 cells each.

    cargo build --release && python3 validation/paper_tables.py [--dx 0.5e-6] [--k-b 3e-11] [--jobs 2]
        [--tau 1.0] [--precision f64]

Writes validation/paper_tables.md and paper_tables.csv. --k-b replaces the membrane constant of
every case (the shipped cases carry the paper's 3e-13 J/m; see the README's "Membrane stiffness"
for why intact cells need more): the command line printed in the report says which was used.
--tau and --precision replace the cases' lattice settings (tau 1, f64), the speed/accuracy levers
of validation/pareto.py.
Each run stops when all 8 cells have passed x = 70 um (at most 8 ms).
"""
import argparse
import csv
import json
import os
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
BIN = os.environ.get("RBCFLOW", os.path.join(ROOT, "target", "release", "rbcflow"))


def load_paper():
    rows = {}
    with open(os.path.join(os.path.dirname(ROOT), "shared", "reference", "paper_tables.csv")) as f:
        lines = [l for l in f if not l.startswith("#")]
    for r in csv.DictReader(lines):
        key = ("sym" if r["geometry"] == "symmetric" else "asym", r["reduced_area"], r["h_off_um"])
        rows[key] = (int(r["first_branch_count"]), int(r["second_branch_count"]))
    return rows


def run_one(args, tmp, geom, s, h):
    name = f"{geom}_s{s}_h{h}"
    src = open(os.path.join(ROOT, "cases", "paper", name + ".ron")).read()
    if args.k_b:
        src = src.replace("k_b: 3.0e-13", f"k_b: {args.k_b}")
    src = src.replace("max_time_s: 5.0e-3", "max_time_s: 8.0e-3")
    if args.max_stretch:
        src = src.replace("    observe: (", f"    monitor: (max_stretch: {args.max_stretch}),\n    observe: (", 1)
    path = os.path.join(tmp, name + ".ron")
    open(path, "w").write(src)
    out = os.path.join(tmp, name)
    cmd = [BIN, "run", path, "--out", out, "--force", "--quiet", "--dx", args.dx, "--threads", "1"]
    if args.tau:
        cmd += ["--tau", args.tau]
    if args.precision:
        cmd += ["--precision", args.precision]
    print(" ".join(cmd), file=sys.stderr, flush=True)
    subprocess.run(cmd)
    s_ = json.load(open(os.path.join(out, "summary.json")))
    return name, s_


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--dx", default="0.5e-6")
    ap.add_argument("--k-b", default="3e-11")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--max-stretch", default=None, help="monitor.max_stretch for every case (default: the case's, 3)")
    ap.add_argument("--only", default=None, help="comma-separated case names (e.g. sym_s0.481_h0)")
    ap.add_argument("--geometry", choices=["sym", "asym"], default=None, help="only this geometry")
    ap.add_argument("--tau", default=None, help="relaxation time for every case (default: the case's, 1)")
    ap.add_argument("--precision", choices=["f32", "f64"], default=None,
                    help="storage precision for every case (default: the case's, f64)")
    ap.add_argument("--against", default=None,
                    help="a paper_tables*.csv from another run: its counts go in a column beside ours")
    ap.add_argument("--out", default=None)
    args = ap.parse_args()
    paper = load_paper()
    tmp = args.out or tempfile.mkdtemp(prefix="rbcflow_tables_")
    os.makedirs(tmp, exist_ok=True)
    todo = [(g, s, h) for g in ["sym", "asym"] for s in ["0.481", "0.7", "0.9"] for h in ["0", "2.5", "5"]]
    if args.only:
        keep = set(args.only.split(","))
        todo = [t for t in todo if f"{t[0]}_s{t[1]}_h{t[2]}" in keep]
    if args.geometry:
        todo = [t for t in todo if t[0] == args.geometry]
    t0 = time.monotonic()
    with ThreadPoolExecutor(args.jobs) as ex:
        results = dict(ex.map(lambda t: run_one(args, tmp, *t), todo))
    total_s = time.monotonic() - t0
    other = {}
    if args.against:
        for r in csv.DictReader(open(args.against)):
            other[(r["geometry"], r["reduced_area"], r["h_off_um"])] = r["ours"]
    rows = []
    for g, s, h in todo:
        r = results[f"{g}_s{s}_h{h}"]
        c = r.get("cells") or {}
        rows.append({
            "geometry": g, "reduced_area": s, "h_off_um": h,
            "paper": "%d/%d" % paper[(g, s, h)],
            "ours": f"{c.get('upper', '?')}/{c.get('lower', '?')}" + (f" ({c['pending']} pending)" if c.get("pending") else ""),
            "status": r["status"], "reason": r["reason"], "time_s": r["time_s"], "wall_s": r["wall_s"],
            "flow_ratio": r.get("flow_ratio"),
        })
    dx_um = float(args.dx) * 1e6
    suffix = ("" if abs(dx_um - 0.5) < 1e-12 else f"_dx{dx_um:g}")
    suffix += (f"_tau{args.tau}" if args.tau else "") + (f"_{args.precision}" if args.precision else "")
    suffix += (f"_stretch{args.max_stretch}" if args.max_stretch else "") + (f"_{args.geometry}" if args.geometry else "")
    with open(os.path.join(ROOT, "validation", f"paper_tables{suffix}.csv"), "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0].keys()))
        w.writeheader()
        w.writerows(rows)
    cmd = (f"cargo build --release && python3 validation/paper_tables.py --dx {args.dx} --k-b {args.k_b} --jobs {args.jobs}"
           + (f" --tau {args.tau}" if args.tau else "")
           + (f" --precision {args.precision}" if args.precision else "")
           + (f" --max-stretch {args.max_stretch}" if args.max_stretch else "")
           + (f" --only {args.only}" if args.only else "")
           + (f" --geometry {args.geometry}" if args.geometry else "")
           + (f" --against {os.path.relpath(args.against, ROOT)}" if args.against else ""))
    lines = ["# Tables 2 and 3: the paper's cell partition next to ours", "",
             f"Generated by `{cmd}` (raw numbers in `paper_tables{suffix}.csv`).", "",
             f"dx = {float(args.dx)*1e6:g} um, TRT, tau = {args.tau or 1}, {args.precision or 'f64'}, cosine kernel, 8 cells in one file at y = 20 + h_off um, "
             f"k_b = {args.k_b} J/m (the paper writes 3e-13; see the README's \"Membrane stiffness\"),"
             f" runs stop as diverged when a spring exceeds {args.max_stretch or 3} rest lengths."
             " Counts are upper/lower branch (symmetric) and smaller upper/bigger lower branch"
             " (asymmetric) at each cell's first passage through x = 70 um.", "",
             "| geometry | s* | h_off (um) | paper | ours | "
             + (f"{os.path.basename(args.against)} | " if args.against else "")
             + "status | stopped at (ms) | wall s |",
             "|---|---|---|---|---|---|---|---|" + ("---|" if args.against else "")]
    for r in rows:
        o = other.get((r["geometry"], r["reduced_area"], r["h_off_um"]), "") if args.against else None
        lines.append(f"| {r['geometry']} | {r['reduced_area']} | {r['h_off_um']} | {r['paper']} | {r['ours']} | "
                     + (f"{o} | " if o is not None else "")
                     + f"{r['status']} ({r['reason']}) | {r['time_s']*1e3:.2f} | {r['wall_s']:.0f} |")
    agree = sum(1 for r in rows if r["paper"] == r["ours"])
    lines += ["", f"{agree} of {len(rows)} entries agree exactly."]
    if args.against:
        same = sum(1 for r in rows if other.get((r["geometry"], r["reduced_area"], r["h_off_um"])) == r["ours"])
        lines += [f"{same} of {len(rows)} entries give the same counts as {os.path.basename(args.against)}."]
    diverged = sum(1 for r in rows if r["status"] == "diverged")
    lines += [f"{diverged} of {len(rows)} runs stopped with an over-stretched membrane before all cells had"
              " passed; their counts are the cells that had passed by then."]
    lines += [f"Wall time: {total_s:.0f} s ({total_s / 60:.1f} min) for {len(rows)} cases, {args.jobs} at a time,"
              f" one thread each (sum of the runs' own wall times: {sum(r['wall_s'] for r in rows):.0f} s)."]
    open(os.path.join(ROOT, "validation", f"paper_tables{suffix}.md"), "w").write("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
