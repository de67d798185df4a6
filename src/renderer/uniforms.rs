//! The blocks the shaders read: the frame's lights and one record per draw (each draw binds
//! its record at a dynamic offset), both storage buffers (mesh.vert says why). Their sizes are
//! asserted against what naga measured in the GLSL (build.rs), so a field added on one side
//! only fails the build.

use glam::{DMat3, DMat4, Vec3, Vec4};

use super::FrameDesc;
use crate::{
    gpu::shader::layout::{DRAW_UNIFORMS_SIZE, FRAME_UNIFORMS_SIZE},
    scene::{
        AlphaMode, LightKind, MaterialDesc, NormalChannels, NormalMips, NormalY, UvSet, MAX_LIGHTS,
    },
};

#[repr(C)]
#[derive(Clone, Copy, Default)]
struct LightUniform {
    /// View space; w = 0: direction towards the light, w = 1: position of a point light.
    position: [f32; 4],
    /// Colour times intensity; w = range (0: none).
    radiance: [f32; 4],
    /// A spot's cone: xyz its axis (view space) times the cone's scale, w the offset;
    /// (0, 0, 0, 1) for the rest.
    cone: [f32; 4],
}

#[repr(C)]
#[derive(Clone, Copy)]
pub(super) struct FrameUniforms {
    lights: [LightUniform; MAX_LIGHTS],
    ambient_color: [f32; 4],
    light_count: u32,
    shading_method: u32,
    /// tan(fov_y / 2) times the aspect ratio, and tan(fov_y / 2) (sky.frag's view rays).
    view_tangents: [f32; 2],
    /// The rows of the rotation from view space to the environment's panorama axes; row
    /// 0's w the environment's intensity (mesh.frag's `environmentAxes`).
    environment_axes: [[f32; 4]; 3],
}

#[repr(C)]
#[derive(Clone, Copy)]
pub(super) struct DrawUniforms {
    model_view_projection: [f32; 16],
    model_view: [f32; 16],
    normal_matrix: [f32; 16],
    material_color: [f32; 4],
    specular_color: [f32; 4],
    use_normal_texture: u32,
    tangent_sign: f32,
    normal_y_sign: f32,
    two_channel_normals: u32,
    toksvig: u32,
    uv_sets: u32,
    normal_scale: f32,
    unlit: u32,
    pbr_factors: [f32; 4],
    emissive: [f32; 4],
    /// Each texture's KHR_texture_transform rows (mesh.vert's `uvTransforms`).
    uv_transforms: [[f32; 4]; 10],
    /// x the alpha factor, y the cutoff, z 1 when masked, 2 when blended, w 1 when masked
    /// in a multisampled frame: alpha to coverage (mesh.vert's `alphaMode`).
    alpha_modes: [f32; 4],
}

const _: () = assert!(size_of::<FrameUniforms>() == FRAME_UNIFORMS_SIZE as usize);
const _: () = assert!(size_of::<DrawUniforms>() == DRAW_UNIFORMS_SIZE as usize);

fn rgb(c: Vec3, w: f32) -> [f32; 4] {
    Vec4::from((c, w)).to_array()
}

/// One light as the shaders read it. `position` is in view space, w = 0 for a direction
/// towards a directional light, w = 1 for a point or spot light's position; `radiance` is
/// colour times intensity, w the range (0: none); `cone` a spot's axis (the way it points,
/// view space) times the cone's scale, w its offset, so that the spot's factor is
/// clamp(dot(-L, cone.xyz) + cone.w, 0, 1)² (KHR_lights_punctual), and (0, 0, 0, 1) (a
/// factor of 1) for the other lights.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct ShaderLight {
    pub position: Vec4,
    pub radiance: Vec4,
    pub cone: Vec4,
}

/// Each light of the frame as the shaders read it. Shared with the CPU reference, which must
/// light exactly as the shaders are fed.
pub(crate) fn view_space_lights(frame: &FrameDesc) -> Vec<ShaderLight> {
    let view_f64 = shading_view(frame);
    let view = view_f64.as_mat4();
    let no_cone = Vec4::new(0.0, 0.0, 0.0, 1.0);
    let range_of = |range: f32| if range.is_finite() { range } else { 0.0 };
    frame
        .lights
        .iter()
        .map(|light| {
            let radiance = light.color * light.intensity;
            // In f64 like the model-view: a light far from the origin stays put.
            let at = |position: Vec3| {
                Vec4::from((
                    view_f64.transform_point3(position.as_dvec3()).as_vec3(),
                    1.0,
                ))
            };
            match light.kind {
                LightKind::Directional { direction } => ShaderLight {
                    position: Vec4::from((
                        view.transform_vector3(direction).normalize_or(Vec3::Z),
                        0.0,
                    )),
                    radiance: Vec4::from((radiance, 0.0)),
                    cone: no_cone,
                },
                LightKind::Point { position, range } => ShaderLight {
                    position: at(position),
                    radiance: Vec4::from((radiance, range_of(range))),
                    cone: no_cone,
                },
                LightKind::Spot {
                    position,
                    direction,
                    range,
                    inner_cone,
                    outer_cone,
                } => {
                    // KHR_lights_punctual: scale = 1 / max(0.001, cos inner - cos outer),
                    // offset = -cos outer · scale.
                    let scale = 1.0 / (inner_cone.cos() - outer_cone.cos()).max(0.001);
                    let axis = view.transform_vector3(direction).normalize_or(Vec3::NEG_Z);
                    ShaderLight {
                        position: at(position),
                        radiance: Vec4::from((radiance, range_of(range))),
                        cone: Vec4::from((axis * scale, -outer_cone.cos() * scale)),
                    }
                }
            }
        })
        .collect()
}

