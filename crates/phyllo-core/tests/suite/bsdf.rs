//! The leaf as a BSDF: the walk as a sampler against the spectrophotometer
//! (white-furnace style: the mean weight of `sample` is the albedo, reflection and
//! transmission separately), the table (its `pdf` integrates to 1, `eval * cos`
//! integrates to R and T, sampled directions follow `pdf` by a chi-square test), and
//! reproducibility.
//!
//! Statistical comparisons pass within 4 standard errors (combined with the exact
//! solver's own error estimate where it is the reference).

use phyllo_core::bsdf::{
    integration_weights_sr, patch_of, BsdfTable, LeafBsdf, SampleBatch, DEFAULT_PATCHES,
};
use phyllo_core::rng::stream;
use phyllo_core::vec3::Vec3;
use phyllo_core::{presets, Control, Estimator, Leaf, Request, Side, Source, Spectrophotometer};

fn exact(leaf: &Leaf, incidence_deg: f64, wavelengths_nm: &[f64]) -> phyllo_core::Spectrum {
    let sp = Spectrophotometer::new(Source::Collimated, incidence_deg).unwrap();
    let req = Request::new(
        vec![Side::Adaxial, Side::Abaxial],
        wavelengths_nm.to_vec(),
        1,
        0,
    )
    .with_estimator(Estimator::Exact);
    sp.measure(leaf, &req, &Control::default()).unwrap()
}

/// Light from `incidence_deg` on `side`, as a `wi` (pointing away from the leaf).
fn wi(side: Side, incidence_deg: f64, azimuth_deg: f64) -> Vec3 {
    let (s, c) = incidence_deg.to_radians().sin_cos();
    let (sa, ca) = azimuth_deg.to_radians().sin_cos();
    let z = if side == Side::Adaxial { c } else { -c };
    Vec3::new(s * ca, s * sa, z)
}

/// Mean and standard error of `x`.
fn mean_se(x: &[f64]) -> (f64, f64) {
    let n = x.len() as f64;
    let m = x.iter().sum::<f64>() / n;
    let v = x.iter().map(|v| (v - m) * (v - m)).sum::<f64>() / (n - 1.0);
    (m, (v / n).sqrt())
}

/// The mean weights of `n` samples split into reflection and transmission agree with
/// the exact solver's R and T at that angle, per wavelength, for both sides.
pub(crate) fn furnace(leaf: &Leaf, incidence_deg: f64, wavelengths_nm: &[f64], n: usize) {
    let bsdf = LeafBsdf::new(leaf).unwrap();
    let ex = exact(leaf, incidence_deg, wavelengths_nm);
    let k = wavelengths_nm.len();
    for (s, side) in [Side::Adaxial, Side::Abaxial].into_iter().enumerate() {
        let w = wi(side, incidence_deg, 37.0);
        let dirs = vec![[w.x, w.y, w.z]; n];
        let b = bsdf
            .sample_batch(&dirs, wavelengths_nm, k, 5, None, true, &Control::default())
            .unwrap();
        for (j, &lambda) in wavelengths_nm.iter().enumerate() {
            let pick = |t: bool| -> Vec<f64> {
                (0..n)
                    .map(|i| {
                        if b.is_transmission[i] == t && !b.absorbed[i] {
                            b.weight[i * k + j]
                        } else {
                            0.0
                        }
                    })
                    .collect()
            };
            let sides = &ex.sides[s];
            for (t, target, target_se, what) in [
                (false, sides.reflectance[j], sides.reflectance_se[j], "R"),
                (true, sides.transmittance[j], sides.transmittance_se[j], "T"),
            ] {
                let (m, se) = mean_se(&pick(t));
                let z = (m - target) / (se * se + target_se * target_se).sqrt();
                assert!(
                    z.abs() < 4.0,
                    "{} {:?} {} nm {what}: sampled {m:.5} +- {se:.5}, exact {target:.5} (z = {z:.2})",
                    leaf.model(),
                    side,
                    lambda
                );
            }
        }
    }
}

