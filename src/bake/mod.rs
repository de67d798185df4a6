//! `relief bake`: the least model for a dense mesh. The high mesh is simplified to a ladder of
//! triangle budgets (meshoptimizer), each low mesh gets normal maps of rising size baked by
//! ray casting into its own MikkTSpace frame, and every candidate is rendered beside the high
//! mesh from several views: the cheapest in bytes whose normals stay within the asked error
//! is the answer.
//!
//! The baker and the renderer are in sync by construction: the low mesh is written as OBJ
//! text, read back through relief's own loader (welding, MikkTSpace), and baked against the
//! mesh that loader returns, with the frame the shaders interpolate
//! ([`crate::scene::analytic::interpolated_frame`]).

pub mod measure;
pub mod rays;
pub mod simplify;
pub mod texels;

use std::{path::Path, time::Instant};

use glam::{Mat3, Vec3, Vec4};
use image::{Rgba, RgbaImage};
use rayon::prelude::*;

use crate::{
    error::{Error, Result},
    scene::{
        analytic::{interpolated_frame, to_tangent_space},
        procedural::encode_normal,
        InputLimits, Mesh, Model, Rgba16Image, TextureSource, Vertex,
    },
    FrameDesc, MeasuredFrame, Method, Renderer,
};

pub use measure::ViewErrors;
pub use simplify::LowMesh;

/// The high mesh as one triangle list in world space, with what the albedo transfer needs.
pub struct HighMesh {
    pub mesh: Mesh,
    /// Each triangle's material, an index into `albedo`.
    pub triangle_material: Vec<u32>,
    /// Per material: its base colour (linear) and decoded albedo texture, if it has one.
    pub albedo: Vec<(Vec3, Option<RgbaImage>)>,
    /// Specular colour and shininess of the first material, for the low mesh's MTL.
    pub specular: ([f32; 3], f32),
}

impl HighMesh {
    /// Flattens a model's draws into world space (normals by the inverse transpose; a
    /// mirroring matrix reverses the winding so faces keep facing out).
    ///
    /// # Errors
    /// A texture that does not decode.
    pub fn from_model(model: &Model, limits: &InputLimits) -> Result<HighMesh> {
        let mut mesh = Mesh::default();
        let mut triangle_material = Vec::new();
        for draw in &model.draws {
            let source = &model.meshes[draw.mesh];
            let matrix = draw.model.as_mat4();
            let normal_matrix = Mat3::from_mat4(matrix).inverse().transpose();
            let mirrored = matrix.determinant() < 0.0;
            let range = draw
                .indices
                .clone()
                .unwrap_or(0..source.indices.len() as u32);
            for triangle in source.indices[range.start as usize..range.end as usize].chunks_exact(3)
            {
                let order = if mirrored { [0, 2, 1] } else { [0, 1, 2] };
                for k in order {
                    let v = source.vertices[triangle[k] as usize];
                    mesh.indices.push(mesh.vertices.len() as u32);
                    mesh.vertices.push(Vertex {
                        position: matrix.transform_point3(Vec3::from(v.position)).to_array(),
                        normal: (normal_matrix * Vec3::from(v.normal))
                            .normalize_or(Vec3::Z)
                            .to_array(),
                        ..v
                    });
                }
                triangle_material.push(draw.material as u32);
            }
        }
        let mut albedo = Vec::with_capacity(model.materials.len());
        for material in &model.materials {
            let texture = match &material.albedo {
                Some(source) => Some(source.decode(16384, limits)?),
                None => None,
            };
            albedo.push((Vec3::from(material.base_color), texture));
        }
        let specular = model
            .materials
            .first()
            .map_or(([0.3; 3], 40.0), |m| (m.specular, m.shininess));
        Ok(HighMesh {
            mesh,
            triangle_material,
            albedo,
            specular,
        })
    }

    /// Whether any material has an albedo texture (then the bake transfers it).
    pub fn has_albedo_texture(&self) -> bool {
        self.albedo.iter().any(|(_, texture)| texture.is_some())
    }

