//! Helpers shared by the CLI's integration tests.
#![allow(dead_code)]

use std::process::{Command, Output};

/// Run the `phyllo` binary under test.
pub fn phyllo(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_phyllo"))
        .args(args)
        .output()
        .expect("phyllo runs")
}

/// Standard output as text.
pub fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// Standard error as text.
pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Refused: exit 2, one line on stderr naming `field`, nothing on stdout, an existing
/// `--out` file untouched and no new one created.
pub fn assert_refused(args: &[&str], field: &str) {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("keep.csv");
    std::fs::write(&out, "previous\n").unwrap();
    let fresh = dir.path().join("new.csv");
    for target in [&out, &fresh] {
        let mut a: Vec<&str> = args.to_vec();
        a.extend(["--out", target.to_str().unwrap()]);
        let o = phyllo(&a);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", stderr(&o));
        let err = stderr(&o);
        assert_eq!(err.lines().count(), 1, "{args:?}: one line, got {err:?}");
        assert!(err.contains(field), "{args:?}: {err:?} should name {field}");
        assert!(!err.contains("panicked"), "{err}");
        assert!(stdout(&o).is_empty());
    }
    assert_eq!(std::fs::read_to_string(&out).unwrap(), "previous\n");
    assert!(!fresh.exists());
}
