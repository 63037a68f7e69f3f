//! Time a path set's re-evaluation (a developer's tool).
use phyllo_core::models::abm97::Abm97;
use phyllo_core::pathset::PathSet;
use phyllo_core::*;
fn main() {
    let leaf = presets::preset("soybean-1997").unwrap();
    let sp = Spectrophotometer::new(Source::Disk, 8.0).unwrap();
    let wl: Vec<f64> = (400..=700).map(|w| w as f64).collect();
    let req = Request::new(vec![Side::Adaxial, Side::Abaxial], wl.clone(), 500_000, 1);
    let paths = PathSet::walk(&leaf, &sp, &req, &Control::default()).unwrap();
    let mut l = Abm97::soybean_1997();
    l.chlorophyll_ug_cm2 = 30.0;
    let l = Leaf::Abm97(l);
    for _ in 0..3 {
        let t0 = std::time::Instant::now();
        let s = paths.spectrum(&l, &wl).unwrap();
        let t1 = t0.elapsed();
        let t0 = std::time::Instant::now();
        let _ = phyllo_core::estimator::white_geometry(&l, &wl).unwrap();
        println!(
            "{:?} (geometry {:?}) {}",
            t1,
            t0.elapsed(),
            s.sides[0].reflectance[150]
        );
    }
    let nonempty = paths.sides[0].top.count.iter().filter(|&&c| c > 0).count();
    println!(
        "non-empty bins {nonempty} of {}",
        paths.sides[0].top.count.len()
    );
}
