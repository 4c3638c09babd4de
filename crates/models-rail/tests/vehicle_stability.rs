//! Linear stability of the default vehicle and textbook checks of the linear
//! model's eigenvalues (Klingel; the rigid bogie's kinematic wavelength).

use std::f64::consts::PI;

use models_rail::vehicle::{VehicleParams, stability};

fn default_vehicle() -> VehicleParams {
    VehicleParams::design_default().expect("default vehicle")
}

/// Suspension removed: wheelsets, bogie and carbody are free bodies.
fn without_suspension(mut p: VehicleParams) -> VehicleParams {
    p.k_x_n_per_m = 0.0;
    p.c_x_ns_per_m = 0.0;
    p.k_y_n_per_m = 0.0;
    p.c_y_ns_per_m = 0.0;
    p.k_sy_n_per_m = 0.0;
    p.c_sy_ns_per_m = 0.0;
    p.c_yaw_ns_per_m = 0.0;
    p
}

/// Wavelength (m) of the slowest oscillatory mode, v·2π/ω.
fn slowest_oscillation_wavelength_m(p: &VehicleParams, v: f64, lam: f64) -> f64 {
    let modes = stability::modes(p, v, [lam, lam]).unwrap();
    let w = modes
        .iter()
        .filter(|m| m.imag_rad_per_s > 1e-6)
        .map(|m| m.imag_rad_per_s)
        .fold(f64::INFINITY, f64::min);
    2.0 * PI * v / w
}

#[test]
fn stable_at_250_kmh_for_every_scenario_conicity() {
    let p = default_vehicle();
    let v = 250.0 / 3.6;
    for i in 0..=30 {
        let lam = 0.05 + 0.01 * i as f64;
        let s = stability::max_real_part(&p, v, [lam, lam]).unwrap();
        assert!(s < 0.0, "λ = {lam}: max real part {s} 1/s");
    }
}

#[test]
fn critical_speed_keeps_the_en14363_margin_over_250_kmh() {
    // EN 14363 proves stability at 1.1 × the admissible speed: 275 km/h.
    let p = default_vehicle();
    let search = stability::CriticalSpeedSearch {
        tolerance_mps: 0.5 / 3.6,
        ..Default::default()
    };
    let lams = [0.05, 0.1, 0.178, 0.25, 0.3, 0.35];
    let curve = stability::critical_speed_curve(&p, &lams, &search).unwrap();
    let mut last = f64::INFINITY;
    for pt in curve {
        let vc = pt
            .critical_speed_kmh
            .expect("unstable somewhere below 800 km/h");
        assert!(vc > 275.0, "λ = {}: {vc} km/h", pt.conicity);
        // Higher conicity, lower critical speed.
        assert!(vc < last, "λ = {}: {vc} km/h not below {last}", pt.conicity);
        last = vc;
    }
}

/// DESIGN.md §5: the linear model of the §6 vehicle with a yaw damper of
/// 500 kNs/m and creep coefficients of the §6 table's order (f11 = f22 =
/// 10 MN) has its critical speed at about 360 km/h for λ = 0.178 and 300 km/h
/// for λ = 0.35. Those are values found outside this code (the quasi-static
/// check of DESIGN.md); within 5 %.
#[test]
fn critical_speeds_are_those_of_design_section_5() {
    let mut p = default_vehicle();
    p.c_yaw_ns_per_m = 500e3;
    p.f11_n = 10e6;
    p.f22_n = 10e6;
    let search = stability::CriticalSpeedSearch {
        tolerance_mps: 0.1 / 3.6,
        ..Default::default()
    };
    for (lam, design_kmh) in [(0.178, 360.0), (0.35, 300.0)] {
        let vc = stability::critical_speed_mps(&p, lam, &search)
            .unwrap()
            .expect("unstable somewhere below 800 km/h")
            * 3.6;
        println!("λ = {lam}: critical speed {vc:.1} km/h (DESIGN.md §5: {design_kmh})");
        assert!(
            (vc / design_kmh - 1.0).abs() < 0.05,
            "λ = {lam}: {vc:.1} km/h against DESIGN.md's {design_kmh}"
        );
    }
}

#[test]
fn critical_speed_brackets_a_sign_change_of_the_growth_rate() {
    let p = default_vehicle();
    let search = stability::CriticalSpeedSearch::default();
    let vc = stability::critical_speed_mps(&p, 0.25, &search)
        .unwrap()
        .unwrap();
    let below = stability::max_real_part(&p, vc - 0.05, [0.25, 0.25]).unwrap();
    let above = stability::max_real_part(&p, vc + 0.05, [0.25, 0.25]).unwrap();
    assert!(below < 0.0 && above > 0.0, "{below} {above}");
}

#[test]
fn free_wheelset_eigenfrequency_is_klingel() {
    // Creep-dominated: at 5 m/s the inertia forces are < 0.1 % of the creep
    // forces, and the kinematic mode runs at Klingel's wavelength.
    let mut p = without_suspension(default_vehicle());
    p.f23_nm = 0.0;
    for lam in [0.05, 0.178, 0.35] {
        let klingel = 2.0 * PI * (p.b0_m * p.r0_m / lam).sqrt();
        let got = slowest_oscillation_wavelength_m(&p, 5.0, lam);
        assert!(
            ((got - klingel) / klingel).abs() < 0.02,
            "λ = {lam}: {got} vs {klingel} m"
        );
    }
}

#[test]
fn rigid_bogie_eigenfrequency_is_the_kinematic_bogie_wavelength() {
    // Wheelsets fixed in the frame (very stiff primary suspension), frame
    // free. The classic formula 2π√(b0 r0/λ (1 + l_w²/b0²)) assumes
    // f11 = f22; with f22 ≠ f11 it reads 2π√(b0 r0/λ (1 + f22 l_w²/(f11 b0²))).
    let mut p = without_suspension(default_vehicle());
    p.k_x_n_per_m = 1e10;
    p.k_y_n_per_m = 1e10;
    p.f23_nm = 0.0;
    let ratio = p.l_w_m * p.l_w_m / (p.b0_m * p.b0_m);
    for lam in [0.05, 0.178, 0.35] {
        let mut q = p;
        q.f22_n = q.f11_n;
        let classic = 2.0 * PI * (q.b0_m * q.r0_m / lam * (1.0 + ratio)).sqrt();
        let got = slowest_oscillation_wavelength_m(&q, 5.0, lam);
        assert!(
            ((got - classic) / classic).abs() < 0.02,
            "λ = {lam}: {got} vs {classic} m"
        );
        let general = 2.0 * PI * (p.b0_m * p.r0_m / lam * (1.0 + p.f22_n / p.f11_n * ratio)).sqrt();
        let got = slowest_oscillation_wavelength_m(&p, 5.0, lam);
        assert!(
            ((got - general) / general).abs() < 0.02,
            "λ = {lam}: {got} vs {general} m"
        );
    }
}
