//! Thin PyO3 binding: numpy in, numpy out, the GIL released while the engine runs.
//! All checking of shapes and dtypes happens in `tin_refine/api.py` before the call;
//! here arrays arrive C-contiguous float64 (N, 2) and int64 (M, 2).

use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use tin_engine::{Conformed, Method, Options};

struct EngineError(tin_engine::Error);

impl From<EngineError> for PyErr {
    fn from(err: EngineError) -> PyErr {
        PyValueError::new_err(err.0.to_string())
    }
}

/// The C-contiguous (n, K) array as a slice of rows, without copying.
fn borrow_rows<'a, const K: usize, T: numpy::Element>(
    array: &'a PyReadonlyArray2<'_, T>,
) -> PyResult<&'a [[T; K]]> {
    let columns = array.as_array().ncols();
    if columns != K {
        return Err(PyValueError::new_err(format!(
            "expected {K} columns, got {columns}"
        )));
    }
    let flat = array
        .as_slice()
        .map_err(|_| PyValueError::new_err("array must be C-contiguous"))?;
    let (rows, rest) = flat.as_chunks::<K>();
    debug_assert!(rest.is_empty());
    Ok(rows)
}

fn parse_method(name: &str) -> PyResult<Method> {
    match name {
        "etcm" => Ok(Method::Etcm),
        "sapidis" => Ok(Method::Sapidis),
        "bisect" => Ok(Method::Bisect),
        other => Err(PyValueError::new_err(format!(
            "method must be 'etcm', 'sapidis' or 'bisect', got {other:?}"
        ))),
    }
}

fn to_array2<const K: usize, T: Copy, U: numpy::Element + From<T>>(data: &[[T; K]]) -> Array2<U> {
    // Sized up front: collecting a flat_map cannot know its length, and growing a 56 MB
    // triangle array by doubling copied it several times (~50 ms at 1e6 points).
    let mut flat: Vec<U> = Vec::with_capacity(data.len() * K);
    for row in data {
        flat.extend(row.iter().map(|&x| U::from(x)));
    }
    Array2::from_shape_vec((data.len(), K), flat).expect("shape matches")
}

fn to_i64<T: Copy + Into<i64>>(data: &[T]) -> Vec<i64> {
    data.iter().map(|&x| x.into()).collect()
}

/// The mesh and its statistics as a dict of numpy arrays and numbers.
fn conformed_to_dict<'py>(py: Python<'py>, mut out: Conformed) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let n_vertices = out.vertices.len();
    let flat_vertices = std::mem::take(&mut out.vertices).into_flattened();
    let vertices = Array2::from_shape_vec((n_vertices, 2), flat_vertices).expect("shape matches");
    d.set_item("vertices", vertices.into_pyarray(py))?;
    d.set_item(
        "triangles",
        to_array2::<3, u32, i64>(&out.triangles).into_pyarray(py),
    )?;
    d.set_item(
        "constraint_edges",
        to_array2::<2, u32, i64>(&out.constraint_edges).into_pyarray(py),
    )?;
    d.set_item(
        "constraint_edge_segment",
        to_i64(&out.constraint_edge_segment).into_pyarray(py),
    )?;
    d.set_item(
        "added_vertex_segment",
        to_i64(&out.added_vertex_segment).into_pyarray(py),
    )?;
    d.set_item("duplicate_of", to_i64(&out.duplicate_of).into_pyarray(py))?;
    d.set_item("n_input", out.n_input)?;
    d.set_item("n_crossing_vertices", out.n_crossing_vertices)?;
    d.set_item("stats", stats_to_dict(py, &out)?)?;
    if let Some(b) = &out.budget_exceeded {
        d.set_item(
            "budget_exceeded",
            (
                b.max_steiner,
                b.piece.segment,
                b.piece.a,
                b.piece.b,
                b.pieces_left,
            ),
        )?;
    }
    Ok(d)
}

fn stats_to_dict<'py>(py: Python<'py>, out: &Conformed) -> PyResult<Bound<'py, PyDict>> {
    let s = &out.stats;
    let r = &s.refine;
    let d = PyDict::new(py);
    d.set_item("duplicates_merged", s.duplicates_merged)?;
    d.set_item("crossings_noded", s.crossings_noded)?;
    d.set_item("noding_unresolved", s.noding_unresolved)?;
    d.set_item("zero_length_dropped", s.zero_length_dropped)?;
    d.set_item("duplicate_segments_dropped", s.duplicate_segments_dropped)?;
    d.set_item("flips", s.flips)?;
    d.set_item("steiner_points", r.steiner_points)?;
    d.set_item("pieces_processed", r.pieces_processed)?;
    d.set_item("segments_requeued", r.segments_requeued)?;
    d.set_item("split_at_vertices", r.split_at_vertices)?;
    d.set_item("overlap_cuts", r.overlap_cuts)?;
    d.set_item("guarantee_misses", r.guarantee_misses)?;
    d.set_item("fallback_midpoints", r.fallback_midpoints)?;
    d.set_item("unsplittable_pieces", r.unsplittable_pieces)?;
    let t = &s.timings;
    let timings = PyDict::new(py);
    timings.set_item("check_and_merge", t.check_and_merge)?;
    timings.set_item("noding", t.noding)?;
    timings.set_item("delaunay", t.delaunay)?;
    timings.set_item("refine", t.refine)?;
    timings.set_item("output", t.output)?;
    d.set_item("timings", timings)?;
    Ok(d)
}

