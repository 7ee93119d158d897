//! Rectification: the geometry of the rectified pair, and remapping images into it.

use super::{CalibError, CameraIntrinsics, Plane, StereoRig};
use image::GrayImage;
use nalgebra::{Matrix3, Point2, Point3};
use opencv::core::{Mat, Rect, Size};
use opencv::prelude::*;
use std::borrow::Cow;

/// Pixel maps from OpenCV's `initUndistortRectifyMap` for both cameras.
struct RemapTables {
    left_x: Mat,
    left_y: Mat,
    right_x: Mat,
    right_y: Mat,
}

/// A stereo rig after rectification: both cameras share the focal length and rows, the right
/// camera sits `baseline_mm` along +x. For an ideal rig this is the rig itself and images are
/// used unchanged.
pub struct RectifiedRig {
    /// Image width and height in pixels.
    pub image_size: [u32; 2],
    /// Focal length of both rectified cameras, in pixels (the paper's `f / P_s`).
    pub focal_px: f64,
    /// Principal point column of the rectified left camera, in pixels.
    pub cx_px: f64,
    /// Principal point row of both rectified cameras, in pixels.
    pub cy_px: f64,
    /// Principal point column of the rectified right camera, in pixels.
    pub right_cx_px: f64,
    /// Distance between the optical centres, in millimetres (the paper's `T`).
    pub baseline_mm: f64,
    /// The reference plane (bin floor) in the left rectified frame.
    pub reference_plane: Plane,
    /// Rotation from the left camera frame to the left rectified frame (OpenCV's `R1`).
    pub rect_from_left: Matrix3<f64>,
    /// Rotation from the right camera frame to the right rectified frame (OpenCV's `R2`).
    pub rect_from_right: Matrix3<f64>,
    left_raw: CameraIntrinsics,
    right_raw: CameraIntrinsics,
    tables: Option<RemapTables>,
}

/// The matrices of OpenCV's `stereoRectify` (zero disparity, `alpha = 0`) and the inputs it
/// was given, as OpenCV `Mat`s (64-bit float).
pub(super) struct RectifyMats {
    pub k1: Mat,
    pub d1: Mat,
    pub k2: Mat,
    pub d2: Mat,
    pub r: Mat,
    pub t: Mat,
    pub r1: Mat,
    pub r2: Mat,
    pub p1: Mat,
    pub p2: Mat,
    pub q: Mat,
}

fn image_size(rig: &StereoRig) -> Size {
    Size::new(
        i32::try_from(rig.image_size[0]).unwrap_or(i32::MAX),
        i32::try_from(rig.image_size[1]).unwrap_or(i32::MAX),
    )
}

/// Runs OpenCV's `stereoRectify` on `rig` as [`RectifiedRig`] does.
pub(super) fn stereo_rectify(rig: &StereoRig) -> opencv::Result<RectifyMats> {
    let size = image_size(rig);
    let mut m = RectifyMats {
        k1: mat3(&rig.left.matrix())?,
        k2: mat3(&rig.right.matrix())?,
        d1: Mat::from_slice(&rig.left.distortion)?.try_clone()?,
        d2: Mat::from_slice(&rig.right.distortion)?.try_clone()?,
        r: mat3(&rig.right_from_left.rotation_matrix())?,
        t: Mat::from_slice(&rig.right_from_left.translation_mm)?
            .t()?
            .to_mat()?,
        r1: Mat::default(),
        r2: Mat::default(),
        p1: Mat::default(),
        p2: Mat::default(),
        q: Mat::default(),
    };
    let (mut roi1, mut roi2) = (Rect::default(), Rect::default());
    opencv::calib3d::stereo_rectify(
        &m.k1,
        &m.d1,
        &m.k2,
        &m.d2,
        size,
        &m.r,
        &m.t,
        &mut m.r1,
        &mut m.r2,
        &mut m.p1,
        &mut m.p2,
        &mut m.q,
        opencv::calib3d::CALIB_ZERO_DISPARITY,
        0.0,
        size,
        Some(&mut roi1),
        Some(&mut roi2),
    )?;
    Ok(m)
}

fn matrix3_of(mat: &Mat) -> opencv::Result<Matrix3<f64>> {
    let mut m = Matrix3::identity();
    for row in 0..3_usize {
        for col in 0..3_usize {
            m[(row, col)] = read_f64(mat, row as i32, col as i32)?;
        }
    }
    Ok(m)
}

