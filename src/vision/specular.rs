//! Beyond the paper: the parallax error of a side highlight worked out from the optics instead
//! of fitted. A polished wire shows each camera its own mirror point: where the wire's surface
//! normal halves the directions to that camera and to the light. On a helix the left and the
//! right camera's mirror points on one turn lie at different angles around the axis (and so,
//! by the helix' lead, at different places along it), which is the parallax error that
//! equation (8)'s `a, b, c` stand in for. Given a first pose of the spring, [`disparity_bias_px`]
//! finds both mirror points on the turn of an observed highlight and returns how far the right
//! camera's one lies from where the right camera sees the left one's: added to the measured
//! parallax, it gives the parallax of the left camera's mirror point, whose depth
//! [`super::optics::axis_center`] then takes to the axis.

use crate::calib::RectifiedRig;
use crate::spring::SpringSpec;
use nalgebra::{Point2, Point3, Vector3};

/// Samples per turn when bracketing the mirror condition's roots round a whole turn.
const BRACKET_STEPS: usize = 48;
/// Half the window, radians around the first guess, looked at first.
const NEAR_WINDOW_RAD: f64 = std::f64::consts::FRAC_PI_4;
/// Samples in that window.
const NEAR_STEPS: usize = 6;
/// Most steps refining a root in its bracket.
const REFINE_STEPS: usize = 40;
/// A root's bracket this narrow, radians, is done with (1e-6 rad is 5 nm on a 5 mm coil
/// radius, far below what a pixel resolves).
const ROOT_TOLERANCE_RAD: f64 = 1e-6;
/// Rounds of screwing the turn along the axis onto the observed highlight.
const SCREW_STEPS: usize = 2;

/// One turn of a spring's wire centre, parametrised by the angle `s` (radians) around the
/// axis: `station + axis * lead_mm * s + coil_radius_mm * (e1 cos s + e2 sin s)`, with
/// `e2 = axis x e1`. Screwing a helix along its axis is the same as turning it, so the turn
/// through any given place can be written with `station` there.
struct Turn {
    station: Point3<f64>,
    axis: Vector3<f64>,
    e1: Vector3<f64>,
    e2: Vector3<f64>,
    lead_mm: f64,
    coil_radius_mm: f64,
    wire_radius_mm: f64,
}

impl Turn {
    fn radial(&self, s: f64) -> Vector3<f64> {
        let (sin, cos) = s.sin_cos();
        self.e1 * cos + self.e2 * sin
    }

    fn centre(&self, s: f64) -> Point3<f64> {
        self.station + self.axis * (self.lead_mm * s) + self.radial(s) * self.coil_radius_mm
    }

    fn tangent(&self, s: f64) -> Vector3<f64> {
        let (sin, cos) = s.sin_cos();
        self.axis * self.lead_mm + (self.e2 * cos - self.e1 * sin) * self.coil_radius_mm
    }

    /// The half vector at the wire near `s` (the normal a mirror point there must have) and
    /// the surface point it gives.
    fn half_vector(
        &self,
        s: f64,
        camera: &Point3<f64>,
        light: &Point3<f64>,
    ) -> Option<(Vector3<f64>, Point3<f64>)> {
        let centre = self.centre(s);
        let mut surface = centre + self.radial(s) * self.wire_radius_mm;
        let mut h = Vector3::zeros();
        for _ in 0..2 {
            h = super::optics::half_vector(&surface, camera, light)?;
            surface = centre + h * self.wire_radius_mm;
        }
        Some((h, surface))
    }

    /// The mirror condition: the wire's tangent across the half vector. Positive or negative
    /// on either side of a mirror point; `None` where the half vector is undefined.
    fn condition(&self, s: f64, camera: &Point3<f64>, light: &Point3<f64>) -> Option<f64> {
        let (h, _) = self.half_vector(s, camera, light)?;
        Some(self.tangent(s).normalize().dot(&h))
    }

    /// Whether the wire's outside faces the camera at `s` (the mirror point on the turn's near
    /// side, not the one on its far side that the coil itself hides).
    fn faces(&self, s: f64, camera: &Point3<f64>) -> bool {
        let centre = self.centre(s);
        self.radial(s).dot(&(camera - centre)) > 0.0
    }

    /// The mirror point for `camera` on the camera-facing side of the turn nearest the angle
    /// `near`: its angle and surface point. Looked for within a quarter turn of `near` first
    /// (where it almost always is: `near` is where the ray meets the coil), then round the
    /// whole turn.
    fn mirror_point(
        &self,
        near: f64,
        camera: &Point3<f64>,
        light: &Point3<f64>,
    ) -> Option<(f64, Point3<f64>)> {
        let s = self
            .facing_root(near, NEAR_WINDOW_RAD, NEAR_STEPS, camera, light)
            .or_else(|| {
                self.facing_root(near, std::f64::consts::PI, BRACKET_STEPS, camera, light)
            })?;
        let (_, surface) = self.half_vector(s, camera, light)?;
        Some((s, surface))
    }

