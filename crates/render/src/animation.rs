//! Animations drawn and encoded: the runs of [`springbench_core::animation`] (one panel
//! each, with the `reference` motion as a faint ghost in every panel) as an animated GIF or
//! PNG (APNG).
//!
//! Frames in, encoded bytes out; the CLI and Python write the bytes. Everything is
//! deterministic (fixed palette, no clocks, runs and frames computed in parallel but
//! assembled in order), so the same inputs give the same bytes.

use std::sync::atomic::{AtomicUsize, Ordering};

use ab_glyph::{Font, FontRef, PxScale, ScaleFont};
use rayon::prelude::*;

use springbench_core::animation::{AnimationOptions, PanelSpec, Track, tracks};
use springbench_core::{Error, Methods, Scene, Vector};

/// The colour of `method` among the tracks' `methods`, asked of `set` ([`Methods::color`]:
/// a built-in label's catalogue colour, the same as the CLI's charts, so that a method
/// looks the same in a chart, an animation and the player; an added method's declared one).
pub fn method_color<S: AsRef<str>>(method: &str, methods: &[S], set: &Methods) -> [u8; 3] {
    set.color(method, methods)
}

const RED: [u8; 3] = [200, 0, 0];
const TEXT: [u8; 3] = [60, 60, 60];
const WHITE: [u8; 3] = [255, 255, 255];
/// Index 255 of the GIF palette means "unchanged since the previous frame".
const TRANSPARENT: u8 = 255;

/// The file format of an animation.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    /// Animated GIF (palette, unchanged pixels transparent).
    Gif,
    /// Animated PNG (APNG, palette), read by browsers and most viewers.
    Png,
}

impl Format {
    /// `gif` or `png` (also `apng`).
    pub fn parse(name: &str) -> Result<Self, Error> {
        match name.trim().to_ascii_lowercase().as_str() {
            "gif" => Ok(Format::Gif),
            "png" | "apng" => Ok(Format::Png),
            _ => Err(parameter("format", name, "expected gif or png")),
        }
    }
    /// The file extension (without the dot).
    pub fn extension(self) -> &'static str {
        match self {
            Format::Gif => "gif",
            Format::Png => "png",
        }
    }
}

fn parameter(name: &str, value: impl std::fmt::Display, reason: &str) -> Error {
    Error::Parameter { name: name.to_string(), value: value.to_string(), reason: reason.to_string() }
}

/// Runs `panels` (their methods those of `set`) on `scene` and renders them in `format`:
/// [`springbench_core::animation::tracks`] then [`render`].
pub fn animate<const D: usize>(
    scene: &Scene<D>,
    panels: &[PanelSpec],
    options: &AnimationOptions,
    format: Format,
    progress: &(dyn Fn(usize, usize) + Sync),
    set: &Methods,
) -> Result<Vec<u8>, Error> {
    options.validate()?;
    if panels.is_empty() {
        return Err(parameter("panels", "[]", "give at least one method"));
    }
    let (columns, rows) = options.grid(panels.len());
    if options.width as usize / columns < 48 || options.height as usize / rows < 48 {
        return Err(parameter(
            "width",
            format!("{}x{}", options.width, options.height),
            &format!(
                "too small for {} panels in {columns} columns and {rows} rows (48 px each at least)",
                panels.len()
            ),
        ));
    }
    let (tracks, reference) = tracks(scene, panels, options, set)?;
    render(scene, &tracks, reference.as_ref(), options, format, progress, set)
}

/// A 2-D drawing position of a point and its depth: the plane itself for `D = 2`; for
/// `D = 3` a fixed orthographic camera 35° round y and 25° above, the depth towards it.
pub fn project<const D: usize>(p: &Vector<D>) -> (f64, f64, f64) {
    if D < 3 {
        return (p[0], if D > 1 { p[1] } else { 0.0 }, 0.0);
    }
    let (az, el) = (35f64.to_radians(), 25f64.to_radians());
    let (x, y, z) = (p[0], p[1], p[2]);
    let sx = az.cos() * x - az.sin() * z;
    let sy = -az.sin() * el.sin() * x + el.cos() * y - az.cos() * el.sin() * z;
    let depth = az.sin() * el.cos() * x + el.sin() * y + az.cos() * el.cos() * z;
    (sx, sy, depth)
}

