//! Every UAV's distance to its goal over the run, with the coordination and fault events of
//! `events.csv` marked on the UAV's line.

use anyhow::Result;
use plotters::coord::Shift;
use plotters::prelude::*;
use swarm_common::run_folder::EventRow;
use swarm_common::summary::EventKind;

use super::render::{font, plot_err, tick_label, uav_colour, Figure};
use super::run_folder::{RunFolder, Sample};

/// Lines are thinned to one point per this much simulated time [s].
const THIN_S: f64 = 0.05;

/// How an event is drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Mark {
    Wait,
    TemporaryGoal,
    GoalRestored,
    Arrived,
    /// Fault events (`lost`, `silent`, `failsafe`, …) and anything else: a black cross with
    /// the event's name beside it.
    Other,
}

impl Mark {
    fn of(event: EventKind) -> Mark {
        match event {
            EventKind::Wait => Mark::Wait,
            EventKind::TemporaryGoal => Mark::TemporaryGoal,
            EventKind::GoalRestored => Mark::GoalRestored,
            EventKind::Arrived => Mark::Arrived,
            _ => Mark::Other,
        }
    }
}

pub struct TimelineFigure {
    title: String,
    /// Per UAV: id, (t, distance to goal) thinned.
    lines: Vec<(u32, Vec<(f64, f64)>)>,
    /// (UAV, t, distance at t, kind, name).
    marks: Vec<(u32, f64, f64, Mark, String)>,
    /// Why no events are marked, when none are.
    note: Option<String>,
    t_end: f64,
    d_max: f64,
}

impl TimelineFigure {
    /// `note` says why events are missing (no `events.csv`); events of UAVs not in the run are
    /// returned as warnings.
    pub fn new(run: &RunFolder, note: Option<String>) -> (TimelineFigure, Vec<String>) {
        let room = run.scenario.room;
        let mut lines = Vec::new();
        let mut t_end: f64 = 0.0;
        let mut d_max: f64 = 0.0;
        for u in &run.summary.uavs {
            let goal = room.centre(u.goal);
            let track = &run.tracks[&u.id];
            let dist =
                |s: &Sample| ((s.x[0] - goal.x).powi(2) + (s.x[1] - goal.y).powi(2) + (s.x[2] - goal.z).powi(2)).sqrt();
            let mut line: Vec<(f64, f64)> = Vec::new();
            for (i, s) in track.iter().enumerate() {
                if !matches!(line.last(), Some((t, _)) if s.t - t < THIN_S) || i + 1 == track.len() {
                    line.push((s.t, dist(s)));
                }
            }
            t_end = t_end.max(track.last().map_or(0.0, |s| s.t));
            d_max = line.iter().fold(d_max, |m, (_, d)| m.max(*d));
            lines.push((u.id, line));
        }
        let mut warnings = Vec::new();
        let mut marks = Vec::new();
        for EventRow { time: t, id, event, detail } in run.events.iter().flatten() {
            let Some(line) = lines.iter().find(|(u, _)| u == id).map(|(_, l)| l) else {
                warnings.push(format!(
                    "events.csv: event `{event}` at t = {t} s is for UAV {id}, which is not in this run"
                ));
                continue;
            };
            let name = if detail.is_empty() { event.to_string() } else { format!("{event} {detail}") };
            marks.push((*id, *t, distance_at(line, *t), Mark::of(*event), name));
        }
        let title = format!("Distance to goal — {} ({})", run.summary.scenario, run.summary.status.as_str());
        (TimelineFigure { title, lines, marks, note, t_end, d_max }, warnings)
    }
}

/// An upward triangle outline around the origin (plotters' triangle marker is always filled).
fn hollow_triangle(size: i32, colour: RGBColor) -> PathElement<(i32, i32)> {
    let corner = |deg: f64| {
        let r = deg.to_radians();
        ((r.cos() * size as f64).round() as i32, (r.sin() * size as f64).round() as i32)
    };
    let (a, b, c) = (corner(-90.0), corner(30.0), corner(150.0));
    PathElement::new(vec![a, b, c, a], colour.stroke_width(2))
}

/// Linear interpolation of a (t, d) line at `t`, clamped to its ends.
fn distance_at(line: &[(f64, f64)], t: f64) -> f64 {
    let i = line.partition_point(|(lt, _)| *lt < t);
    match (i.checked_sub(1).and_then(|j| line.get(j)), line.get(i)) {
        (Some(&(t0, d0)), Some(&(t1, d1))) if t1 > t0 => d0 + (d1 - d0) * (t - t0) / (t1 - t0),
        (_, Some(&(_, d))) | (Some(&(_, d)), None) => d,
        (None, None) => 0.0,
    }
}

