//! The renderer an engine or the CLI uses: owns the GPU context and every resource made on it,
//! uploads meshes and materials once, and renders frames into host memory.

use ash::vk;
use glam::Mat4;
use gpu_allocator::MemoryLocation;
use image::RgbaImage;

use crate::{
    error::{Error, Result, VkResultExt},
    gpu::{
        buffer::{Buffer, BufferDesc},
        command::Commands,
        context::{Context, ContextDesc, DeviceInfo, ValidationLog},
        frame::{self, DrawCall, RenderTarget},
        image::{create_sampler, Image},
        pipeline::{MeshPipeline, PipelineKind},
    },
    method::Method,
    scene::{srgb_decode, Camera, Light, MaterialDesc, Mesh, Texels},
};

/// A frame with the float targets read back, for measuring shading accuracy.
#[derive(Clone, Debug)]
pub struct MeasuredFrame {
    pub color: RgbaImage,
    /// View-space shading normal per pixel (row-major, top row first); w = 1 where covered.
    pub normals: Vec<[f32; 4]>,
    /// Object-space position per pixel; w = 1 where covered.
    pub positions: Vec<[f32; 4]>,
    /// GPU time of the frame's clear and draw from timestamp queries, when the queue has them.
    pub gpu_ms: Option<f64>,
}

pub use crate::gpu::context::DeviceSelector;

/// Creation parameters for a [`Renderer`].
pub type RendererDesc = ContextDesc;

/// A mesh uploaded to the renderer.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct MeshHandle(usize);

/// A material uploaded to the renderer.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct MaterialHandle(usize);

/// What one frame shows and how big it is.
#[derive(Clone, Copy, Debug)]
pub struct FrameDesc {
    pub width: u32,
    pub height: u32,
    /// Background, as sRGB bytes (what the PNG will hold where nothing is drawn).
    pub background: [u8; 4],
    pub camera: Camera,
    pub light: Light,
    /// Object to world.
    pub model: Mat4,
    /// Where the shading normal comes from. `Tangent` (the default) is the lesson's method;
    /// `Fragment` is the lesson's `useNormalTexture = 0`.
    pub method: Method,
    /// The mesh and material to draw; `None` renders only the background.
    pub draw: Option<(MeshHandle, MaterialHandle)>,
}

impl FrameDesc {
    /// A frame of the given size with the default light, camera framing `mesh`, normal map on.
    pub fn framing(mesh: &Mesh, width: u32, height: u32) -> FrameDesc {
        let (min, max) = mesh.bounds();
        FrameDesc {
            width,
            height,
            background: [24, 26, 31, 255],
            camera: Camera::framing(min, max, crate::scene::DEFAULT_VIEW_DIRECTION),
            light: Light::default(),
            model: Mat4::IDENTITY,
            method: Method::default(),
            draw: None,
        }
    }
}

mod resources;
mod uniforms;

use resources::{GpuMaterial, GpuMesh};
use uniforms::FrameUniforms;

/// Renders meshes offscreen and reads the frames back.
///
/// Resources live in the renderer and are addressed by handles, so that nothing can outlive
/// the device: dropping the renderer destroys them all, then the device.
pub struct Renderer {
    context: Context,
    commands: Commands,
    pipeline: MeshPipeline,
    sampler: vk::Sampler,
    // The three below are `None` only while `Renderer::new` runs (so that Drop can clean up
    // after a failure midway); every other method may rely on them.
    uniforms: Option<Buffer>,
    white: Option<Image>,
    flat_normal: Option<Image>,
    target: Option<RenderTarget>,
    depth_format: vk::Format,
    /// Two timestamp queries around each frame's rendering; null when the queue has none.
    timestamps: vk::QueryPool,
    last_gpu_ms: Option<f64>,
    /// Draw with the one pipeline that reads the method from a uniform (for measurement).
    uniform_method: bool,
    meshes: Vec<Option<GpuMesh>>,
    materials: Vec<Option<GpuMaterial>>,
}

