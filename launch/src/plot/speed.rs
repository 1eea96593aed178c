//! `launch plot speed OUT…`: every UAV's speed |v| over time, from `trajectory.csv`, one panel
//! per run folder, side by side on the same axes. Each panel is titled with the motion its run
//! flew (`[motion] kind` of the folder's `scenario.toml`), so a stop-motion run, whose UAVs come
//! to rest in every cell, and a continuous one, whose UAVs fly through them, compare at a glance;
//! a continuous run's `[motion] max_speed` is drawn dashed across its panel.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use clap::Args;
use plotters::coord::Shift;
use plotters::element::DashedPathElement;
use plotters::prelude::*;
use swarm_common::params::MotionKind;

use super::render::{font, plot_err, tick_label, uav_colour, Figure, Staged};
use super::run_folder::{RunFolder, Sample};

#[derive(Debug, Args)]
pub struct SpeedArgs {
    /// Run folders written by `launch run --out DIR`, one panel each, side by side in this order
    /// (e.g. one run with `--motion stop`, one with `--motion continuous`); at most 6.
    #[arg(required = true, value_name = "OUT")]
    pub runs: Vec<PathBuf>,
    /// Where the figure goes: FILE.png and FILE.svg (a .png or .svg ending is replaced)
    /// [default: <OUT>/figures/speed with one run folder; needed with several].
    #[arg(long, value_name = "FILE")]
    pub to: Option<PathBuf>,
}

/// Most panels side by side.
pub const MAX_RUNS: usize = 6;
/// Lines are thinned to one point per this much simulated time [s], as in the timeline.
const THIN_S: f64 = 0.05;
/// Width of one panel and of the legend column beside them, and the figure's height [px].
pub const PANEL_WIDTH: u32 = 620;
pub const LEGEND_WIDTH: u32 = 150;
pub const HEIGHT: u32 = 520;
/// UAVs the legend names: the palette's colours, which repeat after them.
const LEGEND_UAVS: usize = 10;
/// The dashed line of `[motion] max_speed`.
const LIMIT_COLOUR: RGBColor = RGBColor(90, 90, 90);

/// Draws the figure; on any error no file is written or replaced.
pub fn run(args: SpeedArgs) -> Result<i32> {
    if args.runs.len() > MAX_RUNS {
        bail!(
            "{} run folders: a figure holds at most {MAX_RUNS} side by side; draw them in several figures",
            args.runs.len()
        );
    }
    let stem = figure_stem(&args)?;
    let panels: Vec<Panel> =
        args.runs.iter().map(|dir| Ok(Panel::of(&RunFolder::load(dir)?, dir))).collect::<Result<_>>()?;
    if let Some(dir) = stem.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)
            .with_context(|| format!("cannot create {} for the figure (choose another with --to)", dir.display()))?;
    }
    let mut staged = Staged::default();
    staged.draw(&SpeedFigure::new(panels), &stem)?;
    for path in staged.commit()? {
        println!("{}", path.display());
    }
    Ok(0)
}

/// The figure's path without its extension.
fn figure_stem(args: &SpeedArgs) -> Result<PathBuf> {
    let stem = match (&args.to, args.runs.as_slice()) {
        (Some(to), _) if to.is_dir() => {
            bail!("--to {} is a folder: give a file in it, e.g. --to {}", to.display(), to.join("speed.png").display())
        }
        (Some(to), _) => match to.extension().and_then(|e| e.to_str()) {
            Some("png" | "svg") => to.with_extension(""),
            _ => to.clone(),
        },
        (None, [one]) => one.join("figures").join("speed"),
        (None, runs) => bail!(
            "{} run folders make one figure, which belongs to none of them: say where it goes with --to FILE \
             (e.g. --to speed.png)",
            runs.len()
        ),
    };
    Ok(stem)
}

/// One run folder's panel.
struct Panel {
    title: String,
    folder: String,
    /// A continuous run's `[motion] max_speed` [m/s].
    max_speed: Option<f64>,
    /// Per UAV: id, (t, |v|) thinned.
    lines: Vec<(u32, Vec<(f64, f64)>)>,
}

