//! The supplementary's ablation figure: FID, Acc, Div and MM of PMC against cov_f (log axis), with
//! 95% intervals, the real row and the baselines as horizontal reference lines.

use crate::suite::{ActionRow, Report};
use crate::{Error, Result};
use plotters::prelude::*;
use std::path::Path;

fn pe<E: std::fmt::Display>(e: E) -> Error {
    Error::Io(format!("plot: {e}"))
}

/// cov_f of a `pmc cov_f=...` row.
pub fn cov_f_of(name: &str) -> Option<f64> {
    name.strip_prefix("pmc cov_f=").and_then(|s| s.parse().ok())
}

/// Writes the 2 x 2 PNG of FID / Acc / Div / MM against cov_f.
pub fn cov_f_ablation(rep: &Report, out: &Path) -> Result<()> {
    let mut pmc: Vec<(f64, &ActionRow)> = rep.action_conditioned.iter().filter_map(|r| cov_f_of(&r.name).map(|c| (c, r))).filter(|(c, _)| *c > 0.0).collect();
    pmc.sort_by(|a, b| a.0.total_cmp(&b.0));
    if pmc.len() < 2 {
        return Err(Error::Input("plot: needs PMC rows at >= 2 positive cov_f values".into()));
    }
    let refs: Vec<&ActionRow> = rep.action_conditioned.iter().filter(|r| cov_f_of(&r.name).is_none()).collect();
    let root = BitMapBackend::new(out, (1200, 980)).into_drawing_area();
    root.fill(&WHITE).map_err(pe)?;
    // Four panels above, one shared legend strip below (so no legend hides a curve).
    let (plots, legend) = root.split_vertically(900);
    let panels = plots.split_evenly((2, 2));
    let (x0, x1) = (pmc[0].0 / 2.0, pmc[pmc.len() - 1].0 * 2.0);
    const PMC: RGBColor = RGBColor(200, 60, 40);
    let palette = [
        RGBColor(40, 120, 200),
        RGBColor(120, 120, 120),
        RGBColor(60, 160, 60),
        RGBColor(140, 80, 180),
        RGBColor(230, 150, 30),
        RGBColor(20, 160, 160),
        RGBColor(140, 90, 40),
    ];
    // The real row black, every other reference its own colour.
    let ref_colour = |k: usize| if k == 0 { BLACK } else { palette[(k - 1) % palette.len()] };
    let metrics: [(&str, fn(&ActionRow) -> (f64, f64)); 4] = [
        ("FID (lower is better)", |r| (r.fid.mean, r.fid.ci95)),
        ("Acc (higher is better)", |r| (r.acc.mean, r.acc.ci95)),
        ("Div (closer to real is better)", |r| (r.div.mean, r.div.ci95)),
        ("MM (closer to real is better)", |r| (r.mm.mean, r.mm.ci95)),
    ];
    for (panel, (title, get)) in panels.iter().zip(metrics) {
        let mut lo = f64::INFINITY;
        let mut hi = f64::NEG_INFINITY;
        for (_, r) in &pmc {
            let (m, c) = get(r);
            lo = lo.min(m - c);
            hi = hi.max(m + c);
        }
        for r in &refs {
            let (m, _) = get(r);
            lo = lo.min(m);
            hi = hi.max(m);
        }
        if !(lo.is_finite() && hi.is_finite()) {
            return Err(Error::Input(format!("plot: non-finite values in {title}")));
        }
        let pad = ((hi - lo) * 0.1).max(1e-6);
        let (lo, hi) = ((lo - pad).min(if lo >= 0.0 { 0.0 } else { lo - pad }), hi + pad);
        let mut chart = ChartBuilder::on(panel)
            .caption(title, ("sans-serif", 20))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d((x0..x1).log_scale(), lo..hi)
            .map_err(pe)?;
        chart.configure_mesh().x_desc("cov_f").light_line_style(WHITE.mix(0.0)).draw().map_err(pe)?;
        let pts: Vec<(f64, f64)> = pmc.iter().map(|(c, r)| (*c, get(r).0)).collect();
        chart.draw_series(LineSeries::new(pts.clone(), PMC.stroke_width(2))).map_err(pe)?;
        chart.draw_series(pts.iter().map(|&p| Circle::new(p, 4, PMC.filled()))).map_err(pe)?;
        chart
            .draw_series(pmc.iter().map(|(c, r)| {
                let (m, ci) = get(r);
                PathElement::new(vec![(*c, m - ci), (*c, m + ci)], PMC.stroke_width(1))
            }))
            .map_err(pe)?;
        for (k, r) in refs.iter().enumerate() {
            let (m, _) = get(r);
            chart.draw_series(DashedLineSeries::new(vec![(x0, m), (x1, m)], 8, 4, ref_colour(k).stroke_width(2))).map_err(pe)?;
        }
    }
    // The legend: "pmc (cov_f on the x axis)" first, then every reference row, three per line.
    let mut entries: Vec<(String, RGBColor, bool)> = vec![("pmc (against cov_f; 95% intervals)".into(), PMC, false)];
    entries.extend(refs.iter().enumerate().map(|(k, r)| (r.name.clone(), ref_colour(k), true)));
    for (i, (name, col, dashed)) in entries.iter().enumerate() {
        let (x, y) = (30 + 390 * (i % 3) as i32, 14 + 22 * (i / 3) as i32);
        if *dashed {
            legend.draw(&PathElement::new(vec![(x, y), (x + 10, y)], col.stroke_width(2))).map_err(pe)?;
            legend.draw(&PathElement::new(vec![(x + 16, y), (x + 26, y)], col.stroke_width(2))).map_err(pe)?;
        } else {
            legend.draw(&PathElement::new(vec![(x, y), (x + 26, y)], col.stroke_width(2))).map_err(pe)?;
            legend.draw(&Circle::new((x + 13, y), 4, col.filled())).map_err(pe)?;
        }
        legend.draw(&Text::new(name.clone(), (x + 34, y - 8), ("sans-serif", 15))).map_err(pe)?;
    }
    root.present().map_err(pe)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::metrics::MeanCi;

    fn row(name: &str, v: f64) -> ActionRow {
        let m = MeanCi { mean: v, ci95: 0.01 };
        ActionRow { name: name.into(), fid: m, acc: m, div: m, mm: m }
    }

    #[test]
    fn plots_pmc_rows_against_cov_f_and_the_rest_as_references() {
        assert_eq!(cov_f_of("pmc cov_f=0.01"), Some(0.01));
        // A PMC row from the other start pose is a reference line, not a point on the curve.
        assert_eq!(cov_f_of("pmc cov_f=0.01 start=gaussian"), None);
        assert_eq!(cov_f_of("whole-rep gaussian cov_f=0.01"), None);
        let names = ["real", "pmc cov_f=0.01", "pmc cov_f=1", "pmc cov_f=0.01 start=gaussian", "nearest-copy", "whole-rep gaussian cov_f=0.01"];
        let rep = Report {
            action_conditioned: names.iter().enumerate().map(|(i, n)| row(n, 1.0 + i as f64)).collect(),
            controlled: Vec::new(),
            classifier_accuracy: 0.7,
        };
        let out = std::env::temp_dir().join(format!("pmc-plot-test-{}.png", std::process::id()));
        cov_f_ablation(&rep, &out).unwrap();
        let b = std::fs::read(&out).unwrap();
        assert_eq!(&b[1..4], b"PNG");
        assert_eq!(u32::from_be_bytes([b[16], b[17], b[18], b[19]]), 1200);
        assert_eq!(u32::from_be_bytes([b[20], b[21], b[22], b[23]]), 980);
        let _ = std::fs::remove_file(&out);
        let one = Report { action_conditioned: vec![row("real", 1.0), row("pmc cov_f=0.01", 2.0)], ..rep };
        assert!(cov_f_ablation(&one, &out).is_err());
    }
}
