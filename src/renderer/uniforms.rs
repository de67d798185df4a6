//! The uniform block the shaders read, filled per frame from the frame and the material.

use glam::{Vec3, Vec4};

use super::FrameDesc;
use crate::scene::{MaterialDesc, NormalChannels, NormalMips, NormalY};

#[repr(C)]
#[derive(Clone, Copy)]
pub(super) struct FrameUniforms {
    model_view_projection: [f32; 16],
    model_view: [f32; 16],
    normal_matrix: [f32; 16],
    light_direction: [f32; 4],
    light_color: [f32; 4],
    ambient_color: [f32; 4],
    material_color: [f32; 4],
    specular_color: [f32; 4],
    use_normal_texture: u32,
    tangent_sign: f32,
    normal_y_sign: f32,
    shading_method: u32,
    two_channel_normals: u32,
    toksvig: u32,
    padding: [u32; 2],
}

impl FrameUniforms {
    pub(super) fn new(frame: &FrameDesc, material: &MaterialDesc) -> FrameUniforms {
        let view = frame.camera.view();
        let aspect = frame.width as f32 / frame.height as f32;
        // Composed in f64: far from the origin, view and model translations are large and
        // cancel; in f32 the rounding of each (6e-8 relative: 0.006 at 10^5) would shake the
        // picture. The product, camera-relative, is small and exact enough in f32.
        let model_view_f64 = frame.camera.view_f64() * frame.model.as_dmat4();
        let model_view = model_view_f64.as_mat4();
        let light_view = view
            .transform_vector3(frame.light.direction)
            .normalize_or(Vec3::Z);
        let rgb = |c: [f32; 3], w: f32| Vec4::from((Vec3::from(c), w)).to_array();
        FrameUniforms {
            model_view_projection: (frame.camera.projection(aspect).as_dmat4() * model_view_f64)
                .as_mat4()
                .to_cols_array(),
            model_view: model_view.to_cols_array(),
            normal_matrix: model_view_f64
                .inverse()
                .transpose()
                .as_mat4()
                .to_cols_array(),
            light_direction: rgb(light_view.to_array(), 0.0),
            light_color: rgb(frame.light.color.to_array(), 0.0),
            ambient_color: rgb(frame.light.ambient.to_array(), 0.0),
            material_color: rgb(material.base_color, 1.0),
            specular_color: rgb(material.specular, material.shininess),
            use_normal_texture: u32::from(frame.method.uses_normal_map()),
            // A mirroring model matrix reverses the tangent frame's handedness.
            tangent_sign: if frame.model.determinant() < 0.0 {
                -1.0
            } else {
                1.0
            },
            normal_y_sign: match material.normal_y {
                NormalY::Up => 1.0,
                NormalY::Down => -1.0,
            },
            shading_method: frame.method.shader_code(),
            two_channel_normals: u32::from(material.normal_channels == NormalChannels::Rg),
            toksvig: u32::from(material.normal_mips == NormalMips::Toksvig),
            padding: [0; 2],
        }
    }

    pub(super) fn as_bytes(&self) -> &[u8] {
        // SAFETY: FrameUniforms is repr(C), Copy, and made only of f32/u32 with no padding
        // (its size is a multiple of 16 and every field is 4-byte aligned), so all bytes are init.
        unsafe { std::slice::from_raw_parts((self as *const Self).cast::<u8>(), size_of::<Self>()) }
    }
}
