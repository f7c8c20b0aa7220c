//! Rasterising a TIN onto a north-up grid: at every cell centre, the linear interpolant of
//! the vertices' Z in the triangle that contains it; NaN where no triangle does.
//!
//! Conventions (the same as GDAL's geotransform `(x0, cell, 0, y_top, 0, -cell)`):
//!
//! ```text
//!   x0,y_top ┌─────┬─────┬──   row j = 0 is the northernmost row, column i = 0 the western;
//!            │  ·  │  ·  │     the centre of cell (i, j) is
//!            ├─────┼─────┼──     x = x0 + (i + 0.5)·cell,   y = y_top − (j + 0.5)·cell,
//!            │  ·  │  ·  │     evaluated in f64 exactly so. Every inside test below is
//!            └─────┴─────┴──   exact for that floating-point centre.
//! ```
//!
//! Which triangle owns a centre (the tie rule). A centre strictly inside a triangle belongs
//! to it. A centre on an edge or vertex shared by several triangles belongs to the one that
//! holds the point pushed an infinitesimal step east and an even smaller step north,
//! `p + ε·(1, η)` with `0 < η ≪ 1`. That is symbolic perturbation, and it needs no
//! arithmetic: for a directed edge a→b of a counter-clockwise triangle, a centre exactly on
//! the edge's line is inside iff `b.y < a.y`, or `b.y == a.y` and `b.x > a.x` (the first-order
//! term of `orient2d(a, b, p + ε·(1, η))`). The two triangles of an edge run it in opposite
//! directions, so exactly one owns its points, and around a vertex the pushed point lies in
//! exactly one sector: in a proper triangulation every centre inside the domain has exactly
//! one owner (the "top-left rule" of GPU rasterisers, derived rather than assumed).
//!
//! The perturbed point can leave the domain, which would drop centres lying exactly on its
//! boundary. So boundary edges (edges of exactly one triangle: the hull, the rim of every
//! land hole, the survey boundary) own every point of their line segment outright: a centre
//! on the domain boundary is inside. That can give a centre two owners (a boundary vertex
//! whose fan spans more than 180°); then the lowest-numbered owner keeps it (a claimed cell
//! is taken over only by a lower-numbered owner, so the scan order does not matter).
//! Zero-area triangles own nothing; clockwise ones are read in counter-clockwise order.
//!
//! Values. At a vertex the value is that vertex's Z exactly; on an edge it is linear along
//! the edge from its lower-numbered end (so it depends on that edge alone, as in
//! `interp.rs`); inside, barycentric with the three `orient2d` values as weights (they are
//! twice the sub-triangle areas, accurate to rounding because differences of nearby UTM
//! coordinates are exact).
//!
//! Distance to the nearest sounding. The cells that hold a measured vertex (a sounding;
//! its square, west and north edges included) are the sites of an exact Euclidean
//! distance transform of the grid (Felzenszwalb & Huttenlocher's lower envelope of
//! parabolas, one pass down the columns and one along the rows): every cell gets the
//! distance from its centre to the nearest site's centre, `r`, in cell units squared
//! (integers, exact in f32 up to 4 096 cells) and in metres for the `measured_distance`
//! band. `r` differs from the distance to the sounding itself by at most half a cell
//! diagonal. Soundings outside the grid are sites too, up to the reach (`max_distance`)
//! and one cell beyond it (two cells without a reach), within a memory budget (see
//! `padding`): a sub-grid's cells get the flags and uncertainty of the same cells of the
//! survey's whole grid.
//!
//! Flag: [`FLAG_MEASURED`] where a sounding lies in the cell or in one of its eight
//! neighbours (`r² ≤ 2` cells²), [`FLAG_EXTRAPOLATED`] where `r` exceeds the model's
//! `max_distance` (or there is no sounding at all), [`FLAG_INTERPOLATED`] in every other
//! owned cell, [`FLAG_NODATA`] where no triangle owns the centre.
//!
//! Uncertainty (optional bands, see [`Uncertainty`]), in f64 and stored in f32. With the
//! barycentric weights `λ` of the centre `x` in its triangle, `d_k` the distances from `x`
//! to the corners and `d_kl` the edge lengths:
//!
//! ```text
//!   σ²(x) = 2 Σ λ_k γ(d_k) − 2 Σ_{k<l} λ_k λ_l γ(d_kl),    γ(0) = 0,
//!   γ(h)  = c0 + s·b·h^p  (h > 0),  s = +1 for 0 < p < 2, −1 for 2 < p < 4,
//!   interpolation_uncertainty = k95 · σ(x),
//!   data = Σ λ_k U_k   (U_k: the vertex's own 95 % uncertainty),
//!   uncertainty = sqrt(data² + interpolation_uncertainty²).
//! ```
//!
//! `σ²` is the variance of the difference between the linear interpolant and a new
//! measurement at `x`, for a seabed whose increments have the generalised covariance
//! `−γ` (an intrinsic random function of order 1: linear interpolation reproduces planes,
//! so a linear trend drops out and `p` may exceed 2). `tin_refine/products/uncertainty.py`
//! fits `c0`, `b`, `p` and the coverage factor `k95` on the survey's own soundings. Both
//! uncertainty bands are NaN in extrapolated cells, the elevation is kept.
//!
//! Speed. Triangles are bucketed by bands of rows; worker threads take bands from a shared
//! queue and write only their band's slice of the outputs, so the result does not depend on
//! the number of threads. Per triangle and row, the candidate columns come from the
//! triangle's floating-point extent on that row widened by one cell each side; the exact tests
//! then decide, so the widening costs a few tests and never a wrong answer. Bands that are
//! not asked for are not allocated; without the `triangle` band the owners (needed by the tie
//! rule) live in a per-worker scratch buffer of one band, which stays in cache.

use std::sync::Mutex;

use crate::predicates::orient2d;

/// A north-up grid: `nx` columns by `ny` rows of square cells of side `cell`, the top-left
/// corner of the top-left cell at (`x0`, `y_top`). See the module notes for the centres.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GridSpec {
    pub x0: f64,
    pub y_top: f64,
    pub cell: f64,
    pub nx: usize,
    pub ny: usize,
}

impl GridSpec {
    /// X of the centres of column `i`.
    #[inline]
    pub fn centre_x(&self, i: usize) -> f64 {
        self.x0 + (i as f64 + 0.5) * self.cell
    }

    /// Y of the centres of row `j` (row 0 is the top).
    #[inline]
    pub fn centre_y(&self, j: usize) -> f64 {
        self.y_top - (j as f64 + 0.5) * self.cell
    }

    /// Number of cells.
    pub fn len(&self) -> usize {
        self.nx * self.ny
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The cell (row-major index) whose square holds `p`, west and north edges included;
    /// on the grid's east or south edge, the last column or row.
    fn cell_of(&self, p: [f64; 2]) -> Option<usize> {
        let (nx, ny) = (self.nx as f64, self.ny as f64);
        let col = (p[0] - self.x0) / self.cell;
        let row = (self.y_top - p[1]) / self.cell;
        let inside = (0.0..=nx).contains(&col) && (0.0..=ny).contains(&row);
        inside.then(|| {
            let (col, row) = (col.floor().min(nx - 1.0), row.floor().min(ny - 1.0));
            row as usize * self.nx + col as usize
        })
    }
}

/// The element type of the value raster: f32 for products, f64 for tests.
pub trait Sample: Copy + Send + Sync {
    const NAN: Self;
    fn from_f64(value: f64) -> Self;
}

impl Sample for f32 {
    const NAN: Self = f32::NAN;
    #[inline]
    fn from_f64(value: f64) -> Self {
        value as f32
    }
}

impl Sample for f64 {
    const NAN: Self = f64::NAN;
    #[inline]
    fn from_f64(value: f64) -> Self {
        value
    }
}

/// The seabed's structure function `γ(h) = c0 + s·b·h^p` of the module notes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Structure {
    /// `c0`, metres²: the variance between soundings at no distance (noise and relief
    /// below the sounding spacing).
    pub nugget: f64,
    /// `b`, metres² per metre^p.
    pub scale: f64,
    /// `p`, in (0, 2) or (2, 4).
    pub exponent: f64,
}

impl Structure {
    /// `γ(h)` for `h² = h2 > 0`; `γ(0) = 0`.
    #[inline]
    fn at_squared(&self, h2: f64) -> f64 {
        if h2 > 0.0 {
            let sign = if self.exponent < 2.0 { 1.0 } else { -1.0 };
            self.nugget + sign * self.scale * h2.powf(0.5 * self.exponent)
        } else {
            0.0
        }
    }

    /// Whether the parameters describe a valid model (finite, `c0, b >= 0`, `p` in
    /// (0, 2) ∪ (2, 4)).
    pub fn is_valid(&self) -> bool {
        let p = self.exponent;
        self.nugget.is_finite()
            && self.scale.is_finite()
            && self.nugget >= 0.0
            && self.scale >= 0.0
            && p > 0.0
            && p < 4.0
            && p != 2.0
    }
}

/// The uncertainty bands' model (see the module notes).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Uncertainty<'a> {
    pub structure: Structure,
    /// `k95`: the 95 % interpolation uncertainty is `coverage · σ`.
    pub coverage: f64,
    /// Cells farther than this (metres) from every sounding are extrapolated.
    pub max_distance: f64,
    /// Per vertex, its own 95 % uncertainty (metres, finite, >= 0).
    pub vertex: &'a [f64],
}

