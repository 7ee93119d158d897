//! Stage 2: binarization of a rectified grayscale image (paper Sec. II-A, Fig. 1(b)).

use super::VisionError;
use crate::params::{Check, FieldError};
use image::GrayImage;
use opencv::core::Mat;
use serde::{Deserialize, Serialize};

/// How the binarization threshold is chosen.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ThresholdMode {
    /// Use `BinarizeConfig::threshold` as it is.
    Fixed,
    /// Scale with the exposure: a fraction of the gray level at a high percentile, so a darker
    /// or brighter exposure moves the threshold with the highlights.
    Auto,
}

/// Settings of the binarization stage.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BinarizeConfig {
    /// Fixed or automatic threshold.
    pub mode: ThresholdMode,
    /// Gray level; pixels brighter than this are highlight pixels (fixed mode).
    pub threshold: u8,
    /// Percentile (0-100) of the image's gray levels that the automatic mode measures; it should
    /// fall inside the highlights (highlights cover well under 1 % of a pile image).
    pub auto_percentile: f64,
    /// Share (0-1) of the gray level at `auto_percentile` used as the threshold.
    pub auto_fraction: f64,
    /// The automatic threshold never goes below this gray level, so a scene without highlights
    /// does not binarize its noise.
    pub auto_min_threshold: u8,
}

impl Default for BinarizeConfig {
    fn default() -> Self {
        Self {
            mode: ThresholdMode::Fixed,
            threshold: 200,
            auto_percentile: 99.95,
            auto_fraction: 0.75,
            auto_min_threshold: 80,
        }
    }
}

impl BinarizeConfig {
    /// Checks the values.
    ///
    /// # Errors
    /// The first field with a bad value.
    pub fn validate(&self) -> Result<(), FieldError> {
        Check::range("auto_percentile", self.auto_percentile, 50.0, 100.0)?;
        Check::range("auto_fraction", self.auto_fraction, 0.05, 1.0)?;
        Ok(())
    }

    /// The threshold this configuration gives for `image`.
    #[must_use]
    pub fn threshold_for(&self, image: &GrayImage) -> u8 {
        match self.mode {
            ThresholdMode::Fixed => self.threshold,
            ThresholdMode::Auto => {
                let level = percentile_level(image, self.auto_percentile);
                let t = (f64::from(level) * self.auto_fraction).round();
                let t = t.clamp(0.0, 254.0) as u8;
                t.max(self.auto_min_threshold)
            }
        }
    }
}

/// The gray level below or at which `percentile` percent of the pixels lie, from a histogram
/// of every second pixel of every second row (enough samples, a quarter of the work).
fn percentile_level(image: &GrayImage, percentile: f64) -> u8 {
    let mut histogram = [0u64; 256];
    let width = image.width() as usize;
    let mut total = 0u64;
    for row in image.as_raw().chunks_exact(width.max(1)).step_by(2) {
        for &v in row.iter().step_by(2) {
            histogram[usize::from(v)] += 1;
            total += 1;
        }
    }
    let wanted = (percentile / 100.0 * total as f64).ceil() as u64;
    let mut seen = 0u64;
    for (level, &count) in histogram.iter().enumerate() {
        seen += count;
        if seen >= wanted {
            return u8::try_from(level).unwrap_or(u8::MAX);
        }
    }
    u8::MAX
}

/// Binarizes `image`: 255 where the gray level is above the threshold, 0 elsewhere.
/// Returns the binary image and the threshold used.
///
/// # Errors
/// [`VisionError::OpenCv`] if OpenCV's `threshold` fails.
pub fn binarize(
    image: &GrayImage,
    config: &BinarizeConfig,
) -> Result<(GrayImage, u8), VisionError> {
    let threshold = config.threshold_for(image);
    let src = crate::cv::gray_as_mat(image).map_err(VisionError::opencv("wrapping the image"))?;
    let mut dst = Mat::default();
    opencv::imgproc::threshold(
        &src,
        &mut dst,
        f64::from(threshold),
        255.0,
        opencv::imgproc::THRESH_BINARY,
    )
    .map_err(VisionError::opencv("thresholding"))?;
    let binary =
        crate::cv::mat_to_gray(&dst).map_err(VisionError::opencv("reading the binary image"))?;
    Ok((binary, threshold))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scene(gain: f64) -> GrayImage {
        // Dark background with a few bright spots (0.2 % of pixels).
        GrayImage::from_fn(200, 100, |x, y| {
            let v = if (x % 50 < 4) && (y % 50 < 5) {
                240.0
            } else {
                40.0 + f64::from((x * 7 + y * 3) % 11)
            };
            image::Luma([(v * gain).min(255.0) as u8])
        })
    }

    #[test]
    fn fixed_threshold_separates_bright_pixels() {
        let (binary, t) = binarize(&scene(1.0), &BinarizeConfig::default()).unwrap();
        assert_eq!(t, 200);
        assert_eq!(binary.get_pixel(1, 1).0[0], 255);
        assert_eq!(binary.get_pixel(10, 10).0[0], 0);
        let lit = binary.pixels().filter(|p| p.0[0] == 255).count();
        assert_eq!(lit, 4 * 4 * 5 * 2);
    }

    #[test]
    fn auto_threshold_follows_exposure() {
        let config = BinarizeConfig {
            mode: ThresholdMode::Auto,
            auto_percentile: 99.5,
            ..BinarizeConfig::default()
        };
        let bright = config.threshold_for(&scene(1.0));
        let dark = config.threshold_for(&scene(0.6));
        assert!(bright > dark, "{bright} vs {dark}");
        for gain in [0.6, 1.0] {
            let (binary, _) = binarize(&scene(gain), &config).unwrap();
            let lit = binary.pixels().filter(|p| p.0[0] == 255).count();
            assert_eq!(lit, 160, "gain {gain}");
        }
        // An empty scene stays empty.
        let flat = GrayImage::from_pixel(100, 100, image::Luma([30]));
        let (binary, t) = binarize(&flat, &config).unwrap();
        assert_eq!(t, 80);
        assert!(binary.pixels().all(|p| p.0[0] == 0));
    }
}
