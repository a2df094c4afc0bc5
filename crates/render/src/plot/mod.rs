//! A small plotting layer over plotters' drawing primitives: a figure is a title, a grid
//! of panels with linear or log axes, a legend panel on the right (never over the data)
//! and wrapped notes underneath. The same figure draws to PNG and SVG with the embedded
//! font. Axes, ticks, clipping and label placement are done here, in pixels, so that log
//! ticks are decades and nothing depends on plotters' mesh heuristics.
//!
//! Drawing only: what a chart shows is the caller's (the CLI's charts), and so is writing
//! the encoded bytes to files.

use ab_glyph::{Font, ScaleFont};
use image::codecs::png::{CompressionType, FilterType, PngEncoder};
use image::{ColorType, ImageEncoder};

use plotters::coord::Shift;
use plotters::element::{Drawable, PointCollection};
use plotters::prelude::*;
use plotters::style::FontTransform;
use plotters::style::text_anchor::{HPos, Pos, VPos};

/// The colour type of every item (plotters' sRGB colour), re-exported so that callers
/// need no plotters dependency of their own.
pub use plotters::style::RGBColor;

use crate::font::{FONT, font, register_font};
use crate::svg::{OutlineSvg, SharedDoc};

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

#[derive(Debug, Clone, Copy)]
struct Rect {
    x0: f64,
    y0: f64,
    x1: f64,
    y1: f64,
}

impl Rect {
    fn overlap(&self, o: &Rect) -> f64 {
        let w = (self.x1.min(o.x1) - self.x0.max(o.x0)).max(0.0);
        let h = (self.y1.min(o.y1) - self.y0.max(o.y0)).max(0.0);
        w * h
    }
    fn inside(&self, o: &Rect) -> bool {
        self.x0 >= o.x0 && self.x1 <= o.x1 && self.y0 >= o.y0 && self.y1 <= o.y1
    }
}

#[derive(Clone, Copy)]
enum VAlign {
    Top,
    Center,
}

struct Canvas<'a, DB: DrawingBackend> {
    area: &'a DrawingArea<DB, Shift>,
    /// The SVG document when drawing SVG (text is grouped per string there).
    svg: Option<&'a SharedDoc>,
}

fn px(v: f64) -> i32 {
    v.round() as i32
}

