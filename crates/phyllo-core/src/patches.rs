//! The collector sphere of the goniophotometer and of the BSDF table: `theta x phi`
//! patches, the polar angle in equal bands (half of them per hemisphere) and the
//! azimuth in equal bins centred on multiples of `360 / phi` degrees, with their
//! projected solid angles (spec 3.2, paper eq. 13 integrated).

use crate::error::{Error, Result};
use serde::Serialize;
use std::f64::consts::{FRAC_PI_2, TAU};

/// The most patches per hemisphere (`theta / 2 * phi`): a 0.5-degree grid of a
/// hemisphere has 129,600.
pub const MAX_PATCHES_PER_HEMISPHERE: usize = 200_000;

/// Largest number of polar bands over the whole sphere.
pub const MAX_THETA_PATCHES: usize = 1800;
/// Largest number of azimuth bins.
pub const MAX_PHI_PATCHES: usize = 3600;

/// The division of the collector sphere into patches (spec 3.2).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct Patches {
    /// Polar bands over the whole sphere (even: half per hemisphere); 20 in the paper.
    pub theta: usize,
    /// Azimuth bins; 40 in the paper.
    pub phi: usize,
}

impl Default for Patches {
    /// The paper's 20 x 40 (9-degree bands and bins).
    fn default() -> Self {
        Patches { theta: 20, phi: 40 }
    }
}

impl Patches {
    /// What a valid division is, for messages.
    pub const ALLOWED: &'static str =
        "THETAxPHI, THETA an even integer from 2 to 1800 (polar bands over the whole sphere, half per hemisphere), PHI an integer from 1 to 3600 (azimuth bins), at most 200000 patches per hemisphere";

    /// A division into `theta` polar bands over the whole sphere and `phi` azimuth
    /// bins; `theta` must be even and at least 2, `phi` at least 1.
    pub fn new(theta: usize, phi: usize) -> Result<Patches> {
        if !(2..=MAX_THETA_PATCHES).contains(&theta)
            || theta & 1 != 0
            || !(1..=MAX_PHI_PATCHES).contains(&phi)
            || theta / 2 * phi > MAX_PATCHES_PER_HEMISPHERE
        {
            return Err(Error::invalid(
                "patches",
                format!("{theta}x{phi}"),
                Self::ALLOWED,
            ));
        }
        Ok(Patches { theta, phi })
    }

    /// Parse `"20x40"` (THETAxPHI).
    pub fn parse(text: &str) -> Result<Patches> {
        let bad = || Error::invalid("patches", format!("{text:?}"), Self::ALLOWED);
        let (a, b) = text.trim().split_once(['x', 'X']).ok_or_else(bad)?;
        let a: usize = a.trim().parse().map_err(|_| bad())?;
        let b: usize = b.trim().parse().map_err(|_| bad())?;
        Patches::new(a, b)
    }

    /// Polar bands per hemisphere (`theta / 2`).
    pub fn per_hemisphere(&self) -> usize {
        self.theta / 2
    }

    /// Patches per hemisphere.
    pub fn len(&self) -> usize {
        self.per_hemisphere() * self.phi
    }

    /// Never true (validated on construction).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Polar band width, degrees (9 for the paper's 20 bands).
    pub fn dtheta_deg(&self) -> f64 {
        180.0 / self.theta as f64
    }

    /// Azimuth bin width, degrees (9 for the paper's 40 bins).
    pub fn dphi_deg(&self) -> f64 {
        360.0 / self.phi as f64
    }

    /// Polar edges of a hemisphere's bands, degrees from its normal: `0, 9, ..., 90`.
    pub fn theta_edges_deg(&self) -> Vec<f64> {
        let n = self.per_hemisphere();
        (0..=n).map(|i| 90.0 * i as f64 / n as f64).collect()
    }

    /// Azimuth edges, degrees: `-dphi/2, dphi/2, ..., 360 - dphi/2` (bins centred on
    /// multiples of `dphi`).
    pub fn phi_edges_deg(&self) -> Vec<f64> {
        let d = self.dphi_deg();
        (0..=self.phi).map(|j| (j as f64 - 0.5) * d).collect()
    }