    /// The albedo (sRGB bytes) at a point of a triangle: the texture sampled bilinearly at
    /// the interpolated UV (repeating), times the base colour.
    fn albedo_at(&self, triangle: u32, weights: Vec3) -> [f32; 4] {
        let (base, texture) = &self.albedo[self.triangle_material[triangle as usize] as usize];
        let uv = (0..3).fold(glam::Vec2::ZERO, |uv, k| {
            let v = &self.mesh.vertices[self.mesh.indices[3 * triangle as usize + k] as usize];
            uv + glam::Vec2::from(v.uv) * weights[k]
        });
        let texel = texture
            .as_ref()
            .map_or(Vec4::ONE, |image| bilinear(image, uv));
        let linear = Vec3::new(
            crate::scene::srgb_decode(texel.x),
            crate::scene::srgb_decode(texel.y),
            crate::scene::srgb_decode(texel.z),
        ) * *base;
        let encode = crate::scene::srgb_encode;
        [
            encode(linear.x),
            encode(linear.y),
            encode(linear.z),
            texel.w,
        ]
    }
}

/// Bilinear sample of an sRGB image (values in [0, 1], still encoded), repeating, v up.
fn bilinear(image: &RgbaImage, uv: glam::Vec2) -> Vec4 {
    let (w, h) = (image.width() as f32, image.height() as f32);
    let x = uv.x.rem_euclid(1.0) * w - 0.5;
    let y = (1.0 - uv.y).rem_euclid(1.0) * h - 0.5;
    let (x0, y0) = (x.floor(), y.floor());
    let (fx, fy) = (x - x0, y - y0);
    let at = |xi: f32, yi: f32| {
        let px = image.get_pixel(
            (xi.rem_euclid(w)) as u32 % image.width(),
            (yi.rem_euclid(h)) as u32 % image.height(),
        );
        Vec4::from(px.0.map(|c| f32::from(c) / 255.0))
    };
    let top = at(x0, y0).lerp(at(x0 + 1.0, y0), fx);
    let bottom = at(x0, y0 + 1.0).lerp(at(x0 + 1.0, y0 + 1.0), fx);
    top.lerp(bottom, fy)
}

/// How the baker expresses normals. `MikkTSpace` is the renderer's frame; the other is a
/// deliberate mismatch for the test that proves the bake must match the renderer.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum BakeFrame {
    #[default]
    MikkTSpace,
    /// Each face's own tangent and bitangent (from its UV derivatives) and geometric normal,
    /// constant over the face: what a baker out of sync with the renderer does.
    PerFace,
}

/// What one bake does.
#[derive(Clone, Copy, Debug)]
pub struct BakeSettings {
    pub map_size: u32,
    /// 8 or 16 bits a channel.
    pub map_bits: u8,
    /// Texels of padding around each island; `None`: every empty texel (no mip level ever
    /// averages in the background).
    pub padding: Option<u32>,
    /// How far from the low surface a ray looks for the high one, each way.
    pub cage: f32,
    pub frame: BakeFrame,
}

/// A baked normal map, 8 or 16 bits a channel.
#[derive(Clone, Debug)]
pub enum NormalMap {
    Bits8(RgbaImage),
    Bits16(Rgba16Image),
}

impl NormalMap {
    pub fn texture(&self, name: &str) -> TextureSource {
        match self {
            NormalMap::Bits8(image) => TextureSource::Pixels {
                name: name.to_owned(),
                image: image.clone(),
            },
            NormalMap::Bits16(image) => TextureSource::Pixels16 {
                name: name.to_owned(),
                image: image.clone(),
            },
        }
    }
}

/// What a bake made, with its counts.
#[derive(Clone, Debug)]
pub struct Baked {
    pub normal: NormalMap,
    pub albedo: Option<RgbaImage>,
    /// Tangent-space normals per texel (padded), before quantisation.
    pub normals: Vec<Vec3>,
    /// Texels the layout covers (baked from the surface).
    pub texels: usize,
    /// Of those, texels whose rays found the high mesh neither way, within the cage or the fallback cage
    /// (they keep the low mesh's own normal).
    pub misses: usize,
    /// Texels whose centre two triangles of the low mesh cover.
    pub overlapping: usize,
    /// Segments cast: one per texel, two where the first found nothing.
    pub rays: usize,
    pub seconds: f64,
}

