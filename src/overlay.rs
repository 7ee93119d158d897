//! Overlay images for looking at results without the GUI: both rectified images side by side
//! with highlights, groups, end-face ellipses, correspondences and pose labels drawn
//! (OpenCV's drawing functions).

use crate::vision::highlights::HighlightClass;
use crate::vision::{PipelineOutput, SideResult, SpringKind, VisionError};
use image::RgbImage;
use opencv::core::{Mat, Point, RotatedRect, Scalar, Size2f, Vector};
use opencv::prelude::*;

/// A palette of distinct colours (RGB) for corresponding springs.
pub const PALETTE: [[u8; 3]; 10] = [
    [230, 25, 75],
    [60, 180, 75],
    [255, 225, 25],
    [0, 130, 200],
    [245, 130, 48],
    [145, 30, 180],
    [70, 240, 240],
    [240, 50, 230],
    [210, 245, 60],
    [250, 190, 212],
];

fn bgr(rgb: [u8; 3]) -> Scalar {
    Scalar::new(f64::from(rgb[2]), f64::from(rgb[1]), f64::from(rgb[0]), 0.0)
}

fn pt(p: [f64; 2], dx: i32) -> Point {
    Point::new(p[0].round() as i32 + dx, p[1].round() as i32)
}

/// The colour (RGB) in which highlights of a class are shown, here and in the workbench.
#[must_use]
pub fn class_colour(class: HighlightClass) -> [u8; 3] {
    match class {
        HighlightClass::Side => [255, 220, 0],
        HighlightClass::EndFace => [255, 0, 255],
        HighlightClass::BetweenClasses => [255, 120, 40],
        HighlightClass::TooSmall => [140, 140, 140],
        HighlightClass::TooLarge => [200, 60, 60],
    }
}

/// Colour of every label of the side's label image (index = label; background `None`).
fn label_colours(side: &SideResult) -> Vec<Option<[u8; 3]>> {
    let mut tint: Vec<Option<[u8; 3]>> = vec![None; side.highlights.items.len() + 2];
    for h in &side.highlights.items {
        if let Some(slot) = tint.get_mut(usize::try_from(h.label).unwrap_or(0)) {
            *slot = Some(class_colour(h.class));
        }
    }
    tint
}

/// The highlights of one side as an RGBA layer (row-major, 4 bytes a pixel): lit pixels in
/// their class colour, everything else transparent. The workbench lays it over the image.
///
/// # Errors
/// [`VisionError::OpenCv`] when the label image cannot be read.
pub fn class_layer_rgba(side: &SideResult) -> Result<Vec<u8>, VisionError> {
    let tint = label_colours(side);
    let labels = side
        .highlights
        .labels
        .data_typed::<i32>()
        .map_err(VisionError::opencv("reading the label image"))?;
    let mut out = vec![0_u8; labels.len() * 4];
    for (px, &label) in out.chunks_exact_mut(4).zip(labels) {
        if label <= 0 {
            continue;
        }
        if let Some(Some(c)) = tint.get(usize::try_from(label).unwrap_or(0)) {
            px.copy_from_slice(&[c[0], c[1], c[2], 255]);
        }
    }
    Ok(out)
}

/// Paints the highlights into a BGR copy of the side's image.
fn side_canvas(side: &SideResult) -> opencv::Result<Mat> {
    let gray = crate::cv::gray_as_mat(&side.image)?;
    let mut canvas = Mat::default();
    opencv::imgproc::cvt_color(&gray, &mut canvas, opencv::imgproc::COLOR_GRAY2BGR, 0)?;
    let tint = label_colours(side);
    let labels = side.highlights.labels.data_typed::<i32>()?;
    let pixels = canvas.data_bytes_mut()?;
    for (i, &label) in labels.iter().enumerate() {
        if label <= 0 {
            continue;
        }
        if let Some(Some(c)) = tint.get(usize::try_from(label).unwrap_or(0)) {
            pixels[i * 3..i * 3 + 3].copy_from_slice(&[c[2], c[1], c[0]]);
        }
    }
    Ok(canvas)
}

/// Renders the overlay of one pipeline run.
///
/// # Errors
/// [`VisionError::OpenCv`] when drawing fails.
pub fn render(output: &PipelineOutput) -> Result<RgbImage, VisionError> {
    render_cv(output).map_err(VisionError::opencv("drawing the overlay"))
}