#[test]
fn abm97_sample_weights_average_to_the_spectrophotometer_r_and_t() {
    let leaf = presets::preset("soybean-1997").unwrap();
    furnace(&leaf, 30.0, &[450.0, 550.0, 652.5, 700.0], 400_000);
    furnace(&leaf, 75.0, &[430.0, 560.0, 690.0, 700.0], 200_000);
}

#[test]
fn abmb_hero_wavelength_weights_average_to_the_spectrophotometer_r_and_t() {
    let leaf = presets::preset("soybean-0219").unwrap();
    furnace(&leaf, 20.0, &[550.0, 1000.0, 1450.0, 2100.0], 200_000);
}

#[test]
fn sampled_directions_follow_the_tabulated_pdf() {
    // Chi-square test of homogeneity between the sampler's exits (roulette off: its
    // exits then have exactly the table's density) and the table's own walks, over the
    // table's patches with mirror pairs folded (the table is symmetrised).
    let leaf = presets::preset("soybean-1997").unwrap();
    let rays = 200_000u64;
    let table = BsdfTable::build(
        &leaf,
        &[550.0],
        &[0.0, 30.0, 60.0],
        DEFAULT_PATCHES,
        rays,
        3,
        &Control::default(),
    )
    .unwrap();
    let bsdf = LeafBsdf::new(&leaf).unwrap();
    let p = table.patches;
    let np = p.len();
    let n = 300_000usize;
    for (s, side) in [Side::Adaxial, Side::Abaxial].into_iter().enumerate() {
        for (k, &inc) in table.incidence_deg.iter().enumerate() {
            let w = wi(side, inc, 0.0);
            let b = bsdf
                .sample_batch(
                    &vec![[w.x, w.y, w.z]; n],
                    &[550.0],
                    1,
                    77,
                    None,
                    false,
                    &Control::default(),
                )
                .unwrap();
            // Folded bins: (hemisphere, band, min(j, phi - j)).
            let fold = |h: usize, idx: usize| {
                let (i, j) = (idx / p.phi, idx % p.phi);
                (h * p.per_hemisphere() + i) * p.phi + j.min((p.phi - j) % p.phi)
            };
            let mut sampled = vec![0f64; 2 * np];
            let mut tabled = vec![0f64; 2 * np];
            for i in 0..n {
                assert!(!b.absorbed[i]);
                let o = Vec3::new(b.wo[i][0], b.wo[i][1], b.wo[i][2]);
                // The table's patch of this exit: the one whose pdf eval returns.
                let h = usize::from(b.is_transmission[i]);
                let patch = patch_of(&p, w, o);
                sampled[fold(h, patch)] += 1.0;
            }
            for h in 0..2 {
                let pdf = if h == 0 {
                    &table.pdf_reflect
                } else {
                    &table.pdf_transmit
                };
                for idx in 0..np {
                    let c = pdf[(s * table.incidence_deg.len() + k) * np + idx]
                        * table.solid_angle_sr(idx / p.phi)
                        * rays as f64;
                    tabled[fold(h, idx)] += c;
                }
            }
            let (nn, mm) = (n as f64, tabled.iter().sum::<f64>());
            assert!((mm - rays as f64).abs() < 1e-6 * mm, "table counts {mm}");
            let mut chi2 = 0.0;
            let mut bins = 0usize;
            for (a, c) in sampled.iter().zip(&tabled) {
                let c = c.round();
                if a + c > 0.0 {
                    let d = a * (mm / nn).sqrt() - c * (nn / mm).sqrt();
                    chi2 += d * d / (a + c);
                    bins += 1;
                }
            }
            let dof = (bins - 1) as f64;
            let z = (chi2 - dof) / (2.0 * dof).sqrt();
            assert!(
                z < 4.0,
                "{side:?} {inc} deg: chi2 {chi2:.1} on {dof} degrees of freedom (z = {z:.2})"
            );
        }
    }
}

