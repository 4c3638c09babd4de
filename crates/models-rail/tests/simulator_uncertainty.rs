//! The truth vehicle drawn around the nominal one (`[vehicle.uncertainty]`):
//! zero σ changes nothing, the draw is reproducible and has the stated
//! statistics, the run integrates it and writes it to `vehicle_truth.toml`.

use std::path::{Path, PathBuf};

use models_rail::RailError;
use models_rail::simulator::{Scenario, Simulator, simulate_to_dir};
use models_rail::vehicle::uncertainty::{DRAWN_FIELDS, TRUNCATED_STD};
use models_rail::vehicle::{VehicleParams, VehicleUncertainty};

/// FNV-1a, 64 bit: a fixed hash of a file's bytes.
fn fnv(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in bytes {
        h ^= u64::from(*b);
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    h
}

/// The first `n` columns of a CSV file, one line each.
fn first_columns(path: &Path, n: usize) -> String {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .map(|l| l.split(',').take(n).collect::<Vec<_>>().join(",") + "\n")
        .collect()
}

/// The first 28 columns of the truth CSV (those it had before the
/// tanγe(3 mm) columns were added).
fn truth_28(path: &Path) -> String {
    first_columns(path, 28)
}

/// The first 6 columns of the measurement CSV (those it had before
/// `speed_mps` was added).
fn measurements_6(path: &Path) -> String {
    first_columns(path, 6)
}

struct TempDir(PathBuf);

impl TempDir {
    fn new(tag: &str) -> TempDir {
        let p = std::env::temp_dir().join(format!(
            "simulator-uncertainty-{tag}-{}",
            std::process::id()
        ));
        let _ = std::fs::remove_dir_all(&p);
        std::fs::create_dir_all(&p).unwrap();
        TempDir(p)
    }

    fn path(&self) -> &Path {
        &self.0
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

fn shipped(name: &str) -> String {
    std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("../../scenarios/{name}.toml")),
    )
    .unwrap()
}

const ZERO_TABLE: &str =
    "\n[vehicle.uncertainty]\ncreep = 0.0\ncreep_spread = 0.0\nsuspension = 0.0\nmass = 0.0\n";

fn bits(p: &VehicleParams) -> Vec<u64> {
    p.fields().iter().map(|(_, v)| v.to_bits()).collect()
}

#[test]
fn zero_sigma_is_the_nominal_vehicle_and_the_run_of_before_bit_for_bit() {
    // Hashes of the files written by the simulator before vehicle
    // uncertainty existed (commit 4814a33), for tangent-1in40 cut to 2 s and
    // curves-s1002-1in40 from 900 m for 0.5 s (profile contact in the arc).
    const BEFORE: [(&str, u64, u64); 2] = [
        (
            "tangent-1in40",
            0xe401_64cf_565e_948d,
            0xb024_787f_051e_c803,
        ),
        (
            "curves-s1002-1in40",
            0x9c33_6342_2dcf_10b9,
            0x021a_8bca_8112_3af9,
        ),
    ];
    let dir = TempDir::new("zero");
    for (name, measurements_hash, truth_hash) in BEFORE {
        for with_table in [false, true] {
            let text = if with_table {
                shipped(name) + ZERO_TABLE
            } else {
                shipped(name)
            };
            let mut s = Scenario::from_toml_str(&text, name).unwrap();
            if with_table {
                assert_eq!(s.vehicle_uncertainty, VehicleUncertainty::default());
            }
            assert_eq!(bits(&s.truth_vehicle().unwrap()), bits(&s.vehicle));
            if name == "tangent-1in40" {
                s.duration_s = 2.0;
            } else {
                s.start_distance_m = 900.0;
                s.duration_s = 0.5;
            }
            let out = dir.path().join(format!("{name}-{with_table}"));
            let files = simulate_to_dir(&s, &out).unwrap();
            let m = measurements_6(&files.measurements);
            assert_eq!(
                fnv(m.as_bytes()),
                measurements_hash,
                "{name} (table {with_table}): measurements changed"
            );
            assert_eq!(
                fnv(truth_28(&files.truth).as_bytes()),
                truth_hash,
                "{name} (table {with_table}): truth changed"
            );
        }
    }
}

fn uncertain_scenario(u: VehicleUncertainty) -> Scenario {
    let mut s = Scenario::paper("tangent-1in40").unwrap();
    s.vehicle_uncertainty = u;
    s
}

#[test]
fn the_same_seed_gives_the_same_draw_and_other_seeds_other_draws() {
    let u = VehicleUncertainty {
        creep: 0.2,
        creep_spread: 0.05,
        suspension: 0.1,
        mass: 0.03,
    };
    let mut s = uncertain_scenario(u);
    let a = s.truth_vehicle_draw().unwrap();
    let b = s.truth_vehicle_draw().unwrap();
    assert_eq!(a, b);
    s.seed = 2;
    let c = s.truth_vehicle_draw().unwrap();
    for (fa, fc) in a.factors.iter().zip(&c.factors) {
        assert_eq!(fa.0, fc.0);
        assert_ne!(fa.1, fc.1, "{}", fa.0);
    }
    // Geometry is never drawn.
    for v in [&a.vehicle, &c.vehicle] {
        for (name, value) in v.fields() {
            if !DRAWN_FIELDS.contains(&name) {
                let nominal = s.vehicle.fields().iter().find(|f| f.0 == name).unwrap().1;
                assert_eq!(value.to_bits(), nominal.to_bits(), "{name}");
            }
        }
    }
}

#[test]
fn creep_coefficients_share_one_factor_without_spread() {
    let u = VehicleUncertainty {
        creep: 0.25,
        ..VehicleUncertainty::default()
    };
    let s = uncertain_scenario(u);
    for seed in 0..50 {
        let mut s = s.clone();
        s.seed = seed;
        let d = s.truth_vehicle_draw().unwrap();
        let f = [
            d.factor("f11_n").unwrap(),
            d.factor("f22_n").unwrap(),
            d.factor("f23_nm").unwrap(),
        ];
        assert_eq!(f, [d.creep_factor; 3]);
        let n = &s.vehicle;
        for ratio in [
            d.vehicle.f11_n / n.f11_n,
            d.vehicle.f22_n / n.f22_n,
            d.vehicle.f23_nm / n.f23_nm,
        ] {
            assert!((ratio - d.creep_factor).abs() < 1e-15, "{ratio}");
        }
        assert_eq!(d.vehicle.k_y_n_per_m, n.k_y_n_per_m);
        assert_eq!(d.vehicle.m_w_kg, n.m_w_kg);
    }
}

/// Mean and sample standard deviation.
fn mean_std(x: &[f64]) -> (f64, f64) {
    let n = x.len() as f64;
    let m = x.iter().sum::<f64>() / n;
    let v = x.iter().map(|v| (v - m).powi(2)).sum::<f64>() / (n - 1.0);
    (m, v.sqrt())
}

#[test]
fn over_2000_seeds_each_factor_has_mean_1_and_the_truncated_sigma() {
    let u = VehicleUncertainty {
        creep: 0.3,
        creep_spread: 0.1,
        suspension: 0.15,
        mass: 0.05,
    };
    let base = uncertain_scenario(u);
    const N: u64 = 2000;
    let mut common = Vec::new();
    let mut fields: Vec<Vec<f64>> = vec![Vec::new(); DRAWN_FIELDS.len()];
    let mut own_creep: Vec<Vec<f64>> = vec![Vec::new(); 3];
    for seed in 0..N {
        let mut s = base.clone();
        s.seed = seed;
        let d = s.truth_vehicle_draw().unwrap();
        common.push(d.creep_factor);
        for (k, (name, f)) in d.factors.iter().enumerate() {
            assert_eq!(*name, DRAWN_FIELDS[k]);
            fields[k].push(*f);
            if k < 3 {
                own_creep[k].push(f / d.creep_factor);
            }
            // Truncation at 3σ bounds every factor.
            let sigma = match k {
                0..=2 => 0.0,
                3..=9 => u.suspension,
                _ => u.mass,
            };
            if sigma > 0.0 {
                assert!((f - 1.0).abs() <= 3.0 * sigma + 1e-12, "{name}: {f}");
            }
        }
    }
    // Each factor 1 + σ z: mean 1 within 3 standard errors, standard
    // deviation σ·0.98658 (z truncated to |z| ≤ 3) within 5 %.
    let check = |label: &str, x: &[f64], sigma: f64| {
        let (m, sd) = mean_std(x);
        let se = sd / (x.len() as f64).sqrt();
        let want = sigma * TRUNCATED_STD;
        eprintln!("{label}: mean {m:.5} (±{se:.5}), std {sd:.5}, want {want:.5}");
        assert!((m - 1.0).abs() < 3.0 * se, "{label}: mean {m}, se {se}");
        assert!(
            (sd / want - 1.0).abs() < 0.05,
            "{label}: std {sd} vs {want}"
        );
    };
    check("common creep", &common, u.creep);
    for k in 0..3 {
        check(
            &format!("{} own", DRAWN_FIELDS[k]),
            &own_creep[k],
            u.creep_spread,
        );
        // The product of two independent factors: variance
        // (1 + a²)(1 + b²) − 1 with a, b the two factors' σ.
        let (a, b) = (u.creep * TRUNCATED_STD, u.creep_spread * TRUNCATED_STD);
        let total = ((1.0 + a * a) * (1.0 + b * b) - 1.0).sqrt() / TRUNCATED_STD;
        check(DRAWN_FIELDS[k], &fields[k], total);
    }
    for k in 3..10 {
        check(DRAWN_FIELDS[k], &fields[k], u.suspension);
    }
    for k in 10..15 {
        check(DRAWN_FIELDS[k], &fields[k], u.mass);
    }
    // Independent: the correlation of two suspension factors is small.
    let (mx, sx) = mean_std(&fields[3]);
    let (my, sy) = mean_std(&fields[5]);
    let r = fields[3]
        .iter()
        .zip(&fields[5])
        .map(|(x, y)| (x - mx) * (y - my))
        .sum::<f64>()
        / ((N - 1) as f64 * sx * sy);
    assert!(r.abs() < 3.0 / (N as f64).sqrt(), "correlation {r}");
}

#[test]
fn the_run_integrates_the_drawn_vehicle_and_writes_it_to_vehicle_truth_toml() {
    let dir = TempDir::new("file");
    let text = shipped("tangent-1in40").replace("seed = 1\n", "seed = 5\nduration_s = 1.0\n")
        + "\n[vehicle]\nc_yaw_ns_per_m = 500e3\n\n[vehicle.uncertainty]\ncreep = 0.3\ncreep_spread = 0.05\nsuspension = 0.15\nmass = 0.05\n";
    let path = dir.path().join("uncertain.toml");
    std::fs::write(&path, &text).unwrap();
    let s = Scenario::from_file(&path).unwrap();
    // The [vehicle] override is the nominal; the draw applies on top.
    assert_eq!(s.vehicle.c_yaw_ns_per_m, 500e3);
    let truth = s.truth_vehicle().unwrap();
    assert_ne!(truth.c_yaw_ns_per_m, 500e3);
    let draw = s.truth_vehicle_draw().unwrap();
    assert!((truth.c_yaw_ns_per_m / 500e3 - draw.factor("c_yaw_ns_per_m").unwrap()).abs() < 1e-15);
    let sim = Simulator::new(&s).unwrap();
    assert_eq!(sim.vehicle(), &truth);

    let out = dir.path().join("out");
    let files = simulate_to_dir(&s, &out).unwrap();
    assert_eq!(files.vehicle_truth, out.join("vehicle_truth.toml"));
    let written = std::fs::read_to_string(&files.vehicle_truth).unwrap();
    assert!(written.starts_with("# Truth vehicle of scenario `tangent-1in40`, seed 5"));
    assert!(written.contains("creep = 0.3, creep_spread = 0.05, suspension = 0.15, mass = 0.05"));
    assert!(written.contains(&format!("common creep {}", draw.creep_factor)));
    for (name, factor) in draw.factors {
        assert!(
            written.contains(&format!("#   {name} × {factor}\n")),
            "{name}"
        );
    }
    let loaded = VehicleParams::from_toml_file(&files.vehicle_truth).unwrap();
    assert_eq!(bits(&loaded), bits(&truth), "round trip bit for bit");

    // The file reproduces the run: the drawn vehicle as the nominal one,
    // without uncertainty, gives the same measurements.
    let mut again = s.clone();
    again.vehicle = loaded;
    again.vehicle_uncertainty = VehicleUncertainty::default();
    let files2 = simulate_to_dir(&again, dir.path().join("again")).unwrap();
    assert_eq!(
        std::fs::read(&files.measurements).unwrap(),
        std::fs::read(&files2.measurements).unwrap()
    );
    // The draw has its own stream: the irregularity is that of the nominal
    // run, the motion is not.
    let mut nominal = s.clone();
    nominal.vehicle_uncertainty = VehicleUncertainty::default();
    let a: Vec<_> = Simulator::new(&nominal)
        .unwrap()
        .collect::<Result<_, _>>()
        .unwrap();
    let b: Vec<_> = Simulator::new(&s)
        .unwrap()
        .collect::<Result<_, _>>()
        .unwrap();
    assert!(
        a.iter()
            .zip(&b)
            .all(|(x, y)| x.truth.alignment_m == y.truth.alignment_m)
    );
    assert!(
        a.iter()
            .zip(&b)
            .any(|(x, y)| x.truth.state[1] != y.truth.state[1])
    );
    assert_eq!(
        nominal.truth_vehicle().unwrap(),
        Simulator::new(&nominal).unwrap().vehicle().to_owned()
    );
}

fn parse_error(table: &str) -> RailError {
    let text = shipped("tangent-1in40") + table;
    Scenario::from_toml_str(&text, "u.toml").unwrap_err()
}

#[test]
fn bad_uncertainty_tables_name_the_file_line_and_field() {
    let lines = shipped("tangent-1in40").lines().count();
    // σ out of range.
    for bad in ["0.31", "-0.01", "nan"] {
        let e = parse_error(&format!(
            "\n[vehicle.uncertainty]\nsuspension = 0.1\ncreep = {bad}\n"
        ));
        assert!(
            matches!(&e, RailError::Parse { source_name, line, field: Some(f), .. }
                if source_name == "u.toml" && *line == lines + 4 && f == "vehicle.uncertainty.creep"),
            "{bad}: {e}"
        );
    }
    // An unknown key.
    let e = parse_error("\n[vehicle.uncertainty]\ncreep = 0.1\nfriction = 0.2\n");
    assert!(
        matches!(&e, RailError::Parse { line, field: Some(f), .. }
            if *line == lines + 4 && f == "vehicle.uncertainty.friction"),
        "{e}"
    );
    // The inline form has its line too.
    let e = parse_error("\n[vehicle]\nuncertainty = { mass = 0.5 }\n");
    assert!(
        matches!(&e, RailError::Parse { line, field: Some(f), .. }
            if *line == lines + 3 && f == "vehicle.uncertainty.mass"),
        "{e}"
    );
    assert!(e.to_string().contains("0…0.3"), "{e}");
    // A program's σ out of range is refused by the simulator.
    let mut s = Scenario::paper("tangent-1in40").unwrap();
    s.vehicle_uncertainty.mass = 0.4;
    let e = Simulator::new(&s).unwrap_err();
    assert!(
        matches!(&e, RailError::InvalidParameter { field, .. } if field == "vehicle.uncertainty.mass"),
        "{e}"
    );
}
