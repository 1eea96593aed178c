//! The paper's Fig. 5: every UAV's path in the room, (a) as planned by A* (the cells it
//! occupied, joined by straight segments between centres) and (b) as flown. Starts are
//! triangles, goals squares, obstacles translucent boxes with their cell centres as dots.

use anyhow::Result;
use plotters::coord::Shift;
use plotters::prelude::*;
use swarm_common::grid::Room;
use swarm_common::scenario::ObstacleBox;

use super::render::{font, plot_err, uav_colour, Figure};
use super::run_folder::RunFolder;

/// Flown tracks are thinned to points this far apart [m] (the file has one per control tick).
const THIN_M: f64 = 0.15;

pub struct PathsFigure {
    title: String,
    room: Room,
    boxes: Vec<ObstacleBox>,
    uavs: Vec<UavPath>,
}

struct UavPath {
    id: u32,
    /// World coordinates [m].
    points: Vec<[f64; 3]>,
    start: [f64; 3],
    goal: [f64; 3],
}

impl PathsFigure {
    /// Fig. 5a: the cells each UAV occupied, in order.
    pub fn planned(run: &RunFolder) -> PathsFigure {
        let room = run.scenario.room;
        let uavs = run
            .summary
            .uavs
            .iter()
            .map(|u| UavPath {
                id: u.id,
                points: u.path.iter().map(|c| room.centre(*c).into()).collect(),
                start: room.centre(u.start).into(),
                goal: room.centre(u.goal).into(),
            })
            .collect();
        PathsFigure::new(format!("(a) Paths planned with A* — {}", run.summary.scenario), run, uavs)
    }

    /// Fig. 5b: the positions the world integrated.
    pub fn flown(run: &RunFolder) -> PathsFigure {
        let room = run.scenario.room;
        let uavs = run
            .summary
            .uavs
            .iter()
            .map(|u| {
                let mut points: Vec<[f64; 3]> = Vec::new();
                let track = &run.tracks[&u.id];
                for (i, s) in track.iter().enumerate() {
                    let far = !matches!(points.last(), Some(p) if dist(p, &s.x) < THIN_M);
                    if far || i + 1 == track.len() {
                        points.push(s.x);
                    }
                }
                UavPath { id: u.id, points, start: room.centre(u.start).into(), goal: room.centre(u.goal).into() }
            })
            .collect();
        PathsFigure::new(format!("(b) Flown paths — {}", run.summary.scenario), run, uavs)
    }

    fn new(title: String, run: &RunFolder, uavs: Vec<UavPath>) -> PathsFigure {
        PathsFigure { title, room: run.scenario.room, boxes: run.scenario.obstacle_boxes.clone(), uavs }
    }
}