/// Bakes the high mesh into `low`'s UV layout (`low` as relief's loader returns it, with its
/// MikkTSpace tangents).
pub fn bake(high: &HighMesh, target: &rays::Target, low: &Mesh, settings: &BakeSettings) -> Baked {
    let started = Instant::now();
    let corner =
        |triangle: u32, k: usize| &low.vertices[low.indices[3 * triangle as usize + k] as usize];
    let uvs: Vec<[f32; 2]> = low
        .indices
        .iter()
        .map(|&i| low.vertices[i as usize].uv)
        .collect();
    let layout = texels::rasterise(&uvs, settings.map_size);
    let with_albedo = high.has_albedo_texture();
    let fallback = fallback_cage(settings.cage, high);
    let second_tries = std::sync::atomic::AtomicUsize::new(0);
    let per_face: Vec<Mat3> = match settings.frame {
        BakeFrame::MikkTSpace => Vec::new(),
        BakeFrame::PerFace => (0..low.indices.len() as u32 / 3)
            .map(|t| face_frame([0, 1, 2].map(|k| corner(t, k))))
            .collect(),
    };
    let results: Vec<Option<(Vec3, [f32; 4], bool)>> = layout
        .samples
        .par_iter()
        .map(|sample| {
            let sample = (*sample)?;
            let corners = [0, 1, 2].map(|k| corner(sample.triangle, k));
            let frame = match settings.frame {
                BakeFrame::MikkTSpace => interpolated_frame(corners, sample.weights),
                BakeFrame::PerFace => per_face[sample.triangle as usize],
            };
            let point = (0..3).fold(Vec3::ZERO, |p, k| {
                p + Vec3::from(corners[k].position) * sample.weights[k]
            });
            let direction = frame.z_axis.normalize_or(Vec3::Z);
            let hit = target
                .nearest_on_segment(point, direction, settings.cage)
                .or_else(|| {
                    second_tries.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                    target.nearest_on_segment(point, direction, fallback)
                });
            let Some(hit) = hit else {
                return Some((Vec3::Z, [0.5, 0.5, 0.5, 1.0], false));
            };
            let high_normal = (0..3).fold(Vec3::ZERO, |n, k| {
                let v =
                    &high.mesh.vertices[high.mesh.indices[3 * hit.triangle as usize + k] as usize];
                n + Vec3::from(v.normal) * hit.weights[k]
            });
            let albedo = if with_albedo {
                high.albedo_at(hit.triangle, hit.weights)
            } else {
                [1.0; 4]
            };
            Some((
                to_tangent_space(frame, high_normal.normalize_or(direction)),
                albedo,
                true,
            ))
        })
        .collect();
    let covered: Vec<bool> = results.iter().map(Option::is_some).collect();
    let misses = results.iter().flatten().filter(|r| !r.2).count();
    let texel_count = covered.iter().filter(|&&c| c).count();
    let mut normals: Vec<Vec3> = results.iter().map(|r| r.map_or(Vec3::Z, |r| r.0)).collect();
    texels::pad(
        settings.map_size,
        &mut normals,
        &covered,
        settings.padding,
        Vec3::Z,
    );
    let size = settings.map_size;
    let normal = if settings.map_bits == 16 {
        let channel = |c: f32| ((c * 0.5 + 0.5) * 65535.0).round().clamp(0.0, 65535.0) as u16;
        NormalMap::Bits16(Rgba16Image::from_fn(size, size, |x, y| {
            let n = normals[(y * size + x) as usize];
            Rgba([channel(n.x), channel(n.y), channel(n.z), u16::MAX])
        }))
    } else {
        NormalMap::Bits8(RgbaImage::from_fn(size, size, |x, y| {
            encode_normal(normals[(y * size + x) as usize])
        }))
    };
    let albedo = with_albedo.then(|| {
        let mut colours: Vec<[f32; 4]> = results
            .iter()
            .map(|r| r.map_or([0.0; 4], |r| r.1))
            .collect();
        texels::pad(
            size,
            &mut colours,
            &covered,
            settings.padding,
            [0.0, 0.0, 0.0, 1.0],
        );
        RgbaImage::from_fn(size, size, |x, y| {
            let c = colours[(y * size + x) as usize];
            Rgba(c.map(|v| (v * 255.0).round().clamp(0.0, 255.0) as u8))
        })
    });
    Baked {
        normal,
        albedo,
        normals,
        texels: texel_count,
        misses,
        overlapping: layout.overlapping,
        rays: texel_count + second_tries.into_inner(),
        seconds: started.elapsed().as_secs_f64(),
    }
}

