//! The lobe kernel: where a perturbed ray's direction cosine lands.
//!
//! A lobe of exponent `e` (spec 1.1 step 3, `lobe.rs`) about an ideal direction `w`
//! at polar angle `theta_w` (`mu_w = cos theta_w`, measured from the axis of the
//! hemisphere the ray must travel in) draws `cos alpha` with density `(e+1) c^e` on
//! `[0, 1]` and an azimuth `beta` uniform about `w`, so the outgoing cosine is
//!
//! ```text
//! mu' = cos(alpha) mu_w + sin(alpha) sin(theta_w) cos(beta)
//! ```
//!
//! At fixed `alpha`, `mu'` ranges over `[cos(alpha + theta_w), cos(alpha - theta_w)]`
//! with an arcsine density, and `P(mu' <= b | alpha) = 1 - acos(x) / pi` with
//! `x = (b - cos(alpha) mu_w) / (sin(alpha) sin(theta_w))` clamped to `[-1, 1]`. That
//! conditional CDF is 0 or 1 outside `alpha in [|theta_b - theta_w|, theta_b +
//! theta_w]` (`theta_b = acos b`), where the `alpha`-mass is `cos^(e+1)` in closed
//! form; inside, it has square-root ends, removed by the substitution `alpha = a +
//! (b - a)(1 - cos(pi t))/2` before Gauss-Legendre in `t`. The walk redraws a
//! direction that falls in the wrong hemisphere, so the kernel is the CDF conditioned
//! on `mu' > 0`: `(C(b) - C(0)) / (1 - C(0))`.

use super::dense::Mat;
use super::quadrature::gauss_legendre;
use super::transfer::Grid;
use rayon::prelude::*;
use std::collections::HashMap;
use std::f64::consts::{FRAC_PI_2, PI};
use std::sync::{Arc, Mutex, OnceLock};

/// Gauss-Legendre points per panel of the `alpha` integral.
const ALPHA_POINTS: usize = 8;

/// Panels of the `alpha` integral per radian of lobe width `1/sqrt(e+1)`: absolute
/// error below 2e-7 on the CDF (1.5e-7 measured over `e` up to 40).
const PANEL_SCALE: f64 = 1.0;

/// `cos(alpha)^(e+1)`: the lobe's probability that the polar angle exceeds `alpha`.
#[inline]
fn tail(e: f64, alpha: f64) -> f64 {
    let c = alpha.cos().max(0.0);
    if alpha >= FRAC_PI_2 {
        0.0
    } else {
        c.powf(e + 1.0)
    }
}

/// `P(mu' <= b)` before rejection, for `b` in `[0, 1]`, the lobe of exponent `e` about
/// a direction with `cos theta_w = cw`, `sin theta_w = sw`.
fn cdf(e: f64, theta_w: f64, cw: f64, sw: f64, b: f64) -> f64 {
    if b >= 1.0 {
        return 1.0;
    }
    let theta_b = b.clamp(-1.0, 1.0).acos();
    let a1 = (theta_b - theta_w).abs();
    let a2 = theta_b + theta_w;
    let top = a2.min(FRAC_PI_2);
    let mut c = 0.0;
    if theta_b < theta_w {
        // Small alpha: every outcome lies below b.
        c += 1.0 - tail(e, a1);
    }
    if a2 < FRAC_PI_2 {
        // Large alpha: every outcome lies below b.
        c += tail(e, a2);
    }
    if top > a1 && sw > 0.0 {
        let width = top - a1;
        let panels = ((width * (e + 1.0).sqrt() / PANEL_SCALE).ceil() as usize).clamp(1, 64);
        let (x, w) = gauss_legendre(ALPHA_POINTS);
        let mut s = 0.0;
        for p in 0..panels {
            let t0 = p as f64 / panels as f64;
            let dt = 1.0 / panels as f64;
            for (xi, wi) in x.iter().zip(w) {
                let t = t0 + dt * xi;
                let (st, ct) = (PI * t).sin_cos();
                let alpha = a1 + width * 0.5 * (1.0 - ct);
                let dalpha = width * 0.5 * PI * st * dt;
                let (sa, ca) = alpha.sin_cos();
                let ca = ca.max(0.0);
                let g = if sa <= 0.0 {
                    if ca * cw <= b {
                        1.0
                    } else {
                        0.0
                    }
                } else {
                    let arg = ((b - ca * cw) / (sa * sw)).clamp(-1.0, 1.0);
                    1.0 - arg.acos() / PI
                };
                let density = (e + 1.0) * ca.powf(e) * sa;
                s += wi * g * density * dalpha;
            }
        }
        c += s;
    }
    c
}

