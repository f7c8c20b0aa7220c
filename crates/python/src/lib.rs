//! Thin PyO3 binding: numpy in, numpy out, the GIL released while the engine runs.
//! All checking of shapes and dtypes happens in `tin_refine/api.py` before the call;
//! here arrays arrive C-contiguous float64 (N, 2) and int64 (M, 2).

mod large_blocks;

#[global_allocator]
static ALLOCATOR: large_blocks::LargeBlockAlloc = large_blocks::LargeBlockAlloc;

use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::exceptions::{PyKeyboardInterrupt, PyRuntimeError, PyTimeoutError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::sync::Mutex;
use std::time::Duration;
use tin_engine::grid::GridSpec;
use tin_engine::interp::Outside;
use tin_engine::{Conformed, Control, Error, Method, Options};

struct EngineError(Error);

/// Bad input is a `ValueError`; an input the engine could not embed a `RuntimeError`
/// whose text starts with "not conforming: " (`tin_refine.ConformityError` on the Python
/// side); a time limit a `TimeoutError`.
impl From<EngineError> for PyErr {
    fn from(err: EngineError) -> PyErr {
        let text = err.0.to_string();
        match err.0 {
            Error::NotConforming { .. } | Error::NodingUnresolved { .. } => {
                PyRuntimeError::new_err(format!("not conforming: {text}"))
            }
            Error::TimedOut { .. } => PyTimeoutError::new_err(text),
            Error::Cancelled => PyKeyboardInterrupt::new_err(text),
            _ => PyValueError::new_err(text),
        }
    }
}

/// Runs `job` with the GIL released, handing it a `Control` that stops it within a few
/// milliseconds of work when the interpreter has a signal to handle (Ctrl-C, or a
/// handler the caller installed) or `timeout` seconds have passed. The exception the
/// signal handler raised (KeyboardInterrupt, SystemExit, ...) is the call's error.
///
/// Signals are only handled on the main thread; elsewhere (a QGIS worker) the check
/// costs nothing and never stops the call. `cancel`, when given, is called at the same
/// points on any thread; the exception it raises stops the call and is its error.
fn interruptible<T: Send>(
    py: Python<'_>,
    timeout: Option<f64>,
    cancel: Option<Py<PyAny>>,
    job: impl FnOnce(&Control) -> Result<T, Error> + Send,
) -> PyResult<T> {
    let limit = match timeout {
        None => None,
        Some(t) if t.is_finite() && t >= 0.0 => Some(Duration::from_secs_f64(t)),
        Some(t) => {
            return Err(PyValueError::new_err(format!(
                "timeout must be finite and >= 0, got {t}"
            )))
        }
    };
    let raised: Mutex<Option<PyErr>> = Mutex::new(None);
    let result = py.detach(|| {
        let cancel = || {
            Python::attach(|py| {
                let polled = py.check_signals().and_then(|()| match &cancel {
                    Some(callback) => callback.bind(py).call0().map(drop),
                    None => Ok(()),
                });
                match polled {
                    Ok(()) => false,
                    Err(err) => {
                        *raised.lock().unwrap_or_else(|e| e.into_inner()) = Some(err);
                        true
                    }
                }
            })
        };
        let control = Control::none().with_timeout(limit).with_cancel(&cancel);
        job(&control)
    });
    match result {
        Ok(value) => Ok(value),
        Err(Error::Cancelled) => {
            let raised = raised.into_inner().unwrap_or_else(|e| e.into_inner());
            Err(raised.unwrap_or_else(|| EngineError(Error::Cancelled).into()))
        }
        Err(err) => Err(EngineError(err).into()),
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
    d.set_item(
        "vertices",
        rows_array(std::mem::take(&mut out.vertices)).into_pyarray(py),
    )?;
    d.set_item(
        "triangles",
        rows_array(std::mem::take(&mut out.triangles)).into_pyarray(py),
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
                b.work,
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
    d.set_item("zero_length_dropped", s.zero_length_dropped)?;
    d.set_item("duplicate_segments_dropped", s.duplicate_segments_dropped)?;
    d.set_item("flips", s.flips)?;
    d.set_item("steiner_budget", s.steiner_budget)?;
    d.set_item("steiner_points", r.steiner_points)?;
    d.set_item("pieces_processed", r.pieces_processed)?;
    d.set_item("segments_requeued", r.segments_requeued)?;
    d.set_item("split_at_vertices", r.split_at_vertices)?;
    d.set_item("overlap_cuts", r.overlap_cuts)?;
    d.set_item("guarantee_misses", r.guarantee_misses)?;
    d.set_item("fallback_midpoints", r.fallback_midpoints)?;
    d.set_item("embedded_by_path", r.embedded_by_path)?;
    d.set_item("unembedded_pieces", r.unembedded_pieces)?;
    let t = &s.timings;
    let timings = PyDict::new(py);
    timings.set_item("check_and_merge", t.check_and_merge)?;
    timings.set_item("noding", t.noding)?;
    timings.set_item("delaunay", t.delaunay)?;
    timings.set_item("refine", t.refine)?;
    timings.set_item("check", t.check)?;
    timings.set_item("output", t.output)?;
    d.set_item("timings", timings)?;
    Ok(d)
}

/// conforming_delaunay(points, segments, method, max_steiner, timeout, cancel) -> dict
///
/// Interrupted within a few milliseconds by a signal (see `interruptible`); `timeout` in
/// seconds raises TimeoutError.
#[pyfunction]
#[pyo3(signature = (points, segments, method="etcm", max_steiner=None, timeout=None, cancel=None))]
fn conforming_delaunay<'py>(
    py: Python<'py>,
    points: PyReadonlyArray2<'py, f64>,
    segments: PyReadonlyArray2<'py, i64>,
    method: &str,
    max_steiner: Option<usize>,
    timeout: Option<f64>,
    cancel: Option<Py<PyAny>>,
) -> PyResult<Bound<'py, PyDict>> {
    // Borrow the numpy buffers as rows: a million points would otherwise be copied once
    // more just to cross the boundary.
    let pts = borrow_rows::<2, f64>(&points)?;
    let segs = borrow_rows::<2, i64>(&segments)?;
    let options = Options {
        method: parse_method(method)?,
        max_steiner,
    };
    let out = interruptible(py, timeout, cancel, |control| {
        tin_engine::conforming_delaunay_with(pts, segs, &options, control)
    })?;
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

/// release_memory() -> int
///
/// Hands the freed large blocks that the module keeps for reuse back to the system;
/// returns their bytes.
#[pyfunction]
fn release_memory() -> usize {
    large_blocks::release()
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

fn check_tolerance(tol: f64) -> PyResult<()> {
    if tol.is_finite() && tol >= 0.0 {
        Ok(())
    } else {
        Err(PyValueError::new_err(format!(
            "tol must be finite and >= 0, got {tol}"
        )))
    }
}

/// The engine numbers points with u32 and keeps u32::MAX as "none".
fn check_count(n: usize, name: &str) -> PyResult<()> {
    if n < u32::MAX as usize {
        Ok(())
    } else {
        Err(PyValueError::new_err(format!(
            "{name} has too many rows ({n})"
        )))
    }
}

fn optional_index(found: &[Option<u32>]) -> Vec<i64> {
    found.iter().map(|f| f.map_or(-1, i64::from)).collect()
}

/// crowded(xy, tol) -> (N,) bool: points with another point within tol
#[pyfunction]
fn crowded<'py>(
    py: Python<'py>,
    xy: PyReadonlyArray2<'py, f64>,
    tol: f64,
) -> PyResult<Bound<'py, PyArray1<bool>>> {
    let pts = borrow_rows::<2, f64>(&xy)?;
    check_tolerance(tol)?;
    check_count(pts.len(), "xy")?;
    let mask = py.detach(|| tin_engine::cluster::crowded(pts, tol));
    Ok(mask.into_pyarray(py))
}

/// merge_close(xy, tol) -> (N,) int64 leader of each point
#[pyfunction]
fn merge_close<'py>(
    py: Python<'py>,
    xy: PyReadonlyArray2<'py, f64>,
    tol: f64,
) -> PyResult<Bound<'py, PyArray1<i64>>> {
    let pts = borrow_rows::<2, f64>(&xy)?;
    check_tolerance(tol)?;
    check_count(pts.len(), "xy")?;
    let leader = py.detach(|| to_i64(&tin_engine::cluster::merge_close(pts, tol)));
    Ok(leader.into_pyarray(py))
}

