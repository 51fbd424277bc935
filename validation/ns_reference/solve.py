#!/usr/bin/env python3
"""Finite-element Navier-Stokes reference for the EMPTY bifurcations (no cells).

Independent of rbcflow: steady incompressible Navier-Stokes, Taylor-Hood P2-P1 on a curved
(quadratic, isoparametric) triangular mesh made by gmsh, assembled with scikit-fem and solved
by Newton's method with a sparse direct solver. The box is TRULY periodic in x (the degrees of
freedom on x = 140 um are identified with those on x = 0 um) and driven by the uniform body force
G = 1.2e6 Pa/m, exactly like the LBM cases cases/empty_{symmetric,asymmetric}.ron.

    python3 validation/ns_reference/solve.py [--geometry sym|asym|both] [--h 1 0.5 0.25 ...]

--h is the mesh size in micrometres (uniform, with extra grading towards the four re-entrant
corners where the strip walls meet the big ellipse unless --no-grade). For every geometry and h
it writes, next to this file:

    {sym,asym}_h{H}.json           fluxes per unit depth (m^2/s), flow ratio, u_max, mesh and
                                    solver statistics
    {sym,asym}_h{H}_profiles.csv   station,x_m,y_m,ux_m_s,uy_m_s at the five stations, on the
                                    LBM node centres y = (j + 0.5) * 0.25 um that are fluid
    {sym,asym}_h{H}_solution.npz   the mesh and the solution (git-ignored; compare.py uses it
                                    to sample the FEM field on the LBM's own columns)

Everything in the output is SI. Internally lengths are in micrometres and velocities in units
of U0 = G L0^2 / mu (L0 = 1 um), which makes the system well scaled:
    Re0 (u.grad)u - lap u + grad p = e_x,   div u = 0,   Re0 = rho U0 L0 / mu.
"""
import argparse
import json
import os
import sys
import time

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from scipy.spatial import cKDTree

HERE = os.path.dirname(os.path.abspath(__file__))

# ---- physical parameters (SI) -------------------------------------------------------------
RHO = 1000.0          # kg/m^3
MU = 1.2e-3           # Pa s
G = 1.2e6             # Pa/m, body force per unit volume along +x
L0 = 1e-6             # length unit used internally (m)
U0 = G * L0 ** 2 / MU  # velocity unit used internally (m/s) = 1e-3
RE0 = RHO * U0 * L0 / MU

# ---- geometry (micrometres) ---------------------------------------------------------------
LX, LY = 140.0, 40.0
STRIP = (10.0, 30.0)
BIG = (70.0, 20.0, 34.0, 18.0)        # centre x, centre y, semi-axis x, semi-axis y
ISLAND_AXES = (20.0, 8.0)
ISLAND_CY = {"sym": 20.0, "asym": 23.0}
STATIONS = [("parent", 20.0), ("diverging_apex", 50.0), ("mid", 70.0),
            ("converging_apex", 90.0), ("outlet", 138.0)]
PARENT_X, BRANCH_X = 20.0, 70.0
LBM_DX_PROFILE = 0.25                  # profile y points: LBM node centres at this spacing


def sparse_solve(A, b):
    """Direct solve: MKL PARDISO (pypardiso, METIS ordering) if installed, else SuperLU."""
    try:
        import pypardiso
    except ImportError:
        pypardiso = None
    if pypardiso is not None:
        ps = pypardiso.PyPardisoSolver(mtype=11)
        ps.set_iparm(8, 10)          # up to 10 steps of iterative refinement
        x = ps.solve(sp.csr_matrix(A), b)
        ps.free_memory(everything=True)
        return x, "pardiso"
    lu = spla.splu(sp.csc_matrix(A), permc_spec="COLAMD")
    return lu.solve(b), "superlu"


