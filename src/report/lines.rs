//! Line-profile charts of `eisph report` (the paper's Fig. 7, 9 and 11): for each group of
//! runs (one case), each line file in `lines/`, the computed profile of every run over
//! the exact one (analytic cases: the velocity magnitude and the pressure, columns `q`
//! and `q_exact`) or over the reference points (cavity: the `<line>_<source>.csv` files
//! beside the line, columns coordinate, computed, reference).

use crate::error::RunError;
use crate::plot::{self as chart, Chart};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::fmt::Write;
use std::path::{Path, PathBuf};

/// What the chart needs of a run.
pub struct RunLines {
    pub dir: PathBuf,
    pub label: String,
    /// Runs of one group share charts.
    pub group: String,
    pub dp: f64,
}

/// A CSV file: header and numeric rows.
struct Table {
    header: Vec<String>,
    rows: Vec<Vec<f64>>,
}

fn read_csv(p: &Path) -> Option<Table> {
    let mut r = csv::Reader::from_path(p).ok()?;
    let header = r.headers().ok()?.iter().map(str::to_string).collect();
    let rows = r
        .records()
        .map_while(Result::ok)
        .map(|rec| rec.iter().map(|f| f.parse().unwrap_or(f64::NAN)).collect())
        .collect();
    Some(Table { header, rows })
}

impl Table {
    fn col(&self, name: &str) -> Option<Vec<(f64, f64)>> {
        let k = self.header.iter().position(|h| h == name)?;
        Some(
            self.rows
                .iter()
                .filter_map(|r| Some((*r.first()?, *r.get(k)?)))
                .filter(|(x, y)| x.is_finite() && y.is_finite())
                .collect(),
        )
    }
}

/// One chart: computed curves, an exact curve, reference points.
struct LineChart {
    title: String,
    x_label: String,
    y_label: String,
    computed: Vec<(String, Vec<(f64, f64)>)>,
    exact: Option<Vec<(f64, f64)>>,
    reference: Option<(String, Vec<(f64, f64)>)>,
}

impl LineChart {
    /// Whether any computed point is finite, with a range of coordinates.
    fn has_data(&self) -> bool {
        let xs: Vec<f64> = self
            .computed
            .iter()
            .flat_map(|c| c.1.iter().map(|p| p.0))
            .collect();
        let (lo, hi) = xs
            .iter()
            .fold((f64::MAX, f64::MIN), |(a, b), &x| (a.min(x), b.max(x)));
        hi > lo
    }
}

impl Chart for LineChart {
    fn size(&self) -> (u32, u32) {
        (760, 520)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let all = self
            .computed
            .iter()
            .flat_map(|c| c.1.iter())
            .chain(self.exact.iter().flatten())
            .chain(self.reference.iter().flat_map(|r| r.1.iter()));
        let (x0, x1, y0, y1) = all.fold(
            (f64::MAX, f64::MIN, f64::MAX, f64::MIN),
            |(a, b, c, d), &(x, y)| (a.min(x), b.max(x), c.min(y), d.max(y)),
        );
        // Room above the data for the legend.
        let span = (y1 - y0).abs().max(1e-12);
        let (below, above) = (0.06 * span, 0.45 * span);
        let mut ch = ChartBuilder::on(root)
            .caption(&self.title, ("sans-serif", 19))
            .margin(15)
            .margin_right(25)
            .x_label_area_size(48)
            .y_label_area_size(72)
            .build_cartesian_2d(x0..x1, (y0 - below)..(y1 + above))
            .map_err(|e| e.to_string())?;
        ch.configure_mesh()
            .x_desc(&self.x_label)
            .y_desc(&self.y_label)
            .x_label_formatter(&|v| chart::tick(*v))
            .y_label_formatter(&|v| format!("{:.3}", if v.abs() < 1e-9 { 0.0 } else { *v }))
            .label_style(("sans-serif", 13))
            .axis_desc_style(("sans-serif", 15))
            .draw()
            .map_err(|e| e.to_string())?;
        if let Some(e) = &self.exact {
            ch.draw_series(LineSeries::new(e.clone(), BLACK.stroke_width(2)))
                .map_err(|e| e.to_string())?
                .label("exact")
                .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], BLACK));
        }
        for (k, (label, pts)) in self.computed.iter().enumerate() {
            let c = chart::PALETTE[k % chart::PALETTE.len()];
            ch.draw_series(LineSeries::new(pts.clone(), c.stroke_width(1)))
                .map_err(|e| e.to_string())?
                .label(label.as_str())
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], c));
        }
        if let Some((label, pts)) = &self.reference {
            ch.draw_series(pts.iter().map(|&q| Cross::new(q, 5, BLACK.stroke_width(2))))
                .map_err(|e| e.to_string())?
                .label(label.as_str())
                .legend(|(x, y)| Cross::new((x + 9, y), 5, BLACK.stroke_width(2)));
        }
        chart::legend(&mut ch, SeriesLabelPosition::UpperRight)?;
        Ok(())
    }
}

