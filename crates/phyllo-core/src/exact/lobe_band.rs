//! A narrow lobe's normalised CDF, tabulated in the band where it is neither 0 nor 1
//! ([`LobeBand`]).
//!
//! A lobe of exponent `e` holds all its mass but [`super::lobe_cdf::TAIL`] within the
//! polar angle `A = support(e)` of its ideal direction (about `8.9 w`, `w = 1/sqrt(e +
//! 1)` the lobe's width), so its CDF `C(theta_b | theta_w) = P(mu' <= cos theta_b)` is 0 for
//! `theta_b > theta_w + A` and 1 for `theta_b < theta_w - A`, to rounding. In between
//! it changes over the width `w` in the offset `s = theta_b - theta_w`, and in the
//! ideal direction's angle `theta_w` over `w` near the pole and the horizon (where
//! the lobe meets the pole, or its rejection below the horizon) but only over the
//! distance `d` from them elsewhere. So the table's columns are `s` in `[-A, A]` in
//! steps of `w / 16`, and its rows are uniform in `u(theta_w) = asinh(theta_w / w) -
//! asinh((pi/2 - theta_w) / w)`, `w / 16` apart at the pole and the horizon and
//! `d / 16` apart at a distance `d` from them; both are interpolated by cubic Lagrange
//! polynomials (masses within 2e-6 of the quadrature, measured from `e = 11` to
//! 1000). Its size is `16 x 2 A / w` (about 290) columns by `32 asinh(pi / (2 w))`
//! rows (78 at `e = 11`, 149 at `e = 1000`), and each entry's quadrature covers only
//! the lobe's support (`lobe_cdf::cdf`), so its cost barely grows with the
//! exponent, where a table over both full angles would grow like `e + 1`.
//!
//! Offsets past the pole (`theta_b < 0`) are the boundary `cos theta_b` of the same
//! cosine, so the table is even there and smooth; past the horizon (`theta_b > pi/2`,
//! `b < 0`) it continues the normalised CDF `(C(b) - C(0)) / (1 - C(0))` smoothly
//! below 0. A lookup only asks for boundaries in `[0, pi/2]`.

use super::lobe_cdf::{cdf, support};
use super::quadrature::lagrange4;
use rayon::prelude::*;
use std::collections::HashMap;
use std::f64::consts::FRAC_PI_2;
use std::sync::{Arc, Mutex, OnceLock};

/// Table steps per lobe width `1/sqrt(e + 1)`: in the offset `s`, and per unit of the
/// row variable `u`.
const STEPS_PER_WIDTH: f64 = 16.0;

/// The row variable `u(theta) = asinh(theta / w) - asinh((pi/2 - theta) / w)` of a lobe
/// of width `w` (see the module documentation).
#[inline]
fn row_variable(theta: f64, width: f64) -> f64 {
    (theta / width).asinh() - ((FRAC_PI_2 - theta) / width).asinh()
}