    /// The camera-facing root of the mirror condition within `half_window` of `near` nearest
    /// it, bracketed in `steps` steps.
    fn facing_root(
        &self,
        near: f64,
        half_window: f64,
        steps: usize,
        camera: &Point3<f64>,
        light: &Point3<f64>,
    ) -> Option<f64> {
        let step = 2.0 * half_window / steps as f64;
        let start = near - half_window;
        let mut best: Option<(f64, f64)> = None;
        let mut prev = (start, self.condition(start, camera, light));
        for i in 1..=steps {
            let s = start + step * i as f64;
            let here = (s, self.condition(s, camera, light));
            if let ((s0, Some(f0)), (s1, Some(f1))) = (prev, here)
                && f0.signum() != f1.signum()
            {
                let root = self.refine(s0, f0, s1, f1, camera, light);
                if self.faces(root, camera) {
                    let off = (root - near).abs();
                    if best.is_none_or(|(_, b)| off < b) {
                        best = Some((root, off));
                    }
                }
            }
            prev = here;
        }
        best.map(|(s, _)| s)
    }

    /// A root of the mirror condition in the bracket `[lo, hi]` (values of opposite sign at
    /// its ends): the Illinois variant of regula falsi, which keeps the bracket and converges
    /// in a handful of steps on this smooth function.
    fn refine(
        &self,
        mut lo: f64,
        mut f_lo: f64,
        mut hi: f64,
        mut f_hi: f64,
        camera: &Point3<f64>,
        light: &Point3<f64>,
    ) -> f64 {
        let mut side = 0i8;
        for _ in 0..REFINE_STEPS {
            if (hi - lo).abs() < ROOT_TOLERANCE_RAD || f_hi == f_lo {
                break;
            }
            let s = (lo * f_hi - hi * f_lo) / (f_hi - f_lo);
            let Some(f) = self.condition(s, camera, light) else {
                break;
            };
            if f.signum() == f_lo.signum() {
                (lo, f_lo) = (s, f);
                if side == -1 {
                    f_hi *= 0.5;
                }
                side = -1;
            } else {
                (hi, f_hi) = (s, f);
                if side == 1 {
                    f_lo *= 0.5;
                }
                side = 1;
            }
            if f.abs() < 1e-13 {
                return s;
            }
        }
        0.5 * (lo + hi)
    }
}

/// The left and right cameras' mirror points on the turn of a spring (axis through `center`
/// along `axis`) where the left image's ray through `left_px` (a side highlight, rectified px)
/// meets the coil; `None` when either camera has none on that turn's near side. The turn is
/// found from the ray, not from a triangulated point, since a point's depth carries exactly the
/// parallax error being worked out (on an inclined spring, some along the axis too).
#[must_use]
pub fn mirror_points(
    rig: &RectifiedRig,
    spring: &SpringSpec,
    center: &Point3<f64>,
    axis: &Vector3<f64>,
    left_px: &Point2<f64>,
    light_mm: &Point3<f64>,
) -> Option<(Point3<f64>, Point3<f64>)> {
    let (turn, angle, left) = left_turn(rig, spring, center, axis, left_px, light_mm)?;
    let right_camera = Point3::new(rig.baseline_mm, 0.0, 0.0);
    let right = turn.mirror_point(angle, &right_camera, light_mm)?;
    Some((left, right.1))
}

/// The left camera's mirror point alone, as [`mirror_points`] finds it (for what needs no
/// right one: reading a highlight's place along the axis).
#[must_use]
pub fn left_mirror_point(
    rig: &RectifiedRig,
    spring: &SpringSpec,
    center: &Point3<f64>,
    axis: &Vector3<f64>,
    left_px: &Point2<f64>,
    light_mm: &Point3<f64>,
) -> Option<Point3<f64>> {
    left_turn(rig, spring, center, axis, left_px, light_mm).map(|(_, _, left)| left)
}

