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

mod lookup;
mod sampler;
mod table;

pub use lookup::{integration_weights_sr, patch_of};
pub use sampler::{BsdfSample, LeafBsdf, SampleBatch};
pub use table::BsdfTable;

use crate::error::{Error, Result};
use crate::models::Leaf;
use crate::patches::Patches;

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

/// The default table wavelengths of `leaf`: its range (400-700 nm) every 10 nm for `abm97`
/// (the visible range a renderer samples, within the model's), the data's range every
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

/// Check that `wavelengths_nm` holds `k >= 1` wavelengths shared by all `n` queries
/// or `k` per query; true when shared.
pub(crate) fn wavelength_layout(wavelengths_nm: &[f64], n: usize, k: usize) -> Result<bool> {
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

pub(crate) fn check_pairs(wi: &[[f64; 3]], wo: &[[f64; 3]]) -> Result<usize> {
    if wi.len() != wo.len() {
        return Err(Error::invalid(
            "wo",
            format!("{} directions", wo.len()),
            &format!("as many as wi ({})", wi.len()),
        ));
    }
    Ok(wi.len())
}

pub(crate) fn check_increasing(field: &str, v: &[f64]) -> Result<()> {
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
