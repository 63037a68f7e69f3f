//! The exact solver: the model's expected hemispherical reflectance and
//! transmittance, without Monte Carlo noise (`--estimator exact`).
//!
//! The walk of spec 1.1 is a Markov chain on (interface, direction, `mu`): Fresnel,
//! refraction, absorption and the polar part of every lobe depend on `mu` alone, and
//! the azimuth never feeds back. So the expected result solves a linear transport
//! problem on a grid of `mu`:
//!
//! - [`grid`]: per-layer grids of `mu` split at critical angles and, above the edge
//!   of light refracted unperturbed from a less dense medium, uniform in that
//!   medium's cosine; the cell averages of functions with square-root ends;
//! - [`lobe_cdf`]: where a lobe (with its hemisphere rejection) sends an ideal
//!   cosine, by quadrature in the lobe's polar angle with the azimuth in closed form;
//!   tabulated once per exponent, over both polar angles and kept as a low-rank sum
//!   for broad lobes ([`lobe_table`]), in the band where it is neither 0 nor 1 for
//!   narrow ones ([`lobe_band`]); [`kernel`]: from them, the lobe's kernel on any
//!   layer's own grid;
//! - [`junction`]: what light meets between two layers, Fresnel's outcome at each
//!   cosine ([`crate::fresnel`]) and Snell's law ([`crate::snell`]) as a
//!   conservative remap; [`transfer`]: each interface met from each side as
//!   reflection and refraction operators ([`op`]) on the grids, the lobe kernel
//!   applied about the ideal direction, and clear layers without lobes (ABM-B's
//!   antidermal wall) collapsed into one junction solved exactly per cosine;
//!   [`loss`]: Beer's law ([`crate::beer`]) averaged over cells;
//! - [`chain`]: the whole stack as one block-tridiagonal system, solved by block
//!   elimination ([`dense`]: small hand-written LU and products), with the clear
//!   layers outside the absorbing ones eliminated once per set of refractive
//!   indices; [`specular`]: the incident beam followed exactly until a lobe spreads
//!   it; [`geometry`]: all of it for one stack less its absorption on the nested
//!   grids, and one wavelength's absorption solved on it;
//! - [`depth`]: for look-up tables, a geometry with one absorbing layer solved once
//!   at fixed optical depths and interpolated in between ([`Prepared::tabulate`]);
//! - [`incidence`]: the disk emitter's incidence cosines as a quadrature rule;
//!   a random split depth `p ~ U(0,1)` (ABM-U's) by Gauss-Legendre in `p`
//!   ([`quadrature`]).
//!
//! The files import one another one way (`tests/suite/exact_imports.rs`), from [`grid`],
//! [`dense`] and [`quadrature`] up to this one. Which model built a stack is known
//! only to the model, which gives its default grid and split nodes
//! ([`Leaf::exact_settings`]). Every geometry (a stack less its absorption) is solved
//! once for all the wavelengths and leaves that share it ([`Prepared`]).
//!
//! Every value is computed on three nested grids: each layer's grid of about `N/4`
//! cells (its cuts and edges as boundaries) and the same grid with every cell halved
//! once (`N/2`) and twice (`N`, the `grid` of the request). Nested, the three
//! discretisations differ only in the cell size `h`, and the error is a smooth
//! expansion `C h^2 + D h^3 + ...` (measured: the change per halving falls by a
//! factor approaching 4, the approach itself halving); grids built independently at
//! each size would not share `C` (a cut falls elsewhere in its cell) and defeat any
//! extrapolation. The reported value eliminates both terms,
//!
//! ```text
//! R = R_N + (11 (R_N - R_{N/2}) - (R_{N/2} - R_{N/4})) / 21
//! ```
//!
//! and the reported standard error of reflectance, transmittance and absorptance
//! alike is the larger of `|R_N - R_{N/2}|` and `|T_N - T_{N/2}|` (one alone can pass
//! through zero): conservative by design, in every case measured larger than the
//! extrapolated values' errors (typically fifty to a hundred times; the soybean ABM-B
//! spectrum at the default grid is within 6e-5 of a grid of 128). A lobe much
//! narrower than the coarsest grid's cells (exponents of several hundred, cells of
//! `4/N`) makes that estimate grow to a few 1e-3 at the default grid: it still
//! covers the actual error, and a finer grid shrinks both.
//!
//! Reported values are finite, in `[0, 1]` and sum with the absorptance to 1 for
//! every stack [`check_stack`] takes (indices up to 1e6, exponents up to 1000).

