//! ABM-B and ABM-U against a deliberately plain walker written from spec 1.1 and 2.2
//! alone (its own Fresnel, lobe, generator and tables): the engine and the model
//! builders agree with it within 4 standard errors.

use crate::common::{file_value, z};
use phyllo_core::models::abm2006::Abm2006;
use phyllo_core::{presets, Control, Leaf, Request, Side, Source, Spectrophotometer, Spectrum};

fn measure(leaf: &Leaf, w: Vec<f64>, rays: u64, seed: u64) -> Spectrum {
    let sp = Spectrophotometer::new(Source::Collimated, 8.0).unwrap();
    sp.measure(
        leaf,
        &Request::new(vec![Side::Adaxial], w, rays, seed),
        &Control::default(),
    )
    .unwrap()
}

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

fn soybean() -> Abm2006 {
    match presets::preset("soybean-0219").unwrap() {
        Leaf::Abmb(p) => p,
        other => panic!("soybean-0219 is {}", other.model()),
    }
}

fn corn() -> Abm2006 {
    match presets::preset("corn-0141").unwrap() {
        Leaf::Abmu(p) => p,
        other => panic!("corn-0141 is {}", other.model()),
    }
}

/// A deliberately plain walker written from spec 1.1 and 2.2 alone (its own Fresnel,
/// lobe, generator and tables), to check the engine and the builders against.
mod independent {
    /// SplitMix64, a generator unrelated to the engine's.
    pub struct Rng(pub u64);
    impl Rng {
        pub fn next(&mut self) -> f64 {
            self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = self.0;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
        }
    }

    /// `(n_above, n_below, [down_R, down_T, up_R, up_T])`, lobes as exponents.
    pub type Table = Vec<(f64, f64, [Option<f64>; 4])>;

    fn fresnel(cos_i: f64, n1: f64, n2: f64) -> (f64, f64) {
        let sin2_t = (n1 / n2).powi(2) * (1.0 - cos_i * cos_i);
        if sin2_t >= 1.0 {
            return (1.0, 0.0);
        }
        let cos_t = (1.0 - sin2_t).sqrt();
        let rs = (n1 * cos_i - n2 * cos_t) / (n1 * cos_i + n2 * cos_t);
        let rp = (n1 * cos_t - n2 * cos_i) / (n1 * cos_t + n2 * cos_i);
        ((rs * rs + rp * rp) / 2.0, cos_t)
    }

    fn lobe(w: [f64; 3], e: f64, rng: &mut Rng) -> [f64; 3] {
        // Any unit vector not parallel to w, then Gram-Schmidt.
        let h = if w[0].abs() < 0.6 {
            [1.0, 0.0, 0.0]
        } else {
            [0.0, 1.0, 0.0]
        };
        let dot = h[0] * w[0] + h[1] * w[1] + h[2] * w[2];
        let mut u = [h[0] - dot * w[0], h[1] - dot * w[1], h[2] - dot * w[2]];
        let nu = (u[0] * u[0] + u[1] * u[1] + u[2] * u[2]).sqrt();
        u = [u[0] / nu, u[1] / nu, u[2] / nu];
        let v = [
            w[1] * u[2] - w[2] * u[1],
            w[2] * u[0] - w[0] * u[2],
            w[0] * u[1] - w[1] * u[0],
        ];
        loop {
            let ca = (1.0 - rng.next()).powf(1.0 / (e + 1.0));
            let sa = (1.0 - ca * ca).max(0.0).sqrt();
            let b = 2.0 * std::f64::consts::PI * rng.next();
            let d = [
                u[0] * sa * b.cos() + v[0] * sa * b.sin() + w[0] * ca,
                u[1] * sa * b.cos() + v[1] * sa * b.sin() + w[1] * ca,
                u[2] * sa * b.cos() + v[2] * sa * b.sin() + w[2] * ca,
            ];
            if d[2] * w[2] > 0.0 {
                return d;
            }
        }
    }

