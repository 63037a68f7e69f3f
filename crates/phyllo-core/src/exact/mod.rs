//! The exact solver: the model's expected hemispherical reflectance and
//! transmittance, without Monte Carlo noise (`--estimator exact`).
//!
//! The walk of spec 1.1 is a Markov chain on (interface, direction, `mu`): Fresnel,
//! refraction, absorption and the polar part of every lobe depend on `mu` alone, and
//! the azimuth never feeds back. So the expected result solves a linear transport
//! problem on a grid of `mu`:
//!
//! - [`kernel`]: where a lobe (with its hemisphere rejection) sends an ideal cosine,
//!   per grid cell, by quadrature in the lobe's polar angle with the azimuth in closed
//!   form;
//! - [`transfer`]: each interface met from each side as reflection and refraction
//!   operators on the grid (Fresnel averaged over cells, Snell's law as a
//!   conservative remap, the lobe kernel applied about the ideal direction), on
//!   per-layer grids split at critical angles and, above the edge of light refracted
//!   unperturbed from a less dense medium, uniform in that medium's cosine;
//! - [`chain`]: the whole stack as one block-tridiagonal system, solved by block
//!   elimination ([`dense`]: small hand-written LU and products), with the incident
//!   beam followed exactly until a lobe spreads it, and clear layers without lobes
//!   (ABM-B's antidermal wall) collapsed into one junction solved exactly per cosine;
//! - [`incidence`]: the disk emitter's incidence cosines as a quadrature rule;
//!   ABM-U's random split depth `p ~ U(0,1)` by Gauss-Legendre in `p`.
//!
//! Every value is computed on `grid` cells (`N`) and on `N / 2`. The scheme is of
//! second order in the cell size (measured: the error falls by 4 per doubling), so
//! the reported value is the Richardson extrapolation `R_N + (R_N - R_{N/2}) / 3`, and
//! the reported standard error of reflectance, transmittance and absorptance alike is
//! the larger of `|R_N - R_{N/2}|` and `|T_N - T_{N/2}|` (one alone can pass through
//! zero): about three times the error of `R_N` alone, and in every case measured
//! larger than the extrapolated values' errors (typically ten times).

pub mod chain;
pub mod dense;
pub mod incidence;
pub mod kernel;
pub mod quadrature;
pub mod transfer;

use crate::control::Control;
use crate::error::{Error, Result};
use crate::models::Leaf;
use crate::spectrophotometer::{Request, SideSpectrum, Spectrophotometer, Spectrum};
use crate::stack::{Layer, Split, Stack};
use crate::walk::Side;
use chain::{Loss, Operators, Sources, Suffix};
use kernel::PointKernel;
use quadrature::gauss_legendre;
use rayon::prelude::*;
use std::sync::Arc;

/// The default number of grid cells in `mu` for models whose refractive indices vary
/// with wavelength (`abmb`, `abmu`): every wavelength has its own operators.
pub const DEFAULT_GRID: usize = 32;

/// The default for models whose indices do not (`abm97`, `abm97-reduced`): the
/// operators are built once for all wavelengths, so a finer grid costs little.
pub const DEFAULT_GRID_CONSTANT_INDICES: usize = 64;

/// The default grid for `leaf`.
pub fn default_grid(leaf: &Leaf) -> usize {
    if leaf.indices_constant() {
        DEFAULT_GRID_CONSTANT_INDICES
    } else {
        DEFAULT_GRID
    }
}

/// The largest grid allowed.
pub const MAX_GRID: usize = 256;

/// Gauss-Legendre nodes in ABM-U's split depth `p` (the corn leaf's values move by at
/// most 2e-7 from 12 to 24 nodes, 1.6e-5 with 8: strong absorption makes the
/// integrand steep in `p`).
pub const SPLIT_NODES: usize = 12;

/// Reflectance and transmittance of each requested side at one wavelength.
type Values = Vec<(f64, f64)>;

