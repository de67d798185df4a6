//! What only measurement needs of the renderer, kept off the engine's API: the measured
//! frame (float normal and position targets, for the study, the stability suite, the
//! conformance reference and bake), the device's precision limits the reference renderer
//! snaps to, the frame-path switches `relief bench --compare-*` turns, and a fault hook for
//! the tests of failed waits. All behind the `measure` feature, as the [`Measure`] trait:
//! `use relief::Measure;` brings them into scope.

use ash::vk;
use image::RgbaImage;

use super::{FrameColor, FrameDesc, Output, Renderer};
use crate::{
    error::{Error, Result},
    gpu::frame,
};

/// A frame with the float targets read back, for measuring shading accuracy.
#[derive(Clone, Debug)]
pub struct MeasuredFrame {
    pub color: RgbaImage,
    /// View-space shading normal per pixel (row-major, top row first); w = 1 where covered.
    pub normals: Vec<[f32; 4]>,
    /// Object-space position per pixel; w = 1 where covered.
    pub positions: Vec<[f32; 4]>,
    /// GPU time of the frame's clear and draws from timestamp queries, when the queue has them.
    pub gpu_ms: Option<f64>,
}

/// The renderer's measuring side. Every switch leaves the image as it is: each one only
/// changes how the frame is drawn or read, so that `relief bench` can time both ways.
pub trait Measure {
    /// Renders one frame with the float normal and position targets and reads all back.
    /// A frame of PBR materials is drawn twice: the targets by the measuring variant (whose
    /// shading normal is mesh.frag's same N), the colour and the GPU time by the frame's own
    /// PBR pipeline, as [`Renderer::render`] draws it.
    ///
    /// # Errors
    /// As [`Renderer::render`], and a device that cannot render to RGBA32F.
    fn render_measured(&mut self, frame: &FrameDesc) -> Result<MeasuredFrame>;

    /// The device's `subPixelPrecisionBits`: the fractional bits of framebuffer positions it
    /// rasterises with (what a reference renderer snaps to).
    fn sub_pixel_precision_bits(&self) -> u32;

    /// The device's `subTexelPrecisionBits` and `mipmapPrecisionBits`: the precision of its
    /// filter weights and of the blend between mip levels.
    fn texel_precision_bits(&self) -> (u32, u32);

    /// Whether the device uses the standard sample locations for multisampling (the
    /// positions a reference renderer samples at).
    fn standard_sample_locations(&self) -> bool;

    /// Draws every frame with the one pipeline whose shaders read the method from the
    /// `shadingMethod` uniform, instead of the pipeline compiled for the frame's method
    /// (off by default; `relief bench --compare-variants`).
    fn use_uniform_method_pipeline(&mut self, on: bool);

    /// Whether frames draw a depth pre-pass first, so that each pixel is shaded once, by its
    /// visible surface. Off by default (measured slower on lavapipe); `relief bench
    /// --compare-prepass`.
    fn use_depth_prepass(&mut self, on: bool);

    /// Whether back faces of closed, consistently wound meshes are culled when the camera is
    /// outside them (on by default): they are hidden behind the front faces there. Off,
    /// every mesh is drawn double-sided (`relief bench --compare-cull`).
    fn use_closed_mesh_culling(&mut self, on: bool);

    /// Whether a frame whose one draw is a whole convex mesh ([`crate::Mesh::is_convex`]),
    /// culled as above, into relief's own depth image, is drawn without the depth test (on
    /// by default): its outward faces cover each pixel once (`relief bench --compare-depth`).
    /// An engine's depth image ([`Renderer::record`]) is always tested.
    fn use_convex_without_depth(&mut self, on: bool);

    /// Whether a frame's draws are submitted nearest first where no two draws it would swap
    /// can meet at one depth (on by default; `relief bench --compare-draw-order`). Off, they
    /// go in the frame's order.
    fn use_front_to_back_draws(&mut self, on: bool);

    /// Whether an opaque draw of an open mesh (double-sided, not closed) goes as two draws,
    /// the faces turned towards the camera first, then the others (`relief bench
    /// --compare-fronts-first`): an inside hidden behind the outside then fails the depth
    /// test before it is shaded. Off by default (one draw culling nothing): measured on
    /// lavapipe, it saves 1-5 % at 1024² and costs up to 7 % at 512² with many small draws.
    fn use_fronts_first(&mut self, on: bool);

    /// Whether the host reads frames straight from their colour targets where the device
    /// allows it (on by default): on a CPU device the targets are then linear images in host
    /// memory, and the copy into a readback buffer is left out. Off, or on a GPU, every frame
    /// is copied (`relief bench --compare-readback`).
    fn read_targets_in_place(&mut self, on: bool);

    /// Whether frames of this size ([`Renderer::render`]'s sRGB colour) are read straight
    /// from their colour target, with no copy ([`Measure::read_targets_in_place`]).
    fn reads_in_place(&self, width: u32, height: u32) -> bool;

    /// Makes the next fence wait (of an upload or a frame) return `result` at once instead
    /// of waiting, as a driver may (`VK_ERROR_OUT_OF_HOST_MEMORY`, `VK_ERROR_DEVICE_LOST`):
    /// for testing what relief does when a wait fails while work is still pending.
    fn inject_wait_failure(&mut self, result: vk::Result);
}

impl Measure for Renderer {
    fn render_measured(&mut self, frame: &FrameDesc) -> Result<MeasuredFrame> {
        let pending = self.submit_frame(frame, Output::Measured)?;
        let read = self.wait_frame(pending)?;
        let FrameColor::Srgb8(color) = read.color else {
            return Err(Error::Internal("a measured frame in linear".into()));
        };
        let mut measured = MeasuredFrame {
            color,
            normals: read.normals,
            positions: read.positions,
            gpu_ms: read.gpu_ms,
        };
        let mut pbr = false;
        for draw in &frame.draws {
            pbr |= self.material(draw.material)?.desc.pbr.is_some();
        }
        if pbr {
            measured.color = self.render(frame)?;
            measured.gpu_ms = self.last_gpu_ms();
        }
        Ok(measured)
    }

    fn sub_pixel_precision_bits(&self) -> u32 {
        self.context.limits.sub_pixel_precision_bits
    }

    fn texel_precision_bits(&self) -> (u32, u32) {
        let limits = &self.context.limits;
        (
            limits.sub_texel_precision_bits,
            limits.mipmap_precision_bits,
        )
    }

    fn standard_sample_locations(&self) -> bool {
        self.context.limits.standard_sample_locations == vk::TRUE
    }

    fn use_uniform_method_pipeline(&mut self, on: bool) {
        self.uniform_method = on;
    }

    fn use_depth_prepass(&mut self, on: bool) {
        self.depth_prepass = on;
    }

    fn use_closed_mesh_culling(&mut self, on: bool) {
        self.cull_closed = on;
    }

    fn use_convex_without_depth(&mut self, on: bool) {
        self.convex_without_depth = on;
    }

    fn use_fronts_first(&mut self, on: bool) {
        self.fronts_first = on;
    }

    fn use_front_to_back_draws(&mut self, on: bool) {
        self.front_to_back = on;
    }

    fn read_targets_in_place(&mut self, on: bool) {
        self.read_in_place = on;
    }

    fn reads_in_place(&self, width: u32, height: u32) -> bool {
        self.read_in_place
            && self
                .context
                .reads_targets_in_place(frame::COLOR_FORMAT, width, height)
    }

    fn inject_wait_failure(&mut self, result: vk::Result) {
        self.context.inject_wait_failure(result);
    }
}
