//! Output: the one writer of every file the command line writes, the checks of every
//! output path before any work, and plots through the Python package.
//!
//! A regular file (or a path that does not exist yet) is written atomically: a
//! temporary file in the same directory, then a rename, so a failure or a signal never
//! leaves a partial or truncated file; an existing file keeps its permissions. A
//! symbolic link is followed: its target is replaced, the link stays. Anything else
//! that exists (a device such as `/dev/null`, a named pipe) is written in place, never
//! replaced.

use crate::Failure;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::Command;

/// The reason of an I/O error in words, without the paths the error may carry.
pub fn io_reason(e: &std::io::Error) -> String {
    use std::io::ErrorKind::*;
    match e.kind() {
        NotFound => "no such file or directory".into(),
        PermissionDenied => "permission denied".into(),
        IsADirectory => "it is a directory".into(),
        StorageFull => "no space left on the device".into(),
        ReadOnlyFilesystem => "read-only file system".into(),
        InvalidData => "not UTF-8 text".into(),
        _ => e
            .raw_os_error()
            .map(|c| std::io::Error::from_raw_os_error(c).to_string())
            .unwrap_or_else(|| e.kind().to_string()),
    }
}

/// An output path, checked: what it names once symbolic links are followed, and
/// whether that is a special file written in place.
#[derive(Debug, Clone)]
pub struct OutputFile {
    /// The path as the user gave it (for messages).
    pub shown: PathBuf,
    target: PathBuf,
    special: bool,
}

fn parent(p: &Path) -> PathBuf {
    match p.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

/// Follow symbolic links to what `path` names (also when the last link dangles).
fn resolve(path: &Path) -> PathBuf {
    let mut p = path.to_path_buf();
    for _ in 0..40 {
        match std::fs::symlink_metadata(&p) {
            Ok(m) if m.file_type().is_symlink() => match std::fs::read_link(&p) {
                Ok(t) if t.is_absolute() => p = t,
                Ok(t) => p = parent(&p).join(t),
                Err(_) => return p,
            },
            _ => return p,
        }
    }
    p
}

impl OutputFile {
    /// Check `path`, the value of option `flag`, before any work: it must not be a
    /// directory; a file must be creatable in its directory (tried, and removed); a
    /// special file must be writable; with `extension`, a new or regular file must end
    /// with it.
    pub fn check(flag: &str, path: &Path, extension: Option<&str>) -> Result<OutputFile, Failure> {
        let target = resolve(path);
        let bad =
            |why: String| Failure::Input(format!("invalid {flag}: {} ({why})", path.display()));
        match std::fs::metadata(&target) {
            Ok(m) if m.is_dir() => {
                return Err(bad("a directory; allowed: a file path".into()));
            }
            Ok(m) if !m.is_file() => {
                if m.permissions().readonly() {
                    return Err(bad("not writable".into()));
                }
                return Ok(OutputFile {
                    shown: path.to_path_buf(),
                    target,
                    special: true,
                });
            }
            _ => {}
        }
        if let Some(ext) = extension {
            let ok = target
                .extension()
                .is_some_and(|e| e.eq_ignore_ascii_case(ext));
            if !ok {
                return Err(bad(format!("allowed: a .{ext} file")));
            }
        }
        let dir = parent(&target);
        if !dir.is_dir() {
            return Err(bad(format!("directory {} does not exist", dir.display())));
        }
        tempfile::Builder::new()
            .prefix(".phyllo-check-")
            .tempfile_in(&dir)
            .map_err(|e| {
                bad(format!(
                    "cannot create a file in {}: {}",
                    dir.display(),
                    io_reason(&e)
                ))
            })?;
        Ok(OutputFile {
            shown: path.to_path_buf(),
            target,
            special: false,
        })
    }

    /// Write `bytes`: atomically for a regular file, in place for a special one.
    pub fn write(&self, bytes: &[u8]) -> Result<(), Failure> {
        let fail = |e: std::io::Error| {
            Failure::Runtime(format!(
                "cannot write {}: {}",
                self.shown.display(),
                io_reason(&e)
            ))
        };
        if self.special {
            let mut f = std::fs::OpenOptions::new()
                .write(true)
                .open(&self.target)
                .map_err(fail)?;
            return f.write_all(bytes).and_then(|_| f.flush()).map_err(fail);
        }
        let mut tmp = tempfile::Builder::new()
            .prefix(".phyllo-")
            .tempfile_in(parent(&self.target))
            .map_err(fail)?;
        tmp.write_all(bytes).map_err(fail)?;
        tmp.as_file().sync_all().map_err(fail)?;
        // A temporary file is private (0600); the result keeps the old file's mode, or
        // is an ordinary file (0644).
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            let mode = std::fs::metadata(&self.target)
                .map(|m| m.permissions().mode() & 0o7777)
                .unwrap_or(0o644);
            tmp.as_file()
                .set_permissions(std::fs::Permissions::from_mode(mode))
                .map_err(fail)?;
        }
        if crate::session::stopped() {
            return Err(Failure::Interrupted);
        }
        tmp.persist(&self.target).map_err(|e| fail(e.error))?;
        Ok(())
    }
}

