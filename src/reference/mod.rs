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

mod environment;
mod pbr;
mod raster;
mod resolve;
mod sample;
mod shade;

use std::{collections::HashMap, ops::Range};

use glam::{DMat4, Vec3, Vec4};
use image::{Rgba, RgbaImage};

use crate::{
    error::{Error, Result},
    scene::{srgb_decode, Mesh, PreparedMaterial},
    FrameDesc,
};
use raster::{clip, cover, mark_shared_edges, screen_triangle, Hit, Triangle};
use resolve::Resolver;
pub use sample::Precision;
use sample::Texture;
use shade::{Attributes, DrawConstants, FrameConstants};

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
    /// PBR: Fresnel taken as f0 at every angle (no Schlick term).
    pub fresnel_without_schlick: bool,
    /// PBR: GGX's alpha taken as the perceptual roughness itself, not its square.
    pub roughness_not_squared: bool,
    /// PBR: the occlusion map darkening the lights too, not only the indirect light.
    pub occlusion_on_direct_light: bool,
    /// PBR: the emissive map read as linear, not decoded from sRGB.
    pub emissive_as_linear: bool,
    /// PBR: the environment's specular cube read at level 0 whatever the roughness.
    pub environment_without_lod: bool,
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

struct DrawState<'a> {
    constants: DrawConstants,
    albedo: Texture<'a>,
    normal: Texture<'a>,
    pbr_maps: [Texture<'a>; 3],
}

/// Renders `draws` into a frame of `frame`'s size, camera, lights, method and sample count
/// (its own draw list is ignored: it holds GPU handles).
///
/// # Errors
/// [`Error::Unsupported`] for a sample count other than 1 or 4; [`Error::InvalidInput`]
/// for a frame lit by an environment without its prefiltered levels (or the reverse).
pub fn render(
    frame: &FrameDesc,
    draws: &[ReferenceDraw<'_>],
    environment: Option<&crate::scene::PrefilteredEnvironment>,
    settings: &Settings,
) -> Result<Reference> {
    if frame.environment.is_some() != environment.is_some() {
        return Err(Error::InvalidInput(
            "the reference takes an environment's prefiltered levels exactly when the frame \
             is lit by one"
                .into(),
        ));
    }
    let (width, height) = (frame.width, frame.height);
    let scale = 1i64 << settings.sub_pixel_bits;
    let offsets = sample_offsets(frame.samples, scale)?;
    let faults = &settings.faults;
    let frame_constants = FrameConstants::new(frame, environment);
    let (states, triangles) = set_up_draws(frame, draws, &frame_constants, scale, faults);
    let hits = cover_all(
        &triangles,
        (width, height),
        scale,
        &offsets,
        faults.fill_rule,
    );
    let background = background(frame, &frame_constants);
    let mut resolver = Resolver {
        triangles: &triangles,
        states: &states,
        frame_constants: &frame_constants,
        scale,
        settings,
        background: &background,
        samples: offsets.len(),
        shaded: HashMap::new(),
    };
    Ok(resolver.resolve(&hits, (width, height)))
}

/// Each pixel's background, linear as the target holds it: the clear colour, or the
/// environment drawn behind the model (`EnvironmentLight::background`), one colour a pixel
/// whatever its samples (sky.frag runs once a pixel, at its centre).
fn background(frame: &FrameDesc, constants: &FrameConstants) -> Vec<Vec3> {
    let (width, height) = (frame.width, frame.height);
    let sky = constants
        .environment
        .as_ref()
        .filter(|_| frame.environment.is_some_and(|light| light.background));
    match sky {
        Some(environment) => environment.sky(frame),
        None => {
            let [r, g, b, _] = frame.background.map(|c| srgb_decode(f32::from(c) / 255.0));
            vec![Vec3::new(r, g, b); (width * height) as usize]
        }
    }
}

/// The sample positions within a pixel, in fixed units: its centre, or the standard 4.
fn sample_offsets(samples: u32, scale: i64) -> Result<Vec<(i64, i64)>> {
    Ok(match samples {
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
    })
}

/// Each draw's textures and constants, and every draw's triangles clipped, snapped and culled
/// in draw order, their shared edges marked.
fn set_up_draws<'d>(
    frame: &FrameDesc,
    draws: &[ReferenceDraw<'d>],
    frame_constants: &FrameConstants,
    scale: i64,
    faults: &Faults,
) -> (Vec<DrawState<'d>>, Vec<Triangle>) {
    let mut states = Vec::new();
    let mut triangles = Vec::new();
    for (d, draw) in submission_order(frame, draws).into_iter().enumerate() {
        let (albedo, normal, pbr_maps) = draw_textures(draw, faults);
        let constants = DrawConstants::new(frame, draw.model, &draw.material.desc, faults);
        let first = triangles.len();
        push_triangles(
            d,
            draw,
            (frame, frame_constants, &constants),
            scale,
            faults,
            &mut triangles,
        );
        mark_shared_edges(&mut triangles[first..]);
        states.push(DrawState {
            constants,
            albedo,
            normal,
            pbr_maps,
        });
    }
    (states, triangles)
}

/// The draws as the renderer submits them: the opaque ones, then the alpha-masked ones, each
/// in the frame's order, then the blended ones farthest first (the renderer's own
/// `back_to_front` over the same depth ranges).
fn submission_order<'r, 'd>(
    frame: &FrameDesc,
    draws: &'r [ReferenceDraw<'d>],
) -> Vec<&'r ReferenceDraw<'d>> {
    use crate::{gpu::frame::AlphaPass, renderer::draw_order};
    let pass = |draw: &ReferenceDraw<'_>| AlphaPass::of(draw.material.desc.alpha);
    let mut ordered: Vec<&ReferenceDraw<'d>> = draws
        .iter()
        .filter(|d| pass(d) != AlphaPass::Blended)
        .collect();
    ordered.sort_by_key(|d| pass(d));
    let aspect = frame.width as f32 / frame.height as f32;
    let view_projection = frame.camera.projection(aspect).as_dmat4() * frame.camera.view_f64();
    let blended: Vec<(u32, (f64, f64))> = draws
        .iter()
        .enumerate()
        .filter(|(_, d)| pass(d) == AlphaPass::Blended)
        .map(|(i, d)| {
            let range = draw_order::depth_range(view_projection * d.model, d.mesh.bounds());
            (i as u32, range)
        })
        .collect();
    ordered.extend(
        draw_order::back_to_front(&blended)
            .into_iter()
            .map(|i| &draws[i as usize]),
    );
    ordered
}

