//! The top bar: the image sources (sample, new pile, files, folder, cameras), the tool
//! windows, the preset with its history and the calibration.

use super::WorkbenchApp;
use crate::gui::dialogs::Ask;
use crate::gui::worker::RenderWorker;
use crate::sim::cell::Cell;

impl WorkbenchApp {
    /// The two rows of the top bar: the sources and the tool windows, then the preset and the
    /// calibration.
    pub(super) fn top_bar_ui(&mut self, ui: &mut egui::Ui) {
        ui.horizontal_wrapped(|ui| {
            ui.strong("coilpick");
            ui.separator();
            self.pile_ui(ui);
            ui.separator();
            self.files_ui(ui);
            ui.separator();
            self.cameras_ui(ui);
            ui.separator();
            self.tool_buttons_ui(ui);
        });
        ui.horizontal_wrapped(|ui| {
            self.preset_ui(ui);
            ui.separator();
            self.calibration_ui(ui);
        });
        self.workflow_ui(ui);
    }

    /// The bundled sample, and a new pile of the simulated cell with its size, seed and cell.
    fn pile_ui(&mut self, ui: &mut egui::Ui) {
        if ui
            .button("Sample")
            .on_hover_text("the bundled pre-rendered pile")
            .clicked()
        {
            self.load_sample();
        }
        let rendering = self.render.as_ref().is_some_and(RenderWorker::busy);
        if ui
            .add_enabled(!rendering, egui::Button::new("New pile"))
            .on_hover_text("pour and render a new pile in the simulated cell")
            .clicked()
        {
            let ctx = ui.ctx().clone();
            self.new_pile(&ctx);
        }
        ui.add(
            egui::DragValue::new(&mut self.sim_springs)
                .range(1..=120)
                .suffix(" springs"),
        );
        ui.add(egui::DragValue::new(&mut self.sim_seed).prefix("seed "))
            .on_hover_text("the seed the next \"New pile\" pours (each pour moves it on by one)");
        ui.menu_button("Cell", |ui| self.cell_ui(ui));
        if let Some(render) = self.render.as_ref().filter(|r| r.busy()) {
            crate::gui::progress::progress_ui(ui, render.progress(), 260.0);
            if ui
                .button("Cancel pile")
                .on_hover_text("stop pouring this pile; the images shown stay")
                .clicked()
            {
                render.cancel();
            }
        }
    }

    /// A pair of files, a folder of pairs, and the way through the folder.
    fn files_ui(&mut self, ui: &mut egui::Ui) {
        if ui.button("Open pair…").clicked() {
            if let Some(l) = self.dialogs.ask(Ask::OpenLeft) {
                self.pending_left = Some(l);
            }
            if let (Some(l), Some(r)) = (self.pending_left.take(), self.dialogs.ask(Ask::OpenRight))
            {
                self.load_pair(&l, &r);
            }
        }
        if ui.button("Open folder…").clicked()
            && let Some(d) = self.dialogs.ask(Ask::OpenFolder)
        {
            self.open_folder(&d);
        }
        if !self.folder.is_empty() {
            self.folder_nav_ui(ui);
        }
    }

    /// Previous and next pair of the open folder, and where in it the shown pair is.
    fn folder_nav_ui(&mut self, ui: &mut egui::Ui) {
        if ui
            .add_enabled(self.folder_index > 0, egui::Button::new("< Prev"))
            .clicked()
        {
            self.folder_index -= 1;
            self.show_folder_pair();
        }
        ui.label(format!(
            "{} ({}/{})",
            self.folder[self.folder_index].name,
            self.folder_index + 1,
            self.folder.len()
        ));
        if ui
            .add_enabled(
                self.folder_index + 1 < self.folder.len(),
                egui::Button::new("Next >"),
            )
            .clicked()
        {
            self.folder_index += 1;
            self.show_folder_pair();
        }
    }

    /// The live cameras: their sources, start and stop, and the frame rate while they run.
    fn cameras_ui(&mut self, ui: &mut egui::Ui) {
        ui.menu_button("Cameras", |ui| {
            #[cfg(feature = "genicam")]
            {
                if ui
                    .button("GenICam cameras…")
                    .on_hover_text(
                        "GigE Vision and USB3 Vision: discover, exposure, trigger, record",
                    )
                    .clicked()
                {
                    self.open_cameras_window();
                    ui.close();
                }
                ui.separator();
                ui.label("or through OpenCV:");
            }
            ui.label("device index, GStreamer pipeline or video file");
            ui.horizontal(|ui| {
                ui.label("left");
                ui.text_edit_singleline(&mut self.live.left);
            });
            ui.horizontal(|ui| {
                ui.label("right");
                ui.text_edit_singleline(&mut self.live.right);
            });
            if self.live.worker.is_some() {
                if ui.button("Stop").clicked() {
                    self.live.worker = None;
                }
            } else if ui.button("Start").clicked() {
                let (l, r) = (self.live.left.clone(), self.live.right.clone());
                self.start_cameras(&l, &r);
            }
        });
        if self.live.worker.is_some() {
            ui.label(format!("live {:.1} Hz", self.live.frame_rate_hz));
        }
    }

