//! The lanes ([`phyllo_core::lanes`]) against the one-ray walk, the definition: the
//! same leaf, side and source give the same reflectance, transmittance, absorptance
//! and mean interface visits within 4 standard errors of their difference; and the
//! lanes are reproducible and the same for any thread count.

use phyllo_core::estimator::{analog_block, analog_block_one_ray, Estimate, Tally};
use phyllo_core::lanes::{self, Isa, MAX_INTERFACES};
use phyllo_core::rng::stream;
use phyllo_core::source::Side;
use phyllo_core::stack::{Absorbing, Interface, Layer, Split, Stack};
use phyllo_core::vec3::Vec3;
use phyllo_core::walk::Exit;
use phyllo_core::{presets, Control, Request, Source, Spectrophotometer};

/// z of the difference of two fractions from independent runs.
fn z_fraction(a: u64, b: u64, n: u64) -> f64 {
    let (ea, eb) = (Estimate::fraction(a, n), Estimate::fraction(b, n));
    let se = (ea.se * ea.se + eb.se * eb.se).sqrt();
    if se == 0.0 {
        assert_eq!(a, b);
        0.0
    } else {
        (ea.value - eb.value) / se
    }
}

/// The counts of `n` rays that `run` reports, and the sum of their squared visits.
fn counted(n: u64, run: impl FnOnce(&mut lanes::Finished)) -> (Tally, f64) {
    let mut t = Tally {
        rays: n,
        ..Tally::default()
    };
    let mut s2 = 0.0;
    run(&mut |exit, _, e| {
        t.count(exit, e);
        s2 += f64::from(e) * f64::from(e);
    });
    (t, s2)
}

/// The lanes' counts and the sum of squared visits.
fn lanes_run(stack: &Stack, side: Side, sp: &Spectrophotometer, n: u64, seed: u64) -> (Tally, f64) {
    counted(n, |f| {
        lanes::run(
            stack,
            side,
            n,
            &mut stream(seed, &[1]),
            &sp.rays_into(side),
            f,
        )
    })
}

/// The one-ray walk's counts (as `analog_block_one_ray`) and the sum of squared visits.
fn one_ray_run(
    stack: &Stack,
    side: Side,
    sp: &Spectrophotometer,
    n: u64,
    seed: u64,
) -> (Tally, f64) {
    counted(n, |f| {
        lanes::run_one_ray(
            stack,
            side,
            n,
            &mut stream(seed, &[2]),
            &sp.rays_into(side),
            f,
        )
    })
}

/// Top, bottom and absorbed fractions of two independent runs within 4 SE.
fn fractions_agree(a: &Tally, b: &Tally, what: &str) {
    for (x, y, name) in [
        (a.top, b.top, "top"),
        (a.bottom, b.bottom, "bottom"),
        (a.absorbed, b.absorbed, "absorbed"),
    ] {
        let z = z_fraction(x, y, a.rays);
        assert!(
            z.abs() < 4.0,
            "{what} {name}: {x} vs {y} of {}, z = {z:.2}",
            a.rays
        );
    }
}

/// Compare the lanes with the one-ray walk on `stack`, both sides, `n` rays each.
fn agree(stack: &Stack, sp: &Spectrophotometer, n: u64, what: &str) {
    for side in [Side::Adaxial, Side::Abaxial] {
        let (a, a2) = lanes_run(stack, side, sp, n, 11);
        let (b, b2) = one_ray_run(stack, side, sp, n, 12);
        fractions_agree(&a, &b, &format!("{what} {side:?}"));
        let nf = n as f64;
        let (ma, mb) = (a.events as f64 / nf, b.events as f64 / nf);
        let va = (a2 / nf - ma * ma) / nf;
        let vb = (b2 / nf - mb * mb) / nf;
        if va + vb == 0.0 {
            assert_eq!(ma, mb, "{what} {side:?} visits");
            continue;
        }
        let z = (ma - mb) / (va + vb).sqrt();
        assert!(
            z.abs() < 4.0,
            "{what} {side:?} visits: {ma} vs {mb}, z = {z:.2}"
        );
    }
}

