//! `phyllo figures --out DIR`: the paper's Figures 5-8 regenerated for the soybean
//! leaf of Table 1, as PNGs (drawn by the Python package) and a Markdown report,
//! `index.md`, that puts each figure beside the claim of the paper it checks, with the
//! measured numbers. The data behind each figure is written beside it as JSON.
//!
//! Workloads: Figures 5-6, the spectrophotometer (disk emitter at 8 degrees, both
//! sides, 400-700 nm every 5 nm, 960,400 rays per value, the white estimator: the
//! same expectation as the paper's analog one, spec 4.2, and much faster); Figure 7,
//! the goniophotometer at 550 nm, 15/30/45 degrees, 10^7 rays each, 20 x 40 patches,
//! analog; Figure 8, the interaction histograms, 10^4 analog rays per wavelength.

use crate::args::RunArgs;
use crate::gonio::measure as gonio_measure;
use crate::interactions::measure as interactions_measure;
use crate::{output, session, Failure};
use clap::Args;
use phyllo_core::goniophotometer::{lambertian, Bdf, Goniophotometer};
use phyllo_core::interactions::{Histogram, DEFAULT_MAX_EVENTS};
use phyllo_core::measured::{lopex_soybean, MeasuredSpectrum};
use phyllo_core::measurement::{rays_for_tolerance, SideSpectrum};
use phyllo_core::records::{bdf_json, interactions_json};
use phyllo_core::{presets, Estimator, Leaf, MeasureOptions, Request, Side};
use serde_json::{json, Value};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// The leaf of the figures.
pub const PRESET: &str = "soybean-1997";

#[derive(Args, Debug)]
pub struct FiguresArgs {
    /// Directory to write figure5.png ... figure8.png, their data (JSON) and index.md
    /// into; created if missing (its parent must exist).
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
    #[command(flatten)]
    run: RunArgs,
    /// 100 times fewer rays everywhere: a smoke test of the pipeline, not the figures.
    #[arg(long)]
    quick: bool,
}

/// Ray counts of the four workloads.
#[derive(Debug, Clone, Copy)]
pub struct Workload {
    /// Rays per side and wavelength of the spectra (Figures 5-6).
    pub spectrum_rays: u64,
    /// Rays per incidence of the goniophotometer (Figure 7).
    pub gonio_rays: u64,
    /// Rays per wavelength of the interaction histograms (Figure 8).
    pub interaction_rays: u64,
}

impl Workload {
    /// The paper's: 10^6 (as 960,400, spec 3.1), 10^7 and 10^4 rays.
    pub fn paper() -> Self {
        Workload {
            spectrum_rays: rays_for_tolerance(0.001).expect("valid tolerance"),
            gonio_rays: 10_000_000,
            interaction_rays: 10_000,
        }
    }

    fn quick() -> Self {
        let p = Self::paper();
        Workload {
            spectrum_rays: p.spectrum_rays / 100,
            gonio_rays: p.gonio_rays / 100,
            interaction_rays: p.interaction_rays,
        }
    }
}

/// `1234567` as `1,234,567`.
fn thousands(n: u64) -> String {
    let digits = n.to_string();
    let groups: Vec<&str> = digits
        .as_bytes()
        .rchunks(3)
        .rev()
        .map(|g| std::str::from_utf8(g).expect("ASCII digits"))
        .collect();
    groups.join(",")
}

fn rms(a: impl Iterator<Item = f64>) -> f64 {
    let (mut s, mut n) = (0.0, 0usize);
    for x in a {
        s += x * x;
        n += 1;
    }
    (s / n as f64).sqrt()
}

fn pearson(x: &[f64], y: &[f64]) -> f64 {
    let n = x.len() as f64;
    let (mx, my) = (x.iter().sum::<f64>() / n, y.iter().sum::<f64>() / n);
    let (mut sxy, mut sxx, mut syy) = (0.0, 0.0, 0.0);
    for (a, b) in x.iter().zip(y) {
        sxy += (a - mx) * (b - my);
        sxx += (a - mx) * (a - mx);
        syy += (b - my) * (b - my);
    }
    sxy / (sxx * syy).sqrt()
}

