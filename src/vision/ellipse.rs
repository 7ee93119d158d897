//! Stage 5: ellipse fit of end-face highlights (paper Sec. II-B, last paragraph).

use super::VisionError;
use super::highlights::{Highlight, HighlightClass, Highlights};
use crate::params::{Check, FieldError};
use opencv::core::{Point2f, Vector};
use serde::{Deserialize, Serialize};

/// Settings of the end-face ellipse fit.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EllipseConfig {
    /// Fewest boundary points to fit an ellipse to.
    pub min_points: usize,
    /// Smallest accepted ratio of minor to major axis; flatter ellipses are not end faces.
    pub min_axis_ratio: f64,
    /// Largest accepted mean distance of the boundary points from the fitted ellipse, px.
    pub max_residual_px: f64,
}

impl Default for EllipseConfig {
    fn default() -> Self {
        Self {
            min_points: 20,
            min_axis_ratio: 0.2,
            max_residual_px: 2.0,
        }
    }
}

impl EllipseConfig {
    /// Checks the values.
    ///
    /// # Errors
    /// The first field with a bad value.
    pub fn validate(&self) -> Result<(), FieldError> {
        if self.min_points < 5 {
            return Err(FieldError {
                field: "min_points".to_owned(),
                problem: "an ellipse needs at least 5 points".to_owned(),
            });
        }
        Check::range("min_axis_ratio", self.min_axis_ratio, 0.0, 1.0)?;
        Check::positive("max_residual_px", self.max_residual_px)?;
        Ok(())
    }
}

/// An end face: an ellipse fitted to the outer rim of an end-face highlight.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EndFace {
    /// Index of the end face in its image's list.
    pub id: usize,
    /// The end-face highlight it was fitted to.
    pub highlight: usize,
    /// Centre `(u, v)` of the ellipse, px.
    pub center_px: [f64; 2],
    /// Semi-major axis, px.
    pub semi_major_px: f64,
    /// Semi-minor axis, px.
    pub semi_minor_px: f64,
    /// Direction of the major axis from the image x axis toward y (down), radians.
    pub major_axis_rad: f64,
    /// Mean distance of the rim points from the ellipse, px.
    pub residual_px: f64,
    /// Area of the (filled) highlight, px.
    pub area_px: f64,
}

/// Fits one ellipse to the rim of an end-face highlight. `None` when the fit is rejected.
///
/// # Errors
/// [`VisionError::OpenCv`] when OpenCV's `fitEllipse` fails.
pub fn fit_one(
    highlight: &Highlight,
    config: &EllipseConfig,
) -> Result<Option<EndFace>, VisionError> {
    if highlight.boundary_px.len() < config.min_points {
        return Ok(None);
    }
    let points: Vector<Point2f> = highlight
        .boundary_px
        .iter()
        .map(|p| Point2f::new(p[0], p[1]))
        .collect();
    let rect =
        opencv::imgproc::fit_ellipse(&points).map_err(VisionError::opencv("fitting an ellipse"))?;
    // OpenCV's RotatedRect: size.width is the axis along `angle` (degrees, clockwise in image).
    let (w, h) = (f64::from(rect.size.width), f64::from(rect.size.height));
    let angle = f64::from(rect.angle).to_radians();
    let (mut semi_major, mut semi_minor, mut major_axis) = (0.5 * w, 0.5 * h, angle);
    if h > w {
        semi_major = 0.5 * h;
        semi_minor = 0.5 * w;
        major_axis = angle + std::f64::consts::FRAC_PI_2;
    }
    if !(semi_major.is_finite() && semi_minor.is_finite()) || semi_minor <= 0.0 {
        return Ok(None);
    }
    // Boundary pixel centres sit half a pixel inside the true rim.
    semi_major += 0.5;
    semi_minor += 0.5;
    let center = [f64::from(rect.center.x), f64::from(rect.center.y)];
    let (s, c) = major_axis.sin_cos();
    let mut residual = 0.0;
    for p in &highlight.boundary_px {
        let (dx, dy) = (f64::from(p[0]) - center[0], f64::from(p[1]) - center[1]);
        let (x, y) = (c * dx + s * dy, -s * dx + c * dy);
        let r = ((x / semi_major).powi(2) + (y / semi_minor).powi(2)).sqrt();
        // Distance along the ray, scaled back to pixels.
        residual += ((r - 1.0) * (x * x + y * y).sqrt() / r.max(1e-9)).abs();
    }
    residual /= highlight.boundary_px.len() as f64;
    let residual = (residual - 0.5).max(0.0);
    if semi_minor / semi_major < config.min_axis_ratio || residual > config.max_residual_px {
        return Ok(None);
    }
    let major_axis_rad = wrap_half_turn(major_axis);
    Ok(Some(EndFace {
        id: 0,
        highlight: highlight.id,
        center_px: center,
        semi_major_px: semi_major,
        semi_minor_px: semi_minor,
        major_axis_rad,
        residual_px: residual,
        area_px: highlight.area_px,
    }))
}

