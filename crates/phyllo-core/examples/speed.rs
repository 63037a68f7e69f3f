//! Quick timing of the estimators on the soybean leaf (a developer's tool; the
//! benchmarks proper are `phyllo bench`).
use phyllo_core::*;
fn main() {
    let mut args = std::env::args().skip(1);
    let threads: usize = args.next().map(|s| s.parse().unwrap()).unwrap_or(1);
    let mode = args.next().unwrap_or_else(|| "analog".into());
    let rays: u64 = args.next().map(|s| s.parse().unwrap()).unwrap_or(100_000);
    let leaf = presets::preset("soybean-1997").unwrap();
    let sp = Spectrophotometer::new(Source::Disk, 8.0).unwrap();
    let step = if mode == "analog" { 5.0 } else { 1.0 };
    let n = (300.0 / step) as usize;
    let req = Request::new(
        vec![Side::Adaxial, Side::Abaxial],
        (0..=n).map(|i| 400.0 + step * i as f64).collect(),
        rays,
        1,
    );
    let c = Control {
        threads: Some(threads),
        ..Default::default()
    };
    let t0 = std::time::Instant::now();
    let s = match mode.as_str() {
        "analog" => sp.measure(&leaf, &req, &c).unwrap(),
        "white" => sp.measure_white(&leaf, &req, true, &c).unwrap(),
        _ => sp.measure_white(&leaf, &req, false, &c).unwrap(),
    };
    let dt = t0.elapsed().as_secs_f64();
    println!(
        "{mode} {threads} threads, {} wavelengths: {:.3}s walks/s {:.3e} events/s {:.3e} events/walk {:.2}",
        req.wavelengths_nm.len(),
        dt,
        s.total_rays() as f64 / dt,
        s.total_events() as f64 / dt,
        s.total_events() as f64 / s.total_rays() as f64
    );
    for sd in &s.sides {
        for w in [400.0, 450.0, 550.0, 700.0] {
            let i = sd.wavelength_nm.iter().position(|&x| x == w).unwrap();
            println!(
                "{:?} {w} R {:.4}±{:.4} T {:.4}±{:.4}",
                sd.side,
                sd.reflectance[i],
                sd.reflectance_se[i],
                sd.transmittance[i],
                sd.transmittance_se[i]
            );
        }
    }
}
