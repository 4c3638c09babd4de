//! Vehicle parameters of the half vehicle (one bogie, two wheelsets, half a
//! carbody), DESIGN.md §6.
//!
//! The default is the Manchester benchmark vehicle 1 (Iwnicki 1998) converted
//! to the totals the model of DESIGN.md §3 uses: `k_x`, `c_x`, `k_y`, `c_y` are
//! totals per wheelset (both axle boxes), `k_sy`, `c_sy` totals per bogie. The
//! benchmark has no yaw damper; [`DEFAULT_C_YAW_NS_PER_M`] is the one chosen by
//! the stability analysis of `docs/vehicle.md`. The creep coefficients default
//! to Hertz + Kalker at the nominal S1002/60E1 1:40 contact
//! ([`nominal_creep_coefficients`]); a file may override them.
//!
//! # File format
//!
//! TOML with the field names of [`VehicleParams`]; every key is optional and
//! a missing key takes its default, unknown keys are rejected:
//!
//! ```toml
//! c_yaw_ns_per_m = 400e3
//! k_y_n_per_m = 7.768e6
//! f23_nm = 5000.0
//! ```

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::contact::creep::nominal_creep_coefficients;
use crate::track::layout::{line_of, toml_error};
use crate::{RailError, Result};

/// The yaw damper chosen for the default vehicle (Ns/m, per bogie, acting at
/// lever arm `l_c_m`); see `docs/vehicle.md` for the stability analysis.
pub const DEFAULT_C_YAW_NS_PER_M: f64 = 600e3;

