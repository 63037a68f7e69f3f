//! A reusable set of walks: shoot once, then evaluate reflectance and transmittance for
//! any wavelengths and any pigment contents without new walks (spec 4.2).
//!
//! With refractive indices constant over wavelength, a walk's geometry does not depend
//! on the wavelength nor on the pigments, and a ray that leaves the leaf after a slant
//! path `L` through the absorbing medium contributes `exp(-a(lambda) L)`. The path set
//! keeps, for each exit (top, bottom), a histogram of `L` (no per-ray storage): per bin
//! the count and the first two moments of `L`, and evaluates each bin with its cumulant
//! expansion `sum_bin exp(-a L) ~ n exp(-a m + a^2 v / 2)` (mean `m`, variance `v`).
//!
//! Bins are in units of the medium's thickness `t` (`u = L / t`, `u >= 1` per
//! crossing): 1,000 linear bins of width 0.02 for `u < 20`, then logarithmic bins of
//! ratio 1.02 up to `u = 10^4` and one overflow bin. Memory: 2 exits x 1,316 bins x 3
//! numbers = 63 KB per side whatever the number of rays. The binning error of a bin is
//! small where the weights matter: below 2e-5 of the value (and 2e-4 of its
//! second moment, which only feeds the standard error) for optical depths `a t <= 10` (chlorophyll up to about 130 ug/cm^2 in `abm97`), far below the
//! Monte Carlo error; walks are run without roulette so that any content can be
//! evaluated.

use crate::control::Control;
use crate::error::{Error, Result};
use crate::estimator::white_geometry;
use crate::estimator::Estimate;
use crate::fastmath::exp_neg;
use crate::measurement::{Request, SideSpectrum, Spectrum};
use crate::models::Leaf;
use crate::rng::stream;
use crate::schedule;
use crate::source::Side;
use crate::spectrophotometer::Spectrophotometer;
use crate::stack::{Layer, Stack};
use crate::walk::Exit;
use rayon::prelude::*;

const LINEAR_BINS: usize = 1000;
const LINEAR_WIDTH: f64 = 0.02;
const LOG_RATIO: f64 = 1.02;
const U_MAX: f64 = 1e4;

fn log_bins() -> usize {
    ((U_MAX / (LINEAR_BINS as f64 * LINEAR_WIDTH)).ln() / LOG_RATIO.ln()).ceil() as usize
}

/// Number of bins of each histogram (the last is the overflow bin).
pub fn bins() -> usize {
    LINEAR_BINS + log_bins() + 1
}

#[inline]
fn bin_of(u: f64) -> usize {
    if u < LINEAR_BINS as f64 * LINEAR_WIDTH {
        (u / LINEAR_WIDTH) as usize
    } else {
        let k = ((u / (LINEAR_BINS as f64 * LINEAR_WIDTH)).ln() / LOG_RATIO.ln()) as usize;
        LINEAR_BINS + k.min(log_bins())
    }
}

/// The smallest `u` of bin `b`.
fn lower_edge(b: usize) -> f64 {
    if b < LINEAR_BINS {
        b as f64 * LINEAR_WIDTH
    } else {
        LINEAR_BINS as f64 * LINEAR_WIDTH * LOG_RATIO.powi((b - LINEAR_BINS) as i32)
    }
}

/// A histogram of slant paths `u = L / t` of rays that left through one face.
#[derive(Debug, Clone, PartialEq)]
pub struct PathHistogram {
    /// Rays that never crossed the absorbing medium (`L = 0`): weight 1 always.
    pub clear: u64,
    /// Rays with an infinite path (a crossing at exactly grazing angle): weight 0
    /// unless the medium does not absorb.
    pub infinite: u64,
    /// Rays per bin.
    pub count: Vec<u64>,
    /// `sum u` per bin.
    pub sum_u: Vec<f64>,
    /// `sum u^2` per bin.
    pub sum_u2: Vec<f64>,
}

impl PathHistogram {
    fn new() -> Self {
        let n = bins();
        PathHistogram {
            clear: 0,
            infinite: 0,
            count: vec![0; n],
            sum_u: vec![0.0; n],
            sum_u2: vec![0.0; n],
        }
    }

