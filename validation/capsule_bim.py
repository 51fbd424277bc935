#!/usr/bin/env python3
"""An independent Stokes-flow reference for rbcflow's membrane: a boundary-integral solution
of the same spring ring in unbounded simple shear, viscosity ratio 1.

    python3 validation/capsule_bim.py --ca 0.1 [--reduced-area 1.0] [--check]

The membrane is rbcflow's (docs/model.md, "The membrane"), written again here from its
equations, not from its code: N nodes on a ring of radius r0, springs with energy
k_l/2 sum ((l - l0)/l0)^2, bending k_b/2 sum (1 - cos theta)/(1 + cos theta), an area penalty
k_s/2 ((A - A_e)/A_e)^2, with k_l = k_b, k_s = 1e4 k_b, l0 = 2 r0 sin(pi/N), A_e = s* pi r0^2.
Its node forces F_i = -dE/dx_i (checked against finite differences of E by --check).

With equal viscosities inside and out, the velocity anywhere is the undisturbed shear plus
the single-layer potential of the membrane's force density f:
    u(x) = (gammadot y, 0) + 1/(4 pi mu) int G(x - y) f(y) ds(y),
    G(r) = -ln|r| I + r r^T / |r|^2   (the 2D Stokeslet),
and the membrane moves with the fluid. The node forces become a force density linear on each
straight panel between two nodes, with the node values F_i / ds_i (ds_i: half the two
adjacent panels), which carries exactly the node forces. Panels away from the node are
integrated by Gauss-Legendre quadrature: those within 4 panels of the node on `--sub`
sub-panels of `--gauss` points each, the others with `--far-gauss` points; the two
panels that end at the node by the exact integrals of the logarithm along a straight panel
(int_0^1 ln t dt = -1, int_0^1 t ln t dt = -1/4) and of the constant r r^T/|r|^2. The nodes
are advanced by classical fourth-order Runge-Kutta. `--check` halves the time step and
doubles the quadrature and reports the change in D and the inclination (the reference's own
convergence), checks the forces against finite differences of the energy, and the velocity of
a circle under a uniform force density against its exact value.

Writes one JSON line to stdout: D (Taylor, from the polygon's inertia tensor, as rbcflow's
cells_shape.csv), the inclination (degrees, long axis to the flow), the tank-treading period
(s, twice the mean time between a node's crossings of half turns round the centroid, relative
to the long axis), the area drift, over the second half of the run, and the motion.
"""
import argparse
import json
import math
import sys

import numpy as np

MU = 1.2e-3          # Pa s
R0 = 2.8e-6          # m
N = 76
GAMMA = 1.0e4        # 1/s; only the scale of time: results are per Ca and s*


def params(ca, reduced_area, nodes=N, r0=R0, gamma=GAMMA, mu=MU):
    l0 = 2.0 * r0 * math.sin(math.pi / nodes)
    k_l = mu * gamma * r0 * l0 / ca
    return {"k_l": k_l, "k_b": k_l, "k_s": 1.0e4 * k_l, "l0": l0,
            "area_e": reduced_area * math.pi * r0 * r0}


def area(x):
    return 0.5 * np.sum(x[:, 0] * np.roll(x[:, 1], -1) - np.roll(x[:, 0], -1) * x[:, 1])


def energy(x, p):
    b = np.roll(x, -1, axis=0) - x
    a = x - np.roll(x, 1, axis=0)
    lb = np.linalg.norm(b, axis=1)
    la = np.linalg.norm(a, axis=1)
    c = np.sum(a * b, axis=1) / (la * lb)
    ds = (area(x) - p["area_e"]) / p["area_e"]
    return (0.5 * p["k_l"] * np.sum(((lb - p["l0"]) / p["l0"]) ** 2)
            + 0.5 * p["k_b"] * np.sum((1 - c) / (1 + c)) + 0.5 * p["k_s"] * ds * ds)


