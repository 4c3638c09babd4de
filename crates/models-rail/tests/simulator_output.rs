//! The CSV files of DESIGN.md §8 as the simulator writes them.

use models_rail::simulator::{Scenario, simulate_to_dir};

fn header(path: &std::path::Path) -> Vec<String> {
    let text = std::fs::read_to_string(path).unwrap();
    text.lines()
        .next()
        .unwrap()
        .split(',')
        .map(str::to_owned)
        .collect()
}

#[test]
fn files_have_the_contract_columns_and_round_trip_bit_for_bit() {
    let dir = std::env::temp_dir().join(format!("simulator-output-{}", std::process::id()));
    let mut s = Scenario::paper("tangent-1in40").unwrap();
    s.duration_s = 0.2;
    let files = simulate_to_dir(&s, &dir).unwrap();
    assert_eq!(files.samples, 201);

    let m = header(&files.measurements);
    assert_eq!(
        m,
        [
            "time_s",
            "accel_wheelset1_mps2",
            "accel_wheelset2_mps2",
            "gyro_bogie_radps",
            "accel_bogie_mps2",
            "distance_m",
            "speed_mps"
        ]
    );
    let t = header(&files.truth);
    let want_lead = [
        "time_s",
        "distance_m",
        "curvature_per_m",
        "cant_rad",
        "conicity_true_1",
        "conicity_true_2",
        "alignment_w1_m",
        "alignment_w2_m",
    ];
    assert_eq!(&t[..8], want_lead);
    let states = [
        "dyw1_mps",
        "yw1_m",
        "dpsiw1_radps",
        "psiw1_rad",
        "dyw2_mps",
        "yw2_m",
        "dpsiw2_radps",
        "psiw2_rad",
        "dyb_mps",
        "yb_m",
        "dpsib_radps",
        "psib_rad",
        "dycb_mps",
        "ycb_m",
        "kappa_per_m",
        "phi_rad",
    ];
    assert_eq!(&t[8..24], states);
    assert_eq!(
        &t[24..28],
        [
            "amplitude_w1_m",
            "amplitude_w2_m",
            "secant_conicity_1",
            "secant_conicity_2"
        ]
    );
    // Extended (DESIGN.md §8: extend, do not rename or reorder).
    assert_eq!(
        &t[28..],
        [
            "tan_gamma_e_3mm_true_1",
            "tan_gamma_e_3mm_true_2",
            "speed_mps"
        ]
    );
    let g = header(&files.track_geometry_recorded);
    assert_eq!(
        g,
        ["distance_m", "alignment_m", "curvature_per_m", "cant_rad"]
    );

    // Values read back equal the simulated ones exactly.
    let samples: Vec<_> = models_rail::simulator::Simulator::new(&s)
        .unwrap()
        .collect::<Result<_, _>>()
        .unwrap();
    let mut rdr = csv::Reader::from_path(&files.truth).unwrap();
    for (rec, x) in rdr.records().zip(&samples) {
        let rec = rec.unwrap();
        let yw1: f64 = rec[9].parse().unwrap();
        assert_eq!(yw1.to_bits(), x.truth.state[1].to_bits());
        let conicity: f64 = rec[4].parse().unwrap();
        assert_eq!(conicity, 0.178);
        let at_3mm: f64 = rec[28].parse().unwrap();
        assert_eq!(at_3mm, 0.178, "linear contact: the given λ");
    }
    let mut rdr = csv::Reader::from_path(&files.measurements).unwrap();
    for (rec, x) in rdr.records().zip(&samples) {
        let rec = rec.unwrap();
        let gyro: f64 = rec[3].parse().unwrap();
        assert_eq!(gyro.to_bits(), x.measurement.gyro_bogie_radps.to_bits());
    }
    // The record covers both wheelsets over the run on a 0.25 m grid, and its
    // noise is 0.3 mm.
    let mut rdr = csv::Reader::from_path(&files.track_geometry_recorded).unwrap();
    let rows: Vec<(f64, f64)> = rdr
        .records()
        .map(|r| {
            let r = r.unwrap();
            (r[0].parse().unwrap(), r[1].parse().unwrap())
        })
        .collect();
    let (first, last) = (rows[0].0, rows[rows.len() - 1].0);
    assert!(first <= -s.vehicle.l_w_m && last >= 0.2 * s.speed_mps + s.vehicle.l_w_m);
    assert!(
        rows.windows(2)
            .all(|w| (w[1].0 - w[0].0 - 0.25).abs() < 1e-9)
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn recorded_alignment_is_truth_plus_its_stated_noise() {
    let mut s = Scenario::paper("tangent-1in40").unwrap();
    s.duration_s = 20.0;
    let sim = models_rail::simulator::Simulator::new(&s).unwrap();
    let rec = sim.recorded_track_geometry().unwrap();
    // Truth from the same scenario: the truth CSV's alignment at the leading
    // wheelset, interpolated linearly between samples (6.9 cm apart: the
    // interpolation error is below 1e-7 m) at each record point it spans.
    let samples: Vec<_> = models_rail::simulator::Simulator::new(&s)
        .unwrap()
        .collect::<Result<_, _>>()
        .unwrap();
    let lw = s.vehicle.l_w_m;
    let mut diffs = Vec::new();
    let mut k = 0;
    for r in &rec {
        while k + 1 < samples.len() && samples[k + 1].distance_m + lw < r.distance_m {
            k += 1;
        }
        if k + 1 >= samples.len() || samples[k].distance_m + lw > r.distance_m {
            continue;
        }
        let (a, b) = (&samples[k], &samples[k + 1]);
        let u = (r.distance_m - a.distance_m - lw) / (b.distance_m - a.distance_m);
        let truth = a.truth.alignment_m[0] * (1.0 - u) + b.truth.alignment_m[0] * u;
        diffs.push(r.alignment_m - truth);
    }
    assert!(diffs.len() > 100, "{}", diffs.len());
    let n = diffs.len() as f64;
    let mean = diffs.iter().sum::<f64>() / n;
    let sd = (diffs.iter().map(|d| (d - mean).powi(2)).sum::<f64>() / n).sqrt();
    assert!((sd - 3e-4).abs() < 0.15 * 3e-4, "σ = {sd}");
    assert!(mean.abs() < 4.0 * 3e-4 / n.sqrt(), "mean {mean}");
}
