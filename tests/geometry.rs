//! Property tests (proptest) of the geometry mask: the regions' formulas, union then
//! difference, mirror symmetry, monotonicity.
//!
//! Each property is a `check_*` function returning `Err` with a description when it does not
//! hold; the proptest blocks run them on random inputs, and the plain `#[test]` at the end
//! feeds them deliberately wrong data to show that each one can fail.

use proptest::prelude::*;
use proptest::test_runner::TestCaseError;
use rbcflow::geometry::{Geometry, Grid, Region, Shape};

// ---------------------------------------------------------------------------------------------
// Geometry
// ---------------------------------------------------------------------------------------------

/// Coordinate quantum (m), about 0.06 um. Grids and shapes are built from multiples of `Q / 2`,
/// so every node centre, every shape coordinate and every mirror image `2 y_c - y` is exact in
/// floating point: node centres can land exactly on a boundary (testing that "inside" is
/// strict) and mirror symmetry holds bit for bit.
const Q: f64 = 1.0 / (1u64 << 24) as f64;

#[derive(Clone, Debug)]
struct GridSpec {
    nx: usize,
    ny: usize,
    /// dx in units of Q.
    dq: u32,
    /// Origin in units of Q.
    ox: i32,
    oy: i32,
}

impl GridSpec {
    fn dx(&self) -> f64 {
        self.dq as f64 * Q
    }
    fn origin(&self) -> (f64, f64) {
        (self.ox as f64 * Q, self.oy as f64 * Q)
    }
    fn width(&self) -> f64 {
        self.nx as f64 * self.dx()
    }
    fn height(&self) -> f64 {
        self.ny as f64 * self.dx()
    }
    fn grid(&self) -> Grid {
        Grid {
            nx: self.nx,
            ny: self.ny,
            dx_m: self.dx(),
            origin_m: self.origin(),
        }
    }
    /// Node centre, written out from the definition (origin + (i + 1/2) dx).
    fn centre(&self, i: usize, j: usize) -> (f64, f64) {
        let (ox, oy) = self.origin();
        (
            ox + (i as f64 + 0.5) * self.dx(),
            oy + (j as f64 + 0.5) * self.dx(),
        )
    }
    /// Mid-line of the box in y.
    fn y_mid(&self) -> f64 {
        self.origin().1 + 0.5 * self.height()
    }
    /// Box coordinate at fraction `f` of the width (x) or height (y), snapped to Q/2.
    fn fx(&self, f: f64) -> f64 {
        snap(self.origin().0 + f * self.width())
    }
    fn fy(&self, f: f64) -> f64 {
        snap(self.origin().1 + f * self.height())
    }
}

fn snap(v: f64) -> f64 {
    (v / (0.5 * Q)).round() * (0.5 * Q)
}

fn grid_spec() -> impl Strategy<Value = GridSpec> {
    (
        1usize..=40,
        1usize..=40,
        1u32..=32,
        -400i32..=400,
        -400i32..=400,
    )
        .prop_map(|(nx, ny, dq, ox, oy)| GridSpec { nx, ny, dq, ox, oy })
}

/// A shape in box fractions (coordinates from -0.2 to 1.2 of the box, semi-axes up to 0.8).
#[derive(Clone, Debug)]
enum RawShape {
    Strip(f64, f64),
    Ellipse(f64, f64, f64, f64),
    Box(f64, f64, f64, f64),
}

fn raw_shape() -> impl Strategy<Value = RawShape> {
    let c = -0.2f64..1.2;
    let a = 0.0f64..0.8;
    prop_oneof![
        (c.clone(), c.clone()).prop_map(|(y0, y1)| RawShape::Strip(y0, y1)),
        (c.clone(), c.clone(), a.clone(), a).prop_map(|(x, y, a, b)| RawShape::Ellipse(x, y, a, b)),
        (c.clone(), c.clone(), c.clone(), c)
            .prop_map(|(x0, y0, x1, y1)| RawShape::Box(x0, y0, x1, y1)),
    ]
}

