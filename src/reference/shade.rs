//! `shaders/mesh.vert` and `shaders/mesh.frag`, line for line in f32: the per-draw constants
//! as the renderer writes them, the vertex stage's outputs, and the fragment stage's colour.
//! A change to either shader must be made here too; the conformance cases fail otherwise.

use glam::{DMat4, Mat3, Mat4, Vec2, Vec3, Vec4};

use super::{
    sample::{Precision, Texture},
    Faults,
};
use crate::{
    renderer::uniforms::ShaderLight,
    scene::{MaterialDesc, NormalChannels, NormalMips, NormalY, PbrFactors, UvSet, Vertex},
    FrameDesc,
};

/// The shaders' METHOD_* codes, generated from src/method_table.rs as the shaders' are.
use crate::gpu::shader::method_codes::{
    METHOD_DERIVATIVE, METHOD_LESSON, METHOD_LESSON_MODEL_VIEW, METHOD_VERTEX,
};
pub(super) const HORIZON_BAND: f32 = 0.052;

/// The factor the albedo texture's alpha is multiplied by (1 for an opaque material).
fn alpha_factor(draw: &DrawConstants) -> f32 {
    draw.mask.map(|m| m.0).or(draw.blend).unwrap_or(1.0)
}

/// A fragment's colour (nominal, lowest, highest a conforming device may give) and its
/// base colour's alpha (the same three: what ALPHA_MODES compares with the cutoff).
pub(crate) struct Shaded {
    pub color: (Vec3, Vec3, Vec3),
    pub alpha: (f32, f32, f32),
}

/// The interpolated outputs of the vertex stage, in one array: view position (0..3), the
/// two texture coordinates (3..7: albedo xy, normal map zw), tangent, bitangent and normal
/// (7..16), Gouraud diffuse and specular (16..22), and the metallic-roughness, occlusion and
/// emissive maps' coordinates (22..28).
pub(crate) const ATTRIBUTES: usize = 28;
pub(crate) type Attributes = [f32; ATTRIBUTES];

/// The frame's constants: lights in view space, ambient, method.
pub(crate) struct FrameConstants {
    pub lights: Vec<ShaderLight>,
    pub ambient: Vec3,
    pub method: u32,
    pub tone: crate::renderer::Tone,
    /// The environment lighting the frame's PBR materials, if any.
    pub environment: Option<super::environment::ReferenceEnvironment>,
}

impl FrameConstants {
    /// What `FrameUniforms::new` writes, from the same function.
    pub fn new(
        frame: &FrameDesc,
        environment: Option<&crate::scene::PrefilteredEnvironment>,
    ) -> FrameConstants {
        let lights = crate::renderer::uniforms::view_space_lights(frame);
        FrameConstants {
            lights,
            ambient: frame.ambient,
            method: frame.method.shader_code(),
            tone: frame.tone,
            environment: environment
                .map(|e| super::environment::ReferenceEnvironment::new(frame, e)),
        }
    }
}

/// One draw's constants, as `DrawUniforms::new` writes them and the vertex stage passes on.
pub(crate) struct DrawConstants {
    pub model_view_projection: Mat4,
    pub model_view: Mat4,
    pub normal_matrix: Mat4,
    /// rgb: the material colour; w: the normal scale (as the vertex stage passes it).
    pub material_color: Vec4,
    pub specular_color: Vec4,
    pub tangent_sign: f32,
    pub normal_y_sign: f32,
    pub use_normal_texture: bool,
    pub two_channel: bool,
    pub toksvig: bool,
    pub uv_sets: u32,
    /// glTF's factors when the draw is shaded with PBR (`mesh.frag` with PBR defined).
    pub pbr: Option<PbrFactors>,
    /// Bit k: PBR map k reads the second UV set.
    pub map_uv_sets: u32,
    /// Each texture's KHR_texture_transform rows (albedo, normal map, the PBR maps).
    pub uv_transforms: [[[f32; 3]; 2]; 5],
    pub occlusion_strength: f32,
    pub unlit: bool,
    /// glTF's MASK: the alpha factor and the cutoff (`None` for an opaque material).
    pub mask: Option<(f32, f32)>,
    /// glTF's BLEND: the alpha factor.
    pub blend: Option<f32>,
}