/// Which bands besides `values` [`grid_tin_with`] fills; the others stay empty vectors.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Outputs<'a> {
    pub triangle: bool,
    pub measured_distance: bool,
    /// `uncertainty` and `interpolation_uncertainty`.
    pub uncertainty: Option<Uncertainty<'a>>,
    pub flag: bool,
    /// Flag cells beyond this distance (metres) from every sounding as extrapolated when
    /// there is no uncertainty model (which has its own).
    pub max_distance: Option<f64>,
}

impl Outputs<'_> {
    /// `values`, `triangle` and `measured_distance`: what [`grid_tin`] returns.
    pub const KERNEL: Outputs<'static> = Outputs {
        triangle: true,
        measured_distance: true,
        uncertainty: None,
        flag: false,
        max_distance: None,
    };

    fn needs_distance(&self) -> bool {
        self.measured_distance || self.uncertainty.is_some() || self.flag
    }

    fn max_distance(&self) -> f64 {
        self.uncertainty
            .map(|m| m.max_distance)
            .or(self.max_distance)
            .unwrap_or(f64::INFINITY)
    }
}

/// Flag band values.
pub const FLAG_NODATA: u8 = 0;
pub const FLAG_MEASURED: u8 = 1;
pub const FLAG_INTERPOLATED: u8 = 2;
pub const FLAG_EXTRAPOLATED: u8 = 3;

/// The rasters of [`grid_tin_with`], each `ny × nx` in row-major order (row 0 at the top);
/// a band not asked for in [`Outputs`] is an empty vector.
#[derive(Debug, Clone)]
pub struct Raster<T> {
    /// Interpolated Z; NaN where no triangle owns the centre.
    pub values: Vec<T>,
    /// The owning triangle, -1 where none (i32 so that numpy gets -1 without a copy).
    pub triangle: Vec<i32>,
    /// Distance from the centre to the nearest cell holding a sounding, metres (see the
    /// module notes); NaN where there is no owner or no sounding in the grid.
    pub measured_distance: Vec<f32>,
    /// Total 95 % uncertainty (see the module notes); NaN where there is no owner or the
    /// cell is extrapolated.
    pub uncertainty: Vec<f32>,
    /// The interpolation part of it, 95 %; NaN likewise.
    pub interpolation_uncertainty: Vec<f32>,
    /// [`FLAG_MEASURED`], [`FLAG_INTERPOLATED`], [`FLAG_EXTRAPOLATED`] or [`FLAG_NODATA`].
    pub flag: Vec<u8>,
}

/// One triangle made ready for scanning: corners counter-clockwise and which of its edges
/// own the points of their line.
#[derive(Debug, Clone, Copy)]
struct Prepared {
    /// Vertex ids, counter-clockwise; edge `k` runs from `v[k]` to `v[(k + 1) % 3]`.
    v: [u32; 3],
    /// Bit `k` set: a centre on edge `k`'s line (and inside the other two) is inside.
    owns: u8,
}

/// Read-only inputs shared by the workers.
struct Scan<'a> {
    spec: GridSpec,
    vertices: &'a [[f64; 2]],
    z: &'a [f64],
    prepared: &'a [Prepared],
    /// Per cell, the squared distance to the nearest sounding cell in cells² (empty when
    /// no distance band is needed).
    distance2: &'a [f32],
    uncertainty: Option<Uncertainty<'a>>,
    /// `max_distance / cell`, squared: beyond it a cell is extrapolated.
    reach2: f64,
}

/// Rasterise the TIN (`triangles` indexing `vertices`, one `z` per vertex) onto `spec`:
/// `values`, `triangle` and `measured_distance` ([`Outputs::KERNEL`]). See [`grid_tin_with`].
pub fn grid_tin<T: Sample>(
    vertices: &[[f64; 2]],
    triangles: &[[u32; 3]],
    z: &[f64],
    measured: &[bool],
    spec: GridSpec,
    threads: usize,
) -> Raster<T> {
    grid_tin_with(
        vertices,
        triangles,
        z,
        measured,
        spec,
        Outputs::KERNEL,
        threads,
    )
}

/// Rasterise the TIN (`triangles` indexing `vertices`, one `z` per vertex) onto `spec`,
/// filling `values` and the bands `outputs` asks for, all in one pass.
/// `measured[v]` says whether vertex `v` is a measured sounding. `threads == 0` uses the
/// machine's available parallelism (at most 8); the output does not depend on it.
///
/// # Panics
/// If `z`, `measured` or the model's vertex uncertainties differ in length from
/// `vertices`, the model is not valid, a triangle refers to a missing vertex, there are
/// `i32::MAX` triangles or more, or `nx * ny` overflows `usize`.
pub fn grid_tin_with<T: Sample>(
    vertices: &[[f64; 2]],
    triangles: &[[u32; 3]],
    z: &[f64],
    measured: &[bool],
    spec: GridSpec,
    outputs: Outputs<'_>,
    threads: usize,
) -> Raster<T> {
    assert_eq!(z.len(), vertices.len(), "one z per vertex");
    assert_eq!(
        measured.len(),
        vertices.len(),
        "one measured flag per vertex"
    );
    if let Some(m) = outputs.uncertainty {
        assert_eq!(m.vertex.len(), vertices.len(), "one uncertainty per vertex");
        assert!(
            m.structure.is_valid(),
            "invalid structure {:?}",
            m.structure
        );
        assert!(
            m.coverage.is_finite() && m.coverage >= 0.0,
            "invalid coverage"
        );
    }
    let reach = outputs.max_distance();
    assert!(reach >= 0.0 || reach.is_nan(), "max distance must be >= 0");
    assert!(triangles.len() < i32::MAX as usize, "too many triangles");
    let cells = spec.nx.checked_mul(spec.ny).expect("grid size overflows");
    let band = |asked: bool| if asked { cells } else { 0 };
    let with_model = outputs.uncertainty.is_some();
    let mut raster = Raster {
        values: vec![T::NAN; cells],
        triangle: vec![-1; band(outputs.triangle)],
        measured_distance: vec![f32::NAN; band(outputs.measured_distance)],
        uncertainty: vec![f32::NAN; band(with_model)],
        interpolation_uncertainty: vec![f32::NAN; band(with_model)],
        flag: vec![FLAG_NODATA; band(outputs.flag)],
    };
    if cells == 0 || triangles.is_empty() {
        return raster;
    }
    let prepared = prepare(vertices, triangles);
    let threads = worker_count(threads);
    let distance2 = if outputs.needs_distance() {
        site_distances(vertices, measured, &spec, outputs.max_distance(), threads)
    } else {
        Vec::new()
    };
    // Bands of 32 rows: small enough that a west-to-east sweep keeps the band's rows in
    // cache, large enough that few triangles straddle two bands.
    let band_rows = 32.min(spec.ny).max(1);
    let n_bands = spec.ny.div_ceil(band_rows);
    let bands = bucket_by_band(vertices, &prepared, &spec, band_rows);
    let reach = outputs.max_distance() / spec.cell;
    let scan = Scan {
        spec,
        vertices,
        z,
        prepared: &prepared,
        distance2: &distance2,
        uncertainty: outputs.uncertainty,
        reach2: reach * reach,
    };
    let band_cells = band_rows * spec.nx;
    let jobs: Vec<_> = raster
        .values
        .chunks_mut(band_cells)
        .zip(split(&mut raster.triangle, band_cells, n_bands))
        .zip(split(&mut raster.measured_distance, band_cells, n_bands))
        .zip(split(&mut raster.uncertainty, band_cells, n_bands))
        .zip(split(
            &mut raster.interpolation_uncertainty,
            band_cells,
            n_bands,
        ))
        .zip(split(&mut raster.flag, band_cells, n_bands))
        .enumerate()
        .map(
            |(b, (((((values, owner), distance), uncertainty), interpolation), flag))| BandJob {
                b,
                values,
                owner,
                distance,
                uncertainty,
                interpolation,
                flag,
            },
        )
        .collect();
    let queue = Mutex::new(jobs);
    let next = || queue.lock().expect("no worker panicked").pop();
    let work = || {
        // The owners of one band when the triangle band is not an output.
        let mut scratch: Vec<i32> = Vec::new();
        while let Some(job) = next() {
            let owner = match job.owner {
                Some(owner) => owner,
                None => {
                    scratch.clear();
                    scratch.resize(job.values.len(), -1);
                    &mut scratch[..]
                }
            };
            let mut out = BandOut {
                row0: job.b * band_rows,
                values: job.values,
                owner,
                distance: job.distance,
                uncertainty: job.uncertainty,
                interpolation: job.interpolation,
                flag: job.flag,
            };
            for t in scan.west_to_east(bands.of(job.b)) {
                scan.triangle(t, &mut out);
            }
        }
    };
    if threads == 1 {
        work();
    } else {
        std::thread::scope(|s| {
            for _ in 0..threads {
                s.spawn(work);
            }
        });
    }
    raster
}

/// One band's slices of the outputs (`None`: not asked for).
struct BandJob<'o, T> {
    b: usize,
    values: &'o mut [T],
    owner: Option<&'o mut [i32]>,
    distance: Option<&'o mut [f32]>,
    uncertainty: Option<&'o mut [f32]>,
    interpolation: Option<&'o mut [f32]>,
    flag: Option<&'o mut [u8]>,
}

