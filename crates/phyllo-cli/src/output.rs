//! Output: CSV and JSON text, atomic file writes, and plots through the Python package.

use crate::Failure;
use phyllo_core::Spectrum;
use serde_json::{json, Value};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::Command;

/// What a result file says about how it was made.
pub struct Meta {
    /// The leaf's parameters (with `model`).
    pub leaf: Value,
    /// The instrument's settings.
    pub instrument: Value,
}

/// The JSON object of `phyllo spectrum --format json`.
pub fn spectrum_json(meta: &Meta, s: &Spectrum) -> Value {
    let results: Vec<Value> = s
        .sides
        .iter()
        .map(|r| {
            json!({
                "side": r.side.name(),
                "wavelength_nm": r.wavelength_nm,
                "reflectance": r.reflectance,
                "reflectance_se": r.reflectance_se,
                "transmittance": r.transmittance,
                "transmittance_se": r.transmittance_se,
                "absorptance": r.absorptance,
                "rays": r.rays,
            })
        })
        .collect();
    json!({"leaf": meta.leaf, "instrument": meta.instrument, "results": results})
}

/// The CSV of `phyllo spectrum`: one row per side and wavelength.
pub fn spectrum_csv(s: &Spectrum) -> String {
    let mut out = String::from(
        "side,wavelength_nm,reflectance,reflectance_se,transmittance,transmittance_se,absorptance\n",
    );
    for r in &s.sides {
        for i in 0..r.wavelength_nm.len() {
            out.push_str(&format!(
                "{},{},{},{},{},{},{}\n",
                r.side.name(),
                r.wavelength_nm[i],
                r.reflectance[i],
                r.reflectance_se[i],
                r.transmittance[i],
                r.transmittance_se[i],
                r.absorptance[i]
            ));
        }
    }
    out
}

/// Fail early (before a long run) if `path`'s directory does not exist.
pub fn check_writable(path: Option<&Path>) -> Result<(), Failure> {
    if let Some(p) = path {
        let dir = parent(p);
        if !dir.is_dir() {
            return Err(Failure::Input(format!(
                "cannot write {}: directory {} does not exist",
                p.display(),
                dir.display()
            )));
        }
    }
    Ok(())
}

fn parent(p: &Path) -> PathBuf {
    match p.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

/// Write `bytes` to `path` through a temporary file in the same directory and a
/// rename, so that a failure never leaves a partial or truncated file.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), Failure> {
    let fail =
        |e: std::io::Error| Failure::Runtime(format!("cannot write {}: {e}", path.display()));
    let mut tmp = tempfile::NamedTempFile::new_in(parent(path)).map_err(fail)?;
    tmp.write_all(bytes).map_err(fail)?;
    // A temporary file is private (0600); the result is an ordinary file (0644).
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        tmp.as_file()
            .set_permissions(std::fs::Permissions::from_mode(0o644))
            .map_err(fail)?;
    }
    tmp.persist(path).map_err(|e| fail(e.error))?;
    Ok(())
}

/// Print `text` to stdout, or write it atomically to `out`.
pub fn emit(text: &str, out: Option<&Path>) -> Result<(), Failure> {
    match out {
        None => {
            let mut so = std::io::stdout().lock();
            // A closed pipe (`| head`) is not an error worth a message.
            let _ = so.write_all(text.as_bytes()).and_then(|_| so.flush());
            Ok(())
        }
        Some(p) => {
            write_atomic(p, text.as_bytes())?;
            eprintln!("wrote {}", p.display());
            Ok(())
        }
    }
}

/// The Python interpreter that has the phyllo package: `$PHYLLO_PYTHON`, else the
/// `python` beside this executable (a virtual environment's `bin/`), else `python3`.
fn python() -> PathBuf {
    if let Some(p) = std::env::var_os("PHYLLO_PYTHON") {
        return PathBuf::from(p);
    }
    if let Ok(exe) = std::env::current_exe() {
        for name in ["python", "python3"] {
            let cand = exe.with_file_name(name);
            if cand.exists() {
                return cand;
            }
        }
    }
    PathBuf::from("python3")
}

/// Run `python -m MODULE ARGS` with the package's interpreter, its standard streams
/// inherited, and exit with its status (the Python module reports its own errors, in
/// one line with exit code 2 for bad input).
pub fn forward(module: &str, args: &[String]) -> std::process::ExitCode {
    let py = python();
    match Command::new(&py).arg("-m").arg(module).args(args).status() {
        Ok(status) => {
            std::process::ExitCode::from(status.code().map_or(1, |c| c.clamp(0, 255) as u8))
        }
        Err(e) => {
            eprintln!(
                "phyllo: cannot run {} -m {module} ({e}); install the phyllo Python package or set PHYLLO_PYTHON",
                py.display()
            );
            std::process::ExitCode::from(1)
        }
    }
}

/// The package's interpreter (see [`forward`]), for benchmarks that time Python.
pub fn python_path() -> PathBuf {
    python()
}

/// Draw `kind` ("spectrum", ...) from its JSON result into `png` with
/// `python -m phyllo.plot KIND IN.json OUT.png` (plotting lives in the Python package).
pub fn plot(kind: &str, data: &Value, png: &Path) -> Result<(), Failure> {
    let mut tmp = tempfile::Builder::new()
        .suffix(".json")
        .tempfile()
        .map_err(|e| Failure::Runtime(format!("cannot create a temporary file: {e}")))?;
    tmp.write_all(data.to_string().as_bytes())
        .map_err(|e| Failure::Runtime(format!("cannot write a temporary file: {e}")))?;
    let py = python();
    let out = Command::new(&py)
        .args(["-m", "phyllo.plot", kind])
        .arg(tmp.path())
        .arg(png)
        .output()
        .map_err(|e| {
            Failure::Runtime(format!(
                "cannot plot: cannot run {} ({e}); install the phyllo Python package or set PHYLLO_PYTHON",
                py.display()
            ))
        })?;
    if !out.status.success() {
        let err = String::from_utf8_lossy(&out.stderr);
        let last = err
            .lines()
            .rev()
            .find(|l| !l.trim().is_empty())
            .unwrap_or("");
        return Err(Failure::Runtime(format!(
            "cannot plot with {}: {last}",
            py.display()
        )));
    }
    Ok(())
}
