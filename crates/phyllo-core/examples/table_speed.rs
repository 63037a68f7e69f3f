//! Per-leaf time of the exact solver on a prepared geometry, as look-up tables use it
//! (a developer's tool): `table_speed PRESET LEAVES [GRID]`, one thread.
use phyllo_core::*;
fn main() {
    let mut args = std::env::args().skip(1);
    let name = args.next().unwrap_or_else(|| "soybean-0219".into());
    let leaves: usize = args.next().map(|s| s.parse().unwrap()).unwrap_or(20);
    let leaf = presets::preset(&name).unwrap();
    let wl: Vec<f64> = match leaf {
        Leaf::Abmb(_) | Leaf::Abmu(_) => (0..421).map(|i| 400.0 + 5.0 * i as f64).collect(),
        _ => (0..301).map(|i| 400.0 + i as f64).collect(),
    };
    let sp = Spectrophotometer::new(Source::Disk, 8.0).unwrap();
    let control = Control {
        threads: Some(1),
        ..Default::default()
    };
    let sides = [Side::Adaxial, Side::Abaxial];
    let t0 = std::time::Instant::now();
    let mut p = exact::Prepared::new(&leaf, sp.emitter(), &sides, &wl, None, &control).unwrap();
    let prep = t0.elapsed().as_secs_f64();
    let variants: Vec<Leaf> = (0..leaves)
        .map(|i| {
            let f = 0.5 + i as f64 / leaves as f64;
            match &leaf {
                Leaf::Abmb(q) | Leaf::Abmu(q) => {
                    let mut q = q.clone();
                    q.chlorophyll_a_g_cm3 *= f;
                    q.thickness_m *= 2.0 - f;
                    if matches!(leaf, Leaf::Abmb(_)) {
                        Leaf::Abmb(q)
                    } else {
                        Leaf::Abmu(q)
                    }
                }
                Leaf::Abm97(q) => {
                    let mut q = q.clone();
                    q.chlorophyll_ug_cm2 *= f;
                    Leaf::Abm97(q)
                }
                _ => leaf.clone(),
            }
        })
        .collect();
    let t0 = std::time::Instant::now();
    let mut sum = 0.0;
    for v in &variants {
        let s = p.spectrum(v, &control).unwrap();
        sum += s.sides[0].reflectance.iter().sum::<f64>();
    }
    let dt = t0.elapsed().as_secs_f64();
    let t1 = std::time::Instant::now();
    p.tabulate();
    let tab = t1.elapsed().as_secs_f64();
    let t1 = std::time::Instant::now();
    let fast: Vec<Spectrum> = variants
        .iter()
        .map(|v| p.spectrum_tabulated(v, &control).unwrap())
        .collect();
    let dt_fast = t1.elapsed().as_secs_f64();
    let (mut err, mut ratio) = (0.0f64, 0.0f64);
    for (v, f) in variants.iter().zip(&fast) {
        let e = p.spectrum(v, &control).unwrap();
        for (a, b) in e.sides.iter().zip(&f.sides) {
            for i in 0..a.reflectance.len() {
                let d = (a.reflectance[i] - b.reflectance[i])
                    .abs()
                    .max((a.transmittance[i] - b.transmittance[i]).abs());
                err = err.max(d);
                ratio = ratio.max(d / a.reflectance_se[i].max(1e-300));
            }
        }
    }
    println!(
        "tabulated: table {tab:.3}s, {:.3} ms/leaf (1 thread), max |diff| {err:.2e}, max diff/se {ratio:.2e}",
        1e3 * dt_fast / leaves as f64
    );
    println!(
        "{name}: {} wavelengths, prepare {prep:.3}s, {:.3} ms/leaf (1 thread), checksum {sum:.12}",
        wl.len(),
        1e3 * dt / leaves as f64
    );
}
