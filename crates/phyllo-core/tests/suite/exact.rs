//! The exact solver (`--estimator exact`): agreement with the Monte Carlo engine on
//! every model, both sides, several angles and the disk emitter; convergence under
//! grid refinement and the accuracy of the default grids; and the limits
//! with closed forms (one interface, no perturbation, no absorption).
//!
//! Statistical comparisons pass within 4 combined standard errors (the Monte Carlo
//! standard error and the exact solver's error estimate). `abm97` is compared with the
//! white estimator (spec 4.2; 10^7 rays at 8 degrees, collimated and disk, 10^6 for
//! the other angles), `abmb` and `abmu` with the analog estimator (spec 4.1) at 3 x
//! 10^5 rays: the tests are sized to run in well under a minute on two cores.

use crate::common::{incoherent_slab, plain, slab};
use phyllo_core::exact::{self, check_grid};
use phyllo_core::fresnel::fresnel;
use phyllo_core::models::abm2006::Abm2006;
use phyllo_core::models::abm97::Abm97;
use phyllo_core::models::dorsiventral::Dorsiventral;
use phyllo_core::stack::{Absorbing, Interface, Layer, Split, Stack};
use phyllo_core::{
    presets, Control, Estimator, Leaf, Request, Side, Source, Spectrophotometer, Spectrum,
};

const BOTH: [Side; 2] = [Side::Adaxial, Side::Abaxial];

/// Split-depth nodes for hand-built stacks (none of which has a split).
const SPLIT_NODES: usize = 12;

fn measure(
    leaf: &Leaf,
    source: Source,
    incidence_deg: f64,
    wavelengths_nm: &[f64],
    estimator: Estimator,
    rays: u64,
    grid: Option<usize>,
) -> Spectrum {
    let sp = Spectrophotometer::new(source, incidence_deg).unwrap();
    let mut req =
        Request::new(BOTH.to_vec(), wavelengths_nm.to_vec(), rays, 11).with_estimator(estimator);
    req.grid = grid;
    sp.measure(leaf, &req, &Control::default()).unwrap()
}

/// Every value of `mc` within 4 combined standard errors of `ex`; returns the largest
/// |z|.
fn agree(mc: &Spectrum, ex: &Spectrum, what: &str) -> f64 {
    let mut worst: f64 = 0.0;
    for (a, b) in mc.sides.iter().zip(&ex.sides) {
        for i in 0..a.wavelength_nm.len() {
            for (name, x, sx, y, sy) in [
                (
                    "R",
                    a.reflectance[i],
                    a.reflectance_se[i],
                    b.reflectance[i],
                    b.reflectance_se[i],
                ),
                (
                    "T",
                    a.transmittance[i],
                    a.transmittance_se[i],
                    b.transmittance[i],
                    b.transmittance_se[i],
                ),
            ] {
                let z = (x - y) / (sx * sx + sy * sy).sqrt();
                assert!(
                    z.abs() < 4.0,
                    "{what}, {} {} nm {name}: Monte Carlo {x} +- {sx}, exact {y} +- {sy} (z = {z:.2})",
                    a.side.name(),
                    a.wavelength_nm[i]
                );
                worst = worst.max(z.abs());
            }
        }
    }
    println!("{what}: largest |z| {worst:.2}");
    worst
}

#[test]
fn exact_agrees_with_white_monte_carlo_on_abm97_at_ten_million_rays() {
    let leaf = presets::preset("soybean-1997").unwrap();
    let wl = [450.0, 550.0, 680.0];
    for source in [Source::Collimated, Source::Disk] {
        let mc = measure(&leaf, source, 8.0, &wl, Estimator::White, 10_000_000, None);
        let ex = measure(&leaf, source, 8.0, &wl, Estimator::Exact, 1, None);
        agree(&mc, &ex, &format!("soybean-1997 {source:?} 8 deg"));
    }
}