pub mod chain;
pub mod dense;
pub mod depth;
pub mod geometry;
pub mod grid;
pub mod incidence;
pub mod junction;
pub mod kernel;
pub mod lobe_band;
pub mod lobe_cdf;
pub mod lobe_table;
pub mod loss;
pub mod op;
pub mod quadrature;
pub mod specular;
pub mod transfer;

use crate::control::Control;
use crate::error::{Error, Result};
use crate::measurement::{Request, SideSpectrum, Spectrum};
use crate::models::Leaf;
use crate::source::{Emitter, Side};
use crate::stack::{Layer, Stack};
use depth::DepthTable;
use geometry::{solve_one, Geometry, Values};
use kernel::Kernels;
use rayon::prelude::*;

/// The largest lobe exponent the exact solver takes. A narrow lobe's table and
/// kernels cost about the same at any exponent ([`lobe_band`]), but their accuracy is
/// measured up to this one (masses within 1e-6 of the quadrature, spectra within the
/// analog walk's errors).
pub const MAX_EXPONENT: f64 = 1000.0;

/// The largest refractive index the exact solver takes: Fresnel's reflectance is
/// computed from `eta^4`-sized products, which overflow near `1e77`; physical indices
/// are below 4.
pub const MAX_INDEX: f64 = 1e6;

/// Check that the exact solver handles `stack`: lobe exponents up to [`MAX_EXPONENT`],
/// refractive indices up to [`MAX_INDEX`] (the stack itself checks the rest). The
/// error names the stack's field, as `Stack::new` does.
pub fn check_stack(stack: &Stack) -> Result<()> {
    for (k, i) in stack.interfaces().iter().enumerate() {
        let field = |name: &str| format!("stack.interface[{}].{name}", k + 1);
        for (name, n) in [("n_above", i.n_above), ("n_below", i.n_below)] {
            if n > MAX_INDEX {
                return Err(Error::invalid(
                    &field(name),
                    n,
                    &format!("<= {MAX_INDEX:e} for the exact solver"),
                ));
            }
        }
        for (name, e) in [
            ("down_r", i.down_r),
            ("down_t", i.down_t),
            ("up_r", i.up_r),
            ("up_t", i.up_t),
        ] {
            if let Some(e) = e.filter(|&e| e > MAX_EXPONENT) {
                return Err(Error::invalid(
                    &field(name),
                    e,
                    &format!("a lobe exponent <= {MAX_EXPONENT} for the exact solver"),
                ));
            }
        }
    }
    Ok(())
}

/// The lobe exponents of `stacks` that perturb light staying in the leaf, each once: a
/// lobe on an outcome that leaves (the outer reflections, refractions out of the
/// leaf) changes nothing hemispherical, and the solver never tabulates it.
fn exponents<'a>(stacks: impl IntoIterator<Item = &'a Stack>) -> Vec<f64> {
    let mut out: Vec<f64> = Vec::new();
    for s in stacks {
        let last = s.len() - 1;
        for (k, i) in s.interfaces().iter().enumerate() {
            // Into the layer above (k > 0): down_r, up_t; below (k < last): down_t, up_r.
            let above = [i.down_r, i.up_t].map(|e| e.filter(|_| k > 0));
            let below = [i.down_t, i.up_r].map(|e| e.filter(|_| k < last));
            for e in above.into_iter().chain(below).flatten() {
                if !out.iter().any(|x| x.to_bits() == e.to_bits()) {
                    out.push(e);
                }
            }
        }
    }
    out
}

