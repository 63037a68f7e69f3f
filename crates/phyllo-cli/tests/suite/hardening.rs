//! Bounded work for any input, outputs that never damage what is there, and signals
//! that end a run at once: each row of the project's hostile-input report, as a test.
//! Every file lives in a temporary directory (device nodes and FIFOs are made there,
//! never touched in /dev).

use crate::common::{assert_refused, phyllo, stderr};
use std::os::unix::fs::{FileTypeExt, PermissionsExt};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

const QUICK: [&str; 6] = [
    "spectrum",
    "--preset",
    "soybean-1997",
    "--wavelengths",
    "550",
    "--rays",
];

fn quick(extra: &[&str]) -> std::process::Output {
    let mut a: Vec<&str> = QUICK.to_vec();
    a.push("2000");
    a.extend_from_slice(extra);
    phyllo(&a)
}

#[test]
fn absurd_work_is_refused_with_one_line_before_any_allocation() {
    let cases: &[(&[&str], &str)] = &[
        (&["--rays", "18446744073709551615"], "--rays"),
        (&["--rays", "1000000000000000"], "--rays"),
        (&["--threads", "99999999999"], "--threads"),
        (&["--threads", "10000"], "--threads"),
        (&["--tolerance", "1e-9"], "--tolerance"),
        (&["--tolerance", "5e-324"], "--tolerance"),
        (&["--wavelengths", "400:700:1e-300"], "--wavelengths"),
        (&["--seed", "-1"], "--seed"),
        (&["--seed", "abc"], "--seed"),
        (&["--seed", "18446744073709551616"], "--seed"),
        (&["--grid", "7", "--estimator", "exact"], "--grid"),
        (
            &["--estimator", "exact", "--tolerance", "0.01"],
            "--tolerance",
        ),
        (&["--estimator", "analog", "--no-roulette"], "--no-roulette"),
        (&["--estimator", "exact", "--no-roulette"], "--no-roulette"),
    ];
    for (extra, field) in cases {
        let mut a = vec!["spectrum", "--preset", "soybean-1997"];
        a.extend_from_slice(extra);
        assert_refused(&a, field);
    }
    // Where the value says what is allowed, the message does too.
    let o = phyllo(&["spectrum", "--preset", "soybean-1997", "--seed", "-1"]);
    assert!(stderr(&o).contains("2^64 - 1"), "{}", stderr(&o));
    let o = phyllo(&[
        "spectrum",
        "--preset",
        "soybean-1997",
        "--estimator",
        "exact",
        "--grid",
        "10",
    ]);
    assert!(stderr(&o).contains("multiple of 4"), "{}", stderr(&o));
}

#[test]
fn bad_values_are_echoed_short_and_named_by_the_users_key() {
    let long = "x".repeat(100_000);
    let o = phyllo(&["spectrum", "--preset", &long]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).len() < 300, "{} bytes", stderr(&o).len());
    let dir = tempfile::tempdir().unwrap();
    for (key, value) in [
        ("chlorophyll_ug_cm2", "1e308"),
        ("mesophyll_thickness_cm", "5e-324"),
        ("eta_m", "1e200"),
        ("eta_a", "1e308"),
        ("eta_c", "1e30"),
        ("ob", "1e30"),
    ] {
        let text =
            "model = \"abm97\"\neta_c = 1.6\nob = 5.0\neta_m = 1.41\nchlorophyll_ug_cm2 = 43.62\n\
             mesophyll_thickness_cm = 0.0072\neta_a = 1.42\n"
                .lines()
                .map(|l| {
                    if l.starts_with(&format!("{key} =")) {
                        format!("{key} = {value}")
                    } else {
                        l.to_string()
                    }
                })
                .collect::<Vec<_>>()
                .join("\n");
        let path = dir.path().join("leaf.toml");
        std::fs::write(&path, text).unwrap();
        let o = phyllo(&[
            "spectrum",
            "--leaf",
            path.to_str().unwrap(),
            "--estimator",
            "exact",
        ]);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{key}: {err}");
        assert!(err.contains(key) && !err.contains("stack."), "{key}: {err}");
        assert!(err.len() < 200, "{key}: {err}");
    }
}

