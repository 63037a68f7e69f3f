//! ABM-B and ABM-U (spec 2.2): the stack tables, the absorption sum and the data they
//! read, the physics the two presets must show, and the refusal of bad input.
//!
//! Statistical tests are seeded and pass within 4 standard errors.

use crate::common::{file_value, z};
use phyllo_core::data;
use phyllo_core::estimator::analog_block;
use phyllo_core::estimator::white_geometry;
use phyllo_core::models::abm2006::{Abm2006, Kind};
use phyllo_core::rng::stream;
use phyllo_core::stack::{Absorbing, Interface, Layer, Split};
use phyllo_core::{presets, Control, Leaf, Request, Side, Source, Spectrophotometer, Spectrum};

/// The absorption sum of spec 2.2 from the data files, 1/cm.
fn expected_absorption(p: &Abm2006, w: f64) -> f64 {
    let chl = file_value("chloAB-DFA-400-2500.txt", w);
    let car = file_value("caro-PAS-400-2500.txt", w);
    let prot = file_value("protein400-2500.txt", w);
    let cell = file_value("cellulose400-2500.txt", w);
    let water = file_value("sacwH400-2500.txt", w);
    chl * (p.chlorophyll_a_g_cm3 + p.chlorophyll_b_g_cm3)
        + car * p.carotenoids_g_cm3
        + prot * p.protein_g_cm3
        + cell * p.cellulose_g_cm3
        + cell * p.lignin_g_cm3
        + water
}

fn iface(
    n_above: f64,
    n_below: f64,
    down_r: Option<f64>,
    down_t: Option<f64>,
    up_r: Option<f64>,
    up_t: Option<f64>,
) -> Interface {
    Interface {
        n_above,
        n_below,
        down_r,
        down_t,
        up_r,
        up_t,
    }
}

fn corn() -> Abm2006 {
    match presets::preset("corn-0141").unwrap() {
        Leaf::Abmu(p) => p,
        other => panic!("corn-0141 is {}", other.model()),
    }
}

fn soybean() -> Abm2006 {
    match presets::preset("soybean-0219").unwrap() {
        Leaf::Abmb(p) => p,
        other => panic!("soybean-0219 is {}", other.model()),
    }
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-12 * b.abs().max(1e-300)
}

fn assert_mesophyll(layer: &Layer, t_cm: f64, a: f64, split: Split) {
    match layer {
        Layer::Absorbing(Absorbing {
            thickness_cm,
            absorption_per_cm,
            split: s,
            sieve,
        }) => {
            assert!(close(*thickness_cm, t_cm), "{thickness_cm} vs {t_cm}");
            assert!(close(*absorption_per_cm, a), "{absorption_per_cm} vs {a}");
            assert_eq!(*s, split);
            assert!(*sieve);
        }
        Layer::Clear => panic!("expected the absorbing mesophyll"),
    }
}

#[test]
fn chlorophyll_data_has_the_check_values() {
    let c = data::chlorophyll_ab();
    assert_eq!(c.piecewise(400.0).unwrap(), 7.34e4);
    assert_eq!(c.piecewise(550.0).unwrap(), 1.18e4);
    assert_eq!(file_value("chloAB-DFA-400-2500.txt", 400.0), 7.34e4);
    assert_eq!(file_value("chloAB-DFA-400-2500.txt", 550.0), 1.18e4);
    // The embedded curves are the files, value for value.
    for (curve, file) in [
        (data::carotenoids(), "caro-PAS-400-2500.txt"),
        (data::protein(), "protein400-2500.txt"),
        (data::cellulose(), "cellulose400-2500.txt"),
        (data::water(), "sacwH400-2500.txt"),
        (data::eta_cuticle(), "rcH400-2500.txt"),
        (data::eta_mesophyll(), "rmH400-2500.txt"),
        (data::eta_antidermal(), "raH400-2500.txt"),
    ] {
        for w in [400.0, 555.0, 1450.0, 2500.0] {
            assert_eq!(
                curve.piecewise(w).unwrap(),
                file_value(file, w),
                "{file} {w}"
            );
        }
    }
}