def in_fluid(x, y, cy):
    """The reference indicator (docs/model.md, "The geometry"), micrometres."""
    x = np.asarray(x, float)
    y = np.asarray(y, float)
    bx, by, ba, bb = BIG
    a2, b2 = ISLAND_AXES
    strip = (y >= STRIP[0]) & (y <= STRIP[1])
    big = ((x - bx) / ba) ** 2 + ((y - by) / bb) ** 2 <= 1.0
    island = ((x - bx) / a2) ** 2 + ((y - cy) / b2) ** 2 < 1.0
    return (strip | big) & ~island


def fluid_intervals(x, cy):
    """Exact fluid intervals [(y0, y1), ...] on the vertical line at x (micrometres)."""
    bx, by, ba, bb = BIG
    a2, b2 = ISLAND_AXES
    lo, hi = STRIP
    s = 1.0 - ((x - bx) / ba) ** 2
    if s > 0:
        half = bb * np.sqrt(s)
        lo, hi = min(lo, by - half), max(hi, by + half)
    ivs = [(lo, hi)]
    s = 1.0 - ((x - bx) / a2) ** 2
    if s > 0:
        half = b2 * np.sqrt(s)
        ivs = [(lo, cy - half), (cy + half, hi)]
    return ivs


# ---- mesh ----------------------------------------------------------------------------------
def build_mesh(h, cy, grade=True, corner_radius=4.0, corner_exponent=0.6, min_ratio=1 / 40):
    """Quadratic triangle mesh of the periodic bifurcation; returns (points 2xN, triangle6 6xM)."""
    import gmsh
    gmsh.initialize()
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.option.setNumber("General.NumThreads", 1)
        gmsh.model.add("bifurcation")
        occ = gmsh.model.occ
        bx, by, ba, bb = BIG
        rect = occ.addRectangle(0, STRIP[0], 0, LX, STRIP[1] - STRIP[0])
        big = occ.addDisk(bx, by, 0, ba, bb)
        isl = occ.addDisk(bx, cy, 0, *ISLAND_AXES)
        fused, _ = occ.fuse([(2, rect)], [(2, big)])
        occ.cut(fused, [(2, isl)])
        occ.synchronize()
        eps = 1e-6
        left = gmsh.model.getEntitiesInBoundingBox(-eps, STRIP[0] - eps, -eps, eps, STRIP[1] + eps, eps, 1)
        right = gmsh.model.getEntitiesInBoundingBox(LX - eps, STRIP[0] - eps, -eps, LX + eps, STRIP[1] + eps, eps, 1)
        assert len(left) == 1 and len(right) == 1, (left, right)
        gmsh.model.mesh.setPeriodic(1, [right[0][1]], [left[0][1]],
                                    [1, 0, 0, LX, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1])
        # Size: h everywhere, graded as h (d/R)^(1-exponent)... towards the re-entrant corners
        # where the strip walls y = 10, 30 meet the big ellipse (a Stokes corner singularity).
        gmsh.option.setNumber("Mesh.MeshSizeFromCurvature", 0)
        gmsh.option.setNumber("Mesh.MeshSizeExtendFromBoundary", 0)
        gmsh.option.setNumber("Mesh.MeshSizeFromPoints", 0)
        gmsh.option.setNumber("Mesh.MeshSizeMax", h)
        gmsh.option.setNumber("Mesh.MeshSizeMin", h * min_ratio)
        if grade:
            corners = []
            for tag in gmsh.model.getEntities(0):
                px, py, _ = gmsh.model.getValue(0, tag[1], [])
                if 1.0 < px < LX - 1.0 and (abs(py - STRIP[0]) < 1e-9 or abs(py - STRIP[1]) < 1e-9):
                    corners.append(tag[1])
            assert len(corners) == 4, corners
            dist = gmsh.model.mesh.field.add("Distance")
            gmsh.model.mesh.field.setNumbers(dist, "PointsList", corners)
            f = gmsh.model.mesh.field.add("MathEval")
            gmsh.model.mesh.field.setString(
                f, "F", f"{h}*Max({min_ratio}, Min(1, (F{dist}/{corner_radius})^{1 - corner_exponent}))")
            gmsh.model.mesh.field.setAsBackgroundMesh(f)
        gmsh.option.setNumber("Mesh.Algorithm", 6)
        gmsh.model.mesh.generate(2)
        gmsh.model.mesh.setOrder(2)
        tags, xyz, _ = gmsh.model.mesh.getNodes()
        _, ntags = gmsh.model.mesh.getElementsByType(9)   # 6-node triangles
    finally:
        gmsh.finalize()
    index = np.full(int(tags.max()) + 1, -1, dtype=np.int64)
    index[tags.astype(np.int64)] = np.arange(len(tags))
    p = xyz.reshape(-1, 3)[:, :2].T.copy()
    t = index[ntags.astype(np.int64)].reshape(-1, 6).T.copy()
    used = np.unique(t)
    if len(used) != p.shape[1]:            # drop geometry nodes not in any triangle
        remap = np.full(p.shape[1], -1, dtype=np.int64)
        remap[used] = np.arange(len(used))
        p, t = p[:, used], remap[t]
    return p, t


