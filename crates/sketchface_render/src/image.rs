//! The RGB image the renderer draws into, and its PNG encoding.
//!
//! A plain buffer of 8-bit RGB pixels with the few operations the renders,
//! reports and previews use; encoding is the `png` crate's. (The `image`
//! crate did this before; with its colour management it was a tenth of a
//! newcomer's first build for three calls: BENCHMARKS.md, "A newcomer's
//! first build".)

use sketchface_core::{Error, Result};

/// One pixel: red, green, blue.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub struct Rgb(pub [u8; 3]);

/// An 8-bit RGB image, rows top to bottom.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RgbImage {
    width: u32,
    height: u32,
    pixels: Vec<Rgb>,
}

impl RgbImage {
    /// A black image.
    pub fn new(width: u32, height: u32) -> Self {
        Self::from_pixel(width, height, Rgb::default())
    }

    /// An image filled with `pixel`.
    pub fn from_pixel(width: u32, height: u32, pixel: Rgb) -> Self {
        Self { width, height, pixels: vec![pixel; width as usize * height as usize] }
    }

    pub fn width(&self) -> u32 {
        self.width
    }

    pub fn height(&self) -> u32 {
        self.height
    }

    fn index(&self, x: u32, y: u32) -> usize {
        assert!(x < self.width && y < self.height, "pixel ({x}, {y}) outside a {}x{} image", self.width, self.height);
        y as usize * self.width as usize + x as usize
    }

    /// The pixel at (`x`, `y`).
    ///
    /// # Panics
    /// If (`x`, `y`) is outside the image.
    pub fn get_pixel(&self, x: u32, y: u32) -> &Rgb {
        &self.pixels[self.index(x, y)]
    }

    /// The pixel at (`x`, `y`), to change.
    ///
    /// # Panics
    /// If (`x`, `y`) is outside the image.
    pub fn get_pixel_mut(&mut self, x: u32, y: u32) -> &mut Rgb {
        let k = self.index(x, y);
        &mut self.pixels[k]
    }

    /// Sets the pixel at (`x`, `y`).
    ///
    /// # Panics
    /// If (`x`, `y`) is outside the image.
    pub fn put_pixel(&mut self, x: u32, y: u32, pixel: Rgb) {
        *self.get_pixel_mut(x, y) = pixel;
    }

    /// The pixels, row by row.
    pub fn pixels(&self) -> &[Rgb] {
        &self.pixels
    }

    /// Every pixel with its position: `(x, y, pixel)`, row by row.
    pub fn enumerate_pixels(&self) -> impl Iterator<Item = (u32, u32, &Rgb)> + '_ {
        let w = self.width.max(1);
        self.pixels.iter().enumerate().map(move |(k, p)| (k as u32 % w, k as u32 / w, p))
    }

    /// The pixels as bytes, `R G B` row by row (what PNG and textures take).
    pub fn to_bytes(&self) -> Vec<u8> {
        self.pixels.iter().flat_map(|p| p.0).collect()
    }

    /// Copies `other` in with its top-left corner at (`x`, `y`); what falls
    /// outside is clipped.
    pub fn replace(&mut self, other: &RgbImage, x: i64, y: i64) {
        for oy in 0..other.height {
            let ty = y + oy as i64;
            if ty < 0 || ty >= self.height as i64 {
                continue;
            }
            for ox in 0..other.width {
                let tx = x + ox as i64;
                if tx >= 0 && tx < self.width as i64 {
                    self.put_pixel(tx as u32, ty as u32, *other.get_pixel(ox, oy));
                }
            }
        }
    }

    /// The `width` x `height` rectangle from (`x`, `y`), clipped to the image.
    pub fn crop(&self, x: u32, y: u32, width: u32, height: u32) -> RgbImage {
        let x = x.min(self.width);
        let y = y.min(self.height);
        let (w, h) = (width.min(self.width - x), height.min(self.height - y));
        let mut out = RgbImage::new(w, h);
        for oy in 0..h {
            for ox in 0..w {
                out.put_pixel(ox, oy, *self.get_pixel(x + ox, y + oy));
            }
        }
        out
    }

    /// Encodes the image as PNG bytes.
    ///
    /// # Errors
    /// [`Error::Invalid`] if encoding fails (an empty image).
    pub fn png_bytes(&self) -> Result<Vec<u8>> {
        let bad = |e: png::EncodingError| Error::invalid("encoding PNG", e.to_string(), "report this bug");
        let mut out = Vec::new();
        let mut encoder = png::Encoder::new(&mut out, self.width, self.height);
        encoder.set_color(png::ColorType::Rgb);
        encoder.set_depth(png::BitDepth::Eight);
        let mut writer = encoder.write_header().map_err(bad)?;
        writer.write_image_data(&self.to_bytes()).map_err(bad)?;
        writer.finish().map_err(bad)?;
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn png_round_trips_the_pixels() {
        let mut img = RgbImage::from_pixel(5, 3, Rgb([10, 20, 30]));
        img.put_pixel(4, 2, Rgb([255, 0, 7]));
        img.put_pixel(0, 1, Rgb([1, 2, 3]));
        let bytes = img.png_bytes().unwrap();
        let mut reader = png::Decoder::new(std::io::Cursor::new(bytes)).read_info().unwrap();
        let mut buf = vec![0; reader.output_buffer_size().unwrap()];
        let info = reader.next_frame(&mut buf).unwrap();
        assert_eq!((info.width, info.height, info.color_type), (5, 3, png::ColorType::Rgb));
        assert_eq!(&buf[..info.buffer_size()], &img.to_bytes()[..]);
        assert_eq!(&buf[(2 * 5 + 4) * 3..(2 * 5 + 4) * 3 + 3], &[255, 0, 7]);
        assert_eq!(&buf[5 * 3..5 * 3 + 3], &[1, 2, 3]);
    }

    #[test]
    fn replace_and_crop_clip_at_the_edges() {
        let mut big = RgbImage::new(4, 4);
        let small = RgbImage::from_pixel(3, 3, Rgb([9, 9, 9]));
        big.replace(&small, 2, -1);
        let lit: Vec<(u32, u32)> =
            (0..4).flat_map(|y| (0..4).map(move |x| (x, y))).filter(|&(x, y)| big.get_pixel(x, y).0 == [9, 9, 9]).collect();
        assert_eq!(lit, vec![(2, 0), (3, 0), (2, 1), (3, 1)]);
        let c = big.crop(2, 1, 10, 10);
        assert_eq!((c.width(), c.height()), (2, 3));
        assert_eq!(c.get_pixel(0, 0).0, [9, 9, 9]);
        assert_eq!(c.get_pixel(0, 1).0, [0, 0, 0]);
    }
}