impl Panel {
    fn of(run: &RunFolder, dir: &Path) -> Panel {
        let motion = &run.scenario.motion;
        let max_speed = match motion.kind {
            MotionKind::Stop => None,
            MotionKind::Continuous => Some(motion.max_speed),
        };
        Panel {
            title: format!("{} motion: {} ({})", motion.kind.as_str(), run.summary.scenario, run.summary.status),
            folder: dir.display().to_string(),
            max_speed,
            lines: run.tracks.iter().map(|(&id, track)| (id, speeds(track))).collect(),
        }
    }
}

/// A track's speed |v| over time, one point per [`THIN_S`] and its last.
fn speeds(track: &[Sample]) -> Vec<(f64, f64)> {
    let mut line: Vec<(f64, f64)> = Vec::new();
    for (i, s) in track.iter().enumerate() {
        if !matches!(line.last(), Some((t, _)) if s.t - t < THIN_S) || i + 1 == track.len() {
            line.push((s.t, s.v.iter().map(|c| c * c).sum::<f64>().sqrt()));
        }
    }
    line
}

pub struct SpeedFigure {
    panels: Vec<Panel>,
    /// The axes every panel shares.
    t_max: f64,
    v_max: f64,
    /// Every UAV id of any panel, ascending.
    ids: Vec<u32>,
}

impl SpeedFigure {
    fn new(panels: Vec<Panel>) -> SpeedFigure {
        let points = || panels.iter().flat_map(|p| p.lines.iter().flat_map(|(_, l)| l.iter()));
        let t_end = points().fold(0.0, |m: f64, (t, _)| m.max(*t));
        let fastest = points().fold(0.0, |m: f64, (_, v)| m.max(*v));
        let limit = panels.iter().filter_map(|p| p.max_speed).fold(0.0, f64::max);
        let mut ids: Vec<u32> = panels.iter().flat_map(|p| p.lines.iter().map(|(id, _)| *id)).collect();
        ids.sort_unstable();
        ids.dedup();
        SpeedFigure { t_max: t_end.max(1.0) * 1.01, v_max: fastest.max(limit).max(0.1) * 1.1, panels, ids }
    }
}