/// A face's own frame: tangent and bitangent from its UV derivatives, and its geometric
/// normal (for [`BakeFrame::PerFace`]).
fn face_frame(corners: [&Vertex; 3]) -> Mat3 {
    let p = corners.map(|v| Vec3::from(v.position));
    let uv = corners.map(|v| glam::Vec2::from(v.uv));
    let (e1, e2) = (p[1] - p[0], p[2] - p[0]);
    let (d1, d2) = (uv[1] - uv[0], uv[2] - uv[0]);
    let r = 1.0 / d1.perp_dot(d2);
    let tangent = ((e1 * d2.y - e2 * d1.y) * r).normalize_or(Vec3::X);
    let bitangent = ((e2 * d1.x - e1 * d2.x) * r).normalize_or(Vec3::Y);
    Mat3::from_cols(tangent, bitangent, e1.cross(e2).normalize_or(Vec3::Z))
}

/// Texture bytes of a `size`² map of `bits` a channel, four channels, with its mip chain.
pub fn map_bytes(size: u32, bits: u8) -> u64 {
    u64::from(size) * u64::from(size) * 4 * u64::from(bits / 8) * 4 / 3
}

/// Vertex and index bytes of a mesh as the renderer uploads it.
pub fn mesh_bytes(mesh: &Mesh) -> u64 {
    (mesh.vertices.len() * size_of::<Vertex>() + mesh.indices.len() * 4) as u64
}

/// The whole search.
#[derive(Clone, Debug)]
pub struct Options {
    /// The mean normal error a candidate may have, degrees.
    pub max_error_deg: f32,
    /// The silhouette pixels a candidate may have, as a share of the high mesh's covered
    /// pixels (all views together).
    pub max_silhouette: f32,
    pub map_bits: u8,
    pub map_sizes: Vec<u32>,
    pub views: usize,
    /// Side of each view, pixels.
    pub view_size: u32,
    /// Frames timed per candidate (median).
    pub timed_frames: usize,
    /// The smallest triangle budget of the ladder.
    pub min_triangles: usize,
    pub padding: Option<u32>,
    /// Measure every candidate, not only up to the first that qualifies.
    pub exhaustive: bool,
}

impl Options {
    pub fn full(max_error_deg: f32) -> Options {
        Options {
            max_error_deg,
            max_silhouette: DEFAULT_MAX_SILHOUETTE,
            map_bits: 8,
            map_sizes: vec![128, 256, 512, 1024, 2048, 4096],
            views: 7,
            view_size: 512,
            timed_frames: 10,
            min_triangles: 256,
            padding: None,
            exhaustive: false,
        }
    }

    /// For tests: smaller views and maps, fewer timed frames.
    pub fn quick(max_error_deg: f32) -> Options {
        Options {
            map_sizes: vec![128, 256, 512, 1024],
            view_size: 256,
            timed_frames: 3,
            ..Options::full(max_error_deg)
        }
    }
}

/// The default silhouette bound: 0.5 % of the pixels the high mesh covers.
pub const DEFAULT_MAX_SILHOUETTE: f32 = 0.005;