fn pick_depth_format(context: &Context) -> Result<vk::Format> {
    frame::DEPTH_FORMATS
        .into_iter()
        .find(|&format| {
            // SAFETY: a plain query on the live instance's physical device.
            let properties = unsafe {
                context
                    .instance()
                    .get_physical_device_format_properties(context.physical_device, format)
            };
            properties
                .optimal_tiling_features
                .contains(vk::FormatFeatureFlags::DEPTH_STENCIL_ATTACHMENT)
        })
        .ok_or_else(|| Error::Unsupported("the device supports no depth format".into()))
}

impl Renderer {
    /// Creates the device, the pipeline and the default textures.
    ///
    /// # Errors
    /// No loader, no (matching) device, a missing validation layer, or a failed Vulkan call.
    pub fn new(desc: &RendererDesc) -> Result<Self> {
        let context = Context::new(desc)?;
        let depth_format = pick_depth_format(&context)?;
        let commands = Commands::create(&context)?;
        let pipeline = match MeshPipeline::create(&context, frame::COLOR_FORMAT, depth_format) {
            Ok(pipeline) => pipeline,
            Err(e) => {
                commands.destroy(&context);
                return Err(e);
            }
        };
        // From here on, a failure returns early and Drop destroys whatever exists.
        let mut renderer = Renderer {
            context,
            commands,
            pipeline,
            sampler: vk::Sampler::null(),
            uniforms: None,
            white: None,
            flat_normal: None,
            target: None,
            depth_format,
            timestamps: vk::QueryPool::null(),
            last_gpu_ms: None,
            uniform_method: false,
            meshes: Vec::new(),
            materials: Vec::new(),
        };
        renderer.sampler = create_sampler(&renderer.context)?;
        if renderer.context.timestamp_valid_bits > 0 {
            let info = vk::QueryPoolCreateInfo::default()
                .query_type(vk::QueryType::TIMESTAMP)
                .query_count(2);
            // SAFETY: the device is live.
            renderer.timestamps = unsafe { renderer.context.device.create_query_pool(&info, None) }
                .during("vkCreateQueryPool")?;
        }
        renderer.uniforms = Some(Buffer::create(
            &mut renderer.context,
            &BufferDesc {
                name: "frame uniforms",
                size: size_of::<FrameUniforms>() as u64,
                usage: vk::BufferUsageFlags::UNIFORM_BUFFER,
                location: MemoryLocation::CpuToGpu,
            },
        )?);
        let white = RgbaImage::from_pixel(1, 1, image::Rgba([255; 4]));
        renderer.white =
            Some(renderer.upload_texels("white albedo", &Texels::Rgba8(white), true, false)?);
        let flat = RgbaImage::from_pixel(1, 1, image::Rgba([128, 128, 255, 255]));
        renderer.flat_normal =
            Some(renderer.upload_texels("flat normal map", &Texels::Rgba8(flat), false, false)?);
        Ok(renderer)
    }

    /// The device the renderer runs on.
    pub fn device_info(&self) -> &DeviceInfo {
        self.context.device_info()
    }

    /// The validation layer's warnings and errors. The log is shared: keep it to read the
    /// messages the layer gives while the renderer is dropped (leaked objects).
    pub fn validation_log(&self) -> std::sync::Arc<ValidationLog> {
        self.context.validation_log()
    }

    /// The largest frame or texture side the device takes.
    pub fn max_image_side(&self) -> u32 {
        self.context
            .limits
            .max_image_dimension2_d
            .min(self.context.limits.max_framebuffer_width)
            .min(self.context.limits.max_framebuffer_height)
    }

