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
//! Sources in the eliminated layers are carried into the core by the same
//! recurrences; the incident beam becomes such sources through the specular chain
//! ([`super::specular`]).

use super::dense::{Lu, Mat};
use super::grid::Grid;
use super::loss::Loss;
use super::op::Op;
use super::transfer::{FaceOps, Junctions};
use std::ops::Range;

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
