//! A small plotting layer over plotters' drawing primitives: a figure is a title, a grid
//! of panels with linear or log axes, a legend panel on the right (never over the data)
//! and wrapped notes underneath. The same figure draws to PNG and SVG with the embedded
//! font. Axes, ticks, clipping and label placement are done here, in pixels, so that log
//! ticks are decades and nothing depends on plotters' mesh heuristics.
//!
//! Drawing only: what a chart shows is the caller's (the CLI's charts), and so is writing
//! the encoded bytes to files.
//!
//! Here: the figure's parts (axes, items, markers, panels, legend entries), its layout,
//! legend and notes, and the PNG and SVG encoders; `panel.rs` draws one panel (grid,
//! ticks, items clipped to it, placed labels), `axes.rs` chooses the ticks, and
//! `canvas.rs` is the drawing surface both formats share (glyph-placed text, shapes,
//! clipped polylines, markers).

use ab_glyph::{Font, ScaleFont};
use image::codecs::png::{CompressionType, FilterType, PngEncoder};
use image::{ColorType, ImageEncoder};

use plotters::prelude::*;
use plotters::style::text_anchor::HPos;

/// The colour type of every item (plotters' sRGB colour), re-exported so that callers
/// need no plotters dependency of their own.
pub use plotters::style::RGBColor;

use crate::font::{font, register_font};
use crate::svg::{OutlineSvg, SharedDoc};

mod axes;
mod canvas;
mod panel;

pub use axes::power_of_ten;
use canvas::{Canvas, Rect, VAlign};
use panel::draw_panel;

/// An sRGB triple (as the method catalogue gives colours) as a plot colour.
pub fn rgb([r, g, b]: [u8; 3]) -> RGBColor {
    RGBColor(r, g, b)
}

/// Linear or base-10 logarithmic.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Scale {
    /// Linear.
    Linear,
    /// Base 10 logarithmic; values ≤ 0 cannot be drawn.
    Log,
}

/// One axis of a panel.
#[derive(Debug, Clone)]
pub struct Axis {
    /// Label with unit.
    pub label: String,
    /// Scale.
    pub scale: Scale,
    /// Lower end (data units).
    pub min: f64,
    /// Upper end (data units).
    pub max: f64,
    /// Draw with `max` on the left (x) or at the bottom (y).
    pub reversed: bool,
}

impl Axis {
    /// A log axis over [min, max].
    pub fn log(label: impl Into<String>, min: f64, max: f64) -> Self {
        Self { label: label.into(), scale: Scale::Log, min, max, reversed: false }
    }

    /// A linear axis over [min, max].
    pub fn linear(label: impl Into<String>, min: f64, max: f64) -> Self {
        Self { label: label.into(), scale: Scale::Linear, min, max, reversed: false }
    }

    fn t(&self, v: f64) -> f64 {
        match self.scale {
            Scale::Log => v.log10(),
            Scale::Linear => v,
        }
    }

    /// Position of `v` along the axis, 0 at `min` and 1 at `max`.
    fn frac(&self, v: f64) -> Option<f64> {
        if !v.is_finite() || (self.scale == Scale::Log && v <= 0.0) {
            return None;
        }
        let (a, b) = (self.t(self.min), self.t(self.max));
        let f = if b > a { (self.t(v) - a) / (b - a) } else { 0.5 };
        Some(if self.reversed { 1.0 - f } else { f })
    }
}

/// Marker shapes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Shape {
    /// ●
    Circle,
    /// ■
    Square,
    /// ▲
    TriangleUp,
    /// ◆
    Diamond,
    /// ▼
    TriangleDown,
    /// ★
    Star,
    /// ▶
    TriangleRight,
    /// ×, for diverged runs.
    Cross,
}

/// A marker: shape, colour, filled or hollow, radius in pixels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Marker {
    /// Shape.
    pub shape: Shape,
    /// Colour.
    pub color: RGBColor,
    /// Filled, or white inside with a coloured outline.
    pub filled: bool,
    /// Radius (px).
    pub size: f64,
}