def skfem_mesh(p, t6):
    from skfem import MeshTri2
    # gmsh may orient some triangles clockwise; skfem wants counter-clockwise
    a, b, c = p[:, t6[0]], p[:, t6[1]], p[:, t6[2]]
    cw = (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]) < 0
    if cw.any():
        t6 = t6.copy()
        t6[1, cw], t6[2, cw] = t6[2, cw].copy(), t6[1, cw].copy()   # swap vertices 1, 2
        t6[3, cw], t6[5, cw] = t6[5, cw].copy(), t6[3, cw].copy()   # edges (0,1) <-> (2,0)
    return MeshTri2(p, t6)


# ---- point evaluation on the curved mesh ---------------------------------------------------
class Evaluator:
    """Evaluates P2 fields at arbitrary points of a MeshTri2 (skfem has no element finder for
    curved meshes): k nearest elements by centroid, unclipped Newton inversion of each one's
    quadratic map, keep the element whose reference point is most inside."""

    def __init__(self, mesh, ubasis):
        from skfem import ElementTriP2
        self.mesh = mesh
        self.e = ElementTriP2()
        self.gdofs = mesh.dofs.element_dofs          # geometry nodes per element (6 x M)
        self.X = mesh.doflocs
        self.udofs = ubasis.element_dofs
        cent = mesh.p[:, mesh.t].mean(axis=1)
        self.tree = cKDTree(cent.T)

    def _phi(self, X):
        return np.array([self.e.lbasis(X, k)[0] for k in range(6)]), \
            np.array([self.e.lbasis(X, k)[1] for k in range(6)])

    def _invert(self, pts, cells):
        Xr = np.full((2, pts.shape[1]), 1 / 3)
        nodes = self.X[:, self.gdofs[:, cells]]          # 2 x 6 x n
        for _ in range(30):
            phi, dphi = self._phi(Xr)                   # 6 x n, 6 x 2 x n
            F = np.einsum('ikn,kn->in', nodes, phi)
            J = np.einsum('ikn,kjn->ijn', nodes, dphi)
            det = J[0, 0] * J[1, 1] - J[0, 1] * J[1, 0]
            r = pts - F
            d0 = (J[1, 1] * r[0] - J[0, 1] * r[1]) / det
            d1 = (-J[1, 0] * r[0] + J[0, 0] * r[1]) / det
            Xr = Xr + np.array([d0, d1])
            if max(np.abs(d0).max(), np.abs(d1).max()) < 1e-13:
                break
        return Xr

    def locate(self, pts, k=12):
        k = min(k, self.mesh.t.shape[1])
        _, cand = self.tree.query(pts.T, k)
        best_m = np.full(pts.shape[1], -np.inf)
        best_c = np.zeros(pts.shape[1], dtype=np.int64)
        best_X = np.zeros_like(pts)
        for j in range(k):
            cells = cand[:, j]
            Xr = self._invert(pts, cells)
            m = np.minimum(np.minimum(Xr[0], Xr[1]), 1 - Xr[0] - Xr[1])
            m = np.where(np.isfinite(m), m, -np.inf)
            better = m > best_m
            best_m[better], best_c[better], best_X[:, better] = m[better], cells[better], Xr[:, better]
        # points in the exact fluid but a hair outside the curved mesh: evaluate at the nearest
        # point of the best element (clip to the reference triangle); the velocity there is ~0
        outside = best_m < -1e-9
        Xc = np.clip(best_X, 0, 1)
        s = Xc.sum(axis=0)
        Xc[:, s > 1] /= s[s > 1]
        best_X[:, outside] = Xc[:, outside]
        return best_c, best_X, best_m

    def matrix(self, pts):
        """Sparse matrix E with E @ u = values of the P2 field u at pts."""
        cells, Xr, m = self.locate(pts)
        phi, _ = self._phi(Xr)
        rows = np.tile(np.arange(pts.shape[1]), 6)
        cols = self.udofs[:, cells].ravel()
        return sp.coo_matrix((phi.ravel(), (rows, cols)), shape=(pts.shape[1], self.udofs.max() + 1)).tocsr(), m


