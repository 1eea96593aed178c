//! `launch plot <out>`: the paper's figures from a run folder, as PNG and SVG.
//!
//! Layout: `run_folder` reads what `launch run` left; `paths3d` is Fig. 5 (planned and flown
//! paths in 3D), `step` Fig. 6 (error and angular velocity over one step), `timeline` every
//! UAV's distance to goal with its events; `render` draws a [`render::Figure`] to both formats
//! and stages the files so that they appear only when every figure has been drawn; `batch` is
//! the success-rate figure of `launch batch`.

use std::path::PathBuf;

use anyhow::{bail, Context, Result};
use clap::Args;
use swarm_common::run_folder::EVENTS_FILE;

mod batch;
mod paths3d;
mod render;
mod run_folder;
mod step;
mod timeline;

pub use batch::{success_vs_uavs, SuccessPoint};

use paths3d::PathsFigure;
use render::Staged;
use run_folder::RunFolder;
use step::StepFigure;
use timeline::TimelineFigure;

#[derive(Debug, Args)]
pub struct PlotArgs {
    /// Run folder written by `launch run --out DIR` (summary.json, trajectory.csv, scenario.toml,
    /// events.csv).
    pub out: PathBuf,
    /// Where the figures go [default: <out>/figures].
    #[arg(long)]
    pub figures: Option<PathBuf>,
    /// UAV whose step Fig. 6 shows [default: the lowest id].
    #[arg(long)]
    pub uav: Option<u32>,
    /// Which step of that UAV Fig. 6 shows: the k-th change of its set-point, from 1
    /// [default: its first horizontal step, as in the paper's Fig. 6].
    #[arg(long)]
    pub step: Option<usize>,
}

/// The figures' file stems, without extension.
pub const FIGURES: [&str; 4] = ["fig5a_planned", "fig5b_flown", "fig6_step", "timeline"];

/// Draws every figure; on any error no figure file is written or replaced.
pub fn run(args: PlotArgs) -> Result<i32> {
    let run = RunFolder::load(&args.out)?;
    let uav = match args.uav {
        Some(id) => id,
        None => *run.tracks.keys().next().expect("a loaded run has at least one UAV"),
    };
    let k = match (args.step, run.tracks.get(&uav)) {
        (Some(k), _) => k,
        (None, Some(track)) => step::default_step(track),
        (None, None) => 1,
    };
    let step = StepFigure::new(&run, uav, k)?;
    let note = match &run.events {
        Some(_) => None,
        None => Some(format!("no {EVENTS_FILE} in the run folder: waits and temporary goals are not marked")),
    };
    if let Some(n) = &note {
        eprintln!("note: {n} (runs before events were recorded have none)");
    }
    let (timeline, warnings) = TimelineFigure::new(&run, note);
    for w in warnings {
        eprintln!("warning: {w}");
    }

    let dir = args.figures.unwrap_or_else(|| args.out.join("figures"));
    if dir.exists() && !dir.is_dir() {
        bail!("{} exists and is not a folder: choose another with --figures", dir.display());
    }
    std::fs::create_dir_all(&dir).with_context(|| {
        format!("cannot create the figures folder {} (choose another with --figures)", dir.display())
    })?;
    let probe = dir.join(format!(".launch-plot-probe.{}", std::process::id()));
    std::fs::write(&probe, b"")
        .with_context(|| format!("cannot write into {} (choose another folder with --figures)", dir.display()))?;
    let _ = std::fs::remove_file(&probe);
    let mut staged = Staged::default();
    let stem = |name: &str| dir.join(name);
    staged.draw(&PathsFigure::planned(&run), &stem(FIGURES[0]))?;
    staged.draw(&PathsFigure::flown(&run), &stem(FIGURES[1]))?;
    staged.draw(&step, &stem(FIGURES[2]))?;
    staged.draw(&timeline, &stem(FIGURES[3]))?;
    for path in staged.commit()? {
        println!("{}", path.display());
    }
    Ok(0)
}
