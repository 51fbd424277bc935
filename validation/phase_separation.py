#!/usr/bin/env python3
"""The phase-separation law of 2D red cells: FQE against FQB over many passages.

    cargo build --release && python3 validation/phase_separation.py [--jobs 2]
    python3 validation/phase_separation.py --fine --hct 0.2 --deltas 3   # dx = 0.25 um

The paper's bifurcation (140 x 40 um periodic box, parent 20 um wide) with the island's centre
moved to y = 20 + delta um, delta = 0, 1, 2, 3 (the paper's asymmetric case), 4, 5: branch
widths 10 - delta (upper) and 10 + delta um (lower) at x = 70 um. Each is filled with a
suspension of the paper's healthy cells (s* = 0.481, k_b = 3e-13 J over a 1 cm depth, 76
nodes, contact on) packed to a 2D tube hematocrit of 10, 20 and 30 % (long axes within 30
degrees of the flow, seed 1), and run at the shipped drive (1.2e6 Pa/m), TRT, until
300 passages through x = 70 um have been measured after every cell's first lap
(`stop: MeasuredPassages`). The runs' `partition` objects give FQE (share of passages) with
its 95 % batch-means interval, FQB (time-averaged share of the branch flow), and the discharge
(HD) and tube (HT) hematocrits of the parent and of each branch (docs/model.md, "The steady
partition over many passages").

Coarse by default: dx = 0.5 um and tau = 2.5 (the shipped tau = 3 is validated at dx = 0.25
um; at 0.5 um it blows up, Mach > 0.3 within 0.15 ms, once the packed cells reach 25 %, while
2.5 holds; the time step, (tau - 1/2) dx^2 / (3 nu), is still 3.3 times the shipped one).
`--fine` runs the shipped resolution (dx = 0.25 um) for the
points picked by `--hct` and `--deltas` and sets them beside the coarse ones. Writes
validation/phase_separation.md, .csv and .png (and phase_separation_fine.csv with --fine).
Runs are kept in out/studies/phase_separation/ and reused by a later call of the same build.
"""
import argparse
import math
import os
import re
import time

import common as C

DELTAS = [0, 1, 2, 3, 4, 5]
HCTS = [0.1, 0.2, 0.3]
PASSAGES = 300
DF_UM = 20.0
COARSE_DX, FINE_DX = 0.5e-6, 0.25e-6
# tau at each dx. The shipped tau = 3 is validated at dx = 0.25 um; at dx = 0.5 um it blows up
# (Mach > 0.3 within 0.15 ms) once packed cells reach 25 % hematocrit, and tau = 2.5 holds.
TAU = {COARSE_DX: 2.5, FINE_DX: 3.0}


def case_text(delta, hct, dx_m, passages=PASSAGES, seed=1):
    """The asymmetric shipped case with the island at 20 + delta um and a packed suspension."""
    t = C.shipped("asym_hct44")
    yc = 20.0 + delta
    t = C.replace_once(t, 'name: "asym_hct44"', f'name: "ps_d{delta}_h{hct}_dx{dx_m * 1e6}"')
    t = C.replace_once(t, "dx_m: 0.25e-6, tau: 3.0", f"dx_m: {dx_m:e}, tau: {TAU[dx_m]}")
    t = C.replace_once(t, "centre_m: (70.0e-6, 23.0e-6)", f"centre_m: (70.0e-6, {yc}e-6)")
    t = C.replace_once(t, "split_y_m: 23.0e-6", f"split_y_m: {yc}e-6")
    t = re.sub(r"stop: AllCellsPassed\([^)]*\)",
               f"stop: MeasuredPassages(count: {passages}, max_time_s: 0.3)", t)
    t = re.sub(r"output: \(.*\),\n", "output: (),\n", t)
    t = "\n".join(l for l in t.splitlines() if not l.lstrip().startswith("//")) + "\n"
    t = (f"// Phase-separation study (validation/phase_separation.py): the paper's bifurcation with\n"
         f"// the island at y = {yc} um, a suspension packed to Hct {hct}, until {passages}\n"
         f"// passages are measured after every cell's first lap. SI units.\n") + t
    start = t.index("    cells: (")
    cells = ("    cells: (\n        kernel: Cosine,\n"
             "        contact: (enabled: true, range_m: 0.5e-6, strength_n_m: 1.0e-5),\n"
             f"        suspension: (hematocrit: {hct}, reduced_area: 0.481, seed: {seed},\n"
             "                     max_tilt_deg: 30.0,\n"
             "                     k_b: Slab(energy_j: 3.0e-13, depth_m: 1.0e-2)),\n"
             "    ),\n)\n")
    return t[:start] + cells


