//! The leaf as a BSDF for renderers: importance sampling by the model's own walk, and
//! a tabulated BSDF for evaluation and densities (multiple importance sampling).
//!
//! **Conventions.** A local frame whose `+z` is the adaxial normal (the leaf's face;
//! the shading normal in a renderer). Directions are unit vectors pointing away from
//! the surface: `wi` toward where the light comes from, `wo` toward where it leaves
//! (pbrt's and Mitsuba's convention). `wi.z > 0` lights the adaxial side, `wi.z < 0`
//! the abaxial side; `wi.z * wo.z > 0` is reflection, `< 0` transmission. The leaf is
//! isotropic about `z`. The BSDF `f(wi, wo)` (1/sr) is defined so that light of flux
//! `Phi` arriving from `wi` leaves into `d omega_o` with flux
//! `Phi f(wi, wo) |cos theta_o| d omega_o` (the goniophotometer's BRDF and BTDF, spec
//! 3.2); the leaf has air on both sides, so no `eta^2` radiance factor arises.
//!
//! **Sampling** ([`LeafBsdf::sample`]): the walk of spec 1.1 entering at the side `wi`
//! lights, started along `-wi`, is an exact importance sampler of `f |cos theta_o|`:
//! its exit direction is `wo`, and the weight `f |cos theta_o| / pdf` per wavelength
//! is the estimator's weight of that walk:
//! - models whose refractive indices do not vary with wavelength (`abm97`): one walk
//!   without absorption serves every wavelength, weighted by `exp(-a(lambda) L)`
//!   (spec 4.2; Russian roulette on the largest weight, unbiased);
//! - models whose indices vary (`abmb`, `abmu`): a hero-wavelength scheme with
//!   termination of the others (as pbrt-v4 does at dispersive interfaces): one of the
//!   `k` wavelengths, drawn uniformly, is walked with the analog estimator (spec 4.1)
//!   on its own stack, and gets weight `k` if the walk leaves the leaf; the others get
//!   0. Unbiased for every wavelength, at the price of colour noise.
//!
//! **Table** ([`BsdfTable`]): `f` tabulated per side of the light, incidence angle,
//! exit patch (polar band x azimuth relative to the plane of incidence) and
//! wavelength, measured by walks from a collimated beam, made symmetric about the
//! plane of incidence (the leaf is isotropic, so the mirror halves of each patch row
//! are averaged), and normalised so that at every tabulated incidence and wavelength
//! `sum f Omega_proj` equals the exact solver's reflectance and transmittance for a
//! collimated beam (spec 3.1 quantities without Monte Carlo noise). `pdf` tabulates
//! the density of `sample`'s `wo` per steradian: the exit distribution of walks
//! without absorption (exact for `abm97` with roulette off; with roulette the sampled
//! density leans slightly toward short paths, which only matters for MIS weights).
//! `eval` is bilinear in the exit direction (polar angle, azimuth) between patch
//! centres, where the tabulated values sit (constant beyond the first and last band's
//! centre), and the normalisation is of that interpolant's exact integral (see
//! [`integration_weights_sr`]), so no patch edges show in a render; `pdf` is constant
//! within a patch (its integral is then exactly 1). Both are linear between tabulated
//! incidences and wavelengths; wavelengths beyond the table's grid take its end values.

use crate::control::Control;
use crate::error::{check_range, Error, Result};
use crate::estimator::PathRecorder;
use crate::fastmath::exp_neg;
use crate::goniophotometer::Patches;
use crate::models::Leaf;
use crate::rng::{stream, uniform, WalkRng};
use crate::spectrophotometer::{Estimator, Request, Source, Spectrophotometer};
use crate::stack::Stack;
use crate::vec3::Vec3;
use crate::walk::{walk, AnalogAbsorption, Exit, Side};
use rayon::prelude::*;
use std::f64::consts::{FRAC_PI_2, TAU};

/// Key of the sampling streams: query `i` walks on `stream(seed, [SAMPLE_STREAM, key_i])`.
const SAMPLE_STREAM: u64 = 0x4253_4446; // "BSDF"

/// Key of the table's streams.
const TABLE_STREAM: u64 = 0x5441_424C; // "TABL"

/// Rays per block of the table's walks.
const TABLE_BLOCK: u64 = 4096;

/// The default incidence angles of a table, degrees.
pub const DEFAULT_INCIDENCE_DEG: [f64; 11] = [
    0.0, 10.0, 20.0, 30.0, 40.0, 50.0, 60.0, 70.0, 80.0, 85.0, 89.0,
];

/// The default division of a table's exit directions: 18 polar bands over the sphere
/// (9 per hemisphere, 10 degrees each) by 36 azimuth bins of 10 degrees.
pub const DEFAULT_PATCHES: Patches = Patches { theta: 18, phi: 36 };

/// The default walks per (side, incidence) of a table for models with constant
/// indices (one set of walks serves every wavelength).
pub const DEFAULT_TABLE_RAYS_WHITE: u64 = 200_000;

/// The default rays per (side, incidence, wavelength) for models whose indices vary.
pub const DEFAULT_TABLE_RAYS_ANALOG: u64 = 20_000;

/// The default table wavelengths of `leaf`: 400-800 nm every 10 nm for `abm97`
/// (the visible range a renderer samples, within the data), the data's range every
/// 50 nm for `abmb` and `abmu`.
pub fn default_table_wavelengths_nm(leaf: &Leaf) -> Vec<f64> {
    let (lo, hi) = leaf.wavelength_range_nm();
    let (lo, hi, step) = if leaf.indices_constant() {
        (lo, hi.min(800.0), 10.0)
    } else {
        (lo, hi, 50.0)
    };
    let n = ((hi - lo) / step + 1e-9).floor() as usize;
    (0..=n).map(|i| lo + step * i as f64).collect()
}

