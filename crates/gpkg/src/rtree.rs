//! Bulk load of a GeoPackage spatial index: an SQLite R*Tree virtual table
//! `rtree_<table>_<column>(id, minx, maxx, miny, maxy)` filled by writing its shadow
//! tables (`_node`, `_rowid`, `_parent`) directly, packed by Sort-Tile-Recursive.
//!
//! Inserting row by row through the virtual table costs a tree descent and node splits per
//! row; packing the finished tree costs two sorts. The node format is SQLite's (rtree.c):
//! a blob of the table's node size, `u16` tree depth (root only), `u16` cell count, then
//! cells of `i64` id and 4 `f32` coordinates, all big-endian. Coordinates are rounded
//! outwards to `f32` exactly as the rtree module rounds values inserted through SQL.

use rusqlite::{params, Connection};

/// A cell: `[minx, maxx, miny, maxy]` as stored, and the feature id or child node number.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Cell {
    pub bbox: [f32; 4],
    pub id: i64,
}

const RND_TOWARDS: f64 = 1.0 - 1.0 / 8388608.0;
const RND_AWAY: f64 = 1.0 + 1.0 / 8388608.0;

/// A lower bound as SQLite's `rtreeValueDown` computes it.
pub fn round_down(d: f64) -> f32 {
    let f = d as f32;
    if f64::from(f) > d {
        (d * if d < 0.0 { RND_AWAY } else { RND_TOWARDS }) as f32
    } else {
        f
    }
}

/// An upper bound as SQLite's `rtreeValueUp` computes it.
pub fn round_up(d: f64) -> f32 {
    let f = d as f32;
    if f64::from(f) < d {
        (d * if d < 0.0 { RND_TOWARDS } else { RND_AWAY }) as f32
    } else {
        f
    }
}

impl Cell {
    /// The stored box of `[minx, maxx, miny, maxy]` in double precision.
    pub fn new(id: i64, minx: f64, maxx: f64, miny: f64, maxy: f64) -> Cell {
        Cell {
            bbox: [
                round_down(minx),
                round_up(maxx),
                round_down(miny),
                round_up(maxy),
            ],
            id,
        }
    }

    fn center(&self, axis: usize) -> f32 {
        // Halves first: no overflow near f32::MAX.
        self.bbox[2 * axis] * 0.5 + self.bbox[2 * axis + 1] * 0.5
    }
}

const CELL_BYTES: usize = 8 + 4 * 4;

fn union(cells: &[Cell]) -> [f32; 4] {
    let mut b = cells[0].bbox;
    for c in &cells[1..] {
        b[0] = b[0].min(c.bbox[0]);
        b[1] = b[1].max(c.bbox[1]);
        b[2] = b[2].min(c.bbox[2]);
        b[3] = b[3].max(c.bbox[3]);
    }
    b
}

/// One node's blob of `node_size` bytes.
pub fn node_blob(cells: &[Cell], depth: u16, node_size: usize) -> Vec<u8> {
    let mut out = Vec::with_capacity(node_size);
    out.extend_from_slice(&depth.to_be_bytes());
    out.extend_from_slice(&(cells.len() as u16).to_be_bytes());
    for c in cells {
        out.extend_from_slice(&c.id.to_be_bytes());
        for v in c.bbox {
            out.extend_from_slice(&v.to_be_bytes());
        }
    }
    assert!(out.len() <= node_size, "too many cells for the node size");
    out.resize(node_size, 0);
    out
}

/// Sort-Tile-Recursive: reorders `cells` and returns the group sizes (each <= `cap`),
/// consecutive in the new order, that become the nodes of the next level.
pub fn str_groups(cells: &mut [Cell], cap: usize) -> Vec<usize> {
    let nodes = cells.len().div_ceil(cap);
    let slices = (nodes as f64).sqrt().ceil() as usize;
    let per_slice = slices * cap;
    cells.sort_unstable_by(|a, b| a.center(0).total_cmp(&b.center(0)));
    let mut groups = Vec::with_capacity(nodes);
    for slice in cells.chunks_mut(per_slice) {
        slice.sort_unstable_by(|a, b| a.center(1).total_cmp(&b.center(1)));
        groups.extend(slice.chunks(cap).map(<[Cell]>::len));
    }
    groups
}

fn quote(name: &str) -> String {
    format!("\"{}\"", name.replace('"', "\"\""))
}

/// The node size of the empty R-tree `rtree` (fixed when the table was created; the empty
/// root shows it).
pub fn node_size(conn: &Connection, rtree: &str) -> rusqlite::Result<usize> {
    let node_table = quote(&format!("{rtree}_node"));
    let size: i64 = conn.query_row(
        &format!("SELECT length(data) FROM {node_table} WHERE nodeno = 1"),
        [],
        |r| r.get(0),
    )?;
    Ok(size as usize)
}

