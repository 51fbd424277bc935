//! Animated GIF of a run (`rbcflow run --animate SECONDS`): the same picture as the PNG
//! snapshots, a frame every so much simulated time, written as the run goes and renamed into
//! place at the end (`DIR/animation.gif`), so that a crash leaves no half-written file under
//! that name.
//!
//! Frames arrive as PNG bytes from [`crate::io::png::render_snapshot`]; each is decoded,
//! shrunk by a whole factor to at most [`MAX_WIDTH`] pixels across (a box average, so thin
//! cell outlines stay visible as a blend) and quantised to its own 256-colour palette
//! (NeuQuant, the `gif` crate's encoder). The GIF loops forever.

use std::fs::File;
use std::io::{self, BufWriter, Cursor};
use std::path::{Path, PathBuf};

/// The animation's file name inside a run directory.
pub const FILE_NAME: &str = "animation.gif";

/// Frames wider than this are shrunk by the smallest whole factor that fits.
pub const MAX_WIDTH: usize = 800;

/// The NeuQuant sampling factor (1 best, 30 fastest; 10 is the crate's suggestion).
const QUANT_SPEED: i32 = 10;

/// An animated GIF being written, frame by frame. Every frame takes the first one's size.
pub struct Animation {
    path: PathBuf,
    tmp: PathBuf,
    /// Hundredths of a second each frame shows.
    delay_cs: u16,
    encoder: Option<gif::Encoder<BufWriter<File>>>,
    /// The first frame's size (after shrinking); every frame must match it.
    size: (u16, u16),
    frames: usize,
}

fn other(e: impl std::fmt::Display) -> io::Error {
    io::Error::other(e.to_string())
}

/// An RGB image, row-major, 3 bytes a pixel.
struct Rgb {
    width: usize,
    height: usize,
    pixels: Vec<u8>,
}

/// Decode PNG bytes (RGB or RGBA, 8 bits) into RGB.
fn decode_png(bytes: &[u8]) -> io::Result<Rgb> {
    let mut dec = png::Decoder::new(Cursor::new(bytes));
    dec.set_transformations(png::Transformations::EXPAND | png::Transformations::STRIP_16);
    let mut reader = dec.read_info().map_err(other)?;
    let size = reader
        .output_buffer_size()
        .ok_or_else(|| other("PNG frame too large"))?;
    let mut buf = vec![0; size];
    let info = reader.next_frame(&mut buf).map_err(other)?;
    let (w, h) = (info.width as usize, info.height as usize);
    let channels = match info.color_type {
        png::ColorType::Rgb => 3,
        png::ColorType::Rgba => 4,
        png::ColorType::Grayscale => 1,
        png::ColorType::GrayscaleAlpha => 2,
        png::ColorType::Indexed => return Err(other("indexed PNG frame not expanded")),
    };
    let mut pixels = Vec::with_capacity(w * h * 3);
    for row in buf[..info.buffer_size()].chunks(info.line_size) {
        for px in row[..w * channels].chunks(channels) {
            match channels {
                1 | 2 => pixels.extend_from_slice(&[px[0], px[0], px[0]]),
                _ => pixels.extend_from_slice(&px[..3]),
            }
        }
    }
    Ok(Rgb {
        width: w,
        height: h,
        pixels,
    })
}

/// `img` shrunk by the whole factor `k` (a box average of each `k x k` block; a partial
/// block at the right or bottom edge is dropped).
fn shrink(img: &Rgb, k: usize) -> Rgb {
    if k <= 1 {
        return Rgb {
            width: img.width,
            height: img.height,
            pixels: img.pixels.clone(),
        };
    }
    let (w, h) = (img.width / k, img.height / k);
    let mut pixels = Vec::with_capacity(w * h * 3);
    for j in 0..h {
        for i in 0..w {
            let mut sum = [0u32; 3];
            for dj in 0..k {
                let row = (j * k + dj) * img.width;
                for di in 0..k {
                    let p = 3 * (row + i * k + di);
                    for (s, v) in sum.iter_mut().zip(&img.pixels[p..p + 3]) {
                        *s += u32::from(*v);
                    }
                }
            }
            let n = (k * k) as u32;
            pixels.extend(sum.iter().map(|s| ((s + n / 2) / n) as u8));
        }
    }
    Rgb {
        width: w,
        height: h,
        pixels,
    }
}

/// `img` on a white canvas of `w x h` pixels, from its top left corner (cropped where it is
/// larger).
fn fit(img: &Rgb, w: usize, h: usize) -> Rgb {
    if (img.width, img.height) == (w, h) {
        return Rgb {
            width: w,
            height: h,
            pixels: img.pixels.clone(),
        };
    }
    let mut pixels = vec![255u8; w * h * 3];
    let cols = w.min(img.width);
    for j in 0..h.min(img.height) {
        let src = 3 * j * img.width;
        pixels[3 * j * w..3 * (j * w + cols)].copy_from_slice(&img.pixels[src..src + 3 * cols]);
    }
    Rgb {
        width: w,
        height: h,
        pixels,
    }
}

impl Animation {
    /// An animation to be written to `path`, each frame shown for `delay_s` seconds (rounded
    /// to hundredths, at least one). Nothing is written until the first frame.
    pub fn new(path: &Path, delay_s: f64) -> Animation {
        let mut tmp = path.as_os_str().to_owned();
        tmp.push(".tmp");
        Animation {
            path: path.to_path_buf(),
            tmp: PathBuf::from(tmp),
            delay_cs: (delay_s * 100.0).round().clamp(1.0, f64::from(u16::MAX)) as u16,
            encoder: None,
            size: (0, 0),
            frames: 0,
        }
    }

