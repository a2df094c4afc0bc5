//! The drawing surface of a figure: text placed glyph by glyph (the same path for PNG
//! and SVG), rectangles, segments, clipped polylines and markers, in pixels.

use plotters::coord::Shift;
use plotters::element::{Drawable, PointCollection};
use plotters::prelude::*;
use plotters::style::FontTransform;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::{Marker, RGBColor, Shape, layout};
use crate::font::FONT;
use crate::svg::SharedDoc;

#[derive(Debug, Clone, Copy)]
pub(super) struct Rect {
    pub(super) x0: f64,
    pub(super) y0: f64,
    pub(super) x1: f64,
    pub(super) y1: f64,
}

impl Rect {
    pub(super) fn overlap(&self, o: &Rect) -> f64 {
        let w = (self.x1.min(o.x1) - self.x0.max(o.x0)).max(0.0);
        let h = (self.y1.min(o.y1) - self.y0.max(o.y0)).max(0.0);
        w * h
    }
    pub(super) fn inside(&self, o: &Rect) -> bool {
        self.x0 >= o.x0 && self.x1 <= o.x1 && self.y0 >= o.y0 && self.y1 <= o.y1
    }
}

#[derive(Clone, Copy)]
pub(super) enum VAlign {
    Top,
    Center,
}

pub(super) struct Canvas<'a, DB: DrawingBackend> {
    pub(super) area: &'a DrawingArea<DB, Shift>,
    /// The SVG document when drawing SVG (text is grouped per string there).
    pub(super) svg: Option<&'a SharedDoc>,
}

pub(super) fn px(v: f64) -> i32 {
    v.round() as i32
}

impl<DB: DrawingBackend> Canvas<'_, DB> {
    pub(super) fn draw<'e, E>(&self, e: &'e E) -> Result<(), String>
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
    pub(super) fn text(
        &self,
        s: &str,
        x: f64,
        y: f64,
        size: f64,
        color: RGBColor,
        h: HPos,
        v: VAlign,
    ) -> Result<(), String> {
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
    pub(super) fn text_vertical(&self, s: &str, x: f64, y: f64, size: f64, color: RGBColor) -> Result<(), String> {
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
    pub(super) fn begin_text(&self, s: &str, color: RGBColor) {
        if let Some(doc) = self.svg {
            doc.borrow_mut().begin_text(s, color.to_backend_color());
        }
    }

    pub(super) fn end_text(&self) {
        if let Some(doc) = self.svg {
            doc.borrow_mut().end_text();
        }
    }

    pub(super) fn rect(&self, x0: f64, y0: f64, x1: f64, y1: f64, color: RGBColor, filled: bool) -> Result<(), String> {
        let style = if filled { color.filled() } else { color.stroke_width(1) };
        self.draw(&Rectangle::new([(px(x0), px(y0)), (px(x1), px(y1))], style))
    }

    pub(super) fn segment(&self, a: (f64, f64), b: (f64, f64), color: RGBColor, width: u32) -> Result<(), String> {
        self.draw(&PathElement::new(vec![(px(a.0), px(a.1)), (px(b.0), px(b.1))], color.stroke_width(width)))
    }

    /// A polyline in pixels, clipped to `clip`, solid or dashed; non-finite points break it.
    pub(super) fn polyline(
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

    pub(super) fn marker(&self, x: f64, y: f64, m: &Marker) -> Result<(), String> {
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

#[cfg(test)]
mod tests {
    use super::super::{AXIS_SIZE, INK, LEGEND_SIZE, TICK_SIZE, TITLE_SIZE};
    use super::*;
    use crate::font::register_font;
    use crate::svg::{OutlineSvg, text_boxes};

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
}
