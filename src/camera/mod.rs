//! Image sources: stereo pairs from files and folders, loaded as 8-bit grayscale with every
//! conversion reported and every failure naming the file; live cameras through OpenCV in
//! [`live`] and GenICam cameras through Aravis in `genicam` (the `genicam` feature).

pub mod folder;
#[cfg(feature = "genicam")]
pub mod genicam;
pub mod live;
pub mod source;

pub use folder::{PairPaths, pairs_in_folder};

use image::{DynamicImage, GrayImage};
use std::path::{Path, PathBuf};

/// Errors of loading an image.
#[derive(Debug, thiserror::Error)]
pub enum ImageLoadError {
    /// The file could not be opened or read.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// What the operating system said.
        source: std::io::Error,
    },
    /// The file is not an image we can decode.
    #[error("{path}: cannot decode image: {message}")]
    Decode {
        /// The file.
        path: PathBuf,
        /// The decoder's message.
        message: String,
    },
    /// The two images of a pair differ in size.
    #[error(
        "{left} is {left_width}x{left_height} but {right} is {right_width}x{right_height}: a stereo pair must have one size"
    )]
    SizeMismatch {
        /// Left file.
        left: PathBuf,
        /// Left width.
        left_width: u32,
        /// Left height.
        left_height: u32,
        /// Right file.
        right: PathBuf,
        /// Right width.
        right_width: u32,
        /// Right height.
        right_height: u32,
    },
}

/// A loaded grayscale image and what had to be done to make it one.
#[derive(Debug, Clone)]
pub struct LoadedImage {
    /// The 8-bit grayscale pixels.
    pub image: GrayImage,
    /// Human-readable notes on conversions (colour to gray, 16 to 8 bit), empty if none.
    pub conversions: Vec<String>,
}

/// The largest width or height of an image that is read, px (the largest image side a rig may
/// have, `calib::MAX_IMAGE_SIDE_PX`).
pub const MAX_IMAGE_SIDE_PX: u32 = 10_000;
/// The most memory decoding one image may take, bytes: a 16-bit colour image of 8192 x 8192.
pub const MAX_DECODE_BYTES: u64 = 8192 * 8192 * 6;

/// Decodes an image file's bytes (any format `image` reads, guessed from the bytes) within
/// [`MAX_IMAGE_SIDE_PX`] and [`MAX_DECODE_BYTES`]: the size is checked from the header before
/// anything is decoded, and decoding allocates no more than such an image needs.
///
/// # Errors
/// The decoder's error; `image::ImageError::Limits` for an image over the limits.
pub fn decode_limited(bytes: Vec<u8>) -> Result<DynamicImage, image::ImageError> {
    let mut reader = image::ImageReader::new(std::io::Cursor::new(bytes)).with_guessed_format()?;
    let mut limits = image::Limits::default();
    limits.max_image_width = Some(MAX_IMAGE_SIDE_PX);
    limits.max_image_height = Some(MAX_IMAGE_SIDE_PX);
    limits.max_alloc = Some(MAX_DECODE_BYTES);
    reader.limits(limits);
    reader.decode()
}

/// Loads an image file as 8-bit grayscale. Colour images are converted to luma, 16-bit and
/// float images scaled to 8 bits; each conversion is reported in `conversions`.
///
/// # Errors
/// [`ImageLoadError`] naming the file.
pub fn load_gray(path: &Path) -> Result<LoadedImage, ImageLoadError> {
    let bytes = std::fs::read(path).map_err(|source| ImageLoadError::Io {
        path: path.to_owned(),
        source,
    })?;
    let decoded = decode_limited(bytes).map_err(|e| ImageLoadError::Decode {
        path: path.to_owned(),
        message: match e {
            image::ImageError::Limits(_) => format!(
                "larger than {MAX_IMAGE_SIDE_PX} x {MAX_IMAGE_SIDE_PX} px (or needs more than \
                 {} MiB to decode): not a camera image this workbench reads ({e})",
                MAX_DECODE_BYTES >> 20
            ),
            other => other.to_string(),
        },
    })?;
    let mut conversions = Vec::new();
    let name = path.display();
    let image = match decoded {
        DynamicImage::ImageLuma8(g) => g,
        DynamicImage::ImageLuma16(g) => {
            conversions.push(format!("{name}: 16-bit image scaled to 8 bits"));
            DynamicImage::ImageLuma16(g).to_luma8()
        }
        DynamicImage::ImageLumaA8(_) | DynamicImage::ImageLumaA16(_) => {
            conversions.push(format!("{name}: alpha channel dropped"));
            decoded.to_luma8()
        }
        other => {
            let color = other.color();
            let deep = color.bytes_per_pixel() / color.channel_count().max(1) > 1;
            conversions.push(format!(
                "{name}: {}colour image converted to grayscale",
                if deep { "16-bit or float " } else { "" }
            ));
            other.to_luma8()
        }
    };
    Ok(LoadedImage { image, conversions })
}