/// Values this close outside `[0, 1]`, or with `R + T` this close above 1, are
/// rounding (sums of thousands of products, then extrapolated) and are brought in; a
/// larger excess would be a bug and is left to show.
const ROUNDING: f64 = 1e-12;

/// The reported `(R, T, A)` from the extrapolated `(R, T)`: each in `[0, 1]` where it
/// left it by rounding, `R + T <= 1` likewise, and `A = 1 - R - T`.
fn finish(r: f64, t: f64) -> (f64, f64, f64) {
    let snap = |x: f64| {
        if x < 0.0 && x > -ROUNDING {
            0.0
        } else if x > 1.0 && x < 1.0 + ROUNDING {
            1.0
        } else {
            x
        }
    };
    let (mut r, mut t) = (snap(r), snap(t));
    let sum = r + t;
    if sum > 1.0 && sum < 1.0 + ROUNDING {
        r /= sum;
        t /= sum;
    }
    let a = 1.0 - r - t;
    (r, t, if a < 0.0 && a > -ROUNDING { 0.0 } else { a })
}

/// The smallest grid allowed (the coarsest of the three nested grids has 2 cells).
pub const MIN_GRID: usize = 8;

/// The largest grid allowed.
pub const MAX_GRID: usize = 256;

/// Check a grid size: a multiple of 4 (the three nested grids halve it twice) from
/// [`MIN_GRID`] to [`MAX_GRID`].
pub fn check_grid(n: usize) -> Result<usize> {
    if !(MIN_GRID..=MAX_GRID).contains(&n) || n & 3 != 0 {
        return Err(Error::invalid(
            "grid",
            n,
            &format!("a multiple of 4 from {MIN_GRID} to {MAX_GRID}"),
        ));
    }
    Ok(n)
}

/// Whether the exact solver treats `a` and `b` alike but for their absorption: the same
/// interfaces (refractive indices and lobes) and layers of the same kinds (absorbing
/// or clear, split and sieve alike), whatever the absorbing layers' thicknesses and
/// coefficients. The walk sees an absorbing layer only through its optical depth
/// `a t`, which is all the solver's losses hold.
pub fn same_geometry(a: &Stack, b: &Stack) -> bool {
    a.interfaces() == b.interfaces()
        && a.layers().len() == b.layers().len()
        && a.layers()
            .iter()
            .zip(b.layers())
            .all(|(x, y)| match (x, y) {
                (Layer::Clear, Layer::Clear) => true,
                (Layer::Absorbing(x), Layer::Absorbing(y)) => {
                    x.split == y.split && x.sieve == y.sieve
                }
                _ => false,
            })
}

/// The nested grids' count: `N`, `N/2`, `N/4` (see the module documentation).
const LEVELS: usize = 3;

/// A leaf's geometry prepared once at every wavelength of a spectrum, to solve many
/// absorptions on it: the operators of every interface, the clear layers eliminated,
/// the lobe kernels and the incident beam's sources where they do not depend on the
/// absorption, on the three nested grids. Look-up tables and inversions solve many
/// leaves that differ only in their absorbers (pigments, water, dry matter) and
/// thicknesses; each then costs only its wavelengths' eliminations of the absorbing
/// core ([`Prepared::spectrum`]), with exactly the values [`measure`] gives.
pub struct Prepared {
    wavelengths_nm: Vec<f64>,
    sides: Vec<Side>,
    incidence: Vec<(f64, f64)>,
    split_nodes: usize,
    /// The stacks the geometry was prepared from, one per wavelength.
    stacks: Vec<Stack>,
    /// The geometry group of each wavelength (consecutive wavelengths with the same
    /// geometry share one).
    group_of: Vec<usize>,
    /// Each group's geometries on the nested grids, finest first.
    nested: Vec<Vec<Geometry>>,
    /// Each group's values tabulated in the optical depth ([`Prepared::tabulate`]).
    tables: Option<Vec<DepthTable>>,
}