/// Something drawn in a panel, in data coordinates.
#[derive(Debug, Clone)]
pub enum Item {
    /// A polyline; non-finite points break it.
    Line {
        /// Points.
        points: Vec<(f64, f64)>,
        /// Colour.
        color: RGBColor,
        /// Width (px).
        width: u32,
        /// Dash and gap lengths (px), solid if `None`.
        dash: Option<(f64, f64)>,
    },
    /// A filled rectangle spanning [x.0, x.1] × [y.0, y.1] (data units), e.g. a heat-map cell.
    Cell {
        /// Horizontal extent.
        x: (f64, f64),
        /// Vertical extent.
        y: (f64, f64),
        /// Fill colour.
        color: RGBColor,
    },
    /// Markers at points.
    Markers {
        /// Points.
        points: Vec<(f64, f64)>,
        /// Marker.
        marker: Marker,
    },
    /// A horizontal line across the panel with a small text at its right end.
    HLine {
        /// Height (data units).
        y: f64,
        /// Colour.
        color: RGBColor,
        /// Text above the line, right-aligned.
        text: Option<String>,
    },
    /// A text label for a point, placed where it overlaps nothing, with a leader line
    /// when it had to move away.
    Label {
        /// The point labelled.
        at: (f64, f64),
        /// Text.
        text: String,
        /// Colour.
        color: RGBColor,
    },
}

/// One set of axes.
#[derive(Debug, Clone)]
pub struct Panel {
    /// Title above the plot area.
    pub title: String,
    /// Horizontal axis.
    pub x: Axis,
    /// Vertical axis.
    pub y: Axis,
    /// What is drawn, in order.
    pub items: Vec<Item>,
    /// Small text lines inside the plot area, at `corner_at`.
    pub corner: Vec<String>,
    /// Where the corner lines go.
    pub corner_at: Corner,
}

/// Where a panel's corner lines go.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Corner {
    /// Top right, right-aligned.
    TopRight,
    /// Bottom centre, centred (the panel must leave room there).
    BottomCenter,
}

/// One line of the legend.
#[derive(Debug, Clone)]
pub struct LegendEntry {
    /// Text.
    pub text: String,
    /// Colour of the sample and, for headings, of the text.
    pub color: RGBColor,
    /// Line sample: width and dash.
    pub line: Option<(u32, Option<(f64, f64)>)>,
    /// Marker sample.
    pub marker: Option<Marker>,
    /// A group heading (text only, larger).
    pub heading: bool,
}

impl LegendEntry {
    /// A heading.
    pub fn heading(text: impl Into<String>, color: RGBColor) -> Self {
        Self { text: text.into(), color, line: None, marker: None, heading: true }
    }

    /// A sample line and/or marker with a text.
    pub fn sample(
        text: impl Into<String>,
        color: RGBColor,
        line: Option<(u32, Option<(f64, f64)>)>,
        marker: Option<Marker>,
    ) -> Self {
        Self { text: text.into(), color, line, marker, heading: false }
    }
}

/// A whole image.
#[derive(Debug, Clone)]
pub struct Figure {
    /// Title.
    pub title: String,
    /// Lines under the title.
    pub subtitle: Vec<String>,
    /// Panels, row by row.
    pub panels: Vec<Panel>,
    /// Panels per row.
    pub columns: usize,
    /// Size of one panel including its axis labels (px).
    pub panel_size: (u32, u32),
    /// Legend lines, drawn in a panel to the right of the plots.
    pub legend: Vec<LegendEntry>,
    /// Width of the legend panel (px).
    pub legend_width: u32,
    /// Notes under the plots (wrapped).
    pub notes: Vec<String>,
}

const MARGIN: i32 = 16;
const PLOT_LEFT: i32 = 78;
const PLOT_RIGHT: i32 = 18;
const PLOT_TOP: i32 = 34;
const PLOT_BOTTOM: i32 = 54;
const TITLE_SIZE: f64 = 22.0;
const SUBTITLE_SIZE: f64 = 14.0;
const PANEL_TITLE_SIZE: f64 = 15.0;
const TICK_SIZE: f64 = 12.5;
const AXIS_SIZE: f64 = 14.0;
const LEGEND_SIZE: f64 = 13.0;
const NOTE_SIZE: f64 = 13.0;
const NOTE_LINE: i32 = 18;
const LEGEND_LINE: i32 = 20;

const INK: RGBColor = RGBColor(30, 30, 30);
const GREY: RGBColor = RGBColor(90, 90, 90);
const GRID: RGBColor = RGBColor(228, 228, 228);
const FRAME: RGBColor = RGBColor(120, 120, 120);

