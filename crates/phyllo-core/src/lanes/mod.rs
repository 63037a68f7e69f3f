//! The walk of [`crate::walk::walk`] run on [`LANES`] rays at once, in `f32`, for the
//! analog estimator (spec 4.1) and the path-reuse estimator (spec 4.2).
//!
//! Same physics, step for step (spec 1.1; paper eqs. 2-8), through the same kernel
//! ([`snell`], [`fresnel`], [`lobe`], [`beer`], in `f32`; [`crate::real`]): at every
//! interface visit a ray meets Fresnel (eq. 2, here with both amplitudes divided by
//! `n2`, so the face's `n1/n2` is all it needs), reflects (eq. 3) or refracts (eq. 4),
//! is perturbed by the face's exponentiated-cosine lobe (eqs. 5-6, redrawn until it
//! travels the required way) and, when it crosses an absorbing layer, is absorbed with
//! probability `1 - exp(-a t / mu)` (eqs. 7-8; `t / cos(mu)` with the sieve effect,
//! `p t` and `(1 - p) t` for ABM-U's split mesophyll). Only the order of work and the
//! precision change: the lanes hold independent rays, every step advances each of them
//! by one interface visit with the same arithmetic and no branches, and a lane whose
//! ray has ended is refilled with the next ray. The per-lane loops compile to SIMD
//! instructions, 8 lanes to a vector on AVX2 and 16 on AVX-512, chosen at run time
//! ([`Isa`]), both with fused multiply-adds and bit-identical to each other; a portable
//! build otherwise (without fusing on x86-64, so its last bits differ, never its
//! statistics; with fusing on aarch64, where NEON always has it).
//!
//! What differs from the one-ray walk, none of it in distribution:
//! - precision: `f32` (relative 1e-7; the walk's probabilities are exact to 1e-6 or
//!   better, and directions do not drift; see [`crate::real`]);
//! - which random number serves which decision: each lane has its own xoshiro128++
//!   stream (seeded from the block's stream, or for the BSDF from the query's key) and
//!   draws a uniform on the grid of `2^-24` for every decision of every step (also
//!   where the one-ray walk would not need one); every number is used at most once.
//!   Incident directions (the instrument's [`RaySource`]) and ABM-U's split depths are
//!   drawn [`LANES`] rays at a time from the lanes' streams;
//! - a lobe draw that travels the wrong way is redrawn at the lane's next step (while
//!   the other lanes make their next visit), not at once: the same rejection sampler;
//! - analog absorption: each ray carries one optical-depth budget `tau ~ Exp(1)` drawn
//!   when it starts, and each absorbing crossing spends `a t / mu` of it; the ray is
//!   absorbed in the crossing that overdraws it. By the memoryless property of the
//!   exponential, `P(absorbed in a crossing | not before) = 1 - exp(-a t / mu)`, which
//!   is eqs. 7-8's draw per crossing, so the two are the same random process, with one
//!   logarithm per ray instead of an exponential per crossing.
//!
//! The path-reuse walk ([`run_white`]) is the walk without absorption that records the
//! slant path `L` through absorbing layers ([`beer::crossing`] with `x = t`) and plays
//! Russian roulette as [`crate::walk::PathRecorder`] does: at each absorbing
//! crossing, when the largest weight `f exp(-a_min L)` is below
//! [`crate::walk::ROULETTE_THRESHOLD`], the walk survives with probability
//! `w / threshold` and its factor `f` is divided by it.
//!
//! `tests/suite/lanes.rs` checks the lanes against the one-ray walk (every model, both sides,
//! two sources, hand-built stacks with wide lobes, total internal reflection and split
//! layers; the path-reuse walk's exits, paths and weights), the instruction sets
//! against each other, and the spectra for any thread count; the analog tests against
//! the exact solver run through the lanes too.
//!
//! Stacks of more than [`MAX_INTERFACES`] interfaces fall back to the one-ray walk.

