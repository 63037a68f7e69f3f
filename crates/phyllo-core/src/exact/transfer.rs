//! The transfer of one interface on a grid of direction cosines.
//!
//! The state of a ray between two interfaces is the cell of its `mu` in a grid of
//! `N` cells on `[0, 1]` (the mass of a distribution over `mu`, taken uniform within
//! each cell). An interface met from one side (a `Face`) sends the mass of arrival
//! cell `j` to
//!
//! - reflection: `F_j` (Fresnel averaged over the cell) stays in cell `j` (no lobe),
//!   or is spread by the lobe kernel `K_e` about the same cosine: `K_e[i, j] F_j`;
//! - refraction: the conservative remap `P[m, j] = (1/h_j) int_{cell j, cos_t(mu) in
//!   cell m} (1 - F(mu)) dmu` of Snell's law (no lobe), or `K_e P` with a lobe.
//!
//! `P` is integrated in the cosine of the less dense medium, where both `cos_t` and
//! `1 - F` are smooth (the critical angle's square root sits at the end of the
//! interval, not inside it), on the intervals between the images of both grids'
//! boundaries. `F_j = 1 - sum_m P[m, j]`, so every column of reflection plus
//! refraction sums to 1 exactly and a lossless stack conserves energy to rounding.

use super::dense::Mat;
use super::kernel::cell_kernel;
use super::quadrature::gauss_legendre;
use crate::fresnel::fresnel;
use crate::stack::Face;

/// A grid of `n` cells on `[0, 1]` in the direction cosine `mu`.
#[derive(Debug, Clone, PartialEq)]
pub struct Grid {
    bounds: Vec<f64>,
}

impl Grid {
    /// `n` cells of equal width in `mu`.
    pub fn uniform(n: usize) -> Grid {
        Grid {
            bounds: (0..=n).map(|i| i as f64 / n as f64).collect(),
        }
    }

    /// Number of cells.
    #[inline]
    pub fn n(&self) -> usize {
        self.bounds.len() - 1
    }

    /// Lower boundary of cell `i` (`bound(n) = 1`).
    #[inline]
    pub fn bound(&self, i: usize) -> f64 {
        self.bounds[i]
    }

    /// Width of cell `i`.
    #[inline]
    pub fn width(&self, i: usize) -> f64 {
        self.bounds[i + 1] - self.bounds[i]
    }

    /// The cell that holds `mu` (cells are closed below).
    pub fn cell(&self, mu: f64) -> usize {
        let k = self.bounds.partition_point(|&b| b <= mu);
        k.clamp(1, self.n()) - 1
    }

    /// A key identifying the grid (for caches).
    pub fn key(&self) -> u64 {
        self.n() as u64
    }

    /// The average of `f` over each cell (Gauss-Legendre, `points` per cell).
    pub fn averages(&self, points: usize, f: impl Fn(f64) -> f64) -> Vec<f64> {
        let (x, w) = gauss_legendre(points);
        (0..self.n())
            .map(|i| {
                let (lo, h) = (self.bound(i), self.width(i));
                x.iter().zip(w).map(|(x, w)| w * f(lo + h * x)).sum()
            })
            .collect()
    }
}

/// A transfer operator on the grid: where the mass of each source cell goes.
#[derive(Debug, Clone)]
pub enum Op {
    /// Diagonal (an unperturbed reflection).
    Diag(Vec<f64>),
    /// Sparse, as `(row, column, value)` (an unperturbed refraction).
    Sparse(Vec<(usize, usize, f64)>),
    /// Dense (anything perturbed by a lobe).
    Dense(Mat),
}

impl Op {
    /// `y = Op x`.
    pub fn apply(&self, x: &[f64]) -> Vec<f64> {
        match self {
            Op::Diag(d) => d.iter().zip(x).map(|(a, b)| a * b).collect(),
            Op::Sparse(t) => {
                let mut y = vec![0.0; x.len()];
                for &(i, j, v) in t {
                    y[i] += v * x[j];
                }
                y
            }
            Op::Dense(m) => m.apply(x),
        }
    }

    /// `Op M`.
    pub fn mul(&self, m: &Mat) -> Mat {
        match self {
            Op::Diag(d) => {
                let mut c = m.clone();
                c.scale_rows(d);
                c
            }
            Op::Sparse(t) => {
                let mut c = Mat::zeros(m.n());
                for &(i, j, v) in t {
                    let (src, dst) = (m.row(j).to_vec(), c.row_mut(i));
                    dst.iter_mut().zip(&src).for_each(|(a, b)| *a += v * b);
                }
                c
            }
            Op::Dense(a) => a.mul(m),
        }
    }

    /// `M Op`.
    pub fn mul_left(&self, m: &Mat) -> Mat {
        match self {
            Op::Diag(d) => {
                let mut c = m.clone();
                c.scale_columns(d);
                c
            }
            Op::Sparse(t) => {
                let n = m.n();
                let mut c = Mat::zeros(n);
                for &(i, j, v) in t {
                    for r in 0..n {
                        c[(r, j)] += m[(r, i)] * v;
                    }
                }
                c
            }
            Op::Dense(a) => m.mul(a),
        }
    }

    /// The operator as a dense matrix of order `n`.
    pub fn to_dense(&self, n: usize) -> Mat {
        match self {
            Op::Dense(a) => a.clone(),
            other => other.mul(&Mat::identity(n)),
        }
    }
}