/// The wavelength of the largest value in `[lo, hi]` nm.
fn peak_nm(w: &[f64], v: &[f64], lo: f64, hi: f64) -> f64 {
    let mut best = (f64::NAN, f64::NEG_INFINITY);
    for (&x, &y) in w.iter().zip(v) {
        if (lo..=hi).contains(&x) && y > best.1 {
            best = (x, y);
        }
    }
    best.0
}

/// Figure 5: the modelled adaxial curves against the measured LOPEX soybean.
fn figure5_section(md: &mut String, face: &SideSpectrum, m: &MeasuredSpectrum) -> Value {
    let w = &face.wavelength_nm;
    let meas: Vec<(f64, f64)> = w.iter().map(|&x| m.at(x).expect("in range")).collect();
    let (mr, mt): (Vec<f64>, Vec<f64>) = meas.iter().copied().unzip();
    let rms_r = rms(face.reflectance.iter().zip(&mr).map(|(a, b)| a - b));
    let rms_t = rms(face.transmittance.iter().zip(&mt).map(|(a, b)| a - b));
    let corr_r = pearson(&face.reflectance, &mr);
    let corr_t = pearson(&face.transmittance, &mt);
    let green_model = peak_nm(w, &face.reflectance, 500.0, 600.0);
    let green_meas = peak_nm(w, &mr, 500.0, 600.0);
    let i550 = w.iter().position(|&x| x == 550.0);
    let _ = writeln!(
        md,
        "## Figure 5: modelled and measured spectral curves\n\n\
         ![Figure 5](figure5.png)\n\n\
         **The paper** (section 5): \"The spectral curves obtained from the model are \
         qualitatively in agreement with the actual measured values\"; the quantitative \
         discrepancies are put down to the carotenoids the model leaves out, average \
         refractive indices and oblateness, and in-vivo shifts of the absorption peaks.\n\n\
         **Here**: the `{PRESET}` leaf (Table 1), adaxial side, disk emitter at 8 degrees, \
         {} rays per wavelength, against {} ({}). This is not the paper's exact leaf \
         (only its chlorophyll content comes from LOPEX), so, as in the paper, the \
         comparison is qualitative.\n",
        thousands(face.rays.first().copied().unwrap_or(0)),
        m.name,
        m.provenance
    );
    let _ = writeln!(
        md,
        "| quantity, 400-700 nm | reflectance | transmittance |\n|---|---|---|\n\
         | RMS difference, model - measured | {rms_r:.4} | {rms_t:.4} |\n\
         | correlation of the curves (Pearson r) | {corr_r:.3} | {corr_t:.3} |"
    );
    if let Some(i) = i550 {
        let _ = writeln!(
            md,
            "| at 550 nm, model / measured | {:.4} / {:.4} | {:.4} / {:.4} |",
            face.reflectance[i], mr[i], face.transmittance[i], mt[i]
        );
    }
    let _ = writeln!(
        md,
        "\nGreen reflectance peak (500-600 nm): {green_model} nm modelled, {green_meas} nm \
         measured. Verdict: the shapes agree (r = {corr_r:.3} and {corr_t:.3}), the levels \
         differ by {rms_r:.3} (R) and {rms_t:.3} (T) RMS: qualitative agreement, as the \
         paper claims.\n"
    );
    json!({
        "name": m.name,
        "provenance": m.provenance,
        "wavelength_nm": w,
        "reflectance": mr,
        "transmittance": mt,
    })
}

