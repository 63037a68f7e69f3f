//! The dorsiventral model (phyllo's extension of ABM-B, `models::dorsiventral`): its
//! reduction to `abmb`, every estimator against the exact solver (the one-ray walk,
//! the lanes, the BSDF's sampler, the goniophotometer), the physics of its abaxial
//! face, and the refusal of bad input.
//!
//! Statistical tests are seeded and pass within 4 standard errors.

use crate::bsdf::furnace;
use crate::common::{within, z};
use phyllo_core::goniophotometer::{Goniophotometer, Patches};
use phyllo_core::measurement::Estimator;
use phyllo_core::models::abm2006::Abm2006;
use phyllo_core::models::dorsiventral::Dorsiventral;
use phyllo_core::{presets, Control, Leaf, Request, Side, Source, Spectrophotometer, Spectrum};

const BOTH: [Side; 2] = [Side::Adaxial, Side::Abaxial];

fn measure(leaf: &Leaf, w: &[f64], rays: u64, estimator: Estimator, one_ray: bool) -> Spectrum {
    let sp = Spectrophotometer::new(Source::Collimated, 8.0).unwrap();
    let req = Request::new(BOTH.to_vec(), w.to_vec(), rays, 17).with_estimator(estimator);
    let c = Control::default();
    if one_ray {
        sp.measure_analog_one_ray(leaf, &req, &c).unwrap()
    } else {
        sp.measure(leaf, &req, &c).unwrap()
    }
}

/// A leaf with every new parameter away from ABM-B's: shares and abaxial lobes.
fn two_faced() -> Leaf {
    let mut p = Dorsiventral::soybean_0219();
    p.palisade_pigment_fraction = 0.6;
    p.palisade_water_fraction = 0.45;
    p.abaxial_cuticle_undulations = Some(2.0);
    p.abaxial_epidermis_cell_caps = Some(12.0);
    Leaf::Dorsiventral(p)
}

#[test]
fn every_absorber_in_the_palisade_gives_the_numbers_of_abmb() {
    let base = Abm2006::soybean_0219();
    let abmb = Leaf::Abmb(base.clone());
    let dv = Leaf::Dorsiventral(Dorsiventral::from_abmb(&base, 1.0, 1.0));
    let w = [450.0, 550.0, 680.0, 1450.0];
    // The walks cross a layer of zero coefficient without a draw: the same bits.
    for one_ray in [false, true] {
        let a = measure(&abmb, &w, 4000, Estimator::Analog, one_ray);
        let b = measure(&dv, &w, 4000, Estimator::Analog, one_ray);
        for (x, y) in a.sides.iter().zip(&b.sides) {
            assert_eq!(x.reflectance, y.reflectance, "one_ray {one_ray}");
            assert_eq!(x.transmittance, y.transmittance, "one_ray {one_ray}");
        }
    }
    // The exact solver eliminates the empty layer instead of collapsing it: rounding.
    let a = measure(&abmb, &w, 1, Estimator::Exact, false);
    let b = measure(&dv, &w, 1, Estimator::Exact, false);
    for (x, y) in a.sides.iter().zip(&b.sides) {
        for j in 0..w.len() {
            assert!((x.reflectance[j] - y.reflectance[j]).abs() < 1e-12);
            assert!((x.transmittance[j] - y.transmittance[j]).abs() < 1e-12);
        }
    }
}

fn agree(a: &Spectrum, b: &Spectrum, what: &str) {
    for (x, y) in a.sides.iter().zip(&b.sides) {
        for j in 0..x.wavelength_nm.len() {
            let zr = z(
                x.reflectance[j],
                x.reflectance_se[j],
                y.reflectance[j],
                y.reflectance_se[j],
            );
            let zt = z(
                x.transmittance[j],
                x.transmittance_se[j],
                y.transmittance[j],
                y.transmittance_se[j],
            );
            assert!(
                zr.abs() < 4.0 && zt.abs() < 4.0,
                "{what} {:?} {} nm: R {} vs {} (z {zr:.2}), T {} vs {} (z {zt:.2})",
                x.side,
                x.wavelength_nm[j],
                x.reflectance[j],
                y.reflectance[j],
                x.transmittance[j],
                y.transmittance[j]
            );
        }
    }
}

