#!/usr/bin/env python3
"""Write the paper's cases (Tables 2-3 and the hematocrit series) as RON files.

    python3 cases/paper/generate.py

Every file is self-contained; this script only saves typing and keeps them consistent.
"""
import os

HERE = os.path.dirname(os.path.abspath(__file__))
ISLAND = {"sym": 20.0, "asym": 23.0}
NAMES = {"sym": "symmetric", "asym": "asymmetric"}


def case(name, geom, files, comment, k_b=3.0e-13):
    cy = ISLAND[geom]
    file_txt = ",\n".join(
        f"            (count: {n}, gap_m: {gap:.2f}e-6, first_x_m: 2.5e-6, y_m: {y:.1f}e-6,\n"
        f"             reduced_area: {s}, k_b: {k_b:.1e})"
        for (n, gap, y, s) in files
    )
    return f"""// {comment}
// The paper's {NAMES[geom]} bifurcation (shared/design/geometry.md), G = 1.2e6 Pa/m, SI units.
// Written by cases/paper/generate.py.
//
// Membrane constants are energies per unit depth (J/m), k_l = k_b, k_s = 1e4 k_b; see the
// README's "Membrane stiffness" section for what the paper's k_b means in this reading.
Case(
    name: "{name}",
    fluid: (density_kg_m3: 1000.0, viscosity_pa_s: 1.2e-3),
    lattice: (dx_m: 0.25e-6, tau: 1.0, collision: Trt, precision: F64),
    drive: (pressure_gradient_pa_m: 1.2e6),
    domain: (origin_m: (0.0, 0.0), size_m: (140.0e-6, 40.0e-6)),
    geometry: [
        Union(Strip(y_min_m: 10.0e-6, y_max_m: 30.0e-6)),
        Union(Ellipse(centre_m: (70.0e-6, 20.0e-6), semi_axes_m: (34.0e-6, 18.0e-6))),
        Difference(Ellipse(centre_m: (70.0e-6, {cy}e-6), semi_axes_m: (20.0e-6, 8.0e-6))),
    ],
    // The tables need each cell's first passage through x = 70 um only.
    stop: AllCellsPassed(max_time_s: 5.0e-3),
    observe: (flux: (parent_x_m: 20.0e-6, branch_x_m: 70.0e-6, split_y_m: {cy}e-6)),
    output: (vtk_every_s: 2.5e-4, snapshot_times_s: [0.5e-3, 1.0e-3, 1.5e-3, 2.0e-3, 3.0e-3]),
    cells: (
        kernel: Cosine,
        files: [
{file_txt},
        ],
    ),
)
"""


def main():
    for geom in ["sym", "asym"]:
        for s in ["0.481", "0.7", "0.9"]:
            for h in ["0", "2.5", "5"]:
                name = f"{geom}_s{s}_h{h}"
                txt = case(name, geom, [(8, 3.75, 20.0 + float(h), s)],
                           f"Table {2 if geom == 'sym' else 3}: 8 cells, s* = {s}, one file at y = 20 + {h} um.")
                open(os.path.join(HERE, name + ".ron"), "w").write(txt)
        series = {8: [(8, 3.75, 20.0)], 16: [(8, 3.75, 15.0), (8, 3.75, 25.0)],
                  44: [(22, 3.75, 15.0), (22, 3.75, 25.0)], 80: [(40, 2.5, 15.0), (40, 2.5, 25.0)]}
        for n, files in series.items():
            name = f"{geom}_hct{n}"
            txt = case(name, geom, [(c, gap, y, "0.481") for (c, gap, y) in files],
                       f"Hematocrit series: {n} healthy cells (s* = 0.481), "
                       + ("one coaxial file." if n == 8 else "two files at y = 20 -+ 5 um."))
            open(os.path.join(HERE, name + ".ron"), "w").write(txt)


if __name__ == "__main__":
    main()