impl Prepared {
    /// The geometry of `leaf` at `wavelengths_nm`, measured on `sides` with light from
    /// `emitter`, on a grid of `grid` cells (`None`: the model's,
    /// [`Leaf::exact_settings`]).
    pub fn new(
        leaf: &Leaf,
        emitter: &Emitter,
        sides: &[Side],
        wavelengths_nm: &[f64],
        grid: Option<usize>,
        control: &Control,
    ) -> Result<Prepared> {
        let settings = leaf.exact_settings();
        let grid = check_grid(grid.unwrap_or(settings.grid))?;
        let stacks = control.install(|| leaf.stacks(wavelengths_nm))?;
        Prepared::of_stacks(
            stacks,
            wavelengths_nm,
            emitter,
            sides,
            grid,
            settings.split_nodes,
            control,
        )
    }

    /// The geometry of `stacks` (one per wavelength of `wavelengths_nm`), with
    /// `split_nodes` Gauss-Legendre nodes in a random split depth.
    pub fn of_stacks(
        stacks: Vec<Stack>,
        wavelengths_nm: &[f64],
        emitter: &Emitter,
        sides: &[Side],
        grid: usize,
        split_nodes: usize,
        control: &Control,
    ) -> Result<Prepared> {
        let grid = check_grid(grid)?;
        if sides.is_empty() {
            return Err(Error::invalid("side", "(none)", "adaxial, abaxial or both"));
        }
        if stacks.is_empty() || stacks.len() != wavelengths_nm.len() {
            return Err(Error::invalid(
                "wavelengths",
                wavelengths_nm.len(),
                &format!("one per stack, at least one ({} stacks)", stacks.len()),
            ));
        }
        if !(1..=quadrature::MAX_ORDER).contains(&split_nodes) {
            return Err(Error::invalid(
                "split_nodes",
                split_nodes,
                &format!("an integer from 1 to {}", quadrature::MAX_ORDER),
            ));
        }
        stacks.iter().try_for_each(check_stack)?;
        let incidence = incidence::rule(emitter);
        control.install(|| {
            // Consecutive wavelengths with the same geometry share one.
            let mut group_of = Vec::with_capacity(stacks.len());
            let mut reps: Vec<usize> = Vec::new();
            for (i, s) in stacks.iter().enumerate() {
                match reps.last() {
                    Some(&r) if same_geometry(&stacks[r], s) => {}
                    _ => reps.push(i),
                }
                group_of.push(reps.len() - 1);
            }
            // The lobe tables once each, then the geometries sharing them.
            let stop = || control.check_cancel().is_err();
            if !kernel::prepare(&exponents(reps.iter().map(|&r| &stacks[r])), &stop) {
                return Err(Error::Cancelled);
            }
            let kernels = Kernels::default();
            let (base, bisections) = (grid / 4, LEVELS as u32 - 1);
            let nested: Vec<Vec<Geometry>> = reps
                .par_iter()
                .map(|&r| {
                    control.check_cancel()?;
                    let stack = &stacks[r];
                    Geometry::nested(stack, base, bisections, sides, &incidence, &kernels, &stop)
                        .ok_or(Error::Cancelled)
                })
                .collect::<Result<_>>()?;
            Ok(Prepared {
                wavelengths_nm: wavelengths_nm.to_vec(),
                sides: sides.to_vec(),
                incidence,
                split_nodes,
                stacks,
                group_of,
                nested,
                tables: None,
            })
        })
    }

    /// Tabulate every geometry's values in its one absorbing layer's optical depth
    /// ([`depth`]), for [`Prepared::spectrum_tabulated`]: each node solved the first
    /// time a leaf needs it, once. `Ok(false)` (and no table) where a stack has not
    /// exactly one absorbing layer (ABM-U's two mesophylls).
    pub fn tabulate(&mut self) -> bool {
        if self.tables.is_some() {
            return true;
        }
        let reps: Vec<usize> = (0..self.nested.len())
            .map(|g| self.group_of.iter().position(|&x| x == g).expect("a group"))
            .collect();
        if reps
            .iter()
            .any(|&r| depth::single_depth(&self.stacks[r]).is_none())
        {
            return false;
        }
        let tables = reps
            .iter()
            .map(|&r| DepthTable::new(&self.stacks[r]).expect("one absorbing layer"))
            .collect();
        self.tables = Some(tables);
        true
    }