    /// Renders one frame and reads it back: RGBA8, sRGB-encoded, top row first.
    ///
    /// # Errors
    /// A size of zero or over the device limit, an invalid camera, a destroyed handle, or a
    /// failed submission.
    pub fn render(&mut self, frame: &FrameDesc) -> Result<RgbaImage> {
        self.render_frame(frame, false)?;
        let target = self.target.as_ref().expect("render_frame made the target");
        read_color(&target.color.readback, frame.width, frame.height)
    }

    /// Renders one frame with the float normal and position targets and reads all back.
    ///
    /// # Errors
    /// As [`Renderer::render`].
    pub fn render_measured(&mut self, frame: &FrameDesc) -> Result<MeasuredFrame> {
        self.render_frame(frame, true)?;
        let target = self.target.as_ref().expect("render_frame made the target");
        let color = read_color(&target.color.readback, frame.width, frame.height)?;
        let [normals, positions] = target
            .aux
            .as_ref()
            .expect("made with the float targets")
            .each_ref()
            .map(|aux| read_floats(&aux.readback));
        Ok(MeasuredFrame {
            color,
            normals: normals?,
            positions: positions?,
            gpu_ms: self.last_gpu_ms,
        })
    }

    /// Draws every frame with the one pipeline whose shaders read the method from the
    /// `shadingMethod` uniform, instead of the pipeline compiled for the frame's method: the
    /// same image, for measuring what the uniform costs (`relief bench --compare-variants`).
    pub fn use_uniform_method_pipeline(&mut self, on: bool) {
        self.uniform_method = on;
    }

    /// GPU time of the last frame's clear and draw, from timestamp queries.
    pub fn last_gpu_ms(&self) -> Option<f64> {
        self.last_gpu_ms
    }

    fn render_frame(&mut self, frame: &FrameDesc, with_aux: bool) -> Result<()> {
        let (width, height) = (frame.width, frame.height);
        let max = self.max_image_side();
        if width == 0 || height == 0 || width > max || height > max {
            return Err(Error::InvalidSize {
                width,
                height,
                reason: format!("each side must be 1..={max} on {}", self.context.info.name),
            });
        }
        frame.camera.validate()?;
        let draw = match frame.draw {
            Some((mesh, material)) => {
                let mesh = self
                    .meshes
                    .get(mesh.0)
                    .and_then(Option::as_ref)
                    .ok_or(Error::InvalidHandle("mesh handle destroyed or foreign"))?;
                let material = self
                    .materials
                    .get(material.0)
                    .and_then(Option::as_ref)
                    .ok_or(Error::InvalidHandle("material handle destroyed or foreign"))?;
                Some((mesh, material))
            }
            None => None,
        };
        let default_material = MaterialDesc::default();
        let material_desc = draw.map(|(_, m)| &m.desc).unwrap_or(&default_material);
        let uniforms = FrameUniforms::new(frame, material_desc);
        let needs_target = self.target.as_ref().is_none_or(|t| {
            t.width() != width || t.height() != height || t.aux.is_some() != with_aux
        });
        if needs_target {
            if let Some(old) = self.target.take() {
                old.destroy(&mut self.context);
            }
            self.target = Some(RenderTarget::create(
                &mut self.context,
                width,
                height,
                self.depth_format,
                with_aux,
            )?);
        }
        let target = self.target.as_ref().expect("created above");
        // The previous frame's fence was waited on, so the GPU no longer reads the uniforms.
        if let Some(mapped) = self.uniforms.as_mut().and_then(Buffer::mapped_mut) {
            mapped.copy_from_slice(uniforms.as_bytes());
        }
        let kind = if with_aux {
            PipelineKind::Aux
        } else if self.uniform_method {
            PipelineKind::UniformMethod
        } else {
            PipelineKind::Method(frame.method.shader_code())
        };
        let pipeline = self.pipeline.get(&self.context, kind, frame::AUX_FORMAT)?;
        let draw_call = draw.map(|(mesh, material)| DrawCall {
            pipeline,
            layout: self.pipeline.layout,
            descriptor_set: material.descriptor_set,
            vertex_buffer: mesh.vertices.raw,
            index_buffer: mesh.indices.raw,
            index_count: mesh.index_count,
        });
        let clear = srgb_to_linear(frame.background);
        let timestamps = (self.timestamps != vk::QueryPool::null()).then_some(self.timestamps);
        self.commands
            .submit_and_wait(&self.context, "rendering a frame", |device, cmd| {
                frame::record_frame(device, cmd, target, clear, draw_call.as_ref(), timestamps);
            })?;
        self.last_gpu_ms = match timestamps {
            Some(pool) => {
                let mut ticks = [0u64; 2];
                // SAFETY: both queries were written by the submission just waited on.
                unsafe {
                    self.context.device.get_query_pool_results(
                        pool,
                        0,
                        &mut ticks,
                        vk::QueryResultFlags::TYPE_64,
                    )
                }
                .during("vkGetQueryPoolResults")?;
                let mask = if self.context.timestamp_valid_bits >= 64 {
                    u64::MAX
                } else {
                    (1u64 << self.context.timestamp_valid_bits) - 1
                };
                let elapsed = (ticks[1] & mask).wrapping_sub(ticks[0] & mask) & mask;
                Some(elapsed as f64 * f64::from(self.context.limits.timestamp_period) * 1e-6)
            }
            None => None,
        };
        Ok(())
    }
}

