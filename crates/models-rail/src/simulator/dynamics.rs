//! The truth model: the half vehicle's equations of motion written force by
//! force, independent of the estimator's matrices in [`crate::vehicle::half_vehicle`].
//!
//! Each body sees the track at its own position: the leading wheelset at
//! s_b(t) + l_w, the trailing one at s_b(t) − l_w (so 2 l_w / v later at
//! constant speed; with a speed profile the delay is the exact time the
//! bogie takes for those 2 l_w), bogie and half carbody at the bogie centre
//! s_b(t). The speed v is the bogie's at the instant, v(t) = v(s_b(t)) of the
//! [`super::speed::SpeedProfile`], wherever it appears (creepages, v²κ, vκ). For wheelset i (s₁ = +1, s₂ = −1),
//! with y_rel,i = y_wi − y_irr,i its displacement relative to the rails:
//!
//! ```text
//! creepages      ξ_y = (ẏ_w − v ψ_w)/v                  lateral
//!                ω_abs = ψ̇_w − v κ_i                    absolute yaw rate
//!                ξ_x,R/L = ∓(b0 ω_abs / v + ρ_i / r0)   longitudinal (ρ below)
//!                ξ_sp = ω_abs / v                       spin (from the yaw rate)
//! creep forces   F_y = −2 f22 ξ_y − 2 f23 ξ_sp
//!                M_z = −2 f11 b0 (ρ_i / r0 + b0 ω_abs / v)
//! rolling radius ρ_i = λ_i y_rel,i (linear contact) or Δr(y_rel,i)/2 (profiles)
//! contact angle  F_g = −W/2 (tan δ_R − tan δ_L)(y_rel,i) + f23/r0 (sin δ_R − sin δ_L)(y_rel,i)
//!                (profiles only; W the axle load)
//! primary        F_p = K_y (y_b + s l_w ψ_b − y_w) + C_y (ẏ_b + s l_w ψ̇_b − ẏ_w)
//!                M_p = K_x l_b² (ψ_b − ψ_w) + C_x l_b² (ψ̇_b − ψ̇_w)
//! wheelset       m_w ÿ_w = F_y + F_g + F_p + m_w (v² κ_i − g φ_i)
//!                I_w ψ̈_w = M_z + M_p + I_w v² κ'_i
//! bogie          m_b ÿ_b = −Σ F_p,i + F_s + m_b (v² κ_b − g φ_b)
//!                I_b ψ̈_b = −Σ (s_i l_w F_p,i + M_p,i) − C_yaw l_c² ψ̇_b + I_b v² κ'_b
//! secondary      F_s = K_sy (y_cb − y_b) + C_sy (ẏ_cb − ẏ_b)
//! half carbody   m_cb ÿ_cb = −F_s + m_cb (v² κ_b − g φ_b)
//! ```
//!
//! Differences from the estimator's linear model (on purpose: the truth is
//! the better model):
//! - the trailing wheelset's track inputs are delayed by 2 l_w / v;
//! - the creep moment sees the alignment irregularity, and with profiles the
//!   rolling-radius difference and the contact-angle forces are nonlinear;
//! - spin creepage uses the absolute yaw rate ψ̇ − vκ (the estimator model
//!   uses ψ̇: in the arc of 2850 m that is 2 f23 κ ≈ 14 N per wheelset, 0.2 %
//!   of the uncompensated centrifugal force);
//! - in a clothoid the track frame's yaw acceleration −v² κ' appears as the
//!   inertial moment I v² κ' on each body (≈ 8 N m on a wheelset; zero in
//!   tangents and arcs); with a speed profile the frame's yaw rate vκ also
//!   changes with the speed, and the moment is I (v² κ' + v̇ κ) (v̇ κ is
//!   0.3 N m on a wheelset accelerating at 0.9 m/s² in the 2850 m arc).
//!
//! The longitudinal acceleration v̇ enters only there, through the
//! kinematics of the track frame: the lateral model has no traction or
//! braking forces, no longitudinal creep saturation and no load transfer
//! or pitch, so accelerating changes the lateral dynamics only through the
//! instantaneous v.
//!
//! Accelerometers read the specific force (contact and suspension forces
//! over the mass), `ÿ − (v²κ − gφ)` at the body's own κ, φ (DESIGN.md §2);
//! the gyro reads `ψ̇_b − v κ_b`.

use super::speed::SpeedProfile;
use crate::track::{AlignmentTable, TrackLayout};
use crate::vehicle::{N_DYNAMIC, VehicleParams};

use super::contact_law::ContactLaw;

/// Track as one body sees it.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub(crate) struct BodyTrack {
    pub kappa_per_m: f64,
    pub kappa_slope_per_m2: f64,
    pub phi_rad: f64,
    pub y_irr_m: f64,
}

/// Everything a derivative evaluation produces.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub(crate) struct Evaluation {
    /// dq/dt.
    pub rate: [f64; N_DYNAMIC],
    /// Track at wheelset 1, wheelset 2 and the bogie centre.
    pub track: [BodyTrack; 3],
    /// Specific force (m/s²) along the track-plane y axis: wheelset 1,
    /// wheelset 2, bogie.
    pub specific_force_mps2: [f64; 3],
}