/// The probabilities that a ray perturbed by the lobe of exponent `e` about an ideal
/// direction of cosine `mu_w` (in the hemisphere it must travel in) ends in each cell
/// of the uniform `grid`, after the rejection of spec 1.1 step 3, by quadrature. They
/// sum to 1.
pub fn cell_masses_exact(e: f64, mu_w: f64, grid: &Grid, out: &mut [f64]) {
    let mut c = vec![0.0; grid.n() + 1];
    normalised_cdf(e, mu_w, grid, &mut c);
    differences(&c, out);
}

/// The normalised CDF `(C(b) - C(0)) / (1 - C(0))` at every boundary of `grid`.
fn normalised_cdf(e: f64, mu_w: f64, grid: &Grid, out: &mut [f64]) {
    let cw = mu_w.clamp(0.0, 1.0);
    let sw = (1.0 - cw * cw).max(0.0).sqrt();
    let theta_w = cw.acos();
    let c0 = cdf(e, theta_w, cw, sw, 0.0);
    let norm = 1.0 - c0;
    let n = grid.n();
    out[0] = 0.0;
    out[n] = 1.0;
    for (i, o) in out.iter_mut().enumerate().take(n).skip(1) {
        *o = ((cdf(e, theta_w, cw, sw, grid.bound(i)) - c0) / norm).clamp(0.0, 1.0);
    }
}

/// Cell masses from a CDF at the boundaries, kept monotone (they sum to 1).
fn differences(c: &[f64], out: &mut [f64]) {
    let mut prev = 0.0;
    for (o, &cur) in out.iter_mut().zip(&c[1..]) {
        *o = (cur - prev).max(0.0);
        prev = prev.max(cur);
    }
}

/// Table rows per uniform cell: the normalised CDF is tabulated at the ideal polar
/// angles `theta_w = (pi/2) a / M` with `M = TABLE_DENSITY N`.
const TABLE_DENSITY: usize = 4;

/// A lobe's normalised CDF at every boundary of the uniform grid, tabulated over the
/// ideal direction's polar angle `theta_w` (in which the kernel of a narrow lobe near
/// the normal varies slowly, unlike in `mu_w`), interpolated by cubic Lagrange
/// polynomials in `theta_w`: the lobe
/// kernel for any ideal direction at the cost of `N` interpolations. Cached per
/// exponent and grid (it depends on neither wavelength nor refractive indices).
#[derive(Debug)]
pub struct PointKernel {
    rows: usize,
    cols: usize,
    table: Vec<f64>,
}

impl PointKernel {
    /// The table for exponent `e` on the uniform `grid`.
    pub fn get(e: f64, grid: &Grid) -> Arc<PointKernel> {
        type Cache = Mutex<HashMap<(u64, u64), Arc<PointKernel>>>;
        static CACHE: OnceLock<Cache> = OnceLock::new();
        let key = (e.to_bits(), grid.key());
        let cache = CACHE.get_or_init(Default::default);
        if let Some(k) = cache.lock().expect("kernel cache").get(&key) {
            return k.clone();
        }
        let m = TABLE_DENSITY * grid.n();
        let cols = grid.n() + 1;
        let rows: Vec<Vec<f64>> = (0..=m)
            .into_par_iter()
            .map(|a| {
                let mut c = vec![0.0; cols];
                let theta = FRAC_PI_2 * a as f64 / m as f64;
                normalised_cdf(e, if a == m { 0.0 } else { theta.cos() }, grid, &mut c);
                c
            })
            .collect();
        let k = Arc::new(PointKernel {
            rows: m + 1,
            cols,
            table: rows.concat(),
        });
        cache.lock().expect("kernel cache").insert(key, k.clone());
        k
    }

