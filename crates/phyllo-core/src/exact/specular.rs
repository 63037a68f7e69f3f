//! The specular chain: the incident beam followed exactly until a lobe perturbs it.
//!
//! The incident beam (and, in a stack without lobes, every ray) has a single known
//! `mu` in each layer: that part is followed exactly as a small linear system of
//! amplitudes, and becomes a source on the grid where a lobe perturbs it (with the
//! lobe's cell masses at its exact cosine), or leaves the leaf.

use super::chain::Sources;
use super::dense::{Lu, Mat};
use super::loss::Loss;
use super::transfer::Operators;
use crate::fresnel::fresnel;
use crate::stack::{Face, Stack};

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