fn read_color(readback: &Buffer, width: u32, height: u32) -> Result<RgbaImage> {
    let bytes = readback
        .mapped()
        .ok_or_else(|| Error::Unsupported("readback memory is not host-visible".into()))?;
    RgbaImage::from_raw(width, height, bytes.to_vec())
        .ok_or_else(|| Error::Unsupported("readback buffer has the wrong size".into()))
}

fn read_floats(readback: &Buffer) -> Result<Vec<[f32; 4]>> {
    let bytes = readback
        .mapped()
        .ok_or_else(|| Error::Unsupported("readback memory is not host-visible".into()))?;
    Ok(bytes
        .chunks_exact(16)
        .map(|texel| {
            let f =
                |i: usize| f32::from_le_bytes([texel[i], texel[i + 1], texel[i + 2], texel[i + 3]]);
            [f(0), f(4), f(8), f(12)]
        })
        .collect())
}

/// sRGB byte to linear float, per channel (alpha stays linear), so that clearing an sRGB
/// target with it stores the same byte back.
fn srgb_to_linear(color: [u8; 4]) -> [f32; 4] {
    let channel = |byte: u8| srgb_decode(f32::from(byte) / 255.0);
    [
        channel(color[0]),
        channel(color[1]),
        channel(color[2]),
        f32::from(color[3]) / 255.0,
    ]
}

impl Drop for Renderer {
    /// Frees every resource made on the device, then the context's own Drop tears the device
    /// down (see `Context`'s teardown order).
    fn drop(&mut self) {
        // Every submission was waited on by `submit_and_wait`, so the GPU is idle here.
        for mesh in std::mem::take(&mut self.meshes).into_iter().flatten() {
            mesh.destroy(&mut self.context);
        }
        for material in std::mem::take(&mut self.materials).into_iter().flatten() {
            self.destroy_gpu_material(material);
        }
        if let Some(target) = self.target.take() {
            target.destroy(&mut self.context);
        }
        if let Some(uniforms) = self.uniforms.take() {
            uniforms.destroy(&mut self.context);
        }
        for image in [self.white.take(), self.flat_normal.take()]
            .into_iter()
            .flatten()
        {
            image.destroy(&mut self.context);
        }
        // SAFETY: no material's descriptor set refers to the sampler any more, no submission
        // uses the query pool; destroying a null handle is a no-op.
        unsafe {
            self.context.device.destroy_sampler(self.sampler, None);
            self.context
                .device
                .destroy_query_pool(self.timestamps, None);
        }
        self.pipeline.destroy(&self.context);
        self.commands.destroy(&self.context);
    }
}
