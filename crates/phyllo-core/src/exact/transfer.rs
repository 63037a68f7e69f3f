//! The transfer of one interface on grids of direction cosines.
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
//!   reaches this one unperturbed.
//!
//! The finer grids of the solver's nested sequence ([`Grid::bisected`]) halve every
//! cell in its own variable, keeping every boundary, so that all of them resolve the
//! same edges and cuts alike (see the module documentation of `exact`).
//!
//! An interface met from one side sends the mass of arrival cell `j` to
//!
//! - reflection: `F_j` (Fresnel averaged over the cell) stays in cell `j` (no lobe),
//!   or is spread by the lobe kernel `K_e` about the same cosine;
//! - refraction: the conservative remap `P[m, j] = int_{cell j, cos_t(mu) in cell m}
//!   (1 - F(mu)) rho_j(mu) dmu` of Snell's law (`rho_j` the cell's density model, unit
//!   mass), or `K_e P` with a lobe.
//!
//! A lobe acts on the layer's own grid (`kernel::layer_kernel`: each cell's mass by
//! its density model to the exact cell boundaries; through a coarser common grid, a
//! cell split by a cut would be smeared with its neighbour, an error that changes
//! with where the cut falls and defeats extrapolation). `P` is integrated in the cosine
//! of the less dense medium, where `cos_t` and `1 - F` are smooth, on the intervals
//! between the images of both grids' boundaries, with a substitution that absorbs the
//! square roots at their ends. `F_j = 1 - sum_m P[m, j]`, so every column of
//! reflection plus refraction sums to 1 exactly and a lossless stack conserves energy
//! to rounding.

use super::dense::Mat;
use super::kernel::Kernels;
use super::quadrature::gauss_legendre;
use crate::fresnel::fresnel;
use crate::stack::{Face, Stack};
use std::f64::consts::PI;
use std::sync::Arc;

/// The variable in which a cell's density is modelled as uniform.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Var {
    /// `v = mu`.
    Mu,
    /// The cosine in a less dense medium the light was refracted from, unperturbed,
    /// with index ratio `eta < 1`: `v = sqrt(1 - (1 - mu^2) / eta^2)`.
    Source(f64),
}

impl Var {
    /// `v(mu)`.
    #[inline]
    pub fn v(self, mu: f64) -> f64 {
        match self {
            Var::Mu => mu,
            Var::Source(eta) => (1.0 - (1.0 - mu * mu) / (eta * eta)).max(0.0).sqrt(),
        }
    }

    /// `mu(v)`.
    #[inline]
    pub fn mu(self, v: f64) -> f64 {
        match self {
            Var::Mu => v,
            Var::Source(eta) => (1.0 - eta * eta * (1.0 - v * v)).max(0.0).sqrt(),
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
                regions.push((e, top, Var::Source(eta)));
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
                Var::Source(eta) => eta * eta * vb / b.max(MIN_WIDTH),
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
            .chain(self.var.iter().map(|v| match v {
                Var::Mu => 0,
                Var::Source(eta) => eta.to_bits(),
            }))
            .collect()
    }

    /// The density model of cell `i`.
    #[inline]
    pub fn var(&self, i: usize) -> Var {
        self.var[i]
    }

    /// The average of `f` over each cell by its density model (Gauss-Legendre in `v`,
    /// `points` per cell).
    pub fn averages(&self, points: usize, f: impl Fn(f64) -> f64) -> Vec<f64> {
        let (x, w) = gauss_legendre(points);
        (0..self.n())
            .map(|i| {
                let v = self.var[i];
                let (a, b) = (v.v(self.bounds[i]), v.v(self.bounds[i + 1]));
                x.iter()
                    .zip(w)
                    .map(|(x, w)| w * f(v.mu(a + (b - a) * x)))
                    .sum()
            })
            .collect()
    }
}

/// A transfer operator between two grids: where the mass of each source cell goes.
#[derive(Debug, Clone)]
pub enum Op {
    /// Diagonal (an unperturbed reflection).
    Diag(Vec<f64>),
    /// Sparse, `rows x cols` with entries `(row, column, value)` (an unperturbed
    /// refraction).
    Sparse(usize, usize, Vec<(usize, usize, f64)>),
    /// Dense (anything perturbed by a lobe).
    Dense(Mat),
}

impl Op {
    /// Rows (destination cells).
    pub fn rows(&self) -> usize {
        match self {
            Op::Diag(d) => d.len(),
            Op::Sparse(r, _, _) => *r,
            Op::Dense(m) => m.rows(),
        }
    }