impl Figure for TimelineFigure {
    fn size(&self) -> (u32, u32) {
        (1200, 560)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()>
    where
        DB::ErrorType: 'static,
    {
        let (plot, legend) = root.split_horizontally(1020);
        let (t_max, d_max) = (self.t_end.max(1.0) * 1.01, self.d_max.max(1.0) * 1.05);
        let mut chart = ChartBuilder::on(&plot)
            .caption(self.title.as_str(), font(24.0))
            .margin(16)
            .x_label_area_size(48)
            .y_label_area_size(64)
            .build_cartesian_2d(0.0..t_max, 0.0..d_max)
            .map_err(plot_err)?;
        chart
            .configure_mesh()
            .x_desc("t [s]")
            .y_desc("distance to goal [m]")
            .x_label_formatter(&|v| tick_label(*v, t_max))
            .y_label_formatter(&|v| tick_label(*v, d_max))
            .label_style(font(15.0))
            .axis_desc_style(font(17.0))
            .light_line_style(RGBColor(238, 238, 238))
            .draw()
            .map_err(plot_err)?;
        for (id, line) in &self.lines {
            chart
                .draw_series(LineSeries::new(line.iter().copied(), uav_colour(*id).stroke_width(2)))
                .map_err(plot_err)?;
        }
        for (id, t, d, mark, name) in &self.marks {
            let c = uav_colour(*id);
            let p = (*t, *d);
            match mark {
                Mark::Wait => chart.draw_series([Circle::new(p, 6, c.stroke_width(2))]),
                Mark::TemporaryGoal => chart.draw_series([TriangleMarker::new(p, 9, c.filled())]),
                Mark::GoalRestored => chart.draw_series([EmptyElement::at(p) + hollow_triangle(9, c)]),
                Mark::Arrived => {
                    chart.draw_series([EmptyElement::at(p) + Rectangle::new([(-5, -5), (5, 5)], c.filled())])
                }
                Mark::Other => chart.draw_series([EmptyElement::at(p)
                    + Cross::new((0, 0), 7, BLACK.stroke_width(2))
                    + Text::new(name.clone(), (8, -18), font(13.0))]),
            }
            .map_err(plot_err)?;
        }
        if let Some(note) = &self.note {
            plot.draw(&Text::new(note.as_str(), (90, 58), font(15.0).color(&RGBColor(150, 40, 40))))
                .map_err(plot_err)?;
        }

        let mut y = 70;
        for (id, _) in &self.lines {
            legend.draw(&PathElement::new(vec![(5, y), (35, y)], uav_colour(*id).stroke_width(3))).map_err(plot_err)?;
            legend.draw(&Text::new(format!("UAV {id}"), (42, y - 8), font(15.0))).map_err(plot_err)?;
            y += 26;
        }
        y += 16;
        let dark = RGBColor(70, 70, 70);
        let keys: [(&str, Mark); 5] = [
            ("wait", Mark::Wait),
            ("temporary goal", Mark::TemporaryGoal),
            ("goal restored", Mark::GoalRestored),
            ("arrived", Mark::Arrived),
            ("fault / other", Mark::Other),
        ];
        for (label, mark) in keys {
            let p = (20, y);
            match mark {
                Mark::Wait => legend.draw(&Circle::new(p, 6, dark.stroke_width(2))),
                Mark::TemporaryGoal => legend.draw(&TriangleMarker::new(p, 9, dark.filled())),
                Mark::GoalRestored => legend.draw(&(EmptyElement::at(p) + hollow_triangle(9, dark))),
                Mark::Arrived => legend.draw(&Rectangle::new([(15, y - 5), (25, y + 5)], dark.filled())),
                Mark::Other => legend.draw(&Cross::new(p, 7, BLACK.stroke_width(2))),
            }
            .map_err(plot_err)?;
            legend.draw(&Text::new(label, (42, y - 8), font(15.0))).map_err(plot_err)?;
            y += 26;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn distance_is_interpolated_and_clamped() {
        let line = [(0.0, 4.0), (1.0, 2.0), (2.0, 0.0)];
        assert_eq!(distance_at(&line, 0.5), 3.0);
        assert_eq!(distance_at(&line, -1.0), 4.0);
        assert_eq!(distance_at(&line, 5.0), 0.0);
        assert_eq!(Mark::of(EventKind::TemporaryGoal), Mark::TemporaryGoal);
        assert_eq!(Mark::of(EventKind::Lost), Mark::Other);
    }
}
