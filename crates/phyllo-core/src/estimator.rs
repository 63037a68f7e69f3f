//! Estimators turn walks into numbers; they are separate from the walk (which only
//! moves rays) and from the instruments (which decide where rays come from and what
//! counts as reflected).
//!
//! The analog estimator (spec 4.1) is the definition: one ray, one wavelength,
//! absorption decided by a draw at each absorbing crossing, and the ray counted in
//! exactly one of top / bottom / absorbed.

use crate::beer;
use crate::error::{Error, Result};
use crate::models::Leaf;
use crate::real::Real;
use crate::rng::WalkRng;
use crate::source::Side;
use crate::stack::Stack;
use crate::walk::Exit;
pub use crate::walk::{PathRecorder, ROULETTE_THRESHOLD};

/// Counts of an analog run.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Tally {
    /// Rays shot.
    pub rays: u64,
    /// Rays that left going up out of interface 1.
    pub top: u64,
    /// Rays that left going down out of interface K.
    pub bottom: u64,
    /// Rays absorbed.
    pub absorbed: u64,
    /// Interface visits, all rays together.
    pub events: u64,
}

impl Tally {
    /// Sum of two tallies.
    pub fn merge(self, o: Tally) -> Tally {
        Tally {
            rays: self.rays + o.rays,
            top: self.top + o.top,
            bottom: self.bottom + o.bottom,
            absorbed: self.absorbed + o.absorbed,
            events: self.events + o.events,
        }
    }

    /// Count one finished ray (its rays were counted when the block began).
    #[inline]
    pub fn count(&mut self, exit: Exit, events: u32) {
        self.events += u64::from(events);
        match exit {
            Exit::Top => self.top += 1,
            Exit::Bottom => self.bottom += 1,
            Exit::Absorbed => self.absorbed += 1,
        }
    }

    /// Rays that exited on the illuminated side.
    pub fn reflected(&self, side: Side) -> u64 {
        match side {
            Side::Adaxial => self.top,
            Side::Abaxial => self.bottom,
        }
    }

    /// Rays that exited on the other side.
    pub fn transmitted(&self, side: Side) -> u64 {
        match side {
            Side::Adaxial => self.bottom,
            Side::Abaxial => self.top,
        }
    }
}

/// A fraction and its standard error.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimate {
    /// The estimated fraction.
    pub value: f64,
    /// Its standard error.
    pub se: f64,
}

impl Estimate {
    /// The fraction `m / n` of rays with its standard error (spec 4.3): the sample
    /// standard deviation of the 0/1 contributions over `sqrt(n)`,
    /// `sqrt(p (1 - p) / (n - 1))`.
    pub fn fraction(m: u64, n: u64) -> Estimate {
        if n == 0 {
            return Estimate {
                value: f64::NAN,
                se: f64::NAN,
            };
        }
        let p = m as f64 / n as f64;
        let dof = (n.max(2) - 1) as f64;
        Estimate {
            value: p,
            se: (p * (1.0 - p) / dof).sqrt(),
        }
    }
}

/// Shoot `rays` analog rays into `stack` from `side`, each with a direction drawn by
/// `source` (the direction into the leaf on that side from five uniforms, or `None` to
/// draw again, as [`crate::source::Emitter::rays_into`]),
/// from the block's stream `rng`. The rays run [`crate::lanes::LANES`] at a time ([`crate::lanes`]), the
/// same walk as [`analog_block_one_ray`] in another order of work.
pub fn analog_block(
    stack: &Stack,
    side: Side,
    rays: u64,
    rng: &mut WalkRng,
    source: impl crate::source::RaySource,
) -> Tally {
    let mut t = Tally {
        rays,
        ..Tally::default()
    };
    crate::lanes::run(stack, side, rays, rng, &source, &mut |exit, _, events| {
        t.count(exit, events)
    });
    t
}