// Lanes are indexed in step across several arrays: the loops that vectorise.
#![allow(clippy::needless_range_loop)]

mod feed;
mod step;

pub(crate) use feed::{exp1, LaneRng};

use crate::rng::WalkRng;
use crate::source::{draw, RaySource, Side};
use crate::stack::{Layer, Stack};
use crate::vec3::Vec3;
use crate::walk::{Exit, MAX_EVENTS};
use crate::walk::{PathRecorder, ROULETTE_THRESHOLD};
use crate::{beer, fresnel, lobe, snell};
use feed::{next_uniform, Queue};
use step::walk;

/// Rays in flight per block: enough independent work to hide the latency of one step's
/// divisions and square roots.
pub const LANES: usize = 32;

/// The largest stack the lanes hold (its faces live in fixed tables).
pub const MAX_INTERFACES: usize = 16;

const FACES: usize = 2 * MAX_INTERFACES;

/// What a step needs of the face `f = 2 k + down` a ray arrives at, as one row (so that
/// a step loads one row per lane, and its vectorised loop has no gathers):
/// `[eta, kr, kt, xr, xt, s1r, s1t, 0]`.
///
/// - `eta = n1 / n2`, the relative index of the face (Fresnel and Snell need no other);
/// - `kr`, `kt`: `1/(e+1)` of the reflection and transmission lobes; `-1` where there
///   is none;
/// - `xr`, `s1r`: the layer the ray crosses next if it reflects, `xt`, `s1t` if it
///   refracts (or is still drawing its lobe): `x` of [`beer::crossing`] (0 for a clear
///   layer or none), `a t` (the optical depth, analog) or `t` (the slant path, path
///   reuse), negative (`-x`, also `-0.0`) with the sieve effect; and the layer's split
///   as `t (s0 + s1 p)`, `s1` = 0 (whole), 1 (upper part, `p t`) or -1 (lower part,
///   `(1 - p) t`), `s0 = 1` unless `s1 = 1`.
type Row = [f32; 8];

/// One stack's rows, indexed by face, and the same numbers by column (`cols[j][f] =
/// rows[f][j]`, for look-ups of eight lanes at once by permutes).
#[derive(Debug, Clone)]
pub(crate) struct StackTable {
    rows: [Row; FACES],
    cols: [[f32; FACES]; 7],
}

/// The stacks the lanes walk: one, or (for the BSDF's hero wavelengths) one per ray,
/// all with the same number of interfaces.
#[derive(Debug, Clone)]
pub(crate) struct Tables {
    stacks: Vec<StackTable>,
    /// The last interface's index.
    last: u32,
    split: bool,
}

impl Tables {
    /// Whether a stack has a split layer (its rays need a split depth).
    pub(crate) fn split(&self) -> bool {
        self.split
    }

    /// Tables for analog walks of `stacks` (`None` if one is too deep for the lanes or
    /// they differ in depth).
    pub(crate) fn analog(stacks: &[&Stack]) -> Option<Tables> {
        Tables::new(stacks, false)
    }

    /// Tables for path-reuse walks of the absorption-free `geometry`.
    pub(crate) fn white(geometry: &Stack) -> Option<Tables> {
        Tables::new(&[geometry], true)
    }