fn soybean_table() -> BsdfTable {
    BsdfTable::build(
        &presets::preset("soybean-1997").unwrap(),
        &[450.0, 550.0, 650.0],
        &[0.0, 30.0, 60.0, 85.0],
        DEFAULT_PATCHES,
        50_000,
        1,
        &Control::default(),
    )
    .unwrap()
}

#[test]
fn table_pdf_integrates_to_one_and_bdfs_to_the_exact_r_and_t() {
    let t = soybean_table();
    let p = t.patches;
    let (ni, np, nw) = (t.incidence_deg.len(), p.len(), t.wavelengths_nm.len());
    let leaf = presets::preset("soybean-1997").unwrap();
    let weights = integration_weights_sr(&p);
    let total: f64 = weights.iter().sum::<f64>() * p.phi as f64;
    assert!(
        (total - std::f64::consts::PI).abs() < 1e-13,
        "weights sum to {total}"
    );
    for s in 0..2 {
        for k in 0..ni {
            let total: f64 = (0..np)
                .map(|idx| {
                    let at = (s * ni + k) * np + idx;
                    (t.pdf_reflect[at] + t.pdf_transmit[at]) * t.solid_angle_sr(idx / p.phi)
                })
                .sum();
            assert!((total - 1.0).abs() < 1e-12, "pdf integrates to {total}");
            let ex = exact(&leaf, t.incidence_deg[k], &t.wavelengths_nm);
            for w in 0..nw {
                let int = |f: &[f64]| -> f64 {
                    (0..np)
                        .map(|idx| f[((s * ni + k) * np + idx) * nw + w] * weights[idx / p.phi])
                        .sum()
                };
                let (r, tr) = (ex.sides[s].reflectance[w], ex.sides[s].transmittance[w]);
                assert!((int(&t.brdf) - r).abs() < 1e-12 && (int(&t.btdf) - tr).abs() < 1e-12);
                assert_eq!(t.reflectance[(s * ni + k) * nw + w], r);
            }
        }
    }
}

#[test]
fn eval_times_cosine_integrates_to_r_and_t_over_random_directions() {
    // Monte Carlo integration of eval |cos| over uniform directions on the sphere, at
    // a tabulated incidence (the table's R and T, the exact solver's) and between two
    // (linear in the incidence angle, so the interpolated R and T).
    let t = soybean_table();
    let mut rng = stream(9, &[]);
    let n = 400_000;
    let lam = [450.0, 600.0];
    for (inc, side) in [(30.0, Side::Adaxial), (45.0, Side::Abaxial)] {
        let w = wi(side, inc, 123.0);
        let mut r: Vec<Vec<f64>> = (0..2).map(|_| Vec::with_capacity(n)).collect();
        let mut tr: Vec<Vec<f64>> = (0..2).map(|_| Vec::with_capacity(n)).collect();
        let mut pdf = Vec::with_capacity(n);
        let mut f = [0.0; 2];
        for _ in 0..n {
            let z = 2.0 * phyllo_core::rng::uniform(&mut rng) - 1.0;
            let phi = std::f64::consts::TAU * phyllo_core::rng::uniform(&mut rng);
            let s = (1.0 - z * z).sqrt();
            let o = Vec3::new(s * phi.cos(), s * phi.sin(), z);
            t.eval(w, o, &lam, &mut f);
            let reflect = o.z * w.z > 0.0;
            for j in 0..2 {
                // Uniform sphere: density 1 / (4 pi).
                let v = f[j] * z.abs() * 4.0 * std::f64::consts::PI;
                r[j].push(if reflect { v } else { 0.0 });
                tr[j].push(if reflect { 0.0 } else { v });
            }
            pdf.push(t.pdf(w, o) * 4.0 * std::f64::consts::PI);
        }
        let s = usize::from(side == Side::Abaxial);
        let (ni, nw) = (t.incidence_deg.len(), t.wavelengths_nm.len());
        let (k, fk) = if inc == 30.0 { (1, 0.0) } else { (1, 0.5) };
        let interp = |v: &[f64], wl: f64| -> f64 {
            // Linear in wavelength between 450/550/650, linear in incidence.
            let (wi_, fw) = if wl == 450.0 { (0, 0.0) } else { (1, 0.5) };
            let at = |kk: usize, ww: usize| v[(s * ni + kk) * nw + ww];
            let lin = |kk: usize| at(kk, wi_) * (1.0 - fw) + at(kk, wi_ + 1) * fw;
            lin(k) * (1.0 - fk) + lin(k + 1) * fk
        };
        for (j, &wl) in lam.iter().enumerate() {
            for (xs, target, what) in [
                (&r[j], interp(&t.reflectance, wl), "R"),
                (&tr[j], interp(&t.transmittance, wl), "T"),
            ] {
                let (m, se) = mean_se(xs);
                assert!(
                    ((m - target) / se).abs() < 4.0,
                    "{side:?} {inc} deg {wl} nm {what}: {m} +- {se} vs {target}"
                );
            }
        }
        let (m, se) = mean_se(&pdf);
        assert!(
            ((m - 1.0) / se).abs() < 4.0,
            "pdf integrates to {m} +- {se}"
        );
    }
}

