//! Drawing one figure to PNG and SVG, and putting the files in place only when every figure
//! of a command has been drawn: a failure leaves the figures of an earlier call intact.

use std::path::{Path, PathBuf};
use std::sync::Once;

use anyhow::{anyhow, Context, Result};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::{register_font, FontStyle};

/// The font every figure uses, compiled into the binary so that drawing text needs no system
/// fonts (DejaVu Sans; its licence is `launch/assets/DejaVuSans-LICENSE.txt`).
const FONT: &[u8] = include_bytes!("../../assets/DejaVuSans.ttf");
/// The family name figures ask for; registered on first use.
pub const FAMILY: &str = "sans-serif";

fn register_fonts() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        // Plotters falls back to the normal style for bold and italic.
        if register_font(FAMILY, FontStyle::Normal, FONT).is_err() {
            panic!("the font compiled into launch (assets/DejaVuSans.ttf) does not parse");
        }
    });
}

/// A figure that can draw itself on any plotters backend.
pub trait Figure {
    /// Width and height in pixels (PNG) or user units (SVG).
    fn size(&self) -> (u32, u32);
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()>
    where
        DB::ErrorType: 'static;
}

/// Writes 8-bit RGB pixels, row by row from the top, as a PNG file.
fn write_png(path: &Path, rgb: &[u8], (w, h): (u32, u32)) -> Result<()> {
    let file = std::io::BufWriter::new(std::fs::File::create(path)?);
    let mut encoder = png::Encoder::new(file, w, h);
    encoder.set_color(png::ColorType::Rgb);
    encoder.set_depth(png::BitDepth::Eight);
    let mut writer = encoder.write_header()?;
    writer.write_image_data(rgb)?;
    writer.finish()?;
    Ok(())
}

/// Files drawn under temporary names, waiting to be renamed into place. Dropping it without
/// [`Staged::commit`] removes them.
#[derive(Default)]
pub struct Staged {
    files: Vec<(PathBuf, PathBuf)>,
}

impl Staged {
    /// Draws `figure` to `<stem>.png` and `<stem>.svg`, under temporary names in the same folder.
    pub fn draw(&mut self, figure: &impl Figure, stem: &Path) -> Result<()> {
        register_fonts();
        let (w, h) = figure.size();
        let name =
            stem.file_name().and_then(|n| n.to_str()).ok_or_else(|| anyhow!("bad figure path {}", stem.display()))?;
        let dir = stem.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
        let tag = std::process::id();

        let png_final = dir.join(format!("{name}.png"));
        let png_tmp = dir.join(format!(".{name}.{tag}.tmp.png"));
        self.files.push((png_tmp.clone(), png_final.clone()));
        let mut rgb = vec![0u8; w as usize * h as usize * 3];
        {
            let root = BitMapBackend::with_buffer(&mut rgb, (w, h)).into_drawing_area();
            root.fill(&WHITE).map_err(plot_err)?;
            figure.draw(&root).with_context(|| format!("drawing {}", png_final.display()))?;
            root.present().map_err(plot_err)?;
        }
        write_png(&png_tmp, &rgb, (w, h)).with_context(|| format!("writing {}", png_tmp.display()))?;

        let svg_final = dir.join(format!("{name}.svg"));
        let svg_tmp = dir.join(format!(".{name}.{tag}.tmp.svg"));
        let mut svg = String::new();
        {
            let root = SVGBackend::with_string(&mut svg, (w, h)).into_drawing_area();
            root.fill(&WHITE).map_err(plot_err)?;
            figure.draw(&root).with_context(|| format!("drawing {}", svg_final.display()))?;
            root.present().map_err(plot_err)?;
        }
        self.files.push((svg_tmp.clone(), svg_final));
        std::fs::write(&svg_tmp, svg).with_context(|| format!("writing {}", svg_tmp.display()))?;
        Ok(())
    }

    /// Renames every staged file into place; returns the final paths.
    pub fn commit(mut self) -> Result<Vec<PathBuf>> {
        let files = std::mem::take(&mut self.files);
        let mut done = Vec::new();
        for (i, (tmp, dst)) in files.iter().enumerate() {
            if let Err(e) = std::fs::rename(tmp, dst) {
                for (tmp, _) in &files[i..] {
                    let _ = std::fs::remove_file(tmp);
                }
                return Err(e).with_context(|| format!("renaming {} to {}", tmp.display(), dst.display()));
            }
            done.push(dst.clone());
        }
        Ok(done)
    }
}

