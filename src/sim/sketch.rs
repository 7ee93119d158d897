//! Drawn scenes: springs at known poses drawn schematically into both cameras of a rig.
//!
//! This is *not* the simulated cell (no physics, no optics): each turn's side highlight is put
//! exactly where the pose model of [`crate::vision::pose`] says it is, and upright springs get
//! an end-face ring. It exercises the geometry of the pipeline (grouping, correspondence,
//! equations (6)-(11)) with known answers; accuracy claims need the physically based renderer.

use crate::calib::StereoRig;
use crate::spring::SpringSpec;
use crate::vision::optics::surface_point;
use image::GrayImage;
use nalgebra::{Matrix3, Point2, Point3, Vector3};
use opencv::core::{Mat, Point, Scalar, Vector};
use rand::{Rng, SeedableRng};

/// A spring to draw, in the left camera frame.
#[derive(Debug, Clone, PartialEq)]
pub struct SketchSpring {
    /// Axis midpoint, mm.
    pub center_mm: Point3<f64>,
    /// Unit axis toward the cameras (z <= 0).
    pub axis: Vector3<f64>,
}

impl SketchSpring {
    /// A spring whose centre is `height_mm` above the floor of `rig` at horizontal position
    /// `(x_mm, y_mm)`, inclined `theta_deg` from the floor in direction `phi_deg`.
    #[must_use]
    pub fn at(
        rig: &StereoRig,
        x_mm: f64,
        y_mm: f64,
        height_mm: f64,
        theta_deg: f64,
        phi_deg: f64,
    ) -> Self {
        let (st, ct) = theta_deg.to_radians().sin_cos();
        let (sp, cp) = phi_deg.to_radians().sin_cos();
        Self {
            center_mm: Point3::new(x_mm, y_mm, rig.reference_plane.distance_mm - height_mm),
            axis: Vector3::new(ct * cp, ct * sp, -st),
        }
    }

    /// Inclination from the floor, degrees.
    #[must_use]
    pub fn theta_deg(&self) -> f64 {
        (-self.axis.z).clamp(-1.0, 1.0).asin().to_degrees()
    }
}

/// Gray levels and sizes of the drawing.
#[derive(Debug, Clone, PartialEq)]
pub struct SketchStyle {
    /// Background (box floor) gray level.
    pub background: u8,
    /// Gray level of the spring body (below any sensible threshold).
    pub body: u8,
    /// Gray level of highlights.
    pub highlight: u8,
    /// Amplitude of uniform sensor noise, gray levels.
    pub noise: u8,
    /// Length of a side highlight across the axis, as a share of the outer diameter.
    pub streak_length_share: f64,
    /// Width of a side highlight, mm.
    pub streak_width_mm: f64,
    /// Length along the axis over which side highlights are drawn (one per pitch), mm.
    pub span_mm: f64,
    /// Springs steeper than this show an end-face ring instead of side highlights, degrees.
    pub upright_min_deg: f64,
    /// Seed of the noise.
    pub seed: u64,
}

impl Default for SketchStyle {
    fn default() -> Self {
        Self {
            background: 35,
            body: 80,
            highlight: 250,
            noise: 8,
            streak_length_share: 0.45,
            streak_width_mm: 0.7,
            span_mm: 30.0,
            upright_min_deg: 75.0,
            seed: 1,
        }
    }
}

/// Projects into the left and right raw images.
struct Cameras<'a> {
    rig: &'a StereoRig,
    rotation: Matrix3<f64>,
    translation: Vector3<f64>,
}

impl<'a> Cameras<'a> {
    fn new(rig: &'a StereoRig) -> Self {
        Self {
            rig,
            rotation: rig.right_from_left.rotation_matrix(),
            translation: rig.right_from_left.translation(),
        }
    }

