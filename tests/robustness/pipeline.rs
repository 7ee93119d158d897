//! The vision pipeline on random images: `Pipeline::run_full` on random pairs of the rig's
//! size, drawn over the sample pile or a synthetic background.

use crate::{PAPER_RIG, PRESETS, assert_memory_bounded, config, within};
use coilpick::Params;
use coilpick::camera::load_gray;
use coilpick::vision::Pipeline;
use image::{GrayImage, Luma};
use proptest::prelude::*;
use std::path::Path;
use std::sync::{Arc, LazyLock};
use std::time::Duration;

/// A random pair of the rig's size: either the sample pile (`assets/sample`) or a synthetic
/// background, with noise, bright dots, streaks (rows of short bars, like a spring's side),
/// large blobs (end-face sized) and dark patches added. A synthetic right image is either the
/// left shifted by `shift` px (a parallax of a plausible depth, so correspondences form) or an
/// image of its own.
#[derive(Debug, Clone)]
struct Scene {
    seed: u64,
    sample: bool,
    background: u8,
    noise: u8,
    dots: usize,
    dot_radius: i32,
    streaks: usize,
    blobs: usize,
    patches: usize,
    pattern: Pattern,
    shift: Option<u32>,
    preset: usize,
}

/// A regular pattern under everything else: the extremes of a threshold and of the component
/// count.
#[derive(Debug, Clone, Copy)]
enum Pattern {
    None,
    /// Squares of `n` px, alternately bright and background.
    Checkerboard(u32),
    /// Vertical bright stripes of `n` px.
    Stripes(u32),
    /// Every pixel saturated.
    White,
}

fn scene() -> impl Strategy<Value = Scene> {
    (
        (any::<u64>(), any::<bool>(), 0u8..=120, 0u8..=60),
        (
            prop_oneof![0usize..50, 50usize..3000, 3000usize..30_000],
            0i32..=4,
            0usize..300,
        ),
        (
            0usize..6,
            0usize..20,
            prop::option::of(240u32..=330),
            0usize..3,
        ),
        prop_oneof![
            6 => Just(Pattern::None),
            1 => (1u32..40).prop_map(Pattern::Checkerboard),
            1 => (1u32..40).prop_map(Pattern::Stripes),
            1 => Just(Pattern::White),
        ],
    )
        .prop_map(
            |(
                (seed, sample, background, noise),
                (dots, dot_radius, streaks),
                (blobs, patches, shift, preset),
                pattern,
            )| Scene {
                seed,
                sample,
                background,
                noise,
                dots,
                dot_radius,
                streaks,
                blobs,
                patches,
                pattern,
                shift,
                preset,
            },
        )
}

/// A 64-bit xorshift: the images are made in the test, not by proptest (1.2 Mpx each).
struct XorShift(u64);

impl XorShift {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        self.0
    }
    fn below(&mut self, n: u64) -> u64 {
        self.next() % n.max(1)
    }
    fn angle(&mut self) -> f64 {
        (self.below(3600) as f64 / 10.0).to_radians()
    }
}

static SAMPLE_PAIR: LazyLock<(GrayImage, GrayImage)> = LazyLock::new(|| {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/sample");
    let left = load_gray(&dir.join("left.png")).unwrap().image;
    let right = load_gray(&dir.join("right.png")).unwrap().image;
    (left, right)
});

fn disc(img: &mut GrayImage, cx: i64, cy: i64, r: i64, v: u8) {
    let (w, h) = (i64::from(img.width()), i64::from(img.height()));
    for y in (cy - r).max(0)..=(cy + r).min(h - 1) {
        for x in (cx - r).max(0)..=(cx + r).min(w - 1) {
            if (x - cx).pow(2) + (y - cy).pow(2) <= r * r {
                img.put_pixel(x as u32, y as u32, Luma([v]));
            }
        }
    }
}