fn dist(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

/// World (x, y, z), z up, to the chart's (x, y, z): plotters draws its y upwards and its frame
/// is right-handed, so world y becomes the chart's −z (a rotation, not a mirror image).
fn chart(p: [f64; 3]) -> (f64, f64, f64) {
    (p[0], p[2], -p[1])
}

impl Figure for PathsFigure {
    fn size(&self) -> (u32, u32) {
        (1000, 900)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()>
    where
        DB::ErrorType: 'static,
    {
        let ext = self.room.extent();
        let (title_area, body) = root.split_vertically(50);
        title_area.draw(&Text::new(self.title.as_str(), (20, 14), font(26.0))).map_err(plot_err)?;
        let (plot, legend) = body.split_horizontally(860);
        let mut c = ChartBuilder::on(&plot)
            .margin(10)
            .build_cartesian_3d(0.0..ext.x, 0.0..ext.z, -ext.y..0.0)
            .map_err(plot_err)?;
        c.with_projection(|mut p| {
            // Seen from the origin's corner, a little from above: in the paper scenario the
            // standing wall is in front, the hanging one behind it, and both read as boxes.
            p.pitch = 0.45;
            p.yaw = -0.6;
            p.scale = 0.8;
            p.into_matrix()
        });
        c.configure_axes()
            .light_grid_style(RGBColor(230, 230, 230))
            .max_light_lines(1)
            .label_style(font(14.0))
            .x_formatter(&|v| format!("{v:.0}"))
            .y_formatter(&|v| format!("{v:.0}"))
            // The x and y axes meet at the origin: one "0" is enough.
            .z_formatter(&|v| if *v < -0.5 { format!("{:.0}", -v) } else { String::new() })
            .draw()
            .map_err(plot_err)?;
        // Axis names just outside the edges that carry the tick labels in this view.
        let names = [
            ("x [m]", [ext.x * 0.55, -0.14 * ext.y, 0.0]),
            ("y [m]", [-0.14 * ext.x, ext.y * 0.5, 0.0]),
            ("z [m]", [ext.x, -0.03 * ext.y, ext.z * 1.08]),
        ];
        c.draw_series(names.iter().map(|(n, p)| Text::new(*n, chart(*p), font(18.0)))).map_err(plot_err)?;

        for b in &self.boxes {
            draw_box(&mut c, b, self.room.cell)?;
        }
        // Shadows on the floor make the heights readable.
        for u in &self.uavs {
            let shadow = u.points.iter().map(|p| chart([p[0], p[1], 0.0]));
            c.draw_series(LineSeries::new(shadow, uav_colour(u.id).mix(0.3).stroke_width(2))).map_err(plot_err)?;
        }
        for u in &self.uavs {
            let colour = uav_colour(u.id);
            c.draw_series(LineSeries::new(u.points.iter().map(|p| chart(*p)), colour.stroke_width(3)))
                .map_err(plot_err)?;
        }
        for u in &self.uavs {
            let colour = uav_colour(u.id);
            c.draw_series([TriangleMarker::new(chart(u.start), 10, colour.filled())]).map_err(plot_err)?;
            let goal = chart(u.goal);
            c.draw_series([EmptyElement::at(goal) + Rectangle::new([(-8, -8), (8, 8)], colour.filled())])
                .map_err(plot_err)?;
            c.draw_series([EmptyElement::at(goal) + Rectangle::new([(-8, -8), (8, 8)], BLACK.stroke_width(1))])
                .map_err(plot_err)?;
        }
        draw_legend(&legend, &self.uavs)?;
        Ok(())
    }
}

type Chart3d<'a, DB> = ChartContext<
    'a,
    DB,
    plotters::coord::cartesian::Cartesian3d<
        plotters::coord::types::RangedCoordf64,
        plotters::coord::types::RangedCoordf64,
        plotters::coord::types::RangedCoordf64,
    >,
>;

/// An obstacle box: translucent faces, dark edges, and a dot at every cell centre (the paper's
/// "black circles").
fn draw_box<DB: DrawingBackend>(c: &mut Chart3d<'_, DB>, b: &ObstacleBox, cell: f64) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let lo = b.min.map(|v| v as f64 * cell);
    let hi = b.max.map(|v| v as f64 * cell);
    let corner = |i: usize| {
        [
            if i & 1 == 0 { lo[0] } else { hi[0] },
            if i & 2 == 0 { lo[1] } else { hi[1] },
            if i & 4 == 0 { lo[2] } else { hi[2] },
        ]
    };
    const FACES: [[usize; 4]; 6] = [[0, 1, 3, 2], [4, 5, 7, 6], [0, 1, 5, 4], [2, 3, 7, 6], [0, 2, 6, 4], [1, 3, 7, 5]];
    let grey = RGBColor(60, 60, 60);
    c.draw_series(FACES.iter().map(|f| Polygon::new(f.map(|i| chart(corner(i))).to_vec(), grey.mix(0.12).filled())))
        .map_err(plot_err)?;
    let dots = b.cells().map(|cell_idx| {
        let p = [0, 1, 2].map(|a| (cell_idx.0[a] as f64 + 0.5) * cell);
        Circle::new(chart(p), 2, BLACK.mix(0.35).filled())
    });
    c.draw_series(dots).map_err(plot_err)?;
    const EDGES: [(usize, usize); 12] =
        [(0, 1), (2, 3), (4, 5), (6, 7), (0, 2), (1, 3), (4, 6), (5, 7), (0, 4), (1, 5), (2, 6), (3, 7)];
    c.draw_series(
        EDGES.iter().map(|(a, b)| PathElement::new(vec![chart(corner(*a)), chart(corner(*b))], grey.stroke_width(1))),
    )
    .map_err(plot_err)?;
    Ok(())
}

/// UAV colours and what the markers mean.
fn draw_legend<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, uavs: &[UavPath]) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let mut y = 40;
    for u in uavs {
        let colour = uav_colour(u.id);
        area.draw(&PathElement::new(vec![(5, y), (35, y)], colour.stroke_width(4))).map_err(plot_err)?;
        area.draw(&Text::new(format!("UAV {}", u.id), (42, y - 8), font(16.0))).map_err(plot_err)?;
        y += 28;
    }
    y += 14;
    let dark = RGBColor(80, 80, 80);
    area.draw(&TriangleMarker::new((20, y), 9, dark.filled())).map_err(plot_err)?;
    area.draw(&Text::new("start", (42, y - 8), font(16.0))).map_err(plot_err)?;
    y += 28;
    area.draw(&Rectangle::new([(13, y - 7), (27, y + 7)], dark.filled())).map_err(plot_err)?;
    area.draw(&Text::new("goal", (42, y - 8), font(16.0))).map_err(plot_err)?;
    y += 28;
    area.draw(&Rectangle::new([(10, y - 9), (30, y + 9)], RGBColor(60, 60, 60).mix(0.2).filled())).map_err(plot_err)?;
    area.draw(&Circle::new((20, y), 2, BLACK.mix(0.5).filled())).map_err(plot_err)?;
    area.draw(&Text::new("obstacle", (42, y - 8), font(16.0))).map_err(plot_err)?;
    y += 28;
    area.draw(&PathElement::new(vec![(5, y), (35, y)], dark.mix(0.3).stroke_width(2))).map_err(plot_err)?;
    area.draw(&Text::new("on the floor", (42, y - 8), font(16.0))).map_err(plot_err)?;
    Ok(())
}