impl std::fmt::Debug for RectifiedRig {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RectifiedRig")
            .field("image_size", &self.image_size)
            .field("focal_px", &self.focal_px)
            .field("cx_px", &self.cx_px)
            .field("cy_px", &self.cy_px)
            .field("right_cx_px", &self.right_cx_px)
            .field("baseline_mm", &self.baseline_mm)
            .field("remaps", &self.tables.is_some())
            .finish_non_exhaustive()
    }
}

fn cv_err(context: &str) -> impl FnOnce(opencv::Error) -> CalibError + '_ {
    move |source| CalibError::OpenCv {
        context: context.to_owned(),
        source,
    }
}

pub(super) fn mat3(m: &Matrix3<f64>) -> opencv::Result<Mat> {
    Mat::from_slice_2d(&[
        [m[(0, 0)], m[(0, 1)], m[(0, 2)]],
        [m[(1, 0)], m[(1, 1)], m[(1, 2)]],
        [m[(2, 0)], m[(2, 1)], m[(2, 2)]],
    ])
}

fn read_f64(mat: &Mat, row: i32, col: i32) -> opencv::Result<f64> {
    mat.at_2d::<f64>(row, col).copied()
}

impl RectifiedRig {
    /// Computes the rectified geometry of `rig` and, unless the rig is ideal, the remap tables.
    ///
    /// # Errors
    /// [`CalibError::OpenCv`] when OpenCV's `stereoRectify` or `initUndistortRectifyMap` fails.
    pub fn new(rig: &StereoRig) -> Result<Self, CalibError> {
        if rig.is_ideal() {
            return Ok(Self {
                image_size: rig.image_size,
                focal_px: rig.left.fx_px,
                cx_px: rig.left.cx_px,
                cy_px: rig.left.cy_px,
                right_cx_px: rig.right.cx_px,
                baseline_mm: -rig.right_from_left.translation_mm[0],
                reference_plane: rig.reference_plane,
                rect_from_left: Matrix3::identity(),
                rect_from_right: Matrix3::identity(),
                left_raw: rig.left.clone(),
                right_raw: rig.right.clone(),
                tables: None,
            });
        }
        Self::with_opencv(rig).map_err(cv_err("rectifying the stereo rig"))
    }

    fn with_opencv(rig: &StereoRig) -> opencv::Result<Self> {
        let size = image_size(rig);
        let RectifyMats {
            k1,
            d1,
            k2,
            d2,
            r1,
            r2,
            p1,
            p2,
            ..
        } = stereo_rectify(rig)?;
        let mut tables = RemapTables {
            left_x: Mat::default(),
            left_y: Mat::default(),
            right_x: Mat::default(),
            right_y: Mat::default(),
        };
        opencv::calib3d::init_undistort_rectify_map(
            &k1,
            &d1,
            &r1,
            &p1,
            size,
            opencv::core::CV_16SC2,
            &mut tables.left_x,
            &mut tables.left_y,
        )?;
        opencv::calib3d::init_undistort_rectify_map(
            &k2,
            &d2,
            &r2,
            &p2,
            size,
            opencv::core::CV_16SC2,
            &mut tables.right_x,
            &mut tables.right_y,
        )?;
        let focal_px = read_f64(&p1, 0, 0)?;
        let baseline_mm = -read_f64(&p2, 0, 3)? / focal_px;
        let rect_from_left = matrix3_of(&r1)?;
        let rect_from_right = matrix3_of(&r2)?;
        Ok(Self {
            image_size: rig.image_size,
            focal_px,
            cx_px: read_f64(&p1, 0, 2)?,
            cy_px: read_f64(&p1, 1, 2)?,
            right_cx_px: read_f64(&p2, 0, 2)?,
            baseline_mm,
            reference_plane: rig.reference_plane.rotated(&rect_from_left),
            rect_from_left,
            rect_from_right,
            left_raw: rig.left.clone(),
            right_raw: rig.right.clone(),
            tables: Some(tables),
        })
    }

    /// True when images are used as they are (ideal rig).
    #[must_use]
    pub fn is_identity(&self) -> bool {
        self.tables.is_none()
    }

