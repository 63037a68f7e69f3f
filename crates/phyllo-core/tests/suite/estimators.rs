//! Every faster estimator against the analog one (the definition), spec 4.

use phyllo_core::measurement::{rays_for_tolerance, Z95};
use phyllo_core::models::abm97::{Abm97, ChlorophyllSac};
use phyllo_core::pathset::PathSet;
use phyllo_core::{
    presets, Control, Estimator, Leaf, Request, Side, Source, Spectrophotometer, Spectrum,
};

fn run(
    leaf: &Leaf,
    sp: &Spectrophotometer,
    side: Side,
    wl: &[f64],
    rays: u64,
    est: Estimator,
    seed: u64,
) -> Spectrum {
    let req = Request::new(vec![side], wl.to_vec(), rays, seed).with_estimator(est);
    sp.measure(leaf, &req, &Control::default()).unwrap()
}

fn grid(start: f64, end: f64, step: f64) -> Vec<f64> {
    let n = ((end - start) / step).round() as usize;
    (0..=n).map(|i| start + step * i as f64).collect()
}

/// The differences of R and T over the spectrum in units of their combined standard
/// error; every |z| must be below 4.
fn z_scores(a: &Spectrum, b: &Spectrum, what: &str) -> Vec<f64> {
    let (sa, sb) = (&a.sides[0], &b.sides[0]);
    let mut zs = vec![];
    for i in 0..sa.wavelength_nm.len() {
        let pairs = [
            (
                "R",
                sa.reflectance[i],
                sa.reflectance_se[i],
                sb.reflectance[i],
                sb.reflectance_se[i],
            ),
            (
                "T",
                sa.transmittance[i],
                sa.transmittance_se[i],
                sb.transmittance[i],
                sb.transmittance_se[i],
            ),
        ];
        for (q, x, xs, y, ys) in pairs {
            let z = (x - y) / xs.hypot(ys);
            let nm = sa.wavelength_nm[i];
            assert!(
                z.abs() < 4.0,
                "{what}: {q} at {nm} nm: {x} vs {y}, z = {z:.2}"
            );
            zs.push(z);
        }
    }
    zs
}

/// Every value within 4 standard errors, and the mean z of R and of T within 4 (the
/// variance of a mean of unit-variance z's is at most 1 whatever their correlation):
/// valid when the values of one spectrum share walks (path reuse).
fn assert_each_agrees(a: &Spectrum, b: &Spectrum, what: &str) {
    let zs = z_scores(a, b, what);
    for (k, q) in ["R", "T"].iter().enumerate() {
        let m: f64 = zs.iter().skip(k).step_by(2).sum::<f64>() / (zs.len() / 2) as f64;
        assert!(m.abs() < 4.0, "{what}: mean z of {q} {m:.2}");
    }
}

/// Chi-square over the spectrum: every |z| below 4 and the chi-square below its mean
/// plus 4 of its standard deviations. Valid only when the values at different
/// wavelengths are independent (analog runs; path reuse run wavelength by wavelength).
fn assert_chi2(a: &Spectrum, b: &Spectrum, what: &str) {
    let zs = z_scores(a, b, what);
    let chi2: f64 = zs.iter().map(|z| z * z).sum();
    let dof = zs.len() as f64;
    let bound = dof + 4.0 * (2.0 * dof).sqrt();
    assert!(
        chi2 < bound,
        "{what}: chi-square {chi2:.1} over {dof} values (bound {bound:.1})"
    );
}

/// Path reuse run wavelength by wavelength with independent seeds, so that the values
/// are independent across the spectrum (for a chi-square).
fn white_independent(
    leaf: &Leaf,
    sp: &Spectrophotometer,
    side: Side,
    wl: &[f64],
    rays: u64,
    seed: u64,
    roulette: bool,
) -> Spectrum {
    let mut out: Option<Spectrum> = None;
    for (i, &w) in wl.iter().enumerate() {
        let mut req = Request::new(vec![side], vec![w], rays, seed * 1000 + i as u64)
            .with_estimator(Estimator::White);
        req.roulette = roulette;
        let s = sp.measure(leaf, &req, &Control::default()).unwrap();
        match &mut out {
            None => out = Some(s),
            Some(o) => {
                let (d, x) = (&mut o.sides[0], &s.sides[0]);
                d.wavelength_nm.push(w);
                d.reflectance.push(x.reflectance[0]);
                d.reflectance_se.push(x.reflectance_se[0]);
                d.transmittance.push(x.transmittance[0]);
                d.transmittance_se.push(x.transmittance_se[0]);
            }
        }
    }
    out.unwrap()
}