/// `n_bands` slices of `band_cells` of `v`, or `n_bands` `None`s when `v` is empty.
fn split<U>(v: &mut [U], band_cells: usize, n_bands: usize) -> Vec<Option<&mut [U]>> {
    if v.is_empty() {
        (0..n_bands).map(|_| None).collect()
    } else {
        v.chunks_mut(band_cells).map(Some).collect()
    }
}

/// Cells a padded distance grid may hold beyond the grid's own: four times its cells plus
/// this, so that a sub-grid of a large survey sees the soundings around it without a
/// huge `max_distance` making the padding the largest allocation of the call.
const PAD_BUDGET: usize = 1 << 20;

/// How many cells the distance grid extends beyond each side of `spec`: enough that
/// every sounding within `reach` metres of a cell centre is a site (the reach in cells,
/// rounded up, and one more so the eight neighbours of an edge cell are seen), within
/// [`PAD_BUDGET`]. Without a reach, two cells: the flags are exact, and the
/// `measured_distance` band does not see soundings farther outside.
fn padding(spec: &GridSpec, reach: f64) -> usize {
    let wanted = if reach.is_finite() {
        (reach / spec.cell).ceil().max(1.0) + 1.0
    } else {
        2.0
    };
    // Largest p with (nx + 2p)(ny + 2p) <= 5 nx ny + PAD_BUDGET.
    let (nx, ny) = (spec.nx as f64, spec.ny as f64);
    let extra = 4.0 * nx * ny + PAD_BUDGET as f64;
    let s = nx + ny;
    let cap = ((-2.0 * s + (4.0 * s * s + 16.0 * extra).sqrt()) / 8.0).floor();
    wanted.min(cap).max(0.0) as usize
}

/// Squared distances (cells²) from every cell centre of `spec` to the nearest cell
/// holding a sounding, the soundings up to [`padding`] cells outside the grid included
/// (so a sub-grid's cells get the distances, flags and uncertainty of the same cells of
/// a larger grid).
fn site_distances(
    vertices: &[[f64; 2]],
    measured: &[bool],
    spec: &GridSpec,
    reach: f64,
    threads: usize,
) -> Vec<f32> {
    let pad = padding(spec, reach);
    if pad == 0 {
        return distance_transform(&sounding_cells(vertices, measured, spec), spec, threads);
    }
    let wide = GridSpec {
        x0: spec.x0 - pad as f64 * spec.cell,
        y_top: spec.y_top + pad as f64 * spec.cell,
        cell: spec.cell,
        nx: spec.nx + 2 * pad,
        ny: spec.ny + 2 * pad,
    };
    let sites: Vec<usize> = vertices
        .iter()
        .zip(measured)
        .filter(|&(_, &m)| m)
        .filter_map(|(p, _)| padded_cell_of(spec, pad, *p))
        .map(|(i, j)| j * wide.nx + i)
        .collect();
    let all = distance_transform(&sites, &wide, threads);
    let mut out = Vec::with_capacity(spec.len());
    for j in 0..spec.ny {
        let start = (j + pad) * wide.nx + pad;
        out.extend_from_slice(&all[start..start + spec.nx]);
    }
    out
}

/// Column and row of `p` in the grid `spec` padded by `pad` cells on every side; inside
/// `spec` exactly the cell of [`GridSpec::cell_of`] (whose east and south edges belong to
/// the last column and row), shifted by `pad`.
fn padded_cell_of(spec: &GridSpec, pad: usize, p: [f64; 2]) -> Option<(usize, usize)> {
    let (nx, ny) = (spec.nx as f64, spec.ny as f64);
    let col = (p[0] - spec.x0) / spec.cell;
    let row = (spec.y_top - p[1]) / spec.cell;
    let index = |v: f64, n: f64| -> Option<usize> {
        let k = if (0.0..=n).contains(&v) {
            v.floor().min(n - 1.0)
        } else {
            v.floor()
        };
        let shifted = k + pad as f64;
        (shifted >= 0.0 && shifted < n + 2.0 * pad as f64).then_some(shifted as usize)
    };
    Some((index(col, nx)?, index(row, ny)?))
}

/// The cells (row-major index) holding a measured vertex.
fn sounding_cells(vertices: &[[f64; 2]], measured: &[bool], spec: &GridSpec) -> Vec<usize> {
    vertices
        .iter()
        .zip(measured)
        .filter(|&(_, &m)| m)
        .filter_map(|(p, _)| spec.cell_of(*p))
        .collect()
}

/// Squared distance (cells²) from every cell centre to the nearest of `sites`' centres;
/// infinity where there is none. Felzenszwalb & Huttenlocher's two passes: the distance
/// along each column (two sweeps over whole rows, so the reads stay row-major), then per
/// row the lower envelope of the parabolas `(i − k)² + g(k)²`, rows split among threads.
fn distance_transform(sites: &[usize], spec: &GridSpec, threads: usize) -> Vec<f32> {
    let (nx, ny) = (spec.nx, spec.ny);
    let mut g = vec![f32::INFINITY; nx * ny];
    for &cell in sites {
        g[cell] = 0.0;
    }
    for j in 1..ny {
        let (above, row) = g[(j - 1) * nx..(j + 1) * nx].split_at_mut(nx);
        for (r, a) in row.iter_mut().zip(above.iter()) {
            *r = r.min(a + 1.0);
        }
    }
    for j in (0..ny.saturating_sub(1)).rev() {
        let (row, below) = g[j * nx..(j + 2) * nx].split_at_mut(nx);
        for (r, b) in row.iter_mut().zip(below.iter()) {
            *r = r.min(b + 1.0);
        }
    }
    let rows_per_job = ny.div_ceil(threads.max(1)).max(1);
    let envelope = |chunk: &mut [f32]| {
        let mut scratch = Envelope::new(nx);
        for row in chunk.chunks_mut(nx) {
            scratch.squared_distances(row);
        }
    };
    if threads <= 1 {
        envelope(&mut g);
    } else {
        std::thread::scope(|s| {
            for chunk in g.chunks_mut(rows_per_job * nx) {
                s.spawn(move || envelope(chunk));
            }
        });
    }
    g
}

/// Scratch of the 1-D lower envelope of parabolas.
struct Envelope {
    /// Squared column distances of the row, as f64.
    f: Vec<f64>,
    /// Apexes of the parabolas on the envelope.
    v: Vec<usize>,
    /// Where each envelope parabola starts to be the lowest.
    z: Vec<f64>,
}

impl Envelope {
    fn new(n: usize) -> Self {
        Envelope {
            f: vec![0.0; n],
            v: vec![0; n],
            z: vec![0.0; n + 1],
        }
    }

    /// Replaces the column distances `row` by the squared distances to the nearest site.
    fn squared_distances(&mut self, row: &mut [f32]) {
        let n = row.len();
        let mut k = usize::MAX; // index of the last envelope parabola
        for (q, &g) in row.iter().enumerate() {
            self.f[q] = f64::from(g) * f64::from(g);
            if !self.f[q].is_finite() {
                continue;
            }
            let qf = q as f64;
            loop {
                if k == usize::MAX {
                    k = 0;
                    self.v[0] = q;
                    self.z[0] = f64::NEG_INFINITY;
                    self.z[1] = f64::INFINITY;
                    break;
                }
                let p = self.v[k];
                let pf = p as f64;
                let s = ((self.f[q] + qf * qf) - (self.f[p] + pf * pf)) / (2.0 * (qf - pf));
                if s <= self.z[k] {
                    if k == 0 {
                        k = usize::MAX;
                    } else {
                        k -= 1;
                    }
                    continue;
                }
                k += 1;
                self.v[k] = q;
                self.z[k] = s;
                self.z[k + 1] = f64::INFINITY;
                break;
            }
        }
        if k == usize::MAX {
            row.fill(f32::INFINITY);
            return;
        }
        let mut e = 0;
        for (q, out) in row.iter_mut().enumerate().take(n) {
            let qf = q as f64;
            while self.z[e + 1] < qf {
                e += 1;
            }
            let p = self.v[e];
            let dx = qf - p as f64;
            *out = (dx * dx + self.f[p]) as f32;
        }
    }
}

fn worker_count(threads: usize) -> usize {
    if threads > 0 {
        return threads;
    }
    std::thread::available_parallelism().map_or(1, |n| n.get().min(8))
}

/// Undirected edge key of a directed edge.
#[inline]
fn edge_ends(a: u32, b: u32) -> (u32, u32) {
    if a < b {
        (a, b)
    } else {
        (b, a)
    }
}

/// Per triangle: counter-clockwise corners and edge ownership.
/// Degenerate triangles get `owns = 0` and are never scanned (see `is_degenerate`).
fn prepare(vertices: &[[f64; 2]], triangles: &[[u32; 3]]) -> Vec<Prepared> {
    let mut prepared: Vec<Prepared> = triangles
        .iter()
        .enumerate()
        .map(|(t, tri)| {
            for &v in tri {
                assert!(
                    (v as usize) < vertices.len(),
                    "triangle {t} refers to vertex {v} of {}",
                    vertices.len()
                );
            }
            let [a, b, c] = tri.map(|v| vertices[v as usize]);
            let s = orient2d(a, b, c);
            let v = if s < 0.0 {
                [tri[0], tri[2], tri[1]]
            } else {
                *tri
            };
            Prepared {
                v,
                owns: if s != 0.0 && !s.is_nan() { 0b1000 } else { 0 },
            }
        })
        .collect();
    let boundary = Boundary::new(vertices.len(), &prepared);
    for (t, slot) in prepared.iter_mut().enumerate() {
        if !is_degenerate(slot) {
            slot.owns = ownership(t, slot, vertices, &boundary);
        }
    }
    prepared
}