/// conforming_delaunay(points, segments, method, max_steiner) -> dict
#[pyfunction]
#[pyo3(signature = (points, segments, method="etcm", max_steiner=None))]
fn conforming_delaunay<'py>(
    py: Python<'py>,
    points: PyReadonlyArray2<'py, f64>,
    segments: PyReadonlyArray2<'py, i64>,
    method: &str,
    max_steiner: Option<usize>,
) -> PyResult<Bound<'py, PyDict>> {
    // Borrow the numpy buffers as rows: a million points would otherwise be copied once
    // more just to cross the boundary.
    let pts = borrow_rows::<2, f64>(&points)?;
    let segs = borrow_rows::<2, i64>(&segments)?;
    let options = Options {
        method: parse_method(method)?,
        max_steiner,
    };
    let out = py
        .detach(|| tin_engine::conforming_delaunay(pts, segs, &options))
        .map_err(EngineError)?;
    conformed_to_dict(py, out)
}

fn to_u32_rows<const K: usize>(
    array: &PyReadonlyArray2<'_, i64>,
    name: &str,
) -> PyResult<Vec<[u32; K]>> {
    borrow_rows::<K, i64>(array)?
        .iter()
        .map(|r| {
            let mut o = [0u32; K];
            for (slot, &x) in o.iter_mut().zip(r) {
                *slot = u32::try_from(x).map_err(|_| {
                    PyValueError::new_err(format!("{name} holds {x}, not a vertex index"))
                })?;
            }
            Ok(o)
        })
        .collect()
}

/// validate(vertices, triangles, constraint_edges, n_input, segments, duplicate_of) -> dict
#[pyfunction]
fn validate<'py>(
    py: Python<'py>,
    vertices: PyReadonlyArray2<'py, f64>,
    triangles: PyReadonlyArray2<'py, i64>,
    constraint_edges: PyReadonlyArray2<'py, i64>,
    n_input: usize,
    segments: PyReadonlyArray2<'py, i64>,
    duplicate_of: PyReadonlyArray1<'py, i64>,
) -> PyResult<Bound<'py, PyDict>> {
    let verts = borrow_rows::<2, f64>(&vertices)?;
    let tris = to_u32_rows::<3>(&triangles, "triangles")?;
    let edges = to_u32_rows::<2>(&constraint_edges, "constraint_edges")?;
    let segs = to_u32_rows::<2>(&segments, "segments")?;
    let dup: Vec<u32> = duplicate_of
        .as_array()
        .iter()
        .map(|&x| u32::try_from(x).map_err(|_| PyValueError::new_err("bad duplicate_of")))
        .collect::<PyResult<_>>()?;
    if dup.len() != n_input || verts.len() < n_input {
        return Err(PyRuntimeError::new_err(
            "duplicate_of / vertices do not match n_input",
        ));
    }
    let r =
        py.detach(|| tin_engine::validate::validate(verts, &tris, &edges, n_input, &segs, &dup));
    let d = PyDict::new(py);
    d.set_item("is_valid", r.is_valid())?;
    d.set_item("n_vertices", r.n_vertices)?;
    d.set_item("n_triangles", r.n_triangles)?;
    d.set_item("n_edges", r.n_edges)?;
    d.set_item("not_ccw", r.not_ccw)?;
    d.set_item("topology_errors", r.topology_errors)?;
    d.set_item("not_delaunay", r.not_delaunay)?;
    d.set_item("missing_points", r.missing_points)?;
    d.set_item("uncovered_segments", r.uncovered_segments)?;
    d.set_item(
        "constraint_edges_not_in_mesh",
        r.constraint_edges_not_in_mesh,
    )?;
    d.set_item("hull_errors", r.hull_errors)?;
    d.set_item("euler_ok", r.euler_ok)?;
    d.set_item("problems", r.problems)?;
    Ok(d)
}

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(conforming_delaunay, m)?)?;
    m.add_function(wrap_pyfunction!(validate, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