/// Where each glyph of `text` starts (px from the pen's start, side bearing included)
/// and the total advance, with kerning: the metrics plotters' PNG text uses, done right.
fn layout(text: &str, size: f64) -> (Vec<(char, f64)>, f64) {
    let f = font().as_scaled(size as f32);
    let mut pen = 0f32;
    let mut prev = None;
    let mut out = Vec::with_capacity(text.len());
    for c in text.chars() {
        let id = f.glyph_id(c);
        if let Some(p) = prev {
            pen += f.kern(p, id);
        }
        let bearing = f.outline_glyph(f.scaled_glyph(c)).map_or(0.0, |q| q.px_bounds().min.x);
        out.push((c, f64::from(pen + bearing)));
        pen += f.h_advance(id);
        prev = Some(id);
    }
    (out, f64::from(pen))
}

/// Width of `text` at `size` (px), from the embedded font.
pub fn text_width(text: &str, size: f64) -> f64 {
    layout(text, size).1
}

/// Splits `text` into lines no wider than `width` px.
pub fn wrap(text: &str, size: f64, width: f64) -> Vec<String> {
    let mut lines = Vec::new();
    let mut line = String::new();
    for word in text.split_whitespace() {
        let candidate = if line.is_empty() { word.to_string() } else { format!("{line} {word}") };
        if !line.is_empty() && text_width(&candidate, size) > width {
            lines.push(std::mem::take(&mut line));
            line = word.to_string();
        } else {
            line = candidate;
        }
    }
    if !line.is_empty() {
        lines.push(line);
    }
    lines
}

struct Layout {
    width: u32,
    height: u32,
    header: i32,
    rows: usize,
    grid_height: i32,
    notes: Vec<String>,
}

impl Figure {
    fn layout(&self) -> Layout {
        let columns = self.columns.max(1);
        let rows = self.panels.len().div_ceil(columns).max(1);
        let width = 2 * MARGIN as u32 + columns as u32 * self.panel_size.0 + self.legend_width;
        let header = 12 + 30 + 20 * self.subtitle.len() as i32 + 4;
        let legend_height: i32 =
            self.legend.iter().map(|e| if e.heading { LEGEND_LINE + 6 } else { LEGEND_LINE }).sum::<i32>()
                + PLOT_TOP
                + 10;
        let grid_height = (rows as i32 * self.panel_size.1 as i32).max(legend_height);
        let notes: Vec<String> =
            self.notes.iter().flat_map(|n| wrap(n, NOTE_SIZE, width as f64 - 2.0 * MARGIN as f64)).collect();
        let height = header + grid_height + notes.len() as i32 * NOTE_LINE + 14;
        Layout { width, height: height as u32, header, rows, grid_height, notes }
    }

    /// The image size (px).
    pub fn size(&self) -> (u32, u32) {
        let l = self.layout();
        (l.width, l.height)
    }

    /// The PNG file: drawn in RGB and encoded at zlib's default level with adaptive
    /// filters (half the size of plotters' default encoding; as small as the best level on
    /// these charts, for 10 % less CPU).
    pub fn to_png(&self) -> Result<Vec<u8>, String> {
        register_font();
        let (w, h) = self.size();
        let mut pixels = vec![0u8; 3 * w as usize * h as usize];
        {
            let root = BitMapBackend::with_buffer(&mut pixels, (w, h)).into_drawing_area();
            self.draw(&Canvas { area: &root, svg: None })?;
            root.present().map_err(|e| e.to_string())?;
        }
        let mut encoded = Vec::new();
        PngEncoder::new_with_quality(&mut encoded, CompressionType::Default, FilterType::Adaptive)
            .write_image(&pixels, w, h, ColorType::Rgb8)
            .map_err(|e| e.to_string())?;
        Ok(encoded)
    }

    /// The SVG document, its text drawn as outlines of the embedded font.
    pub fn to_svg(&self) -> Result<String, String> {
        register_font();
        let size = self.size();
        let doc = SharedDoc::default();
        {
            let root = OutlineSvg::new(doc.clone(), size).into_drawing_area();
            self.draw(&Canvas { area: &root, svg: Some(&doc) })?;
            root.present().map_err(|e| format!("SVG: {e}"))?;
        }
        Ok(doc.take().finish(size))
    }

