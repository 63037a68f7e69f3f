//! Physical facts the engine must satisfy (spec 5 and closed forms), each test named
//! for the fact it checks. Statistical checks are within 4 standard errors.

use crate::common::{incoherent_slab, plain, slab, within};
use phyllo_core::estimator::{analog_block, analog_block_one_ray, Estimate, Tally};
use phyllo_core::fresnel::fresnel;
use phyllo_core::rng::stream;
use phyllo_core::stack::Stack;
use phyllo_core::vec3::Vec3;
use phyllo_core::walk::{walk, Exit, NoAbsorption};
use phyllo_core::{presets, Control, Request, Side, Source, Spectrophotometer};

fn collimated(theta_deg: f64) -> Vec3 {
    let t = theta_deg.to_radians();
    Vec3::new(-t.sin(), 0.0, -t.cos())
}

#[test]
fn unperturbed_slab_matches_the_incoherent_series() {
    // Two interfaces, air / n / air, with an absorbing layer between: the closed-form
    // sum of the incoherent multiple reflections.
    let n = 1.5;
    let t_cm = 0.01;
    // a = 0 is the lossless series (R + T = 1); a = 40/cm absorbs about a third.
    for (theta, a_per_cm) in [
        (0.0, 40.0),
        (30.0, 40.0),
        (60.0, 40.0),
        (80.0, 40.0),
        (0.0, 0.0),
        (70.0, 0.0),
    ] {
        let stack = slab(n, t_cm, a_per_cm);
        let d0 = collimated(theta);
        let (r_exact, t_exact) = incoherent_slab(n, t_cm, a_per_cm, -d0.z);
        let rays = 400_000;
        let mut rng = stream(5, &[theta.to_bits()]);
        let t = analog_block(&stack, Side::Adaxial, rays, &mut rng, |_| Some(d0));
        let r = Estimate::fraction(t.top, rays);
        let tr = Estimate::fraction(t.bottom, rays);
        within(r.value, r_exact, r.se, &format!("R at {theta} deg"));
        within(tr.value, t_exact, tr.se, &format!("T at {theta} deg"));
    }
}

#[test]
fn lossless_stack_conserves_energy_for_every_ray() {
    // The soybean stack with its absorption removed: every walk exits.
    let leaf = presets::preset("soybean-1997").unwrap();
    let stack = leaf
        .stack(550.0)
        .unwrap()
        .with_absorption(|_, _| 0.0)
        .unwrap();
    let sp = Spectrophotometer::new(Source::Disk, 8.0).unwrap();
    for side in [Side::Adaxial, Side::Abaxial] {
        let mut rng = stream(6, &[side as u64]);
        let t = analog_block(&stack, side, 200_000, &mut rng, sp.rays_into(side));
        assert_eq!(t.absorbed, 0);
        assert_eq!(t.top + t.bottom, t.rays);
        // and directly, with no absorption policy at all
        for _ in 0..10_000 {
            let d = sp.sample(side, &mut rng);
            let o = walk(&stack, side, d, &mut rng, &mut NoAbsorption);
            assert_ne!(o.exit, Exit::Absorbed);
        }
    }
}

#[test]
fn exit_directions_leave_through_the_right_face() {
    // Lobes with rejection never send a ray the wrong way through an interface.
    let leaf = presets::preset("soybean-1997").unwrap();
    let stack = leaf.stack(680.0).unwrap();
    let sp = Spectrophotometer::new(Source::Disk, 60.0).unwrap();
    let mut rng = stream(7, &[]);
    for side in [Side::Adaxial, Side::Abaxial] {
        for _ in 0..50_000 {
            let d = sp.sample(side, &mut rng);
            let o = walk(
                &stack,
                side,
                d,
                &mut rng,
                &mut phyllo_core::walk::AnalogAbsorption,
            );
            match o.exit {
                Exit::Top => assert!(o.direction.z > 0.0),
                Exit::Bottom => assert!(o.direction.z < 0.0),
                Exit::Absorbed => {}
            }
            assert!((o.direction.length() - 1.0).abs() < 1e-9);
        }
    }
}

#[test]
fn single_interface_reflects_fresnel() {
    let stack = Stack::new(vec![plain(1.0, 1.5)], vec![]).unwrap();
    for theta in [0.0, 45.0, 75.0] {
        let d0 = collimated(theta);
        let rays = 400_000;
        let mut rng = stream(8, &[theta.to_bits()]);
        let t = analog_block(&stack, Side::Adaxial, rays, &mut rng, |_| Some(d0));
        let r = Estimate::fraction(t.top, rays);
        let expect = fresnel(-d0.z, 1.0, 1.5).reflectance;
        within(r.value, expect, r.se.max(1e-6), &format!("F at {theta}"));
    }
}

