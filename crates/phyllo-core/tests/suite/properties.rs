//! Properties over each model's whole tested parameter box ([`phyllo_core::models::parameters`]):
//! for random leaves (the box's corners as often as its inside), every value of every
//! estimator is finite, `0 <= R, T, A <= 1` with `R + T + A = 1`, the exact solver,
//! the path-reuse estimator and the analog walk agree within their errors, and a walk
//! makes a bounded number of interface visits. Seeded: the same leaves every run.

use phyllo_core::models::parameters::Parameter;
use phyllo_core::models::{self, Leaf};
use phyllo_core::{Control, Estimator, Request, Side, Source, Spectrophotometer, Spectrum};
use proptest::prelude::*;
use proptest::test_runner::{Config, RngSeed, TestRunner};

/// A value of `p`: one of its bounds, or uniform, or log-uniform inside.
fn value(p: &Parameter) -> BoxedStrategy<f64> {
    let (lo, hi) = (p.min, p.max);
    let lo_in = if p.min_inclusive {
        lo
    } else {
        lo + (hi - lo) * 1e-9
    };
    let log_lo = lo_in.max(hi * 1e-6);
    prop_oneof![
        1 => Just(lo_in),
        1 => Just(hi),
        3 => (0.0..=1.0f64).prop_map(move |u| lo_in + u * (hi - lo_in)),
        3 => (0.0..=1.0f64).prop_map(move |u| (log_lo.ln() + u * (hi / log_lo).ln()).exp()),
    ]
    .boxed()
}

/// A random leaf of `model` inside its box.
fn leaf(model: &'static str) -> impl Strategy<Value = Leaf> {
    let params = models::parameters(model).expect("a model");
    let values: Vec<BoxedStrategy<f64>> = params.iter().map(value).collect();
    (values, any::<bool>()).prop_map(move |(v, sieve)| {
        let mut t = toml::Table::new();
        for (p, x) in params.iter().zip(v) {
            t.insert(p.key.into(), toml::Value::Float(x));
        }
        if model.starts_with("abm") && !model.starts_with("abm97") {
            t.insert("sieve".into(), toml::Value::Boolean(sieve));
        }
        Leaf::from_table(model, toml::Value::Table(t), "property").expect("a leaf in the box")
    })
}

fn measure(leaf: &Leaf, estimator: Estimator, wl: &[f64], rays: u64) -> Spectrum {
    let sp = Spectrophotometer::new(Source::Disk, 8.0).unwrap();
    let req = Request::new(vec![Side::Adaxial, Side::Abaxial], wl.to_vec(), rays, 7)
        .with_estimator(estimator);
    sp.measure(leaf, &req, &Control::default()).unwrap()
}

/// Finite, inside [0, 1], adding up to 1.
fn sane(s: &Spectrum, what: &str) -> Result<(), TestCaseError> {
    for side in &s.sides {
        for i in 0..side.wavelength_nm.len() {
            let (r, t, a) = (
                side.reflectance[i],
                side.transmittance[i],
                side.absorptance[i],
            );
            let at = format!(
                "{what}, {} {} nm: R {r} T {t} A {a}",
                side.side.name(),
                side.wavelength_nm[i]
            );
            prop_assert!(r.is_finite() && t.is_finite() && a.is_finite(), "{}", at);
            prop_assert!(
                side.reflectance_se[i].is_finite() && side.transmittance_se[i].is_finite(),
                "{}",
                at
            );
            for x in [r, t, a] {
                prop_assert!((0.0..=1.0).contains(&x), "{}", at);
            }
            prop_assert!((r + t + a - 1.0).abs() < 1e-12, "{}", at);
        }
    }
    Ok(())
}

/// Every R and T of `mc` within 4 combined standard errors of `ex`. The Monte Carlo
/// standard error is at least that of a fraction of `rays` rays at the exact value
/// (the z-test's own: where no ray lands, the observed error is 0 however rare the
/// event).
fn agree(mc: &Spectrum, ex: &Spectrum, rays: u64, what: &str) -> Result<(), TestCaseError> {
    for (a, b) in mc.sides.iter().zip(&ex.sides) {
        for i in 0..a.wavelength_nm.len() {
            for (x, sx, y, sy) in [
                (
                    a.reflectance[i],
                    a.reflectance_se[i],
                    b.reflectance[i],
                    b.reflectance_se[i],
                ),
                (
                    a.transmittance[i],
                    a.transmittance_se[i],
                    b.transmittance[i],
                    b.transmittance_se[i],
                ),
            ] {
                let sx = sx.max((y * (1.0 - y) / rays as f64).max(0.0).sqrt());
                let se = (sx * sx + sy * sy).sqrt();
                prop_assert!(
                    (x - y).abs() <= 4.0 * se + 1e-12,
                    "{what}, {} {} nm: {x} +- {sx} vs exact {y} +- {sy}",
                    a.side.name(),
                    a.wavelength_nm[i]
                );
            }
        }
    }
    Ok(())
}

/// Rays per value of the Monte Carlo estimators.
const RAYS: u64 = 10_000;

fn check_model(model: &'static str, wl: &[f64], cases: u32) {
    let mut runner = TestRunner::new(Config {
        cases,
        rng_seed: RngSeed::Fixed(20_261_217),
        failure_persistence: None,
        ..Config::default()
    });
    runner
        .run(&leaf(model), |leaf| {
            let ex = measure(&leaf, Estimator::Exact, wl, 1);
            sane(&ex, "exact")?;
            let an = measure(&leaf, Estimator::Analog, wl, RAYS);
            sane(&an, "analog")?;
            agree(&an, &ex, RAYS, "analog")?;
            // Bounded work: interface visits per walk.
            let per_ray = an.total_events() as f64 / an.total_rays() as f64;
            prop_assert!(per_ray < 1000.0, "{per_ray} visits per ray");
            if leaf.indices_constant() {
                let wh = measure(&leaf, Estimator::White, wl, RAYS);
                sane(&wh, "white")?;
                agree(&wh, &ex, RAYS, "white")?;
            }
            Ok(())
        })
        .unwrap();
}

#[test]
fn abm97_is_sane_and_consistent_over_its_whole_box() {
    check_model("abm97", &[450.0, 680.0, 700.0], 40);
}

#[test]
fn abm97_reduced_is_sane_and_consistent_over_its_whole_box() {
    check_model("abm97-reduced", &[450.0, 680.0], 20);
}

#[test]
fn abmb_is_sane_and_consistent_over_its_whole_box() {
    check_model("abmb", &[450.0, 1450.0, 2200.0], 30);
}

#[test]
fn abmu_is_sane_and_consistent_over_its_whole_box() {
    check_model("abmu", &[450.0, 1450.0, 2200.0], 30);
}
