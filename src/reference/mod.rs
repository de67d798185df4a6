//! A CPU reference renderer: relief's frames drawn the way the Vulkan spec defines them, with
//! no Vulkan in it, to judge any driver's frames against (`relief conform`).
//!
//! Clip (near and far planes), viewport transform, vertices snapped to the device's
//! `subPixelPrecisionBits`, coverage at the pixel centre (or the standard 4-sample
//! locations) from exact integer edge functions with a top-left tie rule, depth test LESS in
//! f32 (D32_SFLOAT), perspective-correct interpolation, derivatives over 2×2 quads (helper
//! pixels extrapolate the triangle's plane), texture sampling as in [`sample`], the shaders'
//! math in f32 ([`shade`]), sRGB encoding of the result, and the average of the samples.
//!
//! Where the spec leaves freedom the reference does not pick an answer: each pixel is marked
//! *interior* (every sample inside one triangle by more than the snapping error, its depth
//! unambiguous: the colour is determined), *edge* (coverage or the depth winner could go
//! either way within the allowed precision: the reference gives the range of colours the
//! candidates can make) or *background*.

mod sample;
mod shade;

use std::{collections::HashMap, ops::Range};

use glam::{DMat4, Vec3, Vec4};
use image::{Rgba, RgbaImage};

use crate::{
    error::{Error, Result},
    scene::{srgb_decode, srgb_encode, Mesh, PreparedMaterial},
    FrameDesc,
};
pub use sample::Precision;
use sample::Texture;
use shade::{Attributes, DrawConstants, Fragment, FrameConstants, Textures};

/// One draw: a mesh (or a range of its indices) with a prepared material, placed.
#[derive(Clone, Debug)]
pub struct ReferenceDraw<'a> {
    pub mesh: &'a Mesh,
    pub material: &'a PreparedMaterial,
    pub model: DMat4,
    pub indices: Option<Range<u32>>,
}

/// How a sample exactly on an edge is decided. The spec demands that a sample on an edge
/// shared by two triangles is covered by exactly one; the others are faults a driver could
/// have, injected into the reference to test the comparisons.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum FillRule {
    /// Top-left: an edge sample belongs to the triangle whose top or left edge it is on.
    #[default]
    TopLeft,
    /// Neither triangle covers it (a crack along shared edges).
    Gap,
    /// Both do (the first drawn wins the depth test).
    DoubleHit,
}

/// Mistakes a driver (or a renderer) could make, injected into the reference side so that
/// the comparisons can be shown to catch them. All off by default.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Faults {
    /// The normal map decoded as sRGB.
    pub srgb_normal_map: bool,
    /// The normal map's green channel flipped.
    pub flip_green: bool,
    /// The tangent's handedness sign dropped (w taken as +1).
    pub drop_handedness: bool,
    /// The viewport shifted by half a pixel.
    pub half_pixel_offset: bool,
    pub fill_rule: FillRule,
    /// Added to every texture's level of detail.
    pub lod_bias: f32,
    /// Attributes interpolated linearly in screen space (no perspective correction).
    pub affine_interpolation: bool,
}

/// What the reference needs to know of the device, and the faults to inject.
#[derive(Clone, Copy, Debug)]
pub struct Settings {
    /// The device's `subPixelPrecisionBits` (8 on lavapipe; at least 4 by the spec).
    pub sub_pixel_bits: u32,
    /// Its `subTexelPrecisionBits` and `mipmapPrecisionBits` (8 and 4 on lavapipe; the spec's
    /// minimum 4 for both).
    pub precision: Precision,
    pub faults: Faults,
}

impl Default for Settings {
    fn default() -> Self {
        Settings {
            sub_pixel_bits: 8,
            precision: Precision {
                sub_texel_bits: 8,
                mipmap_bits: 4,
            },
            faults: Faults::default(),
        }
    }
}

/// How sure the reference is of a pixel.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum PixelClass {
    /// Nothing can cover it.
    Background,
    /// One triangle covers every sample, by more than the snapping error, and wins the depth
    /// test by more than its precision: the colour is determined.
    Interior,
    /// Coverage or the depth winner may go either way within the allowed precision.
    Edge,
}

