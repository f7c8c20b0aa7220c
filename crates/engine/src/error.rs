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
        }
    }
}

impl std::error::Error for Error {}