def logit(p):
    return math.log(p / (1.0 - p))


def law(fqb, x0, a, b):
    """The Pries-Secomb logit form: FQE(FQB) with cut-off X0, asymmetry A and slope B."""
    if fqb <= x0:
        return 0.0
    if fqb >= 1.0 - x0:
        return 1.0
    z = a + b * logit((fqb - x0) / (1.0 - 2.0 * x0))
    return 1.0 / (1.0 + math.exp(-z))


def geometry_factor(da, db):
    r2 = (da / db) ** 2
    return (r2 - 1.0) / (r2 + 1.0)


def pries_secomb(hd, da, db, df=DF_UM):
    """Pries & Secomb (2005): X0, A, B for a branch of diameter da beside db, parent df (um)."""
    k = (1.0 - hd) / df
    return 0.964 * k, -13.29 * geometry_factor(da, db) * k, 1.0 + 6.98 * k


def solve3(m, v):
    """Solve the 3 x 3 system m x = v (Gaussian elimination with pivoting)."""
    a = [row[:] + [v[i]] for i, row in enumerate(m)]
    for c in range(3):
        p = max(range(c, 3), key=lambda r: abs(a[r][c]))
        a[c], a[p] = a[p], a[c]
        if abs(a[c][c]) < 1e-300:
            raise ZeroDivisionError
        for r in range(3):
            if r != c:
                f = a[r][c] / a[c][c]
                a[r] = [x - f * y for x, y in zip(a[r], a[c])]
    return [a[i][3] / a[i][i] for i in range(3)]


def inverse3(m):
    cols = [solve3(m, [1.0 if i == j else 0.0 for i in range(3)]) for j in range(3)]
    return [[cols[j][i] for j in range(3)] for i in range(3)]


def fit(points, symmetric=False):
    """Weighted least squares of the logit form, in FQE itself (so that FQE = 0 or 1 counts),
    to points (fqb, fqe, sigma, g) with A = a g, g the branch's geometry factor (a = 0 with
    `symmetric`). Returns (x0, a, b), their standard errors (None where the data do not
    determine one) and the reduced chi^2; Levenberg-Marquardt."""
    def model(p, q):
        x0, a, b = p
        return law(q[0], x0, 0.0 if symmetric else a * q[3], b)

    def chi2(p):
        return sum(((q[1] - model(p, q)) / q[2]) ** 2 for q in points)

    best = None
    for x0 in (0.02, 0.08, 0.15):
        p, lam = [x0, 0.0, 2.0], 1e-3
        c = chi2(p)
        for _ in range(200):
            j = []
            for q in points:
                row = []
                for k in range(3):
                    h = 1e-6 * max(1.0, abs(p[k]))
                    pp = p[:]
                    pp[k] += h
                    row.append((model(pp, q) - model(p, q)) / h / q[2])
                j.append(row)
            r = [(q[1] - model(p, q)) / q[2] for q in points]
            jtj = [[sum(j[n][i] * j[n][k] for n in range(len(points))) for k in range(3)]
                   for i in range(3)]
            jtr = [sum(j[n][i] * r[n] for n in range(len(points))) for i in range(3)]
            if symmetric:
                # a is not a parameter: keep it at 0.
                for k in range(3):
                    jtj[1][k] = jtj[k][1] = 0.0
                jtj[1][1], jtr[1] = 1.0, 0.0
            try:
                d = solve3([[jtj[i][k] * (1 + lam if i == k else 1) for k in range(3)]
                            for i in range(3)], jtr)
            except ZeroDivisionError:
                break
            t = [p[0] + d[0], p[1] + d[1], p[2] + d[2]]
            t[0] = min(max(t[0], 0.0), 0.45)
            t[2] = max(t[2], 0.05)
            ct = chi2(t)
            if ct < c:
                done = c - ct < 1e-10 * max(c, 1e-30)
                p, c, lam = t, ct, lam * 0.3
                if done:
                    break
            else:
                lam *= 10
                if lam > 1e12:
                    break
        if best is None or c < best[1]:
            best = (p, c, jtj)
    p, c, jtj = best
    dof = max(len(points) - (2 if symmetric else 3), 1)
    red = c / dof
    try:
        cov = inverse3(jtj)
        err = [math.sqrt(max(cov[i][i], 0.0) * max(red, 1.0)) for i in range(3)]
    except ZeroDivisionError:
        err = [None] * 3
    # A parameter whose column of the Jacobian vanishes (X0 on a kink of the data, with no
    # point between 0 and 1 near it) has no meaningful error: say so.
    err = [None if (e is None or e < 1e-4 or not math.isfinite(e)) else e for e in err]
    if symmetric:
        err[1] = None
    return p, err, red


