//! Beyond the paper: where a side spring's ends are, from its silhouette.
//!
//! The highlights give the axis line well but its position along that line only to about half
//! a pitch: there is one highlight per turn, at the top of each turn, and where the first and
//! last turn tops sit relative to the ground ends depends on how the spring happens to be
//! turned about its axis. Where a spring lies on a clear background (isolated springs, the top
//! of a sparse pile), the steel body stands out from the matte floor and its two ends can be
//! found along the axis in the image: the end is where the band along the axis stops differing
//! from the background beyond it. The spring's free length is known, so the two ends must agree;
//! they are only used when they do, in each image on its own and between the images, and the
//! background beyond each end is uniform. Otherwise the highlights' centre stands.

use super::pose::{Pose, PoseConfig};
use crate::calib::RectifiedRig;
use crate::spring::SpringSpec;
use image::GrayImage;
use nalgebra::{Point2, Point3, Vector2, Vector3};

/// Which image of the rectified pair.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Camera {
    Left,
    Right,
}

fn project(rig: &RectifiedRig, camera: Camera, p: &Point3<f64>) -> Point2<f64> {
    match camera {
        Camera::Left => rig.project_left(p),
        Camera::Right => rig.project_right(p),
    }
}

/// Bilinear intensity at `p`, `None` outside the image.
fn sample(image: &GrayImage, p: Point2<f64>) -> Option<f64> {
    let (w, h) = (f64::from(image.width()), f64::from(image.height()));
    if !(p.x >= 0.0 && p.y >= 0.0 && p.x < w - 1.0 && p.y < h - 1.0) {
        return None;
    }
    let (x0, y0) = (p.x.floor(), p.y.floor());
    let (fx, fy) = (p.x - x0, p.y - y0);
    let (xi, yi) = (x0 as u32, y0 as u32);
    let v = |x: u32, y: u32| f64::from(image.get_pixel(x, y)[0]);
    Some(
        v(xi, yi) * (1.0 - fx) * (1.0 - fy)
            + v(xi + 1, yi) * fx * (1.0 - fy)
            + v(xi, yi + 1) * (1.0 - fx) * fy
            + v(xi + 1, yi + 1) * fx * fy,
    )
}

/// The image band along the axis in which the ends are looked for: through `origin` along the
/// unit direction `u`, `half_width_px` to each side.
struct Band {
    origin: Point2<f64>,
    u: Vector2<f64>,
    half_width_px: f64,
}

impl Band {
    fn along(&self, p: &Point2<f64>) -> f64 {
        (p - self.origin).dot(&self.u)
    }

    fn across(&self, p: &Point2<f64>) -> f64 {
        let w = Vector2::new(-self.u.y, self.u.x);
        (p - self.origin).dot(&w)
    }
}

/// Where the spring's shadow falls: from the light, onto the surface it rests on, taken flat at
/// the height of its lowest point (the floor, a block, the top of a pedestal).
struct Shadow {
    light: Point3<f64>,
    support_height_mm: f64,
}

/// The outer rim of an end face.
struct Rim {
    center: Point3<f64>,
    axis: Vector3<f64>,
    radius_mm: f64,
}

/// How far along the band the dark silhouette at one end reaches, px from the band's origin:
/// the largest (`sign` +1) or smallest (`sign` -1) projection, within the band, of the outer rim
/// `rim` and, when the light is known, of that rim's shadow (a spring on a
/// flat support casts its shadow past its end away from the light).
fn rim_extent(
    rig: &RectifiedRig,
    camera: Camera,
    shadow: Option<&Shadow>,
    rim: &Rim,
    band: &Band,
    sign: f64,
) -> f64 {
    let (e1, e2) = super::optics::across_axis(&rim.axis);
    let plane = &rig.reference_plane;
    let n = plane.normal_vector();
    let mut points: Vec<Point2<f64>> = Vec::with_capacity(96);
    for k in 0..48 {
        let w = std::f64::consts::TAU * f64::from(k) / 48.0;
        let q = rim.center + (e1 * w.cos() + e2 * w.sin()) * rim.radius_mm;
        points.push(project(rig, camera, &q));
        if let Some(Shadow {
            light,
            support_height_mm,
        }) = shadow
        {
            let ray = q - light;
            let (h, down) = (plane.height_mm(&q) - support_height_mm, n.dot(&ray));
            if h > 0.01 && down > 1e-9 {
                points.push(project(rig, camera, &(q + ray * (h / down))));
            }
        }
    }
    // Within the band if any point is, else all of them.
    let reach = |p: &&Point2<f64>| sign * band.along(p);
    let within = points
        .iter()
        .filter(|p| band.across(p).abs() <= band.half_width_px)
        .map(|p| reach(&p))
        .fold(f64::MIN, f64::max);
    let best = if within > f64::MIN {
        within
    } else {
        points.iter().map(|p| reach(&p)).fold(f64::MIN, f64::max)
    };
    sign * best
}

