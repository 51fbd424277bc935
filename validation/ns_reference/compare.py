#!/usr/bin/env python3
"""Compare the rbcflow LBM steady flow in the empty bifurcations with the FEM reference.

    python3 validation/ns_reference/compare.py [--dx 0.5e-6 0.25e-6] [--fine] [--threads 1]
                                               [--lbm-dir DIR] [--rerun]

Reads the FEM results written by solve.py ({sym,asym}_h*.json, *_solution.npz) next to this
file. For each geometry and lattice spacing it reuses DIR/{sym,asym}_dx{DX}/summary.json and
profiles.csv if they are there, and otherwise runs

    target/release/rbcflow run cases/empty_{symmetric,asymmetric}.ron --out DIR/... --quiet
                               --force --dx DX --threads N

(--fine adds dx = 0.125e-6, about ten minutes per geometry on two threads and several times
that on one). It writes COMPARISON.md next to this file.

The FEM field is sampled at the LBM's own profile points (the LBM stations sit on the node
column nearest each station, x = station + dx/2) using the saved FEM solution; if the .npz is
missing it falls back to the FEM profile CSV at the nominal station x and says so.
"""
import argparse
import csv
import glob
import json
import math
import os
import subprocess
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
sys.path.insert(0, HERE)
import solve  # noqa: E402

GEOMS = {"sym": "empty_symmetric", "asym": "empty_asymmetric"}
STATION_ORDER = [s for s, _ in solve.STATIONS]


def lbm_run(geom, dx, args):
    out = os.path.join(args.lbm_dir, f"{geom}_dx{dx * 1e6:g}")
    summ = os.path.join(out, "summary.json")
    cmd = [os.path.relpath(args.bin, ROOT), "run", f"cases/{GEOMS[geom]}.ron", "--out",
           os.path.relpath(out, ROOT), "--quiet", "--force", "--dx", f"{dx:g}",
           "--threads", str(args.threads)]
    ran = False
    if args.rerun or not os.path.exists(summ):
        for _ in range(10):                      # the binary may be being rebuilt: wait for it
            if os.path.exists(args.bin):
                break
            time.sleep(60)
        print(" ".join(cmd), file=sys.stderr, flush=True)
        subprocess.run(cmd, check=True, cwd=ROOT)
        ran = True
    with open(summ) as f:
        s = json.load(f)
    rows = list(csv.DictReader(open(os.path.join(out, "profiles.csv"))))
    tlast = max(float(r["time_s"]) for r in rows)
    prof = {}
    for r in rows:
        if float(r["time_s"]) != tlast:
            continue
        prof.setdefault(r["station"], []).append(
            [float(r["x_m"]), float(r["y_m"]), float(r["ux_m_s"]), float(r["uy_m_s"])])
    prof = {k: np.array(v) for k, v in prof.items()}
    return {"dx": dx, "summary": s, "profiles": prof, "cmd": " ".join(cmd), "ran": ran,
            "dir": os.path.relpath(out, ROOT)}


def fem_results(geom):
    res = []
    for path in glob.glob(os.path.join(HERE, f"{geom}_h*.json")):
        if path.endswith("_uniform.json"):
            continue
        with open(path) as f:
            d = json.load(f)
        d["_base"] = path[:-5]
        res.append(d)
    res.sort(key=lambda d: -d["h_m"])
    return res


def fem_uniform(geom):
    res = []
    for path in glob.glob(os.path.join(HERE, f"{geom}_h*_uniform.json")):
        with open(path) as f:
            res.append(json.load(f))
    res.sort(key=lambda d: -d["h_m"])
    return res


def git_describe():
    try:
        return subprocess.run(["git", "describe", "--always", "--dirty"], cwd=ROOT, text=True,
                              capture_output=True, check=True).stdout.strip()
    except Exception:
        return "unknown"


def order3(a, b, c, r=2.0):
    if b == c or (a - b) / (b - c) <= 0:
        return float("nan")
    return math.log(abs((a - b) / (b - c))) / math.log(r)


def fmt_order(x):
    return "n/a" if not np.isfinite(x) else f"{x:.2f}"