    fn add(&mut self, u: f64) {
        if u == 0.0 {
            self.clear += 1;
            return;
        }
        if !u.is_finite() {
            self.infinite += 1;
            return;
        }
        let b = bin_of(u);
        self.count[b] += 1;
        self.sum_u[b] += u;
        self.sum_u2[b] += u * u;
    }

    fn merge(&mut self, o: &PathHistogram) {
        self.clear += o.clear;
        self.infinite += o.infinite;
        for b in 0..self.count.len() {
            self.count[b] += o.count[b];
            self.sum_u[b] += o.sum_u[b];
            self.sum_u2[b] += o.sum_u2[b];
        }
    }

    /// `(sum w, sum w^2)` over the rays for an optical depth per unit `u` of `tau`
    /// (`tau = a t`); see [`PathHistogram::moments_all`].
    pub fn moments(&self, tau: f64) -> (f64, f64) {
        let (s, s2) = self.moments_all(&[tau]);
        (s[0], s2[0])
    }

    /// `(sum w, sum w^2)` for every optical depth in `taus`, by the cumulant expansion
    /// of each bin, kept between the bounds every bin obeys: Jensen's `exp(-tau m)`
    /// below and `exp(-tau u_lo)` above (its lower edge), which matter only for the
    /// wide logarithmic and overflow bins.
    pub fn moments_all(&self, taus: &[f64]) -> (Vec<f64>, Vec<f64>) {
        let clear = self.clear as f64;
        let mut s = vec![clear; taus.len()];
        let mut s2 = vec![clear; taus.len()];
        for (j, &tau) in taus.iter().enumerate() {
            if tau == 0.0 {
                s[j] += self.infinite as f64;
                s2[j] += self.infinite as f64;
            }
        }
        for b in 0..self.count.len() {
            let n = self.count[b];
            if n == 0 {
                continue;
            }
            let nf = n as f64;
            let m = self.sum_u[b] / nf;
            let v = (self.sum_u2[b] / nf - m * m).max(0.0);
            add_bin(taus, nf, m, v, lower_edge(b), &mut s, &mut s2);
        }
        (s, s2)
    }
}

/// Add one bin (count `n`, mean `m`, variance `v`, lower edge `lo`) at every `tau`:
/// the inner loop of a path set's evaluation, vectorised (AVX2 where the CPU has it).
#[inline]
fn add_bin(taus: &[f64], n: f64, m: f64, v: f64, lo: f64, s: &mut [f64], s2: &mut [f64]) {
    #[cfg(target_arch = "x86_64")]
    {
        if std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma") {
            // SAFETY: the CPU supports the features the function is compiled for.
            unsafe { add_bin_avx2(taus, n, m, v, lo, s, s2) };
            return;
        }
    }
    add_bin_portable(taus, n, m, v, lo, s, s2)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn add_bin_avx2(
    taus: &[f64],
    n: f64,
    m: f64,
    v: f64,
    lo: f64,
    s: &mut [f64],
    s2: &mut [f64],
) {
    add_bin_portable(taus, n, m, v, lo, s, s2)
}

#[inline(always)]
fn add_bin_portable(taus: &[f64], n: f64, m: f64, v: f64, lo: f64, s: &mut [f64], s2: &mut [f64]) {
    for ((&tau, s), s2) in taus.iter().zip(s.iter_mut()).zip(s2.iter_mut()) {
        // max/min rather than clamp (whose check would stop vectorisation); m >= lo.
        let x = (-tau * m + 0.5 * tau * tau * v)
            .max(-tau * m)
            .min(-tau * lo);
        let w = exp_neg(x);
        *s += n * w;
        // sum w^2 = n exp(-2 tau m + 2 tau^2 v) = n w^2 exp(tau^2 v), to first order in
        // the (small) bin variance: it only feeds the standard error.
        *s2 += n * w * w * (1.0 + tau * tau * v);
    }
}

