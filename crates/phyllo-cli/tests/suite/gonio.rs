//! The contracts of `phyllo gonio`, `phyllo interactions` and `phyllo figures`:
//! outputs, and one clear line + exit 2 + no file for bad input.

use crate::common::{assert_refused, phyllo, stderr, stdout};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const SOY: &[&str] = &["--preset", "soybean-1997"];

fn gonio(extra: &[&str]) -> Output {
    let mut a = vec!["gonio"];
    a.extend_from_slice(SOY);
    a.extend_from_slice(extra);
    phyllo(&a)
}

#[test]
fn gonio_csv_has_a_row_per_patch_and_adds_up_to_the_json_totals() {
    let common = ["--rays", "20000", "--incidence", "15,45", "--seed", "3"];
    let o = gonio(&common);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = stdout(&o);
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(
        lines[0],
        "incidence_deg,side,wavelength_nm,hemisphere,theta_lo_deg,theta_hi_deg,phi_lo_deg,phi_hi_deg,bdf,bdf_se"
    );
    assert_eq!(lines.len(), 1 + 2 * 2 * 10 * 40);
    assert!(lines[1].starts_with("15,adaxial,550,reflection,0,9,-4.5,4.5,"));
    assert!(lines[401].starts_with("15,adaxial,550,transmission,0,9,"));
    assert!(lines[801].starts_with("45,adaxial,550,reflection,"));
    // sum bdf * Omega over a hemisphere = the JSON's reflectance / transmittance.
    let mut json_args = common.to_vec();
    json_args.extend(["--format", "json"]);
    let v: serde_json::Value = serde_json::from_slice(&gonio(&json_args).stdout).unwrap();
    for (k, result) in v["results"].as_array().unwrap().iter().enumerate() {
        for (h, key) in [(0, "reflectance"), (1, "transmittance")] {
            let start = 1 + k * 800 + h * 400;
            let total: f64 = lines[start..start + 400]
                .iter()
                .map(|l| {
                    let c: Vec<f64> = l.split(',').skip(4).map(|x| x.parse().unwrap()).collect();
                    let (t1, t2) = (c[0].to_radians(), c[1].to_radians());
                    let dphi = (c[3] - c[2]).to_radians();
                    c[4] * (t2.sin().powi(2) - t1.sin().powi(2)) / 2.0 * dphi
                })
                .sum();
            let expect = result[key].as_f64().unwrap();
            assert!((total - expect).abs() < 1e-9, "{key}: {total} vs {expect}");
        }
    }
}

#[test]
fn gonio_json_has_the_contract_keys_and_shapes() {
    let o = gonio(&[
        "--rays",
        "5000",
        "--incidence",
        "30",
        "--patches",
        "8x12",
        "--side",
        "both",
        "--wavelength",
        "450,650",
        "--format",
        "json",
        "--source",
        "disk",
        "--azimuth",
        "30",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["leaf"]["model"], "abm97");
    let inst = &v["instrument"];
    assert_eq!(inst["name"], "goniophotometer");
    assert_eq!(inst["source"], "disk");
    assert_eq!(inst["patches"], serde_json::json!([8, 12]));
    assert_eq!(inst["azimuth_deg"], 30.0);
    let results = v["results"].as_array().unwrap();
    assert_eq!(results.len(), 4);
    assert_eq!(results[0]["side"], "adaxial");
    assert_eq!(results[1]["wavelength_nm"], 650.0);
    assert_eq!(results[2]["side"], "abaxial");
    for r in results {
        assert_eq!(r["incidence_deg"], 30.0);
        assert_eq!(r["theta_edges_deg"].as_array().unwrap().len(), 5);
        assert_eq!(r["phi_edges_deg"].as_array().unwrap().len(), 13);
        for key in ["brdf", "brdf_se", "btdf", "btdf_se"] {
            let rows = r[key].as_array().unwrap();
            assert_eq!(rows.len(), 4, "{key}");
            assert!(rows.iter().all(|row| row.as_array().unwrap().len() == 12));
        }
        let (rr, t, a) = (
            r["reflectance"].as_f64().unwrap(),
            r["transmittance"].as_f64().unwrap(),
            r["absorptance"].as_f64().unwrap(),
        );
        assert!((rr + t + a - 1.0).abs() < 1e-12);
    }
}

#[test]
fn gonio_threads_do_not_change_results() {
    let common = ["--rays", "40000", "--incidence", "20", "--seed", "5"];
    let mut a = common.to_vec();
    a.extend(["--threads", "1"]);
    let mut b = common.to_vec();
    b.extend(["--threads", "2"]);
    let (oa, ob) = (gonio(&a), gonio(&b));
    assert!(oa.status.success() && ob.status.success());
    assert_eq!(stdout(&oa), stdout(&ob));
}

#[test]
fn bad_gonio_values_are_refused_with_one_line() {
    let cases: &[(&[&str], &str)] = &[
        (&["--patches", "0x40"], "patches"),
        (&["--patches", "21x40"], "patches"),
        (&["--patches", "20x0"], "patches"),
        (&["--patches", "20x"], "patches"),
        (&["--patches", "x40"], "patches"),
        (&["--patches", "twenty"], "patches"),
        (&["--wavelength", "300"], "wavelength"),
        (&["--wavelength", "2600"], "wavelength"),
        (&["--wavelength", "nan"], "wavelength"),
        (&["--incidence", "90"], "incidence"),
        (&["--incidence", "15,95"], "incidence"),
        (&["--incidence", "-1"], "incidence"),
        (&["--incidence", "15,"], "incidence"),
        (&["--rays", "0"], "rays"),
        (&["--rays", "-3"], "rays"),
        (&["--azimuth", "nan"], "azimuth"),
        (&["--threads", "0"], "threads"),
        (&["--side", "top"], "side"),
        (&["--source", "laser"], "source"),
    ];
    for (extra, field) in cases {
        let mut a = vec!["gonio"];
        a.extend_from_slice(SOY);
        a.extend_from_slice(extra);
        assert_refused(&a, field);
    }
    assert_refused(&["gonio", "--preset", "oak"], "oak");
    assert_refused(&["gonio"], "preset");
    // A plot into a missing directory is refused before any work.
    let mut a = vec!["gonio"];
    a.extend_from_slice(SOY);
    a.extend(["--plot", "/nonexistent/dir/x.png"]);
    assert_refused(&a, "does not exist");
}

fn interactions(extra: &[&str]) -> Output {
    let mut a = vec!["interactions"];
    a.extend_from_slice(SOY);
    a.extend_from_slice(extra);
    phyllo(&a)
}

#[test]
fn interactions_csv_and_json_count_every_ray() {
    let o = interactions(&[
        "--wavelengths",
        "450,550",
        "--side",
        "both",
        "--max-events",
        "20",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = stdout(&o);
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), 1 + 4);
    let head: Vec<&str> = lines[0].split(',').collect();
    assert_eq!(
        &head[..13],
        &[
            "side",
            "wavelength_nm",
            "rays",
            "mean",
            "mean_se",
            "mode",
            "max_seen",
            "reflected",
            "reflected_se",
            "transmitted",
            "transmitted_se",
            "absorbed",
            "absorbed_se"
        ]
    );
    assert_eq!(head[13], "n_0");
    assert_eq!(*head.last().unwrap(), "n_over_20");
    assert_eq!(head.len(), 13 + 21 + 1);
    for l in &lines[1..] {
        let c: Vec<&str> = l.split(',').collect();
        let counts: u64 = c[13..].iter().map(|x| x.parse::<u64>().unwrap()).sum();
        assert_eq!(counts, 10_000, "{l}");
        let shares: f64 = [7, 9, 11]
            .iter()
            .map(|&k| c[k].parse::<f64>().unwrap())
            .sum();
        assert!((shares - 1.0).abs() < 1e-12);
    }
    assert!(lines[3].starts_with("abaxial,450,10000,"));
    let o = interactions(&["--wavelengths", "550", "--format", "json", "--rays", "3000"]);
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["instrument"]["max_events"], 50);
    let r = &v["results"][0];
    let n: u64 = r["counts"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_u64().unwrap())
        .sum::<u64>()
        + r["overflow"].as_u64().unwrap();
    assert_eq!(n, 3000);
    assert_eq!(r["counts"].as_array().unwrap().len(), 51);
}