/// One measured candidate.
#[derive(Clone, Debug)]
pub struct Row {
    pub triangles: usize,
    pub vertices: usize,
    pub map_size: u32,
    pub bytes: u64,
    pub mean_deg: f32,
    pub p95_deg: f32,
    pub max_deg: f32,
    pub silhouette_px: usize,
    pub high_px: usize,
    /// Median wall time of a frame of the low mesh (first view), ms.
    pub frame_ms: f64,
    pub bake_s: f64,
    pub misses: usize,
    pub texels: usize,
    pub rays: usize,
    pub overlapping: usize,
    pub qualifies: bool,
}

/// The CSV header, exactly.
pub const CSV_HEADER: &str = "triangles,vertices,map_size,bytes,normal_err_mean_deg,normal_err_p95_deg,normal_err_max_deg,silhouette_px,high_px,frame_ms,bake_s,texels,missed_texels,overlapping_texels,qualifies,chosen";

/// The CSV text; `chosen` marks the answer's row.
pub fn csv(rows: &[Row], chosen: Option<usize>) -> String {
    use std::fmt::Write as _;
    let mut text = String::from(CSV_HEADER);
    text.push('\n');
    for (i, r) in rows.iter().enumerate() {
        let _ = writeln!(
            text,
            "{},{},{},{},{:.4},{:.4},{:.4},{},{},{:.3},{:.3},{},{},{},{},{}",
            r.triangles,
            r.vertices,
            r.map_size,
            r.bytes,
            r.mean_deg,
            r.p95_deg,
            r.max_deg,
            r.silhouette_px,
            r.high_px,
            r.frame_ms,
            r.bake_s,
            r.texels,
            r.misses,
            r.overlapping,
            r.qualifies,
            Some(i) == chosen
        );
    }
    text
}

/// A rung of the ladder as relief will load it from low.obj.
pub struct Rung {
    pub low: LowMesh,
    /// The OBJ text without a material (the geometry), as loaded.
    pub mesh: Mesh,
}

/// What the search found.
pub struct Outcome {
    pub rows: Vec<Row>,
    /// Index into `rows` of the answer.
    pub chosen: Option<usize>,
    /// The answer's rung and maps.
    pub answer: Option<(usize, Baked)>,
    pub rungs: Vec<Rung>,
    pub bvh_build_s: f64,
    pub simplify_s: f64,
    pub warnings: Vec<String>,
}

/// Progress heard by the caller: (done, total, message).
pub type Progress<'a> = &'a mut dyn FnMut(usize, usize, &str);

/// Problems of the high mesh that stop or qualify the bake.
///
/// # Errors
/// No triangles, or no UV layout to bake into.
pub fn check_high(high: &HighMesh, name: &Path) -> Result<Vec<String>> {
    let mesh = &high.mesh;
    let fail = |message: String| Error::Mesh {
        path: name.to_owned(),
        message,
    };
    if mesh.indices.len() < 3 {
        return Err(fail("has no triangles to bake".into()));
    }
    let mut warnings = Vec::new();
    let mut uv_area = 0.0f64;
    let mut degenerate = 0usize;
    let mut edges: std::collections::HashMap<([u32; 3], [u32; 3]), u32> = Default::default();
    let key = |v: &Vertex| v.position.map(|c| (c + 0.0).to_bits());
    for t in mesh.indices.chunks_exact(3) {
        let v = [0, 1, 2].map(|k| &mesh.vertices[t[k] as usize]);
        let uv = v.map(|v| glam::Vec2::from(v.uv));
        uv_area += f64::from((uv[1] - uv[0]).perp_dot(uv[2] - uv[0]).abs());
        let p = v.map(|v| Vec3::from(v.position));
        if (p[1] - p[0]).cross(p[2] - p[0]).length_squared() == 0.0 {
            degenerate += 1;
        }
        for k in 0..3 {
            let (a, b) = (key(v[k]), key(v[(k + 1) % 3]));
            *edges
                .entry(if a < b { (a, b) } else { (b, a) })
                .or_default() += 1;
        }
    }
    if uv_area == 0.0 {
        return Err(fail(
            "has no texture coordinates (or they cover no area): the bake needs the high mesh's UV \
             layout, which the low mesh keeps; unwrap it first (relief makes no automatic atlas)"
                .into(),
        ));
    }
    if degenerate > 0 {
        warnings.push(format!(
            "{}: {degenerate} degenerate triangle(s) (no area): they get no rays",
            name.display()
        ));
    }
    let non_manifold = edges.values().filter(|&&n| n > 2).count();
    if non_manifold > 0 {
        warnings.push(format!(
            "{}: {non_manifold} non-manifold edge(s) (more than two triangles): the simplifier \
             keeps them, and the bake takes the nearest surface where sheets meet",
            name.display()
        ));
    }
    Ok(warnings)
}

