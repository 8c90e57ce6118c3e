//! The tabulated solutions of the lid-driven cavity (embedded from `reference/`), their
//! citations, and which of them a run's problem is compared with.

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
    /// The line it lies on (a centre line's name, as the cavity's line files carry).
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
pub const REGULARISED_DIFFERS: &str = concat!(
    "tabulated for a uniform lid; this run's lid is regularised, so the two converged ",
    "solutions differ near the lid: not an error of this run"
);

impl CavityProblem {
    /// A unit square (cube) with a uniform lid at speed 1: the tabulated problem (tests).
    #[cfg(test)]
    pub fn square(dims: usize, reynolds: f64) -> Self {
        CavityProblem {
            dims,
            reynolds,
            lid_speed: 1.0,
            uniform_lid: true,
            equal_sides: true,
        }
    }

    /// A cavity profile's problem (None for other cases).
    pub fn of(p: &crate::profile::Profile) -> Option<Self> {
        let crate::profile::Case::LidDrivenCavity { lid, lid_speed, .. } = p.case else {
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

#[cfg(test)]
mod tests {
    use super::*;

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
        let a = &cavity_references(&CavityProblem::square(3, 1000.0))[0];
        assert_eq!(a.source, "albensoeder2005");
        for line in ["u_x0.5_y0.5", "w_y0.5_z0.5"] {
            assert_eq!(
                a.points.iter().filter(|r| r.0 == line).count(),
                17,
                "{line}"
            );
        }
        let r100 = cavity_references(&CavityProblem::square(2, 100.0));
        assert_eq!(r100[0].source, "marchi2009");
        assert_eq!(r100[0].extrema.len(), 3);
        assert_eq!(r100[0].extrema[2].value, -0.2538030);
        assert_eq!(r100[1].points.len(), 34);
        let r1000 = cavity_references(&CavityProblem::square(2, 1000.0));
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
        assert!(cavity_references(&CavityProblem::square(2, 400.0)).is_empty());
    }
}