#[test]
fn batches_are_identical_for_any_thread_count_and_keys_select_streams() {
    let leaf = presets::preset("soybean-1997").unwrap();
    let bsdf = LeafBsdf::new(&leaf).unwrap();
    let n = 5000;
    let dirs: Vec<[f64; 3]> = (0..n)
        .map(|i| {
            let w = wi(
                if i % 2 == 0 {
                    Side::Adaxial
                } else {
                    Side::Abaxial
                },
                (i % 89) as f64,
                i as f64,
            );
            [w.x, w.y, w.z]
        })
        .collect();
    // abm97's wavelengths: 400-700 nm.
    let lam: Vec<f64> = (0..n * 4).map(|i| 400.0 + (i % 301) as f64).collect();
    let run = |threads: usize, keys: Option<&[u64]>| {
        let c = Control {
            threads: Some(threads),
            ..Control::default()
        };
        bsdf.sample_batch(&dirs, &lam, 4, 42, keys, true, &c)
            .unwrap()
    };
    let a = run(1, None);
    assert_eq!(a, run(2, None));
    let keys: Vec<u64> = (0..n as u64).collect();
    assert_eq!(a, run(2, Some(&keys)));
    let rev: Vec<u64> = (0..n as u64).rev().collect();
    assert_ne!(a, run(2, Some(&rev)));
    // Tables too.
    let build = |threads: usize| {
        BsdfTable::build(
            &leaf,
            &[500.0, 600.0],
            &[0.0, 45.0],
            DEFAULT_PATCHES,
            10_000,
            4,
            &Control {
                threads: Some(threads),
                ..Control::default()
            },
        )
        .unwrap()
    };
    assert_eq!(build(1), build(2));
}

