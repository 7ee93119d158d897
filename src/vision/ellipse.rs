//! Stage 5: ellipse fit of end-face highlights (paper Sec. II-B, last paragraph).

use super::VisionError;
use super::highlights::{Highlight, HighlightClass, Highlights};
use crate::config::{Check, FieldError};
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
    /// Beyond the paper: when the whole boundary does not fit, fit a thin ring broken open (a
    /// ground end face dim where it turns from the light) on its outer rim ([`fit_one`]). It
    /// finds upright springs by the walls, some of them placed a few mm off (the rim plane of
    /// such a fit tilts); off by default, on in the simulation preset.
    pub outer_rim_fallback: bool,
}

impl Default for EllipseConfig {
    fn default() -> Self {
        Self {
            min_points: 20,
            min_axis_ratio: 0.2,
            max_residual_px: 2.0,
            outer_rim_fallback: false,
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

/// Widest gap, degrees around the fitted centre, that a ring broken open may have between the
/// ends of its outer rim (see [`fit_one`]).
const MAX_RIM_GAP_DEG: f64 = 120.0;
/// Fewest vertices of a ring's convex hull to fit its outer rim to: a hull keeps far fewer
/// points than the boundary it wraps (`min_points` counts those), and five fix an ellipse.
const MIN_HULL_POINTS: usize = 12;
/// Largest share of its ellipse that a ring broken open may fill with lit pixels: a ground end
/// face is an annulus about a wire wide, a blob of other highlights fills far more.
const MAX_RING_FILL: f64 = 0.5;

/// Fits one ellipse to the rim of an end-face highlight. `None` when the fit is rejected.
///
/// A ground end face lit from one side can be broken open where its face turns from the light:
/// the highlight is then a C whose boundary runs round both the outer and the inner rim, and no
/// ellipse fits it. When the whole boundary is rejected, the outer rim alone is tried: the
/// boundary's convex hull, accepted only for a thin ring (lit pixels at most
/// `MAX_RING_FILL` of the ellipse) open by at most `MAX_RIM_GAP_DEG`.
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
    if let Some(face) = fit_points(&points, highlight, config)? {
        return Ok(Some(face));
    }
    if !config.outer_rim_fallback {
        return Ok(None);
    }
    let mut hull: Vector<Point2f> = Vector::new();
    opencv::imgproc::convex_hull(&points, &mut hull, false, true)
        .map_err(VisionError::opencv("the convex hull of an end face"))?;
    if hull.len() < MIN_HULL_POINTS {
        return Ok(None);
    }
    let Some(mut face) = fit_points(&hull, highlight, config)? else {
        return Ok(None);
    };
    let ellipse_area_px = std::f64::consts::PI * face.semi_major_px * face.semi_minor_px;
    let fill = highlight.lit_area_px / ellipse_area_px.max(1e-9);
    let ring = fill <= MAX_RING_FILL && largest_gap_deg(&hull, face.center_px) <= MAX_RIM_GAP_DEG;
    // The C could not be filled, so its area is that of the ring it would close to: the same
    // measure as a whole face's, so the two images' faces compare whichever way each was fit.
    face.area_px = ellipse_area_px;
    Ok(ring.then_some(face))
}

/// The widest angle, degrees, between neighbouring `points` seen from `center`.
fn largest_gap_deg(points: &Vector<Point2f>, center: [f64; 2]) -> f64 {
    let mut angles: Vec<f64> = points
        .iter()
        .map(|p| (f64::from(p.y) - center[1]).atan2(f64::from(p.x) - center[0]))
        .collect();
    angles.sort_by(f64::total_cmp);
    let (Some(first), Some(last)) = (angles.first(), angles.last()) else {
        return 360.0;
    };
    let wrap = first + std::f64::consts::TAU - last;
    angles
        .windows(2)
        .map(|w| w[1] - w[0])
        .fold(wrap, f64::max)
        .to_degrees()
}

/// Fits an ellipse to `points` on the rim of `highlight` and judges it by their distances from
/// it. `None` when the fit is rejected.
fn fit_points(
    points: &Vector<Point2f>,
    highlight: &Highlight,
    config: &EllipseConfig,
) -> Result<Option<EndFace>, VisionError> {
    let rect =
        opencv::imgproc::fit_ellipse(points).map_err(VisionError::opencv("fitting an ellipse"))?;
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
    for p in points {
        let (dx, dy) = (f64::from(p.x) - center[0], f64::from(p.y) - center[1]);
        let (x, y) = (c * dx + s * dy, -s * dx + c * dy);
        let r = ((x / semi_major).powi(2) + (y / semi_minor).powi(2)).sqrt();
        // Distance along the ray, scaled back to pixels.
        residual += ((r - 1.0) * (x * x + y * y).sqrt() / r.max(1e-9)).abs();
    }
    residual /= points.len().max(1) as f64;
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

    /// A ring broken open (a ground end face dim where it turns from the light) is fitted on
    /// its outer rim; a solid blob of the same outline, or a ring open by half a turn, is not
    /// taken for an end face.
    #[test]
    fn fits_a_ring_broken_open_by_its_outer_rim() {
        let (cx, cy, a, b, angle) = (160.3_f64, 118.7_f64, 58.0_f64, 50.0_f64, 0.3_f64);
        let shape = |gap_deg: f64, solid: bool| {
            let (s, c) = angle.sin_cos();
            GrayImage::from_fn(320, 240, |x, y| {
                let (dx, dy) = (f64::from(x) - cx, f64::from(y) - cy);
                let (u, v) = (c * dx + s * dy, -s * dx + c * dy);
                let r_out = (u / a).powi(2) + (v / b).powi(2);
                let r_in = (u / (a - 9.0)).powi(2) + (v / (b - 9.0)).powi(2);
                let in_gap = v.atan2(u).to_degrees().abs() < 0.5 * gap_deg;
                let lit = r_out <= 1.0 && (solid || r_in > 1.0) && !in_gap;
                image::Luma([if lit { 255 } else { 0 }])
            })
        };
        let config = EllipseConfig {
            outer_rim_fallback: true,
            ..EllipseConfig::default()
        };
        let faces = |image: &GrayImage| {
            let hs = extract(image, &HighlightConfig::default()).unwrap();
            fit_end_faces(&hs, &config).unwrap()
        };
        let open = faces(&shape(60.0, false));
        assert_eq!(open.len(), 1, "{open:?}");
        let f = &open[0];
        assert!((f.center_px[0] - cx).abs() < 0.7, "{:?}", f.center_px);
        assert!((f.center_px[1] - cy).abs() < 0.7, "{:?}", f.center_px);
        assert!((f.semi_major_px - a).abs() < 1.0, "{}", f.semi_major_px);
        assert!((f.semi_minor_px - b).abs() < 1.0, "{}", f.semi_minor_px);
        // Its area is the closed ring's, as a whole face's is in the other image.
        let closed = faces(&shape(0.0, false));
        assert_eq!(closed.len(), 1, "{closed:?}");
        let ratio = f.area_px / closed[0].area_px;
        assert!(
            (ratio - 1.0).abs() < 0.05,
            "{} vs {}",
            f.area_px,
            closed[0].area_px
        );
        // The whole boundary of the C does not fit: only the fallback finds it.
        let hs = extract(&shape(60.0, false), &HighlightConfig::default()).unwrap();
        let c_shape = hs
            .items
            .iter()
            .find(|h| h.class == HighlightClass::EndFace)
            .unwrap();
        let all: Vector<Point2f> = c_shape
            .boundary_px
            .iter()
            .map(|p| Point2f::new(p[0], p[1]))
            .collect();
        assert!(
            fit_points(&all, c_shape, &EllipseConfig::default())
                .unwrap()
                .is_none()
        );
        // A solid blob with the same gap fills its ellipse; a ring open by 180 deg is a C too
        // wide to be sure of.
        assert!(faces(&shape(60.0, true)).is_empty());
        assert!(faces(&shape(180.0, false)).is_empty());
    }

    #[test]
    fn wraps_axis_directions() {
        let pi = std::f64::consts::PI;
        assert!((wrap_half_turn(pi) - 0.0).abs() < 1e-12);
        assert!((wrap_half_turn(0.75 * pi) + 0.25 * pi).abs() < 1e-12);
        assert!((wrap_half_turn(-0.75 * pi) - 0.25 * pi).abs() < 1e-12);
    }
}
