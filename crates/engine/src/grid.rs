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
//! Distance to the nearest measured vertex. For each owned centre, the plan distance to the
//! nearest measured vertex (a sounding) among the owning triangle's corners. A triangle with
//! no measured corner (a sliver between coastline and breakline vertices, say) looks one step
//! further: at the vertex opposite each of its edges in the neighbouring triangle. If none
//! of those is measured either, the distance is NaN and the caller decides.
//!
//! Uncertainty and flag (optional bands, see [`Outputs`]), in the same pass and in f32, the
//! operations in the order `tin_refine/products/grid.py` documents them (so they match a
//! numpy evaluation of the same formulas bit for bit, up to `hypot`):
//!
//! ```text
//!   U = sqrt(a² + (b·d)² + I²),  d = max(−value, 0),  I = α·ρ·min(1, r/L) + β·r
//! ```
//!
//! with `ρ` the owning triangle's depth range and `L` its longest edge (per-triangle
//! constants, computed once), `r` the distance above (`L` where that is NaN). The flag is 1
//! (measured-adjacent) where `r ≤ cell` or a measured vertex lies in the cell's square (west
//! and north edges included: column `floor((x − x0)/cell)`, row `floor((y_top − y)/cell)`),
//! 2 (interpolated) in any other owned cell, 0 where no triangle owns the centre.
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

const EMPTY: u32 = u32::MAX;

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

/// Parameters of the uncertainty band (see the module notes): the IHO S-44 coefficients
/// `a` (metres) and `b`, and the interpolation term's `alpha` and `beta` (per metre).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Uncertainty {
    pub a: f64,
    pub b: f64,
    pub alpha: f64,
    pub beta: f64,
}

/// Which bands besides `values` [`grid_tin_with`] fills; the others stay empty vectors.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Outputs {
    pub triangle: bool,
    pub measured_distance: bool,
    pub uncertainty: Option<Uncertainty>,
    pub flag: bool,
}

impl Outputs {
    /// `values`, `triangle` and `measured_distance`: what [`grid_tin`] returns.
    pub const KERNEL: Outputs = Outputs {
        triangle: true,
        measured_distance: true,
        uncertainty: None,
        flag: false,
    };

    fn needs_distance(&self) -> bool {
        self.measured_distance || self.uncertainty.is_some() || self.flag
    }
}

/// Flag band values.
pub const FLAG_NODATA: u8 = 0;
pub const FLAG_MEASURED: u8 = 1;
pub const FLAG_INTERPOLATED: u8 = 2;

/// The rasters of [`grid_tin_with`], each `ny × nx` in row-major order (row 0 at the top);
/// a band not asked for in [`Outputs`] is an empty vector.
#[derive(Debug, Clone)]
pub struct Raster<T> {
    /// Interpolated Z; NaN where no triangle owns the centre.
    pub values: Vec<T>,
    /// The owning triangle, -1 where none (i32 so that numpy gets -1 without a copy).
    pub triangle: Vec<i32>,
    /// Plan distance to the nearest measured vertex (see the module notes); NaN where
    /// there is no owner or no measured vertex near it.
    pub measured_distance: Vec<f32>,
    /// 95 % uncertainty (see the module notes); NaN where there is no owner.
    pub uncertainty: Vec<f32>,
    /// [`FLAG_MEASURED`], [`FLAG_INTERPOLATED`] or [`FLAG_NODATA`].
    pub flag: Vec<u8>,
}

/// One triangle made ready for scanning: corners counter-clockwise, which of its edges own
/// the points of their line, and the measured vertices its distances are taken to.
#[derive(Debug, Clone, Copy)]
struct Prepared {
    /// Vertex ids, counter-clockwise; edge `k` runs from `v[k]` to `v[(k + 1) % 3]`.
    v: [u32; 3],
    /// Bit `k` set: a centre on edge `k`'s line (and inside the other two) is inside.
    owns: u8,
    /// Up to three measured vertices (`EMPTY` for none).
    near: [u32; 3],
}