/// Edge ownership of `slot` (the tie rule of the module notes).
fn ownership(t: usize, slot: &Prepared, vertices: &[[f64; 2]], boundary: &Boundary) -> u8 {
    let mut owns = 0b1000u8;
    for k in 0..3 {
        let (a, b) = (
            vertices[slot.v[k] as usize],
            vertices[slot.v[(k + 1) % 3] as usize],
        );
        let pushed_inside = b[1] < a[1] || (b[1] == a[1] && b[0] > a[0]);
        if pushed_inside || boundary.is_boundary(t, k) {
            owns |= 1 << k;
        }
    }
    owns
}

#[inline]
fn is_degenerate(p: &Prepared) -> bool {
    p.owns & 0b1000 == 0
}

/// For each directed edge (triangle `t`, edge `k`) of the non-degenerate triangles, how
/// many triangles share it. Half-edges are grouped by their lower vertex with a counting
/// sort (linear time), then matched on the higher one inside each small group.
struct Boundary {
    /// Per half-edge `3t + k`: the number of half-edges on the same undirected edge.
    multiplicity: Vec<u8>,
}

impl Boundary {
    fn new(n_vertices: usize, prepared: &[Prepared]) -> Self {
        let halves = 3 * prepared.len();
        let ends = |h: usize| {
            let v = prepared[h / 3].v;
            edge_ends(v[h % 3], v[(h % 3 + 1) % 3])
        };
        let live = |h: usize| !is_degenerate(&prepared[h / 3]);
        let mut start = vec![0u32; n_vertices + 1];
        for h in (0..halves).filter(|&h| live(h)) {
            start[ends(h).0 as usize + 1] += 1;
        }
        for v in 0..n_vertices {
            start[v + 1] += start[v];
        }
        // (higher end, half-edge) grouped by the lower end.
        let mut fill = start.clone();
        let mut grouped = vec![(0u32, 0u32); start[n_vertices] as usize];
        for h in (0..halves).filter(|&h| live(h)) {
            let (lo, hi) = ends(h);
            grouped[fill[lo as usize] as usize] = (hi, h as u32);
            fill[lo as usize] += 1;
        }
        let mut multiplicity = vec![0u8; halves];
        for v in 0..n_vertices {
            let group = &mut grouped[start[v] as usize..start[v + 1] as usize];
            group.sort_unstable();
            for run in group.chunk_by(|a, b| a.0 == b.0) {
                for &(_, h) in run {
                    multiplicity[h as usize] = run.len().min(255) as u8;
                }
            }
        }
        Boundary { multiplicity }
    }

    fn is_boundary(&self, t: usize, k: usize) -> bool {
        self.multiplicity[3 * t + k] == 1
    }
}

/// Triangle ids per band of rows, in increasing order (compressed rows).
struct Buckets {
    start: Vec<u32>,
    items: Vec<u32>,
}

impl Buckets {
    fn of(&self, band: usize) -> &[u32] {
        &self.items[self.start[band] as usize..self.start[band + 1] as usize]
    }
}

/// Indices `k` with centre position `k` possibly in `[lo, hi]` (positions in cell units,
/// centre `k` at `k`), widened by one each side against rounding, clipped to `0..n`.
#[inline]
fn index_range(lo: f64, hi: f64, n: usize) -> Option<(usize, usize)> {
    let (lo, hi) = (
        (lo.floor() - 1.0).max(0.0),
        (hi.ceil() + 1.0).min(n as f64 - 1.0),
    );
    // NaN compares false: a NaN extent scans nothing.
    if lo <= hi {
        Some((lo as usize, hi as usize))
    } else {
        None
    }
}

/// The rows a triangle may own centres in.
fn row_range(corners: &[[f64; 2]; 3], spec: &GridSpec) -> Option<(usize, usize)> {
    let ymin = corners.iter().fold(f64::INFINITY, |m, p| m.min(p[1]));
    let ymax = corners.iter().fold(f64::NEG_INFINITY, |m, p| m.max(p[1]));
    let position = |y: f64| (spec.y_top - y) / spec.cell - 0.5;
    index_range(position(ymax), position(ymin), spec.ny)
}

fn corners_of(vertices: &[[f64; 2]], p: &Prepared) -> [[f64; 2]; 3] {
    p.v.map(|v| vertices[v as usize])
}

fn bucket_by_band(
    vertices: &[[f64; 2]],
    prepared: &[Prepared],
    spec: &GridSpec,
    band_rows: usize,
) -> Buckets {
    let n_bands = spec.ny.div_ceil(band_rows);
    let band_span = |p: &Prepared| {
        if is_degenerate(p) {
            return None;
        }
        row_range(&corners_of(vertices, p), spec).map(|(j0, j1)| (j0 / band_rows, j1 / band_rows))
    };
    let spans: Vec<Option<(usize, usize)>> = prepared.iter().map(band_span).collect();
    let mut start = vec![0u32; n_bands + 1];
    for &(b0, b1) in spans.iter().flatten() {
        for b in b0..=b1 {
            start[b + 1] += 1;
        }
    }
    for b in 0..n_bands {
        start[b + 1] += start[b];
    }
    let mut fill = start.clone();
    let mut items = vec![0u32; start[n_bands] as usize];
    for (t, span) in spans.iter().enumerate() {
        if let Some((b0, b1)) = *span {
            for b in b0..=b1 {
                items[fill[b] as usize] = t as u32;
                fill[b] += 1;
            }
        }
    }
    Buckets { start, items }
}

/// One band's slices of the outputs, starting at row `row0` (`owner` is the scratch buffer
/// when the triangle band is not an output).
struct BandOut<'o, T> {
    row0: usize,
    values: &'o mut [T],
    owner: &'o mut [i32],
    distance: Option<&'o mut [f32]>,
    uncertainty: Option<&'o mut [f32]>,
    interpolation: Option<&'o mut [f32]>,
    flag: Option<&'o mut [u8]>,
}

/// The x extent of the triangle on the horizontal line `y`, in floating point (the exact
/// tests decide afterwards); `None` when the line misses every edge.
#[inline]
fn row_extent(c: &[[f64; 2]; 3], y: f64) -> Option<(f64, f64)> {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for k in 0..3 {
        let (a, b) = (c[k], c[(k + 1) % 3]);
        if (a[1] <= y && y <= b[1]) || (b[1] <= y && y <= a[1]) {
            let x = if a[1] == b[1] {
                lo = lo.min(a[0].min(b[0]));
                a[0].max(b[0])
            } else {
                a[0] + (y - a[1]) * (b[0] - a[0]) / (b[1] - a[1])
            };
            lo = lo.min(x);
            hi = hi.max(x);
        }
    }
    (lo <= hi).then_some((lo, hi))
}

/// A triangle's constants for the uncertainty bands: its barycentric map, the structure
/// function on its edges and its corners' own uncertainties.
struct TriangleModel {
    corners: [[f64; 2]; 3],
    /// `λ1 = (a1·dx + b1·dy)`, `λ2 = (a2·dx + b2·dy)` from corner 0.
    inverse: [f64; 4],
    /// `γ(d_01)`, `γ(d_12)`, `γ(d_20)`.
    edges: [f64; 3],
    own: [f64; 3],
}

impl TriangleModel {
    fn new(c: &[[f64; 2]; 3], v: [u32; 3], m: &Uncertainty<'_>) -> Self {
        let e1 = [c[1][0] - c[0][0], c[1][1] - c[0][1]];
        let e2 = [c[2][0] - c[0][0], c[2][1] - c[0][1]];
        let det = e1[0] * e2[1] - e1[1] * e2[0];
        let squared = |a: [f64; 2], b: [f64; 2]| {
            let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
            dx * dx + dy * dy
        };
        TriangleModel {
            corners: *c,
            inverse: [e2[1] / det, -e2[0] / det, -e1[1] / det, e1[0] / det],
            edges: [
                m.structure.at_squared(squared(c[0], c[1])),
                m.structure.at_squared(squared(c[1], c[2])),
                m.structure.at_squared(squared(c[2], c[0])),
            ],
            own: v.map(|v| m.vertex[v as usize]),
        }
    }

    /// `(data, σ²)` at `q` (module notes).
    #[inline]
    fn at(&self, q: [f64; 2], structure: &Structure) -> (f64, f64) {
        let c = &self.corners;
        let (dx, dy) = (q[0] - c[0][0], q[1] - c[0][1]);
        let l1 = (self.inverse[0] * dx + self.inverse[1] * dy).clamp(0.0, 1.0);
        let l2 = (self.inverse[2] * dx + self.inverse[3] * dy).clamp(0.0, 1.0 - l1);
        let l = [1.0 - l1 - l2, l1, l2];
        let mut variance = 0.0;
        let mut data = 0.0;
        for k in 0..3 {
            let (ex, ey) = (q[0] - c[k][0], q[1] - c[k][1]);
            variance += 2.0 * l[k] * structure.at_squared(ex * ex + ey * ey);
            data += l[k] * self.own[k];
        }
        variance -= 2.0
            * (l[0] * l[1] * self.edges[0]
                + l[1] * l[2] * self.edges[1]
                + l[2] * l[0] * self.edges[2]);
        (data, variance.max(0.0))
    }
}

