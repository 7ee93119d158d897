//! Marks drawn cheaply for software rasterisers (decision 0003): the class layer as a mesh of
//! only the tiles that hold a highlight, and ring markers as textured squares batched into one
//! mesh.

use super::Pane;
use egui::{Color32, Pos2, Rect, TextureHandle, pos2, vec2};

/// Side of the tiles in which the class layer is drawn, image px.
const CLASS_TILE_PX: u32 = 16;

/// The `CLASS_TILE_PX` tiles of a `width_px` x `height_px` image that meet any of the boxes
/// `[x, y, w, h]` (image px), each once, as `[x0, y0, x1, y1]` (x1, y1 exclusive). Worked out
/// once per result, on the pipeline thread.
pub(in crate::gui) fn class_tile_rects(
    width_px: u32,
    height_px: u32,
    boxes_px: impl Iterator<Item = [i32; 4]>,
) -> Vec<[u32; 4]> {
    let (cols, rows) = (
        width_px.div_ceil(CLASS_TILE_PX),
        height_px.div_ceil(CLASS_TILE_PX),
    );
    let mut used = vec![false; (cols * rows) as usize];
    let clamp = |v: i32, hi: u32| (v.max(0) as u32).min(hi.saturating_sub(1));
    for [x, y, w, h] in boxes_px.filter(|b| b[2] > 0 && b[3] > 0) {
        let (c0, c1) = (clamp(x, width_px), clamp(x + w - 1, width_px));
        let (r0, r1) = (clamp(y, height_px), clamp(y + h - 1, height_px));
        for row in r0 / CLASS_TILE_PX..=r1 / CLASS_TILE_PX {
            for col in c0 / CLASS_TILE_PX..=c1 / CLASS_TILE_PX {
                used[(row * cols + col) as usize] = true;
            }
        }
    }
    used.iter()
        .enumerate()
        .filter(|(_, u)| **u)
        .map(|(k, _)| {
            let (col, row) = (k as u32 % cols, k as u32 / cols);
            let (x0, y0) = (col * CLASS_TILE_PX, row * CLASS_TILE_PX);
            [
                x0,
                y0,
                (x0 + CLASS_TILE_PX).min(width_px),
                (y0 + CLASS_TILE_PX).min(height_px),
            ]
        })
        .collect()
}

/// The class layer (texture `classes`, transparent but for the highlights) as a mesh of its
/// `tiles` that hold a highlight: the same pixels as one quad over the whole image, but a
/// software rasteriser blends only where there is something to show.
pub(super) fn class_tiles(
    classes: egui::TextureId,
    pane: &Pane,
    size: egui::Vec2,
    tiles: &[[u32; 4]],
) -> egui::Shape {
    let mut mesh = egui::Mesh::with_texture(classes);
    let tint = Color32::from_white_alpha(200);
    for &[x0, y0, x1, y1] in tiles {
        let screen = Rect::from_min_max(
            pane.to_screen([f64::from(x0), f64::from(y0)]),
            pane.to_screen([f64::from(x1), f64::from(y1)]),
        );
        if screen.intersects(pane.rect) {
            let uv = Rect::from_min_max(
                pos2(x0 as f32 / size.x, y0 as f32 / size.y),
                pos2(x1 as f32 / size.x, y1 as f32 / size.y),
            );
            mesh.add_rect_with_uv(screen, uv, tint);
        }
    }
    egui::Shape::mesh(mesh)
}

/// Texture pixels per point of a ring marker: a 4x finer ring is drawn smooth at any scale up
/// to 4 pixels per point.
const RING_PX_PER_PT: f32 = 4.0;

/// A ring of `radius_pt` and line `width_pt` as a white, anti-aliased RGBA image (alpha is the
/// coverage), and half the side of the square it fills, points.
fn ring_image(radius_pt: f32, width_pt: f32) -> (egui::ColorImage, f32) {
    let half_pt = radius_pt + 0.5 * width_pt + 1.0;
    let side = (2.0 * half_pt * RING_PX_PER_PT).ceil() as usize;
    let centre = 0.5 * side as f32;
    let (radius, half_width) = (radius_pt * RING_PX_PER_PT, 0.5 * width_pt * RING_PX_PER_PT);
    let mut rgba = Vec::with_capacity(side * side * 4);
    for y in 0..side {
        for x in 0..side {
            let d = vec2(x as f32 + 0.5 - centre, y as f32 + 0.5 - centre).length();
            let coverage = (0.5 + half_width - (d - radius).abs()).clamp(0.0, 1.0);
            rgba.extend_from_slice(&[255, 255, 255, (coverage * 255.0).round() as u8]);
        }
    }
    (
        egui::ColorImage::from_rgba_unmultiplied([side, side], &rgba),
        0.5 * side as f32 / RING_PX_PER_PT,
    )
}

