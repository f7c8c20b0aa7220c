//! Bulk rows for a GeoPackage whose schema GDAL made: fills empty feature tables (and
//! their R-tree spatial index) at SQLite's own insert speed, several times faster than
//! GDAL's feature-by-feature writer for millions of triangles
//! (benchmarks/results/gpkg_write_benchmark.md).
//!
//! The caller (tin_refine/io/gpkg.py) lets GDAL create every table, the CRS, metadata and
//! the spatial index with no rows, then calls [`fill`], which in one transaction:
//!
//! * reads each layer's geometry column, type and `srs_id` from `gpkg_geometry_columns`
//!   and checks that the table is empty and has the named columns with GDAL's types;
//! * sets aside the table's triggers (GDAL's feature-count triggers and the R-tree
//!   triggers, which call GDAL's SQL functions `ST_MinX`, ... unknown to plain SQLite) and
//!   puts them back, byte for byte as read from `sqlite_master`, at the end;
//! * inserts the rows, `fid` 1, 2, ... numbered by SQLite (many rows per statement), and
//!   geometry blobs byte for byte as GDAL writes them ([`blob`]), encoded (with the
//!   triangles' [`figures`]) on a second thread while SQLite inserts, then packs the
//!   R-tree from the features' boxes ([`rtree`]) instead of inserting into it row by row;
//! * sets `gpkg_contents` extent and `last_change` and `gpkg_ogr_contents.feature_count`
//!   to what GDAL would have written.
//!
//! The file is rewritten with 64 KiB pages first (it holds only the schema then).
//! Geometries are made from one vertex array: points (every vertex), triangles or
//! segments (rows of vertex indices). No journal while loading: the file is a temporary
//! one that the caller deletes if anything fails.

pub mod blob;
pub mod figures;
pub mod rtree;

use std::fmt;
use std::path::Path;
use std::sync::mpsc::sync_channel;
use std::time::Instant;

pub use figures::Figure;

use rusqlite::{params, Connection, OptionalExtension};

/// What went wrong, with the table it concerns.
#[derive(Debug)]
pub enum Error {
    Sqlite(rusqlite::Error),
    Schema(String),
    Input(String),
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Error::Sqlite(e) => write!(f, "SQLite: {e}"),
            Error::Schema(m) | Error::Input(m) => f.write_str(m),
        }
    }
}

impl std::error::Error for Error {}

impl From<rusqlite::Error> for Error {
    fn from(e: rusqlite::Error) -> Error {
        Error::Sqlite(e)
    }
}

pub type Result<T> = std::result::Result<T, Error>;

/// The shared vertices: plan coordinates and Z.
#[derive(Clone, Copy)]
pub struct Vertices<'a> {
    pub xy: &'a [[f64; 2]],
    pub z: &'a [f64],
}

impl Vertices<'_> {
    fn xyz(&self, v: u32) -> [f64; 3] {
        let [x, y] = self.xy[v as usize];
        [x, y, self.z[v as usize]]
    }
}

/// A layer's geometries, one per row.
#[derive(Clone, Copy)]
pub enum Geometry<'a> {
    /// PointZ of every vertex, in order.
    Points,
    /// PolygonZ `a b c a` of every row of vertex indices.
    Triangles(&'a [[u32; 3]]),
    /// LineStringZ `a b` of every row of vertex indices.
    Segments(&'a [[u32; 2]]),
}

/// A field column, one value per row.
#[derive(Clone, Copy)]
pub enum Column<'a> {
    /// A `REAL` column (NaN is stored as NULL, as GDAL does).
    Real(&'a [f64]),
    /// A `TEXT` column: `names[codes[i]]`.
    Text {
        codes: &'a [u8],
        names: &'a [String],
    },
    /// A `REAL` figure of each triangle ([`figures`]), computed while the rows are
    /// encoded; triangle layers only.
    Figure(Figure),
}

impl Column<'_> {
    /// Values the column brings, `None` for one computed per row.
    fn len(&self) -> Option<usize> {
        match self {
            Column::Real(v) => Some(v.len()),
            Column::Text { codes, .. } => Some(codes.len()),
            Column::Figure(_) => None,
        }
    }

    fn sql_type(&self) -> &'static str {
        match self {
            Column::Real(_) | Column::Figure(_) => "REAL",
            Column::Text { .. } => "TEXT",
        }
    }
}