impl DrawConstants {
    pub fn new(frame: &FrameDesc, model: DMat4, material: &MaterialDesc, faults: &Faults) -> Self {
        let aspect = frame.width as f32 / frame.height as f32;
        let view = frame.camera.view_f64();
        let projection = frame.camera.projection(aspect).as_dmat4();
        let model_view = crate::renderer::uniforms::shading_view(frame) * model;
        let tangent_sign = if model.determinant() < 0.0 { -1.0 } else { 1.0 };
        let normal_y_sign = match material.normal_y {
            NormalY::Up => 1.0,
            NormalY::Down => -1.0,
        } * if faults.flip_green { -1.0 } else { 1.0 };
        DrawConstants {
            model_view_projection: (projection * view * model).as_mat4(),
            model_view: model_view.as_mat4(),
            normal_matrix: model_view.inverse().transpose().as_mat4(),
            material_color: Vec4::from((Vec3::from(material.base_color), material.normal_scale)),
            specular_color: Vec4::from((Vec3::from(material.specular), material.shininess)),
            tangent_sign,
            normal_y_sign,
            use_normal_texture: frame.method.uses_normal_map(),
            two_channel: material.normal_channels == NormalChannels::Rg,
            toksvig: material.normal_mips == NormalMips::Toksvig,
            uv_sets: u32::from(material.albedo_uv == UvSet::Second)
                | u32::from(material.normal_uv == UvSet::Second) << 1,
            pbr: material.pbr,
            map_uv_sets: crate::renderer::uniforms::map_uv_sets(&material.pbr_maps),
            uv_transforms: crate::renderer::uniforms::texture_transforms(material)
                .map(|t| t.rows()),
            occlusion_strength: material.pbr_maps.occlusion_strength,
            unlit: material.unlit,
            mask: match material.alpha {
                crate::scene::AlphaMode::Mask { cutoff } => Some((material.base_alpha, cutoff)),
                _ => None,
            },
            blend: (material.alpha == crate::scene::AlphaMode::Blend)
                .then_some(material.base_alpha),
        }
    }
}

/// The direction towards a light and its attenuation at `view_position`. A point light's
/// range window is squared under Blinn-Phong, and not under PBR (KHR_lights_punctual).
pub(super) fn light_term(light: &ShaderLight, view_position: Vec3, pbr: bool) -> (Vec3, f32) {
    let (position, radiance, cone) = (light.position, light.radiance, light.cone);
    let mut l = position.truncate().normalize();
    let mut attenuation = 1.0;
    if position.w != 0.0 {
        let to_light = position.truncate() - view_position;
        let distance_squared = to_light.dot(to_light).max(1e-8);
        l = to_light * distance_squared.sqrt().recip();
        let window = if radiance.w > 0.0 {
            (1.0 - (distance_squared / (radiance.w * radiance.w)).powf(2.0)).clamp(0.0, 1.0)
        } else {
            1.0
        };
        attenuation = if pbr { window } else { window * window } / distance_squared;
        let spot = ((-l).dot(cone.truncate()) + cone.w).clamp(0.0, 1.0);
        attenuation *= spot * spot;
    }
    (l, attenuation)
}

