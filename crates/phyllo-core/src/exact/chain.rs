//! The walk of a whole stack as one linear system on the grid, and its solution.
//!
//! Unknowns, for each layer `l` (between interfaces `l` and `l+1`, 0-based): `D_l`,
//! the mass leaving interface `l` downward, and `U_l`, the mass leaving interface
//! `l+1` upward, each a vector over the grid. With `A_l` the layer's cell-averaged
//! survival (`exp(-a t / mu)`, or `exp(-a t / cos(mu))` with the sieve effect), and
//! `R^d_k, T^d_k` (`R^u_k, T^u_k`) the operators of interface `k` met going down (up):
//!
//! ```text
//! U_{k-1} = R^d_k A_{k-1} D_{k-1} + T^u_k A_k U_k + s^U_{k-1}
//! D_k     = T^d_k A_{k-1} D_{k-1} + R^u_k A_k U_k + s^D_k
//! ```
//!
//! a block-tridiagonal system, solved by block elimination from the bottom:
//! `U_l = G_l D_l + g_l` with `G_{K-2} = R^d_{K-1} A_{K-2}`, `H_l = I - R^u_l A_l G_l`,
//! `G_{l-1} = (R^d_l + T^u_l A_l G_l H_l^-1 T^d_l) A_{l-1}`; then the vectors
//! downward. The matrices (`G_l`, the LU of `H_l`) do not depend on the light, so
//! both sides share them; the part below the lowest absorbing layer does not depend on
//! the wavelength either when the indices do not (`abm97`), and is computed once.
//!
//! The incident beam (and, in a stack without lobes, every ray) has a single known
//! `mu` in each layer: that part is followed exactly as a small linear system of
//! amplitudes (the *specular chain*), and becomes a source on the grid where a lobe
//! perturbs it (with the lobe's exact cell masses at its exact cosine).

use super::dense::{Lu, Mat};
use super::transfer::{FaceOps, Grid, Junction, Op};
use crate::fresnel::fresnel;
use crate::stack::{Face, Stack};
use std::sync::Arc;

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
        let f = |mu: f64| survival(depth, sieve, mu);
        Loss {
            cells: grid.averages(LOSS_POINTS, f),
            depth,
            sieve,
        }
    }

    /// The survival of one crossing at cosine `mu`.
    pub fn at(&self, mu: f64) -> f64 {
        survival(self.depth, self.sieve, mu)
    }
}

/// `exp(-a t / mu)`, or `exp(-a t / cos(mu))` with the sieve effect (spec 1.1, 2.2).
fn survival(depth: f64, sieve: bool, mu: f64) -> f64 {
    if depth == 0.0 {
        return 1.0;
    }
    let m = if sieve { mu.cos() } else { mu };
    if m <= 0.0 {
        0.0
    } else {
        (-depth / m).exp()
    }
}

/// The operators of every junction of a stack on its layers' grids.
///
/// A clear layer in which nothing is perturbed (no lobe on any outcome that enters it,
/// stays in it or leaves it other than the direct reflections off its two
/// interfaces) is *collapsed*: its two interfaces become one junction, solved exactly
/// at each cosine. Without that, light crossing it would be remapped between grids
/// twice per round trip (ABM-B's antidermal wall between the air gap and the abaxial
/// epidermis), a slowly converging error.
#[derive(Debug, Clone)]
pub struct Operators {
    /// The uniform grid the layers' grids refine.
    pub uniform: Grid,
    /// The grid of each layer that is not collapsed.
    pub grids: Vec<Grid>,
    /// For each layer of the stack, its index among the grid layers (`None`: collapsed).
    pub layer_map: Vec<Option<usize>>,
    /// Junction `k` met going down (between grid layers `k-1` and `k`).
    pub down: Vec<FaceOps>,
    /// Junction `k` met going up.
    pub up: Vec<FaceOps>,
}

/// Whether layer `l` of `stack` can be collapsed (see [`Operators`]).
fn collapsible(stack: &Stack, l: usize) -> bool {
    matches!(stack.layers()[l], crate::stack::Layer::Clear)
        && stack.down[l].lobe_t.is_none()
        && stack.up[l].lobe_r.is_none()
        && stack.up[l].lobe_t.is_none()
        && stack.down[l + 1].lobe_r.is_none()
        && stack.down[l + 1].lobe_t.is_none()
        && stack.up[l + 1].lobe_t.is_none()
}

