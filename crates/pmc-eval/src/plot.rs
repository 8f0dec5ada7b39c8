//! The supplementary's ablation figure: FID, Acc, Div and MM of PMC against cov_f (log axis), with
//! 95% intervals, the real row and the baselines as horizontal reference lines; and a confusion
//! matrix as a heat map.

use crate::suite::{ActionRow, Report};
use crate::{Error, Result};
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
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

// The confusion matrix's layout in pixels. The image size is a function of the counts of rows and
// columns and of the label lengths in characters only (not of the fonts found at run time), so it
// is the same on every machine; a label wider than its room is drawn in a smaller font instead.
const CELL: i32 = 44;
const MARGIN: i32 = 16;
/// Room for the "true" / "predicted" captions.
const CAPTION: i32 = 26;
/// Gap between the grid and its labels.
const LABEL_PAD: i32 = 8;
/// Width allowed per label character at the 14 px label font (DejaVu Sans lower case is ~8).
const LABEL_CHAR: i32 = 9;
/// The title (20 px) and the line under it saying what colour and number mean (13 px).
const TITLE_H: i32 = 52;
const TITLE_CHAR: i32 = 11;
const SUB_CHAR: i32 = 7;
/// The colour bar right of the grid: gap, bar, gap, tick labels.
const BAR_GAP: i32 = 16;
const BAR_W: i32 = 16;
const BAR_LABELS: i32 = 42;
const SUBTITLE: &str = "colour: share of the true class (row); number: count";

/// Where the confusion matrix's grid lies and how large the image is.
#[derive(Debug, PartialEq)]
struct Layout {
    /// Top-left corner of the grid.
    left: i32,
    top: i32,
    width: u32,
    height: u32,
}

fn chars(names: &[String]) -> i32 {
    names.iter().map(|n| n.chars().count()).max().unwrap_or(0).max(3) as i32
}

fn layout(rows: &[String], columns: &[String], title: &str) -> Layout {
    let left = MARGIN + CAPTION + LABEL_CHAR * chars(rows) + LABEL_PAD;
    let top = MARGIN + TITLE_H;
    let right = BAR_GAP + BAR_W + 6 + BAR_LABELS + MARGIN;
    let bottom = LABEL_PAD + LABEL_CHAR * chars(columns) + CAPTION + MARGIN;
    let grid_w = CELL * columns.len() as i32;
    let title_w = (TITLE_CHAR * title.chars().count() as i32).max(SUB_CHAR * SUBTITLE.len() as i32);
    let natural = left + grid_w + right;
    let width = natural.max(2 * MARGIN + title_w);
    let height = top + CELL * rows.len() as i32 + bottom;
    // A title wider than the grid widens the image; the grid then moves to the middle.
    Layout { left: left + (width - natural) / 2, top, width: width as u32, height: height as u32 }
}

/// White at 0 to dark blue at 1 (the end of the usual "Blues" map).
fn heat(f: f64) -> RGBColor {
    let f = f.clamp(0.0, 1.0);
    let mix = |a: u8, b: u8| (a as f64 + (b as f64 - a as f64) * f).round() as u8;
    RGBColor(mix(255, 8), mix(255, 48), mix(255, 107))
}

/// Black on light cells, white on dark ones (by relative luminance).
fn ink(c: RGBColor) -> RGBColor {
    let l = 0.2126 * c.0 as f64 + 0.7152 * c.1 as f64 + 0.0722 * c.2 as f64;
    if l < 140.0 {
        WHITE
    } else {
        BLACK
    }
}

/// The font size at which `text` fits in `room` pixels: `size`, or smaller for a wide label.
fn fit(text: &str, size: f64, room: i32) -> Result<f64> {
    let (w, _) = ("sans-serif", size).into_font().box_size(text).map_err(pe)?;
    Ok(if w as i32 > room && w > 0 { (size * room as f64 / w as f64).floor().max(6.0) } else { size })
}