/// A reference frame: the colour the reference draws, each pixel's class, and per pixel the
/// lowest and highest colour (per channel) any allowed outcome gives: the candidates'
/// colours on edge pixels, the range the allowed texture filtering precision gives on
/// interior ones, the clear colour on the background.
#[derive(Clone, Debug)]
pub struct Reference {
    pub color: RgbaImage,
    pub class: Vec<PixelClass>,
    pub low: RgbaImage,
    pub high: RgbaImage,
    /// For single-sample frames, each edge pixel's candidates one by one (each a low and high
    /// colour): the pixel must be one of them, not any mix the `low`..`high` box allows.
    pub candidates: HashMap<u32, Vec<ColourRange>>,
}

/// The lowest and highest colour (per channel) one candidate can give.
pub type ColourRange = (Rgba<u8>, Rgba<u8>);

/// The standard 4-sample locations (Vulkan, "Multisampling").
const STANDARD_4: [(f64, f64); 4] = [
    (0.375, 0.125),
    (0.875, 0.375),
    (0.125, 0.625),
    (0.625, 0.875),
];

/// Clipping's guard band, in multiples of w: ±16 in normalised device coordinates.
const GUARD_BAND: f32 = 16.0;

/// How far (in snapping steps) a sample must be from an edge to be sure of its side: the
/// device snaps its own f32 positions, which can round to the neighbouring step.
const MARGIN_STEPS: f64 = 2.0;

/// Depths closer than this may be ordered either way (the spec leaves the interpolated
/// depth's precision to the implementation; D32_SFLOAT keeps 24 bits).
const DEPTH_EPSILON: f32 = 2e-6;

struct DrawState<'a> {
    constants: DrawConstants,
    albedo: Texture<'a>,
    normal: Texture<'a>,
}

/// A triangle after clipping, in snapped fixed-point framebuffer coordinates.
struct Triangle {
    draw: usize,
    x: [i64; 3],
    y: [i64; 3],
    z: [f32; 3],
    inv_w: [f32; 3],
    attributes: [Attributes; 3],
    /// Twice the signed area, in fixed units²; never 0.
    area2: i128,
    front_facing: bool,
    /// Whether each edge (i → i+1) is shared with another triangle of the draw.
    shared: [bool; 3],
    /// Whether each edge is a top or left edge (the tie rule).
    top_left: [bool; 3],
    /// Whether the depth is the same at all three vertices: then every implementation
    /// interpolates it exactly, and equal depths are really equal.
    flat_depth: bool,
}

/// One triangle's claim on one sample.
#[derive(Clone, Copy)]
struct Hit {
    triangle: u32,
    depth: f32,
    /// Whether the reference's own rule covers the sample.
    covered: bool,
    role: Role,
    /// Whether every edge the sample is near is shared with another triangle (so that some
    /// triangle of the mesh covers it whichever way the snapping goes).
    near_shared_only: bool,
}

#[derive(Clone, Copy, PartialEq, Eq)]
enum Role {
    /// Covered whatever the allowed precision does.
    Certain,
    /// Covered or not, depending on rounding and the tie rule.
    Maybe,
    /// Not covered (the injected fill rule says so).
    Excluded,
}