# ---- solver --------------------------------------------------------------------------------
def solve(mesh, tol=1e-10, max_newton=12, log=print):
    from skfem import Basis, ElementTriP1, ElementTriP2, BilinearForm, LinearForm, asm
    from skfem.helpers import dot, grad

    ub = Basis(mesh, ElementTriP2(), intorder=6)
    pb = Basis(mesh, ElementTriP1(), intorder=6)
    Nu, Np = ub.N, pb.N

    @BilinearForm
    def lap(u, v, w):
        return dot(grad(u), grad(v))

    @BilinearForm
    def mass(u, v, w):
        return u * v

    @BilinearForm
    def dx_form(u, q, w):
        return grad(u)[0] * q

    @BilinearForm
    def dy_form(u, q, w):
        return grad(u)[1] * q

    @BilinearForm
    def adv(u, v, w):           # Re0 (w . grad u) v
        return RE0 * (w.a.value * grad(u)[0] + w.b.value * grad(u)[1]) * v

    def react(comp_i, comp_j):  # Re0 du_j (d u0_i / d x_j) v
        @BilinearForm
        def f(u, v, w):
            ui = w.a if comp_i == 0 else w.b
            return RE0 * u * grad(ui)[comp_j] * v
        return f

    @LinearForm
    def one(v, w):
        return v

    t0 = time.time()
    A = asm(lap, ub)
    Bx = asm(dx_form, ub, pb)        # (Np, Nu): int q du/dx
    By = asm(dy_form, ub, pb)
    fx = asm(one, ub)                # body force (= 1 in these units) along x
    area_w = fx.copy()               # int phi_i dA, used for the volume-averaged flux
    log(f"  assembled Stokes blocks: Nu = {Nu} per component, Np = {Np} ({time.time() - t0:.1f} s)")

    # periodic identification and no-slip elimination, as a prolongation P: reduced -> full
    xu = ub.doflocs
    xp = pb.doflocs
    bfac = mesh.boundary_facets()
    fmid = mesh.p[:, mesh.facets[:, bfac]].mean(axis=1)
    per = (np.abs(fmid[0]) < 1e-9) | (np.abs(fmid[0] - LX) < 1e-9)
    wall_dofs = ub.get_dofs(facets=bfac[~per]).flatten()

    def periodic_map(x, fixed):
        n = x.shape[1]
        master = np.arange(n)
        L = np.nonzero(np.abs(x[0]) < 1e-9)[0]
        R = np.nonzero(np.abs(x[0] - LX) < 1e-9)[0]
        tree = cKDTree(x[1, L][:, None])
        d, j = tree.query(x[1, R][:, None])
        assert len(L) == len(R) and d.max() < 1e-7, (len(L), len(R), d.max())
        master[R] = L[j]
        keep = np.ones(n, bool)
        keep[R] = False
        keep[fixed] = False
        red = -np.ones(n, dtype=np.int64)
        red[keep] = np.arange(keep.sum())
        cols = red[master]
        rows = np.nonzero(cols >= 0)[0]
        return sp.csr_matrix((np.ones(len(rows)), (rows, cols[rows])), shape=(n, keep.sum()))

    Pu = periodic_map(xu, wall_dofs)
    # pin one pressure dof (the pressure is periodic and defined up to a constant)
    pin = int(np.argmin((xp[0] - 20.0) ** 2 + (xp[1] - 20.0) ** 2))
    Pp = periodic_map(xp, np.array([pin]))
    P = sp.block_diag([Pu, Pu, Pp]).tocsr()
    nfull = 2 * Nu + Np

    def full_system(J11, J12, J21, J22):
        K = sp.bmat([[J11, J12, -Bx.T], [J21, J22, -By.T], [-Bx, -By, None]], format="csr")
        return K

    F = np.concatenate([fx, np.zeros(Nu), np.zeros(Np)])
    stats = {"Nu": int(Nu), "Np": int(Np), "unknowns_reduced": int(P.shape[1]), "newton": []}

    # Stokes initial guess
    t0 = time.time()
    K = full_system(A, None, None, A)
    Kr = (P.T @ K @ P).tocsr()
    xr, how = sparse_solve(Kr, P.T @ F)
    x = P @ xr
    tlu = time.time() - t0
    stats["stokes_solve_s"] = tlu
    stats["linear_solver"] = how
    log(f"  Stokes solve: {P.shape[1]} unknowns, {tlu:.1f} s ({how})")

    for it in range(max_newton):
        t0 = time.time()
        ux, uy = x[:Nu], x[Nu:2 * Nu]
        wa, wb = ub.interpolate(ux), ub.interpolate(uy)
        C = asm(adv, ub, a=wa, b=wb)
        Nxx = asm(react(0, 0), ub, a=wa, b=wb)
        Nxy = asm(react(0, 1), ub, a=wa, b=wb)
        Nyx = asm(react(1, 0), ub, a=wa, b=wb)
        Nyy = asm(react(1, 1), ub, a=wa, b=wb)
        Kp = full_system(A + C, None, None, A + C)          # Picard operator: K(u) x = F at the solution
        R = P.T @ (Kp @ x - F)
        rnorm = np.linalg.norm(R) / np.linalg.norm(P.T @ F)
        if rnorm < tol:
            stats["newton"].append({"iter": it, "residual": float(rnorm)})
            log(f"  Newton {it}: residual {rnorm:.2e} -> converged")
            break
        J = full_system(A + C + Nxx, Nxy, Nyx, A + C + Nyy)
        Jr = (P.T @ J @ P).tocsr()
        dx, _ = sparse_solve(Jr, -R)
        x = x + P @ dx
        step = np.linalg.norm(dx) / np.linalg.norm(P.T @ x)
        stats["newton"].append({"iter": it, "residual": float(rnorm), "step": float(step),
                                "time_s": time.time() - t0})
        log(f"  Newton {it}: residual {rnorm:.2e}, step {step:.2e} ({time.time() - t0:.1f} s)")
    else:
        raise RuntimeError("Newton did not converge")

    ux, uy, pr = x[:Nu], x[Nu:2 * Nu], x[2 * Nu:]
    # discrete divergence check: the L2 norm of div u relative to |grad u|
    divu = ub.interpolate(ux).grad[0] + ub.interpolate(uy).grad[1]
    stats["div_l2_rel"] = float(np.sqrt(np.sum(divu ** 2 * ub.dx)) /
                                np.sqrt(np.sum((ub.interpolate(ux).grad ** 2).sum(axis=0) * ub.dx)))
    stats["q_volume_avg_m2_s"] = float(area_w @ ux / LX * U0 * L0)   # (1/L) int u_x dA
    stats["fluid_area_um2"] = float(area_w.sum())
    return ub, pb, ux, uy, pr, stats