    /// The cell masses for ideal cosine `mu_w` (summing to 1).
    pub fn masses(&self, mu_w: f64, out: &mut [f64]) {
        let m = (self.rows - 1) as f64;
        let x = mu_w.clamp(0.0, 1.0).acos() / FRAC_PI_2 * m;
        // Four nodes around x, shifted inside the table at its ends.
        let i0 = (x.floor() as isize - 1).clamp(0, self.rows as isize - 4) as usize;
        let t = x - i0 as f64;
        // Lagrange weights for nodes at t = 0, 1, 2, 3.
        let w = [
            -(t - 1.0) * (t - 2.0) * (t - 3.0) / 6.0,
            t * (t - 2.0) * (t - 3.0) / 2.0,
            -t * (t - 1.0) * (t - 3.0) / 2.0,
            t * (t - 1.0) * (t - 2.0) / 6.0,
        ];
        let row = |i: usize| &self.table[(i0 + i) * self.cols..(i0 + i + 1) * self.cols];
        let (r0, r1, r2, r3) = (row(0), row(1), row(2), row(3));
        let mut prev = 0.0;
        for (j, o) in out.iter_mut().enumerate() {
            let c = if j + 2 == self.cols {
                1.0
            } else {
                (w[0] * r0[j + 1] + w[1] * r1[j + 1] + w[2] * r2[j + 1] + w[3] * r3[j + 1])
                    .clamp(0.0, 1.0)
            };
            *o = (c - prev).max(0.0);
            prev = prev.max(c);
        }
    }
}

/// The cell masses of the lobe of exponent `e` about ideal cosine `mu_w` on the
/// uniform `grid` (from the cached [`PointKernel`]).
pub fn cell_masses(e: f64, mu_w: f64, grid: &Grid, out: &mut [f64]) {
    PointKernel::get(e, grid).masses(mu_w, out);
}

/// Gauss-Legendre points per source cell of a cell-averaged kernel.
const SOURCE_POINTS: usize = 6;

