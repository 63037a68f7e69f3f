//! The incidence cosines of the spectrophotometer's light as a quadrature rule.
//!
//! Collimated: one cosine. The disk emitter (spec 3.1): origins uniform on the disk,
//! targets uniform on the specimen square (the two triangles of eqs. 15-16, each
//! picked by its area, make a uniform point on the square), direction
//! `normalize(target - origin)`, redrawn while it would not arrive from above. Only
//! `mu0 = |d.z| = origin.z / |target - origin|` matters for hemispherical reflectance
//! and transmittance, and its distribution is computed once by deterministic
//! quadrature in geometric coordinates, where the integrand is smooth: on the disk,
//! `x = R sin(psi)`, `y = R cos(psi) s` (area element `R^2 cos^2(psi)`, and the
//! redraw condition `origin.z > 0` is a chord `psi <= psi_max`), Gauss-Legendre in
//! `psi` and `s`; on the square, Gauss-Legendre in both coordinates. That discrete
//! measure is then condensed to its own Gauss rule of `q` nodes (exact for
//! polynomials in `mu0` of degree `2q - 1`), at which the leaf is solved.

use super::quadrature::{discrete_gauss, gauss_legendre};
use crate::source::{Emitter, Frame, Source, DISK_DISTANCE_MM, DISK_RADIUS_MM, SPECIMEN_AREA_MM2};
use crate::vec3::Vec3;
use std::collections::HashMap;
use std::sync::{Mutex, OnceLock};

/// Nodes of the disk's incidence rule (values move by at most 7e-8 from 6 to 12
/// nodes, at incidences 0-89 degrees).
pub const DISK_NODES: usize = 6;

/// Gauss-Legendre points per coordinate of the disk integral (`psi`, `s`, and each
/// side of the square; values move by less than 1e-9 when they are more than doubled).
const POINTS: [usize; 4] = [16, 10, 10, 10];

/// The incidence cosines and their weights (summing to 1) of `emitter` (its azimuth
/// does not matter).
pub fn rule(emitter: &Emitter) -> Vec<(f64, f64)> {
    match emitter.source {
        Source::Collimated => vec![(emitter.incidence_deg.to_radians().cos(), 1.0)],
        Source::Disk => {
            // Cached per incidence angle: the measure takes about a millisecond.
            type Cache = Mutex<HashMap<u64, Vec<(f64, f64)>>>;
            static CACHE: OnceLock<Cache> = OnceLock::new();
            let key = emitter.incidence_deg.to_bits();
            let cache = CACHE.get_or_init(Default::default);
            if let Some(r) = cache.lock().expect("incidence cache").get(&key) {
                return r.clone();
            }
            let (x, w) = disk_measure(emitter.incidence_deg);
            let (nodes, weights) = discrete_gauss(&x, &w, DISK_NODES);
            let r: Vec<(f64, f64)> = nodes.into_iter().zip(weights).collect();
            let mut cache = cache.lock().expect("incidence cache");
            if cache.len() >= RULE_CACHE_ENTRIES {
                cache.clear();
            }
            cache.insert(key, r.clone());
            r
        }
    }
}

/// Incidence angles whose rules are kept.
const RULE_CACHE_ENTRIES: usize = 64;

/// The disk emitter's incidence cosines as a discrete measure (points, weights
/// summing to 1), for a nominal incidence of `incidence_deg`.
pub fn disk_measure(incidence_deg: f64) -> (Vec<f64>, Vec<f64>) {
    let (s, c) = incidence_deg.to_radians().sin_cos();
    let Frame { centre, u1, u2, .. } = Frame::at(incidence_deg);
    let r = DISK_RADIUS_MM;
    let h = 0.5 * SPECIMEN_AREA_MM2.sqrt();
    // origin.z = D c - s x > 0  <=>  x < D c / s.
    let psi_max = if s > 0.0 {
        (DISK_DISTANCE_MM * c / (s * r)).min(1.0).asin()
    } else {
        std::f64::consts::FRAC_PI_2
    };
    let psi_min = -std::f64::consts::FRAC_PI_2;
    let (gp, wp) = gauss_legendre(POINTS[0]);
    let (gs, ws) = gauss_legendre(POINTS[1]);
    let (gx, wx) = gauss_legendre(POINTS[2]);
    let (gy, wy) = gauss_legendre(POINTS[3]);
    let mut pts = Vec::with_capacity(gp.len() * gs.len() * gx.len() * gy.len());
    let mut wts = Vec::with_capacity(pts.capacity());
    for (a, wa) in gp.iter().zip(wp) {
        let psi = psi_min + (psi_max - psi_min) * a;
        let (sp, cp) = psi.sin_cos();
        for (b, wb) in gs.iter().zip(ws) {
            let sy = 2.0 * b - 1.0;
            let origin = centre + u1 * (r * sp) + u2 * (r * cp * sy);
            let jac = cp * cp * wa * wb;
            for (xq, wxq) in gx.iter().zip(wx) {
                for (yq, wyq) in gy.iter().zip(wy) {
                    let target = Vec3::new(h * (2.0 * xq - 1.0), h * (2.0 * yq - 1.0), 0.0);
                    let d = target - origin;
                    pts.push(origin.z / d.length());
                    wts.push(jac * wxq * wyq);
                }
            }
        }
    }
    let total: f64 = wts.iter().sum();
    wts.iter_mut().for_each(|w| *w /= total);
    (pts, wts)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::stream;
    use crate::source::Side;

    #[test]
    fn disk_measure_has_the_moments_of_the_sampled_directions() {
        for deg in [0.0, 8.0, 45.0, 80.0] {
            let sp = Emitter::new(Source::Disk, deg, 0.0).unwrap();
            let (x, w) = disk_measure(deg);
            let m1: f64 = x.iter().zip(&w).map(|(x, w)| x * w).sum();
            let mut rng = stream(17, &[]);
            let n = 400_000;
            let (mut s1, mut s2) = (0.0, 0.0);
            for _ in 0..n {
                let mu = -sp.sample(Side::Adaxial, &mut rng).z;
                s1 += mu;
                s2 += mu * mu;
            }
            let (e1, e2) = (s1 / n as f64, s2 / n as f64);
            // (the second moment gives the standard error of the first)
            let se = ((e2 - e1 * e1) / n as f64).sqrt();
            assert!(
                (m1 - e1).abs() < 4.0 * se + 1e-12,
                "{deg}: {m1} vs {e1} (se {se})"
            );
            let rule = rule(&sp);
            let r1: f64 = rule.iter().map(|(x, w)| x * w).sum();
            assert!((r1 - m1).abs() < 1e-12);
        }
    }
}
