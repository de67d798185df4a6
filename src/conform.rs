//! Conformance as the Vulkan CTS judges it: relief's cases rendered on a device and on the
//! CPU [`reference`](crate::reference), compared pixel by pixel with the reference's own
//! certainty, and a verdict per case (`Pass`, `Fail`, `QualityWarning`, `NotSupported`) with
//! the numbers behind it.
//!
//! - **Interior** pixels (the colour is determined up to the texture filtering precision the
//!   spec allows) must lie within the reference's range per channel, ± [`INTERIOR_THRESHOLD`]
//!   (tcuImageCompare's intThresholdCompare, around a range instead of one value).
//! - **Edge** pixels pass when each channel lies within the range of colours the candidate
//!   triangles and the background can give (± the threshold), or else when a reference pixel
//!   within one pixel matches (intThresholdPositionDeviationCompare, deviation 1).
//! - **Background** pixels must be the clear colour.
//! - A CTS-style fuzzy compare and the FLIP mean are second opinions: over their bounds a
//!   passing case is a `QualityWarning`.

use glam::{DMat4, DVec3, Vec3};
use image::{Rgba, RgbaImage};

use crate::{
    error::Result,
    reference::{self, PixelClass, Reference, ReferenceDraw, Settings},
    scene::{
        analytic::Surface, procedural, Camera, Light, MaterialDesc, Mesh, NormalY, TextureSource,
        Triangles,
    },
    Draw, FrameDesc, Method, Renderer,
};

/// Per-channel tolerance on interior pixels, in 8-bit sRGB steps, on top of the range the
/// reference derives for each pixel from the precision the spec allows texture sampling:
/// λ within ±0.5 (ρ may be approximated between max(|∂u|, |∂v|) and |∂u| + |∂v|), filter
/// weights to `subTexelPrecisionBits` (2⁻⁸ of the blended texels' spread per axis on lavapipe),
/// the blend between mip levels to `mipmapPrecisionBits` (at least 4), and the filtered
/// value returned at the format's precision (one step); that range is carried through the
/// shading by evaluating it at each corner of the normal map's and the albedo's ranges.
/// What is left is
/// - 1 step for the final sRGB encode and its rounding (the spec allows the conversion
///   ±0.6 ULP), and
/// - 1 step for the shading arithmetic: GLSL's `pow`, `normalize`, `inversesqrt` have 2-3 ULP
///   of relative error (about 2⁻²¹), under a step even where the Blinn-Phong exponent
///   amplifies it.
///
/// 2 in all. On lavapipe every case passes at 1 as well (measured); a broken normal map
/// moves interior colours by tens of steps (see the mutant tests).
pub const INTERIOR_THRESHOLD: u8 = 2;
/// Second opinions: a passing case over these is a `QualityWarning`.
pub const FUZZY_LIMIT: f32 = 0.05;
pub const FLIP_LIMIT: f32 = 0.05;

/// The CTS's outcomes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Verdict {
    Pass,
    Fail,
    QualityWarning,
    NotSupported,
}

impl Verdict {
    pub fn name(self) -> &'static str {
        match self {
            Verdict::Pass => "Pass",
            Verdict::Fail => "Fail",
            Verdict::QualityWarning => "QualityWarning",
            Verdict::NotSupported => "NotSupported",
        }
    }
}

/// The numbers behind a verdict.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Comparison {
    pub covered: usize,
    pub interior: usize,
    pub interior_failed: usize,
    /// Largest channel difference on interior pixels.
    pub interior_max_difference: u8,
    pub edge: usize,
    /// Edge pixels outside their candidates' range that a neighbour within one pixel matched.
    pub edge_by_deviation: usize,
    pub edge_failed: usize,
    pub background: usize,
    pub background_failed: usize,
    pub fuzzy: f32,
    pub flip_mean: f32,
}

impl Comparison {
    pub fn failed_pixels(&self) -> usize {
        self.interior_failed + self.edge_failed + self.background_failed
    }

    pub fn verdict(&self) -> Verdict {
        if self.failed_pixels() > 0 {
            Verdict::Fail
        } else if self.fuzzy > FUZZY_LIMIT || self.flip_mean > FLIP_LIMIT {
            Verdict::QualityWarning
        } else {
            Verdict::Pass
        }
    }

    /// Which comparison caught a difference, for reports: the first that failed.
    pub fn caught_by(&self) -> &'static str {
        if self.interior_failed > 0 {
            "interior threshold"
        } else if self.edge_failed > 0 {
            "edge coverage"
        } else if self.background_failed > 0 {
            "background"
        } else if self.fuzzy > FUZZY_LIMIT {
            "fuzzy compare"
        } else if self.flip_mean > FLIP_LIMIT {
            "FLIP"
        } else {
            "none"
        }
    }
}

/// The CTS error-mask colours.
const GREEN: Rgba<u8> = Rgba([0, 255, 0, 255]);
const RED: Rgba<u8> = Rgba([255, 0, 0, 255]);
const YELLOW: Rgba<u8> = Rgba([255, 255, 0, 255]);

fn within(value: u8, low: u8, high: u8, threshold: u8) -> bool {
    value >= low.saturating_sub(threshold) && value <= high.saturating_add(threshold)
}