    /// Frames added so far.
    pub fn frames(&self) -> usize {
        self.frames
    }

    /// Add a frame given as PNG bytes.
    pub fn push_png(&mut self, png_bytes: &[u8]) -> io::Result<()> {
        let img = decode_png(png_bytes)?;
        let k = img.width.div_ceil(MAX_WIDTH).max(1);
        let img = shrink(&img, k);
        let (w, h) = (
            u16::try_from(img.width).map_err(other)?,
            u16::try_from(img.height).map_err(other)?,
        );
        if self.encoder.is_none() {
            let file = BufWriter::new(File::create(&self.tmp)?);
            let mut enc = gif::Encoder::new(file, w, h, &[]).map_err(other)?;
            enc.set_repeat(gif::Repeat::Infinite).map_err(other)?;
            self.encoder = Some(enc);
            self.size = (w, h);
        }
        // The picture's layout follows its labels (the colour bar's ticks, say), so a frame
        // can come out a few pixels off the first: it is fitted to the first's size.
        let img = fit(&img, usize::from(self.size.0), usize::from(self.size.1));
        let (w, h) = self.size;
        let mut frame = gif::Frame::from_rgb_speed(w, h, &img.pixels, QUANT_SPEED);
        frame.delay = self.delay_cs;
        let enc = self.encoder.as_mut().expect("opened above");
        enc.write_frame(&frame).map_err(other)?;
        self.frames += 1;
        Ok(())
    }

    /// Finish the file and rename it into place; returns the number of frames. With no
    /// frame, nothing is written (and an older file of that name is removed).
    pub fn finish(self) -> io::Result<usize> {
        let Some(enc) = self.encoder else {
            match std::fs::remove_file(&self.path) {
                Err(e) if e.kind() != io::ErrorKind::NotFound => return Err(e),
                _ => return Ok(0),
            }
        };
        let mut file = enc.into_inner().map_err(other)?;
        io::Write::flush(&mut file)?;
        drop(file);
        std::fs::rename(&self.tmp, &self.path)?;
        Ok(self.frames)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn png_of(w: u32, h: u32, rgb: [u8; 3]) -> Vec<u8> {
        let mut out = Vec::new();
        {
            let mut enc = png::Encoder::new(&mut out, w, h);
            enc.set_color(png::ColorType::Rgb);
            enc.set_depth(png::BitDepth::Eight);
            let mut wr = enc.write_header().unwrap();
            let data: Vec<u8> = (0..w * h).flat_map(|_| rgb).collect();
            wr.write_image_data(&data).unwrap();
        }
        out
    }

    fn opts_rgba() -> gif::DecodeOptions {
        let mut opts = gif::DecodeOptions::new();
        opts.set_color_output(gif::ColorOutput::RGBA);
        opts
    }

    #[test]
    fn frames_are_shrunk_counted_and_renamed_into_place() {
        let dir = std::env::temp_dir().join(format!("rbcflow-anim-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join(FILE_NAME);
        let mut a = Animation::new(&path, 0.1);
        for c in [[255, 0, 0], [0, 255, 0], [0, 0, 255]] {
            a.push_png(&png_of(1700, 30, c)).unwrap();
        }
        assert!(
            !path.exists(),
            "written under its final name before the end"
        );
        assert_eq!(a.finish().unwrap(), 3);
        let mut dec = opts_rgba().read_info(File::open(&path).unwrap()).unwrap();
        // 1700 px shrinks by 3 to 566 x 10.
        assert_eq!((dec.width(), dec.height()), (566, 10));
        let mut n = 0;
        let mut first = None;
        while let Some(f) = dec.read_next_frame().unwrap() {
            assert_eq!(f.delay, 10);
            first.get_or_insert_with(|| f.buffer[..3].to_vec());
            n += 1;
        }
        assert_eq!(n, 3);
        let red = first.unwrap();
        assert!(red[0] > 240 && red[1] < 15 && red[2] < 15, "{red:?}");
        // A frame of another size is fitted to the first's: cropped, or padded with white.
        let mut b = Animation::new(&dir.join("b.gif"), 0.1);
        b.push_png(&png_of(10, 10, [0, 0, 0])).unwrap();
        b.push_png(&png_of(12, 8, [0, 0, 0])).unwrap();
        assert_eq!(b.finish().unwrap(), 2);
        let mut dec = opts_rgba()
            .read_info(File::open(dir.join("b.gif")).unwrap())
            .unwrap();
        assert_eq!((dec.width(), dec.height()), (10, 10));
        dec.read_next_frame().unwrap();
        let f = dec.read_next_frame().unwrap().unwrap();
        let px = |i: usize, j: usize| &f.buffer[4 * (j * 10 + i)..4 * (j * 10 + i) + 3];
        assert!(px(9, 7).iter().all(|&v| v < 15), "{:?}", px(9, 7));
        assert!(px(0, 9).iter().all(|&v| v > 240), "{:?}", px(0, 9));
        // No frame: no file.
        assert_eq!(Animation::new(&dir.join("c.gif"), 0.1).finish().unwrap(), 0);
        assert!(!dir.join("c.gif").exists());
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn shrinking_averages_blocks() {
        let img = Rgb {
            width: 4,
            height: 2,
            pixels: [[0, 0, 0], [255, 255, 255], [10, 20, 30], [10, 20, 30]]
                .repeat(2)
                .concat(),
        };
        let s = shrink(&img, 2);
        assert_eq!((s.width, s.height), (2, 1));
        assert_eq!(s.pixels, vec![128, 128, 128, 10, 20, 30]);
    }
}
