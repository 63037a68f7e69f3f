//! Where a perturbed ray's direction cosine lands: the lobe's CDF by quadrature.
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

use super::grid::Grid;
use super::quadrature::gauss_legendre;
use std::f64::consts::{FRAC_PI_2, PI};

/// Gauss-Legendre points per panel of the `alpha` integral.
const ALPHA_POINTS: usize = 8;

/// Panels of the `alpha` integral per radian of lobe width `1/sqrt(e+1)`: absolute
/// error below 2e-7 on the CDF (1.5e-7 measured over `e` up to 40).
const PANEL_SCALE: f64 = 1.0;

/// `x^e` (by repeated multiplication for small whole `e`, the common exponents).
#[inline]
fn pow(x: f64, e: f64) -> f64 {
    if e.fract() == 0.0 && (0.0..=32.0).contains(&e) {
        x.powi(e as i32)
    } else {
        x.powf(e)
    }
}

/// `cos(alpha)^(e+1)`: the lobe's probability that the polar angle exceeds `alpha`.
#[inline]
fn tail(e: f64, alpha: f64) -> f64 {
    let c = alpha.cos().max(0.0);
    if alpha >= FRAC_PI_2 {
        0.0
    } else {
        pow(c, e + 1.0)
    }
}

/// The mass a narrow lobe's quadrature and table may leave out: the lobe's polar angle
/// exceeds its [`support`] with this probability.
pub const TAIL: f64 = 1e-17;

/// The polar angle `A` within which the lobe of exponent `e` holds all its mass but
/// [`TAIL`], `cos^(e+1) A = TAIL`, at most `pi/2` (about `8.9 / sqrt(e + 1)` for a
/// narrow lobe).
pub fn support(e: f64) -> f64 {
    (TAIL.ln() / (e + 1.0)).exp().acos().min(FRAC_PI_2)
}

/// `P(mu' <= b)` before rejection, for `b` in `[-1, 1]`, the lobe of exponent `e` about
/// a direction with `cos theta_w = cw`, `sin theta_w = sw`, its polar angle integrated
/// up to `alpha_max` (`pi/2`, or the lobe's [`support`], beyond which it holds less
/// than [`TAIL`]: the panels, one per lobe width, then cover where a narrow lobe's
/// mass is, at most `2 A sqrt(e + 1)`, about 18, whatever the exponent).
pub(super) fn cdf(e: f64, theta_w: f64, cw: f64, sw: f64, b: f64, alpha_max: f64) -> f64 {
    if b >= 1.0 {
        return 1.0;
    }
    let theta_b = b.clamp(-1.0, 1.0).acos();
    let a1 = (theta_b - theta_w).abs();
    let a2 = theta_b + theta_w;
    let top = a2.min(FRAC_PI_2).min(alpha_max);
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
                let density = (e + 1.0) * pow(ca, e) * sa;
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
    let top = support(e);
    let c0 = cdf(e, theta_w, cw, sw, 0.0, top);
    let norm = 1.0 - c0;
    let n = grid.n();
    out[0] = 0.0;
    out[n] = 1.0;
    for (i, o) in out.iter_mut().enumerate().take(n).skip(1) {
        *o = ((cdf(e, theta_w, cw, sw, grid.bound(i), top) - c0) / norm).clamp(0.0, 1.0);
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
    fn cdf_matches_a_brute_force_integral() {
        for e in [0.0, 1.0, 5.0, 10.0] {
            for mu_w in [1.0, 0.95, 0.7, 0.3, 0.05, 0.0] {
                let tw = f64::acos(mu_w);
                let sw = (1.0 - mu_w * mu_w).sqrt();
                for b in [0.0, 0.1, 0.4, 0.69, 0.71, 0.9, 0.99] {
                    let a = cdf(e, tw, mu_w, sw, b, FRAC_PI_2);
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
