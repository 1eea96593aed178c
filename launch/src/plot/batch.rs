//! The batch figure: how often a swarm reaches every goal, against its size, one curve per
//! variant of the batch (its coordination policy), each point with its Wilson 95 % interval.

use std::path::Path;

use anyhow::{bail, Result};
use plotters::coord::Shift;
use plotters::prelude::*;

use super::render::{font, plot_err, uav_colour, Figure, Staged};

/// One variant and UAV count of a batch: how many runs were made and which fraction succeeded.
#[derive(Debug, Clone, PartialEq)]
pub struct SuccessPoint {
    /// The batch variant it belongs to (`paper`, `paper-position`, `pibt`): the points of one
    /// variant make one curve.
    pub variant: String,
    pub uavs: u32,
    pub runs: u32,
    /// 0 ..= 1.
    pub success_rate: f64,
    /// The Wilson 95 % interval of the success rate, 0 ..= 1.
    pub success_ci95: [f64; 2],
}

/// Writes `<stem>.png` and `<stem>.svg`: success rate [%] against UAV count, one curve per
/// variant (in the order the variants first appear in `points`), each point with a whisker
/// for its interval. With one variant each point is labelled with its number of runs; with
/// several, a legend names the curves, and the points of a count are set slightly apart so
/// that their whiskers do not hide each other. Both files appear only when both have been drawn.
pub fn success_vs_uavs(points: &[SuccessPoint], stem: &Path) -> Result<()> {
    if points.is_empty() {
        bail!("no batch results to plot");
    }
    for p in points {
        if !(0.0..=1.0).contains(&p.success_rate) {
            bail!("success rate {} for {} UAVs ({}) is outside 0..1", p.success_rate, p.uavs, p.variant);
        }
        let [lo, hi] = p.success_ci95;
        if !(0.0..=1.0).contains(&lo) || !(0.0..=1.0).contains(&hi) || lo > hi {
            bail!("interval [{lo}, {hi}] for {} UAVs ({}) is not within 0..1", p.uavs, p.variant);
        }
    }
    let mut curves: Vec<Curve> = Vec::new();
    for p in points {
        match curves.iter_mut().find(|c| c.variant == p.variant) {
            Some(c) if c.points.iter().any(|q| q.uavs == p.uavs) => {
                bail!("{} UAVs appears twice for {}", p.uavs, p.variant)
            }
            Some(c) => c.points.push(p.clone()),
            None => curves.push(Curve { variant: p.variant.clone(), points: vec![p.clone()] }),
        }
    }
    for c in &mut curves {
        c.points.sort_by_key(|p| p.uavs);
    }
    let mut staged = Staged::default();
    staged.draw(&SuccessFigure { curves }, stem)?;
    staged.commit()?;
    Ok(())
}

/// One variant's points, by UAV count.
struct Curve {
    variant: String,
    points: Vec<SuccessPoint>,
}

struct SuccessFigure {
    curves: Vec<Curve>,
}

