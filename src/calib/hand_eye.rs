//! Camera to robot: the rigid transform `robot_from_camera` fitted to points measured in both
//! frames (an eye-to-hand cell: the cameras are fixed above the bin, the robot touches or
//! carries targets that the cameras locate).
//!
//! The fit is the Kabsch / Umeyama least-squares rotation and translation (no scale) from the
//! SVD of the cross-covariance of the centred point sets, with the sign of the last singular
//! vector chosen so that the rotation is proper (det = +1), never a reflection.
//!
//! The camera frame is the frame detections are reported in: the **left rectified** camera
//! frame (the left camera frame itself for an ideal rig), millimetres. So
//! `p_robot = robot_from_camera * center_mm` turns a detection into a robot target.

use nalgebra::{Matrix3, Point3, Vector3};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Point sets whose centred camera points have a second-largest to largest singular value
/// ratio below this are refused as (nearly) collinear: the rotation about their line would be
/// fixed by the noise. 0.02 is a spread 50 times longer than it is wide (e.g. points along a
/// 500 mm line within 10 mm of it). Coplanar sets are fine (three points always are).
pub const MIN_SPREAD_RATIO: f64 = 0.02;

/// The fewest point pairs a rigid fit accepts.
pub const MIN_POINTS: usize = 3;

/// One point measured in both frames.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PointPair {
    /// The point in the camera frame (left rectified), mm.
    pub camera_mm: Point3<f64>,
    /// The same point in the robot's base frame, mm.
    pub robot_mm: Point3<f64>,
}

/// How well a stored `robot_from_camera` fitted its points.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RigidFitResiduals {
    /// Number of point pairs fitted.
    pub points: usize,
    /// RMS distance between the robot points and the transformed camera points, mm.
    pub rms_mm: f64,
    /// The largest of those distances, mm.
    pub max_mm: f64,
    /// The distance of each point, in the order of the points file, mm.
    pub residuals_mm: Vec<f64>,
}

/// A rigid transform from the camera frame into the robot's base frame:
/// `p_robot = rotation * p_camera + translation_mm`. Stored in the calibration file as the
/// optional field `robot_from_camera`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotFromCamera {
    /// Rotation matrix, row-major.
    pub rotation: [[f64; 3]; 3],
    /// Translation, mm: where the camera frame's origin lies in the robot frame.
    pub translation_mm: [f64; 3],
    /// The residuals of the fit that gave this transform, when it was fitted.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fit: Option<RigidFitResiduals>,
}

impl RobotFromCamera {
    /// The rotation as a matrix.
    #[must_use]
    pub fn rotation_matrix(&self) -> Matrix3<f64> {
        let r = &self.rotation;
        Matrix3::new(
            r[0][0], r[0][1], r[0][2], r[1][0], r[1][1], r[1][2], r[2][0], r[2][1], r[2][2],
        )
    }

    /// Maps a camera-frame point into the robot frame.
    #[must_use]
    pub fn apply(&self, p_camera_mm: &Point3<f64>) -> Point3<f64> {
        Point3::from(
            self.rotation_matrix() * p_camera_mm.coords + Vector3::from(self.translation_mm),
        )
    }
}

/// Why a rigid fit was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RigidFitError {
    /// Fewer than [`MIN_POINTS`] pairs.
    #[error("need at least {MIN_POINTS} point pairs to fit robot_from_camera, got {0}")]
    TooFewPoints(usize),
    /// A coordinate is NaN, infinite or beyond [`MAX_COORDINATE_MM`].
    #[error("point {index}: coordinates must be finite numbers within {MAX_COORDINATE_MM} mm")]
    NotFinite {
        /// 0-based index of the pair.
        index: usize,
    },
    /// The camera points (nearly) coincide.
    #[error("the camera points all coincide (spread {spread_mm:.3} mm): nothing to fit")]
    Coincident {
        /// RMS distance of the camera points from their centroid, mm.
        spread_mm: f64,
    },
    /// The robot points (nearly) coincide.
    #[error("the robot points all coincide (spread {spread_mm:.3} mm): nothing to fit")]
    RobotCoincident {
        /// RMS distance of the robot points from their centroid, mm.
        spread_mm: f64,
    },
    /// The robot points lie (nearly) on one line.
    #[error(
        "the robot points are nearly collinear (second to largest singular value {ratio:.4}, \
         below {MIN_SPREAD_RATIO}): the rotation about their line is undetermined; touch points \
         off the line"
    )]
    RobotCollinear {
        /// Second-largest over largest singular value of the centred robot points.
        ratio: f64,
    },
    /// The camera points lie (nearly) on one line.
    #[error(
        "the camera points are nearly collinear (second to largest singular value {ratio:.4}, \
         below {MIN_SPREAD_RATIO}): the rotation about their line is undetermined; add points \
         off the line"
    )]
    Collinear {
        /// Second-largest over largest singular value of the centred camera points.
        ratio: f64,
    },
}