    /// Projected solid angle of any patch in polar band `i`, sr (eq. 13 integrated):
    /// `(sin^2 theta_2 - sin^2 theta_1) / 2 * delta_phi`. The bands of a hemisphere
    /// sum to `pi`.
    pub fn projected_solid_angle_sr(&self, i: usize) -> f64 {
        let n = self.per_hemisphere() as f64;
        let t1 = FRAC_PI_2 * i as f64 / n;
        let t2 = FRAC_PI_2 * (i + 1) as f64 / n;
        // sin^2 t2 - sin^2 t1 = sin(t2 - t1) sin(t2 + t1): no cancellation near 0.
        0.5 * (t2 - t1).sin() * (t2 + t1).sin() * (TAU / self.phi as f64)
    }

    /// The patch (row-major index `i * phi + j` within its hemisphere) of a direction
    /// with cosine `mu` to the hemisphere's normal and collector-frame components
    /// `(x, y)` in the leaf plane.
    #[inline]
    pub fn index(&self, mu: f64, x: f64, y: f64) -> usize {
        let n = self.per_hemisphere();
        let theta = mu.clamp(0.0, 1.0).acos();
        let i = ((theta * (n as f64 / FRAC_PI_2)) as usize).min(n - 1);
        // Azimuth bins are centred on multiples of dphi: shift by half a bin.
        let bins = self.phi as f64;
        let u = y.atan2(x) * (bins / TAU) + 0.5; // in (-bins/2 + 0.5, bins/2 + 0.5]
        let j = (u.floor() as i64).rem_euclid(self.phi as i64) as usize;
        i * self.phi + j
    }

    /// The azimuth bin that contains `phi_deg`.
    pub fn phi_bin(&self, phi_deg: f64) -> usize {
        let u = phi_deg / self.dphi_deg() + 0.5;
        (u.floor() as i64).rem_euclid(self.phi as i64) as usize
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    #[test]
    fn projected_solid_angles_of_a_hemisphere_sum_to_pi() {
        for (t, f) in [(20, 40), (2, 1), (180, 7)] {
            let p = Patches::new(t, f).unwrap();
            let s: f64 = (0..p.per_hemisphere())
                .map(|i| p.projected_solid_angle_sr(i) * p.phi as f64)
                .sum();
            assert!((s - PI).abs() < 1e-12, "{t}x{f}: {s}");
        }
        // The first band of the paper's division: sin^2(9 deg) / 2 * 9 deg.
        let p = Patches::default();
        let expect = 9f64.to_radians().sin().powi(2) / 2.0 * 9f64.to_radians();
        assert!((p.projected_solid_angle_sr(0) - expect).abs() < 1e-15);
    }

    #[test]
    fn patches_parse_and_refuse_bad_divisions() {
        assert_eq!(Patches::parse("20x40").unwrap(), Patches::default());
        assert_eq!(
            Patches::parse(" 4X8 ").unwrap(),
            Patches { theta: 4, phi: 8 }
        );
        for bad in [
            "0x40", "21x40", "20x0", "20x", "x40", "20", "20x40x2", "-2x4", "1802x4",
        ] {
            let e = Patches::parse(bad).unwrap_err().to_string();
            assert!(
                e.contains("patches") && e.contains("THETAxPHI"),
                "{bad}: {e}"
            );
        }
    }

    #[test]
    fn directions_fall_in_the_patch_whose_edges_contain_them() {
        let p = Patches::default();
        let th = p.theta_edges_deg();
        let ph = p.phi_edges_deg();
        assert_eq!(th.len(), 11);
        assert_eq!((th[0], th[10]), (0.0, 90.0));
        assert_eq!((ph[0], ph[40]), (-4.5, 355.5));
        for (theta, phi) in [
            (0.5, 0.0),
            (30.0, 180.0),
            (89.9, 359.0),
            (44.0, -3.0),
            (10.0, 4.0),
        ] {
            let (t, f) = (f64::to_radians(theta), f64::to_radians(phi));
            let idx = p.index(t.cos(), t.sin() * f.cos(), t.sin() * f.sin());
            let (i, j) = (idx / p.phi, idx % p.phi);
            assert!(th[i] <= theta && theta < th[i + 1], "{theta}: band {i}");
            let phi_in = (phi - ph[j]).rem_euclid(360.0);
            assert!(phi_in < p.dphi_deg(), "{phi}: bin {j}");
            assert_eq!(j, p.phi_bin(phi));
        }
        assert_eq!(p.phi_bin(180.0), 20);
        assert_eq!(p.phi_bin(0.0), 0);
    }
}