/// The walks of one side.
#[derive(Debug, Clone, PartialEq)]
pub struct SidePaths {
    /// The side facing the light.
    pub side: Side,
    /// Rays walked.
    pub rays: u64,
    /// Interface visits.
    pub events: u64,
    /// Rays that left going up out of interface 1.
    pub top: PathHistogram,
    /// Rays that left going down out of interface K.
    pub bottom: PathHistogram,
}

/// A reusable path set (see the module documentation).
#[derive(Debug, Clone)]
pub struct PathSet {
    /// The leaf that was walked.
    pub leaf: Leaf,
    /// The instrument.
    pub instrument: Spectrophotometer,
    /// Seed of the walks.
    pub seed: u64,
    geometry: Stack,
    thickness_cm: f64,
    /// One entry per side walked.
    pub sides: Vec<SidePaths>,
}

fn medium_thickness_cm(stack: &Stack) -> f64 {
    stack
        .layers()
        .iter()
        .find_map(|l| match l {
            Layer::Absorbing(a) => Some(a.thickness_cm),
            Layer::Clear => None,
        })
        .unwrap_or(1.0)
}

/// Key of the path-set streams.
const PATHS_STREAM: u64 = 0x50_4154_4853; // "PATHS"

impl PathSet {
    /// Walk `request.rays` rays per side of `request.sides` into `leaf` (its model's
    /// indices must be constant over wavelength; `request.wavelengths_nm` only has to
    /// be valid for the model).
    pub fn walk(
        leaf: &Leaf,
        instrument: &Spectrophotometer,
        request: &Request,
        control: &Control,
    ) -> Result<PathSet> {
        request.validate()?;
        if !leaf.indices_constant() {
            return Err(Error::invalid(
                "leaf",
                leaf.model(),
                "a model whose refractive indices do not vary with wavelength (abm97, \
                 abm97-reduced): a path set re-weights one set of walks for every wavelength",
            ));
        }
        let (geometry, _) = white_geometry(leaf, &request.wavelengths_nm)?;
        let t = medium_thickness_cm(&geometry);
        let empty = |side| SidePaths {
            side,
            rays: 0,
            events: 0,
            top: PathHistogram::new(),
            bottom: PathHistogram::new(),
        };
        // Exactly `rays` rays: a tolerance does not apply here.
        let mut plan = request.plan(request.sides.len(), 1);
        plan.adaptive = false;
        let sides = schedule::run(
            control,
            plan,
            |si| empty(request.sides[si]),
            |si, b, n| {
                let side = request.sides[si];
                let mut rng = stream(request.seed, &[side as u64, PATHS_STREAM, b]);
                let mut sp = empty(side);
                sp.rays = n;
                crate::lanes::run_white(
                    crate::lanes::Isa::best(),
                    &geometry,
                    side,
                    n,
                    &mut rng,
                    &instrument.rays_into(side),
                    0.0,
                    &mut |e| {
                        sp.events += u64::from(e.events);
                        match e.exit {
                            Exit::Top => sp.top.add(e.path_cm / t),
                            Exit::Bottom => sp.bottom.add(e.path_cm / t),
                            Exit::Absorbed => unreachable!("no absorption without roulette"),
                        }
                    },
                );
                sp
            },
            |acc, b| {
                acc.rays += b.rays;
                acc.events += b.events;
                acc.top.merge(&b.top);
                acc.bottom.merge(&b.bottom);
            },
            |_, _| 0.0,
        )?;
        Ok(PathSet {
            leaf: leaf.clone(),
            instrument: *instrument,
            seed: request.seed,
            geometry,
            thickness_cm: t,
            sides,
        })
    }

