//! tin-refine engine: conforming Delaunay triangulation by ETCM with exact predicates.
//!
//! Pure Rust, no Python, no GDAL: every function here is a function of plain arrays.
//! See `ARCHITECTURE.md` at the repository root for how the modules depend on each other.
#![forbid(unsafe_code)]
pub mod buckets;
pub mod budget;
pub mod cluster;
pub mod conform;
pub mod contour;
pub mod control;
pub mod error;
pub mod etcm;
pub mod finished;
pub mod grid;
pub mod hash;
pub mod input;
pub mod insert;
pub mod interp;
pub mod mesh;
pub mod noding;
pub mod order;
pub mod precision;
pub mod predicates;
pub mod quality;
pub mod regions;
#[cfg(test)]
mod test_meshes;
pub mod triangulate;
pub mod validate;
mod vector;

pub use conform::{
    conforming_delaunay, conforming_delaunay_with, delaunay, Conformed, Options, Stats, Timings,
};
pub use control::{Control, Stop};
pub use error::Error;
pub use etcm::Method;
