//! Background threads of the workbench: the pipeline, pick planning, the simulated cell's
//! renderer and the live cameras. The UI thread only sends requests and picks up results; it
//! never waits.

use crate::calib::StereoRig;
use crate::camera::live::{CameraSpec, StereoCapture};
use crate::params::Params;
use crate::sim::cell::Cell;
use crate::sim::scene::SpringTruth;
use crate::vision::{Pipeline, PipelineOutput};
use image::GrayImage;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{Receiver, Sender, TryRecvError, channel};
use std::thread::JoinHandle;
use std::time::Instant;

/// A stereo pair and where it came from.
#[derive(Debug, Clone)]
pub struct Frame {
    /// Left image, 8-bit gray.
    pub left: GrayImage,
    /// Right image, 8-bit gray.
    pub right: GrayImage,
    /// Where it came from, for the status bar.
    pub label: String,
    /// The ground truth when the frame is a render of the simulated cell.
    pub truth: Option<Vec<SpringTruth>>,
}

/// A result made ready for display on the pipeline thread.
#[derive(Debug)]
pub struct Prepared {
    /// The full pipeline result.
    pub output: Arc<PipelineOutput>,
    /// The rectified source images (left, right); `None` when the frame and rig are those of
    /// the previous result, so the textures already shown stay (a slider drag re-runs the
    /// pipeline on one frame many times).
    pub source: Option<[egui::ColorImage; 2]>,
    /// Binary images, left and right.
    pub binary: [egui::ColorImage; 2],
    /// Highlights coloured by class, left and right.
    pub classes: [egui::ColorImage; 2],
    /// The tiles of each class image that hold a highlight (`view::class_tile_rects`).
    pub class_tiles: [Vec<[u32; 4]>; 2],
    /// Each spring's grasp point in the left and right rectified images, px.
    pub grasp_px: Vec<[[f64; 2]; 2]>,
    /// `f T` of the rectified rig, px mm (depth = f T / parallax).
    pub focal_baseline_px_mm: f64,
    /// The reference plane's unit normal in the detections' frame.
    pub plane_normal: [f64; 3],
}

/// A frame's images for display without a result: the source images as they are, the binary
/// layer black and the class layer empty.
#[derive(Debug)]
pub struct Unprocessed {
    /// The frame's images, left and right.
    pub source: [egui::ColorImage; 2],
    /// Black images of the frame's size.
    pub binary: [egui::ColorImage; 2],
    /// Transparent images of the frame's size.
    pub classes: [egui::ColorImage; 2],
}

impl Unprocessed {
    fn of(frame: &Frame) -> Self {
        let blank = |img: &GrayImage, color: egui::Color32| {
            egui::ColorImage::new(
                [img.width() as usize, img.height() as usize],
                vec![color; (img.width() * img.height()) as usize],
            )
        };
        Self {
            source: [gray_image(&frame.left), gray_image(&frame.right)],
            binary: [
                blank(&frame.left, egui::Color32::BLACK),
                blank(&frame.right, egui::Color32::BLACK),
            ],
            classes: [
                blank(&frame.left, egui::Color32::TRANSPARENT),
                blank(&frame.right, egui::Color32::TRANSPARENT),
            ],
        }
    }
}

/// What the pipeline thread sends back.
#[derive(Debug)]
pub struct DetectOutcome {
    /// The request this answers.
    pub generation: u64,
    /// The parameters it ran with.
    pub params: Params,
    /// The result, or the error text.
    pub result: Result<Prepared, String>,
    /// With a failed run on a frame the UI does not show yet: that frame's images with empty
    /// layers, so the new pair is seen (not the last result's) while the error is read.
    pub unprocessed: Option<Box<Unprocessed>>,
    /// Wall time from the request to the result, ms (queueing included).
    pub latency_ms: f64,
}

/// An 8-bit gray image for egui.
fn gray_image(img: &GrayImage) -> egui::ColorImage {
    egui::ColorImage::from_gray([img.width() as usize, img.height() as usize], img.as_raw())
}

