//! `conicity fleet` (issue 18): a manifest of simulated recordings into the
//! trend table. The trend's values are those `conicity estimate --summary`
//! gives for each recording (a second path through the tool); a bad
//! recording is reported and skipped; thread count does not change a bit;
//! a killed run resumes with only the rest and the same table.

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

use conicity::fleet::{TREND_COLUMNS, TrendRow};
use serde_json::Value;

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

/// `n` recordings of the 1:40 tangent (`duration_s` each, seeds 7001…)
/// under `dir/rec<k>/`, and a manifest listing them (two vehicles, weekly
/// dates) plus one recording that does not exist.
fn fleet_dir(dir: &Path, n: usize, duration_s: f64) -> PathBuf {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(root.join("scenarios/tangent-1in40.toml")).unwrap();
    let mut manifest = String::from("recording,track_geometry,vehicle,bogie,date,config\n");
    for k in 0..n {
        let seed = 7001 + k;
        let scenario = text.replacen(
            "seed = 1\n",
            &format!("seed = {seed}\nduration_s = {duration_s}\n"),
            1,
        );
        assert!(scenario.contains(&format!("seed = {seed}")));
        let sub = dir.join(format!("rec{k}"));
        std::fs::create_dir_all(&sub).unwrap();
        std::fs::write(sub.join("s.toml"), scenario).unwrap();
        ok(&conicity(&[
            "simulate",
            s(&sub.join("s.toml")),
            "--out",
            s(&sub),
        ]));
        manifest.push_str(&format!(
            "rec{k}/measurements.csv,rec{k}/track_geometry_recorded.csv,v{},1,2026-01-{:02},\n",
            k % 2 + 1,
            5 + 7 * (k / 2)
        ));
    }
    manifest.push_str("missing/measurements.csv,,v1,2,2026-01-05,\n");
    let path = dir.join("manifest.csv");
    std::fs::write(&path, manifest).unwrap();
    path
}

fn read_trend(path: &Path) -> Vec<Vec<String>> {
    let mut r = csv::Reader::from_path(path).unwrap();
    let header: Vec<String> = r.headers().unwrap().iter().map(str::to_owned).collect();
    assert_eq!(header, TREND_COLUMNS);
    r.records()
        .map(|rec| rec.unwrap().iter().map(str::to_owned).collect())
        .collect()
}

fn records(out: &Path) -> usize {
    std::fs::read_dir(out.join("records")).map_or(0, |d| {
        d.filter(|e| {
            e.as_ref()
                .is_ok_and(|e| e.path().extension().is_some_and(|x| x == "json"))
        })
        .count()
    })
}