/// The truth model: parameters, speed, track and contact.
#[derive(Debug, Clone)]
pub(crate) struct TruthModel {
    pub p: VehicleParams,
    /// The bogie's distance and speed over time (DESIGN.md §5 runs at a
    /// constant speed; a profile for service-like recordings).
    pub speed: SpeedProfile,
    pub layout: TrackLayout,
    pub alignment: Option<AlignmentTable>,
    pub contact: ContactLaw,
    axle_load_n: f64,
    /// Times at which a body crosses a joint of the layout, ascending.
    break_times_s: Vec<f64>,
}

impl TruthModel {
    pub fn new(
        p: VehicleParams,
        speed: SpeedProfile,
        layout: TrackLayout,
        alignment: Option<AlignmentTable>,
        contact: ContactLaw,
    ) -> Self {
        let speed_ref = &speed;
        let mut break_times_s: Vec<f64> = [p.l_w_m, -p.l_w_m, 0.0]
            .iter()
            .flat_map(|&offset| {
                layout
                    .breakpoints_m()
                    .into_iter()
                    .map(move |b| speed_ref.time_at_distance_s(b - offset))
            })
            .collect();
        // Where the speed law changes: dv/dt jumps, so a step must not
        // straddle that either.
        break_times_s.extend(speed.change_times_s());
        break_times_s.sort_by(f64::total_cmp);
        TruthModel {
            break_times_s,
            axle_load_n: p.axle_load_n(),
            p,
            speed,
            layout,
            alignment,
            contact,
        }
    }

    /// Distance of the bogie centre at `t_s` (m): exact, the closed form
    /// of the speed profile.
    pub fn bogie_distance_m(&self, t_s: f64) -> f64 {
        self.speed.distance_m(t_s)
    }

    /// Speed of the bogie at `t_s` (m/s).
    pub fn speed_mps(&self, t_s: f64) -> f64 {
        self.speed.speed_mps(t_s)
    }

    fn body_track(&self, s_m: f64, stretch: Option<usize>, with_alignment: bool) -> BodyTrack {
        let pt = match stretch {
            Some(i) => self.layout.point_on_stretch(i, s_m),
            None => self.layout.point(s_m),
        };
        BodyTrack {
            kappa_per_m: pt.curvature_per_m,
            kappa_slope_per_m2: pt.curvature_slope_per_m2,
            phi_rad: pt.cant_rad,
            y_irr_m: match (&self.alignment, with_alignment) {
                (Some(a), true) => a.value_m(s_m),
                _ => 0.0,
            },
        }
    }

    /// Positions of wheelset 1, wheelset 2 and the bogie centre at `t_s`.
    fn positions_m(&self, t_s: f64) -> [f64; 3] {
        let sb = self.bogie_distance_m(t_s);
        [sb + self.p.l_w_m, sb - self.p.l_w_m, sb]
    }

    /// Track at both wheelsets and the bogie at time `t_s`; with `stretches`
    /// each body's layout law is the given one (see
    /// [`TrackLayout::point_on_stretch`]).
    pub fn track_at(&self, t_s: f64, stretches: Option<[usize; 3]>) -> [BodyTrack; 3] {
        let s = self.positions_m(t_s);
        let st = |i: usize| stretches.map(|x| x[i]);
        [
            self.body_track(s[0], st(0), true),
            self.body_track(s[1], st(1), true),
            self.body_track(s[2], st(2), false),
        ]
    }

    /// Evaluates the equations of motion at time `t_s` and state `q`.
    pub fn evaluate(&self, t_s: f64, q: &[f64; N_DYNAMIC]) -> Evaluation {
        self.evaluate_on(t_s, q, None)
    }