impl<DB: DrawingBackend> Canvas<'_, DB> {
    fn draw<'e, E>(&self, e: &'e E) -> Result<(), String>
    where
        &'e E: PointCollection<'e, (i32, i32)>,
        E: Drawable<DB>,
    {
        self.area.draw(e).map_err(|e| e.to_string())
    }

    /// Text whose cap-height box is anchored as asked, glyph by glyph at positions that
    /// include the side bearings. PNG and SVG take the same path: the SVG backend outlines
    /// each glyph where the bitmap backend puts its pixels.
    #[allow(clippy::too_many_arguments)]
    fn text(&self, s: &str, x: f64, y: f64, size: f64, color: RGBColor, h: HPos, v: VAlign) -> Result<(), String> {
        let cap = 0.62 * size;
        let top = match v {
            VAlign::Top => y,
            VAlign::Center => y - cap / 2.0,
        };
        let anchor = top + 0.13 * size;
        let (glyphs, width) = layout(s, size);
        let x0 = match h {
            HPos::Left => x,
            HPos::Center => x - width / 2.0,
            HPos::Right => x - width,
        };
        let style = (FONT, size).into_font().color(&color).pos(Pos::new(HPos::Left, VPos::Top));
        self.begin_text(s, color);
        for (c, off) in glyphs {
            if !c.is_whitespace() {
                self.draw(&Text::new(c.to_string(), (px(x0 + off), px(anchor)), style.clone()))?;
            }
        }
        self.end_text();
        Ok(())
    }

    /// Text rotated to read bottom to top, centred on (x, y).
    fn text_vertical(&self, s: &str, x: f64, y: f64, size: f64, color: RGBColor) -> Result<(), String> {
        let style = (FONT, size).into_font().transform(FontTransform::Rotate270).color(&color);
        let (glyphs, width) = layout(s, size);
        let bottom = y + width / 2.0;
        let style = style.pos(Pos::new(HPos::Left, VPos::Top));
        self.begin_text(s, color);
        for (c, off) in glyphs {
            if !c.is_whitespace() {
                self.draw(&Text::new(c.to_string(), (px(x - 0.19 * size), px(bottom - off)), style.clone()))?;
            }
        }
        self.end_text();
        Ok(())
    }

    /// In SVG, opens the group that carries the string's colour and text.
    fn begin_text(&self, s: &str, color: RGBColor) {
        if let Some(doc) = self.svg {
            doc.borrow_mut().begin_text(s, color.to_backend_color());
        }
    }

    fn end_text(&self) {
        if let Some(doc) = self.svg {
            doc.borrow_mut().end_text();
        }
    }

    fn rect(&self, x0: f64, y0: f64, x1: f64, y1: f64, color: RGBColor, filled: bool) -> Result<(), String> {
        let style = if filled { color.filled() } else { color.stroke_width(1) };
        self.draw(&Rectangle::new([(px(x0), px(y0)), (px(x1), px(y1))], style))
    }

    fn segment(&self, a: (f64, f64), b: (f64, f64), color: RGBColor, width: u32) -> Result<(), String> {
        self.draw(&PathElement::new(vec![(px(a.0), px(a.1)), (px(b.0), px(b.1))], color.stroke_width(width)))
    }

    /// A polyline in pixels, clipped to `clip`, solid or dashed; non-finite points break it.
    fn polyline(
        &self,
        points: &[(f64, f64)],
        color: RGBColor,
        width: u32,
        dash: Option<(f64, f64)>,
        clip: Option<Rect>,
    ) -> Result<(), String> {
        let mut runs: Vec<Vec<(f64, f64)>> = Vec::new();
        let mut current: Vec<(f64, f64)> = Vec::new();
        for w in points.windows(2) {
            let (a, b) = (w[0], w[1]);
            if !(a.0.is_finite() && a.1.is_finite() && b.0.is_finite() && b.1.is_finite()) {
                if current.len() > 1 {
                    runs.push(std::mem::take(&mut current));
                }
                current.clear();
                continue;
            }
            let seg = match clip {
                Some(r) => clip_segment(a, b, r),
                None => Some((a, b)),
            };
            match seg {
                Some((p, q)) => {
                    let continues =
                        current.last().is_some_and(|l| (l.0 - p.0).abs() < 1e-9 && (l.1 - p.1).abs() < 1e-9);
                    if !continues {
                        if current.len() > 1 {
                            runs.push(std::mem::take(&mut current));
                        }
                        current = vec![p];
                    }
                    current.push(q);
                }
                None => {
                    if current.len() > 1 {
                        runs.push(std::mem::take(&mut current));
                    }
                    current.clear();
                }
            }
        }
        if current.len() > 1 {
            runs.push(current);
        }
        for run in runs {
            match dash {
                None => {
                    // Drop points that land on the same pixel as the previous one.
                    let mut pts: Vec<(i32, i32)> = Vec::with_capacity(run.len());
                    for p in &run {
                        let q = (px(p.0), px(p.1));
                        if pts.last() != Some(&q) {
                            pts.push(q);
                        }
                    }
                    if pts.len() == 1 {
                        pts.push(pts[0]);
                    }
                    if self.svg.is_some() || width <= 1 {
                        self.draw(&PathElement::new(pts, color.stroke_width(width)))?;
                    } else {
                        // Thick PNG polylines get miter spikes at sharp turns: draw the
                        // segments one by one (no joins).
                        for w in pts.windows(2) {
                            self.draw(&PathElement::new(vec![w[0], w[1]], color.stroke_width(width)))?;
                        }
                    }
                }
                Some((on, off)) => {
                    let mut phase = 0.0;
                    for w in run.windows(2) {
                        let (a, b) = (w[0], w[1]);
                        let len = ((b.0 - a.0).powi(2) + (b.1 - a.1).powi(2)).sqrt();
                        let mut s = 0.0;
                        while s < len {
                            let period_pos = phase % (on + off);
                            let remaining = if period_pos < on { on - period_pos } else { on + off - period_pos };
                            let step = remaining.min(len - s);
                            if period_pos < on {
                                let p = (a.0 + (b.0 - a.0) * s / len, a.1 + (b.1 - a.1) * s / len);
                                let q = (a.0 + (b.0 - a.0) * (s + step) / len, a.1 + (b.1 - a.1) * (s + step) / len);
                                self.segment(p, q, color, width)?;
                            }
                            s += step;
                            phase += step;
                        }
                    }
                }
            }
        }
        Ok(())
    }

    fn marker(&self, x: f64, y: f64, m: &Marker) -> Result<(), String> {
        let r = m.size;
        let fill = if m.filled { m.color } else { WHITE };
        let polygon = |pts: Vec<(f64, f64)>| -> Result<(), String> {
            let ip: Vec<(i32, i32)> = pts.iter().map(|p| (px(x + p.0), px(y + p.1))).collect();
            self.draw(&Polygon::new(ip.clone(), fill.filled()))?;
            let mut closed = ip;
            closed.push(closed[0]);
            self.draw(&PathElement::new(closed, m.color.stroke_width(if m.filled { 1 } else { 2 })))
        };
        let regular = |n: usize, radius: f64, rot: f64| -> Vec<(f64, f64)> {
            (0..n)
                .map(|i| {
                    let a = rot + std::f64::consts::TAU * i as f64 / n as f64;
                    (radius * a.cos(), radius * a.sin())
                })
                .collect()
        };
        let up = -std::f64::consts::FRAC_PI_2;
        match m.shape {
            Shape::Circle => {
                // Filled discs render cleanly; a hollow one is a disc with a white disc inside.
                self.draw(&Circle::new((px(x), px(y)), px(r), m.color.filled()))?;
                if !m.filled {
                    self.draw(&Circle::new((px(x), px(y)), px(r - 2.0).max(1), WHITE.filled()))?;
                }
                Ok(())
            }
            Shape::Square => {
                polygon(vec![(-r * 0.8, -r * 0.8), (r * 0.8, -r * 0.8), (r * 0.8, r * 0.8), (-r * 0.8, r * 0.8)])
            }
            Shape::TriangleUp => polygon(regular(3, r * 1.15, up).into_iter().map(|(a, b)| (a, b + 0.2 * r)).collect()),
            Shape::TriangleDown => {
                polygon(regular(3, r * 1.15, -up).into_iter().map(|(a, b)| (a, b - 0.2 * r)).collect())
            }
            Shape::Diamond => polygon(vec![(0.0, -r * 1.15), (r * 0.9, 0.0), (0.0, r * 1.15), (-r * 0.9, 0.0)]),
            Shape::TriangleRight => {
                polygon(regular(3, r * 1.15, 0.0).into_iter().map(|(a, b)| (a - 0.2 * r, b)).collect())
            }
            Shape::Star => {
                let outer = regular(5, r * 1.3, up);
                let inner = regular(5, r * 0.55, up + std::f64::consts::PI / 5.0);
                polygon(outer.iter().zip(&inner).flat_map(|(a, b)| [*a, *b]).collect())
            }
            Shape::Cross => {
                let d = r * 0.85;
                self.segment((x - d, y - d), (x + d, y + d), m.color, 3)?;
                self.segment((x - d, y + d), (x + d, y - d), m.color, 3)
            }
        }
    }
}