impl Figure for SpeedFigure {
    fn size(&self) -> (u32, u32) {
        (PANEL_WIDTH * self.panels.len() as u32 + LEGEND_WIDTH, HEIGHT)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()>
    where
        DB::ErrorType: 'static,
    {
        let (plots, legend) = root.split_horizontally(PANEL_WIDTH * self.panels.len() as u32);
        for (panel, area) in self.panels.iter().zip(plots.split_evenly((1, self.panels.len()))) {
            self.draw_panel(panel, &area)?;
        }
        let mut y = 70;
        for id in self.ids.iter().take(LEGEND_UAVS) {
            legend.draw(&PathElement::new(vec![(5, y), (35, y)], uav_colour(*id).stroke_width(3))).map_err(plot_err)?;
            legend.draw(&Text::new(format!("UAV {id}"), (42, y - 8), font(15.0))).map_err(plot_err)?;
            y += 26;
        }
        if self.ids.len() > LEGEND_UAVS {
            let more = format!("and {} more", self.ids.len() - LEGEND_UAVS);
            legend.draw(&Text::new(more, (5, y - 8), font(15.0))).map_err(plot_err)?;
            y += 26;
        }
        if self.panels.iter().any(|p| p.max_speed.is_some()) {
            y += 16;
            legend
                .draw(&DashedPathElement::new(vec![(5, y), (35, y)], 8, 6, LIMIT_COLOUR.stroke_width(2)))
                .map_err(plot_err)?;
            legend.draw(&Text::new("max_speed", (42, y - 8), font(15.0))).map_err(plot_err)?;
        }
        Ok(())
    }
}

impl SpeedFigure {
    fn draw_panel<DB: DrawingBackend>(&self, panel: &Panel, area: &DrawingArea<DB, Shift>) -> Result<()>
    where
        DB::ErrorType: 'static,
    {
        let (t_max, v_max) = (self.t_max, self.v_max);
        let mut chart = ChartBuilder::on(area)
            .caption(panel.title.as_str(), font(20.0))
            .margin(14)
            .x_label_area_size(44)
            .y_label_area_size(60)
            .build_cartesian_2d(0.0..t_max, 0.0..v_max)
            .map_err(plot_err)?;
        chart
            .configure_mesh()
            .x_desc("t [s]")
            .y_desc("speed |v| [m/s]")
            .x_label_formatter(&|v| tick_label(*v, t_max))
            .y_label_formatter(&|v| tick_label(*v, v_max))
            .label_style(font(14.0))
            .axis_desc_style(font(16.0))
            .light_line_style(RGBColor(238, 238, 238))
            .draw()
            .map_err(plot_err)?;
        for (id, line) in &panel.lines {
            chart
                .draw_series(LineSeries::new(line.iter().copied(), uav_colour(*id).stroke_width(2)))
                .map_err(plot_err)?;
        }
        if let Some(limit) = panel.max_speed {
            chart
                .draw_series(DashedLineSeries::new(
                    vec![(0.0, limit), (t_max, limit)],
                    8,
                    6,
                    LIMIT_COLOUR.stroke_width(2),
                ))
                .map_err(plot_err)?;
        }
        let grey = RGBColor(110, 110, 110);
        chart
            .draw_series([
                EmptyElement::at((0.0, v_max)) + Text::new(panel.folder.clone(), (8, 6), font(13.0).color(&grey))
            ])
            .map_err(plot_err)?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use std::time::Instant;

    use swarm_common::protocol::keys::RunId;
    use swarm_common::scenario::Scenario;
    use swarm_world::record::RecordOptions;

    use super::*;

    /// Two UAVs crossing a small room, stopping in every cell or flying through.
    const SCENARIO: &str = "name = \"two\"\n[room]\nsize = [6, 5, 3]\n\
        [[uav]]\nstart = [0, 0, 1]\ngoal = [4, 0, 1]\n[[uav]]\nstart = [0, 3, 0]\ngoal = [3, 4, 2]\n";

    /// A run folder of [`SCENARIO`] flown with `motion`, by the in-process engine.
    fn run_folder(root: &Path, motion: MotionKind) -> PathBuf {
        let path = root.join(format!("{}.toml", motion.as_str()));
        std::fs::write(&path, crate::motion::with_kind(SCENARIO, motion).unwrap()).unwrap();
        let out = root.join(motion.as_str());
        swarm_common::run_folder::prepare_dir(&out).unwrap();
        let scenario = Scenario::load(&path).unwrap();
        let opts = crate::inproc::InprocOptions {
            scenario_path: &path,
            out: &out,
            run_id: RunId::new("speed-test").unwrap(),
            record: RecordOptions { file: false, live: None },
            trajectory: true,
            lose: &[],
            launched_at: Instant::now(),
            tick_timeout: std::time::Duration::from_secs(2),
            stop: tokio::sync::watch::channel(false).1,
            report: &|_| {},
            threads: 1,
        };
        let runtime = tokio::runtime::Builder::new_current_thread().enable_all().build().unwrap();
        let summary = runtime.block_on(crate::inproc::run(&scenario, opts)).unwrap();
        assert_eq!(summary.status.as_str(), "success", "{}", summary.reason);
        out
    }

    fn sample(t: f64, v: [f64; 3]) -> Sample {
        Sample { t, x: [0.0; 3], v, w: [0.0; 3], xd: [0.0; 3] }
    }

    #[test]
    fn the_speed_is_the_velocitys_length_thinned_but_for_the_last() {
        let track: Vec<Sample> =
            (0..12).map(|i| sample(i as f64 * 0.01, [3.0 * i as f64, 0.0, -4.0 * i as f64])).collect();
        let line = speeds(&track);
        assert_eq!(line, [(0.0, 0.0), (0.05, 25.0), (0.1, 50.0), (0.11, 55.0)]);
    }

    #[test]
    fn a_stop_run_and_a_continuous_run_are_drawn_side_by_side() {
        let dir = tempfile::tempdir().unwrap();
        let (stop, continuous) =
            (run_folder(dir.path(), MotionKind::Stop), run_folder(dir.path(), MotionKind::Continuous));
        let to = dir.path().join("figs").join("speed.png");
        let args = SpeedArgs { runs: vec![stop.clone(), continuous.clone()], to: Some(to.clone()) };
        assert_eq!(run(args).unwrap(), 0);
        let png = std::fs::read(&to).unwrap();
        assert_eq!(&png[1..4], b"PNG");
        let width = u32::from_be_bytes(png[16..20].try_into().unwrap());
        let height = u32::from_be_bytes(png[20..24].try_into().unwrap());
        assert_eq!((width, height), (2 * PANEL_WIDTH + LEGEND_WIDTH, HEIGHT));
        let svg = std::fs::read_to_string(dir.path().join("figs/speed.svg")).unwrap();
        let texts: Vec<&str> = svg
            .split("<text")
            .skip(1)
            .filter_map(|t| Some(t.split_once('>')?.1.split_once("</text>")?.0.trim()))
            .collect();
        for title in ["stop motion: two (success)", "continuous motion: two (success)"] {
            assert!(texts.contains(&title), "{title}: {texts:?}");
        }
        for folder in [&stop, &continuous] {
            assert!(texts.contains(&folder.display().to_string().as_str()), "{}: {texts:?}", folder.display());
        }
        // Each UAV's colour in both panels, and the continuous run's limit, dashed, once.
        for id in [0, 1] {
            let RGBColor(r, g, b) = uav_colour(id);
            let stroke = format!("stroke=\"#{r:02X}{g:02X}{b:02X}\"");
            assert!(svg.matches(&stroke).count() >= 3, "UAV {id}: two lines and the legend");
        }
        assert_eq!(texts.iter().filter(|t| **t == "max_speed").count(), 1, "the legend names the dashed line");

        // The panels hold the runs' own speeds: at rest at the start, moving later, and the
        // continuous run within its limit (2 m/s by default, with a tracking margin).
        let panels: Vec<Panel> = [&stop, &continuous].map(|d| Panel::of(&RunFolder::load(d).unwrap(), d)).into();
        assert_eq!((panels[0].max_speed, panels[1].max_speed), (None, Some(2.0)));
        for panel in &panels {
            for (id, line) in &panel.lines {
                assert_eq!(line[0].1, 0.0, "UAV {id} starts at rest");
                let top = line.iter().fold(0.0, |m: f64, (_, v)| m.max(*v));
                assert!(top > 0.1 && top < 3.0, "{}: UAV {id} peaks at {top} m/s", panel.title);
            }
        }
    }

    #[test]
    fn where_the_figure_goes() {
        let args = |runs: &[&str], to: Option<&str>| SpeedArgs {
            runs: runs.iter().map(PathBuf::from).collect(),
            to: to.map(PathBuf::from),
        };
        assert_eq!(figure_stem(&args(&["a"], None)).unwrap(), Path::new("a/figures/speed"));
        assert_eq!(figure_stem(&args(&["a", "b"], Some("x/s.png"))).unwrap(), Path::new("x/s"));
        assert_eq!(figure_stem(&args(&["a"], Some("s.svg"))).unwrap(), Path::new("s"));
        assert_eq!(figure_stem(&args(&["a"], Some("speed-v2"))).unwrap(), Path::new("speed-v2"));
        let e = figure_stem(&args(&["a", "b"], None)).unwrap_err().to_string();
        assert!(e.contains("2 run folders") && e.contains("--to FILE"), "{e}");
        let dir = tempfile::tempdir().unwrap();
        let e = figure_stem(&args(&["a"], dir.path().to_str())).unwrap_err().to_string();
        assert!(e.contains("is a folder"), "{e}");
        let seven: Vec<&str> = vec!["a"; MAX_RUNS + 1];
        let e = run(args(&seven, Some("s.png"))).unwrap_err().to_string();
        assert!(e.contains("at most 6"), "{e}");
        let e = run(args(&["/nonexistent/run"], Some(dir.path().join("s.png").to_str().unwrap()))).unwrap_err();
        assert!(e.to_string().contains("does not exist"), "{e}");
        assert!(!dir.path().join("s.png").exists() && !dir.path().join("s.svg").exists());
    }
}