/// One feature table to fill.
pub struct Layer<'a> {
    pub table: &'a str,
    pub geometry: Geometry<'a>,
    pub columns: Vec<(&'a str, Column<'a>)>,
}

/// What [`fill`] did to one layer.
#[derive(Debug, Clone, PartialEq)]
pub struct Filled {
    pub table: String,
    pub rows: usize,
    pub spatial_index: bool,
    /// Seconds spent inserting the rows, and storing the R-tree (with any wait for its
    /// packing, which runs beside the next layers' rows).
    pub rows_seconds: f64,
    pub index_seconds: f64,
}

fn quote(name: &str) -> String {
    format!("\"{}\"", name.replace('"', "\"\""))
}

/// What GDAL made for one layer.
struct Target {
    geom_column: String,
    srs_id: i32,
    rtree: Option<String>,
    triggers: Vec<(String, String)>,
}

fn rows(layer: &Layer, vertices: &Vertices) -> usize {
    match layer.geometry {
        Geometry::Points => vertices.xy.len(),
        Geometry::Triangles(t) => t.len(),
        Geometry::Segments(s) => s.len(),
    }
}

fn check_input(layer: &Layer, vertices: &Vertices) -> Result<()> {
    let table = layer.table;
    let bad = |m: String| Err(Error::Input(format!("{table}: {m}")));
    let n = vertices.xy.len();
    if vertices.z.len() != n {
        return bad(format!("{n} vertices but {} Z values", vertices.z.len()));
    }
    fn out_of_range<const K: usize>(rows: &[[u32; K]], n: usize) -> Option<(usize, u32)> {
        rows.iter()
            .enumerate()
            .find_map(|(i, r)| r.iter().find(|&&v| v as usize >= n).map(|&v| (i, v)))
    }
    let found = match layer.geometry {
        Geometry::Points => None,
        Geometry::Triangles(t) => out_of_range(t, n),
        Geometry::Segments(s) => out_of_range(s, n),
    };
    if let Some((i, v)) = found {
        return bad(format!("row {i} refers to vertex {v} of {n}"));
    }
    let count = rows(layer, vertices);
    for (name, column) in &layer.columns {
        match (column.len(), layer.geometry) {
            (Some(len), _) if len != count => {
                return bad(format!("{count} geometries but {len} values of {name}"));
            }
            (None, Geometry::Points | Geometry::Segments(_)) => {
                return bad(format!("{name}: triangle figures need triangles"));
            }
            _ => {}
        }
        if let Column::Text { codes, names } = column {
            if let Some(i) = codes.iter().position(|&c| c as usize >= names.len()) {
                return bad(format!(
                    "{name} {i}: code {} of {} names",
                    codes[i],
                    names.len()
                ));
            }
        }
    }
    Ok(())
}

