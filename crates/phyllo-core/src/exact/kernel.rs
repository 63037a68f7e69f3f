//! The lobe kernel of a whole grid: the mass a lobe moves from each cell to each cell.
//!
//! Each cell's mass is spread by its density model over the ideal cosines it holds,
//! and every ideal cosine by the lobe (with its hemisphere rejection) to the exact
//! cell boundaries: entry `(i, j)` is the probability that a ray whose ideal direction
//! lies in cell `j` ends in cell `i`. A broad lobe's (`e <= 10`) comes from the
//! low-rank form of the exponent's [`LobeTable`] as one small product, so that every
//! layer's grid, whatever its cuts, has its own kernel at the cost of a few
//! microseconds; a narrow lobe's table is banded, not of low rank ([`LobeBand`]), and
//! its kernel sums each source cell's Gauss points, enough of them to follow the lobe
//! across the cell (about 0.2 ms on 40 cells).

use super::dense::Mat;
use super::grid::{Grid, Var};
use super::lobe_band::LobeBand;
use super::lobe_table::{boundary_weights, AngleWeights, LobeTable};
use super::quadrature::gauss_legendre;
use std::collections::HashMap;
use std::f64::consts::FRAC_PI_2;
use std::sync::{Arc, Mutex};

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

/// The lobe kernel of exponent `e` on `grid`: entry `(i, j)` is the probability that a
/// ray whose ideal direction cosine is distributed over cell `j` by the cell's density
/// model ends in cell `i`, from the low-rank sum of the [`LobeTable`]:
/// `K = dL 1^T + dV U^T` with `dL_i, dV_ik` the changes of the linear part and of `v_k`
/// across cell `i` and `U_jk` the average of `u_k` over cell `j` (from the integral of
/// `u_k` for a cell uniform in `mu`, else by Gauss-Legendre in the cell's variable).
/// Columns sum to 1.
pub fn layer_kernel(e: f64, grid: &Grid) -> Mat {
    if e > BROADEST_NARROW {
        return band_kernel(&LobeBand::get(e), e, grid);
    }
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

/// Exponents above this are narrow lobes, tabulated in their band ([`LobeBand`]); the
/// others over both full angles with a low-rank sum ([`LobeTable`]).
pub const BROADEST_NARROW: f64 = 10.0;

/// Gauss-Legendre points per lobe width `1/sqrt(e + 1)` of a source cell's polar
/// angle, for a narrow lobe's kernel.
const POINTS_PER_WIDTH: f64 = 3.0;

/// The kernel of a narrow lobe: each source cell's mass by Gauss-Legendre in the
/// cell's variable, with points enough to follow the lobe across the cell, each
/// spread to the cells by the band's CDF at their boundaries.
fn band_kernel(band: &LobeBand, e: f64, grid: &Grid) -> Mat {
    let n = grid.n();
    let thetas: Vec<f64> = grid
        .bounds()
        .iter()
        .map(|b| b.clamp(0.0, 1.0).acos())
        .collect();
    let width = 1.0 / (e + 1.0).sqrt();
    let mut k = Mat::new(n, n);
    let mut col = vec![0.0; n];
    for j in 0..n {
        let v = grid.var(j);
        let (a, b) = (v.v(grid.bound(j)), v.v(grid.bound(j + 1)));
        let points = ((POINTS_PER_WIDTH * (thetas[j] - thetas[j + 1]) / width).ceil() as usize)
            .clamp(kernel_points(e), 64);
        let (x, w) = gauss_legendre(points);
        col.iter_mut().for_each(|c| *c = 0.0);
        for (xi, wi) in x.iter().zip(w) {
            band.add_masses(v.mu(a + (b - a) * xi), &thetas, *wi, &mut col);
        }
        let s: f64 = col.iter().sum();
        for (i, c) in col.iter().enumerate() {
            k[(i, j)] = c / s;
        }
    }
    k
}

/// Build the tables of the lobes of `exponents` for the process (each in parallel over
/// its rows) before the geometries that share them are built in parallel; false if
/// `stop` said so (a narrow lobe's table checks it once per row).
pub fn prepare(exponents: &[f64], stop: &(dyn Fn() -> bool + Sync)) -> bool {
    exponents.iter().all(|&e| {
        if e > BROADEST_NARROW {
            LobeBand::get_or_stop(e, stop).is_some()
        } else {
            LobeTable::get_or_stop(e, stop).is_some()
        }
    })
}

/// A lobe's cell masses on one grid, for any ideal cosine (the beam's lobes).
#[derive(Debug, Clone)]
pub enum GridLobe {
    /// A broad lobe: its table and the grid's boundary weights in it.
    Broad(Arc<LobeTable>, AngleWeights),
    /// A narrow lobe: its band and the polar angles of the grid's boundaries.
    Narrow(Arc<LobeBand>, Vec<f64>),
}

impl GridLobe {
    /// The lobe of exponent `e` on `grid`.
    pub fn new(e: f64, grid: &Grid) -> GridLobe {
        if e > BROADEST_NARROW {
            let thetas = grid
                .bounds()
                .iter()
                .map(|b| b.clamp(0.0, 1.0).acos())
                .collect();
            GridLobe::Narrow(LobeBand::get(e), thetas)
        } else {
            let table = LobeTable::get(e);
            let w = boundary_weights(&table, grid);
            GridLobe::Broad(table, w)
        }
    }

    /// The cell masses of the lobe about ideal cosine `mu_w` (they sum to 1).
    pub fn masses(&self, mu_w: f64, out: &mut [f64]) {
        match self {
            GridLobe::Broad(table, w) => table.masses(mu_w, w, out),
            GridLobe::Narrow(band, thetas) => {
                out.iter_mut().for_each(|o| *o = 0.0);
                band.add_masses(mu_w, thetas, 1.0, out);
            }
        }
    }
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
    use crate::exact::lobe_cdf::cell_masses_exact;
    use crate::exact::lobe_table::boundary_weights;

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

    /// The kernel on `grid` with the CDF by quadrature at 64 points per cell.
    fn fine_kernel_reference(e: f64, grid: &Grid) -> Mat {
        let n = grid.n();
        let (x, w) = gauss_legendre(64);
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
    fn narrow_lobe_band_matches_the_quadrature_on_any_grid() {
        let grids = [
            Grid::uniform(40),
            Grid::layer(20, &[(0.6, 0.8), (0.3, 0.95)], &[0.1, 0.5, 0.77]).bisected(),
            Grid::layer(8, &[(0.7191, 0.695)], &[0.2223, 0.7014])
                .bisected()
                .bisected(),
        ];
        for e in [11.0, 40.0, 100.0, 1000.0] {
            let (mut worst_masses, mut worst_kernel): (f64, f64) = (0.0, 0.0);
            for grid in &grids {
                let lobe = GridLobe::new(e, grid);
                assert!(matches!(lobe, GridLobe::Narrow(..)));
                let (mut a, mut b) = (vec![0.0; grid.n()], vec![0.0; grid.n()]);
                for i in 0..=499 {
                    let mu_w = (i as f64 / 499.0).powf(0.7);
                    lobe.masses(mu_w, &mut a);
                    cell_masses_exact(e, mu_w, grid, &mut b);
                    assert!((a.iter().sum::<f64>() - 1.0).abs() < 1e-13);
                    for (x, y) in a.iter().zip(&b) {
                        worst_masses = worst_masses.max((x - y).abs());
                    }
                }
                let k = layer_kernel(e, grid);
                let x = fine_kernel_reference(e, grid);
                for j in 0..grid.n() {
                    let mut col = 0.0;
                    for i in 0..grid.n() {
                        assert!(k[(i, j)] >= 0.0);
                        col += k[(i, j)];
                        worst_kernel = worst_kernel.max((k[(i, j)] - x[(i, j)]).abs());
                    }
                    assert!((col - 1.0).abs() < 1e-13, "e={e} column {j}: {col}");
                }
            }
            println!("e={e}: masses within {worst_masses:.1e}, kernel within {worst_kernel:.1e}");
            assert!(worst_masses < 5e-6 && worst_kernel < 5e-6, "e={e}");
        }
    }
}
