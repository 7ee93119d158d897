//! Where the images come from: the bundled sample, a new pile rendered in the simulated cell,
//! a pair of files, a folder of pairs, two live cameras, files dropped on the window and the
//! picking window's cycles. Each new pair replaces the frame and is sent to detection.

use super::WorkbenchApp;
use crate::gui::worker::{Frame, LiveEvent, LiveWorker, RenderRequest, RenderWorker};
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// The live-camera settings.
#[derive(Debug)]
pub(super) struct LiveSettings {
    /// The left camera: device index, GStreamer pipeline or video file.
    pub(super) left: String,
    /// The right camera, likewise.
    pub(super) right: String,
    /// The cameras' thread while they run.
    pub(super) worker: Option<LiveWorker>,
    /// The cameras' frame rate so far, Hz.
    pub(super) frame_rate_hz: f64,
}

impl WorkbenchApp {
    /// Starts grabbing two cameras (device index, GStreamer pipeline or video file each).
    pub fn start_cameras(&mut self, left: &str, right: &str) {
        self.live.left = left.to_owned();
        self.live.right = right.to_owned();
        let ctx = self.ctx.clone();
        self.live.worker = Some(LiveWorker::start(
            left.to_owned(),
            right.to_owned(),
            move || ctx.request_repaint(),
        ));
        self.info(format!("cameras {left} / {right} started"));
    }

    /// The spring count and seed that "New pile" uses next.
    pub fn set_new_pile(&mut self, springs: usize, seed: u64) {
        self.sim_springs = springs;
        self.sim_seed = seed;
    }

    /// Shows a new pair and sends it to detection; the selection and a planned pick go, and
    /// the view fits a pair of another size.
    pub(super) fn set_frame(&mut self, frame: Frame) {
        let size_changed = self
            .frame
            .as_ref()
            .is_none_or(|f| f.left.dimensions() != frame.left.dimensions());
        if size_changed {
            self.view.fit_pending = true;
        }
        self.frame = Some(Arc::new(frame));
        self.selection = None;
        // A pick planned, or being planned, on the previous images no longer applies.
        let planned = self.robot.pending.take().is_some();
        let planning = self.plan_awaited.take().is_some();
        if planned || planning {
            self.info("the planned pick was cancelled: new images");
        }
        self.path_px.clear();
        self.refused = None;
        self.sections.clear();
        self.request_detection();
    }

    /// Shows the sample pile bundled in the program.
    pub(super) fn load_sample(&mut self) {
        match super::startup::sample_frame() {
            Some(frame) => self.set_frame(frame),
            None => self.error("the bundled sample pair cannot be decoded"),
        }
    }

    /// Renders a new pile of the simulated cell in the background, unless one is rendering.
    pub(super) fn new_pile(&mut self, ctx: &egui::Context) {
        if self.render.as_ref().is_some_and(RenderWorker::busy) {
            return;
        }
        let wake = ctx.clone();
        self.info(format!(
            "rendering a pile of {} springs, seed {}…",
            self.sim_springs, self.sim_seed
        ));
        // Pouring and rendering grow about linearly with the springs poured.
        let expected_s = self
            .last_pile
            .map(|(springs, s)| s * self.sim_springs as f64 / springs.max(1) as f64);
        self.render = Some(RenderWorker::start(
            RenderRequest {
                rig: self.rig.clone(),
                cell: self.cell.clone(),
                params: self.params.clone(),
                springs: self.sim_springs,
                seed: self.sim_seed,
            },
            expected_s,
            move || wake.request_repaint(),
        ));
        // The next "New pile" pours another pile; the seed of this one is in the log.
        self.sim_seed = self.sim_seed.wrapping_add(1);
    }

    /// Loads a stereo pair from files; errors go to the log.
    pub fn load_pair(&mut self, left: &Path, right: &Path) {
        match crate::camera::load_pair(left, right) {
            Ok((l, r)) => {
                for note in l.conversions.iter().chain(&r.conversions) {
                    self.info(note.clone());
                }
                let mut label = pair_label(left, right);
                if let Some(recorded) = recorded_cycle_beside(left) {
                    label.push_str(" · recorded: ");
                    label.push_str(&recorded);
                    self.info(format!("{}: {recorded}", pair_label(left, right)));
                }
                self.set_frame(Frame {
                    left: l.image,
                    right: r.image,
                    label,
                    truth: load_truth_beside(left),
                });
            }
            Err(e) => self.error(e.to_string()),
        }
    }

    /// Opens a folder of pairs and shows the first.
    pub fn open_folder(&mut self, dir: &Path) {
        match crate::camera::pairs_in_folder(dir) {
            Ok(pairs) if pairs.is_empty() => self.error(format!(
                "{}: no stereo pairs (leftNN/rightNN images or scene folders with left/right)",
                dir.display()
            )),
            Ok(pairs) => {
                self.info(format!("{}: {} pairs", dir.display(), pairs.len()));
                self.folder = pairs;
                self.folder_index = 0;
                self.show_folder_pair();
            }
            Err(e) => self.error(format!("{}: {e}", dir.display())),
        }
    }

    /// Shows the open folder's current pair.
    pub(super) fn show_folder_pair(&mut self) {
        if let Some(p) = self.folder.get(self.folder_index).cloned() {
            self.load_pair(&p.left, &p.right);
        }
    }

