//! SVG output whose text is the embedded font's glyph outlines, not `<text>` elements.
//!
//! A `<text>` element names a font family, and a viewer without DejaVu Sans substitutes
//! another font whose widths differ, so labels reflow and overlap. Here every glyph is a
//! path from the embedded DejaVu Sans (defined once per glyph and size in `<defs>`, then
//! placed with `<use>`), put exactly where the PNG backend puts its pixels: the same
//! plotters text calls reach this backend and the bitmap one, and `glyph_placements`
//! repeats plotters' pixel arithmetic for them. The SVG then looks the same in every
//! viewer, with no font file inside (a dozen SVGs would otherwise carry 750 kB each).
//! Each string's glyphs are grouped under an `aria-label` holding the text, so the SVG
//! stays searchable and readable by screen readers.

use std::cell::RefCell;
use std::collections::HashMap;
use std::fmt::Write as _;
use std::rc::Rc;

use ab_glyph::{Font, GlyphId, OutlineCurve, Point, ScaleFont};
use plotters::style::FontTransform;
use plotters::style::text_anchor::{HPos, VPos};
use plotters_backend::{BackendColor, BackendCoord, BackendStyle, BackendTextStyle, DrawingBackend, DrawingErrorKind};

/// `text` with `& < > "` escaped for XML (and HTML) text and attribute values.
pub fn escape(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for ch in text.chars() {
        match ch {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            _ => out.push(ch),
        }
    }
    out
}

/// The document being drawn: the body in drawing order, and the glyph definitions it uses.
#[derive(Debug, Default)]
pub(crate) struct SvgDoc {
    body: String,
    defs: String,
    /// (glyph, size bits) → index of its definition `g{index}`.
    glyphs: HashMap<(GlyphId, u32), usize>,
    /// A text group is open (its `<use>`s inherit its fill).
    in_text: bool,
}

/// The shared document: the backend writes shapes into it, the canvas opens and closes
/// text groups around the glyphs it draws, in one stream so the stacking order is kept.
pub(crate) type SharedDoc = Rc<RefCell<SvgDoc>>;

fn color_attrs(attr: &str, c: BackendColor) -> String {
    let (r, g, b) = c.rgb;
    let mut s = format!("{attr}=\"#{r:02X}{g:02X}{b:02X}\"");
    if c.alpha < 1.0 {
        let _ = write!(s, " {attr}-opacity=\"{}\"", c.alpha);
    }
    s
}

/// Appends a number given in hundredths ("-.51", "12", "1.5"), with a space before it
/// unless its minus sign separates it from the previous one.
fn push_num(d: &mut String, hundredths: i64) {
    if hundredths >= 0 && !d.ends_with(|c: char| c.is_ascii_alphabetic()) {
        d.push(' ');
    }
    if hundredths < 0 {
        d.push('-');
    }
    let (whole, frac) = (hundredths.unsigned_abs() / 100, hundredths.unsigned_abs() % 100);
    if whole > 0 || frac == 0 {
        let _ = write!(d, "{whole}");
    }
    if frac > 0 {
        let digits = format!("{frac:02}");
        let _ = write!(d, ".{}", digits.trim_end_matches('0'));
    }
}