impl Scan<'_> {
    /// A band's triangles ordered by their western extent, so that the scan sweeps the
    /// band's rows once from west to east and its writes stay in cache (index order
    /// jumps about the band: measured about twice as slow).
    fn west_to_east(&self, band: &[u32]) -> Vec<u32> {
        let spec = &self.spec;
        let mut keyed: Vec<u64> = band
            .iter()
            .map(|&t| {
                let c = corners_of(self.vertices, &self.prepared[t as usize]);
                let west = c[0][0].min(c[1][0]).min(c[2][0]);
                let column = ((west - spec.x0) / spec.cell).clamp(0.0, u32::MAX as f64) as u64;
                (column << 32) | u64::from(t)
            })
            .collect();
        keyed.sort_unstable();
        keyed.into_iter().map(|k| k as u32).collect()
    }

    /// Claim and fill every cell of the band whose centre triangle `t` owns.
    fn triangle<T: Sample>(&self, t: u32, out: &mut BandOut<'_, T>) {
        let spec = &self.spec;
        let p = &self.prepared[t as usize];
        let c = corners_of(self.vertices, p);
        let Some((j0, j1)) = row_range(&c, spec) else {
            return;
        };
        let plane = Plane::new(&c, p.v.map(|v| self.z[v as usize]));
        let model = self.uncertainty.map(|m| TriangleModel::new(&c, p.v, &m));
        let band_end = out.row0 + out.values.len() / spec.nx;
        for j in j0.max(out.row0)..=j1.min(band_end - 1) {
            self.row(t, &c, &plane, model.as_ref(), j, out);
        }
    }

    /// One row of a triangle. The cells a triangle owns on a row are contiguous (the owned
    /// set is an intersection of half-planes, some open, some closed), so only the ends are
    /// found by exact tests, walking in from the widened floating-point extent. Cells
    /// strictly between two owned ends are interior points of the triangle, unless the row
    /// runs along a horizontal edge; they take the plane's value without further tests.
    fn row<T: Sample>(
        &self,
        t: u32,
        c: &[[f64; 2]; 3],
        plane: &Plane,
        model: Option<&TriangleModel>,
        j: usize,
        out: &mut BandOut<'_, T>,
    ) {
        let spec = &self.spec;
        let p = &self.prepared[t as usize];
        let y = spec.centre_y(j);
        let Some((xl, xr)) = row_extent(c, y) else {
            return;
        };
        let position = |x: f64| (x - spec.x0) / spec.cell - 0.5;
        let Some((i0, i1)) = index_range(position(xl), position(xr), spec.nx) else {
            return;
        };
        let test = |i: usize| owned(c, p.owns, [spec.centre_x(i), y]);
        let Some(lo) = (i0..=i1).find(|&i| test(i).is_some()) else {
            return;
        };
        let hi = (lo..=i1).rev().find(|&i| test(i).is_some()).unwrap_or(lo);
        let along_edge = (0..3).any(|k| c[k][1] == y && c[(k + 1) % 3][1] == y);
        let row = (j - out.row0) * spec.nx;
        let first = out.row0 * spec.nx;
        let base = plane.at_row(y);
        for i in lo..=hi {
            let cell = row + i;
            // The lowest-numbered owner keeps a centre, whatever the scan order.
            let holder = out.owner[cell];
            if holder >= 0 && holder < t as i32 {
                continue;
            }
            let q = [spec.centre_x(i), y];
            let value = if i == lo || i == hi || along_edge {
                match owned(c, p.owns, q) {
                    Some(d) => self.value(p, d, q),
                    None => continue,
                }
            } else {
                base + plane.gx * (q[0] - plane.origin[0])
            };
            out.owner[cell] = t as i32;
            out.values[cell] = T::from_f64(value);
            if self.distance2.is_empty() {
                continue;
            }
            let r2 = f64::from(self.distance2[first + cell]);
            // An infinite r² (no sounding in the grid) is beyond any reach; a NaN reach
            // (refused by the callers) would extrapolate everything.
            let extrapolated = !matches!(
                r2.partial_cmp(&self.reach2),
                Some(std::cmp::Ordering::Less | std::cmp::Ordering::Equal)
            );
            if let Some(distance) = out.distance.as_deref_mut() {
                distance[cell] = if r2.is_finite() {
                    (r2.sqrt() * spec.cell) as f32
                } else {
                    f32::NAN
                };
            }
            if let Some(flag) = out.flag.as_deref_mut() {
                flag[cell] = if r2 <= 2.0 {
                    FLAG_MEASURED
                } else if extrapolated {
                    FLAG_EXTRAPOLATED
                } else {
                    FLAG_INTERPOLATED
                };
            }
            if let (Some(m), Some(tm), false) = (self.uncertainty, model, extrapolated) {
                let (data, variance) = tm.at(q, &m.structure);
                let interpolation = m.coverage * variance.sqrt();
                if let Some(u) = out.uncertainty.as_deref_mut() {
                    u[cell] = data.hypot(interpolation) as f32;
                }
                if let Some(u) = out.interpolation.as_deref_mut() {
                    u[cell] = interpolation as f32;
                }
            }
        }
    }

    /// The linear interpolant at `q`, given its three orientations `d` (see the notes).
    #[inline]
    fn value(&self, p: &Prepared, d: [f64; 3], q: [f64; 2]) -> f64 {
        let z = p.v.map(|v| self.z[v as usize]);
        match (d[0] == 0.0, d[1] == 0.0, d[2] == 0.0) {
            (true, _, true) => z[0],
            (true, true, _) => z[1],
            (_, true, true) => z[2],
            (true, _, _) => self.along_edge(p.v[0], p.v[1], q),
            (_, true, _) => self.along_edge(p.v[1], p.v[2], q),
            (_, _, true) => self.along_edge(p.v[2], p.v[0], q),
            // The orientation against edge k weighs the corner opposite it.
            _ => (d[1] * z[0] + d[2] * z[1] + d[0] * z[2]) / (d[0] + d[1] + d[2]),
        }
    }

    /// Linear along edge `uv` (from its lower-numbered end) at `q`, which lies on it.
    #[inline]
    fn along_edge(&self, u: u32, v: u32, q: [f64; 2]) -> f64 {
        let (u, v) = edge_ends(u, v);
        let (a, b) = (self.vertices[u as usize], self.vertices[v as usize]);
        let (za, zb) = (self.z[u as usize], self.z[v as usize]);
        let e = [b[0] - a[0], b[1] - a[1]];
        let s = ((q[0] - a[0]) * e[0] + (q[1] - a[1]) * e[1]) / (e[0] * e[0] + e[1] * e[1]);
        za + s.clamp(0.0, 1.0) * (zb - za)
    }
}

/// The triangle's plane in a frame at its first corner (differences of nearby UTM
/// coordinates are exact, so the gradient keeps full precision).
struct Plane {
    origin: [f64; 2],
    z0: f64,
    gx: f64,
    gy: f64,
}

impl Plane {
    fn new(c: &[[f64; 2]; 3], z: [f64; 3]) -> Self {
        let e1 = [c[1][0] - c[0][0], c[1][1] - c[0][1]];
        let e2 = [c[2][0] - c[0][0], c[2][1] - c[0][1]];
        let (dz1, dz2) = (z[1] - z[0], z[2] - z[0]);
        let det = e1[0] * e2[1] - e1[1] * e2[0];
        Plane {
            origin: c[0],
            z0: z[0],
            gx: (dz1 * e2[1] - dz2 * e1[1]) / det,
            gy: (dz2 * e1[0] - dz1 * e2[0]) / det,
        }
    }

    /// The plane's value at x = origin x on the row `y`.
    #[inline]
    fn at_row(&self, y: f64) -> f64 {
        self.z0 + self.gy * (y - self.origin[1])
    }
}

/// The orientations of `q` against the three edges when the triangle owns `q`.
#[inline]
fn owned(c: &[[f64; 2]; 3], owns: u8, q: [f64; 2]) -> Option<[f64; 3]> {
    let mut d = [0.0; 3];
    for k in 0..3 {
        d[k] = orient2d(c[k], c[(k + 1) % 3], q);
        if d[k] < 0.0 || (d[k] == 0.0 && owns & (1 << k) == 0) {
            return None;
        }
    }
    Some(d)
}

#[cfg(test)]
mod test {
    use super::*;
    use proptest::prelude::*;

    use crate::test_meshes::lattice;

    /// Exact containment in the closed triangle, orientation-agnostic.
    fn in_closed(c: [[f64; 2]; 3], q: [f64; 2]) -> bool {
        let s = orient2d(c[0], c[1], c[2]);
        s != 0.0 && (0..3).all(|k| orient2d(c[k], c[(k + 1) % 3], q) * s >= 0.0)
    }