# ---- post-processing -----------------------------------------------------------------------
def line_flux(ev, ux, x0, y0, y1, panel=0.05, order=6):
    """int_{y0}^{y1} u_x(x0, y) dy in internal units, composite Gauss-Legendre."""
    n = max(8, int(np.ceil((y1 - y0) / panel)))
    g, wg = np.polynomial.legendre.leggauss(order)
    edges = np.linspace(y0, y1, n + 1)
    a, b = edges[:-1, None], edges[1:, None]
    y = (0.5 * (b - a) * g[None] + 0.5 * (a + b)).ravel()
    wt = (0.5 * (b - a) * wg[None]).ravel()
    E, _ = ev.matrix(np.vstack([np.full_like(y, x0), y]))
    return float(wt @ (E @ ux))


def fluxes(ev, ux, cy):
    par = fluid_intervals(PARENT_X, cy)
    assert len(par) == 1
    q_par = line_flux(ev, ux, PARENT_X, *par[0])
    lo, up = fluid_intervals(BRANCH_X, cy)
    q_lo = line_flux(ev, ux, BRANCH_X, *lo)
    q_up = line_flux(ev, ux, BRANCH_X, *up)
    s = U0 * L0
    return q_par * s, q_up * s, q_lo * s


def profile_points(cy, stations=STATIONS, dy=LBM_DX_PROFILE):
    rows = []
    ys = (np.arange(int(round(LY / dy))) + 0.5) * dy
    for name, xs in stations:
        keep = in_fluid(np.full_like(ys, xs), ys, cy)
        for y in ys[keep]:
            rows.append((name, xs, y))
    return rows