/// The turn through the left camera's mirror point for `left_px`, the point's angle on it and
/// the point.
fn left_turn(
    rig: &RectifiedRig,
    spring: &SpringSpec,
    center: &Point3<f64>,
    axis: &Vector3<f64>,
    left_px: &Point2<f64>,
    light_mm: &Point3<f64>,
) -> Option<(Turn, f64, Point3<f64>)> {
    let axis = axis.try_normalize(1e-9)?;
    let (e1, _) = super::optics::across_axis(&axis);
    let e2 = axis.cross(&e1);
    let lead_mm = spring.hand.sign() * spring.pitch_mm / std::f64::consts::TAU;
    let outside_mm = 0.5 * spring.outer_diameter_mm;
    let observed = ray_on_coil(rig, left_px, center, &axis, outside_mm)?;
    let offset = observed - center;
    let station_mm = offset.dot(&axis);
    let across = offset - axis * station_mm;
    let near = across.dot(&e2).atan2(across.dot(&e1));
    let left_camera = Point3::origin();
    // Screw the turn along the axis until the left mirror point projects onto the observed
    // pixel (along the axis' image direction; across it the pose decides): the ray's meeting
    // with the coil is only a first guess, since the mirror point on an inclined turn is not
    // where the ray meets the outer cylinder.
    let mut turn = Turn {
        station: center + axis * station_mm,
        axis,
        e1,
        e2,
        lead_mm,
        coil_radius_mm: spring.coil_radius_mm(),
        wire_radius_mm: 0.5 * spring.wire_diameter_mm,
    };
    let mut station_mm = station_mm;
    let mut left = turn.mirror_point(near, &left_camera, light_mm)?;
    for _ in 0..SCREW_STEPS {
        let seen = rig.project_left(&left.1);
        let per_mm = rig.project_left(&(left.1 + axis)) - seen;
        let norm_sq = per_mm.norm_squared();
        if norm_sq < 1e-6 {
            break; // the axis points at the camera: nothing to screw along in the image
        }
        station_mm += (left_px - seen).dot(&per_mm) / norm_sq;
        turn.station = center + axis * (station_mm - lead_mm * left.0);
        left = turn.mirror_point(left.0, &left_camera, light_mm)?;
    }
    Some((turn, left.0, left.1))
}

/// Where the left camera's ray through `left_px` first meets the cylinder of `radius_mm` about
/// the line through `center` along the unit `axis` (the coil's outside, where its top-of-turn
/// highlights are); where it misses (the first pose is off), its point nearest the line.
fn ray_on_coil(
    rig: &RectifiedRig,
    left_px: &Point2<f64>,
    center: &Point3<f64>,
    axis: &Vector3<f64>,
    radius_mm: f64,
) -> Option<Point3<f64>> {
    let ray = rig.back_project(*left_px, 1.0).coords;
    let across = |v: Vector3<f64>| v - axis * v.dot(axis);
    let (d, c) = (across(ray), across(-center.coords));
    // |t d + c| = radius, the first root.
    let (a, b) = (d.dot(&d), d.dot(&c));
    if a < 1e-12 {
        return None;
    }
    let disc = b * b - a * (c.dot(&c) - radius_mm * radius_mm);
    let t = if disc >= 0.0 {
        (-b - disc.sqrt()) / a
    } else {
        -b / a
    };
    Some(Point3::from(ray * t))
}