#[test]
fn abmb_stack_is_the_spec_table_at_550_nm() {
    let p = soybean();
    let w = 550.0;
    let (c, m, an) = (
        file_value("rcH400-2500.txt", w),
        file_value("rmH400-2500.txt", w),
        file_value("raH400-2500.txt", w),
    );
    let (cu, ep, pa, sp) = (Some(5.0), Some(5.0), Some(1.0), Some(5.0));
    // Spec 2.2, ABM-B: k, n_above / n_below, down_R, down_T, up_R, up_T.
    let spec = vec![
        iface(1.0, c, cu, ep, ep, None),
        iface(c, m, ep, pa, pa, ep),
        iface(m, 1.0, pa, sp, sp, pa),
        iface(1.0, an, None, None, None, None),
        iface(an, c, None, ep, ep, None),
        iface(c, 1.0, ep, None, cu, ep),
    ];
    let (interfaces, layers) = p.table(w, Kind::Bifacial).unwrap();
    assert_eq!(interfaces, spec);
    // The layer below interface 2 is the only absorbing one: t_m = 0.5 * 1.66e-4 m.
    assert_eq!(layers.len(), 5);
    assert_mesophyll(
        &layers[1],
        0.5 * 1.66e-2,
        expected_absorption(&p, w),
        Split::None,
    );
    for k in [0, 2, 3, 4] {
        assert_eq!(layers[k], Layer::Clear, "layer below interface {}", k + 1);
    }
    // The stack walked is the table, every cell as written.
    let stack = p.stack(w, Kind::Bifacial).unwrap();
    assert_eq!(stack.interfaces(), &spec[..]);
    assert_eq!(stack.layers(), &layers[..]);
}

#[test]
fn abmu_stack_is_the_spec_table_at_1450_nm() {
    let p = corn();
    let w = 1450.0;
    let (c, m) = (
        file_value("rcH400-2500.txt", w),
        file_value("rmH400-2500.txt", w),
    );
    let (cu, ep, sp) = (Some(10.0), Some(5.0), Some(5.0));
    // Spec 2.2, ABM-U.
    let spec = vec![
        iface(1.0, c, cu, ep, ep, None),
        iface(c, m, ep, sp, sp, ep),
        iface(m, 1.0, sp, sp, sp, sp),
        iface(1.0, m, sp, sp, sp, sp),
        iface(m, c, sp, ep, ep, sp),
        iface(c, 1.0, sp, None, cu, sp),
    ];
    let (interfaces, layers) = p.table(w, Kind::Unifacial).unwrap();
    assert_eq!(interfaces, spec);
    let t_m = 0.8 * 2.04e-2;
    let a = expected_absorption(&p, w);
    assert_mesophyll(&layers[1], t_m, a, Split::Upper);
    assert_mesophyll(&layers[3], t_m, a, Split::Lower);
    for k in [0, 2, 4] {
        assert_eq!(layers[k], Layer::Clear, "layer below interface {}", k + 1);
    }
    let stack = p.stack(w, Kind::Unifacial).unwrap();
    assert_eq!(stack.interfaces(), &spec[..]);
}

#[test]
fn lookups_are_piecewise_constant_over_each_5_nm() {
    let leaf = presets::preset("soybean-0219").unwrap();
    let at_550 = leaf.stack(550.0).unwrap();
    let at_554 = leaf.stack(554.9).unwrap();
    assert_eq!(at_550.interfaces(), at_554.interfaces());
    assert_eq!(at_550.layers(), at_554.layers());
    assert_ne!(
        at_550.layers(),
        leaf.stack(555.0).unwrap().layers(),
        "a new value every 5 nm"
    );
    // The last point, 2500 nm, is the files' line 421.
    let p = soybean();
    assert!(close(
        p.absorption_per_cm(2500.0).unwrap(),
        expected_absorption(&p, 2500.0)
    ));
}

#[test]
fn default_grid_is_400_to_2500_every_5_nm() {
    for name in ["corn-0141", "soybean-0219"] {
        let leaf = presets::preset(name).unwrap();
        let w = leaf.default_wavelengths_nm();
        assert_eq!(w.len(), 421);
        assert_eq!((w[0], w[1], w[420]), (400.0, 405.0, 2500.0));
        assert_eq!(leaf.wavelength_range_nm(), (400.0, 2500.0));
        assert!(!leaf.indices_constant());
    }
}

#[test]
fn sample_files_read_as_the_presets() {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/data/npsg/samples");
    let text = std::fs::read_to_string(format!("{dir}/lopex_0141_0142.json")).unwrap();
    let leaf = Leaf::from_sample_json(&text, "abmu", "0141").unwrap();
    assert_eq!(leaf, presets::preset("corn-0141").unwrap());
    let text = std::fs::read_to_string(format!("{dir}/lopex_0219_0220.json")).unwrap();
    let leaf = Leaf::from_sample_json(&text, "abmb", "0219").unwrap();
    assert_eq!(leaf, presets::preset("soybean-0219").unwrap());
}