impl Drop for Staged {
    fn drop(&mut self) {
        for (tmp, _) in &self.files {
            let _ = std::fs::remove_file(tmp);
        }
    }
}

/// Plotters' errors borrow nothing but are generic over the backend; this makes them anyhow's.
pub fn plot_err<E: std::error::Error + Send + Sync + 'static>(e: DrawingAreaErrorKind<E>) -> anyhow::Error {
    anyhow!("{e}")
}

/// One colour per UAV, distinct on white and in print (Tableau 10).
pub fn uav_colour(id: u32) -> RGBColor {
    const PALETTE: [RGBColor; 10] = [
        RGBColor(31, 119, 180),
        RGBColor(255, 127, 14),
        RGBColor(44, 160, 44),
        RGBColor(214, 39, 40),
        RGBColor(148, 103, 189),
        RGBColor(140, 86, 75),
        RGBColor(227, 119, 194),
        RGBColor(127, 127, 127),
        RGBColor(188, 189, 34),
        RGBColor(23, 190, 207),
    ];
    PALETTE[id as usize % PALETTE.len()]
}

/// A text style in the compiled-in font.
pub fn font(size: f64) -> TextStyle<'static> {
    (FAMILY, size).into_font().into()
}

/// A tick label for `v` on an axis spanning `span`: as many decimals as ten ticks need, and
/// never "-0".
pub fn tick_label(v: f64, span: f64) -> String {
    let step = (span / 10.0).abs().max(1e-12);
    let decimals = (-step.log10().floor()).clamp(0.0, 9.0) as usize;
    let text = format!("{v:.decimals$}");
    if text.parse::<f64>() == Ok(0.0) {
        format!("{:.decimals$}", 0.0)
    } else {
        text
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 6 × 4 figure: red on its left half and along its top, white elsewhere.
    struct Corner;

    impl Figure for Corner {
        fn size(&self) -> (u32, u32) {
            (6, 4)
        }
        fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()>
        where
            DB::ErrorType: 'static,
        {
            root.draw(&Rectangle::new([(0, 0), (3, 4)], RED.filled())).map_err(plot_err)?;
            root.draw(&Rectangle::new([(0, 0), (6, 1)], RED.filled())).map_err(plot_err)?;
            Ok(())
        }
    }

    #[test]
    fn the_png_holds_the_pixels_drawn_row_by_row_from_the_top() {
        let dir = tempfile::tempdir().unwrap();
        let mut staged = Staged::default();
        staged.draw(&Corner, &dir.path().join("corner")).unwrap();
        let files = staged.commit().unwrap();
        assert_eq!(files, [dir.path().join("corner.png"), dir.path().join("corner.svg")]);
        let decoder = png::Decoder::new(std::fs::File::open(&files[0]).unwrap());
        let mut reader = decoder.read_info().unwrap();
        let mut pixels = vec![0; reader.output_buffer_size()];
        let frame = reader.next_frame(&mut pixels).unwrap();
        assert_eq!((frame.width, frame.height, frame.color_type), (6, 4, png::ColorType::Rgb));
        let at = |x: usize, y: usize| &pixels[(y * 6 + x) * 3..][..3];
        // Left of x = 3 and in the top row: red; the bottom right: white (an edge row or column
        // is left out, whichever way the backend rounds it).
        for (x, y) in [(0, 0), (2, 0), (5, 0), (0, 3), (2, 3), (1, 2)] {
            assert_eq!(at(x, y), [255, 0, 0], "pixel ({x}, {y})");
        }
        for (x, y) in [(4, 2), (5, 2), (4, 3), (5, 3)] {
            assert_eq!(at(x, y), [255, 255, 255], "pixel ({x}, {y})");
        }
    }

    #[test]
    fn tick_labels_fit_the_axis_and_have_no_negative_zero() {
        assert_eq!(tick_label(-0.00001, 1.2), "0.0");
        assert_eq!(tick_label(-0.4, 1.2), "-0.4");
        assert_eq!(tick_label(20.0, 90.0), "20");
        assert_eq!(tick_label(0.0004, 0.002), "0.0004");
    }
}