fn matches(a: Rgba<u8>, low: Rgba<u8>, high: Rgba<u8>, threshold: u8) -> bool {
    (0..3).all(|c| within(a[c], low[c], high[c], threshold))
}

/// Whether `got` is a colour the reference allows at a pixel: one of its candidates
/// (single-sample edge pixels), or within its low..high range, ± `t`.
fn fits(reference: &Reference, (x, y): (u32, u32), got: Rgba<u8>, t: u8) -> bool {
    let index = y * reference.color.width() + x;
    match reference.candidates.get(&index) {
        Some(each) => each.iter().any(|&(l, h)| matches(got, l, h, t)),
        None => matches(
            got,
            *reference.low.get_pixel(x, y),
            *reference.high.get_pixel(x, y),
            t,
        ),
    }
}

/// Compares a device's frame with the reference; returns the numbers and the error mask
/// (green passed, yellow passed by the position-deviation allowance, red failed).
///
/// # Errors
/// When the sizes differ.
pub fn compare(reference: &Reference, result: &RgbaImage) -> Result<(Comparison, RgbaImage)> {
    crate::compare::max_channel_difference(&reference.color, result)?;
    let (width, height) = result.dimensions();
    let t = INTERIOR_THRESHOLD;
    let mut c = Comparison::default();
    let mut mask = RgbaImage::from_pixel(width, height, GREEN);
    for y in 0..height {
        for x in 0..width {
            let index = (y * width + x) as usize;
            let got = *result.get_pixel(x, y);
            let want = *reference.color.get_pixel(x, y);
            let ok = match reference.class[index] {
                PixelClass::Interior => {
                    c.covered += 1;
                    c.interior += 1;
                    let difference = (0..3).map(|k| got[k].abs_diff(want[k])).max().unwrap_or(0);
                    c.interior_max_difference = c.interior_max_difference.max(difference);
                    let (low, high) = (
                        *reference.low.get_pixel(x, y),
                        *reference.high.get_pixel(x, y),
                    );
                    let ok = matches(got, low, high, t);
                    c.interior_failed += usize::from(!ok);
                    ok
                }
                PixelClass::Background => {
                    c.background += 1;
                    let ok = matches(got, want, want, 1);
                    c.background_failed += usize::from(!ok);
                    ok
                }
                PixelClass::Edge => {
                    c.covered += 1;
                    c.edge += 1;
                    if fits(reference, (x, y), got, t) {
                        true
                    } else {
                        let neighbour = (-1i64..=1).any(|dy| {
                            (-1i64..=1).any(|dx| {
                                let (nx, ny) = (i64::from(x) + dx, i64::from(y) + dy);
                                let outside = nx < 0
                                    || ny < 0
                                    || nx >= i64::from(width)
                                    || ny >= i64::from(height);
                                !outside
                                    && (dx, dy) != (0, 0)
                                    && fits(reference, (nx as u32, ny as u32), got, t)
                            })
                        });
                        if neighbour {
                            c.edge_by_deviation += 1;
                            mask.put_pixel(x, y, YELLOW);
                            continue;
                        }
                        c.edge_failed += 1;
                        false
                    }
                }
            };
            if !ok {
                mask.put_pixel(x, y, RED);
            }
        }
    }
    c.fuzzy = fuzzy_compare(&reference.color, result);
    c.flip_mean = crate::compare::flip_mean(&reference.color, result)?;
    Ok((c, mask))
}

/// A fuzzy compare after tcuFuzzyImageCompare: both images blurred by the kernel
/// {0.1, 0.8, 0.1} in x and y; each pixel of one matched to the best of the other's 3×3
/// neighbourhood, both ways; channel differences under 4 steps ignored; the error is the
/// mean of (difference / 255)⁴ summed over the channels, scaled by 2⁴ so that a pixel off
/// by half the range scores 1 (the CTS's own scaling; its docs: valid images score under
/// 0.01, thresholds 0.02-0.05).
pub fn fuzzy_compare(a: &RgbaImage, b: &RgbaImage) -> f32 {
    let (width, height) = a.dimensions();
    let blur = |image: &RgbaImage| -> Vec<[f32; 3]> {
        let at = |x: i64, y: i64| {
            let x = x.clamp(0, i64::from(width) - 1) as u32;
            let y = y.clamp(0, i64::from(height) - 1) as u32;
            let p = image.get_pixel(x, y);
            [f32::from(p[0]), f32::from(p[1]), f32::from(p[2])]
        };
        let kernel = [(-1, 0.1f32), (0, 0.8), (1, 0.1)];
        let mut horizontal = vec![[0.0f32; 3]; (width * height) as usize];
        for y in 0..i64::from(height) {
            for x in 0..i64::from(width) {
                let mut sum = [0.0; 3];
                for (d, w) in kernel {
                    let p = at(x + d, y);
                    (0..3).for_each(|c| sum[c] += p[c] * w);
                }
                horizontal[(y * i64::from(width) + x) as usize] = sum;
            }
        }
        let h_at = |x: i64, y: i64| {
            let y = y.clamp(0, i64::from(height) - 1);
            horizontal[(y * i64::from(width) + x) as usize]
        };
        (0..i64::from(height))
            .flat_map(|y| (0..i64::from(width)).map(move |x| (x, y)))
            .map(|(x, y)| {
                let mut sum = [0.0; 3];
                for (d, w) in kernel {
                    let p = h_at(x, y + d);
                    (0..3).for_each(|c| sum[c] += p[c] * w);
                }
                sum
            })
            .collect()
    };
    let (ba, bb) = (blur(a), blur(b));
    let one_way = |from: &[[f32; 3]], to: &[[f32; 3]]| -> f64 {
        let mut total = 0.0f64;
        for y in 0..height as i64 {
            for x in 0..width as i64 {
                let p = from[(y * i64::from(width) + x) as usize];
                let mut best = f64::INFINITY;
                for dy in -1..=1 {
                    for dx in -1..=1 {
                        let (nx, ny) = (x + dx, y + dy);
                        if nx < 0 || ny < 0 || nx >= i64::from(width) || ny >= i64::from(height) {
                            continue;
                        }
                        let q = to[(ny * i64::from(width) + nx) as usize];
                        let error: f64 = (0..3)
                            .map(|c| {
                                let d = (p[c] - q[c]).abs();
                                if d < 4.0 {
                                    0.0
                                } else {
                                    (f64::from(d) / 255.0 * 2.0).powi(4)
                                }
                            })
                            .sum();
                        best = best.min(error);
                    }
                }
                total += best;
            }
        }
        total / f64::from(width * height)
    };
    one_way(&ba, &bb).max(one_way(&bb, &ba)) as f32
}