    /// Reflectance and transmittance of `leaf` (the walked leaf, or one that differs
    /// from it only in its absorption, e.g. its pigment contents) at `wavelengths_nm`,
    /// from the stored walks.
    pub fn spectrum(&self, leaf: &Leaf, wavelengths_nm: &[f64]) -> Result<Spectrum> {
        if wavelengths_nm.is_empty() {
            return Err(Error::invalid(
                "wavelengths",
                "(none)",
                "at least one wavelength",
            ));
        }
        let (geometry, a) = white_geometry(leaf, wavelengths_nm)?;
        if !geometry.same_geometry(&self.geometry) {
            return Err(Error::invalid(
                "leaf",
                leaf.model(),
                "a leaf that differs from the walked one only in its absorption \
                 (pigment contents); walk again for other parameters",
            ));
        }
        let taus: Vec<f64> = a.iter().map(|aj| aj * self.thickness_cm).collect();
        let sides = self
            .sides
            .par_iter()
            .map(|sp| {
                let mut s = SideSpectrum::new(sp.side, wavelengths_nm.to_vec());
                let (refl, trans) = match sp.side {
                    Side::Adaxial => (&sp.top, &sp.bottom),
                    Side::Abaxial => (&sp.bottom, &sp.top),
                };
                let ((rs, rs2), (ts, ts2)) =
                    rayon::join(|| refl.moments_all(&taus), || trans.moments_all(&taus));
                for j in 0..taus.len() {
                    let r = estimate((rs[j], rs2[j]), sp.rays);
                    let tr = estimate((ts[j], ts2[j]), sp.rays);
                    s.push_weighted(r, tr, sp.rays);
                }
                s.walks = sp.rays;
                s.events = sp.events;
                s
            })
            .collect();
        Ok(Spectrum { sides })
    }
}

fn estimate((s, s2): (f64, f64), n: u64) -> Estimate {
    let nf = n as f64;
    let mean = s / nf;
    let var = ((s2 - s * mean) / ((n.max(2) - 1) as f64)).max(0.0);
    Estimate {
        value: mean,
        se: (var / nf).sqrt(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bins_cover_the_range_in_order() {
        assert_eq!(bin_of(0.001), 0);
        assert_eq!(bin_of(19.999), LINEAR_BINS - 1);
        assert_eq!(bin_of(20.0), LINEAR_BINS);
        assert_eq!(bin_of(1e9), bins() - 1);
        let mut last = 0;
        for i in 1..100_000 {
            let b = bin_of(i as f64 * 0.1);
            assert!(b >= last);
            last = b;
        }
    }

    #[test]
    fn lower_edges_bound_their_bins() {
        for b in 1..bins() {
            let lo = lower_edge(b);
            assert!(bin_of(lo * (1.0 + 1e-9)) == b, "bin {b}");
            assert!(bin_of(lo * (1.0 - 1e-9)) == b - 1, "bin {b}");
        }
    }

    #[test]
    fn wide_bins_never_overflow() {
        let mut h = PathHistogram::new();
        for u in [2e4, 5e5, 1e7, 3e8, f64::INFINITY] {
            h.add(u);
        }
        for tau in [1e-6, 0.01, 3.0] {
            let (s, s2) = h.moments(tau);
            assert!(
                s.is_finite() && s2.is_finite() && s <= 5.0,
                "tau {tau}: {s}"
            );
        }
        assert_eq!(h.moments(0.0).0, 5.0);
    }

    #[test]
    fn cumulant_evaluation_matches_direct_sums() {
        // Random-ish paths: the histogram's weights equal the direct sum of exp(-tau u).
        let mut h = PathHistogram::new();
        let mut us = vec![];
        let mut x = 0.123f64;
        for _ in 0..100_000 {
            x = (x * 997.0 + 0.31).fract();
            let u = 1.0 + 30.0 * x * x;
            h.add(u);
            us.push(u);
        }
        for tau in [0.0, 0.01, 0.5, 3.2, 10.0] {
            let direct: f64 = us.iter().map(|u| (-tau * u).exp()).sum();
            let direct2: f64 = us.iter().map(|u| (-2.0 * tau * u).exp()).sum();
            let (s, s2) = h.moments(tau);
            assert!(
                (s - direct).abs() <= 2e-5 * direct + 1e-12,
                "tau {tau}: {s} vs {direct}"
            );
            assert!((s2 - direct2).abs() <= 2e-4 * direct2 + 1e-12, "tau {tau}");
        }
    }
}
