//! Evaluating the tabulated BSDF and its sampling density (see the module
//! documentation of [`crate::bsdf`]).

use super::{check_pairs, wavelength_layout, BsdfTable};
use crate::error::{Error, Result};
use crate::patches::Patches;
use crate::vec3::Vec3;
use rayon::prelude::*;
use std::f64::consts::{FRAC_PI_2, TAU};

/// `W_i = integral of h_i(theta) cos(theta) d omega` over a hemisphere for the
/// interpolation basis of one patch centre in polar band `i` (`h_i` the hat function
/// of [`BsdfTable::eval`]'s bilinear interpolation, constant beyond the first and last
/// centre; the azimuth hats integrate to one bin width each), sr: `sum_p f_p W_(band p)`
/// is the exact integral of the interpolated `f |cos theta|`. The bands sum to `pi`.
pub fn integration_weights_sr(p: &Patches) -> Vec<f64> {
    let nb = p.per_hemisphere();
    let dt = FRAC_PI_2 / nb as f64;
    let dphi = TAU / p.phi as f64;
    // Gauss-Legendre (8 nodes) on each half band: the integrand (linear x sin 2 theta / 2)
    // is smooth there, so this is exact to rounding.
    let (x, w) = crate::exact::quadrature::gauss_legendre(8);
    let mut out = vec![0.0; nb];
    for half in 0..2 * nb {
        let (a, b) = (half as f64 * 0.5 * dt, (half + 1) as f64 * 0.5 * dt);
        for (xq, wq) in x.iter().zip(w.iter()) {
            // Nodes and weights on [0, 1].
            let theta = a + (b - a) * xq;
            let jac = (b - a) * wq;
            let g = theta.cos() * theta.sin() * jac * dphi;
            let t = theta / dt - 0.5;
            if t <= 0.0 {
                out[0] += g;
            } else if t >= (nb - 1) as f64 {
                out[nb - 1] += g;
            } else {
                let i = t as usize;
                let f = t - i as f64;
                out[i] += g * (1.0 - f);
                out[i + 1] += g * f;
            }
        }
    }
    out
}

/// Solid angle of a patch in polar band `i`, sr.
pub(crate) fn solid_angle_sr(p: &Patches, i: usize) -> f64 {
    let n = p.per_hemisphere() as f64;
    let t1 = FRAC_PI_2 * i as f64 / n;
    let t2 = FRAC_PI_2 * (i + 1) as f64 / n;
    // cos t1 - cos t2 = 2 sin((t2 + t1)/2) sin((t2 - t1)/2).
    2.0 * (0.5 * (t1 + t2)).sin() * (0.5 * (t2 - t1)).sin() * (TAU / p.phi as f64)
}

/// The in-plane components `(x, y)` of exit `wo` in the frame rotated about `z` so that
/// the forward azimuth (that of `-wi`) is `+x` (any azimuth for normal incidence).
#[inline]
pub(crate) fn forward_frame(wi: Vec3, wo: Vec3) -> (f64, f64) {
    let (fx, fy) = (-wi.x, -wi.y);
    let r = (fx * fx + fy * fy).sqrt();
    let (c, s) = if r > 1e-12 {
        (fx / r, fy / r)
    } else {
        (1.0, 0.0)
    };
    (wo.x * c + wo.y * s, -wo.x * s + wo.y * c)
}

/// The table's patch index of exit `wo` for light from `wi` (both in the leaf frame):
/// the patch of [`Patches::index`] in the forward frame.
#[inline]
pub fn patch_of(p: &Patches, wi: Vec3, wo: Vec3) -> usize {
    let (x, y) = forward_frame(wi, wo);
    p.index(wo.z.abs(), x, y)
}

impl BsdfTable {
    /// Bracket `x` in the increasing grid `g`: `(i, f)` with value `(1-f) g_i + f g_{i+1}`,
    /// clamped to the ends.
    #[inline]
    fn bracket(g: &[f64], x: f64) -> (usize, f64) {
        if g.len() == 1 || x <= g[0] {
            return (0, 0.0);
        }
        let last = g.len() - 1;
        if x >= g[last] {
            return (last - 1, 1.0);
        }
        let i = g.partition_point(|&v| v <= x) - 1;
        (i, (x - g[i]) / (g[i + 1] - g[i]))
    }

    /// Side, incidence bracket, hemisphere and the unit `wi`, `wo` of a query; `None`
    /// when grazing.
    #[inline]
    fn locate(&self, wi: Vec3, wo: Vec3) -> Option<Query> {
        let (li, lo) = (wi.length(), wo.length());
        if !(li > 0.0 && lo > 0.0 && li.is_finite() && lo.is_finite()) || wi.z == 0.0 || wo.z == 0.0
        {
            return None;
        }
        let (wi, wo) = (wi * (1.0 / li), wo * (1.0 / lo));
        let s = usize::from(wi.z < 0.0);
        let inc = wi.z.abs().min(1.0).acos().to_degrees();
        let h = usize::from(wi.z * wo.z < 0.0);
        Some(Query {
            side: s,
            incidence: Self::bracket(&self.incidence_deg, inc),
            hemisphere: h,
            wi,
            wo,
        })
    }

