//! `launch plot`: the paper scenario's figures are real images with drawn content, and bad
//! input is refused with a clear message and exit code 2, leaving existing figures intact.

use std::collections::{BTreeMap, HashSet};
use std::path::{Path, PathBuf};
use std::process::Output;
use std::time::Duration;

use anyhow::{ensure, Context, Result};
use swarm_common::run_folder::{self, EVENTS_FILE, SCENARIO_FILE, SUMMARY_FILE, TRAJECTORY_FILE};
use swarm_tests::{launch, run_id, scenario};

const RUN_TIMEOUT: Duration = Duration::from_secs(180);
const PLOT_TIMEOUT: Duration = Duration::from_secs(60);

/// Every figure, its size in pixels, and where its legend column begins (colours are counted
/// left of it, so that the legend's samples alone do not pass for drawn lines).
const FIGURES: [(&str, (u32, u32), u32); 4] = [
    ("fig5a_planned", (1000, 900), 860),
    ("fig5b_flown", (1000, 900), 860),
    ("fig6_step", (1200, 520), 1200),
    ("timeline", (1200, 560), 1020),
];
/// Pixels a colour must cover in the plot: more than a UAV's start and goal markers (about
/// 350), less than its shortest path in the paper scenario with them (about 850).
const MIN_LINE_PIXELS: usize = 400;
/// The colours of UAVs 0–4 (the figures' palette).
const UAV_COLOURS: [[u8; 3]; 5] = [[31, 119, 180], [255, 127, 14], [44, 160, 44], [214, 39, 40], [148, 103, 189]];
/// Fig. 6's three components.
const COMPONENT_COLOURS: [[u8; 3]; 3] = [[0, 114, 189], [217, 83, 25], [237, 177, 32]];

fn plot(args: &[&str]) -> Result<Output> {
    let mut all = vec!["plot"];
    all.extend_from_slice(args);
    launch(&all, PLOT_TIMEOUT)
}

fn text(out: &Output) -> String {
    format!("stdout:\n{}\nstderr:\n{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr))
}

fn s(p: &Path) -> &str {
    p.to_str().expect("utf-8 temp path")
}

/// A decoded PNG as RGB pixels.
struct Image {
    width: u32,
    height: u32,
    pixels: Vec<[u8; 3]>,
}

fn decode_png(path: &Path) -> Result<Image> {
    let file = std::fs::File::open(path).with_context(|| format!("opening {}", path.display()))?;
    let mut decoder = png::Decoder::new(file);
    decoder.set_transformations(png::Transformations::EXPAND | png::Transformations::STRIP_16);
    let mut reader = decoder.read_info().with_context(|| format!("{} is not a PNG", path.display()))?;
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).with_context(|| format!("decoding {}", path.display()))?;
    let channels = info.color_type.samples();
    ensure!(channels >= 3, "{} is not a colour image ({:?})", path.display(), info.color_type);
    let pixels = buf[..info.buffer_size()].chunks(channels).map(|p| [p[0], p[1], p[2]]).collect();
    Ok(Image { width: info.width, height: info.height, pixels })
}

impl Image {
    /// Pixels of `colour` left of column `x_end`.
    fn count(&self, colour: [u8; 3], x_end: u32) -> usize {
        self.pixels.iter().enumerate().filter(|(i, p)| (*i as u32 % self.width) < x_end && **p == colour).count()
    }
}