    /// [`TruthModel::evaluate`] with each body's layout stretch fixed.
    fn evaluate_on(
        &self,
        t_s: f64,
        q: &[f64; N_DYNAMIC],
        stretches: Option<[usize; 3]>,
    ) -> Evaluation {
        let p = &self.p;
        let v = self.speed.speed_mps(t_s);
        // dv/dt; the track frame's yaw acceleration is v² κ' + v̇ κ.
        let dv_dt = self.speed.acceleration_mps2(t_s);
        let frame_yaw = |tr: &BodyTrack| {
            if dv_dt == 0.0 {
                v * v * tr.kappa_slope_per_m2
            } else {
                v * v * tr.kappa_slope_per_m2 + dv_dt * tr.kappa_per_m
            }
        };
        let g = p.g_mps2;
        let track = self.track_at(t_s, stretches);
        let [dyb, yb, dpsib, psib, dycb, ycb] = [q[8], q[9], q[10], q[11], q[12], q[13]];
        let lb2 = p.l_b_m * p.l_b_m;

        let mut rate = [0.0; N_DYNAMIC];
        let mut specific = [0.0; 3];
        let mut bogie_force = 0.0;
        let mut bogie_moment = 0.0;
        for (i, s) in [(0usize, 1.0_f64), (1, -1.0)] {
            let o = 4 * i;
            let (dyw, yw, dpsiw, psiw) = (q[o], q[o + 1], q[o + 2], q[o + 3]);
            let tr = &track[i];
            let y_rel = yw - tr.y_irr_m;
            // Creepages and Kalker's linear creep forces (both wheels).
            let xi_y = (dyw - v * psiw) / v;
            let yaw_rate_abs = dpsiw - v * tr.kappa_per_m;
            let rho = self.contact.rolling_radius_offset_m(i, y_rel);
            let f_creep = -2.0 * p.f22_n * xi_y - 2.0 * p.f23_nm * yaw_rate_abs / v;
            let m_creep = -2.0 * p.f11_n * p.b0_m * (rho / p.r0_m + p.b0_m * yaw_rate_abs / v);
            // Contact-angle (gravitational stiffness and spin) force.
            let f_angle =
                self.contact
                    .contact_angle_force_n(i, y_rel, self.axle_load_n, p.f23_nm, p.r0_m);
            // Primary suspension, acting on the wheelset.
            let f_prim = p.k_y_n_per_m * (yb + s * p.l_w_m * psib - yw)
                + p.c_y_ns_per_m * (dyb + s * p.l_w_m * dpsib - dyw);
            let m_prim =
                p.k_x_n_per_m * lb2 * (psib - psiw) + p.c_x_ns_per_m * lb2 * (dpsib - dpsiw);
            let f_contact = f_creep + f_angle + f_prim;
            specific[i] = f_contact / p.m_w_kg;
            rate[o] = specific[i] + v * v * tr.kappa_per_m - g * tr.phi_rad;
            rate[o + 1] = dyw;
            rate[o + 2] = (m_creep + m_prim) / p.i_w_kg_m2 + frame_yaw(tr);
            rate[o + 3] = dpsiw;
            // Reactions on the bogie frame.
            bogie_force -= f_prim;
            bogie_moment -= s * p.l_w_m * f_prim + m_prim;
        }
        let tb = &track[2];
        let f_sec = p.k_sy_n_per_m * (ycb - yb) + p.c_sy_ns_per_m * (dycb - dyb);
        bogie_force += f_sec;
        bogie_moment -= p.c_yaw_ns_per_m * p.l_c_m * p.l_c_m * dpsib;
        specific[2] = bogie_force / p.m_b_kg;
        let body_field = v * v * tb.kappa_per_m - g * tb.phi_rad;
        rate[8] = specific[2] + body_field;
        rate[9] = dyb;
        rate[10] = bogie_moment / p.i_b_kg_m2 + frame_yaw(tb);
        rate[11] = dpsib;
        rate[12] = -f_sec / p.m_cb_kg + body_field;
        rate[13] = dycb;
        Evaluation {
            rate,
            track,
            specific_force_mps2: specific,
        }
    }

    /// Advances `q` from `t` by `h`, with RK4 steps that end exactly where a
    /// body crosses a joint of the layout or the speed law changes, so that
    /// no step straddles a kink of κ(s), φ(s) or v(t) (which would cost RK4
    /// its order there).
    pub fn advance(&self, t: f64, q: &mut [f64; N_DYNAMIC], h: f64) {
        let end = t + h;
        // Joints strictly inside (t, end), ignoring those within rounding.
        let tiny = 1e-9 * h;
        let first = self.break_times_s.partition_point(|&b| b <= t + tiny);
        let mut t0 = t;
        for &b in &self.break_times_s[first..] {
            if b >= end - tiny {
                break;
            }
            self.rk4_step(t0, q, b - t0);
            t0 = b;
        }
        self.rk4_step(t0, q, end - t0);
    }

    /// One classical RK4 step of size `h` from `(t, q)`, each body on the
    /// layout stretch it occupies at mid-step.
    fn rk4_step(&self, t: f64, q: &mut [f64; N_DYNAMIC], h: f64) {
        let mid = self.positions_m(t + 0.5 * h);
        let stretches = Some(mid.map(|s| self.layout.stretch_index(s)));
        let k1 = self.evaluate_on(t, q, stretches).rate;
        let mut tmp = [0.0; N_DYNAMIC];
        for j in 0..N_DYNAMIC {
            tmp[j] = q[j] + 0.5 * h * k1[j];
        }
        let k2 = self.evaluate_on(t + 0.5 * h, &tmp, stretches).rate;
        for j in 0..N_DYNAMIC {
            tmp[j] = q[j] + 0.5 * h * k2[j];
        }
        let k3 = self.evaluate_on(t + 0.5 * h, &tmp, stretches).rate;
        for j in 0..N_DYNAMIC {
            tmp[j] = q[j] + h * k3[j];
        }
        let k4 = self.evaluate_on(t + h, &tmp, stretches).rate;
        for j in 0..N_DYNAMIC {
            q[j] += h / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j]);
        }
    }
}