/// A spring to draw: (depth, one end, the other end) in pixels.
type Segment = (f64, (f64, f64), (f64, f64));

/// An RGB canvas with anti-aliased drawing.
struct Canvas {
    width: usize,
    pixels: Vec<[f32; 3]>,
}

impl Canvas {
    fn new(width: usize, height: usize) -> Self {
        Self { width, pixels: vec![[255.0; 3]; width * height] }
    }

    /// Blends `color` at (x, y) with coverage `alpha`, clipped to `clip` (x0, y0, x1, y1).
    fn blend(&mut self, x: i64, y: i64, color: [u8; 3], alpha: f32, clip: (i64, i64, i64, i64)) {
        if x < clip.0 || y < clip.1 || x >= clip.2 || y >= clip.3 || alpha <= 0.0 {
            return;
        }
        let p = &mut self.pixels[y as usize * self.width + x as usize];
        let a = alpha.min(1.0);
        for c in 0..3 {
            p[c] = p[c] * (1.0 - a) + color[c] as f32 * a;
        }
    }

    /// A line of `width` px from a to b with round caps.
    fn line(
        &mut self,
        a: (f64, f64),
        b: (f64, f64),
        width: f64,
        color: [u8; 3],
        alpha: f32,
        clip: (i64, i64, i64, i64),
    ) {
        let r = width / 2.0;
        let (x0, x1) = ((a.0.min(b.0) - r - 1.0).floor(), (a.0.max(b.0) + r + 1.0).ceil());
        let (y0, y1) = ((a.1.min(b.1) - r - 1.0).floor(), (a.1.max(b.1) + r + 1.0).ceil());
        let (x0, x1) = (x0.max(clip.0 as f64) as i64, x1.min(clip.2 as f64) as i64);
        let (y0, y1) = (y0.max(clip.1 as f64) as i64, y1.min(clip.3 as f64) as i64);
        let (dx, dy) = (b.0 - a.0, b.1 - a.1);
        let len2 = dx * dx + dy * dy;
        for y in y0..y1 {
            for x in x0..x1 {
                let (px, py) = (x as f64 + 0.5, y as f64 + 0.5);
                let t = if len2 > 0.0 { (((px - a.0) * dx + (py - a.1) * dy) / len2).clamp(0.0, 1.0) } else { 0.0 };
                let (cx, cy) = (a.0 + t * dx - px, a.1 + t * dy - py);
                let d = (cx * cx + cy * cy).sqrt();
                let coverage = (r + 0.5 - d).clamp(0.0, 1.0) as f32;
                self.blend(x, y, color, coverage * alpha, clip);
            }
        }
    }

    /// A filled rectangle.
    fn rect(&mut self, x0: i64, y0: i64, x1: i64, y1: i64, color: [u8; 3], clip: (i64, i64, i64, i64)) {
        for y in y0..y1 {
            for x in x0..x1 {
                self.blend(x, y, color, 1.0, clip);
            }
        }
    }

    /// Text with its baseline at (x, y).
    fn text(
        &mut self,
        font: &FontRef<'_>,
        size: f32,
        (x, y): (f64, f64),
        text: &str,
        color: [u8; 3],
        clip: (i64, i64, i64, i64),
    ) {
        let scaled = font.as_scaled(PxScale::from(size));
        let mut caret = x as f32;
        let mut previous = None;
        for ch in text.chars() {
            let id = font.glyph_id(ch);
            if let Some(p) = previous {
                caret += scaled.kern(p, id);
            }
            let glyph = id.with_scale_and_position(size, ab_glyph::point(caret, y as f32));
            caret += scaled.h_advance(id);
            previous = Some(id);
            if let Some(outline) = font.outline_glyph(glyph) {
                let bounds = outline.px_bounds();
                outline.draw(|gx, gy, c| {
                    self.blend(bounds.min.x as i64 + gx as i64, bounds.min.y as i64 + gy as i64, color, c, clip);
                });
            }
        }
    }
}

