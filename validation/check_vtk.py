#!/usr/bin/env python3
"""Check a run's VTK output with VTK itself (the library ParaView is built on).

    pip install vtk matplotlib
    python3 validation/check_vtk.py OUT_DIR [--png FILE]

Reads OUT_DIR/vtk/series.pvd, opens every listed .vti with vtkXMLImageDataReader, checks the
point arrays (velocity: 3 components, pressure, wall), their sizes and that they are finite,
and prints one line per file. With --png, draws the speed of the last snapshot.
"""
import argparse
import os
import sys
import xml.etree.ElementTree as ET

import numpy as np
import vtk
from vtk.util.numpy_support import vtk_to_numpy


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("out_dir")
    ap.add_argument("--png")
    a = ap.parse_args()
    vdir = os.path.join(a.out_dir, "vtk")
    tree = ET.parse(os.path.join(vdir, "series.pvd"))
    sets = tree.getroot().find("Collection").findall("DataSet")
    assert sets, "series.pvd lists no data sets"
    last = None
    for ds in sets:
        path = os.path.join(vdir, ds.get("file"))
        if path.endswith(".vtp"):
            r = vtk.vtkXMLPolyDataReader()
            r.SetFileName(path)
            r.Update()
            if r.GetErrorCode() != 0:
                sys.exit(f"{path}: VTK could not read it")
            poly = r.GetOutput()
            pd = poly.GetPointData()
            names = {pd.GetArrayName(i) for i in range(pd.GetNumberOfArrays())}
            assert names == {"force", "velocity"}, names
            ids = vtk_to_numpy(poly.GetCellData().GetArray("cell_id"))
            pts = vtk_to_numpy(poly.GetPoints().GetData())
            assert np.all(np.isfinite(pts))
            print(f"{ds.get('file')}: t = {float(ds.get('timestep')):.4e} s, {poly.GetNumberOfCells()} cells "
                  f"(ids {ids.min()}..{ids.max()}), {poly.GetNumberOfPoints()} membrane nodes")
            continue
        r = vtk.vtkXMLImageDataReader()
        r.SetFileName(path)
        r.Update()
        if r.GetErrorCode() != 0:
            sys.exit(f"{path}: VTK could not read it")
        img = r.GetOutput()
        nx, ny, nz = img.GetDimensions()
        pd = img.GetPointData()
        arrays = {pd.GetArrayName(i): vtk_to_numpy(pd.GetArray(i)) for i in range(pd.GetNumberOfArrays())}
        assert set(arrays) == {"velocity", "pressure", "wall"}, arrays.keys()
        assert arrays["velocity"].shape == (nx * ny, 3)
        for k, v in arrays.items():
            assert v.shape[0] == nx * ny, k
            assert np.all(np.isfinite(v)), f"{path}: {k} has non-finite values"
        speed = np.linalg.norm(arrays["velocity"], axis=1)
        print(f"{ds.get('file')}: t = {float(ds.get('timestep')):.4e} s, {nx} x {ny}, origin "
              f"{img.GetOrigin()[:2]}, spacing {img.GetSpacing()[0]:.3e} m, max speed {speed.max():.4e} m/s, "
              f"pressure {arrays['pressure'].min():.3e}..{arrays['pressure'].max():.3e} Pa")
        last = (img, arrays, nx, ny)
    if a.png:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        img, arrays, nx, ny = last
        ox, oy, _ = img.GetOrigin()
        dx = img.GetSpacing()[0]
        speed = np.linalg.norm(arrays["velocity"], axis=1).reshape(ny, nx) * 100.0
        wall = arrays["wall"].reshape(ny, nx)
        speed = np.ma.masked_where(wall > 0, speed)
        ext = [(ox - dx / 2) * 1e6, (ox + (nx - 0.5) * dx) * 1e6, (oy - dx / 2) * 1e6, (oy + (ny - 0.5) * dx) * 1e6]
        fig, ax = plt.subplots(figsize=(10, 3.3))
        cmap = plt.get_cmap("viridis").copy()
        cmap.set_bad("0.25")
        im = ax.imshow(speed, origin="lower", extent=ext, cmap=cmap)
        fig.colorbar(im, ax=ax, label="speed (cm/s)")
        ax.set_xlabel("x (um)")
        ax.set_ylabel("y (um)")
        fig.tight_layout()
        fig.savefig(a.png, dpi=120)
        print(f"wrote {a.png}")


if __name__ == "__main__":
    main()