/// The outline of glyph `id` at `size` px as path data (px, y down, origin on the baseline
/// at the pen), in relative commands between points rounded to a hundredth of a pixel,
/// so that rounding does not accumulate. `None` for glyphs without an outline (spaces).
pub(crate) fn outline_path(id: GlyphId, size: f32) -> Option<String> {
    let font = crate::font::font();
    let outline = font.outline(id)?;
    let scale = font.as_scaled(size).scale_factor();
    // Font units are y-up; pixels are y-down (as ab_glyph's rasteriser does it).
    let at = |q: &Point| {
        (
            (f64::from(q.x) * f64::from(scale.horizontal) * 100.0).round() as i64,
            (-f64::from(q.y) * f64::from(scale.vertical) * 100.0).round() as i64,
        )
    };
    let mut d = String::new();
    let mut pen = (0i64, 0i64);
    let mut contour_start: Option<(i64, i64)> = None;
    let curves = &outline.curves;
    for (k, curve) in curves.iter().enumerate() {
        let (a, b) = match curve {
            OutlineCurve::Line(a, b) | OutlineCurve::Quad(a, _, b) | OutlineCurve::Cubic(a, _, _, b) => (at(a), at(b)),
        };
        if contour_start.is_none() || pen != a {
            if contour_start.is_some() {
                d.push('z');
            }
            // After `z` the pen is back at the contour's start.
            let from = contour_start.unwrap_or(pen);
            d.push('m');
            push_num(&mut d, a.0 - from.0);
            push_num(&mut d, a.1 - from.1);
            pen = a;
            contour_start = Some(a);
        }
        let next_starts_contour = curves.get(k + 1).is_none_or(|n| {
            let n0 = match n {
                OutlineCurve::Line(p, _) | OutlineCurve::Quad(p, _, _) | OutlineCurve::Cubic(p, _, _, _) => at(p),
            };
            n0 != b
        });
        match curve {
            // A last line back to the start is what `z` draws.
            OutlineCurve::Line(..) if next_starts_contour && Some(b) == contour_start => {}
            OutlineCurve::Line(..) => {
                d.push('l');
                push_num(&mut d, b.0 - pen.0);
                push_num(&mut d, b.1 - pen.1);
            }
            OutlineCurve::Quad(_, c, _) => {
                let c = at(c);
                d.push('q');
                for v in [c.0 - pen.0, c.1 - pen.1, b.0 - pen.0, b.1 - pen.1] {
                    push_num(&mut d, v);
                }
            }
            OutlineCurve::Cubic(_, c1, c2, _) => {
                let (c1, c2) = (at(c1), at(c2));
                d.push('c');
                for v in [c1.0 - pen.0, c1.1 - pen.1, c2.0 - pen.0, c2.1 - pen.1, b.0 - pen.0, b.1 - pen.1] {
                    push_num(&mut d, v);
                }
            }
        }
        pen = b;
    }
    if contour_start.is_some() {
        d.push('z');
    }
    Some(d)
}

impl SvgDoc {
    /// Starts the glyphs of one string: a group with their colour and the text itself.
    pub fn begin_text(&mut self, text: &str, color: BackendColor) {
        self.end_text();
        let _ = writeln!(self.body, "<g {} aria-label=\"{}\">", color_attrs("fill", color), escape(text));
        self.in_text = true;
    }

    /// Ends the current string's group, if any.
    pub fn end_text(&mut self) {
        if self.in_text {
            self.body.push_str("</g>\n");
            self.in_text = false;
        }
    }

    /// The id of the outline of glyph `id` at `size` px, defined on first use.
    fn glyph_def(&mut self, id: GlyphId, size: f32) -> Option<usize> {
        if let Some(&i) = self.glyphs.get(&(id, size.to_bits())) {
            return Some(i);
        }
        let d = outline_path(id, size)?;
        let i = self.glyphs.len();
        let _ = writeln!(self.defs, "<path id=\"g{i}\" d=\"{d}\"/>");
        self.glyphs.insert((id, size.to_bits()), i);
        Some(i)
    }

    /// The whole document.
    pub fn finish(mut self, (w, h): (u32, u32)) -> String {
        self.end_text();
        let mut s = format!(
            "<svg xmlns=\"http://www.w3.org/2000/svg\" xmlns:xlink=\"http://www.w3.org/1999/xlink\" \
             width=\"{w}\" height=\"{h}\" viewBox=\"0 0 {w} {h}\">\n"
        );
        if !self.defs.is_empty() {
            let _ = write!(s, "<defs>\n{}</defs>\n", self.defs);
        }
        s.push_str(&self.body);
        s.push_str("</svg>\n");
        s
    }

    fn shape(&mut self, element: std::fmt::Arguments) {
        self.end_text();
        let _ = self.body.write_fmt(element);
        self.body.push('\n');
    }
}

/// Where one glyph's outline goes: the glyph, and the affine map (a, b, c, d, e, f) from
/// its outline coordinates (px, y down, origin on the baseline at the pen) to the image:
/// X = a·u + c·v + e, Y = b·u + d·v + f.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Placement {
    /// The glyph.
    pub id: GlyphId,
    /// The affine map; e and f are whole pixels.
    pub matrix: [i32; 6],
}

