//! One geometry (a stack less its absorption coefficients) on the nested grids, and
//! one wavelength's absorption solved on it.
//!
//! A `Geometry` holds what every wavelength and leaf sharing it reuses: the
//! operators of every interface ([`super::transfer`]), the clear layers outside the
//! absorbing ones eliminated ([`super::chain::Reduced`]), the incident beam's sources
//! where it meets a lobe before any absorbing layer ([`super::specular`]). Only the
//! finest grid is integrated; each coarser one sums the finer one's cells.
//! `solve_one` then averages one stack's losses ([`super::loss`]) over the split
//! depth and eliminates its absorbing core on every grid, both sides at once.

use super::chain::{self, Reduced, Sources};
use super::kernel::{GridLobe, Kernels};
use super::loss::{Loss, Slants};
use super::quadrature::gauss_legendre;
use super::specular;
use super::transfer::Operators;
use crate::beer;
use crate::source::Side;
use crate::stack::{Absorbing, Layer, Stack};

/// Reflectance and transmittance of each requested side at one wavelength.
pub(super) type Values = Vec<(f64, f64)>;

/// Everything about a geometry (the stack less its absorption coefficients) on one
/// grid that every wavelength sharing it reuses.
pub(super) struct Geometry {
    ops: Operators,
    reduced: Reduced,
    /// The cell masses of the beam's lobes on the grid layers, by `(exponent, grid
    /// layer)`.
    lobes: Lobes,
    /// The core sources of each side, when they do not depend on the absorption.
    sources: Vec<Option<Sources>>,
    /// The slants of every absorbing layer of the stack on its grid (`None`: clear or
    /// collapsed; on the finest grid only, the coarser ones merging its losses).
    slants: Vec<Option<Slants>>,
}

impl Geometry {
    /// The geometries of `stack` on the nested grids of about `base` cells halved
    /// `bisections` times, then once fewer, down to `base`: finest first. Only the
    /// finest grids are integrated; each coarser set of operators and beam sources sums
    /// the finer one's cell by cell. `None` if `stop` says so (checked before each face
    /// and each grid's elimination).
    pub(super) fn nested(
        stack: &Stack,
        base: usize,
        bisections: u32,
        sides: &[Side],
        incidence: &[(f64, f64)],
        kernels: &Kernels,
        stop: &dyn Fn() -> bool,
    ) -> Option<Vec<Geometry>> {
        let mut ops = Operators::new(stack, base, bisections, kernels, stop)?;
        let mut slants: Vec<Option<Slants>> = stack
            .layers()
            .iter()
            .zip(&ops.layer_map)
            .map(|(l, m)| match (l, m) {
                (Layer::Absorbing(a), Some(g)) => Some(Slants::new(&ops.grids()[*g], a.sieve)),
                _ => None,
            })
            .collect();
        let all = layer_losses(stack, 0.5, &ops, None);
        let absorbing: Vec<bool> = ops
            .grid_losses(all.clone())
            .iter()
            .map(Option::is_some)
            .collect();
        let mut lobes = Lobes::new();
        let mut beams: Vec<(Sources, bool)> = sides
            .iter()
            .map(|&side| beam(&ops, &mut lobes, stack, &all, side, incidence))
            .collect();
        let mut out = Vec::with_capacity(bisections as usize + 1);
        for level in 0..=bisections {
            if stop() {
                return None;
            }
            let next = (level < bisections).then(|| {
                let b: Vec<(Sources, bool)> =
                    beams.iter().map(|(s, d)| (s.coarsened(), *d)).collect();
                (ops.coarsened(), b)
            });
            let reduced = Reduced::new(&mut ops.junctions, &absorbing);
            // The beam's sources once, for all wavelengths, where they can be.
            let sources = beams
                .iter()
                .map(|(src, depends)| (!depends).then(|| reduced.sources(&ops.junctions, src)))
                .collect();
            out.push(Geometry {
                ops,
                reduced,
                lobes: std::mem::take(&mut lobes),
                sources,
                slants: std::mem::take(&mut slants),
            });
            match next {
                Some((o, b)) => {
                    ops = o;
                    beams = b;
                }
                None => break,
            }
        }
        Some(out)
    }
}

/// Lobes' cell masses by `(exponent, grid layer)`.
type Lobes = Vec<((u64, usize), GridLobe)>;

/// The sources on every grid layer of `ops` of the beam entering on `side` by the
/// `incidence` rule, and whether they depend on `losses`.
pub(super) fn beam(
    ops: &Operators,
    lobes: &mut Lobes,
    stack: &Stack,
    losses: &[Option<Loss>],
    side: Side,
    incidence: &[(f64, f64)],
) -> (Sources, bool) {
    let from_top = side == Side::Adaxial;
    let mut src = Sources::new(ops.grids());
    let mut depends = false;
    let mut masses = |e: f64, mu: f64, g: usize, out: &mut [f64]| {
        let key = (e.to_bits(), g);
        let i = match lobes.iter().position(|(k, _)| *k == key) {
            Some(i) => i,
            None => {
                lobes.push((key, GridLobe::new(e, &ops.grids()[g])));
                lobes.len() - 1
            }
        };
        lobes[i].1.masses(mu, out);
    };
    for &(mu0, wq) in incidence {
        depends |= specular::specular(stack, losses, ops, mu0, from_top, wq, &mut src, &mut masses);
    }
    (src, depends)
}

