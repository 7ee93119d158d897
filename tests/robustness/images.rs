//! Images: `camera::load_gray` on random bytes, truncated and corrupted PNG and JPEG files,
//! and headers claiming a huge size.

use crate::{assert_memory_bounded, config, fresh, scratch, side, within};
use coilpick::camera::{MAX_IMAGE_SIDE_PX, load_gray};
use image::{GrayImage, Luma};
use proptest::prelude::*;
use proptest::sample::Index;
use std::path::{Path, PathBuf};
use std::sync::LazyLock;
use std::time::{Duration, Instant};

fn encode(image: &image::DynamicImage, format: image::ImageFormat) -> Vec<u8> {
    let mut bytes = Vec::new();
    image
        .write_to(&mut std::io::Cursor::new(&mut bytes), format)
        .unwrap();
    bytes
}

/// A small gray gradient with a few bright dots.
fn sample_gray(w: u32, h: u32) -> GrayImage {
    GrayImage::from_fn(w, h, |x, y| {
        let v = (x * 7 + y * 13) % 200;
        Luma([if (x * y) % 17 == 3 { 255 } else { v as u8 }])
    })
}

static PNG_GRAY: LazyLock<Vec<u8>> = LazyLock::new(|| {
    encode(
        &image::DynamicImage::ImageLuma8(sample_gray(37, 23)),
        image::ImageFormat::Png,
    )
});

static PNG_RGB16: LazyLock<Vec<u8>> = LazyLock::new(|| {
    let img = image::ImageBuffer::<image::Rgb<u16>, Vec<u16>>::from_fn(19, 11, |x, y| {
        image::Rgb([(x * 3000) as u16, (y * 5000) as u16, 777])
    });
    encode(
        &image::DynamicImage::ImageRgb16(img),
        image::ImageFormat::Png,
    )
});

static JPEG_GRAY: LazyLock<Vec<u8>> = LazyLock::new(|| {
    encode(
        &image::DynamicImage::ImageLuma8(sample_gray(40, 24)),
        image::ImageFormat::Jpeg,
    )
});

/// A real camera JPEG from OpenCV's stereo sample (640x480).
static JPEG_CAMERA: LazyLock<Vec<u8>> = LazyLock::new(|| {
    std::fs::read(
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("tests/data/opencv-stereo-chessboard/left01.jpg"),
    )
    .unwrap()
});

/// CRC-32 of PNG chunks (ISO 3309, reflected 0xEDB88320).
fn crc32(parts: &[&[u8]]) -> u32 {
    let mut crc = 0xFFFF_FFFFu32;
    for part in parts {
        for &b in *part {
            crc ^= u32::from(b);
            for _ in 0..8 {
                crc = if crc & 1 != 0 {
                    (crc >> 1) ^ 0xEDB8_8320
                } else {
                    crc >> 1
                };
            }
        }
    }
    !crc
}

/// The offset just after the last IDAT chunk's CRC: a PNG cut before it lacks image data.
fn end_of_image_data(png: &[u8]) -> usize {
    let mut at = 8;
    let mut end = 0;
    while at + 12 <= png.len() {
        let len = u32::from_be_bytes(png[at..at + 4].try_into().unwrap()) as usize;
        let kind = &png[at + 4..at + 8];
        let next = at + 12 + len;
        if kind == b"IDAT" {
            end = next;
        }
        at = next;
    }
    assert!(end > 0, "the sample PNG has image data");
    end
}

/// `png` with its IHDR claiming `width` x `height`, `bit_depth` and `color_type` (CRC fixed).
fn png_with_header(png: &[u8], width: u32, height: u32, bit_depth: u8, color_type: u8) -> Vec<u8> {
    let mut out = png.to_vec();
    assert_eq!(&out[12..16], b"IHDR");
    out[16..20].copy_from_slice(&width.to_be_bytes());
    out[20..24].copy_from_slice(&height.to_be_bytes());
    out[24] = bit_depth;
    out[25] = color_type;
    let crc = crc32(&[&out[12..29]]);
    out[29..33].copy_from_slice(&crc.to_be_bytes());
    out
}

