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

fn text_width(scale: i64, text: &str) -> i64 {
    text.chars().count() as i64 * 6 * scale - scale
}

fn fill(img: &mut RgbImage, x0: i64, y0: i64, x1: i64, y1: i64, colour: Rgb<u8>) {
    let (w, h) = (i64::from(img.width()), i64::from(img.height()));
    for y in y0.max(0)..y1.min(h) {
        for x in x0.max(0)..x1.min(w) {
            img.put_pixel(x as u32, y as u32, colour);
        }
    }
}

/// Draws the trials and picked springs of every run of `report`.
#[must_use]
pub fn fig22(report: &TrialReport) -> RgbImage {
    let runs = report.runs.len().max(1);
    let (w, h) = (140 + 150 * runs as u32, 420u32);
    let mut img = RgbImage::from_pixel(w, h, Rgb([255, 255, 255]));
    let black = Rgb([0, 0, 0]);
    let trials_c = Rgb([70, 110, 190]);
    let picked_c = Rgb([230, 140, 40]);
    let (left, right, top, bottom) = (70i64, i64::from(w) - 30, 60i64, i64::from(h) - 60);
    let max = report
        .runs
        .iter()
        .map(|r| r.attempts.len().max(r.springs))
        .max()
        .unwrap_or(1)
        .max(1);
    // A round top of the axis.
    let step = if max > 50 { 20 } else { 10 };
    let top_value = max.div_ceil(step) * step;
    let y_of = |v: f64| bottom - ((v / top_value as f64) * (bottom - top) as f64).round() as i64;
    // Axes and ticks.
    fill(&mut img, left - 2, top, left, bottom + 1, black);
    fill(&mut img, left, bottom, right, bottom + 2, black);
    let mut v = 0;
    while v <= top_value {
        let y = y_of(v as f64);
        fill(&mut img, left - 8, y, left - 2, y + 1, black);
        fill(&mut img, left, y, right, y + 1, Rgb([225, 225, 225]));
        let label = v.to_string();
        text(
            &mut img,
            left - 12 - text_width(2, &label),
            y - 7,
            2,
            black,
            &label,
        );
        v += step;
    }
    // Springs poured: a dashed line.
    let poured = report.springs as f64;
    let y = y_of(poured);
    let mut x = left;
    while x < right {
        fill(
            &mut img,
            x,
            y - 1,
            (x + 8).min(right),
            y + 1,
            Rgb([120, 120, 120]),
        );
        x += 14;
    }
    // Bars.
    let slot = (right - left) / runs as i64;
    for (k, r) in report.runs.iter().enumerate() {
        let x0 = left + k as i64 * slot + slot / 2 - 45;
        for (i, (value, colour)) in [(r.attempts.len(), trials_c), (r.picked, picked_c)]
            .into_iter()
            .enumerate()
        {
            let bx = x0 + i as i64 * 46;
            let by = y_of(value as f64);
            fill(&mut img, bx, by, bx + 42, bottom, colour);
            let label = value.to_string();
            text(
                &mut img,
                bx + 21 - text_width(2, &label) / 2,
                by - 20,
                2,
                black,
                &label,
            );
        }
        let label = format!("RUN {}", k + 1);
        text(
            &mut img,
            x0 + 44 - text_width(2, &label) / 2,
            bottom + 14,
            2,
            black,
            &label,
        );
    }
    // Legend and the rates.
    fill(&mut img, left + 10, 16, left + 30, 32, trials_c);
    text(&mut img, left + 38, 18, 2, black, "TRIALS");
    fill(&mut img, left + 140, 16, left + 160, 32, picked_c);
    text(&mut img, left + 168, 18, 2, black, "PICKED");
    let rates = format!(
        "PER TRIAL {:.0}%  PER SPRING {:.0}%",
        100.0 * report.per_trial_success,
        100.0 * report.per_spring_success
    );
    text(
        &mut img,
        right - text_width(2, &rates),
        18,
        2,
        black,
        &rates,
    );
    img
}