/// nearest_within(ref_xy, query_xy, tol) -> (Q,) int64, -1 where none is within tol
#[pyfunction]
fn nearest_within<'py>(
    py: Python<'py>,
    ref_xy: PyReadonlyArray2<'py, f64>,
    query_xy: PyReadonlyArray2<'py, f64>,
    tol: f64,
) -> PyResult<Bound<'py, PyArray1<i64>>> {
    let reference = borrow_rows::<2, f64>(&ref_xy)?;
    let queries = borrow_rows::<2, f64>(&query_xy)?;
    check_tolerance(tol)?;
    check_count(reference.len(), "ref_xy")?;
    let found = py.detach(|| {
        optional_index(&tin_engine::cluster::nearest_within(
            reference, queries, tol,
        ))
    });
    Ok(found.into_pyarray(py))
}

/// triangle_regions(triangles, barrier_edges) -> (T,) int64 region label
#[pyfunction]
fn triangle_regions<'py>(
    py: Python<'py>,
    triangles: PyReadonlyArray2<'py, i64>,
    barrier_edges: PyReadonlyArray2<'py, i64>,
) -> PyResult<Bound<'py, PyArray1<i64>>> {
    let tris = to_u32_rows::<3>(&triangles, "triangles")?;
    let barriers = to_u32_rows::<2>(&barrier_edges, "barrier_edges")?;
    check_count(3 * tris.len(), "triangles")?;
    let labels = py.detach(|| to_i64(&tin_engine::regions::triangle_regions(&tris, &barriers)));
    Ok(labels.into_pyarray(py))
}

