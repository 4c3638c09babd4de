//! Which wheel of the wheelset: the one small type the track assembly, the
//! contact solution and the sweep all name (its own module, so that the
//! assembly does not import the solver that builds on it).

use serde::{Deserialize, Serialize};

/// Which wheel/rail pair.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum WheelSide {
    /// The +y side (DESIGN.md §2).
    Right,
    /// The −y side.
    Left,
}