    fn barycentric(c: [[f64; 2]; 3], z: [f64; 3], q: [f64; 2]) -> f64 {
        let sub = |p: [f64; 2]| [p[0] - c[0][0], p[1] - c[0][1]];
        let cross = |u: [f64; 2], v: [f64; 2]| u[0] * v[1] - u[1] * v[0];
        let (ab, ac, aq) = (sub(c[1]), sub(c[2]), sub(q));
        let det = cross(ab, ac);
        let (wb, wc) = (cross(aq, ac) / det, cross(ab, aq) / det);
        z[0] + wb * (z[1] - z[0]) + wc * (z[2] - z[0])
    }

    fn all_measured(n: usize) -> Vec<bool> {
        vec![true; n]
    }

    #[test]
    fn empty_grid_and_empty_tin() {
        let spec = GridSpec {
            x0: 0.0,
            y_top: 1.0,
            cell: 1.0,
            nx: 2,
            ny: 2,
        };
        let r: Raster<f64> = grid_tin(&[], &[], &[], &[], spec, 1);
        assert!(r.values.iter().all(|v| v.is_nan()));
        assert_eq!(r.triangle, vec![-1; 4]);
        let spec = GridSpec { nx: 0, ..spec };
        let r: Raster<f32> = grid_tin(&[[0.0, 0.0]], &[], &[1.0], &[true], spec, 0);
        assert!(r.values.is_empty());
    }

    #[test]
    fn shared_edges_and_vertices_have_one_owner_and_boundary_is_inside() {
        // A 4×4 lattice of unit squares with a cell centre on every vertex, every edge
        // midpoint and every square centre (cell 0.5, centres at multiples of 0.5).
        let (vertices, triangles) = lattice(4, 1.0, [0.0, 0.0]);
        let z: Vec<f64> = vertices.iter().map(|p| 1.0 + 2.0 * p[0] - p[1]).collect();
        let spec = GridSpec {
            x0: -0.25,
            y_top: 4.25,
            cell: 0.5,
            nx: 9,
            ny: 9,
        };
        let m = all_measured(vertices.len());
        let r: Raster<f64> = grid_tin(&vertices, &triangles, &z, &m, spec, 1);
        for j in 0..spec.ny {
            for i in 0..spec.nx {
                let q = [spec.centre_x(i), spec.centre_y(j)];
                let k = j * spec.nx + i;
                let holders = triangles
                    .iter()
                    .filter(|t| in_closed(t.map(|v| vertices[v as usize]), q))
                    .count();
                assert!(
                    holders >= 1,
                    "every centre of the square is in some triangle"
                );
                assert!(r.triangle[k] >= 0, "centre {q:?} has no owner");
                let want = 1.0 + 2.0 * q[0] - q[1];
                assert!((r.values[k] - want).abs() < 1e-12, "{q:?}");
            }
        }
    }

    #[test]
    fn vertices_are_exact_near_utm_and_holes_are_nan() {
        let origin = [512_345.0, 5_012_345.0];
        let (vertices, mut triangles) = lattice(6, 2.0, origin);
        let z: Vec<f64> = (0..vertices.len())
            .map(|k| (k as f64 * 0.37).sin() * 40.0)
            .collect();
        // A hole: drop the triangles of the square [4, 8] x [4, 8] (local coordinates).
        triangles.retain(|t| {
            let c = t.iter().fold([0.0, 0.0], |s, &v| {
                let p = vertices[v as usize];
                [
                    s[0] + (p[0] - origin[0]) / 3.0,
                    s[1] + (p[1] - origin[1]) / 3.0,
                ]
            });
            !(c[0] > 4.0 && c[0] < 8.0 && c[1] > 4.0 && c[1] < 8.0)
        });
        // Cell 1 m: centres on every vertex of the 2 m lattice and between them.
        let spec = GridSpec {
            x0: origin[0] - 1.5,
            y_top: origin[1] + 13.5,
            cell: 1.0,
            nx: 16,
            ny: 16,
        };
        let m = all_measured(vertices.len());
        let r: Raster<f64> = grid_tin(&vertices, &triangles, &z, &m, spec, 2);
        for (v, p) in vertices.iter().enumerate() {
            let i = ((p[0] - spec.x0) / spec.cell - 0.5).round() as usize;
            let j = ((spec.y_top - p[1]) / spec.cell - 0.5).round() as usize;
            assert_eq!(spec.centre_x(i), p[0]);
            assert_eq!(spec.centre_y(j), p[1]);
            let k = j * spec.nx + i;
            let local = [p[0] - origin[0], p[1] - origin[1]];
            if local[0] > 4.0 && local[0] < 8.0 && local[1] > 4.0 && local[1] < 8.0 {
                assert!(r.values[k].is_nan() && r.triangle[k] == -1);
            } else {
                assert_eq!(r.values[k].to_bits(), z[v].to_bits(), "vertex {v}");
                assert_eq!(r.measured_distance[k], 0.0);
            }
        }
        // Outside the hull and strictly inside the hole: NaN; on the hole's rim: a value.
        for j in 0..spec.ny {
            for i in 0..spec.nx {
                let q = [spec.centre_x(i) - origin[0], spec.centre_y(j) - origin[1]];
                let k = j * spec.nx + i;
                let outside = !(0.0..=12.0).contains(&q[0]) || !(0.0..=12.0).contains(&q[1]);
                let in_hole = q[0] > 4.0 && q[0] < 8.0 && q[1] > 4.0 && q[1] < 8.0;
                assert_eq!(r.triangle[k] == -1, outside || in_hole, "cell {q:?}");
                assert_eq!(r.values[k].is_nan(), outside || in_hole);
            }
        }
    }

    #[test]
    fn clockwise_and_degenerate_triangles() {
        let vertices = [[0.0, 0.0], [2.0, 0.0], [0.0, 2.0], [1.0, 1.0]];
        // Clockwise, then a zero-area one on the hypotenuse.
        let triangles = [[0, 2, 1], [1, 3, 2]];
        let z = [0.0, 2.0, 4.0, 3.0];
        let spec = GridSpec {
            x0: 0.0,
            y_top: 2.0,
            cell: 0.5,
            nx: 4,
            ny: 4,
        };
        let r: Raster<f64> = grid_tin(&vertices, &triangles, &z, &[true; 4], spec, 1);
        assert!(r.triangle.iter().all(|&t| t != 1));
        // The hypotenuse x + y = 2 is a boundary edge: centres on it are inside.
        let on = (0..4).filter(|&j| r.triangle[j * 4 + j] == 0).count();
        assert_eq!(on, 4);
    }

    /// A random Delaunay-free but proper triangulation: a jittered lattice (jitter small
    /// enough to keep every triangle counter-clockwise), some triangles removed.
    fn jittered_mesh() -> impl Strategy<Value = (Vec<[f64; 2]>, Vec<[u32; 3]>, Vec<f64>)> {
        (1u32..6, 1u32..6)
            .prop_flat_map(|(n, keep_mod)| {
                let count = ((n + 1) * (n + 1)) as usize;
                (
                    Just(n),
                    prop::collection::vec((-3i32..=3, -3i32..=3), count),
                    prop::collection::vec(-50.0..50.0f64, count),
                    Just(keep_mod),
                )
            })
            .prop_map(|(n, jitter, z, keep_mod)| {
                let (mut vertices, triangles) = lattice(n, 1.0, [0.0, 0.0]);
                for (v, (dx, dy)) in vertices.iter_mut().zip(jitter) {
                    // Multiples of 1/16 m: cell centres of a 1/8 m grid land on them often.
                    v[0] += f64::from(dx) / 16.0;
                    v[1] += f64::from(dy) / 16.0;
                }
                let triangles = triangles
                    .into_iter()
                    .enumerate()
                    .filter(|(t, _)| keep_mod == 1 || !(*t as u32).is_multiple_of(keep_mod + 1))
                    .map(|(_, t)| t)
                    .collect();
                (vertices, triangles, z)
            })
    }
    /// Squared distance (cells²) from every cell centre to the nearest sounding cell's
    /// centre, by brute force.
    fn brute_distance2(vertices: &[[f64; 2]], measured: &[bool], spec: GridSpec) -> Vec<f64> {
        let sites: Vec<(usize, usize)> = sounding_cells(vertices, measured, &spec)
            .into_iter()
            .map(|c| (c % spec.nx, c / spec.nx))
            .collect();
        (0..spec.len())
            .map(|k| {
                let (i, j) = (k % spec.nx, k / spec.nx);
                sites
                    .iter()
                    .map(|&(si, sj)| {
                        let (di, dj) = (i as f64 - si as f64, j as f64 - sj as f64);
                        di * di + dj * dj
                    })
                    .fold(f64::INFINITY, f64::min)
            })
            .collect()
    }

