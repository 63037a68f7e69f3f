use phyllo_core::*;
fn main() {
    let rays: u64 = std::env::args()
        .nth(1)
        .map(|s| s.parse().unwrap())
        .unwrap_or(1_000_000);
    let leaf = presets::preset("soybean-1997").unwrap();
    for pat in ["10x20"] {
        let p = Patches::parse(pat).unwrap();
        let g = Goniophotometer::new(Source::Collimated, vec![15.0, 30.0, 45.0], 0.0, p).unwrap();
        for seed in 1..7 {
            let r = g
                .measure(
                    &leaf,
                    &Request::new(vec![Side::Adaxial], vec![550.0], rays, seed),
                    &Control::default(),
                )
                .unwrap();
            let mut line = format!("{pat} seed {seed}:");
            let mut prev: Option<(f64, f64)> = None;
            for b in &r {
                let j = p.phi_bin(180.0);
                let i = (b.incidence_deg / p.dtheta_deg()) as usize;
                let k = i * p.phi + j;
                let (v, se) = (b.brdf[k], b.brdf_se[k]);
                let z = prev.map(|(pv, ps)| (v - pv) / ps.hypot(se)).unwrap_or(0.0);
                line += &format!(" {:.4}±{:.4} (z {:.1})", v, se, z);
                prev = Some((v, se));
            }
            println!("{line}");
        }
    }
}