#[test]
fn exact_agrees_with_white_monte_carlo_on_abm97_at_every_angle_and_leaf() {
    let soy = presets::preset("soybean-1997").unwrap();
    let mut other = Abm97::soybean_1997();
    other.ob = 2.0;
    other.eta_c = 1.5;
    other.eta_m = 1.36;
    other.eta_a = Some(1.47);
    other.chlorophyll_ug_cm2 = 20.0;
    other.carotenoids_ug_cm2 = 6.0;
    let other = Leaf::Abm97(other);
    let wl = [430.0, 560.0, 670.0, 700.0];
    for (leaf, name) in [(&soy, "soybean-1997"), (&other, "other abm97")] {
        for (source, deg) in [
            (Source::Collimated, 0.0),
            (Source::Collimated, 30.0),
            (Source::Collimated, 60.0),
            (Source::Collimated, 80.0),
            (Source::Disk, 45.0),
        ] {
            let mc = measure(leaf, source, deg, &wl, Estimator::White, 1_000_000, None);
            let ex = measure(leaf, source, deg, &wl, Estimator::Exact, 1, None);
            agree(&mc, &ex, &format!("{name} {source:?} {deg} deg"));
        }
    }
}

#[test]
fn exact_agrees_with_white_monte_carlo_on_the_reduced_model() {
    let leaf = presets::preset("soybean-1997-reduced").unwrap();
    let wl = [450.0, 550.0, 680.0];
    for (source, deg) in [(Source::Collimated, 30.0), (Source::Disk, 8.0)] {
        let mc = measure(&leaf, source, deg, &wl, Estimator::White, 2_000_000, None);
        let ex = measure(&leaf, source, deg, &wl, Estimator::Exact, 1, None);
        agree(
            &mc,
            &ex,
            &format!("soybean-1997-reduced {source:?} {deg} deg"),
        );
    }
}

#[test]
fn exact_agrees_with_analog_monte_carlo_on_abmb_and_abmu() {
    for (name, wl) in [
        ("soybean-0219", vec![550.0, 1000.0, 1450.0, 1910.0]),
        ("corn-0141", vec![680.0, 1200.0, 2200.0]),
    ] {
        let leaf = presets::preset(name).unwrap();
        for (source, deg) in [
            (Source::Collimated, 0.0),
            (Source::Collimated, 60.0),
            (Source::Disk, 8.0),
        ] {
            let mc = measure(&leaf, source, deg, &wl, Estimator::Analog, 300_000, None);
            let ex = measure(&leaf, source, deg, &wl, Estimator::Exact, 1, None);
            agree(&mc, &ex, &format!("{name} {source:?} {deg} deg"));
        }
    }
}

#[test]
fn doubling_the_grid_changes_results_by_less_than_the_reported_error() {
    for (name, wl, n) in [
        ("soybean-1997", vec![450.0, 550.0, 680.0], 32),
        ("soybean-1997", vec![450.0, 550.0, 680.0], 64),
        ("soybean-1997-reduced", vec![550.0], 32),
        ("soybean-0219", vec![515.0, 1000.0, 1840.0, 1910.0], 32),
        ("corn-0141", vec![550.0, 1450.0], 16),
    ] {
        let leaf = presets::preset(name).unwrap();
        for (source, deg) in [(Source::Collimated, 8.0), (Source::Disk, 60.0)] {
            let a = measure(&leaf, source, deg, &wl, Estimator::Exact, 1, Some(n));
            let b = measure(&leaf, source, deg, &wl, Estimator::Exact, 1, Some(2 * n));
            for (x, y) in a.sides.iter().zip(&b.sides) {
                for (i, nm) in wl.iter().enumerate() {
                    for (v, e, w, f) in [
                        (
                            x.reflectance[i],
                            x.reflectance_se[i],
                            y.reflectance[i],
                            y.reflectance_se[i],
                        ),
                        (
                            x.transmittance[i],
                            x.transmittance_se[i],
                            y.transmittance[i],
                            y.transmittance_se[i],
                        ),
                    ] {
                        let what = format!("{name} N={n} {source:?} {deg} {:?} {nm}", x.side);
                        assert!(
                            (v - w).abs() < e,
                            "{what}: moved {} > error {e}",
                            (v - w).abs()
                        );
                        // and the error estimate shrinks (second order: by about 4)
                        assert!(f < 0.6 * e, "{what}: error {e} -> {f}");
                    }
                }
            }
        }
    }
}

/// The largest |difference| of R or T between two spectra, and whether every one is
/// within the first's reported error.
fn difference(a: &Spectrum, b: &Spectrum) -> (f64, bool) {
    let mut worst: f64 = 0.0;
    let mut covered = true;
    for (x, y) in a.sides.iter().zip(&b.sides) {
        for i in 0..x.wavelength_nm.len() {
            for (u, v, e) in [
                (x.reflectance[i], y.reflectance[i], x.reflectance_se[i]),
                (
                    x.transmittance[i],
                    y.transmittance[i],
                    x.transmittance_se[i],
                ),
            ] {
                worst = worst.max((u - v).abs());
                covered &= (u - v).abs() < e;
            }
        }
    }
    (worst, covered)
}