    fn project(&self, p: &Point3<f64>, right: bool) -> Option<Point2<f64>> {
        if right {
            self.rig
                .right
                .project(&Point3::from(self.rotation * p.coords + self.translation))
        } else {
            self.rig.left.project(p)
        }
    }
}

const SHIFT: i32 = 4;

fn fixed(p: Point2<f64>) -> Point {
    let s = f64::from(1 << SHIFT);
    Point::new((p.x * s).round() as i32, (p.y * s).round() as i32)
}

fn fill(mat: &mut Mat, points: &[Point2<f64>], gray: u8) -> opencv::Result<()> {
    let pts: Vector<Point> = points.iter().map(|&p| fixed(p)).collect();
    opencv::imgproc::fill_convex_poly(
        mat,
        &pts,
        Scalar::all(f64::from(gray)),
        opencv::imgproc::LINE_AA,
        SHIFT,
    )
}

fn fill_polygon(mat: &mut Mat, points: &[Point2<f64>], gray: u8) -> opencv::Result<()> {
    let pts: Vector<Point> = points.iter().map(|&p| fixed(p)).collect();
    let mut all: Vector<Vector<Point>> = Vector::new();
    all.push(pts);
    opencv::imgproc::fill_poly(
        mat,
        &all,
        Scalar::all(f64::from(gray)),
        opencv::imgproc::LINE_AA,
        SHIFT,
        Point::default(),
    )
}

fn draw_spring(
    mat: &mut Mat,
    cams: &Cameras<'_>,
    right: bool,
    spec: &SpringSpec,
    spring: &SketchSpring,
    style: &SketchStyle,
) -> opencv::Result<()> {
    let a = spring.axis.normalize();
    let c = spring.center_mm;
    let half = 0.5 * spec.free_length_mm;
    let r_out = 0.5 * spec.outer_diameter_mm;
    let proj = |p: &Point3<f64>| cams.project(p, right);
    // Body: the silhouette of the cylinder as seen from the camera.
    let view = c.coords.normalize();
    let side = a.cross(&view).normalize();
    let corners = [
        c + a * half + side * r_out,
        c + a * half - side * r_out,
        c - a * half - side * r_out,
        c - a * half + side * r_out,
    ];
    let body: Option<Vec<Point2<f64>>> = corners.iter().map(proj).collect();
    if let Some(body) = body {
        fill(mat, &body, style.body)?;
    }
    if spring.theta_deg() >= style.upright_min_deg {
        // Ground end face: an annulus around the top end, normal along the axis.
        let top = c + a * half;
        let (u, v) = crate::vision::optics::across_axis(&a);
        let ring = |radius: f64| -> Option<Vec<Point2<f64>>> {
            (0..72)
                .map(|i| {
                    let t = f64::from(i) * std::f64::consts::TAU / 72.0;
                    proj(&(top + (u * t.cos() + v * t.sin()) * radius))
                })
                .collect()
        };
        let outer = ring(r_out);
        let inner = ring(r_out - 0.8 * spec.wire_diameter_mm);
        if let (Some(outer), Some(inner)) = (outer, inner) {
            fill_polygon(mat, &outer, style.highlight)?;
            fill_polygon(mat, &inner, style.body)?;
        }
        return Ok(());
    }
    let n = (style.span_mm / spec.pitch_mm).floor() as i32 + 1;
    let span = f64::from(n - 1) * spec.pitch_mm;
    for i in 0..n {
        let s = -0.5 * span + f64::from(i) * spec.pitch_mm;
        let on_axis = c + a * s;
        let p = surface_point(&on_axis, &a, spec, None);
        // The wire runs across the axis, perpendicular to the surface normal.
        let normal = (on_axis - p).normalize();
        let wire = a.cross(&normal).normalize();
        let along = wire * (0.5 * style.streak_length_share * spec.outer_diameter_mm);
        let across = a * (0.5 * style.streak_width_mm);
        let pts: Option<Vec<Point2<f64>>> = (0..16)
            .map(|k| {
                let t = f64::from(k) * std::f64::consts::TAU / 16.0;
                proj(&(p + along * t.cos() + across * t.sin()))
            })
            .collect();
        if let Some(pts) = pts {
            fill(mat, &pts, style.highlight)?;
        }
    }
    Ok(())
}

