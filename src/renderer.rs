//! The renderer an engine or the CLI uses: owns the GPU context and every resource made on it,
//! uploads meshes and materials once, and renders frames into host memory.

use ash::vk;
use glam::{Mat4, Vec3, Vec4};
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
        pipeline::{self, MeshPipeline, PipelineKind},
        texture::{upload_texture, TextureDesc},
    },
    method::Method,
    scene::{
        Camera, Light, MaterialDesc, Mesh, NormalChannels, NormalMips, NormalY, Texels, Vertex,
    },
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

/// The uniform block of `shaders/mesh.vert` and `mesh.frag`, std140.
#[repr(C)]
#[derive(Clone, Copy)]
struct FrameUniforms {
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
    fn new(frame: &FrameDesc, material: &MaterialDesc) -> FrameUniforms {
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

    fn as_bytes(&self) -> &[u8] {
        // SAFETY: FrameUniforms is repr(C), Copy, and made only of f32/u32 with no padding
        // (its size is a multiple of 16 and every field is 4-byte aligned), so all bytes are init.
        unsafe { std::slice::from_raw_parts((self as *const Self).cast::<u8>(), size_of::<Self>()) }
    }
}

struct GpuMesh {
    vertices: Buffer,
    indices: Buffer,
    index_count: u32,
}

struct GpuMaterial {
    desc: MaterialDesc,
    albedo: Option<Image>,
    normal_map: Option<Image>,
    descriptor_set: vk::DescriptorSet,
}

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

    /// Uploads a mesh's vertices and indices to device memory (through a staging buffer).
    ///
    /// # Errors
    /// An empty mesh, an index out of range, or a failed allocation or submission.
    pub fn upload_mesh(&mut self, mesh: &Mesh) -> Result<MeshHandle> {
        if mesh.indices.is_empty() || mesh.indices.len() % 3 != 0 {
            return Err(Error::InvalidInput(format!(
                "a mesh needs a whole number of triangles; it has {} indices",
                mesh.indices.len()
            )));
        }
        if mesh
            .indices
            .iter()
            .any(|&i| i as usize >= mesh.vertices.len())
        {
            return Err(Error::InvalidInput("a mesh index is out of range".into()));
        }
        let index_count = u32::try_from(mesh.indices.len())
            .map_err(|_| Error::InvalidInput("a mesh has over 2^32 indices".into()))?;
        let vertex_bytes = vertex_bytes(&mesh.vertices);
        let index_bytes: Vec<u8> = mesh.indices.iter().flat_map(|i| i.to_le_bytes()).collect();
        let vertices = self.upload_buffer(
            "vertex buffer",
            vk::BufferUsageFlags::VERTEX_BUFFER,
            &vertex_bytes,
        )?;
        let indices = match self.upload_buffer(
            "index buffer",
            vk::BufferUsageFlags::INDEX_BUFFER,
            &index_bytes,
        ) {
            Ok(indices) => indices,
            Err(e) => {
                vertices.destroy(&mut self.context);
                return Err(e);
            }
        };
        self.meshes.push(Some(GpuMesh {
            vertices,
            indices,
            index_count,
        }));
        Ok(MeshHandle(self.meshes.len() - 1))
    }

    fn upload_buffer(
        &mut self,
        name: &str,
        usage: vk::BufferUsageFlags,
        bytes: &[u8],
    ) -> Result<Buffer> {
        let context = &mut self.context;
        let mut staging = Buffer::create(
            context,
            &BufferDesc {
                name: &format!("{name} staging"),
                size: bytes.len() as u64,
                usage: vk::BufferUsageFlags::TRANSFER_SRC,
                location: MemoryLocation::CpuToGpu,
            },
        )?;
        if let Some(mapped) = staging.mapped_mut() {
            mapped.copy_from_slice(bytes);
        }
        let buffer = Buffer::create(
            context,
            &BufferDesc {
                name,
                size: bytes.len() as u64,
                usage: usage | vk::BufferUsageFlags::TRANSFER_DST,
                location: MemoryLocation::GpuOnly,
            },
        );
        let buffer = match buffer {
            Ok(buffer) => buffer,
            Err(e) => {
                staging.destroy(context);
                return Err(e);
            }
        };
        let copied = self
            .commands
            .submit_and_wait(context, "buffer upload", |device, cmd| {
                let region = vk::BufferCopy {
                    src_offset: 0,
                    dst_offset: 0,
                    size: bytes.len() as u64,
                };
                // SAFETY: both buffers are live and at least `size` bytes long.
                unsafe { device.cmd_copy_buffer(cmd, staging.raw, buffer.raw, &[region]) };
                // Vertex input waits on the copy (queue submission order alone does not order memory).
                let to_vertex_input = vk::BufferMemoryBarrier2::default()
                    .buffer(buffer.raw)
                    .size(vk::WHOLE_SIZE)
                    .src_stage_mask(vk::PipelineStageFlags2::COPY)
                    .src_access_mask(vk::AccessFlags2::TRANSFER_WRITE)
                    .dst_stage_mask(vk::PipelineStageFlags2::VERTEX_INPUT)
                    .dst_access_mask(
                        vk::AccessFlags2::VERTEX_ATTRIBUTE_READ | vk::AccessFlags2::INDEX_READ,
                    )
                    .src_queue_family_index(vk::QUEUE_FAMILY_IGNORED)
                    .dst_queue_family_index(vk::QUEUE_FAMILY_IGNORED);
                crate::gpu::command::barrier(device, cmd, &[], &[to_vertex_input]);
            });
        staging.destroy(context);
        match copied {
            Ok(()) => Ok(buffer),
            Err(e) => {
                buffer.destroy(context);
                Err(e)
            }
        }
    }

