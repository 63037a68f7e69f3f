//! `phyllo bench`: the benchmarks, written as Markdown (BENCHMARKS.md) with the machine
//! and the date, so that a regression shows in a diff. Timings on shared machines are
//! noisy: compare variants only as ratios measured in the same run.

use crate::{output, Failure};
use clap::Args;
use phyllo_core::measurement::rays_for_tolerance;
use phyllo_core::{presets, Control, Request, Side, Source, Spectrophotometer, Spectrum};
use std::path::PathBuf;
use std::time::Instant;

#[derive(Args, Debug)]
pub struct BenchArgs {
    /// Write the report to FILE (e.g. BENCHMARKS.md) instead of standard output.
    #[arg(long, value_name = "FILE")]
    out: Option<PathBuf>,
    /// Fewer rays (a smoke test of the benchmark itself, not a measurement).
    #[arg(long)]
    quick: bool,
    /// Run only these sections (comma-separated): engine, spectrum, white, gonio, abm,
    /// exact, bsdf, render. Default: all.
    #[arg(long, value_name = "SECTIONS", value_delimiter = ',')]
    only: Vec<String>,
}

/// Every section of the report, in order.
pub const SECTIONS: [&str; 8] = [
    "engine", "spectrum", "white", "gonio", "abm", "exact", "bsdf", "render",
];

/// Days since 1970-01-01 to a civil date (H. Hinnant's algorithm).
fn civil_date(days: i64) -> (i64, u32, u32) {
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = (doy - (153 * mp + 2) / 5 + 1) as u32;
    let m = if mp < 10 { mp + 3 } else { mp - 9 } as u32;
    (yoe + era * 400 + i64::from(m <= 2), m, d)
}

fn today() -> String {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs() as i64)
        .unwrap_or(0);
    let (y, m, d) = civil_date(secs.div_euclid(86_400));
    format!("{y:04}-{m:02}-{d:02}")
}

fn cpu_model() -> String {
    std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split(':').nth(1))
                .map(|m| m.trim().to_string())
        })
        .unwrap_or_else(|| "unknown CPU".into())
}

fn cores() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

fn timed(
    wavelengths: Vec<f64>,
    sides: Vec<Side>,
    rays: u64,
    threads: Option<usize>,
) -> Result<(Spectrum, f64), Failure> {
    let leaf = presets::preset("soybean-1997")?;
    let sp = Spectrophotometer::new(Source::Disk, 8.0)?;
    let req = Request::new(sides, wavelengths, rays, 1);
    let control = Control {
        threads,
        ..Default::default()
    };
    let t0 = Instant::now();
    let s = sp.measure(&leaf, &req, &control)?;
    Ok((s, t0.elapsed().as_secs_f64()))
}

/// The generated part of the report starts and ends with these lines; whatever the file
/// holds after the end (benchmarks written by other tools, notes written by hand) is
/// kept when `--out` rewrites it.
const BEGIN: &str = "<!-- phyllo bench: the part down to its end marker is rewritten by `phyllo bench --out BENCHMARKS.md` -->";
const END: &str = "<!-- phyllo bench: end -->";

/// The markers around section `name`.
fn markers(name: &str) -> (String, String) {
    (
        format!("<!-- phyllo bench: {name} -->"),
        format!("<!-- phyllo bench: /{name} -->"),
    )
}

/// Run the benchmarks of `only` (all when empty): their sections by name.
fn run_sections(quick: bool, only: &[String]) -> Result<Vec<(&'static str, String)>, Failure> {
    if let Some(bad) = only.iter().find(|o| !SECTIONS.contains(&o.as_str())) {
        return Err(
            phyllo_core::Error::invalid("only", format!("{bad:?}"), &SECTIONS.join(", ")).into(),
        );
    }
    let mut out = vec![];
    for name in SECTIONS {
        if !(only.is_empty() || only.iter().any(|o| o == name)) {
            continue;
        }
        let text = match name {
            "engine" => engine_section(quick)?,
            "spectrum" => spectrum_section(quick)?,
            "white" => white_section(quick)?,
            "gonio" => gonio_section(quick)?,
            "abm" => crate::bench_abm::section(quick)?,
            "exact" => crate::bench_exact::section(quick)?,
            "bsdf" => crate::bench_bsdf::section(quick)?,
            _ => crate::bench_bsdf::render_section(quick)?,
        };
        // Each section says when and where it was measured: `--only` reruns some.
        let stamp = format!(
            "\n_Measured {}{}, {} cores, {}._\n",
            today(),
            if quick {
                " with --quick (not a measurement)"
            } else {
                ""
            },
            cores(),
            cpu_model()
        );
        out.push((name, format!("{}{stamp}", text.trim_end())));
    }
    Ok(out)
}

