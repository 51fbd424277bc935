#!/usr/bin/env python3
"""The speed/accuracy trade: error against wall time, and the Pareto front.

    cargo build --release
    python3 validation/pareto.py [--jobs 2] [--skip-cells] [--reuse]

Part 1, the empty asymmetric bifurcation (cases/empty_asymmetric.ron, to steady state): the
cartesian product of dx (0.5, 0.25 um), tau (0.8, 1, 2, 3, 5), BGK/TRT, f64/f32 and
half-way/Bouzidi walls, run through `rbcflow sweep`. Errors are against the finite-element Navier-Stokes
solution (validation/ns_reference/asym_h0.125.json): the flow ratio (parent / smaller upper
branch) and the parent flux.

Part 2, one cell (s* = 0.7, k_b = 3e-11 J/m, started at x = 25 um, 2.5 um above the axis)
through the same bifurcation until it has passed x = 70 um: dx, the IB kernel, BGK/TRT,
f32/f64, and tau (0.8 to 5, TRT, cosine kernel). There is no independent reference for a
cell, so errors are differences from the study's reference run (dx = 0.25 um, tau 1, TRT,
f64, cosine kernel; the paper's cell cases ship at tau = 3, a point of this study): the cell's mean speed from its start to x = 70 um (45 um over
its first-passage time; "transit velocity" below), and whether the branch is the same.

Wall times are those of `rbcflow sweep --jobs N --threads N`, one thread per run. Writes
validation/pareto.md, pareto.csv and pareto.png. The front is the set of runs that no other run
beats in both wall time and error.
"""
import argparse
import csv
import json
import math
import os
import subprocess
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
EXE = os.environ.get("RBCFLOW", os.path.join(ROOT, "target", "release", "rbcflow"))
OUT = os.path.join(ROOT, "out", "pareto")
FEM = os.path.join(HERE, "ns_reference", "asym_h0.125.json")
# The shipped default of the flow (cases/empty_asymmetric.ron) and the cell study's reference
# (the finest, smallest-step run; cases/paper/*.ron ship at tau = 3).
DEFAULT = {
    "flow": {"dx_m": 0.25e-6, "tau": 1.0, "collision": "trt", "precision": "f64",
             "boundary": "bouzidi"},
    "cell": {"dx_m": 0.25e-6, "tau": 1.0, "collision": "trt", "precision": "f64",
             "boundary": "halfway", "kernel": "cosine"},
}


def sweep(name, spec_text, jobs, reuse):
    spec = os.path.join(OUT, f"{name}.ron")
    os.makedirs(OUT, exist_ok=True)
    open(spec, "w").write("// written by validation/pareto.py\n" + spec_text + "\n")
    d = os.path.join(OUT, name)
    if not (reuse and os.path.exists(os.path.join(d, "index.csv"))):
        # Restartable: points already completed are skipped. A sweep exits non-zero when a
        # point fails (a run that diverges is a result here, recorded in index.csv).
        subprocess.run([EXE, "sweep", spec, "--out", d, "--jobs", str(jobs),
                        "--threads", str(jobs)])
        if not os.path.exists(os.path.join(d, "index.csv")):
            sys.exit(f"rbcflow sweep wrote no {d}/index.csv")
    return list(csv.DictReader(open(os.path.join(d, "index.csv"))))


def front(rows, err_key):
    """Rows no other row beats in both wall time and error (ties kept)."""
    ok = [r for r in rows if r.get(err_key) is not None]
    out = []
    for r in ok:
        beaten = any(o is not r and o["wall_s"] <= r["wall_s"] and o[err_key] <= r[err_key]
                     and (o["wall_s"] < r["wall_s"] or o[err_key] < r[err_key]) for o in ok)
        if not beaten:
            out.append(r)
    return sorted(out, key=lambda r: r["wall_s"])


def short(reason):
    """A stop reason's first clause ("cell 0 node 0 at ... is inside a wall")."""
    return reason.split(":")[0].split(";")[0]


def is_default(r):
    return all(str(r.get(k)) == str(v) for k, v in DEFAULT[r["part"]].items())


def label(r):
    s = (f"dx {r['dx_m'] * 1e6:g} um, tau {r['tau']:g}, {r['collision']}, {r['precision']}, "
         f"{r['boundary']}")
    if "kernel" in r:
        s += f", {r['kernel']}"
    return s