/// The texture of a ring of `radius_pt` and `width_pt`, made once and kept in egui's memory,
/// and half its side, points.
fn ring_texture(ctx: &egui::Context, radius_pt: f32, width_pt: f32) -> (TextureHandle, f32) {
    let id = egui::Id::unique(("coilpick-ring", radius_pt.to_bits(), width_pt.to_bits()));
    if let Some(found) = ctx.data(|d| d.get_temp::<(TextureHandle, f32)>(id)) {
        return found;
    }
    let (image, half_pt) = ring_image(radius_pt, width_pt);
    let made = (
        // Not mipmapped, though drawn at a quarter of its size: on llvmpipe mipmapped
        // filtering cost 6-7 ms a frame (`coilpick gui --measure`), and bilinear already
        // softens the ring's edge enough at these sizes.
        ctx.load_texture("ring-marker", image, egui::TextureOptions::LINEAR),
        half_pt,
    );
    ctx.data_mut(|d| d.insert_temp(id, made.clone()));
    made
}

/// Ring markers of one size and line width, one textured square each, gathered into one mesh
/// (one texture lookup and one draw for all of a pane's). egui's own circle strokes are
/// feathered 16-gons, 96 triangles a ring: with a ring on every grouped highlight of a pile
/// they were most of a frame on a software rasteriser (`coilpick gui --measure`,
/// docs/performance.md).
pub(super) struct Rings {
    /// One textured square per ring.
    mesh: egui::Mesh,
    /// Half the side of a ring's square, points.
    half_pt: f32,
}

impl Rings {
    /// An empty batch of rings of `radius_pt` and `width_pt`.
    pub(super) fn new(ctx: &egui::Context, radius_pt: f32, width_pt: f32) -> Self {
        let (texture, half_pt) = ring_texture(ctx, radius_pt, width_pt);
        Self {
            mesh: egui::Mesh::with_texture(texture.id()),
            half_pt,
        }
    }

    /// Rings in `colour` round those of `centres` inside `visible`.
    pub(super) fn add(&mut self, centres: &[Pos2], colour: Color32, visible: Rect) {
        let uv = Rect::from_min_max(pos2(0.0, 0.0), pos2(1.0, 1.0));
        let side = vec2(2.0 * self.half_pt, 2.0 * self.half_pt);
        for &c in centres
            .iter()
            .filter(|c| visible.expand(self.half_pt).contains(**c))
        {
            self.mesh
                .add_rect_with_uv(Rect::from_center_size(c, side), uv, colour);
        }
    }

    /// The batch as one mesh.
    pub(super) fn into_shape(self) -> egui::Shape {
        egui::Shape::mesh(self.mesh)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn class_tiles_hold_every_box_pixel_once_and_leave_empty_tiles_out() {
        let (w, h) = (100, 70);
        let boxes = [
            [3, 4, 10, 5],
            [10, 6, 30, 3],
            [90, 60, 20, 20],
            [-5, 50, 8, 4],
        ];
        let tiles = class_tile_rects(w, h, boxes.into_iter());
        for [x, y, bw, bh] in boxes {
            for py in y.max(0)..(y + bh).min(h as i32) {
                for px in x.max(0)..(x + bw).min(w as i32) {
                    let (px, py) = (px as u32, py as u32);
                    let holding = tiles
                        .iter()
                        .filter(|t| t[0] <= px && px < t[2] && t[1] <= py && py < t[3])
                        .count();
                    assert_eq!(holding, 1, "pixel ({px}, {py})");
                }
            }
        }
        // 7 x 5 tiles in all; the first two boxes meet 3 of them (one shared), the corner box
        // 4 and the one cut off on the left 1.
        assert_eq!(tiles.len(), 8, "{tiles:?}");
        assert!(tiles.iter().all(|t| t[2] <= w && t[3] <= h));
        assert!(class_tile_rects(w, h, [[5, 5, 0, 4]].into_iter()).is_empty());
    }
}