/// Renders `draws` into a frame of `frame`'s size, camera, lights, method and sample count
/// (its own draw list is ignored: it holds GPU handles).
///
/// # Errors
/// [`Error::Unsupported`] for a sample count other than 1 or 4.
pub fn render(
    frame: &FrameDesc,
    draws: &[ReferenceDraw<'_>],
    settings: &Settings,
) -> Result<Reference> {
    let (width, height) = (frame.width, frame.height);
    let scale = 1i64 << settings.sub_pixel_bits;
    let offsets: Vec<(i64, i64)> = match frame.samples {
        1 => vec![(scale / 2, scale / 2)],
        4 => STANDARD_4
            .iter()
            .map(|&(x, y)| ((x * scale as f64) as i64, (y * scale as f64) as i64))
            .collect(),
        n => {
            return Err(Error::Unsupported(format!(
                "the reference renders 1 or 4 samples, not {n}"
            )))
        }
    };
    let faults = &settings.faults;
    let frame_constants = FrameConstants::new(frame);
    let mut states = Vec::new();
    let mut triangles = Vec::new();
    for (d, draw) in draws.iter().enumerate() {
        let desc = &draw.material.desc;
        fn levels(
            levels: &Option<Vec<crate::scene::Texels>>,
        ) -> Option<std::borrow::Cow<'_, [crate::scene::Texels]>> {
            levels
                .as_ref()
                .map(|l| std::borrow::Cow::Borrowed(l.as_slice()))
        }
        let albedo = match levels(&draw.material.albedo) {
            Some(levels) => Texture {
                levels,
                srgb: true,
                sampler: desc.albedo_sampler,
            },
            None => Texture::solid([255; 4], true),
        };
        let normal = match levels(&draw.material.normal_map) {
            Some(levels) => Texture {
                levels,
                srgb: false,
                sampler: desc.normal_sampler,
            },
            None => Texture::solid([128, 128, 255, 255], false),
        };
        let constants = DrawConstants::new(frame, draw.model, desc, faults);
        let vertices: Vec<(Vec4, Attributes)> = draw
            .mesh
            .vertices
            .iter()
            .map(|v| shade::vertex(&frame_constants, &constants, v, faults))
            .collect();
        let range = draw
            .indices
            .clone()
            .unwrap_or(0..draw.mesh.indices.len() as u32);
        let indices = draw
            .mesh
            .indices
            .get(range.start as usize..range.end as usize)
            .unwrap_or(&[]);
        let first = triangles.len();
        for triangle in indices.chunks_exact(3) {
            let corners = [0, 1, 2].map(|k| vertices[triangle[k] as usize]);
            if let Some(polygon) = clip(&corners) {
                for k in 1..polygon.len().saturating_sub(1) {
                    let fan = [polygon[0], polygon[k], polygon[k + 1]];
                    if let Some(t) = screen_triangle(d, &fan, (width, height), scale, faults) {
                        let keep =
                            desc.double_sided || t.front_facing == (draw.model.determinant() > 0.0);
                        if keep {
                            triangles.push(t);
                        }
                    }
                }
            }
        }
        mark_shared_edges(&mut triangles[first..]);
        states.push(DrawState {
            constants,
            albedo,
            normal,
        });
    }

    let samples = offsets.len();
    let pixel_count = (width * height) as usize;
    let mut hits: Vec<Vec<Hit>> = vec![Vec::new(); pixel_count * samples];
    for (index, t) in triangles.iter().enumerate() {
        cover(
            t,
            index as u32,
            (width, height),
            scale,
            &offsets,
            faults.fill_rule,
            &mut hits,
        );
    }

    let [r, g, b, _] = frame.background.map(|c| srgb_decode(f32::from(c) / 255.0));
    let background = Vec3::new(r, g, b);
    let mut shaded: HashMap<(u32, u32), (Vec3, Vec3, Vec3)> = HashMap::new();
    let mut color = RgbaImage::new(width, height);
    let mut low = RgbaImage::new(width, height);
    let mut high = RgbaImage::new(width, height);
    let mut class = vec![PixelClass::Background; pixel_count];
    let mut candidates = HashMap::new();
    let encode = |c: Vec3| {
        let e = |v: f32| (srgb_encode(v.clamp(0.0, 1.0)) * 255.0).round() as u8;
        image::Rgba([e(c.x), e(c.y), e(c.z), 255])
    };
    for pixel in 0..pixel_count as u32 {
        let (x, y) = (pixel % width, pixel / width);
        let mut own = Vec3::ZERO;
        let (mut lo, mut hi) = (Vec3::ZERO, Vec3::ZERO);
        let mut winners = Vec::new();
        let mut certain = true;
        let mut any_cover = false;
        for s in 0..samples {
            let list = &hits[pixel as usize * samples + s];
            let mut shade_of = |triangle: u32| -> (Vec3, Vec3, Vec3) {
                *shaded.entry((triangle, pixel)).or_insert_with(|| {
                    shade_pixel(
                        &triangles[triangle as usize],
                        &states,
                        &frame_constants,
                        (x, y),
                        scale,
                        settings,
                    )
                })
            };
            // The reference's own outcome: draw order, depth test LESS against the clear (1).
            let mut depth = 1.0f32;
            let mut winner = None;
            for hit in list.iter().filter(|h| h.covered) {
                if hit.depth < depth && hit.depth >= 0.0 {
                    depth = hit.depth;
                    winner = Some(hit.triangle);
                }
            }
            own += winner.map_or(background, |t| shade_of(t).0);
            // What any allowed outcome could show. The certain front hit, as LESS picks it
            // (hits are in draw order: a later one must be strictly nearer to replace it).
            let mut front: Option<Hit> = None;
            for hit in list
                .iter()
                .filter(|h| h.role == Role::Certain && (0.0..1.0).contains(&h.depth))
            {
                if front.is_none_or(|f| hit.depth < f.depth) {
                    front = Some(*hit);
                }
            }
            let front_certain = front.map_or(f32::INFINITY, |f| f.depth);
            // Any other hit may win too when it is nearer, or within the depth precision;
            // one of exactly the same constant depth drawn after the certain front never does.
            let possible: Vec<u32> = list
                .iter()
                .filter(|h| h.role != Role::Excluded && (0.0..1.0).contains(&h.depth))
                .filter(|h| match front {
                    None => true,
                    Some(f) if f.triangle == h.triangle => true,
                    Some(f)
                        if h.depth == f.depth
                            && triangles[h.triangle as usize].flat_depth
                            && triangles[f.triangle as usize].flat_depth =>
                    {
                        h.triangle < f.triangle
                    }
                    Some(f) => h.depth <= f.depth + DEPTH_EPSILON,
                })
                .map(|h| h.triangle)
                .collect();
            let background_possible = front_certain.is_infinite()
                && list
                    .iter()
                    .filter(|h| h.role == Role::Maybe)
                    .all(|h| !h.near_shared_only);
            any_cover |= !possible.is_empty();
            let mut ranges: Vec<(Vec3, Vec3)> = possible
                .iter()
                .map(|&t| {
                    let (_, low, high) = shade_of(t);
                    (low, high)
                })
                .collect();
            if background_possible {
                ranges.push((background, background));
            }
            let sure = !background_possible && possible.len() == 1;
            certain &= sure;
            if samples == 1 && !sure && !possible.is_empty() {
                let one_by_one = ranges
                    .iter()
                    .map(|&(l, h)| (encode(l), encode(h)))
                    .collect();
                candidates.insert(pixel, one_by_one);
            }
            winners.push(possible.first().copied());
            lo += ranges
                .iter()
                .map(|r| r.0)
                .fold(Vec3::splat(f32::INFINITY), Vec3::min);
            hi += ranges
                .iter()
                .map(|r| r.1)
                .fold(Vec3::splat(f32::NEG_INFINITY), Vec3::max);
        }
        let n = samples as f32;
        color.put_pixel(x, y, encode(own / n));
        low.put_pixel(x, y, encode(lo / n));
        high.put_pixel(x, y, encode(hi / n));
        class[pixel as usize] = if !any_cover {
            PixelClass::Background
        } else if certain && winners.windows(2).all(|w| w[0] == w[1]) {
            PixelClass::Interior
        } else {
            PixelClass::Edge
        };
    }
    Ok(Reference {
        color,
        class,
        low,
        high,
        candidates,
    })
}

