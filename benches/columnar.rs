//! CSV against Parquet (issue 18): `conicity estimate` on the same
//! recording, CSV → CSV and Parquet → Parquet, as a user runs it (the
//! built binary, process start included), and the reading alone in
//! process.
//!
//! The recording: the 1:40 tangent simulated for 60 s (60 001 rows at
//! 1 kHz) with its recorded track geometry, converted to Parquet with
//! `conicity convert`. Two estimators: the default without a track
//! geometry (linear contact; a filter step of a few µs, so the files are
//! most of the time) and the default with it (the profile estimator, whose
//! step dominates).
//!
//! Run: `cargo bench --bench columnar`.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Duration;

use conicity::io::MeasurementReader;
use criterion::{Criterion, SamplingMode, criterion_group, criterion_main};

const EXE: &str = env!("CARGO_BIN_EXE_conicity");

fn run(args: &[&str]) {
    let status = Command::new(EXE)
        .args(args)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .expect("run conicity");
    assert!(status.success(), "conicity {args:?} failed: {status}");
}

/// The recording in both formats: (measurements, track geometry) CSV and
/// Parquet.
fn recording(dir: &Path) -> [(PathBuf, PathBuf); 2] {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(root.join("scenarios/tangent-1in40.toml")).unwrap();
    let text = text.replacen("seed = 1\n", "seed = 1\nduration_s = 60.0\n", 1);
    let scenario = dir.join("s.toml");
    std::fs::write(&scenario, text).unwrap();
    let s = |p: &Path| p.to_str().unwrap().to_owned();
    run(&["simulate", &s(&scenario), "--out", &s(dir)]);
    let (m, g) = (
        dir.join("measurements.csv"),
        dir.join("track_geometry_recorded.csv"),
    );
    let (mp, gp) = (dir.join("m.parquet"), dir.join("g.parquet"));
    run(&["convert", &s(&m), &s(&mp)]);
    run(&["convert", &s(&g), &s(&gp)]);
    [(m, g), (mp, gp)]
}

fn columnar(c: &mut Criterion) {
    let dir = tempfile::tempdir().expect("temporary directory");
    let files = recording(dir.path());
    let s = |p: &Path| p.to_str().unwrap().to_owned();
    let mut group = c.benchmark_group("columnar");
    group
        .sample_size(10)
        .sampling_mode(SamplingMode::Flat)
        .measurement_time(Duration::from_secs(20))
        .warm_up_time(Duration::from_millis(1));
    for ((m, g), name, ext) in [
        (&files[0], "csv_to_csv", "csv"),
        (&files[1], "parquet_to_parquet", "parquet"),
    ] {
        let out = dir.path().join(format!("e.{ext}"));
        group.bench_function(format!("estimate_linear/{name}"), |b| {
            b.iter(|| run(&["estimate", "--measurements", &s(m), "--out", &s(&out)]))
        });
        group.bench_function(format!("estimate_profile/{name}"), |b| {
            b.iter(|| {
                run(&[
                    "estimate",
                    "--measurements",
                    &s(m),
                    "--track-geometry",
                    &s(g),
                    "--out",
                    &s(&out),
                ])
            })
        });
        group.bench_function(format!("read/{name}"), |b| {
            b.iter(|| {
                let mut r = MeasurementReader::open(m, true).unwrap();
                let mut sum = 0.0;
                while let Some(row) = r.next_row().unwrap() {
                    sum += row.sensors[0];
                }
                std::hint::black_box(sum)
            })
        });
    }
    group.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().without_plots();
    targets = columnar
}
criterion_main!(benches);