    /// The uncertainty bands of the module notes at `q` in triangle `tri`, evaluated
    /// directly (barycentric weights from the exact-coordinate formula).
    fn reference_uncertainty(
        vertices: &[[f64; 2]],
        tri: [u32; 3],
        q: [f64; 2],
        model: &Uncertainty<'_>,
    ) -> (f64, f64) {
        let c = tri.map(|v| vertices[v as usize]);
        let lam1 = barycentric(c, [0.0, 1.0, 0.0], q).clamp(0.0, 1.0);
        let lam2 = barycentric(c, [0.0, 0.0, 1.0], q).clamp(0.0, 1.0 - lam1);
        let lam = [1.0 - lam1 - lam2, lam1, lam2];
        let s = &model.structure;
        let gamma = |a: [f64; 2], b: [f64; 2]| {
            let h = (a[0] - b[0]).hypot(a[1] - b[1]);
            if h == 0.0 {
                0.0
            } else if s.exponent < 2.0 {
                s.nugget + s.scale * h.powf(s.exponent)
            } else {
                s.nugget - s.scale * h.powf(s.exponent)
            }
        };
        let mut var = 0.0;
        let mut data = 0.0;
        for k in 0..3 {
            var += 2.0 * lam[k] * gamma(q, c[k]);
            data += lam[k] * model.vertex[tri[k] as usize];
            for l in 0..3 {
                if l != k {
                    var -= lam[k] * lam[l] * gamma(c[k], c[l]);
                }
            }
        }
        let interp = model.coverage * var.max(0.0).sqrt();
        (data.hypot(interp), interp)
    }

    #[test]
    fn distance_is_to_the_nearest_sounding_cell_and_flags_follow_it() {
        // A 12 m square of two triangles, 1 m cells; one sounding at (2.5, 2.5) (cell
        // column 2, row 9), the other corners not measured.
        let vertices = [
            [0.0, 0.0],
            [12.0, 0.0],
            [12.0, 12.0],
            [0.0, 12.0],
            [2.5, 2.5],
        ];
        let triangles = [[0, 1, 4], [1, 2, 4], [2, 3, 4], [3, 0, 4]];
        let z = [-1.0, -2.0, -3.0, -4.0, -5.0];
        let measured = [false, false, false, false, true];
        let spec = GridSpec {
            x0: 0.0,
            y_top: 12.0,
            cell: 1.0,
            nx: 12,
            ny: 12,
        };
        let outputs = Outputs {
            flag: true,
            max_distance: Some(6.0),
            ..Outputs::KERNEL
        };
        let r: Raster<f64> = grid_tin_with(&vertices, &triangles, &z, &measured, spec, outputs, 1);
        for j in 0..12 {
            for i in 0..12 {
                let k = j * 12 + i;
                let (di, dj) = (i as f64 - 2.0, j as f64 - 9.0);
                let d2 = di * di + dj * dj;
                assert_eq!(r.measured_distance[k], d2.sqrt() as f32, "cell {i} {j}");
                let want = if d2 <= 2.0 {
                    FLAG_MEASURED
                } else if d2 > 36.0 {
                    FLAG_EXTRAPOLATED
                } else {
                    FLAG_INTERPOLATED
                };
                assert_eq!(r.flag[k], want, "cell {i} {j}");
            }
        }
        // No sounding at all: no distance, every cell extrapolated.
        let none = [false; 5];
        let r: Raster<f64> = grid_tin_with(&vertices, &triangles, &z, &none, spec, outputs, 1);
        assert!(r.measured_distance.iter().all(|d| d.is_nan()));
        assert!(r.flag.iter().all(|&f| f == FLAG_EXTRAPOLATED));
    }

    #[test]
    fn a_sub_grid_sees_the_soundings_outside_it() {
        // Soundings on a 12 m square, the sub-grid the middle 4 x 4 cells: its flags and
        // distances are the full grid's, soundings outside the sub-grid included.
        let mut vertices = vec![[0.0, 0.0], [12.0, 0.0], [12.0, 12.0], [0.0, 12.0]];
        vertices.extend([[3.5, 6.5], [8.2, 8.9], [6.0, 2.5], [9.5, 4.1]]);
        let triangles = [
            [0, 1, 6],
            [1, 7, 6],
            [1, 2, 7],
            [7, 2, 5],
            [2, 3, 5],
            [5, 3, 4],
            [3, 0, 4],
            [4, 0, 6],
            [4, 6, 5],
            [6, 7, 5],
        ]; // fmt: skip
        let z: Vec<f64> = (0..vertices.len()).map(|v| -1.0 - v as f64).collect();
        let measured: Vec<bool> = (0..vertices.len()).map(|v| v >= 4).collect();
        let full = GridSpec {
            x0: 0.0,
            y_top: 12.0,
            cell: 1.0,
            nx: 12,
            ny: 12,
        };
        let sub = GridSpec {
            x0: 4.0,
            y_top: 8.0,
            cell: 1.0,
            nx: 4,
            ny: 4,
        };
        let outputs = Outputs {
            flag: true,
            max_distance: Some(2.5),
            ..Outputs::KERNEL
        };
        let a: Raster<f64> = grid_tin_with(&vertices, &triangles, &z, &measured, full, outputs, 1);
        let b: Raster<f64> = grid_tin_with(&vertices, &triangles, &z, &measured, sub, outputs, 1);
        let mut kinds = std::collections::BTreeSet::new();
        for j in 0..4 {
            for i in 0..4 {
                let (k, kf) = (j * 4 + i, (j + 4) * 12 + i + 4);
                assert_eq!(b.flag[k], a.flag[kf], "cell {i} {j}");
                assert_eq!(
                    b.measured_distance[k], a.measured_distance[kf],
                    "cell {i} {j}"
                );
                kinds.insert(b.flag[k]);
            }
        }
        assert!(kinds.contains(&FLAG_MEASURED) && kinds.contains(&FLAG_EXTRAPOLATED));
    }

    #[test]
    fn uncertainty_is_the_sounding_own_at_a_sounding_and_nan_when_extrapolated() {
        let (vertices, triangles) = lattice(4, 4.0, [500_000.0, 4_000_000.0]);
        let z: Vec<f64> = (0..vertices.len())
            .map(|v| -10.0 - v as f64 * 0.1)
            .collect();
        let own: Vec<f64> = (0..vertices.len()).map(|v| 0.2 + 0.01 * v as f64).collect();
        // Only the south-west corner vertex is a sounding.
        let measured: Vec<bool> = (0..vertices.len()).map(|v| v == 0).collect();
        let model = Uncertainty {
            structure: Structure {
                nugget: 0.01,
                scale: 0.02,
                exponent: 1.2,
            },
            coverage: 2.0,
            max_distance: 9.0,
            vertex: &own,
        };
        // 2 m cells whose centres fall on the lattice vertices.
        let spec = GridSpec {
            x0: 499_999.0,
            y_top: 4_000_017.0,
            cell: 2.0,
            nx: 9,
            ny: 9,
        };
        let all = Outputs {
            uncertainty: Some(model),
            flag: true,
            ..Outputs::KERNEL
        };
        let r: Raster<f64> = grid_tin_with(&vertices, &triangles, &z, &measured, spec, all, 2);
        let sw = 8 * 9; // row 8, column 0: the centre is vertex 0
        assert_eq!(r.interpolation_uncertainty[sw], 0.0);
        assert_eq!(r.uncertainty[sw], own[0] as f32);
        assert_eq!(r.flag[sw], FLAG_MEASURED);
        for k in 0..spec.len() {
            let extrapolated = r.measured_distance[k] > 9.0;
            assert_eq!(r.flag[k] == FLAG_EXTRAPOLATED, extrapolated);
            assert_eq!(r.uncertainty[k].is_nan(), extrapolated);
            assert_eq!(r.interpolation_uncertainty[k].is_nan(), extrapolated);
            assert!(!r.values[k].is_nan());
        }
    }

    #[test]
    fn outputs_not_asked_for_are_empty() {
        let (vertices, triangles) = lattice(3, 1.0, [0.0, 0.0]);
        let z = vec![-1.0; vertices.len()];
        let m = all_measured(vertices.len());
        let spec = GridSpec {
            x0: 0.0,
            y_top: 3.0,
            cell: 0.25,
            nx: 12,
            ny: 12,
        };
        let only_flag = Outputs {
            flag: true,
            ..Outputs::default()
        };
        let r: Raster<f32> = grid_tin_with(&vertices, &triangles, &z, &m, spec, only_flag, 2);
        assert_eq!(r.values.len(), 144);
        assert!(r.triangle.is_empty() && r.measured_distance.is_empty());
        assert!(r.uncertainty.is_empty() && r.interpolation_uncertainty.is_empty());
        assert!(r.flag.iter().all(|&f| f != FLAG_NODATA));
        // Every vertex is measured, cells are a quarter of a square: some are 2 cells away.
        assert!(r.flag.contains(&FLAG_INTERPOLATED));
        let own = vec![0.5; 0];
        let all = Outputs {
            uncertainty: Some(Uncertainty {
                structure: Structure {
                    nugget: 0.0,
                    scale: 0.01,
                    exponent: 1.0,
                },
                coverage: 1.96,
                max_distance: 10.0,
                vertex: &own,
            }),
            flag: true,
            ..Outputs::KERNEL
        };
        let r: Raster<f32> = grid_tin_with(&[], &[], &[], &[], spec, all, 1);
        assert!(r.uncertainty.iter().all(|u| u.is_nan()));
        assert!(r.flag.iter().all(|&f| f == FLAG_NODATA));
    }