/// How the walk serves the wavelengths of one sample.
#[derive(Debug, Clone)]
enum Sampler {
    /// One walk without absorption for every wavelength (spec 4.2): the geometry and
    /// the medium's coefficient (1/cm) at every whole nanometre from `start_nm`.
    White {
        geometry: Stack,
        start_nm: f64,
        a_per_cm: Vec<f64>,
    },
    /// Hero wavelength, analog walk on the stack of that wavelength. The model's
    /// stacks are piecewise constant over bins of `step_nm` from `start_nm` (the
    /// reference program's look-up), so `stacks[i]` is exactly the stack of every
    /// wavelength in bin `i`.
    Hero {
        start_nm: f64,
        step_nm: f64,
        stacks: Vec<Stack>,
    },
}

/// One sampled exit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BsdfSample {
    /// The exit direction (unit, pointing away from the leaf); meaningless when
    /// `absorbed`.
    pub wo: Vec3,
    /// True when the walk left on the other side of the leaf.
    pub is_transmission: bool,
    /// True when the walk ended inside the leaf (every weight is 0).
    pub absorbed: bool,
}

/// The leaf as a BSDF: sampling by the walk; see the module documentation.
#[derive(Debug, Clone)]
pub struct LeafBsdf {
    leaf: Leaf,
    range_nm: (f64, f64),
    sampler: Sampler,
}

/// A batch of samples (row-major arrays).
#[derive(Debug, Clone, PartialEq)]
pub struct SampleBatch {
    /// Exit directions, `[n][3]`.
    pub wo: Vec<[f64; 3]>,
    /// Weights `f |cos theta_o| / pdf`, `[n][k]`.
    pub weight: Vec<f64>,
    /// Transmission flags, `[n]`.
    pub is_transmission: Vec<bool>,
    /// Absorbed flags, `[n]`.
    pub absorbed: Vec<bool>,
}

impl LeafBsdf {
    /// The sampler of `leaf` (milliseconds: it tabulates the leaf's absorption, or its
    /// stacks, over the data's range).
    pub fn new(leaf: &Leaf) -> Result<LeafBsdf> {
        leaf.validate()?;
        let range_nm = leaf.wavelength_range_nm();
        let sampler = if leaf.indices_constant() {
            let start = range_nm.0.ceil();
            let n = (range_nm.1.floor() - start) as usize + 1;
            let nodes: Vec<f64> = (0..n).map(|i| start + i as f64).collect();
            let (geometry, a) = crate::spectrophotometer::white_geometry(leaf, &nodes)?;
            Sampler::White {
                geometry,
                start_nm: start,
                a_per_cm: a,
            }
        } else {
            let (start, step) = leaf.piecewise_grid_nm().ok_or_else(|| {
                Error::invalid(
                    "leaf",
                    leaf.model(),
                    "a model with constant indices or a piecewise-constant data grid",
                )
            })?;
            let n = ((range_nm.1 - start) / step + 1e-9).floor() as usize + 1;
            let stacks = (0..n)
                .map(|i| leaf.stack((start + step * i as f64).min(range_nm.1)))
                .collect::<Result<Vec<_>>>()?;
            Sampler::Hero {
                start_nm: start,
                step_nm: step,
                stacks,
            }
        };
        Ok(LeafBsdf {
            leaf: leaf.clone(),
            range_nm,
            sampler,
        })
    }

    /// The leaf.
    pub fn leaf(&self) -> &Leaf {
        &self.leaf
    }

    /// The wavelengths `sample` accepts, nm (the model's data range).
    pub fn wavelength_range_nm(&self) -> (f64, f64) {
        self.range_nm
    }

    /// True when one walk serves every wavelength (path reuse); false for the
    /// hero-wavelength scheme.
    pub fn reuses_paths(&self) -> bool {
        matches!(self.sampler, Sampler::White { .. })
    }

    /// An error unless every wavelength lies in [`wavelength_range_nm`](Self::wavelength_range_nm).
    pub fn check_wavelengths(&self, wavelengths_nm: &[f64]) -> Result<()> {
        let (lo, hi) = self.range_nm;
        match wavelengths_nm
            .iter()
            .find(|w| !(w.is_finite() && **w >= lo && **w <= hi))
        {
            None => Ok(()),
            Some(w) => Err(Error::invalid(
                "wavelengths_nm",
                w,
                &format!("{lo} to {hi} nm (the {} model's data)", self.leaf.model()),
            )),
        }
    }

    /// The medium's coefficient at `w` (linear between whole nanometres: exact, since
    /// the model interpolates its data linearly on grids of 1 or 5 nm).
    #[inline]
    fn white_coefficient(start_nm: f64, a: &[f64], w: f64) -> f64 {
        let x = w - start_nm;
        let i = (x.floor().max(0.0) as usize).min(a.len() - 1);
        if i + 1 >= a.len() {
            return a[i];
        }
        let f = x - i as f64;
        a[i] * (1.0 - f) + a[i + 1] * f
    }