/// One case's scene: meshes, materials, and the draws that place them in its frame.
pub struct CaseScene {
    pub meshes: Vec<Mesh>,
    pub materials: Vec<MaterialDesc>,
    /// (mesh, material, model matrix, index range)
    pub draws: Vec<(usize, usize, DMat4, Option<std::ops::Range<u32>>)>,
    /// Size, camera, lights, method, samples (its own draws are ignored).
    pub frame: FrameDesc,
}

/// A named case.
pub struct Case {
    pub name: &'static str,
    pub what: &'static str,
    pub build: fn() -> Result<CaseScene>,
}

/// A case's outcome.
pub struct CaseResult {
    pub name: &'static str,
    pub what: &'static str,
    pub verdict: Verdict,
    pub comparison: Comparison,
    /// Why it was not run, for `NotSupported`.
    pub note: String,
    pub result: Option<RgbaImage>,
    pub reference: Option<Reference>,
    pub mask: Option<RgbaImage>,
    pub seconds: f64,
}

/// Renders a case on the device and on the reference (with `settings`' faults, if any) and
/// compares them.
///
/// # Errors
/// A failed render, upload or texture decode.
pub fn run_case(
    renderer: &mut Renderer,
    case: &Case,
    faults: reference::Faults,
) -> Result<CaseResult> {
    let start = std::time::Instant::now();
    let scene = (case.build)()?;
    let prepared = scene
        .materials
        .iter()
        .map(MaterialDesc::prepare)
        .collect::<Result<Vec<_>>>()?;
    let not_supported = |note: String| CaseResult {
        name: case.name,
        what: case.what,
        verdict: Verdict::NotSupported,
        comparison: Comparison::default(),
        note,
        result: None,
        reference: None,
        mask: None,
        seconds: start.elapsed().as_secs_f64(),
    };
    if !renderer
        .supported_sample_counts()
        .contains(&scene.frame.samples)
    {
        return Ok(not_supported(format!(
            "{} samples are not supported by {}",
            scene.frame.samples,
            renderer.device_info().name
        )));
    }
    let (sub_texel_bits, mipmap_bits) = renderer.texel_precision_bits();
    let settings = Settings {
        sub_pixel_bits: renderer.sub_pixel_precision_bits(),
        precision: reference::Precision {
            sub_texel_bits,
            // The spec allows 0 bits; a blend kept to fewer than 4 bits is judged as if 4.
            mipmap_bits: mipmap_bits.max(4),
        },
        faults,
    };
    let draws: Vec<ReferenceDraw<'_>> = scene
        .draws
        .iter()
        .map(|(mesh, material, model, indices)| ReferenceDraw {
            mesh: &scene.meshes[*mesh],
            material: &prepared[*material],
            model: *model,
            indices: indices.clone(),
        })
        .collect();
    let reference = match reference::render(&scene.frame, &draws, &settings) {
        Ok(reference) => reference,
        Err(crate::Error::Unsupported(why)) => return Ok(not_supported(why)),
        Err(e) => return Err(e),
    };
    let meshes: Vec<&Mesh> = scene.meshes.iter().collect();
    let (mesh_handles, material_handles) =
        renderer.upload_scene(&meshes, &prepared.iter().collect::<Vec<_>>())?;
    let frame = FrameDesc {
        draws: scene
            .draws
            .iter()
            .map(|(mesh, material, model, indices)| Draw {
                model: *model,
                indices: indices.clone(),
                ..Draw::new(mesh_handles[*mesh], material_handles[*material])
            })
            .collect(),
        ..scene.frame.clone()
    };
    let rendered = renderer.render(&frame);
    for handle in mesh_handles {
        renderer.destroy_mesh(handle)?;
    }
    for handle in material_handles {
        renderer.destroy_material(handle)?;
    }
    let result = rendered?;
    let (comparison, mask) = compare(&reference, &result)?;
    Ok(CaseResult {
        name: case.name,
        what: case.what,
        verdict: comparison.verdict(),
        comparison,
        note: String::new(),
        result: Some(result),
        reference: Some(reference),
        mask: Some(mask),
        seconds: start.elapsed().as_secs_f64(),
    })
}