    #[test]
    fn a_plane_trend_adds_nothing_to_the_interpolation_variance() {
        // γ(h) = h² is the structure of a plane with a random tilt: linear interpolation
        // reproduces planes, so its estimation variance is zero everywhere (the reason
        // exponents above 2 take the other sign, and why a trend in the soundings does not
        // inflate the fitted model).
        let c = [[0.0, 0.0], [7.0, 1.0], [2.0, 5.0]];
        let s = Structure {
            nugget: 0.0,
            scale: 1.0,
            exponent: 1.999_999_999,
        };
        let own = [0.0; 3];
        let m = Uncertainty {
            structure: s,
            coverage: 1.0,
            max_distance: 1e9,
            vertex: &own,
        };
        let tm = TriangleModel::new(&c, [0, 1, 2], &m);
        for q in [[3.0, 2.0], [1.0, 1.0], [4.5, 2.5]] {
            let (_, variance) = tm.at(q, &s);
            assert!(variance < 1e-6, "{q:?}: {variance}");
        }
    }

    proptest! {
        #[test]
        fn distance_transform_matches_brute_force(
            nx in 1usize..24,
            ny in 1usize..24,
            sites in prop::collection::vec((0.0..1.0f64, 0.0..1.0f64), 0..12),
            threads in 1usize..4,
        ) {
            let spec = GridSpec { x0: 0.0, y_top: ny as f64, cell: 1.0, nx, ny };
            let vertices: Vec<[f64; 2]> =
                sites.iter().map(|&(u, v)| [u * nx as f64, v * ny as f64]).collect();
            let measured = vec![true; vertices.len()];
            let got = distance_transform(&sounding_cells(&vertices, &measured, &spec), &spec,
                threads);
            let want = brute_distance2(&vertices, &measured, spec);
            for (g, w) in got.iter().zip(&want) {
                prop_assert_eq!(f64::from(*g), *w);
            }
        }

        #[test]
        fn uncertainty_bands_match_the_direct_evaluation(
            (vertices, triangles, z) in jittered_mesh(),
            threads in 1usize..4,
            measured_mod in 1usize..5,
            cell in prop::sample::select(vec![0.0625, 0.125, 0.3]),
            model in (0.0..0.1f64, 0.0..0.1f64, prop::sample::select(vec![0.5, 1.0, 1.7, 2.5, 3.5]),
                      1.5..2.5f64, 0.5..4.0f64),
        ) {
            let spec = GridSpec {
                x0: -0.5,
                y_top: 6.5,
                cell,
                nx: (7.0 / cell) as usize,
                ny: (7.0 / cell) as usize,
            };
            let measured: Vec<bool> =
                (0..vertices.len()).map(|v| v % measured_mod == 1).collect();
            let own: Vec<f64> = (0..vertices.len()).map(|v| 0.1 + 0.05 * (v % 7) as f64).collect();
            let model = Uncertainty {
                structure: Structure { nugget: model.0, scale: model.1, exponent: model.2 },
                coverage: model.3,
                max_distance: model.4,
                vertex: &own,
            };
            let kernel: Raster<f32> =
                grid_tin_with(&vertices, &triangles, &z, &measured, spec, Outputs::KERNEL, 1);
            let all = Outputs { uncertainty: Some(model), flag: true, ..Outputs::KERNEL };
            let r: Raster<f32> =
                grid_tin_with(&vertices, &triangles, &z, &measured, spec, all, threads);
            let products = Outputs { triangle: false, measured_distance: false, ..all };
            let lean: Raster<f32> =
                grid_tin_with(&vertices, &triangles, &z, &measured, spec, products, threads);
            prop_assert_eq!(&r.triangle, &kernel.triangle);
            let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            prop_assert_eq!(bits(&r.values), bits(&kernel.values));
            prop_assert_eq!(bits(&lean.values), bits(&kernel.values));
            prop_assert_eq!(bits(&lean.uncertainty), bits(&r.uncertainty));
            prop_assert_eq!(bits(&lean.interpolation_uncertainty),
                bits(&r.interpolation_uncertainty));
            prop_assert_eq!(&lean.flag, &r.flag);
            let d2 = brute_distance2(&vertices, &measured, spec);
            for (k, &r2) in d2.iter().enumerate() {
                let Ok(t) = usize::try_from(r.triangle[k]) else {
                    prop_assert_eq!(r.flag[k], FLAG_NODATA);
                    prop_assert!(r.uncertainty[k].is_nan());
                    continue;
                };
                // Infinite when there is no sounding: beyond any distance.
                let extrapolated = r2 * cell * cell > model.max_distance.powi(2);
                let want_flag = if r2 <= 2.0 {
                    FLAG_MEASURED
                } else if extrapolated {
                    FLAG_EXTRAPOLATED
                } else {
                    FLAG_INTERPOLATED
                };
                prop_assert_eq!(r.flag[k], want_flag);
                if extrapolated {
                    prop_assert!(r.uncertainty[k].is_nan());
                    prop_assert!(r.interpolation_uncertainty[k].is_nan());
                    continue;
                }
                let q = [spec.centre_x(k % spec.nx), spec.centre_y(k / spec.nx)];
                let (total, interp) = reference_uncertainty(&vertices, triangles[t], q, &model);
                let close = |a: f32, b: f64| (f64::from(a) - b).abs() <= 1e-5 * (1.0 + b.abs());
                prop_assert!(close(r.uncertainty[k], total), "{} vs {}", r.uncertainty[k], total);
                prop_assert!(close(r.interpolation_uncertainty[k], interp),
                    "{} vs {}", r.interpolation_uncertainty[k], interp);
            }
        }

        #[test]
        fn matches_brute_force(
            (vertices, triangles, z) in jittered_mesh(),
            threads in 1usize..4,
            shift in (0i32..4, 0i32..4),
        ) {
            let cell = 0.125;
            let spec = GridSpec {
                x0: -0.5 - f64::from(shift.0) / 16.0,
                y_top: 6.5 + f64::from(shift.1) / 16.0,
                cell,
                nx: 60,
                ny: 60,
            };
            let measured: Vec<bool> = (0..vertices.len()).map(|v| v % 3 == 0).collect();
            let r: Raster<f64> = grid_tin(&vertices, &triangles, &z, &measured, spec, threads);
            for j in 0..spec.ny {
                for i in 0..spec.nx {
                    let q = [spec.centre_x(i), spec.centre_y(j)];
                    let k = j * spec.nx + i;
                    let holders: Vec<usize> = (0..triangles.len())
                        .filter(|&t| in_closed(triangles[t].map(|v| vertices[v as usize]), q))
                        .collect();
                    // NaN exactly outside the union of the (closed) triangles.
                    prop_assert_eq!(holders.is_empty(), r.triangle[k] == -1, "cell {:?}", q);
                    prop_assert_eq!(r.values[k].is_nan(), holders.is_empty());
                    let Ok(t) = usize::try_from(r.triangle[k]) else { continue };
                    prop_assert!(holders.contains(&t));
                    let tri = triangles[t];
                    let c = tri.map(|v| vertices[v as usize]);
                    if let Some(&v) = tri.iter().find(|&&v| vertices[v as usize] == q) {
                        prop_assert_eq!(r.values[k].to_bits(), z[v as usize].to_bits());
                    } else {
                        let want = barycentric(c, tri.map(|v| z[v as usize]), q);
                        prop_assert!((r.values[k] - want).abs() <= 1e-9 * (1.0 + want.abs()),
                            "cell {:?}: {} vs {}", q, r.values[k], want);
                    }
                }
            }
        }

        #[test]
        fn interior_ownership_follows_the_pushed_point(
            (vertices, triangles, z) in jittered_mesh(),
        ) {
            // Away from the boundary, a centre goes to the triangle that strictly holds it
            // pushed a small step east and a much smaller step north.
            let spec = GridSpec { x0: -0.5, y_top: 6.5, cell: 0.125, nx: 60, ny: 60 };
            let m = vec![true; vertices.len()];
            let r: Raster<f64> = grid_tin(&vertices, &triangles, &z, &m, spec, 1);
            let key = |a: u32, b: u32| (a.min(b), a.max(b));
            let edges: Vec<(u32, u32)> = triangles
                .iter()
                .flat_map(|t| (0..3).map(move |k| key(t[k], t[(k + 1) % 3])))
                .collect();
            let boundary: Vec<(u32, u32)> = edges
                .iter()
                .copied()
                .filter(|e| edges.iter().filter(|&f| f == e).count() == 1)
                .collect();
            let on_boundary = |q: [f64; 2]| {
                boundary.iter().any(|&(a, b)| {
                    let (pa, pb) = (vertices[a as usize], vertices[b as usize]);
                    orient2d(pa, pb, q) == 0.0
                        && q[0] >= pa[0].min(pb[0]) && q[0] <= pa[0].max(pb[0])
                        && q[1] >= pa[1].min(pb[1]) && q[1] <= pa[1].max(pb[1])
                })
            };
            for j in 0..spec.ny {
                for i in 0..spec.nx {
                    let q = [spec.centre_x(i), spec.centre_y(j)];
                    if on_boundary(q) {
                        continue;
                    }
                    let pushed = [q[0] + 1e-7, q[1] + 1e-13];
                    let strict: Vec<usize> = (0..triangles.len())
                        .filter(|&t| {
                            let c = triangles[t].map(|v| vertices[v as usize]);
                            (0..3).all(|e| orient2d(c[e], c[(e + 1) % 3], pushed) > 0.0)
                        })
                        .collect();
                    let want = strict.first().map_or(-1, |&t| t as i32);
                    prop_assert_eq!(r.triangle[j * spec.nx + i], want, "{:?}", q);
                }
            }
        }
    }
}