def plot(rows, fits, fine_rows, path):
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return False
    fig, axs = plt.subplots(2, 2, figsize=(11, 9))
    ax = axs[0][0]
    ax.plot([0, 1], [0, 1], color="0.6", lw=0.8, ls=":", label="FQE = FQB")
    colours = {h: f"C{k}" for k, h in enumerate(HCTS)}
    for h in HCTS:
        rs = [r for r in rows if r["hct_target"] == h and r["fqe_upper"] is not None]
        if not rs:
            continue
        col = colours[h]
        for side, m in (("upper", "o"), ("lower", "s")):
            xs = [r[f"fqb_{side}"] for r in rs]
            ys = [r[f"fqe_{side}"] for r in rs]
            lo = [r[f"fqe_{side}"] - r[f"ci_{side}"][0] for r in rs]
            hi = [r[f"ci_{side}"][1] - r[f"fqe_{side}"] for r in rs]
            ax.errorbar(xs, ys, yerr=[lo, hi], fmt=m, color=col, ms=5, capsize=2,
                        mfc=col if side == "upper" else "white",
                        label=f"Hct {h * 100:.0f} % ({side})")
        hd = sum(r["hd_parent"] for r in rs) / len(rs)
        q = [k / 400 for k in range(1, 400)]
        x0, _, b = pries_secomb(hd, 10.0, 10.0)
        ax.plot(q, [law(v, x0, 0.0, b) for v in q], color=col, lw=0.9, ls="--")
        for r in rs:
            for side in ("upper", "lower"):
                da, db = r[f"width_{side}_um"], r[f"width_{'lower' if side == 'upper' else 'upper'}_um"]
                x0, a, b = pries_secomb(r["hd_parent"], da, db)
                ax.plot([r[f"fqb_{side}"]], [law(r[f"fqb_{side}"], x0, a, b)], marker="x",
                        color=col, ms=6, ls="none")
        f = fits.get(h)
        if f:
            (x0, a, b), _, _ = f
            ax.plot(q, [law(v, x0, 0.0, b) for v in q], color=col, lw=1.4)
    ax.set_xlabel("FQB (share of the branch flow)")
    ax.set_ylabel("FQE (share of the cells' passages)")
    ax.set_title("phase separation, dx = 0.5 um: points with 95 % batch-means intervals;\n"
                 "solid: our fit of the A = 0 form; dashed: Pries-Secomb 2005 (A = 0); x: 2005 law at "
                 "each point", fontsize=8)
    ax.legend(fontsize=6, ncol=2, loc="upper left")
    ax.grid(alpha=0.3)
    ax.set_xlim(0, 1)
    ax.set_ylim(-0.02, 1.02)

    ax = axs[0][1]
    for h in HCTS:
        rs = [r for r in rows if r["hct_target"] == h and r["ht_over_hd"] is not None]
        ax.plot([r["ht_parent"] * 100 for r in rs], [r["ht_over_hd"] for r in rs], "o",
                color=colours[h], label=f"Hct {h * 100:.0f} %")
    ax.axhline(1.0, color="0.6", lw=0.8, ls=":")
    ax.set_xlabel("parent tube hematocrit HT (%)")
    ax.set_ylabel("HT / HD in the parent")
    ax.set_title("Fahraeus effect (one point per geometry)", fontsize=9)
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)

    ax = axs[1][0]
    for h in HCTS:
        rs = [r for r in rows if r["hct_target"] == h and r["hd_parent"]]
        for side, m in (("upper", "o"), ("lower", "s")):
            pts = [(r[f"fqb_{side}"], r[f"hd_{side}"] / r["hd_parent"]) for r in rs
                   if r[f"hd_{side}"] is not None]
            ax.plot([p[0] for p in pts], [p[1] for p in pts], m, color=colours[h],
                    mfc=colours[h] if side == "upper" else "white",
                    label=f"Hct {h * 100:.0f} % ({side})")
    ax.axhline(1.0, color="0.6", lw=0.8, ls=":")
    ax.set_xlabel("FQB")
    ax.set_ylabel("HD branch / HD parent")
    ax.set_title("Zweifach-Fung effect", fontsize=9)
    ax.legend(fontsize=6, ncol=2)
    ax.grid(alpha=0.3)

    ax = axs[1][1]
    rs = sorted([r for r in rows if r["delta_um"] == 3 and r["fqe_lower"] is not None],
                key=lambda r: r["ht_parent"])
    ax.errorbar([r["hct_packed"] * 100 for r in rs], [r["fqe_lower"] * 100 for r in rs],
                yerr=[[(r["fqe_lower"] - r["ci_lower"][0]) * 100 for r in rs],
                      [(r["ci_lower"][1] - r["fqe_lower"]) * 100 for r in rs]],
                fmt="s-", capsize=2, label="all passages, steady suspension (dx 0.5 um)")
    first = first_passage_rows()
    if first:
        ax.plot([r[0] * 100 for r in first], [r[1] * 100 for r in first], "o--",
                label="first passage, the paper's cell files (dx 0.25 um)")
    if fine_rows:
        fr = [r for r in fine_rows if r["delta_um"] == 3 and r["fqe_lower"] is not None]
        ax.plot([r["hct_packed"] * 100 for r in fr], [r["fqe_lower"] * 100 for r in fr], "D",
                color="k", label="all passages, dx 0.25 um")
    ax.set_xlabel("Hct (%)")
    ax.set_ylabel("separation efficiency (%)")
    ax.set_title("the paper's Fig. 9b quantity at delta = 3 um", fontsize=9)
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    return True


