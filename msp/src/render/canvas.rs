//! A raster canvas: filled and stroked polygons, rectangles and text on a `tiny-skia` pixmap,
//! written out as PNG. Everything the pictures draw goes through here, so that a run plot
//! (lines, axes, labels) can use the same drawing.
//!
//! Rasterising is `tiny-skia`'s (anti-aliased, source-over blending); text is laid out with
//! `ab_glyph` from a bundled subset of DejaVu Sans (`font/LICENSE`), whose glyph outlines are
//! handed to `tiny-skia` as paths, so no system font is needed.

use std::path::Path;

use ab_glyph::{Font, FontRef, OutlineCurve, ScaleFont};
use anyhow::Context;
use tiny_skia::{FillRule, Paint, PathBuilder, Pixmap, PixmapPaint, Stroke, Transform};

/// The bundled font: DejaVu Sans, printable ASCII and a few symbols (see `font/LICENSE`).
pub(crate) const FONT: &[u8] = include_bytes!("font/DejaVuSans-subset.ttf");

/// An opaque colour, 8 bits per channel.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Rgb(pub u8, pub u8, pub u8);

impl Rgb {
    /// The colour with each channel multiplied by `k` (clamped to 0..=255): shading.
    pub fn scaled(self, k: f64) -> Rgb {
        let f = |c: u8| (c as f64 * k).round().clamp(0.0, 255.0) as u8;
        Rgb(f(self.0), f(self.1), f(self.2))
    }

    fn paint(self, alpha: f32) -> Paint<'static> {
        let mut p = Paint::default();
        p.set_color_rgba8(
            self.0,
            self.1,
            self.2,
            (alpha.clamp(0.0, 1.0) * 255.0).round() as u8,
        );
        p.anti_alias = true;
        p
    }
}

/// A picture being drawn, in pixels with the origin at the top left and y down.
pub struct Canvas {
    pixmap: Pixmap,
    font: FontRef<'static>,
}

impl Canvas {
    /// A canvas of `width` by `height` pixels filled with `background`.
    pub fn new(width: u32, height: u32, background: Rgb) -> anyhow::Result<Canvas> {
        let mut pixmap = Pixmap::new(width, height)
            .with_context(|| format!("cannot make a {width} x {height} picture"))?;
        pixmap.fill(tiny_skia::Color::from_rgba8(
            background.0,
            background.1,
            background.2,
            255,
        ));
        // The font is part of the binary; failing to parse it is a build defect.
        let font = FontRef::try_from_slice(FONT).expect("the bundled font parses");
        Ok(Canvas { pixmap, font })
    }

    /// Width in pixels.
    pub fn width(&self) -> u32 {
        self.pixmap.width()
    }

    /// Height in pixels.
    pub fn height(&self) -> u32 {
        self.pixmap.height()
    }

    /// Fills a polygon (any winding; nonzero rule) with a colour at an opacity. With `seal`,
    /// the outline is also stroked half a pixel wide in the same colour, which closes the
    /// hairline gaps anti-aliasing leaves between polygons that share an edge.
    pub fn fill_polygon(&mut self, points: &[(f32, f32)], color: Rgb, alpha: f32, seal: bool) {
        let Some(path) = polygon_path(points) else {
            return;
        };
        let paint = color.paint(alpha);
        self.pixmap.fill_path(
            &path,
            &paint,
            FillRule::Winding,
            Transform::identity(),
            None,
        );
        if seal {
            let stroke = Stroke {
                width: 0.6,
                ..Stroke::default()
            };
            self.pixmap
                .stroke_path(&path, &paint, &stroke, Transform::identity(), None);
        }
    }

    /// Fills the union of several polygons with one colour at one opacity (overlaps are not
    /// darkened twice): for shadows. The polygons must all wind the same way.
    pub fn fill_union(&mut self, polygons: &[Vec<(f32, f32)>], color: Rgb, alpha: f32) {
        let mut pb = PathBuilder::new();
        for poly in polygons {
            push_polygon(&mut pb, poly);
        }
        if let Some(path) = pb.finish() {
            self.pixmap.fill_path(
                &path,
                &color.paint(alpha),
                FillRule::Winding,
                Transform::identity(),
                None,
            );
        }
    }

    /// Strokes an open polyline.
    pub fn polyline(&mut self, points: &[(f32, f32)], color: Rgb, width: f32) {
        let mut pb = PathBuilder::new();
        let mut it = points.iter();
        let Some(&(x, y)) = it.next() else {
            return;
        };
        pb.move_to(x, y);
        for &(x, y) in it {
            pb.line_to(x, y);
        }
        if let Some(path) = pb.finish() {
            let stroke = Stroke {
                width,
                ..Stroke::default()
            };
            self.pixmap.stroke_path(
                &path,
                &color.paint(1.0),
                &stroke,
                Transform::identity(),
                None,
            );
        }
    }

    /// Fills an axis-aligned rectangle exactly on the pixel grid (no anti-aliasing), so that
    /// borders and swatches have crisp, exact colours.
    pub fn rect(&mut self, x: i32, y: i32, w: u32, h: u32, color: Rgb) {
        let Some(r) = tiny_skia::Rect::from_xywh(x as f32, y as f32, w as f32, h as f32) else {
            return;
        };
        let mut paint = color.paint(1.0);
        paint.anti_alias = false;
        self.pixmap
            .fill_rect(r, &paint, Transform::identity(), None);
    }

