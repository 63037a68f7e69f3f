//! An absorbing layer at one wavelength (and split depth) on a grid: Beer's law
//! (`crate::beer`) averaged over each cell, and at single cosines for the specular
//! chain.

use super::grid::Grid;
use super::quadrature::gauss_legendre;
use crate::beer;

/// One absorbing layer at one wavelength (and split depth).
#[derive(Debug, Clone)]
pub struct Loss {
    /// Cell averages of the survival.
    pub cells: Vec<f64>,
    /// `a t` (optical depth of one normal crossing).
    pub depth: f64,
    /// Sieve and detour effects.
    pub sieve: bool,
}

/// Gauss-Legendre points per cell for the survival averages.
const LOSS_POINTS: usize = 6;

/// The inverse slant `1 / m` of Beer's law (`m = mu`, or `cos(mu)` with the sieve
/// effect, [`beer::slant`]) at the Gauss-Legendre points of every cell of a grid, by
/// each cell's density model: all of a layer's survival averages but its optical
/// depth, computed once per geometry.
#[derive(Debug, Clone)]
pub struct Slants {
    /// `LOSS_POINTS` per cell.
    inv: Vec<f64>,
    sieve: bool,
}

impl Slants {
    /// The slants of `grid`.
    pub fn new(grid: &Grid, sieve: bool) -> Slants {
        let (x, _) = gauss_legendre(LOSS_POINTS);
        let mut inv = Vec::with_capacity(grid.n() * LOSS_POINTS);
        for i in 0..grid.n() {
            let v = grid.var(i);
            let (a, b) = (v.v(grid.bound(i)), v.v(grid.bound(i + 1)));
            inv.extend(
                x.iter()
                    .map(|x| 1.0 / beer::slant::<f64, false>(v.mu(a + (b - a) * x), sieve)),
            );
        }
        Slants { inv, sieve }
    }
}

impl Loss {
    /// The layer of optical depth `depth = a t` on `grid`.
    pub fn new(depth: f64, sieve: bool, grid: &Grid) -> Loss {
        Loss::on(depth, &Slants::new(grid, sieve))
    }

    /// The layer of optical depth `depth = a t` on the grid of `slants`: each cell's
    /// average of the survival `exp(-depth / m)` ([`beer::survival`]); 1 where the
    /// layer does not absorb, even at a grazing point.
    pub fn on(depth: f64, slants: &Slants) -> Loss {
        let (_, w) = gauss_legendre(LOSS_POINTS);
        let n = slants.inv.len() / LOSS_POINTS;
        let cells = if depth == 0.0 {
            vec![1.0; n]
        } else {
            slants
                .inv
                .chunks_exact(LOSS_POINTS)
                .map(|c| {
                    c.iter()
                        .zip(w)
                        .map(|(inv, w)| w * beer::survival(depth * inv))
                        .sum()
                })
                .collect()
        };
        Loss {
            cells,
            depth,
            sieve: slants.sieve,
        }
    }

    /// The layer of optical depth `depth = a t` without its cell averages (for the
    /// specular chain, which follows single cosines).
    pub fn point(depth: f64, sieve: bool) -> Loss {
        Loss {
            cells: Vec::new(),
            depth,
            sieve,
        }
    }

    /// The same layer on the grid with every two cells merged.
    pub fn coarsened(&self) -> Loss {
        Loss {
            cells: self
                .cells
                .chunks_exact(2)
                .map(|p| 0.5 * (p[0] + p[1]))
                .collect(),
            depth: self.depth,
            sieve: self.sieve,
        }
    }

    /// The survival of one crossing at cosine `mu` (spec 1.1 step 1, spec 2.2).
    pub fn at(&self, mu: f64) -> f64 {
        beer::crossing_survival(self.depth, mu, self.sieve)
    }
}