fn inspect(conn: &Connection, layer: &Layer) -> Result<Target> {
    let table = layer.table;
    let schema = |m: String| Error::Schema(format!("{table}: {m}"));
    let (geom_column, type_name, srs_id): (String, String, i32) = conn
        .query_row(
            "SELECT column_name, geometry_type_name, srs_id FROM gpkg_geometry_columns \
             WHERE lower(table_name) = lower(?1)",
            [table],
            |r| Ok((r.get(0)?, r.get(1)?, r.get(2)?)),
        )
        .optional()?
        .ok_or_else(|| schema("not a feature table of this GeoPackage".into()))?;
    let expected = match layer.geometry {
        Geometry::Points => "POINT",
        Geometry::Triangles(_) => "POLYGON",
        Geometry::Segments(_) => "LINESTRING",
    };
    if !type_name.eq_ignore_ascii_case(expected) {
        return Err(schema(format!(
            "geometry type {type_name}, expected {expected}"
        )));
    }
    let mut info = conn.prepare(&format!("PRAGMA table_info({})", quote(table)))?;
    let declared: Vec<(String, String)> = info
        .query_map([], |r| Ok((r.get(1)?, r.get(2)?)))?
        .collect::<rusqlite::Result<_>>()?;
    for (name, column) in &layer.columns {
        match declared.iter().find(|(n, _)| n.eq_ignore_ascii_case(name)) {
            None => return Err(schema(format!("no column {name}"))),
            Some((_, t)) if !t.eq_ignore_ascii_case(column.sql_type()) => {
                return Err(schema(format!(
                    "column {name} is {t}, not {}",
                    column.sql_type()
                )));
            }
            Some(_) => {}
        }
    }
    let present: i64 =
        conn.query_row(&format!("SELECT count(*) FROM {}", quote(table)), [], |r| {
            r.get(0)
        })?;
    if present != 0 {
        return Err(schema(format!("has {present} rows already")));
    }
    // Rows are numbered by SQLite from the table's AUTOINCREMENT sequence: unused, it
    // gives fid 1, 2, ... (a table that had rows once would continue after them).
    let has_sequence: i64 = conn.query_row(
        "SELECT count(*) FROM sqlite_master WHERE type = 'table' AND name = 'sqlite_sequence'",
        [],
        |r| r.get(0),
    )?;
    let used: i64 = if has_sequence > 0 {
        conn.query_row(
            "SELECT coalesce(max(seq), 0) FROM sqlite_sequence WHERE lower(name) = lower(?1)",
            [table],
            |r| r.get(0),
        )?
    } else {
        0
    };
    if used != 0 {
        return Err(schema(format!(
            "had {used} rows once: fids would not start at 1"
        )));
    }
    let rtree_name = format!("rtree_{table}_{geom_column}");
    let rtree = conn
        .query_row(
            "SELECT name FROM sqlite_master WHERE type = 'table' AND lower(name) = lower(?1)",
            [&rtree_name],
            |r| r.get::<_, String>(0),
        )
        .optional()?;
    if let Some(name) = &rtree {
        let n: i64 = conn.query_row(
            &format!("SELECT count(*) FROM {}", quote(&format!("{name}_rowid"))),
            [],
            |r| r.get(0),
        )?;
        if n != 0 {
            return Err(schema(format!(
                "spatial index {name} has {n} entries already"
            )));
        }
    }
    let mut stmt = conn.prepare(
        "SELECT name, sql FROM sqlite_master WHERE type = 'trigger' \
         AND lower(tbl_name) = lower(?1) AND sql IS NOT NULL ORDER BY rowid",
    )?;
    let triggers = stmt
        .query_map([table], |r| Ok((r.get(0)?, r.get(1)?)))?
        .collect::<rusqlite::Result<_>>()?;
    Ok(Target {
        geom_column,
        srs_id,
        rtree,
        triggers,
    })
}

/// Extent `[minx, miny, maxx, maxy]` grown by one point.
fn grow(extent: &mut [f64; 4], x: f64, y: f64) {
    extent[0] = extent[0].min(x);
    extent[1] = extent[1].min(y);
    extent[2] = extent[2].max(x);
    extent[3] = extent[3].max(y);
}

/// Rows per INSERT statement: one statement per row would also write `sqlite_sequence`
/// (the tables are AUTOINCREMENT) and pay the statement's start and end once per row.
const BATCH: usize = 64;

/// `INSERT INTO table (columns) VALUES (?, ...), ... ` for `rows` rows.
fn insert_sql(table: &str, columns: &[String], rows: usize) -> String {
    let width = columns.len();
    let tuples: Vec<String> = (0..rows)
        .map(|r| {
            let marks: Vec<String> = (1..=width).map(|k| format!("?{}", r * width + k)).collect();
            format!("({})", marks.join(", "))
        })
        .collect();
    format!(
        "INSERT INTO {} ({}) VALUES {}",
        quote(table),
        columns.join(", "),
        tuples.join(", ")
    )
}

/// Rows encoded ahead of SQLite: geometry blobs, boxes and triangle figures.
struct Chunk {
    /// The blobs of the rows one after another; row `k` ends at `ends[k]`.
    blobs: Vec<u8>,
    ends: Vec<usize>,
    /// `[minx, maxx, miny, maxy]` of each row, for the extent and the R-tree.
    boxes: Vec<[f64; 4]>,
    /// [`figures::COUNT`] per row, when the layer has figure columns.
    figures: Vec<f64>,
}

/// SQLite page size of the filled file (its largest).
const PAGE_SIZE: u32 = 65536;

/// Rows per [`Chunk`]: large enough that the channel costs nothing, small enough that a
/// few chunks in flight hold little memory (4096 triangles: under a megabyte).
const CHUNK_ROWS: usize = 4096;

/// Chunks in flight between the encoding thread and SQLite.
const CHUNKS_IN_FLIGHT: usize = 4;