/// A pipeline result made ready for display: the class layers and their tiles, the binary
/// images, the source images when `with_source`, and the grasp points in both images.
fn prepare(
    pipeline: &Pipeline,
    output: PipelineOutput,
    with_source: bool,
) -> Result<Prepared, String> {
    let size = [
        output.left.image.width() as usize,
        output.left.image.height() as usize,
    ];
    let classes = |side| {
        crate::overlay::class_layer_rgba(side)
            .map(|rgba| egui::ColorImage::from_rgba_unmultiplied(size, &rgba))
            .map_err(|e| e.to_string())
    };
    let classes = [classes(&output.left)?, classes(&output.right)?];
    let tiles = |side: &crate::vision::SideResult| {
        super::view::class_tile_rects(
            side.image.width(),
            side.image.height(),
            side.highlights.items.iter().map(|h| h.bbox_px),
        )
    };
    let class_tiles = [tiles(&output.left), tiles(&output.right)];
    let source = with_source.then(|| {
        [
            gray_image(&output.left.image),
            gray_image(&output.right.image),
        ]
    });
    let binary = [
        gray_image(&output.left.binary),
        gray_image(&output.right.binary),
    ];
    let rig = pipeline.rig();
    let grasp_px = output
        .detections
        .springs
        .iter()
        .map(|s| {
            let g = nalgebra::Point3::new(s.grasp_mm[0], s.grasp_mm[1], s.grasp_mm[2]);
            let (l, r) = (rig.project_left(&g), rig.project_right(&g));
            [[l.x, l.y], [r.x, r.y]]
        })
        .collect();
    Ok(Prepared {
        output: Arc::new(output),
        source,
        binary,
        classes,
        class_tiles,
        grasp_px,
        focal_baseline_px_mm: rig.focal_px * rig.baseline_mm,
        plane_normal: rig.reference_plane.normal,
    })
}

/// A thread that answers requests one at a time, always the newest: requests that pile up
/// while it works are dropped but the last, so dragging a slider never queues stale runs.
pub(crate) struct NewestWins<Req, Out> {
    /// Requests to the thread (`None` once dropped, which ends it).
    tx: Option<Sender<Req>>,
    /// Answers from the thread.
    rx: Receiver<Out>,
    /// The thread, joined on drop.
    handle: Option<JoinHandle<()>>,
}

impl<Req: Send + 'static, Out: Send + 'static> NewestWins<Req, Out> {
    /// Starts the thread `name`; `make` builds the answering function on it (so what it keeps
    /// between requests never crosses threads), `wake` is called after each answer.
    pub(crate) fn start<F: FnMut(Req) -> Out>(
        name: &str,
        make: impl FnOnce() -> F + Send + 'static,
        wake: impl Fn() + Send + 'static,
    ) -> Self {
        let (tx, requests) = channel::<Req>();
        let (outcomes, rx) = channel();
        let handle = std::thread::Builder::new()
            .name(name.to_owned())
            .spawn(move || {
                let mut answer = make();
                while let Some(request) = newest_request(&requests) {
                    if outcomes.send(answer(request)).is_err() {
                        return;
                    }
                    wake();
                }
            })
            .ok();
        Self {
            tx: Some(tx),
            rx,
            handle,
        }
    }

    /// Queues a request. A send fails only when the thread died; the UI then shows no new
    /// results.
    pub(crate) fn send(&self, request: Req) {
        if let Some(tx) = &self.tx {
            let _ = tx.send(request);
        }
    }

    /// The newest answer that arrived since the last call, if any.
    pub(crate) fn newest(&self) -> Option<Out> {
        let mut newest = None;
        while let Ok(outcome) = self.rx.try_recv() {
            newest = Some(outcome);
        }
        newest
    }
}

