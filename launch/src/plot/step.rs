//! The paper's Fig. 6: (a) the position error x − x_d and (b) the angular velocity Ω over one
//! step of one UAV. A step begins when the set-point changes (the k-th change, k = 1 the first)
//! and lasts while it stays at that cell centre.

use anyhow::{bail, Result};
use plotters::coord::Shift;
use plotters::prelude::*;
use swarm_common::grid::Room;

use super::render::{font, plot_err, tick_label, Figure};
use super::run_folder::{RunFolder, Sample};

/// A set-point that moved by less than this [m] has not changed (the file holds cell centres
/// written in full precision, so any real change is a cell edge).
const SAME_M: f64 = 1e-9;

/// One step of one UAV: `samples[first..end]` of its track.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Step {
    /// 1-based.
    pub k: usize,
    pub first: usize,
    pub end: usize,
}

/// Every step of a track, in order.
pub fn steps(track: &[Sample]) -> Vec<Step> {
    let changes: Vec<usize> =
        (1..track.len()).filter(|&i| (0..3).any(|a| (track[i].xd[a] - track[i - 1].xd[a]).abs() > SAME_M)).collect();
    changes
        .iter()
        .enumerate()
        .map(|(n, &first)| Step { k: n + 1, first, end: changes.get(n + 1).copied().unwrap_or(track.len()) })
        .collect()
}

/// The step Fig. 6 shows unless told: the first in which the set-point moves horizontally, as
/// in the paper's figure (a vertical step turns nothing, so Ω would stay zero), else the first.
pub fn default_step(track: &[Sample]) -> usize {
    steps(track).iter().find(|s| (track[s.first].xd[2] - track[s.first - 1].xd[2]).abs() <= SAME_M).map_or(1, |s| s.k)
}

pub struct StepFigure {
    title: String,
    /// (time since the step began, x − x_d, Ω).
    rows: Vec<(f64, [f64; 3], [f64; 3])>,
}

impl StepFigure {
    /// The figure for `uav`'s step `k` (1-based), or an error that says which exist.
    pub fn new(run: &RunFolder, uav: u32, k: usize) -> Result<StepFigure> {
        let Some(track) = run.tracks.get(&uav) else {
            bail!("unknown UAV id {uav}: this run has UAVs {}", run.ids());
        };
        let all = steps(track);
        if all.is_empty() {
            bail!("UAV {uav} never changed its set-point in this run, so it has no step to plot");
        }
        if k == 0 || k > all.len() {
            bail!("UAV {uav} has steps 1 to {} (set-point changes); --step {k} is not one of them", all.len());
        }
        let step = all[k - 1];
        let samples = &track[step.first..step.end];
        let t0 = samples[0].t;
        let rows = samples.iter().map(|s| (s.t - t0, [0, 1, 2].map(|a| s.x[a] - s.xd[a]), s.w)).collect();
        let room = run.scenario.room;
        let from = cell_name(&room, &track[step.first - 1].xd);
        let to = cell_name(&room, &samples[0].xd);
        let title = format!(
            "UAV {uav}, step {k} of {}: set-point {from} → {to} at t = {t0:.2} s ({}, {:.2} s held)",
            all.len(),
            run.summary.scenario,
            samples.last().map_or(0.0, |s| s.t) - t0
        );
        Ok(StepFigure { title, rows })
    }
}

fn cell_name(room: &Room, p: &[f64; 3]) -> String {
    match room.cell_containing(&(*p).into()) {
        Some(c) => c.to_string(),
        None => format!("({:.2}, {:.2}, {:.2}) m", p[0], p[1], p[2]),
    }
}

/// e1, e2, e3 / Ω1, Ω2, Ω3 (the paper's MATLAB order: blue, red, yellow).
const COMPONENTS: [RGBColor; 3] = [RGBColor(0, 114, 189), RGBColor(217, 83, 25), RGBColor(237, 177, 32)];