fn render_cv(output: &PipelineOutput) -> opencv::Result<RgbImage> {
    let (left, right) = (&output.left, &output.right);
    let mut pair: Vector<Mat> = Vector::new();
    pair.push(side_canvas(left)?);
    pair.push(side_canvas(right)?);
    let mut canvas = Mat::default();
    opencv::core::hconcat(&pair, &mut canvas)?;
    let width = i32::try_from(left.image.width()).unwrap_or(0);
    let aa = opencv::imgproc::LINE_AA;
    let white = Scalar::all(230.0);

    // Unmatched groups and end faces in gray.
    for (side, dx) in [(left, 0), (right, width)] {
        for g in &side.groups {
            let pts: Vector<Point> = g
                .members
                .iter()
                .map(|&m| pt(side.highlights.items[m].centroid_px, dx))
                .collect();
            let mut all: Vector<Vector<Point>> = Vector::new();
            all.push(pts);
            opencv::imgproc::polylines(&mut canvas, &all, false, Scalar::all(150.0), 1, aa, 0)?;
        }
        for f in &side.end_faces {
            let rect = RotatedRect::new(
                opencv::core::Point2f::new(
                    f.center_px[0] as f32 + dx as f32,
                    f.center_px[1] as f32,
                ),
                Size2f::new(2.0 * f.semi_major_px as f32, 2.0 * f.semi_minor_px as f32),
                f.major_axis_rad.to_degrees() as f32,
            )?;
            opencv::imgproc::ellipse_rotated_rect(&mut canvas, rect, Scalar::all(150.0), 1, aa)?;
        }
    }
    // Detected springs in their own colour in both images.
    for s in &output.detections.springs {
        let color = bgr(PALETTE[s.id % PALETTE.len()]);
        for (side, r, dx) in [(left, &s.left, 0), (right, &s.right, width)] {
            match s.kind {
                SpringKind::Side => {
                    let g = &side.groups[r.source_id];
                    let pts: Vector<Point> = g
                        .members
                        .iter()
                        .map(|&m| pt(side.highlights.items[m].centroid_px, dx))
                        .collect();
                    let mut all: Vector<Vector<Point>> = Vector::new();
                    all.push(pts);
                    opencv::imgproc::polylines(&mut canvas, &all, false, color, 2, aa, 0)?;
                    for &m in &r.highlights {
                        opencv::imgproc::circle(
                            &mut canvas,
                            pt(side.highlights.items[m].centroid_px, dx),
                            3,
                            color,
                            1,
                            aa,
                            0,
                        )?;
                    }
                }
                SpringKind::EndFace => {
                    let f = &side.end_faces[r.source_id];
                    let rect = RotatedRect::new(
                        opencv::core::Point2f::new(
                            f.center_px[0] as f32 + dx as f32,
                            f.center_px[1] as f32,
                        ),
                        Size2f::new(2.0 * f.semi_major_px as f32, 2.0 * f.semi_minor_px as f32),
                        f.major_axis_rad.to_degrees() as f32,
                    )?;
                    opencv::imgproc::ellipse_rotated_rect(&mut canvas, rect, color, 2, aa)?;
                }
            }
            opencv::imgproc::circle(&mut canvas, pt(r.centroid_px, dx), 4, color, -1, aa, 0)?;
        }
        opencv::imgproc::line(
            &mut canvas,
            pt(s.left.centroid_px, 0),
            pt(s.right.centroid_px, width),
            color,
            1,
            aa,
            0,
        )?;
        let label = format!(
            "#{} h{:.1} t{:.0} p{:.0}",
            s.id, s.height_mm, s.theta_deg, s.phi_deg
        );
        let at = pt(
            [s.left.centroid_px[0] + 8.0, s.left.centroid_px[1] - 8.0],
            0,
        );
        opencv::imgproc::put_text(
            &mut canvas,
            &label,
            at,
            opencv::imgproc::FONT_HERSHEY_SIMPLEX,
            0.45,
            Scalar::all(0.0),
            3,
            aa,
            false,
        )?;
        opencv::imgproc::put_text(
            &mut canvas,
            &label,
            at,
            opencv::imgproc::FONT_HERSHEY_SIMPLEX,
            0.45,
            white,
            1,
            aa,
            false,
        )?;
    }
    let summary = format!(
        "{} springs | threshold {}/{} | {:.1} ms",
        output.detections.springs.len(),
        output.detections.thresholds[0],
        output.detections.thresholds[1],
        output.detections.timings_ms.total
    );
    opencv::imgproc::put_text(
        &mut canvas,
        &summary,
        Point::new(10, 24),
        opencv::imgproc::FONT_HERSHEY_SIMPLEX,
        0.7,
        Scalar::all(0.0),
        4,
        aa,
        false,
    )?;
    opencv::imgproc::put_text(
        &mut canvas,
        &summary,
        Point::new(10, 24),
        opencv::imgproc::FONT_HERSHEY_SIMPLEX,
        0.7,
        white,
        1,
        aa,
        false,
    )?;

    let (w, h) = (
        u32::try_from(canvas.cols()).unwrap_or(0),
        u32::try_from(canvas.rows()).unwrap_or(0),
    );
    let mut rgb = canvas.data_bytes()?.to_vec();
    for p in rgb.chunks_exact_mut(3) {
        p.swap(0, 2);
    }
    RgbImage::from_raw(w, h, rgb).ok_or_else(|| {
        opencv::Error::new(opencv::core::StsBadSize, "overlay buffer size".to_owned())
    })
}