/// A fitted transform with its residuals.
#[derive(Debug, Clone, PartialEq)]
pub struct RigidFit {
    /// The transform, with `fit` filled in.
    pub transform: RobotFromCamera,
    /// The residual of each point, mm (same as `transform.fit.residuals_mm`).
    pub residuals_mm: Vec<f64>,
    /// RMS residual, mm.
    pub rms_mm: f64,
    /// Largest residual, mm.
    pub max_mm: f64,
}

/// The largest coordinate of a point accepted, mm.
pub const MAX_COORDINATE_MM: f64 = 100_000.0;

/// How far points spread about `mean`: their RMS distance from it, mm, and the ratio of the
/// second-largest to the largest singular value of the centred set (0 on a line).
fn spread_of(points: impl Iterator<Item = Point3<f64>>, mean: &Vector3<f64>) -> (f64, f64) {
    let mut n = 0.0;
    let scatter = points.fold(Matrix3::zeros(), |s, p| {
        n += 1.0;
        let c = p.coords - mean;
        s + c * c.transpose()
    });
    let mut spread = scatter.symmetric_eigenvalues().map(|v| v.max(0.0).sqrt());
    spread.as_mut_slice().sort_by(|a, b| b.total_cmp(a));
    let rms = (spread.iter().map(|s| s * s).sum::<f64>() / f64::max(n, 1.0)).sqrt();
    let ratio = if spread[0] > 0.0 {
        spread[1] / spread[0]
    } else {
        0.0
    };
    (rms, ratio)
}

/// Refuses camera or robot point sets that coincide or lie on a line; the camera points' RMS
/// spread, mm.
fn check_spread(
    pairs: &[PointPair],
    cam_mean: &Vector3<f64>,
    robot_mean: &Vector3<f64>,
) -> Result<f64, RigidFitError> {
    let (spread_mm, ratio) = spread_of(pairs.iter().map(|p| p.camera_mm), cam_mean);
    if spread_mm < 1e-9 {
        return Err(RigidFitError::Coincident { spread_mm });
    }
    if ratio < MIN_SPREAD_RATIO {
        return Err(RigidFitError::Collinear { ratio });
    }
    let (robot_spread_mm, robot_ratio) = spread_of(pairs.iter().map(|p| p.robot_mm), robot_mean);
    if robot_spread_mm < 1e-9 {
        return Err(RigidFitError::RobotCoincident {
            spread_mm: robot_spread_mm,
        });
    }
    if robot_ratio < MIN_SPREAD_RATIO {
        return Err(RigidFitError::RobotCollinear { ratio: robot_ratio });
    }
    Ok(spread_mm)
}

