//! Detection: requests to the pipeline worker and its results made visible (textures, grasp
//! points, the selection's explanation).

use super::WorkbenchApp;
use crate::gui::view::{ResultTextures, Selection};
use crate::gui::worker::Unprocessed;
use egui::TextureOptions;
use std::time::Instant;

impl WorkbenchApp {
    /// Asks the pipeline thread to detect the frame with the rig and preset in use.
    pub(super) fn request_detection(&mut self) {
        if let Some(frame) = &self.frame {
            self.requested = self.detector.request(&self.rig, &self.params, frame);
            self.request_sent = Some(Instant::now());
        }
    }

    /// Replaces the images of the textures in place (new textures only the first time, or
    /// when a new frame's source images arrive with no textures to put them in).
    pub(super) fn upload_textures(
        &mut self,
        ctx: &egui::Context,
        source: Option<[egui::ColorImage; 2]>,
        binary: [egui::ColorImage; 2],
        classes: [egui::ColorImage; 2],
        class_tiles: [Vec<[u32; 4]>; 2],
    ) {
        let opts = TextureOptions::NEAREST;
        match (&mut self.textures, source) {
            (Some(t), source) => {
                if let Some(source) = source {
                    for (tex, img) in t.image.iter_mut().zip(source) {
                        tex.set(img, opts);
                    }
                }
                // Uploaded by `upload_pending_binary`, when the binary layer is shown.
                self.binary_pending = Some(binary);
                for (tex, img) in t.classes.iter_mut().zip(classes) {
                    tex.set(img, opts);
                }
                t.class_tiles = class_tiles;
            }
            (None, Some([l, r])) => {
                let [bl, br] = binary;
                let [cl, cr] = classes;
                self.textures = Some(ResultTextures {
                    image: [
                        ctx.load_texture("left", l, opts),
                        ctx.load_texture("right", r, opts),
                    ],
                    binary: [
                        ctx.load_texture("left-binary", bl, opts),
                        ctx.load_texture("right-binary", br, opts),
                    ],
                    classes: [
                        ctx.load_texture("left-classes", cl, opts),
                        ctx.load_texture("right-classes", cr, opts),
                    ],
                    class_tiles,
                });
            }
            // Cannot happen: the worker sends source images with its first result.
            (None, None) => {}
        }
    }

    /// Uploads the newest binary images, if not yet done, while the binary layer is shown.
    pub(super) fn upload_pending_binary(&mut self) {
        if !self.layers.binary {
            return;
        }
        if let (Some(t), Some(binary)) = (&mut self.textures, self.binary_pending.take()) {
            for (tex, img) in t.binary.iter_mut().zip(binary) {
                tex.set(img, TextureOptions::NEAREST);
            }
        }
    }

    /// Takes the newest pipeline result: its textures, grasp points and explanation.
    pub(super) fn poll_detection(&mut self, ctx: &egui::Context) {
        if let Some(outcome) = self.detector.poll() {
            self.received = outcome.generation;
            self.last_latency_ms = outcome.latency_ms;
            match outcome.result {
                Ok(prepared) => {
                    self.upload_textures(
                        ctx,
                        prepared.source,
                        prepared.binary,
                        prepared.classes,
                        prepared.class_tiles,
                    );
                    self.grasp_px = prepared.grasp_px;
                    self.focal_baseline_px_mm = prepared.focal_baseline_px_mm;
                    self.plane_normal = prepared.plane_normal;
                    self.result = Some(prepared.output);
                    self.result_params = Some(outcome.params);
                    self.run_error = None;
                    // A selection that no longer exists is dropped.
                    if let (Some(Selection::Spring(k)), Some(r)) = (self.selection, &self.result)
                        && k >= r.detections.springs.len()
                    {
                        self.selection = None;
                    }
                    self.refresh_sections();
                }
                Err(e) => {
                    // A new pair that could not be detected in is shown as it is, without the
                    // last pair's result.
                    if let Some(raw) = outcome.unprocessed {
                        let Unprocessed {
                            source,
                            binary,
                            classes,
                        } = *raw;
                        self.upload_textures(
                            ctx,
                            Some(source),
                            binary,
                            classes,
                            [Vec::new(), Vec::new()],
                        );
                        self.result = None;
                        self.result_params = None;
                        self.grasp_px.clear();
                        self.selection = None;
                        self.refresh_sections();
                    }
                    self.run_error = Some(e.clone());
                    self.error(e);
                }
            }
        }
    }
}