/// Spectrophotometer runs: `(R, se R, T, se T)` per side per wavelength.
fn measure(leaf: &Leaf, sides: Vec<Side>, w: Vec<f64>, rays: u64, seed: u64) -> Spectrum {
    let sp = Spectrophotometer::new(Source::Collimated, 8.0).unwrap();
    sp.measure(
        leaf,
        &Request::new(sides, w, rays, seed),
        &Control::default(),
    )
    .unwrap()
}

#[test]
fn lossless_stacks_conserve_energy() {
    // With no absorption every walk ends by leaving the leaf: R + T = 1 per ray.
    let sp = Spectrophotometer::new(Source::Disk, 8.0).unwrap();
    for name in ["corn-0141", "soybean-0219"] {
        let leaf = presets::preset(name).unwrap();
        for w in [450.0, 680.0, 1450.0, 2200.0] {
            let stack = leaf.stack(w).unwrap().with_absorption(|_, _| 0.0).unwrap();
            for side in [Side::Adaxial, Side::Abaxial] {
                let mut rng = stream(11, &[w.to_bits(), side as u64]);
                let t = analog_block(&stack, side, 4000, &mut rng, sp.rays_into(side));
                assert_eq!(t.absorbed, 0, "{name} {w} {side:?}");
                assert_eq!(t.top + t.bottom, 4000);
            }
        }
    }
}

#[test]
fn corn_is_mirror_symmetric_so_both_sides_agree() {
    // ABM-U's table is its own mirror image (interface k <-> 7-k, above <-> below,
    // down <-> up, the split p <-> 1-p, which has the same law) except at interface 6,
    // where d_sp stands for the mirror's d_ep. corn-0141 has d_sp = d_ep = 5, so the
    // leaf is exactly symmetric and the two sides have the same R and T in
    // expectation.
    let leaf = presets::preset("corn-0141").unwrap();
    let s = leaf.stack(800.0).unwrap();
    let k = s.len();
    for (i, x) in s.interfaces().iter().enumerate() {
        let m = &s.interfaces()[k - 1 - i];
        assert_eq!(
            (x.n_above, x.n_below, x.down_r, x.down_t, x.up_r, x.up_t),
            (m.n_below, m.n_above, m.up_r, m.up_t, m.down_r, m.down_t),
            "interface {}",
            i + 1
        );
    }
    let wl = vec![550.0, 1200.0, 1650.0];
    let r = measure(&leaf, vec![Side::Adaxial, Side::Abaxial], wl, 60_000, 21);
    let (ad, ab) = (&r.sides[0], &r.sides[1]);
    for j in 0..3 {
        let zr = z(
            ad.reflectance[j],
            ad.reflectance_se[j],
            ab.reflectance[j],
            ab.reflectance_se[j],
        );
        let zt = z(
            ad.transmittance[j],
            ad.transmittance_se[j],
            ab.transmittance[j],
            ab.transmittance_se[j],
        );
        assert!(
            zr.abs() < 4.0 && zt.abs() < 4.0,
            "{j}: z_R {zr:.2}, z_T {zt:.2}"
        );
    }
}

#[test]
fn soybean_back_reflects_more_than_its_face_in_the_visible() {
    // ABM-B is not symmetric: light entering the back meets the air / antidermal-wall
    // and air-space interfaces (Fresnel reflection, and total internal reflection of
    // the rays the epidermis lobes tilt) before it reaches the pigments, whereas light
    // entering the face meets only the weak epidermis / mesophyll contrast first. Where
    // the mesophyll absorbs strongly that light is what comes back: R_abaxial >
    // R_adaxial (the paper's Fig. 6 shows the same for abm97).
    let leaf = presets::preset("soybean-0219").unwrap();
    let r = measure(
        &leaf,
        vec![Side::Adaxial, Side::Abaxial],
        vec![450.0, 670.0],
        40_000,
        5,
    );
    let (ad, ab) = (&r.sides[0], &r.sides[1]);
    for j in 0..2 {
        let zr = z(
            ab.reflectance[j],
            ab.reflectance_se[j],
            ad.reflectance[j],
            ad.reflectance_se[j],
        );
        assert!(
            zr > 4.0,
            "{}: R_ab {} vs R_ad {}",
            ab.wavelength_nm[j],
            ab.reflectance[j],
            ad.reflectance[j]
        );
    }
}