/// Liang–Barsky clipping of segment a–b to `r`.
fn clip_segment(a: (f64, f64), b: (f64, f64), r: Rect) -> Option<((f64, f64), (f64, f64))> {
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    let mut t0: f64 = 0.0;
    let mut t1: f64 = 1.0;
    for (p, q) in [(-dx, a.0 - r.x0), (dx, r.x1 - a.0), (-dy, a.1 - r.y0), (dy, r.y1 - a.1)] {
        if p == 0.0 {
            if q < 0.0 {
                return None;
            }
        } else {
            let t = q / p;
            if p < 0.0 {
                t0 = t0.max(t);
            } else {
                t1 = t1.min(t);
            }
        }
    }
    (t0 <= t1).then_some(((a.0 + t0 * dx, a.1 + t0 * dy), (a.0 + t1 * dx, a.1 + t1 * dy)))
}

/// "10⁻³".
pub fn power_of_ten(k: i32) -> String {
    const SUP: [char; 10] = ['⁰', '¹', '²', '³', '⁴', '⁵', '⁶', '⁷', '⁸', '⁹'];
    let mut s = String::from("10");
    if k < 0 {
        s.push('⁻');
    }
    for d in k.unsigned_abs().to_string().chars() {
        s.push(SUP[d.to_digit(10).unwrap_or(0) as usize]);
    }
    s
}