    fn new(stacks: &[&Stack], path: bool) -> Option<Tables> {
        let n = stacks.first()?.len();
        if n > MAX_INTERFACES || stacks.iter().any(|s| s.len() != n) {
            return None;
        }
        let k_of = |l: Option<lobe::Lobe>| l.map_or(-1.0, |l| l.k as f32);
        let table = |stack: &Stack| {
            // Layer j's (x, s1); none beyond the stack.
            let layer = |j: usize| match stack.layers().get(j) {
                Some(Layer::Absorbing(a)) => {
                    let x = if path {
                        a.thickness_cm
                    } else {
                        a.absorption_per_cm * a.thickness_cm
                    } as f32;
                    (if a.sieve { -x } else { x }, a.split.coefficient() as f32)
                }
                _ => (0.0, 0.0),
            };
            // The layer below interface k (going down) or above it (going up).
            let next = |k: usize, down: bool| {
                if down {
                    layer(k)
                } else {
                    k.checked_sub(1).map_or((0.0, 0.0), layer)
                }
            };
            let mut t = StackTable {
                rows: [[1.0, -1.0, -1.0, 0.0, 0.0, 0.0, 0.0, 0.0]; FACES],
                cols: [[0.0; FACES]; 7],
            };
            for k in 0..n {
                for (down, face) in [(false, &stack.up[k]), (true, &stack.down[k])] {
                    let (xr, s1r) = next(k, !down);
                    let (xt, s1t) = next(k, down);
                    t.rows[2 * k + usize::from(down)] = [
                        face.eta as f32,
                        k_of(face.lobe_r),
                        k_of(face.lobe_t),
                        xr,
                        xt,
                        s1r,
                        s1t,
                        0.0,
                    ];
                }
            }
            for f in 0..FACES {
                for j in 0..7 {
                    t.cols[j][f] = t.rows[f][j];
                }
            }
            t
        };
        Some(Tables {
            stacks: stacks.iter().map(|s| table(s)).collect(),
            last: (n - 1) as u32,
            split: stacks.iter().any(|s| s.has_split),
        })
    }
}

/// A ray entering a lane.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Start {
    /// Its direction into the leaf.
    pub(crate) d: Vec3<f32>,
    /// True when it enters at interface 1 going down (the adaxial side), false at
    /// interface K going up.
    pub(crate) down: bool,
    /// ABM-U's split depth (0 without a split).
    pub(crate) p: f32,
    /// Analog: its optical-depth budget, Exp(1).
    pub(crate) budget: f32,
    /// Path reuse: the smallest absorption coefficient over its wavelengths, 1/cm (0:
    /// no roulette).
    pub(crate) a_min: f32,
    /// The index of its stack in [`Tables`] (0 with one stack).
    pub(crate) stack: u32,
}

/// How a ray ended.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct End {
    /// Where it ended ([`Exit::Absorbed`] also for a path-reuse walk ended by roulette).
    pub exit: Exit,
    /// Its last direction (the exit direction when it left), unit in `f64`.
    pub direction: Vec3,
    /// Interface visits.
    pub events: u32,
    /// Path reuse: the slant path `L` through absorbing layers, cm.
    pub path_cm: f64,
    /// Path reuse: the roulette factor (1 until roulette is survived).
    pub factor: f64,
}

/// What gives the lanes their rays and takes them back.
pub(crate) trait Feed {
    /// The next ray for lane `i`, or `None` when none is left. It may draw from the
    /// lanes' streams or seed lane `i`'s.
    fn start(&mut self, lanes: &mut LaneRng, i: usize) -> Option<Start>;
    /// The ray in lane `i` ended.
    fn end(&mut self, i: usize, end: &End);
}

/// What [`run`] reports for every finished ray: where it ended, its last direction and
/// its interface visits (as [`crate::walk::Outcome`]).
pub type Finished<'a> = dyn FnMut(Exit, Vec3, u32) + 'a;

/// What [`run_white`] reports for every finished walk.
pub type FinishedWhite<'a> = dyn FnMut(&End) + 'a;

/// The rays of an instrument's source (the spectrophotometer's and the
/// goniophotometer's), drawn [`LANES`] at a time ([`Queue`]).
struct SourceFeed<'a, S: RaySource, C: FnMut(&End), const FUSED: bool> {
    queue: Queue,
    source: &'a S,
    split: bool,
    down: bool,
    /// Path reuse (no budget, roulette on `a_min`), or analog.
    white: bool,
    a_min: f32,
    left: u64,
    finished: C,
}

