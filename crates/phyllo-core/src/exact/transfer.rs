//! The transfer operators of one interface met from one side on the grids of the two
//! layers it joins, and of every interface of a stack.
//!
//! An interface met from one side sends the mass of arrival cell `j` to
//!
//! - reflection: `F_j` (Fresnel averaged over the cell) stays in cell `j` (no lobe),
//!   or is spread by the lobe kernel `K_e` about the same cosine;
//! - refraction: the conservative remap `P` of Snell's law ([`super::junction`]), or
//!   `K_e P` with a lobe.
//!
//! A lobe acts on the layer's own grid (`kernel::layer_kernel`: each cell's mass by
//! its density model to the exact cell boundaries; through a coarser common grid, a
//! cell split by a cut would be smeared with its neighbour, an error that changes
//! with where the cut falls and defeats extrapolation). `F_j = 1 - sum_m P[m, j]`, so
//! every column of reflection plus refraction sums to 1 exactly and a lossless stack
//! conserves energy to rounding.

use super::dense::Mat;
use super::grid::{cell_averages, edges, Grid};
use super::junction::{remap, Junction};
use super::kernel::Kernels;
use super::loss::Loss;
use super::op::Op;
use crate::stack::{Layer, Stack};
use std::sync::Arc;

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
    pub(super) fn layers(&self) -> usize {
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
    matches!(stack.layers()[l], Layer::Clear)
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
    /// sequence), with the lobe kernels of `kernels`; `None` if `stop` says so (checked
    /// before each face).
    pub fn new(
        stack: &Stack,
        base: usize,
        bisections: u32,
        kernels: &Kernels,
        stop: &dyn Fn() -> bool,
    ) -> Option<Operators> {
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
        let edges = edges(stack);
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
            .map(|k| (!stop()).then(|| FaceOps::new(&down_j[k], above(k), below(k), kernels)))
            .collect::<Option<_>>()?;
        let up = (0..kj)
            .map(|k| (!stop()).then(|| FaceOps::new(&up_j[k], below(k), above(k), kernels)))
            .collect::<Option<_>>()?;
        Some(Operators {
            layer_map,
            junctions: Junctions { grids, down, up },
        })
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
