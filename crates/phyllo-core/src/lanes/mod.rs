//! The analog walk of [`crate::walk::walk`] run on [`LANES`] rays at once.
//!
//! Same physics, step for step (spec 1.1; paper eqs. 2-8): at every interface visit a
//! ray meets Fresnel (eq. 2, here with both amplitudes divided by `n2`, so the face's
//! `n1/n2` is all it needs), reflects (eq. 3) or refracts (eq. 4), is perturbed by the
//! face's exponentiated-cosine lobe (eqs. 5-6, redrawn until it travels the required
//! way) and, when it crosses an absorbing layer, is absorbed with probability
//! `1 - exp(-a t / mu)` (eqs. 7-8; `t / cos(mu)` with the sieve effect, `p t` and
//! `(1 - p) t` for ABM-U's split mesophyll). Only the order of work changes: the lanes
//! hold independent rays, every step advances each of them by one interface visit with
//! the same arithmetic and no branches, and a lane whose ray has ended is refilled with
//! the next ray of the block. The per-lane loops compile to SIMD instructions: AVX-512
//! or AVX2 where the processor has them, chosen at run time ([`Isa`]), both with fused
//! multiply-adds and bit-identical to each other; a portable build without fusing
//! otherwise (its last bits differ, never its statistics).
//!
//! Three things differ from the one-ray walk, none in distribution:
//! - which random number serves which decision: each lane has its own xoshiro256++
//!   stream seeded from the block's stream, and draws a number for every decision of
//!   every step (also where the one-ray walk would not need one); every number is used
//!   at most once. Incident directions (the instrument's [`RaySource`]) and ABM-U's
//!   split depths are drawn [`LANES`] rays at a time from the lanes' streams;
//! - a lobe draw that travels the wrong way is redrawn at the lane's next step (while
//!   the other lanes make their next visit), not at once: the same rejection sampler;
//! - absorption: each ray carries one optical-depth budget `tau ~ Exp(1)` drawn when
//!   it starts, and each absorbing crossing spends `a t / mu` of it; the ray is
//!   absorbed in the crossing that overdraws it. By the memoryless property of the
//!   exponential, `P(absorbed in a crossing | not before) = 1 - exp(-a t / mu)`, which
//!   is eqs. 7-8's draw per crossing, so the two are the same random process, with one
//!   logarithm per ray instead of an exponential per crossing.
//!
//! `tests/lanes.rs` checks the lanes against the one-ray walk (every model, both sides,
//! two sources, hand-built stacks with wide lobes, total internal reflection and split
//! layers), the instruction sets against each other, and the spectra for any thread
//! count; the analog tests against the exact solver run through the lanes too.
//!
//! Stacks of more than [`MAX_INTERFACES`] interfaces fall back to the one-ray walk.

// Lanes are indexed in step across several arrays: the loops that vectorise.
#![allow(clippy::needless_range_loop)]

mod feed;

use crate::rng::WalkRng;
use crate::source::{draw, RaySource, Side};
use crate::stack::{Layer, Stack};
use crate::vec3::Vec3;
use crate::walk::{Exit, MAX_EVENTS};
use crate::{beer, fresnel, lobe, snell};
use feed::{next_uniform, Fresh, LaneRng, Queue};

/// Rays in flight per block: enough independent work to hide the latency of one step's
/// divisions and square roots.
pub const LANES: usize = 32;

/// The largest stack the lanes hold (its faces live in fixed tables).
pub const MAX_INTERFACES: usize = 16;

const FACES: usize = 2 * MAX_INTERFACES;