    /// A rectangular frame `width` pixels thick, inside the rectangle `x, y, w, h`.
    pub fn frame(&mut self, x: i32, y: i32, w: u32, h: u32, width: u32, color: Rgb) {
        let t = width.min(w).min(h);
        self.rect(x, y, w, t, color);
        self.rect(x, y + h as i32 - t as i32, w, t, color);
        self.rect(x, y, t, h, color);
        self.rect(x + w as i32 - t as i32, y, t, h, color);
    }

    /// Draws another canvas with its top left corner at `x, y`.
    pub fn draw_canvas(&mut self, x: i32, y: i32, other: &Canvas) {
        self.pixmap.draw_pixmap(
            x,
            y,
            other.pixmap.as_ref(),
            &PixmapPaint::default(),
            Transform::identity(),
            None,
        );
    }

    /// Draws `text` with the left end of its baseline at `x, y`, `px` pixels high.
    pub fn text(&mut self, x: f32, y: f32, text: &str, px: f32, color: Rgb) {
        let font = self.font.as_scaled(px);
        let sf = font.scale_factor();
        let mut pb = PathBuilder::new();
        let mut pen = x;
        let mut prev = None;
        for c in text.chars() {
            let id = font.glyph_id(c);
            if let Some(p) = prev {
                pen += font.kern(p, id);
            }
            if let Some(outline) = self.font.outline(id) {
                // Font units, y up, to pixels, y down.
                let map = |p: ab_glyph::Point| (pen + p.x * sf.horizontal, y - p.y * sf.vertical);
                let mut last: Option<(f32, f32)> = None;
                for curve in &outline.curves {
                    let start = match curve {
                        OutlineCurve::Line(a, _)
                        | OutlineCurve::Quad(a, _, _)
                        | OutlineCurve::Cubic(a, _, _, _) => map(*a),
                    };
                    if last != Some(start) {
                        if last.is_some() {
                            pb.close();
                        }
                        pb.move_to(start.0, start.1);
                    }
                    let end = match curve {
                        OutlineCurve::Line(_, b) => {
                            let b = map(*b);
                            pb.line_to(b.0, b.1);
                            b
                        }
                        OutlineCurve::Quad(_, c1, b) => {
                            let (c1, b) = (map(*c1), map(*b));
                            pb.quad_to(c1.0, c1.1, b.0, b.1);
                            b
                        }
                        OutlineCurve::Cubic(_, c1, c2, b) => {
                            let (c1, c2, b) = (map(*c1), map(*c2), map(*b));
                            pb.cubic_to(c1.0, c1.1, c2.0, c2.1, b.0, b.1);
                            b
                        }
                    };
                    last = Some(end);
                }
                if last.is_some() {
                    pb.close();
                }
            }
            pen += font.h_advance(id);
            prev = Some(id);
        }
        if let Some(path) = pb.finish() {
            self.pixmap.fill_path(
                &path,
                &color.paint(1.0),
                FillRule::Winding,
                Transform::identity(),
                None,
            );
        }
    }

    /// Writes the picture as a PNG file: 8-bit RGB (the canvas is opaque, so the alpha
    /// channel carries nothing), best compression with adaptive row filters, which keeps the
    /// pictures small enough to commit.
    pub fn save_png(&self, path: &Path) -> anyhow::Result<()> {
        let rgb: Vec<u8> = self
            .pixmap
            .pixels()
            .iter()
            .flat_map(|p| {
                let c = p.demultiply();
                [c.red(), c.green(), c.blue()]
            })
            .collect();
        write_png(path, self.width(), self.height(), &rgb)
    }
}

/// Writes 8-bit RGB pixels, row by row, as a PNG file (best compression: the pictures are
/// committed).
pub fn write_png(path: &Path, width: u32, height: u32, rgb: &[u8]) -> anyhow::Result<()> {
    let file =
        std::fs::File::create(path).with_context(|| format!("creating {}", path.display()))?;
    let mut enc = png::Encoder::new(std::io::BufWriter::new(file), width, height);
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    enc.set_compression(png::Compression::Best);
    enc.set_adaptive_filter(png::AdaptiveFilterType::Adaptive);
    let mut w = enc
        .write_header()
        .with_context(|| format!("writing {}", path.display()))?;
    w.write_image_data(rgb)
        .and_then(|_| w.finish())
        .with_context(|| format!("writing {}", path.display()))
}

fn push_polygon(pb: &mut PathBuilder, points: &[(f32, f32)]) {
    let mut it = points.iter();
    if let Some(&(x, y)) = it.next() {
        pb.move_to(x, y);
        for &(x, y) in it {
            pb.line_to(x, y);
        }
        pb.close();
    }
}

fn polygon_path(points: &[(f32, f32)]) -> Option<tiny_skia::Path> {
    if points.len() < 3 || points.iter().any(|p| !p.0.is_finite() || !p.1.is_finite()) {
        return None;
    }
    let mut pb = PathBuilder::new();
    push_polygon(&mut pb, points);
    pb.finish()
}