/// Ordered pair, at least Q/2 apart.
fn ordered(a: f64, b: f64) -> (f64, f64) {
    let (lo, hi) = if a <= b { (a, b) } else { (b, a) };
    if hi > lo {
        (lo, hi)
    } else {
        (lo, lo + 0.5 * Q)
    }
}

fn realise(raw: &RawShape, g: &GridSpec) -> Shape {
    match *raw {
        RawShape::Strip(y0, y1) => {
            let (y_min_m, y_max_m) = ordered(g.fy(y0), g.fy(y1));
            Shape::Strip { y_min_m, y_max_m }
        }
        RawShape::Ellipse(x, y, a, b) => {
            let size = g.width().max(g.height());
            Shape::Ellipse {
                centre_m: (g.fx(x), g.fy(y)),
                semi_axes_m: (snap(a * size).max(0.5 * Q), snap(b * size).max(0.5 * Q)),
            }
        }
        RawShape::Box(x0, y0, x1, y1) => {
            let (xa, xb) = ordered(g.fx(x0), g.fx(x1));
            let (ya, yb) = ordered(g.fy(y0), g.fy(y1));
            Shape::Box {
                min_m: (xa, ya),
                max_m: (xb, yb),
            }
        }
    }
}

fn realise_all(raw: &[(bool, RawShape)], g: &GridSpec) -> Vec<Region> {
    raw.iter()
        .map(|(union, s)| {
            let s = realise(s, g);
            if *union {
                Region::Union(s)
            } else {
                Region::Difference(s)
            }
        })
        .collect()
}

fn raw_regions() -> impl Strategy<Value = Vec<(bool, RawShape)>> {
    prop::collection::vec((any::<bool>(), raw_shape()), 1..6)
}

/// The region formulas as the module documents them ("inside" is strict).
fn inside(s: &Shape, x: f64, y: f64) -> bool {
    match *s {
        Shape::Strip { y_min_m, y_max_m } => y_min_m < y && y < y_max_m,
        Shape::Ellipse {
            centre_m: (cx, cy),
            semi_axes_m: (a, b),
        } => ((x - cx) / a).powi(2) + ((y - cy) / b).powi(2) < 1.0,
        Shape::Box {
            min_m: (x0, y0),
            max_m: (x1, y1),
        } => x0 < x && x < x1 && y0 < y && y < y1,
    }
}

/// Fluid iff the last region containing the point is a union (the box starts all wall).
fn expected_fluid(regions: &[Region], x: f64, y: f64) -> bool {
    regions
        .iter()
        .rev()
        .find_map(|r| match r {
            Region::Union(s) if inside(s, x, y) => Some(true),
            Region::Difference(s) if inside(s, x, y) => Some(false),
            _ => None,
        })
        .unwrap_or(false)
}

fn check_mask(g: &GridSpec, regions: &[Region], geo: &Geometry) -> Result<(), String> {
    if geo.solid.dim() != (g.ny, g.nx) {
        return Err(format!(
            "mask is {:?}, expected ({}, {})",
            geo.solid.dim(),
            g.ny,
            g.nx
        ));
    }
    for j in 0..g.ny {
        for i in 0..g.nx {
            let (x, y) = g.centre(i, j);
            let want = expected_fluid(regions, x, y);
            if geo.solid[[j, i]] == want {
                return Err(format!(
                    "node ({i}, {j}) at ({x:e}, {y:e}): fluid = {}, expected {want}",
                    !geo.solid[[j, i]]
                ));
            }
        }
    }
    let fluid = geo.solid.iter().filter(|s| !**s).count();
    if geo.fluid_nodes() != fluid {
        return Err(format!(
            "fluid_nodes() = {}, counted {fluid}",
            geo.fluid_nodes()
        ));
    }
    Ok(())
}

/// `with` = `base` followed by Union(s), Difference(s): nothing inside `s` is fluid and
/// everything outside is as in `base`.
fn check_union_difference(
    g: &GridSpec,
    s: &Shape,
    base: &Geometry,
    with: &Geometry,
) -> Result<(), String> {
    for j in 0..g.ny {
        for i in 0..g.nx {
            let (x, y) = g.centre(i, j);
            if inside(s, x, y) {
                if !with.solid[[j, i]] {
                    return Err(format!("node ({i}, {j}) inside the shape is fluid"));
                }
            } else if with.solid[[j, i]] != base.solid[[j, i]] {
                return Err(format!("node ({i}, {j}) outside the shape changed"));
            }
        }
    }
    Ok(())
}

