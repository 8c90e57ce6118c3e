//! Line profiles (`lines/*.csv`): computed values along lines through the domain, with
//! reference columns (the analytic solution, or Ghia et al. 1982 at their tabulated points).

use crate::flows::Flow;
use crate::lattice::Lattice;
use std::collections::BTreeMap;
use std::fmt::Write;

/// Ghia, Ghia & Shin (1982), 2D cavity centre lines (Re 100 and 1000), embedded.
pub const GHIA_CSV: &str = include_str!("../../reference/ghia1982.csv");

/// Botella & Peyret (1998), the 2D cavity's centre lines at Re 1000 from a Chebyshev
/// collocation with the corner singularity subtracted (7 digits), embedded.
pub const BOTELLA_PEYRET_CSV: &str = include_str!("../../reference/botella_peyret1998.csv");

/// Botella & Peyret (1998), Table 6: the centre-line extrema at Re 1000, embedded.
pub const BOTELLA_PEYRET_EXTREMA_CSV: &str =
    include_str!("../../reference/botella_peyret1998_extrema.csv");

/// Marchi, Suero & Araki (2009): the centre-line extrema at Re 100 (1024² grid, Richardson
/// extrapolation), embedded.
pub const MARCHI_CSV: &str = include_str!("../../reference/marchi2009_re100.csv");

/// Albensoeder & Kuhlmann (2005), 3D cube centre lines at Re 1000, embedded (the file's
/// header gives the source and the change of axes).
pub const ALBENSOEDER_CSV: &str = include_str!("../../reference/albensoeder2005.csv");

/// Reference points: (line name, coordinate, value).
pub type RefPoints = Vec<(String, f64, f64)>;

/// A tabulated extremum of a centre line.
#[derive(Debug, Clone, PartialEq)]
pub struct RefExtremum {
    /// "u_min", "v_max" or "v_min": the sign says which extremum.
    pub quantity: String,
    /// The line it lies on (a line name of [`cavity_lines`]).
    pub line: String,
    pub value: f64,
    /// Where on the line (scaled by the domain), where the source gives it.
    pub coordinate: Option<f64>,
}

/// One reference of a cavity: its source name, its points on the centre lines and its
/// extrema (either may be empty).
#[derive(Debug, Clone)]
pub struct Reference {
    pub source: &'static str,
    pub points: RefPoints,
    pub extrema: Vec<RefExtremum>,
}

/// The citation of a reference table, by the name its comparison files carry.
pub fn citation(source: &str) -> &'static str {
    match source {
        "ghia1982" => "Ghia, Ghia & Shin (1982), J. Comput. Phys. 48, 387-411",
        "botella_peyret1998" => {
            "Botella & Peyret (1998), Comput. Fluids 27, 421-433 (Chebyshev, 7 digits)"
        }
        "marchi2009" => {
            "Marchi, Suero & Araki (2009), J. Braz. Soc. Mech. Sci. Eng. 31, 186-198 \
             (1024², Richardson)"
        }
        "albensoeder2005" => {
            "Albensoeder & Kuhlmann (2005), J. Comput. Phys. 206, 536-558 (uniform lid)"
        }
        _ => "unknown",
    }
}

/// What the comparison of a cavity run with the tabulated references needs of its
/// problem. Every table is for a square (cube) with a uniform lid, velocities in the lid
/// speed: a box of other proportions has none, and a regularised lid's run is compared
/// only beside, marked as another problem (near the lid its converged profiles differ).
#[derive(Debug, Clone, PartialEq)]
pub struct CavityProblem {
    pub dims: usize,
    pub reynolds: f64,
    /// u_ref: the lines' velocities are divided by it before they are compared.
    pub lid_speed: f64,
    pub uniform_lid: bool,
    /// Every edge of the box is as long as the first.
    pub equal_sides: bool,
}

/// What a regularised lid's comparisons carry (they are never the run's reference).
pub const REGULARISED_DIFFERS: &str = "tabulated for a uniform lid; this run's lid is regularised, so the two converged \
     solutions differ near the lid: not an error of this run";

