//! A lobe's normalised CDF tabulated once per exponent over both polar angles
//! ([`LobeTable`]), so that the masses on any grid, for any ideal direction, and the
//! kernel of any grid ([`super::kernel`]) come from interpolation instead of
//! quadrature.

use super::grid::Grid;
use super::lobe_cdf::cdf;
use super::quadrature::{gauss_legendre, lagrange4};
use rayon::prelude::*;
use std::collections::HashMap;
use std::f64::consts::FRAC_PI_2;
use std::sync::{Arc, Mutex, OnceLock};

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
/// cells becomes one `n x rank x n` product ([`super::kernel::layer_kernel`]).
#[derive(Debug)]
pub struct LobeTable {
    pub(super) m: usize,
    /// `(m + 1) x (m + 1)`, row-major; column 0 (`theta_b = 0`, `b = 1`) is 1, column
    /// `m` (`b = 0`) is 0.
    table: Vec<f64>,
    /// Terms of the low-rank sum, padded with zero terms to a multiple of 4.
    pub(super) rank: usize,
    /// `u_k` at the rows, `(m + 1) x rank`.
    pub(super) u: Vec<f64>,
    /// `int_0^mu u_k(acos x) dx` at the rows' `mu = cos theta_w`, `(m + 1) x rank`.
    pub(super) u_integral: Vec<f64>,
    /// `v_k` at the columns, `(m + 1) x rank`.
    pub(super) v: Vec<f64>,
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
        LobeTable::get_or_stop(e, &|| false).expect("not stopped")
    }

    /// The table of exponent `e` (cached for the process), or `None` if `stop` said so
    /// while it was being built (checked once per row; nothing is cached then).
    pub fn get_or_stop(e: f64, stop: &(dyn Fn() -> bool + Sync)) -> Option<Arc<LobeTable>> {
        type Cache = Mutex<HashMap<u64, Arc<LobeTable>>>;
        static CACHE: OnceLock<Cache> = OnceLock::new();
        let key = e.to_bits();
        let cache = CACHE.get_or_init(Default::default);
        if let Some(k) = cache.lock().expect("lobe table cache").get(&key) {
            return Some(k.clone());
        }
        let k = Arc::new(LobeTable::new(e, stop)?);
        Some(
            cache
                .lock()
                .expect("lobe table cache")
                .entry(key)
                .or_insert(k)
                .clone(),
        )
    }

    fn new(e: f64, stop: &(dyn Fn() -> bool + Sync)) -> Option<LobeTable> {
        let m = LobeTable::steps(e);
        let size = m + 1;
        let rows: Vec<Vec<f64>> = (0..=m)
            .into_par_iter()
            .map(|r| {
                if stop() {
                    return None;
                }
                let theta_w = FRAC_PI_2 * r as f64 / m as f64;
                let (sw, cw) = if r == m {
                    (1.0, 0.0)
                } else {
                    theta_w.sin_cos()
                };
                let c0 = cdf(e, theta_w, cw, sw, 0.0, FRAC_PI_2);
                let norm = 1.0 - c0;
                (0..=m)
                    .map(|c| match c {
                        0 => 1.0,
                        _ if c == m => 0.0,
                        _ => {
                            let b = (FRAC_PI_2 * c as f64 / m as f64).cos();
                            ((cdf(e, theta_w, cw, sw, b, FRAC_PI_2) - c0) / norm).clamp(0.0, 1.0)
                        }
                    })
                    .collect::<Vec<f64>>()
                    .into()
            })
            .collect::<Option<_>>()?;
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
        Some(LobeTable {
            m,
            table,
            rank,
            u,
            u_integral,
            v,
        })
    }

    /// The interpolation weights of `acos(mu)`.
    #[inline]
    pub(super) fn weight(&self, mu: f64) -> (usize, [f64; 4]) {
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
    pub(super) fn add_factor(
        &self,
        f: &[f64],
        (i0, w): (usize, [f64; 4]),
        s: f64,
        out: &mut [f64],
    ) {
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