    /// The buttons that open the tool windows.
    fn tool_buttons_ui(&mut self, ui: &mut egui::Ui) {
        if ui
            .button("Calibrate…")
            .on_hover_text("stereo calibration from chessboard pairs")
            .clicked()
        {
            self.calib_panel.open = true;
        }
        if ui
            .button("Fit a, b, c…")
            .on_hover_text("the parallax correction of equation (8)")
            .clicked()
        {
            self.fit_panel.open = true;
        }
        if ui
            .button("Robot…")
            .on_hover_text("connect, jog, gripper, stop")
            .clicked()
        {
            self.robot.open = true;
        }
        if ui
            .button("Picking…")
            .on_hover_text("run bin-picking cycles in the simulated cell, Fig. 22, record")
            .clicked()
        {
            self.picking.open = true;
        }
        if ui
            .button("Camera to robot…")
            .on_hover_text("fit robot_from_camera to points touched by the robot")
            .clicked()
        {
            self.robot_panel.open = true;
        }
        if ui
            .button("Server…")
            .on_hover_text("follow a running `coilpick serve`: its triggers, grasps and requests")
            .clicked()
        {
            self.server.open = true;
        }
    }

    /// The preset's name with the unsaved mark; load, save, save as, reset, undo and redo.
    fn preset_ui(&mut self, ui: &mut egui::Ui) {
        let name = format!(
            "preset {}{}",
            self.preset_path
                .as_ref()
                .map_or_else(|| self.params.name.clone(), |p| p.display().to_string()),
            if self.unsaved() { " (unsaved)" } else { "" }
        );
        ui.label(name)
            .on_hover_text("(unsaved) = changes not saved to the file");
        if ui.button("Load…").clicked()
            && let Some(p) = self.dialogs.ask(Ask::OpenPreset)
        {
            self.load_preset(&p);
        }
        if ui
            .add_enabled(self.preset_path.is_some(), egui::Button::new("Save"))
            .clicked()
            && let Some(p) = self.preset_path.clone()
        {
            self.save_preset(&p);
        }
        if ui.button("Save as…").clicked()
            && let Some(p) = self.dialogs.ask(Ask::SavePreset)
        {
            self.save_preset(&p);
        }
        if ui
            .add_enabled(self.unsaved(), egui::Button::new("Reset"))
            .on_hover_text("back to the preset as loaded or saved")
            .clicked()
        {
            self.reset_preset();
        }
        if ui
            .add_enabled(!self.history.past.is_empty(), egui::Button::new("Undo"))
            .clicked()
        {
            self.undo();
        }
        if ui
            .add_enabled(!self.history.future.is_empty(), egui::Button::new("Redo"))
            .clicked()
        {
            self.redo();
        }
    }

    /// The calibration in use (its file, or the built-in rig) and loading another.
    fn calibration_ui(&mut self, ui: &mut egui::Ui) {
        let calib = self.calib_path.as_ref().map_or_else(
            || "built-in paper-env-a".to_owned(),
            |p| {
                p.file_name().map_or_else(
                    || p.display().to_string(),
                    |n| n.to_string_lossy().into_owned(),
                )
            },
        );
        ui.label(format!("calibration {calib}"))
            .on_hover_text(format!(
                "{}: baseline {:.1} mm, focal {:.1} px, {}x{} px",
                self.rig.name,
                self.rig.right_from_left.translation().norm(),
                self.rig.left.fx_px,
                self.rig.image_size[0],
                self.rig.image_size[1]
            ));
        if ui.button("Load calibration…").clicked()
            && let Some(p) = self.dialogs.ask(Ask::OpenCalib)
        {
            self.load_calib(&p);
        }
    }

    /// The simulated cell's light and sensor, used by the next "New pile".
    fn cell_ui(&mut self, ui: &mut egui::Ui) {
        ui.label(format!("{} (applies to the next new pile)", self.cell.name));
        let intensity_speed = self.cell.light.intensity * 0.01;
        let exposure_speed = self.cell.sensor.exposure * 0.01;
        egui::Grid::new("cell-grid").num_columns(2).show(ui, |ui| {
            let l = &mut self.cell.light;
            ui.label("light intensity");
            ui.add(
                egui::DragValue::new(&mut l.intensity)
                    .speed(intensity_speed)
                    .range(0.0..=f64::MAX),
            );
            ui.end_row();
            ui.label("ambient");
            ui.add(
                egui::DragValue::new(&mut l.ambient)
                    .speed(0.001)
                    .range(0.0..=f64::MAX),
            );
            ui.end_row();
            ui.label("cone half angle");
            ui.add(
                egui::DragValue::new(&mut l.cone_half_angle_deg)
                    .speed(0.2)
                    .range(1.0..=89.0)
                    .suffix(" deg"),
            );
            ui.end_row();
            for (i, axis) in ["x", "y", "z"].iter().enumerate() {
                ui.label(format!("light {axis}"));
                ui.add(
                    egui::DragValue::new(&mut l.position_mm[i])
                        .speed(1.0)
                        .suffix(" mm"),
                );
                ui.end_row();
            }
            ui.label("exposure");
            let e = &mut self.cell.sensor.exposure;
            ui.add(
                egui::DragValue::new(e)
                    .speed(exposure_speed)
                    .range(0.0..=f64::MAX),
            );
            ui.end_row();
            ui.label("steel roughness");
            ui.add(
                egui::DragValue::new(&mut self.cell.steel.roughness)
                    .speed(0.005)
                    .range(0.01..=1.0),
            );
            ui.end_row();
        });
        if ui.button("Back to the paper's cell").clicked() {
            self.cell = Cell::paper();
        }
    }
}