fn encode(layer: &Layer, vertices: &Vertices, srs: i32, rows: std::ops::Range<usize>) -> Chunk {
    let with_figures = layer
        .columns
        .iter()
        .any(|(_, c)| matches!(c, Column::Figure(_)));
    let n = rows.len();
    let mut chunk = Chunk {
        blobs: Vec::with_capacity(n * blob::TRIANGLE_LEN),
        ends: Vec::with_capacity(n),
        boxes: Vec::with_capacity(n),
        figures: Vec::with_capacity(if with_figures { n * figures::COUNT } else { 0 }),
    };
    let mut geom = Vec::with_capacity(blob::TRIANGLE_LEN);
    for i in rows {
        let bbox = match layer.geometry {
            Geometry::Points => {
                let p = vertices.xyz(i as u32);
                blob::point(&mut geom, srs, p);
                [p[0], p[0], p[1], p[1]]
            }
            Geometry::Triangles(t) => {
                let [a, b, c] = t[i];
                let corners = [vertices.xyz(a), vertices.xyz(b), vertices.xyz(c)];
                blob::triangle(&mut geom, srs, &corners);
                if with_figures {
                    chunk.figures.extend(figures::figures(&corners));
                }
                let e = blob::envelope(&corners);
                [e[0], e[1], e[2], e[3]]
            }
            Geometry::Segments(s) => {
                let [a, b] = s[i];
                let ends = [vertices.xyz(a), vertices.xyz(b)];
                blob::segment(&mut geom, srs, &ends);
                let e = blob::envelope(&ends);
                [e[0], e[1], e[2], e[3]]
            }
        };
        chunk.blobs.extend_from_slice(&geom);
        chunk.ends.push(chunk.blobs.len());
        chunk.boxes.push(bbox);
    }
    chunk
}

fn insert_rows(
    conn: &Connection,
    layer: &Layer,
    vertices: &Vertices,
    target: &Target,
) -> Result<([f64; 4], Vec<rtree::Cell>)> {
    let n = rows(layer, vertices);
    let srs = target.srs_id;
    // A second thread encodes the blobs (and computes the triangle figures) while SQLite
    // inserts the rows before them: on two cores the encoding then costs no time. If
    // SQLite fails, the receiver goes and the encoder stops at its next send.
    std::thread::scope(|scope| {
        let (send, receive) = sync_channel::<Chunk>(CHUNKS_IN_FLIGHT);
        scope.spawn(move || {
            for start in (0..n).step_by(CHUNK_ROWS) {
                let chunk = encode(layer, vertices, srs, start..n.min(start + CHUNK_ROWS));
                if send.send(chunk).is_err() {
                    break;
                }
            }
        });
        insert_chunks(conn, layer, target, n, receive.into_iter())
    })
}

fn insert_chunks(
    conn: &Connection,
    layer: &Layer,
    target: &Target,
    n: usize,
    chunks: impl Iterator<Item = Chunk>,
) -> Result<([f64; 4], Vec<rtree::Cell>)> {
    // No fid column: SQLite numbers the rows 1, 2, ... itself (the table is empty and its
    // AUTOINCREMENT sequence unused, see `inspect`), appending each to the B-tree without
    // first searching it for the key.
    let mut columns = vec![quote(&target.geom_column)];
    columns.extend(layer.columns.iter().map(|(n, _)| quote(n)));
    let width = columns.len();
    let mut batch = conn.prepare(&insert_sql(layer.table, &columns, BATCH.min(n.max(1))))?;
    let mut single = conn.prepare(&insert_sql(layer.table, &columns, 1))?;
    let mut extent = [
        f64::INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::NEG_INFINITY,
    ];
    let mut cells = Vec::with_capacity(if target.rtree.is_some() { n } else { 0 });
    let whole = n - n % BATCH;
    let mut i = 0;
    for chunk in chunks {
        for (k, bbox) in chunk.boxes.iter().enumerate() {
            let fid = i as i64 + 1;
            grow(&mut extent, bbox[0], bbox[2]);
            grow(&mut extent, bbox[1], bbox[3]);
            if target.rtree.is_some() {
                cells.push(rtree::Cell::new(fid, bbox[0], bbox[1], bbox[2], bbox[3]));
            }
            // Full batches through the many-row statement, the tail row by row. Blobs and
            // text are bound as copies (SQLITE_TRANSIENT), so the chunk may go after.
            let (stmt, base) = if i < whole {
                (&mut batch, (i % BATCH) * width)
            } else {
                (&mut single, 0)
            };
            let start = if k == 0 { 0 } else { chunk.ends[k - 1] };
            stmt.raw_bind_parameter(base + 1, &chunk.blobs[start..chunk.ends[k]])?;
            for (c, (_, column)) in layer.columns.iter().enumerate() {
                let slot = base + c + 2;
                match column {
                    Column::Real(v) => stmt.raw_bind_parameter(slot, v[i])?,
                    Column::Text { codes, names } => {
                        stmt.raw_bind_parameter(slot, names[codes[i] as usize].as_str())?
                    }
                    Column::Figure(f) => stmt.raw_bind_parameter(
                        slot,
                        chunk.figures[k * figures::COUNT + *f as usize],
                    )?,
                }
            }
            if i >= whole || i % BATCH == BATCH - 1 {
                stmt.raw_execute()?;
            }
            i += 1;
        }
    }
    debug_assert_eq!(i, n);
    Ok((extent, cells))
}