impl<Req, Out> Drop for NewestWins<Req, Out> {
    fn drop(&mut self) {
        // Closing the channel ends the thread's loop.
        self.tx = None;
        if let Some(h) = self.handle.take() {
            let _ = h.join();
        }
    }
}

/// Waits for a request and returns the newest of those queued; `None` once the sending side
/// is gone.
fn newest_request<Req>(requests: &Receiver<Req>) -> Option<Req> {
    let mut request = requests.recv().ok()?;
    loop {
        match requests.try_recv() {
            Ok(newer) => request = newer,
            Err(TryRecvError::Empty) => return Some(request),
            Err(TryRecvError::Disconnected) => return None,
        }
    }
}

/// A run of the pipeline asked for by the UI.
struct DetectRequest {
    /// Which request this is.
    generation: u64,
    /// The rig to detect with.
    rig: StereoRig,
    /// The preset to detect with.
    params: Params,
    /// The pair.
    frame: Arc<Frame>,
    /// When it was asked for (for the latency).
    sent: Instant,
}

/// The pipeline on its own thread; the newest request wins.
pub struct DetectWorker {
    /// The pipeline's thread.
    worker: NewestWins<DetectRequest, DetectOutcome>,
    /// Generation of the next request.
    next_generation: u64,
}

impl std::fmt::Debug for DetectWorker {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("DetectWorker")
            .field("next_generation", &self.next_generation)
            .finish_non_exhaustive()
    }
}

/// The pipeline's answer to each request. It keeps the pipeline (built again when the rig
/// changes) and which frame's source images the UI already has, so that a slider drag on one
/// frame sends them only once.
fn detector() -> impl FnMut(DetectRequest) -> DetectOutcome {
    let mut pipeline: Option<(StereoRig, Pipeline)> = None;
    // The frame (and rig) whose source images the UI already has.
    let mut shown: Option<(Arc<Frame>, StereoRig)> = None;
    move |request| {
        let same_source = shown
            .as_ref()
            .is_some_and(|(f, rig)| Arc::ptr_eq(f, &request.frame) && *rig == request.rig);
        let result = run_one(&mut pipeline, &request, !same_source);
        let unprocessed =
            (result.is_err() && !same_source).then(|| Box::new(Unprocessed::of(&request.frame)));
        if result.is_ok() || unprocessed.is_some() {
            shown = Some((Arc::clone(&request.frame), request.rig.clone()));
        }
        DetectOutcome {
            generation: request.generation,
            params: request.params,
            result,
            unprocessed,
            latency_ms: request.sent.elapsed().as_secs_f64() * 1e3,
        }
    }
}

/// Runs the pipeline on the request's frame, with a new pipeline when the rig is not the one
/// it was built for.
fn run_one(
    pipeline: &mut Option<(StereoRig, Pipeline)>,
    request: &DetectRequest,
    with_source: bool,
) -> Result<Prepared, String> {
    let stale = pipeline.as_ref().is_none_or(|(rig, _)| *rig != request.rig);
    if stale {
        let p = Pipeline::new(&request.rig, request.params.vision.clone())
            .map_err(|e| e.to_string())?;
        *pipeline = Some((request.rig.clone(), p));
    }
    let Some((_, p)) = pipeline.as_mut() else {
        return Err("no pipeline".to_owned());
    };
    p.set_config(request.params.vision.clone())
        .map_err(|e| e.to_string())?;
    let output = p
        .run_full(&request.frame.left, &request.frame.right)
        .map_err(|e| e.to_string())?;
    prepare(p, output, with_source)
}

impl DetectWorker {
    /// Starts the thread; `wake` is called after each result (the UI's repaint request).
    #[must_use]
    pub fn start(wake: impl Fn() + Send + 'static) -> Self {
        Self {
            worker: NewestWins::start("coilpick-detect", detector, wake),
            next_generation: 1,
        }
    }