/// [`analog_block`] one ray after another with [`crate::walk::walk`] (the definition the lanes are
/// tested against).
pub fn analog_block_one_ray(
    stack: &Stack,
    side: Side,
    rays: u64,
    rng: &mut WalkRng,
    source: impl crate::source::RaySource,
) -> Tally {
    let mut t = Tally {
        rays,
        ..Tally::default()
    };
    crate::lanes::run_one_ray(stack, side, rays, rng, &source, &mut |exit, _, events| {
        t.count(exit, events)
    });
    t
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fraction_standard_error_matches_the_binomial() {
        let e = Estimate::fraction(250, 1000);
        assert_eq!(e.value, 0.25);
        assert!((e.se - (0.25f64 * 0.75 / 999.0).sqrt()).abs() < 1e-15);
    }
}

/// Running sums of per-ray weights for every wavelength (padded with [`pad8`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Moments {
    /// `sum w` per wavelength.
    pub sum: Vec<f64>,
    /// `sum w^2` per wavelength.
    pub sum2: Vec<f64>,
}

impl Moments {
    fn new(n: usize) -> Self {
        Moments {
            sum: vec![0.0; n],
            sum2: vec![0.0; n],
        }
    }

    fn merge(&mut self, o: &Moments) {
        for (a, b) in self.sum.iter_mut().zip(&o.sum) {
            *a += b;
        }
        for (a, b) in self.sum2.iter_mut().zip(&o.sum2) {
            *a += b;
        }
    }

    /// Credit the exits `w` at every coefficient `a` (1/cm, same padded length);
    /// `scratch` holds twice as many `f32`.
    #[inline]
    fn credit(&mut self, a: &[f32], w: &Exits, scratch: &mut [f32]) {
        credit(a, w, scratch, &mut self.sum, &mut self.sum2);
    }

    /// The estimate for wavelength `j` from `n` rays: mean weight and the standard
    /// error from the per-ray contributions (spec 4.3).
    pub fn estimate(&self, j: usize, n: u64) -> Estimate {
        let nf = n as f64;
        let mean = self.sum[j] / nf;
        let var = ((self.sum2[j] - self.sum[j] * mean) / ((n.max(2) - 1) as f64)).max(0.0);
        Estimate {
            value: mean,
            se: (var / nf).sqrt(),
        }
    }
}

/// Exits credited together: the weights of [`EXITS`] walks at one wavelength are summed
/// in `f32`, then added to the `f64` sums, so that the `f64` sums are read and written
/// once per [`EXITS`] walks.
const EXITS: usize = 8;

/// Up to [`EXITS`] exits of one side waiting to be credited: slant paths (cm) and
/// roulette factors.
#[derive(Debug, Clone, Copy, Default)]
struct Exits {
    path_cm: [f32; EXITS],
    factor: [f32; EXITS],
    n: usize,
}

impl Exits {
    /// Add one exit; true when full.
    #[inline]
    fn push(&mut self, path_cm: f64, factor: f64) -> bool {
        self.path_cm[self.n] = path_cm as f32;
        self.factor[self.n] = factor as f32;
        self.n += 1;
        self.n == EXITS
    }
}