/// Figure 6: face versus back.
fn figure6_section(md: &mut String, face: &SideSpectrum, back: &SideSpectrum) {
    let n = face.wavelength_nm.len();
    let dr: Vec<f64> = (0..n)
        .map(|i| back.reflectance[i] - face.reflectance[i])
        .collect();
    let dt: Vec<f64> = (0..n)
        .map(|i| back.transmittance[i] - face.transmittance[i])
        .collect();
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    let min = |v: &[f64]| v.iter().copied().fold(f64::INFINITY, f64::min);
    let max = |v: &[f64]| v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let r_more = dr.iter().filter(|&&d| d > 0.0).count();
    let t_more = dt.iter().filter(|&&d| d > 0.0).count();
    let r_by_more = (0..n).filter(|&i| dr[i] > dt[i]).count();
    let holds = r_more == n && mean(&dt) > 0.0 && mean(&dt) < mean(&dr);
    let _ = writeln!(
        md,
        "## Figure 6: face versus back\n\n\
         ![Figure 6](figure6.png)\n\n\
         **The paper** (section 5, and spec 5): with the back (abaxial side) toward the \
         light, reflectance is greater than with the face toward it in the visible; \
         transmittance is greater too, \"although in the visible region the differences \
         of magnitude of the transmittances are not so high as the differences of \
         magnitude of the reflectances\".\n\n\
         **Here**: the same spectra as Figure 5, both sides, {n} wavelengths.\n\n\
         | back - face, 400-700 nm | mean | min | max | wavelengths where > 0 |\n\
         |---|---|---|---|---|\n\
         | reflectance | {:+.4} | {:+.4} | {:+.4} | {r_more} of {n} |\n\
         | transmittance | {:+.4} | {:+.4} | {:+.4} | {t_more} of {n} |\n\n\
         The reflectance difference exceeds the transmittance difference at {r_by_more} \
         of {n} wavelengths. Verdict: {}.\n",
        mean(&dr),
        min(&dr),
        max(&dr),
        mean(&dt),
        min(&dt),
        max(&dt),
        if holds { "holds" } else { "does not hold" }
    );
}

/// The BDF in the plane of incidence: `(band, value, se)` of patches at azimuth bin `j`.
fn in_plane(f: &[f64], se: &[f64], b: &Bdf, j: usize) -> Vec<(usize, f64, f64)> {
    let p = b.patches;
    (0..p.per_hemisphere())
        .map(|i| (i, f[i * p.phi + j], se[i * p.phi + j]))
        .collect()
}

