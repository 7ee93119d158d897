//! The paper's Fig. 22 as a PNG: picking trials and picked springs per run, side by side, with
//! the number on each bar and the springs poured as a dashed line.

use super::report::TrialReport;
use image::{Rgb, RgbImage};

/// 5 x 7 glyphs of the characters the plot writes (rows top to bottom, 5 bits each).
fn glyph(c: char) -> [u8; 7] {
    match c {
        '0' => [14, 17, 19, 21, 25, 17, 14],
        '1' => [4, 12, 4, 4, 4, 4, 14],
        '2' => [14, 17, 1, 2, 4, 8, 31],
        '3' => [30, 1, 1, 14, 1, 1, 30],
        '4' => [2, 6, 10, 18, 31, 2, 2],
        '5' => [31, 16, 30, 1, 1, 17, 14],
        '6' => [6, 8, 16, 30, 17, 17, 14],
        '7' => [31, 1, 2, 4, 8, 8, 8],
        '8' => [14, 17, 17, 14, 17, 17, 14],
        '9' => [14, 17, 17, 15, 1, 2, 12],
        'A' => [14, 17, 17, 31, 17, 17, 17],
        'C' => [14, 17, 16, 16, 16, 17, 14],
        'D' => [28, 18, 17, 17, 17, 18, 28],
        'E' => [31, 16, 16, 30, 16, 16, 31],
        'I' => [14, 4, 4, 4, 4, 4, 14],
        'K' => [17, 18, 20, 24, 20, 18, 17],
        'L' => [16, 16, 16, 16, 16, 16, 31],
        'N' => [17, 25, 21, 19, 17, 17, 17],
        'O' => [14, 17, 17, 17, 17, 17, 14],
        'P' => [30, 17, 17, 30, 16, 16, 16],
        'R' => [30, 17, 17, 30, 20, 18, 17],
        'S' => [15, 16, 16, 14, 1, 1, 30],
        'T' => [31, 4, 4, 4, 4, 4, 4],
        'U' => [17, 17, 17, 17, 17, 17, 14],
        'G' => [14, 17, 16, 23, 17, 17, 15],
        'H' => [17, 17, 17, 31, 17, 17, 17],
        'W' => [17, 17, 17, 21, 21, 21, 10],
        'F' => [31, 16, 16, 30, 16, 16, 16],
        '%' => [24, 25, 2, 4, 8, 19, 3],
        '.' => [0, 0, 0, 0, 0, 12, 12],
        ':' => [0, 12, 12, 0, 12, 12, 0],
        '-' => [0, 0, 0, 31, 0, 0, 0],
        '/' => [1, 1, 2, 4, 8, 16, 16],
        _ => [0; 7],
    }
}

/// Writes `text` with its top left corner at (x, y), each font pixel `scale` pixels.
fn text(img: &mut RgbImage, x: i64, y: i64, scale: i64, colour: Rgb<u8>, text: &str) {
    for (k, c) in text.chars().enumerate() {
        let rows = glyph(c.to_ascii_uppercase());
        for (r, bits) in rows.iter().enumerate() {
            for col in 0..5 {
                if bits & (1 << (4 - col)) == 0 {
                    continue;
                }
                let (px, py) = (x + (k as i64 * 6 + col) * scale, y + r as i64 * scale);
                fill(img, px, py, px + scale, py + scale, colour);
            }
        }
    }
}

/// Width of `text` written at `scale`, px.
fn text_width(scale: i64, text: &str) -> i64 {
    text.chars().count() as i64 * 6 * scale - scale
}

/// Fills the rectangle [x0, x1) x [y0, y1), clipped to the image.
fn fill(img: &mut RgbImage, x0: i64, y0: i64, x1: i64, y1: i64, colour: Rgb<u8>) {
    let (w, h) = (i64::from(img.width()), i64::from(img.height()));
    for y in y0.max(0)..y1.min(h) {
        for x in x0.max(0)..x1.min(w) {
            img.put_pixel(x as u32, y as u32, colour);
        }
    }
}

/// Colour of the trials' bars.
const TRIALS: Rgb<u8> = Rgb([70, 110, 190]);
/// Colour of the picked springs' bars.
const PICKED: Rgb<u8> = Rgb([230, 140, 40]);
/// Colour of the axes and the text.
const BLACK: Rgb<u8> = Rgb([0, 0, 0]);

