//! Stage 3: highlights — connected components of the binary image, their moments, the grouping
//! parameters of equations (1)-(3), and the side / end-face classification (paper Sec. II-A).

use super::VisionError;
use crate::config::{Check, FieldError};
use image::GrayImage;
use opencv::core::Mat;
use opencv::prelude::*;
use serde::{Deserialize, Serialize};

/// Settings of highlight extraction and classification.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct HighlightConfig {
    /// Components smaller than this (pixels) are noise and ignored.
    pub min_area_px: f64,
    /// Largest area (pixels) of a side highlight.
    pub max_side_area_px: f64,
    /// Smallest area (pixels, before filling) of an end-face highlight.
    pub min_end_face_area_px: f64,
    /// Largest area (pixels) of an end-face highlight; bigger blobs (halation) are rejected.
    pub max_end_face_area_px: f64,
    /// Pixel connectivity of components: 4 or 8.
    pub connectivity: u8,
    /// Fill the holes of end-face highlights (the paper "daubs their insides with white")
    /// before measuring and fitting them.
    pub fill_end_faces: bool,
    /// Beyond the paper: place each side highlight at the centroid of its pixels weighted by
    /// how far each is above the threshold (`gray - threshold + 1`, at least 1), not at the
    /// binary region's. Pixels near the threshold flip in and out with sensor noise and move a
    /// binary centroid by tenths of a pixel, which is a millimetre of depth at a metre;
    /// weighting them least puts the centroid on the specular lobe. Area, axis and curvature
    /// stay those of the binary region.
    pub weighted_centroid: bool,
    /// The most side highlights an image may have to be grouped: more is no pile of springs
    /// under the light (a texture, a saturated scene, noise) and the image is not grouped,
    /// with a note in the detections. This bounds the time grouping and stereo take.
    pub max_side_highlights: usize,
}

/// The largest `max_side_highlights` accepted.
pub const MAX_SIDE_HIGHLIGHTS_CAP: usize = 20_000;

impl Default for HighlightConfig {
    fn default() -> Self {
        Self {
            min_area_px: 6.0,
            max_side_area_px: 700.0,
            min_end_face_area_px: 700.0,
            max_end_face_area_px: 30_000.0,
            connectivity: 8,
            fill_end_faces: true,
            weighted_centroid: false,
            max_side_highlights: 3000,
        }
    }
}

impl HighlightConfig {
    /// Checks the values.
    ///
    /// # Errors
    /// The first field with a bad value.
    pub fn validate(&self) -> Result<(), FieldError> {
        Check::non_negative("min_area_px", self.min_area_px)?;
        Check::positive("max_side_area_px", self.max_side_area_px)?;
        Check::ordered(
            "min_area_px",
            self.min_area_px,
            "max_side_area_px",
            self.max_side_area_px,
        )?;
        Check::positive("min_end_face_area_px", self.min_end_face_area_px)?;
        Check::positive("max_end_face_area_px", self.max_end_face_area_px)?;
        Check::ordered(
            "min_end_face_area_px",
            self.min_end_face_area_px,
            "max_end_face_area_px",
            self.max_end_face_area_px,
        )?;
        if !(1..=MAX_SIDE_HIGHLIGHTS_CAP).contains(&self.max_side_highlights) {
            return Err(FieldError {
                field: "max_side_highlights".to_owned(),
                problem: format!(
                    "must lie between 1 and {MAX_SIDE_HIGHLIGHTS_CAP}, got {}",
                    self.max_side_highlights
                ),
            });
        }
        if self.connectivity != 4 && self.connectivity != 8 {
            return Err(FieldError {
                field: "connectivity".to_owned(),
                problem: format!("must be 4 or 8, got {}", self.connectivity),
            });
        }
        Ok(())
    }
}

/// What a highlight was classified as.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum HighlightClass {
    /// A highlight on the side of the wire (small, elongated).
    Side,
    /// A highlight of a ground end face (large, ring-shaped).
    EndFace,
    /// Smaller than `min_area_px`.
    TooSmall,
    /// Between the side and end-face area ranges.
    BetweenClasses,
    /// Larger than `max_end_face_area_px` (halation, reflections of the box).
    TooLarge,
}