/// Folds an axis direction into `(-pi/2, pi/2]`.
#[must_use]
pub fn wrap_half_turn(angle_rad: f64) -> f64 {
    let pi = std::f64::consts::PI;
    let mut a = angle_rad.rem_euclid(pi);
    if a > pi / 2.0 {
        a -= pi;
    }
    a
}

/// Fits ellipses to every end-face highlight.
///
/// # Errors
/// [`VisionError::OpenCv`] when a fit fails in OpenCV.
pub fn fit_end_faces(
    highlights: &Highlights,
    config: &EllipseConfig,
) -> Result<Vec<EndFace>, VisionError> {
    let mut faces = Vec::new();
    for h in highlights
        .items
        .iter()
        .filter(|h| h.class == HighlightClass::EndFace)
    {
        if let Some(mut face) = fit_one(h, config)? {
            face.id = faces.len();
            faces.push(face);
        }
    }
    Ok(faces)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vision::highlights::{HighlightConfig, extract};
    use image::GrayImage;

    #[test]
    fn recovers_a_drawn_ellipse() {
        let (cx, cy, a, b, angle) = (160.3_f64, 118.7_f64, 58.0_f64, 33.0_f64, 0.5_f64);
        let inside = |x: f64, y: f64, a: f64, b: f64| {
            let (s, c) = angle.sin_cos();
            let (dx, dy) = (x - cx, y - cy);
            let (u, v) = (c * dx + s * dy, -s * dx + c * dy);
            (u / a).powi(2) + (v / b).powi(2) <= 1.0
        };
        // A ring: the outer ellipse minus a smaller one, as a ground end face looks.
        let image = GrayImage::from_fn(320, 240, |x, y| {
            let (x, y) = (f64::from(x), f64::from(y));
            let lit = inside(x, y, a, b) && !inside(x, y, a - 8.0, b - 5.0);
            image::Luma([if lit { 255 } else { 0 }])
        });
        let hs = extract(&image, &HighlightConfig::default()).unwrap();
        let faces = fit_end_faces(&hs, &EllipseConfig::default()).unwrap();
        assert_eq!(faces.len(), 1);
        let f = &faces[0];
        assert!((f.center_px[0] - cx).abs() < 0.2, "{:?}", f.center_px);
        assert!((f.center_px[1] - cy).abs() < 0.2, "{:?}", f.center_px);
        assert!((f.semi_major_px - a).abs() < 0.7, "{}", f.semi_major_px);
        assert!((f.semi_minor_px - b).abs() < 0.7, "{}", f.semi_minor_px);
        assert!(
            (f.major_axis_rad - angle).abs() < 0.02,
            "{}",
            f.major_axis_rad
        );
        assert!(f.residual_px < 0.5, "{}", f.residual_px);
    }

    #[test]
    fn wraps_axis_directions() {
        let pi = std::f64::consts::PI;
        assert!((wrap_half_turn(pi) - 0.0).abs() < 1e-12);
        assert!((wrap_half_turn(0.75 * pi) + 0.25 * pi).abs() < 1e-12);
        assert!((wrap_half_turn(-0.75 * pi) - 0.25 * pi).abs() < 1e-12);
    }
}
