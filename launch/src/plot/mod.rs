//! `launch plot <out>`: the paper's figures from a run folder, as PNG and SVG; `launch plot
//! speed <out>…`: the UAVs' speed over time of one or more runs side by side.
//!
//! Layout: `run_folder` reads what `launch run` left; `paths3d` is Fig. 5 (planned and flown
//! paths in 3D), `step` Fig. 6 (error and angular velocity over one step), `timeline` every
//! UAV's distance to goal with its events, `speed` every UAV's speed, one panel per run;
//! `render` draws a [`render::Figure`] to both formats and stages the files so that they appear
//! only when every figure has been drawn; `batch` is the success-rate figure of `launch batch`.

use std::path::PathBuf;

use anyhow::{bail, Context, Result};
use clap::{Args, Subcommand};
use swarm_common::run_folder::EVENTS_FILE;

mod batch;
mod paths3d;
mod render;
mod run_folder;
mod speed;
mod step;
mod timeline;

pub use batch::{success_vs_uavs, SuccessPoint};

use paths3d::PathsFigure;
use render::Staged;
use run_folder::RunFolder;
use step::StepFigure;
use timeline::TimelineFigure;

#[derive(Debug, Args)]
#[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
pub struct PlotArgs {
    #[command(subcommand)]
    pub command: Option<PlotCommand>,
    /// Run folder written by `launch run --out DIR` (summary.json, trajectory.csv, scenario.toml,
    /// events.csv); one named `speed` is given as `./speed`.
    #[arg(required = true)]
    pub out: Option<PathBuf>,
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

#[derive(Debug, Subcommand)]
pub enum PlotCommand {
    /// Every UAV's speed over time, one panel per run folder side by side on the same axes, each
    /// titled with the motion its run flew (e.g. `launch plot speed stop continuous --to speed.png`).
    Speed(speed::SpeedArgs),
}

/// The figures' file stems, without extension.
pub const FIGURES: [&str; 4] = ["fig5a_planned", "fig5b_flown", "fig6_step", "timeline"];

/// Draws every figure (or, with `speed`, the speed figure); on any error no figure file is
/// written or replaced.
pub fn run(args: PlotArgs) -> Result<i32> {
    let out = match (args.command, args.out) {
        (Some(PlotCommand::Speed(speed)), _) => return speed::run(speed),
        (None, Some(out)) => out,
        (None, None) => bail!("give a run folder: `launch plot <out>`, or `launch plot speed <out>…`"),
    };
    let run = RunFolder::load(&out)?;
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

    let dir = args.figures.unwrap_or_else(|| out.join("figures"));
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

#[cfg(test)]
mod tests {
    use clap::Parser;

    use super::*;

    #[derive(Parser)]
    struct Cli {
        #[command(flatten)]
        plot: PlotArgs,
    }

    fn parse(args: &[&str]) -> Result<PlotArgs, String> {
        Cli::try_parse_from(std::iter::once("plot").chain(args.iter().copied()))
            .map(|c| c.plot)
            .map_err(|e| e.to_string())
    }

    #[test]
    fn a_run_folder_draws_the_papers_figures_and_speed_several_runs_speeds() {
        let paper = parse(&["out", "--uav", "3"]).unwrap();
        assert_eq!((paper.out, paper.uav, paper.command.is_none()), (Some(PathBuf::from("out")), Some(3), true));
        let speed = parse(&["speed", "a", "b", "--to", "s.png"]).unwrap();
        match speed.command {
            Some(PlotCommand::Speed(s)) => {
                assert_eq!((s.runs, s.to), (vec![PathBuf::from("a"), PathBuf::from("b")], Some(PathBuf::from("s.png"))))
            }
            None => panic!("not the speed figure"),
        }
        assert_eq!(parse(&["./speed"]).unwrap().out, Some(PathBuf::from("./speed")), "a folder named speed");
        assert!(parse(&[]).unwrap_err().contains("<OUT>"), "a run folder is needed");
        assert!(parse(&["speed"]).unwrap_err().contains("<OUT>"), "at least one run folder");
        assert!(parse(&["speed", "a", "--uav", "1"]).is_err(), "the paper figures' flags are not the speed figure's");
    }
}