/// Central moments of a region up to third order, about its centroid.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct CentralMoments {
    /// Area, `m00`.
    pub m00: f64,
    /// `mu20`.
    pub mu20: f64,
    /// `mu11`.
    pub mu11: f64,
    /// `mu02`.
    pub mu02: f64,
    /// `mu30`.
    pub mu30: f64,
    /// `mu21`.
    pub mu21: f64,
    /// `mu12`.
    pub mu12: f64,
    /// `mu03`.
    pub mu03: f64,
}

impl CentralMoments {
    /// Direction of the long axis, equation (2): `atan2(2 mu11, mu20 - mu02) / 2`, in radians,
    /// in `(-pi/2, pi/2]`, measured from the image x axis toward the image y axis (down).
    #[must_use]
    pub fn long_axis_rad(&self) -> f64 {
        (2.0 * self.mu11).atan2(self.mu20 - self.mu02) / 2.0
    }

    /// Magnitude of the curve, equation (3): `mu'21 / (mu'20 sqrt(mu'02))` with the moments
    /// taken in axes rotated to the long axis. Zero for a region without width.
    #[must_use]
    pub fn curvature(&self) -> f64 {
        let a = self.long_axis_rad();
        let (s, c) = a.sin_cos();
        let mu20r = c * c * self.mu20 + 2.0 * c * s * self.mu11 + s * s * self.mu02;
        let mu02r = s * s * self.mu20 - 2.0 * c * s * self.mu11 + c * c * self.mu02;
        let mu21r = -c * c * s * self.mu30
            + (c * c * c - 2.0 * c * s * s) * self.mu21
            + (2.0 * c * c * s - s * s * s) * self.mu12
            + c * s * s * self.mu03;
        let denominator = mu20r * mu02r.max(0.0).sqrt();
        if denominator > 1e-9 {
            mu21r / denominator
        } else {
            0.0
        }
    }

    /// Full lengths of the axes of the ellipse with the same second moments (major, minor), px.
    #[must_use]
    pub fn axis_lengths_px(&self) -> (f64, f64) {
        if self.m00 <= 0.0 {
            return (0.0, 0.0);
        }
        let a = self.mu20 / self.m00;
        let b = self.mu11 / self.m00;
        let c = self.mu02 / self.m00;
        let mean = 0.5 * (a + c);
        let spread = (0.25 * (a - c) * (a - c) + b * b).sqrt();
        (
            4.0 * (mean + spread).max(0.0).sqrt(),
            4.0 * (mean - spread).max(0.0).sqrt(),
        )
    }
}

/// Accumulates raw moments in local coordinates and converts them to central moments.
#[derive(Debug, Default, Clone, Copy)]
struct RawMoments {
    m: [f64; 10], // m00 m10 m01 m20 m11 m02 m30 m21 m12 m03
}

impl RawMoments {
    #[inline]
    fn add(&mut self, x: f64, y: f64) {
        let (xx, yy, xy) = (x * x, y * y, x * y);
        let m = &mut self.m;
        m[0] += 1.0;
        m[1] += x;
        m[2] += y;
        m[3] += xx;
        m[4] += xy;
        m[5] += yy;
        m[6] += xx * x;
        m[7] += xx * y;
        m[8] += x * yy;
        m[9] += yy * y;
    }

    /// Returns the centroid (local coordinates) and the central moments.
    fn central(&self) -> ([f64; 2], CentralMoments) {
        let [m00, m10, m01, m20, m11, m02, m30, m21, m12, m03] = self.m;
        if m00 <= 0.0 {
            return ([0.0, 0.0], CentralMoments::default());
        }
        let (xc, yc) = (m10 / m00, m01 / m00);
        let moments = CentralMoments {
            m00,
            mu20: m20 - xc * m10,
            mu11: m11 - xc * m01,
            mu02: m02 - yc * m01,
            mu30: m30 - 3.0 * xc * m20 + 2.0 * xc * xc * m10,
            mu21: m21 - 2.0 * xc * m11 - yc * m20 + 2.0 * xc * xc * m01,
            mu12: m12 - 2.0 * yc * m11 - xc * m02 + 2.0 * yc * yc * m10,
            mu03: m03 - 3.0 * yc * m02 + 2.0 * yc * yc * m01,
        };
        ([xc, yc], moments)
    }
}

