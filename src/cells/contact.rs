//! Contact: the short-range repulsion that keeps membranes apart and off the walls.
//!
//! The paper is silent on contact; without one, immersed-boundary cells overlap each other and
//! cross walls. Two points of different membranes, or a point of a membrane and the wall,
//! repel each other with
//!
//! `F(r) = k_c ((r_c / r) - 1)^2` for `r < r_c`, zero beyond,
//!
//! directed away from the other point (or along the wall normal), with `r` the distance (or the
//! signed wall distance from [`WallDistance`]) floored at `r_c / 10` so that the force stays
//! finite. Force and slope vanish at `r_c`, and the force grows as `1/r^2` inside, so a point is
//! stopped before it reaches the other surface. `k_c` is in N/m (force per unit depth, like
//! every node force), `r_c` in m; both are case parameters (`cells.contact`).
//!
//! # Where the membranes are sampled
//!
//! Repelling the *nodes* alone leaks once springs stretch: a spring longer than `2 r_c` leaves
//! a gap between its two nodes through which a node of another cell passes without coming
//! within `r_c` of either (measured: two cells draped over the diverging apex, springs at 3-4.6
//! rest lengths, went through each other). So each membrane is sampled along its edges, never
//! coarser than 1.5 rest spring lengths `l0` (`SPACING_IN_L0`): an edge of length `L` carries
//! `m = max(1, ceil(L / 1.5 l0))` points at `t = j / m`, `j = 0..m-1`, each standing for the arc
//! `L / m` with the weight `w = L / (m l0)` (1 for a spring at rest). Two points interact with
//! `w_a w_b F(r)`, a quadrature of the repulsion integrated along both membranes, and each
//! point hands its force to the edge's two nodes in the linear shares `1 - t` and `t`. The pair
//! forces are equal and opposite and act along the line joining the points, so contact adds no
//! net force or torque. A membrane whose springs are within 50 % of their rest length is
//! sampled at its nodes alone, with weights `L / l0`: at rest, the node-node law.

use crate::geometry::WallDistance;
use crate::lattice::simd::{Simd, dispatch};
use serde::{Deserialize, Serialize};

/// Contact repulsion (see the module docs).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ContactSpec {
    pub enabled: bool,
    /// Range r_c (m).
    pub range_m: f64,
    /// Strength k_c (N/m).
    pub strength_n_m: f64,
}

impl Default for ContactSpec {
    fn default() -> Self {
        ContactSpec {
            enabled: true,
            range_m: 0.5e-6,
            strength_n_m: 1.0e-5,
        }
    }
}

/// Points are never further apart than this many rest spring lengths: 0.35 um for the paper's
/// cell, 0.69 of the default contact range, so a point that reaches the other membrane between
/// two of its points is within a third of the range of both.
pub(crate) const SPACING_IN_L0: f64 = 1.5;

/// At most this many points per edge: a spring stretched further than this many rest lengths
/// is far outside anything a run is allowed to reach (`monitor.max_stretch`), and a membrane
/// that blew up between two checks must not fill the memory with points.
const MAX_POINTS_PER_EDGE: usize = 32;

/// One point where a membrane is sampled for contact: on edge `node -> node + 1` at `t`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub(crate) struct Sample {
    pub p: [f64; 2],
    /// The arc it stands for, in rest spring lengths.
    pub w: f64,
    pub node: usize,
    pub t: f64,
}

/// The contact points of a closed membrane `pos` whose rest spring length is `l0` (see the
/// module docs), edge after edge, into `out`.
#[inline(always)]
pub(crate) fn sample_membrane(pos: &[[f64; 2]], l0: f64, out: &mut Vec<Sample>) {
    out.clear();
    if sample_at_nodes(pos, l0, out) {
        return;
    }
    sample_edges(pos, l0, out);
}

