//! The truth simulator's contact from real wheels: Δr tables (the EN 15302
//! benchmark cases of the shared fixtures), tables with contact angles,
//! measured point-list profiles, a different trailing contact, and the
//! errors of bad files.

use std::path::{Path, PathBuf};

use models_rail::RailError;
use models_rail::conicity::{DeltaRFunction, kinematic};
use models_rail::profile::{Profile, Rail60E1, S1002};
use models_rail::simulator::{Scenario, Simulator, simulate_to_dir};
use models_rail::vehicle::State;

fn fixtures() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/fixtures/en15302-annex-e")
}

/// (tanγe, lower_a, upper_a) of the benchmark's reference at ŷ = 3.0 mm.
fn reference_at_3mm(case: usize) -> (f64, f64, f64) {
    let path = fixtures().join(format!("reference_E{case}.csv"));
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut lines = text.lines();
    assert_eq!(
        lines.next().map(str::trim),
        Some("amplitude_mm,tan_gamma_e,upper_a,lower_a,upper_b,lower_b")
    );
    for l in lines {
        let v: Vec<f64> = l.split(',').map(|f| f.trim().parse().unwrap()).collect();
        if (v[0] - 3.0).abs() < 1e-9 {
            return (v[1], v[3], v[2]);
        }
    }
    panic!("E{case}: no 3.0 mm row");
}

/// A short, noise-free tangent scenario with the given contact tables
/// (everything after `[contact]`).
fn scenario_text(contact: &str) -> String {
    format!(
        "name = \"contact-test\"\nspeed_kmh = 100.0\nseed = 3\nduration_s = 0.2\n\n\
         [[track.segments]]\ntype = \"tangent\"\nlength_m = 200.0\n\n\
         [sensors]\naccel_noise_mps2 = 0.0\ngyro_noise_radps = 0.0\n\n\
         [contact]\n{contact}"
    )
}

/// A fresh directory under the system's temp dir, removed on drop.
struct TempDir(PathBuf);

