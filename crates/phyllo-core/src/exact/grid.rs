//! Grids of direction cosines: the cells a layer's light is tallied in, their density
//! models, and what shapes them.
//!
//! The state of a ray between two interfaces is the cell of its `mu` in the grid of
//! the layer it is in: the mass of a distribution over `mu`, modelled within each cell
//! as uniform in a variable `v` of the cell. Each layer's grid covers `[0, 1]` with
//! about `N` cells (`N` equal cells in `mu` where nothing else shapes it), placed
//! where the layer's light changes:
//!
//! - light refracted without a lobe from a less dense medium (index ratio `eta < 1`)
//!   fills `mu >= sqrt(1 - eta^2)` with a density that grows like
//!   `1 / sqrt(mu - sqrt(1 - eta^2))` at that *grazing edge*, but is smooth in the
//!   cosine it had in the medium it came from, `v = sqrt(1 - (1 - mu^2) / eta^2)`. So
//!   above each grazing edge the cells are uniform in that `v` (and modelled uniform in
//!   it); below the lowest, uniform in `mu`. Treating such light as uniform in `mu`
//!   would misplace it at first order in the cell size, and light that entered a dense
//!   layer from air would partly be totally reflected on its way back.
//! - cells are also split at *cuts*: the critical cosines of the interfaces the
//!   layer's rays meet, and the images of the edges and cuts of layers whose light
//!   reaches this one unperturbed ([`edges`]).
//!
//! The finer grids of the solver's nested sequence ([`Grid::bisected`]) halve every
//! cell in its own variable, keeping every boundary, so that all of them resolve the
//! same edges and cuts alike (see the module documentation of `exact`).
//!
//! Cell averages of functions with square-root ends or kinks (`cell_averages`,
//! `ends_absorbed`) integrate in each cell's own variable after a substitution that
//! absorbs the square roots.

use super::quadrature::gauss_legendre;
use crate::fresnel::fresnel;
use crate::snell;
use crate::stack::Stack;
use std::f64::consts::PI;

/// The variable in which a cell's density is modelled as uniform.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Var {
    /// `v = mu`.
    Mu,
    /// The cosine `v` in a less dense medium the light was refracted from, unperturbed,
    /// with index ratio `eta < 1`, above the grazing `edge` where `v = 0`. Snell's law
    /// `v^2 = 1 - (1 - mu^2) / eta^2` with `edge^2 = 1 - eta^2`, written about the edge,
    /// `v = sqrt(mu^2 - edge^2) / eta`, so that the edge maps to 0 exactly: by Snell's
    /// law as written, the rounding of `1 - (1 - edge^2) / eta^2` would come out of
    /// the square root as a cosine of about 1e-8.
    Source { eta: f64, edge: f64 },
}

impl Var {
    /// `v(mu)`.
    #[inline]
    pub fn v(self, mu: f64) -> f64 {
        match self {
            Var::Mu => mu,
            Var::Source { eta, edge } => ((mu - edge) * (mu + edge)).max(0.0).sqrt() / eta,
        }
    }

    /// `mu(v)`.
    #[inline]
    pub fn mu(self, v: f64) -> f64 {
        match self {
            Var::Mu => v,
            Var::Source { eta, edge } => (edge * edge + eta * eta * (v * v)).sqrt().min(1.0),
        }
    }
}

/// A grid of cells on `[0, 1]` in the direction cosine `mu`, each with its density
/// model.
#[derive(Debug, Clone, PartialEq)]
pub struct Grid {
    bounds: Vec<f64>,
    var: Vec<Var>,
}

/// Cells narrower than this are not made.
const MIN_WIDTH: f64 = 1e-9;

impl Grid {
    /// `n` cells of equal width in `mu`.
    pub fn uniform(n: usize) -> Grid {
        Grid {
            bounds: (0..=n).map(|i| i as f64 / n as f64).collect(),
            var: vec![Var::Mu; n],
        }
    }