// ---- The cases -------------------------------------------------------------------------

fn front_frame(width: u32, height: u32, light: Vec3) -> FrameDesc {
    FrameDesc {
        width,
        height,
        background: [0, 0, 0, 255],
        camera: Camera {
            eye: Vec3::new(0.0, 0.0, 3.0),
            target: Vec3::ZERO,
            up: Vec3::Y,
            fov_y_degrees: 40.0,
            near: 0.5,
            far: 20.0,
        },
        lights: vec![Light::directional(light, Vec3::ONE)],
        ambient: Vec3::splat(0.05),
        method: Method::Tangent,
        samples: 1,
        draws: Vec::new(),
    }
}

fn default_cube(width: u32, height: u32, method: Method, samples: u32) -> Result<CaseScene> {
    let scene = crate::default_scene()?;
    let mut frame = FrameDesc::framing(&scene.mesh, width, height);
    frame.method = method;
    frame.samples = samples;
    let draws = scene
        .parts
        .iter()
        .map(|part| {
            (
                0,
                part.material,
                DMat4::IDENTITY,
                Some(part.indices.clone()),
            )
        })
        .collect();
    Ok(CaseScene {
        meshes: vec![scene.mesh],
        materials: scene.materials,
        draws,
        frame,
    })
}

fn pixels(name: &str, image: RgbaImage) -> TextureSource {
    TextureSource::Pixels {
        name: name.into(),
        image,
    }
}

fn grey(normal_map: Option<RgbaImage>) -> MaterialDesc {
    MaterialDesc {
        normal_map: normal_map.map(|m| pixels("normal map", m)),
        base_color: [0.7, 0.7, 0.7],
        specular: [0.3, 0.3, 0.3],
        shininess: 32.0,
        ..MaterialDesc::default()
    }
}

/// A Gaussian bump's normal map.
fn bump(size: u32) -> RgbaImage {
    procedural::normal_map_from_height(size, 6.0, |u, v| {
        let d2 = (u - 0.5).powi(2) + (v - 0.5).powi(2);
        (-d2 / (2.0 * 0.18f32 * 0.18)).exp()
    })
}

const UNIT_UV: [[f32; 2]; 4] = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]];

fn one(mesh: Mesh, material: MaterialDesc, frame: FrameDesc) -> CaseScene {
    CaseScene {
        meshes: vec![mesh],
        materials: vec![material],
        draws: vec![(0, 0, DMat4::IDENTITY, None)],
        frame,
    }
}

fn quad_scene(light: Vec3, map: Option<RgbaImage>) -> CaseScene {
    let mesh = Mesh::from_triangles(&Triangles::quad(-1.0, 1.0, -1.0, 1.0, UNIT_UV));
    one(mesh, grey(map), front_frame(96, 96, light))
}

/// A quad pair whose right half mirrors U (failure-modes.md row 1).
fn mirrored_quads() -> Result<CaseScene> {
    let left = Triangles::quad(-1.0, 0.0, -0.5, 0.5, UNIT_UV);
    let right = Triangles::quad(
        0.0,
        1.0,
        -0.5,
        0.5,
        [[1.0, 0.0], [0.0, 0.0], [0.0, 1.0], [1.0, 1.0]],
    );
    let mut both = left;
    both.positions.extend(right.positions);
    if let (Some(a), Some(b)) = (&mut both.normals, right.normals) {
        a.extend(b);
    }
    both.uvs.extend(right.uvs);
    Ok(one(
        Mesh::from_triangles(&both),
        grey(Some(bump(64))),
        front_frame(96, 64, Vec3::new(0.0, 0.7, 0.7)),
    ))
}

/// A grid of quads whose UVs are rotated 0/90/180/270° and mirrored, with a map whose bump
/// sits off-centre: each quad must show it where its UVs put it.
fn orientation_card(samples: u32) -> Result<CaseScene> {
    let map = procedural::normal_map_from_height(64, 5.0, |u, v| {
        let d2 = (u - 0.7).powi(2) + (v - 0.3).powi(2);
        (-d2 / (2.0 * 0.12f32 * 0.12)).exp()
    });
    let rotations: [[[f32; 2]; 4]; 8] = [
        UNIT_UV,
        [[1.0, 0.0], [1.0, 1.0], [0.0, 1.0], [0.0, 0.0]],
        [[1.0, 1.0], [0.0, 1.0], [0.0, 0.0], [1.0, 0.0]],
        [[0.0, 1.0], [0.0, 0.0], [1.0, 0.0], [1.0, 1.0]],
        [[1.0, 0.0], [0.0, 0.0], [0.0, 1.0], [1.0, 1.0]],
        [[0.0, 0.0], [0.0, 1.0], [1.0, 1.0], [1.0, 0.0]],
        [[0.0, 1.0], [1.0, 1.0], [1.0, 0.0], [0.0, 0.0]],
        [[1.0, 1.0], [1.0, 0.0], [0.0, 0.0], [0.0, 1.0]],
    ];
    let mut meshes = Vec::new();
    let mut draws = Vec::new();
    for (k, uvs) in rotations.iter().enumerate() {
        let (col, row) = ((k % 4) as f32, (k / 4) as f32);
        let x0 = -1.0 + col * 0.5;
        let y0 = 0.02 - row * 0.52;
        meshes.push(Mesh::from_triangles(&Triangles::quad(
            x0 + 0.02,
            x0 + 0.48,
            y0,
            y0 + 0.46,
            *uvs,
        )));
        draws.push((k, 0, DMat4::IDENTITY, None));
    }
    let mut frame = front_frame(128, 72, Vec3::new(0.4, 0.5, 0.75));
    frame.samples = samples;
    Ok(CaseScene {
        meshes,
        materials: vec![grey(Some(map))],
        draws,
        frame,
    })
}