/// mesh.vert: a vertex's clip position and its outputs.
pub(crate) fn vertex(
    frame: &FrameConstants,
    draw: &DrawConstants,
    v: &Vertex,
    faults: &Faults,
) -> (Vec4, Attributes) {
    let model_view = draw.model_view;
    let position = Vec3::from(v.position);
    let vnormal = Vec3::from(v.normal);
    let vtangent = Vec4::from(v.tangent);
    let mut normal = (Mat3::from_mat4(draw.normal_matrix) * vnormal).normalize();
    let mut tangent = (model_view * vtangent.truncate().extend(0.0))
        .truncate()
        .normalize();
    let handedness = if faults.drop_handedness {
        1.0
    } else {
        vtangent.w
    };
    let mut bitangent = (handedness * draw.tangent_sign) * normal.cross(tangent);
    if matches!(frame.method, METHOD_LESSON | METHOD_LESSON_MODEL_VIEW) {
        let m_normal = if frame.method == METHOD_LESSON {
            draw.normal_matrix
        } else {
            model_view
        };
        normal = (m_normal * vnormal.extend(0.0)).truncate().normalize();
        tangent = (m_normal * vtangent.truncate().extend(1.0))
            .truncate()
            .normalize();
        bitangent = normal.cross(tangent);
    }
    let view_position = (model_view * position.extend(1.0)).truncate();
    // mesh.vert's textureUv: the set, flipped to v down, through the texture's transform.
    let texture_uv = |k: usize, second: bool| {
        let uv = if second { v.uv1 } else { v.uv };
        let flipped = Vec3::new(uv[0], 1.0 - uv[1], 1.0);
        let [r0, r1] = draw.uv_transforms[k];
        Vec2::new(Vec3::from(r0).dot(flipped), Vec3::from(r1).dot(flipped))
    };
    let albedo_uv = texture_uv(0, draw.uv_sets & 1 != 0);
    let normal_uv = texture_uv(1, draw.uv_sets & 2 != 0);
    let map_uvs = [0, 1, 2].map(|k| texture_uv(2 + k, draw.map_uv_sets & (1 << k) != 0));
    let mut diffuse_sum = Vec3::ZERO;
    let mut specular_sum = Vec3::ZERO;
    if frame.method == METHOD_VERTEX {
        let shininess = draw.specular_color.w;
        let view_dir = (-view_position).normalize();
        for light in &frame.lights {
            let (l, attenuation) = light_term(light, view_position, false);
            let radiance = light.radiance;
            let h = (l + view_dir).normalize();
            let diffuse = normal.dot(l).max(0.0);
            let specular = if diffuse > 0.0 {
                normal.dot(h).max(0.0).powf(shininess)
            } else {
                0.0
            };
            let light = radiance.truncate() * attenuation;
            diffuse_sum += light * diffuse;
            specular_sum += light * specular;
        }
    }
    let mut out = [0.0; ATTRIBUTES];
    out[0..3].copy_from_slice(&view_position.to_array());
    out[3..7].copy_from_slice(&[albedo_uv.x, albedo_uv.y, normal_uv.x, normal_uv.y]);
    out[7..10].copy_from_slice(&tangent.to_array());
    out[10..13].copy_from_slice(&bitangent.to_array());
    out[13..16].copy_from_slice(&normal.to_array());
    out[16..19].copy_from_slice(&diffuse_sum.to_array());
    out[19..22].copy_from_slice(&specular_sum.to_array());
    for (k, uv) in map_uvs.iter().enumerate() {
        out[22 + 2 * k..24 + 2 * k].copy_from_slice(&uv.to_array());
    }
    let clip = draw.model_view_projection * position.extend(1.0);
    (clip, out)
}

fn vec3(a: &Attributes, at: usize) -> Vec3 {
    Vec3::new(a[at], a[at + 1], a[at + 2])
}

/// One fragment: the attributes at the pixel centre and their fine derivatives.
pub(crate) struct Fragment {
    pub at: Attributes,
    pub dx: Attributes,
    pub dy: Attributes,
    pub front_facing: bool,
}

/// The textures a draw samples.
pub(crate) struct Textures<'a> {
    pub albedo: &'a Texture<'a>,
    pub normal: &'a Texture<'a>,
    /// The metallic-roughness, occlusion and emissive maps (white where absent).
    pub pbr_maps: &'a [Texture<'a>; 3],
}

