//! The batch figure: how often a swarm reaches every goal, against its size.

use std::path::Path;

use anyhow::{bail, Result};
use plotters::coord::Shift;
use plotters::prelude::*;

use super::render::{font, plot_err, Figure, Staged};

/// One UAV count of a batch: how many runs were made and which fraction succeeded.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SuccessPoint {
    pub uavs: u32,
    pub runs: u32,
    /// 0 ..= 1.
    pub success_rate: f64,
}

/// Writes `<stem>.png` and `<stem>.svg`: success rate [%] against UAV count, each point
/// labelled with its number of runs. Both files appear only when both have been drawn.
pub fn success_vs_uavs(points: &[SuccessPoint], stem: &Path) -> Result<()> {
    if points.is_empty() {
        bail!("no batch results to plot");
    }
    if let Some(p) = points.iter().find(|p| !(0.0..=1.0).contains(&p.success_rate)) {
        bail!("success rate {} for {} UAVs is outside 0..1", p.success_rate, p.uavs);
    }
    let mut points = points.to_vec();
    points.sort_by_key(|p| p.uavs);
    let mut staged = Staged::default();
    staged.draw(&SuccessFigure { points }, stem)?;
    staged.commit()?;
    Ok(())
}

struct SuccessFigure {
    points: Vec<SuccessPoint>,
}

impl Figure for SuccessFigure {
    fn size(&self) -> (u32, u32) {
        (900, 560)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()>
    where
        DB::ErrorType: 'static,
    {
        let lo = self.points.first().map_or(1, |p| p.uavs);
        let hi = self.points.last().map_or(1, |p| p.uavs);
        let pad = (0.06 * (hi - lo) as f64).max(0.5);
        let x_range = (lo as f64 - pad)..(hi as f64 + pad);
        let mut chart = ChartBuilder::on(root)
            .caption("Success rate against swarm size", font(26.0))
            .margin(20)
            .x_label_area_size(50)
            .y_label_area_size(70)
            // Room below 0 % and above 100 % for the points and their labels.
            .build_cartesian_2d(x_range, -6.0..112.0)
            .map_err(plot_err)?;
        let counts: Vec<u32> = self.points.iter().map(|p| p.uavs).collect();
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
        let blue = RGBColor(31, 119, 180);
        let xy = |p: &SuccessPoint| (p.uavs as f64, 100.0 * p.success_rate);
        chart.draw_series(LineSeries::new(self.points.iter().map(xy), blue.stroke_width(3))).map_err(plot_err)?;
        chart.draw_series(self.points.iter().map(|p| Circle::new(xy(p), 6, blue.filled()))).map_err(plot_err)?;
        chart
            .draw_series(self.points.iter().map(|p| {
                let label = format!("{} of {}", (p.success_rate * p.runs as f64).round(), p.runs);
                let (x, y) = xy(p);
                EmptyElement::at((x, y)) + Text::new(label, (-22, -26), font(14.0))
            }))
            .map_err(plot_err)?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn writes_both_files_and_refuses_rates_outside_zero_to_one() {
        let dir = tempfile::tempdir().unwrap();
        let stem = dir.path().join("success");
        let points = [
            SuccessPoint { uavs: 2, runs: 20, success_rate: 1.0 },
            SuccessPoint { uavs: 5, runs: 20, success_rate: 0.95 },
            SuccessPoint { uavs: 10, runs: 20, success_rate: 0.6 },
        ];
        success_vs_uavs(&points, &stem).unwrap();
        let png = std::fs::read(dir.path().join("success.png")).unwrap();
        assert_eq!(&png[1..4], b"PNG");
        let svg = std::fs::read_to_string(dir.path().join("success.svg")).unwrap();
        assert!(svg.contains("<svg") && svg.contains("<polyline"), "{svg}");

        let bad = [SuccessPoint { uavs: 2, runs: 1, success_rate: 1.5 }];
        let err = success_vs_uavs(&bad, &dir.path().join("bad")).unwrap_err();
        assert!(err.to_string().contains("outside 0..1"), "{err}");
        assert!(!dir.path().join("bad.png").exists());
        assert!(success_vs_uavs(&[], &stem).is_err());
        let names: Vec<_> = std::fs::read_dir(dir.path()).unwrap().map(|e| e.unwrap().file_name()).collect();
        assert_eq!(names.len(), 2, "only the two figures, no temporary files: {names:?}");
    }
}
