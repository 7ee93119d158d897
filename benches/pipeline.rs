//! Pipeline timings on full-size 1296x964 pairs rendered in the simulated cell (settled piles):
//! per stage, in total, against the floor (threshold plus connected components on both
//! images), over 10/20/40/80 springs, and the dense surface the grasp planner uses.
//!
//! Run with `make bench` (or `cargo bench --bench pipeline`); figures go to
//! `docs/performance.md`.
#![allow(clippy::expect_used)]

use coilpick::calib::{RectifiedRig, StereoRig};
use coilpick::params::Params;
use coilpick::sim::{Cell, physics, scene};
use coilpick::vision::{Pipeline, binarize, ellipse, estimate, grouping, highlights, stereo};
use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use image::GrayImage;
use opencv::core::Mat;
use std::hint::black_box;

fn pair(springs: usize, seed: u64) -> (GrayImage, GrayImage) {
    let rig = StereoRig::paper_env_a();
    let cell = Cell::paper();
    let spec = Params::paper().vision.spring;
    let (poses, _) = physics::pour(
        &rig,
        &cell,
        &spec,
        springs,
        seed,
        &physics::PourSettings::default(),
    );
    let r = scene::render_scene(&rig, &cell, &spec, &poses, &[], "pile", seed)
        .expect("rendering the bench scene");
    (r.left, r.right)
}

/// The floor: OpenCV threshold and connected components with stats, one image.
fn floor_one(image: &GrayImage, threshold: u8) -> i32 {
    let src = coilpick::cv::gray_as_mat(image).expect("wrap");
    let mut binary = Mat::default();
    opencv::imgproc::threshold(
        &src,
        &mut binary,
        f64::from(threshold),
        255.0,
        opencv::imgproc::THRESH_BINARY,
    )
    .expect("threshold");
    let (mut labels, mut stats, mut centroids) = (Mat::default(), Mat::default(), Mat::default());
    opencv::imgproc::connected_components_with_stats(
        &binary,
        &mut labels,
        &mut stats,
        &mut centroids,
        8,
        opencv::core::CV_32S,
    )
    .expect("components")
}

fn benches(c: &mut Criterion) {
    let rig = StereoRig::paper_env_a();
    let params = Params::paper();
    let pipeline = Pipeline::new(&rig, params.clone().vision).expect("pipeline");
    let (left, right) = pair(40, 3);

    let mut g = c.benchmark_group("floor_40_springs");
    g.bench_function("threshold+components, both images, sequential", |b| {
        b.iter(|| black_box(floor_one(&left, 200)) + black_box(floor_one(&right, 200)));
    });
    g.bench_function("threshold+components, both images, parallel", |b| {
        b.iter(|| {
            let (a, z) = rayon::join(|| floor_one(&left, 200), || floor_one(&right, 200));
            black_box(a + z)
        });
    });
    g.finish();

    let mut g = c.benchmark_group("stages_40_springs");
    g.bench_function("binarize (left)", |b| {
        b.iter(|| binarize::binarize(black_box(&left), &params.vision.binarize).expect("binarize"));
    });
    let (binary, _) = binarize::binarize(&left, &params.vision.binarize).expect("binarize");
    g.bench_function("highlights (left)", |b| {
        b.iter(|| {
            highlights::extract(black_box(&binary), &params.vision.highlights).expect("extract")
        });
    });
    let out = pipeline.run_full(&left, &right).expect("run");
    g.bench_function("grouping (left)", |b| {
        b.iter(|| grouping::group(black_box(&out.left.highlights), &params.vision.grouping));
    });
    g.bench_function("ellipse (left)", |b| {
        b.iter(|| {
            ellipse::fit_end_faces(black_box(&out.left.highlights), &params.vision.ellipse)
                .expect("fit")
        });
    });
    let rect = RectifiedRig::new(&rig).expect("rig");
    let expected = rect.disparity_px(params.vision.stereo.median_depth_mm);
    g.bench_function("stereo", |b| {
        b.iter(|| {
            stereo::match_groups(
                out.left.view(),
                out.right.view(),
                expected,
                &params.vision.stereo,
            )
            .expect("stereo")
        });
    });
    // Beyond the paper: the pile's surface by dense stereo, for the grasp planner.
    let surface = coilpick::pick::surface::surface_config(
        &rect,
        &Cell::paper().part_box,
        &params.vision.spring,
    );
    g.bench_function("dense surface (StereoSGBM, both images)", |b| {
        b.iter(|| {
            coilpick::vision::dense::surface_points(
                &rect,
                black_box(&out.left.image),
                black_box(&out.right.image),
                &surface,
            )
            .expect("dense")
        });
    });
    // What the surface says of each detection (points on it, points seen through it).
    let frame = coilpick::workcell::CellFrame::new(&rig, &Cell::paper().part_box);
    let dense = coilpick::pick::surface::DenseSurface::measure(
        &out,
        &rect,
        &frame,
        &Cell::paper().part_box,
        &params.vision.spring,
    )
    .expect("dense");
    let targets = coilpick::pick::targets::targets_in_cell(&out.detections, &rect, &frame);
    g.bench_function("surface evidence (every detection)", |b| {
        b.iter(|| black_box(dense.evidence(black_box(&targets), &params.vision.spring)));
    });
    g.bench_function("pose+grasp", |b| {
        b.iter(|| {
            estimate::springs(
                &rect,
                &params.vision,
                (&out.left, &out.right),
                &out.group_matches,
                &out.end_face_matches,
            )
        });
    });
    g.finish();

    let mut g = c.benchmark_group("total");
    for springs in [10, 20, 40, 80] {
        let (l, r) = pair(springs, 3);
        g.bench_with_input(BenchmarkId::new("pipeline", springs), &springs, |b, _| {
            b.iter(|| pipeline.run(black_box(&l), black_box(&r)).expect("run"));
        });
    }
    g.finish();
}

criterion_group! {
    name = pipeline;
    config = Criterion::default().sample_size(40).measurement_time(std::time::Duration::from_secs(3));
    targets = benches
}
criterion_main!(pipeline);