    /// A layer's grid of about `n` cells: cells uniform in the source cosine above each
    /// grazing edge `(edge, eta)`, uniform in `mu` below the lowest, no wider than about
    /// `1/n`, then split at `cuts`.
    pub fn layer(n: usize, grazing: &[(f64, f64)], cuts: &[f64]) -> Grid {
        let h = 1.0 / n as f64;
        let mut g: Vec<(f64, f64)> = grazing
            .iter()
            .copied()
            .filter(|&(e, eta)| e > MIN_WIDTH && e < 1.0 - MIN_WIDTH && eta < 1.0)
            .collect();
        g.sort_by(|a, b| b.0.total_cmp(&a.0));
        g.dedup_by(|a, b| (a.0 - b.0).abs() < 1e-12);
        let mut bounds = Vec::new();
        let mut var = Vec::new();
        let mut top = 1.0;
        let mut regions: Vec<(f64, f64, Var)> = Vec::new();
        for &(e, eta) in &g {
            if top - e > MIN_WIDTH {
                regions.push((e, top, Var::Source { eta, edge: e }));
            }
            top = e;
        }
        regions.push((0.0, top, Var::Mu));
        for &(a, b, v) in regions.iter().rev() {
            let (va, vb) = (v.v(a), v.v(b));
            // Cells uniform in v; enough of them that none is much wider than h in mu
            // (dmu/dv is largest at the top of the region).
            let widest = match v {
                Var::Mu => 1.0,
                Var::Source { eta, .. } => eta * eta * vb / b.max(MIN_WIDTH),
            };
            let k = ((b - a) / h)
                .round()
                .max(((vb - va) * widest / (1.25 * h)).ceil())
                .max(1.0) as usize;
            for i in 0..k {
                bounds.push(if i == 0 {
                    a
                } else {
                    v.mu(va + (vb - va) * i as f64 / k as f64)
                });
                var.push(v);
            }
        }
        bounds.push(1.0);
        for &c in cuts {
            if c <= MIN_WIDTH || c >= 1.0 - MIN_WIDTH {
                continue;
            }
            let i = bounds.partition_point(|&b| b <= c).clamp(1, var.len()) - 1;
            if c - bounds[i] > MIN_WIDTH && bounds[i + 1] - c > MIN_WIDTH {
                bounds.insert(i + 1, c);
                var.insert(i + 1, var[i]);
            }
        }
        Grid { bounds, var }
    }

    /// Every cell halved in its own variable: the finer grid of a nested pair (see the
    /// module documentation).
    pub fn bisected(&self) -> Grid {
        let mut bounds = Vec::with_capacity(2 * self.n() + 1);
        let mut var = Vec::with_capacity(2 * self.n());
        for i in 0..self.n() {
            let v = self.var[i];
            let (a, b) = (v.v(self.bounds[i]), v.v(self.bounds[i + 1]));
            bounds.push(self.bounds[i]);
            bounds.push(v.mu(0.5 * (a + b)));
            var.push(v);
            var.push(v);
        }
        bounds.push(1.0);
        Grid { bounds, var }
    }

