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
//!
//! That quadrature runs once per exponent, on a table over both polar angles
//! ([`LobeTable`]); the masses on any grid, for any ideal direction, are interpolated
//! from it, and the kernel of a whole grid (the mass moved from each cell to each
//! cell, [`layer_kernel`]) comes from its low-rank form as one small product, so that
//! every layer's grid, whatever its cuts, has its own kernel at the cost of a few
//! microseconds.

use super::dense::Mat;
use super::quadrature::gauss_legendre;
use super::transfer::{Grid, Var};
use rayon::prelude::*;
use std::collections::HashMap;
use std::f64::consts::{FRAC_PI_2, PI};
use std::sync::{Arc, Mutex, OnceLock};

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

/// Cubic Lagrange weights at `x` (in table steps) on a table of `len` nodes: the first
/// of the four nodes used and their weights (the stencil shifted inside at the ends).
#[inline]
fn lagrange4(x: f64, len: usize) -> (usize, [f64; 4]) {
    let i0 = (x.floor() as isize - 1).clamp(0, len as isize - 4) as usize;
    let t = x - i0 as f64;
    (
        i0,
        [
            -(t - 1.0) * (t - 2.0) * (t - 3.0) / 6.0,
            t * (t - 2.0) * (t - 3.0) / 2.0,
            -t * (t - 1.0) * (t - 3.0) / 2.0,
            t * (t - 1.0) * (t - 2.0) / 6.0,
        ],
    )
}

/// A lobe's normalised CDF `P(mu' <= cos theta_b | theta_w)` tabulated over both polar
/// angles, the ideal direction's `theta_w` (rows) and the boundary's `theta_b`
/// (columns), each on `[0, pi/2]` in `m` equal steps, and interpolated by cubic
/// Lagrange polynomials in both: the lobe's cell masses on any grid, for any ideal
/// direction. In the angles the CDF is smooth (a lobe of exponent `e` is about
/// `1/sqrt(e+1)` wide in angle everywhere, while in `mu` it narrows toward the
/// normal), so `m` grows with `sqrt(e + 1)` ([`LobeTable::steps`]); it is not smooth
/// across `theta_b + theta_w = pi/2` for `e < 1`, where a lobe reaches its own
/// horizon with a non-zero density (`e = 0`: interpolated masses within 2e-4). Cached
/// per exponent: it depends on nothing else.
///
/// For kernels on whole grids the table is also kept as a low-rank sum
/// `C = (1 - theta_b / (pi/2)) + sum_k u_k(theta_w) v_k(theta_b)` (cross approximation
/// with complete pivoting of the rest, which vanishes at both ends of `theta_b`; its
/// largest entry left is below `CROSS_TOLERANCE` = 2e-7, at most `CROSS_MAX_RANK` =
/// 64 terms): interpolating the factors is interpolating the table, and a kernel on `n`
/// cells becomes one `n x rank x n` product ([`layer_kernel`]).
#[derive(Debug)]
pub struct LobeTable {
    m: usize,
    /// `(m + 1) x (m + 1)`, row-major; column 0 (`theta_b = 0`, `b = 1`) is 1, column
    /// `m` (`b = 0`) is 0.
    table: Vec<f64>,
    /// Terms of the low-rank sum, padded with zero terms to a multiple of 4.
    rank: usize,
    /// `u_k` at the rows, `(m + 1) x rank`.
    u: Vec<f64>,
    /// `int_0^mu u_k(acos x) dx` at the rows' `mu = cos theta_w`, `(m + 1) x rank`.
    u_integral: Vec<f64>,
    /// `v_k` at the columns, `(m + 1) x rank`.
    v: Vec<f64>,
}

/// Largest table entry the low-rank sum may miss (the table's own quadrature is
/// accurate to about 2e-7; the kernels it gives move by 2e-7 at most from those of a
/// sum to 1e-7).
const CROSS_TOLERANCE: f64 = 2e-7;
/// Most terms of the low-rank sum.
const CROSS_MAX_RANK: usize = 64;