#[test]
fn default_grids_are_within_1e_4_of_fine_grids() {
    // Better than 1e-4 on the soybean ABM-B spectrum (here the green, the red edge, the
    // near-infrared plateau and the water bands), better than 1e-5 on abm97's.
    for (name, wl, fine, bound) in [
        (
            "soybean-0219",
            vec![550.0, 710.0, 1000.0, 1450.0, 1840.0, 1910.0, 2500.0],
            128,
            1e-4,
        ),
        ("soybean-1997", vec![450.0, 550.0, 680.0], 256, 1e-5),
    ] {
        let leaf = presets::preset(name).unwrap();
        let a = measure(&leaf, Source::Disk, 8.0, &wl, Estimator::Exact, 1, None);
        let b = measure(
            &leaf,
            Source::Disk,
            8.0,
            &wl,
            Estimator::Exact,
            1,
            Some(fine),
        );
        let (worst, covered) = difference(&a, &b);
        println!("{name}: largest difference from grid {fine}: {worst:.2e}");
        assert!(worst < bound, "{name}: {worst:e} from grid {fine}");
        assert!(covered, "{name}: an error estimate below the actual error");
    }
}

#[test]
fn one_interface_reflects_the_fresnel_fraction() {
    for (n1, n2, lobes) in [(1.0, 1.5, false), (1.0, 1.6, true), (1.33, 1.0, true)] {
        let mut i = plain(n1, n2);
        if lobes {
            // Perturbing what leaves changes nothing hemispherical.
            i.down_r = Some(5.0);
            i.down_t = Some(1.0);
            i.up_r = Some(2.0);
            i.up_t = Some(0.0);
        }
        let stack = Stack::new(vec![i], vec![]).unwrap();
        for deg in [0.0, 30.0, 60.0, 89.0] {
            let mu0 = f64::cos(f64::to_radians(deg));
            for side in [Side::Adaxial, Side::Abaxial] {
                let (a, b) = match side {
                    Side::Adaxial => (n1, n2),
                    Side::Abaxial => (n2, n1),
                };
                let f = fresnel(mu0, a, b).reflectance;
                let (r, t) = exact::collimated(&stack, side, mu0, 8, SPLIT_NODES);
                assert!(
                    (r - f).abs() < 1e-14 && (t - (1.0 - f)).abs() < 1e-14,
                    "{r} {f}"
                );
            }
        }
    }
    // Normal incidence on 1.0 / 1.5: 4%.
    let stack = Stack::new(vec![plain(1.0, 1.5)], vec![]).unwrap();
    assert!((exact::collimated(&stack, Side::Adaxial, 1.0, 8, SPLIT_NODES).0 - 0.04).abs() < 1e-15);
}

#[test]
fn unperturbed_slab_matches_the_incoherent_series() {
    // Two interfaces, air / n / air, absorbing layer between (the same closed form as
    // tests/physics.rs): the specular chain is exact, at any grid.
    let n = 1.5;
    let t_cm = 0.01;
    for (deg, a_per_cm) in [
        (0.0, 40.0),
        (30.0, 40.0),
        (60.0, 40.0),
        (80.0, 40.0),
        (70.0, 0.0),
    ] {
        let stack = slab(n, t_cm, a_per_cm);
        let mu0 = f64::cos(f64::to_radians(deg));
        let (r_exact, t_exact) = incoherent_slab(n, t_cm, a_per_cm, mu0);
        for side in BOTH {
            let (r, t) = exact::collimated(&stack, side, mu0, 4, SPLIT_NODES);
            assert!((r - r_exact).abs() < 1e-13, "{deg}: R {r} vs {r_exact}");
            assert!((t - t_exact).abs() < 1e-13, "{deg}: T {t} vs {t_exact}");
        }
    }
}

