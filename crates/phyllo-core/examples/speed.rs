use phyllo_core::*;
fn main() {
    let leaf = presets::preset("soybean-1997").unwrap();
    let sp = Spectrophotometer::new(Source::Disk, 8.0).unwrap();
    let threads: usize = std::env::args()
        .nth(1)
        .map(|s| s.parse().unwrap())
        .unwrap_or(1);
    let req = Request {
        sides: vec![Side::Adaxial, Side::Abaxial],
        wavelengths_nm: (0..=60).map(|i| 400.0 + 5.0 * i as f64).collect(),
        rays: 100_000,
        seed: 1,
    };
    let t0 = std::time::Instant::now();
    let s = sp
        .measure(
            &leaf,
            &req,
            &Control {
                threads: Some(threads),
                ..Default::default()
            },
        )
        .unwrap();
    let dt = t0.elapsed().as_secs_f64();
    println!(
        "{threads} threads: {:.3}s rays/s {:.3e} events/s {:.3e} events/ray {:.2}",
        dt,
        s.total_rays() as f64 / dt,
        s.total_events() as f64 / dt,
        s.total_events() as f64 / s.total_rays() as f64
    );
    for sd in &s.sides {
        for i in [0, 10, 30, 60] {
            println!(
                "{:?} {} R {:.4} T {:.4}",
                sd.side, sd.wavelength_nm[i], sd.reflectance[i], sd.transmittance[i]
            );
        }
    }
}