/// The stack as flat tables indexed by face `2 k + down` and by layer `k`, packed so
/// that a step gathers five numbers per lane.
struct Tables {
    /// `n1 / n2`, the relative index of the face (Fresnel and Snell need no other).
    eta: [f64; FACES],
    /// `1/(e+1)` of the reflection and transmission lobes; `-1` where there is none.
    kr: [f64; FACES],
    kt: [f64; FACES],
    /// Layer `k`: `a t` (coefficient times thickness; 0 for a clear layer), negative
    /// (`-a t`, also `-0.0`) with the sieve effect.
    at: [f64; MAX_INTERFACES],
    /// The split of layer `k` as `t (s0 + s1 p)`: `s1` = 0 (whole), 1 (upper part, `p t`)
    /// or -1 (lower part, `(1 - p) t`); `s0 = 1` unless `s1 = 1`.
    s1: [f64; MAX_INTERFACES],
    last: u64,
}

impl Tables {
    fn new(stack: &Stack) -> Option<Tables> {
        let n = stack.len();
        if n > MAX_INTERFACES {
            return None;
        }
        let mut t = Tables {
            eta: [1.0; FACES],
            kr: [-1.0; FACES],
            kt: [-1.0; FACES],
            at: [0.0; MAX_INTERFACES],
            s1: [0.0; MAX_INTERFACES],
            last: (n - 1) as u64,
        };
        let k_of = |l: Option<lobe::Lobe>| l.map_or(-1.0, |l| l.k);
        for k in 0..n {
            for (down, face) in [(0usize, &stack.up[k]), (1, &stack.down[k])] {
                let f = 2 * k + down;
                t.eta[f] = face.eta;
                t.kr[f] = k_of(face.lobe_r);
                t.kt[f] = k_of(face.lobe_t);
            }
        }
        for (k, layer) in stack.layers().iter().enumerate() {
            if let Layer::Absorbing(a) = layer {
                let at = a.absorption_per_cm * a.thickness_cm;
                t.at[k] = if a.sieve { -at } else { at };
                t.s1[k] = a.split.coefficient();
            }
        }
        Some(t)
    }
}

/// The rays in flight.
struct State {
    dx: [f64; LANES],
    dy: [f64; LANES],
    dz: [f64; LANES],
    /// Interface index and direction of travel (1 = down).
    k: [u64; LANES],
    down: [u64; LANES],
    /// ABM-U's split depth.
    p: [f64; LANES],
    /// The optical depth still to cross before absorption.
    tau: [f64; LANES],
    events: [u32; LANES],
}

impl State {
    /// Put a new ray into lane `i`.
    #[inline(always)]
    fn start(&mut self, i: usize, (d, p, tau): Fresh, k0: u64, down0: u64) {
        self.tau[i] = tau;
        self.dx[i] = d.x;
        self.dy[i] = d.y;
        self.dz[i] = d.z;
        self.k[i] = k0;
        self.down[i] = down0;
        self.p[i] = p;
        self.events[i] = 0;
    }
}

/// What [`run`] reports for every finished ray: where it ended, its last direction and
/// its interface visits (as [`crate::walk::Outcome`]).
pub type Finished<'a> = dyn FnMut(Exit, Vec3, u32) + 'a;

/// Walk `rays` analog rays into `stack` from `side`, [`LANES`] at a time. `rng` is the
/// block's stream; it seeds the lanes. `source` is the instrument's source: the
/// direction of a ray into the leaf on `side` from five uniforms, or `None` to draw
/// again (as [`crate::spectrophotometer::Spectrophotometer::direction_into`]). The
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
    /// Whatever the build targets (SSE2 on x86-64), without fused multiply-adds.
    Portable,
}