/// The report: the sections just run, and from `previous` (the file being rewritten)
/// the sections not rerun and everything after the generated part.
pub fn assemble(fresh: &[(&str, String)], previous: Option<&str>) -> String {
    let previous = previous.filter(|p| p.contains(BEGIN) && p.contains(END));
    let old_section = |name: &str| -> Option<String> {
        let text = previous?;
        let (open, close) = markers(name);
        let from = text.find(&open)? + open.len();
        let to = from + text[from..].find(&close)?;
        Some(text[from..to].trim().to_string())
    };
    let mut md = format!(
        "{BEGIN}\n# Benchmarks\n\nWritten by `phyllo bench --out BENCHMARKS.md` (`--only \
         SECTIONS` reruns some); each section gives its date and machine. Shared, noisy \
         machines: compare variants as ratios within one run.\n"
    );
    for name in SECTIONS {
        let text = fresh
            .iter()
            .find(|(n, _)| *n == name)
            .map(|(_, t)| t.trim().to_string())
            .or_else(|| old_section(name));
        if let Some(text) = text {
            let (open, close) = markers(name);
            md.push_str(&format!("\n{open}\n{text}\n{close}\n"));
        }
    }
    md.push_str(END);
    md.push('\n');
    if let Some(text) = previous {
        let rest = &text[text.find(END).unwrap() + END.len()..];
        md.push_str(rest.strip_prefix('\n').unwrap_or(rest));
    }
    md
}

/// The analog engine: rays/s and interface events/s, one thread and all cores.
fn engine_section(quick: bool) -> Result<String, Failure> {
    let scale = if quick { 0.02 } else { 1.0 };
    let mut md = String::new();
    md.push_str("## Analog engine\n\n");
    md.push_str("soybean-1997, adaxial, disk emitter at 8 degrees, 550 nm, analog estimator.\n\n");
    md.push_str("| threads | rays | seconds | rays/s | interface events/s | events/s per core | events per ray |\n|---|---|---|---|---|---|---|\n");
    let rays = (4_000_000.0 * scale) as u64;
    for threads in [1, cores()] {
        let (s, dt) = timed(vec![550.0], vec![Side::Adaxial], rays, Some(threads))?;
        let ev = s.total_events() as f64;
        md.push_str(&format!(
            "| {threads} | {} | {dt:.3} | {:.3e} | {:.3e} | {:.3e} | {:.3} |\n",
            s.total_rays(),
            s.total_rays() as f64 / dt,
            ev / dt,
            ev / dt / threads as f64,
            ev / s.total_rays() as f64
        ));
    }
    md.push_str("\nGoal: at least 1.5e7 interface events per second per core.\n\n");
    Ok(md)
}

/// The paper's spectrum at the default tolerance.
fn spectrum_section(quick: bool) -> Result<String, Failure> {
    let mut md = String::new();
    md.push_str("## Soybean spectrum at the default tolerance\n\n");
    let n = if quick {
        20_000
    } else {
        rays_for_tolerance(0.001)?
    };
    let wl: Vec<f64> = (0..=60).map(|i| 400.0 + 5.0 * i as f64).collect();
    let (s, dt) = timed(wl.clone(), vec![Side::Adaxial, Side::Abaxial], n, None)?;
    md.push_str(&format!(
        "`phyllo spectrum --preset soybean-1997 --side both --estimator analog --rays {n}` \
         (400-700 nm every 5 nm, 61 wavelengths x 2 sides x {n} rays, the paper's fixed \
         worst case): **{dt:.2} s** on {} threads ({:.3e} rays/s, {:.3e} events/s). Goal: \
         under 15 s on 2 cores.\n\n",
        cores(),
        s.total_rays() as f64 / dt,
        s.total_events() as f64 / dt
    ));
    let leaf = presets::preset("soybean-1997")?;
    let sp = Spectrophotometer::new(Source::Disk, 8.0)?;
    let tol = if quick { 0.01 } else { 0.001 };
    for est in [
        phyllo_core::Estimator::Analog,
        phyllo_core::Estimator::White,
    ] {
        let req = Request::new(vec![Side::Adaxial, Side::Abaxial], wl.clone(), 1, 1)
            .with_estimator(est)
            .with_tolerance(tol)?;
        let t0 = Instant::now();
        sp.measure(&leaf, &req, &Control::default())?;
        md.push_str(&format!(
            "The same with adaptive precision `--tolerance {tol} --estimator {}`: **{:.2} s**.\n",
            est.name(),
            t0.elapsed().as_secs_f64()
        ));
    }
    md.push_str(
        "\n(`phyllo spectrum`'s default is the white estimator with `--tolerance 0.001`.)\n\n",
    );
    Ok(md)
}