fn sphere(segments: u32, rings: u32) -> Mesh {
    let mut t = Triangles {
        normals: Some(Vec::new()),
        ..Default::default()
    };
    let point = |i: u32, j: u32| {
        let phi = std::f32::consts::TAU * i as f32 / segments as f32;
        let theta = std::f32::consts::PI * j as f32 / rings as f32;
        let n = Vec3::new(
            phi.sin() * theta.sin(),
            -theta.cos(),
            phi.cos() * theta.sin(),
        );
        (n, [i as f32 / segments as f32, j as f32 / rings as f32])
    };
    for j in 0..rings {
        for i in 0..segments {
            let c = [
                point(i, j),
                point(i + 1, j),
                point(i + 1, j + 1),
                point(i, j + 1),
            ];
            for k in [0, 1, 2, 0, 2, 3] {
                t.positions.push(c[k].0.to_array());
                if let Some(n) = &mut t.normals {
                    n.push(c[k].0.to_array());
                }
                t.uvs.push(c[k].1);
            }
        }
    }
    Mesh::from_triangles(&t)
}

fn sphere_scene(light: Vec3, method: Method) -> CaseScene {
    let mut frame = front_frame(96, 96, light);
    frame.method = method;
    one(sphere(16, 10), grey(Some(bump(64))), frame)
}

fn sliver() -> Result<CaseScene> {
    let positions = vec![[-1.0, -0.02, 0.0], [1.0, 0.0, 0.0], [-1.0, 0.005, 0.0]];
    let t = Triangles {
        positions,
        normals: Some(vec![[0.0, 0.0, 1.0]; 3]),
        uvs: vec![[0.0, 0.0], [1.0, 0.5], [0.0, 1.0]],
    };
    Ok(one(
        Mesh::from_triangles(&t),
        grey(None),
        front_frame(97, 61, Vec3::Z),
    ))
}

/// Two planes 10⁻⁵ apart, red behind green drawn second: about 6·10⁻⁷ apart in depth, under
/// the depth precision the reference grants (2·10⁻⁶), so which wins is the device's call, and
/// only the winner's colour may differ (it must be one of the two).
fn depth_fight() -> Result<CaseScene> {
    let plane = |z: f32| {
        let mut t = Triangles::quad(-0.8, 0.8, -0.8, 0.8, UNIT_UV);
        for p in &mut t.positions {
            p[2] = z;
        }
        Mesh::from_triangles(&t)
    };
    let coloured = |rgb: [f32; 3]| MaterialDesc {
        base_color: rgb,
        ..grey(None)
    };
    Ok(CaseScene {
        meshes: vec![plane(0.0), plane(1e-5)],
        materials: vec![coloured([0.8, 0.1, 0.1]), coloured([0.1, 0.8, 0.1])],
        draws: vec![(0, 0, DMat4::IDENTITY, None), (1, 1, DMat4::IDENTITY, None)],
        frame: front_frame(64, 64, Vec3::Z),
    })
}

/// A quad whose diagonal runs exactly through pixel centres: every sample on it is a tie the
/// fill rule must give to exactly one of the two triangles (two draws, two colours).
pub fn shared_diagonal(second_first: bool) -> Result<CaseScene> {
    // The camera sees exactly [-1, 1]² on a 64×64 frame: the quad's corners are pixel corners.
    let half_fov = (1.0f32 / 3.0).atan();
    let mut frame = front_frame(64, 64, Vec3::Z);
    frame.camera.fov_y_degrees = 2.0 * half_fov.to_degrees();
    let lower = Triangles {
        positions: vec![[-1.0, -1.0, 0.0], [1.0, -1.0, 0.0], [1.0, 1.0, 0.0]],
        normals: Some(vec![[0.0, 0.0, 1.0]; 3]),
        uvs: vec![[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]],
    };
    let upper = Triangles {
        positions: vec![[-1.0, -1.0, 0.0], [1.0, 1.0, 0.0], [-1.0, 1.0, 0.0]],
        normals: Some(vec![[0.0, 0.0, 1.0]; 3]),
        uvs: vec![[0.0, 0.0], [1.0, 1.0], [0.0, 1.0]],
    };
    let coloured = |rgb: [f32; 3]| MaterialDesc {
        base_color: rgb,
        ..grey(None)
    };
    let mut draws = vec![(0, 0, DMat4::IDENTITY, None), (1, 1, DMat4::IDENTITY, None)];
    if second_first {
        draws.reverse();
    }
    Ok(CaseScene {
        meshes: vec![Mesh::from_triangles(&lower), Mesh::from_triangles(&upper)],
        materials: vec![coloured([0.8, 0.2, 0.1]), coloured([0.1, 0.3, 0.8])],
        draws,
        frame,
    })
}