/// The lobe kernel of exponent `e` on the uniform `grid` for a density uniform over
/// each source cell: entry `(i, j)` is the probability that a ray whose ideal direction
/// cosine is uniform over cell `j` ends in cell `i`. Columns sum to 1. Cached per
/// exponent and grid (the kernels do not depend on wavelength or refractive indices).
pub fn cell_kernel(e: f64, grid: &Grid) -> Arc<Mat> {
    type Cache = Mutex<HashMap<(u64, u64), Arc<Mat>>>;
    static CACHE: OnceLock<Cache> = OnceLock::new();
    let key = (e.to_bits(), grid.key());
    let cache = CACHE.get_or_init(Default::default);
    if let Some(k) = cache.lock().expect("kernel cache").get(&key) {
        return k.clone();
    }
    let n = grid.n();
    let point = PointKernel::get(e, grid);
    let (x, w) = gauss_legendre(SOURCE_POINTS);
    let mut k = Mat::zeros(n);
    let mut m = vec![0.0; n];
    for j in 0..n {
        let (lo, h) = (grid.bound(j), grid.width(j));
        for (xi, wi) in x.iter().zip(w) {
            point.masses(lo + h * xi, &mut m);
            for (i, v) in m.iter().enumerate() {
                k[(i, j)] += wi * v;
            }
        }
    }
    let k = Arc::new(k);
    cache.lock().expect("kernel cache").insert(key, k.clone());
    k
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lobe::Lobe;
    use crate::rng::{stream, uniform};
    use crate::vec3::Vec3;

    /// The CDF by brute force: a fine composite midpoint rule in alpha.
    fn cdf_reference(e: f64, mu_w: f64, b: f64) -> f64 {
        let sw = (1.0 - mu_w * mu_w).sqrt();
        let n = 400_000;
        let mut s = 0.0;
        for i in 0..n {
            let c = (i as f64 + 0.5) / n as f64; // cos alpha, uniform in c
            let sa = (1.0 - c * c).sqrt();
            let g = if sa * sw == 0.0 {
                f64::from(c * mu_w <= b)
            } else {
                1.0 - ((b - c * mu_w) / (sa * sw)).clamp(-1.0, 1.0).acos() / PI
            };
            s += g * (e + 1.0) * c.powf(e) / n as f64;
        }
        s
    }

    #[test]
    fn tabulated_kernel_matches_the_quadrature() {
        for n in [16, 32] {
            let grid = Grid::uniform(n);
            let mut worst: f64 = 0.0;
            for e in [1.0, 5.0, 10.0] {
                let table = PointKernel::get(e, &grid);
                let (mut a, mut b) = (vec![0.0; n], vec![0.0; n]);
                for i in 0..=997 {
                    let mu_w = i as f64 / 997.0;
                    table.masses(mu_w, &mut a);
                    cell_masses_exact(e, mu_w, &grid, &mut b);
                    assert!((a.iter().sum::<f64>() - 1.0).abs() < 1e-13);
                    for (x, y) in a.iter().zip(&b) {
                        worst = worst.max((x - y).abs());
                    }
                }
            }
            println!("n={n}: worst {worst:e}");
            assert!(worst < 1e-5, "n={n}: worst {worst:e}");
        }
    }

    #[test]
    fn cdf_matches_a_brute_force_integral() {
        for e in [0.0, 1.0, 5.0, 10.0] {
            for mu_w in [1.0, 0.95, 0.7, 0.3, 0.05, 0.0] {
                let tw = f64::acos(mu_w);
                let sw = (1.0 - mu_w * mu_w).sqrt();
                for b in [0.0, 0.1, 0.4, 0.69, 0.71, 0.9, 0.99] {
                    let a = cdf(e, tw, mu_w, sw, b);
                    let r = cdf_reference(e, mu_w, b);
                    assert!((a - r).abs() < 2e-6, "e={e} mu_w={mu_w} b={b}: {a} vs {r}");
                }
            }
        }
    }

    #[test]
    fn cell_masses_match_sampled_lobe_directions() {
        // Sample the lobe with the walk's own sampler and rejection.
        let grid = Grid::uniform(10);
        let mut rng = stream(21, &[]);
        for (e, mu_w) in [(1.0f64, 0.8f64), (5.0, 0.3), (0.0, 0.5), (10.0, 0.05)] {
            let lobe = Lobe::new(e);
            let w = Vec3::new((1.0 - mu_w * mu_w).sqrt(), 0.0, mu_w);
            let n = 400_000;
            let mut counts = [0u64; 10];
            for _ in 0..n {
                let d = loop {
                    let d = lobe.sample(w, uniform(&mut rng), uniform(&mut rng));
                    if d.z > 0.0 {
                        break d;
                    }
                };
                counts[((d.z * 10.0) as usize).min(9)] += 1;
            }
            let mut m = vec![0.0; 10];
            cell_masses_exact(e, mu_w, &grid, &mut m);
            assert!((m.iter().sum::<f64>() - 1.0).abs() < 1e-14);
            for (c, p) in counts.iter().zip(&m) {
                let f = *c as f64 / n as f64;
                let se = (p * (1.0 - p) / n as f64).sqrt().max(1e-7);
                assert!((f - p).abs() < 4.5 * se, "e={e} mu_w={mu_w}: {f} vs {p}");
            }
        }
    }
}
