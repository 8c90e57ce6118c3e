//! VTK output for ParaView: one `.vtu` (unstructured grid of vertices) per partition and
//! output time, one `.pvtu` naming the pieces of each time, and `eisph.pvd`, the series
//! with its times. Binary: the arrays follow the XML as raw appended data (UInt64 byte
//! count, then the little-endian values). Point data: velocity (3 components, w = 0 in
//! 2D), pressure, kind (0 fluid, 1 wall, 2 dummy) and partition.
//!
//! Written by hand rather than through a crate: the format needs four arrays and a fixed
//! XML header, and the vtkio crate's writer has no appended raw encoding.

use crate::lattice::Lattice;

/// The arrays of one piece, as written and as read back.
#[derive(Debug, Clone, PartialEq)]
pub struct Piece {
    pub points: Vec<[f64; 3]>,
    pub velocity: Vec<[f64; 3]>,
    pub pressure: Vec<f64>,
    pub kind: Vec<u8>,
    pub partition: Vec<i32>,
}

impl Piece {
    /// The owned particles of a partition's lattice and fields.
    pub fn of<const D: usize>(lat: &Lattice<D>, u: &[Vec<f64>; D], p: &[f64], part: i32) -> Self {
        let n = lat.owned;
        Piece {
            points: (0..n)
                .map(|i| std::array::from_fn(|a| if a < D { lat.pos[a][i] } else { 0.0 }))
                .collect(),
            velocity: (0..n)
                .map(|i| std::array::from_fn(|a| if a < D { u[a][i] } else { 0.0 }))
                .collect(),
            pressure: p[..n].to_vec(),
            kind: lat.kind[..n].iter().map(|k| *k as u8).collect(),
            partition: vec![part; n],
        }
    }
}

/// Arrays in file order: (name, VTK type, components, bytes).
fn arrays(p: &Piece) -> Vec<(&'static str, &'static str, usize, Vec<u8>)> {
    let n = p.points.len();
    let f64s = |v: &mut Vec<u8>, x: f64| v.extend_from_slice(&x.to_le_bytes());
    let mut pts = Vec::with_capacity(n * 24);
    p.points.iter().flatten().for_each(|&x| f64s(&mut pts, x));
    let mut vel = Vec::with_capacity(n * 24);
    p.velocity.iter().flatten().for_each(|&x| f64s(&mut vel, x));
    let mut pr = Vec::with_capacity(n * 8);
    p.pressure.iter().for_each(|&x| f64s(&mut pr, x));
    let part: Vec<u8> = p.partition.iter().flat_map(|x| x.to_le_bytes()).collect();
    let conn: Vec<u8> = (0..n as i64).flat_map(|i| i.to_le_bytes()).collect();
    let offs: Vec<u8> = (1..=n as i64).flat_map(|i| i.to_le_bytes()).collect();
    let types = vec![1u8; n]; // VTK_VERTEX
    vec![
        ("Points", "Float64", 3, pts),
        ("velocity", "Float64", 3, vel),
        ("pressure", "Float64", 1, pr),
        ("kind", "UInt8", 1, p.kind.clone()),
        ("partition", "Int32", 1, part),
        ("connectivity", "Int64", 1, conn),
        ("offsets", "Int64", 1, offs),
        ("types", "UInt8", 1, types),
    ]
}

/// One piece as a binary `.vtu` file.
pub fn vtu(p: &Piece) -> Vec<u8> {
    let n = p.points.len();
    let arrs = arrays(p);
    let mut offset = 0usize;
    let mut tag = Vec::new();
    for (name, ty, nc, bytes) in &arrs {
        tag.push(format!(
            "<DataArray type=\"{ty}\" Name=\"{name}\" NumberOfComponents=\"{nc}\" format=\"appended\" offset=\"{offset}\"/>"
        ));
        offset += 8 + bytes.len();
    }
    let xml = format!(
        "<?xml version=\"1.0\"?>\n<VTKFile type=\"UnstructuredGrid\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\">\n<UnstructuredGrid>\n<Piece NumberOfPoints=\"{n}\" NumberOfCells=\"{n}\">\n<PointData Scalars=\"pressure\" Vectors=\"velocity\">\n{}\n{}\n{}\n{}\n</PointData>\n<Points>\n{}\n</Points>\n<Cells>\n{}\n{}\n{}\n</Cells>\n</Piece>\n</UnstructuredGrid>\n<AppendedData encoding=\"raw\">\n_",
        tag[1], tag[2], tag[3], tag[4], tag[0], tag[5], tag[6], tag[7]
    );
    let mut out = xml.into_bytes();
    for (_, _, _, bytes) in &arrs {
        out.extend_from_slice(&(bytes.len() as u64).to_le_bytes());
        out.extend_from_slice(bytes);
    }
    out.extend_from_slice(b"\n</AppendedData>\n</VTKFile>\n");
    out
}

