#!/usr/bin/env python3
"""The capsule-in-shear benchmark: rbcflow's cell against an independent Stokes solution.

    cargo build --release && python3 validation/capsule.py [--jobs 2]

One cell of the paper's membrane (76 nodes, r0 = 2.8 um, k_l = k_b, k_s = 1e4 k_b) in plane
Couette flow (cases/capsule_shear.ron: the box's edges at -+U, 56 um apart and 56 um long,
gammadot = 2 U / H = 2500 /s, particle Reynolds number 0.016, TRT tau = 3), against validation/capsule_bim.py, a boundary-integral
solution of the same membrane in unbounded Stokes shear at viscosity ratio 1. Runs:
- s* = 1 (a circular capsule) at Ca = 0.025, 0.05, 0.1 and 0.2, at dx = 0.5 and 0.25 um, in
  the shipped 56 x 56 um box (H = 20 r0);
- the box: H and the box length L halved and doubled, one at a time and together, at
  Ca = 0.1, dx = 0.5 um;
- the particle Reynolds number a quarter and four times the shipped one, Ca = 0.1, dx = 0.5 um;
- the four IB kernels at Ca = 0.1, dx = 0.5 um;
- the paper's s* = 0.481 cell at Ca = 0.05 and 0.1, dx = 0.5 um: tank-treading or tumbling.
Each LBM run lasts 40 / gammadot (16 ms); summary.json's cells.shape gives D, the inclination
and the periods over its second half; the reference's over the second half of 50 / gammadot.
Writes validation/capsule.md and capsule.csv.
"""
import argparse
import json
import math
import os
import re
import subprocess
import sys
import time

import common as C

CAS = [0.025, 0.05, 0.1, 0.2]
# The reference's version (2: s* < 1 starts from nodes equally spaced along the ellipse).
BIM_VERSION = "2"
GAMMA = 2500.0
MU = 1.2e-3
R0 = 2.8e-6
L0 = 2 * R0 * math.sin(math.pi / 76)


def k_for(ca, gamma=GAMMA):
    return MU * gamma * R0 * L0 / ca


def case_text(ca, dx, h_um=56.0, l_um=56.0, kernel="Cosine", reduced_area=1.0, gamma=GAMMA):
    """The shipped case at these settings; its 40 / gammadot at another shear rate."""
    t = open(os.path.join(C.ROOT, "cases", "capsule_shear.ron")).read()
    h, l = h_um * 1e-6, l_um * 1e-6
    u = gamma * h / 2
    t = C.replace_once(t, "dx_m: 0.25e-6", f"dx_m: {dx:e}")
    t = C.replace_once(t, "(top_velocity_m_s: (0.07, 0.0), bottom_velocity_m_s: (-0.07, 0.0))",
                       f"(top_velocity_m_s: ({u:e}, 0.0), bottom_velocity_m_s: ({-u:e}, 0.0))")
    t = C.replace_once(t, "size_m: (56.0e-6, 56.0e-6)", f"size_m: ({l:e}, {h:e})")
    t = C.replace_once(t, "y_max_m: 56.0e-6", f"y_max_m: {h:e}")
    t = C.replace_once(t, "first_x_m: 28.0e-6, y_m: 28.0e-6", f"first_x_m: {l / 2:e}, y_m: {h / 2:e}")
    t = C.replace_once(t, "kernel: Cosine", f"kernel: {kernel}")
    t = C.replace_once(t, "reduced_area: 1.0, k_b: 1.9435e-11",
                       f"reduced_area: {reduced_area}, k_b: {k_for(ca, gamma):e}")
    t = C.replace_once(t, "end_s: 16.0e-3", f"end_s: {40.0 / gamma:e}")
    t = re.sub(r"output: \(vtk_every_s: [0-9.e-]+\)", "output: ()", t)
    return t


def bim(ca, reduced_area=1.0):
    """The boundary-integral reference, cached in out/studies/capsule/bim_*.json."""
    d = os.path.join(C.OUT, "capsule")
    os.makedirs(d, exist_ok=True)
    p = os.path.join(d, f"bim_ca{ca}_s{reduced_area}.json")
    script = os.path.join(C.HERE, "capsule_bim.py")
    # Bumped whenever capsule_bim.py changes what it computes.
    stamp = BIM_VERSION
    if os.path.exists(p):
        r = json.load(open(p))
        if r.get("_script_mtime") == stamp:
            return r
    t0 = time.monotonic()
    out = subprocess.run([sys.executable, script, "--ca", str(ca), "--reduced-area",
                          str(reduced_area), "--dt-factor", "0.5" if reduced_area == 1.0 else "0.1"] +
                         (["--check"] if reduced_area == 1.0 and ca == 0.1 else []),
                         capture_output=True, text=True, check=True).stdout
    r = json.loads(out)
    r["_script_mtime"] = stamp
    r["_wall_s"] = time.monotonic() - t0
    json.dump(r, open(p, "w"))
    return r