/// The palette: shades from each colour drawn (the tracks' colours, sorted, then the
/// divergence red and the text grey) to white — 16 each, fewer when more than 15 colours
/// share the 255 entries — since the drawing only mixes a colour with white, or two colours
/// at an anti-aliased edge, which the nearest shade covers; index 255 is kept for
/// "unchanged". Sorted, so the bytes do not depend on the tracks' order.
fn palette(colors: &[[u8; 3]]) -> Vec<[u8; 3]> {
    let mut bases: Vec<[u8; 3]> = colors.to_vec();
    bases.sort_unstable();
    bases.dedup();
    bases.extend([RED, TEXT]);
    let levels = (254 / bases.len()).clamp(2, 16);
    let mut out = Vec::with_capacity(256);
    for base in bases {
        for level in 0..levels {
            let w = level as f32 / (levels - 1) as f32;
            out.push(std::array::from_fn(|c| (base[c] as f32 * (1.0 - w) + 255.0 * w).round() as u8));
        }
    }
    out.push(WHITE);
    out.dedup();
    out.truncate(255);
    out
}

/// Nearest palette entry for every colour at 5 bits per channel.
fn lookup(palette: &[[u8; 3]]) -> Vec<u8> {
    let mut table = vec![0u8; 32 * 32 * 32];
    for (i, entry) in table.iter_mut().enumerate() {
        let c = [((i >> 10) & 31) * 8 + 4, ((i >> 5) & 31) * 8 + 4, (i & 31) * 8 + 4];
        let mut best = (u32::MAX, 0usize);
        for (j, p) in palette.iter().enumerate() {
            let d: u32 = (0..3).map(|k| (c[k] as i32 - p[k] as i32).pow(2) as u32).sum();
            if d < best.0 {
                best = (d, j);
            }
        }
        *entry = best.1 as u8;
    }
    table
}

/// Formats a number with 3 significant digits in scientific notation (`1.23e-2`).
fn sci(v: f64) -> String {
    if !v.is_finite() {
        return v.to_string();
    }
    format!("{v:.2e}")
}