    /// Asks for a run; returns its generation number.
    pub fn request(&mut self, rig: &StereoRig, params: &Params, frame: &Arc<Frame>) -> u64 {
        let generation = self.next_generation;
        self.next_generation += 1;
        self.worker.send(DetectRequest {
            generation,
            rig: rig.clone(),
            params: params.clone(),
            frame: Arc::clone(frame),
            sent: Instant::now(),
        });
        generation
    }

    /// The newest result that arrived since the last call, if any.
    pub fn poll(&mut self) -> Option<DetectOutcome> {
        self.worker.newest()
    }
}

/// A render of the simulated cell requested by the operator.
#[derive(Debug, Clone)]
pub struct RenderRequest {
    /// The rig to render with.
    pub rig: StereoRig,
    /// The cell.
    pub cell: Cell,
    /// The spring type.
    pub params: Params,
    /// Springs in the pile.
    pub springs: usize,
    /// Seed of the pile.
    pub seed: u64,
}

/// The render's first stage: the physics of the pour.
const POUR_STAGE: &str = "pouring and settling";
/// The render's second stage: both images and the ground truth.
const RENDER_STAGE: &str = "rendering and ground truth";

/// Renders piles on a thread of their own (seconds each).
pub struct RenderWorker {
    rx: Receiver<Result<Option<(Frame, f64)>, String>>,
    cancel: crate::sim::physics::CancelFlag,
    busy: Arc<AtomicBool>,
    progress: crate::gui::progress::JobProgress,
    springs: usize,
}

impl std::fmt::Debug for RenderWorker {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RenderWorker")
            .field("busy", &self.busy.load(Ordering::Relaxed))
            .finish_non_exhaustive()
    }
}

impl RenderWorker {
    /// Starts rendering `request`, expected to take `expected_s` (from the last pile);
    /// `wake` is called when it is done.
    #[must_use]
    pub fn start(
        request: RenderRequest,
        expected_s: Option<f64>,
        wake: impl Fn() + Send + 'static,
    ) -> Self {
        let (tx, rx) = channel();
        let busy = Arc::new(AtomicBool::new(true));
        let flag = Arc::clone(&busy);
        let progress = crate::gui::progress::JobProgress::new(POUR_STAGE, 2, expected_s);
        let reporter = progress.clone();
        let springs = request.springs;
        let cancel = crate::sim::physics::CancelFlag::default();
        let cancelled = cancel.clone();
        let spawned = std::thread::Builder::new()
            .name("coilpick-render".to_owned())
            .spawn(move || {
                let start = Instant::now();
                let r = &request;
                let spec = &r.params.vision.spring;
                let settings = crate::sim::physics::PourSettings {
                    cancel: Some(cancelled.clone()),
                    ..crate::sim::physics::PourSettings::default()
                };
                let (poses, _) =
                    crate::sim::physics::pour(&r.rig, &r.cell, spec, r.springs, r.seed, &settings);
                if cancelled.is_cancelled() {
                    let _ = tx.send(Ok(None));
                    flag.store(false, Ordering::Relaxed);
                    wake();
                    return;
                }
                reporter.set(RENDER_STAGE, 1, 2);
                let result = crate::sim::scene::render_scene(
                    &r.rig,
                    &r.cell,
                    spec,
                    &poses,
                    &[],
                    "pile",
                    r.seed,
                )
                .map(|rendered| {
                    Some((
                        Frame {
                            left: rendered.left,
                            right: rendered.right,
                            label: format!(
                                "simulated cell: {} springs, seed {}",
                                r.springs, r.seed
                            ),
                            truth: Some(rendered.truth.springs),
                        },
                        start.elapsed().as_secs_f64(),
                    ))
                })
                .map(|done| done.filter(|_| !cancelled.is_cancelled()))
                .map_err(|e| e.to_string());
                let _ = tx.send(result);
                flag.store(false, Ordering::Relaxed);
                wake();
            });
        if spawned.is_err() {
            busy.store(false, Ordering::Relaxed);
        }
        Self {
            rx,
            cancel,
            busy,
            progress,
            springs,
        }
    }

