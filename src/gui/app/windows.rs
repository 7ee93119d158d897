//! The tool windows (parallax fit, robot, picking, camera to robot, stereo calibration) and
//! what their actions do to the workbench.

use super::WorkbenchApp;
use crate::fit::ParallaxFit;
use crate::gui::dialogs::Ask;
use crate::gui::panels::{
    CalibAction, FitAction, FitInputs, RobotCalibAction, calib_window_ui, fit_window_ui,
    robot_calib_window_ui,
};
use crate::gui::picking_panel::{PickingAction, picking_window_ui};
use crate::gui::robot_panel::{RobotAction, robot_window_ui};
use crate::gui::server_window::{ServerAction, server_window_ui};
use crate::gui::view::Selection;
use crate::gui::worker::Frame;

impl WorkbenchApp {
    /// The open tool windows, each followed by what its action asks of the workbench.
    pub(super) fn tool_windows(&mut self, ctx: &egui::Context) {
        if self.fit_panel.open {
            self.fit_window(ctx);
        }
        let planning = self.plan_awaited.is_some();
        if self.robot.open
            && robot_window_ui(ctx, &mut self.robot, planning) == Some(RobotAction::PlanSelected)
        {
            self.plan_selected_pick();
        }
        // The path is drawn only while its pick waits for confirmation.
        if self.robot.pending.is_none() {
            self.path_px.clear();
        }
        if !self.robot.open {
            self.refused = None;
        }
        if self.picking.open {
            self.picking_window(ctx);
        }
        if self.robot_panel.open {
            self.robot_calib_window(ctx);
        }
        if self.calib_panel.open {
            self.calib_window(ctx);
        }
        if self.server.open {
            self.server_window(ctx);
        }
        #[cfg(feature = "genicam")]
        if self.cameras.open {
            self.cameras_window(ctx);
        }
    }

    /// Opens the GenICam cameras window (and discovers the devices, unless they are open).
    #[cfg(feature = "genicam")]
    pub fn open_cameras_window(&mut self) {
        self.cameras.open = true;
        if !self.cameras.is_open() {
            let ctx = self.ctx.clone();
            self.cameras.start_discovery(move || ctx.request_repaint());
        }
    }

    /// Opens the stereo-calibration window on a folder of chessboard pairs and runs it.
    pub fn calibrate_folder(
        &mut self,
        dir: std::path::PathBuf,
        board: crate::calib::chessboard::Board,
    ) {
        let panel = &mut self.calib_panel;
        panel.dir = Some(dir);
        panel.columns = board.columns;
        panel.rows = board.rows;
        panel.square_mm = board.square_mm;
        panel.open = true;
        let wake = self.ctx.clone();
        panel.start(move || wake.request_repaint());
    }

    /// The GenICam cameras window and the files it asks for.
    #[cfg(feature = "genicam")]
    fn cameras_window(&mut self, ctx: &egui::Context) {
        use crate::gui::cameras_window::{CamerasAction, cameras_window_ui};
        match cameras_window_ui(ctx, &mut self.cameras) {
            Some(CamerasAction::SaveCameraFile) => {
                if let Some(path) = self.dialogs.ask(Ask::SaveCameraFile) {
                    match self.cameras.settings.save(&path) {
                        Ok(()) => self.info(format!("camera file saved: {}", path.display())),
                        Err(e) => self.error(e.to_string()),
                    }
                }
            }
            Some(CamerasAction::LoadCameraFile) => {
                if let Some(path) = self.dialogs.ask(Ask::OpenCameraFile) {
                    match crate::camera::genicam::StereoCameraSettings::load(&path) {
                        Ok(s) => {
                            self.cameras.settings = s;
                            self.info(format!("camera file loaded: {}", path.display()));
                        }
                        Err(e) => self.error(e.to_string()),
                    }
                }
            }
            Some(CamerasAction::CalibrateKept(dir, board)) => self.calibrate_folder(dir, board),
            Some(CamerasAction::PickRecordFolder) => {
                if let Some(dir) = self.dialogs.ask(Ask::CaptureFolder) {
                    self.cameras.record_dir = dir.display().to_string();
                }
            }
            None => {}
        }
    }

    /// Opens the vision-server window attached to the server at `addr` (its line protocol).
    pub fn attach_server(&mut self, addr: &str) {
        let wake = self.ctx.clone();
        self.server.open = true;
        self.server.attach(addr, move || wake.request_repaint());
        self.info(format!("following the vision server at {addr}"));
    }

    /// The vision-server window: attach, and open a trigger's pair here.
    fn server_window(&mut self, ctx: &egui::Context) {
        match server_window_ui(ctx, &mut self.server) {
            Some(ServerAction::Attach) => {
                let addr = self.server.addr.clone();
                self.attach_server(&addr);
            }
            Some(ServerAction::OpenPair(t)) => {
                self.set_frame(Frame {
                    left: t.left.clone(),
                    right: t.right.clone(),
                    label: format!("vision server {} · trigger {}", self.server.addr, t.id),
                    truth: None,
                });
            }
            None => {}
        }
    }

    /// The parallax-correction window: samples of the selected spring or the frame's truth.
    fn fit_window(&mut self, ctx: &egui::Context) {
        let selected = match self.selection {
            Some(Selection::Spring(k)) => Some(k),
            _ => None,
        };
        let truth = self.frame.as_ref().and_then(|f| f.truth.clone());
        let inputs = FitInputs {
            result: self.result.as_deref(),
            truth: truth.as_deref(),
            selected_spring: selected,
            focal_baseline_px_mm: self.focal_baseline_px_mm,
            plane_normal: self.plane_normal,
            params: &self.params,
        };
        let action = fit_window_ui(ctx, &mut self.fit_panel, &inputs);
        match action {
            Some(FitAction::Apply(fit)) => self.apply_fit(&fit),
            Some(FitAction::Save) => self.save_fit_samples(),
            Some(FitAction::Load) => self.load_fit_samples(),
            None => {}
        }
    }