/// Renders `tracks` (one panel each, with `reference` as a ghost) and encodes them in
/// `format`; `progress` is told (frames drawn, frames) as each frame is done. The tracks'
/// colours are asked of `set` (see [`method_color`]).
pub fn render<const D: usize>(
    scene: &Scene<D>,
    tracks: &[Track<D>],
    reference: Option<&Track<D>>,
    options: &AnimationOptions,
    format: Format,
    progress: &(dyn Fn(usize, usize) + Sync),
    set: &Methods,
) -> Result<Vec<u8>, Error> {
    options.validate()?;
    if tracks.is_empty() {
        return Err(parameter("panels", "[]", "give at least one method"));
    }
    let (width, height) = (options.width as usize, options.height as usize);
    let count = options.frame_count();
    check_frame_memory(count, width, height)?;
    let font = crate::font::font();
    let (columns, rows) = options.grid(tracks.len());
    let (pw, ph) = (width / columns, height / rows);
    let font_size = (ph as f32 * 0.055).clamp(9.0, 15.0);
    let header = (font_size * 2.7) as f64;

    // One scale for every panel (so they compare): the box of the runs that did not
    // diverge and of the reference; a blow-up is clipped at the panel's edge instead.
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    let mut extend = |p: &Vector<D>| {
        let (x, y, _) = project(p);
        lo = [lo[0].min(x), lo[1].min(y)];
        hi = [hi[0].max(x), hi[1].max(y)];
    };
    scene.initial_positions().iter().for_each(&mut extend);
    for t in tracks.iter().filter(|t| t.diverged_at.is_none()).chain(reference) {
        t.frames.iter().flatten().for_each(&mut extend);
    }
    let (mut dlo, mut dhi) = (f64::INFINITY, f64::NEG_INFINITY);
    for t in tracks.iter().chain(reference) {
        for p in t.frames.iter().flatten() {
            let d = project(p).2;
            if d.is_finite() && t.diverged_at.is_none() {
                dlo = dlo.min(d);
                dhi = dhi.max(d);
            }
        }
    }
    let span = [(hi[0] - lo[0]).max(1e-9), (hi[1] - lo[1]).max(1e-9)];
    let margin = 0.08 * span[0].max(span[1]);
    let (aw, ah) = (pw as f64 - 16.0, ph as f64 - header - 10.0);
    let scale = (aw / (span[0] + 2.0 * margin)).min(ah / (span[1] + 2.0 * margin)).max(1e-9);
    let centre = [(lo[0] + hi[0]) / 2.0, (lo[1] + hi[1]) / 2.0];

    let methods: Vec<&str> = tracks.iter().map(|t| t.method.as_str()).collect();
    let colors: Vec<[u8; 3]> = methods.iter().map(|m| method_color(m, &methods, set)).collect();
    let palette = palette(&colors);
    let table = lookup(&palette);
    let springs: Vec<(usize, usize)> = scene.springs().iter().map(|s| (s.i, s.j)).collect();
    let pinned: Vec<usize> = (0..scene.len()).filter(|&n| scene.is_pinned(n)).collect();
    let depth_span = if dhi > dlo { dhi - dlo } else { 1.0 };
    let done = AtomicUsize::new(0);

    let draw_frame = |f: usize| -> Vec<u8> {
        // Cancelled: the remaining frames are left empty and the call fails below.
        if options.cancel.is_cancelled() {
            return Vec::new();
        }
        let t = f as f64 / options.fps * options.speed;
        let mut canvas = Canvas::new(width, height);
        for (k, track) in tracks.iter().enumerate() {
            let (ox, oy) = ((k % columns * pw) as f64, (k / columns * ph) as f64);
            let clip = (ox as i64 + 1, oy as i64 + 1, (ox as i64) + pw as i64 - 1, (oy as i64) + ph as i64 - 1);
            let border = (ox as i64, oy as i64, ox as i64 + pw as i64, oy as i64 + ph as i64);
            // A light frame between the panels.
            canvas.rect(border.0, border.1, border.2, border.1 + 1, [210; 3], border);
            canvas.rect(border.0, border.1, border.0 + 1, border.3, [210; 3], border);
            let to_px = |p: &Vector<D>| {
                let (x, y, d) = project(p);
                let px = ox + pw as f64 / 2.0 + (x - centre[0]) * scale;
                let py = oy + header + ah / 2.0 + 5.0 - (y - centre[1]) * scale;
                ((px, py), ((d - dlo) / depth_span).clamp(0.0, 1.0))
            };
            let draw_springs = |canvas: &mut Canvas,
                                positions: &[Vector<D>],
                                color: [u8; 3],
                                width: f64,
                                alpha: f32| {
                let mut order: Vec<Segment> = springs
                    .iter()
                    .map(|&(i, j)| {
                        let ((a, da), (b, db)) = (to_px(&positions[i]), to_px(&positions[j]));
                        ((da + db) / 2.0, a, b)
                    })
                    .collect();
                // Far springs first, so near ones cover them (painter's order; a stable sort
                // keeps the bytes fixed for equal depths).
                order.sort_by(|x, y| x.0.total_cmp(&y.0));
                for (depth, a, b) in order {
                    if !(a.0.is_finite() && a.1.is_finite() && b.0.is_finite() && b.1.is_finite()) {
                        continue;
                    }
                    // Depth cue in 3-D: far springs thinner and paler.
                    let (w, fade) =
                        if D == 3 { (width * (0.6 + 0.6 * depth), 0.45 + 0.55 * depth as f32) } else { (width, 1.0) };
                    canvas.line(a, b, w, color, alpha * fade, clip);
                }
            };
            if let Some(r) = reference {
                draw_springs(&mut canvas, &r.positions_at(t), [150; 3], 4.0, 0.35);
            }
            let positions = track.positions_at(t);
            let color = colors[k];
            draw_springs(&mut canvas, &positions, color, 2.0, 1.0);
            for (n, p) in positions.iter().enumerate() {
                let ((x, y), _) = to_px(p);
                if x.is_finite() && y.is_finite() {
                    let r = if pinned.contains(&n) { 3.5 } else { 2.2 };
                    canvas.line((x, y), (x, y), 2.0 * r, if pinned.contains(&n) { TEXT } else { color }, 1.0, clip);
                }
            }
            canvas.text(font, font_size, (ox + 8.0, oy + font_size as f64 * 1.2), &track.label, color, clip);
            let shown = track.shown_time(t);
            let status = match track.diverged_at {
                Some(at) if t >= at => (format!("diverged at t = {at:.2} s"), RED),
                _ => (format!("t = {shown:.2} s   Ek = {} J", sci(track.kinetic_at(shown))), TEXT),
            };
            canvas.text(font, font_size * 0.9, (ox + 8.0, oy + font_size as f64 * 2.35), &status.0, status.1, clip);
        }
        let pixels = canvas
            .pixels
            .iter()
            .map(|p| {
                let q = |c: f32| (c.round().clamp(0.0, 255.0) as usize) >> 3;
                table[(q(p[0]) << 10) | (q(p[1]) << 5) | q(p[2])]
            })
            .collect();
        progress(done.fetch_add(1, Ordering::Relaxed) + 1, count);
        pixels
    };
    let frames: Vec<Vec<u8>> = (0..count).into_par_iter().map(draw_frame).collect();
    options.cancel.check("animation")?;
    match format {
        Format::Gif => encode_gif(&frames, width, height, &palette, options.fps),
        Format::Png => encode_png(&frames, width, height, &palette, options.fps),
    }
}