fn leaves() -> Vec<(&'static str, Leaf)> {
    let soy = Abm97::soybean_1997();
    let mut car = soy.clone();
    car.carotenoids_ug_cm2 = 10.0;
    let mut pro = soy.clone();
    pro.chlorophyll_sac = ChlorophyllSac::Prospect;
    pro.chlorophyll_ug_cm2 = 25.0;
    vec![
        ("soybean-1997", Leaf::Abm97(soy)),
        ("with carotenoids", Leaf::Abm97(car)),
        ("prospect curve", Leaf::Abm97(pro)),
        ("reduced", presets::preset("soybean-1997-reduced").unwrap()),
    ]
}

#[test]
fn white_matches_analog_over_full_spectra() {
    let wl = grid(400.0, 700.0, 10.0);
    let configs = [
        (Side::Adaxial, Source::Disk, 8.0),
        (Side::Abaxial, Source::Disk, 8.0),
        (Side::Adaxial, Source::Collimated, 60.0),
    ];
    for (name, leaf) in leaves() {
        for &(side, source, angle) in &configs {
            let sp = Spectrophotometer::new(source, angle).unwrap();
            let what = format!("{name}, {side:?}, {source:?} {angle} deg");
            let a = run(&leaf, &sp, side, &wl, 60_000, Estimator::Analog, 1);
            let w = white_independent(&leaf, &sp, side, &wl, 60_000, 2, true);
            assert_chi2(&a, &w, &what);
            // The whole spectrum from one set of walks: each value within errors.
            let full = run(&leaf, &sp, side, &wl, 60_000, Estimator::White, 3);
            assert_each_agrees(&a, &full, &what);
        }
    }
}

#[test]
fn a_full_white_spectrum_equals_its_wavelengths_walked_alone() {
    // Without roulette the walks do not depend on the requested wavelengths, so one
    // walk set for 31 wavelengths gives exactly what 31 single-wavelength runs give.
    let leaf = presets::preset("soybean-1997").unwrap();
    let sp = Spectrophotometer::new(Source::Disk, 8.0).unwrap();
    let wl = grid(400.0, 700.0, 10.0);
    let mut req =
        Request::new(vec![Side::Abaxial], wl.clone(), 20_000, 4).with_estimator(Estimator::White);
    req.roulette = false;
    let full = sp.measure(&leaf, &req, &Control::default()).unwrap();
    for (i, &w) in wl.iter().enumerate() {
        let alone = Request {
            wavelengths_nm: vec![w],
            ..req.clone()
        };
        let one = sp.measure(&leaf, &alone, &Control::default()).unwrap();
        assert_eq!(full.sides[0].reflectance[i], one.sides[0].reflectance[0]);
        assert_eq!(
            full.sides[0].transmittance_se[i],
            one.sides[0].transmittance_se[0]
        );
    }
}

#[test]
fn white_standard_error_is_not_larger_than_analog() {
    // Each white weight lies in [0, 1], so its per-ray variance E[w^2] - R^2 is at
    // most R (1 - R): the analog variance at the same mean. Check the bound on every
    // value, and that the white errors are smaller than a real analog run's.
    let leaf = presets::preset("soybean-1997").unwrap();
    let sp = Spectrophotometer::new(Source::Disk, 8.0).unwrap();
    let wl = grid(400.0, 700.0, 5.0);
    let n = 100_000;
    let w = run(&leaf, &sp, Side::Adaxial, &wl, n, Estimator::White, 3);
    let a = run(&leaf, &sp, Side::Adaxial, &wl, n, Estimator::Analog, 4);
    let (w, a) = (&w.sides[0], &a.sides[0]);
    let (mut ratio, mut count) = (0.0, 0);
    for (i, &nm) in wl.iter().enumerate() {
        for (v, se, ase) in [
            (w.reflectance[i], w.reflectance_se[i], a.reflectance_se[i]),
            (
                w.transmittance[i],
                w.transmittance_se[i],
                a.transmittance_se[i],
            ),
        ] {
            let bound = (v * (1.0 - v) / (n - 1) as f64).sqrt();
            assert!(
                se <= bound * (1.0 + 1e-12),
                "{nm} nm: se {se} > analog bound {bound}"
            );
            ratio += se / ase;
            count += 1;
        }
    }
    let mean_ratio = ratio / count as f64;
    assert!(mean_ratio < 1.0, "mean se ratio white/analog {mean_ratio}");
}