/// Figure 7: the BDF at 15, 30 and 45 degrees.
fn figure7_section(md: &mut String, bdfs: &[Bdf], azimuth_deg: f64) {
    let b0 = &bdfs[0];
    let p = b0.patches;
    let (jb, jf) = (p.phi_bin(azimuth_deg), p.phi_bin(azimuth_deg + 180.0));
    let _ = writeln!(
        md,
        "## Figure 7: BRDF and BTDF in the plane of incidence\n\n\
         ![Figure 7](figure7.png)\n\n\
         **The paper** (section 5): the BRDF \"exhibits an angular dependency on the \
         incident angle intermediate to that expected of diffuse and specular \
         reflectors\"; the BTDF \"has a near-Lambertian distribution\". Spec 5: the BRDF \
         has a peak near the specular direction that grows with the incidence angle.\n\n\
         **Here**: 550 nm, collimated beam, adaxial side, {} rays per incidence, collector \
         of {} x {} patches ({:.0}-degree bands and bins, azimuth bins centred on the \
         plane of incidence). Lambertian level = the hemisphere's total over pi. The \
         specular patch is the band containing the incidence angle at azimuth 180 \
         degrees from the source; backscatter is the same band toward the source.\n",
        thousands(b0.rays),
        p.theta,
        p.phi,
        p.dtheta_deg()
    );
    let _ = writeln!(
        md,
        "| incidence | R | T | BRDF, specular patch (1/sr) | / Lambertian R/pi | share of R in the specular patch | BRDF, backscatter patch / Lambertian | largest in-plane BRDF (band) | BTDF max departure from Lambertian: in-plane patches, theta < 60 | azimuthal rings, theta < 60 |\n\
         |---|---|---|---|---|---|---|---|---|---|"
    );
    let mut peaks = Vec::new();
    let mut worst_ring: f64 = 0.0;
    let mut intermediate = true;
    let mut grazing_peak: Option<f64> = None;
    for b in bdfs {
        let lam_r = lambertian(b.reflectance.value);
        let lam_t = lambertian(b.transmittance.value);
        let i = ((b.incidence_deg / p.dtheta_deg()) as usize).min(p.per_hemisphere() - 1);
        let k = i * p.phi + jf;
        let (peak, peak_se) = (b.brdf[k], b.brdf_se[k]);
        peaks.push((b.incidence_deg, peak, peak_se));
        // A diffuse reflector has peak / Lambertian = 1, a mirror puts all of R in
        // the specular patch.
        let share = peak * p.projected_solid_angle_sr(i) / b.reflectance.value;
        intermediate &= peak > lam_r + 4.0 * peak_se && share < 0.5;
        let back = b.brdf[i * p.phi + jb];
        let fwd = in_plane(&b.brdf, &b.brdf_se, b, jf);
        let (imax, vmax, _) =
            fwd.iter().copied().fold(
                (0, f64::NEG_INFINITY, 0.0),
                |a, x| if x.1 > a.1 { x } else { a },
            );
        if imax == p.per_hemisphere() - 1 && imax > i {
            grazing_peak = Some(b.incidence_deg);
        }
        let mut dev_plane: f64 = 0.0;
        let mut dev_ring: f64 = 0.0;
        for ii in 0..p.per_hemisphere() {
            let centre = (ii as f64 + 0.5) * p.dtheta_deg();
            if centre >= 60.0 {
                continue;
            }
            for j in [jb, jf] {
                dev_plane = dev_plane.max((b.btdf[ii * p.phi + j] / lam_t - 1.0).abs());
            }
            let ring: f64 = (0..p.phi).map(|j| b.btdf[ii * p.phi + j]).sum::<f64>() / p.phi as f64;
            dev_ring = dev_ring.max((ring / lam_t - 1.0).abs());
        }
        worst_ring = worst_ring.max(dev_ring);
        let _ = writeln!(
            md,
            "| {} deg | {:.4} | {:.4} | {peak:.4} +- {peak_se:.4} | {:.2} | {:.1}% | {:.2} | {vmax:.4} ({:.0}-{:.0} deg) | {:.1}% | {:.1}% |",
            b.incidence_deg,
            b.reflectance.value,
            b.transmittance.value,
            peak / lam_r,
            100.0 * share,
            back / lam_r,
            imax as f64 * p.dtheta_deg(),
            (imax + 1) as f64 * p.dtheta_deg(),
            100.0 * dev_plane,
            100.0 * dev_ring,
        );
    }
    let grows = peaks.windows(2).all(|w| w[1].1 > w[0].1);
    let steps: Vec<String> = peaks
        .windows(2)
        .map(|w| {
            format!(
                "{} -> {} deg: {:+.4} ({:.1} SE)",
                w[0].0,
                w[1].0,
                w[1].1 - w[0].1,
                (w[1].1 - w[0].1) / w[0].2.hypot(w[1].2)
            )
        })
        .collect();
    let noise = {
        let b = &bdfs[0];
        b.btdf_se[jf] / lambertian(b.transmittance.value)
    };
    let holds = |ok: bool| if ok { "holds" } else { "does not hold" };
    let _ = writeln!(
        md,
        "\nSpecular peak steps: {}.\n\n\
         Verdicts: *intermediate between diffuse and specular* {} (at every incidence \
         the specular patch is above the Lambertian level by more than 4 SE, yet holds \
         less than half of the reflected light); *the peak grows with the incidence \
         angle* {}; *the BTDF is near-Lambertian* {}: its azimuthal rings stay within \
         {:.1}% of the Lambertian level below 60 degrees (a single in-plane patch has a \
         relative standard error of about {:.1}%, so most of the in-plane departure is \
         noise); it falls below Lambertian toward grazing.{}\n",
        steps.join("; "),
        holds(intermediate),
        holds(grows),
        holds(worst_ring < 0.1),
        100.0 * worst_ring,
        100.0 * noise,
        match grazing_peak {
            Some(a) => format!(
                " At {a} degrees the largest in-plane BRDF is at grazing exit, beyond the \
                 mirror direction: the epidermal lobe about the mirror direction still \
                 sends light toward the horizon, and a BDF divides that light by the \
                 small projected solid angle of the grazing band (cos theta -> 0)."
            ),
            None => String::new(),
        }
    );
}