/// interpolate(vertices, triangles, z, queries, outside) -> (values, triangle)
#[pyfunction]
#[pyo3(signature = (vertices, triangles, z, queries, outside="nan"))]
#[allow(clippy::type_complexity)]
fn interpolate<'py>(
    py: Python<'py>,
    vertices: PyReadonlyArray2<'py, f64>,
    triangles: PyReadonlyArray2<'py, i64>,
    z: PyReadonlyArray1<'py, f64>,
    queries: PyReadonlyArray2<'py, f64>,
    outside: &str,
) -> PyResult<(Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<i64>>)> {
    let outside = match outside {
        "nan" => Outside::Nan,
        "nearest" => Outside::Nearest,
        other => {
            return Err(PyValueError::new_err(format!(
                "outside must be 'nan' or 'nearest', got {other:?}"
            )))
        }
    };
    let verts = borrow_rows::<2, f64>(&vertices)?;
    let tris = to_u32_rows::<3>(&triangles, "triangles")?;
    let zs = z
        .as_slice()
        .map_err(|_| PyValueError::new_err("z must be C-contiguous"))?;
    let qs = borrow_rows::<2, f64>(&queries)?;
    check_count(tris.len(), "triangles")?;
    if zs.len() != verts.len() {
        return Err(PyValueError::new_err(format!(
            "z has {} values for {} vertices",
            zs.len(),
            verts.len()
        )));
    }
    // The engine indexes vertices directly: refuse, rather than panic on, a bad triangle.
    if let Some((t, &v)) = tris.iter().enumerate().find_map(|(t, tri)| {
        tri.iter()
            .find(|&&v| v as usize >= verts.len())
            .map(|v| (t, v))
    }) {
        return Err(PyValueError::new_err(format!(
            "triangles[{t}] refers to vertex {v}, out of range"
        )));
    }
    let (values, found) = py.detach(|| {
        let (values, found) = tin_engine::interp::interpolate(verts, &tris, zs, qs, outside);
        (values, optional_index(&found))
    });
    Ok((values.into_pyarray(py), found.into_pyarray(py)))
}

