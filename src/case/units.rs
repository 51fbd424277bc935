//! The one place where SI and lattice units meet.
//!
//! Diffusive scaling: the user gives `dx`, the relaxation time `tau` and the fluid's kinematic
//! viscosity; the lattice viscosity is `nu_lat = (tau - 1/2) / 3` and the time step follows as
//! `dt = nu_lat dx^2 / nu`. The lattice density 1 stands for the fluid density. Everything else
//! (velocity, force density, pressure) converts with these three scales.

use crate::lattice::stencil::CS2;

/// Conversion factors between SI and lattice units.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Units {
    /// Lattice spacing (m).
    pub dx_m: f64,
    /// Time step (s).
    pub dt_s: f64,
    /// Density that lattice density 1 represents (kg/m^3).
    pub rho_kg_m3: f64,
}

impl Units {
    /// Units for spacing `dx_m`, relaxation time `tau` and kinematic viscosity `nu_m2_s`.
    pub fn diffusive(dx_m: f64, tau: f64, nu_m2_s: f64, rho_kg_m3: f64) -> Self {
        let nu_lat = lattice_viscosity(tau);
        Units {
            dx_m,
            dt_s: nu_lat * dx_m * dx_m / nu_m2_s,
            rho_kg_m3,
        }
    }

    /// m/s per lattice velocity unit.
    pub fn velocity_scale(&self) -> f64 {
        self.dx_m / self.dt_s
    }
    pub fn velocity_to_si(&self, u_lat: f64) -> f64 {
        u_lat * self.velocity_scale()
    }
    pub fn velocity_to_lat(&self, u_m_s: f64) -> f64 {
        u_m_s / self.velocity_scale()
    }
    /// Force density (N/m^3 = Pa/m) to lattice units.
    pub fn force_density_to_lat(&self, f_n_m3: f64) -> f64 {
        f_n_m3 * self.dt_s * self.dt_s / (self.rho_kg_m3 * self.dx_m)
    }
    /// Lattice pressure (`c_s^2 drho`) to Pa.
    pub fn pressure_to_si(&self, p_lat: f64) -> f64 {
        p_lat * self.rho_kg_m3 * self.velocity_scale().powi(2)
    }
    /// Lattice density deviation to a pressure deviation in Pa.
    pub fn drho_to_pressure_si(&self, drho_lat: f64) -> f64 {
        self.pressure_to_si(CS2 * drho_lat)
    }
    /// Kinematic viscosity (m^2/s) to lattice units.
    pub fn viscosity_to_lat(&self, nu_m2_s: f64) -> f64 {
        nu_m2_s * self.dt_s / (self.dx_m * self.dx_m)
    }
    /// Number of whole steps nearest to a physical time.
    pub fn steps_for(&self, t_s: f64) -> u64 {
        (t_s / self.dt_s).round().max(0.0) as u64
    }
}

/// `nu_lat = c_s^2 (tau - 1/2)`.
pub fn lattice_viscosity(tau: f64) -> f64 {
    CS2 * (tau - 0.5)
}

/// Mach number of a lattice velocity.
pub fn mach(u_lat: f64) -> f64 {
    u_lat / CS2.sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_parameters() {
        // model.md: dx = 0.25 um, tau = 1 gives dt = 8.68e-9 s
        let u = Units::diffusive(0.25e-6, 1.0, 1.2e-6, 1000.0);
        assert!((u.dt_s - 8.680555e-9).abs() < 1e-14);
        // the viscosity round-trips
        assert!((u.viscosity_to_lat(1.2e-6) - 1.0 / 6.0).abs() < 1e-14);
        // G = 1.2e6 Pa/m in lattice units
        let g = u.force_density_to_lat(1.2e6);
        assert!((g - 1.2e6 * u.dt_s.powi(2) / (1000.0 * 0.25e-6)).abs() < 1e-20);
        assert!((u.velocity_to_si(u.velocity_to_lat(0.05)) - 0.05).abs() < 1e-15);
    }
}
