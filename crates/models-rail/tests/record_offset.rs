//! The track-record offset search (issue 21, `estimator::record_offset`)
//! against an independent truth: runs of the truth simulator whose recorded
//! track geometry is shifted by a known d (the record row at s + d holds
//! what was at s), so the search must return d. Seeds 6001–6002 here (the
//! first two of the study's 6001–6010, chosen before looking); the whole
//! study is `study_over_seeds_6001_to_6010` (ignored, about a minute in
//! release) and the example `record_offset_study` (docs/estimator.md,
//! "Track-record offset").

use models_rail::RailError;
use models_rail::estimator::{OffsetFound, OffsetSample, OffsetSearch, search_record_offset};
use models_rail::simulator::{Scenario, Simulator};
use models_rail::track::RecordedGeometryRow;
use models_rail::vehicle::VehicleParams;

const OFFSETS_M: [f64; 6] = [-2.0, -0.7, 0.0, 0.5, 1.5, 2.0];

/// `tangent-1in40` with S1002/60E1 1:40 profile contact instead of the
/// linearised conicity (docs/simulator.md, "Contact models").
const PROFILE_TOML: &str = "name = \"tangent-s1002-1in40\"\nspeed_kmh = 250.0\n\n\
    [[track.segments]]\ntype = \"tangent\"\nlength_m = 3200.0\n\n\
    [track.irregularity]\nlevel = \"low\"\nmin_wavelength_m = 3.0\nmax_wavelength_m = 150.0\n\n\
    [contact]\nmodel = \"profile\"\nwheel = \"s1002\"\nrail = \"60e1\"\ninclination = 40\n";

struct Run {
    rows: Vec<OffsetSample>,
    record: Vec<RecordedGeometryRow>,
    vehicle: VehicleParams,
}

fn simulate(mut scenario: Scenario, seed: u64, duration_s: f64) -> Run {
    scenario.seed = seed;
    scenario.duration_s = duration_s;
    let sim = Simulator::new(&scenario).unwrap();
    let record = sim.recorded_track_geometry().unwrap();
    let rows = sim
        .map(|s| {
            let s = s.unwrap();
            let m = s.measurement;
            OffsetSample {
                distance_m: s.distance_m,
                speed_mps: scenario.speed_mps,
                accel_wheelset_mps2: [m.accel_wheelset1_mps2, m.accel_wheelset2_mps2],
                accel_bogie_mps2: m.accel_bogie_mps2,
                gyro_bogie_radps: m.gyro_bogie_radps,
            }
        })
        .collect();
    Run {
        rows,
        record,
        vehicle: scenario.vehicle,
    }
}

/// The linearised tangent, seed 6001, 20 s: simulated once, shared by the
/// tests that need a run and do not care which.
fn linear_6001() -> &'static Run {
    static RUN: std::sync::OnceLock<Run> = std::sync::OnceLock::new();
    RUN.get_or_init(|| simulate(linear(), 6001, 20.0))
}

fn linear() -> Scenario {
    Scenario::paper("tangent-1in40").unwrap()
}

fn profile() -> Scenario {
    Scenario::from_toml_str(PROFILE_TOML, "<profile>").unwrap()
}

/// The conical contact of the linear scenarios has no contact angles.
fn conical() -> OffsetSearch {
    OffsetSearch {
        contact_angle_ratio_rad_per_mm: 0.0,
        ..OffsetSearch::default()
    }
}

fn shifted(record: &[RecordedGeometryRow], d_m: f64) -> Vec<RecordedGeometryRow> {
    record
        .iter()
        .map(|r| RecordedGeometryRow {
            distance_m: r.distance_m + d_m,
            ..*r
        })
        .collect()
}

fn search(run: &Run, d_m: f64, settings: &OffsetSearch) -> OffsetFound {
    search_record_offset(
        &run.rows,
        &shifted(&run.record, d_m),
        &run.vehicle,
        settings,
    )
    .unwrap()
}

/// Searches every offset of [`OFFSETS_M`]; returns the failures (not
/// resolved or more than `tol_m` off) as text.
fn failures(
    run: &Run,
    label: &str,
    offsets: &[f64],
    settings: &OffsetSearch,
    tol_m: f64,
) -> Vec<String> {
    offsets
        .iter()
        .filter_map(|&d| {
            let f = search(run, d, settings);
            let err = f.offset_m - d;
            (!f.resolved || err.abs() > tol_m).then(|| {
                format!(
                    "{label} d {d:+.1}: found {:+.3} (error {err:+.3}, σ {:.3}), resolved {} {}",
                    f.offset_m, f.sigma_m, f.resolved, f.reason
                )
            })
        })
        .collect()
}