/// The rungs of the ladder, each as relief's loader reads it back from its OBJ text.
///
/// # Errors
/// A low mesh that does not load back (a bug: the text is relief's own).
pub fn rungs(high: &HighMesh, min_triangles: usize) -> Result<Vec<Rung>> {
    let welded = simplify::weld(&high.mesh);
    simplify::ladder(&welded, min_triangles)
        .into_iter()
        .map(|low| {
            let text = low.obj_text("", None);
            let loaded = crate::scene::load_obj_bytes(Path::new("low.obj"), text.as_bytes())?;
            Ok(Rung {
                low,
                mesh: loaded.mesh,
            })
        })
        .collect()
}

/// The cage of a rung: twice its simplification error, and at least 0.2 % of the high
/// mesh's diagonal. The simplifier's error is an estimate (attributes weigh in it too), so
/// a texel whose rays miss tries again within [`fallback_cage`].
pub fn cage(rung: &Rung, high: &HighMesh) -> f32 {
    let (min, max) = high.mesh.bounds();
    (2.0 * rung.low.error).max(2e-3 * (max - min).length())
}

/// The second try of a texel whose rays found nothing within the cage: eight times the cage,
/// and at least 5 % of the high mesh's diagonal.
pub fn fallback_cage(cage: f32, high: &HighMesh) -> f32 {
    let (min, max) = high.mesh.bounds();
    (8.0 * cage).max(0.05 * (max - min).length())
}

