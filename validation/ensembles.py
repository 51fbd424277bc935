#!/usr/bin/env python3
"""Seeded ensembles for the Table 2-3 entries decided by symmetry breaking or near-ties.

    cargo build --release
    python3 validation/ensembles.py [--members 8] [--perturb 0.05e-6] [--jobs 2] [--dx 0.5e-6]
                                    [--tau 1]
                                    [--cases sym_s0.481_h0,sym_s0.7_h0,sym_s0.9_h0,asym_s0.481_h5,asym_s0.7_h5,asym_s0.9_h5]

A single run of a chaotic case proves nothing: for each listed paper case this runs
`rbcflow sweep --ensemble N --perturb M` (every member's cells shifted by a seeded random
offset of at most M), at the settings of validation/paper_tables_stretch6_*.md (dx = 0.5 um,
k_b = 3e-11 J/m, springs allowed to 6 rest lengths, at most 8 ms), and reports the distribution
of the branch counts next to the paper's. Writes validation/ensembles.md and ensembles.csv
(ensembles_dx0.25.md and .csv for --dx 0.25e-6, ensembles_dx0.25_tau3.md for --tau 3 too,
and so on).
"""
import argparse
import collections
import csv
import json
import os
import subprocess
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
EXE = os.environ.get("RBCFLOW", os.path.join(ROOT, "target", "release", "rbcflow"))
OUT = os.path.join(ROOT, "out", "ensembles")


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--members", type=int, default=8)
    ap.add_argument("--perturb", type=float, default=0.05e-6)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--cases", default="sym_s0.481_h0,sym_s0.7_h0,sym_s0.9_h0,asym_s0.481_h5,asym_s0.7_h5,asym_s0.9_h5")
    ap.add_argument("--dx", default="0.5e-6")
    ap.add_argument("--k-b", default="3e-11")
    ap.add_argument("--tau", default="1", help="relaxation time for every member (the cases': 1)")
    ap.add_argument("--against", default=None,
                    help="an ensembles*.csv from another run: its distributions go in a column")
    a = ap.parse_args()
    # The shipped settings write ensembles.md; any other dx gets its own files and run folder,
    # so neither overwrites the other (and the restartable sweep does not skip points that were
    # run at another dx).
    dx_um = float(a.dx) * 1e6
    suffix = "" if abs(dx_um - 0.5) < 1e-12 else f"_dx{dx_um:g}"
    suffix += "" if float(a.tau) == 1.0 else f"_tau{float(a.tau):g}"
    out_dir = OUT + suffix
    if not os.path.exists(EXE):
        sys.exit("build first: cargo build --release")
    os.makedirs(out_dir, exist_ok=True)
    files = []
    for name in a.cases.split(","):
        src = open(os.path.join(ROOT, "cases", "paper", name + ".ron")).read()
        src = src.replace("k_b: 3.0e-13", f"k_b: {a.k_b}")
        src = src.replace("max_time_s: 5.0e-3", "max_time_s: 8.0e-3")
        src = src.replace("    observe: (", "    monitor: (max_stretch: 6.0),\n    observe: (", 1)
        src = src.replace("    output: (", "    // output: (", 1)
        p = os.path.join(out_dir, name + ".ron")
        open(p, "w").write("// written by validation/ensembles.py\n" + src)
        files.append(p)
    d = os.path.join(out_dir, "runs")
    # A diverged member makes the sweep exit non-zero; it is in the index like the others.
    subprocess.run([EXE, "sweep", *files, "--out", d, "--jobs", str(a.jobs), "--threads",
                    str(a.jobs), "--dx", a.dx, "--tau", a.tau, "--ensemble", str(a.members), "--perturb",
                    str(a.perturb)])
    idx = list(csv.DictReader(open(os.path.join(d, "index.csv"))))
    paper = {}
    for r in csv.DictReader(open(os.path.join(HERE, "paper_tables.csv"))):
        h = r["h_off_um"]
        paper[f"{r['geometry']}_s{r['reduced_area']}_h{h}"] = r["paper"]
    def key(r):
        notes = ([f"{r['pending']} pending"] if r["pending"] not in ("", "0") else []) + (
            [r["status"]] if r["status"] != "completed" else [])
        return f"{r['upper']}/{r['lower']}" + (f" ({', '.join(notes)})" if notes else "")

    def shown(dist):
        # "; " between entries: an entry's own note may hold a comma.
        return "; ".join(f"{k}: {v}" for k, v in dist.most_common())

    other = collections.defaultdict(collections.Counter)
    twin = {}  # member name -> its counts in the --against run (the same seeded shift)
    if a.against:
        for r in csv.DictReader(open(a.against)):
            other[r["case"]][key(r)] += 1
            twin[r["member"]] = key(r)
    rows, L = [], []
    for name in a.cases.split(","):
        members = [r for r in idx if r["case"].startswith(name + "_") or r["case"] == name]
        dist = collections.Counter()
        for r in members:
            dist[key(r)] += 1
            rows.append({"case": name, "member": r["case"], "status": r["status"],
                         "upper": r["upper"], "lower": r["lower"], "pending": r["pending"],
                         "time_s": r["time_s"], "digest": r["state_digest"]})
        same = sum(1 for r in members if twin.get(r["case"]) == key(r))
        L.append(f"| {name} | {paper.get(name, '')} | {len(members)} | {shown(dist)} |"
                 + (f" {shown(other[name])} | {same} of {len(members)} |" if a.against else ""))
    with open(os.path.join(HERE, f"ensembles{suffix}.csv"), "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    head = ["# Ensembles for the near-tie entries of Tables 2 and 3", "",
            f"Generated by `cargo build --release && python3 validation/ensembles.py --members "
            f"{a.members} --perturb {a.perturb:g} --dx {a.dx} --k-b {a.k_b} --jobs {a.jobs} --cases "
            f"{a.cases}" + ("" if float(a.tau) == 1.0 else f" --tau {a.tau}")
            + (f" --against {os.path.relpath(a.against, ROOT)}" if a.against else "") + f"` (one row per member in `ensembles{suffix}.csv`).", "",
            f"dx = {float(a.dx) * 1e6:g} um, TRT, tau = {float(a.tau):g}, cosine kernel, k_b = {a.k_b} J/m (the "
            "paper writes 3e-13; see the README's \"Membrane stiffness\"), springs allowed to 6 rest "
            f"lengths, at most 8 ms. Each member shifts every cell by a seeded random offset of at "
            f"most {a.perturb * 1e6:g} um. Counts are upper/lower at each cell's first passage "
            "through x = 70 um."
            + (f" A member's twin is the member of {os.path.basename(a.against)} with the same "
               "seed, so the same initial shifts." if a.against else ""), "",
            "| case | paper | members | our counts: how many members gave them |"
            + (f" {os.path.basename(a.against)} | members with their twin's counts |"
               if a.against else ""),
            "|---|---|---|---|" + ("---|---|" if a.against else "")]
    open(os.path.join(HERE, f"ensembles{suffix}.md"), "w").write("\n".join(head + L) + "\n")
    print("\n".join(head + L))


if __name__ == "__main__":
    main()