/// What the PBR maps' reads returned: the metallic-roughness texel, the occlusion map's red
/// and the emissive map's linear colour.
#[derive(Clone, Copy)]
pub(super) struct MapTexels {
    pub metallic_roughness: Vec4,
    pub occlusion: f32,
    pub emissive: Vec3,
}

impl MapTexels {
    fn from_samples([mr, occlusion, emissive]: [Vec4; 3]) -> MapTexels {
        MapTexels {
            metallic_roughness: mr,
            occlusion: occlusion.x,
            emissive: emissive.truncate(),
        }
    }
}

/// mesh.frag: the linear colour of a fragment, and the lowest and highest colour (per
/// channel) a conforming device may give it: the textures sampled anywhere in their allowed
/// range ([`Texture::sample_range`]), the normal map at the corners and midpoints of its
/// range's box.
pub(crate) fn fragment(
    frame: &FrameConstants,
    draw: &DrawConstants,
    textures: &Textures<'_>,
    f: &Fragment,
    faults: &Faults,
    precision: Precision,
) -> Shaded {
    let normal_uv = Vec2::new(f.at[5], f.at[6]);
    let normal_d = (Vec2::new(f.dx[5], f.dx[6]), Vec2::new(f.dy[5], f.dy[6]));
    let albedo_uv = Vec2::new(f.at[3], f.at[4]);
    let albedo_d = (Vec2::new(f.dx[3], f.dx[4]), Vec2::new(f.dy[3], f.dy[4]));
    let bias = faults.lod_bias;
    let normal = textures
        .normal
        .sample(normal_uv, normal_d.0, normal_d.1, bias)
        .truncate();
    let albedo_sample = textures
        .albedo
        .sample(albedo_uv, albedo_d.0, albedo_d.1, bias);
    let albedo = albedo_sample.truncate();
    // The base colour's alpha, as ALPHA_MODES compares it with the cutoff.
    let albedo_texel_alpha = (albedo_sample.w * alpha_factor(draw),);
    // The PBR maps, each at the coordinates the vertex stage made for it (mesh.frag's
    // pbrTexcoords and emissiveTexcoord).
    let map_uv = |k: u32| {
        let at = 22 + 2 * k as usize;
        (
            Vec2::new(f.at[at], f.at[at + 1]),
            Vec2::new(f.dx[at], f.dx[at + 1]),
            Vec2::new(f.dy[at], f.dy[at + 1]),
        )
    };
    let mut map_nominal = [Vec4::ONE; 3];
    let mut map_low = [Vec4::ONE; 3];
    let mut map_high = [Vec4::ONE; 3];
    if draw.pbr.is_some() {
        for (k, map) in textures.pbr_maps.iter().enumerate() {
            let (uv, dx, dy) = map_uv(k as u32);
            map_nominal[k] = map.sample(uv, dx, dy, bias);
            (map_low[k], map_high[k]) = map.sample_range(uv, dx, dy, bias, precision);
        }
    }
    let maps = MapTexels::from_samples(map_nominal);
    let nominal = fragment_color(frame, draw, f, normal, albedo, maps, faults);
    let (albedo_low, albedo_high) = textures
        .albedo
        .sample_range(albedo_uv, albedo_d.0, albedo_d.1, bias, precision);
    let normal_corners: Vec<Vec3> = if draw.use_normal_texture {
        let (low, high) = textures
            .normal
            .sample_range(normal_uv, normal_d.0, normal_d.1, bias, precision);
        // The corners and the midpoints of the box: the shading is not monotonic in the
        // normal (a highlight's peak can lie inside the box), so its ends alone do not bound
        // it.
        let at = |c: usize, k: u32| match k {
            0 => low[c],
            1 => 0.5 * (low[c] + high[c]),
            _ => high[c],
        };
        (0..27)
            .map(|k| Vec3::new(at(0, k % 3), at(1, k / 3 % 3), at(2, k / 9)))
            .collect()
    } else {
        vec![normal]
    };
    // The maps' ends: roughness and metallic each at either end (the shading is monotonic in
    // neither jointly), the occlusion and emission at either end together.
    let map_ends: Vec<MapTexels> = if map_low == map_high {
        vec![maps]
    } else {
        let ends = [map_low, map_high];
        let mut corners = Vec::with_capacity(8);
        for k in 0..8 {
            let [mr, occlusion, emissive] = ends[k >> 2];
            let mut texels = MapTexels::from_samples([mr, occlusion, emissive]);
            texels.metallic_roughness.y = ends[k & 1][0].y;
            texels.metallic_roughness.z = ends[(k >> 1) & 1][0].z;
            corners.push(texels);
        }
        corners
    };
    // The albedo's ends together; under a tone curve each channel's end on its own too,
    // for the curves mix channels (PBR Neutral by the least and greatest, ACES by matrices),
    // so a channel's output is not monotonic in the others' inputs.
    let (a_low, a_high) = (albedo_low.truncate(), albedo_high.truncate());
    let albedo_ends: Vec<Vec3> = if frame.tone.curve == crate::renderer::ToneCurve::None {
        vec![a_low, a_high]
    } else {
        (0..8)
            .map(|k: u32| {
                Vec3::select(
                    glam::BVec3::new(k & 1 != 0, k & 2 != 0, k & 4 != 0),
                    a_high,
                    a_low,
                )
            })
            .collect()
    };
    let (mut low, mut high) = (nominal, nominal);
    for n in &normal_corners {
        for &a in &albedo_ends {
            for m in &map_ends {
                let c = fragment_color(frame, draw, f, *n, a, *m, faults);
                low = low.min(c);
                high = high.max(c);
            }
        }
    }
    Shaded {
        color: (nominal, low, high),
        alpha: (
            albedo_texel_alpha.0,
            albedo_low.w * alpha_factor(draw),
            albedo_high.w * alpha_factor(draw),
        ),
    }
}