#[test]
fn sieve_effect_absorbs_less_where_absorption_is_weak() {
    // Where a t << 1 the absorptance is about a * E[sum of slant factors] over the
    // mesophyll crossings: t / cos(mu) with the sieve effect, t / mu without. cos(mu) >
    // mu for every mu < 0.739, and the crossings are diffuse (the lobes spread the rays
    // widely), so E[1 / cos(mu)] < E[1 / mu]: for cosine-weighted crossings, p(mu) =
    // 2 mu, they are 1.35 and 2. Sieve on absorbs less.
    let f = |mu: f64| 2.0 * mu / mu.cos();
    let n = 10_000;
    let e_sieve: f64 = (0..n).map(|i| f((i as f64 + 0.5) / n as f64)).sum::<f64>() / n as f64;
    assert!((e_sieve - 1.351).abs() < 0.001, "{e_sieve}");
    for (leaf, model) in [(corn(), "abmu"), (soybean(), "abmb")] {
        let mut plain = leaf.clone();
        plain.sieve = false;
        let (on, off) = match model {
            "abmu" => (Leaf::Abmu(leaf), Leaf::Abmu(plain)),
            _ => (Leaf::Abmb(leaf), Leaf::Abmb(plain)),
        };
        let wl = vec![900.0, 1100.0];
        let a = measure(&on, vec![Side::Adaxial], wl.clone(), 40_000, 8);
        let b = measure(&off, vec![Side::Adaxial], wl, 40_000, 9);
        for j in 0..2 {
            let (x, y) = (&a.sides[0], &b.sides[0]);
            let za = z(
                y.absorptance[j],
                y.absorptance_se[j],
                x.absorptance[j],
                x.absorptance_se[j],
            );
            assert!(
                za > 4.0,
                "{model} {}: A sieve {} vs plain {}",
                x.wavelength_nm[j],
                x.absorptance[j],
                y.absorptance[j]
            );
        }
    }
}

#[test]
fn path_reuse_is_refused_because_indices_vary() {
    let leaf = presets::preset("soybean-0219").unwrap();
    let e = white_geometry(&leaf, &leaf.default_wavelengths_nm()).unwrap_err();
    let s = e.to_string();
    assert!(s.contains("estimator") && s.contains("abmb"), "{s}");
    // Over one 5-nm step the indices are one value: path reuse applies there.
    assert!(white_geometry(&leaf, &[550.0, 552.5]).is_ok());
}

const SOY_TOML: &str = r#"
model = "abmb"
thickness_m = 1.66e-4
mesophyll_fraction = 0.5
chlorophyll_a_g_cm3 = 0.0039775
chlorophyll_b_g_cm3 = 0.0011613
carotenoids_g_cm3 = 0.0011323
protein_g_cm3 = 0.0787059
cellulose_g_cm3 = 0.0377565
lignin_g_cm3 = 0.0107441
cuticle_undulations = 5.0
epidermis_cell_caps = 5.0
palisade_cell_caps = 1.0
spongy_cell_caps = 5.0
"#;

#[test]
fn leaf_file_parses_to_the_preset_and_sieve_defaults_on() {
    let leaf = Leaf::from_toml(SOY_TOML, "soy.toml").unwrap();
    assert_eq!(leaf, presets::preset("soybean-0219").unwrap());
    let off = Leaf::from_toml(&format!("{SOY_TOML}sieve = false\n"), "x").unwrap();
    match off {
        Leaf::Abmb(p) => assert!(!p.sieve),
        _ => panic!(),
    }
    // The same text without the palisade is a unifacial leaf.
    let u = SOY_TOML
        .replace("\"abmb\"", "\"abmu\"")
        .replace("palisade_cell_caps = 1.0\n", "");
    assert_eq!(Leaf::from_toml(&u, "x").unwrap().model(), "abmu");
}

