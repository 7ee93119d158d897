//! The pipeline on pathological 1296x964 pairs, with every preset in `presets/`: sensor noise
//! over the whole image, bright dots on a regular lattice (every 10, 14, 22 and 30 px), a
//! periodic grid of lines, 12,000 scattered two-pixel highlights and a saturated image. None
//! holds a spring; each must still finish in bounded time (the caps on highlights, groups and
//! correspondences, and the end-turn search linear in what it examines, are what bound it).
//!
//! Run with `cargo bench --bench pathological`; figures go to `docs/performance.md`.
#![allow(clippy::expect_used)]

use coilpick::calib::StereoRig;
use coilpick::params::Params;
use coilpick::vision::Pipeline;
use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use image::{GrayImage, Luma};
use rand::Rng;
use rand::SeedableRng;
use std::hint::black_box;

const WIDTH_PX: u32 = 1296;
const HEIGHT_PX: u32 = 964;

/// Square dots of `size` px, 255 on 30, every `step` px, the lattice moved `shift` px right.
fn dots(step: u32, shift: u32) -> GrayImage {
    let size = 3;
    GrayImage::from_fn(WIDTH_PX, HEIGHT_PX, |x, y| {
        let on = x >= size + shift
            && y >= size
            && (x - size - shift) % step < size
            && (y - size) % step < size
            && x < WIDTH_PX - size
            && y < HEIGHT_PX - size;
        Luma([if on { 255 } else { 30 }])
    })
}

/// Uniform noise 0..=255 in every pixel.
fn noise(seed: u64) -> GrayImage {
    let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
    GrayImage::from_fn(WIDTH_PX, HEIGHT_PX, |_, _| Luma([rng.random()]))
}

/// One-pixel lines, 255 on 20, every `step` px both ways.
fn grid(step: u32) -> GrayImage {
    GrayImage::from_fn(WIDTH_PX, HEIGHT_PX, |x, y| {
        Luma([if x % step == 0 || y % step == 0 {
            255
        } else {
            20
        }])
    })
}

/// `n` two-pixel highlights, 255 on 25, at random places.
fn speckle(n: usize, seed: u64) -> GrayImage {
    let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
    let mut image = GrayImage::from_pixel(WIDTH_PX, HEIGHT_PX, Luma([25]));
    for _ in 0..n {
        let x = rng.random_range(1..WIDTH_PX - 2);
        let y = rng.random_range(1..HEIGHT_PX - 2);
        image.put_pixel(x, y, Luma([255]));
        image.put_pixel(x + 1, y, Luma([255]));
    }
    image
}

/// The pathological pairs, named.
fn pairs() -> Vec<(&'static str, GrayImage, GrayImage)> {
    let white = GrayImage::from_pixel(WIDTH_PX, HEIGHT_PX, Luma([255]));
    vec![
        ("noise", noise(1), noise(2)),
        ("dots10", dots(10, 0), dots(10, 3)),
        ("dots14", dots(14, 0), dots(14, 4)),
        ("dots22", dots(22, 0), dots(22, 5)),
        ("dots30", dots(30, 0), dots(30, 6)),
        ("grid16", grid(16), grid(16)),
        ("speckle12k", speckle(12_000, 1), speckle(12_000, 2)),
        ("white", white.clone(), white),
    ]
}

/// The presets of `presets/`, by file stem.
fn presets() -> Vec<(String, Params)> {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("presets");
    let mut files: Vec<_> = std::fs::read_dir(&dir)
        .expect("presets/")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "json"))
        .collect();
    files.sort();
    files
        .into_iter()
        .map(|p| {
            let name = p
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_default();
            (name, Params::load(&p).expect("preset"))
        })
        .collect()
}

fn benches(c: &mut Criterion) {
    let rig = StereoRig::paper_env_a();
    let pairs = pairs();
    for (preset, params) in presets() {
        let pipeline = Pipeline::new(&rig, params.vision).expect("pipeline");
        let mut g = c.benchmark_group(format!("pathological/{preset}"));
        for (name, left, right) in &pairs {
            g.bench_with_input(BenchmarkId::from_parameter(name), name, |b, _| {
                b.iter(|| {
                    pipeline
                        .run(black_box(left), black_box(right))
                        .expect("run")
                });
            });
        }
        g.finish();
    }
}

criterion_group! {
    name = pathological;
    config = Criterion::default().sample_size(10).measurement_time(std::time::Duration::from_secs(2));
    targets = benches
}
criterion_main!(pathological);
