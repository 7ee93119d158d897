//! Stage 2: binarization of a rectified grayscale image (paper Sec. II-A, Fig. 1(b)).

use super::VisionError;
use crate::config::{Check, FieldError};
use image::GrayImage;
use opencv::core::{Mat, MatTraitConstManual};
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
    /// Hysteresis: a pixel up to this many gray levels below the threshold is a highlight pixel
    /// too when it is connected (8-neighbourhood) to one above the threshold, so a highlight
    /// whose brightness straddles the threshold (an end-face ring) stays in one piece while dim
    /// pixels on their own stay dark; 0 turns it off.
    pub hysteresis_levels: u8,
    /// Hysteresis grows only components that reach this area, px (an end-face ring): a
    /// smaller one (a side highlight) keeps the shape the threshold gave it, so its centroid
    /// and size, and the parallax correction fitted to them, do not change; 0 grows every one.
    pub hysteresis_min_area_px: f64,
}

impl Default for BinarizeConfig {
    fn default() -> Self {
        Self {
            mode: ThresholdMode::Fixed,
            threshold: 200,
            auto_percentile: 99.95,
            auto_fraction: 0.75,
            auto_min_threshold: 80,
            hysteresis_levels: 0,
            hysteresis_min_area_px: 0.0,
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
        Check::range(
            "hysteresis_min_area_px",
            self.hysteresis_min_area_px,
            0.0,
            1.0e7,
        )?;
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

/// Binarizes `image`: 255 where the gray level is above the threshold (or, with hysteresis,
/// above the lower level and connected to a pixel above the threshold), 0 elsewhere.
/// Returns the binary image and the threshold used.
///
/// # Errors
/// [`VisionError::OpenCv`] if an OpenCV call fails.
pub fn binarize(
    image: &GrayImage,
    config: &BinarizeConfig,
) -> Result<(GrayImage, u8), VisionError> {
    let threshold = config.threshold_for(image);
    let low = threshold.saturating_sub(config.hysteresis_levels);
    let src = crate::cv::gray_as_mat(image).map_err(VisionError::opencv("wrapping the image"))?;
    let mut dst = Mat::default();
    opencv::imgproc::threshold(
        &src,
        &mut dst,
        f64::from(low),
        255.0,
        opencv::imgproc::THRESH_BINARY,
    )
    .map_err(VisionError::opencv("thresholding"))?;
    let mut binary =
        crate::cv::mat_to_gray(&dst).map_err(VisionError::opencv("reading the binary image"))?;
    if low < threshold {
        keep_seeded(
            &dst,
            image,
            threshold,
            config.hysteresis_min_area_px,
            &mut binary,
        )?;
    }
    Ok((binary, threshold))
}

/// Clears the components of `low_mask` (also held as `binary`) that have no pixel of `image`
/// above `threshold`, and in those smaller than `min_area_px` the pixels not above it.
fn keep_seeded(
    low_mask: &Mat,
    image: &GrayImage,
    threshold: u8,
    min_area_px: f64,
    binary: &mut GrayImage,
) -> Result<(), VisionError> {
    let mut labels = Mat::default();
    let count =
        opencv::imgproc::connected_components(low_mask, &mut labels, 8, opencv::core::CV_32S)
            .map_err(VisionError::opencv("labelling the hysteresis mask"))?;
    let labels = labels
        .data_typed::<i32>()
        .map_err(VisionError::opencv("reading the hysteresis labels"))?;
    let count = usize::try_from(count).unwrap_or(0).max(1);
    let mut seeded = vec![false; count];
    let mut area = vec![0usize; count];
    // Highlights cover well under 1 % of the image: the dark pixels (label 0) are skipped.
    let lit = |(&pixel, &label): (&u8, &i32)| (pixel != 0).then(|| usize::try_from(label).ok())?;
    for (l, &gray) in binary.iter().zip(labels).map(lit).zip(image.as_raw()) {
        if let Some(l) = l.filter(|&l| l < count) {
            area[l] += 1;
            seeded[l] |= gray > threshold;
        }
    }
    // Per component: cleared, kept where above the threshold, or kept whole (grown).
    let grown: Vec<bool> = area.iter().map(|&a| a as f64 >= min_area_px).collect();
    for ((pixel, &label), &gray) in binary.iter_mut().zip(labels).zip(image.as_raw()) {
        if *pixel == 0 {
            continue;
        }
        let keep = usize::try_from(label)
            .ok()
            .filter(|&l| l < count)
            .is_some_and(|l| seeded[l] && (grown[l] || gray > threshold));
        if !keep {
            *pixel = 0;
        }
    }
    Ok(())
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

    #[test]
    fn hysteresis_joins_a_straddling_highlight_and_leaves_lone_dim_pixels_dark() {
        // A ring-like bar whose gray level alternates above and just below the threshold,
        // and a separate dim blob that never reaches it.
        let image = GrayImage::from_fn(60, 20, |x, y| {
            let v = if (5..9).contains(&y) && (5..45).contains(&x) {
                if (x / 5) % 2 == 0 { 210 } else { 192 }
            } else if (12..16).contains(&y) && (50..56).contains(&x) {
                195
            } else {
                40
            };
            image::Luma([v])
        });
        let components = |binary: &GrayImage| {
            let mat = crate::cv::gray_as_mat(binary).unwrap();
            let mut labels = Mat::default();
            opencv::imgproc::connected_components(&mat, &mut labels, 8, opencv::core::CV_32S)
                .unwrap()
                - 1
        };
        let plain = binarize(&image, &BinarizeConfig::default()).unwrap().0;
        assert_eq!(
            components(&plain),
            4,
            "the bar falls apart without hysteresis"
        );
        let config = BinarizeConfig {
            hysteresis_levels: 12,
            ..BinarizeConfig::default()
        };
        let (joined, t) = binarize(&image, &config).unwrap();
        assert_eq!(t, 200);
        assert_eq!(components(&joined), 1, "the bar is one highlight");
        assert_eq!(
            joined.get_pixel(17, 6).0[0],
            255,
            "a dim part of the bar joins"
        );
        assert_eq!(
            joined.get_pixel(52, 13).0[0],
            0,
            "the lone dim blob stays dark"
        );
        // Too small a margin does not reach the dim parts.
        let narrow = BinarizeConfig {
            hysteresis_levels: 5,
            ..BinarizeConfig::default()
        };
        assert_eq!(components(&binarize(&image, &narrow).unwrap().0), 4);
        // Growth kept only for components of an end face's size: the bar grown covers 160 px,
        // so it joins under a 150 px floor and keeps the threshold's shape under 200 px.
        let floor = |min_area_px: f64| BinarizeConfig {
            hysteresis_min_area_px: min_area_px,
            ..config.clone()
        };
        assert_eq!(components(&binarize(&image, &floor(150.0)).unwrap().0), 1);
        let small = binarize(&image, &floor(200.0)).unwrap().0;
        assert_eq!(
            small, plain,
            "a small highlight is as the threshold made it"
        );
    }
}
