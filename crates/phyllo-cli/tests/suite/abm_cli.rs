//! The CLI for ABM-B and ABM-U: presets, leaf files, the reference's JSON
//! sample files with --model, the default 400-2500 nm grid, bad input (one line, exit
//! 2, no file) and `phyllo validate`.

use crate::common::{assert_refused, phyllo, stderr, stdout};
use std::path::{Path, PathBuf};
use std::process::Command;

fn sample(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../phyllo-core/data/npsg/samples")
        .join(name)
}

const SOY: &str = "model = \"abmb\"\nthickness_m = 1.66e-4\nmesophyll_fraction = 0.5\n\
chlorophyll_a_g_cm3 = 0.0039775\nchlorophyll_b_g_cm3 = 0.0011613\ncarotenoids_g_cm3 = 0.0011323\n\
protein_g_cm3 = 0.0787059\ncellulose_g_cm3 = 0.0377565\nlignin_g_cm3 = 0.0107441\n\
cuticle_undulations = 5.0\nepidermis_cell_caps = 5.0\npalisade_cell_caps = 1.0\n\
spongy_cell_caps = 5.0\n";

#[test]
fn default_grid_is_400_to_2500_nm_every_5_nm() {
    for preset in ["corn-0141", "soybean-0219"] {
        let o = phyllo(&["spectrum", "--preset", preset, "--rays", "50"]);
        assert!(o.status.success(), "{}", stderr(&o));
        let text = stdout(&o);
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines.len(), 1 + 421, "{preset}");
        assert!(lines[1].starts_with("adaxial,400,"));
        assert!(lines[421].starts_with("adaxial,2500,"));
        for l in &lines[1..] {
            let v: Vec<f64> = l.split(',').skip(1).map(|x| x.parse().unwrap()).collect();
            assert!((v[1] + v[3] + v[5] - 1.0).abs() < 1e-12, "{l}");
        }
    }
}

#[test]
fn sample_files_with_model_equal_the_presets() {
    let common = [
        "--wavelengths",
        "550,1450",
        "--rays",
        "20000",
        "--side",
        "both",
    ];
    for (file, model, preset) in [
        ("lopex_0141_0142.json", "abmu", "corn-0141"),
        ("lopex_0219_0220.json", "abmb", "soybean-0219"),
    ] {
        let f = sample(file);
        let mut a = vec!["spectrum", "--leaf", f.to_str().unwrap(), "--model", model];
        a.extend(common);
        let mut b = vec!["spectrum", "--preset", preset];
        b.extend(common);
        let (oa, ob) = (phyllo(&a), phyllo(&b));
        assert!(oa.status.success(), "{}", stderr(&oa));
        assert_eq!(stdout(&oa), stdout(&ob), "{file}");
    }
}

#[test]
fn a_toml_leaf_file_equals_its_preset_and_json_names_the_model() {
    let dir = tempfile::tempdir().unwrap();
    let f = dir.path().join("soy.toml");
    std::fs::write(&f, SOY).unwrap();
    let common = ["--wavelengths", "800", "--rays", "5000", "--format", "json"];
    let mut a = vec!["spectrum", "--leaf", f.to_str().unwrap()];
    a.extend(common);
    let mut b = vec!["spectrum", "--preset", "soybean-0219"];
    b.extend(common);
    let (oa, ob) = (phyllo(&a), phyllo(&b));
    assert!(oa.status.success(), "{}", stderr(&oa));
    assert_eq!(stdout(&oa), stdout(&ob));
    let v: serde_json::Value = serde_json::from_slice(&oa.stdout).unwrap();
    assert_eq!(v["leaf"]["model"], "abmb");
    assert_eq!(v["leaf"]["palisade_cell_caps"], 1.0);
    assert_eq!(v["leaf"]["sieve"], true);
}

#[test]
fn presets_lists_both_leaves_with_their_sample_files() {
    let o = phyllo(&["presets"]);
    assert!(o.status.success());
    let t = stdout(&o);
    assert!(
        t.contains("corn-0141,abmu,") && t.contains("lopex_0141_0142.json"),
        "{t}"
    );
    assert!(
        t.contains("soybean-0219,abmb,") && t.contains("lopex_0219_0220.json"),
        "{t}"
    );
}