/// The view the shaders light in ("view space" in mesh.vert and mesh.frag): the camera's,
/// turned about the eye into the environment's panorama axes when the frame has one. Then
/// the directions the fragment stage looks up in the environment's cubes need no turning
/// per fragment (measured 8 % of a frame on lavapipe, three storage-buffer reads each);
/// lights and normals turn with it, and lighting is the same in any such frame.
pub(crate) fn shading_view(frame: &FrameDesc) -> DMat4 {
    let view = frame.camera.view_f64();
    match view_to_environment(frame) {
        None => view,
        Some(axes) => DMat4::from_mat3(axes) * view,
    }
}

/// The rotation from view space to the environment's panorama axes, if the frame has an
/// environment: back to world space (the view's rotation is orthonormal), then the
/// environment's own turn about +Y.
/// tan(fov_y / 2) times the aspect ratio, and tan(fov_y / 2): what sky.frag scales a
/// pixel's clip position by for its view ray.
pub(crate) fn view_tangents(frame: &FrameDesc) -> [f32; 2] {
    let tangent = (frame.camera.fov_y_degrees.to_radians() / 2.0).tan();
    let aspect = frame.width as f32 / frame.height.max(1) as f32;
    [tangent * aspect, tangent]
}

pub(crate) fn view_to_environment(frame: &FrameDesc) -> Option<DMat3> {
    frame.environment.map(|light| {
        let to_world = DMat3::from_mat4(frame.camera.view_f64()).transpose();
        DMat3::from_rotation_y(f64::from(light.rotation)) * to_world
    })
}

/// The rows of `view_to_environment` (the identity without an environment, whose rows no
/// shader reads), for sky.frag's view rays; row 0's w is the environment's intensity.
fn environment_axes(frame: &FrameDesc) -> [[f32; 4]; 3] {
    let axes = view_to_environment(frame)
        .unwrap_or(DMat3::IDENTITY)
        .as_mat3();
    let intensity = frame.environment.map_or(0.0, |e| e.intensity);
    let row = |i: usize, w: f32| Vec4::from((axes.row(i), w)).to_array();
    [row(0, intensity), row(1, 0.0), row(2, 0.0)]
}

impl FrameUniforms {
    /// The frame's lights in view space and its environment's axes. The caller has checked
    /// there are at most MAX_LIGHTS.
    pub(super) fn new(frame: &FrameDesc) -> FrameUniforms {
        let mut lights = [LightUniform::default(); MAX_LIGHTS];
        for (slot, light) in lights.iter_mut().zip(view_space_lights(frame)) {
            *slot = LightUniform {
                position: light.position.to_array(),
                radiance: light.radiance.to_array(),
                cone: light.cone.to_array(),
            };
        }
        FrameUniforms {
            lights,
            // w: the exposure's factor, which every variant multiplies the colour by. With an
            // environment the indirect light is its own: rgb carries its intensity.
            ambient_color: rgb(
                frame
                    .environment
                    .map_or(frame.ambient, |e| Vec3::splat(e.intensity)),
                frame.tone.scale(),
            ),
            light_count: frame.lights.len().min(MAX_LIGHTS) as u32,
            shading_method: frame.method.shader_code(),
            view_tangents: view_tangents(frame),
            environment_axes: environment_axes(frame),
        }
    }

    pub(super) fn as_bytes(&self) -> &[u8] {
        // SAFETY: repr(C), Copy, made only of f32/u32 with no padding (every field is 4-byte
        // aligned and the size is what naga measured for the std140 block), so all bytes are init.
        unsafe { std::slice::from_raw_parts((self as *const Self).cast::<u8>(), size_of::<Self>()) }
    }
}

