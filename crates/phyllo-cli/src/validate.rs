//! `phyllo validate --out DIR`: the ABM-U corn leaf (`corn-0141`, the reference
//! program's test case) against its measured LOPEX93 spectra (0141 reflectance, 0142
//! transmittance), 400-2500 nm every 5 nm, with the RMS difference per spectral region.
//! Writes `abm-validation.md` (the tables), `abm-validation.json` (the data) and
//! `abm-validation.png` (drawn by the Python package: `python -m phyllo.plot validation`).
//!
//! The measurement: adaxial side toward the light at 8 degrees, in an integrating
//! sphere. The model: adaxial, 8 degrees, analog estimator, with two sources: a
//! collimated beam (what the authors' reference program uses: the primary comparison)
//! and the paper's disk emitter (rays spread about +-15 degrees around 8).

use crate::args::{parse_rays, RunArgs};
use crate::{output, Failure};
use clap::Args;
use phyllo_core::data::lopex_0141_0142;
use phyllo_core::measured::MeasuredSpectrum;
use phyllo_core::measurement::SideSpectrum;
use phyllo_core::{presets, Control, Request, Side, Source, Spectrophotometer};
use serde_json::{json, Value};
use std::fmt::Write as _;
use std::path::PathBuf;
use std::time::Instant;

/// The leaf validated.
pub const PRESET: &str = "corn-0141";

/// Nominal incidence of the LOPEX93 measurements, degrees.
pub const INCIDENCE_DEG: f64 = 8.0;

/// Spectral regions: `[lo, hi)` nm, the last one closed.
pub const REGIONS: [(&str, f64, f64); 3] = [
    ("visible", 400.0, 700.0),
    ("near infrared", 700.0, 1300.0),
    ("short-wave infrared", 1300.0, 2500.0),
];

#[derive(Args, Debug)]
pub struct ValidateArgs {
    /// Directory to write abm-validation.md, .json and .png into; created if missing
    /// (its parent must exist).
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
    /// Rays per wavelength and source (integer >= 1).
    #[arg(long, value_name = "N", default_value = "100000", value_parser = parse_rays, allow_hyphen_values = true)]
    rays: u64,
    #[command(flatten)]
    run: RunArgs,
    /// Do not draw abm-validation.png (no Python needed).
    #[arg(long)]
    no_plot: bool,
}

/// Root-mean-square difference and mean difference (model - measured) over one region.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RegionStats {
    /// Number of wavelengths in the region.
    pub points: usize,
    /// RMS of the reflectance difference.
    pub rms_r: f64,
    /// RMS of the transmittance difference.
    pub rms_t: f64,
    /// Mean reflectance difference (bias).
    pub bias_r: f64,
    /// Mean transmittance difference.
    pub bias_t: f64,
}

fn in_region(w: f64, lo: f64, hi: f64) -> bool {
    w >= lo && (w < hi || (hi == 2500.0 && w <= hi))
}

/// The statistics of `model` against `measured` in `[lo, hi)`.
pub fn region_stats(
    model: &SideSpectrum,
    measured: &MeasuredSpectrum,
    lo: f64,
    hi: f64,
) -> RegionStats {
    let mut s = RegionStats {
        points: 0,
        rms_r: 0.0,
        rms_t: 0.0,
        bias_r: 0.0,
        bias_t: 0.0,
    };
    for (i, &w) in model.wavelength_nm.iter().enumerate() {
        if !in_region(w, lo, hi) {
            continue;
        }
        let (r, t) = measured.at(w).expect("LOPEX covers 400-2500 nm");
        let (dr, dt) = (model.reflectance[i] - r, model.transmittance[i] - t);
        s.points += 1;
        s.rms_r += dr * dr;
        s.rms_t += dt * dt;
        s.bias_r += dr;
        s.bias_t += dt;
    }
    let n = s.points.max(1) as f64;
    RegionStats {
        points: s.points,
        rms_r: (s.rms_r / n).sqrt(),
        rms_t: (s.rms_t / n).sqrt(),
        bias_r: s.bias_r / n,
        bias_t: s.bias_t / n,
    }
}

fn side_json(label: &str, s: &SideSpectrum) -> Value {
    json!({
        "label": label,
        "wavelength_nm": s.wavelength_nm,
        "reflectance": s.reflectance,
        "reflectance_se": s.reflectance_se,
        "transmittance": s.transmittance,
        "transmittance_se": s.transmittance_se,
    })
}

