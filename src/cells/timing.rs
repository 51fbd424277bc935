//! Instrumentation of the cells' part of the step, for `rbcflow bench`: seconds by phase,
//! off unless asked for.

use serde::Serialize;

/// Time in the cells' part of the step by phase (s), summed since [`super::CellSystem::time_phases`]
/// switched it on: where the immersed-boundary share goes. The per-cell phases are timed cell
/// by cell and summed over the cells, and `add_patches` row by row, so on several threads
/// each adds up the threads' times; the loop's own bookkeeping is in none. The clock is read
/// ten times per cell and step (a few ns per membrane node), so `rbcflow bench` measures this
/// on a repetition of its own, not on the timed ones.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct IbPhases {
    /// Stretch, bending and area forces (eqs. 9-12).
    pub membrane: f64,
    /// Wall and cell-cell repulsion.
    pub contact: f64,
    /// The kernel's weights and support of every node.
    pub stencils: f64,
    /// Spreading each cell's forces onto its patch.
    pub spread: f64,
    /// Summing the patches into each lattice row's force, inside the lattice pass
    /// ([`crate::cells::ib::PatchForce`]).
    pub add_patches: f64,
    /// Interpolating the velocities, moving the nodes, copying them for the next step's
    /// contact, recording passages (and recomputing the stencils, on a step whose positions
    /// changed since the spreading).
    pub interpolate_move: f64,
}

impl IbPhases {
    /// `f` applied phase by phase to `self` and `o`.
    fn zip_with(self, o: &IbPhases, f: impl Fn(f64, f64) -> f64) -> IbPhases {
        IbPhases {
            membrane: f(self.membrane, o.membrane),
            contact: f(self.contact, o.contact),
            stencils: f(self.stencils, o.stencils),
            spread: f(self.spread, o.spread),
            add_patches: f(self.add_patches, o.add_patches),
            interpolate_move: f(self.interpolate_move, o.interpolate_move),
        }
    }

    /// The phases of `self` and `o` added.
    pub fn plus(self, o: &IbPhases) -> IbPhases {
        self.zip_with(o, |a, b| a + b)
    }

    /// Every phase times `k`.
    pub fn scaled(self, k: f64) -> IbPhases {
        self.zip_with(&self, |a, _| a * k)
    }
}

/// Run `f`, adding its wall time to `acc` if `on`.
#[inline]
pub(super) fn timed<R>(on: bool, acc: &mut f64, f: impl FnOnce() -> R) -> R {
    if !on {
        return f();
    }
    let t0 = std::time::Instant::now();
    let r = f();
    *acc += t0.elapsed().as_secs_f64();
    r
}