impl<S: RaySource, C: FnMut(&End), const FUSED: bool> Feed for SourceFeed<'_, S, C, FUSED> {
    #[inline(always)]
    fn start(&mut self, lanes: &mut LaneRng, _: usize) -> Option<Start> {
        if self.left == 0 {
            return None;
        }
        self.left -= 1;
        Some(self.queue.pop::<FUSED, S>(
            lanes,
            self.source,
            self.split,
            self.down,
            self.white.then_some(self.a_min),
        ))
    }

    #[inline(always)]
    fn end(&mut self, _: usize, end: &End) {
        (self.finished)(end)
    }
}

/// Walk `rays` analog rays into `stack` from `side`, [`LANES`] at a time. `rng` is the
/// block's stream; it seeds the lanes. `source` is the instrument's source: the
/// direction of a ray into the leaf on `side` from five uniforms, or `None` to draw
/// again (as [`crate::source::Emitter::direction`]). The
/// lanes draw those uniforms, and ABM-U's split depth `p`, [`LANES`] rays at a time.
/// `finished` is called once per ray, in the order rays finish. Stacks too deep for the
/// lanes run the one-ray walk on `rng` instead, which draws the same way
/// ([`draw`]).
pub fn run<S: RaySource>(
    stack: &Stack,
    side: Side,
    rays: u64,
    rng: &mut WalkRng,
    source: &S,
    finished: &mut Finished,
) {
    run_on(Isa::best(), stack, side, rays, rng, source, finished);
}

/// [`run`] one ray after another with [`crate::walk::walk`] on `rng` (the definition
/// the lanes are tested against, and what stacks too deep for the lanes run).
pub fn run_one_ray<S: RaySource>(
    stack: &Stack,
    side: Side,
    rays: u64,
    rng: &mut WalkRng,
    source: &S,
    finished: &mut Finished,
) {
    let mut absorption = crate::walk::AnalogAbsorption;
    for _ in 0..rays {
        let d = draw(source, rng);
        let o = crate::walk::walk(stack, side, d, rng, &mut absorption);
        finished(o.exit, o.direction, o.events);
    }
}

/// The instruction sets the lanes are compiled for. AVX-512 and AVX2 use fused
/// multiply-adds and give identical bits; the portable build (SSE2 on x86-64) does not
/// fuse, so its last bits differ, never its statistics.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Isa {
    /// AVX-512 (F, DQ, VL) with FMA.
    Avx512,
    /// AVX2 with FMA.
    Avx2,
    /// Whatever the build targets (SSE2 on x86-64, NEON on aarch64), fused
    /// multiply-adds only where the target always has them (aarch64).
    Portable,
}

/// The environment variable that picks the lanes' instruction set (`avx512`, `avx2` or
/// `portable`) instead of the fastest one this processor runs.
pub const ISA_VAR: &str = "PHYLLO_ISA";

impl Isa {
    /// The instruction set the lanes run: the one [`ISA_VAR`] names if this processor
    /// runs it (the portable build if it does not), else the fastest one.
    pub fn best() -> Isa {
        static CHOSEN: std::sync::OnceLock<Isa> = std::sync::OnceLock::new();
        *CHOSEN.get_or_init(|| {
            let fastest = [Isa::Avx512, Isa::Avx2]
                .into_iter()
                .find(|i| i.available())
                .unwrap_or(Isa::Portable);
            match std::env::var(ISA_VAR).ok().as_deref().map(Isa::parse) {
                Some(Some(i)) if i.available() => i,
                Some(Some(_)) => Isa::Portable,
                _ => fastest,
            }
        })
    }

    /// The instruction set named `avx512`, `avx2` or `portable`.
    pub fn parse(name: &str) -> Option<Isa> {
        match name {
            "avx512" => Some(Isa::Avx512),
            "avx2" => Some(Isa::Avx2),
            "portable" => Some(Isa::Portable),
            _ => None,
        }
    }