/// Why `counts` is not a confusion matrix of `rows` against `columns`, if it is not one.
fn check_confusion(rows: &[String], columns: &[String], counts: &[Vec<usize>]) -> Result<()> {
    let bad = |m: String| Err(Error::Input(format!("confusion matrix: {m}")));
    if rows.is_empty() {
        return bad("no rows (true classes)".into());
    }
    if columns.len() < rows.len() {
        return bad(format!("{} columns (predicted) for {} rows (true classes): every true class needs its column", columns.len(), rows.len()));
    }
    if let Some(i) = (0..rows.len()).find(|&i| rows[i] != columns[i]) {
        return bad(format!("column {i} is {:?} but row {i} is {:?}: the first columns must be the rows, in order", columns[i], rows[i]));
    }
    if let Some((j, c)) = columns.iter().enumerate().find(|(j, c)| columns[..*j].contains(c)) {
        return bad(format!("column {j} repeats the name {c:?}"));
    }
    if counts.len() != rows.len() {
        return bad(format!("{} rows of counts for {} rows (true classes)", counts.len(), rows.len()));
    }
    if let Some((i, r)) = counts.iter().enumerate().find(|(_, r)| r.len() != columns.len()) {
        return bad(format!("row {i} ({:?}) of counts has {} values for {} columns", rows[i], r.len(), columns.len()));
    }
    Ok(())
}

/// A confusion matrix as a PNG heat map: one cell per (true class, predicted column), coloured by
/// the fraction of the true class predicted as that column (white 0 to dark blue 1), with the count
/// written in every non-zero cell; true classes down the left, predicted names (rotated) along the
/// bottom, the overall accuracy (diagonal over total) in the title and a colour bar on the right.
///
/// `rows` are the true classes; `columns` the predicted names, whose first `rows.len()` are `rows`
/// in the same order and any further ones extra outcomes such as "nothing"; `counts[i][j]` is the
/// number of items of true class `i` predicted as column `j`. Input that is not of that shape is an
/// error naming the problem, and nothing is written. The PNG is written to `.NAME.PID.tmp.png`
/// beside `out` (plotters picks the encoder from the extension) and renamed into place, so `out` is
/// either the old file or the whole new one; the temporary is removed on error.
pub fn confusion_matrix(rows: &[String], columns: &[String], counts: &[Vec<usize>], title: &str, out: &Path) -> Result<()> {
    check_confusion(rows, columns, counts)?;
    let name = out.file_name().ok_or_else(|| Error::Input(format!("confusion matrix: {} is not a file path", out.display())))?;
    let dir = out.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    let tmp = dir.join(format!(".{}.{}.tmp.png", name.to_string_lossy(), std::process::id()));
    let res = draw_confusion(rows, columns, counts, title, &tmp)
        .and_then(|()| std::fs::rename(&tmp, out).map_err(|e| Error::Io(format!("plot: cannot write {}: {e}", out.display()))));
    if res.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    res
}

