//! ABM-B and ABM-U against the reference program's own results (its final revision,
//! `data/npsg/reference-outputs/`): the two sample files, both sides, a collimated beam
//! at 8 degrees, 10^6 rays per value, 400-2500 nm every 50 nm.
//!
//! Every estimator that applies to these models is compared: the analog walk in lanes
//! and the one-ray walk (each value within 4 combined standard errors, and the whole
//! set by its chi-square), the exact solver (within 4 of the reference's standard
//! errors plus its own error estimate) and the BSDF sampler's albedo `R + T`. Seeded,
//! so the outcome is reproducible.

use phyllo_core::rng::stream;
use phyllo_core::vec3::Vec3;
use phyllo_core::{
    presets, Control, Estimator, LeafBsdf, Request, Side, Source, Spectrophotometer, Spectrum,
};

/// One row of a reference output file.
struct Row {
    side: Side,
    wavelength_nm: f64,
    r: f64,
    r_se: f64,
    t: f64,
    t_se: f64,
    rays: u64,
}

/// The rows of `data/npsg/reference-outputs/<name>`.
fn reference(name: &str) -> Vec<Row> {
    let path = format!(
        "{}/data/npsg/reference-outputs/{name}",
        env!("CARGO_MANIFEST_DIR")
    );
    let text = std::fs::read_to_string(&path).unwrap();
    let mut lines = text.lines().filter(|l| !l.starts_with('#'));
    assert_eq!(
        lines.next().unwrap(),
        "side,wavelength_nm,reflectance,reflectance_se,transmittance,transmittance_se,rays"
    );
    let rows: Vec<Row> = lines
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            let num = |i: usize| f[i].parse::<f64>().unwrap();
            Row {
                side: match f[0] {
                    "adaxial" => Side::Adaxial,
                    "abaxial" => Side::Abaxial,
                    s => panic!("side {s}"),
                },
                wavelength_nm: num(1),
                r: num(2),
                r_se: num(3),
                t: num(4),
                t_se: num(5),
                rays: f[6].parse().unwrap(),
            }
        })
        .collect();
    assert_eq!(rows.len(), 2 * 43, "{name}");
    rows
}

/// The models and their reference files.
const CASES: [(&str, &str); 2] = [
    ("soybean-0219", "abmb_0219_abmb.csv"),
    ("corn-0141", "abmu_0141_abmu.csv"),
];

/// The reference's wavelengths, 400-2500 nm every 50 nm.
fn wavelengths() -> Vec<f64> {
    (0..43).map(|i| 400.0 + 50.0 * i as f64).collect()
}

/// phyllo's spectrum of the `preset`, both sides, at the reference's wavelengths,
/// collimated at 8 degrees.
fn measure(preset: &str, estimator: Estimator, rays: u64, one_ray: bool) -> Spectrum {
    let leaf = presets::preset(preset).unwrap();
    let sp = Spectrophotometer::new(Source::Collimated, 8.0).unwrap();
    let req = Request::new(
        vec![Side::Adaxial, Side::Abaxial],
        wavelengths(),
        rays,
        2026,
    )
    .with_estimator(estimator);
    if one_ray {
        sp.measure_analog_one_ray(&leaf, &req, &Control::default())
    } else {
        sp.measure(&leaf, &req, &Control::default())
    }
    .unwrap()
}

/// `(ours, our se, reference, reference se, what)` for every R and T of `spec`.
fn pairs(spec: &Spectrum, rows: &[Row]) -> Vec<(f64, f64, f64, f64, String)> {
    let mut out = Vec::new();
    for row in rows {
        let s = spec.sides.iter().find(|s| s.side == row.side).unwrap();
        let i = s
            .wavelength_nm
            .iter()
            .position(|&w| w == row.wavelength_nm)
            .unwrap();
        let at = format!("{} {} nm", row.side.name(), row.wavelength_nm);
        out.push((
            s.reflectance[i],
            s.reflectance_se[i],
            row.r,
            row.r_se,
            format!("{at} R"),
        ));
        out.push((
            s.transmittance[i],
            s.transmittance_se[i],
            row.t,
            row.t_se,
            format!("{at} T"),
        ));
    }
    out
}