    /// Sample one exit for light from `wi` at `wavelengths_nm` (each checked by the
    /// caller with [`check_wavelengths`](Self::check_wavelengths)), writing
    /// `f |cos theta_o| / pdf` per wavelength into `weight`. A grazing `wi`
    /// (`wi.z == 0`) or a non-finite one gives an absorbed sample.
    pub fn sample(
        &self,
        wi: Vec3,
        wavelengths_nm: &[f64],
        rng: &mut WalkRng,
        roulette: bool,
        weight: &mut [f64],
    ) -> BsdfSample {
        weight.iter_mut().for_each(|w| *w = 0.0);
        let absorbed = BsdfSample {
            wo: Vec3::new(0.0, 0.0, 0.0),
            is_transmission: false,
            absorbed: true,
        };
        let len = wi.length();
        if !(len.is_finite() && len > 0.0 && wi.z != 0.0) || wavelengths_nm.is_empty() {
            return absorbed;
        }
        let wi = wi * (1.0 / len);
        let side = if wi.z > 0.0 {
            Side::Adaxial
        } else {
            Side::Abaxial
        };
        let d0 = -wi;
        let exit_of = |e: Exit, wo: Vec3| match e {
            Exit::Absorbed => absorbed,
            Exit::Top | Exit::Bottom => BsdfSample {
                wo,
                is_transmission: (e == Exit::Bottom) == (side == Side::Adaxial),
                absorbed: false,
            },
        };
        match &self.sampler {
            Sampler::White {
                geometry,
                start_nm,
                a_per_cm,
            } => {
                let mut a_min = f64::INFINITY;
                for (w, &l) in weight.iter_mut().zip(wavelengths_nm) {
                    *w = Self::white_coefficient(*start_nm, a_per_cm, l);
                    a_min = a_min.min(*w);
                }
                let mut rec = PathRecorder::new(a_min, roulette && a_min > 0.0);
                let o = walk(geometry, side, d0, rng, &mut rec);
                let s = exit_of(o.exit, o.direction);
                if s.absorbed {
                    weight.iter_mut().for_each(|w| *w = 0.0);
                } else {
                    for w in weight.iter_mut() {
                        // spec 4.2: exp(-a L) per wavelength, times the roulette factor.
                        let x = if *w == 0.0 { 0.0 } else { -*w * rec.path_cm };
                        *w = rec.factor * exp_neg(x);
                    }
                }
                s
            }
            Sampler::Hero {
                start_nm,
                step_nm,
                stacks,
            } => {
                let k = wavelengths_nm.len();
                let j = ((uniform(rng) * k as f64) as usize).min(k - 1);
                let x = (wavelengths_nm[j] - start_nm) / step_nm;
                let i = ((x + 1e-9).floor().max(0.0) as usize).min(stacks.len() - 1);
                let o = walk(&stacks[i], side, d0, rng, &mut AnalogAbsorption);
                let s = exit_of(o.exit, o.direction);
                if !s.absorbed {
                    weight[j] = k as f64;
                }
                s
            }
        }
    }

    /// Sample `wi.len()` queries in parallel: query `i` with wavelengths
    /// `wavelengths_nm[i * k..(i + 1) * k]` (or the same `k` for all when
    /// `wavelengths_nm.len() == k`), on the stream keyed by `(seed, keys[i])` (`i`
    /// without keys): the same result for any thread count.
    #[allow(clippy::too_many_arguments)] // the batch call's parameters, as Python's
    pub fn sample_batch(
        &self,
        wi: &[[f64; 3]],
        wavelengths_nm: &[f64],
        k: usize,
        seed: u64,
        keys: Option<&[u64]>,
        roulette: bool,
        control: &Control,
    ) -> Result<SampleBatch> {
        let n = wi.len();
        let shared = wavelength_layout(wavelengths_nm, n, k)?;
        if let Some(keys) = keys {
            if keys.len() != n {
                return Err(Error::invalid(
                    "keys",
                    format!("{} keys", keys.len()),
                    &format!("one per sample ({n})"),
                ));
            }
        }
        self.check_wavelengths(wavelengths_nm)?;
        let mut out = SampleBatch {
            wo: vec![[0.0; 3]; n],
            weight: vec![0.0; n * k],
            is_transmission: vec![false; n],
            absorbed: vec![false; n],
        };
        const CHUNK: usize = 1024;
        let run = |c: usize,
                   wo: &mut [[f64; 3]],
                   weight: &mut [f64],
                   tr: &mut [bool],
                   ab: &mut [bool]| {
            for q in 0..wo.len() {
                let i = c * CHUNK + q;
                let key = keys.map_or(i as u64, |k| k[i]);
                let mut rng = stream(seed, &[SAMPLE_STREAM, key]);
                let lam = if shared {
                    wavelengths_nm
                } else {
                    &wavelengths_nm[i * k..(i + 1) * k]
                };
                let [x, y, z] = wi[i];
                let s = self.sample(
                    Vec3::new(x, y, z),
                    lam,
                    &mut rng,
                    roulette,
                    &mut weight[q * k..(q + 1) * k],
                );
                wo[q] = [s.wo.x, s.wo.y, s.wo.z];
                tr[q] = s.is_transmission;
                ab[q] = s.absorbed;
            }
        };
        if n <= CHUNK {
            run(
                0,
                &mut out.wo,
                &mut out.weight,
                &mut out.is_transmission,
                &mut out.absorbed,
            );
            return Ok(out);
        }
        control.install(|| {
            out.wo
                .par_chunks_mut(CHUNK)
                .zip(out.weight.par_chunks_mut(CHUNK * k))
                .zip(out.is_transmission.par_chunks_mut(CHUNK))
                .zip(out.absorbed.par_chunks_mut(CHUNK))
                .enumerate()
                .try_for_each(|(c, (((wo, w), tr), ab))| {
                    control.check_cancel()?;
                    run(c, wo, w, tr, ab);
                    control.report(wo.len() as u64);
                    Ok(())
                })
        })?;
        Ok(out)
    }
}