def forces(x, p):
    """F_i = -dE/dx_i, N/m."""
    g = np.zeros_like(x)
    b = np.roll(x, -1, axis=0) - x           # edge i: node i -> i+1
    lb = np.linalg.norm(b, axis=1)
    t = (p["k_l"] * (lb - p["l0"]) / p["l0"] ** 2 / lb)[:, None] * b
    g -= t
    g += np.roll(t, 1, axis=0)               # the edge i-1 pulls node i
    a = x - np.roll(x, 1, axis=0)            # node i's incoming edge
    la = np.linalg.norm(a, axis=1)
    lbb = lb
    c = np.sum(a * b, axis=1) / (la * lbb)
    dedc = 0.5 * p["k_b"] * (-2.0 / (1.0 + c) ** 2)
    dca = b / (la * lbb)[:, None] - (c / la ** 2)[:, None] * a
    dcb = a / (la * lbb)[:, None] - (c / lbb ** 2)[:, None] * b
    # a = x_i - x_{i-1}, b = x_{i+1} - x_i
    g += dedc[:, None] * (dca - dcb)
    g -= np.roll(dedc[:, None] * dca, -1, axis=0)   # onto node i-1 from node i's a
    g += np.roll(dedc[:, None] * dcb, 1, axis=0)    # onto node i+1 from node i's b
    ar = area(x)
    k = p["k_s"] * (ar - p["area_e"]) / p["area_e"] ** 2
    xp, xm = np.roll(x, -1, axis=0), np.roll(x, 1, axis=0)
    g[:, 0] += k * 0.5 * (xp[:, 1] - xm[:, 1])
    g[:, 1] += k * 0.5 * (xm[:, 0] - xp[:, 0])
    return -g


class Quadrature:
    """Gauss-Legendre points on [0, 1]: `gauss` points on each of `sub` sub-panels for the
    panels within `near` panels of the node, `far_gauss` points on the others (their
    integrands are smooth on the scale of the panel)."""

    def __init__(self, n, gauss, sub, near=4, far_gauss=4):
        def points(g, m):
            t, w = np.polynomial.legendre.leggauss(g)
            t, w = 0.5 * (t + 1.0), 0.5 * w
            ts = (np.arange(m)[:, None] + t[None, :]).ravel() / m
            return ts, np.tile(w, m) / m
        self.tn, self.wn = points(gauss, sub)
        self.tf, self.wf = points(far_gauss, 1)
        i = np.arange(n)[:, None]
        # Panel j = i + k (nodes j, j+1): k = 0 and k = -1 end at node i (done exactly).
        ks = [k for k in range(-near, near + 1) if k not in (0, -1)]
        self.near_j = (i + np.array(ks)[None, :]) % n           # (n, kn)
        far = np.ones((n, n), bool)
        far[np.repeat(np.arange(n), len(ks) + 2),
            np.concatenate([self.near_j, i % n, (i - 1) % n], axis=1).ravel()] = False
        self.far = far


def _panel_sum(x, b, phi, phin, L, ii, jj, t, w):
    """sum over the listed (target i, panel j) pairs of int G(x_i - y) f(y) ds, by the
    quadrature (t, w); ii, jj broadcast to the pairs' shape."""
    y = x[jj][..., None, :] + t[:, None] * b[jj][..., None, :]
    dens = (1 - t)[:, None] * phi[jj][..., None, :] + t[:, None] * phin[jj][..., None, :]
    r = x[ii][..., None, :] - y
    r2 = np.sum(r * r, axis=-1)
    rd = np.sum(r * dens, axis=-1)
    integrand = -0.5 * np.log(r2)[..., None] * dens + r * (rd / r2)[..., None]
    return np.einsum("...gk,g->...k", integrand, w) * L[jj][..., None]


def velocity(x, p, q, gamma=GAMMA, mu=MU):
    n = len(x)
    f = forces(x, p)
    b = np.roll(x, -1, axis=0) - x
    L = np.linalg.norm(b, axis=1)
    ds = 0.5 * (L + np.roll(L, 1))
    phi = f / ds[:, None]                    # force density at the nodes, N/m^2
    phin = np.roll(phi, -1, axis=0)
    ii = np.arange(n)
    # Far panels: few points; near panels: many.
    far = _panel_sum(x, b, phi, phin, L, ii[:, None], ii[None, :], q.tf, q.wf)
    u = np.sum(np.where(q.far[..., None], far, 0.0), axis=1)
    u += np.sum(_panel_sum(x, b, phi, phin, L, ii[:, None], q.near_j, q.tn, q.wn), axis=1)
    # The two panels ending at node i, exactly: panel i (i -> i+1) with t from node i, and
    # panel i-1 (i-1 -> i) with t from node i backwards.
    for (Lp, e, phi_here, phi_other) in (
        (L, b / L[:, None], phi, phin),
        (np.roll(L, 1), -np.roll(b, 1, axis=0) / np.roll(L, 1)[:, None], phi,
         np.roll(phi, 1, axis=0)),
    ):
        lnL = np.log(Lp)[:, None]
        log_part = -Lp[:, None] * (lnL * 0.5 * (phi_here + phi_other)
                                   - 0.75 * phi_here - 0.25 * phi_other)
        mean = 0.5 * Lp[:, None] * (phi_here + phi_other)
        u += log_part + e * np.sum(e * mean, axis=1)[:, None]
    u /= 4.0 * math.pi * mu
    u[:, 0] += gamma * x[:, 1]
    return u


