//! GeoPackage geometry blobs (GeoPackage 1.3 §2.1.3): the `GP` header, then ISO WKB.
//!
//! The bytes are the ones GDAL writes for the same geometry: little-endian header and
//! WKB, flags `0x05` (envelope `[minx, maxx, miny, maxy, minz, maxz]`) for polygons and
//! lines, `0x01` (no envelope) for points, ISO Z type codes 1001/1002/1003.

/// ISO WKB type codes with Z (OGC 06-103r4 §8.2.3: 1000 + the 2-D code).
pub const WKB_POINT_Z: u32 = 1001;
pub const WKB_LINESTRING_Z: u32 = 1002;
pub const WKB_POLYGON_Z: u32 = 1003;

/// Flags byte: bit 0 little endian, bits 1-3 envelope type (0 none, 2 XYZ).
const FLAGS_NO_ENVELOPE: u8 = 0x01;
const FLAGS_ENVELOPE_XYZ: u8 = 0x01 | (2 << 1);

/// Bytes of a PointZ blob (header 8, WKB 1 + 4 + 24).
pub const POINT_LEN: usize = 8 + 5 + 24;
/// Bytes of a two-point LineStringZ blob (header 8 + envelope 48, WKB 1 + 4 + 4 + 48).
pub const SEGMENT_LEN: usize = 56 + 9 + 2 * 24;
/// Bytes of a triangle PolygonZ blob (header 8 + envelope 48, WKB 1 + 4 + 4 + 4 + 96).
pub const TRIANGLE_LEN: usize = 56 + 13 + 4 * 24;

/// `[minx, maxx, miny, maxy, minz, maxz]` of `points`, found as GDAL does (start at the
/// first point, replace on strictly smaller / larger), so even a `-0.0` comes out alike.
pub fn envelope(points: &[[f64; 3]]) -> [f64; 6] {
    let [x, y, z] = points[0];
    let mut e = [x, x, y, y, z, z];
    for p in &points[1..] {
        for (axis, &v) in p.iter().enumerate() {
            if v < e[2 * axis] {
                e[2 * axis] = v;
            }
            if v > e[2 * axis + 1] {
                e[2 * axis + 1] = v;
            }
        }
    }
    e
}

fn header(out: &mut Vec<u8>, srs_id: i32, envelope: Option<&[f64; 6]>) {
    out.extend_from_slice(b"GP");
    out.push(0); // version 1 of the binary format is stored as 0
    match envelope {
        None => {
            out.push(FLAGS_NO_ENVELOPE);
            out.extend_from_slice(&srs_id.to_le_bytes());
        }
        Some(e) => {
            out.push(FLAGS_ENVELOPE_XYZ);
            out.extend_from_slice(&srs_id.to_le_bytes());
            for v in e {
                out.extend_from_slice(&v.to_le_bytes());
            }
        }
    }
}

fn wkb_start(out: &mut Vec<u8>, code: u32) {
    out.push(1); // NDR, little endian
    out.extend_from_slice(&code.to_le_bytes());
}

fn coords(out: &mut Vec<u8>, points: &[[f64; 3]]) {
    for p in points {
        for v in p {
            out.extend_from_slice(&v.to_le_bytes());
        }
    }
}

/// PointZ, no envelope (as GDAL writes points). `out` is cleared first.
pub fn point(out: &mut Vec<u8>, srs_id: i32, p: [f64; 3]) {
    out.clear();
    header(out, srs_id, None);
    wkb_start(out, WKB_POINT_Z);
    coords(out, &[p]);
}

/// LineStringZ `a b` with its XYZ envelope. `out` is cleared first.
pub fn segment(out: &mut Vec<u8>, srs_id: i32, ends: &[[f64; 3]; 2]) {
    out.clear();
    header(out, srs_id, Some(&envelope(ends)));
    wkb_start(out, WKB_LINESTRING_Z);
    out.extend_from_slice(&2u32.to_le_bytes());
    coords(out, ends);
}