/// Loads a stereo pair and checks that both images have one size.
///
/// # Errors
/// [`ImageLoadError`] naming the file at fault.
pub fn load_pair(left: &Path, right: &Path) -> Result<(LoadedImage, LoadedImage), ImageLoadError> {
    let l = load_gray(left)?;
    let r = load_gray(right)?;
    if l.image.dimensions() != r.image.dimensions() {
        return Err(ImageLoadError::SizeMismatch {
            left: left.to_owned(),
            left_width: l.image.width(),
            left_height: l.image.height(),
            right: right.to_owned(),
            right_width: r.image.width(),
            right_height: r.image.height(),
        });
    }
    Ok((l, r))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn folders_of_pairs_in_both_layouts() {
        let dir = crate::fsutil::test_dir("pairs");
        let img = GrayImage::new(2, 2);
        for name in [
            "left01.jpg",
            "right01.jpg",
            "left02.png",
            "right02.png",
            "left03.png",
        ] {
            img.save(dir.join(name)).unwrap();
        }
        std::fs::create_dir_all(dir.join("scene-b")).unwrap();
        img.save(dir.join("scene-b/left.png")).unwrap();
        img.save(dir.join("scene-b/right.png")).unwrap();
        let pairs = pairs_in_folder(&dir).unwrap();
        let names: Vec<&str> = pairs.iter().map(|p| p.name.as_str()).collect();
        assert_eq!(names, ["01", "02", "scene-b"]); // left03 has no partner
        assert!(pairs[0].right.ends_with("right01.jpg"));
        let one = pairs_in_folder(&dir.join("scene-b")).unwrap();
        assert_eq!(one.len(), 1);
        assert!(pairs_in_folder(&dir.join("nope")).is_err());
    }

    #[test]
    fn loads_and_reports_conversions() {
        let dir = crate::fsutil::test_dir("camera");
        let gray = dir.join("g.png");
        GrayImage::from_pixel(8, 6, image::Luma([7]))
            .save(&gray)
            .unwrap();
        let loaded = load_gray(&gray).unwrap();
        assert!(loaded.conversions.is_empty());
        assert_eq!(loaded.image.dimensions(), (8, 6));

        let rgb = dir.join("c.png");
        image::RgbImage::from_pixel(8, 6, image::Rgb([200, 10, 10]))
            .save(&rgb)
            .unwrap();
        let loaded = load_gray(&rgb).unwrap();
        assert!(
            loaded.conversions[0].contains("colour image converted"),
            "{:?}",
            loaded.conversions
        );

        let deep = dir.join("d.png");
        image::ImageBuffer::<image::Luma<u16>, Vec<u16>>::from_pixel(8, 6, image::Luma([65535]))
            .save(&deep)
            .unwrap();
        let loaded = load_gray(&deep).unwrap();
        assert_eq!(loaded.image.get_pixel(0, 0).0[0], 255);
        assert!(loaded.conversions[0].contains("16-bit"));

        let small = dir.join("s.png");
        GrayImage::new(4, 4).save(&small).unwrap();
        let msg = load_pair(&gray, &small).unwrap_err().to_string();
        assert!(
            msg.contains("8x6") && msg.contains("4x4") && msg.contains("s.png"),
            "{msg}"
        );

        let junk = dir.join("junk.png");
        std::fs::write(&junk, b"not an image").unwrap();
        let msg = load_gray(&junk).unwrap_err().to_string();
        assert!(
            msg.contains("junk.png") && msg.contains("cannot decode"),
            "{msg}"
        );
        let msg = load_gray(&dir.join("missing.png")).unwrap_err().to_string();
        assert!(msg.contains("missing.png"), "{msg}");
    }

    #[test]
    fn an_image_larger_than_any_camera_gives_is_refused_before_decoding() {
        let dir = crate::fsutil::test_dir("camera-limits");
        let path = dir.join("huge.png");
        // A 12000 x 1 image: small on disk, too wide for any rig.
        let wide = image::GrayImage::new(12_000, 1);
        wide.save(&path).unwrap();
        let err = load_gray(&path).unwrap_err().to_string();
        assert!(err.contains("huge.png") && err.contains("10000"), "{err}");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
