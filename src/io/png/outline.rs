//! Cell outlines in the picture: the copies of an outline to draw in the periodic box, and the
//! RGB buffer they are stroked into with anti-aliased lines.

/// The copies of one outline (m) to draw in the periodic box `[x0, x0 + l)`: shifted by whole
/// box lengths so that `centroid_x` lands in the box, plus a copy one box length over for each
/// seam the shifted outline crosses. Non-finite outlines give nothing.
pub(super) fn wrapped_copies(
    pos: &[[f64; 2]],
    centroid_x: f64,
    x0: f64,
    l: f64,
) -> Vec<Vec<[f64; 2]>> {
    if pos.len() < 2 || !pos.iter().all(|p| p[0].is_finite() && p[1].is_finite()) {
        return Vec::new();
    }
    let shift = if l > 0.0 && l.is_finite() && centroid_x.is_finite() {
        ((centroid_x - x0) / l).floor() * l
    } else {
        0.0
    };
    let moved = |dx: f64| -> Vec<[f64; 2]> { pos.iter().map(|p| [p[0] + dx, p[1]]).collect() };
    let base = moved(-shift);
    let mut out = Vec::with_capacity(2);
    if l > 0.0 && l.is_finite() {
        if base.iter().any(|p| p[0] >= x0 + l) {
            out.push(moved(-shift - l));
        }
        if base.iter().any(|p| p[0] < x0) {
            out.push(moved(-shift + l));
        }
    }
    out.insert(0, base);
    out
}

/// An RGB buffer to draw on.
pub(super) struct Image<'a> {
    pub(super) buf: &'a mut [u8],
    pub(super) width: usize,
}

impl Image<'_> {
    /// Stroke the closed polyline `pts` (pixel coordinates, pixel centres at integers) with
    /// an anti-aliased line of half-width `hw`, touching only pixels in `clip` = (x0, y0, x1,
    /// y1), half-open. Coverage is the largest over the segments, so joints blend once.
    pub(super) fn stroke_closed(
        &mut self,
        pts: &[(f64, f64)],
        hw: f64,
        rgb: [u8; 3],
        clip: (i32, i32, i32, i32),
    ) {
        if pts.len() < 2 {
            return;
        }
        let reach = hw + 1.0;
        let fold = |a: (f64, f64, f64, f64), p: &(f64, f64)| {
            (a.0.min(p.0), a.1.min(p.1), a.2.max(p.0), a.3.max(p.1))
        };
        let inf = f64::INFINITY;
        let (minx, miny, maxx, maxy) = pts.iter().fold((inf, inf, -inf, -inf), fold);
        let bx0 = ((minx - reach).floor() as i32).max(clip.0);
        let by0 = ((miny - reach).floor() as i32).max(clip.1);
        let bx1 = ((maxx + reach).ceil() as i32 + 1).min(clip.2);
        let by1 = ((maxy + reach).ceil() as i32 + 1).min(clip.3);
        if bx0 >= bx1 || by0 >= by1 {
            return;
        }
        let (bw, bh) = ((bx1 - bx0) as usize, (by1 - by0) as usize);
        let mut cov = vec![0.0f32; bw * bh];
        for s in 0..pts.len() {
            let (a, b) = (pts[s], pts[(s + 1) % pts.len()]);
            let x0 = ((a.0.min(b.0) - reach).floor() as i32).max(bx0);
            let x1 = ((a.0.max(b.0) + reach).ceil() as i32 + 1).min(bx1);
            let y0 = ((a.1.min(b.1) - reach).floor() as i32).max(by0);
            let y1 = ((a.1.max(b.1) + reach).ceil() as i32 + 1).min(by1);
            let (dx, dy) = (b.0 - a.0, b.1 - a.1);
            let len2 = dx * dx + dy * dy;
            for y in y0..y1 {
                for x in x0..x1 {
                    let (px, py) = (x as f64 - a.0, y as f64 - a.1);
                    let t = if len2 > 0.0 {
                        ((px * dx + py * dy) / len2).clamp(0.0, 1.0)
                    } else {
                        0.0
                    };
                    let d = (px - t * dx).hypot(py - t * dy);
                    let c = (hw + 0.5 - d).clamp(0.0, 1.0) as f32;
                    let k = (y - by0) as usize * bw + (x - bx0) as usize;
                    if c > cov[k] {
                        cov[k] = c;
                    }
                }
            }
        }
        for (row, line) in cov.chunks_exact(bw).enumerate() {
            let y = by0 as usize + row;
            for (col, &c) in line.iter().enumerate() {
                if c <= 0.0 {
                    continue;
                }
                let k = (y * self.width + bx0 as usize + col) * 3;
                for (ch, &target) in self.buf[k..k + 3].iter_mut().zip(&rgb) {
                    *ch = (*ch as f32 + c * (target as f32 - *ch as f32)).round() as u8;
                }
            }
        }
    }
}