impl Operators {
    /// Build them for `stack` on the uniform grid of `n` cells, split at each layer's
    /// edges.
    pub fn new(stack: &Stack, n: usize) -> Operators {
        let k_n = stack.len();
        let layers = k_n - 1;
        // Collapse layers greedily, never two neighbours.
        let mut collapsed = vec![false; layers];
        for l in 0..layers {
            collapsed[l] = collapsible(stack, l) && !(l > 0 && collapsed[l - 1]);
        }
        let mut layer_map = vec![None; layers];
        let mut next = 0;
        for l in 0..layers {
            if !collapsed[l] {
                layer_map[l] = Some(next);
                next += 1;
            }
        }
        let edges = super::transfer::edges(stack);
        let grids: Vec<Grid> = (0..layers)
            .filter(|&l| !collapsed[l])
            .map(|l| Grid::layer(n, &edges[l].grazing, &edges[l].cuts))
            .collect();
        // Junctions, top to bottom.
        let mut down_j = Vec::new();
        let mut up_j = Vec::new();
        let mut k = 0;
        while k < k_n {
            if k < layers && collapsed[k] {
                down_j.push(Junction::Composite {
                    first: stack.down[k],
                    back: stack.up[k],
                    far: stack.down[k + 1],
                });
                up_j.push(Junction::Composite {
                    first: stack.up[k + 1],
                    back: stack.down[k + 1],
                    far: stack.up[k],
                });
                k += 2;
            } else {
                down_j.push(Junction::Plain(stack.down[k]));
                up_j.push(Junction::Plain(stack.up[k]));
                k += 1;
            }
        }
        let kj = down_j.len();
        // Grid layer j lies below junction j and above junction j+1.
        let above = |k: usize| (k >= 1).then(|| &grids[k - 1]);
        let below = |k: usize| (k + 1 < kj).then(|| &grids[k]);
        let uniform = Grid::uniform(n);
        Operators {
            down: (0..kj)
                .map(|k| FaceOps::new(&down_j[k], above(k), below(k), &uniform))
                .collect(),
            up: (0..kj)
                .map(|k| FaceOps::new(&up_j[k], below(k), above(k), &uniform))
                .collect(),
            uniform,
            layer_map,
            grids,
        }
    }

    fn layers(&self) -> usize {
        self.down.len() - 1
    }

    /// The losses of the grid layers, from those of every layer of the stack.
    pub fn grid_losses(&self, losses: Vec<Option<Loss>>) -> Vec<Option<Loss>> {
        losses
            .into_iter()
            .zip(&self.layer_map)
            .filter_map(|(l, m)| m.map(|_| l))
            .collect()
    }
}

/// One step of the elimination: `G_l` and the LU of `H_l`.
#[derive(Debug, Clone)]
pub struct Step {
    g: Mat,
    h: Lu,
}

/// The steps below the lowest absorbing layer, computed once per geometry.
#[derive(Debug, Clone)]
pub struct Suffix {
    /// The first layer of the suffix (all layers from it down are clear).
    from: usize,
    steps: Vec<Step>,
    /// `G_{from-1}` before the absorption of layer `from - 1`.
    sigma: Option<Mat>,
}

/// The elimination of a whole stack at one wavelength.
#[derive(Debug, Clone)]
pub struct Sweep {
    top: Vec<Step>,
    suffix: Option<Arc<Suffix>>,
}

impl Sweep {
    fn step(&self, l: usize) -> &Step {
        if l < self.top.len() {
            &self.top[l]
        } else {
            let s = self.suffix.as_ref().expect("suffix");
            &s.steps[l - s.from]
        }
    }
}

fn scaled_rows(m: &Mat, loss: &Option<Loss>) -> Mat {
    let mut c = m.clone();
    if let Some(l) = loss {
        c.scale_rows(&l.cells);
    }
    c
}

fn scaled_columns(mut m: Mat, loss: &Option<Loss>) -> Mat {
    if let Some(l) = loss {
        m.scale_columns(&l.cells);
    }
    m
}