/// How much to add to a side highlight's measured parallax, px, for it to be the parallax of
/// the left camera's mirror point: the right image's x of the right camera's mirror point
/// minus that of the left camera's (see the module doc). `None` as for [`mirror_points`].
#[must_use]
pub fn disparity_bias_px(
    rig: &RectifiedRig,
    spring: &SpringSpec,
    center: &Point3<f64>,
    axis: &Vector3<f64>,
    left_px: &Point2<f64>,
    light_mm: &Point3<f64>,
) -> Option<f64> {
    let (left, right) = mirror_points(rig, spring, center, axis, left_px, light_mm)?;
    Some(rig.project_right(&right).x - rig.project_right(&left).x)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::calib::StereoRig;
    use crate::vision::optics::testing::{both_hands, true_highlight};

    fn rig() -> RectifiedRig {
        RectifiedRig::new(&StereoRig::paper_env_a()).unwrap()
    }

    /// A lying spring straight under the middle of the rig, light halfway between the
    /// cameras: both mirror points sit on top of the turn, mirror images of each other across
    /// the rig's middle, so the right one lies toward the right camera.
    #[test]
    fn mirror_points_of_a_lying_spring_lean_toward_their_cameras() {
        let rig = rig();
        let spring = SpringSpec::paper();
        let b = rig.baseline_mm;
        let center = Point3::new(0.5 * b, 0.0, 500.0);
        // Axis along the image y: the turns run across the baseline.
        let axis = Vector3::y();
        let light = Point3::new(0.5 * b, 0.0, 0.0);
        let top = rig.project_left(&(center - Vector3::z() * spring.coil_radius_mm()));
        let (l, r) = mirror_points(&rig, &spring, &center, &axis, &top, &light).unwrap();
        // Both on the near (upper) side of the turn, within the wire of its top.
        for p in [l, r] {
            assert!(p.z < center.z - spring.coil_radius_mm(), "{p:?}");
        }
        assert!(l.x < 0.5 * b && r.x > 0.5 * b, "left {l:?} right {r:?}");
        // Symmetric about the rig's middle (the lead moves them along y alike in z).
        assert!(
            ((l.x - 0.5 * b) + (r.x - 0.5 * b)).abs() < 0.05,
            "{l:?} {r:?}"
        );
        let bias = disparity_bias_px(&rig, &spring, &center, &axis, &top, &light).unwrap();
        // The right camera's mirror point lies to the right: a positive bias, so the measured
        // parallax was too small (the highlights look deeper than the wire's top).
        assert!(bias > 0.5, "bias {bias}");
    }

    /// A convex mirror moves its mirror point between two views by its radius of curvature
    /// along the baseline times the angle between them. Across the turns (axis along y) that
    /// radius is the coil's, about 6 mm; along a lying spring's axis (axis along x) it is the
    /// wire's own, under 1 mm: the bias must be several times larger in the first case.
    #[test]
    fn the_bias_follows_the_radius_of_curvature_along_the_baseline() {
        let rig = rig();
        let spring = SpringSpec::paper();
        let b = rig.baseline_mm;
        let center = Point3::new(0.5 * b, 0.0, 500.0);
        let light = Point3::new(0.5 * b, 0.0, 0.0);
        let top = rig.project_left(&(center - Vector3::z() * spring.coil_radius_mm()));
        // Axis along y: the coil's circle lies in the x-z plane, curving along the baseline.
        let coil = disparity_bias_px(&rig, &spring, &center, &Vector3::y(), &top, &light).unwrap();
        // Axis along x: along the baseline the wire runs nearly straight (curving by the
        // wire's radius only across it).
        let wire = disparity_bias_px(&rig, &spring, &center, &Vector3::x(), &top, &light).unwrap();
        assert!(coil > 2.0 * wire, "coil {coil} wire {wire}");
        assert!(wire > 0.0, "wire {wire}");
    }

    /// The optics model of `vision::specular` against the simulator's own wire: for each
    /// camera, its mirror point found on the sampled centreline of `spring::Centreline` (the right
    /// camera's by moving the scene so that camera sits at the origin) must be where
    /// `mirror_points` puts it, given only the left highlight's pixel and the pose; and the
    /// parallax error it gives must be the difference of the two views.
    #[test]
    fn the_specular_model_finds_the_simulated_wires_mirror_points() {
        let rig = RectifiedRig::new(&StereoRig::paper_env_a()).unwrap();
        let light = Point3::new(25.5, -70.0, 0.0);
        let shift = Vector3::new(rig.baseline_mm, 0.0, 0.0);
        let center = Point3::new(30.0, 10.0, 760.0);
        for spec in both_hands() {
            let hand = spec.hand;
            for (theta_deg, heading_deg) in
                [(0.0_f64, 0.0_f64), (0.0, 90.0), (25.0, 40.0), (50.0, -60.0)]
            {
                let (t, h) = (theta_deg.to_radians(), heading_deg.to_radians());
                let tilt = nalgebra::Rotation3::rotation_between(
                    &Vector3::z(),
                    &Vector3::new(t.cos() * h.cos(), t.cos() * h.sin(), -t.sin()),
                )
                .unwrap();
                let rotation = tilt * nalgebra::Rotation3::from_axis_angle(&Vector3::z_axis(), 0.7);
                let axis = rotation * Vector3::z();
                let left = true_highlight(&spec, &center, &rotation, Some(&light));
                let right =
                    true_highlight(&spec, &(center - shift), &rotation, Some(&(light - shift)))
                        + shift;
                let left_px = rig.project_left(&left);
                let (l, r) = crate::vision::specular::mirror_points(
                    &rig, &spec, &center, &axis, &left_px, &light,
                )
                .unwrap();
                let what = format!("{hand:?} theta {theta_deg} heading {heading_deg}");
                assert!((l - left).norm() < 0.02, "{what}: left {l:?} vs {left:?}");
                assert!(
                    (r - right).norm() < 0.02,
                    "{what}: right {r:?} vs {right:?}"
                );
                let bias = crate::vision::specular::disparity_bias_px(
                    &rig, &spec, &center, &axis, &left_px, &light,
                )
                .unwrap();
                let expected = rig.project_right(&right).x - rig.project_right(&left).x;
                assert!(
                    (bias - expected).abs() < 0.05,
                    "{what}: bias {bias} vs {expected}"
                );
            }
        }
    }
}