/// Per-triangle constants of the uncertainty band: `alpha·ρ` and `L` (f32, as numpy had them).
#[derive(Debug, Clone, Copy)]
struct Terms {
    alpha_range: f32,
    longest: f32,
}

/// The uncertainty band's coefficients in f32.
#[derive(Debug, Clone, Copy)]
struct Coefficients {
    a2: f32,
    b: f32,
    beta: f32,
}

/// Read-only inputs shared by the workers.
struct Scan<'a> {
    spec: GridSpec,
    vertices: &'a [[f64; 2]],
    z: &'a [f64],
    prepared: &'a [Prepared],
    /// Per triangle, when the uncertainty band is asked for (else empty).
    terms: &'a [Terms],
    coefficients: Option<Coefficients>,
    needs_distance: bool,
    /// The cell size in f32 (the flag's `r ≤ cell`).
    cell32: f32,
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
/// If `z` or `measured` differ in length from `vertices`, a triangle refers to a missing
/// vertex, there are `i32::MAX` triangles or more, or `nx * ny` overflows `usize`.
pub fn grid_tin_with<T: Sample>(
    vertices: &[[f64; 2]],
    triangles: &[[u32; 3]],
    z: &[f64],
    measured: &[bool],
    spec: GridSpec,
    outputs: Outputs,
    threads: usize,
) -> Raster<T> {
    assert_eq!(z.len(), vertices.len(), "one z per vertex");
    assert_eq!(
        measured.len(),
        vertices.len(),
        "one measured flag per vertex"
    );
    assert!(triangles.len() < i32::MAX as usize, "too many triangles");
    let cells = spec.nx.checked_mul(spec.ny).expect("grid size overflows");
    let band = |asked: bool| if asked { cells } else { 0 };
    let mut raster = Raster {
        values: vec![T::NAN; cells],
        triangle: vec![-1; band(outputs.triangle)],
        measured_distance: vec![f32::NAN; band(outputs.measured_distance)],
        uncertainty: vec![f32::NAN; band(outputs.uncertainty.is_some())],
        flag: vec![FLAG_NODATA; band(outputs.flag)],
    };
    if cells == 0 || triangles.is_empty() {
        return raster;
    }
    let (prepared, terms) = prepare(
        vertices,
        triangles,
        z,
        measured,
        outputs.uncertainty.map(|m| m.alpha as f32),
    );
    let threads = worker_count(threads);
    // Bands of 32 rows: small enough that a west-to-east sweep keeps the band's rows in
    // cache, large enough that few triangles straddle two bands.
    let band_rows = 32.min(spec.ny).max(1);
    let n_bands = spec.ny.div_ceil(band_rows);
    let bands = bucket_by_band(vertices, &prepared, &spec, band_rows);
    let soundings = if outputs.flag {
        soundings_by_band(vertices, measured, &spec, band_rows)
    } else {
        Buckets::empty(n_bands)
    };
    let scan = Scan {
        spec,
        vertices,
        z,
        prepared: &prepared,
        terms: &terms,
        coefficients: outputs.uncertainty.map(|m| Coefficients {
            a2: (m.a as f32) * (m.a as f32),
            b: m.b as f32,
            beta: m.beta as f32,
        }),
        needs_distance: outputs.needs_distance(),
        cell32: spec.cell as f32,
    };
    let band_cells = band_rows * spec.nx;
    let jobs: Vec<_> = raster
        .values
        .chunks_mut(band_cells)
        .zip(split(&mut raster.triangle, band_cells, n_bands))
        .zip(split(&mut raster.measured_distance, band_cells, n_bands))
        .zip(split(&mut raster.uncertainty, band_cells, n_bands))
        .zip(split(&mut raster.flag, band_cells, n_bands))
        .enumerate()
        .map(
            |(b, ((((values, owner), distance), uncertainty), flag))| BandJob {
                b,
                values,
                owner,
                distance,
                uncertainty,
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
                flag: job.flag,
            };
            for t in scan.west_to_east(bands.of(job.b)) {
                scan.triangle(t, &mut out);
            }
            if let Some(flag) = out.flag.as_deref_mut() {
                let first = out.row0 * spec.nx;
                for &cell in soundings.of(job.b) {
                    let f = &mut flag[cell - first];
                    if *f != FLAG_NODATA {
                        *f = FLAG_MEASURED;
                    }
                }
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

/// A triangle's `alpha·ρ` and `L` in f32, from f64 differences. `L` is the `hypot` of the
/// edge with the largest squared length (one `hypot` instead of three; the same edge unless
/// two lengths agree to rounding, and then so do their `hypot`s).
#[inline]
fn terms_of(c: &[[f64; 2]; 3], z: [f64; 3], alpha: f32) -> Terms {
    let range = z[0].max(z[1]).max(z[2]) - z[0].min(z[1]).min(z[2]);
    let edges = [0, 1, 2].map(|k| [c[(k + 1) % 3][0] - c[k][0], c[(k + 1) % 3][1] - c[k][1]]);
    let squared = edges.map(|e| e[0] * e[0] + e[1] * e[1]);
    let k = if squared[0] >= squared[1] { 0 } else { 1 };
    let k = if squared[2] > squared[k] { 2 } else { k };
    Terms {
        alpha_range: alpha * range as f32,
        longest: edges[k][0].hypot(edges[k][1]) as f32,
    }
}

/// The cells (row-major index) holding a measured vertex, grouped by band of rows.
fn soundings_by_band(
    vertices: &[[f64; 2]],
    measured: &[bool],
    spec: &GridSpec,
    band_rows: usize,
) -> Buckets<usize> {
    let n_bands = spec.ny.div_ceil(band_rows);
    let cells: Vec<(usize, usize)> = vertices
        .iter()
        .zip(measured)
        .filter(|&(_, &m)| m)
        .filter_map(|(p, _)| {
            let col = ((p[0] - spec.x0) / spec.cell).floor();
            let row = ((spec.y_top - p[1]) / spec.cell).floor();
            let inside = col >= 0.0 && col < spec.nx as f64 && row >= 0.0 && row < spec.ny as f64;
            inside.then(|| {
                let (col, row) = (col as usize, row as usize);
                (row / band_rows, row * spec.nx + col)
            })
        })
        .collect();
    let mut start = vec![0u32; n_bands + 1];
    for &(b, _) in &cells {
        start[b + 1] += 1;
    }
    for b in 0..n_bands {
        start[b + 1] += start[b];
    }
    let mut fill = start.clone();
    let mut items = vec![0usize; cells.len()];
    for &(b, cell) in &cells {
        items[fill[b] as usize] = cell;
        fill[b] += 1;
    }
    Buckets { start, items }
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

/// Per triangle: counter-clockwise corners, edge ownership and measured vertices, and with
/// `alpha` the uncertainty band's constants (else an empty vector).
/// Degenerate triangles get `owns = 0` and are never scanned (see `is_degenerate`).
fn prepare(
    vertices: &[[f64; 2]],
    triangles: &[[u32; 3]],
    z: &[f64],
    measured: &[bool],
    alpha: Option<f32>,
) -> (Vec<Prepared>, Vec<Terms>) {
    let mut terms = Vec::with_capacity(if alpha.is_some() { triangles.len() } else { 0 });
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
            let corners = tri.map(|v| vertices[v as usize]);
            if let Some(alpha) = alpha {
                terms.push(terms_of(&corners, tri.map(|v| z[v as usize]), alpha));
            }
            let [a, b, c] = corners;
            let s = orient2d(a, b, c);
            let v = if s < 0.0 {
                [tri[0], tri[2], tri[1]]
            } else {
                *tri
            };
            Prepared {
                v,
                owns: if s != 0.0 && !s.is_nan() { 0b1000 } else { 0 },
                near: [EMPTY; 3],
            }
        })
        .collect();
    let adjacency = Adjacency::new(vertices.len(), &prepared);
    for (t, slot) in prepared.iter_mut().enumerate() {
        if !is_degenerate(slot) {
            finish(t, slot, vertices, measured, &adjacency);
        }
    }
    (prepared, terms)
}

/// Edge ownership (the tie rule of the module notes) and the measured vertices of `slot`.
fn finish(
    t: usize,
    slot: &mut Prepared,
    vertices: &[[f64; 2]],
    measured: &[bool],
    adjacency: &Adjacency,
) {
    let mut owns = 0b1000u8;
    for k in 0..3 {
        let (a, b) = (
            vertices[slot.v[k] as usize],
            vertices[slot.v[(k + 1) % 3] as usize],
        );
        let pushed_inside = b[1] < a[1] || (b[1] == a[1] && b[0] > a[0]);
        if pushed_inside || adjacency.is_boundary(t, k) {
            owns |= 1 << k;
        }
    }
    slot.owns = owns;
    let has_own = slot.v.iter().any(|&v| measured[v as usize]);
    let mut n = 0;
    for k in 0..3 {
        let candidate = if has_own {
            Some(slot.v[k])
        } else {
            adjacency.opposite(t, k)
        };
        if let Some(v) = candidate.filter(|&v| measured[v as usize]) {
            slot.near[n] = v;
            n += 1;
        }
    }
}

#[inline]
fn is_degenerate(p: &Prepared) -> bool {
    p.owns & 0b1000 == 0
}

/// Edge adjacency of the non-degenerate triangles: for each directed edge (triangle `t`,
/// edge `k`), how many triangles share it and the vertex opposite it across the edge.
/// Half-edges are grouped by their lower vertex with a counting sort (linear time), then
/// matched on the higher one inside each small group.
struct Adjacency {
    /// Per half-edge `3t + k`: the number of half-edges on the same undirected edge.
    multiplicity: Vec<u8>,
    /// Per half-edge: the opposite vertex in the other triangle when exactly two share it.
    across: Vec<u32>,
}

impl Adjacency {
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
        let mut across = vec![EMPTY; halves];
        for v in 0..n_vertices {
            let group = &mut grouped[start[v] as usize..start[v + 1] as usize];
            group.sort_unstable();
            for run in group.chunk_by(|a, b| a.0 == b.0) {
                for &(_, h) in run {
                    multiplicity[h as usize] = run.len().min(255) as u8;
                }
                if let [(_, g), (_, h)] = *run {
                    let opposite = |x: u32| prepared[x as usize / 3].v[(x as usize % 3 + 2) % 3];
                    across[g as usize] = opposite(h);
                    across[h as usize] = opposite(g);
                }
            }
        }
        Adjacency {
            multiplicity,
            across,
        }
    }

    fn is_boundary(&self, t: usize, k: usize) -> bool {
        self.multiplicity[3 * t + k] == 1
    }

    fn opposite(&self, t: usize, k: usize) -> Option<u32> {
        Some(self.across[3 * t + k]).filter(|&v| v != EMPTY)
    }
}

/// Items per band of rows, in increasing order (compressed rows): triangle ids, or the
/// cells that hold a sounding.
struct Buckets<I = u32> {
    start: Vec<u32>,
    items: Vec<I>,
}

impl<I> Buckets<I> {
    fn of(&self, band: usize) -> &[I] {
        &self.items[self.start[band] as usize..self.start[band + 1] as usize]
    }

    fn empty(n_bands: usize) -> Self {
        Buckets {
            start: vec![0; n_bands + 1],
            items: Vec::new(),
        }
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
        let band_end = out.row0 + out.values.len() / spec.nx;
        for j in j0.max(out.row0)..=j1.min(band_end - 1) {
            self.row(t, &c, &plane, j, out);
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
            if !self.needs_distance {
                continue;
            }
            let r = self.measured_distance(p, q);
            if let Some(distance) = out.distance.as_deref_mut() {
                distance[cell] = r;
            }
            if let Some(flag) = out.flag.as_deref_mut() {
                // NaN (no measured vertex near) compares false: interpolated.
                flag[cell] = if r <= self.cell32 {
                    FLAG_MEASURED
                } else {
                    FLAG_INTERPOLATED
                };
            }
            if let (Some(u), Some(k)) = (out.uncertainty.as_deref_mut(), self.coefficients) {
                u[cell] = uncertainty(k, self.terms[t as usize], value as f32, r);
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

    #[inline]
    fn measured_distance(&self, p: &Prepared, q: [f64; 2]) -> f32 {
        // Squared distances and one square root: `hypot` per corner cost more than the
        // three exact orientations.
        let mut best = f64::INFINITY;
        for &v in p.near.iter().filter(|&&v| v != EMPTY) {
            let m = self.vertices[v as usize];
            let (dx, dy) = (m[0] - q[0], m[1] - q[1]);
            best = best.min(dx * dx + dy * dy);
        }
        if best.is_finite() {
            best.sqrt() as f32
        } else {
            f32::NAN
        }
    }
}

/// The 95 % uncertainty of the module notes at a cell of elevation `value` and distance `r`
/// (NaN: no measured vertex near, `r = L`), in f32 and in the order numpy evaluated it.
#[inline]
fn uncertainty(k: Coefficients, terms: Terms, value: f32, r: f32) -> f32 {
    let r = if r.is_nan() { terms.longest } else { r };
    let reach = (r / terms.longest.max(1e-30)).min(1.0);
    let interp = terms.alpha_range * reach + k.beta * r;
    let depth = (-value).max(0.0);
    let bd = k.b * depth;
    let tvu2 = k.a2 + bd * bd;
    (tvu2 + interp * interp).sqrt()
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
    fn distance_falls_back_to_neighbours_then_nan() {
        // Two triangles sharing edge 1-2; only vertex 3 (across it from vertex 0) is measured.
        let vertices = [[0.0, 0.0], [4.0, 0.0], [0.0, 4.0], [4.0, 4.0], [9.0, 9.0]];
        let triangles = [[0, 1, 2], [1, 3, 2]];
        let z = [0.0; 5];
        let spec = GridSpec {
            x0: 0.0,
            y_top: 4.0,
            cell: 1.0,
            nx: 4,
            ny: 4,
        };
        let measured = [false, false, false, true, false];
        let r: Raster<f64> = grid_tin(&vertices, &triangles, &z, &measured, spec, 1);
        for j in 0..4 {
            for i in 0..4 {
                let q = [spec.centre_x(i), spec.centre_y(j)];
                let want = (4.0 - q[0]).hypot(4.0 - q[1]) as f32;
                assert_eq!(r.measured_distance[j * 4 + i], want);
            }
        }
        let none = [false; 5];
        let r: Raster<f64> = grid_tin(&vertices, &triangles, &z, &none, spec, 1);
        assert!(r.measured_distance.iter().all(|d| d.is_nan()));
        assert!(r.triangle.iter().all(|&t| t >= 0));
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

    /// The uncertainty and flag of the module notes from the kernel bands, evaluated
    /// separately (as the numpy implementation did).
    fn reference_bands(
        vertices: &[[f64; 2]],
        triangles: &[[u32; 3]],
        z: &[f64],
        measured: &[bool],
        spec: GridSpec,
        model: Uncertainty,
        kernel: &Raster<f32>,
    ) -> (Vec<f32>, Vec<u8>) {
        let cells = spec.len();
        let (mut u, mut f) = (vec![f32::NAN; cells], vec![FLAG_NODATA; cells]);
        for k in 0..cells {
            let Ok(t) = usize::try_from(kernel.triangle[k]) else {
                continue;
            };
            let tri = triangles[t];
            let zs = tri.map(|v| z[v as usize]);
            let range = (zs.iter().copied().fold(f64::MIN, f64::max)
                - zs.iter().copied().fold(f64::MAX, f64::min)) as f32;
            let c = tri.map(|v| vertices[v as usize]);
            let longest = (0..3)
                .map(|e| (c[(e + 1) % 3][0] - c[e][0]).hypot(c[(e + 1) % 3][1] - c[e][1]))
                .fold(0.0, f64::max) as f32;
            let d = kernel.measured_distance[k];
            let r = if d.is_nan() { longest } else { d };
            let reach = (r / longest.max(1e-30)).min(1.0);
            let interp = model.alpha as f32 * range * reach + model.beta as f32 * r;
            let depth = (-kernel.values[k]).max(0.0);
            let tvu2 = (model.a as f32).powi(2) + (model.b as f32 * depth).powi(2);
            u[k] = (tvu2 + interp * interp).sqrt();
            f[k] = if d <= spec.cell as f32 {
                FLAG_MEASURED
            } else {
                FLAG_INTERPOLATED
            };
        }
        for (p, _) in vertices.iter().zip(measured).filter(|(_, &m)| m) {
            let col = ((p[0] - spec.x0) / spec.cell).floor();
            let row = ((spec.y_top - p[1]) / spec.cell).floor();
            if col >= 0.0 && row >= 0.0 && col < spec.nx as f64 && row < spec.ny as f64 {
                let k = row as usize * spec.nx + col as usize;
                if f[k] != FLAG_NODATA {
                    f[k] = FLAG_MEASURED;
                }
            }
        }
        (u, f)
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
        assert!(r.uncertainty.is_empty());
        assert!(r.flag.iter().all(|&f| f != FLAG_NODATA));
        // Every vertex is measured, cells are a quarter of a square: r <= cell only near them.
        assert!(r.flag.contains(&FLAG_INTERPOLATED));
        let all = Outputs {
            uncertainty: Some(Uncertainty {
                a: 0.5,
                b: 0.013,
                alpha: 0.5,
                beta: 0.01,
            }),
            flag: true,
            ..Outputs::KERNEL
        };
        let r: Raster<f32> = grid_tin_with(&[], &[], &[], &[], spec, all, 1);
        assert!(r.uncertainty.iter().all(|u| u.is_nan()));
        assert!(r.flag.iter().all(|&f| f == FLAG_NODATA));
    }

    proptest! {
        #[test]
        fn uncertainty_and_flag_match_the_separate_evaluation(
            (vertices, triangles, z) in jittered_mesh(),
            threads in 1usize..4,
            measured_mod in 1usize..5,
            cell in prop::sample::select(vec![0.0625, 0.125, 0.3]),
            model in (0.0..1.0f64, 0.0..0.05f64, 0.0..1.0f64, 0.0..0.1f64),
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
            let model = Uncertainty { a: model.0, b: model.1, alpha: model.2, beta: model.3 };
            let kernel: Raster<f32> =
                grid_tin_with(&vertices, &triangles, &z, &measured, spec, Outputs::KERNEL, 1);
            let all = Outputs { uncertainty: Some(model), flag: true, ..Outputs::KERNEL };
            let r: Raster<f32> =
                grid_tin_with(&vertices, &triangles, &z, &measured, spec, all, threads);
            let products = Outputs { triangle: false, measured_distance: false, ..all };
            let lean: Raster<f32> =
                grid_tin_with(&vertices, &triangles, &z, &measured, spec, products, threads);
            let (u, f) =
                reference_bands(&vertices, &triangles, &z, &measured, spec, model, &kernel);
            prop_assert_eq!(&r.triangle, &kernel.triangle);
            let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            prop_assert_eq!(bits(&r.values), bits(&kernel.values));
            prop_assert_eq!(bits(&lean.values), bits(&kernel.values));
            prop_assert_eq!(bits(&r.uncertainty), bits(&u));
            prop_assert_eq!(bits(&lean.uncertainty), bits(&u));
            prop_assert_eq!(&r.flag, &f);
            prop_assert_eq!(&lean.flag, &f);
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