fn quantity_label(q: &str) -> &str {
    match q {
        "speed" => "velocity magnitude |u| (u_ref)",
        "p" => "pressure p (ρ u_ref²)",
        "u" => "u (u_ref)",
        "v" => "v (u_ref)",
        "w" => "w (u_ref)",
        other => other,
    }
}

/// Draw the charts into `out` and add their section to the report.
pub fn line_charts(runs: &[RunLines], s: &mut String, out: &Path) -> Result<(), RunError> {
    let mut groups: Vec<(&str, Vec<&RunLines>)> = Vec::new();
    let has_lines = |r: &&RunLines| {
        std::fs::read_dir(r.dir.join("lines")).is_ok_and(|d| {
            d.filter_map(|e| e.ok())
                .any(|e| e.path().extension().is_some_and(|x| x == "csv"))
        })
    };
    for r in runs.iter().filter(has_lines) {
        match groups.iter_mut().find(|g| g.0 == r.group) {
            Some(g) => g.1.push(r),
            None => groups.push((&r.group, vec![r])),
        }
    }
    for (group, mut g) in groups {
        g.sort_by(|a, b| b.dp.total_cmp(&a.dp));
        let finest = g.last().expect("a group has a run");
        let mut files: Vec<PathBuf> = std::fs::read_dir(finest.dir.join("lines"))
            .map_err(|e| RunError::io(&finest.dir.join("lines"), e))?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.extension().is_some_and(|x| x == "csv"))
            .collect();
        files.sort();
        let stem = |p: &Path| {
            p.file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_default()
        };
        let _ = writeln!(s, "\n## Line profiles: {group}\n");
        for f in &files {
            let Some(t) = read_csv(f) else { continue };
            let name = stem(f);
            // Reference files (coordinate, computed, source) are drawn with their line;
            // the extrema tables (`extrema_<source>.csv`) are not profiles.
            if (t.header.len() == 3 && t.header[1] == "computed") || name.starts_with("extrema_") {
                continue;
            }
            let pairs: Vec<&str> = t
                .header
                .iter()
                .skip(1)
                .filter(|h| t.header.contains(&format!("{h}_exact")))
                .map(String::as_str)
                .collect();
            let quantities: Vec<&str> = if pairs.is_empty() {
                t.header.iter().skip(1).map(String::as_str).collect()
            } else if pairs.contains(&"speed") {
                vec!["speed", "p"]
            } else {
                pairs.clone()
            };
            for q in quantities {
                let computed = g
                    .iter()
                    .filter_map(|r| {
                        let t = read_csv(&r.dir.join("lines").join(format!("{name}.csv")))?;
                        Some((r.label.clone(), t.col(q)?))
                    })
                    .collect();
                let exact = if pairs.is_empty() {
                    None
                } else {
                    t.col(&format!("{q}_exact"))
                };
                // A reference file beside the line: <line>_<source>.csv.
                let reference = files
                    .iter()
                    .filter(|p| stem(p).starts_with(&format!("{name}_")))
                    .find_map(|p| {
                        let r = read_csv(p)?;
                        (r.header.len() == 3 && r.header[1] == "computed")
                            .then(|| Some((r.header[2].clone(), r.col(&r.header[2].clone())?)))?
                    });
                let c = LineChart {
                    title: format!("{group}: {q} along {name}"),
                    x_label: format!("{} (L_ref)", t.header[0]),
                    y_label: quantity_label(q).to_string(),
                    computed,
                    exact,
                    reference,
                };
                // A chart needs finite data (an empty range would stall the axis layout).
                if !c.has_data() {
                    continue;
                }
                let file = chart::file_stem(&format!("line-{group}-{name}-{q}"));
                chart::write(&c, out, &file).map_err(RunError::Internal)?;
                let _ = writeln!(s, "![{q} along {name}]({file}.svg)\n");
            }
        }
    }
    Ok(())
}
