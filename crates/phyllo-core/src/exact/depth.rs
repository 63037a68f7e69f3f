//! A geometry's reflectance and transmittance as functions of one optical depth,
//! tabulated once and interpolated: the exact solver for look-up tables.
//!
//! Where a stack has a single absorbing layer (abm97's mesophyll, ABM-B's), the solver
//! sees the absorption only through that layer's optical depth `tau = a t`
//! ([`super::geometry`]'s losses are Gauss-Legendre averages of `exp(-tau s / mu)`,
//! entire functions of `tau`), so at a fixed geometry each nested grid's `R` and `T`
//! are smooth functions `F(tau)`. The table holds them at the nodes
//!
//! ```text
//! tau_i = exp(U0 + i H),   i = 0 .. NODES-1
//! ```
//!
//! (`U0 = ln 1e-6`, `H = 1/32`, up to `tau ~ 1.8e3`), and a leaf's value at `tau` is the
//! four-point Lagrange interpolation in `u = ln tau` of each grid's values, then
//! extrapolated as a fresh solve is (`extrapolated` in `mod.rs`). The interpolation's
//! error, `|F''''| H^4 3/128` at most, is measured against fresh solves on the abm97,
//! abm97-reduced and ABM-B presets with optical depths from a hundredth to a hundred
//! times theirs (`tests/exact.rs`): at most 1e-8, and at most a tenth of the solver's
//! own reported error (typically a thousandth; the tenth only where a nearly opaque
//! leaf's reported error falls to 1e-9). A depth outside the nodes' inner span is
//! solved exactly.
//! A node is solved the first time a depth between its neighbours is asked for, so a
//! table costs only the span of depths a set of leaves reaches (a look-up table's
//! pigments and thicknesses over a decade: about a hundred nodes of the 683). The
//! nodes never depend on the leaves asked for, so a value depends on its leaf
//! alone: the same bits in any batch, chunk, order or thread count.

use super::geometry::{solve_one, Geometry, Values};
use crate::source::Side;
use crate::stack::{Layer, Stack};
use std::sync::OnceLock;

/// `ln` of the first node's optical depth.
const U0: f64 = -13.815_510_557_964_274; // ln(1e-6)

/// The nodes' spacing in `ln tau`.
const H: f64 = 1.0 / 32.0;

/// The nodes per geometry: `tau` from 1e-6 to about 1.8e3.
pub(super) const NODES: usize = 683;

/// The optical depth of the one absorbing layer of `stack`, or `None` when it has
/// none or several.
pub(super) fn single_depth(stack: &Stack) -> Option<f64> {
    let mut depth = None;
    for l in stack.layers() {
        if let Layer::Absorbing(a) = l {
            if depth.is_some() {
                return None;
            }
            depth = Some(a.absorption_per_cm * a.thickness_cm);
        }
    }
    depth
}

/// The optical depth of node `i`.
fn node(i: usize) -> f64 {
    (U0 + H * i as f64).exp()
}

/// One geometry's values at the nodes, each solved the first time a depth near it is
/// asked for (the nodes are fixed, so a value never depends on which leaves came
/// first): per node, per nested grid, per side.
pub(super) struct DepthTable {
    /// The geometry's stack, whose one absorbing layer each node re-sets.
    stack: Stack,
    values: Vec<OnceLock<Vec<Values>>>,
}

impl DepthTable {
    /// The (empty) table of `stack`'s geometry; `None` where `stack` has not one
    /// absorbing layer.
    pub(super) fn new(stack: &Stack) -> Option<DepthTable> {
        single_depth(stack)?;
        Some(DepthTable {
            stack: stack.clone(),
            values: (0..NODES).map(|_| OnceLock::new()).collect(),
        })
    }