/// Fits `robot_from_camera` to point pairs by least squares (Kabsch / Umeyama without scale).
///
/// # Errors
/// [`RigidFitError`] for fewer than three pairs, coordinates that are not finite or beyond
/// [`MAX_COORDINATE_MM`], or camera or robot points that coincide or are nearly collinear (see
/// [`MIN_SPREAD_RATIO`]).
pub fn fit_robot_from_camera(pairs: &[PointPair]) -> Result<RigidFit, RigidFitError> {
    if pairs.len() < MIN_POINTS {
        return Err(RigidFitError::TooFewPoints(pairs.len()));
    }
    let sane = |v: &f64| v.is_finite() && v.abs() <= MAX_COORDINATE_MM;
    if let Some(index) = pairs
        .iter()
        .position(|p| !(p.camera_mm.iter().all(sane) && p.robot_mm.iter().all(sane)))
    {
        return Err(RigidFitError::NotFinite { index });
    }
    let n = pairs.len() as f64;
    let cam_mean = pairs
        .iter()
        .fold(Vector3::zeros(), |s, p| s + p.camera_mm.coords)
        / n;
    let robot_mean = pairs
        .iter()
        .fold(Vector3::zeros(), |s, p| s + p.robot_mm.coords)
        / n;
    let spread_mm = check_spread(pairs, &cam_mean, &robot_mean)?;
    // Cross-covariance H = sum (c - c_mean) (r - r_mean)^T; R = V diag(1, 1, d) U^T.
    let h = pairs.iter().fold(Matrix3::zeros(), |s, p| {
        s + (p.camera_mm.coords - cam_mean) * (p.robot_mm.coords - robot_mean).transpose()
    });
    let svd = h.svd(true, true);
    let (Some(u), Some(v_t)) = (svd.u, svd.v_t) else {
        return Err(RigidFitError::Coincident { spread_mm });
    };
    let v = v_t.transpose();
    let d = (v * u.transpose()).determinant().signum();
    let rotation = v * Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, d)) * u.transpose();
    let translation = robot_mean - rotation * cam_mean;
    let residuals_mm: Vec<f64> = pairs
        .iter()
        .map(|p| (rotation * p.camera_mm.coords + translation - p.robot_mm.coords).norm())
        .collect();
    let rms_mm = (residuals_mm.iter().map(|r| r * r).sum::<f64>() / n).sqrt();
    let max_mm = residuals_mm.iter().copied().fold(0.0, f64::max);
    let rows = |m: &Matrix3<f64>| {
        [
            [m[(0, 0)], m[(0, 1)], m[(0, 2)]],
            [m[(1, 0)], m[(1, 1)], m[(1, 2)]],
            [m[(2, 0)], m[(2, 1)], m[(2, 2)]],
        ]
    };
    Ok(RigidFit {
        transform: RobotFromCamera {
            rotation: rows(&rotation),
            translation_mm: [translation.x, translation.y, translation.z],
            fit: Some(RigidFitResiduals {
                points: pairs.len(),
                rms_mm,
                max_mm,
                residuals_mm: residuals_mm.clone(),
            }),
        },
        residuals_mm,
        rms_mm,
        max_mm,
    })
}

/// The columns of a points file, in the order written.
pub const POINT_COLUMNS: [&str; 6] = [
    "cam_x_mm",
    "cam_y_mm",
    "cam_z_mm",
    "robot_x_mm",
    "robot_y_mm",
    "robot_z_mm",
];