fn check_mirror(geo: &Geometry) -> Result<(), String> {
    let (ny, nx) = geo.solid.dim();
    for j in 0..ny {
        for i in 0..nx {
            if geo.solid[[j, i]] != geo.solid[[ny - 1 - j, i]] {
                return Err(format!(
                    "node ({i}, {j}) differs from its mirror row {}",
                    ny - 1 - j
                ));
            }
        }
    }
    Ok(())
}

/// Adding a union only turns wall into fluid.
fn check_monotone(before: &Geometry, after: &Geometry) -> Result<(), String> {
    for ((j, i), &s) in before.solid.indexed_iter() {
        if !s && after.solid[[j, i]] {
            return Err(format!("node ({i}, {j}) was fluid and became wall"));
        }
    }
    if after.fluid_nodes() < before.fluid_nodes() {
        return Err(format!(
            "fluid count fell from {} to {}",
            before.fluid_nodes(),
            after.fluid_nodes()
        ));
    }
    Ok(())
}

/// Mirror image about `y = yc`.
fn mirror(s: &Shape, yc: f64) -> Shape {
    let m = |y: f64| 2.0 * yc - y;
    match *s {
        Shape::Strip { y_min_m, y_max_m } => Shape::Strip {
            y_min_m: m(y_max_m),
            y_max_m: m(y_min_m),
        },
        Shape::Ellipse {
            centre_m: (cx, cy),
            semi_axes_m,
        } => Shape::Ellipse {
            centre_m: (cx, m(cy)),
            semi_axes_m,
        },
        Shape::Box {
            min_m: (x0, y0),
            max_m: (x1, y1),
        } => Shape::Box {
            min_m: (x0, m(y1)),
            max_m: (x1, m(y0)),
        },
    }
}

/// A step of a mirror-symmetric description: a shape that is its own mirror image (centred
/// on the mid-line), or a shape followed by its mirror image, both with the same operation.
fn symmetric_regions(steps: &[(bool, bool, RawShape)], g: &GridSpec) -> Vec<Region> {
    let yc = g.y_mid();
    let op = |union: bool, s: Shape| {
        if union {
            Region::Union(s)
        } else {
            Region::Difference(s)
        }
    };
    let mut out = Vec::new();
    for (union, pair, raw) in steps {
        let s = realise(raw, g);
        if *pair {
            out.push(op(*union, mirror(&s, yc)));
            out.push(op(*union, s));
        } else {
            // Re-centre on the mid-line (half-heights are multiples of Q/2, so exact).
            let centred = match s {
                Shape::Strip { y_min_m, y_max_m } => {
                    let h = snap(0.5 * (y_max_m - y_min_m)).max(0.5 * Q);
                    Shape::Strip {
                        y_min_m: yc - h,
                        y_max_m: yc + h,
                    }
                }
                Shape::Ellipse {
                    centre_m: (cx, _),
                    semi_axes_m,
                } => Shape::Ellipse {
                    centre_m: (cx, yc),
                    semi_axes_m,
                },
                Shape::Box {
                    min_m: (x0, y0),
                    max_m: (x1, y1),
                } => {
                    let h = snap(0.5 * (y1 - y0)).max(0.5 * Q);
                    Shape::Box {
                        min_m: (x0, yc - h),
                        max_m: (x1, yc + h),
                    }
                }
            };
            out.push(op(*union, centred));
        }
    }
    out
}