/// A layer's R-tree to pack and store once the rows are in: its name and the rows' boxes.
type PendingIndex = Option<(String, Vec<rtree::Cell>)>;

/// The rows of one layer, its extent, count and triggers; the R-tree is left to the caller.
fn fill_layer(
    conn: &Connection,
    layer: &Layer,
    vertices: &Vertices,
) -> Result<(Filled, PendingIndex)> {
    let target = inspect(conn, layer)?;
    for (name, _) in &target.triggers {
        conn.execute_batch(&format!("DROP TRIGGER {}", quote(name)))?;
    }
    let start = Instant::now();
    let (extent, cells) = insert_rows(conn, layer, vertices, &target)?;
    let n = rows(layer, vertices);
    if n > 0 && conn.last_insert_rowid() != n as i64 {
        return Err(Error::Schema(format!(
            "{}: SQLite numbered the last of {n} rows {}",
            layer.table,
            conn.last_insert_rowid()
        )));
    }
    let rows_seconds = start.elapsed().as_secs_f64();
    // The R-tree triggers fire on the feature table only: putting them back before the
    // index is stored changes nothing, as no row is written after this.
    for (_, sql) in &target.triggers {
        conn.execute_batch(sql)?;
    }
    // GDAL's extent is the union of the geometries' plan envelopes, written as SQL text by
    // SQLite's printf("%.18g"), which keeps 16 significant digits: the same here. An empty
    // layer's stays NULL.
    if n > 0 {
        conn.execute(
            "UPDATE gpkg_contents SET min_x = CAST(printf('%.18g', ?1) AS REAL), \
             min_y = CAST(printf('%.18g', ?2) AS REAL), \
             max_x = CAST(printf('%.18g', ?3) AS REAL), \
             max_y = CAST(printf('%.18g', ?4) AS REAL) WHERE lower(table_name) = lower(?5)",
            params![extent[0], extent[1], extent[2], extent[3], layer.table],
        )?;
    }
    conn.execute(
        "UPDATE gpkg_contents SET last_change = strftime('%Y-%m-%dT%H:%M:%fZ', 'now') \
         WHERE lower(table_name) = lower(?1)",
        [layer.table],
    )?;
    let has_ogr_contents: bool = conn.query_row(
        "SELECT count(*) FROM sqlite_master WHERE type = 'table' AND name = 'gpkg_ogr_contents'",
        [],
        |r| r.get::<_, i64>(0).map(|c| c > 0),
    )?;
    if has_ogr_contents {
        conn.execute(
            "UPDATE gpkg_ogr_contents SET feature_count = ?1 WHERE lower(table_name) = lower(?2)",
            params![n as i64, layer.table],
        )?;
    }
    let filled = Filled {
        table: layer.table.to_string(),
        rows: n,
        spatial_index: target.rtree.is_some(),
        rows_seconds,
        index_seconds: 0.0,
    };
    Ok((filled, target.rtree.map(|name| (name, cells))))
}

