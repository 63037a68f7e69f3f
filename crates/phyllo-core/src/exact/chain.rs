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
//! both sides share them.
//!
//! Only the absorbing layers change with the wavelength at fixed refractive indices,
//! so the clear layers above the highest and below the lowest absorbing layer are
//! eliminated once per geometry ([`Reduced`]): the layers above become one reflection
//! `F` met going up out of the highest absorbing layer (eliminated from the top,
//! `F_0 = R^u_0`, `F_k = R^u_k + T^d_k F_{k-1} (I - R^d_k F_{k-1})^-1 T^u_k`), the
//! layers below one reflection `G` met going down out of the lowest (the `G_l` above
//! before absorption); what they do not send back leaves the leaf (they are
//! lossless). Each wavelength then solves only the *core* from the highest to the
//! lowest absorbing layer: for ABM-B's one mesophyll, one product and one LU.
//!
//! The incident beam (and, in a stack without lobes, every ray) has a single known
//! `mu` in each layer: that part is followed exactly as a small linear system of
//! amplitudes (the *specular chain*), and becomes a source on the grid where a lobe
//! perturbs it (with the lobe's cell masses at its exact cosine). Sources in the
//! eliminated layers are carried into the core by the same recurrences.

use super::dense::{Lu, Mat};
use super::kernel::Kernels;
use super::transfer::{FaceOps, Grid, Junction, Op};
use crate::fresnel::fresnel;
use crate::stack::{Face, Stack};
use std::ops::Range;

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

/// The junctions of a sequence of grid layers: layer `l` lies below junction `l` and
/// above junction `l + 1`.
#[derive(Debug, Clone)]
pub struct Junctions {
    /// The grid of each layer.
    pub grids: Vec<Grid>,
    /// Junction `k` met going down (from layer `k-1` into layer `k`).
    pub down: Vec<FaceOps>,
    /// Junction `k` met going up (from layer `k` into layer `k-1`).
    pub up: Vec<FaceOps>,
}

