//! The engine's one error type. Inputs are checked at the boundary (`input.rs`); past it
//! the algorithms assume valid data.

use std::fmt;

#[derive(Debug, Clone, PartialEq)]
pub enum Error {
    /// A coordinate is NaN or infinite.
    NonFinite { index: usize },
    /// A coordinate is nonzero but outside the magnitudes for which the exact predicates
    /// are exact (see `input::MIN_MAGNITUDE`).
    MagnitudeOutOfRange { index: usize, value: f64 },
    /// A segment refers to a point that does not exist.
    SegmentIndexOutOfRange {
        segment: usize,
        index: i64,
        n_points: usize,
    },
    /// Fewer than three distinct points.
    TooFewPoints { distinct: usize },
    /// Every point lies on one line: there is no triangle.
    AllCollinear { n_points: usize },
    /// Noding did not settle: rounding kept making crossings near this input segment.
    NodingUnresolved { segment: usize },
    /// This input segment could not be embedded as a chain of edges (the final exact check
    /// found it broken); the mesh is not returned.
    NotConforming { segment: usize, reason: String },
    /// The caller's cancel callback asked to stop (for the Python binding: a signal).
    Cancelled,
    /// The time limit given ran out.
    TimedOut { seconds: f64 },
}

impl From<crate::control::Stop> for Error {
    fn from(stop: crate::control::Stop) -> Self {
        match stop {
            crate::control::Stop::Cancelled => Error::Cancelled,
            crate::control::Stop::TimedOut { seconds } => Error::TimedOut { seconds },
        }
    }
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Error::NonFinite { index } => write!(f, "points[{index}] is not finite"),
            Error::MagnitudeOutOfRange { index, value } => write!(
                f,
                "points[{index}] has coordinate {value:e}: exact predicates need 0 or a \
                 magnitude between 2^-150 (7.0e-46) and 2^150 (1.4e45)"
            ),
            Error::SegmentIndexOutOfRange {
                segment,
                index,
                n_points,
            } => write!(
                f,
                "segments[{segment}] refers to point {index}, outside 0..{n_points}"
            ),
            Error::TooFewPoints { distinct } => write!(
                f,
                "need at least 3 distinct points to triangulate, got {distinct}"
            ),
            Error::AllCollinear { n_points } => {
                write!(
                    f,
                    "all {n_points} distinct points are collinear: no triangle exists"
                )
            }
            Error::NodingUnresolved { segment } => write!(
                f,
                "segments[{segment}]: noding did not settle (rounding kept making new \
                 crossings with nearly coincident segments)"
            ),
            Error::NotConforming { segment, reason } => {
                write!(f, "segments[{segment}] could not be embedded: {reason}")
            }
            Error::Cancelled => write!(f, "cancelled"),
            Error::TimedOut { seconds } => write!(f, "time limit of {seconds} s reached"),
        }
    }
}

impl std::error::Error for Error {}