/// The absorbing layers of `stack` for split depth `p` (`None` = clear), every layer,
/// on its grid (collapsed layers are clear).
pub fn losses(stack: &Stack, p: f64, ops: &Operators) -> Vec<Option<Loss>> {
    stack
        .layers()
        .iter()
        .zip(&ops.layer_map)
        .map(|(l, m)| match (l, m) {
            (Layer::Absorbing(a), Some(g)) => {
                Some(Loss::new(depth(a, p), a.sieve, &ops.grids()[*g]))
            }
            _ => None,
        })
        .collect()
}

/// The optical depth `a t s` of the share `s` of layer `a` crossed at split depth `p`.
fn depth(a: &Absorbing, p: f64) -> f64 {
    a.absorption_per_cm * (a.thickness_cm * beer::share(a.split.coefficient(), p))
}

/// [`losses`] from the layers' `slants` (a geometry's), or at single cosines only
/// without them.
fn layer_losses(
    stack: &Stack,
    p: f64,
    ops: &Operators,
    slants: Option<&[Option<Slants>]>,
) -> Vec<Option<Loss>> {
    stack
        .layers()
        .iter()
        .zip(&ops.layer_map)
        .enumerate()
        .map(|(k, (l, m))| match (l, m) {
            (Layer::Absorbing(a), Some(_)) => Some(match slants {
                Some(s) => Loss::on(depth(a, p), s[k].as_ref().expect("absorbing")),
                None => Loss::point(depth(a, p), a.sieve),
            }),
            _ => None,
        })
        .collect()
}

/// One wavelength on each of the nested `geos` (finest first): average over the split
/// depth, both sides from one elimination. The survival's cell averages of each
/// coarser grid are those of the finer one merged. `None` if `stop` says so (checked
/// before each grid of each split depth).
pub(super) fn solve_one(
    stack: &Stack,
    geos: &[Geometry],
    sides: &[Side],
    incidence: &[(f64, f64)],
    split_nodes: usize,
    stop: &dyn Fn() -> bool,
) -> Option<Vec<Values>> {
    let split: Vec<(f64, f64)> = if stack.has_split {
        let (x, w) = gauss_legendre(split_nodes);
        x.iter().copied().zip(w.iter().copied()).collect()
    } else {
        vec![(0.5, 1.0)]
    };
    let mut out = vec![vec![(0.0, 0.0); sides.len()]; geos.len()];
    let mut lobes: Vec<Option<Lobes>> = vec![None; geos.len()];
    for (p, wp) in split {
        let finest = &geos[0];
        let mut grid =
            finest
                .ops
                .grid_losses(layer_losses(stack, p, &finest.ops, Some(&finest.slants)));
        for (l, geo) in geos.iter().enumerate() {
            if stop() {
                return None;
            }
            if l > 0 {
                grid = grid
                    .iter()
                    .map(|x| x.as_ref().map(Loss::coarsened))
                    .collect();
            }
            let core = &geo.reduced.ops;
            let losses = &grid[geo.reduced.core.clone()];
            let sweep = chain::sweep(core, losses);
            for ((side, o), cached) in sides.iter().zip(out[l].iter_mut()).zip(&geo.sources) {
                let computed;
                let src = match cached {
                    Some(s) => s,
                    None => {
                        // The beam crosses absorbing layers: its sources at this
                        // wavelength.
                        let lobes = lobes[l].get_or_insert_with(|| geo.lobes.clone());
                        let all = layer_losses(stack, p, &geo.ops, None);
                        let (full, _) = beam(&geo.ops, lobes, stack, &all, *side, incidence);
                        computed = geo.reduced.sources(&geo.ops.junctions, &full);
                        &computed
                    }
                };
                let (top, bottom) = chain::respond(core, &sweep, losses, src);
                let (r, t) = if *side == Side::Adaxial {
                    (top, bottom)
                } else {
                    (bottom, top)
                };
                o.0 += wp * r;
                o.1 += wp * t;
            }
        }
    }
    Some(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::presets;

    #[test]
    fn eliminating_the_clear_layers_once_changes_nothing() {
        // ABM-B: clear layers above and below one mesophyll; ABM-U: around two
        // mesophylls and the air gap between them.
        for (name, w, p) in [("soybean-0219", 1450.0, 0.5), ("corn-0141", 800.0, 0.3)] {
            let stack = presets::preset(name).unwrap().stack(w).unwrap();
            let ops = Operators::new(&stack, 8, 1, &Kernels::default(), &|| false).unwrap();
            let all = losses(&stack, p, &ops);
            let grid = ops.grid_losses(all.clone());
            let absorbing: Vec<bool> = grid.iter().map(Option::is_some).collect();
            let mut full = ops.junctions.clone();
            let reduced = Reduced::new(&mut full, &absorbing);
            let whole = Reduced::new(&mut ops.junctions.clone(), &vec![true; absorbing.len()]);
            assert!(reduced.core.len() < whole.core.len(), "{name}");
            for side in [Side::Adaxial, Side::Abaxial] {
                let incidence = [(0.95, 0.6), (0.5, 0.4)];
                let (src, depends) = beam(&ops, &mut Lobes::new(), &stack, &all, side, &incidence);
                assert!(
                    !depends,
                    "{name}: the beam meets a lobe before the mesophyll"
                );
                let [a, b] = [&reduced, &whole].map(|r| {
                    let l = grid[r.core.clone()].to_vec();
                    let sweep = chain::sweep(&r.ops, &l);
                    chain::respond(&r.ops, &sweep, &l, &r.sources(&full, &src))
                });
                assert!(
                    (a.0 - b.0).abs() < 1e-13 && (a.1 - b.1).abs() < 1e-13,
                    "{name} {side:?}: {a:?} vs {b:?}"
                );
                assert!(a.0 > 0.01 && a.1 > 0.01, "{name} {side:?}: {a:?}");
            }
        }
    }
}
