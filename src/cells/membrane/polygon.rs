//! Measures of a ring as a polygon: the starting circle, the signed shoelace area, the
//! perimeter, the area centroid, and the principal frame of the node cloud (length, thickness,
//! and the centring and alignment of a relaxed shape).

use super::{cross, dot, sub};
use std::f64::consts::PI;

/// `nodes` points on the circle of radius `r0_m` about the origin, counter-clockwise, node 0 at
/// angle 0.
pub fn circle(nodes: usize, r0_m: f64) -> Vec<[f64; 2]> {
    (0..nodes)
        .map(|i| {
            let phi = 2.0 * PI * i as f64 / nodes as f64;
            [r0_m * phi.cos(), r0_m * phi.sin()]
        })
        .collect()
}

/// Signed shoelace area (m^2), positive for a counter-clockwise ring. Coordinates are taken
/// relative to node 0, so cells far from the origin lose no precision.
#[inline]
pub fn area(pos: &[[f64; 2]]) -> f64 {
    let n = pos.len();
    if n < 3 {
        return 0.0;
    }
    let o = pos[0];
    let mut twice = 0.0;
    let mut prev = sub(pos[1], o);
    for p in &pos[2..] {
        let cur = sub(*p, o);
        twice += cross(prev, cur);
        prev = cur;
    }
    0.5 * twice
}

/// Sum of the edge lengths of the closed ring (m).
pub fn perimeter(pos: &[[f64; 2]]) -> f64 {
    let n = pos.len();
    (0..n)
        .map(|i| {
            let d = sub(pos[(i + 1) % n], pos[i]);
            dot(d, d).sqrt()
        })
        .sum()
}

/// Area centroid of the polygon (m). Falls back to the node mean for a degenerate
/// (zero-area) ring.
pub fn centroid(pos: &[[f64; 2]]) -> [f64; 2] {
    let n = pos.len();
    if n == 0 {
        return [0.0, 0.0];
    }
    let o = pos[0];
    let mut twice_a = 0.0;
    let (mut cx, mut cy) = (0.0, 0.0);
    for i in 0..n {
        // (Not `(i + 1) % n`: an integer division per node, run on every cell each step.)
        let next = if i + 1 == n { 0 } else { i + 1 };
        let p = sub(pos[i], o);
        let q = sub(pos[next], o);
        let c = cross(p, q);
        twice_a += c;
        cx += (p[0] + q[0]) * c;
        cy += (p[1] + q[1]) * c;
    }
    let scale: f64 = pos
        .iter()
        .map(|p| {
            let d = sub(*p, o);
            dot(d, d)
        })
        .fold(0.0, f64::max);
    if twice_a.abs() <= 1e-12 * scale {
        let (sx, sy) = pos
            .iter()
            .fold((0.0, 0.0), |(sx, sy), p| (sx + p[0], sy + p[1]));
        return [sx / n as f64, sy / n as f64];
    }
    [o[0] + cx / (3.0 * twice_a), o[1] + cy / (3.0 * twice_a)]
}

/// Node mean and unit long axis (largest extent) of the node cloud.
fn principal_frame(pos: &[[f64; 2]]) -> ([f64; 2], [f64; 2]) {
    let n = pos.len().max(1) as f64;
    let (sx, sy) = pos
        .iter()
        .fold((0.0, 0.0), |(sx, sy), p| (sx + p[0], sy + p[1]));
    let m = [sx / n, sy / n];
    let (mut cxx, mut cxy, mut cyy) = (0.0, 0.0, 0.0);
    for p in pos {
        let d = sub(*p, m);
        cxx += d[0] * d[0];
        cxy += d[0] * d[1];
        cyy += d[1] * d[1];
    }
    // Major eigenvector of [[cxx, cxy], [cxy, cyy]].
    let ang = 0.5 * (2.0 * cxy).atan2(cxx - cyy);
    let e1 = [ang.cos(), ang.sin()];
    let (l1, l2) = extents(pos, e1);
    if l2 > l1 {
        (m, [-e1[1], e1[0]])
    } else {
        (m, e1)
    }
}