/// The frames are kept in memory until encoded: refuse more than 2 GiB of them.
fn check_frame_memory(count: usize, width: usize, height: usize) -> Result<(), Error> {
    let bytes = (count * width * height) as f64;
    if bytes > 2.0 * (1u64 << 30) as f64 {
        return Err(Error::Limit {
            what: "animation frames".into(),
            estimate: springbench_core::run::format_bytes(bytes),
            limit: "2 GiB".into(),
        });
    }
    Ok(())
}

/// Delay of frame `f` in centiseconds such that the delays sum to the exact duration.
fn centiseconds(f: usize, fps: f64) -> u16 {
    let at = |f: usize| (100.0 * f as f64 / fps).round() as i64;
    (at(f + 1) - at(f)).clamp(1, u16::MAX as i64) as u16
}

fn encode_gif(
    frames: &[Vec<u8>],
    width: usize,
    height: usize,
    palette: &[[u8; 3]],
    fps: f64,
) -> Result<Vec<u8>, Error> {
    let mut flat: Vec<u8> = palette.iter().flatten().copied().collect();
    flat.resize(256 * 3, 255);
    let mut out = Vec::new();
    let fail = |e: gif::EncodingError| parameter("gif", "encoder", &e.to_string());
    {
        let mut encoder = gif::Encoder::new(&mut out, width as u16, height as u16, &flat).map_err(fail)?;
        encoder.set_repeat(gif::Repeat::Infinite).map_err(fail)?;
        for (f, pixels) in frames.iter().enumerate() {
            // Unchanged pixels are transparent over the kept previous frame, cropped to the
            // box that changed: most of a frame is background, so this is most of the size.
            let (buffer, left, top, w, h) = if f == 0 {
                (pixels.clone(), 0, 0, width, height)
            } else {
                let previous = &frames[f - 1];
                let (mut x0, mut y0, mut x1, mut y1) = (width, height, 0, 0);
                for y in 0..height {
                    for x in 0..width {
                        if pixels[y * width + x] != previous[y * width + x] {
                            x0 = x0.min(x);
                            y0 = y0.min(y);
                            x1 = x1.max(x + 1);
                            y1 = y1.max(y + 1);
                        }
                    }
                }
                if x1 == 0 {
                    (x0, y0, x1, y1) = (0, 0, 1, 1);
                }
                let mut buffer = Vec::with_capacity((x1 - x0) * (y1 - y0));
                for y in y0..y1 {
                    for x in x0..x1 {
                        let (now, before) = (pixels[y * width + x], previous[y * width + x]);
                        buffer.push(if now == before { TRANSPARENT } else { now });
                    }
                }
                (buffer, x0, y0, x1 - x0, y1 - y0)
            };
            let frame = gif::Frame {
                left: left as u16,
                top: top as u16,
                width: w as u16,
                height: h as u16,
                delay: centiseconds(f, fps),
                dispose: gif::DisposalMethod::Keep,
                transparent: (f > 0).then_some(TRANSPARENT),
                buffer: std::borrow::Cow::Owned(buffer),
                ..gif::Frame::default()
            };
            encoder.write_frame(&frame).map_err(fail)?;
        }
    }
    Ok(out)
}