def first_passage_rows():
    """(Hct, separation efficiency) of the asymmetric first-passage runs (hematocrit.csv)."""
    p = os.path.join(C.HERE, "hematocrit.csv")
    if not os.path.exists(p):
        return []
    import csv
    out = []
    for r in csv.DictReader(open(p)):
        if r["geometry"] == "asym" and r["separation_efficiency"]:
            out.append((float(r["hct"]), float(r["separation_efficiency"])))
    return out


def row_of(delta, hct, dx_m, s):
    p = s.get("partition") or {}
    c = s.get("cells") or {}

    def h(sec, k):
        return (p.get(sec) or {}).get(k)

    ci = p.get("fqe_upper_ci95")
    fqe_u = p.get("fqe_upper")
    return {
        "delta_um": delta, "hct_target": hct, "dx_um": dx_m * 1e6,
        "hct_packed": c.get("hematocrit"), "cells": c.get("count"),
        "status": s["status"], "reason": s["reason"], "time_s": s["time_s"],
        "wall_s": round(s["wall_s"], 1),
        "width_upper_um": 10.0 - delta, "width_lower_um": 10.0 + delta,
        "passages": p.get("passages"), "upper": p.get("upper"), "lower": p.get("lower"),
        "batches": p.get("batches"), "window_start_s": p.get("window_start_s"),
        "fqe_upper": fqe_u, "fqe_lower": p.get("fqe_lower"),
        "ci_upper": ci if ci else [fqe_u, fqe_u] if fqe_u is not None else None,
        "ci_lower": [1 - ci[1], 1 - ci[0]] if ci else
        [1 - fqe_u, 1 - fqe_u] if fqe_u is not None else None,
        "fqb_upper": p.get("fqb_upper"), "fqb_lower": p.get("fqb_lower"),
        "hd_parent": h("parent", "discharge"), "ht_parent": h("parent", "tube"),
        "ht_over_hd": h("parent", "tube_over_discharge"),
        "hd_upper": h("upper_branch", "discharge"), "ht_upper": h("upper_branch", "tube"),
        "hd_lower": h("lower_branch", "discharge"), "ht_lower": h("lower_branch", "tube"),
        "max_stretch": c.get("max_stretch"), "area_drift_max_rel": c.get("area_drift_max_rel"),
    }