#[test]
fn lanes_agree_with_the_one_ray_walk_on_every_model() {
    // abm97 (one absorbing layer, lobes everywhere), ABM-B (sieve, clear layers, a face
    // without lobes) and ABM-U (the split mesophyll), weakly and strongly absorbing.
    let disk = Spectrophotometer::new(Source::Disk, 8.0).unwrap();
    let grazing = Spectrophotometer::new(Source::Collimated, 80.0).unwrap();
    for (preset, nm) in [
        ("soybean-1997", 550.0),
        ("soybean-1997", 680.0),
        ("soybean-0219", 550.0),
        ("soybean-0219", 1200.0),
        ("soybean-0219", 1940.0),
        ("corn-0141", 860.0),
        ("corn-0141", 1450.0),
    ] {
        let stack = presets::preset(preset).unwrap().stack(nm).unwrap();
        agree(&stack, &disk, 200_000, &format!("{preset} {nm} nm disk"));
        agree(
            &stack,
            &grazing,
            100_000,
            &format!("{preset} {nm} nm 80 deg"),
        );
    }
}

fn plain(n_above: f64, n_below: f64, lobe: Option<f64>) -> Interface {
    Interface {
        n_above,
        n_below,
        down_r: lobe,
        down_t: lobe,
        up_r: lobe,
        up_t: lobe,
    }
}

#[test]
fn lanes_agree_on_hand_built_stacks() {
    // A wide lobe (e = 0: half its draws rejected near the horizon), total internal
    // reflection, a split layer without the sieve and a one-interface stack.
    let sp = Spectrophotometer::new(Source::Disk, 60.0).unwrap();
    let slab = |split: Split, sieve: bool, lobe: Option<f64>| {
        Stack::new(
            vec![plain(1.0, 1.6, lobe), plain(1.6, 1.0, lobe)],
            vec![Layer::Absorbing(Absorbing {
                thickness_cm: 0.02,
                absorption_per_cm: 25.0,
                split,
                sieve,
            })],
        )
        .unwrap()
    };
    agree(
        &slab(Split::None, false, Some(0.0)),
        &sp,
        200_000,
        "e=0 slab",
    );
    agree(
        &slab(Split::Upper, false, Some(4.0)),
        &sp,
        200_000,
        "upper split",
    );
    agree(
        &slab(Split::Lower, true, None),
        &sp,
        200_000,
        "lower split, sieve",
    );
    let one = Stack::new(vec![plain(1.0, 1.33, Some(2.0))], vec![]).unwrap();
    agree(&one, &sp, 200_000, "one interface");
}

#[test]
fn too_deep_stacks_run_the_one_ray_walk() {
    // More interfaces than the lanes hold: the lanes hand the block to the one-ray
    // walk, on the same stream, so the counts are exactly those of the one-ray walk.
    let n = MAX_INTERFACES + 1;
    let interfaces = (0..n)
        .map(|k| {
            let above = if k == 0 { 1.0 } else { 1.4 };
            let below = if k == n - 1 { 1.0 } else { 1.4 };
            plain(above, below, Some(3.0))
        })
        .collect();
    let stack = Stack::new(interfaces, vec![Layer::Clear; n - 1]).unwrap();
    let d = Vec3::new(0.0, 0.0, -1.0);
    let a = analog_block(&stack, Side::Adaxial, 5_000, &mut stream(3, &[]), |_| {
        Some(d)
    });
    let b = analog_block_one_ray(&stack, Side::Adaxial, 5_000, &mut stream(3, &[]), |_| {
        Some(d)
    });
    assert_eq!(a, b);
    assert_eq!(a.absorbed, 0);
}

#[test]
fn every_ray_is_reported_once() {
    let stack = presets::preset("soybean-0219")
        .unwrap()
        .stack(900.0)
        .unwrap();
    let d = Vec3::new(0.0, 0.0, -1.0);
    for rays in [0u64, 1, 7, 16, 17, 1000] {
        let mut seen = 0u64;
        let mut exits = [0u64; 3];
        lanes::run(
            &stack,
            Side::Adaxial,
            rays,
            &mut stream(4, &[]),
            &|_| Some(d),
            &mut |exit, dir, e| {
                seen += 1;
                assert!(e >= 1);
                assert!((dir.length() - 1.0).abs() < 1e-9);
                match exit {
                    Exit::Top => {
                        assert!(dir.z > 0.0);
                        exits[0] += 1
                    }
                    Exit::Bottom => {
                        assert!(dir.z < 0.0);
                        exits[1] += 1
                    }
                    Exit::Absorbed => exits[2] += 1,
                }
            },
        );
        assert_eq!(seen, rays);
        assert_eq!(exits.iter().sum::<u64>(), rays);
    }
}