/// Every value within 4 combined standard errors of the reference, and the set as a
/// whole: `sum z^2` within 4 standard deviations of its chi-square law (mean n,
/// variance 2n) and the mean `z` within 4 standard errors of 0, which a systematic
/// difference smaller than one value's noise still fails.
fn agree_statistically(spec: &Spectrum, rows: &[Row], what: &str) {
    let p = pairs(spec, rows);
    let n = p.len() as f64;
    let (mut chi2, mut sum_z, mut worst) = (0.0, 0.0, 0.0f64);
    for (x, sx, y, sy, at) in &p {
        let z = (x - y) / (sx * sx + sy * sy).sqrt();
        assert!(
            z.abs() < 4.0,
            "{what}, {at}: phyllo {x:.5} +- {sx:.5}, reference {y:.5} +- {sy:.5} (z = {z:.2})"
        );
        chi2 += z * z;
        sum_z += z;
        worst = worst.max(z.abs());
    }
    let mean_z = sum_z / n;
    println!("{what}: chi2 {chi2:.1} over {n} values, mean z {mean_z:.3}, largest |z| {worst:.2}");
    assert!(
        chi2 < n + 4.0 * (2.0 * n).sqrt(),
        "{what}: chi2 {chi2:.1} over {n} values"
    );
    assert!(mean_z.abs() < 4.0 / n.sqrt(), "{what}: mean z {mean_z:.3}");
}

#[test]
fn lanes_reproduce_the_reference_program() {
    for (preset, file) in CASES {
        let spec = measure(preset, Estimator::Analog, 400_000, false);
        agree_statistically(&spec, &reference(file), &format!("{preset}, lanes"));
    }
}

#[test]
fn one_ray_walk_reproduces_the_reference_program() {
    for (preset, file) in CASES {
        let spec = measure(preset, Estimator::Analog, 100_000, true);
        agree_statistically(&spec, &reference(file), &format!("{preset}, one-ray walk"));
    }
}

#[test]
fn exact_solver_reproduces_the_reference_program() {
    for (preset, file) in CASES {
        let spec = measure(preset, Estimator::Exact, 1, false);
        let mut worst = 0.0f64;
        for (x, ex, y, sy, at) in pairs(&spec, &reference(file)) {
            let d = (x - y).abs();
            assert!(
                d <= 4.0 * sy + ex,
                "{preset}, exact, {at}: phyllo {x:.5} (error {ex:.1e}), reference {y:.5} +- {sy:.5}"
            );
            worst = worst.max((d - ex) / sy);
        }
        println!("{preset}, exact: largest (|d| - error) / se_ref {worst:.2}");
    }
}

#[test]
fn bsdf_albedo_reproduces_the_reference_program() {
    // The BSDF sampler is the walk started along -wi; with one wavelength per query its
    // weight is 1 for a walk that leaves and 0 for one absorbed, so its mean is the
    // albedo R + T of a collimated beam from wi.
    let n = 40_000usize;
    let th = 8f64.to_radians();
    for (preset, file) in CASES {
        let bsdf = LeafBsdf::new(&presets::preset(preset).unwrap()).unwrap();
        let (mut chi2, mut count) = (0.0, 0.0);
        for row in reference(file) {
            let z_sign = if row.side == Side::Adaxial { 1.0 } else { -1.0 };
            let wi = Vec3::new(th.sin(), 0.0, z_sign * th.cos());
            let mut rng = stream(77, &[row.wavelength_nm.to_bits(), row.side as u64]);
            let mut weight = [0.0];
            let (mut s, mut s2) = (0.0, 0.0);
            for _ in 0..n {
                let o = bsdf.sample(wi, &[row.wavelength_nm], &mut rng, true, &mut weight);
                assert_eq!(o.absorbed, weight[0] == 0.0);
                s += weight[0];
                s2 += weight[0] * weight[0];
            }
            let mean = s / n as f64;
            let se = ((s2 / n as f64 - mean * mean) / (n - 1) as f64).sqrt();
            let albedo = row.r + row.t;
            let se_ref = (albedo * (1.0 - albedo) / row.rays as f64).sqrt();
            let z = (mean - albedo) / (se * se + se_ref * se_ref).sqrt();
            assert!(
                z.abs() < 4.0,
                "{preset}, BSDF, {} {} nm: albedo {mean:.5} +- {se:.5}, reference {albedo:.5} (z = {z:.2})",
                row.side.name(),
                row.wavelength_nm
            );
            chi2 += z * z;
            count += 1.0;
        }
        println!("{preset}, BSDF albedo: chi2 {chi2:.1} over {count}");
        assert!(chi2 < count + 4.0 * (2.0f64 * count).sqrt());
    }
}