/// The angle of row variable `u` (the inverse of [`row_variable`], by bisection).
fn row_angle(u: f64, width: f64) -> f64 {
    let (mut lo, mut hi) = (0.0, FRAC_PI_2);
    for _ in 0..100 {
        let mid = 0.5 * (lo + hi);
        if row_variable(mid, width) < u {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// A narrow lobe's normalised CDF in its band (see the module documentation).
#[derive(Debug)]
pub struct LobeBand {
    /// The lobe's support `A`, radians.
    support: f64,
    /// The step in the offset `s`, radians.
    h: f64,
    /// The lobe's width `1/sqrt(e + 1)`.
    width: f64,
    /// The row variable at `theta_w = 0` and its step.
    u0: f64,
    du: f64,
    /// Rows: `u(theta_w) = u0 + r du`, `r = 0..rows` (the first at 0, the last at
    /// `pi/2`).
    rows: usize,
    /// Columns: `s = (c - half) h`, `c = 0..=2 half`, covering `[-A, A]` and two
    /// steps more on each side for the stencils.
    half: usize,
    /// `rows x (2 half + 1)`, row-major.
    table: Vec<f64>,
}

impl LobeBand {
    /// The table of exponent `e` (cached for the process).
    pub fn get(e: f64) -> Arc<LobeBand> {
        LobeBand::get_or_stop(e, &|| false).expect("not stopped")
    }

    /// The table of exponent `e` (cached for the process), or `None` if `stop` said so
    /// while it was being built (checked once per row; nothing is cached then).
    pub fn get_or_stop(e: f64, stop: &(dyn Fn() -> bool + Sync)) -> Option<Arc<LobeBand>> {
        type Cache = Mutex<HashMap<u64, Arc<LobeBand>>>;
        static CACHE: OnceLock<Cache> = OnceLock::new();
        let key = e.to_bits();
        let cache = CACHE.get_or_init(Default::default);
        if let Some(k) = cache.lock().expect("lobe band cache").get(&key) {
            return Some(k.clone());
        }
        let k = Arc::new(LobeBand::new(e, stop)?);
        Some(
            cache
                .lock()
                .expect("lobe band cache")
                .entry(key)
                .or_insert(k)
                .clone(),
        )
    }

    fn new(e: f64, stop: &(dyn Fn() -> bool + Sync)) -> Option<LobeBand> {
        let support = support(e);
        let width = 1.0 / (e + 1.0).sqrt();
        let u0 = row_variable(0.0, width);
        let steps = ((row_variable(FRAC_PI_2, width) - u0) * STEPS_PER_WIDTH).ceil() as usize;
        let du = (row_variable(FRAC_PI_2, width) - u0) / steps as f64;
        let rows = steps + 1;
        let h = width / STEPS_PER_WIDTH;
        let half = (support / h).ceil() as usize + 2;
        let cols = 2 * half + 1;
        let table: Vec<Vec<f64>> = (0..rows)
            .into_par_iter()
            .map(|r| {
                if stop() {
                    return None;
                }
                let theta_w = match r {
                    0 => 0.0,
                    _ if r + 1 == rows => FRAC_PI_2,
                    _ => row_angle(u0 + r as f64 * du, width),
                };
                let (sw, cw) = if r + 1 == rows {
                    (1.0, 0.0)
                } else {
                    theta_w.sin_cos()
                };
                let c0 = cdf(e, theta_w, cw, sw, 0.0, support);
                let norm = 1.0 - c0;
                Some(
                    (0..cols)
                        .map(|c| {
                            let s = (c as f64 - half as f64) * h;
                            if s <= -support {
                                1.0
                            } else if s >= support {
                                0.0
                            } else {
                                let b = (theta_w + s).cos();
                                (cdf(e, theta_w, cw, sw, b, support) - c0) / norm
                            }
                        })
                        .collect(),
                )
            })
            .collect::<Option<_>>()?;
        Some(LobeBand {
            support,
            h,
            width,
            u0,
            du,
            rows,
            half,
            table: table.concat(),
        })
    }

    /// The lobe's support `A`: the CDF is 1 below `theta_w - A`, 0 above `theta_w + A`.
    #[inline]
    pub fn support(&self) -> f64 {
        self.support
    }

    /// The interpolation weights of the ideal direction's angle `theta_w` in `[0, pi/2]`.
    #[inline]
    pub fn row(&self, theta_w: f64) -> (usize, [f64; 4]) {
        lagrange4(
            (row_variable(theta_w, self.width) - self.u0) / self.du,
            self.rows,
        )
    }

    /// `C(theta_b | theta_w)` for the row weights of `theta_w` ([`LobeBand::row`]), in
    /// `[0, 1]`.
    #[inline]
    pub fn at(&self, (r0, wr): (usize, [f64; 4]), theta_w: f64, theta_b: f64) -> f64 {
        let s = theta_b - theta_w;
        if s <= -self.support {
            return 1.0;
        }
        if s >= self.support {
            return 0.0;
        }
        let cols = 2 * self.half + 1;
        let (c0, wc) = lagrange4(s / self.h + self.half as f64, cols);
        let mut v = 0.0;
        for (k, wk) in wr.iter().enumerate() {
            let x = &self.table[(r0 + k) * cols + c0..(r0 + k) * cols + c0 + 4];
            v += wk * (wc[0] * x[0] + wc[1] * x[1] + wc[2] * x[2] + wc[3] * x[3]);
        }
        v.clamp(0.0, 1.0)
    }

    /// The cell masses, for the lobe about ideal cosine `mu_w`, of the grid whose
    /// boundaries have the polar angles `thetas` (from `pi/2` at `mu = 0` down to 0 at
    /// `mu = 1`), added to `out` times `weight`; they sum to `weight`.
    pub fn add_masses(&self, mu_w: f64, thetas: &[f64], weight: f64, out: &mut [f64]) {
        let theta_w = mu_w.clamp(0.0, 1.0).acos();
        let row = self.row(theta_w);
        let n = thetas.len() - 1;
        // Only the boundaries within the support are interpolated: below it (larger
        // angles) the CDF is 0, above it 1.
        let lo = thetas.partition_point(|&t| t >= theta_w + self.support);
        let hi = thetas.partition_point(|&t| t > theta_w - self.support);
        let mut prev = 0.0;
        for i in lo.saturating_sub(1)..n.min(hi + 1) {
            let c = if i + 1 == n || i + 1 >= hi {
                1.0
            } else if i + 1 < lo {
                0.0
            } else {
                self.at(row, theta_w, thetas[i + 1])
            };
            out[i] += weight * (c - prev).max(0.0);
            prev = prev.max(c);
        }
    }
}