#[test]
fn the_analog_walks_agree_with_the_exact_solver_on_both_faces() {
    let leaf = two_faced();
    let w = [450.0, 550.0, 670.0, 860.0, 1450.0, 1940.0];
    let exact = measure(&leaf, &w, 1, Estimator::Exact, false);
    let one_ray = measure(&leaf, &w, 40_000, Estimator::Analog, true);
    agree(&one_ray, &exact, "one-ray walk");
    let lanes = measure(&leaf, &w, 100_000, Estimator::Analog, false);
    agree(&lanes, &exact, "lanes");
}

#[test]
fn pigments_in_the_spongy_tissue_darken_the_abaxial_face_in_the_visible() {
    // Spec 2.3: ABM-B's abaxial face reflects about 0.22 at 450 and 670 nm; with 30% of
    // the absorbers below interface 4 it falls to about 0.06-0.07, the adaxial face
    // barely moving.
    let abmb = presets::preset("soybean-0219").unwrap();
    let dv = presets::preset("soybean-0219-dorsiventral").unwrap();
    let w = [450.0, 670.0];
    let a = measure(&abmb, &w, 1, Estimator::Exact, false);
    let b = measure(&dv, &w, 1, Estimator::Exact, false);
    for j in 0..2 {
        assert!(a.sides[1].reflectance[j] > 0.18, "{:?}", a.sides[1]);
        assert!(b.sides[1].reflectance[j] < 0.1, "{:?}", b.sides[1]);
        assert!((a.sides[0].reflectance[j] - b.sides[0].reflectance[j]).abs() < 0.02);
    }
}

#[test]
fn a_fraction_outside_0_1_is_refused_in_one_line_naming_it() {
    let base = format!(
        "model = \"dorsiventral\"\n{}",
        toml::to_string(&Dorsiventral::soybean_0219()).unwrap()
    );
    assert!(Leaf::from_toml(&base, "dv.toml").is_ok(), "{base}");
    for (key, bad) in [
        ("palisade_pigment_fraction", "1.5"),
        ("palisade_water_fraction", "-0.1"),
    ] {
        let text = base
            .lines()
            .map(|l| {
                if l.starts_with(key) {
                    format!("{key} = {bad}")
                } else {
                    l.to_string()
                }
            })
            .collect::<Vec<_>>()
            .join("\n");
        let e = Leaf::from_toml(&text, "dv.toml").unwrap_err().to_string();
        assert!(
            !e.contains('\n') && e.contains(key) && e.contains(bad) && e.contains(">= 0 and <= 1"),
            "{e}"
        );
    }
}

#[test]
fn bsdf_sample_weights_average_to_the_exact_r_and_t_of_both_faces() {
    // The hero-wavelength sampler: the model reports ABM-B's 5-nm grid.
    furnace(&two_faced(), 20.0, &[450.0, 550.0, 670.0, 1450.0], 200_000);
}

#[test]
fn goniophotometer_patches_add_up_to_the_exact_r_and_t_of_both_faces() {
    let leaf = two_faced();
    let (incidence, w) = (30.0, [550.0, 670.0]);
    let g =
        Goniophotometer::new(Source::Collimated, vec![incidence], 0.0, Patches::default()).unwrap();
    let req = Request::new(BOTH.to_vec(), w.to_vec(), 200_000, 5);
    let bdfs = g.measure(&leaf, &req, &Control::default()).unwrap();
    let sp = Spectrophotometer::new(Source::Collimated, incidence).unwrap();
    let ex = sp
        .measure(
            &leaf,
            &req.clone().with_estimator(Estimator::Exact),
            &Control::default(),
        )
        .unwrap();
    assert_eq!(bdfs.len(), 4);
    for b in &bdfs {
        let s = ex.sides.iter().find(|s| s.side == b.side).unwrap();
        let j = w.iter().position(|&x| x == b.wavelength_nm).unwrap();
        let what = format!("{:?} {} nm", b.side, b.wavelength_nm);
        within(
            b.integrate(&b.brdf),
            s.reflectance[j],
            b.reflectance.se.hypot(s.reflectance_se[j]),
            &format!("R, {what}"),
        );
        within(
            b.integrate(&b.btdf),
            s.transmittance[j],
            b.transmittance.se.hypot(s.transmittance_se[j]),
            &format!("T, {what}"),
        );
    }
}