def moments(x):
    """Taylor D and the inclination (rad) from the polygon's inertia tensor."""
    xs, ys = x[:, 0], x[:, 1]
    xn, yn = np.roll(xs, -1), np.roll(ys, -1)
    c = xs * yn - xn * ys
    a = 0.5 * np.sum(c)
    cx = np.sum((xs + xn) * c) / (6 * a)
    cy = np.sum((ys + yn) * c) / (6 * a)
    ixx = np.sum((xs * xs + xs * xn + xn * xn) * c) / 12 - a * cx * cx
    iyy = np.sum((ys * ys + ys * yn + yn * yn) * c) / 12 - a * cy * cy
    ixy = np.sum((xs * yn + 2 * xs * ys + 2 * xn * yn + xn * ys) * c) / 24 - a * cx * cy
    mean, half = 0.5 * (ixx + iyy), math.sqrt(0.25 * (ixx - iyy) ** 2 + ixy * ixy)
    l1, l2 = mean + half, max(mean - half, 0.0)
    d = (math.sqrt(l1) - math.sqrt(l2)) / (math.sqrt(l1) + math.sqrt(l2))
    ang = 0.5 * math.atan2(2 * ixy, ixx - iyy)
    return d, ang, (cx, cy)


def initial(reduced_area, n=N, r0=R0):
    """A circle for s* = 1; else an ellipse of the same area and perimeter-ish, relaxed by
    the flow's own start (the cell's rest shape is not needed for the steady state)."""
    th = 2 * math.pi * np.arange(n) / n
    if reduced_area >= 1.0:
        return np.stack([r0 * np.cos(th), r0 * np.sin(th)], axis=1)
    # An ellipse of area s* pi r0^2 whose perimeter is the ring's, long axis along x.
    target_p = 2 * n * r0 * math.sin(math.pi / n)
    area_e = reduced_area * math.pi * r0 * r0
    lo, hi = 1.0, 20.0
    for _ in range(100):
        k = 0.5 * (lo + hi)
        a = math.sqrt(area_e * k / math.pi)
        bb = a / k
        h = ((a - bb) / (a + bb)) ** 2
        per = math.pi * (a + bb) * (1 + 3 * h / (10 + math.sqrt(4 - 3 * h)))
        lo, hi = (k, hi) if per < target_p else (lo, k)
    # Nodes equally spaced along the ellipse, so that every spring starts near its rest
    # length (equal parameter steps would stretch those at the tips).
    fine = 2 * math.pi * np.arange(20000) / 20000
    pts = np.stack([a * np.cos(fine), bb * np.sin(fine)], axis=1)
    seg = np.linalg.norm(np.roll(pts, -1, axis=0) - pts, axis=1)
    s_along = np.concatenate([[0.0], np.cumsum(seg)[:-1]])
    want = s_along[-1] * np.arange(n) / n
    t = np.interp(want, s_along, fine)
    return np.stack([a * np.cos(t), bb * np.sin(t)], axis=1)