fn soybean(side: Side, wl: Vec<f64>, rays: u64, threads: usize) -> phyllo_core::Spectrum {
    let leaf = presets::preset("soybean-1997").unwrap();
    let sp = Spectrophotometer::new(Source::Disk, 8.0).unwrap();
    sp.measure(
        &leaf,
        &Request::new(vec![side], wl, rays, 42),
        &Control {
            threads: Some(threads),
            ..Default::default()
        },
    )
    .unwrap()
}

#[test]
fn back_reflects_more_than_face_and_transmits_more_by_less() {
    // Spec 5 / paper Fig. 6: with the abaxial side toward the light reflectance is
    // greater in the visible; transmittance is greater too, but by less.
    let wl = vec![450.0, 550.0, 650.0];
    let rays = 300_000;
    let face = &soybean(Side::Adaxial, wl.clone(), rays, 2).sides[0];
    let back = &soybean(Side::Abaxial, wl.clone(), rays, 2).sides[0];
    for (i, &w) in wl.iter().enumerate() {
        let dr = back.reflectance[i] - face.reflectance[i];
        let se_r = face.reflectance_se[i].hypot(back.reflectance_se[i]);
        let dt = back.transmittance[i] - face.transmittance[i];
        let se_t = face.transmittance_se[i].hypot(back.transmittance_se[i]);
        assert!(dr > 4.0 * se_r, "{w} nm: dR {dr} se {se_r}");
        assert!(dt > 4.0 * se_t, "{w} nm: dT {dt} se {se_t}");
        assert!(dr - dt > 4.0 * se_r.hypot(se_t), "{w} nm: dR {dr} dT {dt}");
    }
}

#[test]
fn same_seed_gives_identical_results_on_one_and_two_threads() {
    let wl = vec![430.0, 550.0, 675.0];
    let a = soybean(Side::Abaxial, wl.clone(), 50_000, 1);
    let b = soybean(Side::Abaxial, wl.clone(), 50_000, 2);
    assert_eq!(a, b);
    let c = soybean(Side::Abaxial, wl, 50_000, 3);
    assert_eq!(a, c);
}

#[test]
fn a_wavelengths_value_does_not_depend_on_the_grid_around_it() {
    let a = soybean(Side::Adaxial, vec![550.0], 40_000, 2);
    let b = soybean(Side::Adaxial, vec![400.0, 550.0, 700.0], 40_000, 2);
    assert_eq!(a.sides[0].reflectance[0], b.sides[0].reflectance[1]);
    assert_eq!(a.sides[0].transmittance[0], b.sides[0].transmittance[1]);
}

#[test]
fn value_stability_for_a_fixed_seed() {
    // Pins the exact counts for one seed, for the lanes (what the instruments run) and
    // for the one-ray walk: a change here means the random streams or the walk changed,
    // which must be deliberate (update the numbers and say why). The lanes' numbers
    // differ from the one-ray walk's: the same walk, in f32, on the lanes' xoshiro128++
    // streams (another use of the random numbers).
    let leaf = presets::preset("soybean-1997").unwrap();
    let stack = leaf.stack(550.0).unwrap();
    let sp = Spectrophotometer::new(Source::Disk, 8.0).unwrap();
    let mut rng = stream(2026, &[0]);
    let t: Tally = analog_block(
        &stack,
        Side::Adaxial,
        10_000,
        &mut rng,
        sp.rays_into(Side::Adaxial),
    );
    let got = (t.top, t.bottom, t.absorbed, t.events);
    println!("lanes {got:?}");
    let mut rng = stream(2026, &[0]);
    let t: Tally = analog_block_one_ray(
        &stack,
        Side::Adaxial,
        10_000,
        &mut rng,
        sp.rays_into(Side::Adaxial),
    );
    let one = (t.top, t.bottom, t.absorbed, t.events);
    println!("one ray {one:?}");
    assert_eq!(one, PINNED);
    assert_eq!(got, PINNED_LANES);
}

const PINNED_LANES: (u64, u64, u64, u64) = (982, 1488, 7530, 29568);
const PINNED: (u64, u64, u64, u64) = (976, 1448, 7576, 28909);