#[test]
fn path_reuse_is_refused_for_wavelength_dependent_indices() {
    assert_refused(
        &[
            "spectrum",
            "--preset",
            "soybean-0219",
            "--estimator",
            "white",
        ],
        "estimator",
    );
}

#[test]
fn bad_input_is_refused_with_one_line() {
    let soy = sample("lopex_0219_0220.json");
    let soy = soy.to_str().unwrap();
    assert_refused(&["spectrum", "--leaf", soy], "--model");
    assert_refused(&["spectrum", "--leaf", soy, "--model", "abm97"], "model");
    assert_refused(
        &["spectrum", "--preset", "soybean-0219", "--model", "abmb"],
        "--model",
    );
    assert_refused(
        &[
            "spectrum",
            "--preset",
            "soybean-0219",
            "--wavelengths",
            "2501",
        ],
        "wavelength",
    );
    assert_refused(
        &[
            "spectrum",
            "--preset",
            "corn-0141",
            "--wavelengths",
            "395:500:5",
        ],
        "wavelength",
    );
    let dir = tempfile::tempdir().unwrap();
    let cases: Vec<(String, &str)> = vec![
        (
            SOY.replace("mesophyll_fraction = 0.5", "mesophyll_fraction = 0"),
            "mesophyll_fraction",
        ),
        (
            SOY.replace("mesophyll_fraction = 0.5", "mesophyll_fraction = 1.01"),
            "mesophyll_fraction",
        ),
        (
            SOY.replace("protein_g_cm3 = 0.0787059", "protein_g_cm3 = -0.01"),
            "protein_g_cm3",
        ),
        (
            SOY.replace("thickness_m = 1.66e-4", "thickness_m = -1e-4"),
            "thickness_m",
        ),
        (
            SOY.replace("spongy_cell_caps = 5.0", "spongy_cell_caps = nan"),
            "spongy_cell_caps",
        ),
        (SOY.replace("\"abmb\"", "\"abmu\""), "palisade_cell_caps"),
        (
            format!("{SOY}chlorophyll_ug_cm2 = 40\n"),
            "chlorophyll_ug_cm2",
        ),
    ];
    for (i, (text, field)) in cases.iter().enumerate() {
        let f = dir.path().join(format!("bad{i}.toml"));
        std::fs::write(&f, text).unwrap();
        assert_refused(&["spectrum", "--leaf", f.to_str().unwrap()], field);
    }
    // A TOML file with --model, and a bad value in a sample file (named by its key).
    let f = dir.path().join("soy.toml");
    std::fs::write(&f, SOY).unwrap();
    assert_refused(
        &["spectrum", "--leaf", f.to_str().unwrap(), "--model", "abmb"],
        "--model",
    );
    let text = std::fs::read_to_string(sample("lopex_0219_0220.json")).unwrap();
    let f = dir.path().join("bad.json");
    std::fs::write(
        &f,
        text.replace("\"mesophyllFraction\": 0.5", "\"mesophyllFraction\": 2"),
    )
    .unwrap();
    assert_refused(
        &["spectrum", "--leaf", f.to_str().unwrap(), "--model", "abmb"],
        "mesophyllFraction",
    );
}

#[test]
fn validate_writes_the_report() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("v");
    let mut args = vec![
        "validate",
        "--out",
        out.to_str().unwrap(),
        "--rays",
        "300",
        "--seed",
        "4",
    ];
    // Draw the PNG when the project's virtual environment is there.
    let py = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../.venv/bin/python");
    let plot = py.exists();
    if !plot {
        args.push("--no-plot");
    }
    let o = Command::new(env!("CARGO_BIN_EXE_phyllo"))
        .args(&args)
        .env("PHYLLO_PYTHON", &py)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let md = std::fs::read_to_string(out.join("abm-validation.md")).unwrap();
    for region in ["visible", "near infrared", "short-wave infrared", "RMS R"] {
        assert!(md.contains(region), "{region}");
    }
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("abm-validation.json")).unwrap())
            .unwrap();
    assert_eq!(v["models"].as_array().unwrap().len(), 2);
    assert_eq!(v["regions"].as_array().unwrap().len(), 6);
    assert_eq!(
        v["measured"]["wavelength_nm"].as_array().unwrap().len(),
        2101
    );
    if plot {
        let png = std::fs::read(out.join("abm-validation.png")).unwrap();
        assert_eq!(&png[1..4], b"PNG");
    }
}