/// `phyllo bench`.
pub fn run(a: BenchArgs) -> Result<(), Failure> {
    let files = output::check_all(&[("--out", a.out.as_deref(), None)])?;
    let fresh = run_sections(a.quick, &a.only)?;
    // A report being rewritten keeps what it holds besides the sections rerun.
    let previous = a.out.as_ref().and_then(|p| std::fs::read_to_string(p).ok());
    output::emit(&assemble(&fresh, previous.as_deref()), files[0].as_ref())
}

/// The goniophotometer section: the paper's Figure 7 workload, 3 incidence
/// angles x 10^7 rays at 550 nm on a 20 x 40 collector, analog, on all cores.
pub fn gonio_section(quick: bool) -> Result<String, Failure> {
    use phyllo_core::Goniophotometer;
    let rays: u64 = if quick { 200_000 } else { 10_000_000 };
    let leaf = presets::preset("soybean-1997")?;
    let g = Goniophotometer::figure_7();
    let req = Request::new(vec![Side::Adaxial], vec![550.0], rays, 1);
    let t0 = Instant::now();
    let bdfs = g.measure(&leaf, &req, &Control::default())?;
    let dt = t0.elapsed().as_secs_f64();
    let walks: u64 = bdfs.iter().map(|b| b.rays).sum();
    let events: u64 = bdfs.iter().map(|b| b.events).sum();
    Ok(format!(
        "\n## Goniophotometer, the paper's Figure 7\n\n\
         `phyllo gonio --preset soybean-1997 --incidence 15,30,45 --wavelength 550 \
         --patches 20x40 --rays {rays}` (collimated, analog, 3 x {rays} rays): \
         **{dt:.2} s** on {} threads ({:.3e} rays/s, {:.3e} events/s, {:.2} events per \
         ray). Goal: under 10 s on 2 cores.\n",
        cores(),
        walks as f64 / dt,
        events as f64 / dt,
        events as f64 / walks as f64
    ))
}