fn fail(e: String) -> TestCaseError {
    TestCaseError::fail(e)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(512))]

    #[test]
    fn mask_follows_the_region_formulas(g in grid_spec(), raw in raw_regions()) {
        let regions = realise_all(&raw, &g);
        let geo = Geometry::sample(g.grid(), &regions);
        check_mask(&g, &regions, &geo).map_err(fail)?;
    }

    #[test]
    fn union_then_difference_leaves_no_fluid_inside(
        g in grid_spec(), raw in raw_regions(), s in raw_shape()
    ) {
        let mut regions = realise_all(&raw, &g);
        let base = Geometry::sample(g.grid(), &regions);
        let s = realise(&s, &g);
        regions.push(Region::Union(s.clone()));
        regions.push(Region::Difference(s.clone()));
        let with = Geometry::sample(g.grid(), &regions);
        check_union_difference(&g, &s, &base, &with).map_err(fail)?;
    }

    #[test]
    fn mirror_symmetric_input_gives_mirror_symmetric_mask(
        g in grid_spec(),
        steps in prop::collection::vec((any::<bool>(), any::<bool>(), raw_shape()), 1..6),
    ) {
        let regions = symmetric_regions(&steps, &g);
        let geo = Geometry::sample(g.grid(), &regions);
        check_mirror(&geo).map_err(fail)?;
    }

    #[test]
    fn adding_a_union_never_removes_fluid(
        g in grid_spec(), raw in raw_regions(), s in raw_shape()
    ) {
        let mut regions = realise_all(&raw, &g);
        let before = Geometry::sample(g.grid(), &regions);
        regions.push(Region::Union(realise(&s, &g)));
        let after = Geometry::sample(g.grid(), &regions);
        check_monotone(&before, &after).map_err(fail)?;
    }
}

// ---------------------------------------------------------------------------------------------
// The checks can fail
// ---------------------------------------------------------------------------------------------

fn sample_grid() -> GridSpec {
    GridSpec {
        nx: 24,
        ny: 16,
        dq: 8,
        ox: -40,
        oy: 20,
    }
}

fn sample_regions(g: &GridSpec) -> Vec<Region> {
    realise_all(
        &[
            (true, RawShape::Strip(0.2, 0.8)),
            (true, RawShape::Ellipse(0.5, 0.5, 0.3, 0.45)),
            (false, RawShape::Box(0.4, 0.4, 0.6, 0.6)),
        ],
        g,
    )
}

#[test]
fn geometry_checks_can_fail() {
    let g = sample_grid();
    let regions = sample_regions(&g);
    let geo = Geometry::sample(g.grid(), &regions);
    check_mask(&g, &regions, &geo).unwrap();
    check_mirror(&geo).unwrap();

    // One node flipped.
    let mut bad = geo.clone();
    bad.solid[[3, 5]] = !bad.solid[[3, 5]];
    assert!(check_mask(&g, &regions, &bad).is_err());
    assert!(check_mirror(&bad).is_err());

    // Regions applied in the wrong order (the difference first) give a different mask.
    let mut reordered = regions.clone();
    reordered.rotate_right(1);
    let wrong = Geometry::sample(g.grid(), &reordered);
    assert!(check_mask(&g, &regions, &wrong).is_err());

    // A node centre exactly on a strip's edge is outside: a non-strict formula would differ.
    let edge = g.centre(0, 4).1;
    let strip = [Region::Union(Shape::Strip {
        y_min_m: edge,
        y_max_m: g.centre(0, 10).1,
    })];
    let s = Geometry::sample(g.grid(), &strip);
    assert!(s.solid[[4, 0]] && !s.solid[[5, 0]] && s.solid[[10, 0]]);

    // Union + difference: a mask with fluid left inside the shape fails.
    let sh = realise(&RawShape::Ellipse(0.5, 0.5, 0.2, 0.2), &g);
    let base = geo.clone();
    assert!(check_union_difference(&g, &sh, &base, &base).is_err());

    // Monotonicity: removing fluid fails.
    let mut less = geo.clone();
    let (jf, jf_i) = geo
        .solid
        .indexed_iter()
        .find(|(_, s)| !**s)
        .map(|(ji, _)| ji)
        .unwrap();
    less.solid[[jf, jf_i]] = true;
    assert!(check_monotone(&geo, &less).is_err());
    check_monotone(&less, &geo).unwrap();

    // An off-centre shape breaks the mirror symmetry.
    let off = realise_all(&[(true, RawShape::Strip(0.1, 0.6))], &g);
    assert!(check_mirror(&Geometry::sample(g.grid(), &off)).is_err());
}