impl DrawUniforms {
    /// `clip_from_world` (projection times view) and `shading_view` are the frame's, made
    /// once for all its draws, in f64; `model` the draw's.
    pub(super) fn new(
        frame: &FrameDesc,
        (clip_from_world, shading_view): (DMat4, DMat4),
        model: DMat4,
        material: &MaterialDesc,
    ) -> DrawUniforms {
        // Composed in f64: far from the origin, view and model translations are large and
        // cancel; in f32 the rounding of each (6e-8 relative: 0.006 at 10^5) would shake the
        // picture. The product, camera-relative, is small and exact enough in f32.
        let model_view = shading_view * model;
        DrawUniforms {
            model_view_projection: (clip_from_world * model).as_mat4().to_cols_array(),
            model_view: model_view.as_mat4().to_cols_array(),
            normal_matrix: model_view.inverse().transpose().as_mat4().to_cols_array(),
            material_color: rgb(Vec3::from(material.base_color), 1.0),
            specular_color: rgb(Vec3::from(material.specular), material.shininess),
            use_normal_texture: u32::from(frame.method.uses_normal_map()),
            // A mirroring model matrix reverses the tangent frame's handedness.
            tangent_sign: if model.determinant() < 0.0 { -1.0 } else { 1.0 },
            normal_y_sign: match material.normal_y {
                NormalY::Up => 1.0,
                NormalY::Down => -1.0,
            },
            two_channel_normals: u32::from(material.normal_channels == NormalChannels::Rg),
            toksvig: u32::from(material.normal_mips == NormalMips::Toksvig),
            uv_sets: u32::from(material.albedo_uv == UvSet::Second)
                | u32::from(material.normal_uv == UvSet::Second) << 1,
            normal_scale: material.normal_scale,
            unlit: u32::from(material.unlit),
            pbr_factors: material.pbr.map_or([0.0; 4], |p| {
                let maps = &material.pbr_maps;
                [
                    p.metallic,
                    p.roughness,
                    map_uv_sets(maps) as f32,
                    maps.occlusion_strength,
                ]
            }),
            emissive: material
                .pbr
                .map_or([0.0; 4], |p| rgb(Vec3::from(p.emissive), 0.0)),
            uv_transforms: uv_transform_rows(material),
            alpha_modes: match material.alpha {
                AlphaMode::Opaque => [material.base_alpha, 0.0, 0.0, 0.0],
                AlphaMode::Mask { cutoff } => {
                    let to_coverage = f32::from(u8::from(frame.samples > 1));
                    [material.base_alpha, cutoff, 1.0, to_coverage]
                }
                AlphaMode::Blend => [material.base_alpha, 0.0, 2.0, 0.0],
            },
        }
    }
}

/// The rows of each texture's transform, in the set's order (albedo, normal map, the PBR
/// maps), as mesh.vert reads them.
fn uv_transform_rows(material: &MaterialDesc) -> [[f32; 4]; 10] {
    let mut rows = [[0.0; 4]; 10];
    for (k, transform) in texture_transforms(material).iter().enumerate() {
        let [r0, r1] = transform.rows();
        rows[2 * k] = [r0[0], r0[1], r0[2], 0.0];
        rows[2 * k + 1] = [r1[0], r1[1], r1[2], 0.0];
    }
    rows
}

/// Each texture's transform in the set's order (the identity for a missing PBR map).
pub(crate) fn texture_transforms(material: &MaterialDesc) -> [crate::scene::UvTransform; 5] {
    let [mr, occlusion, emissive] = material
        .pbr_maps
        .slots()
        .map(|(map, _)| map.map_or_else(Default::default, |m| m.transform));
    [
        material.albedo_transform,
        material.normal_transform,
        mr,
        occlusion,
        emissive,
    ]
}

/// Bit k set: PBR map k (`PbrMaps::slots`) reads the second UV set (mesh.frag).
pub(crate) fn map_uv_sets(maps: &crate::scene::PbrMaps) -> u32 {
    maps.slots()
        .iter()
        .enumerate()
        .map(|(k, (map, _))| u32::from(map.is_some_and(|m| m.uv == UvSet::Second)) << k)
        .sum()
}

/// The bytes from one draw record to the next in the draw buffer: a record rounded up to the
/// device's alignment for a storage buffer's dynamic offset (each draw binds its record
/// at its own offset; mesh.vert's DRAW).
pub(super) fn draw_stride(limits: &ash::vk::PhysicalDeviceLimits) -> usize {
    let align = usize::try_from(limits.min_storage_buffer_offset_alignment)
        .unwrap_or(usize::MAX)
        .max(1);
    size_of::<DrawUniforms>().div_ceil(align) * align
}

/// The bytes of one draw record, as the storage buffer holds it.
pub(super) fn draw_bytes(draws: &[DrawUniforms]) -> &[u8] {
    // SAFETY: as for FrameUniforms: repr(C), Copy, no padding (size asserted to naga's std430
    // stride above), so every byte of the slice is initialised.
    unsafe { std::slice::from_raw_parts(draws.as_ptr().cast::<u8>(), size_of_val(draws)) }
}