type ClipVertex = (Vec4, Attributes);

/// Sutherland-Hodgman against Vulkan's near (z ≥ 0) and far (z ≤ w) planes; x and y are
/// left to the rasteriser's bounds (a guard band).
fn clip(corners: &[ClipVertex; 3]) -> Option<Vec<ClipVertex>> {
    let mut polygon: Vec<ClipVertex> = corners.to_vec();
    // Near and far, and a guard band 16 frames wide in x and y: beyond it a vertex's snapped
    // position would not fit the fixed-point range, and no pixel of the frame changes.
    let planes: [fn(Vec4) -> f32; 6] = [
        |c| c.z,
        |c| c.w - c.z,
        |c| GUARD_BAND * c.w - c.x,
        |c| GUARD_BAND * c.w + c.x,
        |c| GUARD_BAND * c.w - c.y,
        |c| GUARD_BAND * c.w + c.y,
    ];
    for plane in planes {
        if polygon.iter().all(|v| plane(v.0) >= 0.0) {
            continue;
        }
        let mut out = Vec::new();
        for i in 0..polygon.len() {
            let (a, b) = (polygon[i], polygon[(i + 1) % polygon.len()]);
            let (da, db) = (plane(a.0), plane(b.0));
            if da >= 0.0 {
                out.push(a);
            }
            if (da >= 0.0) != (db >= 0.0) {
                // From the same end whichever way the edge is walked, so that two triangles
                // sharing it get the same intersection.
                let (a, b, da, db) = if a.0.to_array() < b.0.to_array() {
                    (a, b, da, db)
                } else {
                    (b, a, db, da)
                };
                let t = da / (da - db);
                let attributes: Attributes =
                    std::array::from_fn(|k| a.1[k] + (b.1[k] - a.1[k]) * t);
                out.push((a.0 + (b.0 - a.0) * t, attributes));
            }
        }
        polygon = out;
        if polygon.len() < 3 {
            return None;
        }
    }
    Some(polygon)
}