/// [`sample_membrane`], edge by edge, whatever the edges' lengths.
#[inline(always)]
fn sample_edges(pos: &[[f64; 2]], l0: f64, out: &mut Vec<Sample>) {
    out.clear();
    let n = pos.len();
    for (i, a) in pos.iter().enumerate() {
        let b = pos[(i + 1) % n];
        let (ex, ey) = (b[0] - a[0], b[1] - a[1]);
        let len = (ex * ex + ey * ey).sqrt();
        // NaN (a membrane that blew up) gives one point; the run's next check stops it.
        let m = if len <= SPACING_IN_L0 * l0 {
            1
        } else {
            ((len / (SPACING_IN_L0 * l0)).ceil() as usize).clamp(1, MAX_POINTS_PER_EDGE)
        };
        let w = len / (m as f64 * l0);
        for j in 0..m {
            let t = j as f64 / m as f64;
            out.push(Sample {
                p: [a[0] + t * ex, a[1] + t * ey],
                w,
                node: i,
                t,
            });
        }
    }
}

/// [`sample_membrane`] of a membrane none of whose edges is longer than `SPACING_IN_L0 * l0`
/// (nearly every membrane, every step): one point per node, the same numbers the general
/// loop gives an edge with `m = 1` (`t = 0`, `w = len / (1 l0)`), computed in blocks whose
/// lengths and weights run as unit-stride loops over arrays (which the compiler
/// vectorises). Returns false, with `out` partly written, if an edge is longer (or NaN).
#[inline(always)]
fn sample_at_nodes(pos: &[[f64; 2]], l0: f64, out: &mut Vec<Sample>) -> bool {
    const B: usize = 64;
    let n = pos.len();
    let lim = SPACING_IN_L0 * l0;
    out.reserve(n);
    let mut start = 0;
    while start < n {
        let k = (n - start).min(B);
        let (mut ex, mut ey, mut w) = ([0.0f64; B], [0.0f64; B], [0.0f64; B]);
        let mut short = true;
        for i in 0..k {
            let j = start + i + 1;
            let b = if j == n { pos[0] } else { pos[j] };
            let a = pos[start + i];
            ex[i] = b[0] - a[0];
            ey[i] = b[1] - a[1];
        }
        for i in 0..k {
            let len = (ex[i] * ex[i] + ey[i] * ey[i]).sqrt();
            short &= len <= lim;
            w[i] = len / (1.0 * l0);
        }
        if !short {
            return false;
        }
        out.extend((0..k).map(|i| {
            let a = pos[start + i];
            Sample {
                p: [a[0] + 0.0 * ex[i], a[1] + 0.0 * ey[i]],
                w: w[i],
                node: start + i,
                t: 0.0,
            }
        }));
        start += k;
    }
    true
}

/// The force `f` on point `a` of a membrane of `out.len()` nodes, handed to its edge's nodes.
#[inline]
fn hand_out(out: &mut [[f64; 2]], a: &Sample, f: [f64; 2]) {
    let s = 1.0 - a.t;
    out[a.node][0] += s * f[0];
    out[a.node][1] += s * f[1];
    if a.t != 0.0 {
        let k = (a.node + 1) % out.len();
        out[k][0] += a.t * f[0];
        out[k][1] += a.t * f[1];
    }
}

/// The contact force magnitude at distance `r`.
#[inline]
pub(crate) fn repulsion(c: &ContactSpec, r: f64) -> f64 {
    if r >= c.range_m {
        return 0.0;
    }
    let r = r.max(0.1 * c.range_m);
    let s = c.range_m / r - 1.0;
    c.strength_n_m * s * s
}

/// The wall's push on a point at distance `d` (m) with distance gradient `n`, if within range
/// (and nothing for a NaN distance or a zero gradient).
#[inline]
pub(crate) fn wall_push(c: &ContactSpec, d: f64, n: [f64; 2]) -> Option<[f64; 2]> {
    let nn = (n[0] * n[0] + n[1] * n[1]).sqrt();
    (d < c.range_m && nn > 0.0).then(|| {
        let f = repulsion(c, d);
        [f * n[0] / nn, f * n[1] / nn]
    })
}