    /// Opens what was dropped on the window: a folder of pairs, a preset or two images.
    pub(super) fn handle_dropped_files(&mut self, ctx: &egui::Context) {
        let dropped: Vec<PathBuf> = ctx.input(|i| {
            i.raw
                .dropped_files
                .iter()
                .map(|f| f.path().to_path_buf())
                .collect()
        });
        match dropped.as_slice() {
            [] => {}
            [one] if one.is_dir() => self.open_folder(one),
            [one] if one.extension().is_some_and(|e| e == "json") => self.load_preset(one),
            [a, b] => {
                // The one named left (or sorting first) is the left image.
                let mut pair = [a.clone(), b.clone()];
                pair.sort_by_key(|p| {
                    let n = p.file_name().map(|n| n.to_string_lossy().to_lowercase());
                    (!n.as_deref().is_some_and(|n| n.contains("left")), p.clone())
                });
                self.load_pair(&pair[0], &pair[1]);
            }
            _ => self.error("drop two images (a pair), a folder of pairs or a preset"),
        }
    }

    /// Takes the newest cycle's pair of the picking window.
    pub(super) fn poll_picking_pair(&mut self) {
        if let Some(pair) = self.picking.poll() {
            self.set_frame(Frame {
                left: pair.left,
                right: pair.right,
                label: pair.label,
                truth: None,
            });
        }
    }

    /// Takes a finished render of the simulated cell.
    pub(super) fn poll_render(&mut self) {
        if let Some(render) = &self.render
            && let Some(done) = render.poll()
        {
            let springs = render.springs();
            self.render = None;
            match done {
                Ok(None) => self.info("the new pile was cancelled; the images shown stay"),
                Ok(Some((frame, seconds))) => {
                    self.info(format!("{} rendered in {seconds:.1} s", frame.label));
                    self.last_pile = Some((springs, seconds));
                    self.set_frame(frame);
                }
                Err(e) => self.error(format!("render failed: {e}")),
            }
        }
    }

    /// Takes the GenICam cameras' newest pair, when the last one has been detected.
    pub(super) fn poll_genicam(&mut self) {
        #[cfg(feature = "genicam")]
        if let Some(frame) = self.cameras.poll() {
            // A pair asked for (Capture pair) is always shown; live pairs keep up with detection.
            if self.received >= self.requested || !self.cameras.streaming() {
                self.set_frame(frame);
            }
        }
    }

    /// Takes the cameras' newest pair, when the last one has been detected.
    pub(super) fn poll_live(&mut self) {
        let events = self
            .live
            .worker
            .as_ref()
            .map(LiveWorker::poll)
            .unwrap_or_default();
        for ev in events {
            match ev {
                LiveEvent::Frame(frame, hz) => {
                    self.live.frame_rate_hz = hz;
                    // Keep up with the cameras: a new pair only when the last one is done.
                    if self.received >= self.requested {
                        self.set_frame(frame);
                    }
                }
                LiveEvent::Failed(e) => {
                    self.error(e);
                    self.live.worker = None;
                }
            }
        }
    }
}

/// `folder/left.png + right.png`: short enough for the status bar, and the same on every
/// machine (snapshot tests).
fn pair_label(left: &Path, right: &Path) -> String {
    let name = |p: &Path| {
        p.file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default()
    };
    let folder = left
        .parent()
        .and_then(Path::file_name)
        .map(|n| format!("{}/", n.to_string_lossy()))
        .unwrap_or_default();
    format!("{folder}{} + {}", name(left), name(right))
}

/// The decision and outcome of a recorded picking cycle whose folder holds `left`.
fn recorded_cycle_beside(left: &Path) -> Option<String> {
    let dir = left.parent()?;
    if !dir.join("cycle.json").is_file() {
        return None;
    }
    match crate::pick::session::read_cycle(dir) {
        Ok(rec) => Some(match &rec.attempt {
            crate::pick::report::Recorded::Stir(stir) => format!(
                "run {} cycle {}: stirred the pile ({})",
                rec.run, rec.cycle, stir.why
            ),
            crate::pick::report::Recorded::Pick(a) => {
                let outcome = match &a.outcome {
                    crate::pick::report::Outcome::Picked { spring } => {
                        format!("picked pile spring {spring}")
                    }
                    crate::pick::report::Outcome::Failed { cause, detail } => {
                        format!("failed ({}): {detail}", cause.key())
                    }
                };
                format!(
                    "run {} cycle {}: detection #{} tilt {:.0}° ({}): {outcome}",
                    rec.run,
                    rec.cycle,
                    a.detection,
                    a.tilt_deg,
                    a.model.key(),
                )
            }
        }),
        Err(e) => Some(format!("unreadable record: {e}")),
    }
}

/// The ground truth (`truth.json`) of a rendered scene whose folder holds `left`.
fn load_truth_beside(left: &Path) -> Option<Vec<crate::sim::scene::SpringTruth>> {
    let path = left.parent()?.join("truth.json");
    let text = std::fs::read_to_string(path).ok()?;
    serde_json::from_str::<crate::sim::scene::Truth>(&text)
        .ok()
        .map(|t| t.springs)
}