#[test]
fn lossless_stacks_conserve_energy() {
    for name in [
        "soybean-1997",
        "soybean-1997-reduced",
        "soybean-0219",
        "corn-0141",
    ] {
        let leaf = presets::preset(name).unwrap();
        for w in [450.0, 680.0] {
            let stack = leaf.stack(w).unwrap().with_absorption(|_, _| 0.0).unwrap();
            for deg in [0.0, 45.0, 85.0] {
                let mu0 = f64::cos(f64::to_radians(deg));
                for side in BOTH {
                    for n in [8, 32] {
                        let (r, t) = exact::collimated(
                            &stack,
                            side,
                            mu0,
                            n,
                            leaf.exact_settings().split_nodes,
                        );
                        assert!(
                            (r + t - 1.0).abs() < 1e-9,
                            "{name} {w} nm {deg} deg {side:?} N={n}: R + T - 1 = {:e}",
                            r + t - 1.0
                        );
                    }
                }
            }
        }
    }
}

#[test]
fn spectra_have_the_monte_carlo_shape_and_bad_grids_are_refused() {
    let leaf = presets::preset("soybean-1997").unwrap();
    let s = measure(
        &leaf,
        Source::Disk,
        8.0,
        &[500.0, 600.0],
        Estimator::Exact,
        1,
        None,
    );
    assert_eq!(s.sides.len(), 2);
    for side in &s.sides {
        assert_eq!(side.reflectance.len(), 2);
        for i in 0..2 {
            let a = 1.0 - side.reflectance[i] - side.transmittance[i];
            assert!((side.absorptance[i] - a).abs() < 1e-15);
            assert!(side.reflectance_se[i] > 0.0 && side.reflectance_se[i] < 1e-3);
        }
    }
    // Face versus back (spec 5): abaxial reflectance above adaxial in the visible.
    assert!(s.sides[1].reflectance[0] > s.sides[0].reflectance[0]);
    for bad in [0, 3, 7, 1000] {
        assert!(check_grid(bad).is_err(), "{bad}");
        let sp = Spectrophotometer::new(Source::Disk, 8.0).unwrap();
        let mut req =
            Request::new(vec![Side::Adaxial], vec![550.0], 1, 0).with_estimator(Estimator::Exact);
        req.grid = Some(bad);
        let e = sp.measure(&leaf, &req, &Control::default()).unwrap_err();
        assert!(e.to_string().contains("grid"), "{e}");
    }
}

#[test]
fn a_prepared_geometry_solves_other_absorbers_and_thicknesses_as_a_fresh_solve() {
    let sp = Spectrophotometer::new(Source::Disk, 8.0).unwrap();
    let control = Control::default();
    for (name, wl) in [
        ("soybean-0219", vec![450.0, 680.0, 1450.0, 2100.0]),
        ("corn-0141", vec![550.0, 1200.0, 1940.0]),
        ("soybean-1997", vec![450.0, 550.0, 680.0]),
        ("soybean-0219-dorsiventral", vec![450.0, 680.0, 1450.0]),
    ] {
        let leaf = presets::preset(name).unwrap();
        let prepared =
            exact::Prepared::new(&leaf, sp.emitter(), &BOTH, &wl, None, &control).unwrap();
        let variants: Vec<Leaf> = match &leaf {
            Leaf::Abmb(p) | Leaf::Abmu(p) => [(0.5, 1.0), (1.7, 1.3), (0.2, 0.6)]
                .iter()
                .map(|&(pigments, thickness)| {
                    let mut q = p.clone();
                    q.chlorophyll_a_g_cm3 *= pigments;
                    q.chlorophyll_b_g_cm3 *= pigments;
                    q.carotenoids_g_cm3 *= pigments;
                    q.thickness_m *= thickness;
                    q.mesophyll_fraction *= 0.9;
                    match leaf {
                        Leaf::Abmb(_) => Leaf::Abmb(q),
                        _ => Leaf::Abmu(q),
                    }
                })
                .collect(),
            Leaf::Abm97(p) | Leaf::Abm97Reduced(p) => [(0.3, 0.5), (2.0, 1.4)]
                .iter()
                .map(|&(pigments, thickness)| {
                    let mut q = p.clone();
                    q.chlorophyll_ug_cm2 *= pigments;
                    q.mesophyll_thickness_cm *= thickness;
                    Leaf::Abm97(q)
                })
                .collect(),
            // The palisade's shares move absorption between its two layers.
            Leaf::Dorsiventral(p) => [(0.5, 1.0, 0.2), (1.7, 1.3, 1.0), (0.2, 0.6, 0.0)]
                .iter()
                .map(|&(pigments, thickness, share)| {
                    let mut q = p.clone();
                    q.chlorophyll_a_g_cm3 *= pigments;
                    q.thickness_m *= thickness;
                    q.palisade_pigment_fraction = share;
                    q.palisade_water_fraction = 1.0 - share;
                    Leaf::Dorsiventral(q)
                })
                .collect(),
        };
        for v in std::iter::once(&leaf).chain(&variants) {
            let fresh = measure(v, Source::Disk, 8.0, &wl, Estimator::Exact, 1, None);
            let reused = prepared.spectrum(v, &control).unwrap();
            assert_eq!(fresh, reused, "{name}: {}", v.to_json());
        }
        // Another lobe is another geometry.
        let other = match &leaf {
            Leaf::Abmb(p) => Leaf::Abmb(Abm2006 {
                spongy_cell_caps: 6.0,
                ..p.clone()
            }),
            Leaf::Abmu(p) => Leaf::Abmu(Abm2006 {
                epidermis_cell_caps: 4.0,
                ..p.clone()
            }),
            Leaf::Abm97(p) | Leaf::Abm97Reduced(p) => Leaf::Abm97(Abm97 {
                eta_m: 1.4,
                ..p.clone()
            }),
            Leaf::Dorsiventral(p) => Leaf::Dorsiventral(Dorsiventral {
                abaxial_epidermis_cell_caps: Some(7.0),
                ..p.clone()
            }),
        };
        let e = prepared.spectrum(&other, &control).unwrap_err();
        assert!(e.to_string().contains("prepared geometry"), "{e}");
    }
}