impl CavityProblem {
    /// A cavity profile's problem (None for other cases).
    pub fn of(p: &crate::profile::Profile) -> Option<Self> {
        let crate::profile::Case::LidDrivenCavity { lid, lid_speed } = p.case else {
            return None;
        };
        Some(Self::new(
            p.dimensions,
            p.fluid.reynolds,
            lid_speed,
            lid == crate::profile::LidProfile::Uniform,
            &p.domain.length,
        ))
    }

    /// From a run directory's profile.json (None for other cases or an unreadable one).
    pub fn of_json(v: &serde_json::Value) -> Option<Self> {
        if v["case"]["type"] != "lid_driven_cavity" {
            return None;
        }
        let lengths: Vec<f64> = v["domain"]["length"]
            .as_array()?
            .iter()
            .filter_map(|x| x.as_f64())
            .collect();
        Some(Self::new(
            v["dimensions"].as_u64()? as usize,
            v["fluid"]["reynolds"].as_f64()?,
            v["case"]["lid_speed"].as_f64().unwrap_or(1.0),
            v["case"]["lid"].as_str().unwrap_or("uniform") == "uniform",
            &lengths,
        ))
    }

    fn new(dims: usize, reynolds: f64, lid_speed: f64, uniform_lid: bool, lengths: &[f64]) -> Self {
        let first = lengths.first().copied().unwrap_or(f64::NAN);
        CavityProblem {
            dims,
            reynolds,
            lid_speed,
            uniform_lid,
            equal_sides: lengths.len() == dims
                && lengths
                    .iter()
                    .all(|l| (l - first).abs() <= 1e-12 * first.abs()),
        }
    }
}