/// Another membrane's point's push on a point `(dx, dy)` (m) away from it, if within range.
#[inline]
pub(crate) fn pair_push(c: &ContactSpec, dx: f64, dy: f64) -> Option<[f64; 2]> {
    let r2 = dx * dx + dy * dy;
    (r2 < c.range_m * c.range_m).then(|| {
        let r = r2.sqrt().max(1e-30);
        let f = repulsion(c, r);
        [f * dx / r, f * dy / r]
    })
}

/// Minimal-image difference in x for a periodic box of length `l`.
#[inline]
pub(crate) fn wrap_dx(dx: f64, l: f64) -> f64 {
    dx - l * crate::numeric::round(dx / l)
}

/// Whether bounding boxes `a` and `b` come within `r` of each other, taking the periodic image
/// of `a` nearest to `b`; returns the x shift that moves `a` to that image.
#[inline]
pub(crate) fn boxes_within(a: [f64; 4], b: [f64; 4], r: f64, l: f64) -> Option<f64> {
    // y first: it needs no image, and it sets most pairs apart.
    if a[1] > b[3] + r || b[1] > a[3] + r {
        return None;
    }
    let ca = 0.5 * (a[0] + a[2]);
    let cb = 0.5 * (b[0] + b[2]);
    let shift = wrap_dx(ca - cb, l) - (ca - cb);
    let apart = a[0] + shift > b[2] + r || b[0] > a[2] + shift + r;
    (!apart).then_some(shift)
}

/// A membrane's contact points ([`sample_membrane`]) and the bounding boxes of their runs of
/// [`CHUNK`] consecutive points (the last run may be shorter): the search skips runs whose
/// boxes are out of range before it looks at their points.
#[derive(Clone, Debug, Default, PartialEq)]
pub(crate) struct MembraneSamples {
    pub points: Vec<Sample>,
    /// `[x_min, y_min, x_max, y_max]` of points `k * CHUNK .. (k + 1) * CHUNK`.
    pub chunks: Vec<[f64; 4]>,
}

dispatch!(
    /// [`MembraneSamples::fill`] compiled for the instruction set `simd`.
    fn fill_simd<>(s: &mut MembraneSamples, pos: &[[f64; 2]], l0: f64) => MembraneSamples::fill_body
);

/// Points per run in [`MembraneSamples::chunks`].
pub(crate) const CHUNK: usize = 8;

impl MembraneSamples {
    /// Sample the closed membrane `pos` (rest spring length `l0`) and box the runs, compiled
    /// for the widest instruction set this CPU runs ([`Simd::active`]; every level gives the
    /// same bits).
    pub(crate) fn fill(&mut self, pos: &[[f64; 2]], l0: f64) {
        fill_simd(Simd::active(), self, pos, l0)
    }

    #[inline(always)]
    fn fill_body(&mut self, pos: &[[f64; 2]], l0: f64) {
        sample_membrane(pos, l0, &mut self.points);
        self.chunks.clear();
        self.chunks.extend(self.points.chunks(CHUNK).map(|run| {
            let mut b = [
                f64::INFINITY,
                f64::INFINITY,
                f64::NEG_INFINITY,
                f64::NEG_INFINITY,
            ];
            for q in run {
                b[0] = b[0].min(q.p[0]);
                b[1] = b[1].min(q.p[1]);
                b[2] = b[2].max(q.p[0]);
                b[3] = b[3].max(q.p[1]);
            }
            b
        }));
    }

    /// The points of run `k`.
    #[inline]
    fn run(&self, k: usize) -> &[Sample] {
        let end = ((k + 1) * CHUNK).min(self.points.len());
        &self.points[k * CHUNK..end]
    }
}

