//! Chessboard pairs for the stereo calibration from the live cameras: the board searched for in
//! every pair (on the cameras' thread), the newest pair's corners over the outlines of the kept
//! boards (the coverage of each image), keep, drop, and calibrate from the kept pairs.

use super::{CamerasAction, CamerasPanel};
use crate::calib::chessboard::Board;
use crate::gui::genicam_worker::CamCommand;
use egui::Color32;
use std::path::PathBuf;

/// Capturing chessboard pairs for the stereo calibration: the board looked for in every pair,
/// the pairs kept, and how much of each image their boards cover.
pub struct BoardCapture {
    /// Whether every pair is searched for the board.
    pub on: bool,
    /// The board.
    pub board: Board,
    /// The folder kept pairs go to.
    pub dir: String,
    /// The kept pairs' left files.
    pub kept: Vec<PathBuf>,
    /// The kept boards' outline (outer corners) in the left and right image, px.
    coverage: [Vec<[[f64; 2]; 4]>; 2],
}

impl Default for BoardCapture {
    fn default() -> Self {
        Self {
            on: false,
            board: Board {
                columns: 9,
                rows: 6,
                square_mm: 30.0,
            },
            dir: String::new(),
            kept: Vec::new(),
            coverage: [Vec::new(), Vec::new()],
        }
    }
}

/// The outline of a board from its corners in OpenCV's order (row by row).
fn outline(corners: &[[f64; 2]], board: &Board) -> Option<[[f64; 2]; 4]> {
    let c = board.columns as usize;
    let n = corners.len();
    (n >= c && c > 0).then(|| [corners[0], corners[c - 1], corners[n - 1], corners[n - c]])
}

impl CamerasPanel {
    /// Searches every pair for the board (or stops).
    pub fn look_for_board(&mut self, on: bool) {
        let board = on.then_some(self.boards.board);
        if self.send(CamCommand::Chessboard(board)) {
            self.boards.on = on;
        }
    }

    /// Keeps the last pair as a chessboard pair.
    pub fn keep_pair(&mut self) {
        let dir = PathBuf::from(self.boards.dir.trim());
        if dir.as_os_str().is_empty() {
            self.note("choose a folder for the chessboard pairs".to_owned());
            return;
        }
        self.send(CamCommand::Keep(dir));
    }

    /// Removes the last kept pair's files.
    pub fn drop_last_kept(&mut self) {
        let Some(left) = self.boards.kept.pop() else {
            return;
        };
        let right = left.with_file_name(
            left.file_name()
                .map(|n| n.to_string_lossy().replacen("left", "right", 1))
                .unwrap_or_default(),
        );
        for c in &mut self.boards.coverage {
            c.pop();
        }
        match std::fs::remove_file(&left).and_then(|()| std::fs::remove_file(&right)) {
            Ok(()) => self.note(format!("dropped {}", left.display())),
            Err(e) => self.note(format!("{}: cannot remove: {e}", left.display())),
        }
    }

    /// Counts a kept chessboard pair and adds its boards to the coverage.
    pub(super) fn kept(&mut self, left: PathBuf) {
        let corners = self.last.as_ref().and_then(|p| p.corners.clone());
        if let Some([Some(l), Some(r)]) = corners {
            for (k, c) in [l, r].iter().enumerate() {
                if let Some(q) = outline(c, &self.boards.board) {
                    self.boards.coverage[k].push(q);
                }
            }
        }
        self.note(format!("kept {}", left.display()));
        self.boards.kept.push(left);
    }
}

