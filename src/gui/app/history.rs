//! The preset's history: undo and redo of edits (one step per drag), the unsaved mark, and
//! loading and saving the preset and the calibration.

use super::WorkbenchApp;
use crate::params::Params;
use std::path::Path;

/// Undo and redo of preset edits.
#[derive(Debug, Default)]
pub(super) struct History {
    /// Presets before each edit, oldest first.
    pub(super) past: Vec<Params>,
    /// Presets undone, the next redo last.
    pub(super) future: Vec<Params>,
}

impl WorkbenchApp {
    /// Whether the preset differs from the file it was loaded from or saved to.
    #[must_use]
    pub fn unsaved(&self) -> bool {
        self.params != self.saved_params
    }

    /// Loads a preset file (the current one stays on error).
    pub fn load_preset(&mut self, path: &Path) {
        match crate::params::Params::load(path) {
            Ok(p) => {
                self.push_undo(self.params.clone());
                self.params = p.clone();
                self.saved_params = p;
                self.preset_path = Some(path.to_owned());
                self.info(format!("preset loaded from {}", path.display()));
                self.request_detection();
            }
            Err(e) => self.error(e.to_string()),
        }
    }

    /// Saves the preset to `path` (atomically).
    pub fn save_preset(&mut self, path: &Path) {
        match self.params.save(path) {
            Ok(()) => {
                self.saved_params = self.params.clone();
                self.preset_path = Some(path.to_owned());
                self.info(format!("preset saved to {}", path.display()));
            }
            Err(e) => self.error(e.to_string()),
        }
    }

    /// Loads a calibration file.
    pub fn load_calib(&mut self, path: &Path) {
        match crate::calib::load_rig(path) {
            Ok(rig) => {
                self.rig = rig;
                self.calib_path = Some(path.to_owned());
                self.info(format!("calibration loaded from {}", path.display()));
                self.request_detection();
            }
            Err(e) => self.error(e.to_string()),
        }
    }

    /// Remembers `previous` as an undo step (the last 200 are kept); a new edit drops what
    /// could be redone.
    pub(super) fn push_undo(&mut self, previous: Params) {
        if self.history.past.last() != Some(&previous) {
            self.history.past.push(previous);
            if self.history.past.len() > 200 {
                self.history.past.remove(0);
            }
        }
        self.history.future.clear();
    }

    /// Takes back the last preset edit.
    pub fn undo(&mut self) {
        if let Some(p) = self.history.past.pop() {
            self.history
                .future
                .push(std::mem::replace(&mut self.params, p));
            self.request_detection();
        }
    }

    /// Does again what undo took back.
    pub fn redo(&mut self) {
        if let Some(p) = self.history.future.pop() {
            self.history
                .past
                .push(std::mem::replace(&mut self.params, p));
            self.request_detection();
        }
    }

    /// Called after the tuning panel (or a plot) changed `params`.
    pub(super) fn params_changed(&mut self, before: Params) {
        if self.undo_base.is_none() {
            self.undo_base = Some(before);
        }
        match self.params.validate() {
            Ok(()) => {
                self.run_error = None;
                self.request_detection();
            }
            Err(e) => self.run_error = Some(format!("invalid parameters: {e}")),
        }
    }

    /// Back to the preset as loaded or saved, as one undo step.
    pub(super) fn reset_preset(&mut self) {
        let before = self.params.clone();
        self.push_undo(before);
        self.params = self.saved_params.clone();
        self.request_detection();
    }

    /// Commits a drag's edits as one undo step once the pointer is released; Ctrl+Z undoes,
    /// Ctrl+Y redoes.
    pub(super) fn history_input(&mut self, ctx: &egui::Context) {
        if self.undo_base.is_some()
            && !ctx.input(|i| i.pointer.any_down())
            && let Some(base) = self.undo_base.take()
            && base != self.params
        {
            self.push_undo(base);
        }
        if ctx.input_mut(|i| i.consume_key(egui::Modifiers::COMMAND, egui::Key::Z)) {
            self.undo();
        }
        if ctx.input_mut(|i| i.consume_key(egui::Modifiers::COMMAND, egui::Key::Y)) {
            self.redo();
        }
    }
}
