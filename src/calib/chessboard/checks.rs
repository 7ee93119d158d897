//! The checks of a calibrated rig on its own boards: the rows of corresponding corners after
//! rectification (epipolar error), the triangulated board's square size and depth, per pair
//! and over all pairs, and the floor distance taken from the farthest board.

use super::{Board, PairCorners, PairReport};
use crate::calib::RectifiedRig;
use crate::camera::folder::file_name;
use nalgebra::Point3;

/// Figures of one pair measured through a rectified rig: row differences after
/// rectification, triangulated corners, neighbour distances.
#[derive(Debug, Clone, PartialEq)]
pub struct PairGeometry {
    /// |row difference| of each corner after rectification, px.
    pub row_diff_px: Vec<f64>,
    /// Triangulated corners in the left camera frame, mm (`None` where the disparity is not
    /// positive).
    pub points_mm: Vec<Option<Point3<f64>>>,
    /// Distances of neighbouring triangulated corners ([`Board::neighbours`]), mm.
    pub neighbour_mm: Vec<f64>,
}

/// Rectifies and triangulates one pair's corners with `rect`.
#[must_use]
pub fn pair_geometry(rect: &RectifiedRig, board: &Board, corners: &PairCorners) -> PairGeometry {
    let (mut row_diff_px, mut points_mm) = (Vec::new(), Vec::new());
    let left_from_rect = rect.rect_from_left.transpose();
    for (l, r) in corners.left_px.iter().zip(&corners.right_px) {
        let (l, r) = (rect.rectify_left_px(*l), rect.rectify_right_px(*r));
        row_diff_px.push((l.y - r.y).abs());
        points_mm.push(
            rect.triangulate(l, r)
                .map(|p| Point3::from(left_from_rect * p.coords)),
        );
    }
    let neighbour_mm = board
        .neighbours()
        .into_iter()
        .filter_map(|(i, j)| match (points_mm.get(i)?, points_mm.get(j)?) {
            (Some(a), Some(b)) => Some((a - b).norm()),
            _ => None,
        })
        .collect();
    PairGeometry {
        row_diff_px,
        points_mm,
        neighbour_mm,
    }
}

fn mean(values: &[f64]) -> f64 {
    if values.is_empty() {
        0.0
    } else {
        values.iter().sum::<f64>() / values.len() as f64
    }
}

/// The per-pair reports of a calibration and every row difference and square measured.
pub(super) struct BoardChecks {
    /// One report per pair, in the order of the pairs.
    pub pairs: Vec<PairReport>,
    /// |row difference| of every corner of every pair after rectification, px.
    pub rows_px: Vec<f64>,
    /// Every distance of neighbouring triangulated corners, mm.
    pub squares_mm: Vec<f64>,
}

impl BoardChecks {
    /// Measures every pair's corners through `rect`; `per_pair_px` holds each pair's left and
    /// right reprojection errors from `stereoCalibrate`.
    pub fn measure(
        rect: &RectifiedRig,
        board: &Board,
        corners: &[PairCorners],
        per_pair_px: &[[f64; 2]],
    ) -> Self {
        let mut pairs = Vec::new();
        let (mut all_rows, mut all_squares) = (Vec::new(), Vec::new());
        for (c, errors) in corners.iter().zip(per_pair_px) {
            let g = pair_geometry(rect, board, c);
            let depths: Vec<f64> = g.points_mm.iter().flatten().map(|p| p.z).collect();
            pairs.push(PairReport {
                id: c.files.id.clone(),
                left: file_name(&c.files.left),
                right: file_name(&c.files.right),
                rms_left_px: errors[0],
                rms_right_px: errors[1],
                epipolar_px: mean(&g.row_diff_px),
                square_mm: mean(&g.neighbour_mm),
                board_depth_mm: mean(&depths),
            });
            all_rows.extend(g.row_diff_px);
            all_squares.extend(g.neighbour_mm);
        }
        Self {
            pairs,
            rows_px: all_rows,
            squares_mm: all_squares,
        }
    }

    /// Mean |row difference| over all corners, px.
    pub fn mean_epipolar_px(&self) -> f64 {
        mean(&self.rows_px)
    }

    /// Largest |row difference| over all corners, px.
    pub fn max_epipolar_px(&self) -> f64 {
        self.rows_px.iter().copied().fold(0.0, f64::max)
    }

    /// Mean square size measured over all pairs, mm.
    pub fn mean_square_mm(&self) -> f64 {
        mean(&self.squares_mm)
    }

    /// RMS deviation of the measured squares from the board's `square` size, mm.
    pub fn square_rms_error_mm(&self, square: f64) -> f64 {
        (self
            .squares_mm
            .iter()
            .map(|s| (s - square).powi(2))
            .sum::<f64>()
            / self.squares_mm.len().max(1) as f64)
            .sqrt()
    }
}

/// The floor distance written into the rig and where it comes from: `given` when set, else
/// the mean depth of the farthest board of `pairs`.
pub(super) fn floor_distance(given: Option<f64>, pairs: &[PairReport]) -> (f64, String) {
    match given {
        Some(d) => (d, "given".to_owned()),
        None => {
            let farthest = pairs
                .iter()
                .max_by(|a, b| a.board_depth_mm.total_cmp(&b.board_depth_mm))
                .map_or((1000.0, String::new()), |p| {
                    (p.board_depth_mm, p.id.clone())
                });
            (
                farthest.0,
                format!("mean depth of the farthest board (pair {})", farthest.1),
            )
        }
    }
}
