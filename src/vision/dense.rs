//! The pile's visible surface from dense stereo (beyond the paper): OpenCV's semi-global block
//! matching (`StereoSGBM`) on the rectified pair, sampled on a grid of pixels and
//! triangulated.
//!
//! The paper's detector finds springs from their highlights; a spring it does not recognise
//! is still steel in the way of the gripper's fingers. The wires' dark edges on the matte
//! floor give block matching enough texture to measure the surface of the whole pile, which
//! the grasp planner then keeps the fingers away from (`pick::surface::surface_obstacles`).
//! Specular highlights move between the views, so single points can be off by millimetres;
//! a planner treats them as a surface to keep clear of, not as exact geometry.

use super::VisionError;
use crate::calib::RectifiedRig;
use image::GrayImage;
use nalgebra::{Point2, Point3};
use opencv::core::Mat;
use opencv::prelude::*;

/// Settings of the dense surface.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SurfaceConfig {
    /// Matching block size, px (odd, 3 to 11).
    pub block_size_px: i32,
    /// Grid spacing of the sampled pixels, px.
    pub step_px: u32,
    /// Nearest depth to look for, mm (sets the largest disparity searched).
    pub near_depth_mm: f64,
    /// Farthest depth to look for, mm (sets the smallest disparity searched).
    pub far_depth_mm: f64,
}

/// The points of the visible surface, left rectified frame, mm: every `step_px`-th pixel
/// of the rectified left image whose disparity block matching found (OpenCV's
/// `StereoSGBM`, 3-way, with a left-right check and speckle filtering), within the depth
/// range of `config`.
///
/// # Errors
/// [`VisionError::OpenCv`] when matching fails (images of different sizes, say).
pub fn surface_points(
    rig: &RectifiedRig,
    left: &GrayImage,
    right: &GrayImage,
    config: &SurfaceConfig,
) -> Result<Vec<Point3<f64>>, VisionError> {
    let ctx = "dense stereo matching";
    // Disparity range: whole px, a multiple of 16 wide (OpenCV's rule).
    let lo = rig
        .disparity_px(config.far_depth_mm.max(1.0))
        .floor()
        .max(0.0) as i32;
    let hi = rig.disparity_px(config.near_depth_mm.max(1.0)).ceil() as i32;
    let num = (((hi - lo).max(16) + 15) / 16) * 16;
    let block = config.block_size_px.clamp(3, 11) | 1;
    let mut matcher = opencv::calib3d::StereoSGBM::create(
        lo,
        num,
        block,
        8 * block * block,
        32 * block * block,
        1,
        31,
        10,
        100,
        2,
        opencv::calib3d::StereoSGBM_MODE_SGBM_3WAY,
    )
    .map_err(VisionError::opencv(ctx))?;
    let l = crate::cv::gray_as_mat(left).map_err(VisionError::opencv(ctx))?;
    let r = crate::cv::gray_as_mat(right).map_err(VisionError::opencv(ctx))?;
    let mut disparity = Mat::default();
    matcher
        .compute(&l, &r, &mut disparity)
        .map_err(VisionError::opencv(ctx))?;
    let step = config.step_px.max(1) as usize;
    let rows = disparity.rows().max(0);
    let mut points = Vec::new();
    // Fixed point, 4 fractional bits; invalid pixels are below `lo`.
    let invalid_below = (lo * 16) as i16;
    for v in (0..rows).step_by(step) {
        let row = disparity
            .at_row::<i16>(v)
            .map_err(VisionError::opencv(ctx))?;
        for (u, &d16) in row.iter().enumerate().step_by(step) {
            if d16 < invalid_below {
                continue;
            }
            let d = f64::from(d16) / 16.0;
            // The disparity includes the principal points' offset; `depth_mm` removes it.
            let Some(depth) = rig.depth_mm(d) else {
                continue;
            };
            if depth < config.near_depth_mm || depth > config.far_depth_mm {
                continue;
            }
            points.push(rig.back_project(Point2::new(u as f64, f64::from(v)), depth));
        }
    }
    Ok(points)
}