/// Major ticks (value, label) and minor ticks of an axis.
fn ticks(axis: &Axis) -> (Vec<(f64, String)>, Vec<f64>) {
    let (lo, hi) = (axis.min.min(axis.max), axis.min.max(axis.max));
    match axis.scale {
        Scale::Log => {
            let (a, b) = (lo.log10(), hi.log10());
            let first = (a - 1e-9).ceil() as i32;
            let last = (b + 1e-9).floor() as i32;
            let decades = (last - first + 1).max(0);
            let every = ((decades as f64) / 9.0).ceil().max(1.0) as i32;
            let mut majors = Vec::new();
            let mut minors = Vec::new();
            for k in first..=last {
                if k.rem_euclid(every) == 0 {
                    majors.push((10f64.powi(k), power_of_ten(k)));
                } else {
                    minors.push(10f64.powi(k));
                }
            }
            if b - a <= 7.0 {
                for k in (a.floor() as i32)..=(b.ceil() as i32) {
                    for m in 2..10 {
                        let v = m as f64 * 10f64.powi(k);
                        if v >= lo && v <= hi {
                            minors.push(v);
                        }
                    }
                }
            }
            if majors.is_empty() {
                // Less than a decade: label 1, 2, 5 × 10ᵏ.
                for k in (a.floor() as i32)..=(b.ceil() as i32) {
                    for m in [1.0, 2.0, 5.0] {
                        let v = m * 10f64.powi(k);
                        if v >= lo && v <= hi {
                            majors.push((v, format!("{v:e}")));
                        }
                    }
                }
            }
            (majors, minors)
        }
        Scale::Linear => {
            let span = (hi - lo).max(1e-300);
            let raw = span / 6.0;
            let mag = 10f64.powf(raw.log10().floor());
            let step = [1.0, 2.0, 2.5, 5.0, 10.0].iter().map(|m| m * mag).find(|s| *s >= raw).unwrap_or(10.0 * mag);
            let decimals =
                if step >= 1.0 { 0 } else { (-step.log10()).ceil() as usize + usize::from(step / mag == 2.5) };
            let sci = hi.abs().max(lo.abs()) >= 1e5 || (step < 1e-3);
            let mut v = (lo / step).ceil() * step;
            let mut majors = Vec::new();
            while v <= hi + step * 1e-9 {
                let x = if v.abs() < step * 1e-9 { 0.0 } else { v };
                let label = if sci { format!("{x:.1e}") } else { format!("{x:.decimals$}") };
                majors.push((x, label));
                v += step;
            }
            (majors, Vec::new())
        }
    }
}

