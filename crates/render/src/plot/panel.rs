//! One panel of a figure: grid, ticks, frame, axis labels, the items clipped to the
//! plot area, and point labels placed where they overlap least.

use plotters::style::text_anchor::HPos;

use super::axes::ticks;
use super::canvas::{Canvas, Rect, VAlign};
use super::{
    AXIS_SIZE, Corner, FRAME, GREY, GRID, INK, Item, PANEL_TITLE_SIZE, PLOT_LEFT, Panel, RGBColor, TICK_SIZE,
    text_width,
};
use plotters::prelude::DrawingBackend;

pub(super) fn draw_panel<DB: DrawingBackend>(c: &Canvas<DB>, p: &Panel, r: Rect) -> Result<(), String> {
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