/// The path-reuse section: the soybean spectrum at 1 nm, both sides, to
/// +-0.001 at 95%, white against analog side by side, and path-set re-evaluation.
pub fn white_section(quick: bool) -> Result<String, Failure> {
    use phyllo_core::pathset::PathSet;
    use phyllo_core::Estimator;
    let leaf = presets::preset("soybean-1997")?;
    let sp = Spectrophotometer::new(Source::Disk, 8.0)?;
    let step = if quick { 20.0 } else { 1.0 };
    let n = (300.0 / step) as usize;
    let wl: Vec<f64> = (0..=n).map(|i| 400.0 + step * i as f64).collect();
    let tol = if quick { 0.01 } else { 0.001 };
    let both = vec![Side::Adaxial, Side::Abaxial];
    let mut rows = String::new();
    let mut times = vec![];
    for (est, one_ray) in [
        (Estimator::White, false),
        (Estimator::Analog, false),
        (Estimator::Analog, true),
        (Estimator::White, true),
    ] {
        let req = Request::new(both.clone(), wl.clone(), 1, 1)
            .with_estimator(est)
            .with_tolerance(tol)?;
        let t0 = Instant::now();
        let s = if one_ray && est == Estimator::White {
            sp.measure_white_one_ray(&leaf, &req, req.roulette, &Control::default())?
        } else if one_ray {
            sp.measure_analog_one_ray(&leaf, &req, &Control::default())?
        } else {
            sp.measure(&leaf, &req, &Control::default())?
        };
        let dt = t0.elapsed().as_secs_f64();
        let worst = s
            .sides
            .iter()
            .flat_map(|x| x.reflectance_se.iter().chain(&x.transmittance_se))
            .fold(0.0f64, |a, &b| a.max(b));
        let rays: u64 = s.sides.iter().flat_map(|x| x.rays.iter()).sum();
        rows.push_str(&format!(
            "| {}{} | {dt:.3} | {} | {rays} | {:.5} |\n",
            est.name(),
            if one_ray { " (one-ray walk)" } else { "" },
            s.total_rays(),
            1.96 * worst
        ));
        times.push(dt);
    }
    let mut md = String::from("## Path reuse: a whole spectrum from one set of walks\n\n");
    md.push_str(&format!(
        "`phyllo spectrum --preset soybean-1997 --side both --wavelengths 400:700:{step}` \
         ({} wavelengths x 2 sides), adaptive precision to +-{tol} at 95% \
         (`--tolerance {tol}`), {} threads.\n\n",
        wl.len(),
        cores()
    ));
    md.push_str("| estimator | seconds | walks | rays behind the values | largest 1.96 se |\n|---|---|---|---|---|\n");
    md.push_str(&rows);
    md.push_str(&format!(
        "\nwhite is **{:.0}x** faster than analog with the one-ray walk at the same precision \
         (goal: >= 50x, and under 1 s; the goal was set against the one-ray walk), and \
         {:.0}x faster than analog in lanes (the SIMD walk, {:.1}x the one-ray walk \
         here). The white walks in lanes are {:.1}x their one-ray walk ({:?}). Goal for \
         the white row: under 0.25 s on 2 cores.\n\n",
        times[2] / times[0],
        times[1] / times[0],
        times[2] / times[1],
        times[3] / times[0],
        phyllo_core::lanes::Isa::best()
    ));
    // Re-evaluating a path set for a new pigment content.
    let rays = if quick { 20_000 } else { 1_000_000 };
    let paths = PathSet::walk(
        &leaf,
        &sp,
        &Request::new(both, wl.clone(), rays, 1),
        &Control::default(),
    )?;
    let mut other = phyllo_core::models::abm97::Abm97::soybean_1997();
    other.chlorophyll_ug_cm2 = 30.0;
    let other = phyllo_core::Leaf::Abm97(other);
    let reps = 20;
    let t0 = Instant::now();
    for _ in 0..reps {
        paths.spectrum(&other, &wl)?;
    }
    let per = t0.elapsed().as_secs_f64() / reps as f64;
    md.push_str(&format!(
        "Path set of {rays} rays per side (both sides): re-evaluating {} wavelengths for a \
         new chlorophyll content takes **{:.2} ms** (mean of {reps}; goal: under 10 ms).\n\n",
        wl.len(),
        per * 1e3
    ));
    Ok(md)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn civil_date_of_known_days() {
        assert_eq!(civil_date(0), (1970, 1, 1));
        assert_eq!(civil_date(20_801), (2026, 12, 14));
    }

    #[test]
    fn a_rewrite_keeps_the_sections_not_rerun_and_what_follows_the_generated_part() {
        let first = assemble(
            &[
                ("engine", "## Engine\n\nold engine".into()),
                ("abm", "## ABM\n\nold abm".into()),
            ],
            None,
        );
        let with_notes = format!("{first}\n## Inversion\n\nwritten by another tool\n");
        let second = assemble(&[("abm", "## ABM\n\nnew abm".into())], Some(&with_notes));
        assert!(second.contains("old engine"), "{second}");
        assert!(
            second.contains("new abm") && !second.contains("old abm"),
            "{second}"
        );
        assert!(
            second.ends_with("## Inversion\n\nwritten by another tool\n"),
            "{second}"
        );
        // Sections stay in their order; a third rewrite changes nothing.
        assert!(second.find("old engine") < second.find("new abm"));
        assert_eq!(assemble(&[], Some(&second)), second);
        // A file without the markers is replaced, not spliced.
        assert!(!assemble(&[], Some("# something else\n")).contains("something else"));
    }
}