def runs(deltas, hcts, dx_m, jobs, tag):
    work = []
    for d in deltas:
        for h in hcts:
            def f(d=d, h=h):
                s = C.run(f"phase_separation/{tag}/d{d}_h{h}", case_text(d, h, dx_m))
                return row_of(d, h, dx_m, s)
            # The fewer the cells, the more laps: low hematocrits run longest.
            f.est = 1.0 / h
            work.append(f)
    return C.pool(jobs, work)


def fmt(v, spec=".3f"):
    return "" if v is None else format(v + 0.0, spec).replace("-0.000", "0.000")


def csv_rows(rows):
    out = []
    for r in rows:
        r = dict(r)
        for k in ("ci_upper", "ci_lower"):
            v = r.pop(k)
            r[f"{k}_low"], r[f"{k}_high"] = (v if v else (None, None))
        out.append(r)
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--fine", action="store_true",
                    help="also run the points of --hct and --deltas at dx = 0.25 um")
    ap.add_argument("--hct", type=float, nargs="*", default=None,
                    help="hematocrits of the --fine runs (default: 0.2)")
    ap.add_argument("--deltas", type=int, nargs="*", default=None,
                    help="deltas of the --fine runs (default: all)")
    a = ap.parse_args()
    C.need_binary()
    t0 = time.monotonic()
    rows = runs(DELTAS, HCTS, COARSE_DX, a.jobs, "dx0.5")
    coarse_wall = time.monotonic() - t0
    coarse_run_wall = sum(r["wall_s"] for r in rows)
    fine_rows, fine_wall = [], None
    if a.fine:
        t1 = time.monotonic()
        fine_rows = runs(a.deltas if a.deltas is not None else DELTAS,
                         a.hct if a.hct is not None else [0.2], FINE_DX, a.jobs, "dx0.25")
        fine_wall = time.monotonic() - t1
        C.write_csv(os.path.join(C.HERE, "phase_separation_fine.csv"), csv_rows(fine_rows))
    elif os.path.exists(os.path.join(C.HERE, "phase_separation_fine.csv")):
        import csv
        for r in csv.DictReader(open(os.path.join(C.HERE, "phase_separation_fine.csv"))):
            num = {k: (float(v) if v not in ("", "None") and k not in ("status", "reason")
                       else None if v in ("", "None") else v) for k, v in r.items()}
            num["ci_upper"] = [num.pop("ci_upper_low"), num.pop("ci_upper_high")]
            num["ci_lower"] = [num.pop("ci_lower_low"), num.pop("ci_lower_high")]
            num["delta_um"] = int(num["delta_um"])
            fine_rows.append(num)
    C.write_csv(os.path.join(C.HERE, "phase_separation.csv"), csv_rows(rows))

    fits, sym_fits = {}, {}
    for h in HCTS:
        pts = []
        for r in rows:
            if r["hct_target"] != h or r["fqe_upper"] is None or r["fqb_upper"] is None:
                continue
            n = max(r["passages"] or 1, 1)
            for side in ("upper", "lower"):
                ci = r[f"ci_{side}"]
                p = r[f"fqe_{side}"]
                # The batch-means interval as a standard error, floored at the binomial one of
                # half a passage so that an all-or-nothing point does not get infinite weight.
                sig = max((ci[1] - ci[0]) / (2 * 1.96), math.sqrt(max(p * (1 - p), 0.25 / n) / n))
                other = "lower" if side == "upper" else "upper"
                g = geometry_factor(r[f"width_{side}_um"], r[f"width_{other}_um"])
                pts.append((r[f"fqb_{side}"], p, sig, g))
        if len(pts) >= 4:
            fits[h] = fit(pts)
            sym_fits[h] = fit(pts, symmetric=True)

    L = ["# The phase-separation law of 2D red cells: FQE against FQB", "",
         "Generated by `cargo build --release && python3 validation/phase_separation.py` "
         f"(raw numbers in `phase_separation.csv`, plot in `phase_separation.png`), build "
         f"{C.source_digest_cached()}, commit {C.git_head()}.", "",
         "The paper's bifurcation (periodic 140 x 40 um box, parent 20 um) with the island's "
         "centre at y = 20 + delta um: branch widths 10 - delta (upper) and 10 + delta um "
         "(lower) at x = 70 um. Suspensions of the paper's healthy cells (s* = 0.481, k_b = "
         "3e-13 J over 1 cm, 76 nodes, contact 0.5 um / 1e-5 N/m) packed to 10, 20 and 30 % "
         "2D tube hematocrit (long axes within 30 degrees of the flow, seed 1), shipped drive "
         "1.2e6 Pa/m, TRT, dx = 0.5 um and tau = 2.5 (the shipped tau = 3 blows up at this dx once "
         "packed cells reach 25 %; see the script's header); each run until 300 passages through x = 70 um "
         "were measured after every cell's first lap (`stop: MeasuredPassages(count: 300)`). "
         "FQE: share of the passages; its 95 % interval: batch means over laps (batches of "
         "one mean lap, Student t). FQB: the time-averaged share of the branch flow with the "
         "cells present. HD: cell area carried through the station over blood carried; HT: "
         "mean cell area inside the section (exact polygon clipping) over its fluid area. "
         "Definitions: docs/model.md, \"The steady partition over many passages\".", "",
         "| delta (um) | widths up/low (um) | Hct packed | cells | passages (batches) | "
         "FQB upper | FQE upper [95 %] | HD parent | HT parent | HT/HD | HD up / HD parent | "
         "HD low / HD parent | t (ms) | wall (s) |",
         "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in sorted(rows, key=lambda r: (r["hct_target"], r["delta_um"])):
        ci = r["ci_upper"]
        hp = r["hd_parent"]
        L.append(
            f"| {r['delta_um']} | {r['width_upper_um']:.0f}/{r['width_lower_um']:.0f} | "
            f"{fmt(r['hct_packed'] and r['hct_packed'] * 100, '.1f')} % | {r['cells']} | "
            f"{r['passages']} ({r['batches']}) | {fmt(r['fqb_upper'])} | "
            f"{fmt(r['fqe_upper'])} [{fmt(ci and ci[0])}, {fmt(ci and ci[1])}] | "
            f"{fmt(hp)} | {fmt(r['ht_parent'])} | {fmt(r['ht_over_hd'])} | "
            f"{fmt(r['hd_upper'] / hp if hp and r['hd_upper'] is not None else None)} | "
            f"{fmt(r['hd_lower'] / hp if hp and r['hd_lower'] is not None else None)} | "
            f"{r['time_s'] * 1e3:.1f} | {r['wall_s']:.0f} |")
    bad = [r for r in rows if r["status"] != "completed" or r["reason"] != "passages_measured"]
    if bad:
        L += ["", "Runs that did not reach 300 measured passages: "
              + ", ".join(f"delta {r['delta_um']} Hct {r['hct_target']}: {r['status']} "
                          f"({r['reason']})" for r in bad) + "."]
    L += ["", "## The logit fit beside Pries-Secomb (2005)", "",
          "Fitted per hematocrit to both branches of every geometry, in FQE itself (weights from "
          "the intervals), with the law's form: FQE = 0 below FQB = X0, 1 above 1 - X0, and "
          "logit FQE = A + B logit((FQB - X0)/(1 - 2 X0)) between, A = a ((Da/Db)^2 - 1)/"
          "((Da/Db)^2 + 1) for a branch of width Da beside Db (so that A changes sign between "
          "the two branches, as the law's). The Pries-Secomb 2005 values are for DF = 20 um "
          "and the measured parent HD, Da/Db at delta = 3 (7/13 um for the upper branch). "
          "Standard errors from the fit's covariance, scaled by the reduced chi^2 when it "
          "exceeds 1.", "",
          "| Hct | form | HD parent | X0 (fit) | B (fit) | a (fit) | A at delta 3 (fit) | reduced "
          "chi^2 | X0 (2005) | B (2005) | A at delta 3 (2005) |",
          "|---|---|---|---|---|---|---|---|---|---|---|"]
    g3 = geometry_factor(7.0, 13.0)

    def pm(v, e, spec):
        return f"{v:{spec}} +- " + ("undetermined" if e is None else f"{e:{spec}}")

    for h in HCTS:
        rs = [r for r in rows if r["hct_target"] == h and r["hd_parent"]]
        if h not in fits or not rs:
            continue
        hd = sum(r["hd_parent"] for r in rs) / len(rs)
        px0, pa, pb = pries_secomb(hd, 7.0, 13.0)
        for form, fr in (("A = a g", fits[h]), ("A = 0", sym_fits[h])):
            (x0, a_, b), (ex0, ea, eb), red = fr
            a_txt = pm(a_, ea, ".2f") if form != "A = 0" else "0 (fixed)"
            a3 = (pm(a_ * g3, None if ea is None else abs(ea * g3), ".2f")
                  if form != "A = 0" else "0")
            L.append(f"| {h * 100:.0f} % | {form} | {hd:.3f} | {pm(x0, ex0, '.3f')} | "
                     f"{pm(b, eb, '.2f')} | {a_txt} | {a3} | {red:.2f} | "
                     f"{px0:.3f} | {pb:.3f} | {pa:.3f} |")
    L += ["", "The 2005 law is a fit to 3D in-vivo networks (rat mesentery, vessels of 3 to 50 "
          "um): in a 2D channel the cells are long discs between plates and the flow is per "
          "unit depth, so the comparison is qualitative: whether the 2D curve has the law's "
          "shape (a cut-off X0, a sigmoid steeper than the identity, the low-flow branch "
          "starved of cells), not whether its numbers match."]

    # Fig. 9b: the separation efficiency at the paper's geometry, from passages.
    L += ["", "## The paper's Fig. 9b quantity at delta = 3 um", "",
          "Separation efficiency: the share of the cells' passages that took the branch with "
          "the larger flux (the lower one), here FQE lower in the steady suspension, beside the "
          "first passage of the paper's cell files (validation/hematocrit.md, dx = 0.25 um).",
          "", "| source | Hct | separation efficiency | cells | passages |", "|---|---|---|---|---|"]
    for r in sorted([r for r in rows if r["delta_um"] == 3], key=lambda r: r["hct_target"]):
        ci = r["ci_lower"]
        L.append(f"| all passages, dx 0.5 um | {fmt(r['hct_packed'] * 100, '.1f')} % | "
                 f"{fmt(r['fqe_lower'] and r['fqe_lower'] * 100, '.1f')} % "
                 f"[{fmt(ci and ci[0] * 100, '.1f')}, {fmt(ci and ci[1] * 100, '.1f')}] | "
                 f"{r['cells']} | {r['passages']} |")
    for hct, se in first_passage_rows():
        L.append(f"| first passage, the paper's files, dx 0.25 um | {hct * 100:.1f} % | "
                 f"{se * 100:.1f} % | | one each |")

    if fine_rows:
        L += ["", "## The shipped resolution: dx = 0.25 um against 0.5 um", "",
              "`python3 validation/phase_separation.py --fine"
              + (f" --hct {' '.join(str(h) for h in a.hct)}" if a.fine and a.hct else "")
              + (f" --deltas {' '.join(str(d) for d in a.deltas)}" if a.fine and a.deltas else "")
              + "` runs these points again at dx = 0.25 um.", "",
              "| delta | Hct | FQB upper 0.5 / 0.25 | FQE upper 0.5 / 0.25 [95 % at 0.25] | "
              "HD parent 0.5 / 0.25 | HT/HD 0.5 / 0.25 | wall (s) 0.5 / 0.25 |",
              "|---|---|---|---|---|---|---|"]
        for fr in fine_rows:
            cr = next((r for r in rows if r["delta_um"] == fr["delta_um"]
                       and r["hct_target"] == fr["hct_target"]), None)
            if not cr:
                continue
            ci = fr["ci_upper"]
            L.append(f"| {fr['delta_um']} | {fr['hct_target'] * 100:.0f} % | "
                     f"{fmt(cr['fqb_upper'])} / {fmt(fr['fqb_upper'])} | "
                     f"{fmt(cr['fqe_upper'])} / {fmt(fr['fqe_upper'])} "
                     f"[{fmt(ci and ci[0])}, {fmt(ci and ci[1])}] | "
                     f"{fmt(cr['hd_parent'])} / {fmt(fr['hd_parent'])} | "
                     f"{fmt(cr['ht_over_hd'])} / {fmt(fr['ht_over_hd'])} | "
                     f"{cr['wall_s']:.0f} / {fr['wall_s']:.0f} |")
        fw = [fr["wall_s"] for fr in fine_rows if fr.get("wall_s")]
        pairs = [(fr, next((r for r in rows if r["delta_um"] == fr["delta_um"]
                            and r["hct_target"] == fr["hct_target"]), None)) for fr in fine_rows]
        inside = all(cr and fr["ci_upper"] and fr["ci_upper"][0] <= cr["fqe_upper"]
                     <= fr["ci_upper"][1] for fr, cr in pairs)
        worst = max((abs(fr[k] / cr[k] - 1) for fr, cr in pairs if cr
                     for k in ("fqb_upper", "hd_parent", "ht_over_hd") if cr[k] and fr[k]),
                    default=float("nan"))
        if fw:
            L.append(f"\n- At dx = 0.25 um (tau = 3, the shipped settings) a point took "
                     f"{min(fw):.0f}-{max(fw):.0f} s of run wall time on one thread, against "
                     "the coarse runs' in the table. The coarse FQE lies "
                     + ("inside" if inside else "outside") + " the fine runs' 95 % intervals"
                     f"; FQB, HD and HT/HD differ by at most {worst * 100:.1f} %.")

    slow = max(rows, key=lambda r: r["wall_s"])
    L += ["", "## Cost", "",
          f"- The coarse study: {len(rows)} runs, {coarse_run_wall:.0f} s of run wall time in "
          f"all ({coarse_run_wall / 60:.0f} minutes): about {coarse_run_wall / 2 / 60:.0f} "
          "minutes of wall time two at a time with one thread each (this call took "
          f"{coarse_wall:.0f} s; 0 when every run was reused from an earlier call of the same "
          "build). The wall times are those of the machine as it was, shared or not; each "
          "run's case is kept in out/studies/phase_separation/ and `rbcflow run` times it "
          "alone.",
          "- What sets it: a point needs 300 / cells laps after the warm-up, and the warm-up "
          "waits for the slowest cell's first lap (a cell that sits on the island's apex holds "
          f"every other back: the longest run, delta {slow['delta_um']} at Hct "
          f"{slow['hct_target'] * 100:.0f} %, opened its window at "
          f"{(slow['window_start_s'] or 0) * 1e3:.0f} ms of {slow['time_s'] * 1e3:.0f}). At 10 % "
          "each point is about 12 laps of 25 cells, at 30 % four laps of 74 cells with three "
          "times the immersed-boundary work per step."]
    if plot(rows, sym_fits, fine_rows, os.path.join(C.HERE, "phase_separation.png")):
        L += ["", "![FQE against FQB](phase_separation.png)"]
    open(os.path.join(C.HERE, "phase_separation.md"), "w").write("\n".join(L) + "\n")
    print("\n".join(L))


if __name__ == "__main__":
    main()