/// What one image says about the spring's ends: the shift of the centre along the axis, mm,
/// that puts the modelled silhouette's ends where the image shows them.
#[derive(Debug, Clone, Copy, PartialEq)]
struct EndShifts {
    /// From the end toward +axis, mm.
    plus_mm: f64,
    /// From the end toward -axis, mm.
    minus_mm: f64,
}

/// The band across the image axis, sampled one column at a time: mean and spread of the
/// intensities across the band at a point along the axis, every other pixel across.
struct Columns<'a> {
    image: &'a GrayImage,
    origin: Point2<f64>,
    u: Vector2<f64>,
    w: Vector2<f64>,
    half_steps: i32,
}

impl Columns<'_> {
    /// Mean and spread at `t_px` along the axis from the origin; `None` off the image.
    fn at(&self, t_px: f64) -> Option<(f64, f64)> {
        let base = self.origin + self.u * t_px;
        let (mut sum, mut sum_sq, mut n) = (0.0, 0.0, 0usize);
        for j in -self.half_steps..=self.half_steps {
            let v = sample(self.image, base + self.w * (2.0 * f64::from(j)))?;
            sum += v;
            sum_sq += v * v;
            n += 1;
        }
        let n = n.max(1) as f64;
        let mean = sum / n;
        Some((mean, (sum_sq / n - mean * mean).max(0.0).sqrt()))
    }
}

/// One end: search inward from beyond `extent_px` (the modelled end) over twice `reach_px`,
/// behind a background window of `clear_px` that must be uniform (looked at first, so that a
/// cluttered background costs little). Returns the measured end, px along the axis.
fn find_end(
    columns: &Columns,
    extent_px: f64,
    dir: f64,
    reach_px: f64,
    clear_px: f64,
    contrast: f64,
) -> Option<f64> {
    let outer = extent_px + dir * reach_px;
    // Background: the window beyond the farthest possible end.
    let window = (0..=clear_px.ceil() as usize)
        .map(|k| columns.at(outer + dir * k as f64))
        .collect::<Option<Vec<(f64, f64)>>>()?;
    if window.len() < 2 {
        return None;
    }
    let mut levels: Vec<f64> = window.iter().map(|c| c.0).collect();
    levels.sort_by(f64::total_cmp);
    let background = levels[levels.len() / 2];
    let uniform = window
        .iter()
        .all(|(m, sd)| (m - background).abs() < 0.5 * contrast && *sd < 0.5 * contrast);
    if !uniform {
        return None;
    }
    let steps = (2.0 * reach_px).ceil() as usize;
    let mut steel: Vec<Option<bool>> = vec![None; steps + 3];
    let mut steel_at = |k: usize| -> bool {
        *steel[k].get_or_insert_with(|| {
            columns
                .at(outer - dir * k as f64)
                .is_some_and(|(m, sd)| (m - background).abs() >= contrast || sd >= contrast)
        })
    };
    // Inward from the outer edge: the first step that is steel and stays steel for 3 px.
    (0..=steps)
        .find(|&k| steel_at(k) && steel_at(k + 1) && steel_at(k + 2))
        .map(|k| outer - dir * k as f64 + 0.5 * dir)
}