#[test]
fn fleet_trend_equals_each_recordings_estimate_and_resumes_after_a_kill() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let n = 6;
    let manifest = fleet_dir(d, n, 4.0);

    // One full run on one core, one on two.
    let (one, two) = (d.join("out1"), d.join("out2"));
    let o = conicity(&["fleet", s(&manifest), "--out", s(&one), "--threads", "1"]);
    ok(&o);
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(
        e.contains(&format!(
            "{} recordings ({} estimated, 0 already done, 1 failed)",
            n + 1,
            n + 1
        )),
        "{e}"
    );
    ok(&conicity(&[
        "fleet",
        s(&manifest),
        "--out",
        s(&two),
        "--threads",
        "2",
    ]));
    let trend = read_trend(&one.join("trend.csv"));
    assert_eq!(trend, read_trend(&two.join("trend.csv")), "1 and 2 threads");
    assert_eq!(trend.len(), 2 * (n + 1));

    // Each recording's row equals `conicity estimate --summary` on it.
    for k in 0..n {
        let sub = d.join(format!("rec{k}"));
        let summary = sub.join("summary.json");
        ok(&conicity(&[
            "estimate",
            "--measurements",
            s(&sub.join("measurements.csv")),
            "--track-geometry",
            s(&sub.join("track_geometry_recorded.csv")),
            "--out",
            s(&sub.join("estimates.csv")),
            "--summary",
            s(&summary),
        ]));
        let json: Value =
            serde_json::from_str(&std::fs::read_to_string(&summary).unwrap()).unwrap();
        for w in 0..2 {
            let row = &trend[2 * k + w];
            assert_eq!(row[3], format!("rec{k}/measurements.csv"));
            assert_eq!(row[4], (w + 1).to_string());
            assert!(row[10].is_empty(), "error: {}", row[10]);
            let expect = json["wheelsets"][w]["tan_gamma_e_3mm"].as_f64().unwrap();
            assert_eq!(
                row[5].parse::<f64>().unwrap(),
                expect,
                "rec{k} wheelset {}",
                w + 1
            );
            let expect_std = json["wheelsets"][w]["tan_gamma_e_3mm_std"]
                .as_f64()
                .unwrap();
            assert_eq!(row[6].parse::<f64>().unwrap(), expect_std);
            let converged: f64 = row[8].parse().unwrap();
            assert!((0.0..=4.0).contains(&converged), "{converged}");
            let flagged: f64 = row[9].parse().unwrap();
            assert!((0.0..=1.0).contains(&flagged));
        }
    }
    // The missing recording: reported, values empty, the others unharmed.
    let bad = &trend[2 * n];
    assert!(bad[10].contains("missing/measurements.csv"), "{bad:?}");
    assert!(bad[5].is_empty());

    // The Parquet trend has the same rows.
    let pq = conicity::io::read_table(&one.join("trend.parquet"));
    // (text columns: read_table reads numbers only)
    assert!(pq.is_err());
    let file = std::fs::File::open(one.join("trend.parquet")).unwrap();
    let batches: Vec<_> =
        parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder::try_new(file)
            .unwrap()
            .build()
            .unwrap()
            .collect::<Result<_, _>>()
            .unwrap();
    let rows: usize = batches.iter().map(|b| b.num_rows()).sum();
    assert_eq!(rows, trend.len());
    let c = arrow_array::cast::AsArray::as_primitive::<arrow_array::types::Float64Type>(
        batches[0].column_by_name("conicity").unwrap(),
    );
    for (i, row) in trend.iter().enumerate().take(2 * n) {
        assert_eq!(c.value(i).to_string(), row[5]);
    }
    assert!(
        std::fs::metadata(one.join("figures/trend_v1.png"))
            .unwrap()
            .len()
            > 1000
    );

    // Killed after two recordings, then rerun: only the rest is estimated,
    // and the table is the same.
    let three = d.join("out3");
    let mut child = Command::new(env!("CARGO_BIN_EXE_conicity"))
        .args(["fleet", s(&manifest), "--out", s(&three), "--threads", "1"])
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let start = Instant::now();
    while records(&three) < 2 && start.elapsed() < Duration::from_secs(120) {
        std::thread::sleep(Duration::from_millis(5));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    let done = records(&three);
    assert!(
        (2..n + 1).contains(&done),
        "{done} records when killed: the kill came too late to test resuming"
    );
    assert!(!three.join("trend.csv").exists());
    let o = conicity(&["fleet", s(&manifest), "--out", s(&three), "--threads", "1"]);
    ok(&o);
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(
        e.contains(&format!("({} estimated, {done} already done", n + 1 - done)),
        "{e}"
    );
    assert_eq!(read_trend(&three.join("trend.csv")), trend, "resumed run");
    // A third run has nothing left but the failed recording.
    let o = conicity(&["fleet", s(&manifest), "--out", s(&three)]);
    assert!(
        String::from_utf8_lossy(&o.stderr).contains(&format!("(1 estimated, {n} already done")),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
}

#[test]
fn a_bad_manifest_is_a_located_error() {
    let dir = tempfile::tempdir().unwrap();
    let m = dir.path().join("m.csv");
    std::fs::write(
        &m,
        "recording,track_geometry,vehicle,bogie,date,config\nr.csv,,v1,1,2026-13-01,\n",
    )
    .unwrap();
    let o = conicity(&["fleet", s(&m), "--out", s(&dir.path().join("o"))]);
    assert_eq!(o.status.code(), Some(2));
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(
        e.contains(&format!(
            "{}:2: field `date`: `2026-13-01` is not a date",
            s(&m)
        )),
        "{e}"
    );
}

#[test]
fn trend_rows_round_trip_through_their_record() {
    // The record keeps every field (serde), including empty values.
    let r = TrendRow {
        vehicle: "v".into(),
        bogie: "1".into(),
        date: "2026-01-05".into(),
        recording: "r.csv".into(),
        wheelset: 2,
        conicity: None,
        conicity_std: Some(0.01),
        np_per_mm: None,
        converged_s: Some(0.5),
        nis_flagged_fraction: Some(0.25),
        error: String::new(),
    };
    let back: TrendRow = serde_json::from_str(&serde_json::to_string(&r).unwrap()).unwrap();
    assert_eq!(back, r);
}

#[test]
fn a_parquet_manifest_reads_as_its_csv() {
    use std::sync::Arc;

    use arrow_array::{ArrayRef, RecordBatch, StringArray};
    use arrow_schema::{DataType, Field, Schema};
    use conicity::fleet::{MANIFEST_COLUMNS, read_manifest};

    let dir = tempfile::tempdir().unwrap();
    let rows = [
        ["a/r1.csv", "a/tg.csv", "v1", "1", "2026-01-05", ""],
        ["a/r2.parquet", "", "v2", "2", "2026-02-28", "c.toml"],
    ];
    let csv_path = dir.path().join("m.csv");
    let mut text = MANIFEST_COLUMNS.join(",") + "\n";
    for r in &rows {
        text += &(r.join(",") + "\n");
    }
    std::fs::write(&csv_path, text).unwrap();
    let schema = Arc::new(Schema::new(
        MANIFEST_COLUMNS
            .iter()
            .map(|n| Field::new(*n, DataType::Utf8, true))
            .collect::<Vec<_>>(),
    ));
    let columns: Vec<ArrayRef> = (0..6)
        .map(|k| Arc::new(rows.iter().map(|r| Some(r[k])).collect::<StringArray>()) as ArrayRef)
        .collect();
    let pq_path = dir.path().join("m.parquet");
    let mut w = parquet::arrow::ArrowWriter::try_new(
        std::fs::File::create(&pq_path).unwrap(),
        schema.clone(),
        None,
    )
    .unwrap();
    w.write(&RecordBatch::try_new(schema, columns).unwrap())
        .unwrap();
    w.close().unwrap();
    let from_csv = read_manifest(&csv_path).unwrap();
    assert_eq!(from_csv.len(), 2);
    assert_eq!(from_csv[1].config, "c.toml");
    assert_eq!(read_manifest(&pq_path).unwrap(), from_csv);
}