/// Check the output files of one command together: each as [`OutputFile::check`],
/// and no two naming the same file.
pub fn check_all(
    files: &[(&str, Option<&Path>, Option<&str>)],
) -> Result<Vec<Option<OutputFile>>, Failure> {
    let mut out: Vec<Option<OutputFile>> = Vec::new();
    for (flag, path, ext) in files {
        let checked = match path {
            Some(p) => Some(OutputFile::check(flag, p, *ext)?),
            None => None,
        };
        if let Some(c) = &checked {
            let same = |o: &OutputFile| {
                o.target == c.target
                    || std::fs::canonicalize(&o.target)
                        .ok()
                        .zip(std::fs::canonicalize(&c.target).ok())
                        .is_some_and(|(a, b)| a == b)
            };
            if let Some((i, _)) = out
                .iter()
                .enumerate()
                .find(|(_, o)| o.as_ref().is_some_and(same))
            {
                return Err(Failure::Input(format!(
                    "invalid {flag}: {} (the same file as {}; allowed: another file)",
                    c.shown.display(),
                    files[i].0
                )));
            }
        }
        out.push(checked);
    }
    Ok(out)
}

/// Check a directory a command writes several files into (`flag`'s value): an
/// existing directory, or a new one whose parent exists.
pub fn check_dir(flag: &str, dir: &Path) -> Result<(), Failure> {
    let bad = |why: String| Failure::Input(format!("invalid {flag}: {} ({why})", dir.display()));
    match std::fs::metadata(dir) {
        Ok(m) if m.is_dir() => {}
        Ok(_) => {
            return Err(bad(
                "not a directory; allowed: a directory, created if missing".into(),
            ))
        }
        Err(_) => {
            let p = parent(dir);
            if !p.is_dir() {
                return Err(bad(format!("directory {} does not exist", p.display())));
            }
        }
    }
    let probe = if dir.is_dir() {
        dir.to_path_buf()
    } else {
        parent(dir)
    };
    tempfile::Builder::new()
        .prefix(".phyllo-check-")
        .tempfile_in(&probe)
        .map_err(|e| bad(format!("cannot create files there: {}", io_reason(&e))))?;
    Ok(())
}

/// Create the checked directory `dir` if missing.
pub fn create_dir(dir: &Path) -> Result<(), Failure> {
    if !dir.is_dir() {
        std::fs::create_dir(dir).map_err(|e| {
            Failure::Runtime(format!(
                "cannot create directory {}: {}",
                dir.display(),
                io_reason(&e)
            ))
        })?;
    }
    Ok(())
}

impl OutputFile {
    /// A file inside a directory checked by [`check_dir`].
    pub fn inside(dir: &Path, name: &str) -> OutputFile {
        let path = dir.join(name);
        OutputFile {
            target: resolve(&path),
            shown: path,
            special: false,
        }
    }
}

/// Write `bytes` to the file `name` inside the checked directory `dir`, atomically.
pub fn write_file(dir: &Path, name: &str, bytes: &[u8]) -> Result<(), Failure> {
    OutputFile::inside(dir, name).write(bytes)
}

/// Where a command's table goes: `(the --out file to check, whether to print it)`.
/// `--out FILE` writes FILE; `--out -` prints it; without `--out` it is printed
/// unless another output was asked for (`--plot`), so that `--plot FILE` alone
/// writes the figure and prints nothing.
pub fn table_destination(out: Option<&Path>, other_output: bool) -> (Option<&Path>, bool) {
    match out {
        Some(p) if p == Path::new("-") => (None, true),
        Some(p) => (Some(p), false),
        None => (None, !other_output),
    }
}