    /// Node `i`'s values on `ctx.geos` (the geometry's nested grids, finest first):
    /// the stack's absorbing layer at the node's optical depth (its thickness kept,
    /// its coefficient `tau / t`), solved once. `None` if `stop` said so.
    fn node_values(&self, i: usize, ctx: &Solve) -> Option<&Vec<Values>> {
        if let Some(v) = self.values[i].get() {
            return Some(v);
        }
        // Not under the lock: a stopped solve leaves the node empty, and two threads
        // solving the same node at once find the same values.
        let tau = node(i);
        let s = self
            .stack
            .with_absorption(|_, a| tau / a.thickness_cm)
            .ok()?;
        let v = solve_one(
            &s,
            ctx.geos,
            ctx.sides,
            ctx.incidence,
            ctx.split_nodes,
            ctx.stop,
        )?;
        Some(self.values[i].get_or_init(|| v))
    }

    /// The values at optical depth `tau` by four-point Lagrange interpolation in
    /// `ln tau`, or `None` outside the nodes' inner span (the first and last
    /// intervals excluded) or if stopped.
    pub(super) fn at(&self, tau: f64, ctx: &Solve) -> Option<Vec<Values>> {
        if tau.is_nan() || tau <= 0.0 {
            return None;
        }
        let x = (tau.ln() - U0) / H;
        let i = x.floor();
        if !(1.0..=(NODES - 3) as f64).contains(&i) {
            return None;
        }
        let f = x - i;
        let i = i as usize;
        // Lagrange weights on the nodes i-1, i, i+1, i+2 at i + f.
        let w = [
            -f * (f - 1.0) * (f - 2.0) / 6.0,
            (f + 1.0) * (f - 1.0) * (f - 2.0) / 2.0,
            -(f + 1.0) * f * (f - 2.0) / 2.0,
            (f + 1.0) * f * (f - 1.0) / 6.0,
        ];
        let nodes = [
            self.node_values(i - 1, ctx)?,
            self.node_values(i, ctx)?,
            self.node_values(i + 1, ctx)?,
            self.node_values(i + 2, ctx)?,
        ];
        Some(interpolate(&w, &nodes))
    }
}

/// `sum_k w[k] nodes[k]`, value by value.
fn interpolate(w: &[f64; 4], nodes: &[&Vec<Values>; 4]) -> Vec<Values> {
    nodes[0]
        .iter()
        .enumerate()
        .map(|(l, level)| {
            (0..level.len())
                .map(|s| {
                    let (mut r, mut t) = (0.0, 0.0);
                    for (wk, n) in w.iter().zip(nodes) {
                        r += wk * n[l][s].0;
                        t += wk * n[l][s].1;
                    }
                    (r, t)
                })
                .collect()
        })
        .collect()
}

/// What solving a node needs: the geometry on its nested grids and the measurement.
pub(super) struct Solve<'a> {
    pub geos: &'a [Geometry],
    pub sides: &'a [Side],
    pub incidence: &'a [(f64, f64)],
    pub split_nodes: usize,
    pub stop: &'a dyn Fn() -> bool,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_nodes_span_one_micro_to_a_thousand_optical_depths() {
        assert!((node(0) - 1e-6).abs() < 1e-18);
        assert!(node(NODES - 1) > 1.0e3 && node(NODES - 1) < 2.0e3);
    }

    #[test]
    fn cubic_interpolation_is_exact_for_cubics_in_ln_tau() {
        let cubic = |u: f64| 0.3 + 0.1 * u - 0.02 * u * u + 0.001 * u * u * u;
        for tau in [1e-5, 3.3e-3, 0.7, 12.0, 500.0] {
            let x = (f64::ln(tau) - U0) / H;
            let i = x.floor();
            let f = x - i;
            let w = [
                -f * (f - 1.0) * (f - 2.0) / 6.0,
                (f + 1.0) * (f - 1.0) * (f - 2.0) / 2.0,
                -(f + 1.0) * f * (f - 2.0) / 2.0,
                (f + 1.0) * f * (f - 1.0) / 6.0,
            ];
            let at = |k: f64| {
                let u = U0 + H * (i + k);
                vec![vec![(cubic(u), 1.0 - cubic(u))]]
            };
            let n = [at(-1.0), at(0.0), at(1.0), at(2.0)];
            let v = interpolate(&w, &[&n[0], &n[1], &n[2], &n[3]])[0][0];
            let want = cubic(tau.ln());
            assert!((v.0 - want).abs() < 1e-12, "{tau}: {v:?} vs {want}");
        }
    }
}