    fn draw<DB: DrawingBackend>(&self, c: &Canvas<DB>) -> Result<(), String> {
        let l = self.layout();
        c.area.fill(&WHITE).map_err(|e| e.to_string())?;
        c.text(&self.title, MARGIN as f64, 14.0, TITLE_SIZE, INK, HPos::Left, VAlign::Top)?;
        for (i, s) in self.subtitle.iter().enumerate() {
            c.text(s, MARGIN as f64, 46.0 + 20.0 * i as f64, SUBTITLE_SIZE, GREY, HPos::Left, VAlign::Top)?;
        }
        let columns = self.columns.max(1);
        for (i, p) in self.panels.iter().enumerate() {
            let (col, row) = ((i % columns) as i32, (i / columns) as i32);
            let x0 = MARGIN + col * self.panel_size.0 as i32;
            let y0 = l.header + row * self.panel_size.1 as i32;
            let rect = Rect {
                x0: (x0 + PLOT_LEFT) as f64,
                y0: (y0 + PLOT_TOP) as f64,
                x1: (x0 + self.panel_size.0 as i32 - PLOT_RIGHT) as f64,
                y1: (y0 + self.panel_size.1 as i32 - PLOT_BOTTOM) as f64,
            };
            draw_panel(c, p, rect)?;
        }
        let _ = l.rows;
        // Legend panel.
        let lx = (MARGIN + columns as i32 * self.panel_size.0 as i32 + 8) as f64;
        let mut ly = (l.header + PLOT_TOP) as f64;
        if !self.legend.is_empty() {
            let lh: f64 =
                self.legend.iter().map(|e| if e.heading { LEGEND_LINE + 6 } else { LEGEND_LINE }).sum::<i32>() as f64;
            c.rect(
                lx - 6.0,
                ly - 8.0,
                lx + self.legend_width as f64 - 14.0,
                ly + lh + 2.0,
                RGBColor(250, 250, 250),
                true,
            )?;
            c.rect(lx - 6.0, ly - 8.0, lx + self.legend_width as f64 - 14.0, ly + lh + 2.0, GRID, false)?;
        }
        for e in &self.legend {
            if e.heading {
                ly += 6.0;
                c.text(&e.text, lx, ly, LEGEND_SIZE + 1.0, e.color, HPos::Left, VAlign::Top)?;
            } else {
                let mid = ly + 6.0;
                if let Some((w, dash)) = e.line {
                    c.polyline(&[(lx, mid), (lx + 30.0, mid)], e.color, w, dash, None)?;
                }
                if let Some(m) = e.marker {
                    c.marker(lx + 15.0, mid, &m)?;
                }
                c.text(&e.text, lx + 40.0, ly, LEGEND_SIZE, INK, HPos::Left, VAlign::Top)?;
            }
            ly += LEGEND_LINE as f64;
        }
        let ny = (l.header + l.grid_height) as f64 + 4.0;
        for (i, n) in l.notes.iter().enumerate() {
            c.text(n, MARGIN as f64, ny + (i as i32 * NOTE_LINE) as f64, NOTE_SIZE, GREY, HPos::Left, VAlign::Top)?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::svg::text_boxes;

    #[test]
    fn a_titles_outlines_span_its_layout_width() {
        let title = "Static bias — k = 1e6 N/m";
        let figure = Figure {
            title: title.to_string(),
            subtitle: Vec::new(),
            panels: Vec::new(),
            columns: 1,
            panel_size: (600, 200),
            legend: Vec::new(),
            legend_width: 0,
            notes: Vec::new(),
        };
        let svg = figure.to_svg().unwrap();
        let boxes = text_boxes(&svg);
        let (_, [x0, _, x1, _]) = boxes.iter().find(|(l, _)| l == title).expect("the title's group");
        // The ink runs from the first glyph's left side bearing to the last one's right.
        let f = font().as_scaled(TITLE_SIZE as f32);
        let bounds = |c: char| font().outline(f.glyph_id(c)).expect("outline").bounds;
        let sx = f64::from(f.scale_factor().horizontal);
        let left = MARGIN as f64 + f64::from(bounds('S').min.x) * sx;
        let right = MARGIN as f64 + text_width(title, TITLE_SIZE) - f64::from(f.h_advance(f.glyph_id('m')))
            + f64::from(bounds('m').max.x) * sx;
        assert!((x0 - left).abs() <= 1.0 && (x1 - right).abs() <= 1.0, "outlined {x0}..{x1}, layout {left}..{right}");
        assert!(((x1 - x0) - (right - left)).abs() <= 1.0);
    }
}