fn check_vertex_refs(tris: &[[u32; 3]], n_vertices: usize) -> PyResult<()> {
    match tris.iter().enumerate().find_map(|(t, tri)| {
        tri.iter()
            .find(|&&v| v as usize >= n_vertices)
            .map(|&v| (t, v))
    }) {
        Some((t, v)) => Err(PyValueError::new_err(format!(
            "triangles[{t}] refers to vertex {v}, out of range"
        ))),
        None => Ok(()),
    }
}

/// delaunay_values(points, z, queries) -> values: linear interpolation of z on the
/// Delaunay TIN of points, nearest hull value outside (tin_engine::conform::delaunay_values).
#[pyfunction]
fn delaunay_values<'py>(
    py: Python<'py>,
    points: PyReadonlyArray2<'py, f64>,
    z: PyReadonlyArray1<'py, f64>,
    queries: PyReadonlyArray2<'py, f64>,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let pts = borrow_rows::<2, f64>(&points)?;
    let zs = z
        .as_slice()
        .map_err(|_| PyValueError::new_err("z must be C-contiguous"))?;
    let qs = borrow_rows::<2, f64>(&queries)?;
    if zs.len() != pts.len() {
        return Err(PyValueError::new_err(format!(
            "z has {} values for {} points",
            zs.len(),
            pts.len()
        )));
    }
    let values = py
        .detach(|| tin_engine::conform::delaunay_values(pts, zs, qs))
        .map_err(EngineError)?;
    Ok(values.into_pyarray(py))
}

/// quality_summary(vertices, triangles) -> (n, aar_mean, aar_min, min_angle, mean_min_angle)
/// or None for no triangles.
#[pyfunction]
#[allow(clippy::type_complexity)]
fn quality_summary<'py>(
    py: Python<'py>,
    vertices: PyReadonlyArray2<'py, f64>,
    triangles: PyReadonlyArray2<'py, i64>,
) -> PyResult<Option<(usize, f64, f64, f64, f64)>> {
    let verts = borrow_rows::<2, f64>(&vertices)?;
    let tris = to_u32_rows::<3>(&triangles, "triangles")?;
    check_vertex_refs(&tris, verts.len())?;
    let summary = py.detach(|| tin_engine::quality::summarise(verts, &tris));
    Ok(summary.map(|q| {
        (
            q.n_triangles,
            q.aar_mean,
            q.aar_min,
            q.min_angle_deg,
            q.mean_min_angle_deg,
        )
    }))
}

/// The bands `grid_tin` may return, besides `values`.
const GRID_BANDS: [&str; 5] = [
    "triangle",
    "measured_distance",
    "uncertainty",
    "interpolation_uncertainty",
    "flag",
];

/// The uncertainty model `(nugget, scale, exponent, coverage, max_distance)` of
/// `tin_engine::grid` (see its module notes).
type GridModel = (f64, f64, f64, f64, f64);