/// Eliminate layer `l` given `G_l`: the step and, for `l > 0`, `G_{l-1}` before the
/// absorption of layer `l - 1`.
fn eliminate(ops: &Operators, losses: &[Option<Loss>], l: usize, g: Mat) -> (Step, Option<Mat>) {
    let n = ops.grids[l].n();
    let ag = scaled_rows(&g, &losses[l]);
    let mut h = r_op(&ops.up[l]).mul(&ag);
    for i in 0..n {
        for j in 0..n {
            h[(i, j)] = -h[(i, j)];
        }
        h[(i, i)] += 1.0;
    }
    let h = Lu::new(h);
    let sigma = (l > 0).then(|| {
        let w = t_op(&ops.up[l]).mul(&ag);
        let v = h.right_solve(&w);
        let mut s = r_op(&ops.down[l]).to_dense();
        s.add(&t_op(&ops.down[l]).mul_left(&v));
        s
    });
    (Step { g, h }, sigma)
}

fn r_op(f: &FaceOps) -> &Op {
    f.r.as_ref().expect("reflection inside the leaf")
}

fn t_op(f: &FaceOps) -> &Op {
    f.t.as_ref().expect("refraction inside the leaf")
}

/// The index of the first layer of the clear suffix.
pub fn clear_from(losses: &[Option<Loss>]) -> usize {
    let mut from = losses.len();
    while from > 0 && losses[from - 1].is_none() {
        from -= 1;
    }
    from
}

/// The steps of the clear layers at the bottom (`losses` clear from
/// [`clear_from`] on); `None` when the bottom layer absorbs.
pub fn suffix(ops: &Operators, losses: &[Option<Loss>]) -> Option<Arc<Suffix>> {
    let layers = ops.layers();
    let from = clear_from(losses);
    if from >= layers {
        return None;
    }
    let mut g = r_op(&ops.down[layers]).to_dense();
    let mut steps = Vec::new();
    let mut sigma = None;
    for l in (from..layers).rev() {
        let (step, s) = eliminate(ops, losses, l, g.clone());
        steps.push(step);
        if let Some(s) = s {
            g = s.clone();
            sigma = Some(s);
        } else {
            sigma = None;
        }
    }
    steps.reverse();
    Some(Arc::new(Suffix { from, steps, sigma }))
}

/// The elimination at one wavelength, reusing `suffix` (computed for the same
/// operators, with the same clear layers).
pub fn sweep(ops: &Operators, losses: &[Option<Loss>], suffix: Option<&Arc<Suffix>>) -> Sweep {
    let layers = ops.layers();
    let (mut l_end, mut g) = match suffix {
        Some(s) => match &s.sigma {
            Some(sigma) => (
                s.from,
                Some(scaled_columns(sigma.clone(), &losses[s.from - 1])),
            ),
            None => (0, None),
        },
        None => (
            layers,
            (layers > 0)
                .then(|| scaled_columns(r_op(&ops.down[layers]).to_dense(), &losses[layers - 1])),
        ),
    };
    let mut top = Vec::with_capacity(l_end);
    while l_end > 0 {
        let l = l_end - 1;
        let (step, s) = eliminate(ops, losses, l, g.take().expect("G"));
        top.push(step);
        if l > 0 {
            g = Some(scaled_columns(s.expect("sigma"), &losses[l - 1]));
        }
        l_end = l;
    }
    top.reverse();
    Sweep {
        top,
        suffix: suffix.cloned(),
    }
}

/// Light on the grid that no solve has seen yet: sources per layer and direction, and
/// what left the leaf directly.
#[derive(Debug, Clone)]
pub struct Sources {
    /// `s^D_l`.
    pub down: Vec<Vec<f64>>,
    /// `s^U_l`.
    pub up: Vec<Vec<f64>>,
    /// Mass that left through the top.
    pub top: f64,
    /// Mass that left through the bottom.
    pub bottom: f64,
}

impl Sources {
    /// No light, on the layers' grids.
    pub fn new(grids: &[Grid]) -> Sources {
        Sources {
            down: grids.iter().map(|g| vec![0.0; g.n()]).collect(),
            up: grids.iter().map(|g| vec![0.0; g.n()]).collect(),
            top: 0.0,
            bottom: 0.0,
        }
    }
}