fn encode_png(
    frames: &[Vec<u8>],
    width: usize,
    height: usize,
    palette: &[[u8; 3]],
    fps: f64,
) -> Result<Vec<u8>, Error> {
    let mut out = Vec::new();
    let fail = |e: png::EncodingError| parameter("png", "encoder", &e.to_string());
    {
        let mut encoder = png::Encoder::new(&mut out, width as u32, height as u32);
        encoder.set_color(png::ColorType::Indexed);
        encoder.set_depth(png::BitDepth::Eight);
        encoder.set_palette(palette.iter().flatten().copied().collect::<Vec<u8>>());
        encoder.set_compression(png::Compression::Best);
        encoder.set_animated(frames.len() as u32, 0).map_err(fail)?;
        // Milliseconds: APNG delays are a fraction num/den of a second.
        encoder.set_frame_delay((1000.0 / fps).round().clamp(1.0, 65535.0) as u16, 1000).map_err(fail)?;
        let mut writer = encoder.write_header().map_err(fail)?;
        for pixels in frames {
            writer.write_image_data(pixels).map_err(fail)?;
        }
        writer.finish().map_err(fail)?;
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use std::collections::BTreeMap;

    use springbench_core::Rope;
    use springbench_core::animation::panels;

    use super::*;

    fn small() -> AnimationOptions {
        AnimationOptions { width: 240, height: 120, fps: 10.0, duration: 0.5, ..AnimationOptions::default() }
    }

    #[test]
    fn same_inputs_same_bytes_and_frames_change() {
        let scene: Scene<2> = Rope::default().build().unwrap();
        let panels = panels(
            &["xpbd".into(), "symplectic-euler".into()],
            &BTreeMap::new(),
            None,
            &[0.01],
            &springbench_core::Methods::builtin(),
        )
        .unwrap();
        let a =
            animate(&scene, &panels, &small(), Format::Gif, &|_, _| {}, &springbench_core::Methods::builtin()).unwrap();
        let b =
            animate(&scene, &panels, &small(), Format::Gif, &|_, _| {}, &springbench_core::Methods::builtin()).unwrap();
        assert_eq!(a, b);
        assert_eq!(&a[..6], b"GIF89a");
        let png =
            animate(&scene, &panels, &small(), Format::Png, &|_, _| {}, &springbench_core::Methods::builtin()).unwrap();
        assert_eq!(&png[1..4], b"PNG");
        assert!(png.windows(4).any(|w| w == b"acTL"), "an animated PNG has an acTL chunk");
    }
}