    /// Stops the render: the pour ends within a few physics steps (a render already under
    /// way finishes, about 2.5 s, and is dropped); [`Self::poll`] then gives `Ok(None)`.
    pub fn cancel(&self) {
        self.cancel.cancel();
    }

    /// How far the render got.
    #[must_use]
    pub fn progress(&self) -> &crate::gui::progress::JobProgress {
        &self.progress
    }

    /// The springs being poured.
    #[must_use]
    pub fn springs(&self) -> usize {
        self.springs
    }

    /// Whether the render is still running.
    #[must_use]
    pub fn busy(&self) -> bool {
        self.busy.load(Ordering::Relaxed)
    }

    /// The finished frame and the seconds it took, once (`None` inside when it was
    /// cancelled); an error when the render thread ended (or never started) without one.
    pub fn poll(&self) -> Option<Result<Option<(Frame, f64)>, String>> {
        match self.rx.try_recv() {
            Ok(done) => Some(done),
            Err(std::sync::mpsc::TryRecvError::Empty) => None,
            Err(std::sync::mpsc::TryRecvError::Disconnected) => {
                Some(Err("the render thread ended without a result".to_owned()))
            }
        }
    }
}

/// A message of the live-camera thread.
#[derive(Debug)]
pub enum LiveEvent {
    /// A new pair and the frame rate so far.
    Frame(Frame, f64),
    /// The cameras failed; the thread has stopped.
    Failed(String),
}

/// Grabs two cameras continuously on a thread; the UI takes the newest pair.
pub struct LiveWorker {
    rx: Receiver<LiveEvent>,
    stop: Arc<AtomicBool>,
    handle: Option<JoinHandle<()>>,
}

impl std::fmt::Debug for LiveWorker {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LiveWorker").finish_non_exhaustive()
    }
}

impl LiveWorker {
    /// Opens both cameras on the thread and starts grabbing; failures arrive as
    /// [`LiveEvent::Failed`].
    #[must_use]
    pub fn start(left: String, right: String, wake: impl Fn() + Send + 'static) -> Self {
        let (tx, rx) = channel();
        let stop = Arc::new(AtomicBool::new(false));
        let flag = Arc::clone(&stop);
        let handle = std::thread::Builder::new()
            .name("coilpick-live".to_owned())
            .spawn(move || {
                let label = format!("cameras {left} / {right}");
                let mut cap = match StereoCapture::open(CameraSpec(left), CameraSpec(right)) {
                    Ok(c) => c,
                    Err(e) => {
                        let _ = tx.send(LiveEvent::Failed(e.to_string()));
                        wake();
                        return;
                    }
                };
                while !flag.load(Ordering::Relaxed) {
                    let event = match cap.grab() {
                        Ok((l, r)) => LiveEvent::Frame(
                            Frame {
                                left: l,
                                right: r,
                                label: label.clone(),
                                truth: None,
                            },
                            cap.frame_rate_hz(),
                        ),
                        Err(e) => LiveEvent::Failed(e.to_string()),
                    };
                    let failed = matches!(event, LiveEvent::Failed(_));
                    if tx.send(event).is_err() {
                        return;
                    }
                    wake();
                    if failed {
                        return;
                    }
                }
            })
            .ok();
        Self { rx, stop, handle }
    }

    /// Everything that arrived since the last call, newest frame only.
    pub fn poll(&self) -> Vec<LiveEvent> {
        let mut frame = None;
        let mut out = Vec::new();
        while let Ok(ev) = self.rx.try_recv() {
            match ev {
                LiveEvent::Frame(..) => frame = Some(ev),
                LiveEvent::Failed(_) => out.push(ev),
            }
        }
        out.splice(0..0, frame);
        out
    }
}

impl Drop for LiveWorker {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(h) = self.handle.take() {
            let _ = h.join();
        }
    }
}