/// The `.pvtu` of one output time, naming its pieces (file names relative to it).
pub fn pvtu(pieces: &[String]) -> String {
    let mut s = String::from(
        "<?xml version=\"1.0\"?>\n<VTKFile type=\"PUnstructuredGrid\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\">\n<PUnstructuredGrid GhostLevel=\"0\">\n<PPointData Scalars=\"pressure\" Vectors=\"velocity\">\n<PDataArray type=\"Float64\" Name=\"velocity\" NumberOfComponents=\"3\"/>\n<PDataArray type=\"Float64\" Name=\"pressure\" NumberOfComponents=\"1\"/>\n<PDataArray type=\"UInt8\" Name=\"kind\" NumberOfComponents=\"1\"/>\n<PDataArray type=\"Int32\" Name=\"partition\" NumberOfComponents=\"1\"/>\n</PPointData>\n<PPoints>\n<PDataArray type=\"Float64\" Name=\"Points\" NumberOfComponents=\"3\"/>\n</PPoints>\n",
    );
    for p in pieces {
        s.push_str(&format!("<Piece Source=\"{p}\"/>\n"));
    }
    s.push_str("</PUnstructuredGrid>\n</VTKFile>\n");
    s
}

/// The series file: each output time and its `.pvtu`.
pub fn pvd(entries: &[(f64, String)]) -> String {
    let mut s = String::from(
        "<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"1.0\">\n<Collection>\n",
    );
    for (t, f) in entries {
        s.push_str(&format!(
            "<DataSet timestep=\"{t:e}\" part=\"0\" file=\"{f}\"/>\n"
        ));
    }
    s.push_str("</Collection>\n</VTKFile>\n");
    s
}

/// Read a `.vtu` written by [`vtu`] back (for tests and checks).
pub fn read_vtu(b: &[u8]) -> Result<Piece, String> {
    let mark = b"<AppendedData encoding=\"raw\">\n_";
    let start = b
        .windows(mark.len())
        .position(|w| w == mark)
        .ok_or("no appended data")?
        + mark.len();
    let head = std::str::from_utf8(&b[..start]).map_err(|_| "header is not UTF-8")?;
    let attr = |tag: &str, key: &str| -> Option<String> {
        let k = format!("{key}=\"");
        let i = tag.find(&k)? + k.len();
        Some(tag[i..].split('"').next()?.to_string())
    };
    let array = |name: &str| -> Result<&[u8], String> {
        let tag = head
            .split("<DataArray")
            .find(|t| attr(t, "Name").as_deref() == Some(name))
            .ok_or(format!("no array {name}"))?;
        let off: usize = attr(tag, "offset")
            .and_then(|o| o.parse().ok())
            .ok_or(format!("no offset for {name}"))?;
        let at = start + off;
        let len = u64::from_le_bytes(b.get(at..at + 8).ok_or("truncated")?.try_into().expect("8"))
            as usize;
        b.get(at + 8..at + 8 + len)
            .ok_or(format!("{name} truncated"))
    };
    let f64s = |x: &[u8]| -> Vec<f64> {
        x.chunks_exact(8)
            .map(|c| f64::from_le_bytes(c.try_into().expect("8")))
            .collect()
    };
    let triples =
        |v: Vec<f64>| -> Vec<[f64; 3]> { v.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect() };
    Ok(Piece {
        points: triples(f64s(array("Points")?)),
        velocity: triples(f64s(array("velocity")?)),
        pressure: f64s(array("pressure")?),
        kind: array("kind")?.to_vec(),
        partition: array("partition")?
            .chunks_exact(4)
            .map(|c| i32::from_le_bytes(c.try_into().expect("4")))
            .collect(),
    })
}

/// The file name (in `vtk/`) of partition `k`'s piece of step `step`.
pub fn piece_name(step: u64, k: usize) -> String {
    format!("step{step:07}_p{k}.vtu")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn vtu_round_trips() {
        let lat = Lattice::<2>::new(0.25, [4, 4], 2);
        let u: [Vec<f64>; 2] =
            std::array::from_fn(|a| (0..lat.len()).map(|i| (i * (a + 1)) as f64 * 0.5).collect());
        let p: Vec<f64> = (0..lat.len()).map(|i| -(i as f64)).collect();
        let piece = Piece::of(&lat, &u, &p, 3);
        let back = read_vtu(&vtu(&piece)).unwrap();
        assert_eq!(back, piece);
        assert_eq!(back.points[5], [lat.pos[0][5], lat.pos[1][5], 0.0]);
        assert_eq!(back.velocity[7], [3.5, 7.0, 0.0]);
        assert!(pvtu(&["a.vtu".into()]).contains("<Piece Source=\"a.vtu\"/>"));
    }
}