#[test]
fn bad_parameters_are_refused_with_one_line_naming_the_field() {
    let cases: Vec<(String, &str)> = vec![
        (
            SOY_TOML.replace("mesophyll_fraction = 0.5", "mesophyll_fraction = 0.0"),
            "mesophyll_fraction",
        ),
        (
            SOY_TOML.replace("mesophyll_fraction = 0.5", "mesophyll_fraction = 1.5"),
            "mesophyll_fraction",
        ),
        (
            SOY_TOML.replace("thickness_m = 1.66e-4", "thickness_m = 0.0"),
            "thickness_m",
        ),
        (
            SOY_TOML.replace("thickness_m = 1.66e-4", "thickness_m = nan"),
            "thickness_m",
        ),
        (
            SOY_TOML.replace("protein_g_cm3 = 0.0787059", "protein_g_cm3 = -0.1"),
            "protein_g_cm3",
        ),
        (
            SOY_TOML.replace("lignin_g_cm3 = 0.0107441", "lignin_g_cm3 = inf"),
            "lignin_g_cm3",
        ),
        (
            SOY_TOML.replace(
                "chlorophyll_a_g_cm3 = 0.0039775",
                "chlorophyll_a_g_cm3 = nan",
            ),
            "chlorophyll_a_g_cm3",
        ),
        (
            SOY_TOML.replace("spongy_cell_caps = 5.0", "spongy_cell_caps = -1.0"),
            "spongy_cell_caps",
        ),
        (
            SOY_TOML.replace("cuticle_undulations = 5.0", "cuticle_undulations = -2"),
            "cuticle_undulations",
        ),
        (
            SOY_TOML.replace("palisade_cell_caps = 1.0", "palisade_cell_caps = -1.0"),
            "palisade_cell_caps",
        ),
        (
            SOY_TOML.replace("palisade_cell_caps = 1.0\n", ""),
            "palisade_cell_caps",
        ),
        (
            SOY_TOML.replace("\"abmb\"", "\"abmu\""),
            "palisade_cell_caps",
        ),
        (
            SOY_TOML.replace("protein_g_cm3 = 0.0787059\n", ""),
            "protein_g_cm3",
        ),
        (format!("{SOY_TOML}water_g_cm3 = 0.5\n"), "water_g_cm3"),
        (format!("{SOY_TOML}sieve = 1\n"), "sieve"),
    ];
    for (text, field) in cases {
        let e = Leaf::from_toml(&text, "x.toml").unwrap_err().to_string();
        assert!(e.contains(field) && !e.contains('\n'), "{field}: {e}");
    }
    let e = Leaf::from_toml(&SOY_TOML.replace("\"abmb\"", "\"abmu\""), "x").unwrap_err();
    assert!(e.to_string().contains("no palisade"), "{e}");
    let leaf = presets::preset("soybean-0219").unwrap();
    for w in [399.0, 2500.5, 3000.0, f64::NAN] {
        let e = leaf.stack(w).unwrap_err().to_string();
        assert!(
            e.contains("wavelength_nm") && e.contains("400 to 2500"),
            "{e}"
        );
    }
}

#[test]
fn bad_sample_files_are_refused() {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/data/npsg/samples");
    let good = std::fs::read_to_string(format!("{dir}/lopex_0219_0220.json")).unwrap();
    let cases: Vec<(String, &str, &str)> = vec![
        (
            good.replace("\"mesophyllFraction\": 0.5", "\"mesophyllFraction\": 1.2"),
            "abmb",
            "mesophyllFraction",
        ),
        (
            good.replace(
                "\"proteinConcentration\": 0.0787059",
                "\"proteinConcentration\": -1",
            ),
            "abmb",
            "proteinConcentration",
        ),
        (
            good.replace("\"linginConcentration\"", "\"ligninConcentration\""),
            "abmb",
            "ligninConcentration",
        ),
        (
            good.replace("    \"palisadeCellCapsAspectRatio\": 1.0,\n", ""),
            "abmb",
            "palisadeCellCapsAspectRatio",
        ),
        (
            good.replace(
                "\"mesophyllFraction\": 0.5",
                "\"mesophyllFraction\": 0.5, \"bifacial\": false",
            ),
            "abmb",
            "bifacial",
        ),
        (
            good.replace(
                "\"wholeLeafThickness\": 1.66e-4",
                "\"wholeLeafThickness\": \"thin\"",
            ),
            "abmb",
            "wholeLeafThickness",
        ),
        (good.clone(), "abm97", "model"),
        ("{ \"wholeLeafThickness\": ".to_string(), "abmb", "line 1"),
    ];
    for (text, model, field) in cases {
        let e = Leaf::from_sample_json(&text, model, "s.json")
            .unwrap_err()
            .to_string();
        assert!(e.contains(field) && !e.contains('\n'), "{field}: {e}");
    }
    // ABM-U ignores the palisade ratio, whatever it is, and an old file's bifacial key.
    let u = good.replace(
        "\"palisadeCellCapsAspectRatio\": 1.0",
        "\"palisadeCellCapsAspectRatio\": -7",
    );
    let u = u.replace(
        "\"mesophyllFraction\": 0.5",
        "\"mesophyllFraction\": 0.5, \"bifacial\": false",
    );
    assert_eq!(
        Leaf::from_sample_json(&u, "abmu", "s.json")
            .unwrap()
            .model(),
        "abmu"
    );
}
