//! The CLI contract: outputs, and one clear line + exit 2 + no file for bad input.

use crate::common::{assert_refused, phyllo, stderr, stdout};

const SOY: &str = "model = \"abm97\"\neta_c = 1.6\nob = 5.0\neta_m = 1.41\nchlorophyll_ug_cm2 = 43.62\nmesophyll_thickness_cm = 0.0072\neta_a = 1.42\n";

#[test]
fn csv_has_the_contract_columns_and_a_row_per_side_and_wavelength() {
    let o = phyllo(&[
        "spectrum",
        "--preset",
        "soybean-1997",
        "--side",
        "both",
        "--wavelengths",
        "400:700:100",
        "--rays",
        "2000",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = stdout(&o);
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(
        lines[0],
        "side,wavelength_nm,reflectance,reflectance_se,transmittance,transmittance_se,absorptance,absorptance_se"
    );
    assert_eq!(lines.len(), 1 + 2 * 4);
    assert!(lines[1].starts_with("adaxial,400,"));
    assert!(lines[5].starts_with("abaxial,400,"));
    for l in &lines[1..] {
        let v: Vec<f64> = l.split(',').skip(1).map(|x| x.parse().unwrap()).collect();
        assert!((v[1] + v[3] + v[5] - 1.0).abs() < 1e-12, "{l}");
    }
}

#[test]
fn json_has_leaf_instrument_and_results() {
    let o = phyllo(&[
        "spectrum",
        "--preset",
        "soybean-1997",
        "--wavelengths",
        "450,550",
        "--rays",
        "1000",
        "--format",
        "json",
        "--source",
        "collimated",
        "--incidence",
        "30",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["leaf"]["model"], "abm97");
    assert_eq!(v["leaf"]["eta_c"], 1.6);
    assert_eq!(v["instrument"]["source"], "collimated");
    assert_eq!(v["instrument"]["incidence_deg"], 30.0);
    let r = &v["results"][0];
    assert_eq!(r["side"], "adaxial");
    for key in [
        "wavelength_nm",
        "reflectance",
        "reflectance_se",
        "transmittance",
        "transmittance_se",
        "absorptance",
    ] {
        assert_eq!(r[key].as_array().unwrap().len(), 2, "{key}");
    }
}

#[test]
fn a_leaf_file_equals_its_preset_and_threads_do_not_change_results() {
    let dir = tempfile::tempdir().unwrap();
    let f = dir.path().join("soy.toml");
    std::fs::write(&f, SOY).unwrap();
    let common = ["--wavelengths", "500,600", "--rays", "30000", "--seed", "9"];
    let mut a = vec!["spectrum", "--leaf", f.to_str().unwrap(), "--threads", "1"];
    a.extend(common);
    let mut b = vec!["spectrum", "--preset", "soybean-1997", "--threads", "2"];
    b.extend(common);
    let (oa, ob) = (phyllo(&a), phyllo(&b));
    assert!(oa.status.success() && ob.status.success());
    assert_eq!(stdout(&oa), stdout(&ob));
}

#[test]
fn out_file_is_written_and_reported() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("s.csv");
    let o = phyllo(&[
        "spectrum",
        "--preset",
        "soybean-1997",
        "--wavelengths",
        "550",
        "--rays",
        "100",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success());
    assert!(stdout(&o).is_empty());
    assert!(stderr(&o).contains("wrote"));
    assert!(std::fs::read_to_string(&out).unwrap().starts_with("side,"));
}

#[test]
fn bad_command_line_values_are_refused_with_one_line() {
    let base = ["spectrum", "--preset", "soybean-1997"];
    let cases: &[(&[&str], &str)] = &[
        (&["--rays", "0"], "rays"),
        (&["--rays", "-5"], "rays"),
        (&["--rays", "many"], "rays"),
        (&["--tolerance", "0"], "tolerance"),
        (&["--tolerance", "-0.1"], "tolerance"),
        (&["--incidence", "90"], "incidence"),
        (&["--incidence", "-1"], "incidence"),
        (&["--incidence", "nan"], "incidence"),
        (&["--wavelengths", "350:700:5"], "wavelength"),
        (&["--wavelengths", "2501"], "wavelength"),
        (&["--wavelengths", "nan"], "wavelength"),
        (&["--wavelengths", "400:700:0"], "wavelengths"),
        (&["--threads", "0"], "threads"),
        (&["--side", "top"], "side"),
        (&["--source", "laser"], "source"),
    ];
    for (extra, field) in cases {
        let mut a = base.to_vec();
        a.extend_from_slice(extra);
        assert_refused(&a, field);
    }
    assert_refused(&["spectrum", "--preset", "oak"], "oak");
    assert_refused(&["spectrum"], "preset");
}

#[test]
fn bad_leaf_files_are_refused_with_one_line() {
    let dir = tempfile::tempdir().unwrap();
    let cases: Vec<(String, &str)> = vec![
        (SOY.replace("eta_m = 1.41", "eta_m = 0.9"), "eta_m"),
        (SOY.replace("eta_c = 1.6", "eta_c = nan"), "eta_c"),
        (SOY.replace("ob = 5.0", "ob = -1.0"), "ob"),
        (
            SOY.replace(
                "mesophyll_thickness_cm = 0.0072",
                "mesophyll_thickness_cm = 0.0",
            ),
            "mesophyll_thickness_cm",
        ),
        (
            SOY.replace(
                "mesophyll_thickness_cm = 0.0072",
                "mesophyll_thickness_cm = -0.01",
            ),
            "mesophyll_thickness_cm",
        ),
        (
            SOY.replace("chlorophyll_ug_cm2 = 43.62", "chlorophyll_ug_cm2 = -3"),
            "chlorophyll_ug_cm2",
        ),
        (
            format!("{SOY}carotenoids_ug_cm2 = -1.0\n"),
            "carotenoids_ug_cm2",
        ),
        (format!("{SOY}leaf_colour = 3\n"), "leaf_colour"),
        (SOY.replace("\"abm97\"", "\"prospect\""), "prospect"),
        (SOY.replace("eta_c = 1.6", "eta_c = = 1.6"), "line 2"),
        (SOY.replace("eta_c = 1.6\n", ""), "eta_c"),
        (
            format!("{SOY}chlorophyll_sac = \"leaf\"\n"),
            "chlorophyll_sac",
        ),
    ];
    for (i, (text, field)) in cases.iter().enumerate() {
        let f = dir.path().join(format!("bad{i}.toml"));
        std::fs::write(&f, text).unwrap();
        assert_refused(
            &["spectrum", "--leaf", f.to_str().unwrap(), "--rays", "10"],
            field,
        );
    }
    assert_refused(&["spectrum", "--leaf", "/nonexistent/leaf.toml"], "leaf");
}

#[test]
fn presets_lists_the_soybean_leaf_with_its_source() {
    let o = phyllo(&["presets"]);
    assert!(o.status.success());
    let t = stdout(&o);
    assert!(
        t.contains("soybean-1997,abm97,") && t.contains("Table 1"),
        "{t}"
    );
}

#[test]
fn help_explains_units() {
    let o = phyllo(&["spectrum", "--help"]);
    assert!(o.status.success());
    let t = stdout(&o);
    for unit in ["nm", "degrees", "rays"] {
        assert!(t.contains(unit), "help should mention {unit}");
    }
}