/// One highlight: a connected component of the binary image.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Highlight {
    /// Index of the highlight in [`Highlights::items`] (stable, sorted by label).
    pub id: usize,
    /// Label of the component in the label image.
    pub label: i32,
    /// Side, end face or rejected.
    pub class: HighlightClass,
    /// `h_area`, equation (1): number of pixels (after filling, for end faces), px.
    pub area_px: f64,
    /// Number of lit pixels before any filling, px.
    pub lit_area_px: f64,
    /// Centroid `(u, v)` in pixels.
    pub centroid_px: [f64; 2],
    /// `h_laxis`, equation (2), radians.
    pub long_axis_rad: f64,
    /// `h_cm`, equation (3) (dimension 1/sqrt(px^2), as the paper defines it).
    pub curvature: f64,
    /// Full length of the equivalent ellipse's major axis, px.
    pub major_len_px: f64,
    /// Full length of the equivalent ellipse's minor axis, px.
    pub minor_len_px: f64,
    /// Bounding box `[x, y, width, height]` in pixels.
    pub bbox_px: [i32; 4],
    /// Central moments (of the filled region for end faces).
    pub moments: CentralMoments,
    /// Outer boundary pixel centres of the filled region (end faces only), for the ellipse fit.
    #[serde(skip)]
    pub boundary_px: Vec<[f32; 2]>,
}

/// All highlights of one image, with the label image they came from.
pub struct Highlights {
    /// Every component above the background, classified.
    pub items: Vec<Highlight>,
    /// Label image (`CV_32S`), 0 for background, as OpenCV's `connectedComponentsWithStats`
    /// returns it; `items[i].label` refers to it.
    pub labels: Mat,
}

impl std::fmt::Debug for Highlights {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Highlights")
            .field("items", &self.items)
            .finish_non_exhaustive()
    }
}

impl Highlights {
    /// Ids of the side highlights.
    pub fn side_ids(&self) -> impl Iterator<Item = usize> + '_ {
        self.items
            .iter()
            .filter(|h| h.class == HighlightClass::Side)
            .map(|h| h.id)
    }

    /// The highlight covering pixel `(x, y)`, if any.
    #[must_use]
    pub fn at(&self, x: i32, y: i32) -> Option<usize> {
        if x < 0 || y < 0 || x >= self.labels.cols() || y >= self.labels.rows() {
            return None;
        }
        let label = *self.labels.at_2d::<i32>(y, x).ok()?;
        if label <= 0 {
            return None;
        }
        self.items
            .binary_search_by_key(&label, |h| h.label)
            .ok()
            .map(|i| self.items[i].id)
    }

    /// Number of highlights of one class.
    #[must_use]
    pub fn count(&self, class: HighlightClass) -> usize {
        self.items.iter().filter(|h| h.class == class).count()
    }
}

fn classify(area: f64, config: &HighlightConfig) -> HighlightClass {
    if area < config.min_area_px {
        HighlightClass::TooSmall
    } else if area <= config.max_side_area_px {
        HighlightClass::Side
    } else if area < config.min_end_face_area_px {
        HighlightClass::BetweenClasses
    } else if area <= config.max_end_face_area_px {
        HighlightClass::EndFace
    } else {
        HighlightClass::TooLarge
    }
}

/// Extracts the highlights of a binary image (255 = lit).
///
/// # Errors
/// [`VisionError::OpenCv`] when OpenCV's connected components fail.
pub fn extract(binary: &GrayImage, config: &HighlightConfig) -> Result<Highlights, VisionError> {
    extract_with_levels(binary, None, config)
}