/// The glyphs of `text` drawn at `pos` at `size` px as plotters' bitmap backend draws them
/// (`DrawingBackend::draw_text` with the ab_glyph font): the anchor from the layout box,
/// the pen advanced with kerning and truncated to whole pixels, each glyph's pixel box put
/// `size / 2 + top` (truncated) below the anchor, then the rotation applied to pixel
/// indices. Repeated here so that the outlines cover the PNG's pixels.
pub(crate) fn glyph_placements(
    text: &str,
    size: f64,
    pos: BackendCoord,
    layout: ((i32, i32), (i32, i32)),
    anchor: (HPos, VPos),
    transform: FontTransform,
) -> Vec<Placement> {
    let font = crate::font::font().as_scaled(size as f32);
    let ((min_x, min_y), (max_x, max_y)) = layout;
    let (width, height) = (max_x - min_x, max_y - min_y);
    let dx = match anchor.0 {
        HPos::Left => 0,
        HPos::Right => -width,
        HPos::Center => -width / 2,
    };
    let dy = match anchor.1 {
        VPos::Top => 0,
        VPos::Center => -height / 2,
        VPos::Bottom => -height,
    };
    let mut out = Vec::new();
    let mut pen = 0f32;
    let mut prev: Option<char> = None;
    for c in text.chars() {
        if let Some(pc) = prev {
            pen += font.kern(font.glyph_id(pc), font.glyph_id(c));
        }
        prev = Some(c);
        let glyph = font.scaled_glyph(c);
        let id = glyph.id;
        if let Some(q) = font.outline_glyph(glyph) {
            let r = q.px_bounds();
            let y_shift = ((size as f32) / 2.0 + r.min.y) as i32;
            // Pixel (i, j) of the glyph's raster covers outline [min + (i, j), +1]; it is
            // drawn at (i + s0, j + t0) before the rotation.
            let s0 = pen as i32 - r.min.x as i32 + dx - min_x;
            let t0 = y_shift - r.min.y as i32 + dy - min_y;
            let (x, y) = pos;
            // A pixel (a, b) goes to transform(a, b) and covers the unit square there, so
            // in continuous coordinates a rotation also shifts by one pixel.
            let matrix = match transform {
                FontTransform::None => [1, 0, 0, 1, x + s0, y + t0],
                FontTransform::Rotate90 => [0, 1, -1, 0, x + 1 - t0, y + s0],
                FontTransform::Rotate180 => [-1, 0, 0, -1, x + 1 - s0, y + 1 - t0],
                FontTransform::Rotate270 => [0, -1, 1, 0, x + t0, y + 1 - s0],
            };
            out.push(Placement { id, matrix });
        }
        pen += font.h_advance(id);
    }
    out
}

/// A plotters backend writing into a [`SharedDoc`]; text becomes glyph outlines.
pub(crate) struct OutlineSvg {
    doc: SharedDoc,
    size: (u32, u32),
}

impl OutlineSvg {
    /// A backend of `size` px drawing into `doc`.
    pub fn new(doc: SharedDoc, size: (u32, u32)) -> Self {
        Self { doc, size }
    }
}

fn points(path: impl IntoIterator<Item = BackendCoord>) -> String {
    let mut s = String::new();
    for (x, y) in path {
        let _ = write!(s, "{x},{y} ");
    }
    s.trim_end().to_string()
}

type Result = std::result::Result<(), DrawingErrorKind<std::fmt::Error>>;

impl DrawingBackend for OutlineSvg {
    type ErrorType = std::fmt::Error;

    fn get_size(&self) -> (u32, u32) {
        self.size
    }

    fn ensure_prepared(&mut self) -> Result {
        Ok(())
    }

    fn present(&mut self) -> Result {
        self.doc.borrow_mut().end_text();
        Ok(())
    }

    fn draw_pixel(&mut self, (x, y): BackendCoord, color: BackendColor) -> Result {
        if color.alpha > 0.0 {
            self.doc.borrow_mut().shape(format_args!(
                "<rect x=\"{x}\" y=\"{y}\" width=\"1\" height=\"1\" {}/>",
                color_attrs("fill", color)
            ));
        }
        Ok(())
    }

    fn draw_line<S: BackendStyle>(&mut self, from: BackendCoord, to: BackendCoord, style: &S) -> Result {
        if style.color().alpha > 0.0 {
            self.doc.borrow_mut().shape(format_args!(
                "<line x1=\"{}\" y1=\"{}\" x2=\"{}\" y2=\"{}\" {} stroke-width=\"{}\"/>",
                from.0,
                from.1,
                to.0,
                to.1,
                color_attrs("stroke", style.color()),
                style.stroke_width()
            ));
        }
        Ok(())
    }

    fn draw_rect<S: BackendStyle>(&mut self, a: BackendCoord, b: BackendCoord, style: &S, fill: bool) -> Result {
        if style.color().alpha > 0.0 {
            let paint = if fill {
                color_attrs("fill", style.color())
            } else {
                format!("fill=\"none\" {}", color_attrs("stroke", style.color()))
            };
            self.doc.borrow_mut().shape(format_args!(
                "<rect x=\"{}\" y=\"{}\" width=\"{}\" height=\"{}\" {paint}/>",
                a.0,
                a.1,
                b.0 - a.0,
                b.1 - a.1
            ));
        }
        Ok(())
    }