    /// `avx512`, `avx2` or `portable`.
    pub fn name(self) -> &'static str {
        match self {
            Isa::Avx512 => "avx512",
            Isa::Avx2 => "avx2",
            Isa::Portable => "portable",
        }
    }

    /// `f32` lanes to a vector.
    pub fn width(self) -> usize {
        match self {
            Isa::Avx512 => 16,
            Isa::Avx2 => 8,
            Isa::Portable => 4,
        }
    }

    /// Whether this processor runs it.
    pub fn available(self) -> bool {
        match self {
            Isa::Portable => true,
            #[cfg(target_arch = "x86_64")]
            Isa::Avx512 => {
                std::arch::is_x86_feature_detected!("avx512f")
                    && std::arch::is_x86_feature_detected!("avx512dq")
                    && std::arch::is_x86_feature_detected!("avx512vl")
                    && std::arch::is_x86_feature_detected!("fma")
            }
            #[cfg(target_arch = "x86_64")]
            Isa::Avx2 => {
                std::arch::is_x86_feature_detected!("avx2")
                    && std::arch::is_x86_feature_detected!("fma")
            }
            #[cfg(not(target_arch = "x86_64"))]
            _ => false,
        }
    }
}

/// [`run`] on the instruction set `isa`, or on the portable build when this processor
/// lacks it (for tests and benchmarks; [`run`] picks the best one).
pub fn run_on<S: RaySource>(
    isa: Isa,
    stack: &Stack,
    side: Side,
    rays: u64,
    rng: &mut WalkRng,
    source: &S,
    finished: &mut Finished,
) {
    let Some(tables) = Tables::analog(&[stack]) else {
        return run_one_ray(stack, side, rays, rng, source, finished);
    };
    let lanes = LaneRng::new(rng);
    let c = |e: &End| finished(e.exit, e.direction, e.events);
    with_source::<false, S, _>(isa, &tables, lanes, source, side, rays, 0.0, c);
}

/// Walk `rays` path-reuse rays into the absorption-free `geometry` from `side`,
/// [`LANES`] at a time, with roulette on the smallest coefficient `a_min` (1/cm; 0
/// turns it off); `rng` and `source` as in [`run`]. `finished` is called once per
/// walk with its end, slant path and roulette factor. Stacks too deep for the lanes
/// run [`run_white_one_ray`] on `rng` instead.
#[allow(clippy::too_many_arguments)] // run's arguments and the roulette's a_min
pub fn run_white<S: RaySource>(
    isa: Isa,
    geometry: &Stack,
    side: Side,
    rays: u64,
    rng: &mut WalkRng,
    source: &S,
    a_min: f64,
    finished: &mut FinishedWhite,
) {
    let Some(tables) = Tables::white(geometry) else {
        return run_white_one_ray(geometry, side, rays, rng, source, a_min, finished);
    };
    let lanes = LaneRng::new(rng);
    let c = |e: &End| finished(e);
    with_source::<true, S, _>(isa, &tables, lanes, source, side, rays, a_min as f32, c);
}

/// [`run_white`] one walk after another with [`crate::walk::walk`] and
/// [`PathRecorder`] on `rng` (the definition the lanes are tested against).
pub fn run_white_one_ray<S: RaySource>(
    geometry: &Stack,
    side: Side,
    rays: u64,
    rng: &mut WalkRng,
    source: &S,
    a_min: f64,
    finished: &mut FinishedWhite,
) {
    for _ in 0..rays {
        let d = draw(source, rng);
        let mut rec = PathRecorder::new(a_min, a_min > 0.0);
        let o = crate::walk::walk(geometry, side, d, rng, &mut rec);
        finished(&End {
            exit: o.exit,
            direction: o.direction,
            events: o.events,
            path_cm: rec.path_cm,
            factor: rec.factor,
        });
    }
}

