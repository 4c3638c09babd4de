//! Parquet and in-memory tables against CSV (issue 18): the same recording
//! in either format, or handed over as columns, gives the same estimates
//! bit for bit, and a bad value is reported at the same row and column.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::Arc;

use arrow_array::{ArrayRef, Float64Array, RecordBatch, StringArray};
use arrow_schema::{DataType, Field, Schema};
use conicity::estimation::{Source, estimate_table};
use conicity::io::{ColumnTable, read_table, write_table};

fn conicity(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_conicity"))
        .args(args)
        .output()
        .expect("the conicity binary runs")
}

fn ok(o: &Output) {
    assert_eq!(
        o.status.code(),
        Some(0),
        "stderr: {}",
        String::from_utf8_lossy(&o.stderr)
    );
}

fn s(p: &Path) -> &str {
    p.to_str().expect("utf-8 temp path")
}

/// The 1:40 tangent simulated for `duration_s` into `dir`: measurements and
/// recorded track geometry (CSV).
fn simulate(dir: &Path, duration_s: f64) -> (PathBuf, PathBuf) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(root.join("scenarios/tangent-1in40.toml")).unwrap();
    let text = text.replacen(
        "seed = 1\n",
        &format!("seed = 1\nduration_s = {duration_s}\n"),
        1,
    );
    assert!(text.contains("duration_s"));
    let scenario = dir.join("scenario.toml");
    std::fs::write(&scenario, text).unwrap();
    ok(&conicity(&["simulate", s(&scenario), "--out", s(dir)]));
    (
        dir.join("measurements.csv"),
        dir.join("track_geometry_recorded.csv"),
    )
}

/// Bit-for-bit equality of two tables (NaN where the other has NaN).
fn assert_identical(a: &ColumnTable, b: &ColumnTable, what: &str) {
    assert_eq!(a.names(), b.names(), "{what}: columns");
    assert_eq!(a.rows(), b.rows(), "{what}: rows");
    for ((name, x), (_, y)) in a.iter().zip(b.iter()) {
        for (i, (u, v)) in x.iter().zip(y).enumerate() {
            assert!(
                u.to_bits() == v.to_bits() || (u.is_nan() && v.is_nan()),
                "{what}: {name} row {i}: {u} vs {v}"
            );
        }
    }
}

#[test]
fn parquet_csv_and_columns_in_memory_give_identical_estimates() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (m_csv, g_csv) = simulate(d, 3.0);
    // The recording converted to Parquet with the tool's own command, and
    // read back: the values are the CSV's bit for bit.
    let (m_pq, g_pq) = (d.join("m.parquet"), d.join("g.parquet"));
    ok(&conicity(&["convert", s(&m_csv), s(&m_pq)]));
    ok(&conicity(&["convert", s(&g_csv), s(&g_pq)]));
    let m = read_table(&m_csv).unwrap();
    let g = read_table(&g_csv).unwrap();
    assert!(m.rows() > 2000 && m.column("distance_m").is_some());
    assert_identical(&m, &read_table(&m_pq).unwrap(), "measurements");
    assert_identical(&g, &read_table(&g_pq).unwrap(), "track geometry");

    // CSV → CSV, Parquet → Parquet and mixed, with the default (profile)
    // estimator on the recorded geometry.
    let runs = [
        (&m_csv, &g_csv, d.join("e.csv")),
        (&m_pq, &g_pq, d.join("e.parquet")),
        (&m_pq, &g_csv, d.join("e2.csv")),
    ];
    for (m, g, out) in &runs {
        ok(&conicity(&[
            "estimate",
            "--measurements",
            s(m),
            "--track-geometry",
            s(g),
            "--out",
            s(out),
        ]));
    }
    let reference = read_table(&runs[0].2).unwrap();
    assert_eq!(reference.rows(), m.rows());
    let conicity_1 = reference.column("conicity_1").unwrap();
    assert!(conicity_1.iter().all(|c| c.is_finite()));
    for (_, _, out) in &runs[1..] {
        assert_identical(
            &reference,
            &read_table(out).unwrap(),
            &out.display().to_string(),
        );
    }

    // The same in memory, as a program calls it.
    let run = estimate_table(
        Source::Table {
            table: &m,
            name: "<measurements>",
        },
        Some(Source::Table {
            table: &g,
            name: "<track geometry>",
        }),
        None,
    )
    .unwrap();
    assert_identical(&reference, &run.estimates, "in memory");
    assert_eq!(run.summary.conicity[0], *conicity_1.last().unwrap());
}

