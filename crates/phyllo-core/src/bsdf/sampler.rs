//! Sampling the leaf's BSDF by its own walk (see the module documentation of
//! [`crate::bsdf`]).

use super::wavelength_layout;
use crate::beer;
use crate::control::Control;
use crate::error::{Error, Result};
use crate::estimator::PathRecorder;
use crate::models::Leaf;
use crate::rng::{stream, uniform, WalkRng};
use crate::source::Side;
use crate::stack::Stack;
use crate::vec3::Vec3;
use crate::walk::{walk, AnalogAbsorption, Exit};
use rayon::prelude::*;

/// Key of the sampling streams: query `i` walks on `stream(seed, [SAMPLE_STREAM, key_i])`.
const SAMPLE_STREAM: u64 = 0x4253_4446; // "BSDF"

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
            let (geometry, a) = crate::estimator::white_geometry(leaf, &nodes)?;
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
                        *w = rec.factor * beer::attenuation(*w, rec.path_cm);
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
        if let Some((i, v)) = wi.iter().enumerate().find(|(_, v)| {
            let l2 = v[0] * v[0] + v[1] * v[1] + v[2] * v[2];
            !(l2.is_finite() && l2 > 0.0)
        }) {
            return Err(Error::invalid(
                "wi",
                format!("row {i}: {v:?}"),
                "finite, non-zero directions toward the light (they are normalised)",
            ));
        }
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