def lbm(tag, text):
    s = C.run(f"capsule/{tag}", text)
    c = s.get("cells") or {}
    sh = c.get("shape") or {}
    return {"status": s["status"], "reason": s["reason"], "wall_s": round(s["wall_s"], 1),
            "capillary_number": c.get("capillary_number"),
            "D": sh.get("taylor_deformation"), "inclination_deg": sh.get("inclination_deg"),
            "tank_treading_period_s": sh.get("tank_treading_period_s"),
            "motion": sh.get("motion"), "tumbling_period_s": sh.get("tumbling_period_s"),
            "area_drift_max_rel": c.get("area_drift_max_rel")}


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--jobs", type=int, default=2)
    a = ap.parse_args()
    C.need_binary()
    plan = []
    for ca in CAS:
        for dx in (0.5e-6, 0.25e-6):
            plan.append(("ca", ca, dx, 56.0, 56.0, "Cosine", 1.0))
    # The box: H and L halved and doubled, one at a time and together, at dx = 0.5 um.
    for h, l in ((28.0, 28.0), (28.0, 56.0), (56.0, 28.0), (112.0, 56.0), (56.0, 112.0),
                 (112.0, 112.0)):
        plan.append(("box", 0.1, 0.5e-6, h, l, "Cosine", 1.0))
    for k in ("Peskin4", "Roma3", "Linear2"):
        plan.append(("kernel", 0.1, 0.5e-6, 56.0, 56.0, k, 1.0))
    for ca in (0.05, 0.1):
        plan.append(("rbc", ca, 0.5e-6, 56.0, 56.0, "Cosine", 0.481))
    # The particle Reynolds number: a quarter and four times the shear rate (0.004, 0.065).
    plan.append(("reynolds", 0.1, 0.5e-6, 56.0, 56.0, "Cosine", 1.0, GAMMA / 4))
    plan.append(("reynolds", 0.1, 0.5e-6, 56.0, 56.0, "Cosine", 1.0, 4 * GAMMA))
    work = []
    for (kind, ca, dx, h, l, k, s, *g) in plan:
        gamma = g[0] if g else GAMMA

        def f(kind=kind, ca=ca, dx=dx, h=h, l=l, k=k, s=s, gamma=gamma):
            tag = f"ca{ca}_dx{dx * 1e6}_h{h}_l{l}_{k}_s{s}_g{gamma:g}"
            r = lbm(tag, case_text(ca, dx, h, l, k, s, gamma))
            r.update({"study": kind, "ca": ca, "dx_um": dx * 1e6, "h_um": h, "l_um": l,
                      "kernel": k, "reduced_area": s, "shear_rate_per_s": gamma,
                      "reynolds": gamma * R0 * R0 / (MU / 1000.0)})
            return r
        f.est = (0.5e-6 / dx) ** 4 * h * l * GAMMA / gamma
        work.append(f)
    refs_work = []
    for ca in CAS:
        refs_work.append(lambda ca=ca: ((ca, 1.0), bim(ca)))
    for ca in (0.05, 0.1):
        refs_work.append(lambda ca=ca: ((ca, 0.481), bim(ca, 0.481)))
    t0 = time.monotonic()
    refs = dict(C.pool(a.jobs, refs_work))
    rows = C.pool(a.jobs, work)
    wall = time.monotonic() - t0
    for r in rows:
        ref = refs[(r["ca"], r["reduced_area"])]
        r["D_bim"] = ref["taylor_deformation"]
        r["inclination_bim_deg"] = ref["inclination_deg"]
        # Stokes flow has no time scale but 1/gammadot: the reference's period at this rate.
        p = ref["tank_treading_period_s"]
        r["period_bim_s"] = p * ref["shear_rate_per_s"] / r["shear_rate_per_s"] if p else None
        r["motion_bim"] = ref["motion"]
        r["D_err_rel"] = (r["D"] / r["D_bim"] - 1) if r["D"] and r["D_bim"] else None
        r["inclination_err_deg"] = (r["inclination_deg"] - r["inclination_bim_deg"]
                                    if r["inclination_deg"] is not None
                                    and r["inclination_bim_deg"] is not None else None)
    C.write_csv(os.path.join(C.HERE, "capsule.csv"), rows)

    def f(v, spec=".4f"):
        return "" if v is None else format(v, spec)

    L = ["# The capsule in shear against an independent Stokes solution", "",
         "Generated by `cargo build --release && python3 validation/capsule.py` (raw numbers in "
         f"`capsule.csv`), build {C.source_digest_cached()}, commit {C.git_head()}.", "",
         "rbcflow: one cell of the paper's membrane (76 nodes, r0 = 2.8 um, k_l = k_b, k_s = "
         "1e4 k_b) in plane Couette flow between the box's moving edges, gammadot = 2500 /s "
         "(particle Reynolds number 0.016) unless the row says otherwise, TRT tau = 3, "
         "40 / gammadot; D (Taylor, from the "
         "polygon's inertia tensor), inclination and tank-treading period over the second half "
         "(`cells.shape`). Reference: `validation/capsule_bim.py`, a boundary-integral solution "
         "of the same discrete membrane in unbounded Stokes shear at viscosity ratio 1 (the "
         "single-layer potential of the membrane forces, linear force density on straight "
         "panels, exact logarithmic integrals on the panels at the node, RK4 in time), over the "
         "second half of 50 / gammadot.", "",
         "## The reference", "",
         "| Ca | s* | D | inclination (deg) | tank-treading period x gammadot | motion | area drift | wall (s) |",
         "|---|---|---|---|---|---|---|---|"]
    for (ca, s), r in sorted(refs.items()):
        L.append(f"| {ca} | {s} | {f(r['taylor_deformation'])} | {f(r['inclination_deg'], '.2f')} | "
                 f"{f(r['tank_treading_period_s'] and r['tank_treading_period_s'] * r['shear_rate_per_s'], '.2f')} | "
                 f"{r['motion']} | {r['area_drift_rel']:.1e} | {r.get('_wall_s', 0):.0f} |")
    import capsule_bim
    translation = capsule_bim.check_translation()
    chk = refs.get((0.1, 1.0), {}).get("refined")
    if chk:
        r = refs[(0.1, 1.0)]
        L += ["", f"Its own convergence (Ca = 0.1): half the time step and twice the quadrature "
              f"change D by {abs(chk['taylor_deformation'] - r['taylor_deformation']):.1e} and "
              f"the inclination by {abs(chk['inclination_deg'] - r['inclination_deg']):.1e} "
              f"degrees; its forces match finite differences of its energy to "
              f"{r['force_check_rel']:.1e} of the largest"
              + f", and a circle under a uniform force density moves at its exact velocity "
                f"to {translation:.1e} (the 76-gon against the circle)."]
    L += ["", "## rbcflow against it", "",
          "| study | Ca | s* | dx (um) | H x L (um) | kernel | Re | D | D err | inclination "
          "(deg) | incl. err (deg) | TT period (ms) [ref] | motion | area drift | wall (s) |",
          "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        L.append(
            f"| {r['study']} | {r['ca']} | {r['reduced_area']} | {r['dx_um']} | "
            f"{r['h_um']:.0f} x {r['l_um']:.0f} | {r['kernel']} | {r['reynolds']:.3f} | "
            f"{f(r['D'])} | "
            f"{f(r['D_err_rel'] and r['D_err_rel'] * 100, '+.2f')} % | "
            f"{f(r['inclination_deg'], '.2f')} | {f(r['inclination_err_deg'], '+.2f')} | "
            f"{f(r['tank_treading_period_s'] and r['tank_treading_period_s'] * 1e3, '.3f')} "
            f"[{f(r['period_bim_s'] and r['period_bim_s'] * 1e3, '.3f')}] | {r['motion']} | "
            f"{f(r['area_drift_max_rel'], '.1e')} | {r['wall_s']} |")
    fine = [r for r in rows if r["study"] == "ca" and r["dx_um"] == 0.25 and r["D_err_rel"]]
    box = {(r["h_um"], r["l_um"]): r for r in rows
           if r["study"] in ("box", "ca") and r["dx_um"] == 0.5 and r["ca"] == 0.1
           and r["kernel"] == "Cosine" and r["reduced_area"] == 1.0
           and r["shear_rate_per_s"] == GAMMA}
    L += ["", "## What must hold", ""]
    if fine:
        wd = max(fine, key=lambda r: abs(r["D_err_rel"]))
        wi = max(fine, key=lambda r: abs(r["inclination_err_deg"] or 0))
        L.append(f"- At dx = 0.25 um in the shipped box, D is within {abs(wd['D_err_rel']) * 100:.2f} % "
                 f"of the reference at every Ca (the largest at Ca = {wd['ca']}; the bar is 2 %) "
                 f"and the inclination within {abs(wi['inclination_err_deg']):.2f} degrees (at "
                 f"Ca = {wi['ca']}; the bar is 1 degree).")
        tt = [r for r in fine if r["tank_treading_period_s"] and r["period_bim_s"]]
        if tt:
            e = [r["tank_treading_period_s"] / r["period_bim_s"] - 1 for r in tt]
            L.append(f"- The tank-treading period is {min(e) * 100:+.1f} to {max(e) * 100:+.1f} % "
                     "off the reference's (the LBM membrane turns more slowly); where it is empty, "
                     "the second half of the run held fewer than two half turns.")
        ad = max(r["area_drift_max_rel"] for r in fine)
        L.append(f"- The area drifts by at most {ad:.1e} at dx = 0.25 um (the bound the suite "
                 "holds on the coarse lattice is 2e-3).")
    rbc = [r for r in rows if r["study"] == "rbc"]
    if rbc:
        L.append("- The paper's s* = 0.481 cell, at dx = 0.5 um only: "
                 + "; ".join(f"Ca {r['ca']}: {r['motion']} (the reference: {r['motion_bim']}), "
                             f"D {f(r['D'], '.3f')} against {f(r['D_bim'], '.3f')}"
                             for r in rbc)
                 + ". The coarse lattice puts two spacings across the cell's thin waist, and the "
                 "reference starts from an ellipse, not the biconcave rest shape; the two do not "
                 "agree here, and this study does not settle which of the two causes it is.")
    base = box.get((56.0, 56.0))
    if base:
        for (h, l), what in (((112.0, 56.0), "H doubled"), ((56.0, 112.0), "L doubled"),
                             ((112.0, 112.0), "both doubled")):
            r = box.get((h, l))
            if r:
                L.append(f"- Box at dx = 0.5 um, {what}: D changes by "
                         f"{(r['D'] / base['D'] - 1) * 100:+.2f} % and the inclination by "
                         f"{r['inclination_deg'] - base['inclination_deg']:+.2f} degrees.")
    L += ["", "## Orders in dx", "",
          "The error against the reference at dx = 0.5 and 0.25 um and the observed order "
          "log2(e(0.5)/e(0.25)); an order that is not positive means the error does not "
          "shrink with dx there: something other than the lattice sets it (the box, below).", "",
          "| Ca | D err 0.5 | D err 0.25 | order | incl. err 0.5 | incl. err 0.25 |",
          "|---|---|---|---|---|---|"]
    for ca in CAS:
        e = {r["dx_um"]: r for r in rows if r["study"] == "ca" and r["ca"] == ca}
        if 0.5 in e and 0.25 in e and e[0.5]["D_err_rel"] and e[0.25]["D_err_rel"]:
            o = math.log2(abs(e[0.5]["D_err_rel"]) / abs(e[0.25]["D_err_rel"]))
            L.append(f"| {ca} | {e[0.5]['D_err_rel'] * 100:+.2f} % | "
                     f"{e[0.25]['D_err_rel'] * 100:+.2f} % | {o:.2f} | "
                     f"{f(e[0.5]['inclination_err_deg'], '+.2f')} | "
                     f"{f(e[0.25]['inclination_err_deg'], '+.2f')} |")
    d_lo = refs.get((0.025, 1.0), {}).get("taylor_deformation")
    d_hi = refs.get((0.2, 1.0), {}).get("taylor_deformation")
    slope = math.log(d_hi / d_lo) / math.log(8.0) if d_lo and d_hi else float("nan")
    L += ["", "## Published results", "",
          "Published 2D capsule-in-shear results (Breyiannis & Pozrikidis 2000, and the IB-LBM "
          "papers that compare with them) use continuum membrane laws: an in-plane tension "
          "from the stretch through an elastic modulus and an area-dilatation term, with no "
          "or a separate bending modulus. This membrane is a discrete ring of 76 Hookean "
          "springs whose bending constant equals the spring constant and whose enclosed area "
          "is held by a penalty 1e4 times stiffer; at s* = 1 its deformation needs the "
          "perimeter to stretch, so D grows much more slowly than Ca (as Ca^"
          f"{slope:.2f} between Ca = 0.025 and 0.2 in the reference), not in proportion to Ca "
          "at small Ca as a capsule whose membrane resists shear does. The laws differ, so no published number is the same quantity: the "
          "boundary-integral solution of this very membrane is the reference here."]
    L += ["", f"- {len(rows)} LBM runs and {len(refs)} references in {wall:.0f} s of wall "
          f"time, {a.jobs} at a time (0 for what an earlier call of this build reused)."]
    open(os.path.join(C.HERE, "capsule.md"), "w").write("\n".join(L) + "\n")
    print("\n".join(L))


if __name__ == "__main__":
    main()