/// [`emit`] where [`table_destination`] said so: to `out`, or printed if `print`.
pub fn emit_table(text: &str, out: Option<&OutputFile>, print: bool) -> Result<(), Failure> {
    if out.is_some() || print {
        emit(text, out)
    } else {
        Ok(())
    }
}

/// Print `text` to stdout, or write it to `out`.
pub fn emit(text: &str, out: Option<&OutputFile>) -> Result<(), Failure> {
    match out {
        None => {
            let mut so = std::io::stdout().lock();
            // A closed pipe (`| head`) is not an error worth a message.
            let _ = so.write_all(text.as_bytes()).and_then(|_| so.flush());
            Ok(())
        }
        Some(f) => {
            f.write(text.as_bytes())?;
            eprintln!("wrote {}", f.shown.display());
            Ok(())
        }
    }
}

/// The Python interpreter that has the phyllo package: `$PHYLLO_PYTHON`, else the
/// `python` beside this executable (a virtual environment's `bin/`), else `python3`.
pub fn python() -> PathBuf {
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

/// Become `python -m MODULE ARGS` (the process is replaced, so signals reach Python
/// directly and nothing is left behind); the Python module reports its own errors,
/// in one line with exit code 2 for bad input.
pub fn forward(module: &str, args: &[String]) -> std::process::ExitCode {
    let py = python();
    let mut cmd = Command::new(&py);
    cmd.arg("-m").arg(module).args(args);
    #[cfg(unix)]
    let e = {
        use std::os::unix::process::CommandExt;
        cmd.exec()
    };
    #[cfg(not(unix))]
    let e = match cmd.status() {
        Ok(s) => {
            return std::process::ExitCode::from(s.code().map_or(1, |c| c.clamp(0, 255) as u8))
        }
        Err(e) => e,
    };
    eprintln!(
        "phyllo: cannot run {} -m {module} ({}); install the phyllo Python package or set PHYLLO_PYTHON",
        py.display(),
        io_reason(&e)
    );
    std::process::ExitCode::from(1)
}

/// Draw `kind` ("spectrum", ...) from its JSON result into `png` with
/// `python -m phyllo.plot KIND IN.json OUT.png` (plotting lives in the Python package).
/// A signal stops the drawing child too.
pub fn plot(kind: &str, data: &serde_json::Value, png: &OutputFile) -> Result<(), Failure> {
    let mut tmp = tempfile::Builder::new()
        .suffix(".json")
        .tempfile()
        .map_err(|e| {
            Failure::Runtime(format!("cannot create a temporary file: {}", io_reason(&e)))
        })?;
    tmp.write_all(data.to_string().as_bytes()).map_err(|e| {
        Failure::Runtime(format!("cannot write a temporary file: {}", io_reason(&e)))
    })?;
    let py = python();
    let mut child = Command::new(&py)
        .args(["-m", "phyllo.plot", kind])
        .arg(tmp.path())
        .arg(&png.target)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .map_err(|e| {
            Failure::Runtime(format!(
                "cannot plot: cannot run {} ({}); install the phyllo Python package or set PHYLLO_PYTHON",
                py.display(),
                io_reason(&e)
            ))
        })?;
    // Read the child's messages while it runs (a full pipe would block it).
    let mut stderr = child.stderr.take().expect("piped");
    let reader = std::thread::spawn(move || {
        let mut err = String::new();
        let _ = std::io::Read::read_to_string(&mut stderr, &mut err);
        err
    });
    let status = loop {
        if crate::session::stopped() {
            let _ = child.kill();
            let _ = child.wait();
            return Err(Failure::Interrupted);
        }
        match child.try_wait() {
            Ok(Some(s)) => break s,
            Ok(None) => std::thread::sleep(std::time::Duration::from_millis(20)),
            Err(e) => return Err(Failure::Runtime(format!("cannot plot: {}", io_reason(&e)))),
        }
    };
    let err = reader.join().unwrap_or_default();
    if !status.success() {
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
    eprintln!("wrote {}", png.shown.display());
    Ok(())
}