#[test]
fn the_spectrum_is_the_same_for_any_thread_count() {
    let leaf = presets::preset("corn-0141").unwrap();
    let sp = Spectrophotometer::new(Source::Disk, 8.0).unwrap();
    let req = Request::new(
        vec![Side::Adaxial, Side::Abaxial],
        vec![500.0, 1450.0],
        40_000,
        9,
    );
    let run = |threads| {
        let control = Control {
            threads: Some(threads),
            ..Default::default()
        };
        sp.measure(&leaf, &req, &control).unwrap()
    };
    assert_eq!(run(1), run(2));
    assert_eq!(run(2), run(3));
}

/// Every ray's exit, direction and visits from `run_on(isa)`.
fn trace(isa: Isa, stack: &Stack, sp: &Spectrophotometer, n: u64) -> Vec<(Exit, [u64; 3], u32)> {
    let mut out = Vec::new();
    lanes::run_on(
        isa,
        stack,
        Side::Adaxial,
        n,
        &mut stream(8, &[]),
        &sp.rays_into(Side::Adaxial),
        &mut |exit, d, e| out.push((exit, [d.x.to_bits(), d.y.to_bits(), d.z.to_bits()], e)),
    );
    out
}

#[test]
fn avx512_and_avx2_give_the_same_bits() {
    // Both fuse multiply-adds the same way; where the processor has only one of them
    // the comparison is not possible and the test checks what it can.
    let sp = Spectrophotometer::new(Source::Disk, 8.0).unwrap();
    for (preset, nm) in [("soybean-0219", 1200.0), ("corn-0141", 680.0)] {
        let stack = presets::preset(preset).unwrap().stack(nm).unwrap();
        if Isa::Avx512.available() && Isa::Avx2.available() {
            assert_eq!(
                trace(Isa::Avx512, &stack, &sp, 20_000),
                trace(Isa::Avx2, &stack, &sp, 20_000),
                "{preset} {nm} nm"
            );
        }
        assert_eq!(trace(Isa::Portable, &stack, &sp, 2_000).len(), 2_000);
    }
}

#[test]
fn the_portable_build_agrees_with_the_one_ray_walk() {
    // The build without fused multiply-adds (what a processor without AVX2 runs).
    let sp = Spectrophotometer::new(Source::Disk, 8.0).unwrap();
    for (preset, nm) in [("soybean-0219", 550.0), ("corn-0141", 1450.0)] {
        let stack = presets::preset(preset).unwrap().stack(nm).unwrap();
        let n = 200_000;
        let (a, _) = counted(n, |f| {
            lanes::run_on(
                Isa::Portable,
                &stack,
                Side::Adaxial,
                n,
                &mut stream(21, &[]),
                &sp.rays_into(Side::Adaxial),
                f,
            )
        });
        let (b, _) = one_ray_run(&stack, Side::Adaxial, &sp, n, 22);
        fractions_agree(&a, &b, &format!("{preset} {nm} nm"));
    }
}

/// Per-walk sums of a path-reuse run: for each exit (top, bottom) and each coefficient
/// `a`, the sum and sum of squares of the weights `f exp(-a L)`; walks ended by
/// roulette; interface visits and their squares.
#[derive(Default)]
struct WhiteSums {
    w: [[(f64, f64); 4]; 2],
    killed: u64,
    events: (f64, f64),
}

/// The coefficients (1/cm) the weights are compared at: none, soybean's green and
/// blue, and strong.
const A_PER_CM: [f64; 4] = [0.0, 20.0, 150.0, 600.0];

fn white_sums(run: impl FnOnce(&mut lanes::FinishedWhite)) -> WhiteSums {
    let mut s = WhiteSums::default();
    run(&mut |e: &lanes::End| {
        let ev = f64::from(e.events);
        s.events.0 += ev;
        s.events.1 += ev * ev;
        let side = match e.exit {
            Exit::Top => 0,
            Exit::Bottom => 1,
            Exit::Absorbed => {
                s.killed += 1;
                return;
            }
        };
        assert!(e.path_cm >= 0.0 && e.factor >= 1.0);
        for (j, &a) in A_PER_CM.iter().enumerate() {
            let w = e.factor * phyllo_core::beer::attenuation(a, e.path_cm);
            s.w[side][j].0 += w;
            s.w[side][j].1 += w * w;
        }
    });
    s
}

/// z of the difference of two means from their sums and sums of squares over n each.
fn z_mean(a: (f64, f64), b: (f64, f64), n: u64) -> f64 {
    let nf = n as f64;
    let var = |(s, s2): (f64, f64)| ((s2 - s * s / nf) / (nf - 1.0)).max(0.0) / nf;
    let se = (var(a) + var(b)).sqrt();
    if se == 0.0 {
        assert_eq!(a.0, b.0);
        0.0
    } else {
        (a.0 - b.0) / nf / se
    }
}

