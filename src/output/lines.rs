//! Line profiles (`lines/*.csv`): computed values along lines through the domain, with
//! reference columns (the analytic solution, or Ghia et al. 1982 at their tabulated points).

use crate::flows::Flow;
use crate::lattice::Lattice;
use std::collections::BTreeMap;
use std::fmt::Write;

/// Ghia, Ghia & Shin (1982), 2D cavity centre lines (Re 100 and 1000), embedded.
pub const GHIA_CSV: &str = include_str!("../../reference/ghia1982.csv");

/// Albensoeder & Kuhlmann (2005), 3D cube centre lines at Re 1000, embedded (the file's
/// header gives the source and the change of axes).
pub const ALBENSOEDER_CSV: &str = include_str!("../../reference/albensoeder2005.csv");

/// Reference points: (line name, coordinate, value).
pub type RefPoints = Vec<(String, f64, f64)>;

/// The citation of a reference table, by the name its comparison files carry.
pub fn citation(source: &str) -> &'static str {
    match source {
        "ghia1982" => "Ghia, Ghia & Shin (1982), J. Comput. Phys. 48, 387-411",
        "albensoeder2005" => {
            "Albensoeder & Kuhlmann (2005), J. Comput. Phys. 206, 536-558 (uniform lid)"
        }
        _ => "unknown",
    }
}

/// The reference of a cavity: (source, points) for the lattice's dimension and Reynolds
/// number, or None where none is tabulated.
pub fn cavity_reference(dims: usize, reynolds: f64) -> Option<(&'static str, RefPoints)> {
    let re = |r: f64| (reynolds - r).abs() < 1e-9;
    match dims {
        2 if re(100.0) || re(1000.0) => Some((
            "ghia1982",
            ghia()
                .into_iter()
                .map(|(l, c, a, b)| (l, c, if re(100.0) { a } else { b }))
                .collect(),
        )),
        3 if re(1000.0) => Some((
            "albensoeder2005",
            table_rows(ALBENSOEDER_CSV)
                .filter_map(|(name, v)| Some((name, *v.first()?, *v.get(1)?)))
                .collect(),
        )),
        _ => None,
    }
}

/// One line of Ghia's table: (line name, coordinate, value at Re 100, value at Re 1000).
pub fn ghia() -> Vec<(String, f64, f64, f64)> {
    table_rows(GHIA_CSV)
        .filter_map(|(name, v)| Some((name, *v.first()?, *v.get(1)?, *v.get(2)?)))
        .collect()
}

/// The data rows of an embedded reference table (`#` comments and the `line,…` header
/// skipped): the line name, then the numeric fields. A row that does not parse is left
/// out (the tables are this crate's own, checked by the tests).
fn table_rows(text: &'static str) -> impl Iterator<Item = (String, Vec<f64>)> {
    csv::ReaderBuilder::new()
        .comment(Some(b'#'))
        .from_reader(text.as_bytes())
        .into_deserialize::<(String, Vec<f64>)>()
        .filter_map(Result::ok)
}