/// PolygonZ of one closed ring `a b c a` with its XYZ envelope. `out` is cleared first.
pub fn triangle(out: &mut Vec<u8>, srs_id: i32, corners: &[[f64; 3]; 3]) {
    out.clear();
    header(out, srs_id, Some(&envelope(corners)));
    wkb_start(out, WKB_POLYGON_Z);
    out.extend_from_slice(&1u32.to_le_bytes()); // rings
    out.extend_from_slice(&4u32.to_le_bytes()); // points
    coords(out, corners);
    coords(out, &corners[..1]);
}

#[cfg(test)]
mod tests {
    use super::*;

    fn hex(bytes: &[u8]) -> String {
        bytes.iter().map(|b| format!("{b:02X}")).collect()
    }

    const A: [f64; 3] = [500123.456789, 4300987.654321, 0.0];
    const B: [f64; 3] = [500133.556789, 4300987.654321, -1.25];
    const C: [f64; 3] = [500133.556789, 4300997.354321, -3.3];

    // Blobs as GDAL 3.12 wrote them for the same geometries (tests/test_io_writers.py's
    // grid TIN), read with the sqlite3 shell: `SELECT hex(geom) FROM ...`.
    #[test]
    fn point_matches_gdal() {
        let mut out = Vec::new();
        point(&mut out, 32618, A);
        assert_eq!(out.len(), POINT_LEN);
        assert_eq!(
            hex(&out),
            "475000016A7F000001E9030000E17EC0D36D861E413065E0E92E6850410000000000000000"
        );
    }

    #[test]
    fn segment_matches_gdal() {
        let mut out = Vec::new();
        segment(&mut out, 32618, &[A, B]);
        assert_eq!(out.len(), SEGMENT_LEN);
        assert_eq!(
            hex(&out),
            concat!(
                "475000056A7F0000",
                "E17EC0D36D861E4147E5263A96861E41", // minx maxx
                "3065E0E92E6850413065E0E92E685041", // miny maxy
                "000000000000F4BF0000000000000000", // minz maxz
                "01EA03000002000000",
                "E17EC0D36D861E413065E0E92E6850410000000000000000",
                "47E5263A96861E413065E0E92E685041000000000000F4BF",
            )
        );
    }

    #[test]
    fn triangle_matches_gdal() {
        let mut out = Vec::new();
        triangle(&mut out, 32618, &[A, B, C]);
        assert_eq!(out.len(), TRIANGLE_LEN);
        assert_eq!(
            hex(&out),
            concat!(
                "475000056A7F0000",
                "E17EC0D36D861E4147E5263A96861E41",
                "3065E0E92E685041FD31AD5631685041",
                "6666666666660AC00000000000000000",
                "01EB0300000100000004000000",
                "E17EC0D36D861E413065E0E92E6850410000000000000000",
                "47E5263A96861E413065E0E92E685041000000000000F4BF",
                "47E5263A96861E41FD31AD56316850416666666666660AC0",
                "E17EC0D36D861E413065E0E92E6850410000000000000000",
            )
        );
    }

    #[test]
    fn envelope_keeps_first_of_equal_values() {
        // -0.0 == 0.0: the first one seen stays, as in GDAL's OGRSimpleCurve::getEnvelope.
        let e = envelope(&[[0.0, 1.0, -0.0], [-0.0, 1.0, 0.0]]);
        assert!(e[0].is_sign_positive() && e[1].is_sign_positive());
        assert!(e[4].is_sign_negative() && e[5].is_sign_negative());
        assert_eq!(
            envelope(&[[3.0, 2.0, 1.0], [1.0, 5.0, -1.0]]),
            [1.0, 3.0, 2.0, 5.0, -1.0, 1.0]
        );
    }

    #[test]
    fn srs_id_is_little_endian_and_signed() {
        let mut out = Vec::new();
        point(&mut out, -1, [0.0; 3]);
        assert_eq!(&out[..8], &[b'G', b'P', 0, 1, 0xFF, 0xFF, 0xFF, 0xFF]);
    }
}
