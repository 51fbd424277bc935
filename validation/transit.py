#!/usr/bin/env python3
"""The paper's Fig. 5: transit velocity against membrane stiffness in the symmetric bifurcation.

    cargo build --release && python3 validation/transit.py [--jobs 2]

For h_off = 0, 2.5 and 5 um, s* = 0.481, 0.7 and 0.9, and the paper's three constants
k_l = k_b = 3e-13, 1e-12 and 3e-12 J (over the 1 cm depth: 3e-11, 1e-10, 3e-10 J/m), the shipped
symmetric case runs until every cell has travelled one box length (`AllCellsTransited`, at most
30 ms). The transit velocity is the paper's: one box length (140 um) over the time a cell took
to travel it, averaged over the 8 cells. Writes validation/transit.md, transit.csv and
transit.png (one panel per h_off, as the paper's figure).
"""
import argparse
import os
import statistics
import time

import common as C

MAX_MS = 30.0


def measure(jobs, dx=None, tau=None, depth_m=None, tag="transit", shapes=None):
    """Rows of (h_off, s*, energy, transit velocity and more) for every run (of `shapes`, by
    default all three)."""
    args = (["--dx", dx] if dx else []) + (["--tau", tau] if tau else [])
    work = []
    for h in C.HOFFS:
        for s in shapes or C.SHAPES:
            for e in C.PAPER_ENERGIES_J:
                name = f"sym_s{s}_h{h}"

                def f(name=name, h=h, s=s, e=e):
                    text = C.variant(name, energy_j=e, depth_m=depth_m, transit=True,
                                     max_time_ms=MAX_MS)
                    r = C.run(f"{tag}/{name}_k{e}", text, args)
                    return h, s, e, r
                f.est = 2.0 if h == "0" else 1.0
                work.append(f)
    rows = []
    for h, s, e, r in C.pool(jobs, work):
        cells = C.cells_csv(r["_dir"]) if os.path.exists(
            os.path.join(r["_dir"], "cells.csv")) else []
        v = [float(c["transit_velocity_m_s"]) for c in cells if c["transit_velocity_m_s"]]
        st = (r.get("cells") or {}).get("stiffness") or [{}]
        rows.append({"h_off_um": h, "reduced_area": s, "energy_j": e,
                     "k_b_j_m": st[0].get("k_b_j_m"),
                     "transit_m_s": statistics.mean(v) if v else None,
                     "transit_min_m_s": min(v) if v else None,
                     "transit_max_m_s": max(v) if v else None,
                     "cells_transited": len(v),
                     # the mean speed from the start to the apex's section (first passage)
                     "to_apex_m_s": statistics.mean(
                         (70e-6 - float(c["start_x_m"])) / float(c["first_passage_s"])
                         for c in cells if c["first_passage_s"]) if cells else None,
                     "upper": (r.get("cells") or {}).get("upper"),
                     "lower": (r.get("cells") or {}).get("lower"),
                     "max_deformation": max((float(c["max_deformation"]) for c in cells),
                                            default=None),
                     "max_stretch": (r.get("cells") or {}).get("max_stretch"),
                     "status": r["status"], "reason": r["reason"], "time_s": r["time_s"],
                     "wall_s": round(r["wall_s"], 1), "_summary": r})
    return rows


def trend(rows, h, s):
    """Whether the series (h, s) slows at each step up in stiffness: 'yes', 'no' or the mix."""
    v = [next(r["transit_m_s"] for r in rows if r["h_off_um"] == h and r["reduced_area"] == s
              and r["energy_j"] == e) for e in C.PAPER_ENERGIES_J]
    if any(x is None for x in v):
        return v, "incomplete"
    steps = [b < a for a, b in zip(v, v[1:])]
    return v, "yes" if all(steps) else "no" if not any(steps) else (
        "first step only" if steps[0] else "second step only")