/// `leaf` with the lobe `key` (a model parameter) set to `e`.
fn with_lobe(leaf: &Leaf, key: &str, e: f64) -> Leaf {
    match leaf {
        Leaf::Abm97(p) => {
            assert_eq!(key, "ob");
            Leaf::Abm97(Abm97 { ob: e, ..p.clone() })
        }
        Leaf::Abmb(p) | Leaf::Abmu(p) => {
            let mut q = p.clone();
            match key {
                "cuticle_undulations" => q.cuticle_undulations = e,
                "epidermis_cell_caps" => q.epidermis_cell_caps = e,
                "palisade_cell_caps" => q.palisade_cell_caps = Some(e),
                "spongy_cell_caps" => q.spongy_cell_caps = e,
                _ => panic!("{key}"),
            }
            match leaf {
                Leaf::Abmb(_) => Leaf::Abmb(q),
                _ => Leaf::Abmu(q),
            }
        }
        Leaf::Abm97Reduced(_) | Leaf::Dorsiventral(_) => unreachable!(),
    }
}

#[test]
fn the_narrowest_lobes_agree_with_analog_monte_carlo_and_refinement() {
    // Every lobe of every model at the largest exponent the solver takes, the rest as
    // the preset: the analog walk at 3e5 rays within 4 combined standard errors, and
    // the reported error covering the change to a grid of 96.
    let cases = [
        ("soybean-1997", "ob", vec![550.0, 680.0]),
        ("soybean-0219", "cuticle_undulations", vec![550.0, 1450.0]),
        ("soybean-0219", "epidermis_cell_caps", vec![550.0, 1450.0]),
        ("soybean-0219", "palisade_cell_caps", vec![550.0, 1450.0]),
        ("soybean-0219", "spongy_cell_caps", vec![550.0, 1450.0]),
        ("corn-0141", "cuticle_undulations", vec![680.0, 1200.0]),
        ("corn-0141", "epidermis_cell_caps", vec![680.0, 1200.0]),
        ("corn-0141", "spongy_cell_caps", vec![680.0, 1200.0]),
    ];
    for (name, key, wl) in cases {
        let leaf = with_lobe(&presets::preset(name).unwrap(), key, exact::MAX_EXPONENT);
        let what = format!("{name} {key} = {}", exact::MAX_EXPONENT);
        let t0 = std::time::Instant::now();
        let ex = measure(&leaf, Source::Disk, 8.0, &wl, Estimator::Exact, 1, None);
        println!(
            "{what}: exact in {:.0} ms",
            t0.elapsed().as_secs_f64() * 1e3
        );
        let mc = measure(
            &leaf,
            Source::Disk,
            8.0,
            &wl,
            Estimator::Analog,
            300_000,
            None,
        );
        agree(&mc, &ex, &what);
        let fine = measure(&leaf, Source::Disk, 8.0, &wl, Estimator::Exact, 1, Some(96));
        let (worst, covered) = difference(&ex, &fine);
        println!("{what}: {worst:.1e} from grid 96");
        assert!(covered, "{what}: an error estimate below the actual error");
    }
}