/// The cross approximation with complete pivoting of the `size x size` matrix `a`
/// (destroyed): `(rank, u, v)` with `a ~ u v^T`, `u` and `v` row-major `size x rank`,
/// `rank` a multiple of 4 (zero terms added), stopped when the largest entry left is
/// below `tolerance` or at `max_rank` terms.
fn cross_approximation(
    mut a: Vec<f64>,
    size: usize,
    tolerance: f64,
    max_rank: usize,
) -> (usize, Vec<f64>, Vec<f64>) {
    let mut us: Vec<Vec<f64>> = Vec::new();
    let mut vs: Vec<Vec<f64>> = Vec::new();
    while us.len() < max_rank {
        let (p, big) = a.iter().enumerate().fold((0, 0.0f64), |(bi, bv), (i, &x)| {
            if x.abs() > bv {
                (i, x.abs())
            } else {
                (bi, bv)
            }
        });
        if big < tolerance {
            break;
        }
        let (pr, pc) = (p / size, p % size);
        let pivot = a[p];
        let u: Vec<f64> = (0..size).map(|r| a[r * size + pc] / pivot).collect();
        let v: Vec<f64> = a[pr * size..(pr + 1) * size].to_vec();
        for (r, ur) in u.iter().enumerate() {
            if *ur != 0.0 {
                a[r * size..(r + 1) * size]
                    .iter_mut()
                    .zip(&v)
                    .for_each(|(x, y)| *x -= ur * y);
            }
        }
        us.push(u);
        vs.push(v);
    }
    while us.len() & 3 != 0 {
        us.push(vec![0.0; size]);
        vs.push(vec![0.0; size]);
    }
    let rank = us.len();
    let interleave = |f: &[Vec<f64>]| -> Vec<f64> {
        (0..size)
            .flat_map(|i| f.iter().map(move |c| c[i]))
            .collect()
    };
    (rank, interleave(&us), interleave(&vs))
}

/// `out += s x`, four at a time (the lengths are multiples of 4).
#[inline(always)]
fn axpy(out: &mut [f64], s: f64, x: &[f64]) {
    for (o, x) in out.chunks_exact_mut(4).zip(x.chunks_exact(4)) {
        o[0] += s * x[0];
        o[1] += s * x[1];
        o[2] += s * x[2];
        o[3] += s * x[3];
    }
}

/// Interpolation weights of a set of cosines in a [`LobeTable`]'s angle.
#[derive(Debug, Clone)]
pub struct AngleWeights {
    first: Vec<usize>,
    w: Vec<[f64; 4]>,
}

impl LobeTable {
    /// Table steps for exponent `e`.
    pub fn steps(e: f64) -> usize {
        ((TABLE_STEPS_PER_WIDTH * (e + 1.0).sqrt()).ceil() as usize)
            .clamp(TABLE_MIN_STEPS, TABLE_MAX_STEPS)
    }

    /// The table of exponent `e` (cached for the process).
    pub fn get(e: f64) -> Arc<LobeTable> {
        type Cache = Mutex<HashMap<u64, Arc<LobeTable>>>;
        static CACHE: OnceLock<Cache> = OnceLock::new();
        let key = e.to_bits();
        let cache = CACHE.get_or_init(Default::default);
        if let Some(k) = cache.lock().expect("lobe table cache").get(&key) {
            return k.clone();
        }
        let k = Arc::new(LobeTable::new(e));
        cache
            .lock()
            .expect("lobe table cache")
            .entry(key)
            .or_insert(k)
            .clone()
    }