/// `Outputs` from band names, the optional model and per-vertex uncertainties.
fn grid_outputs<'a>(
    bands: &[String],
    model: Option<GridModel>,
    vertex: Option<&'a [f64]>,
    max_distance: Option<f64>,
) -> PyResult<tin_engine::grid::Outputs<'a>> {
    let mut outputs = tin_engine::grid::Outputs {
        max_distance,
        ..Default::default()
    };
    if let Some(d) = max_distance {
        if d < 0.0 || d.is_nan() {
            return Err(PyValueError::new_err(format!(
                "max_distance must be >= 0, got {d}"
            )));
        }
    }
    for band in bands {
        match band.as_str() {
            "values" => {}
            "triangle" => outputs.triangle = true,
            "measured_distance" => outputs.measured_distance = true,
            "flag" => outputs.flag = true,
            "uncertainty" | "interpolation_uncertainty" => {
                let (Some((nugget, scale, exponent, coverage, reach)), Some(vertex)) =
                    (model, vertex)
                else {
                    return Err(PyValueError::new_err(
                        "the uncertainty bands need a model (nugget, scale, exponent, coverage, \
                         max_distance) and vertex_uncertainty",
                    ));
                };
                let structure = tin_engine::grid::Structure {
                    nugget,
                    scale,
                    exponent,
                };
                if !structure.is_valid()
                    || !coverage.is_finite()
                    || coverage < 0.0
                    || reach < 0.0
                    || reach.is_nan()
                {
                    return Err(PyValueError::new_err(format!(
                        "the uncertainty model needs finite nugget, scale, coverage >= 0, an \
                         exponent in (0, 2) or (2, 4) and max_distance >= 0, got {:?}",
                        (nugget, scale, exponent, coverage, reach)
                    )));
                }
                if let Some(bad) = vertex.iter().position(|u| !(u.is_finite() && *u >= 0.0)) {
                    return Err(PyValueError::new_err(format!(
                        "vertex_uncertainty[{bad}] = {} is not a finite value >= 0",
                        vertex[bad]
                    )));
                }
                outputs.uncertainty = Some(tin_engine::grid::Uncertainty {
                    structure,
                    coverage,
                    max_distance: reach,
                    vertex,
                });
            }
            other => {
                return Err(PyValueError::new_err(format!(
                    "unknown band {other:?}; expected values or one of {GRID_BANDS:?}"
                )))
            }
        }
    }
    Ok(outputs)
}