#[test]
fn offsets_on_the_linearised_tangent_are_found_within_0_1_m() {
    let mut bad = Vec::new();
    for seed in [6001, 6002] {
        let run = simulate(linear(), seed, 20.0);
        bad.extend(failures(
            &run,
            &format!("seed {seed}"),
            &OFFSETS_M,
            &conical(),
            0.1,
        ));
    }
    assert!(bad.is_empty(), "{bad:#?}");
}

#[test]
fn offsets_with_profile_contact_are_found_within_0_1_m() {
    let mut bad = Vec::new();
    for seed in [6001, 6002] {
        let run = simulate(profile(), seed, 20.0);
        bad.extend(failures(
            &run,
            &format!("seed {seed}"),
            &[-2.0, 0.5, 2.0],
            &OffsetSearch::default(),
            0.1,
        ));
    }
    assert!(bad.is_empty(), "{bad:#?}");
}

#[test]
fn perfect_track_is_not_resolved_and_the_caller_falls_back_to_zero() {
    let mut scenario = linear();
    scenario.irregularity = None;
    let run = simulate(scenario, 6001, 20.0);
    let f = search(&run, 1.5, &conical());
    assert!(!f.resolved, "{f:?}");
    assert!(!f.reason.is_empty());
    assert_eq!(f.offset_to_use_m(), 0.0);
    assert!(f.correlation < 0.3, "{f:?}");
}

#[test]
fn an_offset_beyond_the_searched_range_is_not_resolved() {
    let run = linear_6001();
    let settings = OffsetSearch {
        range_m: 2.5,
        ..conical()
    };
    // Inside the range: found.
    let inside = search(run, 2.0, &settings);
    assert!(
        inside.resolved && (inside.offset_m - 2.0).abs() < 0.1,
        "{inside:?}"
    );
    // Outside: the best offset is at the end of the range, not a claim.
    let outside = search(run, 4.0, &settings);
    assert!(!outside.resolved, "{outside:?}");
    assert_eq!(outside.offset_to_use_m(), 0.0);
}

#[test]
fn a_record_that_misses_the_run_is_not_resolved() {
    let run = linear_6001();
    let f = search(run, 10_000.0, &conical());
    assert!(!f.resolved);
    assert!(f.reason.contains("overlap"), "{}", f.reason);
    // A run too short to filter: rows of the first 2 s only.
    let short = Run {
        rows: run.rows[..2001].to_vec(),
        record: run.record.clone(),
        vehicle: run.vehicle,
    };
    let f = search(&short, 0.0, &conical());
    assert!(!f.resolved);
    assert!(f.reason.contains("overlap"), "{}", f.reason);
}