    fn draw_path<S: BackendStyle, I: IntoIterator<Item = BackendCoord>>(&mut self, path: I, style: &S) -> Result {
        if style.color().alpha > 0.0 {
            self.doc.borrow_mut().shape(format_args!(
                "<polyline fill=\"none\" {} stroke-width=\"{}\" points=\"{}\"/>",
                color_attrs("stroke", style.color()),
                style.stroke_width(),
                points(path)
            ));
        }
        Ok(())
    }

    fn fill_polygon<S: BackendStyle, I: IntoIterator<Item = BackendCoord>>(&mut self, path: I, style: &S) -> Result {
        if style.color().alpha > 0.0 {
            self.doc.borrow_mut().shape(format_args!(
                "<polygon {} points=\"{}\"/>",
                color_attrs("fill", style.color()),
                points(path)
            ));
        }
        Ok(())
    }

    fn draw_circle<S: BackendStyle>(&mut self, c: BackendCoord, radius: u32, style: &S, fill: bool) -> Result {
        if style.color().alpha > 0.0 {
            let paint = if fill {
                color_attrs("fill", style.color())
            } else {
                format!(
                    "fill=\"none\" {} stroke-width=\"{}\"",
                    color_attrs("stroke", style.color()),
                    style.stroke_width()
                )
            };
            self.doc.borrow_mut().shape(format_args!("<circle cx=\"{}\" cy=\"{}\" r=\"{radius}\" {paint}/>", c.0, c.1));
        }
        Ok(())
    }

    fn draw_text<S: BackendTextStyle>(&mut self, text: &str, style: &S, pos: BackendCoord) -> Result {
        let color = style.color();
        if color.alpha == 0.0 {
            return Ok(());
        }
        // Only the embedded font has outlines here; another family would be drawn in a
        // different face than the PNG's.
        if style.family().as_str() != crate::font::FONT {
            return Err(DrawingErrorKind::FontError(
                format!("SVG text is outlined from {} only, not {:?}", crate::font::FONT, style.family().as_str())
                    .into(),
            ));
        }
        let layout = style.layout_box(text).map_err(|e| DrawingErrorKind::FontError(Box::new(e)))?;
        let anchor = style.anchor();
        let placed = glyph_placements(text, style.size(), pos, layout, (anchor.h_pos, anchor.v_pos), style.transform());
        let mut doc = self.doc.borrow_mut();
        let fill = if doc.in_text { String::new() } else { format!(" {}", color_attrs("fill", color)) };
        for g in placed {
            let Some(i) = doc.glyph_def(g.id, style.size() as f32) else { continue };
            let [a, b, c, d, e, f] = g.matrix;
            let at = if [a, b, c, d] == [1, 0, 0, 1] {
                format!("x=\"{e}\" y=\"{f}\"")
            } else {
                format!("transform=\"matrix({a} {b} {c} {d} {e} {f})\"")
            };
            let _ = writeln!(doc.body, "<use xlink:href=\"#g{i}\" {at}{fill}/>");
        }
        Ok(())
    }
}