impl Junctions {
    fn layers(&self) -> usize {
        self.grids.len()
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
    /// For each layer of the stack, its index among the grid layers (`None`: collapsed).
    pub layer_map: Vec<Option<usize>>,
    /// The junctions between the grid layers.
    pub junctions: Junctions,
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
    /// Build them for `stack` on grids of about `base` cells, split at each layer's
    /// edges, then each cell halved `bisections` times (the finer grids of a nested
    /// sequence), with the lobe kernels of `kernels`.
    pub fn new(stack: &Stack, base: usize, bisections: u32, kernels: &Kernels) -> Operators {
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
            .map(|l| {
                let mut g = Grid::layer(base, &edges[l].grazing, &edges[l].cuts);
                for _ in 0..bisections {
                    g = g.bisected();
                }
                g
            })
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
        let down = (0..kj)
            .map(|k| FaceOps::new(&down_j[k], above(k), below(k), kernels))
            .collect();
        let up = (0..kj)
            .map(|k| FaceOps::new(&up_j[k], below(k), above(k), kernels))
            .collect();
        Operators {
            layer_map,
            junctions: Junctions { grids, down, up },
        }
    }

    /// The operators on the grids with every two cells merged (the next coarser grids of
    /// the nested sequence, [`Grid::coarsened`]), from the factors of these.
    pub fn coarsened(&self) -> Operators {
        let mut kernels = Vec::new();
        let j = &self.junctions;
        Operators {
            layer_map: self.layer_map.clone(),
            junctions: Junctions {
                grids: j.grids.iter().map(Grid::coarsened).collect(),
                down: j.down.iter().map(|f| f.coarsened(&mut kernels)).collect(),
                up: j.up.iter().map(|f| f.coarsened(&mut kernels)).collect(),
            },
        }
    }

    /// The grids of the grid layers.
    pub fn grids(&self) -> &[Grid] {
        &self.junctions.grids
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

/// The elimination of the core at one wavelength.
#[derive(Debug, Clone)]
pub struct Sweep {
    steps: Vec<Step>,
}

fn scaled_rows(m: &Mat, cells: &[f64]) -> Mat {
    let mut c = m.clone();
    c.scale_rows(cells);
    c
}

fn scaled_columns(mut m: Mat, loss: &Option<Loss>) -> Mat {
    if let Some(l) = loss {
        m.scale_columns(&l.cells);
    }
    m
}

/// `I - M`.
fn identity_minus(mut m: Mat) -> Mat {
    let n = m.rows();
    for i in 0..n {
        for j in 0..n {
            m[(i, j)] = -m[(i, j)];
        }
        m[(i, i)] += 1.0;
    }
    m
}

/// Eliminate layer `l` given `G_l`: the step and, for `l > 0`, `G_{l-1}` before the
/// absorption of layer `l - 1`.
fn eliminate(j: &Junctions, losses: &[Option<Loss>], l: usize, g: Mat) -> (Step, Option<Mat>) {
    let scaled;
    let ag = match &losses[l] {
        Some(loss) => {
            scaled = scaled_rows(&g, &loss.cells);
            &scaled
        }
        None => &g,
    };
    let h = Lu::new(identity_minus(r_op(&j.up[l]).mul(ag)));
    let sigma = (l > 0).then(|| {
        let w = t_op(&j.up[l]).mul(ag);
        let v = h.right_solve(&w);
        let mut s = t_op(&j.down[l]).mul_left(&v);
        r_op(&j.down[l]).add_to(&mut s);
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

/// A lossless part of the stack as one junction: reflection `m`, the rest leaves.
fn composite(m: Mat) -> FaceOps {
    FaceOps::reflection_only(m)
}

/// A stack's grid problem with its clear layers above the highest and below the
/// lowest absorbing layer eliminated (see the module documentation): what every
/// wavelength with the same refractive indices shares.
#[derive(Debug, Clone)]
pub struct Reduced {
    /// The grid layers of the core.
    pub core: Range<usize>,
    /// The junctions of the core, its top met going up and its bottom met going down
    /// replaced by the eliminated layers.
    pub ops: Junctions,
    /// For `k = 1..=core.start`: `F_{k-1}` and the LU of `I - R^d_k F_{k-1}`.
    prefix: Vec<(Mat, Lu)>,
    /// The elimination steps of the layers below the core, from `core.end` on.
    suffix: Vec<Step>,
}

impl Reduced {
    /// Reduce `full` to the layers from the first to the last with `absorbing` set
    /// (all of them when none is), moving the core's junctions out of it.
    pub fn new(full: &mut Junctions, absorbing: &[bool]) -> Reduced {
        let layers = full.layers();
        let a0 = absorbing.iter().position(|&a| a).unwrap_or(0);
        let a1 = absorbing.iter().rposition(|&a| a).map_or(layers, |l| l + 1);
        if layers == 0 {
            return Reduced {
                core: 0..0,
                ops: full.clone(),
                prefix: vec![],
                suffix: vec![],
            };
        }
        // From the top: F_k on the grid of layer k.
        let mut prefix = Vec::with_capacity(a0);
        let mut f = r_op(&full.up[0]).to_dense();
        for k in 1..=a0 {
            let h = Lu::new(identity_minus(r_op(&full.down[k]).mul(&f)));
            let v = h.right_solve(&f);
            let mut next = t_op(&full.down[k]).mul(&t_op(&full.up[k]).mul_left(&v));
            r_op(&full.up[k]).add_to(&mut next);
            prefix.push((f, h));
            f = next;
        }
        // From the bottom: G before the absorption of layer a1 - 1.
        let clear = vec![None; layers];
        let mut suffix = Vec::with_capacity(layers - a1);
        let mut g = (a1 < layers).then(|| r_op(&full.down[layers]).to_dense());
        for l in (a1..layers).rev() {
            let (step, sigma) = eliminate(&*full, &clear, l, g.take().expect("G"));
            suffix.push(step);
            g = sigma;
        }
        suffix.reverse();
        // The core's junctions move out of `full`, which keeps what `sources` needs:
        // down[1..=a0] and up[a1..] (down[a0] and up[a1] are not the core's).
        let mut down: Vec<FaceOps> = Vec::with_capacity(a1 - a0 + 1);
        down.push(FaceOps::outside());
        for k in a0 + 1..=a1 {
            down.push(std::mem::replace(&mut full.down[k], FaceOps::outside()));
        }
        let mut up: Vec<FaceOps> = (a0..a1)
            .map(|k| std::mem::replace(&mut full.up[k], FaceOps::outside()))
            .collect();
        up.push(FaceOps::outside());
        if let Some(g) = g {
            *down.last_mut().expect("bottom") = composite(g);
        }
        if a0 > 0 {
            up[0] = composite(f);
        }
        Reduced {
            core: a0..a1,
            ops: Junctions {
                grids: full.grids[a0..a1].to_vec(),
                down,
                up,
            },
            prefix,
            suffix,
        }
    }

    /// The sources of the core for `src` on every grid layer of `full` (the
    /// junctions this was reduced from): what the eliminated layers send into it, and
    /// what leaves the leaf from them directly.
    pub fn sources(&self, full: &Junctions, src: &Sources) -> Sources {
        let (a0, a1) = (self.core.start, self.core.end);
        let layers = full.layers();
        let sum = |v: &[f64]| v.iter().sum::<f64>();
        let mut out = Sources {
            down: src.down[a0..a1].to_vec(),
            up: src.up[a0..a1].to_vec(),
            top: src.top,
            bottom: src.bottom,
        };
        if layers == 0 {
            return out;
        }
        if a0 > 0 {
            // D_{k-1} = F_{k-1} U_{k-1} + f_{k-1}, downward to the core.
            let mut f = src.down[0].clone();
            let mut total = sum(&src.down[a0]);
            for k in 1..=a0 {
                let (fm, h) = &self.prefix[k - 1];
                total += sum(&src.down[k - 1]) + sum(&src.up[k - 1]);
                let mut y = r_op(&full.down[k]).apply(&f);
                add(&mut y, &src.up[k - 1]);
                h.solve(&mut y);
                let mut w = fm.apply(&y);
                add(&mut w, &f);
                let mut next = t_op(&full.down[k]).apply(&w);
                add(&mut next, &src.down[k]);
                f = next;
            }
            out.top += total - sum(&f);
            out.down[0] = f;
        }
        if a1 < layers {
            // U_l = G_l D_l + g_l, upward to the core.
            let mut g = src.up[layers - 1].clone();
            let mut total = sum(&src.up[a1 - 1]);
            for l in (a1..layers).rev() {
                let st = &self.suffix[l - a1];
                total += sum(&src.down[l]) + sum(&src.up[l]);
                let mut z = r_op(&full.up[l]).apply(&g);
                add(&mut z, &src.down[l]);
                st.h.solve(&mut z);
                let mut u = st.g.apply(&z);
                add(&mut u, &g);
                let mut next = t_op(&full.up[l]).apply(&u);
                add(&mut next, &src.up[l - 1]);
                g = next;
            }
            out.bottom += total - sum(&g);
            *out.up.last_mut().expect("core") = g;
        }
        out
    }
}

/// The elimination of `core` (no clear layers at its bottom other than in a
/// lossless stack) at one wavelength.
pub fn sweep(core: &Junctions, losses: &[Option<Loss>]) -> Sweep {
    let layers = core.layers();
    let mut steps = Vec::with_capacity(layers);
    if layers > 0 {
        let mut g = scaled_columns(r_op(&core.down[layers]).to_dense(), &losses[layers - 1]);
        for l in (0..layers).rev() {
            let (step, s) = eliminate(core, losses, l, g);
            steps.push(step);
            g = match s {
                Some(s) => scaled_columns(s, &losses[l - 1]),
                None => Mat::new(0, 0),
            };
        }
    }
    steps.reverse();
    Sweep { steps }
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

    /// The same light on the grids with every two cells merged.
    pub fn coarsened(&self) -> Sources {
        let merge = |v: &Vec<Vec<f64>>| -> Vec<Vec<f64>> {
            v.iter()
                .map(|x| x.chunks_exact(2).map(|p| p[0] + p[1]).collect())
                .collect()
        };
        Sources {
            down: merge(&self.down),
            up: merge(&self.up),
            top: self.top,
            bottom: self.bottom,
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

/// The light leaving the top and the bottom of `core` for `src` on its layers.
pub fn respond(
    core: &Junctions,
    sweep: &Sweep,
    losses: &[Option<Loss>],
    src: &Sources,
) -> (f64, f64) {
    let layers = core.layers();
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
    let mut g: Vec<Vec<f64>> = core.grids.iter().map(|gr| vec![0.0; gr.n()]).collect();
    let mut z = g.clone();
    g[deepest] = src.up[deepest].clone();
    for l in (0..=deepest).rev() {
        let st = &sweep.steps[l];
        let mut r = if l == deepest && zero(&g[l]) {
            src.down[l].clone()
        } else {
            let mut r = r_op(&core.up[l]).apply(&absorb(&g[l], &losses[l]));
            add(&mut r, &src.down[l]);
            r
        };
        st.h.solve(&mut r);
        if l > 0 {
            let mut u = st.g.apply(&r);
            add(&mut u, &g[l]);
            let mut next = t_op(&core.up[l]).apply(&absorb(&u, &losses[l]));
            add(&mut next, &src.up[l - 1]);
            g[l - 1] = next;
        }
        z[l] = r;
    }
    // Downward.
    let mut d = z[0].clone();
    let mut u0 = sweep.steps[0].g.apply(&d);
    add(&mut u0, &g[0]);
    let top = src.top + escape(&core.up[0], &absorb(&u0, &losses[0]));
    for l in 1..layers {
        let mut y = t_op(&core.down[l]).apply(&absorb(&d, &losses[l - 1]));
        sweep.steps[l].h.solve(&mut y);
        add(&mut y, &z[l]);
        d = y;
    }
    let bottom = src.bottom + escape(&core.down[layers], &absorb(&d, &losses[layers - 1]));
    (top, bottom)
}

/// `masses(e, mu, g, out)`: the cell masses on the grid of grid layer `g` of the lobe
/// of exponent `e` about ideal cosine `mu`.
pub type Masses<'a> = dyn FnMut(f64, f64, usize, &mut [f64]) + 'a;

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
/// and what leaves to `src`; `masses(e, mu, g, out)` gives a lobe's cell masses on the
/// grid of grid layer `g`. Returns whether the sources depend on `losses` (whether the
/// beam crosses an absorbing layer before a lobe perturbs it).
#[allow(clippy::too_many_arguments)]
pub fn specular(
    stack: &Stack,
    losses: &[Option<Loss>],
    ops: &Operators,
    mu0: f64,
    from_top: bool,
    weight: f64,
    src: &mut Sources,
    masses: &mut Masses,
) -> bool {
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
    // The unknowns that light reaches without a lobe.
    let mut reach = vec![false; nu];
    for _ in 0..=nu {
        let mut changed = false;
        for &(c, coef, p, r) in &transfers {
            if let Route::Chain(i) = r {
                let from = c != 0.0 || coef.is_some_and(|(j, _)| reach[j]);
                if p > 0.0 && from && !reach[i] {
                    reach[i] = true;
                    changed = true;
                }
            }
        }
        if !changed {
            break;
        }
    }
    // Solve x = b + M x for the chain's amplitudes (all zero when light meets a lobe or
    // leaves at once).
    let mut x = vec![0.0; nu];
    if reach.iter().any(|&r| r) {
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
    // Whether an amplitude that reaches the grid or leaves crossed an absorbing layer.
    let depends = (0..nu).any(|j| reach[j] && losses[j % layers.max(1)].is_some());
    let grids = ops.grids();
    let mut buf: Vec<f64> = Vec::new();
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
                let g = ops.layer_map[layer].expect("no lobe leads into a collapsed layer");
                buf.resize(grids[g].n(), 0.0);
                masses(e, m, g, &mut buf);
                let v = if down {
                    &mut src.down[g]
                } else {
                    &mut src.up[g]
                };
                v.iter_mut().zip(&buf).for_each(|(a, b)| *a += amp * b);
            }
        }
    }
    depends
}