/// Check a grid size: even, from 4 to [`MAX_GRID`].
pub fn check_grid(n: usize) -> Result<usize> {
    if !(4..=MAX_GRID).contains(&n) || n & 1 != 0 {
        return Err(Error::invalid(
            "grid",
            n,
            &format!("an even integer from 4 to {MAX_GRID}"),
        ));
    }
    Ok(n)
}

/// Everything about a geometry (the stack less its absorption coefficients) on one
/// grid that every wavelength sharing it reuses.
struct Geometry {
    ops: Operators,
    suffix: Option<Arc<Suffix>>,
    /// The tabulated lobe kernels of the stack's exponents.
    lobes: Vec<(u64, Arc<PointKernel>)>,
}

impl Geometry {
    fn new(stack: &Stack, n: usize) -> Geometry {
        let ops = Operators::new(stack, n);
        let losses = ops.grid_losses(losses(stack, 0.5, &ops));
        let suffix = chain::suffix(&ops, &losses);
        let mut lobes: Vec<(u64, Arc<PointKernel>)> = Vec::new();
        for f in stack.down.iter().chain(&stack.up) {
            for l in [f.lobe_r, f.lobe_t].into_iter().flatten() {
                let key = l.exponent.to_bits();
                if lobes.iter().all(|(k, _)| *k != key) {
                    lobes.push((key, PointKernel::get(l.exponent, &ops.uniform)));
                }
            }
        }
        Geometry { ops, suffix, lobes }
    }

    /// The cell masses of the lobe of exponent `e` about ideal cosine `mu`.
    fn masses(&self, e: f64, mu: f64, out: &mut [f64]) {
        let key = e.to_bits();
        match self.lobes.iter().find(|(k, _)| *k == key) {
            Some((_, k)) => k.masses(mu, out),
            None => kernel::cell_masses(e, mu, &self.ops.uniform, out),
        }
    }
}

/// The absorbing layers of `stack` for split depth `p` (`None` = clear), every layer,
/// on its grid (collapsed layers are clear).
pub fn losses(stack: &Stack, p: f64, ops: &Operators) -> Vec<Option<Loss>> {
    let uniform = &ops.uniform;
    stack
        .layers()
        .iter()
        .zip(&ops.layer_map)
        .map(|(l, m)| match l {
            Layer::Clear => None,
            Layer::Absorbing(a) => {
                let t = match a.split {
                    Split::None => a.thickness_cm,
                    Split::Upper => a.thickness_cm * p,
                    Split::Lower => a.thickness_cm * (1.0 - p),
                };
                let grid = m.map_or(uniform, |g| &ops.grids[g]);
                Some(Loss::new(a.absorption_per_cm * t, a.sieve, grid))
            }
        })
        .collect()
}

/// Reflectance and transmittance of every stack, each side, on one grid.
fn solve(
    stacks: &[Stack],
    sides: &[Side],
    incidence: &[(f64, f64)],
    n: usize,
    control: &Control,
) -> Result<Vec<Values>> {
    // Consecutive wavelengths with the same geometry share one.
    let mut group_of = Vec::with_capacity(stacks.len());
    let mut reps: Vec<usize> = Vec::new();
    for (i, s) in stacks.iter().enumerate() {
        match reps.last() {
            Some(&r) if stacks[r].same_geometry(s) => {}
            _ => reps.push(i),
        }
        group_of.push(reps.len() - 1);
    }
    control.install(|| {
        let geometries: Vec<Geometry> = reps
            .par_iter()
            .map(|&r| Geometry::new(&stacks[r], n))
            .collect();
        stacks
            .par_iter()
            .zip(&group_of)
            .map(|(stack, &g)| {
                control.check_cancel()?;
                Ok(solve_one(stack, &geometries[g], sides, incidence))
            })
            .collect()
    })
}