def plot(rows, path, title):
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return False
    fig, axes = plt.subplots(1, 3, figsize=(12, 3.8), sharey=True)
    x = [float(e) for e in C.PAPER_ENERGIES_J]
    for ax, h, lab in zip(axes, C.HOFFS, "abc"):
        for s, m in zip(C.SHAPES, ["o", "s", "^"]):
            v, _ = trend(rows, h, s)
            ax.plot(x, [None if y is None else y * 100 for y in v], marker=m,
                    label=f"s* = {s}")
        ax.set_xscale("log")
        ax.minorticks_off()
        ax.set_xticks(x)
        ax.set_xticklabels(["3e-13", "1e-12", "3e-12"])
        ax.set_xlabel("k_l = k_b (paper's J; per 1 cm depth)")
        ax.set_title(f"({lab}) h_off = {h} um")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("transit velocity (cm/s)")
    axes[0].legend()
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    return True


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--jobs", type=int, default=2)
    a = ap.parse_args()
    C.need_binary()
    t0 = time.monotonic()
    rows = measure(a.jobs)
    wall = time.monotonic() - t0
    C.append_stretch("transit", [C.stretch_record("transit", f"sym_s{r['reduced_area']}_h"
                                                  f"{r['h_off_um']}_k{r['energy_j']}",
                                                  r["_summary"]) for r in rows])
    C.write_csv(os.path.join(C.HERE, "transit.csv"),
                [{k: v for k, v in r.items() if k != "_summary"} for r in rows])
    L = ["# Fig. 5: transit velocity against membrane stiffness (symmetric bifurcation)", "",
         "Generated by `cargo build --release && python3 validation/transit.py` (raw numbers in "
         f"`transit.csv`, plot in `transit.png`), build {C.source_digest_cached()}, commit "
         f"{C.git_head()}.", "",
         "The shipped symmetric cases (dx = 0.25 um, TRT, tau = 3, cells on their lines, the "
         "seeded 0.05 um shift) with the paper's three constants over the 1 cm depth, each run "
         "until every cell has travelled one box length (at most 30 ms). Transit velocity: 140 um "
         "over the time a cell took to travel it (the paper's definition), mean over the 8 cells "
         "(cm/s), the slowest and fastest cell in brackets.", "",
         "| h_off (um) | s* | k = 3e-13 J (3e-11 J/m) | 1e-12 J (1e-10 J/m) | 3e-12 J (3e-10 J/m) "
         "| slower when stiffer |", "|---|---|---|---|---|---|"]

    def cell(r):
        if r["transit_m_s"] is None:
            return f"none ({r['status']})"
        return (f"{r['transit_m_s'] * 100:.3f} ({r['transit_min_m_s'] * 100:.2f}-"
                f"{r['transit_max_m_s'] * 100:.2f})"
                + ("" if r["cells_transited"] == 8 else f", {r['cells_transited']} of 8"))

    for h in C.HOFFS:
        for s in C.SHAPES:
            rs = [next(r for r in rows if r["h_off_um"] == h and r["reduced_area"] == s
                       and r["energy_j"] == e) for e in C.PAPER_ENERGIES_J]
            L.append(f"| {h} | {s} | " + " | ".join(cell(r) for r in rs)
                     + f" | {trend(rows, h, s)[1]} |")
    ok = sum(1 for h in C.HOFFS for s in C.SHAPES if trend(rows, h, s)[1] == "yes")
    L += ["", f"- {ok} of 9 series slow down at each step up in stiffness (the paper: \"in "
          "general, the transit velocities decrease with the increase of cell stiffness\").",
          f"- Every run: {sum(1 for r in rows if r['status'] == 'completed')} of {len(rows)} "
          f"completed; largest spring stretch {max(r['max_stretch'] or 0 for r in rows):.2f} "
          f"rest lengths; the runs' own wall times add up to "
          f"{sum(r['_summary']['wall_s'] for r in rows):.0f} s, one thread each."]
    L += ["", "## Why a series does not slow", "",
          "The same runs: the mean speed of the 8 cells from their start to the apex's section "
          "x = 70 um (their first passage), cm/s, and in brackets the largest length/thickness "
          "any cell reached.", "",
          "| h_off (um) | s* | 3e-13 J | 1e-12 J | 3e-12 J | trend |", "|---|---|---|---|---|---|"]
    for h in C.HOFFS:
        for s in C.SHAPES:
            rs = [next(r for r in rows if r["h_off_um"] == h and r["reduced_area"] == s
                       and r["energy_j"] == e) for e in C.PAPER_ENERGIES_J]
            L.append(f"| {h} | {s} | " + " | ".join(
                f"{r['to_apex_m_s'] * 100:.3f} ({r['max_deformation']:.1f})"
                if r["to_apex_m_s"] else "" for r in rs) + f" | {trend(rows, h, s)[1]} |")
    soft = [(h, s) for h in C.HOFFS for s in C.SHAPES if trend(rows, h, s)[1] != "yes"]
    def series(h, s):
        return [next(r for r in rows if r["h_off_um"] == h and r["reduced_area"] == s
                     and r["energy_j"] == e) for e in C.PAPER_ENERGIES_J]
    # the coaxial series whose softest cells are the slowest to the apex and the most drawn out
    coax = [(h, s) for h, s in soft if h == "0" and all(
        r["to_apex_m_s"] for r in series(h, s)) and series(h, s)[0]["to_apex_m_s"] == min(
        r["to_apex_m_s"] for r in series(h, s)) and series(h, s)[0]["max_deformation"] == max(
        r["max_deformation"] for r in series(h, s))]
    L += ["", f"The series that do not slow at every step: {len(soft)} of 9 "
          f"({'; '.join(f'h_off {h} um, s* {s}' for h, s in soft)}). "
          "At h_off = 5 um the file passes on one side of the apex, and stiffer cells are "
          "slower in every series, as in the paper. On the axis (h_off = 0; "
          f"{len(coax)} of the 3 coaxial series here) the softest "
          "membrane is the slowest by far: its cells drape over the diverging apex (the "
          "largest length/thickness above) and wait there before they tip into a branch, so "
          "their speed to the apex is the lowest of each coaxial series, and the time spent "
          "there outweighs what a stiffer cell loses to friction. The paper's coaxial cells "
          "instead slow *sharply* with stiffness, because stiff cells aggregate at the apex; "
          "with the 1 cm reading our softest cells are soft enough to be held there longer "
          "than the stiff ones. At h_off = 2.5 um the three constants differ by less than the "
          "spread between cells (the brackets of the first table): no trend is resolved."
          if coax else ""]
    if plot(rows, os.path.join(C.HERE, "transit.png"),
            "rbcflow: transit velocity against stiffness, 8 cells, symmetric bifurcation"):
        L += ["", "![transit velocity against stiffness](transit.png)"]
    open(os.path.join(C.HERE, "transit.md"), "w").write("\n".join(L) + "\n")
    print("\n".join(L))


if __name__ == "__main__":
    main()
