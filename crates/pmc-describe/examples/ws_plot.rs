//! The WS ablation figure: SeqAcc against the context window WS, overall and per concept, averaged
//! over CV seeds, from `cv` reports (`ws1.json` ... `ws13.json` in each DIR, one DIR per seed).
//! `cargo run --release -p pmc-describe --example ws_plot -- DIR [DIR ...] docs/figures/ws_ablation.png`
//! Prints a Markdown table of the means (and the spread over the seeds) as well.

use plotters::prelude::*;
use std::collections::BTreeMap;

const WS: [usize; 7] = [1, 3, 5, 7, 9, 11, 13];

fn mean_sd(v: &[f64]) -> (f64, f64) {
    let n = v.len().max(1) as f64;
    let m = v.iter().sum::<f64>() / n;
    let sd = (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / n).sqrt();
    (m, sd)
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.len() < 2 {
        return Err("usage: ws_plot DIR [DIR ...] OUT.png".into());
    }
    let (dirs, out) = (&args[..args.len() - 1], &args[args.len() - 1]);
    // metric name -> ws -> values over seeds
    let mut vals: BTreeMap<String, BTreeMap<usize, Vec<f64>>> = BTreeMap::new();
    let mut push = |k: &str, ws: usize, v: Option<f64>| {
        if let Some(v) = v {
            vals.entry(k.to_string()).or_default().entry(ws).or_default().push(v);
        }
    };
    for d in dirs {
        for ws in WS {
            let Ok(t) = std::fs::read_to_string(std::path::Path::new(d).join(format!("ws{ws}.json"))) else { continue };
            let r: serde_json::Value = serde_json::from_str(&t)?;
            let m = &r["model"];
            push("mix_seqacc", ws, m["mixes"]["seqacc"].as_f64());
            push("mix_normed", ws, m["mixes"]["normed"].as_f64());
            push("video_seqacc", ws, m["overall"]["video_seqacc"].as_f64());
            push("mae", ws, m["overall"]["mae"].as_f64());
            push("obo", ws, m["overall"]["obo"].as_f64());
            push("exacc", ws, m["overall"]["exercise_accuracy"].as_f64());
            if let Some(o) = m["per_concept"].as_object() {
                for (c, v) in o {
                    push(&format!("concept:{c}"), ws, v["video_seqacc"].as_f64());
                }
            }
        }
    }
    let series = |k: &str| -> Vec<(f64, f64)> {
        vals.get(k).map(|m| m.iter().map(|(&ws, v)| (ws as f64, mean_sd(v).0)).collect()).unwrap_or_default()
    };
    println!("| WS | seeds | MAE | OBO | ExAcc | video SeqAcc | mix SeqAcc | mix NormED |");
    println!("|---|---|---|---|---|---|---|---|");
    for ws in WS {
        let cell = |k: &str| -> String {
            match vals.get(k).and_then(|m| m.get(&ws)) {
                Some(v) => {
                    let (m, sd) = mean_sd(v);
                    format!("{m:.3} ± {sd:.3}")
                }
                None => "-".into(),
            }
        };
        let n = vals.get("mae").and_then(|m| m.get(&ws)).map_or(0, |v| v.len());
        if n == 0 {
            continue;
        }
        println!(
            "| {ws} | {n} | {} | {} | {} | {} | {} | {} |",
            cell("mae"), cell("obo"), cell("exacc"), cell("video_seqacc"), cell("mix_seqacc"), cell("mix_normed")
        );
    }
    let overall = series("mix_seqacc");
    let vid = series("video_seqacc");
    let ned = series("mix_normed");
    let per: Vec<(String, Vec<(f64, f64)>)> =
        vals.keys().filter_map(|k| k.strip_prefix("concept:").map(|c| (c.to_string(), series(k)))).collect();
    let ymax = overall.iter().chain(&vid).chain(per.iter().flat_map(|p| &p.1)).map(|p| p.1).fold(0.0f64, f64::max).max(0.1) * 1.6;
    let root = BitMapBackend::new(out, (1100, 700)).into_drawing_area();
    root.fill(&WHITE)?;
    let (l, r) = root.split_horizontally(620);
    let mut c = ChartBuilder::on(&l)
        .caption(format!("SeqAcc vs WS (5-fold CV, mean of {} seeds)", dirs.len()), ("sans-serif", 18))
        .margin(12)
        .x_label_area_size(36)
        .y_label_area_size(48)
        .build_cartesian_2d(0.0f64..14.0, 0.0f64..ymax)?;
    c.configure_mesh().x_desc("WS (primitives)").y_desc("SeqAcc").draw()?;
    for (i, (name, pts)) in per.iter().enumerate() {
        let col = Palette99::pick(i).to_rgba();
        c.draw_series(LineSeries::new(pts.clone(), col.stroke_width(1)))?
            .label(format!("{name} (videos)"))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], col));
    }
    c.draw_series(LineSeries::new(vid.clone(), RED.stroke_width(3)))?
        .label("overall, videos")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], RED.stroke_width(3)));
    c.draw_series(LineSeries::new(overall.clone(), BLACK.stroke_width(3)))?
        .label("overall, validation-fold mixes")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], BLACK.stroke_width(3)));
    c.draw_series(overall.iter().map(|&p| Circle::new(p, 4, BLACK.filled())))?;
    c.configure_series_labels()
        .border_style(BLACK)
        .background_style(WHITE.mix(0.85))
        .label_font(("monospace", 13))
        .position(SeriesLabelPosition::UpperLeft)
        .draw()?;
    let nmax = ned.iter().map(|p| p.1).fold(0.0f64, f64::max).max(0.1) * 1.15;
    let mut c2 = ChartBuilder::on(&r)
        .caption("mix NormED vs WS (mean over seeds)", ("sans-serif", 18))
        .margin(12)
        .x_label_area_size(36)
        .y_label_area_size(48)
        .build_cartesian_2d(0.0f64..14.0, 0.0f64..nmax)?;
    c2.configure_mesh().x_desc("WS (primitives)").y_desc("NormED (lower is better)").draw()?;
    c2.draw_series(LineSeries::new(ned.clone(), BLUE.stroke_width(3)))?;
    c2.draw_series(ned.iter().map(|&p| Circle::new(p, 4, BLUE.filled())))?;
    root.present()?;
    Ok(())
}