/// A draw's albedo, normal map and PBR maps as the sampler reads them (white, flat and white
/// when absent).
fn draw_textures<'d>(
    draw: &ReferenceDraw<'d>,
    faults: &Faults,
) -> (Texture<'d>, Texture<'d>, [Texture<'d>; 3]) {
    let material: &'d PreparedMaterial = draw.material;
    let desc = &material.desc;
    fn levels(
        levels: &Option<Vec<crate::scene::Texels>>,
    ) -> Option<std::borrow::Cow<'_, [crate::scene::Texels]>> {
        levels
            .as_ref()
            .map(|l| std::borrow::Cow::Borrowed(l.as_slice()))
    }
    let albedo = match levels(&material.albedo) {
        Some(levels) => Texture {
            levels,
            srgb: true,
            sampler: desc.albedo_sampler,
        },
        None => Texture::solid([255; 4], true),
    };
    let normal = match levels(&material.normal_map) {
        Some(levels) => Texture {
            levels,
            srgb: false,
            sampler: desc.normal_sampler,
        },
        None => Texture::solid([128, 128, 255, 255], false),
    };
    let slots = desc.pbr_maps.slots();
    let pbr_maps = std::array::from_fn(|k| {
        let (map, srgb) = slots[k];
        // A mutant reads the emissive map (slot 2) without its sRGB decode.
        let srgb = srgb && !(k == 2 && faults.emissive_as_linear);
        // As the renderer: a prepared chain is bound whether or not the description names
        // its map (the default sampler then).
        match levels(&material.pbr_maps[k]) {
            Some(levels) => Texture {
                levels,
                srgb,
                sampler: map.map_or_else(Default::default, |m| m.sampler),
            },
            None => Texture::solid([255; 4], srgb),
        }
    });
    (albedo, normal, pbr_maps)
}

/// Draw `d`'s triangles through the vertex stage, clipped, fanned, snapped to the screen and
/// culled as its material asks.
fn push_triangles(
    d: usize,
    draw: &ReferenceDraw<'_>,
    (frame, frame_constants, constants): (&FrameDesc, &FrameConstants, &DrawConstants),
    scale: i64,
    faults: &Faults,
    triangles: &mut Vec<Triangle>,
) {
    let (width, height) = (frame.width, frame.height);
    let desc = &draw.material.desc;
    let vertices: Vec<(Vec4, Attributes)> = draw
        .mesh
        .vertices
        .iter()
        .map(|v| shade::vertex(frame_constants, constants, v, faults))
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
}

/// Every triangle's claims on the samples, per sample in draw order.
fn cover_all(
    triangles: &[Triangle],
    (width, height): (u32, u32),
    scale: i64,
    offsets: &[(i64, i64)],
    fill: FillRule,
) -> Vec<Vec<Hit>> {
    let samples = offsets.len();
    let pixel_count = (width * height) as usize;
    let mut hits: Vec<Vec<Hit>> = vec![Vec::new(); pixel_count * samples];
    for (index, t) in triangles.iter().enumerate() {
        cover(
            t,
            index as u32,
            (width, height),
            scale,
            offsets,
            fill,
            &mut hits,
        );
    }
    hits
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
        let reference = render(&frame, &[draw], None, &Settings::default()).expect("render");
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