/// `s_j += sum_r w_rj`, `s2_j += sum_r w_rj^2` with `w_rj = f_r exp(-a_j L_r)` over the
/// exits `r` of `w` (spec 4.2): the loops over wavelengths that dominate the path-reuse
/// estimator. They vectorise over wavelengths, in `f32` (weights exact to a relative
/// 3e-7, summed over the exits in `f32` in `scratch`, then added to the `f64` sums), 8
/// to a vector with AVX2; the instruction set is the lanes' ([`crate::lanes::Isa::best`]).
#[inline]
fn credit(a: &[f32], w: &Exits, scratch: &mut [f32], s: &mut [f64], s2: &mut [f64]) {
    #[cfg(target_arch = "x86_64")]
    {
        if crate::lanes::Isa::best() != crate::lanes::Isa::Portable {
            // SAFETY: the lanes' instruction set (AVX2 or AVX-512, with FMA) is present.
            unsafe { credit_avx2(a, w, scratch, s, s2) };
            return;
        }
    }
    credit_with::<{ crate::lanes::PORTABLE_FUSED }>(a, w, scratch, s, s2)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn credit_avx2(a: &[f32], w: &Exits, scratch: &mut [f32], s: &mut [f64], s2: &mut [f64]) {
    credit_with::<true>(a, w, scratch, s, s2)
}

#[inline(always)]
fn credit_with<const FUSED: bool>(
    a: &[f32],
    w: &Exits,
    scratch: &mut [f32],
    s: &mut [f64],
    s2: &mut [f64],
) {
    let (m1, m2) = scratch.split_at_mut(a.len());
    m1.fill(0.0);
    m2.fill(0.0);
    for r in 0..w.n {
        let (f, l) = (w.factor[r], w.path_cm[r]);
        for ((&aj, x1), x2) in a.iter().zip(m1.iter_mut()).zip(m2.iter_mut()) {
            // a = 0 gives w = f even for an infinite path (a grazing crossing).
            let x = f * beer::attenuation_with::<f32, FUSED>(aj, l);
            *x1 += x;
            *x2 = f32::madd::<FUSED>(x, x, *x2);
        }
    }
    for (((s, s2), &x1), &x2) in s.iter_mut().zip(s2.iter_mut()).zip(&*m1).zip(&*m2) {
        *s += f64::from(x1);
        *s2 += f64::from(x2);
    }
}

/// Sums of a path-reuse run over every requested wavelength.
#[derive(Debug, Clone, PartialEq)]
pub struct WhiteTally {
    /// Rays shot.
    pub rays: u64,
    /// Interface visits.
    pub events: u64,
    /// Walks ended by roulette.
    pub killed: u64,
    /// Weights of rays leaving going up out of interface 1.
    pub top: Moments,
    /// Weights of rays leaving going down out of interface K.
    pub bottom: Moments,
}

impl WhiteTally {
    /// Empty sums for `n` wavelengths (padded).
    pub fn new(n_padded: usize) -> Self {
        WhiteTally {
            rays: 0,
            events: 0,
            killed: 0,
            top: Moments::new(n_padded),
            bottom: Moments::new(n_padded),
        }
    }

    /// Add another tally (blocks are merged in a fixed order, so sums are identical
    /// for any thread count).
    pub fn merge(&mut self, o: &WhiteTally) {
        self.rays += o.rays;
        self.events += o.events;
        self.killed += o.killed;
        self.top.merge(&o.top);
        self.bottom.merge(&o.bottom);
    }

    /// Reflected-side moments.
    pub fn reflected(&self, side: Side) -> &Moments {
        match side {
            Side::Adaxial => &self.top,
            Side::Abaxial => &self.bottom,
        }
    }

    /// Transmitted-side moments.
    pub fn transmitted(&self, side: Side) -> &Moments {
        match side {
            Side::Adaxial => &self.bottom,
            Side::Abaxial => &self.top,
        }
    }
}

/// `a` padded with zeros to a multiple of 8 (the SIMD width of the credit of a walk at
/// every wavelength).
pub fn pad8(a: &[f64]) -> Vec<f64> {
    let mut v = a.to_vec();
    v.resize(a.len().div_ceil(8) * 8, 0.0);
    v
}

/// Shoot `rays` path-reuse rays into the absorption-free geometry `stack` from `side`
/// (directions from `source`, as [`analog_block`]), crediting each exiting ray with
/// `exp(-a_j L)` for every coefficient `a_j` (1/cm, padded with [`pad8`]) of the one
/// absorbing medium (spec 4.2). Roulette plays on the largest weight, that of the
/// smallest coefficient `a_min` (the minimum over the requested wavelengths, not over
/// the padding); `a_min = 0` turns it off. The walks run [`crate::lanes::LANES`] at a
/// time ([`crate::lanes::run_white`]), the same walk as [`white_block_one_ray`] in
/// another order of work.
pub fn white_block(
    stack: &Stack,
    side: Side,
    rays: u64,
    rng: &mut WalkRng,
    a_padded: &[f64],
    a_min: f64,
    source: impl crate::source::RaySource,
) -> WhiteTally {
    white_block_on(false, stack, side, rays, rng, a_padded, a_min, source)
}

/// [`white_block`] one walk after another with [`crate::walk::walk`] and [`PathRecorder`] (the
/// definition the lanes are tested against).
pub fn white_block_one_ray(
    stack: &Stack,
    side: Side,
    rays: u64,
    rng: &mut WalkRng,
    a_padded: &[f64],
    a_min: f64,
    source: impl crate::source::RaySource,
) -> WhiteTally {
    white_block_on(true, stack, side, rays, rng, a_padded, a_min, source)
}

#[allow(clippy::too_many_arguments)]
fn white_block_on(
    one_ray: bool,
    stack: &Stack,
    side: Side,
    rays: u64,
    rng: &mut WalkRng,
    a_padded: &[f64],
    a_min: f64,
    source: impl crate::source::RaySource,
) -> WhiteTally {
    let mut t = WhiteTally::new(a_padded.len());
    t.rays = rays;
    let a: Vec<f32> = a_padded.iter().map(|&a| a as f32).collect();
    let mut scratch = vec![0.0f32; 2 * a.len()];
    // Exits wait, per side, to be credited EXITS at a time.
    let mut waiting = [Exits::default(); 2];
    let mut sink = |e: &crate::lanes::End| {
        t.events += u64::from(e.events);
        let (w, m) = match e.exit {
            Exit::Top => (&mut waiting[0], &mut t.top),
            Exit::Bottom => (&mut waiting[1], &mut t.bottom),
            Exit::Absorbed => {
                t.killed += 1;
                return;
            }
        };
        if w.push(e.path_cm, e.factor) {
            m.credit(&a, w, &mut scratch);
            *w = Exits::default();
        }
    };
    if one_ray {
        crate::lanes::run_white_one_ray(stack, side, rays, rng, &source, a_min, &mut sink);
    } else {
        let isa = crate::lanes::Isa::best();
        crate::lanes::run_white(isa, stack, side, rays, rng, &source, a_min, &mut sink);
    }
    for (w, m) in waiting.iter().zip([&mut t.top, &mut t.bottom]) {
        if w.n > 0 {
            m.credit(&a, w, &mut scratch);
        }
    }
    t
}

/// The stacks of `leaf` at every wavelength, their common geometry and the absorption
/// coefficient of their one absorbing medium per wavelength, or an error naming why the
/// path-reuse estimator does not apply (spec 4.2).
pub fn white_geometry(leaf: &Leaf, wavelengths_nm: &[f64]) -> Result<(Stack, Vec<f64>)> {
    if wavelengths_nm.is_empty() {
        return Err(Error::invalid(
            "wavelengths",
            "(none)",
            "at least one wavelength",
        ));
    }
    let stacks = leaf.stacks(wavelengths_nm)?;
    let refuse = |why: &str| {
        Error::invalid(
            "estimator",
            "white",
            &format!("analog or exact for this leaf: {why}"),
        )
    };
    let first = &stacks[0];
    let mut a = Vec::with_capacity(stacks.len());
    for s in &stacks {
        if !first.same_geometry(s) {
            return Err(refuse(&format!(
                "the {} model's refractive indices or structure vary over the requested wavelengths",
                leaf.model()
            )));
        }
        a.push(
            s.medium_absorption_per_cm()
                .ok_or_else(|| refuse("its absorbing layers have different coefficients"))?,
        );
    }
    Ok((first.with_absorption(|_, _| 0.0)?, a))
}
