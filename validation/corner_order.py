#!/usr/bin/env python3
"""Does the observed order of the LBM flux error fall at fine dx, and is it the wall corners?

    cargo build --release
    python3 validation/corner_order.py [--jobs 2]

The bifurcations' outer wall is the union of the parent strip (10 < y < 30 um) and the big
ellipse, so at its four crossings with the strip's walls the fluid fills a corner of more than
180 degrees: a re-entrant corner, where Stokes flow is singular (velocity ~ r^lambda with
lambda < 1; Dean & Montagnon 1949, Moffatt 1964). For a functional such as a flux, a
second-order method then converges at about 2 lambda (the finite-element reference grades its
mesh at these corners for that reason). lbm_vs_fem.md saw the order fall between dx = 0.25
and 0.125 um; this script tests whether that is a real change of order, and the corners:

1. It runs the empty asymmetric case (TRT, tau = 1) to a tighter steady state (3e-2 per second)
   at eight dx from 0.5 to 0.1 um, with half-way and Bouzidi walls, and compares the parent
   flux and the flow ratio with the finest committed FEM solution (h = 0.125 um), giving the
   local orders and least-squares orders.
2. It runs, with Bouzidi walls at the same dx, two corner-free controls: the same parent strip
   with a thin elliptical island (20 x 4 um) or a round one (radius 4 um) inside it, whose
   walls are smooth everywhere. They have no FEM solution, so every geometry is also fitted
   with Q(dx) = Q_inf + C dx^p over its eight runs, which needs no reference.
3. It computes lambda for the corner's angle from the Stokes corner eigenvalue equation
   sin(lambda alpha) = -lambda sin(alpha) (the antisymmetric mode, which dominates).

Writes validation/corner_order.md and .csv; the runs go to out/corner_order/. About an hour
of two cores.
"""
import argparse
import csv
import json
import math
import os
import re
import subprocess
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
EXE = os.environ.get("RBCFLOW", os.path.join(ROOT, "target", "release", "rbcflow"))
OUT = os.path.join(ROOT, "out", "corner_order")
DXS_UM = [0.5, 0.4, 1 / 3, 0.25, 0.2, 1 / 6, 0.125, 0.1]
TOL = "3.0e-2"
# Corner-free controls: the parent strip with an island inside it (split at y = 20 um).
CONTROLS = [
    ("smooth", "thin island (ellipse 20 x 4 um, tip radius 0.8 um)", """geometry: [
        Union(Strip(y_min_m: 10.0e-6, y_max_m: 30.0e-6)),
        Difference(Ellipse(centre_m: (70.0e-6, 20.0e-6), semi_axes_m: (20.0e-6, 4.0e-6))),
    ],"""),
    ("circle", "round island (circle of radius 4 um)", """geometry: [
        Union(Strip(y_min_m: 10.0e-6, y_max_m: 30.0e-6)),
        Difference(Ellipse(centre_m: (70.0e-6, 20.0e-6), semi_axes_m: (4.0e-6, 4.0e-6))),
    ],"""),
]


def corner_lambda():
    """The fluid angle where the big ellipse leaves the strip's wall, and Stokes' lambda."""
    a, b, cy, wall = 34.0, 18.0, 20.0, 30.0
    xr = a * math.sqrt(1 - ((wall - cy) / b) ** 2)
    slope = (b * b) / (a * a) * xr / (wall - cy)
    alpha = math.pi + math.atan(slope)
    f = lambda l: math.sin(l * alpha) + l * math.sin(alpha)
    lo, hi = 0.3, 0.99
    for _ in range(200):
        m = 0.5 * (lo + hi)
        if f(lo) * f(m) <= 0:
            hi = m
        else:
            lo = m
    return math.degrees(alpha), 0.5 * (lo + hi)


def write_base(name, geometry=None):
    src = open(os.path.join(ROOT, "cases", "empty_asymmetric.ron")).read()
    src = src.replace("tolerance_per_s: 1.0e-1", f"tolerance_per_s: {TOL}")
    src = src.replace('name: "empty_asymmetric"', f'name: "{name}"')
    if geometry is not None:
        src = re.sub(r"geometry: \[.*?\n    \],", geometry, src, flags=re.S)
        src = src.replace("split_y_m: 23.0e-6", "split_y_m: 20.0e-6")
    p = os.path.join(OUT, name + ".ron")
    open(p, "w").write("// written by validation/corner_order.py\n" + src)
    return p