def flow_part(jobs, reuse):
    fem = json.load(open(FEM))
    text = (f"Sweep(base: {json.dumps(os.path.join(ROOT, 'cases', 'empty_asymmetric.ron'))}, "
            "vary: (dx_m: [0.5e-6, 0.25e-6], tau: [0.8, 1.0, 2.0, 3.0, 5.0], collision: [Bgk, Trt], "
            "precision: [F64, F32], boundary: [HalfWay, Bouzidi]))")
    rows = []
    for r in sweep("flow", text, jobs, reuse):
        if r["status"] != "completed":
            continue
        ratio, parent = float(r["flow_ratio"]), float(r["parent_flux_m2_s"])
        rows.append({
            "part": "flow", "dx_m": float(r["dx_m"]), "tau": float(r["tau"]),
            "collision": r["collision"].lower(), "precision": r["precision"].lower(),
            "boundary": r["boundary"].lower().replace("half_way", "halfway"),
            "wall_s": float(r["wall_s"]), "steps": int(r["steps"]),
            "ratio_err": abs(ratio / fem["flow_ratio"] - 1.0),
            "parent_err": abs(parent / fem["parent"] - 1.0),
            "flow_ratio": ratio,
        })
    return rows, fem


CELL_CASE = """Case(
    name: "one_cell_asym",
    fluid: (density_kg_m3: 1000.0, viscosity_pa_s: 1.2e-3),
    lattice: (dx_m: 0.25e-6, tau: 1.0, collision: Trt, precision: F64),
    drive: (pressure_gradient_pa_m: 1.2e6),
    domain: (origin_m: (0.0, 0.0), size_m: (140.0e-6, 40.0e-6)),
    geometry: [
        Union(Strip(y_min_m: 10.0e-6, y_max_m: 30.0e-6)),
        Union(Ellipse(centre_m: (70.0e-6, 20.0e-6), semi_axes_m: (34.0e-6, 18.0e-6))),
        Difference(Ellipse(centre_m: (70.0e-6, 23.0e-6), semi_axes_m: (20.0e-6, 8.0e-6))),
    ],
    stop: AllCellsPassed(max_time_s: 4.0e-3),
    observe: (flux: (parent_x_m: 20.0e-6, branch_x_m: 70.0e-6, split_y_m: 23.0e-6)),
    cells: (
        kernel: Cosine,
        files: [
            (count: 1, gap_m: 3.75e-6, first_x_m: 25.0e-6, y_m: 22.5e-6,
             reduced_area: 0.7, k_b: 3.0e-11),
        ],
    ),
)
"""


def cell_part(jobs, reuse):
    os.makedirs(OUT, exist_ok=True)
    base = os.path.join(OUT, "one_cell_asym.ron")
    open(base, "w").write("// written by validation/pareto.py\n" + CELL_CASE)
    specs = {
        # Every kernel and both collisions and precisions at dx = 0.5 um; the default
        # settings at dx = 0.25 um, the finest, as the reference.
        "cell_coarse": f"Sweep(base: {json.dumps(base)}, vary: (dx_m: [0.5e-6], "
                       "kernel: [Cosine, Peskin4, Roma3, Linear2], collision: [Bgk, Trt], "
                       "precision: [F64, F32]))",
        "cell_fine": f"Sweep(base: {json.dumps(base)}, vary: (dx_m: [0.25e-6], "
                     "kernel: [Cosine, Peskin4], precision: [F64, F32]))",
        # tau sets the time step at a given dx (dt = (tau - 1/2) dx^2 / (3 nu)), so it is the
        # cheapest lever; tau = 1 is in the sweeps above.
        "cell_tau": f"Sweep(base: {json.dumps(base)}, vary: (dx_m: [0.5e-6, 0.25e-6], "
                    "tau: [0.8, 2.0, 3.0, 5.0], precision: [F64, F32]))",
    }
    raw = []
    for name, text in specs.items():
        raw += [(name, r) for r in sweep(name, text, jobs, reuse)]
    rows = []
    for name, r in raw:
        # The cell's mean speed from its start to its first passage through x = 70 um.
        v = ""
        cells_csv = os.path.join(OUT, name, r["case"], "cells.csv")
        if r["status"] == "completed" and os.path.exists(cells_csv):
            c = next(csv.DictReader(open(cells_csv)), None)
            if c and c["first_passage_s"]:
                v = (70e-6 - float(c["start_x_m"])) / float(c["first_passage_s"])
        rows.append({
            "part": "cell", "dx_m": float(r["dx_m"]), "tau": float(r.get("tau") or 1.0),
            "collision": (r.get("collision") or "Trt").lower(),
            "precision": (r.get("precision") or "F64").lower(), "boundary": "halfway",
            "kernel": (r.get("kernel") or "Cosine").lower(), "wall_s": float(r["wall_s"]),
            "steps": int(r["steps"]), "status": r["status"], "reason": r.get("reason", ""),
            # A run that stopped early has no branch: a blown-up cell's centroid can land anywhere.
            "branch": ("-" if r["status"] != "completed" else "upper" if r["upper"] == "1"
                       else "lower" if r["lower"] == "1" else "none"),
            "transit": float(v) if v else None,
        })
    ref = next((r for r in rows if is_default(r) and r["transit"] is not None), None)
    for r in rows:
        r["transit_err"] = (abs(r["transit"] / ref["transit"] - 1.0)
                            if ref and r["transit"] is not None else None)
    return rows, ref