/// The tabulated BSDF; layout row-major, see the field docs. Side index 0 is light on
/// the adaxial side, 1 on the abaxial side.
#[derive(Debug, Clone, PartialEq)]
pub struct BsdfTable {
    /// Tabulated wavelengths, nm, increasing.
    pub wavelengths_nm: Vec<f64>,
    /// Tabulated incidence angles (polar angle of `wi` from the normal of its side),
    /// degrees, increasing, in `[0, 90)`.
    pub incidence_deg: Vec<f64>,
    /// Exit patches: `patches.theta / 2` polar bands per hemisphere (0 = along the
    /// normal of the exit hemisphere) by `patches.phi` azimuth bins centred on
    /// multiples of `360 / phi` degrees from the forward direction (the azimuth of
    /// `-wi`: the specular direction for reflection, straight through for
    /// transmission).
    pub patches: Patches,
    /// BRDF, 1/sr, `[side][incidence][band][bin][wavelength]`: the value at each
    /// patch's centre (the walks' patch average, normalised with
    /// [`integration_weights_sr`]).
    pub brdf: Vec<f64>,
    /// BTDF, 1/sr, same layout.
    pub btdf: Vec<f64>,
    /// Density of sampled exits into the reflection hemisphere, 1/sr,
    /// `[side][incidence][band][bin]`.
    pub pdf_reflect: Vec<f64>,
    /// The same for the transmission hemisphere.
    pub pdf_transmit: Vec<f64>,
    /// Directional-hemispherical reflectance the BRDF integrates to,
    /// `[side][incidence][wavelength]`.
    pub reflectance: Vec<f64>,
    /// Transmittance the BTDF integrates to, same layout.
    pub transmittance: Vec<f64>,
    /// Walks behind each (side, incidence) (constant indices) or each (side,
    /// incidence, wavelength) (varying indices).
    pub rays: u64,
    /// The seed of the table's walks.
    pub seed: u64,
}

/// Counts per patch and weight sums per patch and wavelength of one (side, incidence,
/// wavelength) task.
type PatchSums = (Vec<u64>, Vec<f64>);

/// Counts and weight sums of one block of table walks.
struct BlockSums {
    /// `[hemisphere (0 reflect, 1 transmit)][patch]`.
    counts: Vec<u64>,
    /// `[hemisphere][patch][wavelength]`.
    sums: Vec<f64>,
}

/// `W_i = integral of h_i(theta) cos(theta) d omega` over a hemisphere for the
/// interpolation basis of one patch centre in polar band `i` (`h_i` the hat function
/// of [`BsdfTable::eval`]'s bilinear interpolation, constant beyond the first and last
/// centre; the azimuth hats integrate to one bin width each), sr: `sum_p f_p W_(band p)`
/// is the exact integral of the interpolated `f |cos theta|`. The bands sum to `pi`.
pub fn integration_weights_sr(p: &Patches) -> Vec<f64> {
    let nb = p.per_hemisphere();
    let dt = FRAC_PI_2 / nb as f64;
    let dphi = TAU / p.phi as f64;
    // Gauss-Legendre (8 nodes) on each half band: the integrand (linear x sin 2 theta / 2)
    // is smooth there, so this is exact to rounding.
    let (x, w) = crate::exact::quadrature::gauss_legendre(8);
    let mut out = vec![0.0; nb];
    for half in 0..2 * nb {
        let (a, b) = (half as f64 * 0.5 * dt, (half + 1) as f64 * 0.5 * dt);
        for (xq, wq) in x.iter().zip(w.iter()) {
            // Nodes and weights on [0, 1].
            let theta = a + (b - a) * xq;
            let jac = (b - a) * wq;
            let g = theta.cos() * theta.sin() * jac * dphi;
            let t = theta / dt - 0.5;
            if t <= 0.0 {
                out[0] += g;
            } else if t >= (nb - 1) as f64 {
                out[nb - 1] += g;
            } else {
                let i = t as usize;
                let f = t - i as f64;
                out[i] += g * (1.0 - f);
                out[i + 1] += g * f;
            }
        }
    }
    out
}

/// Solid angle of a patch in polar band `i`, sr.
fn solid_angle_sr(p: &Patches, i: usize) -> f64 {
    let n = p.per_hemisphere() as f64;
    let t1 = FRAC_PI_2 * i as f64 / n;
    let t2 = FRAC_PI_2 * (i + 1) as f64 / n;
    // cos t1 - cos t2 = 2 sin((t2 + t1)/2) sin((t2 - t1)/2).
    2.0 * (0.5 * (t1 + t2)).sin() * (0.5 * (t2 - t1)).sin() * (TAU / p.phi as f64)
}

/// The in-plane components `(x, y)` of exit `wo` in the frame rotated about `z` so that
/// the forward azimuth (that of `-wi`) is `+x` (any azimuth for normal incidence).
#[inline]
fn forward_frame(wi: Vec3, wo: Vec3) -> (f64, f64) {
    let (fx, fy) = (-wi.x, -wi.y);
    let r = (fx * fx + fy * fy).sqrt();
    let (c, s) = if r > 1e-12 {
        (fx / r, fy / r)
    } else {
        (1.0, 0.0)
    };
    (wo.x * c + wo.y * s, -wo.x * s + wo.y * c)
}

/// The table's patch index of exit `wo` for light from `wi` (both in the leaf frame):
/// the patch of [`Patches::index`] in the forward frame.
#[inline]
pub fn patch_of(p: &Patches, wi: Vec3, wo: Vec3) -> usize {
    let (x, y) = forward_frame(wi, wo);
    p.index(wo.z.abs(), x, y)
}

