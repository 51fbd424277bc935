//! How the populations are stored: the padded structure-of-arrays buffers, the two layouts
//! of the in-place array, where each keeps a node's last-collision populations, and the
//! conversion to and from the canonical order (`q * n + idx`).

use super::Fluid;
use crate::lattice::precision::Storage;
use crate::lattice::stencil::{CX, CY, OPP, Q};
use crate::numeric::wrap_index;

/// Where the in-place kernel's array keeps the last collision's populations `g*_q(x)`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Layout {
    /// After an even step (and at the start): in slot q' of x. The next step is odd.
    Swapped,
    /// After an odd step: in slot q of x + c_q, or slot q' of x where x + c_q is a wall.
    Pushed,
}

impl Layout {
    /// The layout `steps` in-place steps later: each step swaps the two.
    pub(super) fn after(self, steps: usize) -> Layout {
        match (self, steps % 2) {
            (l, 0) => l,
            (Layout::Swapped, _) => Layout::Pushed,
            (Layout::Pushed, _) => Layout::Swapped,
        }
    }
}

/// A zeroed population buffer of `len` values, backed by transparent huge pages where the
/// system allows them.
///
/// A step streams nine (in place) or eighteen (two grids) arrays far apart in memory; with
/// 4 KiB pages each crosses a page every 512 f64 values, and the TLB misses and page-bounded
/// hardware prefetch cost memory bandwidth on large lattices. On Linux the buffer is marked
/// `MADV_HUGEPAGE` before its first touch (a hint: where THP is off it does nothing), unless
/// `RBCFLOW_NO_HUGEPAGES` is set (for A/B timing). The values are the same either way.
pub(in crate::lattice) fn populations_buffer<T: Storage>(len: usize) -> Vec<T> {
    let v = vec![T::default(); len];
    #[cfg(target_os = "linux")]
    if std::env::var_os("RBCFLOW_NO_HUGEPAGES").is_none() {
        const HUGE: usize = 2 << 20;
        let bytes = len * std::mem::size_of::<T>();
        let start = v.as_ptr() as usize;
        // The 2 MiB-aligned interior: only whole huge pages can be backed by one.
        let (lo, hi) = (start.next_multiple_of(HUGE), (start + bytes) / HUGE * HUGE);
        if hi > lo {
            // SAFETY: [lo, hi) lies inside `v`'s allocation; the advice changes no contents.
            unsafe {
                libc::madvise(lo as *mut libc::c_void, hi - lo, libc::MADV_HUGEPAGE);
            }
        }
    }
    v
}

/// The storage distance between two directions' arrays for `n` nodes of `bytes` each.
///
/// With a plain `q * n` layout and `n` a multiple of 512 (every power-of-two box, and
/// 560 x 160), the nine arrays start at the same offset within a 4 KiB page. A node then
/// touches nine (eighteen, counting the stores) lines that map to the same L1 set, more than
/// its ways, and loads alias the stores of other directions at 4 KiB distances. Padding each
/// array to a multiple of the page plus seven cache lines spreads the nine starts over the
/// page (9 x 448 B < 4 KiB).
pub(in crate::lattice) fn padded_stride(n: usize, bytes: usize) -> usize {
    const PAGE: usize = 4096;
    const SHIFT: usize = 7 * 64;
    let page = PAGE / bytes;
    n.div_ceil(page) * page + SHIFT / bytes
}

impl<T: Storage> Fluid<T> {
    /// The last collision's population `g*_q` at node `(i, j)`, whose wall-link mask is
    /// `walls`, wherever the streaming scheme keeps it.
    #[inline(always)]
    pub(super) fn post(&self, q: usize, i: usize, j: usize, walls: u16) -> T {
        self.src[self.post_index(q, i, j, walls)]
    }

    /// Where [`Fluid::post`] finds `g*_q` at node `(i, j)` in `src`.
    #[inline(always)]
    pub(super) fn post_index(&self, q: usize, i: usize, j: usize, walls: u16) -> usize {
        self.post_index_in(self.layout, q, i, j, walls)
    }

    /// [`Fluid::post_index`] for the storage layout `layout`.
    #[inline(always)]
    pub(super) fn post_index_in(
        &self,
        layout: Option<Layout>,
        q: usize,
        i: usize,
        j: usize,
        walls: u16,
    ) -> usize {
        let (nx, n) = (self.plan.nx, self.stride);
        let idx = j * nx + i;
        match layout {
            None => q * n + idx,
            Some(Layout::Swapped) => OPP[q] * n + idx,
            Some(Layout::Pushed) => {
                if walls & (1 << OPP[q]) != 0 {
                    OPP[q] * n + idx
                } else {
                    let si = wrap_index(i as i64 + CX[q] as i64, nx);
                    let sj = (j as isize + CY[q] as isize) as usize;
                    q * n + sj * nx + si
                }
            }
        }
    }

    /// Visit every fluid node of row `j` as `(i, walls)`: bulk runs, then edge nodes.
    pub(super) fn visit_row(&self, j: usize, mut f: impl FnMut(usize, u16)) {
        let row = &self.plan.rows[j];
        for run in &row.bulk {
            (run.start as usize..run.end as usize).for_each(|i| f(i, 0));
        }
        for e in &row.edge {
            f(e.i as usize, e.walls);
        }
    }

    /// The last collision's populations, `q * n + idx`, zero on solid nodes.
    pub(super) fn canonical(&self) -> Vec<T> {
        let n = self.n;
        let mut out = vec![T::default(); Q * n];
        for j in 0..self.plan.ny {
            self.visit_row(j, |i, walls| {
                let idx = j * self.plan.nx + i;
                for q in 0..Q {
                    out[q * n + idx] = self.post(q, i, j, walls);
                }
            });
        }
        out
    }

    /// Lay `pops` (`q * n + idx`, the last collision's) into the storage.
    pub(super) fn put_canonical(&mut self, pops: &[T]) {
        let (n, stride) = (self.n, self.stride);
        // Two-grid storage keeps g*_q in slot q; in-place (swapped) storage in slot q'.
        let in_place = self.layout.is_some();
        for q in 0..Q {
            let slot = if in_place { OPP[q] } else { q };
            self.src[slot * stride..slot * stride + n].copy_from_slice(&pops[q * n..(q + 1) * n]);
        }
        if in_place {
            self.layout = Some(Layout::Swapped);
        }
        self.links.kept_fresh = false;
    }
}

#[cfg(test)]
mod tests {
    use super::padded_stride;

    #[test]
    fn the_nine_arrays_start_at_different_places_in_a_page() {
        for bytes in [4, 8] {
            for n in [1, 511, 512, 560 * 160, 2048 * 2048, 12345] {
                let stride = padded_stride(n, bytes);
                assert!(stride >= n);
                let mut starts: Vec<usize> = (0..9).map(|q| q * stride * bytes % 4096).collect();
                starts.sort();
                // At least a cache line apart, so no two map to the same L1 set.
                for w in starts.windows(2) {
                    assert!(w[1] - w[0] >= 64, "n {n}, {bytes} B: {starts:?}");
                }
            }
        }
    }
}