/// Measures both ends in one image.
fn end_shifts(
    rig: &RectifiedRig,
    camera: Camera,
    image: &GrayImage,
    spring: &SpringSpec,
    config: &PoseConfig,
    pose: &Pose,
) -> Option<EndShifts> {
    let half = 0.5 * spring.free_length_mm;
    let outer = 0.5 * spring.outer_diameter_mm;
    let c = pose.center;
    let a = pose.axis;
    let pc = project(rig, camera, &c);
    let (pp, pm) = (
        project(rig, camera, &(c + a * half)),
        project(rig, camera, &(c - a * half)),
    );
    let length_px = (pp - pm).norm();
    // px per mm at the spring, across the view.
    let scale = rig.focal_px / c.z.max(1.0);
    if length_px < 0.5 * spring.free_length_mm * scale {
        return None; // steep: the ends overlap the body in the image
    }
    let u = (pp - pm) / length_px;
    let w = Vector2::new(-u.y, u.x);
    let band_px = (0.3 * spring.outer_diameter_mm * scale).max(2.0);
    let band = Band {
        origin: pc,
        u,
        half_width_px: band_px,
    };
    let theta = pose.theta_deg.to_radians();
    let shadow = config.light_mm.map(|light| Shadow {
        light: Point3::from(light),
        support_height_mm: (pose.height_mm - half * theta.sin() - outer * theta.cos()).max(0.0),
    });
    let extent = |end: Point3<f64>, sign: f64| {
        let rim = Rim {
            center: end,
            axis: a,
            radius_mm: outer,
        };
        rim_extent(rig, camera, shadow.as_ref(), &rim, &band, sign)
    };
    let (e_plus, e_minus) = (extent(c + a * half, 1.0), extent(c - a * half, -1.0));
    // How the ends move, px per mm of the centre along the axis.
    let (g_plus, g_minus) = (
        extent(c + a * (half + 1.0), 1.0) - e_plus,
        extent(c - a * (half - 1.0), -1.0) - e_minus,
    );
    if g_plus < 0.3 * scale || g_minus < 0.3 * scale {
        return None;
    }
    let reach_mm = 0.5 * spring.pitch_mm + config.ends_tolerance_mm;
    let reach_px = reach_mm * g_plus.max(g_minus);
    let clear_px = config.ends_clear_mm * scale;
    let columns = Columns {
        image,
        origin: pc,
        u,
        w,
        half_steps: (0.5 * band_px).ceil() as i32,
    };
    let contrast = config.ends_min_contrast;
    let plus = find_end(&columns, e_plus, 1.0, reach_px, clear_px, contrast)?;
    let minus = find_end(&columns, e_minus, -1.0, reach_px, clear_px, contrast)?;
    Some(EndShifts {
        plus_mm: (plus - e_plus) / g_plus,
        minus_mm: (minus - e_minus) / g_minus,
    })
}

/// Moves a side spring's centre along its axis to where its silhouette's ends put it, when both
/// images (or one, where the other shows no clear background) show both ends against a uniform
/// background, and the ends agree within `ends_tolerance_mm` in each image and between them.
/// Returns the shift applied, mm along `axis`.
pub fn refine_along_axis(
    rig: &RectifiedRig,
    spring: &SpringSpec,
    config: &PoseConfig,
    images: (&GrayImage, &GrayImage),
    pose: &mut Pose,
) -> Option<f64> {
    if !config.refine_ends {
        return None;
    }
    let tol = config.ends_tolerance_mm;
    // An image that shows both ends must agree with itself; one that shows them not at all
    // (clutter, off the image) says nothing.
    let measured: Vec<EndShifts> = [(Camera::Left, images.0), (Camera::Right, images.1)]
        .into_iter()
        .filter_map(|(camera, image)| end_shifts(rig, camera, image, spring, config, pose))
        .collect();
    if measured
        .iter()
        .any(|s| (s.plus_mm - s.minus_mm).abs() > tol)
    {
        return None;
    }
    let shifts: Vec<f64> = measured
        .iter()
        .map(|s| 0.5 * (s.plus_mm + s.minus_mm))
        .collect();
    let shift = match shifts.as_slice() {
        [one] => *one,
        [l, r] if (l - r).abs() <= tol => 0.5 * (l + r),
        _ => return None,
    };
    if shift.abs() > 0.5 * spring.pitch_mm + tol {
        return None;
    }
    pose.center += pose.axis * shift;
    pose.height_mm = rig.reference_plane.height_mm(&pose.center);
    Some(shift)
}