    /// `y = Op x`.
    pub fn apply(&self, x: &[f64]) -> Vec<f64> {
        match self {
            Op::Diag(d) => d.iter().zip(x).map(|(a, b)| a * b).collect(),
            Op::Sparse(rows, _, t) => {
                let mut y = vec![0.0; *rows];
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
            Op::Sparse(rows, _, t) => {
                let mut c = Mat::new(*rows, m.cols());
                for &(i, j, v) in t {
                    let src = m.row(j).to_vec();
                    c.row_mut(i)
                        .iter_mut()
                        .zip(&src)
                        .for_each(|(a, b)| *a += v * b);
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
            Op::Sparse(_, cols, t) => {
                let mut c = Mat::new(m.rows(), *cols);
                for r in 0..m.rows() {
                    let (src, dst) = (m.row(r), c.row_mut(r));
                    for &(i, j, v) in t {
                        dst[j] += src[i] * v;
                    }
                }
                c
            }
            Op::Dense(a) => m.mul(a),
        }
    }

    /// `m += Op`.
    pub fn add_to(&self, m: &mut Mat) {
        match self {
            Op::Dense(a) => m.add(a),
            Op::Diag(d) => {
                for (i, v) in d.iter().enumerate() {
                    m[(i, i)] += *v;
                }
            }
            Op::Sparse(_, _, t) => {
                for &(i, j, v) in t {
                    m[(i, j)] += v;
                }
            }
        }
    }

    /// The operator as a dense matrix.
    pub fn to_dense(&self) -> Mat {
        match self {
            Op::Dense(a) => a.clone(),
            Op::Diag(d) => {
                let mut m = Mat::zeros(d.len());
                for (i, v) in d.iter().enumerate() {
                    m[(i, i)] = *v;
                }
                m
            }
            Op::Sparse(rows, cols, t) => {
                let mut m = Mat::new(*rows, *cols);
                for &(i, j, v) in t {
                    m[(i, j)] += v;
                }
                m
            }
        }
    }
}

/// Gauss-Legendre points per interval of the refraction remap.
const REMAP_POINTS: usize = 6;

/// What light meets between two layers of the grid solver: one interface met from one
/// side, or two interfaces around a clear layer in which nothing is perturbed (a
/// *collapsed* layer, solved exactly at each cosine by the incoherent series).
#[derive(Debug, Clone)]
pub(crate) enum Junction {
    /// One interface.
    Plain(Face),
    /// `first` (met on arrival), then inside the collapsed layer `far` (toward the
    /// other side) and `back` (the first interface met from inside). Only the direct
    /// reflection off `first` may carry a lobe.
    Composite { first: Face, back: Face, far: Face },
}

impl Junction {
    fn first(&self) -> &Face {
        match self {
            Junction::Plain(f) => f,
            Junction::Composite { first, .. } => first,
        }
    }

    /// `n1 / n2` of Snell's law from the arrival medium to the refracted one.
    fn eta(&self) -> f64 {
        match self {
            Junction::Plain(f) => f.n1 / f.n2,
            Junction::Composite { first, far, .. } => (first.n1 / first.n2) * (far.n1 / far.n2),
        }
    }

    /// Lobe exponent of the refraction.
    fn lobe_t(&self) -> Option<f64> {
        match self {
            Junction::Plain(f) => f.lobe_t.map(|l| l.exponent),
            Junction::Composite { .. } => None,
        }
    }

    /// `(direct reflection, reflection back through the collapsed layer,
    /// transmission)` at arrival cosine `mu`; they sum to 1.
    pub(crate) fn split(&self, mu: f64) -> (f64, f64, f64) {
        match self {
            Junction::Plain(f) => {
                let r = fresnel(mu, f.n1, f.n2).reflectance;
                (r, 0.0, 1.0 - r)
            }
            Junction::Composite { first, back, far } => {
                let f1 = fresnel(mu, first.n1, first.n2);
                if f1.reflectance >= 1.0 {
                    return (1.0, 0.0, 0.0);
                }
                let r2 = fresnel(f1.cos_t, far.n1, far.n2).reflectance;
                let rb = fresnel(f1.cos_t, back.n1, back.n2).reflectance;
                let d = 1.0 - rb * r2;
                if d <= 0.0 {
                    return (f1.reflectance, 1.0 - f1.reflectance, 0.0);
                }
                let enter = 1.0 - f1.reflectance;
                let through = enter * r2 * (1.0 - rb) / d;
                (f1.reflectance, through, enter - through)
            }
        }
    }

    /// Arrival cosines where the outcome has a kink: critical angles met on the way.
    fn kinks(&self) -> Vec<f64> {
        let crit = |f: &Face| (f.n1 > f.n2).then(|| (1.0 - (f.n2 / f.n1).powi(2)).sqrt());
        match self {
            Junction::Plain(f) => crit(f).into_iter().collect(),
            Junction::Composite { first, far, .. } => {
                let mut k: Vec<f64> = crit(first).into_iter().collect();
                if let Some(c) = crit(far) {
                    // The arrival cosine refracted to c by `first`.
                    let v = 1.0 - (first.n2 / first.n1).powi(2) * (1.0 - c * c);
                    if v > 0.0 {
                        k.push(v.sqrt());
                    }
                }
                k
            }
        }
    }
}

/// One face of the grid solver: reflection and refraction operators and the
/// cell-averaged reflectance.
#[derive(Debug, Clone)]
pub struct FaceOps {
    /// `F_j`: the reflectance (all of it, back into the arrival layer) averaged over
    /// arrival cell `j`.
    pub reflectance: Vec<f64>,
    /// Reflection (arrival grid to itself); `None` when arrivals come from outside.
    pub r: Option<Op>,
    /// Refraction (arrival grid to the next layer's); `None` when it leaves the leaf.
    pub t: Option<Op>,
    /// What `r` and `t` are made of (`None` when arrivals come from outside).
    factors: Option<Factors>,
}

/// The pieces of a face's operators on one pair of grids, each a sum or an average
/// over cells: on the coarser grid of a nested pair (every two cells merged, see
/// [`Grid::coarsened`]) each is the sum of its pieces on the finer one, so the coarser
/// operators need no integration of their own (their products are formed anew, as a
/// computation on the coarser grid would).
#[derive(Debug, Clone)]
struct Factors {
    /// The remap `(m, j, P[m, j])` from the arrival grid to the target (the refracted
    /// grid, or the arrival grid when refracted light leaves the leaf).
    remap: Vec<(usize, usize, f64)>,
    /// Cells of the target grid.
    target_n: usize,
    /// `F_j`.
    reflectance: Vec<f64>,
    /// The direct part of the reflection (reflection lobe only; all of it for one
    /// interface).
    direct: Option<Vec<f64>>,
    /// The reflection lobe's kernel on the arrival grid.
    kernel_r: Option<Arc<Mat>>,
    /// The refraction lobe's kernel on the refracted grid.
    kernel_t: Option<Arc<Mat>>,
    /// Whether refracted light stays in the leaf.
    refracts: bool,
}

/// `v` with every two entries averaged.
fn pair_means(v: &[f64]) -> Vec<f64> {
    v.chunks_exact(2).map(|p| 0.5 * (p[0] + p[1])).collect()
}

/// The kernel of the merged grid: the mass from merged cell `J` (half from each of its
/// cells) into merged cell `I`.
fn coarsened_kernel(k: &Mat) -> Mat {
    let n = k.rows() / 2;
    let mut c = Mat::zeros(n);
    for i in 0..k.rows() {
        let (row, out) = (k.row(i), c.row_mut(i / 2));
        for (o, p) in out.iter_mut().zip(row.chunks_exact(2)) {
            *o += 0.5 * (p[0] + p[1]);
        }
    }
    c
}

impl Factors {
    fn coarsened(&self, kernels: &mut Vec<(*const Mat, Arc<Mat>)>) -> Factors {
        let mut merged = |k: &Arc<Mat>| -> Arc<Mat> {
            let key = Arc::as_ptr(k);
            if let Some((_, c)) = kernels.iter().find(|(p, _)| *p == key) {
                return c.clone();
            }
            let c = Arc::new(coarsened_kernel(k));
            kernels.push((key, c.clone()));
            c
        };
        let (tn, an) = (self.target_n / 2, self.reflectance.len() / 2);
        let mut dense = vec![0.0; tn * an];
        for &(m, j, v) in &self.remap {
            dense[(m / 2) * an + j / 2] += 0.5 * v;
        }
        let remap = dense
            .iter()
            .enumerate()
            .filter(|(_, v)| **v != 0.0)
            .map(|(i, v)| (i / an, i % an, *v))
            .collect();
        Factors {
            remap,
            target_n: tn,
            reflectance: pair_means(&self.reflectance),
            direct: self.direct.as_deref().map(pair_means),
            kernel_r: self.kernel_r.as_ref().map(&mut merged),
            kernel_t: self.kernel_t.as_ref().map(&mut merged),
            refracts: self.refracts,
        }
    }
}

impl FaceOps {
    /// The operators of `junction` from layer grid `arrival` (`None`: the light
    /// arrives from outside, and only reaches the grid through the specular chain) to
    /// `refracted` (`None`: refracted light leaves the leaf), with lobe kernels from
    /// `kernels`.
    pub(crate) fn new(
        junction: &Junction,
        arrival: Option<&Grid>,
        refracted: Option<&Grid>,
        kernels: &Kernels,
    ) -> FaceOps {
        let Some(arrival) = arrival else {
            return FaceOps::outside();
        };
        // Refracted light that leaves the leaf is only counted: any grid will do.
        let target = refracted.unwrap_or(arrival);
        let kinks = junction.kinks();
        let remap = remap(junction, &kinks, arrival, target);
        let mut escape = vec![0.0; arrival.n()];
        for &(_, j, v) in &remap {
            escape[j] += v;
        }
        let reflectance: Vec<f64> = escape.iter().map(|t| (1.0 - t).max(0.0)).collect();
        let lobe_r = junction.first().lobe_r.map(|l| l.exponent);
        let direct = lobe_r.map(|_| match junction {
            Junction::Plain(_) => reflectance.clone(),
            Junction::Composite { .. } => cell_averages(arrival, &kinks, |mu| junction.split(mu).0)
                .iter()
                .zip(&reflectance)
                .map(|(d, r)| d.min(*r))
                .collect(),
        });
        FaceOps::from_factors(Factors {
            remap,
            target_n: target.n(),
            reflectance,
            direct,
            kernel_r: lobe_r.map(|e| kernels.get(e, arrival)),
            kernel_t: refracted.and_then(|g| junction.lobe_t().map(|e| kernels.get(e, g))),
            refracts: refracted.is_some(),
        })
    }

    /// Reflection `K_r diag(F_direct) + diag(F - F_direct)` (the direct part spread by
    /// the lobe) or `diag(F)`, refraction `K_t P` or `P`.
    fn from_factors(f: Factors) -> FaceOps {
        let reflectance = f.reflectance.clone();
        let r = match (&f.kernel_r, &f.direct) {
            (Some(k), Some(direct)) => {
                let mut m = (**k).clone();
                m.scale_columns(direct);
                for (j, (r, d)) in reflectance.iter().zip(direct).enumerate() {
                    m[(j, j)] += r - d;
                }
                Op::Dense(m)
            }
            _ => Op::Diag(reflectance.clone()),
        };
        let t = f.refracts.then(|| {
            let p = Op::Sparse(f.target_n, reflectance.len(), f.remap.clone());
            match &f.kernel_t {
                None => p,
                Some(k) => Op::Dense(p.mul_left(k)),
            }
        });
        FaceOps {
            reflectance,
            r: Some(r),
            t,
            factors: Some(f),
        }
    }

    /// A face met only from outside the leaf (no operators: the light reaches the grid
    /// through the specular chain), or a placeholder.
    pub(crate) fn outside() -> FaceOps {
        FaceOps {
            reflectance: vec![],
            r: None,
            t: None,
            factors: None,
        }
    }

    /// A face that reflects by `m` and lets the rest leave (the eliminated layers of
    /// `chain::Reduced`, on one grid only).
    pub(crate) fn reflection_only(m: Mat) -> FaceOps {
        let mut reflectance = vec![0.0; m.cols()];
        for i in 0..m.rows() {
            reflectance
                .iter_mut()
                .zip(m.row(i))
                .for_each(|(r, v)| *r += v);
        }
        FaceOps {
            reflectance,
            r: Some(Op::Dense(m)),
            t: None,
            factors: None,
        }
    }

    /// The operators on the grids with every two cells merged ([`Grid::coarsened`]),
    /// from this face's factors; `kernels` remembers the merged kernels.
    pub(crate) fn coarsened(&self, kernels: &mut Vec<(*const Mat, Arc<Mat>)>) -> FaceOps {
        match &self.factors {
            None => self.clone(),
            Some(f) => FaceOps::from_factors(f.coarsened(kernels)),
        }
    }
}

/// Cell averages of `f` on `grid` by each cell's density model, each cell split at
/// `kinks` and integrated in `v` with Gauss-Legendre after the substitution
/// `x = a + (b - a)(1 - cos(pi t))/2`, which absorbs square roots at the ends of each
/// piece.
fn cell_averages(grid: &Grid, kinks: &[f64], f: impl Fn(f64) -> f64) -> Vec<f64> {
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
fn ends_absorbed(a: f64, b: f64, g: impl Fn(f64) -> f64) -> f64 {
    let (x, w) = substituted_rule();
    let mut s = 0.0;
    for (xi, wi) in x.iter().zip(w) {
        s += wi * g(a + (b - a) * xi);
    }
    s * (b - a)
}

/// The nodes `(1 - cos(pi t))/2` and weights `w (pi/2) sin(pi t)` of the substituted
/// Gauss-Legendre rule on `[0, 1]`.
fn substituted_rule() -> &'static ([f64; REMAP_POINTS], [f64; REMAP_POINTS]) {
    static RULE: std::sync::OnceLock<([f64; REMAP_POINTS], [f64; REMAP_POINTS])> =
        std::sync::OnceLock::new();
    RULE.get_or_init(|| {
        let (x, w) = gauss_legendre(REMAP_POINTS);
        let mut nodes = [0.0; REMAP_POINTS];
        let mut weights = [0.0; REMAP_POINTS];
        for i in 0..REMAP_POINTS {
            let (st, ct) = (PI * x[i]).sin_cos();
            nodes[i] = 0.5 * (1.0 - ct);
            weights[i] = w[i] * 0.5 * PI * st;
        }
        (nodes, weights)
    })
}

/// The refraction remap of `junction` from grid `arrival` to grid `refracted` as
/// `(m, j, P[m, j])` (see the module documentation); `kinks` are arrival cosines where
/// the transmission has a kink, cut at as well.
fn remap(
    junction: &Junction,
    kinks: &[f64],
    arrival: &Grid,
    refracted: &Grid,
) -> Vec<(usize, usize, f64)> {
    let eta = junction.eta();
    // u: the cosine in the less dense medium; mu(u) on the arrival side, dmu/du.
    let dense_arrival = eta > 1.0;
    let k = eta.max(1.0 / eta);
    let to_less = |v: f64| (1.0 - k * k * (1.0 - v * v)).max(0.0).sqrt();
    let arrival_u: Vec<f64> = (0..=arrival.n())
        .map(|j| {
            let b = arrival.bound(j);
            if dense_arrival {
                to_less(b)
            } else {
                b
            }
        })
        .collect();
    let refracted_u: Vec<f64> = (0..=refracted.n())
        .map(|m| {
            let b = refracted.bound(m);
            if dense_arrival || eta == 1.0 {
                b
            } else {
                to_less(b)
            }
        })
        .collect();
    let mut cuts: Vec<f64> = arrival_u.iter().chain(&refracted_u).copied().collect();
    cuts.extend(
        kinks
            .iter()
            .map(|&m| if dense_arrival { to_less(m) } else { m }),
    );
    cuts.sort_by(f64::total_cmp);
    cuts.dedup();
    let mut out: Vec<(usize, usize, f64)> = Vec::with_capacity(arrival.n() + refracted.n());
    for pair in cuts.windows(2) {
        let (lo, hi) = (pair[0], pair[1]);
        if hi <= lo {
            continue;
        }
        let mid = 0.5 * (lo + hi);
        let j = (arrival_u.partition_point(|&b| b <= mid)).clamp(1, arrival.n()) - 1;
        let m = (refracted_u.partition_point(|&b| b <= mid)).clamp(1, refracted.n()) - 1;
        // Integrate over the arrival cosines of the interval in the cell's own
        // variable, where its density is uniform.
        let var = arrival.var(j);
        let dv = var.v(arrival.bound(j + 1)) - var.v(arrival.bound(j));
        let mu_of = |u: f64| {
            if dense_arrival {
                (1.0 - (1.0 - u * u) / (eta * eta)).max(0.0).sqrt()
            } else {
                u
            }
        };
        let (va, vb) = (var.v(mu_of(lo)), var.v(mu_of(hi)));
        let v = if eta == 1.0 && matches!(junction, Junction::Plain(_)) {
            (vb - va) / dv
        } else {
            ends_absorbed(va, vb, |x| junction.split(var.mu(x)).2) / dv
        };
        match out.last_mut() {
            Some(last) if last.0 == m && last.1 == j => last.2 += v,
            _ => out.push((m, j, v)),
        }
    }
    out
}

/// Most grazing edges and cuts kept per layer.
const MAX_EDGES: usize = 24;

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
    let critical = |f: &Face| (f.n1 > f.n2).then(|| (1.0 - (f.n2 / f.n1).powi(2)).sqrt());
    for (l, e) in edges.iter_mut().enumerate() {
        // Rays in layer l meet interface l+1 going down and interface l going up.
        for f in [&stack.down[l + 1], &stack.up[l]] {
            if let Some(c) = critical(f) {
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
                let eta = f.n1 / f.n2;
                let mut grazing = Vec::new();
                if eta < 1.0 {
                    grazing.push(((1.0 - eta * eta).sqrt(), eta));
                }
                for &(e, eta0) in &edges[src].grazing {
                    let r = fresnel(e, f.n1, f.n2);
                    if r.reflectance < 1.0 && eta0 * eta < 1.0 {
                        grazing.push((r.cos_t, eta0 * eta));
                    }
                }
                let cuts: Vec<f64> = edges[src]
                    .cuts
                    .iter()
                    .filter_map(|&c| {
                        let r = fresnel(c, f.n1, f.n2);
                        (r.reflectance < 1.0).then_some(r.cos_t)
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
    fn remap_transmits_what_fresnel_does_not_reflect() {
        let grid = Grid::uniform(40);
        let split = Grid::layer(40, &[(0.6, 0.8)], &[0.3333, 0.81]);
        for (n1, n2) in [
            (1.0, 1.5),
            (1.5, 1.0),
            (1.41, 1.0),
            (1.0, 1.42),
            (1.6, 1.41),
        ] {
            for (from, to) in [(&grid, &grid), (&split, &grid), (&grid, &split)] {
                let face = Face {
                    n1,
                    n2,
                    eta: n1 / n2,
                    lobe_r: None,
                    lobe_t: None,
                };
                let j = Junction::Plain(face);
                let p = remap(&j, &j.kinks(), from, to);
                let mut col = vec![0.0; from.n()];
                for &(_, j, v) in &p {
                    col[j] += v;
                }
                // The column sum is the average of 1 - F over the cell by its density
                // model (here by a fine midpoint rule in v, which the critical angle's
                // square root slows down).
                for (j, c) in col.iter().enumerate() {
                    let m = 20_000;
                    let v = from.var(j);
                    let (a, b) = (v.v(from.bound(j)), v.v(from.bound(j + 1)));
                    let expect = (0..m)
                        .map(|i| {
                            let mu = v.mu(a + (b - a) * (i as f64 + 0.5) / m as f64);
                            1.0 - fresnel(mu, n1, n2).reflectance
                        })
                        .sum::<f64>()
                        / m as f64;
                    assert!(
                        (c - expect).abs() < 1e-7,
                        "{n1}->{n2} cell {j}: {c} vs {expect}"
                    );
                }
                // Mass lands where Snell sends it.
                for &(m, j, v) in &p {
                    if v > 0.0 {
                        let t_lo = fresnel(from.bound(j), n1, n2).cos_t;
                        let t_hi = fresnel(from.bound(j + 1), n1, n2).cos_t;
                        assert!(to.bound(m) <= t_hi + 1e-12 && to.bound(m + 1) >= t_lo - 1e-12);
                    }
                }
            }
        }
    }

    #[test]
    fn layer_grids_refine_by_bisection() {
        let g = Grid::layer(8, &[(0.6, 0.8), (0.3, 0.95)], &[0.1, 0.5, 0.77]);
        assert!(g.n() >= 10);
        // Above the top grazing edge the cells are uniform in the source cosine.
        assert_eq!(g.var(g.n() - 1), Var::Source(0.8));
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
