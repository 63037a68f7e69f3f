//! The goniophotometer (spec 3.2) and the interaction statistics (spec 3.3): facts
//! they must satisfy, each test named for the fact. Statistical checks are within 4
//! standard errors, with fixed seeds.

use crate::common::within;
use phyllo_core::fresnel::fresnel;
use phyllo_core::goniophotometer::{lambertian, Bdf, Goniophotometer, Patches};
use phyllo_core::interactions::interactions;
use phyllo_core::stack::{Interface, Stack};
use phyllo_core::{presets, Control, Request, Side, Source, Spectrophotometer};
use std::f64::consts::PI;

fn iface(n_above: f64, n_below: f64, down_r: Option<f64>, down_t: Option<f64>) -> Interface {
    Interface {
        n_above,
        n_below,
        down_r,
        down_t,
        up_r: None,
        up_t: None,
    }
}

fn threads(n: usize) -> Control<'static> {
    Control {
        threads: Some(n),
        ..Default::default()
    }
}

fn soybean_bdf(side: Side, incidences: Vec<f64>, rays: u64, seed: u64) -> Vec<Bdf> {
    let leaf = presets::preset("soybean-1997").unwrap();
    let g = Goniophotometer::new(Source::Collimated, incidences, 0.0, Patches::default()).unwrap();
    g.measure(
        &leaf,
        &Request::new(vec![side], vec![550.0], rays, seed),
        &threads(2),
    )
    .unwrap()
}

#[test]
fn patches_add_up_to_the_spectrophotometers_reflectance_and_transmittance() {
    let leaf = presets::preset("soybean-1997").unwrap();
    let rays = 200_000;
    for (source, incidence) in [(Source::Collimated, 30.0), (Source::Disk, 8.0)] {
        let g = Goniophotometer::new(source, vec![incidence], 0.0, Patches::default()).unwrap();
        let sp = Spectrophotometer::new(source, incidence).unwrap();
        let req = Request::new(vec![Side::Adaxial, Side::Abaxial], vec![550.0], rays, 3);
        let bdfs = g.measure(&leaf, &req, &threads(2)).unwrap();
        let spec = sp.measure(&leaf, &req, &threads(2)).unwrap();
        for (b, s) in bdfs.iter().zip(&spec.sides) {
            assert_eq!(b.side, s.side);
            // The patches cover the sphere: their sum is the gonio's own R and T.
            assert!((b.integrate(&b.brdf) - b.reflectance.value).abs() < 1e-12);
            assert!((b.integrate(&b.btdf) - b.transmittance.value).abs() < 1e-12);
            let what = format!("{source:?} {incidence} deg {:?}", b.side);
            within(
                b.integrate(&b.brdf),
                s.reflectance[0],
                b.reflectance.se.hypot(s.reflectance_se[0]),
                &format!("R, {what}"),
            );
            within(
                b.integrate(&b.btdf),
                s.transmittance[0],
                b.transmittance.se.hypot(s.transmittance_se[0]),
                &format!("T, {what}"),
            );
        }
    }
}

/// Chi-square of the patches against a constant BDF `f0` carrying `p0 = f0 Omega_p`
/// per patch, with the binomial error of `p0`; and the largest |z|.
fn chi_square_against(f: &[f64], f0: f64, p: &Patches, rays: u64) -> (f64, f64) {
    let mut chi2 = 0.0;
    let mut zmax: f64 = 0.0;
    for (idx, &v) in f.iter().enumerate() {
        let omega = p.projected_solid_angle_sr(idx / p.phi);
        let p0 = f0 * omega;
        let se = (p0 * (1.0 - p0) / rays as f64).sqrt() / omega;
        let z = (v - f0) / se;
        chi2 += z * z;
        zmax = zmax.max(z.abs());
    }
    (chi2, zmax)
}