/// Checks one PNG: size, drawn content, and that `colours` each cover a line's worth of pixels
/// left of `plot_width`.
fn check_png(path: &Path, size: (u32, u32), plot_width: u32, colours: &[[u8; 3]]) -> Result<()> {
    let img = decode_png(path)?;
    ensure!((img.width, img.height) == size, "{}: {}×{}, expected {size:?}", path.display(), img.width, img.height);
    let background = img.count([255, 255, 255], img.width);
    let drawn = img.pixels.len() - background;
    ensure!(
        drawn * 100 > img.pixels.len() * 3,
        "{}: only {drawn} of {} pixels are not white: is it blank?",
        path.display(),
        img.pixels.len()
    );
    let distinct: HashSet<[u8; 3]> = img.pixels.iter().copied().collect();
    ensure!(distinct.len() > 50, "{}: only {} distinct colours", path.display(), distinct.len());
    for c in colours {
        let n = img.count(*c, plot_width);
        ensure!(n >= MIN_LINE_PIXELS, "{}: colour {c:?} covers {n} pixels, expected its lines", path.display());
    }
    Ok(())
}

/// Checks one SVG: it is a whole document of the right size with lines and text, and strokes
/// in each of `colours`.
fn check_svg(path: &Path, size: (u32, u32), colours: &[[u8; 3]]) -> Result<String> {
    let svg = std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let head = format!("<svg width=\"{}\" height=\"{}\"", size.0, size.1);
    ensure!(svg.starts_with(&head), "{}: does not start with {head}", path.display());
    ensure!(svg.trim_end().ends_with("</svg>"), "{}: not a complete SVG document", path.display());
    ensure!(svg.matches('<').count() == svg.matches('>').count(), "{}: unbalanced tags", path.display());
    let lines = svg.matches("<polyline").count() + svg.matches("<path").count();
    ensure!(lines >= 5, "{}: {lines} polylines/paths", path.display());
    ensure!(svg.matches("<text").count() >= 5, "{}: no axis labels", path.display());
    for [r, g, b] in colours {
        let hex = format!("stroke=\"#{r:02X}{g:02X}{b:02X}\"");
        ensure!(svg.contains(&hex), "{}: nothing drawn with {hex}", path.display());
    }
    Ok(svg)
}

/// Every file of a folder, by name, with its bytes.
fn snapshot(dir: &Path) -> Result<BTreeMap<String, Vec<u8>>> {
    let mut files = BTreeMap::new();
    for entry in std::fs::read_dir(dir)? {
        let entry = entry?;
        files.insert(entry.file_name().to_string_lossy().into_owned(), std::fs::read(entry.path())?);
    }
    Ok(files)
}

fn assert_refused(out: &Output, needles: &[&str]) {
    assert_eq!(out.status.code(), Some(2), "expected exit code 2; {}", text(out));
    let stderr = String::from_utf8_lossy(&out.stderr);
    for n in needles {
        assert!(stderr.contains(n), "stderr should mention {n:?}; {}", text(out));
    }
}

fn copy_run(from: &Path, to: &Path, files: &[&str]) -> Result<()> {
    std::fs::create_dir_all(to)?;
    for f in files {
        std::fs::copy(from.join(f), to.join(f)).with_context(|| format!("copying {f}"))?;
    }
    Ok(())
}