/// `base` (or a synthetic background) with the scene's disturbances, drawn from `salt`.
fn render(scene: &Scene, base: Option<&GrayImage>, w: u32, h: u32, salt: u64) -> GrayImage {
    let mut rng = XorShift((scene.seed ^ salt ^ 0x9E37_79B9_7F4A_7C15) | 1);
    let noise = u64::from(scene.noise);
    let mut img = GrayImage::from_fn(w, h, |x, y| {
        let v = match scene.pattern {
            Pattern::Checkerboard(n) if (x / n + y / n) % 2 == 0 => 255,
            Pattern::Stripes(n) if (x / n) % 2 == 0 => 255,
            Pattern::White => 255,
            _ => base.map_or(scene.background, |b| b.get_pixel(x, y).0[0]),
        };
        let n = if noise == 0 { 0 } else { rng.below(noise) };
        Luma([v.saturating_add(n as u8)])
    });
    let (wi, hi) = (u64::from(w), u64::from(h));
    for _ in 0..scene.dots {
        let (x, y) = (rng.below(wi) as i64, rng.below(hi) as i64);
        let v = 150 + rng.below(106) as u8;
        disc(&mut img, x, y, i64::from(scene.dot_radius), v);
    }
    for _ in 0..scene.streaks {
        let (x0, y0) = (rng.below(wi) as f64, rng.below(hi) as f64);
        let (angle, along) = (rng.angle(), rng.angle());
        let len = 4 + rng.below(30);
        let spacing = 8.0 + rng.below(20) as f64;
        for k in 0..1 + rng.below(8) {
            let (bx, by) = (
                x0 + k as f64 * spacing * along.cos(),
                y0 + k as f64 * spacing * along.sin(),
            );
            for t in 0..len {
                let (x, y) = (bx + t as f64 * angle.cos(), by + t as f64 * angle.sin());
                disc(&mut img, x as i64, y as i64, 1, 255);
            }
        }
    }
    for _ in 0..scene.blobs {
        let (x, y) = (rng.below(wi) as i64, rng.below(hi) as i64);
        disc(&mut img, x, y, 10 + rng.below(50) as i64, 250);
    }
    for _ in 0..scene.patches {
        let (x, y) = (rng.below(wi) as i64, rng.below(hi) as i64);
        disc(&mut img, x, y, 5 + rng.below(80) as i64, scene.background);
    }
    img
}

static PIPELINES: LazyLock<Vec<Arc<Pipeline>>> = LazyLock::new(|| {
    let presets = [
        Params::paper(),
        Params::simulated_cell().unwrap(),
        serde_json::from_str(&PRESETS[2]).unwrap(),
    ];
    presets
        .into_iter()
        .map(|p: Params| Arc::new(Pipeline::new(&PAPER_RIG, p.vision).unwrap()))
        .collect()
});

proptest! {
    // About 35 ms a case with the dev profile (opt-level 2).
    #![proptest_config(config(32))]

    /// `Pipeline::run_full` on random pairs of the rig's size: an answer within the time limit,
    /// every reported spring with finite numbers and references to highlights that exist,
    /// counts that agree with the lists.
    #[test]
    fn pipeline_survives_random_images(scene in scene()) {
        let [w, h] = PAPER_RIG.image_size;
        let (left, right) = if scene.sample {
            let (l, r) = &*SAMPLE_PAIR;
            (render(&scene, Some(l), w, h, 1), render(&scene, Some(r), w, h, 2))
        } else {
            let left = render(&scene, None, w, h, 1);
            let right = match scene.shift {
                // The right camera sees a point `dx` px further left.
                Some(dx) => GrayImage::from_fn(w, h, |x, y| {
                    if x + dx < w { *left.get_pixel(x + dx, y) } else { Luma([scene.background]) }
                }),
                None => render(&scene, None, w, h, 2),
            };
            (left, right)
        };
        let pipeline = Arc::clone(&PIPELINES[scene.preset]);
        let out = within("Pipeline::run_full", Duration::from_secs(60), move || {
            pipeline.run_full(&left, &right).map_err(|e| e.to_string())
        })
        .unwrap_or_else(|e| panic!("the pipeline failed on a valid pair: {e}"));
        let d = &out.detections;
        prop_assert_eq!(d.image_size, [w, h]);
        for spring in &d.springs {
            prop_assert!(spring.non_finite_fields().is_empty(), "{:?}", spring.non_finite_fields());
            for (side, r) in [(&out.left, &spring.left), (&out.right, &spring.right)] {
                for &id in &r.highlights {
                    prop_assert!(
                        id < side.highlights.items.len(),
                        "highlight {} of {}", id, side.highlights.items.len()
                    );
                }
            }
        }
        prop_assert_eq!(d.counts.group_matches, out.group_matches.len());
        prop_assert_eq!(d.counts.groups, [out.left.groups.len(), out.right.groups.len()]);
        assert_memory_bounded();
    }
}
