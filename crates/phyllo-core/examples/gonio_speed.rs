use phyllo_core::*;
fn main() {
    let rays: u64 = std::env::args()
        .nth(1)
        .map(|s| s.parse().unwrap())
        .unwrap_or(1_000_000);
    let th: usize = std::env::args()
        .nth(2)
        .map(|s| s.parse().unwrap())
        .unwrap_or(1);
    let leaf = presets::preset("soybean-1997").unwrap();
    let c = Control {
        threads: Some(th),
        ..Default::default()
    };
    let req = Request::new(vec![Side::Adaxial], vec![550.0], rays, 1);
    for _ in 0..2 {
        let t0 = std::time::Instant::now();
        for inc in [15.0, 30.0, 45.0] {
            let sp = Spectrophotometer::new(Source::Collimated, inc).unwrap();
            sp.measure(&leaf, &req, &c).unwrap();
        }
        let dt_s = t0.elapsed().as_secs_f64();
        let g = Goniophotometer::figure_7();
        let t0 = std::time::Instant::now();
        let r = g.measure(&leaf, &req, &c).unwrap();
        let dt = t0.elapsed().as_secs_f64();
        let ev: u64 = r.iter().map(|b| b.events).sum();
        println!(
            "spectro {:.3}s gonio {:.3}s ({:.3e} rays/s/thread, {:.2} ev/ray)",
            dt_s,
            dt,
            3.0 * rays as f64 / dt / th as f64,
            ev as f64 / (3 * rays) as f64
        );
    }
}