#[test]
fn cosine_lobes_about_the_normal_make_a_lambertian_reflector_and_transmitter() {
    // One interface air / n = 10 with e = 1 lobes on both outcomes, lit along the
    // normal: the ideal directions are the normals, and an e = 1 lobe about the
    // normal is the cosine distribution, so BRDF = R / pi and BTDF = T / pi in every
    // patch, with R the normal-incidence Fresnel reflectance ((n-1)/(n+1))^2.
    let n = 10.0;
    let stack = Stack::new(vec![iface(1.0, n, Some(1.0), Some(1.0))], vec![]).unwrap();
    let r_exact = ((n - 1.0) / (n + 1.0)).powi(2);
    let p = Patches::default();
    let g = Goniophotometer::new(Source::Collimated, vec![0.0], 0.0, p).unwrap();
    let rays = 1_000_000;
    let req = Request::new(vec![Side::Adaxial], vec![550.0], rays, 11);
    let b = &g.measure_stacks(&[stack], &req, &threads(2)).unwrap()[0];
    within(b.reflectance.value, r_exact, b.reflectance.se, "R");
    assert_eq!(b.absorptance.value, 0.0);
    let dof = p.len() as f64;
    for (f, total, what) in [(&b.brdf, r_exact, "BRDF"), (&b.btdf, 1.0 - r_exact, "BTDF")] {
        let (chi2, zmax) = chi_square_against(f, lambertian(total), &p, rays);
        // chi-square with `dof` degrees of freedom: mean dof, sd sqrt(2 dof).
        assert!(
            (chi2 - dof).abs() < 4.0 * (2.0 * dof).sqrt(),
            "{what}: chi2 {chi2} for {dof} patches"
        );
        assert!(zmax < 5.0, "{what}: a patch {zmax} sigma from flat");
    }
}

fn nonzero(f: &[f64]) -> Vec<usize> {
    (0..f.len()).filter(|&i| f[i] != 0.0).collect()
}

#[test]
fn a_specular_interface_puts_everything_in_the_mirror_and_refracted_patches() {
    // Air / glass without lobes at 30 degrees: reflection only in the patch of the
    // mirror direction (theta 30, azimuth 180 from the source), transmission only in
    // the patch of the refracted direction (theta asin(sin 30 / 1.5) = 19.5). The
    // source's azimuth and the side facing the light move them as the convention says.
    let p = Patches::default();
    let f = fresnel(30f64.to_radians().cos(), 1.0, 1.5).reflectance;
    let theta_t = (30f64.to_radians().sin() / 1.5).asin().to_degrees();
    let band = |theta: f64| (theta / p.dtheta_deg()) as usize;
    for (side, azimuth) in [
        (Side::Adaxial, 0.0),
        (Side::Adaxial, 90.0),
        (Side::Abaxial, 0.0),
        (Side::Abaxial, -45.0),
    ] {
        // Air on the illuminated side, glass on the other.
        let (above, below) = match side {
            Side::Adaxial => (1.0, 1.5),
            Side::Abaxial => (1.5, 1.0),
        };
        let stack = Stack::new(vec![iface(above, below, None, None)], vec![]).unwrap();
        let g = Goniophotometer::new(Source::Collimated, vec![30.0], azimuth, p).unwrap();
        let req = Request::new(vec![side], vec![550.0], 100_000, 5);
        let b = &g
            .measure_stacks(std::slice::from_ref(&stack), &req, &threads(1))
            .unwrap()[0];
        let j = p.phi_bin(azimuth + 180.0);
        assert_eq!(
            nonzero(&b.brdf),
            vec![band(30.0) * p.phi + j],
            "{side:?} {azimuth}"
        );
        assert_eq!(
            nonzero(&b.btdf),
            vec![band(theta_t) * p.phi + j],
            "{side:?} {azimuth}"
        );
        within(b.reflectance.value, f, b.reflectance.se, "Fresnel R");
        assert!((b.integrate(&b.brdf) - b.reflectance.value).abs() < 1e-12);
    }
}

#[test]
fn soybean_btdf_is_near_lambertian() {
    // Spec 5 / paper Fig. 7 (lower part): every azimuthal ring of the BTDF centred
    // below 60 degrees stays within 10% of the Lambertian T / pi, at every incidence
    // (the model gives about 5%; a ring's standard error here is about 1%).
    for b in soybean_bdf(Side::Adaxial, vec![15.0, 30.0, 45.0], 400_000, 21) {
        let lam = lambertian(b.transmittance.value);
        let p = b.patches;
        for i in 0..p.per_hemisphere() {
            let centre = (i as f64 + 0.5) * p.dtheta_deg();
            if centre > 60.0 {
                continue;
            }
            let ring: f64 = (0..p.phi).map(|j| b.btdf_at(i, j)).sum::<f64>() / p.phi as f64;
            let dev = ring / lam - 1.0;
            assert!(
                dev.abs() < 0.10,
                "{} deg: BTDF ring at {centre} deg is {ring}, Lambertian {lam} ({dev:+.3})",
                b.incidence_deg
            );
        }
    }
}