    /// The grid [`Grid::bisected`] came from: every other boundary (`n` even).
    pub fn coarsened(&self) -> Grid {
        debug_assert!(self.n() & 1 == 0, "a bisected grid");
        Grid {
            bounds: self.bounds.iter().copied().step_by(2).collect(),
            var: self.var.iter().copied().step_by(2).collect(),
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

    /// The boundaries, from 0 to 1.
    #[inline]
    pub fn bounds(&self) -> &[f64] {
        &self.bounds
    }

    /// Width of cell `i` in `mu`.
    #[inline]
    pub fn width(&self, i: usize) -> f64 {
        self.bounds[i + 1] - self.bounds[i]
    }

    /// The grid as integers, for hashing: the boundaries' bits, then each cell's model.
    pub fn key(&self) -> Vec<u64> {
        self.bounds
            .iter()
            .map(|b| b.to_bits())
            .chain(self.var.iter().flat_map(|v| match v {
                Var::Mu => [0, 0],
                Var::Source { eta, edge } => [eta.to_bits(), edge.to_bits()],
            }))
            .collect()
    }

    /// The density model of cell `i`.
    #[inline]
    pub fn var(&self, i: usize) -> Var {
        self.var[i]
    }
}

/// Gauss-Legendre points per interval of the substituted rule ([`ends_absorbed`]).
const SUBSTITUTED_POINTS: usize = 6;

/// Cell averages of `f` on `grid` by each cell's density model, each cell split at
/// `kinks` and integrated in `v` with Gauss-Legendre after the substitution
/// `x = a + (b - a)(1 - cos(pi t))/2`, which absorbs square roots at the ends of each
/// piece.
pub(super) fn cell_averages(grid: &Grid, kinks: &[f64], f: impl Fn(f64) -> f64) -> Vec<f64> {
    (0..grid.n())
        .map(|j| {
            let v = grid.var(j);
            let (lo, hi) = (grid.bound(j), grid.bound(j + 1));
            let mut cuts = vec![lo, hi];
            cuts.extend(kinks.iter().copied().filter(|&k| k > lo && k < hi));
            cuts.sort_by(f64::total_cmp);
            let mut s = 0.0;
            for c in cuts.windows(2) {
                s += ends_absorbed(v.v(c[0]), v.v(c[1]), |x| f(v.mu(x)));
            }
            s / (v.v(hi) - v.v(lo))
        })
        .collect()
}

/// `int_a^b g(x) dx` by Gauss-Legendre in `t` after `x = a + (b - a)(1 - cos(pi t))/2`.
#[inline]
pub(super) fn ends_absorbed(a: f64, b: f64, g: impl Fn(f64) -> f64) -> f64 {
    let (x, w) = substituted_rule();
    let mut s = 0.0;
    for (xi, wi) in x.iter().zip(w) {
        s += wi * g(a + (b - a) * xi);
    }
    s * (b - a)
}

/// The nodes `(1 - cos(pi t))/2` and weights `w (pi/2) sin(pi t)` of the substituted
/// Gauss-Legendre rule on `[0, 1]`.
fn substituted_rule() -> &'static ([f64; SUBSTITUTED_POINTS], [f64; SUBSTITUTED_POINTS]) {
    static RULE: std::sync::OnceLock<([f64; SUBSTITUTED_POINTS], [f64; SUBSTITUTED_POINTS])> =
        std::sync::OnceLock::new();
    RULE.get_or_init(|| {
        let (x, w) = gauss_legendre(SUBSTITUTED_POINTS);
        let mut nodes = [0.0; SUBSTITUTED_POINTS];
        let mut weights = [0.0; SUBSTITUTED_POINTS];
        for i in 0..SUBSTITUTED_POINTS {
            let (st, ct) = (PI * x[i]).sin_cos();
            nodes[i] = 0.5 * (1.0 - ct);
            weights[i] = w[i] * 0.5 * PI * st;
        }
        (nodes, weights)
    })
}

/// Most grazing edges and cuts kept per layer.
const MAX_EDGES: usize = 24;

/// Images of edges and cuts below this cosine are grazing, not a place where light
/// changes: a cosine that refracts to exactly 0 (a face's critical cosine seen through
/// that face) comes out of `sqrt(1 - sin^2 t)` as the square root of a rounding error,
/// about 1e-8.
const GRAZING_IMAGE: f64 = 1e-6;

/// What shapes one layer's grid: grazing edges `(edge, eta)` and cuts.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Edges {
    /// Where light refracted unperturbed from a less dense medium (index ratio `eta`
    /// from it) begins.
    pub grazing: Vec<(f64, f64)>,
    /// Critical cosines and the images of other layers' edges and cuts.
    pub cuts: Vec<f64>,
}

fn push(v: &mut Vec<f64>, e: f64) -> bool {
    if e > 0.0 && e < 1.0 && v.len() < MAX_EDGES && v.iter().all(|x| (x - e).abs() > 1e-12) {
        v.push(e);
        true
    } else {
        false
    }
}