fn surface_scene(method: Method, cells: u32) -> Result<CaseScene> {
    let mesh = Surface::Bumps.grid(cells, true);
    let map = Surface::Bumps.bake_normal_map(&mesh, cells, 128);
    let mut frame = front_frame(96, 96, Vec3::new(-0.4, 0.5, 0.75));
    frame.camera.eye = Vec3::new(0.0, -2.2, 2.2);
    frame.camera.up = Vec3::Z;
    frame.method = method;
    Ok(one(mesh, grey(Some(map)), frame))
}

macro_rules! case {
    ($name:expr, $what:expr, $build:expr) => {
        Case {
            name: $name,
            what: $what,
            build: $build,
        }
    };
}

/// Every case, in report order.
pub fn cases() -> Vec<Case> {
    vec![
        case!("default", "the default scene, 512x512", || default_cube(
            512,
            512,
            Method::Tangent,
            1
        )),
        case!("default-4x", "the default scene, 4 samples", || {
            default_cube(256, 256, Method::Tangent, 4)
        }),
        case!("method-vertex", "default scene, Gouraud", || default_cube(
            192,
            192,
            Method::Vertex,
            1
        )),
        case!(
            "method-fragment",
            "default scene, vertex normal per pixel",
            || default_cube(192, 192, Method::Fragment, 1)
        ),
        case!("method-tangent", "default scene, vertex tangents", || {
            default_cube(192, 192, Method::Tangent, 1)
        }),
        case!(
            "method-derivative",
            "default scene, screen-space frame",
            || default_cube(192, 192, Method::Derivative, 1)
        ),
        case!("method-geometry", "default scene, geometry normals", || {
            default_cube(192, 192, Method::Geometry, 1)
        }),
        case!(
            "method-lesson",
            "default scene, the lesson's listing",
            || default_cube(192, 192, Method::Lesson, 1)
        ),
        case!(
            "method-lesson-mv",
            "default scene, the lesson with the model-view",
            || default_cube(192, 192, Method::LessonModelView, 1)
        ),
        case!("size-1x1", "a 1x1 frame", || default_cube(
            1,
            1,
            Method::Tangent,
            1
        )),
        case!("size-257x131", "an odd frame size", || default_cube(
            257,
            131,
            Method::Tangent,
            1
        )),
        case!("size-1x509", "a one-pixel-wide frame", || default_cube(
            1,
            509,
            Method::Tangent,
            1
        )),
        case!(
            "mirrored-uv",
            "a quad pair with a mirrored UV island",
            mirrored_quads
        ),
        case!(
            "flat-map",
            "a flat (128,128,255) map: the map-off picture",
            || Ok(quad_scene(
                Vec3::new(0.3, 0.4, 0.8),
                Some(RgbaImage::from_pixel(8, 8, Rgba([128, 128, 255, 255])))
            ))
        ),
        case!(
            "orientation-card",
            "UVs rotated 0/90/180/270 and mirrored",
            || orientation_card(1)
        ),
        case!(
            "orientation-card-4x",
            "the orientation card, 4 samples",
            || orientation_card(4)
        ),
        case!("sliver", "a near-degenerate sliver triangle", sliver),
        case!(
            "depth-fight",
            "two planes 1e-7 apart: either colour",
            depth_fight
        ),
        case!("shared-diagonal", "ties along a shared diagonal", || {
            shared_diagonal(false)
        }),
        case!(
            "stability-mirrored-sphere",
            "stability: a sphere of two mirrored UV islands",
            || Ok(sphere_scene(Vec3::new(0.5, 0.4, 0.8), Method::Tangent))
        ),
        case!(
            "stability-degenerate-uv",
            "stability: collinear UVs",
            degenerate_uv
        ),
        case!(
            "stability-nonuniform-scale",
            "stability: scale (1, 4, 1)",
            || placed_quad(
                DMat4::from_scale(DVec3::new(1.0, 4.0, 1.0))
                    * DMat4::from_scale(DVec3::splat(0.25))
            )
        ),
        case!(
            "stability-negative-scale",
            "stability: scale (-1, 1, 1)",
            || placed_quad(DMat4::from_scale(DVec3::new(-1.0, 1.0, 1.0)))
        ),
        case!(
            "stability-translation",
            "stability: object and camera moved by 10^3",
            translated
        ),
        case!(
            "stability-green-down",
            "stability: a DirectX-convention map",
            green_down
        ),
        case!(
            "stability-below-horizon",
            "stability: a light below the face's horizon",
            || Ok(quad_scene(Vec3::new(1.0, 0.0, -0.05), Some(bump(64))))
        ),
        case!(
            "stability-back-faces",
            "stability: a quad seen from behind",
            back_faces
        ),
        case!(
            "stability-two-channel",
            "stability: a two-channel map",
            two_channel
        ),
        case!(
            "stability-minification",
            "stability: a bump map far away (mip levels)",
            minification
        ),
        case!(
            "stability-point-lights",
            "stability: two point lights",
            point_lights
        ),
        case!(
            "surface-tangent",
            "the study's bumps surface, 24x24 cells with its baked map",
            || surface_scene(Method::Tangent, 24)
        ),
        case!(
            "surface-geometry",
            "the bumps surface, 96x96 cells, geometry normals",
            || surface_scene(Method::Geometry, 96)
        ),
    ]
}