    /// Rectifies a pair; borrows the inputs unchanged for an ideal rig.
    ///
    /// # Errors
    /// [`CalibError::ImageSize`] when an image does not have the rig's size,
    /// [`CalibError::OpenCv`] when remapping fails.
    pub fn rectify_pair<'a>(
        &self,
        left: &'a GrayImage,
        right: &'a GrayImage,
    ) -> Result<(Cow<'a, GrayImage>, Cow<'a, GrayImage>), CalibError> {
        for image in [left, right] {
            if image.dimensions() != (self.image_size[0], self.image_size[1]) {
                return Err(CalibError::ImageSize {
                    actual_width: image.width(),
                    actual_height: image.height(),
                    rig_width: self.image_size[0],
                    rig_height: self.image_size[1],
                });
            }
        }
        let Some(tables) = &self.tables else {
            return Ok((Cow::Borrowed(left), Cow::Borrowed(right)));
        };
        let remap = |image: &GrayImage, map_x: &Mat, map_y: &Mat| -> opencv::Result<GrayImage> {
            let src = crate::cv::gray_as_mat(image)?;
            let mut dst = Mat::default();
            opencv::imgproc::remap(
                &src,
                &mut dst,
                map_x,
                map_y,
                opencv::imgproc::INTER_LINEAR,
                opencv::core::BORDER_CONSTANT,
                opencv::core::Scalar::all(0.0),
            )?;
            crate::cv::mat_to_gray(&dst)
        };
        let (l, r) = rayon::join(
            || remap(left, &tables.left_x, &tables.left_y),
            || remap(right, &tables.right_x, &tables.right_y),
        );
        let context = "remapping images into the rectified pair";
        Ok((
            Cow::Owned(l.map_err(cv_err(context))?),
            Cow::Owned(r.map_err(cv_err(context))?),
        ))
    }

    /// Maps a pixel of the raw (unrectified, distorted) left image to the left rectified image,
    /// as OpenCV's `undistortPoints` with `R1`, `P1`. The identity for an ideal rig.
    #[must_use]
    pub fn rectify_left_px(&self, raw_px: Point2<f64>) -> Point2<f64> {
        let n = self.left_raw.undistort_normalized(&raw_px);
        let ray = self.rect_from_left * nalgebra::Vector3::new(n.x, n.y, 1.0);
        Point2::new(
            self.focal_px * ray.x / ray.z + self.cx_px,
            self.focal_px * ray.y / ray.z + self.cy_px,
        )
    }

    /// Maps a pixel of the raw right image to the right rectified image (`R2`, `P2`).
    #[must_use]
    pub fn rectify_right_px(&self, raw_px: Point2<f64>) -> Point2<f64> {
        let n = self.right_raw.undistort_normalized(&raw_px);
        let ray = self.rect_from_right * nalgebra::Vector3::new(n.x, n.y, 1.0);
        Point2::new(
            self.focal_px * ray.x / ray.z + self.right_cx_px,
            self.focal_px * ray.y / ray.z + self.cy_px,
        )
    }

    /// Depth (z in the rectified frame) of a point seen with disparity `x_left - x_right`,
    /// equation (6) of the paper: `L = f T / (d_p P_s)`. `None` for a non-positive disparity.
    #[must_use]
    pub fn depth_mm(&self, disparity_px: f64) -> Option<f64> {
        let d = disparity_px - (self.cx_px - self.right_cx_px);
        (d > 0.0).then(|| self.focal_px * self.baseline_mm / d)
    }

    /// The disparity of a point at depth `depth_mm`, the inverse of [`Self::depth_mm`].
    #[must_use]
    pub fn disparity_px(&self, depth_mm: f64) -> f64 {
        self.focal_px * self.baseline_mm / depth_mm + (self.cx_px - self.right_cx_px)
    }

    /// Back-projects a left rectified pixel at a known depth, equation (9) of the paper.
    #[must_use]
    pub fn back_project(&self, left_px: Point2<f64>, depth_mm: f64) -> Point3<f64> {
        Point3::new(
            (left_px.x - self.cx_px) * depth_mm / self.focal_px,
            (left_px.y - self.cy_px) * depth_mm / self.focal_px,
            depth_mm,
        )
    }

    /// Triangulates a left/right pixel pair; `None` for a non-positive disparity.
    #[must_use]
    pub fn triangulate(&self, left_px: Point2<f64>, right_px: Point2<f64>) -> Option<Point3<f64>> {
        let depth = self.depth_mm(left_px.x - right_px.x)?;
        let v = 0.5 * (left_px.y + right_px.y);
        Some(self.back_project(Point2::new(left_px.x, v), depth))
    }

    /// Projects a point of the left rectified frame into the left rectified image.
    #[must_use]
    pub fn project_left(&self, p: &Point3<f64>) -> Point2<f64> {
        Point2::new(
            self.focal_px * p.x / p.z + self.cx_px,
            self.focal_px * p.y / p.z + self.cy_px,
        )
    }

    /// Projects a point of the left rectified frame into the right rectified image.
    #[must_use]
    pub fn project_right(&self, p: &Point3<f64>) -> Point2<f64> {
        Point2::new(
            self.focal_px * (p.x - self.baseline_mm) / p.z + self.right_cx_px,
            self.focal_px * p.y / p.z + self.cy_px,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ideal_rig_depth_is_equation_6() {
        let rect = RectifiedRig::new(&StereoRig::paper_env_a()).unwrap();
        assert!(rect.is_identity());
        // f T / (d P_s) with f = 16 mm, T = 51 mm, P_s = 3.45 um.
        let d = 300.0;
        let expected = 16.0 * 51.0 / (d * 3.45e-3);
        assert!((rect.depth_mm(d).unwrap() - expected).abs() < 1e-9);
        assert!((rect.disparity_px(expected) - d).abs() < 1e-9);
        assert!(rect.depth_mm(0.0).is_none());
    }

    #[test]
    fn non_ideal_rig_rectifies_to_common_rows() {
        let mut rig = StereoRig::paper_env_a();
        // Small rotation about y and a vertical offset of the right camera.
        let angle: f64 = 0.01;
        rig.right_from_left.rotation = [
            [angle.cos(), 0.0, angle.sin()],
            [0.0, 1.0, 0.0],
            [-angle.sin(), 0.0, angle.cos()],
        ];
        rig.right_from_left.translation_mm = [-51.0, 1.5, 0.5];
        rig.right.distortion = [-0.05, 0.01, 0.0, 0.0, 0.0];
        let rect = RectifiedRig::new(&rig).unwrap();
        assert!(!rect.is_identity());
        assert!(
            (rect.baseline_mm - 51.0242).abs() < 0.01,
            "{}",
            rect.baseline_mm
        );
        // A point seen by both raw cameras lands on the same row after rectification.
        let p = Point3::new(5.0, 3.0, 700.0);
        let p_rect = Point3::from(rect.rect_from_left * p.coords);
        let left = rect.project_left(&p_rect);
        let right = rect.project_right(&p_rect);
        assert!((left.y - right.y).abs() < 1e-9);
        let back = rect.triangulate(left, right).unwrap();
        assert!((back - p_rect).norm() < 1e-6);
        // Raw (distorted) pixels of the point map onto the same rectified pixels.
        let raw_left = rig.left.project(&p).unwrap();
        let raw_right = rig.right.project(&rig.right_from_left.apply(&p)).unwrap();
        assert!((rect.rectify_left_px(raw_left) - left).norm() < 1e-6);
        assert!((rect.rectify_right_px(raw_right) - right).norm() < 1e-6);
        // Against OpenCV's own undistortPoints with R2, P2.
        let mats = stereo_rectify(&rig).unwrap();
        let src =
            opencv::core::Vector::<opencv::core::Point2d>::from_iter([opencv::core::Point2d::new(
                raw_right.x,
                raw_right.y,
            )]);
        let mut dst = opencv::core::Vector::<opencv::core::Point2d>::new();
        opencv::calib3d::undistort_points_iter(
            &src,
            &mut dst,
            &mats.k2,
            &mats.d2,
            &mats.r2,
            &mats.p2,
            opencv::core::TermCriteria::new(3, 100, 1e-15).unwrap(),
        )
        .unwrap();
        let cv = dst.get(0).unwrap();
        let ours = rect.rectify_right_px(raw_right);
        assert!(
            (ours.x - cv.x).abs() < 1e-6 && (ours.y - cv.y).abs() < 1e-6,
            "{ours} {cv:?}"
        );
        let img = GrayImage::new(1296, 964);
        let (l, r) = rect.rectify_pair(&img, &img).unwrap();
        assert_eq!(l.dimensions(), (1296, 964));
        assert_eq!(r.dimensions(), (1296, 964));
        let small = GrayImage::new(10, 10);
        assert!(matches!(
            rect.rectify_pair(&small, &img),
            Err(CalibError::ImageSize { .. })
        ));
    }
}