    /// Writes the fitted a, b, c (and e, g, h) into the preset, as one undo step.
    fn apply_fit(&mut self, fit: &ParallaxFit) {
        let before = self.params.clone();
        self.push_undo(before);
        fit.write_into(&mut self.params.vision.pose);
        self.info("fitted a, b, c applied to the preset (save it to keep them)");
        self.request_detection();
    }

    /// Saves the fit's samples where the operator says.
    fn save_fit_samples(&mut self) {
        if let Some(path) = self.dialogs.ask(Ask::SaveSamples) {
            match crate::fit::save_samples(&path, &self.fit_panel.samples) {
                Ok(()) => self.info(format!("samples saved to {}", path.display())),
                Err(e) => self.error(e.to_string()),
            }
        }
    }

    /// Replaces the fit's samples with those of a file the operator chooses.
    fn load_fit_samples(&mut self) {
        if let Some(path) = self.dialogs.ask(Ask::OpenSamples) {
            match crate::fit::load_samples(&path, self.focal_baseline_px_mm) {
                Ok(s) => {
                    self.info(format!("{} samples from {}", s.len(), path.display()));
                    self.fit_panel.samples = s;
                    self.fit_panel.fit = None;
                }
                Err(e) => self.error(e.to_string()),
            }
        }
    }

    /// The picking window: where to record, and replaying a recorded session.
    fn picking_window(&mut self, ctx: &egui::Context) {
        match picking_window_ui(ctx, &mut self.picking, &self.rig, &self.params, &self.cell) {
            Some(PickingAction::ChooseRecordFolder) => {
                if let Some(dir) = self.dialogs.ask(Ask::RecordFolder) {
                    self.picking.record_dir = Some(dir);
                }
            }
            Some(PickingAction::Replay(dir)) => self.open_folder(&dir),
            None => {}
        }
    }

    /// The camera-to-robot window: points from a file, and the fit stored in the rig.
    fn robot_calib_window(&mut self, ctx: &egui::Context) {
        let current = self.rig.robot_from_camera.clone();
        match robot_calib_window_ui(ctx, &mut self.robot_panel, current.as_ref()) {
            Some(RobotCalibAction::LoadPoints) => self.load_robot_points(),
            Some(RobotCalibAction::Store) => self.store_robot_from_camera(),
            None => {}
        }
    }

    /// Reads camera/robot point pairs from a file the operator chooses and fits them.
    fn load_robot_points(&mut self) {
        if let Some(path) = self.dialogs.ask(Ask::OpenRobotPoints) {
            match crate::calib::hand_eye::load_point_pairs(&path) {
                Ok(pairs) => {
                    self.robot_panel.pairs = pairs;
                    self.robot_panel.source = format!("from {}", path.display());
                    self.robot_panel.run_fit();
                }
                Err(e) => self.error(e.to_string()),
            }
        }
    }

    /// Puts the fitted `robot_from_camera` into the rig in use, and into its file when it has
    /// one.
    fn store_robot_from_camera(&mut self) {
        let Some(Ok(fit)) = &self.robot_panel.fit else {
            return;
        };
        self.rig.robot_from_camera = Some(fit.transform.clone());
        match self.calib_path.clone() {
            Some(path) => match crate::calib::save_rig(&self.rig, &path) {
                Ok(()) => self.info(format!("robot_from_camera stored in {}", path.display())),
                Err(e) => self.error(e.to_string()),
            },
            None => self.info(
                "robot_from_camera set on the built-in rig (not saved: load or save a calibration file)",
            ),
        }
    }

    /// The stereo-calibration window: the folder of pairs, saving and using the new rig.
    fn calib_window(&mut self, ctx: &egui::Context) {
        match calib_window_ui(ctx, &mut self.calib_panel) {
            Some(CalibAction::ChooseFolder) => {
                if let Some(d) = self.dialogs.ask(Ask::OpenChessboards) {
                    self.calib_panel.dir = Some(d);
                    self.calib_panel.excluded.clear();
                    self.calib_panel.result = None;
                }
            }
            Some(CalibAction::Save) => self.save_calibration(),
            Some(CalibAction::Use) => self.use_calibration(),
            None => {}
        }
        if self.calib_panel.busy() {
            ctx.request_repaint_after(std::time::Duration::from_millis(100));
        }
    }

    /// Saves the newly calibrated rig where the operator says; it becomes the rig's file.
    fn save_calibration(&mut self) {
        let rig = self.calib_panel.result.as_ref().map(|c| c.rig.clone());
        if let Some(rig) = rig
            && let Some(path) = self.dialogs.ask(Ask::SaveCalib)
        {
            match crate::calib::save_rig(&rig, &path) {
                Ok(()) => {
                    self.info(format!("calibration saved to {}", path.display()));
                    self.calib_path = Some(path);
                }
                Err(e) => self.error(e.to_string()),
            }
        }
    }

    /// Detects with the newly calibrated rig from now on.
    fn use_calibration(&mut self) {
        if let Some(c) = &self.calib_panel.result {
            self.rig = c.rig.clone();
            self.calib_path = None;
            self.info(format!("using the new calibration {}", self.rig.name));
            self.request_detection();
        }
    }
}