#[test]
fn roulette_changes_no_result_beyond_noise() {
    let leaf = presets::preset("soybean-1997").unwrap();
    let sp = Spectrophotometer::new(Source::Disk, 8.0).unwrap();
    let wl = grid(400.0, 700.0, 5.0);
    for side in [Side::Adaxial, Side::Abaxial] {
        // Wavelength by wavelength (roulette at that wavelength's own absorption, its
        // hardest setting), independent seeds: a chi-square.
        let coarse = grid(400.0, 700.0, 20.0);
        let on = white_independent(&leaf, &sp, side, &coarse, 50_000, 5, true);
        let off = white_independent(&leaf, &sp, side, &coarse, 50_000, 6, false);
        assert_chi2(&on, &off, &format!("roulette on/off, {side:?}"));
        // The whole spectrum at once (roulette on the largest weight over it).
        let mut req =
            Request::new(vec![side], wl.clone(), 100_000, 7).with_estimator(Estimator::White);
        let a = sp.measure(&leaf, &req, &Control::default()).unwrap();
        req.roulette = false;
        req.seed = 8;
        let b = sp.measure(&leaf, &req, &Control::default()).unwrap();
        assert_each_agrees(&a, &b, &format!("roulette on/off, full spectrum, {side:?}"));
    }
    // At wavelengths where every weight decays (blue only), roulette really ends
    // walks: the walks' interface visits drop.
    let blue = grid(400.0, 480.0, 5.0);
    let mut req =
        Request::new(vec![Side::Adaxial], blue, 50_000, 9).with_estimator(Estimator::White);
    let with = sp.measure(&leaf, &req, &Control::default()).unwrap();
    req.roulette = false;
    let without = sp.measure(&leaf, &req, &Control::default()).unwrap();
    assert!(with.total_events() < without.total_events());
    assert_each_agrees(&with, &without, "roulette on/off, blue");
}
#[test]
fn adaptive_precision_reaches_the_tolerance_or_the_cap() {
    let leaf = presets::preset("soybean-1997").unwrap();
    let sp = Spectrophotometer::new(Source::Disk, 8.0).unwrap();
    let wl = grid(400.0, 700.0, 20.0);
    for est in [Estimator::Analog, Estimator::White] {
        for tol in [0.004, 0.002] {
            let req = Request::new(vec![Side::Adaxial], wl.clone(), 1, 8)
                .with_estimator(est)
                .with_tolerance(tol)
                .unwrap();
            let cap = rays_for_tolerance(tol).unwrap();
            let s = sp.measure(&leaf, &req, &Control::default()).unwrap();
            let s = &s.sides[0];
            for (i, &nm) in wl.iter().enumerate() {
                assert!(s.rays[i] <= cap);
                let worst = s.reflectance_se[i]
                    .max(s.transmittance_se[i])
                    .max(s.absorptance_se[i]);
                assert!(
                    Z95 * worst < tol || s.rays[i] == cap,
                    "{est:?} {tol} at {nm} nm"
                );
            }
            // The same adaptive run on one and two threads is identical.
            let one = sp
                .measure(
                    &leaf,
                    &req,
                    &Control {
                        threads: Some(1),
                        ..Default::default()
                    },
                )
                .unwrap();
            let two = sp
                .measure(
                    &leaf,
                    &req,
                    &Control {
                        threads: Some(2),
                        ..Default::default()
                    },
                )
                .unwrap();
            assert_eq!(one, two);
        }
    }
}