/// The references of a cavity problem, the most accurate first: at Re 1000 in 2D Botella
/// & Peyret (lines and extrema) then Ghia, at Re 100 Marchi et al. (extrema) then Ghia, in
/// 3D at Re 1000 Albensoeder & Kuhlmann; empty where none is tabulated or the box is not
/// a square (cube).
pub fn cavity_references(c: &CavityProblem) -> Vec<Reference> {
    if !c.equal_sides {
        return Vec::new();
    }
    let (dims, reynolds) = (c.dims, c.reynolds);
    let re = |r: f64| (reynolds - r).abs() < 1e-9;
    let ghia = |col: usize| Reference {
        source: "ghia1982",
        points: ghia()
            .into_iter()
            .map(|(l, c, a, b)| (l, c, if col == 0 { a } else { b }))
            .collect(),
        extrema: Vec::new(),
    };
    match dims {
        2 if re(1000.0) => vec![
            Reference {
                source: "botella_peyret1998",
                points: points_of(BOTELLA_PEYRET_CSV),
                extrema: extrema_rows(BOTELLA_PEYRET_EXTREMA_CSV),
            },
            ghia(1),
        ],
        2 if re(100.0) => vec![
            Reference {
                source: "marchi2009",
                points: Vec::new(),
                extrema: extrema_rows(MARCHI_CSV),
            },
            ghia(0),
        ],
        3 if re(1000.0) => vec![Reference {
            source: "albensoeder2005",
            points: points_of(ALBENSOEDER_CSV),
            extrema: Vec::new(),
        }],
        _ => Vec::new(),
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

/// The points of an embedded table of one value a point: (line, coordinate, value).
fn points_of(text: &'static str) -> RefPoints {
    table_rows(text)
        .filter_map(|(name, v)| Some((name, *v.first()?, *v.get(1)?)))
        .collect()
}

/// The rows of an embedded table of extrema (`quantity,line,value[,coordinate]`).
fn extrema_rows(text: &'static str) -> Vec<RefExtremum> {
    csv::ReaderBuilder::new()
        .comment(Some(b'#'))
        .flexible(true)
        .from_reader(text.as_bytes())
        .into_deserialize::<(String, String, Vec<f64>)>()
        .filter_map(Result::ok)
        .filter_map(|(quantity, line, v)| {
            Some(RefExtremum {
                quantity,
                line,
                value: *v.first()?,
                coordinate: v.get(1).copied(),
            })
        })
        .collect()
}

/// A line's extremum found from its samples (coordinate, value) on a uniform spacing: the
/// extreme sample, refined by the parabola through it and its two neighbours (error
/// O(spacing³) for a smooth profile). Returns (coordinate, value).
pub fn extremum(samples: &[(f64, f64)], max: bool) -> Option<(f64, f64)> {
    let sign = if max { 1.0 } else { -1.0 };
    let k = (0..samples.len())
        .max_by(|&a, &b| (sign * samples[a].1).total_cmp(&(sign * samples[b].1)))?;
    if k == 0 || k + 1 >= samples.len() {
        return Some(samples[k]);
    }
    let (a, b, c) = (samples[k - 1].1, samples[k].1, samples[k + 1].1);
    let curv = a - 2.0 * b + c;
    if curv == 0.0 {
        return Some(samples[k]);
    }
    let d = (0.5 * (a - c) / curv).clamp(-1.0, 1.0);
    let h = samples[k + 1].0 - samples[k].0;
    Some((samples[k].0 + d * h, b - 0.25 * (a - c) * d))
}

/// An extremum against its reference: (computed coordinate, computed value, reference).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ExtremumFound {
    pub coordinate: f64,
    pub computed: f64,
    pub reference: f64,
}

/// A comparison with one reference: its source name, the max |computed − reference| per
/// line over the tabulated points, and the extrema found against the tabulated ones.
#[derive(Debug, Clone)]
pub struct Compared {
    pub source: &'static str,
    pub lines: BTreeMap<String, f64>,
    pub extrema: BTreeMap<String, ExtremumFound>,
    /// Why the reference's problem is not the run's (then it is only beside the run).
    pub differs: Option<&'static str>,
}

impl Compared {
    /// The extrema's file `extrema_<source>.csv`, None without extrema.
    fn extrema_file(&self) -> Option<LineFile> {
        if self.extrema.is_empty() {
            return None;
        }
        let mut csv = format!("quantity,coordinate,computed,{}\n", self.source);
        for (q, e) in &self.extrema {
            let _ = writeln!(
                csv,
                "{q},{:.6},{:.8},{:.7}",
                e.coordinate, e.computed, e.reference
            );
        }
        Some(LineFile {
            name: format!("extrema_{}.csv", self.source),
            csv,
        })
    }
}

/// Every reference of a cavity against the lines' samples (line name → samples): the
/// comparison files and the comparisons, the most accurate reference first.
fn compare_all(
    samples: &BTreeMap<String, Vec<(f64, f64)>>,
    problem: &CavityProblem,
) -> (Vec<LineFile>, Vec<Compared>) {
    let mut files = Vec::new();
    let mut all = Vec::new();
    // In the lid speed, as the tables are.
    let scale = 1.0 / problem.lid_speed;
    let samples: BTreeMap<String, Vec<(f64, f64)>> = samples
        .iter()
        .map(|(k, s)| (k.clone(), s.iter().map(|&(c, v)| (c, v * scale)).collect()))
        .collect();
    let differs = (!problem.uniform_lid).then_some(REGULARISED_DIFFERS);
    for r in &cavity_references(problem) {
        let mut lines = BTreeMap::new();
        for (name, s) in &samples {
            if r.points.iter().any(|p| &p.0 == name) {
                let (file, worst) = compare(s, name, r.source, &r.points);
                files.push(file);
                lines.insert(name.clone(), worst);
            }
        }
        let mut extrema = BTreeMap::new();
        for e in &r.extrema {
            let Some(s) = samples.get(&e.line) else {
                continue;
            };
            if let Some((coordinate, computed)) = extremum(s, e.quantity.ends_with("max")) {
                extrema.insert(
                    e.quantity.clone(),
                    ExtremumFound {
                        coordinate,
                        computed,
                        reference: e.value,
                    },
                );
            }
        }
        let c = Compared {
            source: r.source,
            lines,
            extrema,
            differs,
        };
        files.extend(c.extrema_file());
        all.push(c);
    }
    (files, all)
}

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
/// compared at Re 1000 with Botella & Peyret (1998) on the lines and at their extrema and
/// with Ghia beside them, at Re 100 with the extrema of Marchi et al. (2009) and Ghia's
/// lines. 3D: u along x = y = 0.5 (z varying) and w along y = z = 0.5 (x varying),
/// compared at Re 1000 with Albensoeder & Kuhlmann (2005) (tabulated for a uniform lid:
/// with the regularised one the profiles differ near the lid even when both are
/// converged). Returns the files and the comparisons, the most accurate reference first.
pub fn cavity_lines<const D: usize>(
    lat: &Lattice<D>,
    u: &[Vec<f64>; D],
    problem: &CavityProblem,
) -> (Vec<LineFile>, Vec<Compared>) {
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
    let mut lines = BTreeMap::new();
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
        lines.insert(name.to_string(), samples);
    }
    let (more, compared) = compare_all(&lines, problem);
    files.extend(more);
    (files, compared)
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

/// The comparisons of a finished cavity run's saved centre lines (`lines/<line>.csv`)
/// with the references of its dimension and Reynolds number, for runs whose metrics carry
/// none (made before the reference or this comparison existed): the same interpolation as
/// at the end of a run, from the saved samples (12 significant digits). Writes the
/// comparison files beside the lines; empty where no reference is tabulated or a line
/// file is missing.
pub fn compare_saved(
    lines: &std::path::Path,
    problem: &CavityProblem,
) -> Result<Vec<Compared>, crate::error::RunError> {
    use crate::error::RunError;
    let references = cavity_references(problem);
    let mut names: Vec<&str> = references
        .iter()
        .flat_map(|r| {
            r.points
                .iter()
                .map(|p| p.0.as_str())
                .chain(r.extrema.iter().map(|e| e.line.as_str()))
        })
        .collect();
    names.sort_unstable();
    names.dedup();
    let mut samples = BTreeMap::new();
    for name in names {
        let path = lines.join(format!("{name}.csv"));
        let Ok(text) = std::fs::read_to_string(&path) else {
            return Ok(Vec::new());
        };
        let s: Vec<(f64, f64)> = csv::Reader::from_reader(text.as_bytes())
            .into_deserialize::<(f64, f64)>()
            .collect::<Result<_, _>>()
            .map_err(|e| {
                RunError::Usage(format!(
                    "{}: not a table of (coordinate, value): {e}",
                    path.display()
                ))
            })?;
        if s.len() < 2 {
            return Err(RunError::Usage(format!(
                "{}: fewer than two samples",
                path.display()
            )));
        }
        samples.insert(name.to_string(), s);
    }
    let (files, compared) = compare_all(&samples, problem);
    for file in files {
        crate::output::rundir::write_atomic(&lines.join(&file.name), file.csv.as_bytes())?;
    }
    Ok(compared)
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

    /// A unit square (cube) with a uniform lid at speed 1.
    fn square(dims: usize, reynolds: f64) -> CavityProblem {
        CavityProblem {
            dims,
            reynolds,
            lid_speed: 1.0,
            uniform_lid: true,
            equal_sides: true,
        }
    }

    /// Every row of the embedded tables is read: Ghia's 17 points on each of its two lines
    /// with both Reynolds numbers, Botella & Peyret's lines and three extrema, Marchi's
    /// three extrema, Albensoeder & Kuhlmann's 17 points on each of theirs.
    #[test]
    fn the_reference_tables_are_read_whole() {
        let g = ghia();
        for line in ["u_x0.5", "v_y0.5"] {
            assert_eq!(g.iter().filter(|r| r.0 == line).count(), 17, "{line}");
        }
        assert_eq!(g[1], ("u_x0.5".to_string(), 0.9766, 0.84123, 0.65928));
        let a = &cavity_references(&square(3, 1000.0))[0];
        assert_eq!(a.source, "albensoeder2005");
        for line in ["u_x0.5_y0.5", "w_y0.5_z0.5"] {
            assert_eq!(
                a.points.iter().filter(|r| r.0 == line).count(),
                17,
                "{line}"
            );
        }
        let r100 = cavity_references(&square(2, 100.0));
        assert_eq!(r100[0].source, "marchi2009");
        assert_eq!(r100[0].extrema.len(), 3);
        assert_eq!(r100[0].extrema[2].value, -0.2538030);
        assert_eq!(r100[1].points.len(), 34);
        let r1000 = cavity_references(&square(2, 1000.0));
        assert_eq!(r1000[0].source, "botella_peyret1998");
        let text_rows = |t: &str| {
            t.lines()
                .filter(|l| !l.starts_with('#') && !l.starts_with("line") && !l.is_empty())
                .count()
        };
        assert_eq!(r1000[0].points.len(), text_rows(BOTELLA_PEYRET_CSV));
        assert!(r1000[0].points.len() > 40);
        assert_eq!(
            r1000[0].extrema[0],
            RefExtremum {
                quantity: "u_min".into(),
                line: "u_x0.5".into(),
                value: -0.3885698,
                coordinate: Some(0.1716968)
            }
        );
        assert_eq!(r1000[1].source, "ghia1982");
        assert!(cavity_references(&square(2, 400.0)).is_empty());
    }

    /// The extremum of a parabola is found exactly from three samples about it, wherever
    /// it falls between them; a monotone profile's extremum is its end sample.
    #[test]
    fn extremum_is_exact_for_a_parabola() {
        for x0 in [0.3, 0.3125, 0.33, 0.36] {
            let s: Vec<(f64, f64)> = (0..=16)
                .map(|k| {
                    let x = k as f64 / 16.0;
                    (x, -0.4 + 3.0 * (x - x0).powi(2))
                })
                .collect();
            let (x, v) = extremum(&s, false).unwrap();
            assert!(
                (x - x0).abs() < 1e-12 && (v + 0.4).abs() < 1e-12,
                "{x0}: {x}, {v}"
            );
        }
        let s: Vec<(f64, f64)> = (0..5).map(|k| (k as f64, k as f64)).collect();
        assert_eq!(extremum(&s, true), Some((4.0, 4.0)));
    }

    /// The 2D cavity at Re 1000: a field equal to Botella & Peyret's profiles is within
    /// the line interpolation of them on the lines and at the extrema, and Ghia's lines
    /// are compared beside them.
    #[test]
    fn the_2d_cavity_at_re_1000_is_compared_with_botella_and_peyret() {
        let n = 128;
        let lat = Lattice::<2>::new(1.0 / n as f64, [n, n], 1);
        // u = the BP u-profile as a function of y, v = the BP v-profile of x: the fields'
        // centre lines are the profiles interpolated linearly between BP's points.
        let bp = &cavity_references(&square(2, 1000.0))[0];
        let profile = |line: &str, c: f64| {
            let mut pts: Vec<(f64, f64)> = bp
                .points
                .iter()
                .filter(|p| p.0 == line)
                .map(|p| (p.1, p.2))
                .collect();
            pts.sort_by(|a, b| a.0.total_cmp(&b.0));
            let k = pts.partition_point(|p| p.0 <= c).clamp(1, pts.len() - 1);
            let ((x0, v0), (x1, v1)) = (pts[k - 1], pts[k]);
            v0 + (v1 - v0) * (c - x0) / (x1 - x0)
        };
        let u = [
            (0..lat.len())
                .map(|i| profile("u_x0.5", lat.pos[1][i]))
                .collect(),
            (0..lat.len())
                .map(|i| profile("v_y0.5", lat.pos[0][i]))
                .collect(),
        ];
        let (files, compared) = cavity_lines(&lat, &u, &square(2, 1000.0));
        assert_eq!(compared.len(), 2);
        let (bpc, gh) = (&compared[0], &compared[1]);
        assert_eq!(bpc.source, "botella_peyret1998");
        for (line, e) in &bpc.lines {
            assert!(*e < 5e-3, "{line}: {e}");
        }
        assert_eq!(bpc.extrema.len(), 3);
        for (q, e) in &bpc.extrema {
            assert!((e.computed - e.reference).abs() < 0.01, "{q}: {e:?}");
        }
        // Ghia's u_min differs from Botella & Peyret's by about 0.006.
        assert!(gh.lines["u_x0.5"] > 0.003, "{:?}", gh.lines);
        for f in [
            "u_x0.5_botella_peyret1998.csv",
            "v_y0.5_ghia1982.csv",
            "extrema_botella_peyret1998.csv",
        ] {
            assert!(files.iter().any(|x| x.name == f), "{f}");
        }
        let dir = tempfile::tempdir().unwrap();
        for f in files
            .iter()
            .filter(|f| f.name == "u_x0.5.csv" || f.name == "v_y0.5.csv")
        {
            std::fs::write(dir.path().join(&f.name), &f.csv).unwrap();
        }
        let saved = compare_saved(dir.path(), &square(2, 1000.0)).unwrap();
        assert_eq!(saved.len(), 2);
        for (q, e) in &saved[0].extrema {
            assert!((e.computed - bpc.extrema[q].computed).abs() < 1e-9, "{q}");
        }
    }

    /// A 3D cavity at Re 1000 is compared with Albensoeder & Kuhlmann: a field equal to the reference's linear interpolant along the lines would differ by
    /// the interpolation alone; a zero field differs by the reference's largest value.
    #[test]
    fn the_3d_cavity_at_re_1000_is_compared_with_its_reference() {
        let lat = Lattice::<3>::new(1.0 / 8.0, [8, 8, 8], 1);
        let u: [Vec<f64>; 3] = std::array::from_fn(|_| vec![0.0; lat.len()]);
        let (files, compared) = cavity_lines(&lat, &u, &square(3, 1000.0));
        assert_eq!(compared.len(), 1);
        let (source, errs) = (compared[0].source, &compared[0].lines);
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
        let (files, compared) = cavity_lines(&lat, &u, &square(3, 1000.0));
        let dir = tempfile::tempdir().unwrap();
        for f in files.iter().filter(|f| !f.name.contains("albensoeder")) {
            std::fs::write(dir.path().join(&f.name), &f.csv).unwrap();
        }
        let errs = &compared[0].lines;
        let saved = compare_saved(dir.path(), &square(3, 1000.0)).unwrap();
        assert_eq!(saved[0].source, "albensoeder2005");
        let saved = &saved[0].lines;
        for (line, e) in errs {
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
        assert!(
            compare_saved(dir.path(), &square(3, 400.0))
                .unwrap()
                .is_empty()
        );
        // No 3D table at other Reynolds numbers: the lines alone.
        let (files, compared) = cavity_lines(&lat, &u, &square(3, 400.0));
        assert!(compared.is_empty() && files.len() == 2);
    }

    /// The tables are for a unit-speed uniform lid on a square: another lid speed compares
    /// in its units; a regularised lid only beside, marked; another box not at all.
    #[test]
    fn only_the_tabulated_problem_is_compared_with_the_tables() {
        let n = 32;
        let lat = Lattice::<2>::new(1.0 / n as f64, [n, n], 1);
        let u = [
            (0..lat.len()).map(|i| lat.pos[1][i] - 0.5).collect(),
            (0..lat.len()).map(|i| 0.5 - lat.pos[0][i]).collect(),
        ];
        let (_, base) = cavity_lines(&lat, &u, &square(2, 100.0));
        assert!(base.iter().all(|c| c.differs.is_none()));
        // Twice the lid speed, twice the velocities: the same comparison.
        let u2 = [
            u[0].iter().map(|x| 2.0 * x).collect(),
            u[1].iter().map(|x| 2.0 * x).collect(),
        ];
        let fast = CavityProblem {
            lid_speed: 2.0,
            ..square(2, 100.0)
        };
        let (_, twice) = cavity_lines(&lat, &u2, &fast);
        for (a, b) in base.iter().zip(&twice) {
            for (q, e) in &a.extrema {
                assert!((e.computed - b.extrema[q].computed).abs() < 1e-12, "{q}");
            }
            assert_eq!(a.lines, b.lines);
        }
        let regularised = CavityProblem {
            uniform_lid: false,
            ..square(2, 100.0)
        };
        let (_, beside) = cavity_lines(&lat, &u, &regularised);
        assert_eq!(beside.len(), base.len());
        assert!(
            beside
                .iter()
                .all(|c| c.differs == Some(REGULARISED_DIFFERS))
        );
        let wide = CavityProblem {
            equal_sides: false,
            ..square(2, 100.0)
        };
        assert!(cavity_lines(&lat, &u, &wide).1.is_empty());
        let v: serde_json::Value = serde_json::json!({
            "dimensions": 2, "case": {"type": "lid_driven_cavity", "lid": "regularised"},
            "domain": {"length": [2.0, 1.0]}, "fluid": {"reynolds": 100.0}
        });
        let p = CavityProblem::of_json(&v).unwrap();
        assert!(!p.uniform_lid && !p.equal_sides && p.lid_speed == 1.0);
    }
}
