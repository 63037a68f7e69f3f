//! An absorbing layer at one wavelength (and split depth) on a grid: Beer's law
//! (`crate::beer`) averaged over each cell, and at single cosines for the specular
//! chain.

use super::grid::Grid;
use crate::beer::crossing_survival;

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

impl Loss {
    /// The layer of optical depth `depth = a t` on `grid`.
    pub fn new(depth: f64, sieve: bool, grid: &Grid) -> Loss {
        let f = |mu: f64| crossing_survival(depth, mu, sieve);
        Loss {
            cells: grid.averages(LOSS_POINTS, f),
            depth,
            sieve,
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
        crossing_survival(self.depth, mu, self.sieve)
    }
}