#[test]
fn bad_queries_are_one_line_errors_naming_the_field() {
    let leaf = presets::preset("soybean-1997").unwrap();
    let bsdf = LeafBsdf::new(&leaf).unwrap();
    let c = Control::default();
    let e = bsdf
        .sample_batch(&[[0.0, 0.0, 1.0]], &[350.0], 1, 0, None, true, &c)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("wavelengths_nm") && e.contains("350") && e.contains("400"),
        "{e}"
    );
    let e = bsdf
        .sample_batch(
            &[[0.0, 0.0, 1.0]],
            &[500.0, 600.0, 700.0],
            2,
            0,
            None,
            true,
            &c,
        )
        .unwrap_err()
        .to_string();
    assert!(e.contains("wavelengths_nm"), "{e}");
    let e = bsdf
        .sample_batch(&[[0.0, 0.0, 1.0]], &[500.0], 1, 0, Some(&[1, 2]), true, &c)
        .unwrap_err()
        .to_string();
    assert!(e.contains("keys"), "{e}");
    // A grazing direction is an absorbed sample (it enters no side); a direction that
    // is not one (zero, NaN, infinite) is refused, naming its row.
    let b = bsdf
        .sample_batch(&[[1.0, 0.0, 0.0]], &[500.0], 1, 0, None, true, &c)
        .unwrap();
    assert_eq!(b.absorbed, vec![true]);
    assert_eq!(b.weight, vec![0.0]);
    for bad in [
        [0.0, 0.0, 0.0],
        [f64::NAN, 0.0, 1.0],
        [0.0, f64::INFINITY, 1.0],
    ] {
        let e = bsdf
            .sample_batch(&[[0.0, 0.0, 1.0], bad], &[500.0], 1, 0, None, true, &c)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("wi") && e.contains("row 1") && !e.contains('\n'),
            "{e}"
        );
    }
    let e = BsdfTable::build(&leaf, &[600.0, 500.0], &[0.0], DEFAULT_PATCHES, 10, 0, &c)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("wavelengths_nm") && e.contains("increasing"),
        "{e}"
    );
    let e = BsdfTable::build(&leaf, &[500.0], &[90.0], DEFAULT_PATCHES, 10, 0, &c)
        .unwrap_err()
        .to_string();
    assert!(e.contains("incidence_deg"), "{e}");
}

#[test]
fn eval_is_continuous_across_patch_edges() {
    // Bilinear between patch centres: no steps at the 10-degree edges of the patches,
    // so none in a render; at a centre it is the tabulated value.
    let t = soybean_table();
    let w = wi(Side::Adaxial, 30.0, 0.0);
    let at = |theta_deg: f64, phi_deg: f64| {
        let (s, c) = theta_deg.to_radians().sin_cos();
        // Forward azimuth is that of -wi, i.e. 180 degrees here.
        let (sp, cp) = (phi_deg + 180.0).to_radians().sin_cos();
        let mut f = [0.0];
        t.eval(w, Vec3::new(s * cp, s * sp, c), &[550.0], &mut f);
        f[0]
    };
    for edge in [10.0, 20.0, 50.0, 80.0] {
        let (lo, hi) = (at(edge - 1e-7, 3.0), at(edge + 1e-7, 3.0));
        assert!((lo - hi).abs() < 1e-6 * lo.max(hi), "{edge}: {lo} vs {hi}");
    }
    for edge in [5.0, 15.0, 175.0] {
        let (lo, hi) = (at(35.0, edge - 1e-7), at(35.0, edge + 1e-7));
        assert!(
            (lo - hi).abs() < 1e-6 * lo.max(hi),
            "phi {edge}: {lo} vs {hi}"
        );
    }
    // At the centre of band 3 (35 degrees), bin 0 (forward): the table's value.
    let (np, nw) = (t.patches.len(), t.wavelengths_nm.len());
    // Side 0, incidence 1 (30 degrees), band 3, bin 0, wavelength 1 (550 nm):
    // index ((side * I + incidence) * np + patch) * nw + wavelength.
    let want = t.brdf[(np + 3 * t.patches.phi) * nw + 1];
    assert!(
        (at(35.0, 0.0) - want).abs() < 1e-12 * want,
        "{} vs {want}",
        at(35.0, 0.0)
    );
}

/// Chi-square homogeneity of two equal-size samples of counts: (chi-square, degrees of
/// freedom) over the bins either sample reaches.
fn homogeneity(a: &[f64], b: &[f64]) -> (f64, f64) {
    let mut chi2 = 0.0;
    let mut bins = 0usize;
    for (x, y) in a.iter().zip(b) {
        if x + y > 0.0 {
            chi2 += (x - y) * (x - y) / (x + y);
            bins += 1;
        }
    }
    (chi2, (bins.max(2) - 1) as f64)
}

