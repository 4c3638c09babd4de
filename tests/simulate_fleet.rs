//! End-to-end tests of `conicity simulate-fleet` (issue 18): the built tool
//! on the tiny fleet of `scenarios/fleet-tiny.toml` (2 vehicles × 3 days ×
//! 1 bogie, 5 s each), its files checked against the spec's closed forms,
//! against `conicity geometry` and `conicity simulate` of the written files
//! (other code paths), and for reproducibility.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::OnceLock;

use conicity::config::EstimateConfig;
use models_rail::profile::{MeasuredProfile, PointListOptions, Profile, S1002};
use models_rail::simulator::{MEASUREMENT_COLUMNS, TRACK_GEOMETRY_COLUMNS};

fn conicity(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_conicity"))
        .args(args)
        .output()
        .expect("the conicity binary runs")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn ok(o: &Output) {
    assert_eq!(o.status.code(), Some(0), "stderr: {}", stderr(o));
}

fn s(p: &Path) -> &str {
    p.to_str().expect("utf-8 path")
}

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// A clean scratch folder under the target directory.
fn scratch(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("simulate_fleet-{name}"));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The tiny spec's values the tests check against.
const KM_PER_DAY: f64 = 2000.0;
const DAYS_BETWEEN: f64 = 14.0;
const CONICITY_START: f64 = 0.2;
const CONICITY_END: f64 = 0.3;
const HALF_WIDTH_MM: f64 = 30.0;

/// The tiny fleet, simulated twice into two folders (concurrently), once.
fn fleets() -> &'static [PathBuf; 2] {
    static FLEETS: OnceLock<[PathBuf; 2]> = OnceLock::new();
    FLEETS.get_or_init(|| {
        let spec = root().join("scenarios/fleet-tiny.toml");
        let dirs = [scratch("a"), scratch("b")];
        std::thread::scope(|scope| {
            let runs: Vec<_> = dirs
                .iter()
                .map(|d| {
                    let spec = &spec;
                    scope.spawn(move || conicity(&["simulate-fleet", s(spec), "--out", s(d)]))
                })
                .collect();
            for r in runs {
                ok(&r.join().unwrap());
            }
        });
        dirs
    })
}

/// A CSV as a header and rows of text fields (no quoting in these files).
fn read_csv(path: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut lines = text.lines();
    let split = |l: &str| l.split(',').map(str::to_owned).collect::<Vec<_>>();
    let header = split(lines.next().unwrap());
    (header, lines.map(split).collect())
}

/// One truth row.
#[derive(Debug, Clone)]
struct Truth {
    recording: String,
    key: (String, String, String),
    date: String,
    mileage_km: f64,
    depth_mm: f64,
    tan_gamma_e: f64,
}

fn truth(dir: &Path) -> Vec<Truth> {
    let (header, rows) = read_csv(&dir.join("truth.csv"));
    assert_eq!(
        header,
        [
            "recording",
            "vehicle",
            "bogie",
            "date",
            "wheelset",
            "mileage_km",
            "hollow_depth_mm",
            "tan_gamma_e_3mm_true"
        ]
    );
    rows.into_iter()
        .map(|r| Truth {
            recording: r[0].clone(),
            key: (r[1].clone(), r[2].clone(), r[4].clone()),
            date: r[3].clone(),
            mileage_km: r[5].parse().unwrap(),
            depth_mm: r[6].parse().unwrap(),
            tan_gamma_e: r[7].parse().unwrap(),
        })
        .collect()
}