/// grid_tin(vertices, triangles, z, measured, x0, y_top, cell, nx, ny, threads, bands,
/// model, vertex_uncertainty, max_distance) -> dict of (ny, nx) arrays: values float32
/// and the bands asked for (default triangle int32 (-1 outside), measured_distance
/// float32; also uncertainty and interpolation_uncertainty float32 with model = (nugget,
/// scale, exponent, coverage, max_distance) and vertex_uncertainty, flag uint8), all from
/// one pass.
#[pyfunction]
#[pyo3(signature = (
    vertices, triangles, z, measured, x0, y_top, cell, nx, ny, threads=0,
    bands=vec!["triangle".to_owned(), "measured_distance".to_owned()], model=None,
    vertex_uncertainty=None, max_distance=None,
))]
#[allow(clippy::too_many_arguments)]
fn grid_tin<'py>(
    py: Python<'py>,
    vertices: PyReadonlyArray2<'py, f64>,
    triangles: PyReadonlyArray2<'py, i64>,
    z: PyReadonlyArray1<'py, f64>,
    measured: PyReadonlyArray1<'py, bool>,
    x0: f64,
    y_top: f64,
    cell: f64,
    nx: usize,
    ny: usize,
    threads: usize,
    bands: Vec<String>,
    model: Option<GridModel>,
    vertex_uncertainty: Option<PyReadonlyArray1<'py, f64>>,
    max_distance: Option<f64>,
) -> PyResult<Bound<'py, PyDict>> {
    let own = match &vertex_uncertainty {
        Some(u) => Some(
            u.as_slice()
                .map_err(|_| PyValueError::new_err("vertex_uncertainty must be C-contiguous"))?,
        ),
        None => None,
    };
    let outputs = grid_outputs(&bands, model, own, max_distance)?;
    let verts = borrow_rows::<2, f64>(&vertices)?;
    let tris = to_u32_rows::<3>(&triangles, "triangles")?;
    let zs = z
        .as_slice()
        .map_err(|_| PyValueError::new_err("z must be C-contiguous"))?;
    let flags = measured
        .as_slice()
        .map_err(|_| PyValueError::new_err("measured must be C-contiguous"))?;
    let own_len = own.map_or(verts.len(), <[f64]>::len);
    if zs.len() != verts.len() || flags.len() != verts.len() || own_len != verts.len() {
        return Err(PyValueError::new_err(format!(
            "z, measured and vertex_uncertainty need {} values, one per vertex, got {}, {} \
             and {own_len}",
            verts.len(),
            zs.len(),
            flags.len()
        )));
    }
    if tris.len() >= i32::MAX as usize {
        return Err(PyValueError::new_err(
            "too many triangles for an int32 index",
        ));
    }
    check_vertex_refs(&tris, verts.len())?;
    if !(cell.is_finite() && cell > 0.0 && x0.is_finite() && y_top.is_finite()) {
        return Err(PyValueError::new_err(format!(
            "the grid needs a finite origin and a cell size > 0, got x0={x0}, y_top={y_top}, cell={cell}"
        )));
    }
    let cells = nx
        .checked_mul(ny)
        .filter(|&n| n < isize::MAX as usize / 4)
        .ok_or_else(|| PyValueError::new_err(format!("a {nx} x {ny} grid is too large")))?;
    let spec = GridSpec {
        x0,
        y_top,
        cell,
        nx,
        ny,
    };
    let raster = py.detach(|| {
        tin_engine::grid::grid_tin_with::<f32>(verts, &tris, zs, flags, spec, outputs, threads)
    });
    debug_assert_eq!(raster.values.len(), cells);
    let d = PyDict::new(py);
    // Moved into numpy without a copy.
    fn band<'py, T: numpy::Element>(
        d: &Bound<'py, PyDict>,
        name: &str,
        shape: (usize, usize),
        data: Vec<T>,
    ) -> PyResult<()> {
        let array = Array2::from_shape_vec(shape, data).expect("shape matches");
        d.set_item(name, array.into_pyarray(d.py()))
    }
    let shape = (ny, nx);
    band(&d, "values", shape, raster.values)?;
    if outputs.triangle {
        band(&d, "triangle", shape, raster.triangle)?;
    }
    if outputs.measured_distance {
        band(&d, "measured_distance", shape, raster.measured_distance)?;
    }
    if outputs.uncertainty.is_some() {
        band(&d, "uncertainty", shape, raster.uncertainty)?;
        band(
            &d,
            "interpolation_uncertainty",
            shape,
            raster.interpolation_uncertainty,
        )?;
    }
    if outputs.flag {
        band(&d, "flag", shape, raster.flag)?;
    }
    Ok(d)
}

/// Owned pieces of one `gpkg_fill` layer, borrowed by `tin_gpkg::Layer` while it runs.
enum GpkgRows {
    Points,
    Triangles(Vec<[u32; 3]>),
    Segments(Vec<[u32; 2]>),
}

type GpkgColumnArg<'py> = (String, Bound<'py, PyAny>, Option<Vec<String>>);
type GpkgLayerArg<'py> = (
    String,
    String,
    Option<PyReadonlyArray2<'py, i64>>,
    Vec<GpkgColumnArg<'py>>,
);