fn draw_panel<DB: DrawingBackend>(c: &Canvas<DB>, p: &Panel, r: Rect) -> Result<(), String> {
    let to_px = |(x, y): (f64, f64)| -> Option<(f64, f64)> {
        let fx = p.x.frac(x)?;
        let fy = p.y.frac(y)?;
        Some((r.x0 + fx * (r.x1 - r.x0), r.y1 - fy * (r.y1 - r.y0)))
    };
    if !p.title.is_empty() {
        c.text(&p.title, r.x0, r.y0 - 24.0, PANEL_TITLE_SIZE, INK, HPos::Left, VAlign::Top)?;
    }
    let (xmaj, xmin) = ticks(&p.x);
    let (ymaj, ymin) = ticks(&p.y);
    let xpix = |v: f64| p.x.frac(v).map(|f| r.x0 + f * (r.x1 - r.x0));
    let ypix = |v: f64| p.y.frac(v).map(|f| r.y1 - f * (r.y1 - r.y0));
    for (v, _) in &xmaj {
        if let Some(x) = xpix(*v) {
            c.segment((x, r.y0), (x, r.y1), GRID, 1)?;
        }
    }
    for (v, _) in &ymaj {
        if let Some(y) = ypix(*v) {
            c.segment((r.x0, y), (r.x1, y), GRID, 1)?;
        }
    }
    for v in &xmin {
        if let Some(x) = xpix(*v) {
            c.segment((x, r.y1), (x, r.y1 - 4.0), FRAME, 1)?;
        }
    }
    for v in &ymin {
        if let Some(y) = ypix(*v) {
            c.segment((r.x0, y), (r.x0 + 4.0, y), FRAME, 1)?;
        }
    }
    for (v, label) in &xmaj {
        if let Some(x) = xpix(*v) {
            c.segment((x, r.y1), (x, r.y1 - 7.0), FRAME, 1)?;
            c.text(label, x, r.y1 + 8.0, TICK_SIZE, INK, HPos::Center, VAlign::Top)?;
        }
    }
    for (v, label) in &ymaj {
        if let Some(y) = ypix(*v) {
            c.segment((r.x0, y), (r.x0 + 7.0, y), FRAME, 1)?;
            c.text(label, r.x0 - 7.0, y, TICK_SIZE, INK, HPos::Right, VAlign::Center)?;
        }
    }
    c.text(&p.x.label, (r.x0 + r.x1) / 2.0, r.y1 + 30.0, AXIS_SIZE, INK, HPos::Center, VAlign::Top)?;
    let widest = ymaj.iter().map(|(_, l)| text_width(l, TICK_SIZE)).fold(0.0, f64::max);
    c.text_vertical(
        &p.y.label,
        (r.x0 - widest - 22.0).max(r.x0 - PLOT_LEFT as f64 + 8.0),
        (r.y0 + r.y1) / 2.0,
        AXIS_SIZE,
        INK,
    )?;

    // Data, then labels placed around everything drawn.
    let mut obstacles: Vec<Rect> = Vec::new();
    let mut labels: Vec<(&(f64, f64), &String, RGBColor)> = Vec::new();
    for item in &p.items {
        match item {
            Item::Line { points, color, width, dash } => {
                let pts: Vec<(f64, f64)> = points.iter().map(|&q| to_px(q).unwrap_or((f64::NAN, f64::NAN))).collect();
                c.polyline(&pts, *color, *width, *dash, Some(r))?;
            }
            Item::Cell { x, y, color } => {
                if let (Some(a), Some(b)) = (to_px((x.0, y.0)), to_px((x.1, y.1))) {
                    let (x0, x1) = (a.0.min(b.0).max(r.x0), a.0.max(b.0).min(r.x1));
                    let (y0, y1) = (a.1.min(b.1).max(r.y0), a.1.max(b.1).min(r.y1));
                    if x1 > x0 && y1 > y0 {
                        c.rect(x0, y0, x1, y1, *color, true)?;
                        c.rect(x0, y0, x1, y1, RGBColor(255, 255, 255), false)?;
                    }
                }
            }
            Item::Markers { points, marker } => {
                for q in points {
                    if let Some((x, y)) = to_px(*q)
                        && x >= r.x0 - 1.0
                        && x <= r.x1 + 1.0
                        && y >= r.y0 - 1.0
                        && y <= r.y1 + 1.0
                    {
                        c.marker(x, y, marker)?;
                        let s = marker.size + 2.0;
                        obstacles.push(Rect { x0: x - s, y0: y - s, x1: x + s, y1: y + s });
                    }
                }
            }
            Item::HLine { y, color, text } => {
                if let Some(yp) = ypix(*y) {
                    c.polyline(&[(r.x0, yp), (r.x1, yp)], *color, 1, Some((6.0, 4.0)), None)?;
                    if let Some(t) = text {
                        c.text(t, r.x1 - 4.0, yp - 14.0, 11.5, *color, HPos::Right, VAlign::Top)?;
                        let w = text_width(t, 11.5);
                        obstacles.push(Rect { x0: r.x1 - 4.0 - w, y0: yp - 16.0, x1: r.x1, y1: yp });
                    }
                }
            }
            Item::Label { at, text, color } => labels.push((at, text, *color)),
        }
    }
    // Corner notes.
    let n = p.corner.len() as f64;
    for (i, line) in p.corner.iter().enumerate() {
        let w = text_width(line, 12.0);
        let (x, y, h, x0) = match p.corner_at {
            Corner::TopRight => (r.x1 - 6.0, r.y0 + 6.0 + 16.0 * i as f64, HPos::Right, r.x1 - 6.0 - w),
            Corner::BottomCenter => {
                let y = r.y1 - 8.0 - 16.0 * (n - i as f64) + 4.0;
                ((r.x0 + r.x1) / 2.0, y, HPos::Center, (r.x0 + r.x1 - w) / 2.0)
            }
        };
        c.text(line, x, y, 12.0, GREY, h, VAlign::Top)?;
        obstacles.push(Rect { x0: x0 - 2.0, y0: y - 2.0, x1: x0 + w + 2.0, y1: y + 14.0 });
    }
    place_labels(c, &labels, &to_px, r, &mut obstacles)
}