#[test]
fn bad_interactions_values_are_refused_with_one_line() {
    let cases: &[(&[&str], &str)] = &[
        (&["--max-events", "0"], "--max-events"),
        (&["--max-events", "-1"], "--max-events"),
        (&["--max-events", "2000000"], "--max-events"),
        (&["--rays", "0"], "rays"),
        (&["--wavelengths", "350:700:5"], "wavelength"),
        (&["--incidence", "90"], "incidence"),
        (&["--side", "top"], "side"),
    ];
    for (extra, field) in cases {
        let mut a = vec!["interactions"];
        a.extend_from_slice(SOY);
        a.extend_from_slice(extra);
        assert_refused(&a, field);
    }
}

#[test]
fn figures_into_a_missing_parent_are_refused() {
    let o = phyllo(&["figures", "--out", "/nonexistent/parent/figs"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert_eq!(stderr(&o).lines().count(), 1);
    assert!(!Path::new("/nonexistent/parent/figs").exists());
}

/// The project's virtual environment's Python, if it has phyllo and matplotlib.
fn plotting_python() -> Option<PathBuf> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let py = root.join(".venv/bin/python");
    let ok = Command::new(&py)
        .args(["-c", "import phyllo.plot, matplotlib"])
        .output()
        .is_ok_and(|o| o.status.success());
    ok.then_some(py)
}

#[test]
fn figures_quick_writes_every_figure_and_the_report() {
    let Some(py) = plotting_python() else {
        eprintln!("skipped: no Python with phyllo and matplotlib in .venv");
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("figs");
    let o = Command::new(env!("CARGO_BIN_EXE_phyllo"))
        .args(["figures", "--quick", "--out", out.to_str().unwrap()])
        .env("PHYLLO_PYTHON", &py)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    for f in [
        "figure5.png",
        "figure6.png",
        "figure7.png",
        "figure8.png",
        "figure5.json",
        "figure7.json",
        "figure8.json",
        "index.md",
    ] {
        let p = out.join(f);
        assert!(p.is_file(), "{f} missing");
        if f.ends_with(".png") {
            assert!(std::fs::read(&p).unwrap().starts_with(b"\x89PNG"));
        }
    }
    let md = std::fs::read_to_string(out.join("index.md")).unwrap();
    for needle in [
        "Figure 5",
        "RMS difference",
        "Figure 6",
        "Figure 7",
        "Lambertian",
        "Figure 8",
        "--quick",
        "figure7.png",
    ] {
        assert!(md.contains(needle), "index.md lacks {needle:?}");
    }
}