impl Isa {
    /// The fastest one this processor runs (what [`run`] uses).
    pub fn best() -> Isa {
        [Isa::Avx512, Isa::Avx2]
            .into_iter()
            .find(|i| i.available())
            .unwrap_or(Isa::Portable)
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
    let Some(tables) = Tables::new(stack) else {
        return run_one_ray(stack, side, rays, rng, source, finished);
    };
    let split = stack.has_split;
    #[cfg(target_arch = "x86_64")]
    {
        if isa == Isa::Avx512 && isa.available() {
            // SAFETY: the features the function is compiled for are present.
            return unsafe { run_avx512(&tables, split, side, rays, rng, source, finished) };
        }
        if isa == Isa::Avx2 && isa.available() {
            // SAFETY: as above.
            return unsafe { run_avx2(&tables, split, side, rays, rng, source, finished) };
        }
    }
    let _ = isa;
    run_lanes::<false, S>(&tables, split, side, rays, rng, source, finished)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512dq,avx512vl,avx2,fma")]
unsafe fn run_avx512<S: RaySource>(
    t: &Tables,
    split: bool,
    side: Side,
    rays: u64,
    rng: &mut WalkRng,
    source: &S,
    finished: &mut Finished,
) {
    run_lanes::<true, S>(t, split, side, rays, rng, source, finished)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn run_avx2<S: RaySource>(
    t: &Tables,
    split: bool,
    side: Side,
    rays: u64,
    rng: &mut WalkRng,
    source: &S,
    finished: &mut Finished,
) {
    run_lanes::<true, S>(t, split, side, rays, rng, source, finished)
}

/// The instruction-set-independent kernel (inlined into each variant above).
#[inline(always)]
fn run_lanes<const FUSED: bool, S: RaySource>(
    t: &Tables,
    split: bool,
    side: Side,
    rays: u64,
    rng: &mut WalkRng,
    source: &S,
    finished: &mut Finished,
) {
    let (k0, down0) = match side {
        Side::Adaxial => (0u64, 1u64),
        Side::Abaxial => (t.last, 0u64),
    };
    let mut lanes = LaneRng::new(rng);
    let mut s = State {
        dx: [0.0; LANES],
        dy: [0.0; LANES],
        dz: [1.0; LANES],
        k: [k0; LANES],
        down: [down0; LANES],
        p: [0.0; LANES],
        tau: [0.0; LANES],
        events: [0; LANES],
    };
    // Lanes holding a ray (bit i); the rays not yet started.
    let mut live: u64 = 0;
    let mut left = rays;
    let mut queue = Queue::new();
    for i in 0..LANES {
        if left == 0 {
            break;
        }
        s.start(
            i,
            queue.pop::<FUSED, S>(&mut lanes, source, split),
            k0,
            down0,
        );
        live |= 1 << i;
        left -= 1;
    }
    // The ideal direction and lobe of a lane whose perturbation is still to be drawn
    // (`pending`): a draw that travels the wrong way is redrawn at the next step, while
    // the other lanes go on, so no step repeats for one lane's rejection.
    let mut wx = [0.0; LANES];
    let mut wy = [0.0; LANES];
    let mut wz = [0.0; LANES];
    let mut kexp = [1.0; LANES];
    let mut pending = [0u64; LANES];
    let mut done = [0u8; LANES];
    while live != 0 {
        // One interface visit of every lane, in one loop: a lane's state stays in
        // registers through the step, and the build interleaves the loop's vector
        // iterations (`-force-vector-interleave=4` in `.cargo/config.toml`), so that
        // four groups of lanes hide each other's latencies.
        for i in 0..LANES {
            let mut w = [lanes.s[0][i], lanes.s[1][i], lanes.s[2][i], lanes.s[3][i]];
            let u_fresnel = next_uniform(&mut w);
            let u_polar = next_uniform(&mut w);
            let u_azimuth = next_uniform(&mut w);
            for j in 0..4 {
                lanes.s[j][i] = w[j];
            }
            let alive = (live >> i) & 1 != 0;
            let (mut x, mut y, mut z) = (s.dx[i], s.dy[i], s.dz[i]);
            let k = s.k[i];
            let mut down = s.down[i] != 0;
            let waiting = pending[i] != 0;

            // Fresnel, reflect or refract (spec 1.1 step 2; eqs. 2-4), unless the lane
            // is still drawing its last perturbation.
            let f = ((2 * k + u64::from(down)) as usize) % FACES;
            let eta = t.eta[f];
            let mu = z.abs();
            let sin2_t = snell::sin2_t(eta, mu);
            let cos_t = snell::cos_t(sin2_t);
            let reflectance = fresnel::reflectance(eta, mu, sin2_t, cos_t);
            let refl = u_fresnel <= reflectance;
            let moved = if refl {
                snell::reflect(Vec3::new(x, y, z))
            } else {
                snell::refract(Vec3::new(x, y, z), eta, cos_t)
            };
            let (nx, ny, nz) = (moved.x, moved.y, moved.z);
            let (kr, kt) = (t.kr[f], t.kt[f]);
            let kl = if refl { kr } else { kt };
            let ix = if waiting { wx[i] } else { nx };
            let iy = if waiting { wy[i] } else { ny };
            let iz = if waiting { wz[i] } else { nz };
            let ke = if waiting { kexp[i] } else { kl };
            down ^= refl && !waiting;
            x = ix;
            y = iy;
            z = iz;
            let perturb = alive && (waiting || kl > 0.0);

            // The lobe around the ideal direction (spec 1.1 step 3; eqs. 5-6); a draw
            // that travels the wrong way stays pending for the next step.
            let cos_a = lobe::cos_alpha::<f64, FUSED>(ke, u_polar);
            let d = lobe::around::<f64, FUSED>(Vec3::new(ix, iy, iz), cos_a, u_azimuth);
            let ok = lobe::travels(d, down);
            let take = perturb && ok;
            x = if take { d.x } else { x };
            y = if take { d.y } else { y };
            z = if take { d.z } else { z };
            let still = perturb && !ok;

            // Leave, or cross the next layer (spec 1.1 step 1; eqs. 7-8), once the
            // direction is settled: the crossing spends a t / mu of the ray's budget.
            let bottom = down && k == t.last;
            let top = !down && k == 0;
            let layer = (if down { k } else { k.wrapping_sub(1) } as usize) % MAX_INTERFACES;
            let moving = !(bottom || top || still);
            let k_next = if !moving {
                k
            } else if down {
                k + 1
            } else {
                k - 1
            };
            let (at, s1) = (t.at[layer], t.s1[layer]);
            let sieve = at.is_sign_negative();
            let depth = beer::crossing::<f64, FUSED>(at.abs(), s1, s.p[i], z.abs(), sieve);
            let tau = if moving && at != 0.0 {
                s.tau[i] - depth
            } else {
                s.tau[i]
            };
            let events = s.events[i] + u32::from(!waiting);
            let stuck = events >= MAX_EVENTS;
            // 1 = top, 2 = bottom, 3 = absorbed, 0 = going on.
            done[i] = if still {
                0
            } else if top {
                1
            } else if bottom {
                2
            } else if tau < 0.0 || stuck {
                3
            } else {
                0
            };
            s.tau[i] = tau;
            s.dx[i] = x;
            s.dy[i] = y;
            s.dz[i] = z;
            s.k[i] = k_next;
            s.down[i] = u64::from(down);
            s.events[i] = events;
            wx[i] = ix;
            wy[i] = iy;
            wz[i] = iz;
            kexp[i] = ke;
            pending[i] = u64::from(still);
        }
        // Report the ended rays and refill their lanes.
        let mut ended = 0u64;
        for (i, &d) in done.iter().enumerate() {
            ended |= u64::from(d != 0) << i;
        }
        ended &= live;
        while ended != 0 {
            let i = ended.trailing_zeros() as usize;
            ended &= ended - 1;
            let exit = match done[i] {
                1 => Exit::Top,
                2 => Exit::Bottom,
                _ => Exit::Absorbed,
            };
            finished(exit, Vec3::new(s.dx[i], s.dy[i], s.dz[i]), s.events[i]);
            if left > 0 {
                s.start(
                    i,
                    queue.pop::<FUSED, S>(&mut lanes, source, split),
                    k0,
                    down0,
                );
                left -= 1;
            } else {
                live &= !(1 << i);
            }
        }
    }
}
