//! The Python package's tests (`python/tests`, pytest) as part of `cargo
//! test --release --workspace`, on a machine with only Rust and Python 3.
//!
//! The test makes a virtual environment under `target/tmp/python-venv`
//! (kept and reused while `python/requirements-test.txt` is unchanged),
//! installs the pinned maturin, pytest, numpy, pyarrow and
//! dask[distributed] from PyPI into it, builds the extension once with
//! `maturin build --release` (in `python/target`, incremental across
//! runs), installs the wheel and runs
//! pytest on `python/tests` with the `conicity` binary of this build in
//! `CARGO_BIN_EXE_conicity`: the bindings are compared with the command
//! line. It fails, printing pytest's output, if any Python test fails, and
//! fails with a message if there is no `python3` (or `CONICITY_PYTHON`).

use std::ffi::{OsStr, OsString};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::Instant;

/// The interpreter to build the environment with.
fn python() -> OsString {
    std::env::var_os("CONICITY_PYTHON").unwrap_or_else(|| "python3".into())
}

fn show(output: &Output) -> String {
    format!(
        "--- stdout ---\n{}\n--- stderr ---\n{}",
        String::from_utf8_lossy(&output.stdout),
        String::from_utf8_lossy(&output.stderr)
    )
}

/// Runs `command` to completion; panics with its output if it fails.
fn run(what: &str, command: &mut Command) -> Output {
    let started = Instant::now();
    let output = command
        .output()
        .unwrap_or_else(|e| panic!("{what}: cannot run {command:?}: {e}"));
    assert!(
        output.status.success(),
        "{what} failed ({}): {command:?}\n{}",
        output.status,
        show(&output)
    );
    eprintln!(
        "python test: {what}: {:.1} s",
        started.elapsed().as_secs_f64()
    );
    output
}

fn venv_python(venv: &Path) -> PathBuf {
    if cfg!(windows) {
        venv.join("Scripts").join("python.exe")
    } else {
        venv.join("bin").join("python")
    }
}

/// The environment, made and filled if missing or made for other
/// requirements.
fn environment(root: &Path, venv: &Path) -> PathBuf {
    let requirements_path = root.join("python").join("requirements-test.txt");
    let requirements = std::fs::read_to_string(&requirements_path)
        .unwrap_or_else(|e| panic!("{}: {e}", requirements_path.display()));
    let stamp = venv.join("conicity-requirements.txt");
    let py = venv_python(venv);
    if py.exists() && std::fs::read_to_string(&stamp).ok().as_deref() == Some(&requirements) {
        return py;
    }
    let interpreter = python();
    let version = Command::new(&interpreter)
        .args(["-c", "import sys; print('%d.%d' % sys.version_info[:2]); sys.exit(sys.version_info < (3, 9))"])
        .output();
    match version {
        Err(e) => panic!(
            "the Python package's tests need Python 3.9 or newer: cannot run `{}` ({e}); \
             install Python 3 (with its venv module) or set CONICITY_PYTHON to an interpreter",
            interpreter.to_string_lossy()
        ),
        Ok(out) if !out.status.success() => panic!(
            "the Python package's tests need Python 3.9 or newer; `{}` is {}{}",
            interpreter.to_string_lossy(),
            String::from_utf8_lossy(&out.stdout).trim(),
            String::from_utf8_lossy(&out.stderr).trim()
        ),
        Ok(_) => {}
    }
    if venv.exists() {
        std::fs::remove_dir_all(venv).unwrap_or_else(|e| panic!("{}: {e}", venv.display()));
    }
    run(
        "virtual environment (python3 -m venv; on Debian it needs python3-venv)",
        Command::new(&interpreter).arg("-m").arg("venv").arg(venv),
    );
    run(
        "pip install -r python/requirements-test.txt",
        Command::new(&py)
            .args([
                "-m",
                "pip",
                "install",
                "--disable-pip-version-check",
                "-q",
                "-r",
            ])
            .arg(&requirements_path),
    );
    std::fs::write(&stamp, requirements).unwrap_or_else(|e| panic!("{}: {e}", stamp.display()));
    py
}

#[test]
fn python_package_tests_pass() {
    let started = Instant::now();
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let tmp = Path::new(env!("CARGO_TARGET_TMPDIR"));
    let venv = tmp.join("python-venv");
    let py = environment(root, &venv);

    // Build the extension once (release) and install it.
    let wheels = tmp.join("python-wheels");
    let _ = std::fs::remove_dir_all(&wheels);
    let package = root.join("python");
    run(
        "maturin build --release",
        Command::new(&py)
            .args(["-m", "maturin", "build", "--release", "--quiet", "--out"])
            .arg(&wheels)
            .arg("--interpreter")
            .arg(&py)
            .arg("--manifest-path")
            .arg(package.join("Cargo.toml"))
            // Its own target directory, whatever the outer build uses.
            .env("CARGO_TARGET_DIR", package.join("target")),
    );
    let wheel = std::fs::read_dir(&wheels)
        .unwrap_or_else(|e| panic!("{}: {e}", wheels.display()))
        .filter_map(|entry| entry.ok().map(|e| e.path()))
        .find(|p| p.extension() == Some(OsStr::new("whl")))
        .unwrap_or_else(|| panic!("maturin wrote no wheel into {}", wheels.display()));
    run(
        "pip install the wheel",
        Command::new(&py)
            .args([
                "-m",
                "pip",
                "install",
                "--disable-pip-version-check",
                "-q",
                "--no-deps",
                "--force-reinstall",
            ])
            .arg(&wheel),
    );

    // pytest from outside python/, so that `import conicity` finds the
    // installed package, not the source folder.
    let output = Command::new(&py)
        .args(["-m", "pytest", "-v", "-rA", "-p", "no:cacheprovider"])
        .arg(package.join("tests"))
        .current_dir(tmp)
        .env("CARGO_BIN_EXE_conicity", env!("CARGO_BIN_EXE_conicity"))
        .env("CONICITY_REQUIRE_PYARROW", "1")
        .env("CONICITY_REQUIRE_DASK", "1")
        .output()
        .expect("cannot run pytest");
    let text = show(&output);
    eprintln!("{text}");
    assert!(
        output.status.success(),
        "pytest failed ({}) on python/tests:\n{text}",
        output.status
    );
    eprintln!(
        "python test: all in {:.1} s",
        started.elapsed().as_secs_f64()
    );
}