fn placed_quad(model: DMat4) -> Result<CaseScene> {
    let mut scene = quad_scene(Vec3::new(0.4, 0.4, 0.8), Some(bump(64)));
    scene.draws[0].2 = model;
    Ok(scene)
}

fn degenerate_uv() -> Result<CaseScene> {
    let mut t = Triangles::quad(
        -1.0,
        1.0,
        -1.0,
        1.0,
        [[0.0, 0.0], [0.5, 0.5], [1.0, 1.0], [0.25, 0.25]],
    );
    t.uvs[5] = [0.3, 0.3];
    Ok(one(
        Mesh::from_triangles(&t),
        grey(Some(bump(32))),
        front_frame(80, 80, Vec3::new(0.3, 0.3, 0.9)),
    ))
}

fn translated() -> Result<CaseScene> {
    let mut scene = quad_scene(Vec3::new(0.4, 0.4, 0.8), Some(bump(64)));
    let offset = Vec3::splat(1000.0);
    scene.draws[0].2 = DMat4::from_translation(offset.as_dvec3());
    scene.frame.camera.eye += offset;
    scene.frame.camera.target += offset;
    Ok(scene)
}

fn green_down() -> Result<CaseScene> {
    let mut map = bump(64);
    for p in map.pixels_mut() {
        p[1] = 255 - p[1];
    }
    let mut scene = quad_scene(Vec3::new(0.0, 0.6, 0.8), Some(map));
    scene.materials[0].normal_y = NormalY::Down;
    Ok(scene)
}

fn back_faces() -> Result<CaseScene> {
    let mut scene = quad_scene(Vec3::new(0.3, 0.4, -0.8), Some(bump(64)));
    scene.frame.camera.eye = Vec3::new(0.0, 0.0, -3.0);
    Ok(scene)
}

fn two_channel() -> Result<CaseScene> {
    let mut map = bump(64);
    for p in map.pixels_mut() {
        p[2] = 0;
    }
    let mut scene = quad_scene(Vec3::new(0.5, 0.3, 0.8), Some(map));
    scene.materials[0].normal_channels = crate::scene::NormalChannels::Rg;
    Ok(scene)
}

fn minification() -> Result<CaseScene> {
    let map = procedural::normal_map_from_height(256, 4.0, |u, v| {
        ((u * 32.0 * std::f32::consts::TAU).sin() * (v * 32.0 * std::f32::consts::TAU).sin()) * 0.5
            + 0.5
    });
    let mesh = Mesh::from_triangles(&Triangles::quad(
        -4.0,
        4.0,
        -4.0,
        4.0,
        [[0.0, 0.0], [4.0, 0.0], [4.0, 4.0], [0.0, 4.0]],
    ));
    let mut frame = front_frame(96, 96, Vec3::new(0.3, 0.5, 0.8));
    frame.camera.eye = Vec3::new(0.0, -9.0, 2.5);
    frame.camera.up = Vec3::Z;
    Ok(one(mesh, grey(Some(map)), frame))
}