/// The lanes' batch (`sample_batch`) against the one-ray `sample` (`sample_batch_one_ray`)
/// for light from `incidence_deg` on each side: the mean weight of reflection and
/// transmission at every wavelength within 4 standard errors, and the exits over the
/// table's patches by a chi-square test of homogeneity.
fn batch_agrees_with_one_ray(
    leaf: &Leaf,
    incidence_deg: f64,
    lam: &[f64],
    roulette: bool,
    n: usize,
) {
    let bsdf = LeafBsdf::new(leaf).unwrap();
    let k = lam.len();
    let p = DEFAULT_PATCHES;
    let np = p.len();
    for side in [Side::Adaxial, Side::Abaxial] {
        let w = wi(side, incidence_deg, 20.0);
        let dirs = vec![[w.x, w.y, w.z]; n];
        let c = Control::default();
        let lanes = bsdf
            .sample_batch(&dirs, lam, k, 3, None, roulette, &c)
            .unwrap();
        let one = bsdf
            .sample_batch_one_ray(&dirs, lam, k, 4, None, roulette, &c)
            .unwrap();
        let what = format!(
            "{} {side:?} {incidence_deg} deg roulette {roulette}",
            leaf.model()
        );
        for (j, nm) in lam.iter().enumerate() {
            for t in [false, true] {
                let pick = |b: &phyllo_core::bsdf::SampleBatch| -> Vec<f64> {
                    (0..n)
                        .map(|i| {
                            if b.is_transmission[i] == t && !b.absorbed[i] {
                                b.weight[i * k + j]
                            } else {
                                0.0
                            }
                        })
                        .collect()
                };
                let ((ma, sa), (mb, sb)) = (mean_se(&pick(&lanes)), mean_se(&pick(&one)));
                let z = (ma - mb) / (sa * sa + sb * sb).sqrt();
                assert!(
                    z.abs() < 4.0,
                    "{what} {nm} nm transmission {t}: lanes {ma:.5} +- {sa:.5}, one ray {mb:.5} +- {sb:.5} (z = {z:.2})"
                );
            }
        }
        let counts = |b: &phyllo_core::bsdf::SampleBatch| {
            let mut c = vec![0.0; 2 * np + 1];
            for i in 0..n {
                let bin = if b.absorbed[i] {
                    2 * np
                } else {
                    let o = Vec3::new(b.wo[i][0], b.wo[i][1], b.wo[i][2]);
                    usize::from(b.is_transmission[i]) * np + patch_of(&p, w, o)
                };
                c[bin] += 1.0;
            }
            c
        };
        let (chi2, dof) = homogeneity(&counts(&lanes), &counts(&one));
        let z = (chi2 - dof) / (2.0 * dof).sqrt();
        assert!(
            z < 4.0,
            "{what}: exits chi2 {chi2:.1} on {dof} degrees of freedom (z = {z:.2})"
        );
    }
}

#[test]
fn batches_in_lanes_agree_with_the_one_ray_sampler() {
    // abm97: path reuse with and without roulette; ABM-B: the hero wavelength, analog.
    let soy = presets::preset("soybean-1997").unwrap();
    let lam = [420.0, 495.0, 570.0, 645.0];
    batch_agrees_with_one_ray(&soy, 30.0, &lam, true, 200_000);
    batch_agrees_with_one_ray(&soy, 70.0, &lam, false, 200_000);
    let abmb = presets::preset("soybean-0219").unwrap();
    batch_agrees_with_one_ray(&abmb, 10.0, &[550.0, 1200.0, 1940.0], true, 200_000);
}