    /// Walk `n` rays entering the face along `d0`; `layers[k]` is the absorbing
    /// thickness factor of the layer below interface k (0 = clear, 1 = whole, 2 = p,
    /// 3 = 1 - p) for a mesophyll of thickness `t` and coefficient `a`, sieve on.
    /// Returns (top, bottom) counts.
    pub fn run(
        table: &Table,
        layers: &[u8],
        t: f64,
        a: f64,
        d0: [f64; 3],
        n: u64,
        rng: &mut Rng,
    ) -> (u64, u64) {
        let (mut top, mut bottom) = (0, 0);
        'rays: for _ in 0..n {
            let p = rng.next();
            let mut k: i64 = 0;
            let mut d = d0;
            loop {
                let (na, nb, lobes) = table[k as usize];
                let going_down = d[2] < 0.0;
                let (n1, n2) = if going_down { (na, nb) } else { (nb, na) };
                let (f, cos_t) = fresnel(d[2].abs(), n1, n2);
                let reflect = rng.next() <= f;
                let e = match (going_down, reflect) {
                    (true, true) => lobes[0],
                    (true, false) => lobes[1],
                    (false, true) => lobes[2],
                    (false, false) => lobes[3],
                };
                if reflect {
                    d[2] = -d[2];
                } else {
                    let eta = n1 / n2;
                    d = [d[0] * eta, d[1] * eta, cos_t.copysign(d[2])];
                }
                if let Some(e) = e {
                    d = lobe(d, e, rng);
                }
                let layer = if d[2] < 0.0 {
                    k += 1;
                    if k as usize == table.len() {
                        bottom += 1;
                        continue 'rays;
                    }
                    k - 1
                } else {
                    k -= 1;
                    if k < 0 {
                        top += 1;
                        continue 'rays;
                    }
                    k
                };
                let thickness = match layers[layer as usize] {
                    0 => 0.0,
                    1 => t,
                    2 => p * t,
                    _ => (1.0 - p) * t,
                };
                if thickness > 0.0 && rng.next() >= (-a * thickness / d[2].abs().cos()).exp() {
                    continue 'rays;
                }
            }
        }
        (top, bottom)
    }
}

#[test]
fn presets_agree_with_an_independent_walker() {
    let th = 8f64.to_radians();
    let d0 = [th.sin(), 0.0, -th.cos()];
    let n = 30_000u64;
    for (name, leaf) in [
        ("soybean-0219", Leaf::Abmb(soybean())),
        ("corn-0141", Leaf::Abmu(corn())),
    ] {
        let p = match &leaf {
            Leaf::Abmb(p) | Leaf::Abmu(p) => p.clone(),
            _ => unreachable!(),
        };
        let wl = vec![450.0, 550.0, 800.0, 1450.0, 2200.0];
        let ours = measure(&leaf, wl.clone(), n, 3);
        let s = &ours.sides[0];
        for (j, &w) in wl.iter().enumerate() {
            let c = file_value("rcH400-2500.txt", w);
            let m = file_value("rmH400-2500.txt", w);
            let an = file_value("raH400-2500.txt", w);
            let (cu, ep, sp) = (
                Some(p.cuticle_undulations),
                Some(p.epidermis_cell_caps),
                Some(p.spongy_cell_caps),
            );
            let (table, layers): (independent::Table, Vec<u8>) = if name == "soybean-0219" {
                let pa = p.palisade_cell_caps;
                (
                    vec![
                        (1.0, c, [cu, ep, ep, None]),
                        (c, m, [ep, pa, pa, ep]),
                        (m, 1.0, [pa, sp, sp, pa]),
                        (1.0, an, [None, None, None, None]),
                        (an, c, [None, ep, ep, None]),
                        (c, 1.0, [ep, None, cu, ep]),
                    ],
                    vec![0, 1, 0, 0, 0],
                )
            } else {
                (
                    vec![
                        (1.0, c, [cu, ep, ep, None]),
                        (c, m, [ep, sp, sp, ep]),
                        (m, 1.0, [sp, sp, sp, sp]),
                        (1.0, m, [sp, sp, sp, sp]),
                        (m, c, [sp, ep, ep, sp]),
                        (c, 1.0, [sp, None, cu, sp]),
                    ],
                    vec![0, 2, 0, 3, 0],
                )
            };
            let t_cm = p.mesophyll_fraction * p.thickness_m * 100.0;
            let a = expected_absorption(&p, w);
            let mut rng = independent::Rng(w.to_bits() ^ 0xABCD);
            let (top, bottom) = independent::run(&table, &layers, t_cm, a, d0, n, &mut rng);
            let (r, t) = (top as f64 / n as f64, bottom as f64 / n as f64);
            let se = |x: f64| (x * (1.0 - x) / n as f64).sqrt();
            let zr = z(s.reflectance[j], s.reflectance_se[j], r, se(r));
            let zt = z(s.transmittance[j], s.transmittance_se[j], t, se(t));
            assert!(
                zr.abs() < 4.0 && zt.abs() < 4.0,
                "{name} {w}: ours R {} T {}, independent R {r} T {t}",
                s.reflectance[j],
                s.transmittance[j]
            );
        }
    }
}
