//! Formulas and helpers the core's test files share: plain interfaces and slabs, the
//! closed form of an unperturbed absorbing slab, the data files read independently of
//! the embedded copies, and the statistical comparisons (within 4 standard errors).
#![allow(dead_code)]

use phyllo_core::fresnel::fresnel;
use phyllo_core::stack::{Absorbing, Interface, Layer, Split, Stack};

/// An interface without lobes.
pub fn plain(n_above: f64, n_below: f64) -> Interface {
    Interface {
        n_above,
        n_below,
        down_r: None,
        down_t: None,
        up_r: None,
        up_t: None,
    }
}

/// Air / index `n` / air with an absorbing layer of `t_cm` and `a_per_cm` between.
pub fn slab(n: f64, t_cm: f64, a_per_cm: f64) -> Stack {
    Stack::new(
        vec![plain(1.0, n), plain(n, 1.0)],
        vec![Layer::Absorbing(Absorbing {
            thickness_cm: t_cm,
            absorption_per_cm: a_per_cm,
            split: Split::None,
            sieve: false,
        })],
    )
    .unwrap()
}

/// Reflectance and transmittance of [`slab`] for light arriving with cosine `mu0`:
/// the closed-form sum of the incoherent multiple reflections,
/// `R = r1 + (1 - r1)^2 r tau^2 / (1 - r^2 tau^2)`, `T = (1 - r1)^2 tau / (1 - r^2 tau^2)`
/// with `r` the inner reflectance at the refracted cosine and `tau` the survival of
/// one crossing.
pub fn incoherent_slab(n: f64, t_cm: f64, a_per_cm: f64, mu0: f64) -> (f64, f64) {
    let f1 = fresnel(mu0, 1.0, n);
    let mu = f1.cos_t;
    let r1 = f1.reflectance;
    let r2 = fresnel(mu, n, 1.0).reflectance;
    let tau = (-a_per_cm * t_cm / mu).exp();
    let denom = 1.0 - r2 * r2 * tau * tau;
    (
        r1 + (1.0 - r1) * (1.0 - r2) * r2 * tau * tau / denom,
        (1.0 - r1) * (1.0 - r2) * tau / denom,
    )
}

/// `|x - y| < 4 se`.
pub fn within(x: f64, y: f64, se: f64, what: &str) {
    assert!(
        (x - y).abs() < 4.0 * se,
        "{what}: {x} vs {y} (se {se}, {:.1} sigma)",
        (x - y).abs() / se
    );
}

/// The z-score of two independent estimates.
pub fn z(a: f64, se_a: f64, b: f64, se_b: f64) -> f64 {
    (a - b) / (se_a * se_a + se_b * se_b).sqrt()
}

/// One of the reference's data files, read here from the text, independently of the
/// embedded copy: the value at `wavelength_nm` (one line per 5 nm from 400 nm).
pub fn file_value(name: &str, wavelength_nm: f64) -> f64 {
    let path = format!("{}/data/npsg/{name}", env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(&path).unwrap();
    let lines: Vec<&str> = text.lines().filter(|l| !l.trim().is_empty()).collect();
    assert_eq!(lines.len(), 421, "{name}");
    let index = ((wavelength_nm - 400.0) / 5.0).floor() as usize;
    lines[index].trim().parse().unwrap()
}