/// Whether box `a`, shifted by `shift` in x, is surely `r` or more apart from box `b` along
/// either axis, so that no pair of their points is within `r`: every difference is taken as
/// the pair's own (`fl(fl(x_a + shift) - x_b)`, which rounding keeps monotone in both
/// points), so a pair this skips would have its computed `dx` or `dy` at least `r` in size,
/// and `pair_push` gives it nothing.
#[inline(always)]
fn apart(a: &[f64; 4], shift: f64, b: &[f64; 4], r: f64) -> bool {
    (a[0] + shift) - b[2] >= r || b[0] - (a[2] + shift) >= r || a[1] - b[3] >= r || b[1] - a[3] >= r
}

/// A worker's scratch for one cell's contact forces: the runs of the other cell near this
/// cell's box, and those near one run of this cell.
#[derive(Default)]
pub(crate) struct ContactScratch {
    near_me: Vec<usize>,
    near_run: Vec<usize>,
}

/// What the contact forces of one cell read: every cell's bounding box and membrane points
/// (taken from the positions before the pass that writes the forces), and the walls.
pub(crate) struct Contact<'a> {
    pub spec: ContactSpec,
    pub wall: &'a WallDistance,
    pub box_length_m: f64,
    pub boxes: &'a [[f64; 4]],
    /// Every cell's points and their runs' boxes ([`MembraneSamples`]); they lie inside its
    /// nodes' box.
    pub samples: &'a [MembraneSamples],
    /// Every box's centre in x wrapped into `[0, L)` and its half width, for a quick test
    /// that sets most pairs of boxes apart without a division; NaN (no quick test) for a box
    /// that is not finite or lies a thousand box lengths out ([`Contact::new`]).
    spans: Vec<[f64; 2]>,
}

impl<'a> Contact<'a> {
    pub(crate) fn new(
        spec: ContactSpec,
        wall: &'a WallDistance,
        box_length_m: f64,
        boxes: &'a [[f64; 4]],
        samples: &'a [MembraneSamples],
    ) -> Contact<'a> {
        let l = box_length_m;
        let spans = (boxes.iter())
            .map(|b| {
                let c = 0.5 * (b[0] + b[2]);
                if b.iter().all(|v| v.is_finite()) && c.abs() < 1e3 * l {
                    [c.rem_euclid(l), 0.5 * (b[2] - b[0])]
                } else {
                    [f64::NAN; 2]
                }
            })
            .collect();
        Contact {
            spec,
            wall,
            box_length_m,
            boxes,
            samples,
            spans,
        }
    }

    /// Whether boxes `i` and `j` are surely further apart in x than `r`, through their
    /// nearest periodic images: the distance of their wrapped centres against the half widths,
    /// with a slack (a billionth of the box length) far above the rounding of either that or
    /// [`boxes_within`]'s test, so that this never sets apart boxes that it keeps.
    #[inline(always)]
    fn surely_apart_in_x(&self, i: usize, j: usize, r: f64) -> bool {
        let l = self.box_length_m;
        let ([ca, ha], [cb, hb]) = (self.spans[i], self.spans[j]);
        let mut d = (ca - cb).abs();
        if d > 0.5 * l {
            d = l - d;
        }
        d > ha + hb + r + 1e-9 * l
    }
}