fn round_half_away(v: f64) -> i64 {
    v.round() as i64
}

fn screen_triangle(
    draw: usize,
    corners: &[ClipVertex; 3],
    (width, height): (u32, u32),
    scale: i64,
    faults: &Faults,
) -> Option<Triangle> {
    let shift = if faults.half_pixel_offset { 0.5 } else { 0.0 };
    let mut x = [0i64; 3];
    let mut y = [0i64; 3];
    let mut z = [0f32; 3];
    let mut inv_w = [0f32; 3];
    for k in 0..3 {
        let c = corners[k].0;
        if c.w <= 0.0 || !c.is_finite() {
            return None;
        }
        let (nx, ny) = (c.x / c.w, c.y / c.w);
        let fx = (f64::from(nx) * 0.5 + 0.5) * f64::from(width) + shift;
        let fy = (f64::from(ny) * 0.5 + 0.5) * f64::from(height) + shift;
        x[k] = round_half_away(fx * scale as f64);
        y[k] = round_half_away(fy * scale as f64);
        z[k] = c.z / c.w;
        inv_w[k] = 1.0 / c.w;
    }
    let area2 = i128::from(x[1] - x[0]) * i128::from(y[2] - y[0])
        - i128::from(x[2] - x[0]) * i128::from(y[1] - y[0]);
    if area2 == 0 {
        return None;
    }
    // Framebuffer y points down: Vulkan's a = −area/2 > 0 is a counter-clockwise (front) face.
    let front_facing = area2 < 0;
    let mut top_left = [false; 3];
    for i in 0..3 {
        let (dx, dy) = (x[(i + 1) % 3] - x[i], y[(i + 1) % 3] - y[i]);
        // Oriented as for positive area: the inside lies clockwise of each edge in the y-down
        // frame, so a top edge (inside below it) runs right and a left edge runs up.
        let (dx, dy) = if area2 > 0 { (dx, dy) } else { (-dx, -dy) };
        top_left[i] = (dy == 0 && dx > 0) || dy < 0;
    }
    Some(Triangle {
        draw,
        x,
        y,
        z,
        inv_w,
        attributes: [corners[0].1, corners[1].1, corners[2].1],
        area2,
        front_facing,
        shared: [false; 3],
        top_left,
        flat_depth: z[0] == z[1] && z[1] == z[2],
    })
}

/// Marks the edges another triangle of the draw continues across: the same two snapped
/// vertices with the other triangle's third vertex on the far side of the edge in the
/// frame. Samples near such an edge are covered by one triangle or the other. (A silhouette
/// edge shared by a front and a back face has both on the same side: the background can
/// show there.)
fn mark_shared_edges(triangles: &mut [Triangle]) {
    type Point = (i64, i64);
    let side_of = |t: &Triangle, i: usize| -> (Point, Point, i8) {
        let a = (t.x[i], t.y[i]);
        let b = (t.x[(i + 1) % 3], t.y[(i + 1) % 3]);
        let c = (t.x[(i + 2) % 3], t.y[(i + 2) % 3]);
        let (p, q) = if a < b { (a, b) } else { (b, a) };
        let cross = i128::from(q.0 - p.0) * i128::from(c.1 - p.1)
            - i128::from(q.1 - p.1) * i128::from(c.0 - p.0);
        (p, q, cross.signum() as i8)
    };
    let mut sides: HashMap<(Point, Point), (bool, bool)> = HashMap::new();
    for t in triangles.iter() {
        for i in 0..3 {
            let (p, q, side) = side_of(t, i);
            let entry = sides.entry((p, q)).or_default();
            if side > 0 {
                entry.0 = true;
            } else if side < 0 {
                entry.1 = true;
            }
        }
    }
    for t in triangles.iter_mut() {
        for i in 0..3 {
            let (p, q, _) = side_of(t, i);
            let (positive, negative) = sides[&(p, q)];
            t.shared[i] = positive && negative;
        }
    }
}