fn absorb(x: &[f64], loss: &Option<Loss>) -> Vec<f64> {
    match loss {
        None => x.to_vec(),
        Some(l) => x.iter().zip(&l.cells).map(|(a, b)| a * b).collect(),
    }
}

fn add(a: &mut [f64], b: &[f64]) {
    a.iter_mut().zip(b).for_each(|(x, y)| *x += y);
}

fn escape(ops: &FaceOps, x: &[f64]) -> f64 {
    ops.reflectance
        .iter()
        .zip(x)
        .map(|(f, m)| (1.0 - f) * m)
        .sum()
}

/// The light leaving the top and the bottom for `sources`.
pub fn respond(
    ops: &Operators,
    sweep: &Sweep,
    losses: &[Option<Loss>],
    src: &Sources,
) -> (f64, f64) {
    let layers = ops.layers();
    if layers == 0 {
        return (src.top, src.bottom);
    }
    // Upward: g_l and z_l = H_l^-1 (R^u_l A_l g_l + s^D_l); both vanish below the
    // deepest source.
    let zero = |v: &[f64]| v.iter().all(|&x| x == 0.0);
    let deepest = (0..layers)
        .rev()
        .find(|&l| !zero(&src.up[l]) || !zero(&src.down[l]))
        .unwrap_or(0);
    let mut g: Vec<Vec<f64>> = ops.grids.iter().map(|gr| vec![0.0; gr.n()]).collect();
    let mut z = g.clone();
    g[deepest] = src.up[deepest].clone();
    for l in (0..=deepest).rev() {
        let st = sweep.step(l);
        let mut r = if l == deepest && zero(&g[l]) {
            src.down[l].clone()
        } else {
            let mut r = r_op(&ops.up[l]).apply(&absorb(&g[l], &losses[l]));
            add(&mut r, &src.down[l]);
            r
        };
        st.h.solve(&mut r);
        if l > 0 {
            let mut u = st.g.apply(&r);
            add(&mut u, &g[l]);
            let mut next = t_op(&ops.up[l]).apply(&absorb(&u, &losses[l]));
            add(&mut next, &src.up[l - 1]);
            g[l - 1] = next;
        }
        z[l] = r;
    }
    // Downward.
    let mut d = z[0].clone();
    let mut u0 = sweep.step(0).g.apply(&d);
    add(&mut u0, &g[0]);
    let top = src.top + escape(&ops.up[0], &absorb(&u0, &losses[0]));
    for l in 1..layers {
        let mut y = t_op(&ops.down[l]).apply(&absorb(&d, &losses[l - 1]));
        sweep.step(l).h.solve(&mut y);
        add(&mut y, &z[l]);
        d = y;
    }
    let bottom = src.bottom + escape(&ops.down[layers], &absorb(&d, &losses[layers - 1]));
    (top, bottom)
}

/// One arrival's outcome in the specular chain: its amplitude as a constant plus a
/// coefficient on one unknown, the probability of the outcome, and where it goes.
type Transfer = (f64, Option<(usize, f64)>, f64, Route);

/// Where an amplitude of the specular chain goes.
#[derive(Debug, Clone, Copy)]
enum Route {
    Top,
    Bottom,
    /// Unperturbed into the chain's unknown `index`.
    Chain(usize),
    /// Perturbed by a lobe: onto the grid, layer, downward?, exponent, ideal cosine.
    Grid(usize, bool, f64, f64),
}

