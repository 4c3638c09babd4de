//! Track: the design layout (tangents, clothoid transitions, circular arcs) and
//! the lateral alignment irregularity of the rails.
//!
//! Signs follow DESIGN.md §2: curvature κ = 1/R is positive for a left-hand
//! curve, cant φ is positive when the right (+y) rail is higher. Distances `s`
//! are measured along the design centre line in metres.
//!
//! - [`layout`]: [`TrackLayout`] built from [`Segment`]s, with κ(s), dκ/ds(s)
//!   and φ(s);
//! - [`irregularity`]: the ERRI B176 lateral alignment spectrum
//!   ([`ErriSpectrum`]) and a seeded synthesis of it ([`Alignment`]),
//!   tabulated for fast evaluation ([`AlignmentTable`]);
//! - [`recording`]: the geometry as a recording car delivers it
//!   ([`record_geometry`]), with distances in error ([`RecordDistanceMap`]).

pub mod irregularity;
pub mod layout;
pub mod recording;

pub use irregularity::{Alignment, AlignmentTable, ErriLevel, ErriSpectrum, IrregularitySpec};
pub use layout::{
    CANT_BASE_MM, CurveDirection, LayoutSpec, Segment, TrackLayout, TrackPoint, cant_angle_rad,
};
pub use recording::{
    RecordDistanceMap, RecordedGeometryRow, record_geometry, record_geometry_mapped,
};