#[test]
fn bad_input_is_a_typed_error_naming_its_field() {
    let p = VehicleParams::design_default().unwrap();
    let row = |s: f64| OffsetSample {
        distance_m: s,
        speed_mps: 60.0,
        accel_wheelset_mps2: [0.1, -0.1],
        accel_bogie_mps2: 0.0,
        gyro_bogie_radps: 0.0,
    };
    let rows: Vec<OffsetSample> = (0..100).map(|k| row(k as f64)).collect();
    let record: Vec<RecordedGeometryRow> = (0..400)
        .map(|k| RecordedGeometryRow {
            distance_m: k as f64 * 0.25 - 10.0,
            alignment_m: 1e-3 * (k as f64 * 0.1).sin(),
            curvature_per_m: 0.0,
            cant_rad: 0.0,
        })
        .collect();
    let s = OffsetSearch::default();
    let field = |r: Result<OffsetFound, RailError>| match r {
        Err(RailError::InvalidParameter { field, .. }) => field,
        other => panic!("expected InvalidParameter, got {other:?}"),
    };
    assert_eq!(
        field(search_record_offset(&[], &record, &p, &s)),
        "measurements"
    );
    let mut nan = rows.clone();
    nan[7].accel_wheelset_mps2[1] = f64::NAN;
    assert_eq!(
        field(search_record_offset(&nan, &record, &p, &s)),
        "measurements"
    );
    let mut back = rows.clone();
    back[50].distance_m = 10.0;
    assert_eq!(
        field(search_record_offset(&back, &record, &p, &s)),
        "measurements"
    );
    let mut reverse = rows.clone();
    reverse[3].speed_mps = -1.0;
    assert_eq!(
        field(search_record_offset(&reverse, &record, &p, &s)),
        "measurements"
    );
    assert_eq!(
        field(search_record_offset(&rows, &record[..1], &p, &s)),
        "track_geometry"
    );
    let mut repeated = record.clone();
    repeated[5].distance_m = repeated[4].distance_m;
    assert_eq!(
        field(search_record_offset(&rows, &repeated, &p, &s)),
        "track_geometry"
    );
    let mut inf = record.clone();
    inf[9].alignment_m = f64::INFINITY;
    assert_eq!(
        field(search_record_offset(&rows, &inf, &p, &s)),
        "track_geometry"
    );
    for (settings, name) in [
        (OffsetSearch { range_m: 0.0, ..s }, "record_offset.range_m"),
        (
            OffsetSearch {
                grid_m: f64::NAN,
                ..s
            },
            "record_offset.grid_m",
        ),
        (
            OffsetSearch {
                conicity_band_m: [70.0, 10.0],
                ..s
            },
            "record_offset.conicity_band_m",
        ),
        (
            OffsetSearch {
                offset_bands_m: [[0.5, 9.0], [45.0, 300.0]],
                ..s
            },
            "record_offset.offset_bands_m[0]",
        ),
        (
            OffsetSearch {
                conicity: Some(-0.1),
                ..s
            },
            "record_offset.conicity",
        ),
        (
            OffsetSearch {
                min_correlation: 2.0,
                ..s
            },
            "record_offset.min_correlation",
        ),
        (
            OffsetSearch {
                contact_angle_ratio_rad_per_mm: -1.0,
                ..s
            },
            "record_offset.contact_angle_ratio_rad_per_mm",
        ),
    ] {
        assert_eq!(
            field(search_record_offset(&rows, &record, &p, &settings)),
            name
        );
    }
    let mut vehicle = p;
    vehicle.l_w_m = -1.0;
    assert!(search_record_offset(&rows, &record, &vehicle, &s).is_err());
}

#[test]
fn degenerate_but_valid_input_is_not_resolved_rather_than_a_panic() {
    let p = VehicleParams::design_default().unwrap();
    let record: Vec<RecordedGeometryRow> = (0..40_000)
        .map(|k| RecordedGeometryRow {
            distance_m: k as f64 * 0.25,
            alignment_m: 0.0,
            curvature_per_m: 0.0,
            cant_rad: 0.0,
        })
        .collect();
    let standing = |s: f64, v: f64| OffsetSample {
        distance_m: s,
        speed_mps: v,
        accel_wheelset_mps2: [0.0; 2],
        accel_bogie_mps2: 0.0,
        gyro_bogie_radps: 0.0,
    };
    let s = OffsetSearch::default();
    // A vehicle standing still, one at one distance, one slower than the
    // minimum speed, a straight record and silent sensors.
    for rows in [
        vec![standing(100.0, 0.0); 50],
        vec![standing(100.0, 30.0); 50],
        (0..500)
            .map(|k| standing(100.0 + k as f64 * 0.01, 1.0))
            .collect(),
        (0..100_000)
            .map(|k| standing(100.0 + k as f64 * 0.05, 50.0))
            .collect(),
    ] {
        let f = search_record_offset(&rows, &record, &p, &s).unwrap();
        assert!(!f.resolved, "{f:?}");
        assert_eq!(f.offset_to_use_m(), 0.0);
    }
}

/// The study's seeds at 45 s (docs/estimator.md, "Track-record offset");
/// `cargo test --release -p models-rail --test record_offset -- --ignored`.
#[test]
#[ignore = "about a minute in release; the numbers are in docs/estimator.md"]
fn study_over_seeds_6001_to_6010() {
    let mut bad = Vec::new();
    for seed in 6001..=6010 {
        let run = simulate(linear(), seed, 45.0);
        bad.extend(failures(
            &run,
            &format!("linear seed {seed}"),
            &OFFSETS_M,
            &conical(),
            0.1,
        ));
        let run = simulate(profile(), seed, 45.0);
        bad.extend(failures(
            &run,
            &format!("profile seed {seed}"),
            &OFFSETS_M,
            &OffsetSearch::default(),
            0.1,
        ));
    }
    assert!(bad.is_empty(), "{bad:#?}");
}