/// Draws `springs` into both cameras of `rig`, far springs first so near ones cover them.
///
/// # Errors
/// An OpenCV drawing error.
pub fn draw_pair(
    rig: &StereoRig,
    spec: &SpringSpec,
    springs: &[SketchSpring],
    style: &SketchStyle,
) -> opencv::Result<(GrayImage, GrayImage)> {
    let cams = Cameras::new(rig);
    let mut order: Vec<&SketchSpring> = springs.iter().collect();
    order.sort_by(|a, b| b.center_mm.z.total_cmp(&a.center_mm.z));
    let [w, h] = rig.image_size;
    let draw = |right: bool, seed: u64| -> opencv::Result<GrayImage> {
        let mut mat = Mat::new_rows_cols_with_default(
            i32::try_from(h).unwrap_or(0),
            i32::try_from(w).unwrap_or(0),
            opencv::core::CV_8UC1,
            Scalar::all(f64::from(style.background)),
        )?;
        for s in &order {
            draw_spring(&mut mat, &cams, right, spec, s, style)?;
        }
        let mut image = crate::cv::mat_to_gray(&mat)?;
        if style.noise > 0 {
            let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(seed);
            let amp = i16::from(style.noise);
            for v in image.iter_mut() {
                let n: i16 = rng.random_range(-amp..=amp);
                *v = (i16::from(*v) + n).clamp(0, 255) as u8;
            }
        }
        Ok(image)
    };
    let (l, r) = rayon::join(
        || draw(false, style.seed),
        || draw(true, style.seed ^ 0x9e37_79b9),
    );
    Ok((l?, r?))
}

/// A random pile of `count` springs over the visible floor of `rig`: mostly lying, some
/// inclined, a few upright; centres between one radius and 60 mm above the floor.
#[must_use]
pub fn random_pile(
    rig: &StereoRig,
    spec: &SpringSpec,
    count: usize,
    seed: u64,
) -> Vec<SketchSpring> {
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(seed);
    let floor = rig.reference_plane.distance_mm;
    let [w, h] = rig.image_size;
    // Visible half-extent at the floor in both cameras, less a spring's half length; the
    // region seen by both is shifted by half the baseline toward the right camera.
    let baseline = rig.right_from_left.translation().norm();
    let half_w =
        0.5 * (f64::from(w) * floor / rig.left.fx_px - baseline) - 0.5 * spec.free_length_mm - 5.0;
    let half_h = 0.5 * f64::from(h) * floor / rig.left.fy_px - 0.5 * spec.free_length_mm - 5.0;
    let r_out = 0.5 * spec.outer_diameter_mm;
    (0..count)
        .map(|_| {
            let kind: f64 = rng.random();
            let theta = if kind < 0.7 {
                rng.random_range(0.0..8.0)
            } else if kind < 0.9 {
                rng.random_range(15.0..55.0)
            } else {
                rng.random_range(84.0..90.0)
            };
            let x = rng.random_range(-half_w..half_w) + 0.5 * baseline;
            let y = rng.random_range(-half_h..half_h);
            let height = r_out + rng.random_range(0.0..50.0);
            let phi = rng.random_range(-90.0..90.0);
            SketchSpring::at(rig, x, y, height, theta, phi)
        })
        .collect()
}

/// The pose of a sketched spring in the left rectified frame, for comparing with detections.
#[must_use]
pub fn rectified_truth(
    rect_from_left: &Matrix3<f64>,
    spring: &SketchSpring,
) -> (Point3<f64>, Vector3<f64>) {
    (
        Point3::from(rect_from_left * spring.center_mm.coords),
        rect_from_left * spring.axis,
    )
}