const LABEL_SIZE: f64 = 11.5;

fn place_labels<DB: DrawingBackend>(
    c: &Canvas<DB>,
    labels: &[(&(f64, f64), &String, RGBColor)],
    to_px: &dyn Fn((f64, f64)) -> Option<(f64, f64)>,
    r: Rect,
    obstacles: &mut Vec<Rect>,
) -> Result<(), String> {
    for (at, text, color) in labels {
        let Some((x, y)) = to_px(**at) else { continue };
        let w = text_width(text, LABEL_SIZE) + 4.0;
        let h = LABEL_SIZE * 0.85 + 4.0;
        let is_own = |o: &Rect| ((o.x0 + o.x1) / 2.0 - x).abs() < 0.5 && ((o.y0 + o.y1) / 2.0 - y).abs() < 0.5;
        let area = Rect { x0: r.x0 + 2.0, y0: r.y0 + 2.0, x1: r.x1 - 2.0, y1: r.y1 - 2.0 };
        let mut best: Option<(f64, Rect, bool)> = None;
        'search: for ring in 1..=6 {
            let d = 9.0 + 14.0 * (ring - 1) as f64;
            let candidates = [
                (x + d, y - h / 2.0),
                (x - d - w, y - h / 2.0),
                (x + d * 0.7, y - d * 0.7 - h),
                (x + d * 0.7, y + d * 0.7),
                (x - d * 0.7 - w, y - d * 0.7 - h),
                (x - d * 0.7 - w, y + d * 0.7),
                (x - w / 2.0, y - d - h),
                (x - w / 2.0, y + d),
            ];
            for (bx, by) in candidates {
                let b = Rect { x0: bx, y0: by, x1: bx + w, y1: by + h };
                let mut score: f64 = obstacles.iter().filter(|o| !is_own(o)).map(|o| o.overlap(&b)).sum();
                if !b.inside(&area) {
                    score += 1e6;
                }
                score += ring as f64 * 2.0;
                if best.as_ref().is_none_or(|(s, _, _)| score < *s) {
                    best = Some((score, b, ring > 1));
                }
                if score < 20.0 {
                    break 'search;
                }
            }
        }
        let Some((_, b, leader)) = best else { continue };
        if leader {
            // From the marker's edge to the nearest point of the box.
            let tx = x.clamp(b.x0, b.x1);
            let ty = y.clamp(b.y0, b.y1);
            let len = ((tx - x).powi(2) + (ty - y).powi(2)).sqrt().max(1e-9);
            let start = (x + (tx - x) * 6.0 / len, y + (ty - y) * 6.0 / len);
            c.segment(start, (tx, ty), RGBColor(150, 150, 150), 1)?;
        }
        c.rect(b.x0, b.y0, b.x1, b.y1, RGBColor(255, 255, 255), true)?;
        c.text(text, b.x0 + 2.0, b.y0 + 2.0, LABEL_SIZE, *color, HPos::Left, VAlign::Top)?;
        obstacles.push(b);
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::svg::text_boxes;

    struct Case {
        text: &'static str,
        at: (f64, f64),
        size: f64,
        h: HPos,
        v: VAlign,
        vertical: bool,
    }

    fn draw_case<DB: DrawingBackend>(c: &Canvas<DB>, case: &Case) -> Result<(), String> {
        c.area.fill(&WHITE).map_err(|e| e.to_string())?;
        if case.vertical {
            c.text_vertical(case.text, case.at.0, case.at.1, case.size, INK)
        } else {
            c.text(case.text, case.at.0, case.at.1, case.size, INK, case.h, case.v)
        }
    }

    /// The box of the pixels the PNG backend inked, (x0, y0, x1, y1) in pixel edges.
    fn png_box(case: &Case, (w, h): (u32, u32)) -> [f64; 4] {
        let mut pixels = vec![0u8; 3 * (w * h) as usize];
        {
            let root = BitMapBackend::with_buffer(&mut pixels, (w, h)).into_drawing_area();
            draw_case(&Canvas { area: &root, svg: None }, case).unwrap();
            root.present().unwrap();
        }
        let mut b = [f64::INFINITY, f64::INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY];
        for (i, px) in pixels.chunks(3).enumerate() {
            if px.iter().any(|&c| c != 255) {
                let (x, y) = ((i as u32 % w) as f64, (i as u32 / w) as f64);
                b = [b[0].min(x), b[1].min(y), b[2].max(x + 1.0), b[3].max(y + 1.0)];
            }
        }
        b
    }

    fn svg_of(case: &Case, size: (u32, u32)) -> String {
        let doc = SharedDoc::default();
        {
            let root = OutlineSvg::new(doc.clone(), size).into_drawing_area();
            draw_case(&Canvas { area: &root, svg: Some(&doc) }, case).unwrap();
            root.present().unwrap();
        }
        doc.take().finish(size)
    }

    #[test]
    fn svg_outlines_cover_the_pixels_the_png_inks() {
        register_font();
        let size = (420, 220);
        let cases = [
            Case {
                text: "Static error against dt — k = 1e3 N/m",
                at: (16.0, 14.0),
                size: TITLE_SIZE,
                h: HPos::Left,
                v: VAlign::Top,
                vertical: false,
            },
            Case {
                text: "10⁻³",
                at: (200.0, 120.0),
                size: TICK_SIZE,
                h: HPos::Center,
                v: VAlign::Top,
                vertical: false,
            },
            Case {
                text: "2.5e3 Wg",
                at: (300.0, 100.0),
                size: TICK_SIZE,
                h: HPos::Right,
                v: VAlign::Center,
                vertical: false,
            },
            Case {
                text: "xpbd 20 it (ÅVAŠ)",
                at: (40.0, 180.0),
                size: LEGEND_SIZE,
                h: HPos::Left,
                v: VAlign::Top,
                vertical: false,
            },
            Case {
                text: "error vs exact equilibrium (m)",
                at: (30.0, 110.0),
                size: AXIS_SIZE,
                h: HPos::Left,
                v: VAlign::Top,
                vertical: true,
            },
        ];
        for case in &cases {
            let png = png_box(case, size);
            let svg = svg_of(case, size);
            assert!(!svg.contains("<text") && !svg.contains("font-family"), "{svg}");
            let boxes = text_boxes(&svg);
            assert_eq!(boxes.len(), 1, "one group per string");
            assert_eq!(boxes[0].0, case.text);
            let outlined = boxes[0].1;
            // The PNG inks every pixel an outline touches: its box is the outlines' box
            // widened to whole pixels (by less than one), less pixels whose coverage
            // rounds to white (a sliver at most).
            let ok = |inked: f64, outline: f64, outward: f64| {
                let widened = (inked - outline) * outward;
                (-0.25..1.0).contains(&widened)
            };
            assert!(
                ok(png[0], outlined[0], -1.0)
                    && ok(png[1], outlined[1], -1.0)
                    && ok(png[2], outlined[2], 1.0)
                    && ok(png[3], outlined[3], 1.0),
                "{:?}: PNG ink {png:?}, SVG outlines {outlined:?}",
                case.text
            );
        }
    }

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