/// Every value finite, in `[0, 1]`, with `R + T + A = 1`.
fn physical(s: &Spectrum, what: &str) {
    for side in &s.sides {
        for i in 0..side.wavelength_nm.len() {
            let (r, t, a) = (
                side.reflectance[i],
                side.transmittance[i],
                side.absorptance[i],
            );
            for (x, se) in [
                (r, side.reflectance_se[i]),
                (t, side.transmittance_se[i]),
                (a, side.absorptance_se[i]),
            ] {
                assert!(
                    (0.0..=1.0).contains(&x) && se.is_finite(),
                    "{what}: {r} {t} {a}"
                );
            }
            assert!((r + t + a - 1.0).abs() < 1e-15, "{what}: {r} + {t} + {a}");
        }
    }
}

#[test]
fn refractive_indices_at_the_ends_of_one_to_three_agree_with_white_monte_carlo() {
    let wl = [450.0, 550.0, 680.0];
    for (key, n) in [
        ("eta_c", 1.0),
        ("eta_c", 3.0),
        ("eta_m", 1.0),
        ("eta_m", 3.0),
        ("eta_a", 1.0),
        ("eta_a", 3.0),
    ] {
        let mut p = Abm97::soybean_1997();
        match key {
            "eta_c" => p.eta_c = n,
            "eta_m" => p.eta_m = n,
            _ => p.eta_a = Some(n),
        }
        let leaf = Leaf::Abm97(p);
        let what = format!("soybean-1997 {key} = {n}");
        for (source, deg) in [(Source::Disk, 8.0), (Source::Collimated, 60.0)] {
            let ex = measure(&leaf, source, deg, &wl, Estimator::Exact, 1, None);
            physical(&ex, &what);
            let mc = measure(&leaf, source, deg, &wl, Estimator::White, 400_000, None);
            agree(&mc, &ex, &format!("{what} {source:?} {deg} deg"));
        }
    }
}

/// A hand-built stack (the first layer absorbing) through the whole solver:
/// extrapolated, finished values, both sides.
fn solve_stack(stack: &Stack, grid: usize) -> phyllo_core::Result<Spectrum> {
    let sp = Spectrophotometer::new(Source::Disk, 8.0).unwrap();
    let control = Control::default();
    let p = exact::Prepared::of_stacks(
        vec![stack.clone()],
        &[550.0],
        sp.emitter(),
        &BOTH,
        grid,
        SPLIT_NODES,
        &control,
    )?;
    p.spectrum_of_stacks(std::slice::from_ref(stack), &control)
}

#[test]
fn the_largest_indices_and_exponents_give_physical_values_and_beyond_are_refused() {
    let layer = |a: f64| {
        Layer::Absorbing(Absorbing {
            thickness_cm: 0.01,
            absorption_per_cm: a,
            split: Split::None,
            sieve: false,
        })
    };
    let lobed = |n_above: f64, n_below: f64, e: f64| Interface {
        down_r: Some(e),
        down_t: Some(e),
        up_r: Some(e),
        up_t: Some(e),
        ..plain(n_above, n_below)
    };
    let big = exact::MAX_INDEX;
    for (what, interfaces) in [
        ("air / 1e6 / air", vec![plain(1.0, big), plain(big, 1.0)]),
        ("1e6 / 1 / 1e6", vec![plain(big, 1.0), plain(1.0, big)]),
        (
            "lobes of 1000 at 1e6",
            vec![lobed(1.0, big, 1000.0), lobed(big, 1.0, 1000.0)],
        ),
        (
            "lobes of 0 and 1000, indices 3",
            vec![lobed(1.0, 3.0, 0.0), lobed(3.0, 1.0, 1000.0)],
        ),
    ] {
        for a in [0.0, 30.0] {
            let stack = Stack::new(interfaces.clone(), vec![layer(a)]).unwrap();
            let s = solve_stack(&stack, 16).unwrap();
            physical(&s, &format!("{what}, a = {a}"));
        }
    }
    // Beyond: refused before any work, naming the stack's field.
    for (interfaces, field) in [
        (
            vec![plain(1.0, big * 1.01), plain(big * 1.01, 1.0)],
            "stack.interface[1].n_below",
        ),
        (
            vec![plain(1.0, 1.5), lobed(1.5, 1.0, 1000.5)],
            "stack.interface[2].down_r",
        ),
    ] {
        let stack = Stack::new(interfaces, vec![layer(1.0)]).unwrap();
        let e = exact::check_stack(&stack).unwrap_err().to_string();
        assert!(e.contains(field), "{e}");
        let e = solve_stack(&stack, 16).unwrap_err().to_string();
        assert!(e.contains(field), "{e}");
    }
}