#[test]
fn paper_figures_are_real_images_and_bad_input_leaves_them_intact() -> Result<()> {
    let tmp = tempfile::tempdir()?;
    let out = tmp.path().join("paper");
    let paper = scenario("paper.toml");
    let run = launch(&["run", s(&paper), "--out", s(&out), "--run-id", &run_id("plot"), "--quiet"], RUN_TIMEOUT)?;
    assert!(run.status.success(), "launch run failed; {}", text(&run));

    let done = plot(&[s(&out)])?;
    assert!(done.status.success(), "launch plot failed; {}", text(&done));
    let figures = out.join("figures");
    let stdout = String::from_utf8_lossy(&done.stdout);
    for (name, size, plot_width) in FIGURES {
        let colours: &[[u8; 3]] = if name == "fig6_step" { &COMPONENT_COLOURS } else { &UAV_COLOURS };
        let png = figures.join(format!("{name}.png"));
        let svg = figures.join(format!("{name}.svg"));
        assert!(stdout.contains(s(&png)) && stdout.contains(s(&svg)), "{name} not listed; {}", text(&done));
        check_png(&png, size, plot_width, colours)?;
        check_svg(&svg, size, colours)?;
    }
    let written = snapshot(&figures)?;
    assert_eq!(written.len(), 8, "the eight figure files and nothing else: {:?}", written.keys());

    // Every wait of events.csv is marked on the timeline (one more circle is the legend's).
    let waits = run_folder::read_events(&out.join(EVENTS_FILE))?
        .iter()
        .filter(|e| e.event == swarm_common::summary::EventKind::Wait)
        .count();
    let timeline = std::fs::read_to_string(figures.join("timeline.svg"))?;
    assert!(timeline.matches("<circle").count() > waits, "{waits} waits, not all marked");

    // Bad input: a clear message, exit code 2, and the figures stay as they were.
    let bad = plot(&[s(&out), "--uav", "99"])?;
    assert_refused(&bad, &["unknown UAV id 99", "0, 1, 2, 3, 4"]);
    assert_eq!(snapshot(&figures)?, written, "an unknown UAV id changed the figures");

    let bad = plot(&[s(&out), "--uav", "1", "--step", "1000"])?;
    assert_refused(&bad, &["UAV 1 has steps 1 to", "--step 1000"]);
    assert_eq!(snapshot(&figures)?, written);

    let under_a_file = out.join(SUMMARY_FILE).join("figures");
    let bad = plot(&[s(&out), "--figures", s(&under_a_file)])?;
    assert_refused(&bad, &["cannot create the figures folder", "--figures"]);

    // A broken trajectory next to the same figures folder.
    let broken = tmp.path().join("broken");
    copy_run(&out, &broken, &[SUMMARY_FILE, SCENARIO_FILE, EVENTS_FILE])?;
    let trajectory = std::fs::read_to_string(out.join(TRAJECTORY_FILE))?;
    let cut: String = trajectory.lines().take(20).map(|l| format!("{l}\n")).collect::<String>() + "0.2,0,oops\n";
    std::fs::write(broken.join(TRAJECTORY_FILE), cut)?;
    let bad = plot(&[s(&broken), "--figures", s(&figures)])?;
    assert_refused(&bad, &["trajectory.csv", "line 21"]);
    assert_eq!(snapshot(&figures)?, written, "a broken run folder changed the figures");

    // Another step of another UAV replaces Fig. 6 and nothing else.
    let other = plot(&[s(&out), "--uav", "3", "--step", "2"])?;
    assert!(other.status.success(), "{}", text(&other));
    let after = snapshot(&figures)?;
    assert!(String::from_utf8_lossy(&after["fig6_step.svg"]).contains("UAV 3, step 2 of"));
    for (name, bytes) in &written {
        assert_eq!(after[name] != *bytes, name.starts_with("fig6"), "{name} changed (or not) unexpectedly");
    }

    // Without events.csv the timeline is drawn without markers, and the output says why.
    let old = tmp.path().join("no-events");
    copy_run(&out, &old, &[SUMMARY_FILE, SCENARIO_FILE, TRAJECTORY_FILE])?;
    let noted = plot(&[s(&old)])?;
    assert!(noted.status.success(), "{}", text(&noted));
    assert!(String::from_utf8_lossy(&noted.stderr).contains("no events.csv"), "{}", text(&noted));
    check_png(&old.join("figures/timeline.png"), FIGURES[3].1, FIGURES[3].2, &UAV_COLOURS)?;
    Ok(())
}

#[test]
fn a_missing_folder_is_refused_and_not_created() -> Result<()> {
    let tmp = tempfile::tempdir()?;
    let missing: PathBuf = tmp.path().join("no-such-run");
    let out = plot(&[s(&missing)])?;
    assert_refused(&out, &["does not exist", "launch run"]);
    assert!(!missing.exists());
    Ok(())
}