def plot(flow, cells, path):
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return False
    fig, axes = plt.subplots(1, 2 if cells else 1, figsize=(12 if cells else 6.5, 4.6))
    axes = axes if cells else [axes]
    ax = axes[0]
    for b, m in [("halfway", "o"), ("bouzidi", "s")]:
        for dx, c in [(0.5e-6, "tab:orange"), (0.25e-6, "tab:blue")]:
            pts = [r for r in flow if r["boundary"] == b and r["dx_m"] == dx]
            ax.scatter([r["wall_s"] for r in pts], [r["ratio_err"] for r in pts], marker=m,
                       facecolors="none", edgecolors=c, label=f"{b}, dx {dx * 1e6:g} um")
    fr = front(flow, "ratio_err")
    ax.plot([r["wall_s"] for r in fr], [r["ratio_err"] for r in fr], "k-", lw=1, label="front")
    d = [r for r in flow if is_default(r)]
    ax.scatter([r["wall_s"] for r in d], [r["ratio_err"] for r in d], marker="*", s=160,
               c="red", label="shipped default", zorder=5)
    ax.set(xscale="log", yscale="log", xlabel="wall time (s, one thread)",
           ylabel="|flow ratio error| vs FEM", title="empty asymmetric bifurcation")
    ax.legend(fontsize=7)
    if cells:
        ax = axes[1]
        pts = [r for r in cells if r["transit_err"] is not None and r["transit_err"] > 0]
        for k, m in [("cosine", "o"), ("peskin4", "s"), ("roma3", "^"), ("linear2", "D")]:
            p = [r for r in pts if r["kernel"] == k]
            ax.scatter([r["wall_s"] for r in p], [r["transit_err"] for r in p], marker=m,
                       label=k)
        for r in pts:
            if r["tau"] != 1.0:
                ax.annotate(f"tau {r['tau']:g}", (r["wall_s"], r["transit_err"]), fontsize=6,
                            xytext=(3, 3), textcoords="offset points")
        ax.set(xscale="log", yscale="log", xlabel="wall time (s, one thread)",
               ylabel="|transit - reference run| / reference", title="one cell, asymmetric")
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    return True


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--skip-cells", action="store_true", help="only the empty-flow part")
    ap.add_argument("--reuse", action="store_true", help="reuse finished sweeps in out/pareto")
    a = ap.parse_args()
    if not os.path.exists(EXE):
        sys.exit("build first: cargo build --release")
    flow, fem = flow_part(a.jobs, a.reuse)
    cells, ref = ([], None) if a.skip_cells else cell_part(a.jobs, a.reuse)
    keys = ["part", "dx_m", "tau", "collision", "precision", "boundary", "kernel", "wall_s",
            "steps", "ratio_err", "parent_err", "flow_ratio", "status", "branch", "transit",
            "transit_err"]
    with open(os.path.join(HERE, "pareto.csv"), "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=keys)
        w.writeheader()
        for r in flow + cells:
            w.writerow({k: r.get(k, "") for k in keys})
    cmd = "cargo build --release && python3 validation/pareto.py" + (
        " --skip-cells" if a.skip_cells else "")

    L = ["# The speed/accuracy trade", "",
         f"Generated by `{cmd}`"
         + (" (this copy rewritten by `--reuse` from that command's saved runs in out/pareto)"
            if a.reuse else "")
         + " (raw numbers in `pareto.csv`, plot in `pareto.png`). Wall times "
         f"are single-thread runs, {a.jobs} at a time on this 2-core machine, so they carry the "
         "noise of a shared machine (about 15 %).", "",
         "## Empty asymmetric bifurcation: flow ratio against the FEM", "",
         f"Reference: FEM flow ratio {fem['flow_ratio']:.6f}, parent flux "
         f"{fem['parent']:.6e} m^2/s (validation/ns_reference/asym_h0.125.json). Each run goes to "
         "the case's steady-state rule. **front** marks runs that no other run beats in both wall "
         "time and flow-ratio error; * is the shipped default.", "",
         "| dx (um) | tau | collision | precision | walls | steps | wall s | flow ratio | ratio "
         "error | parent flux error | front |", "|---|---|---|---|---|---|---|---|---|---|---|"]
    fr = front(flow, "ratio_err")
    for r in sorted(flow, key=lambda r: (r["ratio_err"])):
        mark = ("**front**" if r in fr else "") + (" *" if is_default(r) else "")
        L.append(f"| {r['dx_m'] * 1e6:g} | {r['tau']:g} | {r['collision']} | {r['precision']} | "
                 f"{r['boundary']} | {r['steps']} | {r['wall_s']:.2f} | {r['flow_ratio']:.5f} | "
                 f"{r['ratio_err']:.2e} | {r['parent_err']:.2e} | {mark} |")
    L += ["", "The front, cheapest first:", ""]
    for r in fr:
        L.append(f"- {r['wall_s']:.2f} s: {label(r)}: flow-ratio error {r['ratio_err']:.2e}, "
                 f"parent flux {r['parent_err']:.2e}")
    dflt = [r for r in flow if is_default(r)]
    if dflt:
        d = dflt[0]
        on = d in fr
        better = [r for r in flow if r["wall_s"] <= d["wall_s"] and r["ratio_err"] < d["ratio_err"]]
        L += ["", f"The shipped default ({label(d)}) has flow-ratio error {d['ratio_err']:.2e} in "
              f"{d['wall_s']:.2f} s: " + ("on the front. It is not the cheapest front point: "
              "dx = 0.25 um is the cell cases' lattice, so empty and cell runs compare node for "
              "node, and it resolves a 2 um thick cell with about 8 nodes." if on else
              f"**not on the front**: {len(better)} runs are at least as fast and more accurate, "
              f"the best of them {label(min(better, key=lambda r: r['ratio_err']))}.")]
    if cells:
        L += ["", "## One cell: transit velocity against the reference run", "",
              "The cell case has no independent reference; the finest-dx, smallest-step run "
              + (f"(dx 0.25 um, tau 1, TRT, f64, cosine: transit velocity {ref['transit']:.5e} m/s, "
                 f"{ref['branch']} branch)" if ref else "(none completed)")
              + " stands in for it. The differences say how far each cheaper setting moves the "
              "answer, not how far any of them is from the truth (tau = 0.8 takes a smaller time step "
              "than the reference, and its difference is no smaller an error).", "",
              "| dx (um) | tau | kernel | collision | precision | status | steps | wall s | "
              "branch | transit (m/s) | relative difference | front |",
              "|---|---|---|---|---|---|---|---|---|---|---|---|"]
        # The reference's own difference is zero by construction, so the front is taken over
        # the other runs: which settings buy the most agreement per second.
        others = [r for r in cells if r is not ref and r["transit_err"] is not None]
        cfr = front(others, "transit_err")
        for r in sorted(cells, key=lambda r: (-r["dx_m"], r["tau"], r["kernel"], r["collision"],
                                              r["precision"])):
            t = f"{r['transit']:.5e}" if r["transit"] is not None else ""
            e = f"{r['transit_err']:.2e}" if r["transit_err"] is not None else ""
            mark = ("**front**" if r in cfr else "") + (" *" if r is ref else "")
            L.append(f"| {r['dx_m'] * 1e6:g} | {r['tau']:g} | {r['kernel']} | {r['collision']} | "
                     f"{r['precision']} | {r['status']} | {r['steps']} | {r['wall_s']:.2f} | "
                     f"{r['branch']} | {t} | {e} | {mark} |")
        same = [r for r in cells if ref and r["branch"] == ref["branch"]]
        done = [r for r in cells if r["status"] == "completed"]
        L += ["", f"{len(same)} of the {len(done)} completed runs send the cell into the same "
              "branch as the reference run"
              + (f" ({len(cells) - len(done)} stopped early)" if len(done) < len(cells) else "")
              + ". * is the reference (the paper's cell cases ship at tau = 3). The front, over the other "
              "runs, cheapest first:", ""]
        for r in cfr:
            L.append(f"- {r['wall_s']:.2f} s: {label(r)}: relative transit difference "
                     f"{r['transit_err']:.2e}, {r['branch']} branch")
        taus = sorted({r["tau"] for r in cells})
        if len(taus) > 1:
            L += ["", "By tau (TRT, cosine kernel; wall time relative to tau = 1 at the same dx "
                  "and precision):", "",
                  "| dx (um) | precision | tau | steps | wall s | x tau=1 time | relative "
                  "transit difference | branch |", "|---|---|---|---|---|---|---|---|"]
            sel = [r for r in cells if r["kernel"] == "cosine" and r["collision"] == "trt"]
            for r in sorted(sel, key=lambda r: (-r["dx_m"], r["precision"], r["tau"])):
                base1 = next((o for o in sel if o["tau"] == 1.0 and o["dx_m"] == r["dx_m"]
                              and o["precision"] == r["precision"]), None)
                rel = f"{r['wall_s'] / base1['wall_s']:.2f}" if base1 else ""
                e = (f"{r['transit_err']:.2e}" if r["transit_err"] is not None
                     else f"{r['status']}: {short(r['reason'])}")
                L.append(f"| {r['dx_m'] * 1e6:g} | {r['precision']} | {r['tau']:g} | "
                         f"{r['steps']} | {r['wall_s']:.2f} | {rel} | {e} | {r['branch']} |")
            L.append("")
            for dx in sorted({r["dx_m"] for r in sel}, reverse=True):
                at_dx = [r for r in sel if r["dx_m"] == dx and r["precision"] == "f64"]
                one = next((r for r in at_dx if r["tau"] == 1.0 and r["transit"]), None)
                ok = [r for r in at_dx if r["transit"] is not None]
                bad = [r for r in sel if r["dx_m"] == dx and r["status"] != "completed"]
                if not one or not ok:
                    continue
                moved = max(ok, key=lambda r: abs(r["transit"] / one["transit"] - 1.0))
                finer = next((r for r in cells if r["dx_m"] == dx / 2 and r["tau"] == 1.0
                              and r["kernel"] == "cosine" and r["collision"] == "trt"
                              and r["precision"] == "f64" and r["transit"]), None)
                bad_taus = ", ".join(sorted({f"{r['tau']:g}" for r in bad}))
                L.append(f"- dx {dx * 1e6:g} um, f64: from tau {min(r['tau'] for r in ok):g} to "
                         f"{max(r['tau'] for r in ok):g} the transit velocity moves by at most "
                         f"{abs(moved['transit'] / one['transit'] - 1.0):.2e} from tau 1's "
                         f"(tau {moved['tau']:g}, {moved['wall_s'] / one['wall_s']:.2f} of its "
                         "time)"
                         + (f", against {abs(one['transit'] / finer['transit'] - 1.0):.2e} from "
                            f"halving dx" if finer else "")
                         + (f"; tau {bad_taus} stopped early ({short(bad[0]['reason'])})"
                            if bad else "")
                         + ".")

    if plot(flow, cells, os.path.join(HERE, "pareto.png")):
        L += ["", "![error against wall time](pareto.png)"]
    open(os.path.join(HERE, "pareto.md"), "w").write("\n".join(L) + "\n")
    print("\n".join(L))


if __name__ == "__main__":
    main()