#[test]
fn the_fleet_has_its_files_and_a_manifest_of_relative_paths() {
    let dir = &fleets()[0];
    let (header, rows) = read_csv(&dir.join("manifest.csv"));
    assert_eq!(
        header,
        [
            "recording",
            "track_geometry",
            "vehicle",
            "bogie",
            "date",
            "config"
        ]
    );
    assert_eq!(rows.len(), 6, "2 vehicles × 3 days × 1 bogie");
    let mut ids = Vec::new();
    for r in &rows {
        let (vehicle, bogie, date) = (&r[2], &r[3], &r[4]);
        let id = format!("{vehicle}_{bogie}_{date}");
        assert_eq!(r[0], format!("recordings/{id}.csv"));
        assert_eq!(r[1], format!("track/{id}.csv"));
        assert_eq!(r[5], "fleet_config.toml");
        for rel in [&r[0], &r[1], &r[5]] {
            assert!(Path::new(rel).is_relative() && !rel.contains(".."), "{rel}");
            assert!(dir.join(rel).is_file(), "{rel} missing");
        }
        // The measurement CSV of `conicity simulate`: its columns, 5 s at
        // 1 kHz with t = 0.
        let (h, data) = read_csv(&dir.join(&r[0]));
        assert_eq!(h, MEASUREMENT_COLUMNS);
        assert_eq!(data.len(), 5001);
        let (h, _) = read_csv(&dir.join(&r[1]));
        assert_eq!(h, TRACK_GEOMETRY_COLUMNS);
        for w in [1, 2] {
            assert!(dir.join(format!("wheels/{id}_w{w}.csv")).is_file());
        }
        ids.push(id);
        assert!(date.len() == 10 && &date[4..5] == "-" && &date[7..8] == "-");
    }
    let dates: Vec<&str> = rows.iter().take(3).map(|r| r[4].as_str()).collect();
    assert_eq!(dates, ["2026-01-05", "2026-01-19", "2026-02-02"]);
    assert_eq!(&rows[3][2], "V02");
    // The configuration is one `conicity estimate` reads: the base
    // scenario's speed and the nominal profiles.
    let config = EstimateConfig::from_file(&dir.join("fleet_config.toml")).unwrap();
    assert_eq!(config.speed_kmh, 250.0);
    assert!(config.contact.is_some());
    // Each recording has its own irregularity: the track records differ.
    let tracks: Vec<Vec<u8>> = ids
        .iter()
        .map(|id| std::fs::read(dir.join(format!("track/{id}.csv"))).unwrap())
        .collect();
    for i in 0..tracks.len() {
        for j in 0..i {
            assert_ne!(tracks[i], tracks[j], "{} and {}", ids[i], ids[j]);
        }
    }
}

#[test]
fn truth_conicity_rises_with_mileage_for_each_wheelset_as_the_spec_says() {
    let dir = &fleets()[0];
    let rows = truth(dir);
    assert_eq!(rows.len(), 12, "6 recordings × 2 wheelsets");
    let mut by_wheelset: BTreeMap<_, Vec<Truth>> = BTreeMap::new();
    for r in rows {
        by_wheelset.entry(r.key.clone()).or_default().push(r);
    }
    assert_eq!(by_wheelset.len(), 4, "2 vehicles × 2 wheelsets");
    let mut rates = Vec::new();
    for (key, mut days) in by_wheelset {
        days.sort_by(|a, b| a.date.cmp(&b.date));
        assert_eq!(days.len(), 3, "{key:?}");
        for pair in days.windows(2) {
            let (a, b) = (&pair[0], &pair[1]);
            // The mileage of a fortnight at 2000 km/day.
            let km = b.mileage_km - a.mileage_km;
            assert!(
                (km - KM_PER_DAY * DAYS_BETWEEN).abs() < 1e-6,
                "{key:?}: {km}"
            );
            assert!(b.depth_mm > a.depth_mm, "{key:?}: depth");
            assert!(
                b.tan_gamma_e > a.tan_gamma_e,
                "{key:?}: {} after {}",
                b.tan_gamma_e,
                a.tan_gamma_e
            );
        }
        // Depth linear in mileage through the wear law's start depth at
        // mileage 0: d = d0 + k m, the same d0 for every wheelset.
        let k = (days[2].depth_mm - days[0].depth_mm) / (days[2].mileage_km - days[0].mileage_km);
        let d0 = days[0].depth_mm - k * days[0].mileage_km;
        let mid = d0 + k * days[1].mileage_km;
        assert!(
            (mid - days[1].depth_mm).abs() < 1e-12,
            "{key:?}: not linear"
        );
        rates.push((key, d0, k));
    }
    let d0 = rates[0].1;
    for (key, d, _) in &rates {
        assert!((d - d0).abs() < 1e-9, "{key:?}: start depth {d} vs {d0}");
    }
    // The wheelsets differ: four different wear rates.
    for i in 0..rates.len() {
        for j in 0..i {
            assert!((rates[i].2 - rates[j].2).abs() > 1e-9, "same wear rate");
        }
    }
    // Inside the spec's conicity range, and the most worn wheelset on the
    // last day at its end (the depths are solved to 1e-5 in tanγe or 1e-4
    // mm, about 3e-5 in tanγe).
    let all = truth(dir);
    for r in &all {
        assert!(
            r.tan_gamma_e > CONICITY_START - 1e-4 && r.tan_gamma_e < CONICITY_END + 1e-4,
            "{r:?}"
        );
    }
    let most = all
        .iter()
        .max_by(|a, b| a.depth_mm.total_cmp(&b.depth_mm))
        .unwrap();
    assert_eq!(most.date, "2026-02-02");
    assert!((most.tan_gamma_e - CONICITY_END).abs() < 1e-4, "{most:?}");
}