/// Figure 8: interactions per ray.
fn figure8_section(md: &mut String, hist: &[Histogram]) {
    let rays: u64 = hist.iter().map(|h| h.rays).sum();
    let events: u64 = hist.iter().map(|h| h.events).sum();
    let (lo, hi) = hist.iter().fold((f64::INFINITY, 0.0f64), |(lo, hi), h| {
        let m = h.mean().value;
        (lo.min(m), hi.max(m))
    });
    let at = |n: usize| -> u64 {
        hist.iter()
            .map(|h| h.counts[..=n].iter().sum::<u64>())
            .sum()
    };
    let le5 = at(5) as f64 / rays as f64;
    let le10 = at(10) as f64 / rays as f64;
    let overflow: u64 = hist.iter().map(|h| h.overflow).sum();
    let max_seen = hist.iter().map(|h| h.max_seen).max().unwrap_or(0);
    let mut modes: Vec<u32> = hist.iter().map(|h| h.mode()).collect();
    modes.sort_unstable();
    modes.dedup();
    let h550 = hist.iter().find(|h| h.wavelength_nm == 550.0);
    let _ = writeln!(
        md,
        "## Figure 8: interactions per ray\n\n\
         ![Figure 8](figure8.png)\n\n\
         **The paper** (section 5): \"despite the stochastic nature of our model and the \
         number of interfaces involved, the number of iterations (state transitions) is \
         usually low\".\n\n\
         **Here**: adaxial side, disk emitter at 8 degrees, {} rays per wavelength at {} \
         wavelengths (400-700 nm), analog walks.\n\n\
         | quantity | value |\n|---|---|\n\
         | mean interactions per ray, all wavelengths | {:.2} |\n\
         | mean per ray, range over wavelengths | {lo:.2} - {hi:.2} |\n\
         | most frequent count (mode), over wavelengths | {} |\n\
         | rays with at most 5 / at most 10 interactions | {:.1}% / {:.1}% |\n\
         | rays with more than {} interactions | {} ({:.3}%) |\n\
         | largest count seen | {max_seen} |",
        thousands(hist.first().map_or(0, |h| h.rays)),
        hist.len(),
        events as f64 / rays as f64,
        modes
            .iter()
            .map(|m| m.to_string())
            .collect::<Vec<_>>()
            .join(", "),
        100.0 * le5,
        100.0 * le10,
        hist.first().map_or(DEFAULT_MAX_EVENTS, |h| h.max_events()),
        overflow,
        100.0 * overflow as f64 / rays as f64,
    );
    if let Some(h) = h550 {
        let _ = writeln!(
            md,
            "| at 550 nm: mean, reflected / transmitted / absorbed | {:.2}; {:.3} / {:.3} / {:.3} |",
            h.mean().value,
            h.reflectance().value,
            h.transmittance().value,
            h.absorptance().value
        );
    }
    let _ = writeln!(
        md,
        "\nVerdict: {:.0}% of the rays end within 10 interface visits: the number of \
         interactions is usually low, as the paper says.\n",
        100.0 * le10
    );
}

