//! OpenCV's calibration of the pair from the corners found: each camera alone
//! (`calibrateCamera`), then the pair with those intrinsics as the starting guess
//! (`stereoCalibrate`).

use super::{Board, PairCorners};
use crate::calib::{CameraIntrinsics, RightFromLeft};
use nalgebra::Point2;
use opencv::core::{Mat, Point2f, Point3f, Size, TermCriteria, TermCriteria_Type, Vector};
use opencv::prelude::*;

/// The points as OpenCV single-precision points.
fn points2f(points: &[Point2<f64>]) -> Vector<Point2f> {
    points
        .iter()
        .map(|p| Point2f::new(p.x as f32, p.y as f32))
        .collect()
}

/// The values of a matrix as `f64`, row by row.
fn mat_values(mat: &Mat) -> opencv::Result<Vec<f64>> {
    let mut as_f64 = Mat::default();
    mat.convert_to(&mut as_f64, opencv::core::CV_64F, 1.0, 0.0)?;
    let continuous = as_f64.try_clone()?;
    Ok(continuous.data_typed::<f64>()?.to_vec())
}

/// A camera from its OpenCV matrix `k` and distortion coefficients `d`.
fn intrinsics_of(k: &Mat, d: &Mat) -> opencv::Result<CameraIntrinsics> {
    let k = mat_values(k)?;
    let d = mat_values(d)?;
    let mut distortion = [0.0; 5];
    for (dst, src) in distortion.iter_mut().zip(&d) {
        *dst = *src;
    }
    Ok(CameraIntrinsics {
        fx_px: k[0],
        fy_px: k[4],
        cx_px: k[2],
        cy_px: k[5],
        distortion,
    })
}

/// What OpenCV's calibration of a pair gives.
pub(super) struct CvCalibration {
    /// The left camera.
    pub left: CameraIntrinsics,
    /// The right camera.
    pub right: CameraIntrinsics,
    /// The right camera's pose relative to the left.
    pub right_from_left: RightFromLeft,
    /// RMS reprojection error of `stereoCalibrate` over both cameras and all pairs, px.
    pub rms_px: f64,
    /// RMS reprojection error of each camera's own `calibrateCamera`, px.
    pub mono_rms: [f64; 2],
    /// Each pair's left and right RMS reprojection errors after `stereoCalibrate`, px.
    pub per_pair_px: Vec<[f64; 2]>,
}

/// The board points, image points, image size and stopping rule shared by the OpenCV
/// calibration calls of one run.
struct CvInputs {
    /// The board's corners (mm, z = 0), once per pair.
    objects: Vector<Vector<Point3f>>,
    /// The left corners of each pair, px.
    left: Vector<Vector<Point2f>>,
    /// The right corners of each pair, px.
    right: Vector<Vector<Point2f>>,
    /// The image size.
    size: Size,
    /// When the optimisations stop.
    criteria: TermCriteria,
}

impl CvInputs {
    /// The inputs for the pairs `corners` of `board` in images of `image_size`.
    fn new(corners: &[PairCorners], board: &Board, image_size: [u32; 2]) -> opencv::Result<Self> {
        let object: Vector<Point3f> = board
            .object_points_mm()
            .iter()
            .map(|p| Point3f::new(p.x as f32, p.y as f32, 0.0))
            .collect();
        Ok(Self {
            objects: corners.iter().map(|_| object.clone()).collect(),
            left: corners.iter().map(|c| points2f(&c.left_px)).collect(),
            right: corners.iter().map(|c| points2f(&c.right_px)).collect(),
            size: Size::new(
                i32::try_from(image_size[0]).unwrap_or(i32::MAX),
                i32::try_from(image_size[1]).unwrap_or(i32::MAX),
            ),
            criteria: TermCriteria::new(
                TermCriteria_Type::COUNT as i32 | TermCriteria_Type::EPS as i32,
                100,
                1e-10,
            )?,
        })
    }
}

/// One camera's matrix, distortion and RMS reprojection error, px.
struct CameraFit {
    k: Mat,
    d: Mat,
    rms: f64,
}

/// Calibrates one camera alone from its corners `points`: a good start for the joint fit.
/// k3 stays 0: a handful of boards does not pin down a sixth-order term (fitted, it came out
/// 0.24 in one camera and -0.01 in the other on the OpenCV sample pairs, for the same RMS).
fn calibrate_mono(
    inputs: &CvInputs,
    points: &Vector<Vector<Point2f>>,
) -> opencv::Result<CameraFit> {
    let (mut k, mut d) = (Mat::default(), Mat::default());
    let (mut rvecs, mut tvecs) = (Vector::<Mat>::new(), Vector::<Mat>::new());
    let rms = opencv::calib3d::calibrate_camera(
        &inputs.objects,
        points,
        inputs.size,
        &mut k,
        &mut d,
        &mut rvecs,
        &mut tvecs,
        opencv::calib3d::CALIB_FIX_K3,
        inputs.criteria,
    )?;
    Ok(CameraFit { k, d, rms })
}

/// The pair's rotation, translation, per-pair errors and RMS error from `stereoCalibrate`.
struct StereoFit {
    r: Mat,
    t: Mat,
    per_view: Mat,
    rms: f64,
}

/// Calibrates the pair with the two cameras' fits as the starting guess, refining them.
fn calibrate_stereo(
    inputs: &CvInputs,
    left: &mut CameraFit,
    right: &mut CameraFit,
) -> opencv::Result<StereoFit> {
    let (mut r, mut t, mut e, mut f, mut per_view) = (
        Mat::default(),
        Mat::default(),
        Mat::default(),
        Mat::default(),
        Mat::default(),
    );
    let rms = opencv::calib3d::stereo_calibrate_extended(
        &inputs.objects,
        &inputs.left,
        &inputs.right,
        &mut left.k,
        &mut left.d,
        &mut right.k,
        &mut right.d,
        inputs.size,
        &mut r,
        &mut t,
        &mut e,
        &mut f,
        &mut per_view,
        opencv::calib3d::CALIB_USE_INTRINSIC_GUESS | opencv::calib3d::CALIB_FIX_K3,
        inputs.criteria,
    )?;
    Ok(StereoFit {
        r,
        t,
        per_view,
        rms,
    })
}

/// Calibrates each camera, then the pair, from the corners of the pairs used.
pub(super) fn run_opencv(
    corners: &[PairCorners],
    board: &Board,
    image_size: [u32; 2],
) -> opencv::Result<CvCalibration> {
    let inputs = CvInputs::new(corners, board, image_size)?;
    let mut left = calibrate_mono(&inputs, &inputs.left)?;
    let mut right = calibrate_mono(&inputs, &inputs.right)?;
    let stereo = calibrate_stereo(&inputs, &mut left, &mut right)?;
    let r = mat_values(&stereo.r)?;
    let t = mat_values(&stereo.t)?;
    let per_view = mat_values(&stereo.per_view)?;
    Ok(CvCalibration {
        left: intrinsics_of(&left.k, &left.d)?,
        right: intrinsics_of(&right.k, &right.d)?,
        right_from_left: RightFromLeft {
            rotation: [[r[0], r[1], r[2]], [r[3], r[4], r[5]], [r[6], r[7], r[8]]],
            translation_mm: [t[0], t[1], t[2]],
        },
        rms_px: stereo.rms,
        mono_rms: [left.rms, right.rms],
        per_pair_px: per_view.chunks(2).map(|c| [c[0], c[1]]).collect(),
    })
}