#[test]
fn a_worn_profile_is_the_hollow_of_its_depth_and_geometry_agrees_with_the_truth() {
    let dir = &fleets()[0];
    let rows = truth(dir);
    let row = rows
        .iter()
        .max_by(|a, b| a.depth_mm.total_cmp(&b.depth_mm))
        .unwrap();
    let id = row
        .recording
        .trim_start_matches("recordings/")
        .trim_end_matches(".csv");
    let wheel = dir.join(format!("wheels/{id}_w{}.csv", row.key.2));
    // The file against the closed form: S1002 minus d cos²(π S / 2w) on
    // |S| < w (centre 0), S1002 itself outside.
    let read = MeasuredProfile::from_file(&wheel, &PointListOptions::default()).unwrap();
    let text = std::fs::read_to_string(&wheel).unwrap();
    let mut points = 0;
    for line in text.lines().filter(|l| !l.starts_with('#')).skip(1) {
        let (x, z) = line.split_once(',').unwrap();
        let (x, z): (f64, f64) = (x.parse().unwrap(), z.parse().unwrap());
        let hollow = if x.abs() < HALF_WIDTH_MM {
            row.depth_mm
                * (std::f64::consts::PI * x / (2.0 * HALF_WIDTH_MM))
                    .cos()
                    .powi(2)
        } else {
            0.0
        };
        let expected = S1002.height_mm(x).unwrap() - hollow;
        assert!((z - expected).abs() < 1e-12, "at {x}: {z} vs {expected}");
        points += 1;
    }
    assert_eq!(points, 1301, "−70…60 mm every 0.1 mm");
    assert!((read.height_mm(0.0).unwrap() + row.depth_mm).abs() < 1e-12);
    // `conicity geometry` of the file (contact sweep and EN 15302 code of
    // the geometry command) gives the truth's tanγe(3 mm).
    let o = conicity(&["geometry", "--wheel", s(&wheel), "--json"]);
    ok(&o);
    let json: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let geometry = json["tan_gamma_e_3mm"]["kinematic"].as_f64().unwrap();
    assert!(
        (geometry - row.tan_gamma_e).abs() < 1e-9,
        "geometry {geometry} vs truth {}",
        row.tan_gamma_e
    );
    assert!(json["label"].as_str().unwrap().contains("60E1 1:40"));
}

#[test]
fn a_recording_is_what_conicity_simulate_makes_of_its_scenario() {
    let dir = &fleets()[0];
    let id = "V02_1_2026-01-19";
    let out = scratch("resimulate");
    ok(&conicity(&[
        "simulate",
        s(&dir.join(format!("scenarios/{id}.toml"))),
        "--out",
        s(&out),
    ]));
    assert_eq!(
        std::fs::read(out.join("measurements.csv")).unwrap(),
        std::fs::read(dir.join(format!("recordings/{id}.csv"))).unwrap()
    );
    assert_eq!(
        std::fs::read(out.join("track_geometry_recorded.csv")).unwrap(),
        std::fs::read(dir.join(format!("track/{id}.csv"))).unwrap()
    );
    // And the simulator's own truth CSV carries the fleet truth's tanγe.
    let (header, rows) = read_csv(&out.join("truth.csv"));
    let t = truth(dir);
    for w in [1, 2] {
        let col = header
            .iter()
            .position(|h| *h == format!("tan_gamma_e_3mm_true_{w}"))
            .unwrap();
        let sim: f64 = rows[0][col].parse().unwrap();
        let fleet = t
            .iter()
            .find(|r| r.recording == format!("recordings/{id}.csv") && r.key.2 == w.to_string())
            .unwrap();
        assert_eq!(sim, fleet.tan_gamma_e);
    }
}