/// `jpeg` with its start-of-frame claiming `width` x `height`.
fn jpeg_with_size(jpeg: &[u8], width: u16, height: u16) -> Vec<u8> {
    let mut out = jpeg.to_vec();
    let sof = (2..out.len() - 9)
        .find(|&i| out[i] == 0xFF && matches!(out[i + 1], 0xC0..=0xC2))
        .expect("a start-of-frame marker");
    // FF Cn, length (2), precision (1), height (2), width (2).
    out[sof + 5..sof + 7].copy_from_slice(&height.to_be_bytes());
    out[sof + 7..sof + 9].copy_from_slice(&width.to_be_bytes());
    out
}

/// Decoding one file must end within this, and fast enough for a camera loop.
const LOAD_LIMIT: Duration = Duration::from_secs(20);

/// `load_gray` on `bytes` written to a fresh file: the result, the file.
fn load_bytes(
    dir: &Path,
    bytes: &[u8],
    ext: &str,
) -> (Result<coilpick::camera::LoadedImage, String>, PathBuf) {
    let path = fresh(dir, "img", ext);
    std::fs::write(&path, bytes).unwrap();
    let p = path.clone();
    let result = within("load_gray", LOAD_LIMIT, move || {
        load_gray(&p).map_err(|e| e.to_string())
    });
    let _ = std::fs::remove_file(&path);
    if let Err(message) = &result {
        assert!(
            message.starts_with(&path.display().to_string()),
            "error does not name the file: {message}"
        );
    }
    if let Ok(loaded) = &result {
        let (w, h) = loaded.image.dimensions();
        assert!(w <= MAX_IMAGE_SIDE_PX && h <= MAX_IMAGE_SIDE_PX, "{w}x{h}");
        assert_eq!(loaded.image.as_raw().len(), w as usize * h as usize);
    }
    assert_memory_bounded();
    (result, path)
}

static IMAGE_DIR: LazyLock<PathBuf> = LazyLock::new(|| scratch("images"));

