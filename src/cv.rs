//! Thin helpers between our image types and OpenCV `Mat`s.
//!
//! The pipeline keeps images as [`image::GrayImage`] (owned, row-major, 8-bit) and hands OpenCV
//! borrowed views of them, so no pixel is copied to call an OpenCV function.

use image::GrayImage;
use opencv::boxed_ref::BoxedRef;
use opencv::core::Mat;
use opencv::prelude::*;

/// Borrows a grayscale image as a single-channel 8-bit OpenCV matrix (no copy).
///
/// # Errors
/// When the image is larger than OpenCV's `i32` dimensions allow.
pub fn gray_as_mat(image: &GrayImage) -> opencv::Result<BoxedRef<'_, Mat>> {
    let (rows, cols) = dims_i32(image.height(), image.width())?;
    Mat::new_rows_cols_with_data(rows, cols, image.as_raw().as_slice())
}

/// Borrows a raw row-major 8-bit buffer of `width` x `height` as an OpenCV matrix (no copy).
///
/// # Errors
/// When the buffer length does not match the dimensions.
pub fn bytes_as_mat(data: &[u8], width: u32, height: u32) -> opencv::Result<BoxedRef<'_, Mat>> {
    let (rows, cols) = dims_i32(height, width)?;
    Mat::new_rows_cols_with_data(rows, cols, data)
}

/// Copies a single-channel 8-bit OpenCV matrix into a [`GrayImage`].
///
/// # Errors
/// When the matrix is not 8-bit single-channel or not continuous.
pub fn mat_to_gray(mat: &Mat) -> opencv::Result<GrayImage> {
    if mat.typ() != opencv::core::CV_8UC1 {
        return Err(opencv::Error::new(
            opencv::core::StsBadArg,
            format!(
                "expected an 8-bit single-channel matrix, got type {}",
                mat.typ()
            ),
        ));
    }
    let width = u32::try_from(mat.cols()).unwrap_or(0);
    let height = u32::try_from(mat.rows()).unwrap_or(0);
    let data = mat.data_bytes()?.to_vec();
    GrayImage::from_raw(width, height, data).ok_or_else(|| {
        opencv::Error::new(
            opencv::core::StsBadSize,
            "matrix data does not fill the image".to_owned(),
        )
    })
}

fn dims_i32(height: u32, width: u32) -> opencv::Result<(i32, i32)> {
    let rows = i32::try_from(height)
        .map_err(|_| opencv::Error::new(opencv::core::StsBadArg, "image too tall".to_owned()))?;
    let cols = i32::try_from(width)
        .map_err(|_| opencv::Error::new(opencv::core::StsBadArg, "image too wide".to_owned()))?;
    Ok((rows, cols))
}
