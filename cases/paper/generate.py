#!/usr/bin/env python3
"""Write the paper's cases (Tables 2-3 and the hematocrit series) as RON files.

    python3 cases/paper/generate.py

Every file is self-contained; this script only saves typing and keeps them consistent. The
settings every file shares, and why, are in docs/model.md ("The paper's cases" and
"Time step: tau for the cell cases"); each file repeats the reasons in one line each.
"""
import csv
import os

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
ISLAND = {"sym": 20.0, "asym": 23.0}
NAMES = {"sym": "symmetric", "asym": "asymmetric"}
# The paper's figures with snapshots of these cases, and their times (ms).
FIGURES = {
    "sym_s0.481_h0": ("Fig. 2", [0.71, 1.43, 1.91, 5.00]),
    "sym_s0.7_h0": ("Fig. 4", [0.74, 1.44, 1.93, 5.00]),
    "asym_s0.481_h0": ("Fig. 6", [0.75, 1.54, 2.40, 5.00]),
    "asym_hct44": ("Fig. 7", [1.20, 1.80, 2.40, 5.00]),
    "asym_hct16": ("Fig. 8", [0.60, 1.21, 2.40, 5.00]),
}
DEFAULT_SNAPSHOTS = [0.5, 1.0, 1.5, 2.0, 3.0, 5.0]
# The longest run of the Table cases at these settings ends at 9.3 ms (a jam at the diverging
# apex in asym_s0.9_h5); the caps leave room. validation/REPORT.md lists every stop time.
TABLE_MAX_TIME_MS = 15.0
HCT_MAX_TIME_MS = 20.0


def load_reference():
    rows = {}
    with open(os.path.join(ROOT, "validation", "reference", "paper_tables.csv")) as f:
        for r in csv.DictReader(l for l in f if not l.startswith("#")):
            key = ("sym" if r["geometry"] == "symmetric" else "asym", r["reduced_area"], r["h_off_um"])
            rows[key] = (int(r["first_branch_count"]), int(r["second_branch_count"]))
    return rows


def case(name, geom, files, comment, max_time_ms, reference=None):
    cy = ISLAND[geom]
    file_txt = ",\n".join(
        f"            (count: {n}, gap_m: {gap:.2f}e-6, widen_gap: true, first_x_m: 2.5e-6, y_m: {y:.1f}e-6,\n"
        f"             reduced_area: {s}, k_b: Slab(energy_j: 3.0e-13, depth_m: 1.0e-2))"
        for (n, gap, y, s) in files
    )
    fig, times = FIGURES.get(name, (None, DEFAULT_SNAPSHOTS))
    snaps = ", ".join(f"{t:.2f}e-3" for t in times)
    snap_note = (f"    // Snapshots at the times of the paper's {fig}.\n" if fig else "")
    ref_txt = ""
    if reference:
        table, (first, second) = reference
        ref_txt = (f"        reference: (source: \"the paper's {table}\", upper: {first}, lower: {second}),\n")
    return f"""// {comment}
// Wang, Rongin & Xing, Sci. Rep. 6:20262 (2016), the {NAMES[geom]} bifurcation (docs/model.md, "The
// geometry"), G = 1.2e6 Pa/m, SI units. Written by cases/paper/generate.py.
Case(
    name: "{name}",
    fluid: (density_kg_m3: 1000.0, viscosity_pa_s: 1.2e-3),
    // tau = 3: the largest step at which all three of the paper's stiffnesses hold at this dx
    // (tau 3.5 breaks the stiffest), for a fifth of tau = 1's cost (validation/cell_time_step.md).
    lattice: (dx_m: 0.25e-6, tau: 3.0, collision: Trt, precision: F64),
    drive: (pressure_gradient_pa_m: 1.2e6),
    domain: (origin_m: (0.0, 0.0), size_m: (140.0e-6, 40.0e-6)),
    geometry: [
        Union(Strip(y_min_m: 10.0e-6, y_max_m: 30.0e-6)),
        Union(Ellipse(centre_m: (70.0e-6, 20.0e-6), semi_axes_m: (34.0e-6, 18.0e-6))),
        Difference(Ellipse(centre_m: (70.0e-6, {cy}e-6), semi_axes_m: (20.0e-6, 8.0e-6))),
    ],
    // Until every cell has passed x = 70 um once; the cap is longer than the paper's 5 ms because
    // cells that jam at the diverging apex pass later (docs/model.md, "The paper's cases").
    stop: AllCellsPassed(max_time_s: {max_time_ms:.1f}e-3),
    observe: (flux: (parent_x_m: 20.0e-6, branch_x_m: 70.0e-6, split_y_m: {cy}e-6)),
{snap_note}    output: (vtk_every_s: 2.5e-4, snapshot_times_s: [{snaps}]),
    cells: (
        kernel: Cosine,
        // k_b: the paper's k_l = k_b = 3.0e-13 "N m", an energy of a 1 cm slab: 3e-11 J/m.
        // widen_gap: where the paper's gap is narrower than the cell plus the contact range
        // (s* = 0.9), the file keeps its line and its cells move apart along it.
        files: [
{file_txt},
        ],
        // Exact mirror symmetry is an equilibrium no real computation sits on: the cells start
        // at most 0.05 um from the paper's spots (seed 1); validation/REPORT.md has 8 seeds.
        perturb: (seed: 1, max_shift_m: 0.05e-6),
{ref_txt}    ),
)
"""


def main():
    ref = load_reference()
    for geom in ["sym", "asym"]:
        table = "Table 2" if geom == "sym" else "Table 3"
        for s in ["0.481", "0.7", "0.9"]:
            for h in ["0", "2.5", "5"]:
                name = f"{geom}_s{s}_h{h}"
                txt = case(name, geom, [(8, 3.75, 20.0 + float(h), s)],
                           f"{table}: 8 cells, s* = {s}, one file on y = 20 + {h} um.",
                           TABLE_MAX_TIME_MS, (table, ref[(geom, s, h)]))
                open(os.path.join(HERE, name + ".ron"), "w").write(txt)
        series = {8: [(8, 3.75, 20.0)], 16: [(8, 3.75, 15.0), (8, 3.75, 25.0)],
                  44: [(22, 3.75, 15.0), (22, 3.75, 25.0)], 80: [(40, 2.5, 15.0), (40, 2.5, 25.0)]}
        for n, files in series.items():
            name = f"{geom}_hct{n}"
            txt = case(name, geom, [(c, gap, y, "0.481") for (c, gap, y) in files],
                       f"Hematocrit series: {n} healthy cells (s* = 0.481), "
                       + ("one coaxial file." if n == 8 else "two files on y = 20 -+ 5 um."),
                       HCT_MAX_TIME_MS)
            open(os.path.join(HERE, name + ".ron"), "w").write(txt)


if __name__ == "__main__":
    main()