impl TempDir {
    fn new(tag: &str) -> TempDir {
        let p =
            std::env::temp_dir().join(format!("simulator-contact-{tag}-{}", std::process::id()));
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

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

/// The values of one column of a CSV file.
fn column(path: &Path, name: &str) -> Vec<f64> {
    let mut rdr = csv::Reader::from_path(path).unwrap();
    let k = rdr
        .headers()
        .unwrap()
        .iter()
        .position(|h| h == name)
        .unwrap_or_else(|| panic!("no column {name}"));
    rdr.records()
        .map(|r| r.unwrap()[k].parse().unwrap())
        .collect()
}

#[test]
fn delta_r_tables_of_the_en15302_benchmark_drive_a_run_with_their_conicity() {
    let dir = TempDir::new("dr");
    for case in [1usize, 5] {
        // The table beside the scenario, named relative to it.
        let name = format!("dr_E{case}.csv");
        std::fs::copy(fixtures().join(&name), dir.path().join(&name)).unwrap();
        let path = write(
            dir.path(),
            &format!("e{case}.toml"),
            &scenario_text(&format!("model = \"delta_r\"\ntable = \"{name}\"\n")),
        );
        let scenario = Scenario::from_file(&path).unwrap();
        let out = dir.path().join(format!("out{case}"));
        let files = simulate_to_dir(&scenario, &out).unwrap();
        assert_eq!(files.samples, 201);
        let (reference, lower, upper) = reference_at_3mm(case);
        let dr = DeltaRFunction::from_csv_file(fixtures().join(&name)).unwrap();
        let direct = kinematic(&dr, 3.0).unwrap().tan_gamma_e;
        for i in 1..=2 {
            let col = column(&files.truth, &format!("tan_gamma_e_3mm_true_{i}"));
            assert_eq!(col.len(), 201);
            assert!(col.iter().all(|&v| v == col[0]), "E{case}: a constant");
            let got = col[0];
            eprintln!("E{case} wheelset {i}: tanγe(3 mm) = {got:.5} (reference {reference})");
            assert!(
                (lower..=upper).contains(&got),
                "E{case}: {got} outside band a [{lower}, {upper}] of {reference}"
            );
            // And it is the EN 15302 kinematic value of the table itself.
            assert!((got - direct).abs() < 1e-9, "E{case}: {got} vs {direct}");
        }
        let sim = Simulator::new(&scenario).unwrap();
        for i in 0..2 {
            let t = sim.contact_table(i).unwrap();
            assert_eq!(
                sim.tan_gamma_e_3mm_true()[i],
                t.equivalent_conicity_fn().tan_gamma_e(0.003)
            );
        }
        // A table has no contact angles: no contact-angle force.
        assert!(!sim.contact_table(0).unwrap().has_contact_angles());
    }
}

/// The table y = −10…10 mm, Δr = 0.3 y, and (with `angles`) Δγ = 0.004 rad
/// per mm of y.
fn cone_table(angles: bool) -> String {
    let mut t = String::from(if angles {
        "y_mm,delta_r_mm,delta_gamma_rad\n"
    } else {
        "y_mm,delta_r_mm\n"
    });
    for k in -20..=20 {
        let y = 0.5 * k as f64;
        if angles {
            t.push_str(&format!("{y},{},{}\n", 0.3 * y, 0.004 * y));
        } else {
            t.push_str(&format!("{y},{}\n", 0.3 * y));
        }
    }
    t
}

/// Lateral specific force of both wheelsets at t = 0 with the whole vehicle
/// displaced 2.5 mm (suspension unloaded, no creep: only the contact-angle
/// force acts) and the vehicle.
fn displaced_start(contact: &str, dir: &Path, name: &str) -> ([f64; 2], Scenario) {
    let text = format!(
        "{}\n[initial]\nyw1_m = 0.0025\nyw2_m = 0.0025\nyb_m = 0.0025\nycb_m = 0.0025\n",
        scenario_text(contact)
    );
    let path = write(dir, name, &text);
    let s = Scenario::from_file(&path).unwrap();
    let first = Simulator::new(&s).unwrap().next_sample().unwrap().unwrap();
    let m = first.truth.measurement_clean;
    ([m.accel_wheelset1_mps2, m.accel_wheelset2_mps2], s)
}

#[test]
fn a_table_with_contact_angles_gives_the_contact_angle_force_and_one_without_none() {
    let dir = TempDir::new("angles");
    write(dir.path(), "with.csv", &cone_table(true));
    write(dir.path(), "without.csv", &cone_table(false));

    let (accel, s) = displaced_start(
        "model = \"delta_r\"\ntable = \"with.csv\"\n",
        dir.path(),
        "with.toml",
    );
    // By hand: W = (m_w + m_b/2 + m_cb/2) g, F = −(W/2 − f23/r0) Δγ with
    // Δγ(2.5 mm) = 0.01 rad.
    let p = &s.vehicle;
    let w = (p.m_w_kg + 0.5 * p.m_b_kg + 0.5 * p.m_cb_kg) * p.g_mps2;
    let want = -(0.5 * w - p.f23_nm / p.r0_m) * 0.01;
    for (i, a) in accel.iter().enumerate() {
        let force = a * p.m_w_kg;
        eprintln!("wheelset {}: {force:.3} N, by hand {want:.3} N", i + 1);
        assert!(((force - want) / want).abs() < 1e-12, "{force} vs {want}");
    }
    assert!(want < -100.0, "a restoring force of some size: {want}");

    let (accel, _) = displaced_start(
        "model = \"delta_r\"\ntable = \"without.csv\"\n",
        dir.path(),
        "without.toml",
    );
    assert_eq!(accel, [0.0, 0.0]);
    let (accel, _) = displaced_start(
        "model = \"delta_r\"\ntable = \"with.csv\"\ncontact_angle_effects = false\n",
        dir.path(),
        "off.toml",
    );
    assert_eq!(accel, [0.0, 0.0]);
}

/// A profile sampled every `step` mm as a point list.
fn point_list(p: &dyn Profile, step: f64, header: &str) -> String {
    let (lo, hi) = p.domain_mm();
    let n = ((hi - lo) / step).floor() as usize;
    let mut t = format!("{header}\n");
    for k in 0..=n {
        let x = (lo + k as f64 * step).min(hi);
        t.push_str(&format!("{x},{}\n", p.height_mm(x).unwrap()));
    }
    if lo + n as f64 * step < hi - 1e-9 {
        t.push_str(&format!("{hi},{}\n", p.height_mm(hi).unwrap()));
    }
    t
}

#[test]
fn measured_point_lists_of_s1002_and_60e1_give_the_built_in_contact() {
    let dir = TempDir::new("points");
    write(
        dir.path(),
        "s1002_points.csv",
        &point_list(&S1002::new(), 0.1, "lateral_mm,radius_increase_mm"),
    );
    // Whitespace-separated, as some profile gauges write it.
    write(
        dir.path(),
        "60e1_points.txt",
        &point_list(&Rail60E1::new(), 0.1, "# u z").replace(',', " "),
    );
    let contact = |wheel: &str, rail: &str| {
        format!("model = \"profile\"\nwheel = \"{wheel}\"\nrail = \"{rail}\"\ninclination = 40\n")
    };
    let built_in = write(
        dir.path(),
        "built_in.toml",
        &scenario_text(&contact("S1002", "60E1")),
    );
    let measured = write(
        dir.path(),
        "measured.toml",
        &scenario_text(&contact("s1002_points.csv", "60e1_points.txt")),
    );
    let a = Simulator::new(&Scenario::from_file(&built_in).unwrap()).unwrap();
    let b = Simulator::new(&Scenario::from_file(&measured).unwrap()).unwrap();
    let (ta, tb) = (a.contact_table(0).unwrap(), b.contact_table(0).unwrap());
    let (ya, yb) = (ta.delta_r_function().y_mm(), tb.delta_r_function().y_mm());
    assert_eq!(ya, yb, "the same sweep grid");
    let (da, db) = (
        ta.delta_r_function().delta_r_mm(),
        tb.delta_r_function().delta_r_mm(),
    );
    // The spline through points 0.1 mm apart moves the contact points a
    // little, and a contact jump (Δr steps by up to 6 mm at flange contact)
    // by up to one grid step: so each Δr of the built-in table is matched
    // by the point lists' Δr at the same y or one step (0.01 mm) beside it,
    // to 1.5 % of |Δr| (at least of 0.1 mm); on the tread (|y| ≤ 6 mm) to
    // 5 µm.
    let mut worst_rel: f64 = 0.0;
    let mut worst_tread: f64 = 0.0;
    for k in 1..da.len() - 1 {
        let d = (k - 1..=k + 1)
            .map(|j| (da[k] - db[j]).abs())
            .fold(f64::INFINITY, f64::min);
        worst_rel = worst_rel.max(d / da[k].abs().max(0.1));
        if ya[k].abs() <= 6.0 {
            worst_tread = worst_tread.max(d);
        }
    }
    eprintln!("Δr: largest difference {worst_rel:.2e} of |Δr|, on the tread {worst_tread:.2e} mm");
    assert!(worst_rel < 0.015, "Δr differs by {worst_rel} of itself");
    assert!(
        worst_tread < 5e-3,
        "Δr on the tread differs by {worst_tread} mm"
    );
    let (ca, cb) = (a.tan_gamma_e_3mm_true(), b.tan_gamma_e_3mm_true());
    eprintln!("tanγe(3 mm): built-in {ca:?}, point lists {cb:?}");
    for i in 0..2 {
        assert!((ca[i] - cb[i]).abs() < 1e-3, "{ca:?} vs {cb:?}");
        assert!((ca[i] - 0.178).abs() < 0.03, "S1002/60E1 1:40: {ca:?}");
    }
    // Both short runs stay centred and agree.
    for (x, y) in Simulator::new(&Scenario::from_file(&built_in).unwrap())
        .unwrap()
        .zip(Simulator::new(&Scenario::from_file(&measured).unwrap()).unwrap())
    {
        let (x, y) = (x.unwrap(), y.unwrap());
        assert!(
            (x.truth.state[State::YW1.index()] - y.truth.state[State::YW1.index()]).abs() < 1e-9
        );
    }
}

#[test]
fn the_trailing_wheelset_can_have_its_own_contact() {
    let dir = TempDir::new("trailing");
    let table = fixtures().join("dr_E1.csv");
    let text = scenario_text(&format!(
        "model = \"linear\"\nconicity = 0.2\n\n[trailing_contact]\nmodel = \"delta_r\"\ntable = \"{}\"\n",
        table.display()
    ));
    let s = Scenario::from_file(write(dir.path(), "t.toml", &text)).unwrap();
    let sim = Simulator::new(&s).unwrap();
    let e1 = kinematic(&DeltaRFunction::from_csv_file(&table).unwrap(), 3.0)
        .unwrap()
        .tan_gamma_e;
    let [lead, trail] = sim.tan_gamma_e_3mm_true();
    assert_eq!(lead, 0.2);
    assert!((trail - e1).abs() < 1e-9, "{trail} vs {e1}");
    assert!(sim.contact_table(0).is_none() && sim.contact_table(1).is_some());
    // Without [trailing_contact], both wheelsets have the leading contact;
    // `[λ1, λ2]` gives each its own.
    let text = scenario_text("model = \"linear\"\nconicity = [0.1, 0.3]\n");
    let s = Scenario::from_toml_str(&text, "t.toml").unwrap();
    assert_eq!(
        Simulator::new(&s).unwrap().tan_gamma_e_3mm_true(),
        [0.1, 0.3]
    );
}

#[test]
fn any_inclination_gauge_and_back_to_back_are_accepted() {
    let text = scenario_text(
        "model = \"profile\"\nwheel = \"s1002\"\nrail = \"60e1\"\ninclination = inf\n\
         gauge_mm = 1437.0\nback_to_back_mm = 1358.0\n",
    );
    let s = Scenario::from_toml_str(&text, "v.toml").unwrap();
    let models_rail::simulator::ContactSpec::Profile(p) = &s.contact else {
        panic!("profile contact");
    };
    assert!(p.inclination.is_infinite());
    assert_eq!(p.assembly_parameters().back_to_back_mm, 1358.0);
    let text = scenario_text("model = \"profile\"\ninclination = 1.0\n");
    let e = Scenario::from_toml_str(&text, "v.toml").unwrap_err();
    assert!(
        matches!(e, RailError::Parse { line: 16, field: Some(ref f), .. } if f == "contact.inclination"),
        "{e}"
    );
    let text = scenario_text("model = \"profile\"\nback_to_back_mm = 1500.0\n");
    let e = Scenario::from_toml_str(&text, "v.toml").unwrap_err();
    assert!(
        matches!(e, RailError::Parse { line: 16, field: Some(ref f), .. } if f == "contact.back_to_back_mm"),
        "{e}"
    );
}

#[test]
fn bad_files_are_typed_errors_naming_the_file_line_and_field() {
    let dir = TempDir::new("bad");
    // An unknown wheel file: the scenario's line and key, and the path.
    let path = write(
        dir.path(),
        "w.toml",
        &scenario_text("model = \"profile\"\nwheel = \"worn_wheel.csv\"\n"),
    );
    let e = Scenario::from_file(&path).unwrap_err();
    match &e {
        RailError::Parse {
            source_name,
            line,
            field,
            message,
        } => {
            assert_eq!(source_name, &path.display().to_string());
            assert_eq!(*line, 16);
            assert_eq!(field.as_deref(), Some("contact.wheel"));
            let missing = dir.path().join("worn_wheel.csv");
            assert!(
                message.contains(&missing.display().to_string()),
                "{message}"
            );
        }
        other => panic!("unexpected {other:?}"),
    }
    // A bad table: the table's own line and column.
    write(
        dir.path(),
        "bad.csv",
        "y_mm,delta_r_mm\n-1,-0.3\n0,0\n1,0.3x\n2,0.6\n",
    );
    let path = write(
        dir.path(),
        "t.toml",
        &scenario_text("model = \"delta_r\"\ntable = \"bad.csv\"\n"),
    );
    let e = Scenario::from_file(&path).unwrap_err();
    let table = dir.path().join("bad.csv").display().to_string();
    assert!(
        matches!(&e, RailError::Parse { source_name, line: 4, field: Some(f), .. }
            if *source_name == table && f == "delta_r_mm"),
        "{e}"
    );
    // A bad angle: its column.
    write(
        dir.path(),
        "bad_angle.csv",
        "y_mm,delta_r_mm,delta_gamma_rad\n-1,-0.3,0\n0,0,0\n1,0.3,abc\n",
    );
    let path = write(
        dir.path(),
        "a.toml",
        &scenario_text("model = \"delta_r\"\ntable = \"bad_angle.csv\"\n"),
    );
    let e = Scenario::from_file(&path).unwrap_err();
    assert!(
        matches!(&e, RailError::Parse { line: 4, field: Some(f), .. } if f == "delta_gamma_rad"),
        "{e}"
    );
    // A missing table of the trailing wheelset, and a directory as a table.
    let text = scenario_text(
        "model = \"linear\"\nconicity = 0.1\n[trailing_contact]\nmodel = \"delta_r\"\ntable = \"nope.csv\"\n",
    );
    let e = Scenario::from_toml_str_in(&text, "tr.toml", dir.path()).unwrap_err();
    assert!(
        matches!(&e, RailError::Parse { line: 19, field: Some(f), .. } if f == "trailing_contact.table"),
        "{e}"
    );
    let text = scenario_text("model = \"delta_r\"\ntable = \".\"\n");
    let e = Scenario::from_toml_str_in(&text, "d.toml", dir.path()).unwrap_err();
    assert!(e.to_string().contains("not a regular file"), "{e}");
    // An unknown model and an unknown key.
    let e = Scenario::from_toml_str(&scenario_text("model = \"elastic\"\n"), "m.toml").unwrap_err();
    assert!(e.to_string().starts_with("m.toml:"), "{e}");
    let e = Scenario::from_toml_str(
        &scenario_text("model = \"delta_r\"\ntable = \"x.csv\"\ninclination = 40\n"),
        "k.toml",
    )
    .unwrap_err();
    assert!(e.to_string().contains("inclination"), "{e}");
}