/// [`extract`], and with `levels` (the gray image `binary` was made from and its threshold)
/// each side highlight placed at the centroid of its pixels weighted by
/// `max(gray - threshold + 1, 1)` (see [`HighlightConfig::weighted_centroid`]). A `levels`
/// image of another size than `binary` is ignored.
///
/// # Errors
/// [`VisionError::OpenCv`] when OpenCV's connected components fail.
pub fn extract_with_levels(
    binary: &GrayImage,
    levels: Option<(&GrayImage, u8)>,
    config: &HighlightConfig,
) -> Result<Highlights, VisionError> {
    let levels = levels.filter(|(gray, _)| gray.dimensions() == binary.dimensions());
    let src =
        crate::cv::gray_as_mat(binary).map_err(VisionError::opencv("wrapping the binary image"))?;
    let mut labels = Mat::default();
    let mut stats = Mat::default();
    let mut centroids = Mat::default();
    let count = opencv::imgproc::connected_components_with_stats(
        &src,
        &mut labels,
        &mut stats,
        &mut centroids,
        i32::from(config.connectivity),
        opencv::core::CV_32S,
    )
    .map_err(VisionError::opencv("finding connected components"))?;
    let stat_data = stats
        .data_typed::<i32>()
        .map_err(VisionError::opencv("reading component statistics"))?;
    let cols = usize::try_from(labels.cols()).unwrap_or(0);
    let label_data = labels
        .data_typed::<i32>()
        .map_err(VisionError::opencv("reading the label image"))?;
    let image = LabelImage {
        labels: label_data,
        cols,
    };

    let mut items = Vec::with_capacity(usize::try_from(count).unwrap_or(0));
    for label in 1..count {
        let comp = Component::of(stat_data, label);
        let class = classify(f64::from(comp.area), config);
        let sums = match class {
            HighlightClass::EndFace => image.end_face_sums(&comp, config.fill_end_faces),
            HighlightClass::TooSmall => PixelSums::none(&comp),
            _ => image.lit_sums(&comp, levels.filter(|_| class == HighlightClass::Side)),
        };
        let (local_centroid, moments) = sums.raw.central();
        let centroid_px = centroid_of(&comp, &sums, local_centroid, &centroids);
        let (major_len_px, minor_len_px) = moments.axis_lengths_px();
        items.push(Highlight {
            id: items.len(),
            label,
            class,
            area_px: sums.filled_area,
            lit_area_px: f64::from(comp.area),
            centroid_px,
            long_axis_rad: moments.long_axis_rad(),
            curvature: moments.curvature(),
            major_len_px,
            minor_len_px,
            bbox_px: [comp.x0, comp.y0, comp.w, comp.h],
            moments,
            boundary_px: sums.boundary_px,
        });
    }
    Ok(Highlights { items, labels })
}

/// One connected component as OpenCV's statistics give it: its label, bounding box and area.
struct Component {
    label: i32,
    x0: i32,
    y0: i32,
    w: i32,
    h: i32,
    area: i32,
}

impl Component {
    /// The statistics row of `label` (left, top, width, height, area).
    fn of(stat_data: &[i32], label: i32) -> Self {
        let base = usize::try_from(label).unwrap_or(0) * 5;
        Self {
            label,
            x0: stat_data[base],
            y0: stat_data[base + 1],
            w: stat_data[base + 2],
            h: stat_data[base + 3],
            area: stat_data[base + 4],
        }
    }

    /// The box's top-left corner and size as indices.
    fn bbox(&self) -> [usize; 4] {
        [
            usize::try_from(self.x0).unwrap_or(0),
            usize::try_from(self.y0).unwrap_or(0),
            usize::try_from(self.w).unwrap_or(0),
            usize::try_from(self.h).unwrap_or(0),
        ]
    }
}

/// What one component's pixels add up to.
struct PixelSums {
    /// Raw moments of its pixels in box coordinates.
    raw: RawMoments,
    /// Sum of level weights and the weighted sums of x and y (box coordinates); zero without
    /// levels.
    weighted: [f64; 3],
    /// Boundary pixels of a filled end face, image coordinates.
    boundary_px: Vec<[f32; 2]>,
    /// Its area, px: the lit area, or for an end face the area with holes filled.
    filled_area: f64,
}

impl PixelSums {
    /// No pixels summed: the lit area only (for highlights too small to measure).
    fn none(comp: &Component) -> Self {
        Self {
            raw: RawMoments::default(),
            weighted: [0.0; 3],
            boundary_px: Vec::new(),
            filled_area: f64::from(comp.area),
        }
    }
}