/// Measure, compare and write the report into `dir`; returns the Markdown.
fn make(a: &ValidateArgs) -> Result<String, Failure> {
    let leaf = presets::preset(PRESET)?;
    let measured = lopex_0141_0142();
    let wavelengths = leaf.default_wavelengths_nm();
    let control = Control {
        threads: a.run.threads,
        cancel: Some(crate::session::stop_flag()),
        ..Default::default()
    };
    let sources = [
        (Source::Collimated, "collimated (as the reference program)"),
        (Source::Disk, "disk emitter (the paper's)"),
    ];
    let mut runs = Vec::new();
    for (source, label) in sources {
        let sp = Spectrophotometer::new(source, INCIDENCE_DEG)?;
        let req = Request::new(vec![Side::Adaxial], wavelengths.clone(), a.rays, a.run.seed);
        let t0 = Instant::now();
        let s = sp.measure(&leaf, &req, &control)?;
        runs.push((
            source,
            label,
            s.sides[0].clone(),
            t0.elapsed().as_secs_f64(),
        ));
    }

    let mut md = String::new();
    let _ = writeln!(
        md,
        "# ABM-U against LOPEX93: the corn leaf `{PRESET}`\n\n\
         Written by `phyllo validate --out DIR --rays {} --seed {}`.\n\n\
         **Model**: `{PRESET}` (the reference program's sample `lopex_0141_0142.json`, run \
         as ABM-U), adaxial side toward the light at {INCIDENCE_DEG} degrees, \
         {} wavelengths 400-2500 nm every 5 nm, {} rays per wavelength, analog estimator. \
         **Measured**: {} ({}).\n\n\
         The measurement used an integrating sphere at 8 degrees; the authors' reference \
         program (and so its published comparison) uses a collimated beam, which is the \
         primary comparison here; the paper's disk emitter (rays within about 15 degrees \
         of the nominal direction) is shown beside it. Differences are model minus \
         measured; RMS over the 5-nm points of each region (the visible is 400-695 nm, \
         the near infrared 700-1295 nm, the short-wave infrared 1300-2500 nm). With \
         {} rays a value's Monte Carlo standard error is at most {:.4}.\n",
        a.rays,
        a.run.seed,
        wavelengths.len(),
        a.rays,
        measured.name,
        measured.provenance,
        a.rays,
        0.5 / (a.rays as f64).sqrt(),
    );
    md.push_str(
        "| source | region | points | RMS R | RMS T | mean diff. R | mean diff. T |\n\
         |---|---|---|---|---|---|---|\n",
    );
    let mut regions_json = Vec::new();
    for (_, label, s, _) in &runs {
        for (name, lo, hi) in REGIONS {
            let st = region_stats(s, measured, lo, hi);
            let _ = writeln!(
                md,
                "| {label} | {name} ({lo}-{hi} nm) | {} | {:.4} | {:.4} | {:+.4} | {:+.4} |",
                st.points, st.rms_r, st.rms_t, st.bias_r, st.bias_t
            );
            regions_json.push(json!({
                "source": label, "region": name, "lo_nm": lo, "hi_nm": hi,
                "points": st.points, "rms_r": st.rms_r, "rms_t": st.rms_t,
                "bias_r": st.bias_r, "bias_t": st.bias_t,
            }));
        }
        let all = region_stats(s, measured, 400.0, 2500.0);
        let _ = writeln!(
            md,
            "| {label} | all (400-2500 nm) | {} | {:.4} | {:.4} | {:+.4} | {:+.4} |",
            all.points, all.rms_r, all.rms_t, all.bias_r, all.bias_t
        );
    }
    md.push_str(
        "\nAt a few wavelengths (collimated; +- one standard error):\n\n\
         | nm | R model | R measured | T model | T measured |\n|---|---|---|---|---|\n",
    );
    let coll = &runs[0].2;
    for w in [
        450.0, 550.0, 680.0, 800.0, 1100.0, 1450.0, 1650.0, 1940.0, 2200.0,
    ] {
        if let Some(i) = coll.wavelength_nm.iter().position(|&x| x == w) {
            let (r, t) = measured.at(w).expect("in range");
            let _ = writeln!(
                md,
                "| {w} | {:.4} +- {:.4} | {r:.4} | {:.4} +- {:.4} | {t:.4} |",
                coll.reflectance[i],
                coll.reflectance_se[i],
                coll.transmittance[i],
                coll.transmittance_se[i]
            );
        }
    }
    let _ = writeln!(
        md,
        "\n![ABM-U corn-0141 against LOPEX93 0141/0142](abm-validation.png)\n"
    );
    let _ = writeln!(
        md,
        "Run time: {}.",
        runs.iter()
            .map(|(_, label, _, dt)| format!("{label} {dt:.1} s"))
            .collect::<Vec<_>>()
            .join(", ")
    );

    let data = json!({
        "title": format!("ABM-U {PRESET} against {}", measured.name),
        "leaf": leaf.to_json(),
        "instrument": {"name": "spectrophotometer", "side": "adaxial",
                       "incidence_deg": INCIDENCE_DEG, "rays": a.rays, "seed": a.run.seed,
                       "estimator": "analog"},
        "measured": {
            "label": measured.name,
            "wavelength_nm": measured.wavelength_nm,
            "reflectance": measured.reflectance,
            "transmittance": measured.transmittance,
        },
        "models": runs.iter().map(|(_, label, s, _)| side_json(&format!("ABM-U, {label}"), s)).collect::<Vec<_>>(),
        "regions": regions_json,
    });
    output::write_file(
        &a.out,
        "abm-validation.json",
        (serde_json::to_string_pretty(&data).expect("json") + "\n").as_bytes(),
    )?;
    output::write_file(&a.out, "abm-validation.md", md.as_bytes())?;
    if !a.no_plot {
        output::plot(
            "validation",
            &data,
            &output::OutputFile::inside(&a.out, "abm-validation.png"),
        )?;
    }
    Ok(md)
}

/// `phyllo validate`.
pub fn run(a: ValidateArgs) -> Result<(), Failure> {
    output::check_dir("--out", &a.out)?;
    output::create_dir(&a.out)?;
    make(&a)?;
    eprintln!("wrote {}", a.out.join("abm-validation.md").display());
    Ok(())
}