/// Draws the checked confusion matrix to `path` (a `.png`). The backend is dropped on return, so a
/// failed draw has finished touching `path` before the caller removes it.
fn draw_confusion(rows: &[String], columns: &[String], counts: &[Vec<usize>], title: &str, path: &Path) -> Result<()> {
    let total: usize = counts.iter().flatten().sum();
    let diagonal: usize = (0..rows.len()).map(|i| counts[i][i]).sum();
    let title = if total == 0 { format!("{title} (accuracy n/a: no items)") } else { format!("{title} (accuracy {:.3})", diagonal as f64 / total as f64) };
    let l = layout(rows, columns, &title);
    let (nr, nc) = (rows.len() as i32, columns.len() as i32);
    let (gx, gy, gw, gh) = (l.left, l.top, CELL * nc, CELL * nr);
    let root = BitMapBackend::new(path, (l.width, l.height)).into_drawing_area();
    root.fill(&WHITE).map_err(pe)?;
    let centre = |h, v| Pos::new(h, v);
    let title_style = TextStyle::from(("sans-serif", 20).into_font()).pos(centre(HPos::Center, VPos::Top));
    root.draw(&Text::new(title.clone(), (l.width as i32 / 2, MARGIN), title_style)).map_err(pe)?;
    let sub_style = TextStyle::from(("sans-serif", 13).into_font()).color(&RGBColor(90, 90, 90)).pos(centre(HPos::Center, VPos::Top));
    root.draw(&Text::new(SUBTITLE, (l.width as i32 / 2, MARGIN + 28), sub_style)).map_err(pe)?;

    // The cells: colour by the row's share, the count on top in a colour readable on it.
    for (i, row) in counts.iter().enumerate() {
        let n: usize = row.iter().sum();
        for (j, &c) in row.iter().enumerate() {
            let f = if n == 0 { 0.0 } else { c as f64 / n as f64 };
            let (x, y) = (gx + CELL * j as i32, gy + CELL * i as i32);
            let fill = heat(f);
            root.draw(&Rectangle::new([(x, y), (x + CELL, y + CELL)], fill.filled())).map_err(pe)?;
            if c > 0 {
                let text = c.to_string();
                let size = fit(&text, 14.0, CELL - 6)?;
                let text_colour = ink(fill);
                let style = TextStyle::from(("sans-serif", size).into_font()).color(&text_colour).pos(centre(HPos::Center, VPos::Center));
                root.draw(&Text::new(text, (x + CELL / 2, y + CELL / 2), style)).map_err(pe)?;
            }
        }
    }
    // Thin grid lines (so white cells stay cells), the frame, and a heavier line where the extra
    // predicted columns ("nothing", ...) begin.
    let grey = RGBColor(200, 200, 200);
    for j in 1..nc {
        let x = gx + CELL * j;
        root.draw(&PathElement::new(vec![(x, gy), (x, gy + gh)], grey.stroke_width(1))).map_err(pe)?;
    }
    for i in 1..nr {
        let y = gy + CELL * i;
        root.draw(&PathElement::new(vec![(gx, y), (gx + gw, y)], grey.stroke_width(1))).map_err(pe)?;
    }
    if nc > nr {
        let x = gx + CELL * nr;
        root.draw(&PathElement::new(vec![(x, gy), (x, gy + gh)], BLACK.stroke_width(2))).map_err(pe)?;
    }
    root.draw(&Rectangle::new([(gx, gy), (gx + gw, gy + gh)], BLACK.stroke_width(1))).map_err(pe)?;

    // Row labels right-aligned left of the grid; column labels rotated to read upwards, ending
    // just below the grid.
    let row_room = gx - LABEL_PAD - MARGIN - CAPTION;
    for (i, name) in rows.iter().enumerate() {
        let style = TextStyle::from(("sans-serif", fit(name, 14.0, row_room)?).into_font()).pos(centre(HPos::Right, VPos::Center));
        root.draw(&Text::new(name.clone(), (gx - LABEL_PAD, gy + CELL * i as i32 + CELL / 2), style)).map_err(pe)?;
    }
    let col_room = l.height as i32 - (gy + gh + LABEL_PAD) - CAPTION - MARGIN;
    for (j, name) in columns.iter().enumerate() {
        let font = ("sans-serif", fit(name, 14.0, col_room)?).into_font().transform(FontTransform::Rotate270);
        let style = TextStyle::from(font).pos(centre(HPos::Right, VPos::Center));
        root.draw(&Text::new(name.clone(), (gx + CELL * j as i32 + CELL / 2, gy + gh + LABEL_PAD), style)).map_err(pe)?;
    }
    // The axis captions.
    let caption = ("sans-serif", 16).into_font();
    let style = TextStyle::from(caption.clone()).pos(centre(HPos::Center, VPos::Center));
    root.draw(&Text::new("predicted", (gx + gw / 2, l.height as i32 - MARGIN - CAPTION / 2), style)).map_err(pe)?;
    let style = TextStyle::from(caption.transform(FontTransform::Rotate270)).pos(centre(HPos::Center, VPos::Center));
    root.draw(&Text::new("true", (MARGIN + CAPTION / 2, gy + gh / 2), style)).map_err(pe)?;

    // The colour bar: 1 at the top, 0 at the bottom, ticks at 0, 0.5 and 1.
    let bx = gx + gw + BAR_GAP;
    for k in 0..gh {
        let f = 1.0 - k as f64 / (gh - 1).max(1) as f64;
        root.draw(&Rectangle::new([(bx, gy + k), (bx + BAR_W, gy + k + 1)], heat(f).filled())).map_err(pe)?;
    }
    root.draw(&Rectangle::new([(bx, gy), (bx + BAR_W, gy + gh)], BLACK.stroke_width(1))).map_err(pe)?;
    for (f, label) in [(1.0, "1"), (0.5, "0.5"), (0.0, "0")] {
        let y = gy + ((1.0 - f) * (gh - 1) as f64).round() as i32;
        root.draw(&PathElement::new(vec![(bx + BAR_W, y), (bx + BAR_W + 4, y)], BLACK.stroke_width(1))).map_err(pe)?;
        let style = TextStyle::from(("sans-serif", 12).into_font()).pos(centre(HPos::Left, VPos::Center));
        root.draw(&Text::new(label, (bx + BAR_W + 6, y), style)).map_err(pe)?;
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
    fn names(v: &[&str]) -> Vec<String> {
        v.iter().map(|s| s.to_string()).collect()
    }

    /// Width and height from a PNG's IHDR (bytes 16..24), after checking the signature.
    fn png_size(b: &[u8]) -> (u32, u32) {
        assert!(b.len() > 24);
        assert_eq!(&b[..8], b"\x89PNG\r\n\x1a\n");
        assert_eq!(&b[12..16], b"IHDR");
        (u32::from_be_bytes([b[16], b[17], b[18], b[19]]), u32::from_be_bytes([b[20], b[21], b[22], b[23]]))
    }

    fn listing(d: &Path) -> Vec<String> {
        let mut v: Vec<String> = std::fs::read_dir(d).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
        v.sort();
        v
    }

    #[test]
    fn confusion_matrix_writes_a_png_of_the_layouts_size_and_no_temporary() {
        let d = tempfile::tempdir().unwrap();
        let out = d.path().join("cm.png");
        let rows = names(&["walk", "run", "jump"]);
        let cols = names(&["walk", "run", "jump", "nothing"]);
        let counts = vec![vec![5, 1, 0, 0], vec![0, 3, 1, 1], vec![2, 0, 6, 1]];
        confusion_matrix(&rows, &cols, &counts, "demo", &out).unwrap();
        // Left: margin 16 + caption 26 + 4 chars * 9 + pad 8 = 86; grid 4 * 44; right 16 + 16 + 6 +
        // 42 + 16 = 96: 358, widened to the subtitle (2 * 16 + 7 * 52 = 396). Top 16 + 52, grid
        // 3 * 44, bottom 8 + 7 chars * 9 + 26 + 16: 313.
        assert_eq!(SUBTITLE.len(), 52);
        assert_eq!(png_size(&std::fs::read(&out).unwrap()), (396, 313));
        assert_eq!(layout(&rows, &cols, "demo (accuracy 0.700)"), Layout { left: 86 + 19, top: 68, width: 396, height: 313 });
        assert_eq!(listing(d.path()), ["cm.png"]);
        // Writing again replaces the file in place.
        confusion_matrix(&rows, &cols, &counts, "demo", &out).unwrap();
        assert_eq!(listing(d.path()), ["cm.png"]);
    }

    #[test]
    fn confusion_matrix_grows_with_rows_columns_and_label_lengths() {
        let rows: Vec<String> = (0..17).map(|i| format!("exercise_{i:02}_abcd")).collect();
        let mut cols = rows.clone();
        cols.push("nothing".into());
        assert_eq!(rows[0].chars().count(), 16);
        let l = layout(&rows, &cols, "t");
        // 16 + 26 + 16 * 9 + 8 = 194 left, 18 * 44 grid, 96 right; 68 top, 17 * 44, 8 + 144 + 26 + 16.
        assert_eq!(l, Layout { left: 194, top: 68, width: 194 + 792 + 96, height: 68 + 748 + 194 });
    }

    #[test]
    fn confusion_matrix_colours_run_white_to_dark_blue_with_readable_ink() {
        assert_eq!(heat(0.0), WHITE);
        assert_eq!(heat(1.0), RGBColor(8, 48, 107));
        assert_eq!(ink(heat(0.0)), BLACK);
        assert_eq!(ink(heat(0.2)), BLACK);
        assert_eq!(ink(heat(0.8)), WHITE);
        assert_eq!(ink(heat(1.0)), WHITE);
    }

    #[test]
    fn confusion_matrix_refuses_malformed_input_and_leaves_no_file() {
        let d = tempfile::tempdir().unwrap();
        let out = d.path().join("cm.png");
        let rows = names(&["a", "b"]);
        let cols = names(&["a", "b", "nothing"]);
        // (rows, columns, counts, what the error must say)
        type Case = (Vec<String>, Vec<String>, Vec<Vec<usize>>, &'static str);
        let cases: Vec<Case> = vec![
            (rows.clone(), cols.clone(), vec![vec![1, 0, 0], vec![0, 1]], "row 1 (\"b\") of counts has 2 values for 3 columns"),
            (rows.clone(), cols.clone(), vec![vec![1, 0, 0]], "1 rows of counts for 2 rows"),
            (rows.clone(), names(&["b", "a", "nothing"]), vec![vec![1, 0, 0], vec![0, 1, 0]], "column 0 is \"b\" but row 0 is \"a\""),
            (rows.clone(), names(&["a"]), vec![vec![1], vec![0]], "1 columns (predicted) for 2 rows"),
            (rows.clone(), names(&["a", "b", "a"]), vec![vec![1, 0, 0], vec![0, 1, 0]], "column 2 repeats the name \"a\""),
            (Vec::new(), cols.clone(), Vec::new(), "no rows"),
        ];
        for (r, c, n, want) in cases {
            let e = confusion_matrix(&r, &c, &n, "t", &out).unwrap_err().to_string();
            assert!(e.contains(want), "{e:?} should say {want:?}");
            assert!(listing(d.path()).is_empty(), "{want}: {:?}", listing(d.path()));
        }
        // A write that fails (the directory is missing) is an error and leaves nothing either.
        let gone = d.path().join("missing").join("cm.png");
        assert!(confusion_matrix(&rows, &cols, &[vec![1, 0, 0], vec![0, 1, 0]], "t", &gone).is_err());
        assert!(listing(d.path()).is_empty());
        // So is a target that is a directory: the rename fails and the temporary goes.
        std::fs::create_dir(&out).unwrap();
        assert!(confusion_matrix(&rows, &cols, &[vec![1, 0, 0], vec![0, 1, 0]], "t", &out).is_err());
        assert_eq!(listing(d.path()), ["cm.png"]);
        assert!(out.is_dir());
    }
}

/// One bin of a reliability curve: the mean confidence of its items, the share of them that are
/// positives (known), and how many there are.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ReliabilityBin {
    pub mean_confidence: f64,
    pub positive_share: f64,
    pub items: usize,
}

/// Draws a reliability curve (share of positives against mean confidence per bin, the diagonal
/// of perfect calibration, the bins' item counts as labels) to a PNG, written to a temporary
/// file beside `out` and renamed into place. Empty bins are skipped; no bin with items is an
/// error and nothing is written.
pub fn reliability_curve(bins: &[ReliabilityBin], title: &str, out: &Path) -> Result<()> {
    let used: Vec<&ReliabilityBin> = bins.iter().filter(|b| b.items > 0 && b.mean_confidence.is_finite() && b.positive_share.is_finite()).collect();
    if used.is_empty() {
        return Err(Error::Input("reliability curve: no bin has items".into()));
    }
    let name = out.file_name().ok_or_else(|| Error::Input(format!("reliability curve: {} is not a file path", out.display())))?;
    let dir = out.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    let tmp = dir.join(format!(".{}.{}.tmp.png", name.to_string_lossy(), std::process::id()));
    let draw = || -> Result<()> {
        let root = BitMapBackend::new(&tmp, (640, 600)).into_drawing_area();
        root.fill(&WHITE).map_err(pe)?;
        let mut chart = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 20))
            .margin(16)
            .x_label_area_size(48)
            .y_label_area_size(56)
            .build_cartesian_2d(0.0f64..1.0f64, 0.0f64..1.0f64)
            .map_err(pe)?;
        chart
            .configure_mesh()
            .x_desc("confidence (mean of the bin)")
            .y_desc("share of blocks that are known")
            .label_style(("sans-serif", 14))
            .draw()
            .map_err(pe)?;
        chart.draw_series(LineSeries::new([(0.0, 0.0), (1.0, 1.0)], RGBColor(160, 160, 160).stroke_width(1))).map_err(pe)?.label("perfect calibration");
        let pts: Vec<(f64, f64)> = used.iter().map(|b| (b.mean_confidence, b.positive_share)).collect();
        chart.draw_series(LineSeries::new(pts.clone(), BLUE.stroke_width(2))).map_err(pe)?;
        chart.draw_series(pts.iter().map(|&p| Circle::new(p, 4, BLUE.filled()))).map_err(pe)?;
        chart
            .draw_series(used.iter().map(|b| Text::new(format!("{}", b.items), (b.mean_confidence, (b.positive_share + 0.04).min(0.98)), ("sans-serif", 12).into_font())))
            .map_err(pe)?;
        root.present().map_err(pe)?;
        Ok(())
    };
    let res = draw().and_then(|()| std::fs::rename(&tmp, out).map_err(|e| Error::Io(format!("plot: cannot write {}: {e}", out.display()))));
    if res.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    res
}