impl Contact<'_> {
    /// The wall and cell-cell repulsion on each of the `nodes` nodes of cell `ci`, into `out`
    /// (N/m): the walls first, then the other cells in order, each of this cell's points in
    /// order.
    pub(crate) fn gather(
        &self,
        ci: usize,
        nodes: usize,
        out: &mut Vec<[f64; 2]>,
        s: &mut ContactScratch,
    ) {
        let contact = &self.spec;
        let (wall, l, boxes) = (self.wall, self.box_length_m, self.boxes);
        out.clear();
        out.resize(nodes, [0.0; 2]);
        let rc = contact.range_m;
        let me = boxes[ci];
        let mine = &self.samples[ci];
        // A cell whose bounding box lies in blocks of the lattice with no point in range of
        // the walls feels none (most cells, away from the walls), and so does a run of its
        // points whose box does. Otherwise every point is looked up; where it is surely out
        // of range, `at_if_closer` reads one flag.
        // (Skipping a whole cell by the distance at its centre cannot work here: the distance
        // field saturates a few spacings beyond the range, short of any cell's radius plus
        // the range.)
        if wall.any_near_in(me) {
            for (k, rb) in mine.chunks.iter().enumerate() {
                if !wall.any_near_in(*rb) {
                    continue;
                }
                for a in mine.run(k) {
                    let Some((d, n)) = wall.at_if_closer(a.p[0], a.p[1]) else {
                        continue; // at least rc from the walls: no force
                    };
                    if let Some(push) = wall_push(contact, d, n) {
                        hand_out(out, a, [a.w * push[0], a.w * push[1]]);
                    }
                }
            }
        }
        for (oj, &ob) in boxes.iter().enumerate() {
            if oj == ci {
                continue;
            }
            // (boxes_within's own first test, then one without a division.)
            if me[1] > ob[3] + rc || ob[1] > me[3] + rc || self.surely_apart_in_x(ci, oj, rc) {
                continue;
            }
            let Some(shift) = boxes_within(me, ob, rc, l) else {
                continue;
            };
            let theirs = &self.samples[oj];
            // When both cells and the range fit in half the box, the image `shift` that brings
            // the boxes together is every in-range pair's minimal image, and no per-pair wrap
            // is needed.
            let one_image = (me[2] - me[0]) + (ob[2] - ob[0]) + 2.0 * rc < 0.5 * l;
            if !one_image {
                for a in &mine.points {
                    for b in &theirs.points {
                        let dx = wrap_dx(a.p[0] - b.p[0], l);
                        if let Some(push) = pair_push(contact, dx, a.p[1] - b.p[1]) {
                            let w = a.w * b.w;
                            hand_out(out, a, [w * push[0], w * push[1]]);
                        }
                    }
                }
                continue;
            }
            // The other cell's runs near this cell's box (its image), then for each run of
            // this cell those near it, then for each point those near it: only pairs that
            // cannot push are skipped ([`apart`]), and each point meets the other cell's
            // points in their order, so each point sums the same pushes in the same order.
            s.near_me.clear();
            s.near_me.extend(
                (theirs.chunks.iter().enumerate())
                    .filter(|(_, cb)| !apart(&me, shift, cb, rc))
                    .map(|(k, _)| k),
            );
            if s.near_me.is_empty() {
                continue;
            }
            for (ka, ab) in mine.chunks.iter().enumerate() {
                s.near_run.clear();
                s.near_run.extend(
                    (s.near_me.iter().copied())
                        .filter(|&k| !apart(ab, shift, &theirs.chunks[k], rc)),
                );
                if s.near_run.is_empty() {
                    continue;
                }
                for a in mine.run(ka) {
                    let (px, py) = (a.p[0] + shift, a.p[1]);
                    let pb = [a.p[0], py, a.p[0], py];
                    for &kb in &s.near_run {
                        if apart(&pb, shift, &theirs.chunks[kb], rc) {
                            continue;
                        }
                        for b in theirs.run(kb) {
                            if let Some(push) = pair_push(contact, px - b.p[0], py - b.p[1]) {
                                let w = a.w * b.w;
                                hand_out(out, a, [w * push[0], w * push[1]]);
                            }
                        }
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ring(n: usize, r: f64, c: [f64; 2]) -> Vec<[f64; 2]> {
        (0..n)
            .map(|k| {
                let a = 2.0 * std::f64::consts::PI * k as f64 / n as f64;
                [c[0] + r * a.cos(), c[1] + r * a.sin()]
            })
            .collect()
    }

    /// A membrane at rest is sampled at its nodes with unit weight; a stretched edge gets
    /// points no further apart than 1.5 l0, whose weights add up to its length in rest lengths.
    #[test]
    fn membranes_are_sampled_no_coarser_than_the_rest_length() {
        let n = 76;
        let pos = ring(n, 2.8e-6, [0.0, 0.0]);
        let l0 = 2.0 * 2.8e-6 * (std::f64::consts::PI / n as f64).sin();
        let mut s = Vec::new();
        sample_membrane(&pos, l0, &mut s);
        assert_eq!(s.len(), n);
        for (k, p) in s.iter().enumerate() {
            assert_eq!((p.node, p.t, p.p), (k, 0.0, pos[k]));
            assert!((p.w - 1.0).abs() < 1e-12, "weight {}", p.w);
        }
        // Pull node 10 out: edges 9 and 10 stretch to about 4.3 l0.
        let mut pos = pos;
        pos[10][0] += 4.0 * l0;
        sample_membrane(&pos, l0, &mut s);
        for e in [9, 10] {
            let pts: Vec<_> = s.iter().filter(|p| p.node == e).collect();
            let len = ((pos[(e + 1) % n][0] - pos[e][0]).powi(2)
                + (pos[(e + 1) % n][1] - pos[e][1]).powi(2))
            .sqrt();
            assert_eq!(pts.len(), (len / (SPACING_IN_L0 * l0)).ceil() as usize);
            let total: f64 = pts.iter().map(|p| p.w).sum();
            assert!((total - len / l0).abs() < 1e-12);
            for w in pts.windows(2) {
                let d = ((w[1].p[0] - w[0].p[0]).powi(2) + (w[1].p[1] - w[0].p[1]).powi(2)).sqrt();
                assert!(
                    d <= SPACING_IN_L0 * l0 * (1.0 + 1e-12),
                    "points {d} apart, l0 {l0}"
                );
            }
        }
        // A blown-up edge is capped, and a NaN one gives one point.
        pos[20] = [1.0, 1.0];
        pos[30] = [f64::NAN, 0.0];
        sample_membrane(&pos, l0, &mut s);
        assert_eq!(
            s.iter().filter(|p| p.node == 20).count(),
            MAX_POINTS_PER_EDGE
        );
        assert_eq!(s.iter().filter(|p| p.node == 30).count(), 1);
    }

    /// The per-node fast path gives the general loop's points to the bit, on membranes of
    /// more nodes than one of its blocks, and leaves stretched ones to the general loop.
    #[test]
    fn sampling_at_the_nodes_equals_the_edge_loop() {
        for n in [3, 64, 76, 150] {
            let mut pos = ring(n, 2.8e-6, [31.7e-6, -4.1e-6]);
            let l0 = 2.0 * 2.8e-6 * (std::f64::consts::PI / n as f64).sin();
            for (k, p) in pos.iter_mut().enumerate() {
                p[0] += 0.01 * l0 * ((k * 7919) % 13) as f64;
                p[1] -= 0.01 * l0 * ((k * 104729) % 11) as f64;
            }
            let (mut fast, mut general) = (Vec::new(), Vec::new());
            assert!(sample_at_nodes(&pos, l0, &mut fast));
            sample_edges(&pos, l0, &mut general);
            assert_eq!(fast.len(), general.len());
            for (a, b) in fast.iter().zip(&general) {
                assert_eq!((a.node, a.t.to_bits()), (b.node, b.t.to_bits()));
                assert_eq!(a.w.to_bits(), b.w.to_bits());
                assert_eq!(a.p.map(f64::to_bits), b.p.map(f64::to_bits));
            }
            pos[n / 2][0] += 2.0 * l0;
            assert!(!sample_at_nodes(&pos, l0, &mut fast));
        }
    }

    /// A node of one membrane that sits 0.1 um above the middle of another's spring stretched
    /// to four rest lengths is still pushed away, with a fair share of the push it feels above
    /// springs at rest (its nearest point is 0.15 um to the side, not 0). Node-only contact
    /// would give it almost nothing: the spring's nodes are 2 l0 = 0.46 um away, close to the
    /// range.
    #[test]
    fn a_stretched_spring_still_repels() {
        let spec = ContactSpec::default();
        let l0 = 0.2314e-6;
        // A straight "membrane" along x at y = 0 (closed far away), and a probe point at
        // distance 0.1 um above a node (at rest) or above the middle of a 4 l0 spring.
        let straight = |stretched: bool| -> Vec<[f64; 2]> {
            let mut v: Vec<[f64; 2]> = (-20..=20).map(|k| [k as f64 * l0, 0.0]).collect();
            if stretched {
                // Nodes -1, 0 and 1 go: one spring from -2 l0 to 2 l0.
                v.retain(|p| p[0].abs() > 1.5 * l0);
            }
            v.push([20.0 * l0, -5e-6]);
            v.push([-20.0 * l0, -5e-6]);
            v
        };
        let probe = [0.0, 0.1e-6];
        let push_on_probe = |pos: &[[f64; 2]]| {
            let mut s = Vec::new();
            sample_membrane(pos, l0, &mut s);
            s.iter()
                .filter_map(|b| {
                    pair_push(&spec, probe[0] - b.p[0], probe[1] - b.p[1]).map(|f| b.w * f[1])
                })
                .sum::<f64>()
        };
        let at_rest = push_on_probe(&straight(false));
        let stretched = push_on_probe(&straight(true));
        assert!(at_rest > 0.0);
        assert!(
            stretched > 0.2 * at_rest,
            "stretched {stretched:e}, at rest {at_rest:e}"
        );
        // Node-only: the two nodes 2 l0 either side.
        let nodes_only: f64 = [-2.0 * l0, 2.0 * l0]
            .iter()
            .filter_map(|x| pair_push(&spec, probe[0] - x, probe[1]).map(|f| f[1]))
            .sum();
        assert!(nodes_only < 0.01 * at_rest, "nodes only {nodes_only:e}");
    }

    /// Contact between two membranes adds no net force and no torque: the pair forces are equal
    /// and opposite along the line between the points, whatever the stretch.
    #[test]
    fn contact_conserves_momentum_and_angular_momentum() {
        let spec = ContactSpec::default();
        let l0 = 2.0 * 2.8e-6 * (std::f64::consts::PI / 76.0).sin();
        let mut a = ring(76, 2.8e-6, [10e-6, 20e-6]);
        let b = ring(76, 2.8e-6, [15.9e-6, 20.3e-6]);
        // Stretch a few of a's springs towards b.
        for p in &mut a[70..76] {
            p[0] += 0.6e-6;
        }
        let (mut sa, mut sb) = (Vec::new(), Vec::new());
        sample_membrane(&a, l0, &mut sa);
        sample_membrane(&b, l0, &mut sb);
        let mut fa = vec![[0.0; 2]; a.len()];
        let mut fb = vec![[0.0; 2]; b.len()];
        for p in &sa {
            for q in &sb {
                if let Some(f) = pair_push(&spec, p.p[0] - q.p[0], p.p[1] - q.p[1]) {
                    let w = p.w * q.w;
                    hand_out(&mut fa, p, [w * f[0], w * f[1]]);
                    hand_out(&mut fb, q, [-w * f[0], -w * f[1]]);
                }
            }
        }
        let sum = |f: &[[f64; 2]], x: &[[f64; 2]]| {
            f.iter().zip(x).fold([0.0, 0.0, 0.0], |s, (f, x)| {
                [s[0] + f[0], s[1] + f[1], s[2] + x[0] * f[1] - x[1] * f[0]]
            })
        };
        let (ta, tb) = (sum(&fa, &a), sum(&fb, &b));
        let scale = fa.iter().map(|f| f[0].abs() + f[1].abs()).sum::<f64>();
        assert!(scale > 0.0, "the membranes must touch");
        assert!((ta[0] + tb[0]).abs() < 1e-12 * scale);
        assert!((ta[1] + tb[1]).abs() < 1e-12 * scale);
        assert!((ta[2] + tb[2]).abs() < 1e-12 * scale * 20e-6);
    }
}
