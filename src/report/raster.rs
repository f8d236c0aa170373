//! A minimal RGB raster written as PNG (pure Rust `png` crate): enough for heat maps and
//! region plots without a plotting stack or system fonts.

use super::font;
use std::io::BufWriter;
use std::path::Path;

pub struct Raster {
    pub width: usize,
    pub height: usize,
    rgb: Vec<u8>,
}

pub type Rgb = [u8; 3];

impl Raster {
    pub fn new(width: usize, height: usize, background: Rgb) -> Raster {
        Raster { width, height, rgb: background.repeat(width * height) }
    }

    pub fn set(&mut self, x: usize, y: usize, c: Rgb) {
        if x < self.width && y < self.height {
            let i = 3 * (y * self.width + x);
            self.rgb[i..i + 3].copy_from_slice(&c);
        }
    }

    pub fn get(&self, x: usize, y: usize) -> Rgb {
        let i = 3 * (y * self.width + x);
        [self.rgb[i], self.rgb[i + 1], self.rgb[i + 2]]
    }

    /// Mix `c` into the pixel with weight `t` in [0, 1].
    pub fn blend(&mut self, x: usize, y: usize, c: Rgb, t: f64) {
        if x < self.width && y < self.height {
            let old = self.get(x, y);
            let mix = |a: u8, b: u8| (a as f64 * (1.0 - t) + b as f64 * t).round() as u8;
            self.set(x, y, [mix(old[0], c[0]), mix(old[1], c[1]), mix(old[2], c[2])]);
        }
    }

    /// A straight segment between two points (pixel coordinates), one pixel wide.
    pub fn line(&mut self, a: (f64, f64), b: (f64, f64), c: Rgb) {
        let steps = (b.0 - a.0).abs().max((b.1 - a.1).abs()).ceil().max(1.0) as usize;
        for k in 0..=steps {
            let t = k as f64 / steps as f64;
            let (x, y) = (a.0 + t * (b.0 - a.0), a.1 + t * (b.1 - a.1));
            if x >= 0.0 && y >= 0.0 {
                self.set(x.round() as usize, y.round() as usize, c);
            }
        }
    }

    /// `text` in the 5×7 font (`font`), each pixel a `scale` × `scale` square, its top left
    /// at (x, y); the width it takes.
    pub fn text(&mut self, x: usize, y: usize, text: &str, c: Rgb, scale: usize) -> usize {
        let step = font::ADVANCE * scale;
        for (k, ch) in text.chars().enumerate() {
            for (gx, gy) in font::pixels(ch) {
                for (dx, dy) in (0..scale).flat_map(|dx| (0..scale).map(move |dy| (dx, dy))) {
                    self.set(x + k * step + gx * scale + dx, y + gy * scale + dy, c);
                }
            }
        }
        font::text_width(text, scale)
    }

    pub fn save_png(&self, path: &Path) -> std::io::Result<()> {
        let file = std::fs::File::create(path)?;
        let mut enc = png::Encoder::new(BufWriter::new(file), self.width as u32, self.height as u32);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        let mut w = enc.write_header().map_err(std::io::Error::other)?;
        w.write_image_data(&self.rgb).map_err(std::io::Error::other)
    }
}

/// The viridis colour map at t in [0, 1] (piecewise-linear through nine of its colours).
pub fn viridis(t: f64) -> Rgb {
    const STOPS: [Rgb; 9] = [
        [68, 1, 84],
        [71, 44, 122],
        [59, 81, 139],
        [44, 113, 142],
        [33, 144, 141],
        [39, 173, 129],
        [92, 200, 99],
        [170, 220, 50],
        [253, 231, 37],
    ];
    let t = if t.is_nan() { 1.0 } else { t.clamp(0.0, 1.0) } * (STOPS.len() - 1) as f64;
    let i = (t.floor() as usize).min(STOPS.len() - 2);
    let f = t - i as f64;
    let (a, b) = (STOPS[i], STOPS[i + 1]);
    let mix = |x: u8, y: u8| (x as f64 + (y as f64 - x as f64) * f).round() as u8;
    [mix(a[0], b[0]), mix(a[1], b[1]), mix(a[2], b[2])]
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Text sets pixels only inside the width it reports and the glyphs' scaled height, and
    /// the scaled glyph has scale² times the pixels.
    #[test]
    fn text_stays_in_its_box_and_scales() {
        let set_pixels = |scale: usize| {
            let mut img = Raster::new(200, 40, [255, 255, 255]);
            let width = img.text(3, 5, "W_ω2 < 1", [0, 0, 0], scale);
            assert_eq!(width, 8 * font::ADVANCE * scale);
            let mut count = 0;
            for y in 0..40 {
                for x in 0..200 {
                    if img.get(x, y) == [0, 0, 0] {
                        assert!(
                            (3..3 + width).contains(&x) && (5..5 + font::HEIGHT * scale).contains(&y),
                            "({x}, {y})"
                        );
                        count += 1;
                    }
                }
            }
            count
        };
        let one = set_pixels(1);
        assert!(one > 0);
        assert_eq!(set_pixels(2), 4 * one);
    }
}