impl Figure for SuccessFigure {
    fn size(&self) -> (u32, u32) {
        (900, 560)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()>
    where
        DB::ErrorType: 'static,
    {
        let mut counts: Vec<u32> = self.curves.iter().flat_map(|c| c.points.iter().map(|p| p.uavs)).collect();
        counts.sort_unstable();
        counts.dedup();
        let lo = counts.first().copied().unwrap_or(1);
        let hi = counts.last().copied().unwrap_or(1);
        let pad = (0.06 * (hi - lo) as f64).max(0.5);
        let x_range = (lo as f64 - pad)..(hi as f64 + pad);
        // With several curves, a count's points are set apart by a fraction of the closest two
        // counts' distance, centred on the count.
        let several = self.curves.len() > 1;
        let gap = counts.windows(2).map(|w| (w[1] - w[0]) as f64).fold(f64::INFINITY, f64::min);
        let step = if gap.is_finite() { 0.06 * gap } else { 0.06 };
        let offset = |i: usize| if several { (i as f64 - (self.curves.len() - 1) as f64 / 2.0) * step } else { 0.0 };
        let mut chart = ChartBuilder::on(root)
            .caption("Success rate against swarm size", font(26.0))
            .margin(20)
            .x_label_area_size(50)
            .y_label_area_size(70)
            // Room below 0 % and above 100 % for the points and their labels.
            .build_cartesian_2d(x_range, -6.0..112.0)
            .map_err(plot_err)?;
        let x_fmt = |x: &f64| {
            let r = x.round();
            if (x - r).abs() < 1e-6 && counts.contains(&(r as u32)) {
                format!("{r}")
            } else {
                String::new()
            }
        };
        chart
            .configure_mesh()
            .x_desc("UAVs")
            .y_desc("runs that succeeded [%]")
            .x_labels(((hi - lo) as usize + 2).min(40))
            .x_label_formatter(&x_fmt)
            .y_labels(12)
            .y_label_formatter(&|y| if (0.0..=100.0).contains(y) { format!("{y:.0}") } else { String::new() })
            .label_style(font(16.0))
            .axis_desc_style(font(18.0))
            .light_line_style(RGBColor(235, 235, 235))
            .draw()
            .map_err(plot_err)?;
        for (i, curve) in self.curves.iter().enumerate() {
            // The first curve in the figure's old blue, the others in the UAV palette's order.
            let colour = uav_colour(i as u32);
            let dx = offset(i);
            let xy = |p: &SuccessPoint| (p.uavs as f64 + dx, 100.0 * p.success_rate);
            // The intervals first, so that the curve and its points are drawn over them.
            chart
                .draw_series(curve.points.iter().map(|p| {
                    let x = p.uavs as f64 + dx;
                    PathElement::new(
                        vec![(x, 100.0 * p.success_ci95[0]), (x, 100.0 * p.success_ci95[1])],
                        colour.mix(0.6).stroke_width(2),
                    )
                }))
                .map_err(plot_err)?;
            for end in [0, 1] {
                chart
                    .draw_series(curve.points.iter().map(|p| {
                        let at = (p.uavs as f64 + dx, 100.0 * p.success_ci95[end]);
                        EmptyElement::at(at) + PathElement::new(vec![(-6, 0), (6, 0)], colour.mix(0.6).stroke_width(2))
                    }))
                    .map_err(plot_err)?;
            }
            let line = chart
                .draw_series(LineSeries::new(curve.points.iter().map(xy), colour.stroke_width(3)))
                .map_err(plot_err)?;
            if several {
                line.label(curve.variant.clone())
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], colour.stroke_width(3)));
            }
            chart.draw_series(curve.points.iter().map(|p| Circle::new(xy(p), 6, colour.filled()))).map_err(plot_err)?;
            if !several {
                chart
                    .draw_series(curve.points.iter().map(|p| {
                        let label = format!("{} of {}", (p.success_rate * p.runs as f64).round(), p.runs);
                        EmptyElement::at(xy(p)) + Text::new(label, (10, -24), font(14.0))
                    }))
                    .map_err(plot_err)?;
            }
        }
        if several {
            chart
                .configure_series_labels()
                // Success falls with the swarm's size: the lower left is where the curves are not.
                .position(SeriesLabelPosition::LowerLeft)
                .label_font(font(15.0))
                .background_style(WHITE.mix(0.85))
                .border_style(RGBColor(180, 180, 180))
                .draw()
                .map_err(plot_err)?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The texts of an SVG's `<text>` elements, trimmed.
    fn texts(svg: &str) -> Vec<&str> {
        svg.split("<text").skip(1).filter_map(|t| Some(t.split_once('>')?.1.split_once("</text>")?.0.trim())).collect()
    }

    fn point(variant: &str, uavs: u32, runs: u32, success_rate: f64, success_ci95: [f64; 2]) -> SuccessPoint {
        SuccessPoint { variant: variant.into(), uavs, runs, success_rate, success_ci95 }
    }

    #[test]
    fn writes_both_files_and_refuses_rates_outside_zero_to_one() {
        let dir = tempfile::tempdir().unwrap();
        let stem = dir.path().join("success");
        let points = [
            point("paper", 2, 20, 1.0, [0.839, 1.0]),
            point("paper", 5, 20, 0.95, [0.764, 0.991]),
            point("paper", 10, 20, 0.6, [0.387, 0.781]),
        ];
        success_vs_uavs(&points, &stem).unwrap();
        let png = std::fs::read(dir.path().join("success.png")).unwrap();
        assert_eq!(&png[1..4], b"PNG");
        let svg = std::fs::read_to_string(dir.path().join("success.svg")).unwrap();
        assert!(svg.contains("<svg") && svg.contains("<polyline"), "{svg}");
        let words = texts(&svg);
        assert!(words.contains(&"19 of 20") && !words.contains(&"paper"), "one variant: labels, no legend: {words:?}");

        let bad = [point("paper", 2, 1, 1.5, [0.0, 1.0])];
        let err = success_vs_uavs(&bad, &dir.path().join("bad")).unwrap_err();
        assert!(err.to_string().contains("outside 0..1"), "{err}");
        let bad = [point("paper", 2, 1, 0.5, [0.7, 0.2])];
        assert!(success_vs_uavs(&bad, &dir.path().join("bad")).unwrap_err().to_string().contains("interval"));
        assert!(!dir.path().join("bad.png").exists());
        assert!(success_vs_uavs(&[], &stem).is_err());
        let names: Vec<_> = std::fs::read_dir(dir.path()).unwrap().map(|e| e.unwrap().file_name()).collect();
        assert_eq!(names.len(), 2, "only the two figures, no temporary files: {names:?}");
    }

    #[test]
    fn several_variants_draw_a_curve_each_with_a_legend() {
        let dir = tempfile::tempdir().unwrap();
        let stem = dir.path().join("success");
        let points = [
            point("paper", 5, 20, 1.0, [0.839, 1.0]),
            point("paper", 10, 20, 0.9, [0.699, 0.972]),
            point("pibt", 5, 20, 1.0, [0.839, 1.0]),
            point("pibt", 10, 20, 1.0, [0.839, 1.0]),
        ];
        success_vs_uavs(&points, &stem).unwrap();
        let svg = std::fs::read_to_string(dir.path().join("success.svg")).unwrap();
        assert!(svg.matches("<polyline").count() >= 2, "two curves: {svg}");
        let words = texts(&svg);
        assert!(words.contains(&"paper") && words.contains(&"pibt"), "the legend names the variants: {words:?}");
        assert!(!words.iter().any(|w| w.ends_with("of 20")), "no run labels with several: {words:?}");
        let twice = [point("pibt", 5, 1, 1.0, [0.2, 1.0]), point("pibt", 5, 1, 1.0, [0.2, 1.0])];
        assert!(success_vs_uavs(&twice, &dir.path().join("twice")).unwrap_err().to_string().contains("twice"));
    }
}