    fn new(e: f64) -> LobeTable {
        let m = LobeTable::steps(e);
        let size = m + 1;
        let rows: Vec<Vec<f64>> = (0..=m)
            .into_par_iter()
            .map(|r| {
                let theta_w = FRAC_PI_2 * r as f64 / m as f64;
                let (sw, cw) = if r == m {
                    (1.0, 0.0)
                } else {
                    theta_w.sin_cos()
                };
                let c0 = cdf(e, theta_w, cw, sw, 0.0);
                let norm = 1.0 - c0;
                (0..=m)
                    .map(|c| match c {
                        0 => 1.0,
                        _ if c == m => 0.0,
                        _ => {
                            let b = (FRAC_PI_2 * c as f64 / m as f64).cos();
                            ((cdf(e, theta_w, cw, sw, b) - c0) / norm).clamp(0.0, 1.0)
                        }
                    })
                    .collect()
            })
            .collect();
        let table = rows.concat();
        let rest: Vec<f64> = table
            .iter()
            .enumerate()
            .map(|(i, &c)| c - (1.0 - (i % size) as f64 / m as f64))
            .collect();
        let (rank, u, v) = cross_approximation(rest, size, CROSS_TOLERANCE, CROSS_MAX_RANK);
        // int_0^cos(theta_r) u_k = int_theta_r^(pi/2) u_k(theta) sin(theta) dtheta, by
        // Gauss-Legendre on each step of the interpolated u_k, from the horizon up.
        let mut u_integral = vec![0.0; size * rank];
        let (x, w) = gauss_legendre(4);
        let step = FRAC_PI_2 / m as f64;
        let mut acc = vec![0.0; rank];
        for r in (0..m).rev() {
            for (xi, wi) in x.iter().zip(w) {
                let t = r as f64 + xi;
                let (i0, wt) = lagrange4(t, size);
                let s = wi * step * (t * step).sin();
                for (q, wq) in wt.iter().enumerate() {
                    axpy(&mut acc, s * wq, &u[(i0 + q) * rank..(i0 + q + 1) * rank]);
                }
            }
            u_integral[r * rank..(r + 1) * rank].copy_from_slice(&acc);
        }
        LobeTable {
            m,
            table,
            rank,
            u,
            u_integral,
            v,
        }
    }

    /// The interpolation weights of `acos(mu)`.
    #[inline]
    fn weight(&self, mu: f64) -> (usize, [f64; 4]) {
        lagrange4(
            mu.clamp(0.0, 1.0).acos() * (self.m as f64 / FRAC_PI_2),
            self.m + 1,
        )
    }

    /// The interpolation weights of the angles `acos(mu)` of `mus`.
    pub fn weights(&self, mus: impl IntoIterator<Item = f64>) -> AngleWeights {
        let (first, w) = mus.into_iter().map(|mu| self.weight(mu)).unzip();
        AngleWeights { first, w }
    }

    /// The `rank` values of the factor `f` (`(m + 1) x rank`) interpolated at the
    /// weights `(i0, w)`, added to `out` times `s`.
    #[inline(always)]
    fn add_factor(&self, f: &[f64], (i0, w): (usize, [f64; 4]), s: f64, out: &mut [f64]) {
        let r = self.rank;
        for (q, wq) in w.iter().enumerate() {
            axpy(out, s * wq, &f[(i0 + q) * r..(i0 + q + 1) * r]);
        }
    }

    /// The cell masses on `grid` (boundary weights `b`, from [`boundary_weights`]) of
    /// the lobe about ideal cosine `mu_w`; they sum to 1.
    pub fn masses(&self, mu_w: f64, b: &AngleWeights, out: &mut [f64]) {
        let stride = self.m + 1;
        let (r0, wr) = self.weight(mu_w);
        let rows = &self.table[r0 * stride..(r0 + 4) * stride];
        let n = b.first.len() - 1;
        let mut prev = 0.0;
        for (i, o) in out.iter_mut().enumerate().take(n) {
            let c = if i + 1 == n {
                1.0
            } else {
                let (c0, wc) = (b.first[i + 1], b.w[i + 1]);
                let mut s = 0.0;
                for (k, wk) in wr.iter().enumerate() {
                    let x = &rows[k * stride + c0..k * stride + c0 + 4];
                    s += wk * (wc[0] * x[0] + wc[1] * x[1] + wc[2] * x[2] + wc[3] * x[3]);
                }
                s.clamp(0.0, 1.0)
            };
            *o = (c - prev).max(0.0);
            prev = prev.max(c);
        }
    }
}

/// Gauss-Legendre points per source cell of a kernel whose cells are not uniform in
/// `mu` (6 where the lobe reaches its horizon steeply, `e < 2`).
fn kernel_points(e: f64) -> usize {
    if e < 2.0 {
        6
    } else {
        4
    }
}

/// Cells narrower than this in `mu` are averaged by quadrature even when uniform in
/// `mu` (the difference of the integral loses digits).
const NARROW_CELL: f64 = 1e-3;