def conv_table(res, title):
    lines = [title, "",
             "| h (um) | triangles | unknowns | parent (m^2/s) | upper | lower | flow ratio | u_max (m/s) | (up+lo)/parent - 1 | wall (s) |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for d in res:
        lines.append(f"| {d['h_m'] * 1e6:g} | {d['triangles']} | {d['unknowns']} | {d['parent']:.7e} | "
                     f"{d['upper']:.7e} | {d['lower']:.7e} | {d['flow_ratio']:.6f} | {d['u_max']:.6e} | "
                     f"{d['branch_sum_over_parent_minus_1']:+.1e} | {d['total_s']:.1f} |")
    keys = ["parent", "upper", "lower", "flow_ratio", "u_max"]
    for i in range(len(res) - 2):
        a, b, c = res[i:i + 3]
        r = a["h_m"] / b["h_m"]
        o = {k: order3(a[k], b[k], c[k], r) for k in keys}
        lines.append(f"| order from h = {a['h_m'] * 1e6:g}, {b['h_m'] * 1e6:g}, {c['h_m'] * 1e6:g} | | | "
                     f"{fmt_order(o['parent'])} | {fmt_order(o['upper'])} | {fmt_order(o['lower'])} | "
                     f"{fmt_order(o['flow_ratio'])} | {fmt_order(o['u_max'])} | | |")
    if len(res) >= 2:
        a, b = res[-2], res[-1]
        lines.append(f"| change, last two h (rel.) | | | {b['parent'] / a['parent'] - 1:+.1e} | "
                     f"{b['upper'] / a['upper'] - 1:+.1e} | {b['lower'] / a['lower'] - 1:+.1e} | "
                     f"{b['flow_ratio'] / a['flow_ratio'] - 1:+.1e} | {b['u_max'] / a['u_max'] - 1:+.1e} | | |")
    return lines + [""]


def fem_sample(fem, pts_m):
    """FEM (ux, uy) in m/s at points (n x 2, metres), from the saved solution."""
    npz = fem["_base"] + "_solution.npz"
    ev, ux, uy, _ = solve.load_solution(npz)
    E, m = ev.matrix(pts_m.T / solve.L0)
    return E @ ux * solve.U0, E @ uy * solve.U0


def fem_csv_profiles(fem):
    rows = list(csv.DictReader(open(fem["_base"] + "_profiles.csv")))
    out = {}
    for r in rows:
        out.setdefault(r["station"], []).append(
            [float(r["x_m"]), float(r["y_m"]), float(r["ux_m_s"]), float(r["uy_m_s"])])
    return {k: np.array(v) for k, v in out.items()}


def profile_diffs(lbm, fem, cache):
    """Per station: (n points, x_lbm, L2/u_max, max/u_max, max point y, how, L2/u_max after
    scaling the LBM field by the FEM/LBM parent-flux ratio)."""
    umax = fem["u_max"]
    scale = fem["parent"] / lbm["summary"]["flux_m2_s"]["parent"]
    out = {}
    have_npz = os.path.exists(fem["_base"] + "_solution.npz")
    csvp = None if have_npz else fem_csv_profiles(fem)
    for st in STATION_ORDER:
        L = lbm["profiles"].get(st)
        if L is None:
            continue
        if have_npz:
            key = (fem["_base"], st, lbm["dx"])
            if key not in cache:
                cache[key] = fem_sample(fem, L[:, :2])
            fx, fy = cache[key]
            how = "FEM sampled at the LBM points"
        else:
            F = csvp[st]
            fx = np.interp(L[:, 1], F[:, 1], F[:, 2], left=0, right=0)
            fy = np.interp(L[:, 1], F[:, 1], F[:, 3], left=0, right=0)
            how = "FEM CSV at nominal x (no .npz)"
        d = np.hypot(L[:, 2] - fx, L[:, 3] - fy)
        i = int(np.argmax(d))
        ds = np.hypot(scale * L[:, 2] - fx, scale * L[:, 3] - fy)
        out[st] = (len(d), L[0, 0], float(np.sqrt(np.mean(d ** 2))) / umax, float(d.max()) / umax,
                   L[i, 1], how, float(np.sqrt(np.mean(ds ** 2))) / umax)
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--dx", type=float, nargs="+", default=[0.5e-6, 0.25e-6])
    ap.add_argument("--fine", action="store_true", help="also dx = 0.125e-6 (slow)")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--lbm-dir", default=os.path.join(HERE, "lbm_runs"))
    ap.add_argument("--bin", default=os.path.join(ROOT, "target", "release", "rbcflow"))
    ap.add_argument("--rerun", action="store_true", help="rerun the LBM even if results exist")
    args = ap.parse_args()
    args.lbm_dir = os.path.abspath(args.lbm_dir)
    dxs = sorted(set(args.dx + ([0.125e-6] if args.fine else [])), reverse=True)
    cmdline = "python3 validation/ns_reference/compare.py " + " ".join(sys.argv[1:])

    fem = {g: fem_results(g) for g in GEOMS}
    for g in GEOMS:
        if not fem[g]:
            sys.exit(f"no FEM results for {g}: run validation/ns_reference/solve.py first")
    lbm = {g: [lbm_run(g, dx, args) for dx in dxs] for g in GEOMS}

    L = ["# LBM (rbcflow) against a finite-element Navier-Stokes reference: empty bifurcations", "",
         f"Generated by `{cmdline}` from the FEM results of `solve.py` (commands below).", "",
         "The FEM reference (`solve.py`) solves the steady incompressible Navier-Stokes equations with"
         " Taylor-Hood P2-P1 elements on quadratic (curved, isoparametric) gmsh triangles, with TRUE"
         " x-periodicity (the degrees of freedom on x = 140 um are identified with those on x = 0) and"
         " the same uniform body force G = 1.2e6 Pa/m, rho = 1000 kg/m^3, mu = 1.2e-3 Pa s as the LBM"
         " cases. The convective term is kept (Newton iterations to a relative residual below 1e-10)."
         " Meshes are uniform of size h with grading towards the four re-entrant corners where the"
         " strip walls meet the big ellipse (x = 41.73 and 98.27 um). Fluxes are per unit depth"
         " (m^2/s): `parent` = integral of u_x dy on x = 20 um; `upper`/`lower` on x = 70 um above/below"
         " the island centre y; flow ratio = parent / smaller branch (upper in the asymmetric case;"
         " in the symmetric case the two branches agree to the digits shown).", "",
         "The LBM walls are staircased: a node is fluid if its centre is in the fluid and the"
         " half-way bounce-back puts the wall half-way between a fluid and a solid node. The"
         " straight walls y = 10, 30 um are then exact, but the ellipses are moved by up to dx/2,"
         " so a first-order (in dx) difference in the fluxes is expected and should shrink"
         " roughly in proportion to dx. The LBM fluxes are measured on the node column nearest each"
         " line (x + dx/2).", ""]

    # ---- fluxes
    L += ["## Fluxes and flow ratios", "",
          "FEM = the finest graded mesh (h in the table header); 'rel' = LBM / FEM - 1.", ""]
    summary_rows = []
    for g in GEOMS:
        F = fem[g][-1]
        L += [f"### {GEOMS[g]} (FEM h = {F['h_m'] * 1e6:g} um)", "",
              "| source | parent (m^2/s) | rel | upper | rel | lower | rel | flow ratio | rel |",
              "|---|---|---|---|---|---|---|---|---|"]
        L.append(f"| FEM h = {F['h_m'] * 1e6:g} um | {F['parent']:.6e} | | {F['upper']:.6e} | | "
                 f"{F['lower']:.6e} | | {F['flow_ratio']:.5f} | |")
        errs = []
        for run in lbm[g]:
            f = run["summary"]["flux_m2_s"]
            ratio = f["parent"] / min(f["upper"], f["lower"])
            e = {k: f[k] / F[k] - 1 for k in ["parent", "upper", "lower"]}
            e["flow_ratio"] = ratio / F["flow_ratio"] - 1
            errs.append((run["dx"], e))
            L.append(f"| LBM dx = {run['dx'] * 1e6:g} um | {f['parent']:.6e} | {e['parent']:+.2e} | "
                     f"{f['upper']:.6e} | {e['upper']:+.2e} | {f['lower']:.6e} | {e['lower']:+.2e} | "
                     f"{ratio:.5f} | {e['flow_ratio']:+.2e} |")
            summary_rows.append((g, run["dx"], f["parent"], ratio, e["parent"], e["flow_ratio"]))
        for (d1, e1), (d2, e2) in zip(errs, errs[1:]):
            o = {k: (math.log(abs(e1[k] / e2[k])) / math.log(d1 / d2)
                     if e1[k] != 0 and e2[k] != 0 else float("nan")) for k in e1}
            L.append(f"| LBM error order, dx = {d1 * 1e6:g} -> {d2 * 1e6:g} | | {fmt_order(o['parent'])} | | "
                     f"{fmt_order(o['upper'])} | | {fmt_order(o['lower'])} | | {fmt_order(o['flow_ratio'])} |")
        L.append("")

    # ---- profiles
    L += ["## Velocity profiles", "",
          "At each station, over the LBM fluid nodes of that column (last output time): the RMS"
          " ('L2') and the maximum of |u_LBM - u_FEM| (vector difference, both components), divided"
          " by the FEM u_max (largest speed in the domain). The FEM field is evaluated at the LBM"
          " node centres (x = station + dx/2, y = (j + 1/2) dx). 'y of max' is where the largest"
          " difference sits. The last column repeats the L2 measure after scaling the LBM velocities by"
          " (FEM parent flux / LBM parent flux): it separates the shape of the profiles from the"
          " overall flow-rate deficit (in the periodic box the staircased ellipses add resistance,"
          " which lowers the flow everywhere, including the straight parent channel).", ""]
    cache = {}
    for g in GEOMS:
        F = fem[g][-1]
        L += [f"### {GEOMS[g]} (FEM h = {F['h_m'] * 1e6:g} um, u_max = {F['u_max']:.5e} m/s)", "",
              "| dx (um) | station | x_LBM (um) | points | L2 / u_max | max / u_max | y of max (um) | L2 / u_max, flux-scaled |",
              "|---|---|---|---|---|---|---|---|"]
        hows = set()
        for run in lbm[g]:
            pd = profile_diffs(run, F, cache)
            for st in STATION_ORDER:
                if st not in pd:
                    continue
                n, x, l2, mx, ymx, how, l2s = pd[st]
                hows.add(how)
                L.append(f"| {run['dx'] * 1e6:g} | {st} | {x * 1e6:.4g} | {n} | {l2:.2e} | {mx:.2e} | "
                         f"{ymx * 1e6:.4g} | {l2s:.2e} |")
        L += ["", "(" + "; ".join(sorted(hows)) + ")", ""]

    # ---- FEM convergence
    L += ["## FEM mesh convergence", "",
          "Observed order p = log2((q_1 - q_2) / (q_2 - q_3)) from three successive meshes (h halving)."
          " `(up+lo)/parent - 1` measures mass conservation between the two lines (0 in the continuum)."
          " Wall times are for solve.py on one core of the shared 2-core machine (MKL PARDISO,"
          " one thread).", ""]
    for g in GEOMS:
        L += conv_table(fem[g], f"### {GEOMS[g]}, corner-graded meshes")
        U = fem_uniform(g)
        if U:
            L += conv_table(U, f"### {GEOMS[g]}, uniform meshes (no corner grading, for comparison)")
    F = fem["sym"][-1]
    L += [f"Straight-channel check (symmetric, h = {F['h_m'] * 1e6:g} um): the FEM profile at x = 20 um"
          " differs from the Poiseuille parabola carrying the same flux by at most"
          f" {F['parent_profile_vs_poiseuille_same_flux_max_rel']:.1e} of its peak, so the parent line"
          " sees fully developed flow.", ""]

    # ---- commands
    fem_cmds = sorted({d.get("command", "python3 validation/ns_reference/solve.py") for g in GEOMS
                       for d in fem[g] + fem_uniform(g)})
    L += ["## Commands", "", "```",
          "pip install -r validation/ns_reference/requirements.txt"]
    L += fem_cmds
    L += [r["cmd"] for g in GEOMS for r in lbm[g]]
    L += [cmdline, "```", "",
          f"rbcflow binary: `{os.path.relpath(args.bin, ROOT)}`, built"
          f" {time.strftime('%Y-%m-%d %H:%M', time.localtime(os.path.getmtime(args.bin)))}, in a work"
          f" tree at `{git_describe()}`; compare.py ran {time.strftime('%Y-%m-%d %H:%M')}.", "",
          "The LBM commands are those compare.py runs when their output is not already in"
          f" `{os.path.relpath(args.lbm_dir, ROOT)}`; LBM wall times (from summary.json): " +
          ", ".join(f"{GEOMS[g]} dx = {r['dx'] * 1e6:g} um: {r['summary']['wall_s']:.1f} s"
                    f" ({r['summary']['threads']} thread{'s' if r['summary']['threads'] > 1 else ''})"
                    for g in GEOMS for r in lbm[g]) + ".", ""]
    with open(os.path.join(HERE, "COMPARISON.md"), "w") as f:
        f.write("\n".join(L) + "\n")
    print("\n".join(L))


if __name__ == "__main__":
    main()