#[test]
fn a_foreign_folder_is_refused_and_left_alone() -> Result<()> {
    let tmp = tempfile::tempdir()?;
    std::fs::write(tmp.path().join("notes.txt"), "not a run")?;
    let out = plot(&[s(tmp.path())])?;
    assert_refused(&out, &["not a run folder", "expected summary.json and trajectory.csv from `launch run`"]);
    let names: Vec<_> = std::fs::read_dir(tmp.path())?.map(|e| e.map(|e| e.file_name())).collect::<Result<_, _>>()?;
    assert_eq!(names, vec![std::ffi::OsString::from("notes.txt")], "nothing written");

    // A file instead of a folder.
    let out = plot(&[s(&tmp.path().join("notes.txt"))])?;
    assert_refused(&out, &["is not a folder"]);
    Ok(())
}

/// The speed figure's size with `panels` run folders side by side, and where its legend begins.
fn speed_size(panels: u32) -> ((u32, u32), u32) {
    ((620 * panels + 150, 520), 620 * panels)
}

#[test]
fn the_speed_figure_puts_a_stop_run_beside_a_continuous_one() -> Result<()> {
    let tmp = tempfile::tempdir()?;
    let paper = scenario("paper.toml");
    let (stop, continuous) = (tmp.path().join("stop"), tmp.path().join("continuous"));
    for (out, motion) in [(&stop, "stop"), (&continuous, "continuous")] {
        let args = ["run", s(&paper), "--out", s(out), "--engine", "inproc", "--motion", motion, "--quiet"];
        let run = launch(&args, RUN_TIMEOUT)?;
        assert!(run.status.success(), "launch run --motion {motion} failed; {}", text(&run));
    }

    let figure = tmp.path().join("compare").join("speed.png");
    let done = plot(&["speed", s(&stop), s(&continuous), "--to", s(&figure)])?;
    assert!(done.status.success(), "launch plot speed failed; {}", text(&done));
    let svg_path = figure.with_extension("svg");
    let stdout = String::from_utf8_lossy(&done.stdout);
    assert!(stdout.contains(s(&figure)) && stdout.contains(s(&svg_path)), "{}", text(&done));
    let (size, legend) = speed_size(2);
    check_png(&figure, size, legend, &UAV_COLOURS)?;
    let svg = check_svg(&svg_path, size, &UAV_COLOURS)?;
    for title in ["stop motion: paper (success)", "continuous motion: paper (success)"] {
        assert!(svg.contains(title), "{title} is not a panel's title");
    }
    // Both panels share the axes: each UAV's line left and right of the middle.
    let img = decode_png(&figure)?;
    for [r, g, b] in UAV_COLOURS {
        let half = |from: u32, to: u32| {
            img.pixels
                .iter()
                .enumerate()
                .filter(|(i, p)| (from..to).contains(&(*i as u32 % img.width)) && **p == [r, g, b])
                .count()
        };
        assert!(half(0, 620) > 50 && half(620, 1240) > 50, "colour {:?} in both panels", [r, g, b]);
    }

    // One folder: the figure goes into its figures/ by default.
    let alone = plot(&["speed", s(&continuous)])?;
    assert!(alone.status.success(), "{}", text(&alone));
    let (size, legend) = speed_size(1);
    check_png(&continuous.join("figures/speed.png"), size, legend, &UAV_COLOURS)?;

    // Several folders and no --to, or a folder that is not a run's: refused, nothing written.
    let before = snapshot(figure.parent().unwrap())?;
    assert_refused(&plot(&["speed", s(&stop), s(&continuous)])?, &["2 run folders", "--to FILE"]);
    assert!(!stop.join("figures").exists(), "nothing written into a run folder");
    let missing = tmp.path().join("no-such-run");
    assert_refused(&plot(&["speed", s(&stop), s(&missing), "--to", s(&figure)])?, &["does not exist"]);
    assert_eq!(snapshot(figure.parent().unwrap())?, before, "a refused figure replaced the earlier one");
    Ok(())
}
