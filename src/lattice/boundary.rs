//! Wall boundary treatment: half-way bounce-back.
//!
//! A wall sits half-way between a fluid node and a solid neighbour. In the pull scheme used by
//! the streaming kernel, the population arriving at fluid node `x` along direction `q` would
//! come from `x - c_q`. When that node is solid (or outside the box in y), the population that
//! left `x` towards the wall along `opp(q)` is reflected back instead:
//! `f_q(x, t+1) = f*_{opp(q)}(x, t)`. This is second-order accurate for walls exactly half-way
//! between nodes, and conserves mass exactly.
//!
//! The x direction is periodic; the two y edges of the box are walls.

use super::stencil::{CX, CY, Q};

/// Bit mask of the directions `q` whose pull source `x - c_q` is solid or outside the box:
/// bit `q` set means "bounce back along q".
pub fn wall_links(solid: &[bool], nx: usize, ny: usize, i: usize, j: usize) -> u16 {
    let mut mask = 0u16;
    for q in 1..Q {
        let sj = j as i64 - CY[q] as i64;
        let outside = sj < 0 || sj >= ny as i64;
        let blocked = outside || {
            let si = (i as i64 - CX[q] as i64).rem_euclid(nx as i64) as usize;
            solid[sj as usize * nx + si]
        };
        if blocked {
            mask |= 1 << q;
        }
    }
    mask
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn links_next_to_a_bottom_wall() {
        // 3x3 box, bottom row solid: the middle node pulls 4, 7, 8 from the wall... no: it pulls
        // along q from x - c_q, so q with c_y = +1 (2, 5, 6) come from the solid row below.
        let solid = [true, true, true, false, false, false, false, false, false];
        let m = wall_links(&solid, 3, 3, 1, 1);
        assert_eq!(m, (1 << 2) | (1 << 5) | (1 << 6));
        // Top row: the box edge above acts as a wall for q with c_y = -1 (4, 7, 8).
        let m = wall_links(&solid, 3, 3, 1, 2);
        assert_eq!(m, (1 << 4) | (1 << 7) | (1 << 8));
    }

    #[test]
    fn x_is_periodic() {
        let solid = [false; 9];
        assert_eq!(wall_links(&solid, 3, 3, 0, 1), 0);
    }
}