/// Draws the trials and picked springs of every run of `report`.
#[must_use]
pub fn fig22(report: &TrialReport) -> RgbImage {
    let runs = report.runs.len().max(1);
    let (w, h) = (140 + 150 * runs as u32, 420u32);
    let mut img = RgbImage::from_pixel(w, h, Rgb([255, 255, 255]));
    let max = report
        .runs
        .iter()
        .map(|r| r.attempts.len().max(r.springs))
        .max()
        .unwrap_or(1)
        .max(1);
    let axes = Axes::new(w, h, max);
    axes.draw(&mut img);
    // Springs poured: a dashed line.
    let y = axes.y_of(report.springs as f64);
    let mut x = axes.left;
    while x < axes.right {
        let x1 = (x + 8).min(axes.right);
        fill(&mut img, x, y - 1, x1, y + 1, Rgb([120, 120, 120]));
        x += 14;
    }
    draw_bars(&mut img, &axes, report);
    draw_legend(&mut img, &axes, report);
    img
}

/// The plot area, px, and the value scale of the vertical axis.
struct Axes {
    left: i64,
    right: i64,
    top: i64,
    bottom: i64,
    /// Value at the top of the axis: `max` rounded up to a tick.
    top_value: usize,
    /// Value between ticks.
    step: usize,
}

impl Axes {
    /// The axes of a `w` x `h` image for values up to `max`.
    fn new(w: u32, h: u32, max: usize) -> Self {
        // A round top of the axis.
        let step = if max > 50 { 20 } else { 10 };
        Self {
            left: 70,
            right: i64::from(w) - 30,
            top: 60,
            bottom: i64::from(h) - 60,
            top_value: max.div_ceil(step) * step,
            step,
        }
    }

    /// The image row of value `v`.
    fn y_of(&self, v: f64) -> i64 {
        self.bottom - ((v / self.top_value as f64) * (self.bottom - self.top) as f64).round() as i64
    }

    /// Draws both axes, the ticks with their values and a light grid line at each.
    fn draw(&self, img: &mut RgbImage) {
        let (left, right, top, bottom) = (self.left, self.right, self.top, self.bottom);
        fill(img, left - 2, top, left, bottom + 1, BLACK);
        fill(img, left, bottom, right, bottom + 2, BLACK);
        let mut v = 0;
        while v <= self.top_value {
            let y = self.y_of(v as f64);
            fill(img, left - 8, y, left - 2, y + 1, BLACK);
            fill(img, left, y, right, y + 1, Rgb([225, 225, 225]));
            let label = v.to_string();
            let x = left - 12 - text_width(2, &label);
            text(img, x, y - 7, 2, BLACK, &label);
            v += self.step;
        }
    }
}

/// Draws each run's trials and picked springs as two labelled bars, and the run's name.
fn draw_bars(img: &mut RgbImage, axes: &Axes, report: &TrialReport) {
    let runs = report.runs.len().max(1);
    let slot = (axes.right - axes.left) / runs as i64;
    for (k, r) in report.runs.iter().enumerate() {
        let x0 = axes.left + k as i64 * slot + slot / 2 - 45;
        for (i, (value, colour)) in [(r.attempts.len(), TRIALS), (r.picked, PICKED)]
            .into_iter()
            .enumerate()
        {
            let bx = x0 + i as i64 * 46;
            let by = axes.y_of(value as f64);
            fill(img, bx, by, bx + 42, axes.bottom, colour);
            let label = value.to_string();
            let x = bx + 21 - text_width(2, &label) / 2;
            text(img, x, by - 20, 2, BLACK, &label);
        }
        let label = format!("RUN {}", k + 1);
        let x = x0 + 44 - text_width(2, &label) / 2;
        text(img, x, axes.bottom + 14, 2, BLACK, &label);
    }
}

/// Draws the legend at the top left and the success rates at the top right.
fn draw_legend(img: &mut RgbImage, axes: &Axes, report: &TrialReport) {
    let left = axes.left;
    fill(img, left + 10, 16, left + 30, 32, TRIALS);
    text(img, left + 38, 18, 2, BLACK, "TRIALS");
    fill(img, left + 140, 16, left + 160, 32, PICKED);
    text(img, left + 168, 18, 2, BLACK, "PICKED");
    let rates = format!(
        "PER TRIAL {:.0}%  PER SPRING {:.0}%",
        100.0 * report.per_trial_success,
        100.0 * report.per_spring_success
    );
    let x = axes.right - text_width(2, &rates);
    text(img, x, 18, 2, BLACK, &rates);
}