/// Reads a points file: a CSV table with the columns [`POINT_COLUMNS`] (any order, extra
/// columns ignored; format in `docs/formats.md`).
///
/// # Errors
/// [`crate::csvfile::CsvError`] naming the file, line and column of a bad value.
pub fn load_point_pairs(path: &Path) -> Result<Vec<PointPair>, crate::csvfile::CsvError> {
    let table = crate::csvfile::read_numeric(path, &POINT_COLUMNS, &[])?;
    Ok(table
        .rows
        .into_iter()
        .map(|row| {
            let v = row.required;
            PointPair {
                camera_mm: Point3::new(v[0], v[1], v[2]),
                robot_mm: Point3::new(v[3], v[4], v[5]),
            }
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Rotation3, Unit};
    use rand::{Rng, SeedableRng};

    fn gaussian(rng: &mut impl Rng) -> f64 {
        // Box-Muller.
        let u1: f64 = rng.random_range(f64::EPSILON..1.0);
        let u2: f64 = rng.random_range(0.0..1.0);
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }

    /// A camera looking down at a bin, seen from a robot base beside it.
    fn known() -> (Rotation3<f64>, Vector3<f64>) {
        let axis = Unit::new_normalize(Vector3::new(0.3, -0.8, 0.5));
        (
            Rotation3::from_axis_angle(&axis, 2.4),
            Vector3::new(612.0, -148.5, 903.2),
        )
    }

    fn pairs(camera: &[Point3<f64>], noise_mm: f64, rng: &mut impl Rng) -> Vec<PointPair> {
        let (r, t) = known();
        camera
            .iter()
            .map(|c| {
                let noise = Vector3::new(gaussian(rng), gaussian(rng), gaussian(rng)) * noise_mm;
                PointPair {
                    camera_mm: *c,
                    robot_mm: Point3::from(r * c.coords + t + noise),
                }
            })
            .collect()
    }

    fn rotation_error_deg(fit: &RigidFit) -> f64 {
        let (r, _) = known();
        let est = fit.transform.rotation_matrix();
        let delta = r.matrix().transpose() * est;
        ((delta.trace() - 1.0) / 2.0)
            .clamp(-1.0, 1.0)
            .acos()
            .to_degrees()
    }

    #[test]
    fn recovers_a_known_transform_within_the_noise() {
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(5);
        // 20 points through the working volume: 300 x 200 mm, 600-800 mm from the camera.
        let camera: Vec<Point3<f64>> = (0..20)
            .map(|_| {
                Point3::new(
                    rng.random_range(-150.0..150.0),
                    rng.random_range(-100.0..100.0),
                    rng.random_range(600.0..800.0),
                )
            })
            .collect();
        let noise_mm = 0.3;
        let set = pairs(&camera, noise_mm, &mut rng);
        let fit = fit_robot_from_camera(&set).unwrap();
        let (_, t) = known();
        let rot_err = rotation_error_deg(&fit);
        assert!(rot_err < 0.1, "rotation off by {rot_err} deg");
        let est = fit.transform.rotation_matrix();
        assert!((est.determinant() - 1.0).abs() < 1e-12);
        assert!((est.transpose() * est - Matrix3::identity()).abs().max() < 1e-12);
        // Where the fitted transform puts the middle of the volume, against the truth.
        let (r, _) = known();
        let mid = Point3::new(0.0, 0.0, 700.0);
        let err_mm = (fit.transform.apply(&mid) - Point3::from(r * mid.coords + t)).norm();
        assert!(err_mm < 0.3, "middle of the volume off by {err_mm} mm");
        // Residuals are the noise: 3D noise of sigma 0.3 mm has RMS norm 0.52 mm, less the
        // six degrees of freedom fitted away.
        let expected = noise_mm * 3f64.sqrt() * ((20.0 - 6.0 / 3.0) / 20.0_f64).sqrt();
        assert!(
            (fit.rms_mm - expected).abs() < 0.4 * expected,
            "rms {} vs expected about {expected}",
            fit.rms_mm
        );
        assert_eq!(fit.residuals_mm.len(), 20);
        assert!(fit.max_mm >= fit.rms_mm);
        let stored = fit.transform.fit.as_ref().unwrap();
        assert_eq!(stored.points, 20);
        assert_eq!(stored.residuals_mm, fit.residuals_mm);

        // Noise-free: exact.
        let exact = fit_robot_from_camera(&pairs(&camera, 0.0, &mut rng)).unwrap();
        assert!(exact.max_mm < 1e-9, "{}", exact.max_mm);
        assert!(rotation_error_deg(&exact) < 1e-6);
    }

    #[test]
    fn three_points_suffice_and_two_do_not() {
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(1);
        let camera = [
            Point3::new(-100.0, -80.0, 700.0),
            Point3::new(120.0, -60.0, 720.0),
            Point3::new(10.0, 90.0, 690.0),
        ];
        let set = pairs(&camera, 0.0, &mut rng);
        let fit = fit_robot_from_camera(&set).unwrap();
        assert!(fit.max_mm < 1e-9);
        assert!(rotation_error_deg(&fit) < 1e-6);
        assert_eq!(
            fit_robot_from_camera(&set[..2]).unwrap_err(),
            RigidFitError::TooFewPoints(2)
        );
        assert_eq!(
            fit_robot_from_camera(&[]).unwrap_err(),
            RigidFitError::TooFewPoints(0)
        );
    }

    #[test]
    fn refuses_collinear_and_coincident_points() {
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(2);
        // Along a 400 mm line, within 2 mm of it: ratio about 0.005.
        let camera: Vec<Point3<f64>> = (0..8)
            .map(|k| {
                let s = f64::from(k) * 50.0;
                Point3::new(
                    s,
                    0.5 * s + rng.random_range(-2.0..2.0),
                    700.0 + rng.random_range(-2.0..2.0),
                )
            })
            .collect();
        let err = fit_robot_from_camera(&pairs(&camera, 0.1, &mut rng)).unwrap_err();
        let RigidFitError::Collinear { ratio } = err else {
            panic!("{err:?}");
        };
        assert!(ratio < MIN_SPREAD_RATIO);
        assert!(err.to_string().contains("collinear"));
        // Exactly collinear.
        let line: Vec<Point3<f64>> = (0..5)
            .map(|k| Point3::new(f64::from(k), 2.0 * f64::from(k), 700.0))
            .collect();
        assert!(matches!(
            fit_robot_from_camera(&pairs(&line, 0.0, &mut rng)),
            Err(RigidFitError::Collinear { .. })
        ));
        // Moving one point 40 mm off the line makes the set usable.
        let mut bent = camera.clone();
        bent[3].y += 40.0;
        fit_robot_from_camera(&pairs(&bent, 0.1, &mut rng)).unwrap();
        // All in one place.
        let same = vec![Point3::new(1.0, 2.0, 700.0); 4];
        assert!(matches!(
            fit_robot_from_camera(&pairs(&same, 0.0, &mut rng)),
            Err(RigidFitError::Coincident { .. })
        ));
        let mut nan = pairs(&bent, 0.0, &mut rng);
        nan[2].robot_mm.x = f64::NAN;
        assert_eq!(
            fit_robot_from_camera(&nan).unwrap_err(),
            RigidFitError::NotFinite { index: 2 }
        );
    }

    #[test]
    fn a_mirrored_set_still_gives_a_proper_rotation() {
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(3);
        let camera: Vec<Point3<f64>> = (0..10)
            .map(|_| {
                Point3::new(
                    rng.random_range(-100.0..100.0),
                    rng.random_range(-100.0..100.0),
                    rng.random_range(650.0..750.0),
                )
            })
            .collect();
        // Robot points mirrored in x: the best orthogonal map is a reflection.
        let set: Vec<PointPair> = camera
            .iter()
            .map(|c| PointPair {
                camera_mm: *c,
                robot_mm: Point3::new(-c.x, c.y, c.z),
            })
            .collect();
        let fit = fit_robot_from_camera(&set).unwrap();
        let r = fit.transform.rotation_matrix();
        assert!((r.determinant() - 1.0).abs() < 1e-9, "{r}");
        // A rotation cannot explain a mirror image: the residuals say so.
        assert!(fit.rms_mm > 10.0, "{}", fit.rms_mm);
    }

    #[test]
    fn points_file_round_trip_and_errors() {
        let dir = crate::fsutil::test_dir("hand-eye-csv");
        let path = dir.join("points.csv");
        std::fs::write(
            &path,
            "id,robot_x_mm,robot_y_mm,robot_z_mm,cam_x_mm,cam_y_mm,cam_z_mm\n1,10,20,30,1,2,700\n",
        )
        .unwrap();
        let pairs = load_point_pairs(&path).unwrap();
        assert_eq!(pairs[0].camera_mm, Point3::new(1.0, 2.0, 700.0));
        assert_eq!(pairs[0].robot_mm, Point3::new(10.0, 20.0, 30.0));
        std::fs::write(
            &path,
            "cam_x_mm,cam_y_mm,cam_z_mm,robot_x_mm,robot_y_mm,robot_z_mm\n1,2,3,4,5,6\n1,2,3,4,five,6\n",
        )
        .unwrap();
        let msg = load_point_pairs(&path).unwrap_err().to_string();
        assert!(
            msg.contains("points.csv") && msg.contains("line 3, column 5 (`robot_y_mm`)"),
            "{msg}"
        );
    }

    #[test]
    fn refuses_robot_points_that_coincide_or_lie_on_a_line_and_absurd_coordinates() {
        let camera = [
            Point3::new(0.0, 0.0, 700.0),
            Point3::new(100.0, 0.0, 710.0),
            Point3::new(0.0, 80.0, 720.0),
            Point3::new(60.0, 60.0, 650.0),
        ];
        let with_robot = |robot: &dyn Fn(usize) -> Point3<f64>| -> Vec<PointPair> {
            camera
                .iter()
                .enumerate()
                .map(|(i, c)| PointPair {
                    camera_mm: *c,
                    robot_mm: robot(i),
                })
                .collect()
        };
        let same = with_robot(&|_| Point3::new(400.0, 0.0, 50.0));
        let err = fit_robot_from_camera(&same).unwrap_err();
        assert!(
            matches!(err, RigidFitError::RobotCoincident { .. }),
            "{err}"
        );
        assert!(err.to_string().contains("robot points all coincide"));
        let line = with_robot(&|i| Point3::new(400.0 + 30.0 * i as f64, 0.0, 50.0));
        let err = fit_robot_from_camera(&line).unwrap_err();
        assert!(matches!(err, RigidFitError::RobotCollinear { .. }), "{err}");
        let mut huge = with_robot(&|i| Point3::new(400.0 + 30.0 * i as f64, 10.0 * i as f64, 50.0));
        huge[2].camera_mm.x = 1e308;
        let err = fit_robot_from_camera(&huge).unwrap_err();
        assert_eq!(err, RigidFitError::NotFinite { index: 2 });
        assert!(err.to_string().contains("within 100000 mm"));
    }
}