/// Follow a beam entering with cosine `mu0` from the top (`from_top`) or the bottom,
/// with weight `weight`, exactly until lobes perturb it (`losses`: of every layer of
/// the stack, collapsed or not); add what it puts on the grid
/// and what leaves to `src`; `masses(e, mu, out)` gives a lobe's cell masses on the
/// uniform grid.
#[allow(clippy::too_many_arguments)]
pub fn specular(
    stack: &Stack,
    losses: &[Option<Loss>],
    ops: &Operators,
    mu0: f64,
    from_top: bool,
    weight: f64,
    src: &mut Sources,
    masses: &mut dyn FnMut(f64, f64, &mut [f64]),
) {
    let k_n = stack.len();
    let layers = k_n - 1;
    // The cosine in each layer (0 where the beam cannot go).
    let mut mu = vec![0.0; layers];
    if from_top {
        let mut m = mu0;
        for (face, mu_k) in stack.down.iter().zip(mu.iter_mut()) {
            let f = fresnel(m, face.n1, face.n2);
            if f.reflectance >= 1.0 {
                break;
            }
            *mu_k = f.cos_t;
            m = f.cos_t;
        }
    } else {
        let mut m = mu0;
        for k in (1..k_n).rev() {
            let f = fresnel(m, stack.up[k].n1, stack.up[k].n2);
            if f.reflectance >= 1.0 {
                break;
            }
            mu[k - 1] = f.cos_t;
            m = mu[k - 1];
        }
    }
    let surv = |l: usize| losses[l].as_ref().map_or(1.0, |x| x.at(mu[l]));
    // Unknowns: d_l = index l, u_l = index layers + l.
    let nu = 2 * layers;
    // Each arrival: (amplitude as constant + coefficient on an unknown), routes.
    let mut transfers: Vec<Transfer> = Vec::new();
    let route = |face: &Face, reflect: bool, k: usize, down_arrival: bool| -> Route {
        let lobe = if reflect { face.lobe_r } else { face.lobe_t };
        // Travel direction after the event, and the layer it enters.
        let goes_down = down_arrival != reflect;
        if goes_down && k == k_n - 1 {
            return Route::Bottom;
        }
        if !goes_down && k == 0 {
            return Route::Top;
        }
        let layer = if goes_down { k } else { k - 1 };
        match lobe {
            None => Route::Chain(if goes_down { layer } else { layers + layer }),
            Some(l) => Route::Grid(layer, goes_down, l.exponent, mu[layer]),
        }
    };
    for k in 0..k_n {
        // Arrival going down at interface k.
        let (c, coef, m) = if k == 0 {
            (if from_top { 1.0 } else { 0.0 }, None, mu0)
        } else {
            (0.0, Some((k - 1, surv(k - 1))), mu[k - 1])
        };
        if c != 0.0 || coef.is_some() {
            let face = &stack.down[k];
            let f = fresnel(m, face.n1, face.n2).reflectance;
            transfers.push((c, coef, f, route(face, true, k, true)));
            transfers.push((c, coef, 1.0 - f, route(face, false, k, true)));
        }
        // Arrival going up at interface k.
        let (c, coef, m) = if k == k_n - 1 {
            (if from_top { 0.0 } else { 1.0 }, None, mu0)
        } else {
            (0.0, Some((layers + k, surv(k))), mu[k])
        };
        if c != 0.0 || coef.is_some() {
            let face = &stack.up[k];
            let f = fresnel(m, face.n1, face.n2).reflectance;
            transfers.push((c, coef, f, route(face, true, k, false)));
            transfers.push((c, coef, 1.0 - f, route(face, false, k, false)));
        }
    }
    // Solve x = b + M x for the chain's amplitudes.
    let mut x = vec![0.0; nu];
    if nu > 0 {
        let mut a = Mat::identity(nu);
        let mut b = vec![0.0; nu];
        for &(c, coef, p, r) in &transfers {
            if let Route::Chain(i) = r {
                b[i] += c * p;
                if let Some((j, s)) = coef {
                    a[(i, j)] -= s * p;
                }
            }
        }
        let lu = Lu::new(a);
        lu.solve(&mut b);
        x = b;
    }
    let mut buf = vec![0.0; ops.uniform.n()];
    for &(c, coef, p, r) in &transfers {
        let amp = weight * p * (c + coef.map_or(0.0, |(j, s)| s * x[j]));
        if amp == 0.0 {
            continue;
        }
        match r {
            Route::Top => src.top += amp,
            Route::Bottom => src.bottom += amp,
            Route::Chain(_) => {}
            Route::Grid(layer, down, e, m) => {
                masses(e, m, &mut buf);
                let g = ops.layer_map[layer].expect("no lobe leads into a collapsed layer");
                let split = ops.grids[g].split(&buf);
                let v = if down {
                    &mut src.down[g]
                } else {
                    &mut src.up[g]
                };
                v.iter_mut().zip(&split).for_each(|(a, b)| *a += amp * b);
            }
        }
    }
}