/// One wavelength: average over the split depth, both sides from one elimination.
fn solve_one(stack: &Stack, geo: &Geometry, sides: &[Side], incidence: &[(f64, f64)]) -> Values {
    let grids = &geo.ops.grids;
    let split: Vec<(f64, f64)> = if stack.has_split {
        let (x, w) = gauss_legendre(SPLIT_NODES);
        x.iter().copied().zip(w.iter().copied()).collect()
    } else {
        vec![(0.5, 1.0)]
    };
    let mut out = vec![(0.0, 0.0); sides.len()];
    for (p, wp) in split {
        let all = losses(stack, p, &geo.ops);
        let losses = geo.ops.grid_losses(all.clone());
        let sweep = chain::sweep(&geo.ops, &losses, geo.suffix.as_ref());
        for (side, o) in sides.iter().zip(out.iter_mut()) {
            let from_top = *side == Side::Adaxial;
            let mut src = Sources::new(grids);
            let mut masses = |e: f64, mu: f64, buf: &mut [f64]| geo.masses(e, mu, buf);
            for &(mu0, wq) in incidence {
                chain::specular(
                    stack,
                    &all,
                    &geo.ops,
                    mu0,
                    from_top,
                    wq,
                    &mut src,
                    &mut masses,
                );
            }
            let (top, bottom) = chain::respond(&geo.ops, &sweep, &losses, &src);
            let (r, t) = if from_top {
                (top, bottom)
            } else {
                (bottom, top)
            };
            o.0 += wp * r;
            o.1 += wp * t;
        }
    }
    out
}

/// Measure `leaf` with the exact solver: `request.grid` cells (default
/// [`default_grid`]) and half as many, Richardson-extrapolated, with their difference
/// as the standard errors.
pub fn measure(
    instrument: &Spectrophotometer,
    leaf: &Leaf,
    request: &Request,
    control: &Control,
) -> Result<Spectrum> {
    request.validate()?;
    let n = check_grid(request.grid.unwrap_or_else(|| default_grid(leaf)))?;
    let stacks: Vec<Stack> = request
        .wavelengths_nm
        .iter()
        .map(|&w| leaf.stack(w))
        .collect::<Result<_>>()?;
    let incidence = incidence::rule(instrument);
    let fine = solve(&stacks, &request.sides, &incidence, n, control)?;
    let coarse = solve(&stacks, &request.sides, &incidence, n / 2, control)?;
    let nw = stacks.len();
    let sides = request
        .sides
        .iter()
        .enumerate()
        .map(|(si, &side)| {
            let mut s = SideSpectrum {
                side,
                wavelength_nm: request.wavelengths_nm.clone(),
                reflectance: Vec::with_capacity(nw),
                reflectance_se: Vec::with_capacity(nw),
                transmittance: Vec::with_capacity(nw),
                transmittance_se: Vec::with_capacity(nw),
                absorptance: Vec::with_capacity(nw),
                absorptance_se: Vec::with_capacity(nw),
                rays: vec![0; nw],
                walks: 0,
                events: 0,
            };
            for (f, c) in fine.iter().zip(&coarse) {
                let ((r, t), (rc, tc)) = (f[si], c[si]);
                // Richardson extrapolation of a second-order scheme; the larger change
                // between the two grids is the (conservative) error estimate of all
                // three values (one of R and T alone can pass through zero).
                let (rx, tx) = (r + (r - rc) / 3.0, t + (t - tc) / 3.0);
                let e = (r - rc).abs().max((t - tc).abs());
                s.reflectance.push(rx);
                s.reflectance_se.push(e);
                s.transmittance.push(tx);
                s.transmittance_se.push(e);
                s.absorptance.push(1.0 - rx - tx);
                s.absorptance_se.push(e);
            }
            s
        })
        .collect();
    Ok(Spectrum { sides })
}

/// Reflectance and transmittance of one stack for light entering with cosine `mu0`
/// on `side`, on a grid of `n` cells (no error estimate): for tests and studies.
pub fn collimated(stack: &Stack, side: Side, mu0: f64, n: usize) -> (f64, f64) {
    let geo = Geometry::new(stack, n);
    solve_one(stack, &geo, &[side], &[(mu0, 1.0)])[0]
}