#[test]
fn a_cancel_lands_within_a_tenth_of_a_second() {
    use std::sync::atomic::{AtomicBool, Ordering};
    // A spectrum of a few seconds: a fine grid, a narrow lobe whose table is new to
    // the process (its exponent used nowhere else), the split mesophyll.
    let leaf = with_lobe(
        &presets::preset("corn-0141").unwrap(),
        "spongy_cell_caps",
        987.25,
    );
    let wl: Vec<f64> = (0..=420).map(|i| 400.0 + 5.0 * i as f64).collect();
    let sp = Spectrophotometer::new(Source::Disk, 8.0).unwrap();
    let mut req = Request::new(BOTH.to_vec(), wl, 1, 0).with_estimator(Estimator::Exact);
    req.grid = Some(128);
    for delay_ms in [5, 60, 400] {
        let cancel = AtomicBool::new(false);
        let (result, late) = std::thread::scope(|s| {
            let run = s.spawn(|| {
                // Its own pool: other tests' work in the global one does not delay it.
                let control = Control {
                    cancel: Some(&cancel),
                    threads: Some(2),
                    ..Control::default()
                };
                let r = sp.measure(&leaf, &req, &control);
                (r, std::time::Instant::now())
            });
            std::thread::sleep(std::time::Duration::from_millis(delay_ms));
            let at = std::time::Instant::now();
            cancel.store(true, Ordering::Relaxed);
            let (r, done) = run.join().unwrap();
            (r, done.saturating_duration_since(at))
        });
        println!("cancel after {delay_ms} ms: returned {late:?} later");
        assert_eq!(result.unwrap_err(), phyllo_core::Error::Cancelled);
        assert!(late.as_secs_f64() < 0.1, "after {delay_ms} ms: {late:?}");
    }
}

/// Leaves of `leaf`'s model with pigments scaled by `0.05..4` and thicknesses by
/// `0.3..3`: optical depths from a hundredth to a hundred times the preset's.
fn absorber_variants(leaf: &Leaf, n: usize) -> Vec<Leaf> {
    (0..n)
        .map(|i| {
            let x = i as f64 / (n - 1) as f64;
            let (pigments, thickness) = (0.05 * 80f64.powf(x), 3.0 * 0.1f64.powf(x * x));
            match leaf {
                Leaf::Abmb(p) | Leaf::Abmu(p) => {
                    let mut q = p.clone();
                    q.chlorophyll_a_g_cm3 *= pigments;
                    q.chlorophyll_b_g_cm3 *= pigments;
                    q.carotenoids_g_cm3 *= 1.0 / pigments.sqrt();
                    q.thickness_m *= thickness;
                    match leaf {
                        Leaf::Abmb(_) => Leaf::Abmb(q),
                        _ => Leaf::Abmu(q),
                    }
                }
                Leaf::Abm97(p) | Leaf::Abm97Reduced(p) => {
                    let mut q = p.clone();
                    q.chlorophyll_ug_cm2 *= pigments;
                    q.mesophyll_thickness_cm *= thickness;
                    match leaf {
                        Leaf::Abm97(_) => Leaf::Abm97(q),
                        _ => Leaf::Abm97Reduced(q),
                    }
                }
                Leaf::Dorsiventral(p) => {
                    let mut q = p.clone();
                    q.chlorophyll_a_g_cm3 *= pigments;
                    q.chlorophyll_b_g_cm3 *= pigments;
                    q.thickness_m *= thickness;
                    Leaf::Dorsiventral(q)
                }
            }
        })
        .collect()
}