/// The triangle's edge functions at a point in fixed units, signed so that the inside is
/// positive: (E for edge i → i+1).
fn edges(t: &Triangle, px: i64, py: i64) -> [i128; 3] {
    let sign: i128 = if t.area2 > 0 { 1 } else { -1 };
    std::array::from_fn(|i| {
        let (x0, y0) = (t.x[i], t.y[i]);
        let (x1, y1) = (t.x[(i + 1) % 3], t.y[(i + 1) % 3]);
        sign * (i128::from(x1 - x0) * i128::from(py - y0)
            - i128::from(y1 - y0) * i128::from(px - x0))
    })
}

fn cover(
    t: &Triangle,
    index: u32,
    (width, height): (u32, u32),
    scale: i64,
    offsets: &[(i64, i64)],
    fill: FillRule,
    hits: &mut [Vec<Hit>],
) {
    let lo = |v: &[i64; 3]| (v.iter().min().copied().unwrap_or(0).div_euclid(scale) - 1).max(0);
    let hi = |v: &[i64; 3], size: u32| {
        (v.iter().max().copied().unwrap_or(0).div_euclid(scale) + 1).min(i64::from(size) - 1)
    };
    let lengths: [f64; 3] = std::array::from_fn(|i| {
        let dx = (t.x[(i + 1) % 3] - t.x[i]) as f64;
        let dy = (t.y[(i + 1) % 3] - t.y[i]) as f64;
        (dx * dx + dy * dy).sqrt()
    });
    let area = t.area2.unsigned_abs() as f64;
    let samples = offsets.len();
    for py in lo(&t.y)..=hi(&t.y, height) {
        for px in lo(&t.x)..=hi(&t.x, width) {
            for (s, &(ox, oy)) in offsets.iter().enumerate() {
                let e = edges(t, px * scale + ox, py * scale + oy);
                let mut near_any = false;
                let mut near_shared_only = true;
                let mut outside = false;
                let mut tie = false;
                let mut covered = true;
                for i in 0..3 {
                    let distance = e[i] as f64 / lengths[i];
                    if distance < -MARGIN_STEPS {
                        outside = true;
                        break;
                    }
                    if distance <= MARGIN_STEPS {
                        near_any = true;
                        near_shared_only &= t.shared[i];
                    }
                    if e[i] == 0 {
                        tie = true;
                        covered &= match fill {
                            FillRule::TopLeft => t.top_left[i],
                            FillRule::Gap => false,
                            FillRule::DoubleHit => true,
                        };
                    } else {
                        covered &= e[i] > 0;
                    }
                }
                if outside {
                    continue;
                }
                let role = match (fill, tie) {
                    (FillRule::Gap, true) => Role::Excluded,
                    (FillRule::DoubleHit, true) => Role::Certain,
                    _ if near_any => Role::Maybe,
                    _ => Role::Certain,
                };
                // Barycentrics: the weight of vertex k is the edge opposite it over the area.
                let l = [e[1] as f64 / area, e[2] as f64 / area, e[0] as f64 / area];
                let depth = (l[0] * f64::from(t.z[0])
                    + l[1] * f64::from(t.z[1])
                    + l[2] * f64::from(t.z[2])) as f32;
                let pixel = (py as u32 * width + px as u32) as usize;
                hits[pixel * samples + s].push(Hit {
                    triangle: index,
                    depth,
                    covered,
                    role,
                    near_shared_only,
                });
            }
        }
    }
}