def sample(ev, ux, uy, pts):
    E, m = ev.matrix(pts)
    return (E @ ux) * U0, (E @ uy) * U0, m


def tag(h):
    return f"{h:g}"


def run_one(geom, h, grade, log=print):
    cy = ISLAND_CY[geom]
    log(f"== {geom}, h = {h:g} um{' (corner-graded)' if grade else ''}")
    t_all = time.time()
    t0 = time.time()
    p, t6 = build_mesh(h, cy, grade=grade)
    mesh = skfem_mesh(p, t6)
    t_mesh = time.time() - t0
    log(f"  mesh: {mesh.t.shape[1]} triangles, {mesh.nvertices} vertices ({t_mesh:.1f} s)")
    t0 = time.time()
    ub, pb, ux, uy, pr, st = solve(mesh, log=log)
    t_solve = time.time() - t0
    ev = Evaluator(mesh, ub)
    q_par, q_up, q_lo = fluxes(ev, ux, cy)
    speed = np.hypot(ux, uy) * U0
    imax = int(np.argmax(speed))
    out = {
        "geometry": geom,
        "command": "python3 validation/ns_reference/solve.py " + " ".join(sys.argv[1:]),
        "island_centre_m": [70e-6, cy * 1e-6],
        "h_m": h * 1e-6,
        "corner_graded": bool(grade),
        "periodicity": "true x-periodic (dofs on x = 140 um identified with x = 0 um), uniform body force G",
        "elements": "Taylor-Hood P2-P1, isoparametric quadratic triangles (gmsh), scikit-fem",
        "G_pa_m": G, "density_kg_m3": RHO, "viscosity_pa_s": MU,
        "triangles": int(mesh.t.shape[1]),
        "flux_m2_s": {"parent": q_par, "upper": q_up, "lower": q_lo},
        "parent": q_par, "upper": q_up, "lower": q_lo,
        "flow_ratio": q_par / min(q_up, q_lo),
        "branch_sum_over_parent_minus_1": (q_up + q_lo) / q_par - 1,
        "q_volume_avg_m2_s": st["q_volume_avg_m2_s"],
        "u_max": float(speed[imax]),
        "u_max_at_m": [float(ub.doflocs[0, imax] * 1e-6), float(ub.doflocs[1, imax] * 1e-6)],
        "reynolds_umax_w_nu": float(speed[imax] * 20e-6 * RHO / MU),
        "div_l2_rel": st["div_l2_rel"],
        "fluid_area_m2": st["fluid_area_um2"] * 1e-12,
        "unknowns": st["unknowns_reduced"],
        "newton": st["newton"],
        "mesh_s": t_mesh, "solve_s": t_solve,
    }
    # straight-channel sanity check against Poiseuille with the same flux (the parent line is a
    # straight channel 22 um from the bulge; the flow there is fully developed)
    prow = profile_points(cy, stations=[("parent", PARENT_X)])
    pts = np.array([[r[1], r[2]] for r in prow]).T
    uxs, _, _ = sample(ev, ux, uy, pts)
    yy = pts[1]
    pois = 6 * q_par / (20e-6) ** 3 * (yy - 10) * (30 - yy) * 1e-12
    out["parent_profile_vs_poiseuille_same_flux_max_rel"] = float(np.abs(uxs - pois).max() / pois.max())

    rows = profile_points(cy)
    pts = np.array([[r[1], r[2]] for r in rows]).T
    uxs, uys, m = sample(ev, ux, uy, pts)
    out["profile_points_outside_mesh"] = int((m < -1e-9).sum())
    out["total_s"] = time.time() - t_all
    base = os.path.join(HERE, f"{geom}_h{tag(h)}{'' if grade else '_uniform'}")
    with open(base + ".json", "w") as f:
        json.dump(out, f, indent=2)
    with open(base + "_profiles.csv", "w") as f:
        f.write("station,x_m,y_m,ux_m_s,uy_m_s\n")
        for (name, xs, y), a, b in zip(rows, uxs, uys):
            f.write(f"{name},{xs * 1e-6:.6e},{y * 1e-6:.6e},{a:.10e},{b:.10e}\n")
    np.savez_compressed(base + "_solution.npz", p=p, t6=t6, ux=ux, uy=uy, pr=pr,
                        cy=cy, h=h, U0=U0, L0=L0)
    log(f"  parent {q_par:.6e}  upper {q_up:.6e}  lower {q_lo:.6e}  ratio {out['flow_ratio']:.6f}  "
        f"u_max {out['u_max']:.5e}  sum/parent-1 {out['branch_sum_over_parent_minus_1']:+.1e}  "
        f"vol-avg/parent-1 {out['q_volume_avg_m2_s'] / q_par - 1:+.1e}  ({out['total_s']:.1f} s)")
    return out


def load_solution(path):
    """(evaluator, ux, uy) in internal units from a *_solution.npz written by run_one."""
    from skfem import Basis, ElementTriP2
    d = np.load(path)
    mesh = skfem_mesh(d["p"], d["t6"])
    ub = Basis(mesh, ElementTriP2(), intorder=6)
    return Evaluator(mesh, ub), d["ux"], d["uy"], float(d["cy"])


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--geometry", choices=["sym", "asym", "both"], default="both")
    ap.add_argument("--h", type=float, nargs="+", default=[1.0, 0.5, 0.25],
                    help="mesh sizes in micrometres (default 1 0.5 0.25)")
    ap.add_argument("--no-grade", action="store_true", help="no grading towards the re-entrant corners")
    args = ap.parse_args()
    geoms = ["sym", "asym"] if args.geometry == "both" else [args.geometry]
    for g in geoms:
        for h in args.h:
            run_one(g, h, not args.no_grade, log=lambda s: print(s, flush=True))


if __name__ == "__main__":
    main()