/// Table steps per unit of lobe width `1/sqrt(e+1)` radians.
const TABLE_STEPS_PER_WIDTH: f64 = 48.0;
/// Fewest table steps.
const TABLE_MIN_STEPS: usize = 96;
/// Most table steps.
const TABLE_MAX_STEPS: usize = 1024;

/// The boundary weights of `grid` in `table`.
pub fn boundary_weights(table: &LobeTable, grid: &Grid) -> AngleWeights {
    table.weights(grid.bounds().iter().copied())
}

/// The lobe kernel of exponent `e` on `grid`: entry `(i, j)` is the probability that a
/// ray whose ideal direction cosine is distributed over cell `j` by the cell's density
/// model ends in cell `i`, from the low-rank sum of the [`LobeTable`]:
/// `K = dL 1^T + dV U^T` with `dL_i, dV_ik` the changes of the linear part and of `v_k`
/// across cell `i` and `U_jk` the average of `u_k` over cell `j` (from the integral of
/// `u_k` for a cell uniform in `mu`, else by Gauss-Legendre in the cell's variable).
/// Columns sum to 1.
pub fn layer_kernel(e: f64, grid: &Grid) -> Mat {
    let table = LobeTable::get(e);
    #[cfg(target_arch = "x86_64")]
    {
        if std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma") {
            // SAFETY: the CPU supports the features the function is compiled for.
            return unsafe { layer_kernel_avx2(&table, e, grid) };
        }
    }
    layer_kernel_with(&table, e, grid)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn layer_kernel_avx2(table: &LobeTable, e: f64, grid: &Grid) -> Mat {
    layer_kernel_with(table, e, grid)
}

/// [`layer_kernel`] with the table at hand (compiled twice, as `dense.rs` does).
#[inline(always)]
fn layer_kernel_with(table: &LobeTable, e: f64, grid: &Grid) -> Mat {
    let r = table.rank;
    let n = grid.n();
    let bw: Vec<(usize, [f64; 4])> = grid.bounds().iter().map(|&b| table.weight(b)).collect();
    // V at every boundary, then its changes across each cell.
    let mut vb = vec![0.0; (n + 1) * r];
    for (out, &wb) in vb.chunks_exact_mut(r.max(4)).zip(&bw) {
        table.add_factor(&table.v, wb, 1.0, out);
    }
    let mut dv = Mat::new(n, r);
    for i in 0..n {
        let (lo, hi) = (&vb[i * r..(i + 1) * r], &vb[(i + 1) * r..(i + 2) * r]);
        dv.row_mut(i)
            .iter_mut()
            .zip(lo.iter().zip(hi))
            .for_each(|(d, (a, b))| *d = b - a);
    }
    // U averaged over each source cell.
    let (x, w) = gauss_legendre(kernel_points(e));
    let mut ut = Mat::new(r, n);
    let mut uj = vec![0.0; r];
    for j in 0..n {
        let v = grid.var(j);
        uj.iter_mut().for_each(|o| *o = 0.0);
        if v == Var::Mu && grid.width(j) > NARROW_CELL {
            let s = 1.0 / grid.width(j);
            table.add_factor(&table.u_integral, bw[j], -s, &mut uj);
            table.add_factor(&table.u_integral, bw[j + 1], s, &mut uj);
        } else {
            let (a, b) = (v.v(grid.bound(j)), v.v(grid.bound(j + 1)));
            for (xi, wi) in x.iter().zip(w) {
                let mu = v.mu(a + (b - a) * xi);
                table.add_factor(&table.u, table.weight(mu), *wi, &mut uj);
            }
        }
        for (k, val) in uj.iter().enumerate() {
            ut[(k, j)] = *val;
        }
    }
    let mut k = if r > 0 { dv.mul(&ut) } else { Mat::new(n, n) };
    // The linear part, then entries kept non-negative with columns summing to 1.
    let theta = |b: f64| b.clamp(0.0, 1.0).acos() / FRAC_PI_2;
    let mut sums = vec![0.0; n];
    for i in 0..n {
        let dl = theta(grid.bound(i)) - theta(grid.bound(i + 1));
        let row = k.row_mut(i);
        row.iter_mut().for_each(|v| *v = (*v + dl).max(0.0));
        sums.iter_mut().zip(row.iter()).for_each(|(s, v)| *s += v);
    }
    let inv: Vec<f64> = sums
        .iter()
        .map(|s| if *s > 0.0 { 1.0 / s } else { 0.0 })
        .collect();
    k.scale_columns(&inv);
    k
}