/// Fills the empty feature tables `layers` of the GeoPackage at `path` (see the crate
/// documentation), all in one transaction: on error nothing is committed, but as the
/// load runs without a journal the file must then be discarded.
pub fn fill(path: &Path, vertices: Vertices, layers: &[Layer]) -> Result<Vec<Filled>> {
    for layer in layers {
        check_input(layer, &vertices)?;
    }
    let conn = Connection::open(path)?;
    // 64 KiB pages instead of GDAL's 4 KiB: a tenth fewer seconds for millions of rows
    // (fewer pages to allocate, link and write). The schema GDAL wrote is a few pages, so
    // rewriting it at the new size (VACUUM) costs milliseconds.
    conn.execute_batch(&format!("PRAGMA page_size = {PAGE_SIZE}; VACUUM;"))?;
    // The file is a fresh temporary one: no other reader, nothing to roll back to.
    conn.execute_batch(
        "PRAGMA locking_mode = EXCLUSIVE; PRAGMA synchronous = OFF; \
         PRAGMA journal_mode = OFF; PRAGMA cache_size = -65536;",
    )?;
    let tx = conn.unchecked_transaction()?;
    // Each layer's R-tree is packed on a thread of its own while SQLite inserts the next
    // layer's rows, and stored at the end.
    let filled = std::thread::scope(|scope| -> Result<Vec<Filled>> {
        let mut filled = Vec::with_capacity(layers.len());
        let mut packing = Vec::new();
        for layer in layers {
            let (done, index) = fill_layer(&tx, layer, &vertices)?;
            if let Some((name, cells)) = index {
                let size = rtree::node_size(&tx, &name)?;
                packing.push((
                    filled.len(),
                    name,
                    scope.spawn(move || rtree::plan(cells, size)),
                ));
            }
            filled.push(done);
        }
        for (k, name, plan) in packing {
            let start = Instant::now();
            let plan = plan.join().expect("R-tree packing does not panic");
            rtree::store(&tx, &name, plan)?;
            filled[k].index_seconds = start.elapsed().as_secs_f64();
        }
        Ok(filled)
    })?;
    tx.commit()?;
    conn.execute_batch("PRAGMA journal_mode = DELETE;")?;
    conn.close().map_err(|(_, e)| Error::Sqlite(e))?;
    Ok(filled)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A small stand-in for what GDAL makes: the GeoPackage tables `fill` reads, a
    /// feature table with a count trigger, and its R-tree.
    fn schema(path: &Path) {
        let conn = Connection::open(path).unwrap();
        conn.execute_batch(
            "CREATE TABLE gpkg_contents (table_name TEXT PRIMARY KEY, last_change DATETIME, \
               min_x DOUBLE, min_y DOUBLE, max_x DOUBLE, max_y DOUBLE, srs_id INTEGER);
             CREATE TABLE gpkg_ogr_contents (table_name TEXT PRIMARY KEY, feature_count INTEGER);
             CREATE TABLE gpkg_geometry_columns (table_name TEXT, column_name TEXT, \
               geometry_type_name TEXT, srs_id INTEGER, z TINYINT, m TINYINT);
             INSERT INTO gpkg_contents (table_name, srs_id) VALUES ('tri', 32618);
             INSERT INTO gpkg_ogr_contents VALUES ('tri', 0);
             INSERT INTO gpkg_geometry_columns VALUES ('tri', 'geom', 'POLYGON', 32618, 1, 0);
             CREATE TABLE \"tri\" (fid INTEGER PRIMARY KEY AUTOINCREMENT NOT NULL, \
               geom POLYGON, area REAL, kind TEXT);
             CREATE TRIGGER \"count_tri\" AFTER INSERT ON \"tri\" BEGIN \
               UPDATE gpkg_ogr_contents SET feature_count = feature_count + 1; END;
             CREATE VIRTUAL TABLE rtree_tri_geom USING rtree(id, minx, maxx, miny, maxy);",
        )
        .unwrap();
    }

    #[test]
    fn fills_rows_index_extent_and_restores_triggers() {
        let dir = std::env::temp_dir().join(format!("tin_gpkg_test_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("t.gpkg");
        let _ = std::fs::remove_file(&path);
        schema(&path);
        // A 30 x 30 grid of vertices, two triangles per cell.
        let xy: Vec<[f64; 2]> = (0..900)
            .map(|i| {
                [
                    500000.0 + (i % 30) as f64,
                    4300000.0 + (i / 30) as f64 * 0.5,
                ]
            })
            .collect();
        let z: Vec<f64> = (0..900).map(|i| -(i as f64) * 0.01).collect();
        let mut tris = Vec::new();
        for r in 0..29u32 {
            for c in 0..29u32 {
                let a = r * 30 + c;
                tris.push([a, a + 1, a + 31]);
                tris.push([a, a + 31, a + 30]);
            }
        }
        let codes: Vec<u8> = (0..tris.len()).map(|i| (i % 2) as u8).collect();
        let names = vec!["up".to_string(), "down".to_string()];
        let layer = Layer {
            table: "tri",
            geometry: Geometry::Triangles(&tris),
            columns: vec![
                ("area", Column::Figure(Figure::Area)),
                (
                    "kind",
                    Column::Text {
                        codes: &codes,
                        names: &names,
                    },
                ),
            ],
        };
        let filled = fill(&path, Vertices { xy: &xy, z: &z }, &[layer]).unwrap();
        assert_eq!(filled[0].rows, 1682);
        assert!(filled[0].spatial_index);

        let conn = Connection::open(&path).unwrap();
        let one = |sql: &str| -> String {
            conn.query_row(sql, [], |r| r.get::<_, rusqlite::types::Value>(0))
                .map(|v| format!("{v:?}"))
                .unwrap()
        };
        assert_eq!(one("SELECT count(*) FROM tri"), "Integer(1682)");
        assert_eq!(
            one("SELECT min(fid) || '-' || max(fid) FROM tri"),
            "Text(\"1-1682\")"
        );
        assert_eq!(one("SELECT kind FROM tri WHERE fid = 2"), "Text(\"down\")");
        // The figure column, computed per row: every triangle is half a 1 x 0.5 cell.
        assert_eq!(
            one("SELECT min(area) || ' ' || max(area) FROM tri"),
            "Text(\"0.25 0.25\")"
        );
        assert_eq!(
            one("SELECT feature_count FROM gpkg_ogr_contents"),
            "Integer(1682)"
        );
        assert_eq!(one("SELECT max_y FROM gpkg_contents"), "Real(4300014.5)");
        assert_eq!(one("SELECT rtreecheck('rtree_tri_geom')"), "Text(\"ok\")");
        assert_eq!(one("SELECT count(*) FROM rtree_tri_geom"), "Integer(1682)");
        assert_eq!(
            one("SELECT sql FROM sqlite_master WHERE name = 'count_tri'"),
            "Text(\"CREATE TRIGGER \\\"count_tri\\\" AFTER INSERT ON \\\"tri\\\" BEGIN \
             UPDATE gpkg_ogr_contents SET feature_count = feature_count + 1; END\")"
        );
        // The blob of feature 1 is the encoder's, with the layer's srs_id.
        let blob: Vec<u8> = conn
            .query_row("SELECT geom FROM tri WHERE fid = 1", [], |r| r.get(0))
            .unwrap();
        let mut expected = Vec::new();
        let corner = |v: usize| [xy[v][0], xy[v][1], z[v]];
        blob::triangle(&mut expected, 32618, &[corner(0), corner(1), corner(31)]);
        assert_eq!(blob, expected);
        // A second fill finds the rows and refuses.
        drop(conn);
        let layer = Layer {
            table: "tri",
            geometry: Geometry::Triangles(&tris),
            columns: vec![],
        };
        let err = fill(&path, Vertices { xy: &xy, z: &z }, &[layer]).unwrap_err();
        assert!(err.to_string().contains("has 1682 rows already"), "{err}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn bad_input_is_refused_before_opening() {
        let xy = [[0.0, 0.0]; 3];
        let z = [0.0; 3];
        // The message `fill` refuses `layer` with, before it opens any file.
        let refusal = |layer: Layer| {
            fill(
                Path::new("/nonexistent/x.gpkg"),
                Vertices { xy: &xy, z: &z },
                &[layer],
            )
            .unwrap_err()
            .to_string()
        };
        let tris = [[0, 1, 3]];
        let message = refusal(Layer {
            table: "t",
            geometry: Geometry::Triangles(&tris),
            columns: vec![],
        });
        assert!(
            message.contains("row 0 refers to vertex 3 of 3"),
            "{message}"
        );
        let codes = [0u8, 5];
        let names = vec!["a".to_string()];
        let message = refusal(Layer {
            table: "p",
            geometry: Geometry::Points,
            columns: vec![(
                "k",
                Column::Text {
                    codes: &codes,
                    names: &names,
                },
            )],
        });
        assert!(
            message.contains("3 geometries but 2 values of k"),
            "{message}"
        );
        let message = refusal(Layer {
            table: "p",
            geometry: Geometry::Points,
            columns: vec![("slope", Column::Figure(Figure::Slope))],
        });
        assert!(
            message.contains("slope: triangle figures need triangles"),
            "{message}"
        );
    }
}