/// Extents of `pos` along `e` and along its normal.
pub(super) fn extents(pos: &[[f64; 2]], e: [f64; 2]) -> (f64, f64) {
    let en = [-e[1], e[0]];
    let (mut lo1, mut hi1, mut lo2, mut hi2) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for p in pos {
        let u = dot(*p, e);
        let v = dot(*p, en);
        lo1 = lo1.min(u);
        hi1 = hi1.max(u);
        lo2 = lo2.min(v);
        hi2 = hi2.max(v);
    }
    if pos.is_empty() {
        return (0.0, 0.0);
    }
    (hi1 - lo1, hi2 - lo2)
}

/// Extent along the principal long axis and across it (length, thickness), without rotating.
///
/// The axes are the principal axes of the node cloud (covariance of the node positions); of the
/// two, the one with the larger extent is the long axis, so `length >= thickness`.
pub fn length_thickness(pos: &[[f64; 2]]) -> (f64, f64) {
    let (_, e) = principal_frame(pos);
    extents(pos, e)
}

/// Translates `pos` so its area centroid is at the origin and rotates it about that point so the
/// long principal axis (see [`length_thickness`]) lies along x, pointing from the centroid
/// towards node 0's side (so the result is deterministic). Node order is kept.
pub fn centre_and_align(pos: &mut [[f64; 2]]) {
    let c = centroid(pos);
    for p in pos.iter_mut() {
        *p = sub(*p, c);
    }
    let (_, mut e) = principal_frame(pos);
    // Of the two directions along the axis, the one that puts node 0 on the +x side.
    if pos.first().is_some_and(|p0| dot(*p0, e) < 0.0) {
        e = [-e[0], -e[1]];
    }
    // Rotate by -angle(e): x' = e.p, y' = e_perp.p.
    for p in pos.iter_mut() {
        let q = *p;
        *p = [dot(q, e), cross(e, q)];
    }
}

#[cfg(test)]
mod tests {
    use super::super::test_ring::{N, R0};
    use super::*;

    #[test]
    fn membrane_geometry_helpers() {
        let c = circle(N, R0);
        assert!((c[0][0] - R0).abs() < 1e-20 && c[0][1] == 0.0);
        let poly = 0.5 * N as f64 * R0 * R0 * (2.0 * PI / N as f64).sin();
        assert!((area(&c) - poly).abs() < 1e-12 * poly);
        let rev: Vec<_> = c.iter().rev().copied().collect();
        assert!((area(&rev) + poly).abs() < 1e-12 * poly);
        let l0 = 2.0 * R0 * (PI / N as f64).sin();
        assert!((perimeter(&c) - N as f64 * l0).abs() < 1e-12 * l0);
        let shifted: Vec<_> = c.iter().map(|p| [p[0] + 5e-6, p[1] - 3e-6]).collect();
        let g = centroid(&shifted);
        assert!((g[0] - 5e-6).abs() < 1e-18 && (g[1] + 3e-6).abs() < 1e-18);
        // A rotated ellipse: length and thickness are its axes.
        let th: f64 = 0.6;
        let ell: Vec<[f64; 2]> = (0..400)
            .map(|i| {
                let phi = 2.0 * PI * i as f64 / 400.0;
                let (x, y) = (3e-6 * phi.cos(), 1e-6 * phi.sin());
                [x * th.cos() - y * th.sin(), x * th.sin() + y * th.cos()]
            })
            .collect();
        let (l, t) = length_thickness(&ell);
        assert!(
            (l - 6e-6).abs() < 1e-9 && (t - 2e-6).abs() < 1e-9,
            "{l} {t}"
        );
        let mut e2 = ell.clone();
        centre_and_align(&mut e2);
        let (lx, ty) = extents(&e2, [1.0, 0.0]);
        assert!((lx - 6e-6).abs() < 1e-9 && (ty - 2e-6).abs() < 1e-9);
        assert!(area(&e2) > 0.0);
    }
}