/// The stderr line after `conicity: error: `, with the file name replaced.
fn message(o: &Output, file: &Path) -> String {
    assert_eq!(
        o.status.code(),
        Some(2),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let e = String::from_utf8_lossy(&o.stderr).trim_end().to_owned();
    assert_eq!(e.lines().count(), 1, "{e}");
    e.strip_prefix("conicity: error: ")
        .unwrap_or(&e)
        .replace(s(file), "FILE")
}

#[test]
fn a_bad_value_is_reported_at_the_same_row_and_column_in_either_format() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let header =
        "time_s,accel_wheelset1_mps2,accel_wheelset2_mps2,gyro_bogie_radps,accel_bogie_mps2";
    let cases = [
        // Time that does not increase, on the fourth data row (line 5).
        "0,1,2,3,4\n0.001,1,2,3,4\n0.002,1,2,3,4\n0.002,1,2,3,4\n",
        // An empty (missing) time.
        "0,1,2,3,4\n,1,2,3,4\n",
    ];
    for (k, rows) in cases.iter().enumerate() {
        let csv = d.join(format!("bad{k}.csv"));
        std::fs::write(&csv, format!("{header}\n{rows}")).unwrap();
        let pq = d.join(format!("bad{k}.parquet"));
        write_table(&pq, &read_table(&csv).unwrap()).unwrap();
        let out = d.join("e.csv");
        let from_csv = conicity(&["estimate", "--measurements", s(&csv), "--out", s(&out)]);
        let from_pq = conicity(&["estimate", "--measurements", s(&pq), "--out", s(&out)]);
        let (a, b) = (message(&from_csv, &csv), message(&from_pq, &pq));
        assert_eq!(a, b);
        assert!(
            a.starts_with(if k == 0 {
                "FILE:5: field `time_s`"
            } else {
                "FILE:3: field `time_s`: empty"
            }),
            "{a}"
        );
        assert!(!out.exists());
    }

    // A Parquet column of text, a missing column, and a file that is not
    // Parquet at all.
    let schema = Arc::new(Schema::new(
        [
            "time_s",
            "accel_wheelset1_mps2",
            "accel_wheelset2_mps2",
            "gyro_bogie_radps",
        ]
        .iter()
        .map(|n| Field::new(*n, DataType::Float64, true))
        .chain([Field::new("accel_bogie_mps2", DataType::Utf8, true)])
        .collect::<Vec<_>>(),
    ));
    let f = |v: f64| Arc::new(Float64Array::from(vec![v, v + 1.0])) as ArrayRef;
    let batch = RecordBatch::try_new(
        schema.clone(),
        vec![
            f(0.0),
            f(1.0),
            f(2.0),
            f(3.0),
            Arc::new(StringArray::from(vec!["a", "b"])),
        ],
    )
    .unwrap();
    let text_column = d.join("text.parquet");
    let mut w = parquet::arrow::ArrowWriter::try_new(
        std::fs::File::create(&text_column).unwrap(),
        schema,
        None,
    )
    .unwrap();
    w.write(&batch).unwrap();
    w.close().unwrap();
    let out = d.join("e.csv");
    let o = conicity(&[
        "estimate",
        "--measurements",
        s(&text_column),
        "--out",
        s(&out),
    ]);
    assert_eq!(
        message(&o, &text_column),
        "FILE:1: field `accel_bogie_mps2`: the column's type is Utf8; a number is required"
    );

    let mut t = ColumnTable::new();
    t.push("time_s", vec![0.0, 0.001]).unwrap();
    let short = d.join("short.parquet");
    write_table(&short, &t).unwrap();
    let o = conicity(&["estimate", "--measurements", s(&short), "--out", s(&out)]);
    assert_eq!(
        message(&o, &short),
        "FILE:1: field `accel_wheelset1_mps2`: the header has no column `accel_wheelset1_mps2` (required)"
    );

    let not_parquet = d.join("fake.parquet");
    std::fs::write(&not_parquet, format!("{header}\n0,1,2,3,4\n")).unwrap();
    let o = conicity(&[
        "estimate",
        "--measurements",
        s(&not_parquet),
        "--out",
        s(&out),
    ]);
    let m = message(&o, &not_parquet);
    assert!(m.starts_with("FILE: not a readable Parquet file"), "{m}");
}