    /// Decodes and uploads a material's textures (albedo as sRGB, normal map as UNORM, both
    /// with mip chains) and writes its descriptor set.
    ///
    /// # Errors
    /// A texture that is missing, undecodable or larger than the device allows, or a failed
    /// allocation or submission.
    pub fn upload_material(&mut self, desc: &MaterialDesc) -> Result<MaterialHandle> {
        let max_side = self.max_image_side();
        let albedo_pixels = desc
            .albedo
            .as_ref()
            .map(|t| t.decode(max_side))
            .transpose()?;
        // Normal maps keep 16 bits where they have them: 8 bits cannot hold 0 (128 is +0.0039).
        let normal_texels = desc
            .normal_map
            .as_ref()
            .map(|t| t.decode_texels(max_side))
            .transpose()?;
        let albedo = match albedo_pixels {
            Some(pixels) => {
                Some(self.upload_texels("albedo texture", &Texels::Rgba8(pixels), true, true)?)
            }
            None => None,
        };
        let normal_map = match &normal_texels {
            Some(texels) => match self.upload_texels(
                "normal map",
                texels,
                false,
                desc.normal_mips != NormalMips::Off,
            ) {
                Ok(image) => Some(image),
                Err(e) => {
                    albedo
                        .into_iter()
                        .for_each(|i| i.destroy(&mut self.context));
                    return Err(e);
                }
            },
            None => None,
        };
        let mut material = GpuMaterial {
            desc: desc.clone(),
            albedo,
            normal_map,
            descriptor_set: vk::DescriptorSet::null(),
        };
        match self.write_descriptor_set(&material) {
            Ok(set) => material.descriptor_set = set,
            Err(e) => {
                self.destroy_gpu_material(material);
                return Err(e);
            }
        }
        self.materials.push(Some(material));
        Ok(MaterialHandle(self.materials.len() - 1))
    }

    /// Uploads texels: 8-bit ones as sRGB (colour) or UNORM (data), 16-bit ones as UNORM.
    fn upload_texels(
        &mut self,
        name: &str,
        texels: &Texels,
        srgb: bool,
        mipmapped: bool,
    ) -> Result<Image> {
        let (width, height) = texels.dimensions();
        let format = match (texels, srgb) {
            (Texels::Rgba8(_), true) => vk::Format::R8G8B8A8_SRGB,
            (Texels::Rgba8(_), false) => vk::Format::R8G8B8A8_UNORM,
            (Texels::Rgba16(_), _) => vk::Format::R16G16B16A16_UNORM,
        };
        let bytes = texels.bytes();
        let desc = TextureDesc {
            name,
            width,
            height,
            format,
            mipmapped,
        };
        upload_texture(&mut self.context, &self.commands, &desc, &bytes)
    }