/// Gauss-Legendre points per interval of the refraction remap.
const REMAP_POINTS: usize = 6;

/// One face of an interface on a grid: reflection and refraction operators and the
/// cell-averaged reflectance.
#[derive(Debug, Clone)]
pub struct FaceOps {
    /// `F_j`: Fresnel reflectance averaged over arrival cell `j`.
    pub reflectance: Vec<f64>,
    /// Reflection.
    pub r: Op,
    /// Refraction.
    pub t: Op,
}

impl FaceOps {
    /// The operators of `face` on `grid`.
    pub fn new(face: &Face, grid: &Grid) -> FaceOps {
        let n = grid.n();
        let remap = remap(face.n1, face.n2, grid);
        let mut escape = vec![0.0; n];
        for &(_, j, v) in &remap {
            escape[j] += v;
        }
        let reflectance: Vec<f64> = escape.iter().map(|t| (1.0 - t).max(0.0)).collect();
        let r = match &face.lobe_r {
            None => Op::Diag(reflectance.clone()),
            Some(l) => {
                let mut k = (*cell_kernel(l.exponent, grid)).clone();
                k.scale_columns(&reflectance);
                Op::Dense(k)
            }
        };
        let t = match &face.lobe_t {
            None => Op::Sparse(remap),
            Some(l) => Op::Dense(Op::Sparse(remap).mul_left(&cell_kernel(l.exponent, grid))),
        };
        FaceOps { reflectance, r, t }
    }
}

/// The refraction remap of `n1 -> n2` on `grid` as `(m, j, P[m, j])` (see the module
/// documentation).
fn remap(n1: f64, n2: f64, grid: &Grid) -> Vec<(usize, usize, f64)> {
    let n = grid.n();
    if n1 == n2 {
        return (0..n).map(|j| (j, j, 1.0)).collect();
    }
    let eta = n1 / n2;
    // u: the cosine in the less dense medium; mu(u) on the arrival side, mt(u) on the
    // refracted side; dmu/du.
    let dense_arrival = eta > 1.0;
    let to_dense = |u: f64| (1.0 - (1.0 - u * u) / (eta * eta)).sqrt();
    let to_less = |v: f64| {
        let k = eta.max(1.0 / eta);
        (1.0 - k * k * (1.0 - v * v)).max(0.0).sqrt()
    };
    let arrival_u: Vec<f64> = (0..=n)
        .map(|j| {
            let b = grid.bound(j);
            if dense_arrival {
                to_less(b)
            } else {
                b
            }
        })
        .collect();
    let refracted_u: Vec<f64> = (0..=n)
        .map(|m| {
            let b = grid.bound(m);
            if dense_arrival {
                b
            } else {
                to_less(b)
            }
        })
        .collect();
    let mut cuts: Vec<f64> = arrival_u.iter().chain(&refracted_u).copied().collect();
    cuts.sort_by(f64::total_cmp);
    cuts.dedup();
    let (x, w) = gauss_legendre(REMAP_POINTS);
    let mut out: Vec<(usize, usize, f64)> = Vec::with_capacity(2 * n + 2);
    for pair in cuts.windows(2) {
        let (lo, hi) = (pair[0], pair[1]);
        if hi <= lo {
            continue;
        }
        let mid = 0.5 * (lo + hi);
        let j = (arrival_u.partition_point(|&b| b <= mid)).clamp(1, n) - 1;
        let m = (refracted_u.partition_point(|&b| b <= mid)).clamp(1, n) - 1;
        let mut s = 0.0;
        for (xi, wi) in x.iter().zip(w) {
            let u = lo + (hi - lo) * xi;
            let (mu, dmu) = if dense_arrival {
                let mu = to_dense(u);
                (mu, u / (eta * eta * mu))
            } else {
                (u, 1.0)
            };
            s += wi * (1.0 - fresnel(mu, n1, n2).reflectance) * dmu;
        }
        let v = s * (hi - lo) / grid.width(j);
        match out.last_mut() {
            Some(last) if last.0 == m && last.1 == j => last.2 += v,
            _ => out.push((m, j, v)),
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn remap_transmits_what_fresnel_does_not_reflect() {
        let grid = Grid::uniform(40);
        for (n1, n2) in [(1.0, 1.5), (1.5, 1.0), (1.41, 1.0), (1.0, 1.42), (1.6, 1.41)] {
            let p = remap(n1, n2, &grid);
            let mut col = vec![0.0; 40];
            for &(_, j, v) in &p {
                col[j] += v;
            }
            // The column sum is the average of 1 - F over the cell.
            let expect = grid.averages(24, |mu| 1.0 - fresnel(mu, n1, n2).reflectance);
            for j in 0..40 {
                assert!((col[j] - expect[j]).abs() < 2e-5, "{n1}->{n2} cell {j}");
            }
            // Mass lands where Snell sends it.
            for &(m, j, v) in &p {
                if v > 0.0 {
                    let (lo, hi) = (grid.bound(j), grid.bound(j + 1));
                    let t_lo = fresnel(lo, n1, n2).cos_t;
                    let t_hi = fresnel(hi, n1, n2).cos_t;
                    assert!(grid.bound(m) <= t_hi + 1e-12 && grid.bound(m + 1) >= t_lo - 1e-12);
                }
            }
        }
    }
}