impl Figure for StepFigure {
    fn size(&self) -> (u32, u32) {
        (1200, 520)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()>
    where
        DB::ErrorType: 'static,
    {
        let (title, body) = root.split_vertically(44);
        title.draw(&Text::new(self.title.as_str(), (20, 12), font(22.0))).map_err(plot_err)?;
        let panels = body.split_evenly((1, 2));
        let error = Panel {
            caption: "(a) position error",
            y_desc: "x − x_d [m]",
            names: ["e1 (x)", "e2 (y)", "e3 (z)"],
            pick: |r: &(f64, [f64; 3], [f64; 3])| r.1,
        };
        let omega = Panel {
            caption: "(b) angular velocity",
            y_desc: "Ω [rad/s]",
            names: ["Ω1", "Ω2", "Ω3"],
            pick: |r: &(f64, [f64; 3], [f64; 3])| r.2,
        };
        error.draw(&panels[0], &self.rows)?;
        omega.draw(&panels[1], &self.rows)?;
        Ok(())
    }
}

struct Panel<F> {
    caption: &'static str,
    y_desc: &'static str,
    names: [&'static str; 3],
    pick: F,
}

impl<F: Fn(&(f64, [f64; 3], [f64; 3])) -> [f64; 3]> Panel<F> {
    fn draw<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>, rows: &[(f64, [f64; 3], [f64; 3])]) -> Result<()>
    where
        DB::ErrorType: 'static,
    {
        let t_end = rows.last().map_or(1.0, |r| r.0).max(0.1);
        let (lo, hi) =
            rows.iter().flat_map(|r| (self.pick)(r)).fold((0.0f64, 0.0f64), |(lo, hi), v| (lo.min(v), hi.max(v)));
        let pad = ((hi - lo) * 0.08).max(1e-3);
        let mut chart = ChartBuilder::on(area)
            .caption(self.caption, font(20.0))
            .margin(14)
            .x_label_area_size(45)
            .y_label_area_size(70)
            .build_cartesian_2d(0.0..t_end, (lo - pad)..(hi + pad))
            .map_err(plot_err)?;
        chart
            .configure_mesh()
            .x_desc("time since the set-point changed [s]")
            .y_desc(self.y_desc)
            .x_label_formatter(&|v| tick_label(*v, t_end))
            .y_label_formatter(&|v| tick_label(*v, hi - lo + 2.0 * pad))
            .label_style(font(14.0))
            .axis_desc_style(font(16.0))
            .light_line_style(RGBColor(238, 238, 238))
            .draw()
            .map_err(plot_err)?;
        for (a, colour) in COMPONENTS.iter().enumerate() {
            chart
                .draw_series(LineSeries::new(rows.iter().map(|r| (r.0, (self.pick)(r)[a])), colour.stroke_width(3)))
                .map_err(plot_err)?
                .label(self.names[a])
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], colour.stroke_width(3)));
        }
        chart
            .configure_series_labels()
            // Every curve ends near zero: the legend goes to the side farther from it.
            .position(if hi.abs() < lo.abs() {
                SeriesLabelPosition::LowerRight
            } else {
                SeriesLabelPosition::UpperRight
            })
            .label_font(font(15.0))
            .background_style(WHITE.mix(0.85))
            .border_style(RGBColor(180, 180, 180))
            .draw()
            .map_err(plot_err)?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn at(t: f64, xd: f64) -> Sample {
        Sample { t, x: [0.0; 3], v: [0.0; 3], w: [0.0; 3], xd: [xd, 0.5, 0.5] }
    }

    #[test]
    fn a_step_lasts_from_one_set_point_change_to_the_next() {
        let track = [at(0.0, 0.5), at(0.01, 0.5), at(0.02, 1.5), at(0.03, 1.5), at(0.04, 2.5)];
        assert_eq!(steps(&track), vec![Step { k: 1, first: 2, end: 4 }, Step { k: 2, first: 4, end: 5 }]);
        assert!(steps(&track[..2]).is_empty());
        assert_eq!(default_step(&track), 1);
        let mut climb_first = track;
        climb_first[2].xd = [0.5, 0.5, 1.5];
        climb_first[3].xd = [0.5, 0.5, 1.5];
        climb_first[4].xd = [1.5, 0.5, 1.5];
        assert_eq!(default_step(&climb_first), 2, "the first horizontal step");
    }
}
