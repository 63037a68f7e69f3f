//! Sampling the leaf's BSDF by its own walk (see the module documentation of
//! [`crate::bsdf`]).

use super::wavelength_layout;
use crate::beer;
use crate::control::Control;
use crate::error::{Error, Result};
use crate::lanes::{self, End, Feed, Isa, LaneRng, Start, Tables};
use crate::models::Leaf;
use crate::rng::{chain_key, stream, stream_key, uniform, WalkRng};
use crate::source::Side;
use crate::stack::Stack;
use crate::vec3::Vec3;
use crate::walk::PathRecorder;
use crate::walk::{walk, AnalogAbsorption, Exit};
use rayon::prelude::*;

/// Key of the sampling streams: query `i` walks on the stream keyed by
/// `(seed, [SAMPLE_STREAM, key_i])`: [`stream`] for [`LeafBsdf::sample`], a lane's
/// xoshiro128++ seeded from the same key for [`LeafBsdf::sample_batch`].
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
        /// The geometry for the lanes (`None`: too deep for them).
        tables: Option<Tables>,
    },
    /// Hero wavelength, analog walk on the stack of that wavelength. The model's
    /// stacks are piecewise constant over bins of `step_nm` from `start_nm` (the
    /// reference program's look-up), so `stacks[i]` is exactly the stack of every
    /// wavelength in bin `i`.
    Hero {
        start_nm: f64,
        step_nm: f64,
        stacks: Vec<Stack>,
        /// Every stack for the lanes, which walk each ray on its own (`None`: too deep).
        tables: Option<Tables>,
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

/// A batch of samples (row-major arrays). [`LeafBsdf::sample_batch_into`] refills
/// one in place, keeping its memory from call to call.
#[derive(Debug, Clone, PartialEq, Default)]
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

impl SampleBatch {
    /// The arrays at the lengths of `n` samples of `k` weights. What they held stays
    /// (the batch overwrites all of it); an array too small for them is replaced by
    /// fresh zeroed memory (mapped on first write, with nothing to copy or fill).
    fn fit(&mut self, n: usize, k: usize) {
        fn fit<T: Clone>(v: &mut Vec<T>, len: usize, zero: T) {
            if v.len() >= len {
                v.truncate(len);
            } else if v.capacity() >= len {
                v.resize(len, zero);
            } else {
                *v = vec![zero; len];
                huge_pages(v);
            }
        }
        fit(&mut self.wo, n, [0.0; 3]);
        fit(&mut self.weight, n * k, 0.0);
        fit(&mut self.is_transmission, n, false);
        fit(&mut self.absorbed, n, false);
    }
}

/// Ask Linux to back the fresh zeroed memory of a large array (4 MB or more) with
/// transparent huge pages where the system allows it (`madvise` mode, as most
/// distributions set; numpy does the same for its large arrays): 2 MB pages,
/// mapped and zeroed 512 at a time instead of one fault per 4 KB page on the
/// batch's first write. Only advice: the contents and their meaning do not change,
/// and a refusal (another page size, huge pages off) leaves ordinary pages.
fn huge_pages<T>(v: &mut [T]) {
    #[cfg(target_os = "linux")]
    {
        let bytes = std::mem::size_of_val(v);
        if bytes < 4 << 20 {
            return;
        }
        // SAFETY: sysconf reads a constant of the system.
        let page = unsafe { libc::sysconf(libc::_SC_PAGESIZE) };
        let Ok(page) = usize::try_from(page) else {
            return;
        };
        let start = v.as_mut_ptr() as usize;
        let first = start.next_multiple_of(page);
        let end = (start + bytes) / page * page;
        if end > first {
            // SAFETY: the whole pages of `first..end` lie inside this allocation,
            // and MADV_HUGEPAGE only advises how to back them (no contents change).
            unsafe {
                libc::madvise(first as *mut libc::c_void, end - first, libc::MADV_HUGEPAGE);
            }
        }
    }
    #[cfg(not(target_os = "linux"))]
    let _ = v;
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
                tables: Tables::white(&geometry),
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
                tables: Tables::analog(&stacks.iter().collect::<Vec<_>>()),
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
        // In range (NaN is not; infinities are not); counted over every wavelength
        // (a loop that vectorises), the first bad one found only if there is one.
        let good = |w: &f64| *w >= lo && *w <= hi;
        if wavelengths_nm.iter().fold(true, |ok, w| ok & good(w)) {
            return Ok(());
        }
        match wavelengths_nm.iter().find(|w| !good(w)) {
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
        // The floor of x clamped to [0, n - 1], by truncation (floor is a call on
        // x86-64 without SSE4.1, and a conversion to i64 one instruction).
        // A table of a few hundred nanometres: its length converts as a u32.
        let xc = x.max(0.0).min(f64::from((a.len() - 1) as u32));
        // SAFETY: xc is finite (so is w, checked) and in [0, n - 1], n < 2^31.
        let i = unsafe { xc.to_int_unchecked::<i32>() } as usize;
        if i + 1 >= a.len() {
            return a[i];
        }
        let f = x - i as f64;
        a[i] * (1.0 - f) + a[i + 1] * f
    }

    /// The medium's coefficients at `wavelengths_nm` into `a_out` (1/cm), and the
    /// smallest of them (the roulette's).
    #[inline]
    fn white_coefficients(
        start_nm: f64,
        a: &[f64],
        wavelengths_nm: &[f64],
        a_out: &mut [f64],
    ) -> f64 {
        let mut a_min = f64::INFINITY;
        for (w, &l) in a_out.iter_mut().zip(wavelengths_nm) {
            *w = Self::white_coefficient(start_nm, a, l);
            a_min = a_min.min(*w);
        }
        a_min
    }

    /// The index of the stack of wavelength `w` among `n` bins of `step_nm` from
    /// `start_nm`.
    #[inline]
    fn hero_stack(start_nm: f64, step_nm: f64, n: usize, w: f64) -> usize {
        let x = (w - start_nm) / step_nm;
        let xc = (x + 1e-9).max(0.0).min(f64::from((n - 1) as u32));
        // SAFETY: xc is finite (so is w, checked) and in [0, n - 1], n < 2^31 (a few
        // hundred bins).
        unsafe { xc.to_int_unchecked::<i32>() as usize }
    }

    /// The direction into the leaf and the side lit for light from `wi`, or `None` for
    /// a grazing or degenerate `wi` (an absorbed sample).
    #[inline]
    fn entry(wi: Vec3) -> Option<(Vec3, Side)> {
        let len = wi.length();
        if !(len.is_finite() && len > 0.0 && wi.z != 0.0) {
            return None;
        }
        let wi = wi * (1.0 / len);
        let side = if wi.z > 0.0 {
            Side::Adaxial
        } else {
            Side::Abaxial
        };
        Some((-wi, side))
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
        let Some((d0, side)) = Self::entry(wi).filter(|_| !wavelengths_nm.is_empty()) else {
            return absorbed;
        };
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
                ..
            } => {
                let a_min = Self::white_coefficients(*start_nm, a_per_cm, wavelengths_nm, weight);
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
                ..
            } => {
                let k = wavelengths_nm.len();
                let j = ((uniform(rng) * k as f64) as usize).min(k - 1);
                let i = Self::hero_stack(*start_nm, *step_nm, stacks.len(), wavelengths_nm[j]);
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
    /// `wavelengths_nm.len() == k`), each on its own stream keyed by `(seed, keys[i])`
    /// (`i` without keys), so that a query's sample depends on nothing else: the same
    /// result for any thread count and any batch it comes in. The walks run
    /// [`lanes::LANES`] queries at a time ([`crate::lanes`]; each lane's generator
    /// seeded from its query's key), the same walks as [`sample`](Self::sample) in
    /// another order of work and precision.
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
        self.fresh(false, wi, wavelengths_nm, k, seed, keys, roulette, control)
    }

    /// [`sample_batch`](Self::sample_batch) into `out`, whose arrays are resized to
    /// the batch and overwritten (the same numbers as `sample_batch` gives). A
    /// renderer that samples one wavefront after another into the same `out` keeps
    /// its memory, instead of having fresh pages mapped and zeroed on every call.
    /// After an error `out`'s contents are unspecified.
    #[allow(clippy::too_many_arguments)] // as sample_batch
    pub fn sample_batch_into(
        &self,
        wi: &[[f64; 3]],
        wavelengths_nm: &[f64],
        k: usize,
        seed: u64,
        keys: Option<&[u64]>,
        roulette: bool,
        control: &Control,
        out: &mut SampleBatch,
    ) -> Result<()> {
        self.batch(
            false,
            wi,
            wavelengths_nm,
            k,
            seed,
            keys,
            roulette,
            control,
            out,
        )
    }

    /// [`sample_batch`](Self::sample_batch) one query after another with
    /// [`sample`](Self::sample) on the stream `stream(seed, [SAMPLE_STREAM, key_i])`
    /// (the definition the lanes are tested against; for tests and benchmarks).
    #[allow(clippy::too_many_arguments)] // as sample_batch
    pub fn sample_batch_one_ray(
        &self,
        wi: &[[f64; 3]],
        wavelengths_nm: &[f64],
        k: usize,
        seed: u64,
        keys: Option<&[u64]>,
        roulette: bool,
        control: &Control,
    ) -> Result<SampleBatch> {
        self.fresh(true, wi, wavelengths_nm, k, seed, keys, roulette, control)
    }

    /// [`Self::batch`] into a new batch.
    #[allow(clippy::too_many_arguments)]
    fn fresh(
        &self,
        one_ray: bool,
        wi: &[[f64; 3]],
        wavelengths_nm: &[f64],
        k: usize,
        seed: u64,
        keys: Option<&[u64]>,
        roulette: bool,
        control: &Control,
    ) -> Result<SampleBatch> {
        let mut out = SampleBatch::default();
        self.batch(
            one_ray,
            wi,
            wavelengths_nm,
            k,
            seed,
            keys,
            roulette,
            control,
            &mut out,
        )?;
        Ok(out)
    }

    #[allow(clippy::too_many_arguments)]
    fn batch(
        &self,
        one_ray: bool,
        wi: &[[f64; 3]],
        wavelengths_nm: &[f64],
        k: usize,
        seed: u64,
        keys: Option<&[u64]>,
        roulette: bool,
        control: &Control,
        out: &mut SampleBatch,
    ) -> Result<()> {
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
        // Every number of every query is written below, so the arrays need no
        // zeroing.
        out.fit(n, k);
        // Enough queries per task that the lanes are rarely idle at its end.
        const CHUNK: usize = 4096;
        let queries = Queries {
            wi,
            wavelengths_nm,
            k,
            shared,
            seed,
            keys,
            roulette,
        };
        let run = |c: usize, chunk: Chunk| {
            if one_ray || self.tables().is_none() {
                self.chunk_one_ray(&queries, c * CHUNK, chunk);
            } else {
                self.chunk_lanes(&queries, c * CHUNK, chunk);
            }
        };
        if n <= CHUNK {
            run(
                0,
                Chunk {
                    wo: &mut out.wo,
                    weight: &mut out.weight,
                    is_transmission: &mut out.is_transmission,
                    absorbed: &mut out.absorbed,
                },
            );
            return Ok(());
        }
        control.install(|| {
            out.wo
                .par_chunks_mut(CHUNK)
                .zip(out.weight.par_chunks_mut(CHUNK * k))
                .zip(out.is_transmission.par_chunks_mut(CHUNK))
                .zip(out.absorbed.par_chunks_mut(CHUNK))
                .enumerate()
                .try_for_each(|(c, (((wo, weight), tr), ab))| {
                    control.check_cancel()?;
                    let len = wo.len() as u64;
                    run(
                        c,
                        Chunk {
                            wo,
                            weight,
                            is_transmission: tr,
                            absorbed: ab,
                        },
                    );
                    control.report(len);
                    Ok(())
                })
        })
    }

    /// The lanes' tables of the sampler.
    fn tables(&self) -> Option<&Tables> {
        match &self.sampler {
            Sampler::White { tables, .. } | Sampler::Hero { tables, .. } => tables.as_ref(),
        }
    }

    /// Queries `first..first + chunk.len()` one after another with [`Self::sample`].
    fn chunk_one_ray(&self, q: &Queries, first: usize, chunk: Chunk) {
        let k = q.k;
        for j in 0..chunk.wo.len() {
            let i = first + j;
            let mut rng = stream(q.seed, &[SAMPLE_STREAM, q.key(i)]);
            let [x, y, z] = q.wi[i];
            let s = self.sample(
                Vec3::new(x, y, z),
                q.wavelengths(i),
                &mut rng,
                q.roulette,
                &mut chunk.weight[j * k..(j + 1) * k],
            );
            chunk.wo[j] = [s.wo.x, s.wo.y, s.wo.z];
            chunk.is_transmission[j] = s.is_transmission;
            chunk.absorbed[j] = s.absorbed;
        }
    }

    /// Queries `first..first + chunk.len()` in the lanes.
    fn chunk_lanes(&self, q: &Queries, first: usize, chunk: Chunk) {
        let Some(tables) = self.tables() else {
            return self.chunk_one_ray(q, first, chunk);
        };
        let mut feed = QueryFeed {
            bsdf: self,
            q,
            first,
            next: 0,
            ready: Ready::new(self, q, first, chunk),
            lane_query: [0; lanes::LANES],
            lane_hero: [0; lanes::LANES],
        };
        // Every lane is seeded from its query's key when the query starts.
        let mut rng = LaneRng::unseeded();
        let isa = Isa::best();
        match self.sampler {
            Sampler::White { .. } => {
                lanes::walk_on::<true, false, _>(isa, tables, &mut rng, &mut feed);
                finish_white(feed.ready.out.weight, &feed.ready.factor, q.k);
            }
            Sampler::Hero { .. } => {
                lanes::walk_on::<false, true, _>(isa, tables, &mut rng, &mut feed)
            }
        }
    }
}

/// The path-reuse weights of a chunk of queries: `weight` holds each query's exponents
/// `-a L` (`k` per query), `factor` its roulette factor (0 when absorbed); each weight
/// becomes `factor exp(-a L)` (spec 4.2; [`beer::attenuation`] to the bit), in one
/// loop over the chunk that vectorises.
fn finish_white(weight: &mut [f64], factor: &[f64], k: usize) {
    #[cfg(target_arch = "x86_64")]
    {
        if Isa::Avx2.available() {
            // SAFETY: the features the function is compiled for are present.
            unsafe { exp_all_avx2(weight) };
        } else {
            exp_all(weight);
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    exp_all(weight);
    for (w, &f) in weight.chunks_exact_mut(k).zip(factor) {
        w.iter_mut().for_each(|w| *w *= f);
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn exp_all_avx2(x: &mut [f64]) {
    exp_all(x)
}

#[inline(always)]
fn exp_all(x: &mut [f64]) {
    for v in x {
        *v = crate::fastmath::exp_neg(*v);
    }
}

/// The queries of a batch.
struct Queries<'a> {
    wi: &'a [[f64; 3]],
    wavelengths_nm: &'a [f64],
    k: usize,
    shared: bool,
    seed: u64,
    keys: Option<&'a [u64]>,
    roulette: bool,
}

impl Queries<'_> {
    /// The stream key of query `i`.
    fn key(&self, i: usize) -> u64 {
        self.keys.map_or(i as u64, |k| k[i])
    }

    /// The wavelengths of query `i`.
    fn wavelengths(&self, i: usize) -> &[f64] {
        if self.shared {
            self.wavelengths_nm
        } else {
            &self.wavelengths_nm[i * self.k..(i + 1) * self.k]
        }
    }
}

/// The rows of a batch's output one chunk of queries writes.
struct Chunk<'a> {
    wo: &'a mut [[f64; 3]],
    weight: &'a mut [f64],
    is_transmission: &'a mut [bool],
    absorbed: &'a mut [bool],
}

/// What the lanes need of a chunk's queries, made in loops over the whole chunk
/// before the walks (loops that vectorise, so that a lane's refill is a copy): each
/// query's direction into the leaf, the side it lights and its lane's generator state
/// and, for path reuse, its medium's coefficients (in its weights) and its roulette's
/// smallest one.
struct Ready<'a> {
    out: Chunk<'a>,
    /// The direction into the leaf (`f32`), and the roulette's smallest coefficient
    /// (1/cm; 0 without roulette).
    start: Vec<[f32; 4]>,
    /// 1 = adaxial, 2 = abaxial; 0 = a grazing or degenerate `wi` (an absorbed
    /// sample).
    lit: Vec<u8>,
    /// The generator state of the query's lane, from its key.
    state: Vec<[u32; 4]>,
    /// Path reuse: each query's roulette factor (0 when absorbed) until
    /// [`finish_white`] makes its weights.
    factor: Vec<f64>,
}

impl<'a> Ready<'a> {
    /// The queries `first..first + out.wo.len()` of `q`; those without an entry
    /// ([`LeafBsdf::entry`]) are written as absorbed at once.
    fn new(bsdf: &LeafBsdf, q: &Queries, first: usize, out: Chunk<'a>) -> Ready<'a> {
        let len = out.wo.len();
        let k = q.k;
        let mut r = Ready {
            out,
            start: vec![[0.0; 4]; len],
            lit: vec![0; len],
            state: vec![[0; 4]; len],
            factor: vec![0.0; len],
        };
        let wi = &q.wi[first..first + len];
        for ((s, lit), &[x, y, z]) in r.start.iter_mut().zip(&mut r.lit).zip(wi) {
            if let Some((d, side)) = LeafBsdf::entry(Vec3::new(x, y, z)) {
                *s = [d.x as f32, d.y as f32, d.z as f32, 0.0];
                *lit = if side == Side::Adaxial { 1 } else { 2 };
            }
        }
        let prefix = stream_key(q.seed, &[SAMPLE_STREAM]);
        for (j, st) in r.state.iter_mut().enumerate() {
            *st = LaneRng::state_of(chain_key(prefix, q.key(first + j)));
        }
        match &bsdf.sampler {
            // Every weight but the hero's stays 0.
            Sampler::Hero { .. } => r.out.weight.fill(0.0),
            Sampler::White {
                start_nm, a_per_cm, ..
            } => {
                // The coefficients wait in the weights (all k of them) until the walk
                // ends.
                let weights = r.out.weight.chunks_exact_mut(k);
                for (j, (s, w)) in r.start.iter_mut().zip(weights).enumerate() {
                    let lam = q.wavelengths(first + j);
                    let a_min = LeafBsdf::white_coefficients(*start_nm, a_per_cm, lam, w);
                    if q.roulette && a_min > 0.0 {
                        s[3] = a_min as f32;
                    }
                }
            }
        }
        for (j, &lit) in r.lit.iter().enumerate() {
            if lit == 0 {
                r.out.weight[j * k..(j + 1) * k].fill(0.0);
                r.out.wo[j] = [0.0; 3];
                r.out.is_transmission[j] = false;
                r.out.absorbed[j] = true;
            }
        }
        r
    }
}

/// A chunk's queries as the lanes' rays ([`Ready`]): each lane's generator set from
/// its query's key when the query starts; a query's results written when its walk
/// ends.
struct QueryFeed<'a> {
    bsdf: &'a LeafBsdf,
    q: &'a Queries<'a>,
    /// The chunk's first query, and the next one (relative to it) to start.
    first: usize,
    next: usize,
    ready: Ready<'a>,
    /// The query (relative) and its hero wavelength, per lane.
    lane_query: [usize; lanes::LANES],
    lane_hero: [usize; lanes::LANES],
}

impl Feed for QueryFeed<'_> {
    #[inline(always)]
    fn start(&mut self, rng: &mut LaneRng, lane: usize) -> Option<Start> {
        let r = &self.ready;
        while self.next < r.lit.len() {
            let j = self.next;
            self.next += 1;
            if r.lit[j] == 0 {
                continue;
            }
            rng.set(lane, r.state[j]);
            self.lane_query[lane] = j;
            let [x, y, z, a_min] = r.start[j];
            let mut start = Start {
                d: Vec3::new(x, y, z),
                down: r.lit[j] == 1,
                p: 0.0,
                budget: 0.0,
                a_min,
                stack: 0,
            };
            if let Sampler::Hero {
                start_nm,
                step_nm,
                stacks,
                tables,
            } = &self.bsdf.sampler
            {
                let k = self.q.k;
                let lam = self.q.wavelengths(self.first + j);
                let h = ((rng.uniform_of(lane) * k as f32) as usize).min(k - 1);
                self.lane_hero[lane] = h;
                start.stack =
                    LeafBsdf::hero_stack(*start_nm, *step_nm, stacks.len(), lam[h]) as u32;
                if tables.as_ref().is_some_and(|t| t.split()) {
                    start.p = rng.uniform_of(lane);
                }
                start.budget = lanes::exp1::<false>(rng.uniform_of(lane));
            }
            return Some(start);
        }
        None
    }

    #[inline(always)]
    fn end(&mut self, lane: usize, e: &End) {
        let j = self.lane_query[lane];
        let k = self.q.k;
        let r = &mut self.ready;
        let weight = &mut r.out.weight[j * k..(j + 1) * k];
        let left = e.exit != Exit::Absorbed;
        r.out.absorbed[j] = !left;
        r.out.is_transmission[j] = left && (e.exit == Exit::Bottom) == (r.lit[j] == 1);
        r.out.wo[j] = if left {
            [e.direction.x, e.direction.y, e.direction.z]
        } else {
            [0.0; 3]
        };
        match &self.bsdf.sampler {
            Sampler::White { .. } => {
                // spec 4.2: the weight f exp(-a L) per wavelength; the exponent here,
                // the exponential for the whole chunk at once (`finish_white`).
                for w in weight.iter_mut() {
                    *w = beer::attenuation_exponent(*w, e.path_cm);
                }
                r.factor[j] = if left { e.factor } else { 0.0 };
            }
            Sampler::Hero { .. } => {
                if left {
                    weight[self.lane_hero[lane]] = k as f64;
                }
            }
        }
    }
}