    /// The exit direction's position among the patch centres: `(i0, i1, fi)` in polar
    /// bands (clamped to the first and last centre) and `(j0, j1, fj)` in azimuth bins
    /// (periodic), for bilinear interpolation.
    #[inline]
    fn centres(&self, wi: Vec3, wo: Vec3) -> ((usize, usize, f64), (usize, usize, f64)) {
        let p = &self.patches;
        let nb = p.per_hemisphere();
        let t = wo.z.abs().min(1.0).acos() * (nb as f64 / FRAC_PI_2) - 0.5;
        let band = if t <= 0.0 {
            (0, 0, 0.0)
        } else if t >= (nb - 1) as f64 {
            (nb - 1, nb - 1, 0.0)
        } else {
            let i = t as usize;
            (i, i + 1, t - i as f64)
        };
        // Azimuth from the forward direction (that of -wi), in bins.
        let (x, y) = forward_frame(wi, wo);
        let u = y.atan2(x) * (p.phi as f64 / TAU);
        let fl = u.floor();
        let j0 = (fl as i64).rem_euclid(p.phi as i64) as usize;
        (band, (j0, (j0 + 1) % p.phi, u - fl))
    }

    /// The BSDF `f(wi, wo)`, 1/sr, at each of `wavelengths_nm` into `out` (without the
    /// cosine factor; 0 for grazing directions): bilinear in the exit direction between
    /// patch centres (polar angle, azimuth), linear in incidence and wavelength.
    pub fn eval(&self, wi: Vec3, wo: Vec3, wavelengths_nm: &[f64], out: &mut [f64]) {
        let Some(Query {
            side: s,
            incidence: (k, fk),
            hemisphere: h,
            wi,
            wo,
        }) = self.locate(wi, wo)
        else {
            out.iter_mut().for_each(|o| *o = 0.0);
            return;
        };
        let ((i0, i1, fi), (j0, j1, fj)) = self.centres(wi, wo);
        let (nw, ni, np, phi) = (
            self.wavelengths_nm.len(),
            self.incidence_deg.len(),
            self.patches.len(),
            self.patches.phi,
        );
        let bdf = if h == 0 { &self.brdf } else { &self.btdf };
        let k1 = (k + 1).min(ni - 1);
        // (incidence, patch, weight) of the 8 table rows that mix.
        let mut rows = [(0usize, 0.0f64); 8];
        let mut n = 0;
        for (kk, wk) in [(k, 1.0 - fk), (k1, fk)] {
            for (ii, wi_) in [(i0, 1.0 - fi), (i1, fi)] {
                for (jj, wj) in [(j0, 1.0 - fj), (j1, fj)] {
                    rows[n] = (((s * ni + kk) * np + ii * phi + jj) * nw, wk * wi_ * wj);
                    n += 1;
                }
            }
        }
        for (o, &l) in out.iter_mut().zip(wavelengths_nm) {
            let (w, fw) = Self::bracket(&self.wavelengths_nm, l);
            let w1 = (w + 1).min(nw - 1);
            *o = rows
                .iter()
                .map(|&(r, wt)| wt * (bdf[r + w] * (1.0 - fw) + bdf[r + w1] * fw))
                .sum();
        }
    }

    /// The density of sampled exits `pdf(wi, wo)`, 1/sr (0 for grazing directions).
    pub fn pdf(&self, wi: Vec3, wo: Vec3) -> f64 {
        let Some(Query {
            side: s,
            incidence: (k, fk),
            hemisphere: h,
            wi,
            wo,
        }) = self.locate(wi, wo)
        else {
            return 0.0;
        };
        let idx = patch_of(&self.patches, wi, wo);
        let (ni, np) = (self.incidence_deg.len(), self.patches.len());
        let pdf = if h == 0 {
            &self.pdf_reflect
        } else {
            &self.pdf_transmit
        };
        let k1 = (k + 1).min(ni - 1);
        pdf[(s * ni + k) * np + idx] * (1.0 - fk) + pdf[(s * ni + k1) * np + idx] * fk
    }

    /// [`eval`](Self::eval) for many queries in parallel: `wi`, `wo` `[n][3]`,
    /// wavelengths `k` shared or `[n][k]`; returns `[n][k]`.
    pub fn eval_batch(
        &self,
        wi: &[[f64; 3]],
        wo: &[[f64; 3]],
        wavelengths_nm: &[f64],
        k: usize,
    ) -> Result<Vec<f64>> {
        let n = check_pairs(wi, wo)?;
        let shared = wavelength_layout(wavelengths_nm, n, k)?;
        if let Some(w) = wavelengths_nm.iter().find(|w| !w.is_finite()) {
            return Err(Error::invalid(
                "wavelengths_nm",
                w,
                "finite wavelengths, nm",
            ));
        }
        let mut out = vec![0.0; n * k];
        let v = |a: [f64; 3]| Vec3::new(a[0], a[1], a[2]);
        out.par_chunks_mut(k).enumerate().for_each(|(i, o)| {
            let lam = if shared {
                wavelengths_nm
            } else {
                &wavelengths_nm[i * k..(i + 1) * k]
            };
            self.eval(v(wi[i]), v(wo[i]), lam, o);
        });
        Ok(out)
    }

    /// [`pdf`](Self::pdf) for many queries in parallel.
    pub fn pdf_batch(&self, wi: &[[f64; 3]], wo: &[[f64; 3]]) -> Result<Vec<f64>> {
        check_pairs(wi, wo)?;
        let v = |a: [f64; 3]| Vec3::new(a[0], a[1], a[2]);
        Ok(wi
            .par_iter()
            .zip(wo.par_iter())
            .map(|(&a, &b)| self.pdf(v(a), v(b)))
            .collect())
    }

    /// Solid angle of a patch in polar band `i`, sr (for integrating `pdf`).
    pub fn solid_angle_sr(&self, i: usize) -> f64 {
        solid_angle_sr(&self.patches, i)
    }
}

/// A located table query (see [`BsdfTable::locate`]).
struct Query {
    /// Side of the light: 0 adaxial, 1 abaxial.
    side: usize,
    /// Incidence bracket `(k, f)`.
    incidence: (usize, f64),
    /// Exit hemisphere: 0 reflection, 1 transmission.
    hemisphere: usize,
    /// Unit directions.
    wi: Vec3,
    wo: Vec3,
}