/// A packed R-tree, ready to store: SQL-free, so it can be made on another thread while
/// SQLite inserts other rows.
pub struct Plan {
    /// (node number, blob), the root (node 1) last.
    nodes: Vec<(i64, Vec<u8>)>,
    /// Feature id -> leaf node (`_rowid`) and child -> parent node (`_parent`), sorted by
    /// key: appending to a B-tree is several times faster than inserting at random places.
    leaf_of: Vec<(i64, i64)>,
    parent_of: Vec<(i64, i64)>,
}

/// Packs `cells` (feature id and box) by Sort-Tile-Recursive into nodes of `node_size`
/// bytes ([`node_size`]).
pub fn plan(mut cells: Vec<Cell>, node_size: usize) -> Plan {
    let cap = (node_size - 4) / CELL_BYTES;
    let mut plan = Plan {
        nodes: Vec::new(),
        leaf_of: Vec::with_capacity(cells.len()),
        parent_of: Vec::new(),
    };
    if cells.is_empty() {
        return plan;
    }
    let link = |plan: &mut Plan, depth: u16, cells: &[Cell], node: i64| {
        let pairs = cells.iter().map(|c| (c.id, node));
        if depth == 0 {
            plan.leaf_of.extend(pairs);
        } else {
            plan.parent_of.extend(pairs);
        }
    };
    // Root is node 1, the rest numbered from 2 as they are made, leaves first.
    let mut next_node = 2i64;
    let mut depth = 0u16;
    loop {
        if cells.len() <= cap {
            plan.nodes.push((1, node_blob(&cells, depth, node_size)));
            link(&mut plan, depth, &cells, 1);
            break;
        }
        let groups = str_groups(&mut cells, cap);
        let mut upper = Vec::with_capacity(groups.len());
        let mut start = 0;
        for len in groups {
            let group = &cells[start..start + len];
            start += len;
            let node = next_node;
            next_node += 1;
            plan.nodes.push((node, node_blob(group, 0, node_size)));
            link(&mut plan, depth, group, node);
            upper.push(Cell {
                bbox: union(group),
                id: node,
            });
        }
        cells = upper;
        depth += 1;
    }
    plan.leaf_of.sort_unstable();
    plan.parent_of.sort_unstable();
    plan
}