/// The triangle's attributes at a pixel centre, perspective-correct (extrapolated outside
/// the triangle, as a helper invocation's are).
fn attributes_at(t: &Triangle, (px, py): (i64, i64), scale: i64, affine: bool) -> Attributes {
    let e = edges(t, px * scale + scale / 2, py * scale + scale / 2);
    let area = t.area2.unsigned_abs() as f64;
    let l = [e[1] as f64 / area, e[2] as f64 / area, e[0] as f64 / area];
    let weights: [f64; 3] = if affine {
        l
    } else {
        let p: [f64; 3] = std::array::from_fn(|k| l[k] * f64::from(t.inv_w[k]));
        let sum = p[0] + p[1] + p[2];
        p.map(|v| v / sum)
    };
    std::array::from_fn(|k| {
        (weights[0] * f64::from(t.attributes[0][k])
            + weights[1] * f64::from(t.attributes[1][k])
            + weights[2] * f64::from(t.attributes[2][k])) as f32
    })
}

fn shade_pixel(
    t: &Triangle,
    states: &[DrawState<'_>],
    frame: &FrameConstants,
    (x, y): (u32, u32),
    scale: i64,
    settings: &Settings,
) -> (Vec3, Vec3, Vec3) {
    let faults = &settings.faults;
    let (x, y) = (i64::from(x), i64::from(y));
    let (qx, qy) = (x & !1, y & !1);
    let at = |p| attributes_at(t, p, scale, faults.affine_interpolation);
    let centre = at((x, y));
    let (left, right) = (at((qx, y)), at((qx + 1, y)));
    let (top, bottom) = (at((x, qy)), at((x, qy + 1)));
    let fragment = Fragment {
        at: centre,
        dx: std::array::from_fn(|k| right[k] - left[k]),
        dy: std::array::from_fn(|k| bottom[k] - top[k]),
        front_facing: t.front_facing,
    };
    let state = &states[t.draw];
    let textures = Textures {
        albedo: &state.albedo,
        normal: &state.normal,
    };
    shade::fragment(
        frame,
        &state.constants,
        &textures,
        &fragment,
        faults,
        settings.precision,
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::{MaterialDesc, Triangles};

    fn quad_frame(width: u32, height: u32) -> FrameDesc {
        FrameDesc {
            width,
            height,
            ..crate::stability::scenes::front(Vec3::Z)
        }
    }

    #[test]
    fn the_tie_rule_keeps_top_and_left_edges() {
        // (0,0), (1,0), (0,1) in a y-down frame: a top edge, a diagonal, a left edge.
        let clip = |x: f32, y: f32| {
            (
                Vec4::new(x * 2.0 - 1.0, y * 2.0 - 1.0, 0.5, 1.0),
                [0.0; shade::ATTRIBUTES],
            )
        };
        let corners = [clip(0.0, 0.0), clip(1.0, 0.0), clip(0.0, 1.0)];
        let t = screen_triangle(0, &corners, (1, 1), 256, &Faults::default()).expect("a triangle");
        assert_eq!(t.top_left, [true, false, true]);
        // The same triangle wound the other way has the same edges, walked backwards.
        let t = screen_triangle(
            0,
            &[corners[0], corners[2], corners[1]],
            (1, 1),
            256,
            &Faults::default(),
        )
        .expect("a triangle");
        assert_eq!(t.top_left, [true, false, true]);
    }

    #[test]
    fn a_quad_covers_its_interior_and_its_edges_are_marked() {
        let mesh = Mesh::from_triangles(&Triangles::quad(
            -0.5,
            0.5,
            -0.5,
            0.5,
            [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]],
        ));
        let material = MaterialDesc::default().prepare().expect("material");
        let draw = ReferenceDraw {
            mesh: &mesh,
            material: &material,
            model: DMat4::IDENTITY,
            indices: None,
        };
        let frame = quad_frame(32, 32);
        let reference = render(&frame, &[draw], &Settings::default()).expect("render");
        let at = |x: u32, y: u32| reference.class[(y * 32 + x) as usize];
        assert_eq!(at(16, 16), PixelClass::Interior);
        assert_eq!(at(0, 0), PixelClass::Background);
        // Along the diagonal the two triangles share, some triangle covers every pixel
        // whichever way the snapping goes: the background is never a candidate there.
        for i in 10..22 {
            assert_ne!(at(i, i), PixelClass::Background);
            assert!(
                reference.low.get_pixel(i, i)[0] > 50,
                "{i}: {:?}",
                reference.low.get_pixel(i, i)
            );
        }
        assert!(reference.color.get_pixel(16, 16)[0] > 50);
        assert_eq!(reference.color.get_pixel(0, 0).0, [0, 0, 0, 255]);
    }
}