/// Walk one block of a table from a collimated beam along `d0` onto `side`: counts per
/// exit patch, and with `a` (the medium's coefficients, 1/cm, per table wavelength)
/// the weights `exp(-a L)` of walks on the absorption-free `stack` without roulette;
/// without `a`, analog walks on `stack`.
fn table_block(
    stack: &Stack,
    side: Side,
    d0: Vec3,
    rays: u64,
    rng: &mut WalkRng,
    a: Option<&[f64]>,
    p: &Patches,
) -> BlockSums {
    let np = p.len();
    let nw = a.map_or(0, |a| a.len());
    let mut b = BlockSums {
        counts: vec![0; 2 * np],
        sums: vec![0.0; 2 * np * nw],
    };
    let wi = -d0;
    for _ in 0..rays {
        let (exit, dir, path) = match a {
            Some(_) => {
                let mut rec = PathRecorder::new(0.0, false);
                let o = walk(stack, side, d0, rng, &mut rec);
                (o.exit, o.direction, rec.path_cm)
            }
            None => {
                let o = walk(stack, side, d0, rng, &mut AnalogAbsorption);
                (o.exit, o.direction, 0.0)
            }
        };
        if exit == Exit::Absorbed {
            continue;
        }
        let reflected = (exit == Exit::Top) == (side == Side::Adaxial);
        let h = usize::from(!reflected);
        let idx = h * np + patch_of(p, wi, dir);
        b.counts[idx] += 1;
        if let Some(a) = a {
            let row = &mut b.sums[idx * nw..(idx + 1) * nw];
            for (s, &aj) in row.iter_mut().zip(a) {
                let x = if aj == 0.0 { 0.0 } else { -aj * path };
                *s += exp_neg(x);
            }
        }
    }
    b
}

/// The collimated beam at `incidence_deg` onto `side`, travelling toward `-x`.
fn beam(side: Side, incidence_deg: f64) -> Vec3 {
    let (s, c) = incidence_deg.to_radians().sin_cos();
    match side {
        Side::Adaxial => Vec3::new(-s, 0.0, -c),
        Side::Abaxial => Vec3::new(-s, 0.0, c),
    }
}

/// Run the blocks of one table task in parallel and merge them in block order
/// (identical sums for any thread count).
fn table_task(
    control: &Control,
    rays: u64,
    keys: [u64; 4],
    seed: u64,
    f: impl Fn(u64, &mut WalkRng) -> BlockSums + Sync,
) -> Result<BlockSums> {
    let nblocks = rays.div_ceil(TABLE_BLOCK);
    let blocks: Vec<BlockSums> = (0..nblocks)
        .into_par_iter()
        .map(|b| {
            control.check_cancel()?;
            let n = TABLE_BLOCK.min(rays - b * TABLE_BLOCK);
            let mut rng = stream(seed, &[TABLE_STREAM, keys[0], keys[1], keys[2], keys[3], b]);
            let out = f(n, &mut rng);
            control.report(n);
            Ok(out)
        })
        .collect::<Result<_>>()?;
    let mut it = blocks.into_iter();
    let mut acc = it.next().expect("at least one block");
    for b in it {
        acc.counts
            .iter_mut()
            .zip(&b.counts)
            .for_each(|(a, x)| *a += x);
        acc.sums.iter_mut().zip(&b.sums).for_each(|(a, x)| *a += x);
    }
    Ok(acc)
}

impl BsdfTable {
    /// Measure the table of `leaf` at `wavelengths_nm` (increasing, in the data's
    /// range), `incidence_deg` (increasing, in `[0, 90)`), into `patches` (an even
    /// number of azimuth bins), with `rays` walks per (side, incidence) for models
    /// with constant indices, per (side, incidence, wavelength) otherwise.
    pub fn build(
        leaf: &Leaf,
        wavelengths_nm: &[f64],
        incidence_deg: &[f64],
        patches: Patches,
        rays: u64,
        seed: u64,
        control: &Control,
    ) -> Result<BsdfTable> {
        leaf.validate()?;
        check_increasing("wavelengths_nm", wavelengths_nm)?;
        check_increasing("incidence_deg", incidence_deg)?;
        for &a in incidence_deg {
            check_range("incidence_deg", a, 0.0, true, 90.0, false)?;
        }
        Patches::new(patches.theta, patches.phi)?;
        if !patches.phi.is_multiple_of(2) {
            return Err(Error::invalid(
                "patches",
                format!("{}x{}", patches.theta, patches.phi),
                "an even number of azimuth bins (the table is symmetric about the plane of incidence)",
            ));
        }
        if rays == 0 {
            return Err(Error::invalid("rays", 0, "a positive integer"));
        }
        let stacks: Vec<Stack> = wavelengths_nm
            .iter()
            .map(|&w| leaf.stack(w))
            .collect::<Result<_>>()?;
        let (nw, ni, np) = (wavelengths_nm.len(), incidence_deg.len(), patches.len());
        let sides = [Side::Adaxial, Side::Abaxial];
        let mut t = BsdfTable {
            wavelengths_nm: wavelengths_nm.to_vec(),
            incidence_deg: incidence_deg.to_vec(),
            patches,
            brdf: vec![0.0; 2 * ni * np * nw],
            btdf: vec![0.0; 2 * ni * np * nw],
            pdf_reflect: vec![0.0; 2 * ni * np],
            pdf_transmit: vec![0.0; 2 * ni * np],
            reflectance: vec![0.0; 2 * ni * nw],
            transmittance: vec![0.0; 2 * ni * nw],
            rays,
            seed,
        };
        let white = leaf.indices_constant();
        let geometry_a = if white {
            Some(crate::spectrophotometer::white_geometry(
                leaf,
                wavelengths_nm,
            )?)
        } else {
            None
        };
        for (s, &side) in sides.iter().enumerate() {
            for (k, &inc) in incidence_deg.iter().enumerate() {
                let d0 = beam(side, inc);
                let keys = |w: u64| [side as u64, inc.to_bits(), w, 0];
                // The density of exits: walks without absorption.
                let (geo_counts, per_wavelength): (Vec<u64>, Vec<PatchSums>) = match &geometry_a {
                    Some((geometry, a)) => {
                        let b = table_task(control, rays, keys(u64::MAX), seed, |n, rng| {
                            table_block(geometry, side, d0, n, rng, Some(a), &patches)
                        })?;
                        (b.counts, vec![(Vec::new(), b.sums)])
                    }
                    None => {
                        let mid = &stacks[nw / 2];
                        let geometry = mid.with_absorption(|_, _| 0.0)?;
                        let g = table_task(control, rays, keys(u64::MAX), seed, |n, rng| {
                            table_block(&geometry, side, d0, n, rng, None, &patches)
                        })?;
                        let mut per = Vec::with_capacity(nw);
                        for (w, stack) in stacks.iter().enumerate() {
                            let b = table_task(
                                control,
                                rays,
                                keys(wavelengths_nm[w].to_bits()),
                                seed,
                                |n, rng| table_block(stack, side, d0, n, rng, None, &patches),
                            )?;
                            per.push((b.counts, Vec::new()));
                        }
                        (g.counts, per)
                    }
                };
                t.fill(s, k, &geo_counts, &per_wavelength, white);
            }
        }
        t.normalise(leaf, control)?;
        Ok(t)
    }

