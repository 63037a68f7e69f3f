//! The BSDF benchmark: samples per second through the batch API
//! ([`LeafBsdf::sample_batch`], the call the Python `Bsdf.sample` and the Mitsuba
//! plugin make), `abm97` soybean with 4 wavelengths per sample, and the table's
//! `eval`/`pdf` batches.

use crate::Failure;
use phyllo_core::bsdf::{
    default_table_wavelengths_nm, BsdfTable, LeafBsdf, SampleBatch, DEFAULT_INCIDENCE_DEG,
    DEFAULT_PATCHES, DEFAULT_TABLE_RAYS_WHITE,
};
use phyllo_core::rng::{stream, uniform};
use phyllo_core::{presets, Control};
use std::time::Instant;

/// The goal: samples per second on 2 cores, `abm97`, 4 wavelengths per sample (the
/// AVX2 path).
pub const GOAL_SAMPLES_PER_S: f64 = 1e7;

/// Renderer-like queries: `wi` uniform over both hemispheres (cosine-weighted about
/// each normal), 4 wavelengths per query by a hero wavelength uniform in 400-700 nm
/// and 3 rotations of it by 75 nm (Mitsuba's and pbrt's stratified scheme).
pub fn queries(n: usize, seed: u64) -> (Vec<[f64; 3]>, Vec<f64>) {
    let mut rng = stream(seed, &[0x51]);
    let mut wi = Vec::with_capacity(n);
    let mut lam = Vec::with_capacity(4 * n);
    for _ in 0..n {
        let (u1, u2, u3) = (uniform(&mut rng), uniform(&mut rng), uniform(&mut rng));
        let r = u1.sqrt();
        let phi = std::f64::consts::TAU * u2;
        let z = (1.0 - u1).sqrt();
        wi.push([r * phi.cos(), r * phi.sin(), if u3 < 0.5 { z } else { -z }]);
        let h = 300.0 * uniform(&mut rng);
        for j in 0..4 {
            lam.push(400.0 + (h + 75.0 * j as f64) % 300.0);
        }
    }
    (wi, lam)
}