/// Every file under `dir`, relative, with its bytes.
fn tree(dir: &Path) -> BTreeMap<PathBuf, Vec<u8>> {
    let mut out = BTreeMap::new();
    let mut stack = vec![dir.to_owned()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else {
                out.insert(
                    p.strip_prefix(dir).unwrap().to_owned(),
                    std::fs::read(&p).unwrap(),
                );
            }
        }
    }
    out
}

#[test]
fn same_seed_same_bytes_other_seed_other_recordings() {
    let [a, b] = fleets();
    let (ta, tb) = (tree(a), tree(b));
    // 6 recordings, 6 tracks, 12 wheels, 6 scenarios, manifest, truth, config.
    assert_eq!(ta.len(), 33, "{:?}", ta.keys().collect::<Vec<_>>());
    assert_eq!(ta.keys().collect::<Vec<_>>(), tb.keys().collect::<Vec<_>>());
    for (name, bytes) in &ta {
        assert!(
            bytes == &tb[name],
            "{} differs between two runs",
            name.display()
        );
    }
    // Seed 8 instead of 7: one vehicle-day is enough to compare.
    let dir = scratch("seed8");
    let text = std::fs::read_to_string(root().join("scenarios/fleet-tiny.toml"))
        .unwrap()
        .replace("seed = 7", "seed = 8")
        .replace("vehicles = 2", "vehicles = 1")
        .replace("days = 3", "days = 1")
        .replace(
            "\"fleet-tangent.toml\"",
            &format!("\"{}\"", s(&root().join("scenarios/fleet-tangent.toml"))),
        );
    assert!(text.contains("seed = 8") && text.contains("days = 1"));
    let spec = dir.join("seed8.toml");
    std::fs::write(&spec, text).unwrap();
    let out = dir.join("out");
    ok(&conicity(&["simulate-fleet", s(&spec), "--out", s(&out)]));
    let id = "V01_1_2026-01-05";
    for file in [format!("recordings/{id}.csv"), format!("track/{id}.csv")] {
        let other = std::fs::read(out.join(&file)).unwrap();
        assert_ne!(
            other,
            ta[Path::new(&file)],
            "{file} the same for seeds 7 and 8"
        );
    }
    // The track record depends on the recording's seed alone, so this
    // difference is the seed's, not the wheels'.
    let d7 = truth(a)[0].mileage_km;
    let d8 = truth(&out)[0].mileage_km;
    assert_ne!(d7, d8, "the initial mileage draw depends on the seed");
}

#[test]
fn bad_specs_give_one_located_line_and_exit_code_2() {
    let dir = scratch("bad");
    let base = std::fs::read_to_string(root().join("scenarios/fleet-tiny.toml"))
        .unwrap()
        .replace(
            "\"fleet-tangent.toml\"",
            &format!("\"{}\"", s(&root().join("scenarios/fleet-tangent.toml"))),
        );
    let line_of = |text: &str, key: &str| {
        text.lines()
            .position(|l| l.starts_with(key))
            .map(|i| i + 1)
            .unwrap()
    };
    for (i, (from, to, field, message)) in [
        ("days = 3", "days = 0", "fleet.days", "must be an integer in 1…3660, got 0"),
        (
            "start_date = \"2026-01-05\"",
            "start_date = \"2026-02-30\"",
            "fleet.start_date",
            "`2026-02-30` is not a calendar date",
        ),
        // Below the new wheel's conicity: hollow wear cannot get there
        // (found by solving the contact of the new S1002).
        (
            "conicity_start = 0.2",
            "conicity_start = 0.1",
            "wear.conicity_start",
            "the new S1002 has tanγe(3 mm) = 0.1771 on 60E1 1:40, gauge 1435 mm and hollow wear only raises it; got 0.1",
        ),
    ]
    .into_iter()
    .enumerate()
    {
        let text = base.replace(from, to);
        assert_ne!(text, base);
        let spec = dir.join(format!("bad{i}.toml"));
        std::fs::write(&spec, &text).unwrap();
        let out = dir.join(format!("out{i}"));
        let o = conicity(&["simulate-fleet", s(&spec), "--out", s(&out)]);
        let e = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{e}");
        assert_eq!(e.trim_end().lines().count(), 1, "one line: {e}");
        let key = to.split(' ').next().unwrap();
        let expected = format!(
            "conicity: error: {}:{}: field `{field}`: {message}",
            spec.display(),
            line_of(&text, key)
        );
        assert_eq!(e.trim_end(), expected);
        assert!(!out.join("manifest.csv").exists());
    }
}