/// A comparison with a reference table: its source name, the max |computed − reference|
/// per line.
pub type Compared = (&'static str, BTreeMap<String, f64>);

/// A CSV file of a line: name and content.
pub struct LineFile {
    pub name: String,
    pub csv: String,
}

/// Lattice nodes along axis `along` through the point `at` (other coordinates), with
/// values interpolated multilinearly where `at` falls between lattice lines.
fn line_points<const D: usize>(lat: &Lattice<D>, along: usize, at: [f64; D]) -> Vec<[f64; D]> {
    (0..=lat.cells[along])
        .map(|k| {
            let mut x = at;
            x[along] = k as f64 * lat.dp;
            x
        })
        .collect()
}

/// Lines for an analytic case: y = 0.5 in 2D, y = z = 0.5 in 3D (coordinates scaled by
/// the domain), x varying.
pub fn analytic_lines<const D: usize>(
    lat: &Lattice<D>,
    flow: &Flow,
    u: &[Vec<f64>; D],
    p: &[f64],
    t: f64,
) -> Vec<LineFile> {
    let mid: [f64; D] = std::array::from_fn(|a| 0.5 * lat.cells[a] as f64 * lat.dp);
    let names = ["u", "v", "w"];
    let mut csv = String::from("x");
    for n in names.iter().take(D) {
        let _ = write!(csv, ",{n},{n}_exact");
    }
    csv.push_str(",speed,speed_exact,p,p_exact\n");
    for x in line_points(lat, 0, mid) {
        let (ue, pe) = flow.exact::<D>(&x, t).unwrap_or(([0.0; D], 0.0));
        let uc: [f64; D] = std::array::from_fn(|a| lat.interpolate(&u[a], &x));
        let _ = write!(csv, "{:.10}", x[0]);
        for a in 0..D {
            let _ = write!(csv, ",{:.12e},{:.12e}", uc[a], ue[a]);
        }
        let s = uc.iter().map(|v| v * v).sum::<f64>().sqrt();
        let se = ue.iter().map(|v| v * v).sum::<f64>().sqrt();
        let _ = writeln!(
            csv,
            ",{s:.12e},{se:.12e},{:.12e},{pe:.12e}",
            lat.interpolate(p, &x)
        );
    }
    let name = if D == 2 { "y0.5" } else { "y0.5_z0.5" };
    vec![LineFile {
        name: format!("{name}.csv"),
        csv,
    }]
}

/// Cavity centre lines. 2D: u along x = 0.5 (y varying) and v along y = 0.5 (x varying),
/// plus the comparison with Ghia at their points when Re is 100 or 1000. 3D: u along
/// x = y = 0.5 (z varying) and w along y = z = 0.5 (x varying), plus the comparison with
/// Albensoeder & Kuhlmann (2005) at Re 1000 (tabulated for a uniform lid: with the
/// regularised one the profiles differ near the lid even when both are converged).
/// Returns the files and, where a reference is tabulated, its source name and the max
/// |computed − reference| per line.
pub fn cavity_lines<const D: usize>(
    lat: &Lattice<D>,
    u: &[Vec<f64>; D],
    reynolds: f64,
) -> (Vec<LineFile>, Option<Compared>) {
    let len: [f64; D] = std::array::from_fn(|a| lat.cells[a] as f64 * lat.dp);
    let mid: [f64; D] = std::array::from_fn(|a| 0.5 * len[a]);
    let top = D - 1;
    // (file name, axis along which the line runs, velocity component)
    let specs: [(&str, usize, usize); 2] = if D == 2 {
        [("u_x0.5", 1, 0), ("v_y0.5", 0, 1)]
    } else {
        [("u_x0.5_y0.5", top, 0), ("w_y0.5_z0.5", 0, top)]
    };
    let mut files = Vec::new();
    let mut errs = BTreeMap::new();
    let reference = cavity_reference(D, reynolds);
    for (name, along, comp) in specs {
        let samples: Vec<(f64, f64)> = line_points(lat, along, mid)
            .iter()
            .map(|x| (x[along] / len[along], lat.interpolate(&u[comp], x)))
            .collect();
        let mut csv = format!("coordinate,{}\n", ["u", "v", "w"][comp]);
        for (c, v) in &samples {
            let _ = writeln!(csv, "{c:.10},{v:.12e}");
        }
        files.push(LineFile {
            name: format!("{name}.csv"),
            csv,
        });
        if let Some((source, table)) = &reference {
            let (file, worst) = compare(&samples, name, source, table);
            files.push(file);
            errs.insert(name.to_string(), worst);
        }
    }
    (files, reference.map(|(source, _)| (source, errs)))
}

/// One line against a reference table: the line's value at each tabulated coordinate by
/// linear interpolation between its samples (coordinate scaled by the domain, value) —
/// the lattice's multilinear interpolation restricted to the line, which runs through
/// lattice nodes along its axis. Returns the comparison file `<line>_<source>.csv` and
/// the max |computed − reference|.
fn compare(samples: &[(f64, f64)], name: &str, source: &str, table: &RefPoints) -> (LineFile, f64) {
    let at = |c: f64| {
        let k = samples
            .partition_point(|s| s.0 <= c)
            .clamp(1, samples.len().max(2) - 1);
        let ((x0, v0), (x1, v1)) = (samples[k - 1], samples[k]);
        v0 + (v1 - v0) * (c - x0) / (x1 - x0)
    };
    let mut csv = format!("coordinate,computed,{source}\n");
    let mut worst = 0.0f64;
    for (_, c, r) in table.iter().filter(|r| r.0 == name) {
        let v = at(*c);
        worst = worst.max((v - r).abs());
        let _ = writeln!(csv, "{c:.4},{v:.8},{r:.5}");
    }
    let file = LineFile {
        name: format!("{name}_{source}.csv"),
        csv,
    };
    (file, worst)
}

/// The comparison of a finished cavity run's saved centre lines (`lines/<line>.csv`) with
/// the reference tabulated for its dimension and Reynolds number, for runs whose metrics
/// carry none (made before the reference or this comparison existed): the same
/// interpolation as at the end of a run, from the saved samples (12 significant digits).
/// Writes the `<line>_<source>.csv` files beside the lines; None where no reference is
/// tabulated or a line file is missing.
pub fn compare_saved(
    lines: &std::path::Path,
    dims: usize,
    reynolds: f64,
) -> Result<Option<Compared>, crate::error::RunError> {
    use crate::error::RunError;
    let Some((source, table)) = cavity_reference(dims, reynolds) else {
        return Ok(None);
    };
    let mut names: Vec<&str> = table.iter().map(|r| r.0.as_str()).collect();
    names.dedup();
    let mut errs = BTreeMap::new();
    for name in names {
        let path = lines.join(format!("{name}.csv"));
        let Ok(text) = std::fs::read_to_string(&path) else {
            return Ok(None);
        };
        let samples: Vec<(f64, f64)> = csv::Reader::from_reader(text.as_bytes())
            .into_deserialize::<(f64, f64)>()
            .collect::<Result<_, _>>()
            .map_err(|e| {
                RunError::Usage(format!(
                    "{}: not a table of (coordinate, value): {e}",
                    path.display()
                ))
            })?;
        if samples.len() < 2 {
            return Err(RunError::Usage(format!(
                "{}: fewer than two samples",
                path.display()
            )));
        }
        let (file, worst) = compare(&samples, name, source, &table);
        let out = lines.join(&file.name);
        crate::output::rundir::write_atomic(&out, file.csv.as_bytes())?;
        errs.insert(name.to_string(), worst);
    }
    Ok(Some((source, errs)))
}

/// Every particle's position, kind, velocity and pressure (global numbering), as CSV with
/// round-trip precision.
pub fn fields_csv<const D: usize>(lat: &Lattice<D>, u: &[Vec<f64>; D], p: &[f64]) -> String {
    use std::fmt::Write;
    let axes = ["x", "y", "z"];
    let comps = ["u", "v", "w"];
    let mut s = String::with_capacity(lat.len() * (24 * (2 * D + 1) + 8));
    s.push_str("index,");
    for a in axes.iter().take(D) {
        let _ = write!(s, "{a},");
    }
    s.push_str("kind,");
    for c in comps.iter().take(D) {
        let _ = write!(s, "{c},");
    }
    s.push_str("p\n");
    for i in 0..lat.len() {
        let _ = write!(s, "{i},");
        for a in 0..D {
            let _ = write!(s, "{},", lat.pos[a][i]);
        }
        let _ = write!(s, "{},", lat.kind[i] as u8);
        for a in 0..D {
            let _ = write!(s, "{:e},", u[a][i]);
        }
        let _ = writeln!(s, "{:e}", p[i]);
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every row of the embedded tables is read: Ghia's 17 points on each of its two lines
    /// with both Reynolds numbers, Albensoeder & Kuhlmann's 17 on each of theirs.
    #[test]
    fn the_reference_tables_are_read_whole() {
        let g = ghia();
        for line in ["u_x0.5", "v_y0.5"] {
            assert_eq!(g.iter().filter(|r| r.0 == line).count(), 17, "{line}");
        }
        assert_eq!(g[1], ("u_x0.5".to_string(), 0.9766, 0.84123, 0.65928));
        let (_, a) = cavity_reference(3, 1000.0).unwrap();
        for line in ["u_x0.5_y0.5", "w_y0.5_z0.5"] {
            assert_eq!(a.iter().filter(|r| r.0 == line).count(), 17, "{line}");
        }
        assert_eq!(cavity_reference(2, 100.0).unwrap().1.len(), 34);
    }

    /// A 3D cavity at Re 1000 is compared with Albensoeder & Kuhlmann whatever its lid: a
    /// field equal to the reference's linear interpolant along the lines would differ by
    /// the interpolation alone; a zero field differs by the reference's largest value.
    #[test]
    fn the_3d_cavity_at_re_1000_is_compared_with_its_reference() {
        let lat = Lattice::<3>::new(1.0 / 8.0, [8, 8, 8], 1);
        let u: [Vec<f64>; 3] = std::array::from_fn(|_| vec![0.0; lat.len()]);
        let (files, compared) = cavity_lines(&lat, &u, 1000.0);
        let (source, errs) = compared.expect("a reference at Re 1000");
        assert_eq!(source, "albensoeder2005");
        assert!(citation(source).contains("Albensoeder"));
        assert_eq!(files.len(), 4, "two lines and their comparisons");
        assert!(
            files
                .iter()
                .any(|f| f.name == "u_x0.5_y0.5_albensoeder2005.csv")
        );
        // The lid end of u_x0.5_y0.5 is u = 1 in the table: the zero field misses it by 1.
        assert!((errs["u_x0.5_y0.5"] - 1.0).abs() < 1e-12, "{errs:?}");
        assert!(errs["w_y0.5_z0.5"] > 0.2, "{errs:?}");
        // A field that varies along the lines: the comparison from the saved line files is
        // the one made at the end of the run, to the files' 12 digits.
        let u: [Vec<f64>; 3] = std::array::from_fn(|a| {
            (0..lat.len())
                .map(|i| (3.0 * lat.pos[2][i] + a as f64).sin() * lat.pos[0][i].cos())
                .collect()
        });
        let (files, compared) = cavity_lines(&lat, &u, 1000.0);
        let dir = tempfile::tempdir().unwrap();
        for f in files.iter().filter(|f| !f.name.contains("albensoeder")) {
            std::fs::write(dir.path().join(&f.name), &f.csv).unwrap();
        }
        let (_, errs) = compared.unwrap();
        let (source, saved) = compare_saved(dir.path(), 3, 1000.0).unwrap().unwrap();
        assert_eq!(source, "albensoeder2005");
        for (line, e) in &errs {
            assert!(
                (saved[line] - e).abs() < 1e-10,
                "{line}: {} vs {e}",
                saved[line]
            );
        }
        let written = dir.path().join("w_y0.5_z0.5_albensoeder2005.csv");
        let again = files
            .iter()
            .find(|f| f.name == "w_y0.5_z0.5_albensoeder2005.csv");
        assert_eq!(
            std::fs::read_to_string(written).unwrap(),
            again.unwrap().csv
        );
        assert!(compare_saved(dir.path(), 3, 400.0).unwrap().is_none());
        // No 3D table at other Reynolds numbers: the lines alone.
        let (files, compared) = cavity_lines(&lat, &u, 400.0);
        assert!(compared.is_none() && files.len() == 2);
    }
}