/// OpenCV's label image, row-major, `cols` labels a row.
struct LabelImage<'a> {
    labels: &'a [i32],
    cols: usize,
}

impl LabelImage<'_> {
    /// The pixels of an end face: a local mask with a one-pixel frame of background, holes
    /// filled when `fill`, summed into raw moments, with its boundary pixels.
    fn end_face_sums(&self, comp: &Component, fill: bool) -> PixelSums {
        let [x0u, y0u, wu, hu] = comp.bbox();
        let cols = self.cols;
        let (mw, mh) = (wu + 2, hu + 2);
        let mut mask = vec![0u8; mw * mh];
        for r in 0..hu {
            let row = &self.labels[(y0u + r) * cols + x0u..(y0u + r) * cols + x0u + wu];
            for (c, &l) in row.iter().enumerate() {
                if l == comp.label {
                    mask[(r + 1) * mw + c + 1] = 1;
                }
            }
        }
        if fill {
            fill_holes(&mut mask, mw, mh);
        }
        let mut raw = RawMoments::default();
        let mut boundary_px = Vec::new();
        for r in 1..mh - 1 {
            for c in 1..mw - 1 {
                if mask[r * mw + c] == 0 {
                    continue;
                }
                raw.add((c - 1) as f64, (r - 1) as f64);
                let i = r * mw + c;
                if mask[i - 1] == 0 || mask[i + 1] == 0 || mask[i - mw] == 0 || mask[i + mw] == 0 {
                    boundary_px.push([(x0u + c - 1) as f32, (y0u + r - 1) as f32]);
                }
            }
        }
        PixelSums {
            raw,
            weighted: [0.0; 3],
            boundary_px,
            filled_area: raw.m[0],
        }
    }

    /// The lit pixels of a component summed into raw moments and, with `weigh` (the gray
    /// image and its threshold), into sums weighted by `max(gray - threshold + 1, 1)`.
    fn lit_sums(&self, comp: &Component, weigh: Option<(&GrayImage, u8)>) -> PixelSums {
        let [x0u, y0u, wu, hu] = comp.bbox();
        let mut raw = RawMoments::default();
        let mut weighted = [0.0_f64; 3];
        for r in 0..hu {
            let start = (y0u + r) * self.cols + x0u;
            for (c, &l) in self.labels[start..start + wu].iter().enumerate() {
                if l == comp.label {
                    raw.add(c as f64, r as f64);
                    if let Some((gray, threshold)) = weigh {
                        let level = gray.as_raw()[start + c];
                        let w = (f64::from(level) - f64::from(threshold) + 1.0).max(1.0);
                        weighted = [
                            weighted[0] + w,
                            weighted[1] + w * c as f64,
                            weighted[2] + w * r as f64,
                        ];
                    }
                }
            }
        }
        PixelSums {
            raw,
            weighted,
            boundary_px: Vec::new(),
            filled_area: f64::from(comp.area),
        }
    }
}

/// Where a component is, image px: the level-weighted centroid when weighted, else the
/// centroid of its summed pixels (`local_centroid`, box coordinates), else OpenCV's centroid.
fn centroid_of(
    comp: &Component,
    sums: &PixelSums,
    local_centroid: [f64; 2],
    centroids: &Mat,
) -> [f64; 2] {
    let weighted = sums.weighted;
    if weighted[0] > 0.0 {
        [
            f64::from(comp.x0) + weighted[1] / weighted[0],
            f64::from(comp.y0) + weighted[2] / weighted[0],
        ]
    } else if sums.raw.m[0] > 0.0 {
        [
            f64::from(comp.x0) + local_centroid[0],
            f64::from(comp.y0) + local_centroid[1],
        ]
    } else {
        let c = centroids
            .at_2d::<f64>(comp.label, 0)
            .copied()
            .unwrap_or(0.0);
        let r = centroids
            .at_2d::<f64>(comp.label, 1)
            .copied()
            .unwrap_or(0.0);
        [c, r]
    }
}