#[test]
fn a_query_samples_the_same_in_any_batch() {
    // Each query walks on its own stream, keyed by (seed, key): the same sample alone,
    // in a batch of others, first or last, on any thread count.
    for preset in ["soybean-1997", "soybean-0219"] {
        let bsdf = LeafBsdf::new(&presets::preset(preset).unwrap()).unwrap();
        let n = 3000;
        let dirs: Vec<[f64; 3]> = (0..n)
            .map(|i| {
                let side = if i % 3 == 0 {
                    Side::Abaxial
                } else {
                    Side::Adaxial
                };
                let w = wi(side, (i % 85) as f64, i as f64);
                [w.x, w.y, w.z]
            })
            .collect();
        // Within both models' wavelengths (abm97: 400-700 nm).
        let lam: Vec<f64> = (0..n * 2).map(|i| 450.0 + (i % 250) as f64).collect();
        let keys: Vec<u64> = (0..n as u64).map(|i| i * 7 + 1).collect();
        let c = Control::default();
        let all = bsdf
            .sample_batch(&dirs, &lam, 2, 9, Some(&keys), true, &c)
            .unwrap();
        for q in [0usize, 17, n - 1] {
            let one = bsdf
                .sample_batch(
                    &dirs[q..q + 1],
                    &lam[2 * q..2 * q + 2],
                    2,
                    9,
                    Some(&keys[q..q + 1]),
                    true,
                    &c,
                )
                .unwrap();
            assert_eq!(one.wo[0], all.wo[q], "{preset} query {q}");
            assert_eq!(
                one.weight,
                all.weight[2 * q..2 * q + 2],
                "{preset} query {q}"
            );
            assert_eq!(one.is_transmission[0], all.is_transmission[q]);
            assert_eq!(one.absorbed[0], all.absorbed[q]);
        }
    }
}

#[test]
fn a_batch_into_a_used_one_equals_a_fresh_batch() {
    // sample_batch_into overwrites every number of the batch it is given: after a
    // larger batch at other wavelengths (the hero sampler's weights are mostly 0, so
    // stale ones would show) and after a smaller one, with grazing queries (absorbed
    // samples) among them, on both samplers, with shared and per-query wavelengths,
    // in one task and in several.
    for preset in ["soybean-1997", "soybean-0219"] {
        let leaf = presets::preset(preset).unwrap();
        let bsdf = LeafBsdf::new(&leaf).unwrap();
        let (lo, hi) = leaf.wavelength_range_nm();
        let span = ((hi - lo) as usize - 20).min(600);
        let c = Control::default();
        let queries = |n: usize, turn: f64| -> Vec<[f64; 3]> {
            (0..n)
                .map(|i| match i % 97 {
                    5 => [0.3, 0.4, 0.0],
                    11 => [0.0, -2.0, 0.0],
                    _ => {
                        let side = if i % 2 == 0 {
                            Side::Adaxial
                        } else {
                            Side::Abaxial
                        };
                        let w = wi(side, (i % 80) as f64, turn + i as f64);
                        [w.x, w.y, w.z]
                    }
                })
                .collect()
        };
        let mut out = SampleBatch::default();
        for (n, k, shared, seed) in [
            (9000, 3, false, 1),
            (5000, 2, false, 2),
            (6000, 4, true, 3),
            (1, 2, false, 4),
            (4100, 1, true, 5),
            // Arrays of 4 MB and more, which Linux is asked to back with huge pages.
            (160_000, 4, true, 6),
            (150_000, 4, true, 7),
        ] {
            let dirs = queries(n, seed as f64);
            let rows = if shared { 1 } else { n };
            let lam: Vec<f64> = (0..rows * k)
                .map(|i| lo + 20.0 + ((i * 37) % span) as f64)
                .collect();
            let fresh = bsdf
                .sample_batch(&dirs, &lam, k, seed, None, true, &c)
                .unwrap();
            bsdf.sample_batch_into(&dirs, &lam, k, seed, None, true, &c, &mut out)
                .unwrap();
            assert_eq!(out, fresh, "{preset}: {n} queries, {k} wavelengths");
            if n > 1 {
                assert!(fresh.absorbed.iter().any(|&a| a) && fresh.absorbed.iter().any(|&a| !a));
            }
        }
    }
}
