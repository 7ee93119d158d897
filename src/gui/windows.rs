//! The tool windows (parallax fit, robot, picking, camera to robot, stereo calibration) and
//! what their actions do to the workbench.

use super::app::WorkbenchApp;
use super::dialogs::Ask;
use super::panels::{
    CalibAction, FitAction, RobotCalibAction, calib_window_ui, fit_window_ui, robot_calib_window_ui,
};
use super::view::Selection;

impl WorkbenchApp {
    pub(super) fn calibration_windows(&mut self, ctx: &egui::Context) {
        if self.fit_panel.open {
            let selected = match self.selection {
                Some(Selection::Spring(k)) => Some(k),
                _ => None,
            };
            let truth = self.frame.as_ref().and_then(|f| f.truth.clone());
            let action = fit_window_ui(
                ctx,
                &mut self.fit_panel,
                self.result.as_deref(),
                truth.as_deref(),
                selected,
                self.focal_baseline_px_mm,
                self.plane_normal,
                &self.params,
            );
            match action {
                Some(FitAction::Apply(fit)) => {
                    let before = self.params.clone();
                    self.push_undo(before);
                    fit.write_into(&mut self.params.vision.pose);
                    self.info("fitted a, b, c applied to the preset (save it to keep them)");
                    self.request_detection();
                }
                Some(FitAction::Save) => {
                    if let Some(path) = self.dialogs.ask(Ask::SaveSamples) {
                        match crate::fit::save_samples(&path, &self.fit_panel.samples) {
                            Ok(()) => self.info(format!("samples saved to {}", path.display())),
                            Err(e) => self.error(e.to_string()),
                        }
                    }
                }
                Some(FitAction::Load) => {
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
                None => {}
            }
        }
        if self.robot.open
            && super::robot_panel::robot_window_ui(ctx, &mut self.robot)
                == Some(super::robot_panel::RobotAction::PlanSelected)
        {
            self.plan_selected_pick();
        }
        if self.robot.pending.is_none() {
            self.path_px.clear();
        }
        if self.picking.open {
            use super::picking_panel::{PickingAction, picking_window_ui};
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
        if self.robot_panel.open {
            let current = self.rig.robot_from_camera.clone();
            match robot_calib_window_ui(ctx, &mut self.robot_panel, current.as_ref()) {
                Some(RobotCalibAction::LoadPoints) => {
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
                Some(RobotCalibAction::Store) => {
                    if let Some(Ok(fit)) = &self.robot_panel.fit {
                        self.rig.robot_from_camera = Some(fit.transform.clone());
                        match self.calib_path.clone() {
                            Some(path) => match crate::calib::save_rig(&self.rig, &path) {
                                Ok(()) => self.info(format!(
                                    "robot_from_camera stored in {}",
                                    path.display()
                                )),
                                Err(e) => self.error(e.to_string()),
                            },
                            None => self.info(
                                "robot_from_camera set on the built-in rig (not saved: load or save a calibration file)",
                            ),
                        }
                    }
                }
                None => {}
            }
        }
        if self.calib_panel.open {
            match calib_window_ui(ctx, &mut self.calib_panel) {
                Some(CalibAction::ChooseFolder) => {
                    if let Some(d) = self.dialogs.ask(Ask::OpenChessboards) {
                        self.calib_panel.dir = Some(d);
                        self.calib_panel.excluded.clear();
                        self.calib_panel.result = None;
                    }
                }
                Some(CalibAction::Save) => {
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
                Some(CalibAction::Use) => {
                    if let Some(c) = &self.calib_panel.result {
                        self.rig = c.rig.clone();
                        self.calib_path = None;
                        self.info(format!("using the new calibration {}", self.rig.name));
                        self.request_detection();
                    }
                }
                None => {}
            }
            if self.calib_panel.busy() {
                ctx.request_repaint_after(std::time::Duration::from_millis(100));
            }
        }
    }
}
