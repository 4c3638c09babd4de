//! Builds the contact law of each wheelset from the scenario: linear, or a
//! contact table from the profiles (built-in or measured) or a Δr file.

use std::sync::Arc;

use super::contact_law::{ContactLaw, ProfileContact, WheelsetContact};
use super::scenario::{ContactSpec, Scenario};
use crate::Result;

/// The law of wheelset `i` (0, 1) from `spec` (solves the profile contact
/// over ±15 mm once).
fn build_one(spec: &ContactSpec, i: usize) -> Result<WheelsetContact> {
    Ok(match spec {
        ContactSpec::Linear { conicity } => WheelsetContact::Linear {
            conicity: conicity.values()[i],
        },
        ContactSpec::Profile(p) => WheelsetContact::Table(Arc::new(ProfileContact {
            table: p.contact_table()?,
            contact_angle_effects: p.contact_angle_effects,
        })),
    })
}

/// Both wheelsets' laws; one table shared when the trailing wheelset has
/// the leading one's contact.
pub(crate) fn build(scenario: &Scenario) -> Result<ContactLaw> {
    let leading = build_one(&scenario.contact, 0)?;
    let trailing = match (&scenario.trailing_contact, &leading) {
        (Some(spec), _) => build_one(spec, 1)?,
        (None, WheelsetContact::Table(t)) => WheelsetContact::Table(Arc::clone(t)),
        (None, WheelsetContact::Linear { .. }) => build_one(&scenario.contact, 1)?,
    };
    Ok(ContactLaw {
        wheelsets: [leading, trailing],
    })
}