proptest! {
    #![proptest_config(config(64))]

    /// Random bytes are not an image: an error naming the file, also behind a PNG or JPEG
    /// signature (where a lenient decoder may still make a picture of them).
    #[test]
    fn image_random_bytes_are_refused(
        body in prop::collection::vec(any::<u8>(), 0..4096),
        magic in prop_oneof![
            Just(&b""[..]),
            Just(&b"\x89PNG\r\n\x1a\n"[..]),
            Just(&b"\xFF\xD8\xFF"[..]),
        ],
    ) {
        let mut bytes = magic.to_vec();
        bytes.extend_from_slice(&body);
        let (result, _) = load_bytes(&IMAGE_DIR, &bytes, "png");
        if magic != b"\xFF\xD8\xFF" {
            let message = result.expect_err("random bytes decoded as an image");
            prop_assert!(message.contains("cannot decode"), "{}", message);
        }
    }

    /// A PNG cut before the end of its image data is refused; cut later (in IEND) it may load.
    #[test]
    fn image_truncated_png_is_refused(
        which in 0usize..2,
        cut in any::<Index>(),
    ) {
        let png: &[u8] = if which == 0 { &PNG_GRAY } else { &PNG_RGB16 };
        let at = cut.index(png.len());
        let (result, _) = load_bytes(&IMAGE_DIR, &png[..at], "png");
        if at < end_of_image_data(png) {
            let message = result.expect_err("a truncated PNG decoded");
            prop_assert!(message.contains("cannot decode"), "{}", message);
        }
    }

    /// Bytes of a PNG or JPEG overwritten at random offsets: never a panic; a picture that
    /// still decodes has the size its header gave.
    #[test]
    fn image_corrupted_bytes_do_not_panic(
        which in 0usize..4,
        edits in prop::collection::vec((any::<Index>(), any::<u8>()), 1..12),
        cut in prop::option::of(any::<Index>()),
    ) {
        let (original, ext, size): (&[u8], &str, Option<(u32, u32)>) = match which {
            0 => (&PNG_GRAY, "png", None),
            1 => (&PNG_RGB16, "png", None),
            2 => (&JPEG_GRAY, "jpg", Some((40, 24))),
            _ => (&JPEG_CAMERA, "jpg", Some((640, 480))),
        };
        let mut bytes = original.to_vec();
        for (i, b) in &edits {
            let k = i.index(bytes.len());
            bytes[k] = *b;
        }
        if let Some(c) = cut {
            bytes.truncate(c.index(bytes.len()).max(1));
        }
        let (result, _) = load_bytes(&IMAGE_DIR, &bytes, ext);
        // A JPEG whose header bytes survived keeps its size (a lenient decoder fills the rest).
        if let (Ok(loaded), Some(size)) = (&result, size)
            && bytes.len() > 200
            && edits.iter().all(|(i, _)| i.index(original.len()) > 200)
        {
            prop_assert_eq!(loaded.image.dimensions(), size);
        }
    }

    /// A PNG header claiming a huge image is refused before decoding (no huge allocation, no
    /// long wait); the error says what the limit is.
    #[test]
    fn image_png_claiming_a_huge_size_is_refused(
        width in side(),
        height in side(),
        format in prop::sample::select(vec![(8u8, 0u8), (16, 0), (8, 2), (16, 2), (8, 4), (16, 4), (8, 6), (16, 6)]),
    ) {
        let (bit_depth, color_type) = format;
        let bytes = png_with_header(&PNG_GRAY, width, height, bit_depth, color_type);
        let channels: u64 = match color_type { 0 => 1, 2 => 3, 4 => 2, _ => 4 };
        let decoded_bytes = u64::from(width).saturating_mul(u64::from(height)).saturating_mul(channels * u64::from(bit_depth / 8));
        let t = Instant::now();
        let (result, _) = load_bytes(&IMAGE_DIR, &bytes, "png");
        prop_assert!(t.elapsed() < Duration::from_secs(5), "{:?} for {}x{}", t.elapsed(), width, height);
        let too_large = width > MAX_IMAGE_SIDE_PX
            || height > MAX_IMAGE_SIDE_PX
            || decoded_bytes > coilpick::camera::MAX_DECODE_BYTES;
        if too_large && width > 0 && height > 0 && width <= 0x7FFF_FFFF && height <= 0x7FFF_FFFF {
            let message = result.expect_err("an image over the limits decoded");
            prop_assert!(message.contains("larger than"), "{}", message);
        } else {
            // The sample's 23 rows of 1 + 37 bytes cannot fill an image that needs more.
            let row = 1 + (u64::from(width) * channels * u64::from(bit_depth)).div_ceil(8);
            if u64::from(height).saturating_mul(row) > 23 * (1 + 37) {
                let message = result.expect_err("pixels of another header decoded");
                prop_assert!(message.contains("cannot decode"), "{}", message);
            }
        }
    }

    /// The same for a JPEG's start of frame (sides up to 65535).
    #[test]
    fn image_jpeg_claiming_a_huge_size_is_refused(
        width in prop_oneof![Just(0u16), Just(1), Just(10_000), Just(10_001), Just(65_535), any::<u16>()],
        height in prop_oneof![Just(0u16), Just(1), Just(10_000), Just(10_001), Just(65_535), any::<u16>()],
    ) {
        let bytes = jpeg_with_size(&JPEG_GRAY, width, height);
        let t = Instant::now();
        let (result, _) = load_bytes(&IMAGE_DIR, &bytes, "jpg");
        prop_assert!(t.elapsed() < Duration::from_secs(10), "{:?} for {}x{}", t.elapsed(), width, height);
        let too_large = u32::from(width) > MAX_IMAGE_SIDE_PX || u32::from(height) > MAX_IMAGE_SIDE_PX;
        if too_large && width > 0 && height > 0 {
            let message = result.expect_err("a JPEG over the limits decoded");
            prop_assert!(message.contains("larger than"), "{}", message);
        }
    }
}