/// The benchmark section, as Markdown.
pub fn section(quick: bool) -> Result<String, Failure> {
    let n: usize = if quick { 50_000 } else { 2_000_000 };
    let leaf = presets::preset("soybean-1997")?;
    let bsdf = LeafBsdf::new(&leaf)?;
    let (wi, lam) = queries(n, 1);
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let mut md = format!(
        "\n## The leaf as a BSDF\n\n\
         The BSDF's batch sampler (`LeafBsdf::sample_batch`, which `phyllo.Bsdf.sample` and \
         the Mitsuba plugin call, and `sample_batch_into`), soybean-1997 (`abm97`), {n} renderer-like queries (`wi` cosine-distributed over \
         both sides, 4 wavelengths per sample from a hero wavelength in 400-700 nm), \
         roulette on, best of 3 calls: into the same output batch, as a renderer's loop \
         of wavefronts (`sample_batch_into`), and into a fresh one every call \
         (`sample_batch`). Goal: at least {GOAL_SAMPLES_PER_S:.0e} samples/s on 2 \
         cores.\n\n\
         | call | threads | seconds | samples/s |\n|---|---|---|---|\n"
    );
    let mut threads: Vec<usize> = vec![cores];
    if cores > 1 {
        threads.push(1);
    }
    let isa = phyllo_core::lanes::Isa::best();
    for &t in &threads {
        let control = Control {
            threads: Some(t),
            ..Default::default()
        };
        // A renderer's loop: one wavefront after another into the same batch
        // (`sample_batch_into`). One untimed call sizes it (and starts the thread
        // pool); the best of three timed ones counts.
        let mut out = SampleBatch::default();
        bsdf.sample_batch_into(&wi, &lam, 4, 0, None, true, &control, &mut out)?;
        let mut dt = f64::INFINITY;
        for seed in 1..=3 {
            let t0 = Instant::now();
            bsdf.sample_batch_into(&wi, &lam, 4, seed, None, true, &control, &mut out)?;
            dt = dt.min(t0.elapsed().as_secs_f64());
            std::hint::black_box(&out);
        }
        md.push_str(&format!(
            "| `sample` ({isa:?} lanes), into the same batch | {t} | {dt:.3} | **{:.3e}** |\n",
            n as f64 / dt
        ));
    }
    // A fresh batch every call (`sample_batch`, and the Python `Bsdf.sample`): the
    // kernel maps and zeroes its pages on first write (huge pages where it can).
    let control = Control {
        threads: Some(cores),
        ..Default::default()
    };
    let mut dt = f64::INFINITY;
    for seed in 1..=3 {
        let t0 = Instant::now();
        let b = bsdf.sample_batch(&wi, &lam, 4, seed, None, true, &control)?;
        dt = dt.min(t0.elapsed().as_secs_f64());
        std::hint::black_box(&b);
    }
    md.push_str(&format!(
        "| `sample` ({isa:?} lanes), a fresh batch | {cores} | {dt:.3} | **{:.3e}** |\n",
        n as f64 / dt
    ));
    // The one-ray sampler beside it, on all cores.
    let control = Control {
        threads: Some(cores),
        ..Default::default()
    };
    let t0 = Instant::now();
    let b = bsdf.sample_batch_one_ray(&wi, &lam, 4, 1, None, true, &control)?;
    let dt = t0.elapsed().as_secs_f64();
    std::hint::black_box(&b);
    md.push_str(&format!(
        "| `sample`, one ray at a time | {cores} | {dt:.3} | {:.3e} |\n",
        n as f64 / dt
    ));
    let rays = if quick {
        5_000
    } else {
        DEFAULT_TABLE_RAYS_WHITE
    };
    let wl = default_table_wavelengths_nm(&leaf);
    let t0 = Instant::now();
    let table = BsdfTable::build(
        &leaf,
        &wl,
        &DEFAULT_INCIDENCE_DEG,
        DEFAULT_PATCHES,
        rays,
        0,
        &Control::default(),
    )?;
    let build = t0.elapsed().as_secs_f64();
    let wo: Vec<[f64; 3]> = wi.iter().rev().copied().collect();
    let t0 = Instant::now();
    let f = table.eval_batch(&wi, &wo, &lam, 4)?;
    let dt_eval = t0.elapsed().as_secs_f64();
    std::hint::black_box(&f);
    let t0 = Instant::now();
    let p = table.pdf_batch(&wi, &wo)?;
    let dt_pdf = t0.elapsed().as_secs_f64();
    std::hint::black_box(&p);
    md.push_str(&format!(
        "| `eval` (table) | {cores} | {dt_eval:.3} | {:.3e} |\n\
         | `pdf` (table) | {cores} | {dt_pdf:.3} | {:.3e} |\n\n\
         Building the default table (the first `eval`/`pdf`: {} wavelengths x {} incidences \
         x 2 sides, {} x {} patches, {rays} walks per side and incidence, normalised to the \
         exact solver): {build:.2} s.\n",
        n as f64 / dt_eval,
        n as f64 / dt_pdf,
        wl.len(),
        DEFAULT_INCIDENCE_DEG.len(),
        DEFAULT_PATCHES.theta,
        DEFAULT_PATCHES.phi,
    ));
    Ok(md)
}

/// The demo render's time: `phyllo render --preset soybean-1997` at its
/// default preview quality, through the Python package (Mitsuba 3).
pub fn render_section(quick: bool) -> Result<String, Failure> {
    let py = crate::output::python();
    let dir = tempfile::tempdir()
        .map_err(|e| Failure::Runtime(format!("cannot create a temporary folder: {e}")))?;
    let png = dir.path().join("leaf.png");
    let mut cmd = std::process::Command::new(&py);
    cmd.args(["-m", "phyllo.render", "--preset", "soybean-1997", "--out"])
        .arg(&png);
    if quick {
        cmd.args(["--spp", "4", "--resolution", "64x48"]);
    }
    let t0 = Instant::now();
    let out = cmd.output();
    let dt = t0.elapsed().as_secs_f64();
    let mut md = String::from("\n## Demo render\n\n");
    match out {
        Ok(o) if o.status.success() => {
            let said = String::from_utf8_lossy(&o.stdout);
            let last = said
                .lines()
                .filter(|l| !l.trim().is_empty())
                .collect::<Vec<_>>()
                .join("; ");
            md.push_str(&format!(
                "`phyllo render --preset soybean-1997 --out leaf.png`{} (default preview \
                 quality, Mitsuba 3; the whole command, Python start-up and the BSDF \
                 table included): **{dt:.1} s** on {} cores. Goal: under a minute on 2 \
                 cores. It said: {last}\n",
                if quick {
                    " --spp 4 --resolution 64x48"
                } else {
                    ""
                },
                std::thread::available_parallelism().map_or(1, |n| n.get()),
            ));
        }
        Ok(o) => {
            let err = String::from_utf8_lossy(&o.stderr);
            let last = err
                .lines()
                .rev()
                .find(|l| !l.trim().is_empty())
                .unwrap_or("");
            md.push_str(&format!("Not measured: the render failed ({last}).\n"));
        }
        Err(e) => md.push_str(&format!(
            "Not measured: cannot run {} ({e}).\n",
            py.display()
        )),
    }
    Ok(md)
}