#[test]
fn in_memory_errors_name_the_table_and_the_row() {
    let n = 10;
    let mut m = ColumnTable::new();
    let mut time: Vec<f64> = (0..n).map(|i| i as f64 * 1e-3).collect();
    time[6] = time[5];
    m.push("time_s", time).unwrap();
    for c in [
        "accel_wheelset1_mps2",
        "accel_wheelset2_mps2",
        "gyro_bogie_radps",
        "accel_bogie_mps2",
    ] {
        m.push(c, vec![0.0; n]).unwrap();
    }
    let e = estimate_table(
        Source::Table {
            table: &m,
            name: "recording 7",
        },
        None,
        None,
    )
    .unwrap_err()
    .to_string();
    // Row 6 (from 0) is where a CSV would have it: line 8.
    assert_eq!(
        e,
        "recording 7:8: field `time_s`: time 0.005 s does not increase (previous row: 0.005 s)"
    );
    // A NaN sensor value is a missing sample, an infinite one an error.
    let mut m2 = ColumnTable::new();
    m2.push("time_s", (0..n).map(|i| i as f64 * 1e-3).collect())
        .unwrap();
    let mut a = vec![0.0; n];
    a[2] = f64::NAN;
    a[4] = f64::INFINITY;
    m2.push("accel_wheelset1_mps2", a).unwrap();
    for c in [
        "accel_wheelset2_mps2",
        "gyro_bogie_radps",
        "accel_bogie_mps2",
    ] {
        m2.push(c, vec![0.0; n]).unwrap();
    }
    let e = estimate_table(
        Source::Table {
            table: &m2,
            name: "r",
        },
        None,
        None,
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.starts_with("r:6: field `accel_wheelset1_mps2`: inf is not a finite number"),
        "{e}"
    );
}

/// A damaged Parquet file is an error, never a panic: every truncation and
/// a seeded set of byte flips of a valid recording, read through the
/// measurement and track-geometry readers.
#[test]
fn a_damaged_parquet_file_is_an_error_not_a_panic() {
    let dir = tempfile::tempdir().unwrap();
    let mut t = ColumnTable::new();
    let n = 3000;
    t.push("time_s", (0..n).map(|i| i as f64 * 1e-3).collect())
        .unwrap();
    for (k, c) in [
        "accel_wheelset1_mps2",
        "accel_wheelset2_mps2",
        "gyro_bogie_radps",
        "accel_bogie_mps2",
        "distance_m",
        "alignment_m",
    ]
    .iter()
    .enumerate()
    {
        t.push(c, (0..n).map(|i| ((i * (k + 3)) as f64).sin()).collect())
            .unwrap();
    }
    let good = dir.path().join("good.parquet");
    write_table(&good, &t).unwrap();
    let bytes = std::fs::read(&good).unwrap();
    let bad = dir.path().join("bad.parquet");
    let read = |path: &Path| {
        let m = conicity::io::MeasurementReader::open(path, false).and_then(|mut r| {
            while r.next_row()?.is_some() {}
            Ok(())
        });
        let g = conicity::io::read_track_geometry(path).map(|_| ());
        (m.is_ok(), g.is_ok())
    };
    assert_eq!(read(&good), (true, false)); // distance_m is not increasing
    let mut damaged = Vec::new();
    for cut in (0..bytes.len()).step_by(97) {
        damaged.push(bytes[..cut].to_vec());
    }
    // xorshift: reproducible flips anywhere in the file.
    let mut x: u64 = 0x9e37_79b9_7f4a_7c15;
    for _ in 0..300 {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        let mut b = bytes.clone();
        let at = (x as usize) % b.len();
        b[at] ^= 1 << ((x >> 32) % 8);
        damaged.push(b);
    }
    let mut errors = 0;
    for (k, b) in damaged.iter().enumerate() {
        std::fs::write(&bad, b).unwrap();
        let outcome = std::panic::catch_unwind(|| read(&bad));
        let (m_ok, _) = outcome.unwrap_or_else(|_| panic!("damaged file {k} panicked"));
        errors += usize::from(!m_ok);
    }
    // Truncations all fail; some flips land in values and read fine.
    assert!(
        errors >= bytes.len() / 97,
        "{errors} errors of {}",
        damaged.len()
    );
}