def sweep(name, base, boundaries, jobs):
    spec = os.path.join(OUT, name + "_sweep.ron")
    dxs = ", ".join(f"{d * 1e-6:.17e}" for d in DXS_UM)
    open(spec, "w").write(
        "// written by validation/corner_order.py\n"
        f"Sweep(base: {json.dumps(base)}, vary: (dx_m: [{dxs}], "
        f"boundary: [{', '.join(boundaries)}]))\n")
    d = os.path.join(OUT, name)
    subprocess.run([EXE, "sweep", spec, "--out", d, "--jobs", str(jobs), "--threads",
                    str(jobs)], check=True)
    return d, list(csv.DictReader(open(os.path.join(d, "index.csv"))))


def order(e1, e2, h1, h2):
    if e1 == 0 or e2 == 0:
        return float("nan")
    return math.log(abs(e1) / abs(e2)) / math.log(h1 / h2)


def lsq_order(pts):
    """Slope of ln|e| against ln dx."""
    xs = [math.log(h) for h, e in pts]
    ys = [math.log(abs(e)) for h, e in pts]
    mx, my = sum(xs) / len(xs), sum(ys) / len(ys)
    return sum((x - mx) * (y - my) for x, y in zip(xs, ys)) / sum((x - mx) ** 2 for x in xs)