/// Reading back what this module writes, for the tests: the box (x0, y0, x1, y1) in image
/// pixels covered by the outlines of each text group, with its `aria-label`.
#[cfg(test)]
pub(crate) fn text_boxes(svg: &str) -> Vec<(String, [f64; 4])> {
    fn attr<'a>(line: &'a str, name: &str) -> Option<&'a str> {
        let start = line.find(&format!(" {name}=\""))? + name.len() + 3;
        line[start..].split('"').next()
    }
    // Path data: relative m/l/q/c/z between numbers; the box of all points.
    fn path_box(d: &str) -> [f64; 4] {
        let mut numbers: Vec<f64> = Vec::new();
        let mut ops: Vec<(char, Vec<f64>)> = Vec::new();
        let mut token = String::new();
        let flush = |token: &mut String, numbers: &mut Vec<f64>| {
            if !token.is_empty() {
                numbers.push(token.parse().expect("a number"));
                token.clear();
            }
        };
        for ch in d.chars() {
            if ch.is_ascii_alphabetic() || ch == ' ' || ch == '-' {
                flush(&mut token, &mut numbers);
            }
            if ch.is_ascii_alphabetic() {
                if let Some(last) = ops.last_mut() {
                    last.1 = std::mem::take(&mut numbers);
                }
                ops.push((ch, Vec::new()));
            } else if ch != ' ' {
                token.push(ch);
            }
        }
        flush(&mut token, &mut numbers);
        if let Some(last) = ops.last_mut() {
            last.1 = numbers;
        }
        let mut b = [f64::INFINITY, f64::INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY];
        let (mut pen, mut start) = ((0.0, 0.0), (0.0, 0.0));
        for (op, args) in ops {
            let pairs: Vec<(f64, f64)> = args.chunks(2).map(|p| (pen.0 + p[0], pen.1 + p[1])).collect();
            for p in &pairs {
                b = [b[0].min(p.0), b[1].min(p.1), b[2].max(p.0), b[3].max(p.1)];
            }
            match op {
                'z' => pen = start,
                'm' => {
                    pen = pairs[0];
                    start = pen;
                }
                _ => pen = *pairs.last().expect("an end point"),
            }
        }
        b
    }
    let mut defs: HashMap<String, [f64; 4]> = HashMap::new();
    let mut groups: Vec<(String, [f64; 4])> = Vec::new();
    for line in svg.lines() {
        if line.starts_with("<path id=") {
            defs.insert(
                attr(line, "id").unwrap_or_default().to_string(),
                path_box(attr(line, "d").unwrap_or_default()),
            );
        } else if line.starts_with("<g ") {
            let label = attr(line, "aria-label").unwrap_or_default().to_string();
            groups.push((label, [f64::INFINITY, f64::INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY]));
        } else if line.starts_with("<use ") {
            let id = attr(line, "xlink:href").unwrap_or_default().trim_start_matches('#');
            let g = defs[id];
            let m: Vec<f64> = match attr(line, "transform") {
                Some(t) => t
                    .trim_start_matches("matrix(")
                    .trim_end_matches(')')
                    .split(' ')
                    .map(|v| v.parse().unwrap())
                    .collect(),
                None => vec![
                    1.0,
                    0.0,
                    0.0,
                    1.0,
                    attr(line, "x").unwrap().parse().unwrap(),
                    attr(line, "y").unwrap().parse().unwrap(),
                ],
            };
            let b = &mut groups.last_mut().expect("glyphs inside a text group").1;
            for (u, v) in [(g[0], g[1]), (g[2], g[1]), (g[0], g[3]), (g[2], g[3])] {
                let (x, y) = (m[0] * u + m[2] * v + m[4], m[1] * u + m[3] * v + m[5]);
                *b = [b[0].min(x), b[1].min(y), b[2].max(x), b[3].max(y)];
            }
        }
    }
    groups
}

#[cfg(test)]
mod tests {
    use super::{push_num, text_boxes};

    #[test]
    fn numbers_are_short_and_exact() {
        let mut d = String::from("m");
        for v in [0, 5, -51, 100, 150, -1234, 7, 700] {
            push_num(&mut d, v);
        }
        assert_eq!(d, "m0 .05-.51 1 1.5-12.34 .07 7");
    }

    #[test]
    fn outlines_read_back_as_the_font_box() {
        use ab_glyph::{Font, ScaleFont};
        let font = crate::font::font();
        let id = font.glyph_id('H');
        let d = super::outline_path(id, 20.0).expect("H has an outline");
        let svg = format!(
            "<svg>\n<defs>\n<path id=\"g0\" d=\"{d}\"/>\n</defs>\n<g fill=\"#000\" aria-label=\"H\">\n\
             <use xlink:href=\"#g0\" x=\"10\" y=\"30\"/>\n</g>\n</svg>\n"
        );
        let [x0, y0, x1, y1] = text_boxes(&svg)[0].1;
        let s = font.as_scaled(20.0).scale_factor();
        // ab_glyph's unscaled bounds hold the top (largest y, font units are y-up) in min.y.
        let b = font.outline(id).expect("H").bounds;
        let want = [
            10.0 + b.min.x * s.horizontal,
            30.0 - b.min.y * s.vertical,
            10.0 + b.max.x * s.horizontal,
            30.0 - b.max.y * s.vertical,
        ];
        for (got, want) in [x0, y0, x1, y1].iter().zip(want) {
            assert!((got - f64::from(want)).abs() < 0.011, "{:?} vs {want:?}", [x0, y0, x1, y1]);
        }
        assert!(super::outline_path(font.glyph_id(' '), 20.0).is_none(), "a space has no outline");
    }
}