    fn write_descriptor_set(&self, material: &GpuMaterial) -> Result<vk::DescriptorSet> {
        let device = &self.context.device;
        let layouts = [self.pipeline.set_layout];
        let info = vk::DescriptorSetAllocateInfo::default()
            .descriptor_pool(self.pipeline.descriptor_pool)
            .set_layouts(&layouts);
        // SAFETY: pool and layout are live; the pool is only used through `&mut self`.
        let set =
            unsafe { device.allocate_descriptor_sets(&info) }.map_err(|result| match result {
                vk::Result::ERROR_OUT_OF_POOL_MEMORY | vk::Result::ERROR_FRAGMENTED_POOL => {
                    Error::Unsupported(format!(
                        "a renderer holds at most {} materials",
                        pipeline::MAX_MATERIALS
                    ))
                }
                result => Error::Vulkan {
                    op: "vkAllocateDescriptorSets",
                    result,
                },
            });
        let set = set?[0];
        let (Some(uniforms), Some(white), Some(flat_normal)) =
            (&self.uniforms, &self.white, &self.flat_normal)
        else {
            unreachable!("Renderer::new creates the default resources before any material");
        };
        let buffer_info = [vk::DescriptorBufferInfo {
            buffer: uniforms.raw,
            offset: 0,
            range: vk::WHOLE_SIZE,
        }];
        let sampler_info = [vk::DescriptorImageInfo::default().sampler(self.sampler)];
        let image_info = |image: &Image| {
            [vk::DescriptorImageInfo::default()
                .image_view(image.view)
                .image_layout(vk::ImageLayout::SHADER_READ_ONLY_OPTIMAL)]
        };
        let albedo_info = image_info(material.albedo.as_ref().unwrap_or(white));
        let normal_info = image_info(material.normal_map.as_ref().unwrap_or(flat_normal));
        let write = |binding, kind| {
            vk::WriteDescriptorSet::default()
                .dst_set(set)
                .dst_binding(binding)
                .descriptor_type(kind)
        };
        let writes = [
            write(
                pipeline::UNIFORM_BINDING,
                vk::DescriptorType::UNIFORM_BUFFER,
            )
            .buffer_info(&buffer_info),
            write(pipeline::SAMPLER_BINDING, vk::DescriptorType::SAMPLER).image_info(&sampler_info),
            write(pipeline::ALBEDO_BINDING, vk::DescriptorType::SAMPLED_IMAGE)
                .image_info(&albedo_info),
            write(pipeline::NORMAL_BINDING, vk::DescriptorType::SAMPLED_IMAGE)
                .image_info(&normal_info),
        ];
        // SAFETY: the set is freshly allocated and not in use by any command buffer.
        unsafe { device.update_descriptor_sets(&writes, &[]) };
        Ok(set)
    }

    /// Frees a mesh's buffers now rather than at drop.
    ///
    /// # Errors
    /// [`Error::InvalidHandle`] for a handle already destroyed.
    pub fn destroy_mesh(&mut self, handle: MeshHandle) -> Result<()> {
        let mesh = self
            .meshes
            .get_mut(handle.0)
            .and_then(Option::take)
            .ok_or(Error::InvalidHandle("mesh handle already destroyed"))?;
        mesh.vertices.destroy(&mut self.context);
        mesh.indices.destroy(&mut self.context);
        Ok(())
    }

    /// Frees a material's textures and descriptor set now rather than at drop.
    ///
    /// # Errors
    /// [`Error::InvalidHandle`] for a handle already destroyed.
    pub fn destroy_material(&mut self, handle: MaterialHandle) -> Result<()> {
        let material = self
            .materials
            .get_mut(handle.0)
            .and_then(Option::take)
            .ok_or(Error::InvalidHandle("material handle already destroyed"))?;
        self.destroy_gpu_material(material);
        Ok(())
    }

    fn destroy_gpu_material(&mut self, material: GpuMaterial) {
        if material.descriptor_set != vk::DescriptorSet::null() {
            // SAFETY: every frame's fence was waited on, so no command buffer uses the set.
            let freed = unsafe {
                self.context
                    .device
                    .free_descriptor_sets(self.pipeline.descriptor_pool, &[material.descriptor_set])
            };
            if let Err(e) = freed {
                self.context
                    .validation_log()
                    .push(format!("[relief] freeing a descriptor set: {e}"));
            }
        }
        for image in [material.albedo, material.normal_map].into_iter().flatten() {
            image.destroy(&mut self.context);
        }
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

fn vertex_bytes(vertices: &[Vertex]) -> Vec<u8> {
    let mut bytes = Vec::with_capacity(size_of_val(vertices));
    for v in vertices {
        for value in v
            .position
            .iter()
            .chain(&v.normal)
            .chain(&v.uv)
            .chain(&v.tangent)
        {
            bytes.extend_from_slice(&value.to_le_bytes());
        }
    }
    bytes
}

/// sRGB byte to linear float, per channel (alpha stays linear), so that clearing an sRGB
/// target with it stores the same byte back.
fn srgb_to_linear(color: [u8; 4]) -> [f32; 4] {
    let channel = |byte: u8| {
        let c = f32::from(byte) / 255.0;
        if c <= 0.04045 {
            c / 12.92
        } else {
            ((c + 0.055) / 1.055).powf(2.4)
        }
    };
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
            mesh.vertices.destroy(&mut self.context);
            mesh.indices.destroy(&mut self.context);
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