def fit_power(pts):
    """Least-squares fit of Q(h) = Q_inf + C h^p to (h, Q) points: for each p on a grid, the
    linear fit of (Q_inf, C), keeping the p with the smallest residual. Returns
    (p, Q_inf, rms residual relative to Q_inf)."""
    best = None
    for i in range(50, 401):
        p = i / 100
        xs = [h ** p for h, _ in pts]
        ys = [q for _, q in pts]
        n = len(xs)
        mx, my = sum(xs) / n, sum(ys) / n
        c = sum((x - mx) * (y - my) for x, y in zip(xs, ys)) / sum((x - mx) ** 2 for x in xs)
        q0 = my - c * mx
        res = math.sqrt(sum((q0 + c * x - y) ** 2 for x, y in zip(xs, ys)) / n) / abs(q0)
        if best is None or res < best[2]:
            best = (p, q0, res)
    return best


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--jobs", type=int, default=2)
    a = ap.parse_args()
    if not os.path.exists(EXE):
        sys.exit("build first: cargo build --release")
    os.makedirs(OUT, exist_ok=True)
    angle, lam = corner_lambda()
    ref = os.path.join(HERE, "ns_reference", "asym_h0.125_profiles.csv")
    rows = []
    d, idx = sweep("asym", write_base("asym"), ["HalfWay", "Bouzidi"], a.jobs)
    for r in idx:
        if r["status"] != "completed":
            sys.exit(f"{r['case']}: {r['status']} {r['reason']}")
        c = json.loads(subprocess.run(
            [EXE, "compare", "--reference", ref, os.path.join(d, r["case"]), "--json"],
            check=True, capture_output=True, text=True).stdout)
        rows.append({"geometry": "asym", "boundary": r["boundary"],
                     "dx_um": float(r["dx_m"]) * 1e6, "wall_s": float(r["wall_s"]),
                     "parent_flux_m2_s": float(r["parent_flux_m2_s"]),
                     "flow_ratio": float(r["flow_ratio"]),
                     "parent_rel_fem": c["fluxes"]["parent_rel"],
                     "ratio_rel_fem": c["fluxes"]["flow_ratio_b"] / c["fluxes"]["flow_ratio_a"] - 1})
    for name, _, geometry in CONTROLS:
        d, idx = sweep(name, write_base(name, geometry), ["Bouzidi"], a.jobs)
        for r in idx:
            if r["status"] != "completed":
                sys.exit(f"{r['case']}: {r['status']} {r['reason']}")
            rows.append({"geometry": name, "boundary": r["boundary"],
                         "dx_um": float(r["dx_m"]) * 1e6, "wall_s": float(r["wall_s"]),
                         "parent_flux_m2_s": float(r["parent_flux_m2_s"]),
                         "flow_ratio": float(r["flow_ratio"]),
                         "parent_rel_fem": "", "ratio_rel_fem": ""})
    rows.sort(key=lambda r: (r["geometry"], r["boundary"], -r["dx_um"]))
    with open(os.path.join(HERE, "corner_order.csv"), "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)

    L = ["# The order of the flux error at fine dx: corners, and the lattice's alignment with the walls", "",
         "Generated by `cargo build --release && python3 validation/corner_order.py` "
         "(raw numbers in `corner_order.csv`; the runs go to `out/corner_order/`). "
         f"TRT, tau = 1, f64, run to a steady state of {TOL} per second (three times tighter "
         "than the shipped empty cases).", "",
         f"Where the big ellipse leaves the parent strip's walls (x = 41.7 and 98.3 um, y = 10 "
         f"and 30 um) the fluid fills a corner of {angle:.1f} degrees. Stokes flow there goes as "
         f"r^lambda with lambda = {lam:.3f} (the smallest root of sin(lambda alpha) = -lambda "
         f"sin(alpha)), so a flux computed by a second-order method would converge at about "
         f"2 lambda = {2 * lam:.2f}.", "",
         "## The asymmetric bifurcation against the FEM (h = 0.125 um)", "",
         "| walls | dx (um) | wall s | parent flux error | order | flow-ratio error | order |",
         "|---|---|---|---|---|---|---|"]
    summary = {}
    for bnd in ("halfway", "bouzidi"):
        rs = [r for r in rows if r["geometry"] == "asym" and r["boundary"] == bnd]
        prev = None
        for r in rs:
            op = orr = ""
            if prev:
                op = f"{order(prev['parent_rel_fem'], r['parent_rel_fem'], prev['dx_um'], r['dx_um']):.2f}"
                orr = f"{order(prev['ratio_rel_fem'], r['ratio_rel_fem'], prev['dx_um'], r['dx_um']):.2f}"
            L.append(f"| {bnd} | {r['dx_um']:.4g} | {r['wall_s']:.1f} | {r['parent_rel_fem']:+.3e} "
                     f"| {op} | {r['ratio_rel_fem']:+.3e} | {orr} |")
            prev = r
        coarse = [(r["dx_um"], r["parent_rel_fem"]) for r in rs if r["dx_um"] >= 0.25 - 1e-9]
        fine = [(r["dx_um"], r["parent_rel_fem"]) for r in rs if r["dx_um"] <= 0.25 + 1e-9]
        every = [(r["dx_um"], r["parent_rel_fem"]) for r in rs]
        summary[bnd] = (lsq_order(coarse), lsq_order(fine), lsq_order(every))
    L += ["", "Least-squares order of the parent-flux error (slope of ln|error| against ln dx):", "",
          "| walls | dx 0.5 to 0.25 um | dx 0.25 to 0.1 um | all eight |", "|---|---|---|---|"]
    for bnd, (c, f, e) in summary.items():
        L.append(f"| {bnd} | {c:.2f} | {f:.2f} | {e:.2f} |")
    L += ["", "## Fitted convergence, with and without the corners (Bouzidi walls)", "",
          "A least-squares fit of Q(dx) = Q_inf + C dx^p to all eight runs, needing no "
          "reference (p searched from 0.5 to 4). The corner-free controls are the parent strip "
          "with an island centred at (70, 20) um inside it: curved walls and no corners, at the "
          "same dx and settings. For the bifurcation the fitted Q_inf can be checked against "
          "the FEM's.", "",
          "| geometry | quantity | fitted order p | Q_inf | Q_inf against the FEM | rms residual |",
          "|---|---|---|---|---|---|"]
    fem = json.load(open(os.path.join(HERE, "ns_reference", "asym_h0.125.json")))
    fits = {}
    for g in ["asym"] + [c[0] for c in CONTROLS]:
        rs = [r for r in rows if r["geometry"] == g and r["boundary"] == "bouzidi"]
        qtys = [("parent flux", "parent_flux_m2_s", fem["parent"])]
        if g == "asym":  # the control's split is symmetric: its flow ratio is 2 throughout
            qtys.append(("flow ratio", "flow_ratio", fem["flow_ratio"]))
        for qty, key, ref_v in qtys:
            p, q0, res = fit_power([(r["dx_um"], r[key]) for r in rs])
            label = dict((c[0], c[1]) for c in CONTROLS).get(g, "the asymmetric bifurcation")
            if not 0.5 < p < 4.0:
                # The best p is at the end of the searched range: no power law fits.
                fits[(g, qty)] = None
                L.append(f"| {label} | {qty} | no fit (best p at the search bound {p:.2f}) "
                         f"| | | {res:.1e} |")
                continue
            fits[(g, qty)] = p
            vs = f"{q0 / ref_v - 1:+.1e}" if g == "asym" else ""
            L.append(f"| {label} | {qty} | {p:.2f} | {q0:.6e} | {vs} | {res:.1e} |")
    # Per dx: the bifurcation's Bouzidi error against the FEM, and each control's change of
    # flux from the previous dx (which needs no reference: a sequence that converges
    # monotonically changes with one sign).
    L += ["", "Per dx, Bouzidi walls: the bifurcation's parent-flux error against the FEM, and "
          "each control's parent flux relative to the previous dx's (no reference needed; a "
          "sequence that converges monotonically changes with one sign throughout).", "",
          "| dx (um) | the asymmetric bifurcation, error | "
          + " | ".join(f"{c[1]}, change" for c in CONTROLS) + " |",
          "|---|---|" + "---|" * len(CONTROLS)]
    scatter, changes = {}, {}
    for dx in DXS_UM:
        cells = []
        for g in ["asym"] + [c[0] for c in CONTROLS]:
            rs = [r for r in rows if r["geometry"] == g and r["boundary"] == "bouzidi"]
            at = [k for k, r in enumerate(rs) if abs(r["dx_um"] - dx) < 1e-9]
            if not at:
                cells.append("")
                continue
            k = at[0]
            if g == "asym":
                e = rs[k]["parent_rel_fem"]
                scatter.setdefault(g, []).append((dx, e))
                cells.append(f"{e:+.3e}")
            elif k == 0:
                cells.append("")
            else:
                ch = rs[k]["parent_flux_m2_s"] / rs[k - 1]["parent_flux_m2_s"] - 1
                changes.setdefault(g, []).append(ch)
                cells.append(f"{ch:+.2e}")
        L.append(f"| {dx:.4g} | " + " | ".join(cells) + " |")

    def rough(pts):
        """Orders between successive dx: (lowest, highest), and how often the error grew."""
        o = [order(a[1], b[1], a[0], b[0]) for a, b in zip(pts, pts[1:])]
        return min(o), max(o), sum(1 for a, b in zip(pts, pts[1:]) if abs(b[1]) >= abs(a[1]))

    L += ["", "## Finding", ""]
    hb, bz, ball = summary["halfway"][1], summary["bouzidi"][1], summary["bouzidi"][2]
    lo, hi, grew = rough(scatter["asym"])
    hw = [(r["dx_um"], r["parent_rel_fem"]) for r in rows
          if r["geometry"] == "asym" and r["boundary"] == "halfway"]
    hlo, hhi, hgrew = rough(hw)
    L.append(f"- In the bifurcation the Bouzidi error does not fall smoothly with dx: between "
             f"successive dx its local order runs from {lo:.2f} to {hi:.2f}, and {grew} of the "
             f"7 refinements {'leaves' if grew == 1 else 'leave'} it as large or larger. Its "
             f"least-squares order is {bz:.2f} over dx = 0.25 to 0.1 um and {ball:.2f} over all "
             f"eight. Half-way walls give {hb:.2f} below 0.25 um (first order), with local orders "
             f"from {hlo:.2f} to {hhi:.2f} and {hgrew} of 7 refinements not reducing the error.")
    L.append(f"- The order 1.15-1.44 that lbm_vs_fem.md reports between 0.25 and 0.125 um is one "
             "draw from that scatter: 0.125 um happens to sit high and 0.1 um low (local order "
             f"{order(scatter['asym'][-2][1], scatter['asym'][-1][1], 0.125, 0.1):.2f} between "
             "them). Three dx in the ratio 2 cannot tell such scatter from a change of order.")
    ctrl = []
    for g, label, _ in CONTROLS:
        ch = changes[g]
        flips = sum(1 for a, b in zip(ch, ch[1:]) if (a > 0) != (b > 0))
        fp = fits[(g, "parent flux")]
        fit_s = f"fitted p = {fp:.2f}" if fp is not None else "no power law fits"
        ctrl.append(f"the {label} " + ("converges monotonically" if flips == 0 else
                    f"does not converge monotonically (its change switches sign {flips} times)")
                    + f", {fit_s}")
    L.append("- Without corners: " + "; ".join(ctrl) + ". So the lattice's alignment with a "
             "curved wall alone can make the Bouzidi flux scatter from one dx to the next; no "
             "corner is needed for that.")
    pa = fits[("asym", "parent flux")]
    L.append(f"- The corners' 2 lambda = {2 * lam:.2f} against what is measured: the "
             f"bifurcation's least-squares orders ({bz:.2f} below 0.25 um, {ball:.2f} over all "
             "eight" + (f"; fitted without the FEM, p = {pa:.2f}" if pa is not None else "")
             + ") lie between it and Bouzidi's nominal 2. The corners may contribute, but at "
             "these dx their share cannot be told from the scatter; a finer or corner-graded "
             "study would be needed, which a uniform lattice cannot give cheaply.")
    open(os.path.join(HERE, "corner_order.md"), "w").write("\n".join(L) + "\n")
    print("\n".join(L))


if __name__ == "__main__":
    main()