#[test]
fn devices_and_fifos_are_written_in_place_never_replaced() {
    let dir = tempfile::tempdir().unwrap();
    // A character device like /dev/null, made here (needs root; skipped otherwise).
    let null = dir.path().join("null");
    let made = Command::new("mknod")
        .args([null.to_str().unwrap(), "c", "1", "3"])
        .status()
        .is_ok_and(|s| s.success());
    if made {
        let o = quick(&["--out", null.to_str().unwrap()]);
        assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
        assert!(std::fs::metadata(&null)
            .unwrap()
            .file_type()
            .is_char_device());
    }
    // A FIFO: its reader gets the whole CSV.
    let fifo = dir.path().join("fifo");
    assert!(Command::new("mkfifo")
        .arg(&fifo)
        .status()
        .unwrap()
        .success());
    let reader = {
        let f = fifo.clone();
        std::thread::spawn(move || std::fs::read_to_string(f).unwrap())
    };
    let o = quick(&["--out", fifo.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let got = reader.join().unwrap();
    assert!(
        got.starts_with("side,wavelength_nm") && got.lines().count() == 2,
        "{got:?}"
    );
    assert!(std::fs::metadata(&fifo).unwrap().file_type().is_fifo());
}

#[test]
fn symlinks_are_followed_and_modes_kept() {
    let dir = tempfile::tempdir().unwrap();
    let target = dir.path().join("target.csv");
    std::fs::write(&target, "old\n").unwrap();
    std::fs::set_permissions(&target, std::fs::Permissions::from_mode(0o600)).unwrap();
    let link = dir.path().join("link.csv");
    std::os::unix::fs::symlink("target.csv", &link).unwrap();
    let o = quick(&["--out", link.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(std::fs::symlink_metadata(&link)
        .unwrap()
        .file_type()
        .is_symlink());
    assert!(std::fs::read_to_string(&target)
        .unwrap()
        .starts_with("side,"));
    let mode = std::fs::metadata(&target).unwrap().permissions().mode() & 0o777;
    assert_eq!(mode, 0o600);
    // No temporary file is left beside it.
    let names: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(names.len(), 2, "{names:?}");
}

#[test]
fn every_output_path_is_checked_before_the_work() {
    let dir = tempfile::tempdir().unwrap();
    let p = |n: &str| dir.path().join(n).to_str().unwrap().to_string();
    std::fs::create_dir(dir.path().join("sub")).unwrap();
    let cases: Vec<(Vec<String>, &str)> = vec![
        (
            vec!["--out".into(), p("a.csv"), "--plot".into(), p("sub")],
            "--plot",
        ),
        (
            vec!["--out".into(), p("a.csv"), "--plot".into(), p("p.txt")],
            "--plot",
        ),
        (
            vec!["--out".into(), p("x.png"), "--plot".into(), p("x.png")],
            "--plot",
        ),
        (vec!["--out".into(), p("sub")], "--out"),
        (vec!["--out".into(), p("missing/a.csv")], "--out"),
    ];
    for (extra, field) in cases {
        let extra: Vec<&str> = extra.iter().map(String::as_str).collect();
        let o = quick(&extra);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{extra:?}: {err}");
        assert!(
            err.contains(field) && err.lines().count() == 1,
            "{extra:?}: {err}"
        );
        assert!(!dir.path().join("a.csv").exists() && !dir.path().join("x.png").exists());
    }
    // A directory command refuses a file where its directory should be.
    let file = dir.path().join("file");
    std::fs::write(&file, "x").unwrap();
    for cmd in ["figures", "validate"] {
        let o = phyllo(&[cmd, "--out", file.to_str().unwrap()]);
        assert_eq!(o.status.code(), Some(2), "{cmd}: {}", stderr(&o));
        assert_eq!(std::fs::read_to_string(&file).unwrap(), "x");
    }
}

/// Start `args`, send `signal` after `after`, and return (exit code, stderr, seconds
/// from the signal to the exit).
fn signalled(args: &[&str], signal: i32, after: Duration) -> (Option<i32>, String, f64) {
    let child = Command::new(env!("CARGO_BIN_EXE_phyllo"))
        .args(args)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(after);
    let pid = child.id().to_string();
    let sig = format!("-{signal}");
    Command::new("kill")
        .args([sig.as_str(), pid.as_str()])
        .status()
        .unwrap();
    let t0 = Instant::now();
    let out = child.wait_with_output().unwrap();
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
        t0.elapsed().as_secs_f64(),
    )
}

#[test]
fn sigint_and_sigterm_end_a_long_run_at_once_writing_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("keep.csv");
    for (signal, code) in [(2, 130), (15, 143)] {
        std::fs::write(&out, "previous\n").unwrap();
        for cmd in [
            vec![
                "spectrum",
                "--preset",
                "soybean-0219",
                "--rays",
                "10000000000",
            ],
            vec![
                "gonio",
                "--preset",
                "soybean-1997",
                "--rays",
                "1000000000000",
            ],
            vec![
                "interactions",
                "--preset",
                "soybean-1997",
                "--wavelengths",
                "550",
                "--rays",
                "1000000000000",
            ],
            vec![
                "spectrum",
                "--preset",
                "soybean-1997",
                "--estimator",
                "white",
                "--rays",
                "100000000000",
            ],
        ] {
            let mut a = cmd.clone();
            a.extend(["--out", out.to_str().unwrap()]);
            let (status, err, secs) = signalled(&a, signal, Duration::from_millis(700));
            assert_eq!(status, Some(code), "{cmd:?} signal {signal}: {err}");
            assert_eq!(err.lines().count(), 1, "{cmd:?}: {err:?}");
            assert!(secs < 1.0, "{cmd:?}: took {secs:.2} s to stop");
            assert_eq!(std::fs::read_to_string(&out).unwrap(), "previous\n");
            let names: Vec<_> = std::fs::read_dir(dir.path()).unwrap().collect();
            assert_eq!(names.len(), 1, "{cmd:?}: files left");
        }
    }
}