#[test]
fn white_refuses_no_leaf_it_applies_to_and_reports_its_walks() {
    let leaf = presets::preset("soybean-1997").unwrap();
    let sp = Spectrophotometer::new(Source::Disk, 8.0).unwrap();
    let wl = grid(400.0, 700.0, 1.0);
    let s = run(&leaf, &sp, Side::Adaxial, &wl, 20_000, Estimator::White, 9);
    assert_eq!(
        s.total_rays(),
        20_000,
        "one walk per ray for all 301 wavelengths"
    );
}

#[test]
fn reweighted_path_set_equals_a_fresh_run() {
    let base = Abm97::soybean_1997();
    let sp = Spectrophotometer::new(Source::Disk, 8.0).unwrap();
    let wl = grid(400.0, 700.0, 10.0);
    let req = Request::new(vec![Side::Adaxial, Side::Abaxial], wl.clone(), 100_000, 10);
    let paths = PathSet::walk(&Leaf::Abm97(base.clone()), &sp, &req, &Control::default()).unwrap();
    for (chl, car) in [(43.62, 0.0), (30.0, 0.0), (70.0, 8.0)] {
        let mut leaf = base.clone();
        leaf.chlorophyll_ug_cm2 = chl;
        leaf.carotenoids_ug_cm2 = car;
        let leaf = Leaf::Abm97(leaf);
        let from_paths = paths.spectrum(&leaf, &wl).unwrap();
        for (k, side) in [Side::Adaxial, Side::Abaxial].into_iter().enumerate() {
            let fresh = run(
                &leaf,
                &sp,
                side,
                &wl,
                100_000,
                Estimator::Analog,
                11 + k as u64,
            );
            let one = Spectrum {
                sides: vec![from_paths.sides[k].clone()],
            };
            assert_each_agrees(
                &one,
                &fresh,
                &format!("path set at chl {chl}, car {car}, {side:?}"),
            );
        }
    }
    // A different geometry (another index) is refused with a clear message.
    let mut other = base.clone();
    other.eta_m = 1.5;
    let e = paths
        .spectrum(&Leaf::Abm97(other), &wl)
        .unwrap_err()
        .to_string();
    assert!(e.contains("walk again"), "{e}");
}

#[test]
fn white_lanes_match_the_one_ray_white_walk_over_the_spectrum() {
    // The path-reuse estimator with its walks in lanes (and its f32 credit) against
    // the same estimator walked one ray at a time: every R and T of the spectrum within
    // 4 standard errors, and the mean z of each within 4 (the values share walks).
    use phyllo_core::estimator::{pad8, white_block, white_block_one_ray, white_geometry};
    use phyllo_core::rng::stream;
    let leaf = presets::preset("soybean-1997").unwrap();
    let sp = Spectrophotometer::new(Source::Disk, 8.0).unwrap();
    let wl = grid(400.0, 700.0, 10.0);
    let (geometry, a) = white_geometry(&leaf, &wl).unwrap();
    let a_min = a.iter().copied().fold(f64::INFINITY, f64::min);
    let a_padded = pad8(&a);
    let n = 200_000;
    for side in [Side::Adaxial, Side::Abaxial] {
        let source = sp.rays_into(side);
        let l = white_block(
            &geometry,
            side,
            n,
            &mut stream(1, &[]),
            &a_padded,
            a_min,
            source,
        );
        let o = white_block_one_ray(
            &geometry,
            side,
            n,
            &mut stream(2, &[]),
            &a_padded,
            a_min,
            source,
        );
        let mut zs = [0.0f64; 2];
        for j in 0..wl.len() {
            for (q, (x, y)) in [
                (l.reflected(side), o.reflected(side)),
                (l.transmitted(side), o.transmitted(side)),
            ]
            .into_iter()
            .enumerate()
            {
                let (ex, ey) = (x.estimate(j, n), y.estimate(j, n));
                let z = (ex.value - ey.value) / ex.se.hypot(ey.se);
                assert!(
                    z.abs() < 4.0,
                    "{side:?} {} nm: lanes {} vs one ray {} (z = {z:.2})",
                    wl[j],
                    ex.value,
                    ey.value
                );
                zs[q] += z / wl.len() as f64;
            }
        }
        assert!(zs.iter().all(|z| z.abs() < 4.0), "{side:?} mean z {zs:?}");
    }
}