fn point_lights() -> Result<CaseScene> {
    let mut scene = quad_scene(Vec3::Z, Some(bump(64)));
    scene.frame.lights = vec![
        Light::point(Vec3::new(-0.8, 0.6, 0.7), Vec3::new(1.0, 0.8, 0.6), 4.0),
        Light::point(Vec3::new(0.9, -0.5, 0.5), Vec3::new(0.5, 0.6, 1.0), 0.0),
    ];
    Ok(scene)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn flat(width: u32, height: u32, rgb: [u8; 3]) -> RgbaImage {
        RgbaImage::from_pixel(width, height, Rgba([rgb[0], rgb[1], rgb[2], 255]))
    }

    /// A reference of one colour: interior everywhere but an edge column at x = 4 whose
    /// candidates span `edge_low..edge_high`, and a background column at x = 7.
    fn reference() -> Reference {
        let (width, height) = (8, 4);
        let mut color = flat(width, height, [100, 100, 100]);
        let mut low = color.clone();
        let mut high = color.clone();
        let mut class = vec![PixelClass::Interior; (width * height) as usize];
        for y in 0..height {
            class[(y * width + 4) as usize] = PixelClass::Edge;
            low.put_pixel(4, y, Rgba([20, 20, 20, 255]));
            high.put_pixel(4, y, Rgba([100, 100, 100, 255]));
            class[(y * width + 7) as usize] = PixelClass::Background;
            for image in [&mut color, &mut low, &mut high] {
                image.put_pixel(7, y, Rgba([20, 20, 20, 255]));
            }
        }
        Reference {
            color,
            class,
            low,
            high,
            candidates: Default::default(),
        }
    }

    #[test]
    fn interior_pixels_pass_within_the_threshold_and_fail_beyond() {
        let reference = reference();
        let (c, _) = compare(&reference, &reference.color).expect("same size");
        assert_eq!(c.verdict(), Verdict::Pass);
        assert_eq!((c.interior, c.edge, c.background), (24, 4, 4));
        let mut result = reference.color.clone();
        result.put_pixel(1, 1, Rgba([100 + INTERIOR_THRESHOLD, 100, 100, 255]));
        assert_eq!(
            compare(&reference, &result).expect("size").0.verdict(),
            Verdict::Pass
        );
        result.put_pixel(1, 1, Rgba([101 + INTERIOR_THRESHOLD, 100, 100, 255]));
        let (c, mask) = compare(&reference, &result).expect("size");
        assert_eq!(
            (c.verdict(), c.interior_failed, c.caught_by()),
            (Verdict::Fail, 1, "interior threshold")
        );
        assert_eq!(*mask.get_pixel(1, 1), RED);
        assert_eq!(*mask.get_pixel(0, 0), GREEN);
    }

    #[test]
    fn edge_pixels_pass_inside_their_candidates_or_a_neighbours_and_fail_otherwise() {
        let reference = reference();
        let mut result = reference.color.clone();
        // Between the candidates: passes as it is.
        result.put_pixel(4, 0, Rgba([50, 50, 50, 255]));
        // Below every candidate here and next door: fails.
        result.put_pixel(4, 1, Rgba([0, 0, 0, 255]));
        let (c, mask) = compare(&reference, &result).expect("size");
        assert_eq!((c.edge_failed, c.edge_by_deviation), (1, 0));
        assert_eq!(*mask.get_pixel(4, 1), RED);
        // A colour only the background next door can give: passes by the position deviation.
        let mut reference = reference;
        for image in [
            &mut reference.low,
            &mut reference.high,
            &mut reference.color,
        ] {
            image.put_pixel(5, 2, Rgba([200, 200, 200, 255]));
        }
        let mut result = reference.color.clone();
        result.put_pixel(4, 2, Rgba([200, 200, 200, 255]));
        let (c, mask) = compare(&reference, &result).expect("size");
        assert_eq!((c.edge_failed, c.edge_by_deviation), (0, 1));
        assert_eq!(*mask.get_pixel(4, 2), YELLOW);
    }

    #[test]
    fn the_background_must_be_the_clear_colour() {
        let reference = reference();
        let mut result = reference.color.clone();
        result.put_pixel(7, 3, Rgba([60, 20, 20, 255]));
        let (c, _) = compare(&reference, &result).expect("size");
        assert_eq!((c.background_failed, c.caught_by()), (1, "background"));
    }

    #[test]
    fn a_single_sample_edge_pixel_must_be_one_candidate_not_a_mix() {
        // Red or green may win; yellow (red's red and green's green) is in their box but is
        // neither.
        let mut reference = reference();
        let (red, green) = (Rgba([200, 20, 20, 255]), Rgba([20, 200, 20, 255]));
        reference
            .candidates
            .insert(4, vec![(red, red), (green, green)]);
        reference.low.put_pixel(4, 0, Rgba([20, 20, 20, 255]));
        reference.high.put_pixel(4, 0, Rgba([200, 200, 20, 255]));
        let mut result = reference.color.clone();
        result.put_pixel(4, 0, green);
        assert_eq!(compare(&reference, &result).expect("size").0.edge_failed, 0);
        result.put_pixel(4, 0, Rgba([200, 200, 20, 255]));
        assert_eq!(compare(&reference, &result).expect("size").0.edge_failed, 1);
    }

    #[test]
    fn fuzzy_compare_ignores_noise_and_scores_real_differences() {
        let a = flat(32, 32, [120, 120, 120]);
        let mut noisy = a.clone();
        for (i, p) in noisy.pixels_mut().enumerate() {
            p[0] = p[0].wrapping_add((i % 3) as u8);
        }
        assert_eq!(fuzzy_compare(&a, &noisy), 0.0);
        // A shape moved by one pixel matches its neighbour: still small.
        let mut square = a.clone();
        let mut moved = a.clone();
        for y in 8..24 {
            for x in 8..24 {
                square.put_pixel(x, y, Rgba([250, 250, 250, 255]));
                moved.put_pixel(x + 1, y, Rgba([250, 250, 250, 255]));
            }
        }
        assert!(fuzzy_compare(&square, &moved) < 0.01);
        // Half the image changed by half the range: far over the limit.
        let mut half = a.clone();
        for y in 0..16 {
            for x in 0..32 {
                half.put_pixel(x, y, Rgba([250, 120, 120, 255]));
            }
        }
        assert!(
            fuzzy_compare(&a, &half) > FUZZY_LIMIT,
            "{}",
            fuzzy_compare(&a, &half)
        );
    }

    #[test]
    fn there_are_at_least_thirty_cases_with_distinct_names() {
        let cases = cases();
        let mut names: Vec<&str> = cases.iter().map(|c| c.name).collect();
        names.sort_unstable();
        names.dedup();
        assert!(names.len() >= 30 && names.len() == cases.len());
    }
}