    /// Whether [`Prepared::tabulate`] made a table.
    pub fn is_tabulated(&self) -> bool {
        self.tables.is_some()
    }

    /// The spectrum of `leaf` as [`Prepared::spectrum`] gives it, but from the table
    /// of [`Prepared::tabulate`] where its optical depth is within the table's nodes
    /// (interpolated, within 3e-8 of the exact values and a tenth of their reported
    /// error, [`depth`]); solved exactly at
    /// other wavelengths, and at all without a table. Each wavelength is solved alone,
    /// on the calling thread: callers parallelise over leaves.
    pub fn spectrum_tabulated(&self, leaf: &Leaf, control: &Control) -> Result<Spectrum> {
        leaf.validate()?;
        let stacks = self
            .wavelengths_nm
            .iter()
            .map(|&w| leaf.stack_validated(w))
            .collect::<Result<Vec<Stack>>>()?;
        self.check_stacks(&stacks)?;
        let mut values = Vec::with_capacity(stacks.len());
        for (stack, &g) in stacks.iter().zip(&self.group_of) {
            let stop = || control.check_cancel().is_err();
            let ctx = depth::Solve {
                geos: &self.nested[g],
                sides: &self.sides,
                incidence: &self.incidence,
                split_nodes: self.split_nodes,
                stop: &stop,
            };
            let table = self.tables.as_ref().map(|t| &t[g]);
            let v = match table.and_then(|t| t.at(depth::single_depth(stack)?, &ctx)) {
                Some(v) => v,
                None => {
                    control.check_cancel()?;
                    self.solve_in_group(stack, g, &stop)?
                }
            };
            values.push(v);
        }
        control.check_cancel()?;
        Ok(extrapolated(&self.sides, &self.wavelengths_nm, &values))
    }

    /// The wavelengths, nm.
    pub fn wavelengths_nm(&self) -> &[f64] {
        &self.wavelengths_nm
    }

    /// The spectrum of `leaf`, which must have the prepared geometry at every
    /// wavelength ([`same_geometry`]: the same model, refractive indices and lobes;
    /// absorbers and thicknesses free), extrapolated with its error estimates as
    /// [`measure`] gives it.
    pub fn spectrum(&self, leaf: &Leaf, control: &Control) -> Result<Spectrum> {
        let stacks = control.install(|| leaf.stacks(&self.wavelengths_nm))?;
        self.spectrum_of_stacks(&stacks, control)
    }

    /// The spectrum of `stacks`, one per wavelength, each with the prepared geometry.
    pub fn spectrum_of_stacks(&self, stacks: &[Stack], control: &Control) -> Result<Spectrum> {
        self.check_stacks(stacks)?;
        let values = control.install(|| {
            stacks
                .par_iter()
                .zip(&self.group_of)
                .map(|(stack, &g)| {
                    let stop = || control.check_cancel().is_err();
                    self.solve_in_group(stack, g, &stop)
                })
                .collect::<Result<Vec<Vec<Values>>>>()
        })?;
        Ok(extrapolated(&self.sides, &self.wavelengths_nm, &values))
    }

    /// The values of `stack` solved afresh on geometry group `g`'s nested grids.
    fn solve_in_group(
        &self,
        stack: &Stack,
        g: usize,
        stop: &dyn Fn() -> bool,
    ) -> Result<Vec<Values>> {
        solve_one(
            stack,
            &self.nested[g],
            &self.sides,
            &self.incidence,
            self.split_nodes,
            stop,
        )
        .ok_or(Error::Cancelled)
    }