    /// Fill side `s`, incidence `k` from counts (and weight sums) of its walks:
    /// BDFs per patch, symmetrised about the plane of incidence.
    fn fill(&mut self, s: usize, k: usize, geo: &[u64], per: &[(Vec<u64>, Vec<f64>)], white: bool) {
        let p = self.patches;
        let (nw, ni, np) = (self.wavelengths_nm.len(), self.incidence_deg.len(), p.len());
        let rays = self.rays as f64;
        let mirror = |idx: usize| {
            let (i, j) = (idx / p.phi, idx % p.phi);
            i * p.phi + (p.phi - j) % p.phi
        };
        let exited: u64 = geo.iter().sum();
        for h in 0..2 {
            let pdf = if h == 0 {
                &mut self.pdf_reflect
            } else {
                &mut self.pdf_transmit
            };
            for idx in 0..np {
                let c = 0.5 * (geo[h * np + idx] + geo[h * np + mirror(idx)]) as f64;
                let omega = solid_angle_sr(&p, idx / p.phi);
                pdf[(s * ni + k) * np + idx] = c / (exited.max(1) as f64 * omega);
            }
            let bdf = if h == 0 {
                &mut self.brdf
            } else {
                &mut self.btdf
            };
            for idx in 0..np {
                let omega = p.projected_solid_angle_sr(idx / p.phi);
                let (a, b) = (h * np + idx, h * np + mirror(idx));
                for w in 0..nw {
                    let v = if white {
                        let sums = &per[0].1;
                        0.5 * (sums[a * nw + w] + sums[b * nw + w])
                    } else {
                        let counts = &per[w].0;
                        0.5 * (counts[a] + counts[b]) as f64
                    };
                    bdf[((s * ni + k) * np + idx) * nw + w] = v / (rays * omega);
                }
            }
        }
    }

    /// Scale each (side, incidence, wavelength) so that the interpolated BRDF and BTDF
    /// integrate to the exact solver's reflectance and transmittance for a collimated
    /// beam.
    fn normalise(&mut self, leaf: &Leaf, control: &Control) -> Result<()> {
        let p = self.patches;
        let weights = integration_weights_sr(&p);
        let (nw, ni, np) = (self.wavelengths_nm.len(), self.incidence_deg.len(), p.len());
        for (k, &inc) in self.incidence_deg.clone().iter().enumerate() {
            let instrument = Spectrophotometer::new(Source::Collimated, inc)?;
            let request = Request::new(
                vec![Side::Adaxial, Side::Abaxial],
                self.wavelengths_nm.clone(),
                1,
                self.seed,
            )
            .with_estimator(Estimator::Exact);
            let spectrum = instrument.measure(leaf, &request, control)?;
            for (s, side) in spectrum.sides.iter().enumerate() {
                for w in 0..nw {
                    let targets = [side.reflectance[w], side.transmittance[w]];
                    for (h, &target) in targets.iter().enumerate() {
                        let bdf = if h == 0 {
                            &mut self.brdf
                        } else {
                            &mut self.btdf
                        };
                        let at = |idx: usize| ((s * ni + k) * np + idx) * nw + w;
                        let total: f64 =
                            (0..np).map(|idx| bdf[at(idx)] * weights[idx / p.phi]).sum();
                        if total > 0.0 {
                            let scale = target.max(0.0) / total;
                            (0..np).for_each(|idx| bdf[at(idx)] *= scale);
                        }
                        let out = if h == 0 {
                            &mut self.reflectance
                        } else {
                            &mut self.transmittance
                        };
                        out[(s * ni + k) * nw + w] =
                            if total > 0.0 { target.max(0.0) } else { 0.0 };
                    }
                }
            }
        }
        Ok(())
    }