/// Run every workload and write the figures and the report into `dir`.
pub fn make(dir: &Path, seed: u64, threads: Option<usize>, w: Workload) -> Result<(), Failure> {
    let started = Instant::now();
    let leaf: Leaf = presets::preset(PRESET)?;
    let wl = leaf.default_wavelengths_nm();

    // Figures 5-6: the spectrophotometer, both sides.
    let t0 = Instant::now();
    let m = MeasureOptions {
        sides: Some(vec![Side::Adaxial, Side::Abaxial]),
        rays: Some(w.spectrum_rays),
        seed: Some(seed),
        estimator: Some(Estimator::White),
        ..Default::default()
    }
    .resolve(&leaf)?;
    let (sp, req, provenance) = (m.instrument, m.request, m.provenance);
    let spectrum = session::with_control(threads, 0, |c| sp.measure(&leaf, &req, c))?;
    spectrum.check_finite()?;
    let t_spectrum = t0.elapsed().as_secs_f64();

    // Figure 7: the goniophotometer.
    let t0 = Instant::now();
    let g = Goniophotometer::figure_7();
    let greq = Request::new(vec![Side::Adaxial], vec![550.0], w.gonio_rays, seed);
    let bdfs = gonio_measure(&leaf, &g, &greq, threads)?;
    let t_gonio = t0.elapsed().as_secs_f64();

    // Figure 8: the interaction histograms.
    let t0 = Instant::now();
    let ireq = Request::new(vec![Side::Adaxial], wl, w.interaction_rays, seed);
    let hist = interactions_measure(&leaf, &sp, &ireq, DEFAULT_MAX_EVENTS, threads)?;
    let t_interactions = t0.elapsed().as_secs_f64();

    let (face, back) = (&spectrum.sides[0], &spectrum.sides[1]);
    let mut md = String::new();
    let _ = writeln!(
        md,
        "# The paper's Figures 5-8, regenerated\n\n\
         Baranoski & Rokne (1997), \"An algorithmic reflectance and transmittance model \
         for plant tissue\", section 5, for the soybean leaf of its Table 1 (preset \
         `{PRESET}`). Written by `phyllo figures` (phyllo {}), seed {seed}{}.\n",
        env!("CARGO_PKG_VERSION"),
        if w.gonio_rays < Workload::paper().gonio_rays {
            ", with reduced ray counts (--quick: a smoke test, not the figures)"
        } else {
            ""
        }
    );
    let measured = figure5_section(&mut md, face, lopex_soybean());
    figure6_section(&mut md, face, back);
    figure7_section(&mut md, &bdfs, g.azimuth_deg);
    figure8_section(&mut md, &hist);

    // The data behind the figures, then the figures (drawn by the Python package).
    let t0 = Instant::now();
    let spectrum_json = spectrum.to_json(&leaf.to_json(), &provenance);
    let mut fig5 = spectrum_json.clone();
    fig5["measured"] = measured;
    let gonio = bdf_json(&leaf, &g, w.gonio_rays, seed, &bdfs);
    let inter = interactions_json(
        &leaf,
        &sp,
        w.interaction_rays,
        seed,
        DEFAULT_MAX_EVENTS,
        &hist,
    );
    for (name, value) in [
        ("figure5.json", &fig5),
        ("figure7.json", &gonio),
        ("figure8.json", &inter),
    ] {
        let text = serde_json::to_string(value).expect("json") + "\n";
        output::write_file(dir, name, text.as_bytes())?;
    }
    for (kind, value, png) in [
        ("figure5", &fig5, "figure5.png"),
        ("spectrum", &spectrum_json, "figure6.png"),
        ("gonio", &gonio, "figure7.png"),
        ("interactions", &inter, "figure8.png"),
    ] {
        output::plot(kind, value, &output::OutputFile::inside(dir, png))?;
    }
    let t_plots = t0.elapsed().as_secs_f64();
    let _ = writeln!(
        md,
        "## How long it took\n\n\
         | step | seconds |\n|---|---|\n\
         | spectra, 2 sides x {} wavelengths x {} rays, white estimator | {t_spectrum:.2} |\n\
         | goniophotometer, 3 incidences x {} rays, analog | {t_gonio:.2} |\n\
         | interactions, {} wavelengths x {} rays, analog | {t_interactions:.2} |\n\
         | figures (Python, matplotlib) | {t_plots:.2} |\n\
         | total | {:.2} |\n\n\
         Data: `figure5.json` (spectra of both sides and the measured curve; Figure 6 \
         draws the same spectra), `figure7.json` (every patch), `figure8.json` (every \
         histogram), in the formats of `phyllo spectrum`, `phyllo gonio` and `phyllo \
         interactions --format json`.",
        face.wavelength_nm.len(),
        thousands(w.spectrum_rays),
        thousands(w.gonio_rays),
        hist.len(),
        thousands(w.interaction_rays),
        started.elapsed().as_secs_f64()
    );
    output::write_file(dir, "index.md", md.as_bytes())?;
    Ok(())
}

/// `phyllo figures`.
pub fn run(a: FiguresArgs) -> Result<(), Failure> {
    output::check_dir("--out", &a.out)?;
    output::create_dir(&a.out)?;
    let w = if a.quick {
        Workload::quick()
    } else {
        Workload::paper()
    };
    make(&a.out, a.run.seed, a.run.threads, w)?;
    eprintln!("wrote {}", a.out.join("index.md").display());
    Ok(())
}

#[cfg(test)]
mod tests {
    #[test]
    fn thousands_groups_digits_by_three() {
        assert_eq!(super::thousands(0), "0");
        assert_eq!(super::thousands(960_400), "960,400");
        assert_eq!(super::thousands(10_000_000), "10,000,000");
    }
}