#[test]
fn the_depth_table_agrees_with_fresh_solves_far_below_their_reported_error() {
    let sp = Spectrophotometer::new(Source::Disk, 8.0).unwrap();
    let control = Control::default();
    let wl: Vec<f64> = vec![400.0, 430.0, 500.0, 550.0, 680.0, 700.0];
    let long: Vec<f64> = vec![400.0, 680.0, 1000.0, 1450.0, 1940.0, 2500.0];
    for (name, wl) in [
        ("soybean-1997", &wl),
        ("soybean-1997-reduced", &wl),
        ("soybean-0219", &long),
    ] {
        let leaf = presets::preset(name).unwrap();
        let mut prepared =
            exact::Prepared::new(&leaf, sp.emitter(), &BOTH, wl, None, &control).unwrap();
        assert!(prepared.tabulate(), "{name}");
        let (mut worst, mut worst_ratio) = (0.0f64, 0.0f64);
        // The nodes are solved as leaves need them: another table that meets the
        // leaves in the reverse order, from many threads at once, gives the same bits.
        let mut other =
            exact::Prepared::new(&leaf, sp.emitter(), &BOTH, wl, None, &control).unwrap();
        other.tabulate();
        let reversed: Vec<Spectrum> = {
            use rayon::prelude::*;
            let mut v = absorber_variants(&leaf, 9);
            v.reverse();
            v.par_iter()
                .map(|l| other.spectrum_tabulated(l, &control).unwrap())
                .collect()
        };
        for (v, r) in absorber_variants(&leaf, 9)
            .iter()
            .zip(reversed.iter().rev())
        {
            assert_eq!(&prepared.spectrum_tabulated(v, &control).unwrap(), r);
        }
        for v in absorber_variants(&leaf, 9) {
            let fresh = measure(&v, Source::Disk, 8.0, wl, Estimator::Exact, 1, None);
            let table = prepared.spectrum_tabulated(&v, &control).unwrap();
            assert_eq!(table, prepared.spectrum_tabulated(&v, &control).unwrap());
            for (a, b) in fresh.sides.iter().zip(&table.sides) {
                for (i, w) in wl.iter().enumerate() {
                    let d = (a.reflectance[i] - b.reflectance[i])
                        .abs()
                        .max((a.transmittance[i] - b.transmittance[i]).abs())
                        .max((a.absorptance[i] - b.absorptance[i]).abs());
                    worst = worst.max(d);
                    worst_ratio = worst_ratio.max(d / a.reflectance_se[i]);
                    let dse = (a.reflectance_se[i] - b.reflectance_se[i]).abs();
                    assert!(dse < 1e-6, "{name} {w}: se {dse:e}");
                }
            }
        }
        eprintln!(
            "{name}: largest difference {worst:.1e}, {worst_ratio:.1e} of the reported error"
        );
        assert!(worst < 3e-8, "{name}: {worst:e}");
        assert!(
            worst_ratio < 0.1,
            "{name}: {worst_ratio:e} of the reported error"
        );
    }
}

#[test]
fn without_a_table_or_outside_its_depths_the_tabulated_path_is_the_exact_solve() {
    let sp = Spectrophotometer::new(Source::Disk, 8.0).unwrap();
    let control = Control::default();
    // ABM-U has two absorbing layers: no table, every value the exact one.
    let corn = presets::preset("corn-0141").unwrap();
    let wl = [550.0, 1450.0];
    let mut p = exact::Prepared::new(&corn, sp.emitter(), &BOTH, &wl, None, &control).unwrap();
    assert!(!p.tabulate() && !p.is_tabulated());
    assert_eq!(
        p.spectrum_tabulated(&corn, &control).unwrap(),
        p.spectrum(&corn, &control).unwrap()
    );
    // An optical depth below the nodes (no pigment: no absorption) is solved.
    let soy = presets::preset("soybean-1997").unwrap();
    let dark = match &soy {
        Leaf::Abm97(q) => Leaf::Abm97(Abm97 {
            chlorophyll_ug_cm2: 0.0,
            ..q.clone()
        }),
        _ => unreachable!(),
    };
    let wl = [430.0];
    let mut p = exact::Prepared::new(&soy, sp.emitter(), &BOTH, &wl, None, &control).unwrap();
    assert!(p.tabulate());
    assert_eq!(
        p.spectrum_tabulated(&dark, &control).unwrap(),
        measure(&dark, Source::Disk, 8.0, &wl, Estimator::Exact, 1, None)
    );
}