    /// Check the shapes and values of a table assembled by hand (from a file).
    pub fn validate(&self) -> Result<()> {
        check_increasing("wavelengths_nm", &self.wavelengths_nm)?;
        check_increasing("incidence_deg", &self.incidence_deg)?;
        for &a in &self.incidence_deg {
            check_range("incidence_deg", a, 0.0, true, 90.0, false)?;
        }
        Patches::new(self.patches.theta, self.patches.phi)?;
        let (nw, ni, np) = (
            self.wavelengths_nm.len(),
            self.incidence_deg.len(),
            self.patches.len(),
        );
        let shapes = [
            ("brdf", self.brdf.len(), 2 * ni * np * nw),
            ("btdf", self.btdf.len(), 2 * ni * np * nw),
            ("pdf_reflect", self.pdf_reflect.len(), 2 * ni * np),
            ("pdf_transmit", self.pdf_transmit.len(), 2 * ni * np),
            ("reflectance", self.reflectance.len(), 2 * ni * nw),
            ("transmittance", self.transmittance.len(), 2 * ni * nw),
        ];
        for (name, got, want) in shapes {
            if got != want {
                return Err(Error::invalid(
                    name,
                    format!("{got} values"),
                    &format!("{want} (2 sides x {ni} incidences x {np} patches x {nw} wavelengths as applicable)"),
                ));
            }
        }
        for (name, v) in [
            ("brdf", &self.brdf),
            ("btdf", &self.btdf),
            ("pdf_reflect", &self.pdf_reflect),
            ("pdf_transmit", &self.pdf_transmit),
        ] {
            if let Some(x) = v.iter().find(|x| !(x.is_finite() && **x >= 0.0)) {
                return Err(Error::invalid(name, x, "finite values >= 0"));
            }
        }
        Ok(())
    }

    /// Bracket `x` in the increasing grid `g`: `(i, f)` with value `(1-f) g_i + f g_{i+1}`,
    /// clamped to the ends.
    #[inline]
    fn bracket(g: &[f64], x: f64) -> (usize, f64) {
        if g.len() == 1 || x <= g[0] {
            return (0, 0.0);
        }
        let last = g.len() - 1;
        if x >= g[last] {
            return (last - 1, 1.0);
        }
        let i = g.partition_point(|&v| v <= x) - 1;
        (i, (x - g[i]) / (g[i + 1] - g[i]))
    }

    /// Side, incidence bracket, hemisphere and the unit `wi`, `wo` of a query; `None`
    /// when grazing.
    #[inline]
    fn locate(&self, wi: Vec3, wo: Vec3) -> Option<Query> {
        let (li, lo) = (wi.length(), wo.length());
        if !(li > 0.0 && lo > 0.0 && li.is_finite() && lo.is_finite()) || wi.z == 0.0 || wo.z == 0.0
        {
            return None;
        }
        let (wi, wo) = (wi * (1.0 / li), wo * (1.0 / lo));
        let s = usize::from(wi.z < 0.0);
        let inc = wi.z.abs().min(1.0).acos().to_degrees();
        let h = usize::from(wi.z * wo.z < 0.0);
        Some(Query {
            side: s,
            incidence: Self::bracket(&self.incidence_deg, inc),
            hemisphere: h,
            wi,
            wo,
        })
    }

    /// The exit direction's position among the patch centres: `(i0, i1, fi)` in polar
    /// bands (clamped to the first and last centre) and `(j0, j1, fj)` in azimuth bins
    /// (periodic), for bilinear interpolation.
    #[inline]
    fn centres(&self, wi: Vec3, wo: Vec3) -> ((usize, usize, f64), (usize, usize, f64)) {
        let p = &self.patches;
        let nb = p.per_hemisphere();
        let t = wo.z.abs().min(1.0).acos() * (nb as f64 / FRAC_PI_2) - 0.5;
        let band = if t <= 0.0 {
            (0, 0, 0.0)
        } else if t >= (nb - 1) as f64 {
            (nb - 1, nb - 1, 0.0)
        } else {
            let i = t as usize;
            (i, i + 1, t - i as f64)
        };
        // Azimuth from the forward direction (that of -wi), in bins.
        let (x, y) = forward_frame(wi, wo);
        let u = y.atan2(x) * (p.phi as f64 / TAU);
        let fl = u.floor();
        let j0 = (fl as i64).rem_euclid(p.phi as i64) as usize;
        (band, (j0, (j0 + 1) % p.phi, u - fl))
    }

    /// The BSDF `f(wi, wo)`, 1/sr, at each of `wavelengths_nm` into `out` (without the
    /// cosine factor; 0 for grazing directions): bilinear in the exit direction between
    /// patch centres (polar angle, azimuth), linear in incidence and wavelength.
    pub fn eval(&self, wi: Vec3, wo: Vec3, wavelengths_nm: &[f64], out: &mut [f64]) {
        let Some(Query {
            side: s,
            incidence: (k, fk),
            hemisphere: h,
            wi,
            wo,
        }) = self.locate(wi, wo)
        else {
            out.iter_mut().for_each(|o| *o = 0.0);
            return;
        };
        let ((i0, i1, fi), (j0, j1, fj)) = self.centres(wi, wo);
        let (nw, ni, np, phi) = (
            self.wavelengths_nm.len(),
            self.incidence_deg.len(),
            self.patches.len(),
            self.patches.phi,
        );
        let bdf = if h == 0 { &self.brdf } else { &self.btdf };
        let k1 = (k + 1).min(ni - 1);
        // (incidence, patch, weight) of the 8 table rows that mix.
        let mut rows = [(0usize, 0.0f64); 8];
        let mut n = 0;
        for (kk, wk) in [(k, 1.0 - fk), (k1, fk)] {
            for (ii, wi_) in [(i0, 1.0 - fi), (i1, fi)] {
                for (jj, wj) in [(j0, 1.0 - fj), (j1, fj)] {
                    rows[n] = (((s * ni + kk) * np + ii * phi + jj) * nw, wk * wi_ * wj);
                    n += 1;
                }
            }
        }
        for (o, &l) in out.iter_mut().zip(wavelengths_nm) {
            let (w, fw) = Self::bracket(&self.wavelengths_nm, l);
            let w1 = (w + 1).min(nw - 1);
            *o = rows
                .iter()
                .map(|&(r, wt)| wt * (bdf[r + w] * (1.0 - fw) + bdf[r + w1] * fw))
                .sum();
        }
    }