/// The edges of every layer of `stack` (see the module documentation): the critical
/// cosines of the two faces its rays meet as cuts, and, through every refraction
/// without a lobe into it, the grazing edge of a less dense medium and the images of
/// the source layer's grazing edges and cuts (followed until nothing changes).
pub fn edges(stack: &Stack) -> Vec<Edges> {
    let layers = stack.len() - 1;
    let mut edges: Vec<Edges> = vec![Edges::default(); layers];
    for (l, e) in edges.iter_mut().enumerate() {
        // Rays in layer l meet interface l+1 going down and interface l going up.
        for f in [&stack.down[l + 1], &stack.up[l]] {
            if let Some(c) = snell::critical_cos(f.eta) {
                push(&mut e.cuts, c);
            }
        }
    }
    // Unperturbed refractions into layer l: from layer l-1 through interface l going
    // down, from layer l+1 through interface l+1 going up.
    for _ in 0..2 * stack.len() {
        let mut changed = false;
        for l in 0..layers {
            let sources = [
                (l >= 1).then(|| (&stack.down[l], l - 1)),
                (l + 1 < layers).then(|| (&stack.up[l + 1], l + 1)),
            ];
            for (f, src) in sources.into_iter().flatten() {
                if f.lobe_t.is_some() {
                    continue;
                }
                let eta = f.eta;
                let mut grazing = Vec::new();
                if eta < 1.0 {
                    grazing.push((snell::cos_t(snell::sin2_t(eta, 0.0)), eta));
                }
                for &(e, eta0) in &edges[src].grazing {
                    let r = fresnel(e, f.n1, f.n2);
                    if r.reflectance < 1.0 && r.cos_t > GRAZING_IMAGE && eta0 * eta < 1.0 {
                        grazing.push((r.cos_t, eta0 * eta));
                    }
                }
                let cuts: Vec<f64> = edges[src]
                    .cuts
                    .iter()
                    .filter_map(|&c| {
                        let r = fresnel(c, f.n1, f.n2);
                        (r.reflectance < 1.0 && r.cos_t > GRAZING_IMAGE).then_some(r.cos_t)
                    })
                    .collect();
                let dst = &mut edges[l];
                for (e, eta) in grazing {
                    if dst.grazing.len() < MAX_EDGES
                        && dst.grazing.iter().all(|(x, _)| (x - e).abs() > 1e-12)
                    {
                        dst.grazing.push((e, eta));
                        changed = true;
                    }
                }
                for c in cuts {
                    changed |= push(&mut dst.cuts, c);
                }
            }
        }
        if !changed {
            break;
        }
    }
    edges
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn layer_grids_refine_by_bisection() {
        let g = Grid::layer(8, &[(0.6, 0.8), (0.3, 0.95)], &[0.1, 0.5, 0.77]);
        assert!(g.n() >= 10);
        // Above the top grazing edge the cells are uniform in the source cosine.
        assert_eq!(
            g.var(g.n() - 1),
            Var::Source {
                eta: 0.8,
                edge: 0.6
            }
        );
        assert_eq!(g.var(0), Var::Mu);
        for i in 0..g.n() {
            assert!(g.width(i) < 1.3 / 8.0);
        }
        // The finer grid keeps every boundary and halves every cell in its variable.
        let f = g.bisected();
        assert_eq!(f.n(), 2 * g.n());
        for i in 0..g.n() {
            let v = g.var(i);
            assert_eq!(f.bound(2 * i), g.bound(i));
            assert_eq!((f.var(2 * i), f.var(2 * i + 1)), (v, v));
            let mid = 0.5 * (v.v(g.bound(i)) + v.v(g.bound(i + 1)));
            assert!((v.v(f.bound(2 * i + 1)) - mid).abs() < 1e-12);
        }
        assert_eq!(f.bound(f.n()), 1.0);
    }
}