/// Compare the path-reuse lanes with the one-ray walk (`PathRecorder`) on the
/// absorption-free `geometry`: every mean weight, the walks ended by roulette and the
/// mean visits within 4 standard errors.
fn white_agree(geometry: &Stack, sp: &Spectrophotometer, a_min: f64, n: u64, what: &str) {
    for side in [Side::Adaxial, Side::Abaxial] {
        let source = sp.rays_into(side);
        let l = white_sums(|f| {
            lanes::run_white(
                Isa::best(),
                geometry,
                side,
                n,
                &mut stream(31, &[]),
                &source,
                a_min,
                f,
            )
        });
        let o = white_sums(|f| {
            lanes::run_white_one_ray(geometry, side, n, &mut stream(32, &[]), &source, a_min, f)
        });
        for (exit, name) in [(0, "top"), (1, "bottom")] {
            for (j, a) in A_PER_CM.iter().enumerate() {
                let z = z_mean(l.w[exit][j], o.w[exit][j], n);
                assert!(
                    z.abs() < 4.0,
                    "{what} {side:?} {name} weight at a = {a}/cm: z = {z:.2}"
                );
            }
        }
        let z = z_fraction(l.killed, o.killed, n);
        assert!(
            z.abs() < 4.0,
            "{what} {side:?} roulette: {} vs {}, z = {z:.2}",
            l.killed,
            o.killed
        );
        if a_min == 0.0 {
            assert_eq!(
                (l.killed, o.killed),
                (0, 0),
                "{what}: no roulette, no kills"
            );
        } else {
            assert!(l.killed > n / 20, "{what}: roulette ends walks");
        }
        let z = z_mean(l.events, o.events, n);
        assert!(z.abs() < 4.0, "{what} {side:?} visits: z = {z:.2}");
    }
}

#[test]
fn white_lanes_agree_with_the_one_ray_walk() {
    // The path-reuse walk (no absorption, the slant path recorded, roulette on the
    // largest weight) in lanes against PathRecorder's one-ray walk: soybean's geometry
    // without roulette, with the roulette of its blue end, and a hand-built slab with
    // a split layer and the sieve effect.
    let disk = Spectrophotometer::new(Source::Disk, 8.0).unwrap();
    let grazing = Spectrophotometer::new(Source::Collimated, 80.0).unwrap();
    let soy = presets::preset("soybean-1997").unwrap();
    let (geometry, a) = phyllo_core::estimator::white_geometry(&soy, &[420.0, 550.0]).unwrap();
    for (sp, name) in [(&disk, "disk"), (&grazing, "80 deg")] {
        white_agree(
            &geometry,
            sp,
            0.0,
            100_000,
            &format!("soybean {name}, no roulette"),
        );
        white_agree(
            &geometry,
            sp,
            a[0],
            100_000,
            &format!("soybean {name}, roulette"),
        );
    }
    let slab = |split: Split, sieve: bool| {
        Stack::new(
            vec![plain(1.0, 1.5, Some(2.0)), plain(1.5, 1.0, Some(1.0))],
            vec![Layer::Absorbing(Absorbing {
                thickness_cm: 0.01,
                absorption_per_cm: 0.0,
                split,
                sieve,
            })],
        )
        .unwrap()
    };
    white_agree(
        &slab(Split::Upper, false),
        &disk,
        100.0,
        100_000,
        "upper split",
    );
    white_agree(&slab(Split::None, true), &disk, 100.0, 100_000, "sieve");
}

#[test]
fn white_lanes_report_every_walk_once_without_absorption() {
    // Without roulette every walk leaves the leaf: rho + tau = 1 per walk (spec 5).
    let soy = presets::preset("soybean-1997").unwrap();
    let (geometry, _) = phyllo_core::estimator::white_geometry(&soy, &[550.0]).unwrap();
    let sp = Spectrophotometer::new(Source::Disk, 8.0).unwrap();
    for rays in [0u64, 1, 31, 33, 5000] {
        let mut seen = 0;
        lanes::run_white(
            Isa::best(),
            &geometry,
            Side::Adaxial,
            rays,
            &mut stream(5, &[]),
            &sp.rays_into(Side::Adaxial),
            0.0,
            &mut |e| {
                seen += 1;
                assert_ne!(e.exit, Exit::Absorbed);
                assert_eq!(e.factor, 1.0);
                assert!((e.direction.length() - 1.0).abs() < 1e-9);
            },
        );
        assert_eq!(seen, rays);
    }
}