/// gpkg_fill(path, vertices, z, layers) -> [(rows, seconds for the rows, seconds for the
/// R-tree)] per layer.
/// Each layer is (table, "points" | "triangles" | "segments", (n, 3|2) int64 vertex
/// indices or None for points, [(field, float64 values, None) | (field, uint8 codes,
/// names) | (figure, None, None)]), a figure being a triangle field computed per row
/// (`tin_gpkg::Figure`: depth_min, ..., area); the tables must exist, empty, as GDAL made
/// them (see crates/gpkg).
#[pyfunction]
fn gpkg_fill<'py>(
    py: Python<'py>,
    path: std::path::PathBuf,
    vertices: PyReadonlyArray2<'py, f64>,
    z: PyReadonlyArray1<'py, f64>,
    layers: Vec<GpkgLayerArg<'py>>,
) -> PyResult<Vec<(usize, f64, f64)>> {
    let xy = borrow_rows::<2, f64>(&vertices)?;
    let z = z.as_slice()?;
    let mut rows = Vec::with_capacity(layers.len());
    let mut reals = Vec::new();
    let mut codes = Vec::new();
    for (table, kind, index, columns) in &layers {
        rows.push(match (kind.as_str(), index) {
            ("points", None) => GpkgRows::Points,
            ("triangles", Some(t)) => GpkgRows::Triangles(to_u32_rows::<3>(t, table)?),
            ("segments", Some(s)) => GpkgRows::Segments(to_u32_rows::<2>(s, table)?),
            _ => {
                return Err(PyValueError::new_err(format!(
                    "{table}: geometry {kind:?} with{} vertex indices",
                    if index.is_some() { "" } else { "out" }
                )))
            }
        });
        for (name, values, names) in columns {
            match names {
                _ if values.is_none() => {
                    if tin_gpkg::Figure::from_name(name).is_none() {
                        return Err(PyValueError::new_err(format!(
                            "{table}: no triangle figure {name:?} to compute"
                        )));
                    }
                }
                None => reals.push(values.extract::<PyReadonlyArray1<'py, f64>>()?),
                Some(_) => codes.push(values.extract::<PyReadonlyArray1<'py, u8>>()?),
            }
        }
    }
    let mut reals = reals
        .iter()
        .map(|a| a.as_slice())
        .collect::<Result<Vec<_>, _>>()?
        .into_iter();
    let mut codes = codes
        .iter()
        .map(|a| a.as_slice())
        .collect::<Result<Vec<_>, _>>()?
        .into_iter();
    let mut spec = Vec::with_capacity(layers.len());
    for ((table, _, _, columns), rows) in layers.iter().zip(&rows) {
        let geometry = match rows {
            GpkgRows::Points => tin_gpkg::Geometry::Points,
            GpkgRows::Triangles(t) => tin_gpkg::Geometry::Triangles(t),
            GpkgRows::Segments(s) => tin_gpkg::Geometry::Segments(s),
        };
        let columns = columns
            .iter()
            .map(|(name, values, names)| {
                let column = match names {
                    _ if values.is_none() => tin_gpkg::Column::Figure(
                        tin_gpkg::Figure::from_name(name).expect("checked above"),
                    ),
                    None => tin_gpkg::Column::Real(reals.next().expect("one per column")),
                    Some(names) => tin_gpkg::Column::Text {
                        codes: codes.next().expect("one per column"),
                        names,
                    },
                };
                (name.as_str(), column)
            })
            .collect();
        spec.push(tin_gpkg::Layer {
            table,
            geometry,
            columns,
        });
    }
    let vertices = tin_gpkg::Vertices { xy, z };
    let filled = py
        .detach(|| tin_gpkg::fill(&path, vertices, &spec))
        .map_err(|e| PyRuntimeError::new_err(format!("{}: {e}", path.display())))?;
    Ok(filled
        .iter()
        .map(|f| (f.rows, f.rows_seconds, f.index_seconds))
        .collect())
}

/// Vertices, triangles, values and levels as the engine takes them.
type ContourInputs<'a> = (&'a [[f64; 2]], Vec<[u32; 3]>, &'a [f64], &'a [f64]);

fn contour_inputs<'a>(
    vertices: &'a PyReadonlyArray2<'_, f64>,
    triangles: &PyReadonlyArray2<'_, i64>,
    values: &'a PyReadonlyArray1<'_, f64>,
    levels: &'a PyReadonlyArray1<'_, f64>,
) -> PyResult<ContourInputs<'a>> {
    let verts = borrow_rows::<2, f64>(vertices)?;
    let tris = to_u32_rows::<3>(triangles, "triangles")?;
    let contiguous = |a: &'a PyReadonlyArray1<'_, f64>, name: &str| {
        a.as_slice()
            .map_err(|_| PyValueError::new_err(format!("{name} must be C-contiguous")))
    };
    Ok((
        verts,
        tris,
        contiguous(values, "values")?,
        contiguous(levels, "levels")?,
    ))
}