    /// Check that `stacks` are one per prepared wavelength, each with its geometry.
    fn check_stacks(&self, stacks: &[Stack]) -> Result<()> {
        if stacks.len() != self.stacks.len() {
            return Err(Error::invalid(
                "stacks",
                stacks.len(),
                &format!("one per prepared wavelength ({})", self.stacks.len()),
            ));
        }
        for (i, (s, p)) in stacks.iter().zip(&self.stacks).enumerate() {
            if !same_geometry(s, p) {
                return Err(Error::invalid(
                    "leaf",
                    format!("its stack at {} nm", self.wavelengths_nm[i]),
                    "the prepared geometry (the same model, refractive indices and lobes; \
                     absorbers and thicknesses may differ)",
                ));
            }
        }
        Ok(())
    }
}

/// The spectrum of `values` (per wavelength, per nested grid finest first, per side):
/// extrapolated from the three grids, with the change between the two finer grids as
/// the standard errors (see the module documentation).
fn extrapolated(sides: &[Side], wavelengths_nm: &[f64], values: &[Vec<Values>]) -> Spectrum {
    let nw = wavelengths_nm.len();
    let sides = sides
        .iter()
        .enumerate()
        .map(|(si, &side)| {
            let mut s = SideSpectrum {
                side,
                wavelength_nm: wavelengths_nm.to_vec(),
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
            for v in values {
                let ((r, t), (rm, tm), (rc, tc)) = (v[0][si], v[1][si], v[2][si]);
                // Richardson extrapolation of the h^2 and h^3 terms; the larger change
                // between the two finer grids is the (conservative) error estimate of
                // all three values (one of R and T alone can pass through zero).
                let rx = r + (11.0 * (r - rm) - (rm - rc)) / 21.0;
                let tx = t + (11.0 * (t - tm) - (tm - tc)) / 21.0;
                let e = (r - rm).abs().max((t - tm).abs());
                let (rx, tx, ax) = finish(rx, tx);
                s.reflectance.push(rx);
                s.reflectance_se.push(e);
                s.transmittance.push(tx);
                s.transmittance_se.push(e);
                s.absorptance.push(ax);
                s.absorptance_se.push(e);
            }
            s
        })
        .collect();
    Spectrum { sides }
}

/// Measure `leaf` with the exact solver on the three nested grids of `request.grid`
/// cells (default the model's, [`Leaf::exact_settings`]), extrapolated, with the change
/// between the two finer grids as the standard errors (see the module documentation).
pub fn measure(
    emitter: &Emitter,
    leaf: &Leaf,
    request: &Request,
    control: &Control,
) -> Result<Spectrum> {
    request.validate()?;
    let settings = leaf.exact_settings();
    let grid = check_grid(request.grid.unwrap_or(settings.grid))?;
    let stacks = control.install(|| leaf.stacks(&request.wavelengths_nm))?;
    let prepared = Prepared::of_stacks(
        stacks,
        &request.wavelengths_nm,
        emitter,
        &request.sides,
        grid,
        settings.split_nodes,
        control,
    )?;
    prepared.spectrum_of_stacks(&prepared.stacks, control)
}

/// Reflectance and transmittance of one stack for light entering with cosine `mu0`
/// on `side`, on a grid of about `n` cells (the layer grids of `n / 2` cells halved,
/// for even `n`; no error estimate, no extrapolation), with `split_nodes`
/// Gauss-Legendre nodes in a random split depth: for tests and studies.
pub fn collimated(stack: &Stack, side: Side, mu0: f64, n: usize, split_nodes: usize) -> (f64, f64) {
    let incidence = [(mu0, 1.0)];
    let (base, bisections) = if n & 1 == 0 { (n / 2, 1) } else { (n, 0) };
    let never = || false;
    let kernels = Kernels::default();
    let geo = Geometry::nested(
        stack,
        base,
        bisections,
        &[side],
        &incidence,
        &kernels,
        &never,
    )
    .expect("not stopped");
    solve_one(stack, &geo[..1], &[side], &incidence, split_nodes, &never).expect("not stopped")[0]
        [0]
}