/// Writes `plan` into the empty R-tree `rtree` (its name, e.g. `rtree_triangles_geom`),
/// inside the caller's transaction. The virtual table must not have been used on this
/// connection (its node cache would go stale).
pub fn store(conn: &Connection, rtree: &str, plan: Plan) -> rusqlite::Result<()> {
    let node_table = quote(&format!("{rtree}_node"));
    let rowid_table = quote(&format!("{rtree}_rowid"));
    let parent_table = quote(&format!("{rtree}_parent"));
    let mut put_node = conn.prepare(&format!(
        "INSERT OR REPLACE INTO {node_table}(nodeno, data) VALUES (?1, ?2)"
    ))?;
    for (node, blob) in &plan.nodes {
        put_node.execute(params![node, blob])?;
    }
    for (table, pairs, key, value) in [
        (rowid_table, plan.leaf_of, "rowid", "nodeno"),
        (parent_table, plan.parent_of, "nodeno", "parentnode"),
    ] {
        // Keys 1, 2, ... into the empty table (the feature ids in `_rowid`) are left for
        // SQLite to number: it appends without searching the B-tree for each key.
        let numbered = pairs.iter().enumerate().all(|(i, p)| p.0 == i as i64 + 1);
        let (columns, width) = if numbered {
            (value.to_string(), 1)
        } else {
            (format!("{key}, {value}"), 2)
        };
        // Many rows per statement, as for the features (see `BATCH` in lib.rs).
        const BATCH: usize = 256;
        let sql = |rows: usize| {
            let tuples: Vec<String> = (0..rows)
                .map(|r| {
                    let marks: Vec<String> =
                        (1..=width).map(|k| format!("?{}", r * width + k)).collect();
                    format!("({})", marks.join(", "))
                })
                .collect();
            format!(
                "INSERT INTO {table}({columns}) VALUES {}",
                tuples.join(", ")
            )
        };
        let bind = |stmt: &mut rusqlite::Statement, r: usize, (k, node): (i64, i64)| {
            if numbered {
                stmt.raw_bind_parameter(r + 1, node)
            } else {
                stmt.raw_bind_parameter(2 * r + 1, k)?;
                stmt.raw_bind_parameter(2 * r + 2, node)
            }
        };
        let mut batch = conn.prepare(&sql(BATCH))?;
        let mut chunks = pairs.chunks_exact(BATCH);
        for chunk in &mut chunks {
            for (r, &pair) in chunk.iter().enumerate() {
                bind(&mut batch, r, pair)?;
            }
            batch.raw_execute()?;
        }
        let mut single = conn.prepare(&sql(1))?;
        for &pair in chunks.remainder() {
            bind(&mut single, 0, pair)?;
            single.raw_execute()?;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rounding_matches_sqlite() {
        // GDAL's index of the grid TIN (through SQLite's rtree): 500123.456789 is stored
        // as 500123.40625 below and 500123.5 above.
        assert_eq!(f64::from(round_down(500123.456789)), 500123.40625);
        assert_eq!(round_up(4300987.654321), 4300988.0);
        assert_eq!(round_down(4300987.654321), 4300987.5);
        for d in [0.0, -0.0, 1.5, -1.5, -3.3, 1e30, -1e30, 0.1] {
            assert!(
                f64::from(round_down(d)) <= d && f64::from(round_up(d)) >= d,
                "{d}"
            );
        }
        assert_eq!(round_down(2.0), 2.0);
    }

    #[test]
    fn node_blob_layout() {
        let cells = [Cell {
            bbox: [1.0, 2.0, 3.0, 4.0],
            id: 258,
        }];
        let blob = node_blob(&cells, 3, 1228);
        assert_eq!(blob.len(), 1228);
        assert_eq!(&blob[..4], &[0, 3, 0, 1]);
        assert_eq!(&blob[4..12], &258i64.to_be_bytes());
        assert_eq!(&blob[12..16], &1.0f32.to_be_bytes());
        assert_eq!(&blob[24..28], &4.0f32.to_be_bytes());
        assert!(blob[28..].iter().all(|&b| b == 0));
    }

    #[test]
    fn str_groups_cover_everything_in_tiles() {
        let mut cells: Vec<Cell> = (0..1000)
            .map(|i| {
                let (x, y) = ((i * 7919 % 1000) as f64, (i * 104729 % 997) as f64);
                Cell::new(i, x, x + 1.0, y, y + 1.0)
            })
            .collect();
        let groups = str_groups(&mut cells, 51);
        assert_eq!(groups.iter().sum::<usize>(), 1000);
        assert!(groups.iter().all(|&g| g > 0 && g <= 51));
        assert_eq!(groups.len(), 20);
        let mut ids: Vec<i64> = cells.iter().map(|c| c.id).collect();
        ids.sort_unstable();
        assert!(ids.iter().copied().eq(0..1000));
    }

    fn load(n: i64) -> Connection {
        let conn = Connection::open_in_memory().unwrap();
        conn.execute_batch(
            "CREATE VIRTUAL TABLE rtree_t_geom USING rtree(id, minx, maxx, miny, maxy)",
        )
        .unwrap();
        let cells = (1..=n)
            .map(|i| {
                let (x, y) = ((i % 101) as f64 * 1.5, (i / 101) as f64 * 0.7);
                Cell::new(i, x, x + 0.3, y - 0.2, y)
            })
            .collect();
        let tx = conn.unchecked_transaction().unwrap();
        let size = node_size(&tx, "rtree_t_geom").unwrap();
        store(&tx, "rtree_t_geom", plan(cells, size)).unwrap();
        tx.commit().unwrap();
        conn
    }

    #[test]
    fn loaded_tree_passes_rtreecheck_and_answers_queries() {
        for n in [0, 1, 51, 52, 2601, 2602, 20000] {
            let conn = load(n);
            let check: String = conn
                .query_row("SELECT rtreecheck('rtree_t_geom')", [], |r| r.get(0))
                .unwrap();
            assert_eq!(check, "ok", "n = {n}");
            let count: i64 = conn
                .query_row("SELECT count(*) FROM rtree_t_geom", [], |r| r.get(0))
                .unwrap();
            assert_eq!(count, n);
            // A window query against a plain scan of the same boxes.
            let q = "SELECT count(*) FROM rtree_t_geom WHERE maxx >= 10 AND minx <= 20 \
                     AND maxy >= 3 AND miny <= 9";
            let hits: i64 = conn.query_row(q, [], |r| r.get(0)).unwrap();
            let expected = (1..=n)
                .filter(|i| {
                    let (x, y) = ((i % 101) as f64 * 1.5, (i / 101) as f64 * 0.7);
                    x + 0.3 >= 10.0 && x <= 20.0 && y >= 3.0 && y - 0.2 <= 9.0
                })
                .count() as i64;
            assert_eq!(hits, expected, "n = {n}");
            // And the tree stays writable by SQLite itself.
            conn.execute("INSERT INTO rtree_t_geom VALUES (?1, 0, 1, 0, 1)", [n + 1])
                .unwrap();
            conn.execute("DELETE FROM rtree_t_geom WHERE id = 1", [])
                .unwrap();
            let check: String = conn
                .query_row("SELECT rtreecheck('rtree_t_geom')", [], |r| r.get(0))
                .unwrap();
            assert_eq!(check, "ok", "n = {n} after edits");
        }
    }
}