/// Lobe kernels by exponent and grid, each computed once: shared by the geometries of
/// one measurement (grids recur across wavelengths whose indices differ elsewhere).
#[derive(Debug, Default)]
pub struct Kernels {
    cache: Mutex<HashMap<KernelKey, Arc<Mat>>>,
}

/// A kernel's exponent (bits) and grid ([`Grid::key`]).
type KernelKey = (u64, Vec<u64>);

impl Kernels {
    /// The kernel of exponent `e` on `grid` ([`layer_kernel`]).
    pub fn get(&self, e: f64, grid: &Grid) -> Arc<Mat> {
        let key = (e.to_bits(), grid.key());
        if let Some(k) = self.cache.lock().expect("kernel cache").get(&key) {
            return k.clone();
        }
        let k = Arc::new(layer_kernel(e, grid));
        self.cache
            .lock()
            .expect("kernel cache")
            .entry(key)
            .or_insert(k)
            .clone()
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

    /// The kernel on `grid` with the CDF by quadrature at every point (8 per cell).
    fn kernel_reference(e: f64, grid: &Grid) -> Mat {
        let n = grid.n();
        let (x, w) = gauss_legendre(8);
        let mut k = Mat::zeros(n);
        let mut m = vec![0.0; n];
        for j in 0..n {
            let v = grid.var(j);
            let (a, b) = (v.v(grid.bound(j)), v.v(grid.bound(j + 1)));
            for (xi, wi) in x.iter().zip(w) {
                cell_masses_exact(e, v.mu(a + (b - a) * xi), grid, &mut m);
                for (i, val) in m.iter().enumerate() {
                    k[(i, j)] += wi * val;
                }
            }
        }
        k
    }

    #[test]
    fn lobe_table_matches_the_quadrature_on_any_grid() {
        // Uniform, split at cuts with source-cosine cells, and nested (bisected).
        let grids = [
            Grid::uniform(16),
            Grid::layer(20, &[(0.6, 0.8), (0.3, 0.95)], &[0.1, 0.5, 0.77]),
            Grid::layer(13, &[(0.7191, 0.695)], &[0.2223, 0.7014]).bisected(),
        ];
        for e in [0.0, 1.0, 5.0, 10.0, 40.0] {
            // A lobe reaching its horizon with a non-zero density (e = 0) has a kink
            // in the table (see `LobeTable`).
            let bound = if e < 1.0 { 3e-4 } else { 1e-5 };
            let table = LobeTable::get(e);
            let mut worst: f64 = 0.0;
            for grid in &grids {
                let bw = boundary_weights(&table, grid);
                let (mut a, mut b) = (vec![0.0; grid.n()], vec![0.0; grid.n()]);
                for i in 0..=499 {
                    let mu_w = (i as f64 / 499.0).powf(0.7);
                    table.masses(mu_w, &bw, &mut a);
                    cell_masses_exact(e, mu_w, grid, &mut b);
                    assert!((a.iter().sum::<f64>() - 1.0).abs() < 1e-13);
                    for (x, y) in a.iter().zip(&b) {
                        worst = worst.max((x - y).abs());
                    }
                }
                // The kernel from the low-rank sum against the kernel of exact CDFs;
                // its columns are probabilities.
                let k = layer_kernel(e, grid);
                let x = kernel_reference(e, grid);
                for j in 0..grid.n() {
                    let mut col = 0.0;
                    for i in 0..grid.n() {
                        assert!(k[(i, j)] >= 0.0);
                        col += k[(i, j)];
                        worst = worst.max((k[(i, j)] - x[(i, j)]).abs());
                    }
                    assert!((col - 1.0).abs() < 1e-13, "e={e} column {j}: {col}");
                }
            }
            println!(
                "e={e}: {} steps, rank {}, worst {worst:e}",
                table.m, table.rank
            );
            assert!(worst < bound, "e={e}: worst {worst:e}");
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