#[test]
fn soybean_brdf_specular_peak_grows_with_incidence() {
    // Spec 5 / paper Fig. 7 (upper part): in the plane of incidence the BRDF has a
    // peak at the mirror direction, above the Lambertian level R / pi, that grows
    // with the angle of incidence. The step from 30 to 45 degrees is large (~40%) and
    // asserted at 4 SE; the step from 15 to 30 is ~12%, about 3 SE with 10^6 rays on
    // a collector of 18-degree patches, so only its sign is asserted here (`phyllo
    // figures` measures it at the paper's 10^7 rays and 9-degree patches).
    let leaf = presets::preset("soybean-1997").unwrap();
    let p = Patches::new(10, 20).unwrap();
    let g = Goniophotometer::new(Source::Collimated, vec![15.0, 30.0, 45.0], 0.0, p).unwrap();
    let req = Request::new(vec![Side::Adaxial], vec![550.0], 1_000_000, 22);
    let bdfs = g.measure(&leaf, &req, &threads(2)).unwrap();
    let j = p.phi_bin(180.0);
    let peaks: Vec<(f64, f64)> = bdfs
        .iter()
        .map(|b| {
            let k = (b.incidence_deg / p.dtheta_deg()) as usize * p.phi + j;
            let (peak, se) = (b.brdf[k], b.brdf_se[k]);
            let lam = lambertian(b.reflectance.value);
            assert!(
                peak > lam + 4.0 * se,
                "{} deg: peak {peak} vs Lambertian {lam}",
                b.incidence_deg
            );
            // Forward beats backward: the patch looking back at the source is lower.
            let back = b.brdf[k - j];
            assert!(peak - back > 4.0 * se.hypot(b.brdf_se[k - j]));
            (peak, se)
        })
        .collect();
    assert!(peaks[1].0 > peaks[0].0, "15 -> 30 deg: {peaks:?}");
    assert!(
        peaks[2].0 - peaks[1].0 > 4.0 * peaks[2].1.hypot(peaks[1].1),
        "30 -> 45 deg: {peaks:?}"
    );
}

#[test]
fn same_seed_gives_identical_patches_on_one_and_three_threads() {
    let leaf = presets::preset("soybean-1997").unwrap();
    let g = Goniophotometer::new(
        Source::Disk,
        vec![10.0, 40.0],
        30.0,
        Patches::new(8, 12).unwrap(),
    )
    .unwrap();
    let req = Request::new(vec![Side::Abaxial], vec![450.0, 650.0], 40_000, 8);
    let a = g.measure(&leaf, &req, &threads(1)).unwrap();
    let b = g.measure(&leaf, &req, &threads(3)).unwrap();
    assert_eq!(a, b);
    assert_eq!(a.len(), 4);
    assert_eq!((a[1].wavelength_nm, a[1].incidence_deg), (450.0, 40.0));
    assert_eq!((a[2].wavelength_nm, a[2].incidence_deg), (650.0, 10.0));
}

#[test]
fn projected_solid_angle_of_the_whole_hemisphere_is_pi() {
    let p = Patches::default();
    let ones = vec![1.0; p.len()];
    let b = Bdf {
        side: Side::Adaxial,
        wavelength_nm: 550.0,
        incidence_deg: 0.0,
        patches: p,
        brdf: ones.clone(),
        brdf_se: ones.clone(),
        btdf: ones.clone(),
        btdf_se: ones,
        reflectance: phyllo_core::estimator::Estimate::fraction(0, 1),
        transmittance: phyllo_core::estimator::Estimate::fraction(0, 1),
        absorptance: phyllo_core::estimator::Estimate::fraction(0, 1),
        rays: 1,
        events: 0,
    };
    assert!((b.integrate(&b.brdf) - PI).abs() < 1e-12);
}