/// The walks of an instrument's source on `isa`.
#[allow(clippy::too_many_arguments)]
fn with_source<const WHITE: bool, S: RaySource, C: FnMut(&End)>(
    isa: Isa,
    tables: &Tables,
    mut lanes: LaneRng,
    source: &S,
    side: Side,
    rays: u64,
    a_min: f32,
    finished: C,
) {
    macro_rules! feed {
        ($fused:expr) => {
            SourceFeed::<S, C, { $fused }> {
                queue: Queue::new(),
                source,
                split: tables.split,
                down: side == Side::Adaxial,
                white: WHITE,
                a_min,
                left: rays,
                finished,
            }
        };
    }
    #[cfg(target_arch = "x86_64")]
    {
        if isa == Isa::Avx512 && isa.available() {
            let mut f = feed!(true);
            // SAFETY: the features the function is compiled for are present.
            return unsafe {
                walk_avx512::<WHITE, false, _>(
                    &tables.stacks,
                    tables.last,
                    tables.split,
                    &mut lanes,
                    &mut f,
                )
            };
        }
        if isa == Isa::Avx2 && isa.available() {
            let mut f = feed!(true);
            // SAFETY: as above.
            return unsafe {
                walk_avx2::<WHITE, false, _>(
                    &tables.stacks,
                    tables.last,
                    tables.split,
                    &mut lanes,
                    &mut f,
                )
            };
        }
    }
    let _ = isa;
    let mut f = feed!(PORTABLE_FUSED);
    walk::<PORTABLE_FUSED, false, WHITE, false, _>(
        &tables.stacks,
        tables.last,
        tables.split,
        &mut lanes,
        &mut f,
    )
}

/// Whether the portable build fuses multiply-adds: on aarch64, whose NEON always has
/// them (and then gives the bits of AVX2), not on x86-64 without AVX2.
pub(crate) const PORTABLE_FUSED: bool = cfg!(target_arch = "aarch64");

/// Walk the rays `feed` gives on `isa` (or the portable build where this processor
/// lacks it): analog, or path reuse with `WHITE`; one stack, or the stack each ray
/// names with `MULTI`.
pub(crate) fn walk_on<const WHITE: bool, const MULTI: bool, Q: Feed>(
    isa: Isa,
    tables: &Tables,
    lanes: &mut LaneRng,
    feed: &mut Q,
) {
    #[cfg(target_arch = "x86_64")]
    {
        if isa == Isa::Avx512 && isa.available() {
            // SAFETY: the features the function is compiled for are present.
            return unsafe {
                walk_avx512::<WHITE, MULTI, Q>(
                    &tables.stacks,
                    tables.last,
                    tables.split,
                    lanes,
                    feed,
                )
            };
        }
        if isa == Isa::Avx2 && isa.available() {
            // SAFETY: as above.
            return unsafe {
                walk_avx2::<WHITE, MULTI, Q>(&tables.stacks, tables.last, tables.split, lanes, feed)
            };
        }
    }
    let _ = isa;
    walk::<PORTABLE_FUSED, false, WHITE, MULTI, Q>(
        &tables.stacks,
        tables.last,
        tables.split,
        lanes,
        feed,
    )
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512dq,avx512vl,avx2,fma")]
unsafe fn walk_avx512<const WHITE: bool, const MULTI: bool, Q: Feed>(
    stacks: &[StackTable],
    last: u32,
    split: bool,
    lanes: &mut LaneRng,
    feed: &mut Q,
) {
    walk::<true, true, WHITE, MULTI, Q>(stacks, last, split, lanes, feed)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn walk_avx2<const WHITE: bool, const MULTI: bool, Q: Feed>(
    stacks: &[StackTable],
    last: u32,
    split: bool,
    lanes: &mut LaneRng,
    feed: &mut Q,
) {
    walk::<true, true, WHITE, MULTI, Q>(stacks, last, split, lanes, feed)
}