/// Sets to 1 every 0-pixel of `mask` that is not 4-connected to the frame of the mask.
fn fill_holes(mask: &mut [u8], width: usize, height: usize) {
    const OUTSIDE: u8 = 2;
    let mut stack = Vec::new();
    let visit = |mask: &mut [u8], i: usize, stack: &mut Vec<usize>| {
        if mask[i] == 0 {
            mask[i] = OUTSIDE;
            stack.push(i);
        }
    };
    for c in 0..width {
        visit(mask, c, &mut stack);
        visit(mask, (height - 1) * width + c, &mut stack);
    }
    for r in 0..height {
        visit(mask, r * width, &mut stack);
        visit(mask, r * width + width - 1, &mut stack);
    }
    while let Some(i) = stack.pop() {
        let (r, c) = (i / width, i % width);
        if c > 0 {
            visit(mask, i - 1, &mut stack);
        }
        if c + 1 < width {
            visit(mask, i + 1, &mut stack);
        }
        if r > 0 {
            visit(mask, i - width, &mut stack);
        }
        if r + 1 < height {
            visit(mask, i + width, &mut stack);
        }
    }
    for v in mask.iter_mut() {
        *v = u8::from(*v != OUTSIDE);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn binary_with(width: u32, height: u32, lit: impl Fn(u32, u32) -> bool) -> GrayImage {
        GrayImage::from_fn(width, height, |x, y| {
            image::Luma([if lit(x, y) { 255 } else { 0 }])
        })
    }

    #[test]
    fn rectangle_moments_are_closed_form() {
        // A 21 x 5 rectangle of pixels: mu20 = n (w^2 - 1) / 12 per row etc.
        let image = binary_with(60, 40, |x, y| {
            (10..31).contains(&x) && (20..25).contains(&y)
        });
        let hs = extract(&image, &HighlightConfig::default()).unwrap();
        assert_eq!(hs.items.len(), 1);
        let h = &hs.items[0];
        assert_eq!(h.area_px, 105.0);
        assert_eq!(h.class, HighlightClass::Side);
        assert!((h.centroid_px[0] - 20.0).abs() < 1e-12);
        assert!((h.centroid_px[1] - 22.0).abs() < 1e-12);
        let (w, hh) = (21.0_f64, 5.0_f64);
        assert!((h.moments.mu20 - 105.0 * (w * w - 1.0) / 12.0).abs() < 1e-9);
        assert!((h.moments.mu02 - 105.0 * (hh * hh - 1.0) / 12.0).abs() < 1e-9);
        assert!(h.moments.mu11.abs() < 1e-9);
        assert!(h.long_axis_rad.abs() < 1e-12);
        // Symmetric shape: no curvature.
        assert!(h.curvature.abs() < 1e-12);
    }

    #[test]
    fn long_axis_of_a_diagonal_bar_and_sign_of_curvature() {
        // A bar along the image diagonal (45 deg toward +y).
        let image = binary_with(80, 80, |x, y| {
            (x as i32 - y as i32).abs() <= 1 && (10..60).contains(&x)
        });
        let hs = extract(&image, &HighlightConfig::default()).unwrap();
        let h = &hs.items[0];
        assert!(
            (h.long_axis_rad - std::f64::consts::FRAC_PI_4).abs() < 1e-3,
            "{}",
            h.long_axis_rad
        );

        // An arc bending toward -y (a smile in image coordinates is bending toward +y).
        let arc = |sign: f64| {
            binary_with(100, 60, move |x, y| {
                let xf = f64::from(x) - 50.0;
                let yc = 30.0 + sign * 0.01 * xf * xf;
                (f64::from(y) - yc).abs() <= 1.5 && xf.abs() <= 30.0
            })
        };
        let up = &extract(&arc(1.0), &HighlightConfig::default())
            .unwrap()
            .items[0];
        let down = &extract(&arc(-1.0), &HighlightConfig::default())
            .unwrap()
            .items[0];
        assert!(up.curvature.abs() > 0.05, "{}", up.curvature);
        assert!((up.curvature + down.curvature).abs() < 1e-9);
    }

    #[test]
    fn classifies_by_area_and_fills_rings() {
        let ring = |x: u32, y: u32| {
            let d = ((f64::from(x) - 100.0).powi(2) + (f64::from(y) - 60.0).powi(2)).sqrt();
            (30.0..38.0).contains(&d)
        };
        let image = binary_with(200, 120, |x, y| {
            ring(x, y) || (x < 2 && y < 2) || ((10..20).contains(&x) && y == 5)
        });
        let hs = extract(&image, &HighlightConfig::default()).unwrap();
        assert_eq!(hs.count(HighlightClass::TooSmall), 1);
        assert_eq!(hs.count(HighlightClass::Side), 1);
        assert_eq!(hs.count(HighlightClass::EndFace), 1);
        let face = hs
            .items
            .iter()
            .find(|h| h.class == HighlightClass::EndFace)
            .unwrap();
        // Filled: the area is close to the disc of radius ~37.5.
        let disc = std::f64::consts::PI * 37.5 * 37.5;
        assert!(
            (face.area_px - disc).abs() / disc < 0.03,
            "{} vs {disc}",
            face.area_px
        );
        assert!(face.lit_area_px < face.area_px * 0.5);
        assert!((face.centroid_px[0] - 100.0).abs() < 0.05);
        assert!(!face.boundary_px.is_empty());
        // The boundary is the outer rim only.
        assert!(face.boundary_px.iter().all(|p| {
            let d = ((f64::from(p[0]) - 100.0).powi(2) + (f64::from(p[1]) - 60.0).powi(2)).sqrt();
            d > 35.0
        }));
    }

    #[test]
    fn empty_image_has_no_highlights() {
        let hs = extract(&GrayImage::new(50, 50), &HighlightConfig::default()).unwrap();
        assert!(hs.items.is_empty());
    }

    /// A saturated specular spot with noise, thresholded as the pipeline does: the centroid
    /// weighted by the level above the threshold lands nearer the spot's true centre than the
    /// binary region's, whose edge pixels flip with the noise.
    #[test]
    fn weighted_centroids_find_a_noisy_spot_better_than_the_binary_region() {
        let threshold = 200_u8;
        let mut seed = 12345_u64;
        let mut noise = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((seed >> 33) % 17) as f64 - 8.0
        };
        let (mut binary_err, mut weighted_err) = (0.0, 0.0);
        let trials = 40;
        for k in 0..trials {
            let (cx, cy) = (30.0 + 0.137 * f64::from(k), 20.0 + 0.071 * f64::from(k));
            let gray = GrayImage::from_fn(64, 48, |x, y| {
                let (dx, dy) = (f64::from(x) - cx, f64::from(y) - cy);
                let level = 420.0 * (-(dx * dx / 18.0 + dy * dy / 4.5)).exp() + 60.0 + noise();
                image::Luma([level.clamp(0.0, 255.0) as u8])
            });
            let binary = GrayImage::from_fn(64, 48, |x, y| {
                image::Luma([if gray.get_pixel(x, y)[0] >= threshold {
                    255
                } else {
                    0
                }])
            });
            let config = HighlightConfig::default();
            let plain = extract(&binary, &config).unwrap();
            let lv = extract_with_levels(&binary, Some((&gray, threshold)), &config).unwrap();
            assert_eq!((plain.items.len(), lv.items.len()), (1, 1), "spot {k}");
            let off = |c: [f64; 2]| ((c[0] - cx).powi(2) + (c[1] - cy).powi(2)).sqrt();
            binary_err += off(plain.items[0].centroid_px);
            weighted_err += off(lv.items[0].centroid_px);
            let (p, w) = (&plain.items[0], &lv.items[0]);
            assert_eq!(
                (p.area_px, p.moments.mu20, p.curvature),
                (w.area_px, w.moments.mu20, w.curvature),
                "the region's shape is the binary one"
            );
        }
        let n = f64::from(trials);
        let (binary_err, weighted_err) = (binary_err / n, weighted_err / n);
        assert!(
            weighted_err < 0.7 * binary_err && weighted_err < 0.1,
            "mean error {weighted_err:.3} px weighted, {binary_err:.3} px binary"
        );
    }
}