#[test]
fn interaction_histogram_counts_every_ray_and_agrees_with_the_spectrophotometer() {
    let leaf = presets::preset("soybean-1997").unwrap();
    let sp = Spectrophotometer::new(Source::Disk, 8.0).unwrap();
    let rays = 100_000;
    let wl = vec![450.0, 550.0, 680.0];
    let sides = vec![Side::Adaxial, Side::Abaxial];
    let req = Request::new(sides.clone(), wl.clone(), rays, 31);
    let hist = interactions(&sp, &leaf, &req, 50, &threads(2)).unwrap();
    // An independent run of the spectrophotometer (another seed).
    let spec = sp
        .measure(
            &leaf,
            &Request::new(sides, wl.clone(), rays, 32),
            &threads(2),
        )
        .unwrap();
    assert_eq!(hist.len(), 6);
    for (k, h) in hist.iter().enumerate() {
        let s = &spec.sides[k / 3];
        let w = k % 3;
        assert_eq!((h.side, h.wavelength_nm), (s.side, wl[w]));
        assert_eq!(h.counts.iter().sum::<u64>() + h.overflow, rays);
        assert_eq!(h.counts[0], 0, "every ray meets the first interface");
        assert_eq!(h.reflected + h.transmitted + h.absorbed, rays);
        let shares = h.reflectance().value + h.transmittance().value + h.absorptance().value;
        assert!((shares - 1.0).abs() < 1e-12);
        let what = format!("{:?} {} nm", h.side, h.wavelength_nm);
        within(
            h.reflectance().value,
            s.reflectance[w],
            h.reflectance().se.hypot(s.reflectance_se[w]),
            &format!("R, {what}"),
        );
        within(
            h.transmittance().value,
            s.transmittance[w],
            h.transmittance().se.hypot(s.transmittance_se[w]),
            &format!("T, {what}"),
        );
        // The histogram's counts reproduce its mean, up to the overflow.
        let binned: u64 = h
            .counts
            .iter()
            .enumerate()
            .map(|(n, &c)| n as u64 * c)
            .sum();
        assert!(binned <= h.events);
        if h.overflow == 0 {
            assert_eq!(binned, h.events);
        }
        assert!(h.mean().value > 1.0 && h.mean().se > 0.0);
    }
    // The mean over all rays equals the spectrophotometer's events per ray.
    let total_h: u64 = hist.iter().map(|h| h.events).sum();
    let mean_h = total_h as f64 / (6 * rays) as f64;
    let mean_s = spec.total_events() as f64 / spec.total_rays() as f64;
    let se = hist.iter().map(|h| h.mean().se.powi(2)).sum::<f64>().sqrt() / 6.0;
    within(mean_h, mean_s, se * 2f64.sqrt(), "events per ray");
}

#[test]
fn interaction_histograms_describe_the_spectrophotometers_own_walks() {
    // The same request (seed included): the same rays, so the same counts exactly.
    let leaf = presets::preset("soybean-0219").unwrap();
    let sp = Spectrophotometer::new(Source::Disk, 8.0).unwrap();
    let rays = 40_000;
    let req = Request::new(
        vec![Side::Adaxial, Side::Abaxial],
        vec![550.0, 1650.0],
        rays,
        7,
    );
    let hist = interactions(&sp, &leaf, &req, 50, &threads(2)).unwrap();
    let spec = sp.measure(&leaf, &req, &threads(1)).unwrap();
    for (k, h) in hist.iter().enumerate() {
        let s = &spec.sides[k / 2];
        assert_eq!(h.reflectance().value, s.reflectance[k % 2]);
        assert_eq!(h.transmittance().value, s.transmittance[k % 2]);
    }
    assert_eq!(
        hist.iter().map(|h| h.events).sum::<u64>(),
        spec.total_events()
    );
}

#[test]
fn interaction_histograms_do_not_depend_on_the_thread_count() {
    let leaf = presets::preset("soybean-1997").unwrap();
    let sp = Spectrophotometer::new(Source::Disk, 8.0).unwrap();
    let req = Request::new(vec![Side::Adaxial], vec![550.0], 40_000, 4);
    let a = interactions(&sp, &leaf, &req, 20, &threads(1)).unwrap();
    let b = interactions(&sp, &leaf, &req, 20, &threads(2)).unwrap();
    assert_eq!(a, b);
    assert_eq!(a[0].counts.len(), 21);
}