/// Rows as an (n, K) array, without copying them.
fn rows_array<const K: usize, T>(rows: Vec<[T; K]>) -> Array2<T> {
    let n = rows.len();
    Array2::from_shape_vec((n, K), rows.into_flattened()).expect("shape matches")
}

fn offsets(o: &[usize]) -> Vec<i64> {
    o.iter().map(|&x| x as i64).collect()
}

/// contour_lines(vertices, triangles, values, levels) -> dict
#[pyfunction]
fn contour_lines<'py>(
    py: Python<'py>,
    vertices: PyReadonlyArray2<'py, f64>,
    triangles: PyReadonlyArray2<'py, i64>,
    values: PyReadonlyArray1<'py, f64>,
    levels: PyReadonlyArray1<'py, f64>,
) -> PyResult<Bound<'py, PyDict>> {
    let (verts, tris, vals, levs) = contour_inputs(&vertices, &triangles, &values, &levels)?;
    let out = py
        .detach(|| tin_engine::contour::contour_lines(verts, &tris, vals, levs))
        .map_err(|e| PyValueError::new_err(e.to_string()))?;
    let d = PyDict::new(py);
    d.set_item("part_offsets", offsets(&out.part_offsets).into_pyarray(py))?;
    d.set_item("part_level", to_i64(&out.part_level).into_pyarray(py))?;
    d.set_item("part_closed", out.part_closed.into_pyarray(py))?;
    d.set_item("degenerate_dropped", out.degenerate_dropped)?;
    d.set_item("xy", rows_array(out.xy).into_pyarray(py))?;
    Ok(d)
}

/// depth_areas(vertices, triangles, values, levels) -> dict
#[pyfunction]
fn depth_areas<'py>(
    py: Python<'py>,
    vertices: PyReadonlyArray2<'py, f64>,
    triangles: PyReadonlyArray2<'py, i64>,
    values: PyReadonlyArray1<'py, f64>,
    levels: PyReadonlyArray1<'py, f64>,
) -> PyResult<Bound<'py, PyDict>> {
    let (verts, tris, vals, levs) = contour_inputs(&vertices, &triangles, &values, &levels)?;
    let out = py
        .detach(|| tin_engine::contour::depth_areas(verts, &tris, vals, levs))
        .map_err(|e| PyValueError::new_err(e.to_string()))?;
    let d = PyDict::new(py);
    d.set_item("ring_offsets", offsets(&out.ring_offsets).into_pyarray(py))?;
    d.set_item(
        "polygon_offsets",
        offsets(&out.polygon_offsets).into_pyarray(py),
    )?;
    d.set_item("polygon_band", to_i64(&out.polygon_band).into_pyarray(py))?;
    d.set_item("band_area", out.band_area.into_pyarray(py))?;
    d.set_item("degenerate_dropped", out.degenerate_dropped)?;
    d.set_item("anomalies", out.anomalies)?;
    d.set_item("xy", rows_array(out.xy).into_pyarray(py))?;
    Ok(d)
}

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(conforming_delaunay, m)?)?;
    m.add_function(wrap_pyfunction!(release_memory, m)?)?;
    m.add_function(wrap_pyfunction!(validate, m)?)?;
    m.add_function(wrap_pyfunction!(quality_summary, m)?)?;
    m.add_function(wrap_pyfunction!(delaunay_values, m)?)?;
    m.add_function(wrap_pyfunction!(merge_close, m)?)?;
    m.add_function(wrap_pyfunction!(crowded, m)?)?;
    m.add_function(wrap_pyfunction!(nearest_within, m)?)?;
    m.add_function(wrap_pyfunction!(triangle_regions, m)?)?;
    m.add_function(wrap_pyfunction!(interpolate, m)?)?;
    m.add_function(wrap_pyfunction!(grid_tin, m)?)?;
    m.add_function(wrap_pyfunction!(gpkg_fill, m)?)?;
    m.add_function(wrap_pyfunction!(contour_lines, m)?)?;
    m.add_function(wrap_pyfunction!(depth_areas, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