def run(ca, reduced_area, t_end_gamma=50.0, dt_factor=0.02, gauss=6, sub=2, far_gauss=4,
        gamma=GAMMA):
    p = params(ca, reduced_area, gamma=gamma)
    x = initial(reduced_area)
    q = Quadrature(len(x), gauss, sub, far_gauss=far_gauss)
    dt = dt_factor * ca / gamma
    steps = int(math.ceil(t_end_gamma / gamma / dt))
    area0 = area(x)
    rec = []
    prev_incl, prev_node = None, None
    every = max(1, steps // 3000)
    for s in range(steps + 1):
        if s % every == 0 or s == steps:
            d, ang, cen = moments(x)
            incl = math.degrees(ang)
            if prev_incl is not None:
                incl += 180.0 * round((prev_incl - incl) / 180.0)
            node = math.degrees(math.atan2(x[0, 1] - cen[1], x[0, 0] - cen[0]))
            if prev_node is not None:
                node += 360.0 * round((prev_node - node) / 360.0)
            prev_incl, prev_node = incl, node
            rec.append((s * dt, d, incl, node, area(x)))
            if not np.all(np.isfinite(x)):
                raise SystemExit(f"diverged at step {s} (dt {dt:e} s): lower --dt-factor")
        if s == steps:
            break
        k1 = velocity(x, p, q, gamma)
        k2 = velocity(x + 0.5 * dt * k1, p, q, gamma)
        k3 = velocity(x + 0.5 * dt * k2, p, q, gamma)
        k4 = velocity(x + dt * k3, p, q, gamma)
        x = x + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    t_end = rec[-1][0]
    last = [r for r in rec if r[0] > 0.5 * t_end]
    t = np.array([r[0] for r in last])
    incl = np.array([r[2] for r in last])
    rel = np.array([r[3] - r[2] for r in last])
    d = float(np.mean([r[1] for r in last]))
    rate_incl = np.polyfit(t, incl, 1)[0]
    tumbling = abs(rate_incl * (t[-1] - t[0])) >= 180.0
    # As rbcflow's cells.shape: twice the mean time between the node's crossings of half
    # turns (relative to the long axis).
    cross = []
    for k in range(1, len(t)):
        m0, m1 = math.floor(rel[k - 1] / 180.0), math.floor(rel[k] / 180.0)
        if m0 != m1:
            level = 180.0 * max(m0, m1)
            f = (level - rel[k - 1]) / (rel[k] - rel[k - 1])
            cross.append(t[k - 1] + f * (t[k] - t[k - 1]))
    period = 2 * (cross[-1] - cross[0]) / (len(cross) - 1) if len(cross) >= 2 else None
    out = {
        "ca": ca, "reduced_area": reduced_area, "nodes": N, "r0_m": R0,
        "shear_rate_per_s": gamma, "viscosity_pa_s": MU,
        "dt_s": dt, "steps": steps, "gauss": gauss, "sub": sub, "far_gauss": far_gauss,
        "t_end_s": t_end,
        "taylor_deformation": d,
        "taylor_deformation_spread": float(np.ptp([r[1] for r in last])),
        "inclination_deg": float(np.mean(incl)) if not tumbling else None,
        "inclination_range_deg": [float(incl.min()), float(incl.max())],
        "tank_treading_period_s": None if tumbling else period,
        "tumbling_period_s": 180.0 / abs(rate_incl) if tumbling else None,
        "motion": "tumbling" if tumbling else (
            "swinging" if np.ptp(incl) > 2.0 else "tank_treading"),
        "area_drift_rel": float(rec[-1][4] / area0 - 1.0),
    }
    return out


def check_forces():
    p = params(0.1, 1.0)
    rng = np.random.default_rng(1)
    x = initial(1.0) + 0.05 * R0 * rng.standard_normal((N, 2))
    f = forces(x, p)
    h = 1e-6 * R0
    worst = 0.0
    for i in range(N):
        for k in range(2):
            xp, xm = x.copy(), x.copy()
            xp[i, k] += h
            xm[i, k] -= h
            fd = -(energy(xp, p) - energy(xm, p)) / (2 * h)
            worst = max(worst, abs(fd - f[i, k]))
    scale = np.max(np.abs(f))
    return worst / scale


def check_translation():
    """The single-layer velocity of a uniform force density f0 on a circle of radius a is
    f0 a (1 - 2 ln a) / (4 mu) everywhere on it (int -ln r ds = -2 pi a ln a and
    int r r^T / r^2 ds = pi a I on the circle): the relative error on the 76-gon."""
    global forces
    x = initial(1.0)
    b = np.roll(x, -1, axis=0) - x
    L = np.linalg.norm(b, axis=1)
    ds = 0.5 * (L + np.roll(L, 1))
    f = np.zeros_like(x)
    f[:, 0] = ds
    saved = forces
    forces = lambda x_, p_: f          # noqa: E731
    try:
        u = velocity(x, None, Quadrature(len(x), 6, 2), gamma=0.0)
    finally:
        forces = saved
    exact = R0 * (1 - 2 * math.log(R0)) / (4 * MU)
    return float(np.max(np.abs(u[:, 0] - exact)) / exact)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--ca", type=float, default=0.1)
    ap.add_argument("--reduced-area", type=float, default=1.0)
    ap.add_argument("--t-end", type=float, default=50.0, help="in units of 1/gammadot")
    ap.add_argument("--dt-factor", type=float, default=0.02, help="dt = factor Ca/gammadot")
    ap.add_argument("--gauss", type=int, default=6)
    ap.add_argument("--sub", type=int, default=2)
    ap.add_argument("--far-gauss", type=int, default=4)
    ap.add_argument("--check", action="store_true",
                    help="also: forces against finite differences, and the run again at half "
                         "the step and twice the quadrature")
    a = ap.parse_args()
    r = run(a.ca, a.reduced_area, a.t_end, a.dt_factor, a.gauss, a.sub, a.far_gauss)
    if a.check:
        r["force_check_rel"] = check_forces()
        r["translation_check_rel"] = check_translation()
        fine = run(a.ca, a.reduced_area, a.t_end, a.dt_factor / 2, a.gauss * 2, a.sub * 2,
                   a.far_gauss * 2)
        r["refined"] = {k: fine[k] for k in ("taylor_deformation", "inclination_deg",
                                             "tank_treading_period_s", "dt_s", "gauss", "sub",
                                             "far_gauss")}
    json.dump(r, sys.stdout)
    print()


if __name__ == "__main__":
    main()