    /// The density of sampled exits `pdf(wi, wo)`, 1/sr (0 for grazing directions).
    pub fn pdf(&self, wi: Vec3, wo: Vec3) -> f64 {
        let Some(Query {
            side: s,
            incidence: (k, fk),
            hemisphere: h,
            wi,
            wo,
        }) = self.locate(wi, wo)
        else {
            return 0.0;
        };
        let idx = patch_of(&self.patches, wi, wo);
        let (ni, np) = (self.incidence_deg.len(), self.patches.len());
        let pdf = if h == 0 {
            &self.pdf_reflect
        } else {
            &self.pdf_transmit
        };
        let k1 = (k + 1).min(ni - 1);
        pdf[(s * ni + k) * np + idx] * (1.0 - fk) + pdf[(s * ni + k1) * np + idx] * fk
    }

    /// [`eval`](Self::eval) for many queries in parallel: `wi`, `wo` `[n][3]`,
    /// wavelengths `k` shared or `[n][k]`; returns `[n][k]`.
    pub fn eval_batch(
        &self,
        wi: &[[f64; 3]],
        wo: &[[f64; 3]],
        wavelengths_nm: &[f64],
        k: usize,
    ) -> Result<Vec<f64>> {
        let n = check_pairs(wi, wo)?;
        let shared = wavelength_layout(wavelengths_nm, n, k)?;
        if let Some(w) = wavelengths_nm.iter().find(|w| !w.is_finite()) {
            return Err(Error::invalid(
                "wavelengths_nm",
                w,
                "finite wavelengths, nm",
            ));
        }
        let mut out = vec![0.0; n * k];
        let v = |a: [f64; 3]| Vec3::new(a[0], a[1], a[2]);
        out.par_chunks_mut(k).enumerate().for_each(|(i, o)| {
            let lam = if shared {
                wavelengths_nm
            } else {
                &wavelengths_nm[i * k..(i + 1) * k]
            };
            self.eval(v(wi[i]), v(wo[i]), lam, o);
        });
        Ok(out)
    }

    /// [`pdf`](Self::pdf) for many queries in parallel.
    pub fn pdf_batch(&self, wi: &[[f64; 3]], wo: &[[f64; 3]]) -> Result<Vec<f64>> {
        check_pairs(wi, wo)?;
        let v = |a: [f64; 3]| Vec3::new(a[0], a[1], a[2]);
        Ok(wi
            .par_iter()
            .zip(wo.par_iter())
            .map(|(&a, &b)| self.pdf(v(a), v(b)))
            .collect())
    }

    /// Solid angle of a patch in polar band `i`, sr (for integrating `pdf`).
    pub fn solid_angle_sr(&self, i: usize) -> f64 {
        solid_angle_sr(&self.patches, i)
    }
}

/// A located table query (see [`BsdfTable::locate`]).
struct Query {
    /// Side of the light: 0 adaxial, 1 abaxial.
    side: usize,
    /// Incidence bracket `(k, f)`.
    incidence: (usize, f64),
    /// Exit hemisphere: 0 reflection, 1 transmission.
    hemisphere: usize,
    /// Unit directions.
    wi: Vec3,
    wo: Vec3,
}

/// Check that `wavelengths_nm` holds `k >= 1` wavelengths shared by all `n` queries
/// or `k` per query; true when shared.
fn wavelength_layout(wavelengths_nm: &[f64], n: usize, k: usize) -> Result<bool> {
    if k == 0 {
        return Err(Error::invalid(
            "wavelengths_nm",
            "(none)",
            "at least one wavelength per query",
        ));
    }
    let shared = wavelengths_nm.len() == k;
    if !shared && wavelengths_nm.len() != n * k {
        return Err(Error::invalid(
            "wavelengths_nm",
            format!("{} values", wavelengths_nm.len()),
            &format!("{k} (shared) or {} ({n} queries x {k})", n * k),
        ));
    }
    Ok(shared)
}

fn check_pairs(wi: &[[f64; 3]], wo: &[[f64; 3]]) -> Result<usize> {
    if wi.len() != wo.len() {
        return Err(Error::invalid(
            "wo",
            format!("{} directions", wo.len()),
            &format!("as many as wi ({})", wi.len()),
        ));
    }
    Ok(wi.len())
}

fn check_increasing(field: &str, v: &[f64]) -> Result<()> {
    if v.is_empty() {
        return Err(Error::invalid(field, "(none)", "at least one value"));
    }
    if let Some(x) = v.iter().find(|x| !x.is_finite()) {
        return Err(Error::invalid(field, x, "finite values"));
    }
    if v.windows(2).any(|w| w[1] <= w[0]) {
        return Err(Error::invalid(
            field,
            format!("{v:?}"),
            "strictly increasing values",
        ));
    }
    Ok(())
}