/// Chessboard pairs for the calibration: the board, corners of the newest pair over the
/// coverage of the kept ones, keep, drop, calibrate.
pub(super) fn boards_ui(
    ui: &mut egui::Ui,
    panel: &mut CamerasPanel,
    action: &mut Option<CamerasAction>,
) {
    let mut on = panel.boards.on;
    ui.horizontal(|ui| {
        if ui
            .checkbox(&mut on, "chessboard pairs for calibration")
            .changed()
        {
            panel.look_for_board(on);
        }
        let b = &mut panel.boards.board;
        ui.add_enabled_ui(!panel.boards.on, |ui| {
            ui.add(
                egui::DragValue::new(&mut b.columns)
                    .range(2..=40)
                    .suffix(" cols"),
            );
            ui.add(
                egui::DragValue::new(&mut b.rows)
                    .range(2..=40)
                    .suffix(" rows"),
            );
            ui.add(
                egui::DragValue::new(&mut b.square_mm)
                    .range(1.0..=500.0)
                    .suffix(" mm"),
            );
        });
    });
    if !panel.boards.on {
        return;
    }
    ui.horizontal(|ui| {
        ui.label("keep into");
        ui.add(
            egui::TextEdit::singleline(&mut panel.boards.dir)
                .desired_width(260.0)
                .hint_text("folder"),
        );
    });
    let corners = panel.last.as_ref().and_then(|p| p.corners.clone());
    let size = panel.last.as_ref().map(|p| p.frame_size);
    ui.columns(2, |cols| {
        for (k, col) in cols.iter_mut().enumerate() {
            let found = corners.as_ref().and_then(|c| c[k].as_ref());
            let side = if k == 0 { "left" } else { "right" };
            col.label(match (found, &corners) {
                (Some(c), _) => format!("{side}: board found ({} corners)", c.len()),
                (None, Some(_)) => format!("{side}: no board"),
                (None, None) => format!("{side}: no pair yet"),
            });
            if let Some(size) = size {
                coverage_ui(
                    col,
                    size,
                    &panel.boards.coverage[k],
                    found.map(Vec::as_slice),
                );
            }
        }
    });
    let both = matches!(&corners, Some([Some(_), Some(_)]));
    keep_row_ui(ui, panel, both, action);
}

/// Keep, drop and calibrate.
fn keep_row_ui(
    ui: &mut egui::Ui,
    panel: &mut CamerasPanel,
    both: bool,
    action: &mut Option<CamerasAction>,
) {
    ui.horizontal(|ui| {
        if ui
            .add_enabled(both, egui::Button::new("Keep pair"))
            .on_hover_text("write this pair into the folder as the next leftNN/rightNN")
            .clicked()
        {
            panel.keep_pair();
        }
        if ui
            .add_enabled(
                !panel.boards.kept.is_empty(),
                egui::Button::new("Drop last kept"),
            )
            .clicked()
        {
            panel.drop_last_kept();
        }
        ui.label(format!("{} kept", panel.boards.kept.len()));
        let enough = panel.boards.kept.len() >= 3;
        if ui
            .add_enabled(enough, egui::Button::new("Calibrate from the kept pairs"))
            .on_hover_text("at least 3 pairs; 10-20 across the whole image are better")
            .clicked()
        {
            *action = Some(CamerasAction::CalibrateKept(
                PathBuf::from(panel.boards.dir.trim()),
                panel.boards.board,
            ));
        }
    });
}

/// The image as a small frame: the kept boards' outlines filled, the newest pair's corners as
/// dots.
fn coverage_ui(
    ui: &mut egui::Ui,
    size: [u32; 2],
    kept: &[[[f64; 2]; 4]],
    corners: Option<&[[f64; 2]]>,
) {
    let width = ui.available_width().min(220.0);
    let scale = width / size[0].max(1) as f32;
    let (rect, _) = ui.allocate_exact_size(
        egui::vec2(width, size[1] as f32 * scale),
        egui::Sense::hover(),
    );
    let painter = ui.painter_at(rect);
    painter.rect_filled(rect, 2.0, Color32::from_gray(30));
    let at = |p: [f64; 2]| rect.min + egui::vec2(p[0] as f32 * scale, p[1] as f32 * scale);
    for q in kept {
        let points = q.iter().map(|&p| at(p)).collect();
        painter.add(egui::Shape::convex_polygon(
            points,
            Color32::from_rgba_unmultiplied(60, 180, 90, 70),
            egui::Stroke::new(1.0, Color32::from_rgb(60, 180, 90)),
        ));
    }
    for &p in corners.unwrap_or_default() {
        painter.circle_filled(at(p), 1.5, Color32::YELLOW);
    }
}