/// Declares [`VehicleParams`] and its all-optional TOML mirror from one list,
/// so the two cannot drift apart.
macro_rules! vehicle_params {
    ($( $(#[doc = $doc:literal])* $name:ident = $default:expr; )*) => {
        /// Parameters of the half vehicle in SI units (unit in every name).
        ///
        /// Build with [`VehicleParams::design_default`], [`VehicleParams::from_toml_str`]
        /// or [`VehicleParams::from_toml_file`]; after editing fields call
        /// [`VehicleParams::validate`] (the simulator and the model functions do).
        ///
        /// # Example
        /// ```
        /// use models_rail::vehicle::VehicleParams;
        /// let p = VehicleParams::design_default()?;
        /// assert_eq!(p.m_w_kg, 1813.0);
        /// assert_eq!(p.k_y_n_per_m, 2.0 * 3.884e6);
        /// let q = VehicleParams::from_toml_str("c_yaw_ns_per_m = 250e3", "<string>")?;
        /// assert_eq!(q.c_yaw_ns_per_m, 250e3);
        /// assert_eq!(q.m_w_kg, 1813.0);
        /// # Ok::<(), models_rail::RailError>(())
        /// ```
        #[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
        #[serde(deny_unknown_fields)]
        pub struct VehicleParams {
            $( $(#[doc = $doc])* pub $name: f64, )*
        }

        /// The TOML form of [`VehicleParams`]: every field optional (a missing
        /// one takes the default), each with its span for error messages.
        #[derive(Debug, Clone, Default, Deserialize)]
        #[serde(deny_unknown_fields)]
        pub(crate) struct VehicleParamsToml {
            $( $name: Option<toml::Spanned<f64>>, )*
        }

        /// The `[vehicle]` table of a scenario: the overrides of
        /// [`VehicleParamsToml`] plus the `[vehicle.uncertainty]` table
        /// (read key by key, so that an unknown key can be named with its
        /// line).
        #[derive(Debug, Clone, Default, Deserialize)]
        #[serde(deny_unknown_fields)]
        pub(crate) struct ScenarioVehicleToml {
            $( $name: Option<toml::Spanned<f64>>, )*
            #[serde(default)]
            pub(crate) uncertainty:
                Option<std::collections::BTreeMap<String, toml::Spanned<f64>>>,
        }

        impl ScenarioVehicleToml {
            /// The overrides alone.
            pub(crate) fn overrides(&self) -> VehicleParamsToml {
                VehicleParamsToml { $( $name: self.$name.clone(), )* }
            }
        }

        impl VehicleParamsToml {
            /// The DESIGN.md §6 defaults without the creep coefficients
            /// (those come from the contact computation).
            fn apply(&self, p: &mut VehicleParams) {
                $( if let Some(v) = &self.$name { p.$name = *v.get_ref(); } )*
            }

            /// Byte offset in the source of the value of `field`, if given.
            pub(crate) fn span_start(&self, field: &str) -> Option<usize> {
                match field {
                    $( stringify!($name) => self.$name.as_ref().map(|v| v.span().start), )*
                    _ => None,
                }
            }
        }

        impl VehicleParams {
            /// Names of all fields, in declaration order.
            pub const FIELD_NAMES: &'static [&'static str] = &[$( stringify!($name), )*];

            /// DESIGN.md §6 values with NaN creep coefficients (filled by
            /// [`VehicleParams::design_default`]).
            fn table_values() -> VehicleParams {
                VehicleParams { $( $name: $default, )* }
            }

            /// Number of fields.
            pub const FIELD_COUNT: usize = Self::FIELD_NAMES.len();

            /// The fields as (name, value) pairs (no allocation).
            pub fn fields(&self) -> [(&'static str, f64); Self::FIELD_COUNT] {
                [$( (stringify!($name), self.$name), )*]
            }
        }
    };
}

vehicle_params! {
    /// Wheelset mass m_w (kg).
    m_w_kg = 1813.0;
    /// Wheelset yaw moment of inertia I_w (kg m²).
    i_w_kg_m2 = 1120.0;
    /// Bogie frame mass m_b (kg).
    m_b_kg = 2615.0;
    /// Bogie frame yaw moment of inertia I_b (kg m²).
    i_b_kg_m2 = 3067.0;
    /// Half carbody mass m_cb (kg): half of the 32000 kg carbody.
    m_cb_kg = 16000.0;
    /// Primary longitudinal stiffness K_x (N/m), total per wheelset (2 × 31.391 MN/m).
    k_x_n_per_m = 2.0 * 31.391e6;
    /// Primary longitudinal damping C_x (Ns/m), total per wheelset (2 × 15 kNs/m).
    c_x_ns_per_m = 2.0 * 15e3;
    /// Primary lateral stiffness K_y (N/m), total per wheelset (2 × 3.884 MN/m).
    k_y_n_per_m = 2.0 * 3.884e6;
    /// Primary lateral damping C_y (Ns/m), total per wheelset (2 × 2 kNs/m).
    c_y_ns_per_m = 2.0 * 2e3;
    /// Secondary lateral stiffness K_sy (N/m), total per bogie (2 × 160 kN/m).
    k_sy_n_per_m = 2.0 * 160e3;
    /// Secondary lateral damping C_sy (Ns/m), total per bogie (2 × 32 kNs/m).
    c_sy_ns_per_m = 2.0 * 32e3;
    /// Yaw damper C_yaw (Ns/m) per bogie, acting at lever arm l_c.
    c_yaw_ns_per_m = DEFAULT_C_YAW_NS_PER_M;
    /// Yaw damper lateral lever arm l_c (m).
    l_c_m = 1.3;
    /// Half wheelbase l_w (m): wheelset 1 at +l_w, wheelset 2 at −l_w.
    l_w_m = 1.28;
    /// Lateral semi-spacing of the primary longitudinal springs l_b (m).
    l_b_m = 1.0;
    /// Half the lateral distance between the contact points b0 (m).
    b0_m = 0.75;
    /// Nominal rolling radius r0 (m).
    r0_m = 0.46;
    /// Kalker longitudinal creep coefficient f11 of one contact (N).
    f11_n = f64::NAN;
    /// Kalker lateral creep coefficient f22 of one contact (N).
    f22_n = f64::NAN;
    /// Kalker lateral/spin creep coefficient f23 of one contact (N m).
    f23_nm = f64::NAN;
    /// Gravitational acceleration g (m/s²).
    g_mps2 = 9.81;
}

impl VehicleParams {
    /// DESIGN.md §6 with the chosen yaw damper and the Hertz/Kalker creep
    /// coefficients of the nominal S1002/60E1 1:40 contact.
    ///
    /// # Errors
    /// Whatever [`nominal_creep_coefficients`] reports.
    pub fn design_default() -> Result<Self> {
        let mut p = Self::table_values();
        let creep = nominal_creep_coefficients()?;
        p.f11_n = creep.f11_n;
        p.f22_n = creep.f22_n;
        p.f23_nm = creep.f23_nm;
        p.validate()?;
        Ok(p)
    }

    /// Parses TOML text (all keys optional, defaults from
    /// [`VehicleParams::design_default`]) and validates the result.
    ///
    /// # Errors
    /// [`RailError::Parse`] with the line for malformed TOML, unknown keys or
    /// values out of range (`field` names the key).
    pub fn from_toml_str(text: &str, source_name: &str) -> Result<Self> {
        let raw: VehicleParamsToml =
            toml::from_str(text).map_err(|e| toml_error(&e, text, source_name))?;
        Self::from_raw(&raw, text, source_name, "")
    }

    /// Reads and parses a TOML file, see [`VehicleParams::from_toml_str`].
    ///
    /// # Errors
    /// [`RailError::Io`] if the file cannot be read, else as
    /// [`VehicleParams::from_toml_str`] with the file name.
    pub fn from_toml_file(path: impl AsRef<Path>) -> Result<Self> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|source| RailError::Io {
            path: path.to_owned(),
            source,
        })?;
        Self::from_toml_str(&text, &path.display().to_string())
    }

    /// Builds from the TOML mirror; validation errors become
    /// [`RailError::Parse`] at the line of the offending key, with the field
    /// named `{prefix}{field}`.
    pub(crate) fn from_raw(
        raw: &VehicleParamsToml,
        text: &str,
        source_name: &str,
        prefix: &str,
    ) -> Result<Self> {
        let mut p = Self::table_values();
        raw.apply(&mut p);
        if p.f11_n.is_nan() || p.f22_n.is_nan() || p.f23_nm.is_nan() {
            let creep = nominal_creep_coefficients()?;
            for (slot, v) in [
                (&mut p.f11_n, creep.f11_n),
                (&mut p.f22_n, creep.f22_n),
                (&mut p.f23_nm, creep.f23_nm),
            ] {
                if slot.is_nan() {
                    *slot = v;
                }
            }
        }
        p.validate().map_err(|e| match e {
            RailError::InvalidParameter { field, message } => {
                let line = raw.span_start(&field).map_or(0, |pos| line_of(text, pos));
                RailError::parse(
                    source_name,
                    line,
                    Some(&format!("{prefix}{field}")),
                    message,
                )
            }
            other => other,
        })?;
        Ok(p)
    }

    /// Checks every field: masses, inertias, geometry, f11, f22 and g
    /// positive; stiffnesses, dampers and f23 non-negative (zero removes an
    /// element, as the textbook checks of a free wheelset need); all finite;
    /// and a consistent geometry: the wheels must not overlap (r0 < l_w) and
    /// the contact points must lie inside the wheelbase width plausibly
    /// (b0 < 1.5 m).
    ///
    /// # Errors
    /// [`RailError::InvalidParameter`] naming the first offending field.
    pub fn validate(&self) -> Result<()> {
        for (name, v) in self.fields() {
            if !v.is_finite() {
                return Err(RailError::invalid(name, format!("must be finite, got {v}")));
            }
        }
        let positive = [
            ("m_w_kg", self.m_w_kg),
            ("i_w_kg_m2", self.i_w_kg_m2),
            ("m_b_kg", self.m_b_kg),
            ("i_b_kg_m2", self.i_b_kg_m2),
            ("m_cb_kg", self.m_cb_kg),
            ("l_w_m", self.l_w_m),
            ("l_b_m", self.l_b_m),
            ("b0_m", self.b0_m),
            ("r0_m", self.r0_m),
            ("f11_n", self.f11_n),
            ("f22_n", self.f22_n),
            ("g_mps2", self.g_mps2),
        ];
        for (name, v) in positive {
            if v <= 0.0 {
                return Err(RailError::invalid(
                    name,
                    format!("must be positive, got {v}"),
                ));
            }
        }
        let non_negative = [
            ("k_x_n_per_m", self.k_x_n_per_m),
            ("c_x_ns_per_m", self.c_x_ns_per_m),
            ("k_y_n_per_m", self.k_y_n_per_m),
            ("c_y_ns_per_m", self.c_y_ns_per_m),
            ("k_sy_n_per_m", self.k_sy_n_per_m),
            ("c_sy_ns_per_m", self.c_sy_ns_per_m),
            ("c_yaw_ns_per_m", self.c_yaw_ns_per_m),
            ("l_c_m", self.l_c_m),
            ("f23_nm", self.f23_nm),
        ];
        for (name, v) in non_negative {
            if v < 0.0 {
                return Err(RailError::invalid(
                    name,
                    format!("must not be negative, got {v}"),
                ));
            }
        }
        if self.r0_m >= self.l_w_m {
            return Err(RailError::invalid(
                "r0_m",
                format!(
                    "wheel radius {} m must be smaller than the half wheelbase l_w_m = {} m \
                     (the wheels would overlap)",
                    self.r0_m, self.l_w_m
                ),
            ));
        }
        if self.b0_m >= 1.5 {
            return Err(RailError::invalid(
                "b0_m",
                format!(
                    "half contact spacing {} m is not that of a railway wheelset (expected about \
                     0.75 m)",
                    self.b0_m
                ),
            ));
        }
        Ok(())
    }

    /// Static vertical load of one wheelset on the rails (N): its own weight
    /// plus half the bogie frame and half of the half carbody that rests on
    /// the bogie, `(m_w + m_b/2 + m_cb/2) g` (≈ 109 kN for the default).
    pub fn axle_load_n(&self) -> f64 {
        (self.m_w_kg + 0.5 * self.m_b_kg + 0.5 * self.m_cb_kg) * self.g_mps2
    }

    /// Writes the parameters as TOML (every field).
    ///
    /// # Errors
    /// [`RailError::Config`] if serialisation fails (it does not for finite
    /// values).
    pub fn to_toml_string(&self) -> Result<String> {
        toml::to_string(self).map_err(|e| RailError::Config {
            source_name: "<vehicle>".into(),
            message: e.to_string(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_is_design_table_in_totals() {
        let p = VehicleParams::design_default().unwrap();
        assert_eq!(p.k_x_n_per_m, 62.782e6);
        assert_eq!(p.c_x_ns_per_m, 30e3);
        assert_eq!(p.k_y_n_per_m, 7.768e6);
        assert_eq!(p.c_y_ns_per_m, 4e3);
        assert_eq!(p.k_sy_n_per_m, 320e3);
        assert_eq!(p.c_sy_ns_per_m, 64e3);
        assert_eq!(p.l_w_m, 1.28);
        assert_eq!(p.b0_m, 0.75);
        // The creep coefficients are those of the nominal S1002/60E1 contact:
        // within 1 % of the hand Hertz–Kalker calculation of
        // `contact::creep`'s test
        // `nominal_creep_coefficients_match_a_hand_hertz_kalker_calculation`
        // (f11 = 12.73 MN, f22 = 10.09 MN, f23 = 20.30 kN m; Kalker 1990,
        // Table E.3, a/b = 0.494, ν = 0.3).
        for (what, got, hand) in [
            ("f11", p.f11_n, 12.73e6),
            ("f22", p.f22_n, 10.09e6),
            ("f23", p.f23_nm, 20.30e3),
        ] {
            assert!(
                (got / hand - 1.0).abs() < 0.01,
                "{what} = {got}, by hand {hand}"
            );
        }
        // Axle load ≈ 109 kN, the contact module's wheel load doubled.
        let w = p.axle_load_n();
        assert!((w - 2.0 * crate::contact::creep::DEFAULT_STATIC_WHEEL_LOAD_N).abs() < 1e-6);
    }

    #[test]
    fn toml_round_trip() {
        let p = VehicleParams::design_default().unwrap();
        let text = p.to_toml_string().unwrap();
        let q = VehicleParams::from_toml_str(&text, "<rt>").unwrap();
        assert_eq!(p, q);
    }

    #[test]
    fn errors_name_field_and_line() {
        let e = VehicleParams::from_toml_str("c_yaw_ns_per_m = 1.0\nm_w_kg = -3.0\n", "v.toml")
            .unwrap_err();
        match e {
            RailError::Parse {
                source_name,
                line,
                field,
                ..
            } => {
                assert_eq!(source_name, "v.toml");
                assert_eq!(line, 2);
                assert_eq!(field.as_deref(), Some("m_w_kg"));
            }
            other => panic!("unexpected {other:?}"),
        }
        let e = VehicleParams::from_toml_str("\nmass = 3.0\n", "v.toml").unwrap_err();
        match e {
            RailError::Parse { line, message, .. } => {
                assert_eq!(line, 2);
                assert!(message.contains("mass"), "{message}");
            }
            other => panic!("unexpected {other:?}"),
        }
        let e = VehicleParams::from_toml_str("r0_m = 2.0", "v.toml").unwrap_err();
        assert!(matches!(e, RailError::Parse { field: Some(ref f), .. } if f == "r0_m"));
        let e = VehicleParams::from_toml_str("k_y_n_per_m = \"stiff\"", "v.toml").unwrap_err();
        assert!(matches!(e, RailError::Parse { line: 1, .. }));
    }

    #[test]
    fn validate_rejects_each_bad_field() {
        let p = VehicleParams::design_default().unwrap();
        for name in VehicleParams::FIELD_NAMES {
            let text = format!("{name} = -1.0");
            let e = VehicleParams::from_toml_str(&text, "x").unwrap_err();
            assert!(
                matches!(e, RailError::Parse { field: Some(ref f), .. } if f == name),
                "{name}: {e:?}"
            );
        }
        let mut q = p;
        q.k_y_n_per_m = 0.0; // a removed element is allowed
        q.validate().unwrap();
        q.i_w_kg_m2 = 0.0;
        assert!(q.validate().is_err());
    }
}