/// Searches the candidates (rungs × map sizes) from the cheapest in bytes up, measuring each,
/// until one qualifies (or through all of them with `exhaustive`).
///
/// # Errors
/// A failed render or upload; bad options.
pub fn search(
    renderer: &mut Renderer,
    high: &HighMesh,
    options: &Options,
    progress: Progress<'_>,
) -> Result<Outcome> {
    if !(options.max_error_deg > 0.0 && options.max_error_deg.is_finite()) {
        return Err(Error::InvalidInput(format!(
            "--max-error {} cannot be reached: it must be a positive number of degrees",
            options.max_error_deg
        )));
    }
    let started = Instant::now();
    let rungs = rungs(high, options.min_triangles)?;
    let simplify_s = started.elapsed().as_secs_f64();
    let mut candidates: Vec<(u64, usize, u32)> = Vec::new();
    for (r, rung) in rungs.iter().enumerate() {
        for &size in &options.map_sizes {
            candidates.push((
                mesh_bytes(&rung.mesh) + map_bytes(size, options.map_bits),
                r,
                size,
            ));
        }
    }
    candidates.sort();
    let total = candidates.len() + 1;
    progress(0, total, "rendering the high mesh");
    let views = measure::views(high.mesh.bounds(), options.views, options.view_size);
    let high_frames = measure::render_views(renderer, &high.mesh, None, Method::Geometry, &views)?;
    let started = Instant::now();
    let target = rays::Target::new(&high.mesh);
    let bvh_build_s = started.elapsed().as_secs_f64();
    let mut rows = Vec::new();
    let mut answer = None;
    let mut chosen = None;
    let mut warnings = Vec::new();
    for (done, &(bytes, r, size)) in candidates.iter().enumerate() {
        let rung = &rungs[r];
        progress(
            done + 1,
            total,
            &format!("{} triangles, {size}² map", rung.low.triangle_count()),
        );
        let settings = BakeSettings {
            map_size: size,
            map_bits: options.map_bits,
            padding: options.padding,
            cage: cage(rung, high),
            frame: BakeFrame::MikkTSpace,
        };
        let baked = bake(high, &target, &rung.mesh, &settings);
        let (errors, frame_ms) = measure_candidate(
            renderer,
            &rung.mesh,
            &baked,
            &views,
            &high_frames,
            options.timed_frames,
        )?;
        let (mean, p95, max) = crate::compare::angle_statistics(errors.angles.clone());
        let qualifies = mean <= options.max_error_deg
            && (errors.silhouette_px as f32) <= options.max_silhouette * errors.high_px as f32;
        if baked.overlapping > 0 && warnings.is_empty() {
            warnings.push(format!(
                "the low mesh's UV islands overlap on {:.2} % of the covered texels: the bake is \
                 ambiguous there (each texel keeps the last triangle drawn)",
                100.0 * baked.overlapping as f64 / baked.texels.max(1) as f64
            ));
        }
        rows.push(Row {
            triangles: rung.mesh.indices.len() / 3,
            vertices: rung.mesh.vertices.len(),
            map_size: size,
            bytes,
            mean_deg: mean,
            p95_deg: p95,
            max_deg: max,
            silhouette_px: errors.silhouette_px,
            high_px: errors.high_px,
            frame_ms,
            bake_s: baked.seconds,
            misses: baked.misses,
            texels: baked.texels,
            rays: baked.rays,
            overlapping: baked.overlapping,
            qualifies,
        });
        if qualifies && chosen.is_none() {
            chosen = Some(rows.len() - 1);
            answer = Some((r, baked));
            if !options.exhaustive {
                break;
            }
        }
    }
    Ok(Outcome {
        rows,
        chosen,
        answer,
        rungs,
        bvh_build_s,
        simplify_s,
        warnings,
    })
}

/// Renders a candidate from every view, compares it with the high mesh's frames, and times
/// its frames.
///
/// # Errors
/// A failed render or upload.
pub fn measure_candidate(
    renderer: &mut Renderer,
    low: &Mesh,
    baked: &Baked,
    views: &[FrameDesc],
    high_frames: &[MeasuredFrame],
    timed_frames: usize,
) -> Result<(ViewErrors, f64)> {
    let map = baked.normal.texture("baked normal map");
    let low_frames =
        measure::render_views(renderer, low, Some(map.clone()), Method::Tangent, views)?;
    let frame_ms = time_frames(renderer, low, Some(map), &views[0], timed_frames)?;
    Ok((measure::compare_views(high_frames, &low_frames), frame_ms))
}

/// The median wall time of `frames` frames of `mesh` (render and readback), ms.
///
/// # Errors
/// A failed render or upload.
pub fn time_frames(
    renderer: &mut Renderer,
    mesh: &Mesh,
    normal_map: Option<TextureSource>,
    view: &FrameDesc,
    frames: usize,
) -> Result<f64> {
    let method = if normal_map.is_some() {
        Method::Tangent
    } else {
        Method::Geometry
    };
    let mesh_handle = renderer.upload_mesh(mesh)?;
    let material_handle = match renderer.upload_material(&crate::study::material(normal_map)) {
        Ok(handle) => handle,
        Err(e) => {
            renderer.destroy_mesh(mesh_handle)?;
            return Err(e);
        }
    };
    let frame = FrameDesc {
        method,
        draws: vec![crate::Draw::new(mesh_handle, material_handle)],
        ..view.clone()
    };
    let result = (|| {
        renderer.render(&frame)?;
        let mut times = Vec::with_capacity(frames);
        for _ in 0..frames.max(1) {
            let start = Instant::now();
            renderer.render(&frame)?;
            times.push(start.elapsed().as_secs_f64() * 1e3);
        }
        Ok(crate::study::median(&mut times))
    })();
    renderer.destroy_mesh(mesh_handle)?;
    renderer.destroy_material(material_handle)?;
    result
}