/// mesh.frag's main, given what its two texture reads returned: the normal map's raw
/// [0, 1] texel and the albedo's linear colour.
fn fragment_color(
    frame: &FrameConstants,
    draw: &DrawConstants,
    f: &Fragment,
    normal_texel: Vec3,
    albedo_texel: Vec3,
    maps: MapTexels,
    faults: &Faults,
) -> Vec3 {
    let linear = linear_color(frame, draw, f, normal_texel, albedo_texel, maps, faults);
    frame.tone.apply(linear)
}

/// The colour as shaded, before exposure and tone curve.
fn linear_color(
    frame: &FrameConstants,
    draw: &DrawConstants,
    f: &Fragment,
    normal_texel: Vec3,
    albedo_texel: Vec3,
    maps: MapTexels,
    faults: &Faults,
) -> Vec3 {
    let method = frame.method;
    let lesson = matches!(method, METHOD_LESSON | METHOD_LESSON_MODEL_VIEW);
    let view_position = vec3(&f.at, 0);
    let mut face_normal = vec3(&f.dx, 0).cross(vec3(&f.dy, 0));
    let front_facing = f.front_facing == (draw.tangent_sign > 0.0);
    let side = if front_facing || lesson { 1.0 } else { -1.0 };
    let m_tbn_normal = vec3(&f.at, 13);
    let vertex_normal = side * m_tbn_normal.normalize();
    let mut n_shading = vertex_normal;
    face_normal = if face_normal.dot(face_normal) > 1e-30 {
        face_normal.normalize()
    } else {
        vertex_normal
    };
    // Towards the eye, as mesh.frag turns it (the side that is seen).
    if face_normal.dot(view_position) > 0.0 {
        face_normal = -face_normal;
    }
    let specular_color = draw.specular_color;
    let mut shininess = specular_color.w;
    let mut specular_scale = 1.0;
    let mut map_length = 1.0;
    if draw.use_normal_texture {
        let mut m_tbn = side * Mat3::from_cols(vec3(&f.at, 7), vec3(&f.at, 10), m_tbn_normal);
        if method == METHOD_DERIVATIVE {
            m_tbn = derivative_frame(
                vertex_normal,
                (vec3(&f.dx, 0), vec3(&f.dy, 0)),
                (Vec2::new(f.dx[5], -f.dx[6]), Vec2::new(f.dy[5], -f.dy[6])),
            );
        }
        let texel = if faults.srgb_normal_map {
            normal_texel
                .to_array()
                .map(crate::scene::srgb_decode)
                .into()
        } else {
            normal_texel
        };
        let mut n = texel * 2.0 - 1.0;
        if draw.two_channel {
            let zz = 1.0 - n.truncate().dot(n.truncate());
            n.z = if lesson {
                zz.sqrt()
            } else {
                zz.max(0.0).sqrt()
            };
        }
        n.y *= draw.normal_y_sign;
        if draw.toksvig && !lesson {
            let len = n.length().clamp(1e-4, 1.0);
            map_length = len;
            let ft = len / (len + shininess * (1.0 - len));
            specular_scale = (1.0 + ft * shininess) / (1.0 + shininess);
            shininess *= ft;
        }
        n.x *= draw.material_color.w;
        n.y *= draw.material_color.w;
        n_shading = (m_tbn * n).normalize();
    }
    let albedo = albedo_texel * draw.material_color.truncate();
    if draw.unlit {
        return albedo;
    }
    if let Some(pbr) = draw.pbr {
        let shading = super::pbr::Shading {
            n: n_shading,
            face_normal,
            view_position,
            map_length,
            lesson,
        };
        return super::pbr::pbr_color(
            frame,
            (pbr, draw.occlusion_strength, maps),
            albedo,
            &shading,
            faults,
        );
    }
    let mut color = frame.ambient * albedo;
    if method == METHOD_VERTEX {
        color += albedo * vec3(&f.at, 16) + specular_color.truncate() * vec3(&f.at, 19);
    } else {
        let view_dir = (-view_position).normalize();
        for light in &frame.lights {
            let (l, attenuation) = light_term(light, view_position, false);
            let radiance = light.radiance;
            let h = (l + view_dir).normalize();
            let above = if lesson {
                1.0
            } else {
                smoothstep(0.0, HORIZON_BAND, face_normal.dot(l))
            };
            let diffuse = n_shading.dot(l).max(0.0);
            let specular = if diffuse > 0.0 {
                specular_scale * n_shading.dot(h).max(0.0).powf(shininess)
            } else {
                0.0
            };
            color += above
                * (radiance.truncate() * attenuation)
                * (albedo * diffuse + specular_color.truncate() * specular);
        }
    }
    color
}

pub(super) fn smoothstep(edge0: f32, edge1: f32, x: f32) -> f32 {
    let t = ((x - edge0) / (edge1 - edge0)).clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

/// mesh.frag's derivativeFrame (Schüler 2013); `duv` are the v-up coordinates' derivatives.
fn derivative_frame(n: Vec3, (dp1, dp2): (Vec3, Vec3), (duv1, duv2): (Vec2, Vec2)) -> Mat3 {
    let dp2perp = dp2.cross(n);
    let dp1perp = n.cross(dp1);
    let t = dp2perp * duv1.x + dp1perp * duv2.x;
    let b = dp2perp * duv1.y + dp1perp * duv2.y;
    let orientation = if dp1.cross(dp2).dot(n) < 0.0 {
        -1.0
    } else {
        1.0
    };
    let scale = orientation * t.dot(t).max(b.dot(b)).max(1e-30).sqrt().recip();
    Mat3::from_cols(t * scale, b * scale, n)
}
