//! The mesh pipelines: descriptor set layouts (per frame, per material), the pipeline layout
//! (no push constants: a draw binds its record at a dynamic offset), one graphics pipeline per
//! (shader variant, sample count), each built on first use and kept, and the descriptor pool
//! every set comes from.

use std::{collections::HashMap, mem::offset_of};

use ash::vk;

use super::{
    context::Context,
    shader::{self, layout::VERTEX_INPUTS, VariantKey},
};
use crate::{
    error::{Result, VkResultExt},
    scene::Vertex,
};

/// Set 0, bound once per frame: the frame uniforms (lights) and the per-draw storage buffer.
pub const FRAME_SET: u32 = 0;
pub const FRAME_UNIFORM_BINDING: u32 = 0;
pub const DRAW_BUFFER_BINDING: u32 = 1;
/// Set 1, bound when the material changes: albedo sampler and texture, normal map and its
/// sampler.
pub const MATERIAL_SET: u32 = 1;
pub const ALBEDO_SAMPLER_BINDING: u32 = 0;
pub const ALBEDO_BINDING: u32 = 1;
pub const NORMAL_BINDING: u32 = 2;
pub const NORMAL_SAMPLER_BINDING: u32 = 3;
/// The PBR maps (metallic-roughness, occlusion, emissive): map `k`'s sampler at
/// `PBR_MAP_BINDING + 2k`, its image after it (mesh.frag).
pub const PBR_MAP_BINDING: u32 = 4;
/// Textures (and samplers) in a material set: albedo, normal map and the three PBR maps.
pub const MATERIAL_TEXTURES: u32 = 5;

/// Set 2, bound in frames lit by an environment: its sampler, its prefiltered specular cube,
/// the split-sum BRDF table and its irradiance cube (mesh.frag).
pub const ENVIRONMENT_SET: u32 = 2;
pub const ENVIRONMENT_SAMPLER_BINDING: u32 = 0;
pub const ENVIRONMENT_SPECULAR_BINDING: u32 = 1;
pub const ENVIRONMENT_BRDF_BINDING: u32 = 2;
pub const ENVIRONMENT_IRRADIANCE_BINDING: u32 = 3;
/// How many environments one renderer can hold at once; each takes one descriptor set.
pub const MAX_ENVIRONMENTS: u32 = 16;

/// How many materials one renderer can hold at once; each takes one descriptor set.
pub const MAX_MATERIALS: u32 = 256;
/// The most frame slots (frames in flight) a renderer can have; each takes one frame set.
pub const MAX_FRAME_SLOTS: u32 = 8;
/// Frame sets: one per frame slot, and one per slot of the ring `Renderer::record` writes.
const FRAME_SETS: u32 = 2 * MAX_FRAME_SLOTS;

/// The vertex attributes: location, format, offset in `Vertex`, and the format's byte size.
const VERTEX_ATTRIBUTES: [(u32, vk::Format, usize, u32); 5] = [
    (
        0,
        vk::Format::R32G32B32_SFLOAT,
        offset_of!(Vertex, position),
        12,
    ),
    (
        1,
        vk::Format::R32G32B32_SFLOAT,
        offset_of!(Vertex, normal),
        12,
    ),
    (2, vk::Format::R32G32_SFLOAT, offset_of!(Vertex, uv), 8),
    // Four components: the handedness sign lives in w (a 3-component format would read 1).
    (
        3,
        vk::Format::R32G32B32A32_SFLOAT,
        offset_of!(Vertex, tangent),
        16,
    ),
    (4, vk::Format::R32G32_SFLOAT, offset_of!(Vertex, uv1), 8),
];

// The shaders' inputs (measured by build.rs) must be what the attributes feed them, and the
// attributes must tile `Vertex` exactly.
const _: () = {
    let mut i = 0;
    let mut end = 0;
    while i < VERTEX_ATTRIBUTES.len() {
        assert!(VERTEX_ATTRIBUTES[i].0 as usize == i);
        assert!(VERTEX_ATTRIBUTES[i].3 == VERTEX_INPUTS[i].1);
        assert!(VERTEX_ATTRIBUTES[i].2 == end);
        end += VERTEX_ATTRIBUTES[i].3 as usize;
        i += 1;
    }
    assert!(end == size_of::<Vertex>());
};

/// What a pipeline is built for: its shader variant and the attachments it renders into.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct PipelineKey {
    /// The shader variant it runs.
    pub kind: VariantKey,
    pub samples: vk::SampleCountFlags,
    /// The first colour attachment's format (relief's target, or an engine's image).
    pub color_format: vk::Format,
    pub depth_format: vk::Format,
    pub pass: DepthPass,
}

/// Which pass of a frame a pipeline draws, and so its depth state.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum DepthPass {
    /// The depth pre-pass: the variant's vertex shader alone, depth LESS and written, no
    /// colour.
    Prepass,
    /// Shading after the pre-pass: depth EQUAL to the pre-pass's and not written, so that each
    /// pixel is shaded once, by its visible surface (a back face behind the front is not).
    AfterPrepass,
    /// Shading with no pre-pass: depth LESS and written (every fragment that passes at the
    /// time it is drawn is shaded). Kept to measure the pre-pass against.
    Single,
    /// Blended draws (glTF's BLEND): depth LESS, not written, the colour blended over the
    /// target premultiplied (ONE, ONE_MINUS_SRC_ALPHA).
    Blended,
    /// The environment behind the model: one triangle with no vertex input, before the
    /// meshes, depth neither tested nor written.
    Sky,
}

/// The graphics pipelines that draw meshes and the layouts and descriptor pool they share.
pub struct MeshPipeline {
    pipelines: HashMap<PipelineKey, vk::Pipeline>,
    aux_format: vk::Format,
    /// The driver's pipeline cache, started from the file on disk when there is one.
    cache: vk::PipelineCache,
    /// Whether a pipeline was built since the cache was made: only then is it worth saving.
    pub built_new: bool,
    /// The driver refused the cache data read from disk; the cache started empty.
    pub cache_refused: bool,
    pub layout: vk::PipelineLayout,
    pub frame_set_layout: vk::DescriptorSetLayout,
    pub material_set_layout: vk::DescriptorSetLayout,
    pub environment_set_layout: vk::DescriptorSetLayout,
    pub descriptor_pool: vk::DescriptorPool,
}

impl MeshPipeline {
    /// # Errors
    /// A failed layout or pool creation.
    /// `cache_data` is what an earlier run's cache held (checked by `pipeline_cache::load`),
    /// or empty.
    pub fn create(context: &Context, aux_format: vk::Format, cache_data: &[u8]) -> Result<Self> {
        let mut pipeline = MeshPipeline {
            pipelines: HashMap::new(),
            aux_format,
            cache: vk::PipelineCache::null(),
            built_new: false,
            cache_refused: false,
            layout: vk::PipelineLayout::null(),
            frame_set_layout: vk::DescriptorSetLayout::null(),
            material_set_layout: vk::DescriptorSetLayout::null(),
            environment_set_layout: vk::DescriptorSetLayout::null(),
            descriptor_pool: vk::DescriptorPool::null(),
        };
        match pipeline.build(context, cache_data) {
            Ok(()) => Ok(pipeline),
            Err(e) => {
                // SAFETY: nothing was submitted that uses these objects.
                unsafe { pipeline.destroy(context) };
                Err(e)
            }
        }
    }

    fn build(&mut self, context: &Context, cache_data: &[u8]) -> Result<()> {
        let device = &context.device;
        let cache_info = vk::PipelineCacheCreateInfo::default().initial_data(cache_data);
        // SAFETY: the device is live; the data passed the header checks of
        // `pipeline_cache::load` (or is empty), and the driver validates it further.
        self.cache = match unsafe { device.create_pipeline_cache(&cache_info, None) } {
            Ok(cache) => cache,
            // A driver that refuses data relief checked: start empty rather than fail.
            Err(_) if !cache_data.is_empty() => {
                self.cache_refused = true;
                let empty = vk::PipelineCacheCreateInfo::default();
                // SAFETY: as above, with no initial data.
                unsafe { device.create_pipeline_cache(&empty, None) }
                    .during("vkCreatePipelineCache")?
            }
            Err(e) => return Err(e).during("vkCreatePipelineCache"),
        };
        self.create_set_layouts(device)?;
        let set_layouts = [
            self.frame_set_layout,
            self.material_set_layout,
            self.environment_set_layout,
        ];
        // No push constants: each draw binds its record at its dynamic offset (mesh.vert).
        let layout_info = vk::PipelineLayoutCreateInfo::default().set_layouts(&set_layouts);
        // SAFETY: the set layouts are live.
        self.layout = unsafe { device.create_pipeline_layout(&layout_info, None) }
            .during("vkCreatePipelineLayout")?;
        let pool_sizes = [
            (vk::DescriptorType::STORAGE_BUFFER, FRAME_SETS),
            (vk::DescriptorType::STORAGE_BUFFER_DYNAMIC, FRAME_SETS),
            (
                vk::DescriptorType::SAMPLER,
                MATERIAL_TEXTURES * MAX_MATERIALS + MAX_ENVIRONMENTS,
            ),
            (
                vk::DescriptorType::SAMPLED_IMAGE,
                MATERIAL_TEXTURES * MAX_MATERIALS + 3 * MAX_ENVIRONMENTS,
            ),
        ]
        .map(|(ty, descriptor_count)| vk::DescriptorPoolSize {
            ty,
            descriptor_count,
        });
        let pool_info = vk::DescriptorPoolCreateInfo::default()
            .flags(vk::DescriptorPoolCreateFlags::FREE_DESCRIPTOR_SET)
            .max_sets(MAX_MATERIALS + FRAME_SETS + MAX_ENVIRONMENTS)
            .pool_sizes(&pool_sizes);
        // SAFETY: the device is live.
        self.descriptor_pool = unsafe { device.create_descriptor_pool(&pool_info, None) }
            .during("vkCreateDescriptorPool")?;
        Ok(())
    }

    /// The frame, material and environment set layouts (the bindings mesh.frag declares).
    fn create_set_layouts(&mut self, device: &ash::Device) -> Result<()> {
        let fragment = vk::ShaderStageFlags::FRAGMENT;
        let both = vk::ShaderStageFlags::VERTEX | fragment;
        let set_layout = |bindings: &[(u32, vk::DescriptorType, vk::ShaderStageFlags)]| {
            let bindings: Vec<_> = bindings
                .iter()
                .map(|&(binding, kind, stages)| {
                    vk::DescriptorSetLayoutBinding::default()
                        .binding(binding)
                        .descriptor_type(kind)
                        .descriptor_count(1)
                        .stage_flags(stages)
                })
                .collect();
            let info = vk::DescriptorSetLayoutCreateInfo::default().bindings(&bindings);
            // SAFETY: the device is live.
            unsafe { device.create_descriptor_set_layout(&info, None) }
                .during("vkCreateDescriptorSetLayout")
        };
        self.frame_set_layout = set_layout(&[
            (
                FRAME_UNIFORM_BINDING,
                vk::DescriptorType::STORAGE_BUFFER,
                both,
            ),
            (
                DRAW_BUFFER_BINDING,
                vk::DescriptorType::STORAGE_BUFFER_DYNAMIC,
                both,
            ),
        ])?;
        self.material_set_layout = set_layout(&[
            (
                ALBEDO_SAMPLER_BINDING,
                vk::DescriptorType::SAMPLER,
                fragment,
            ),
            (ALBEDO_BINDING, vk::DescriptorType::SAMPLED_IMAGE, fragment),
            (NORMAL_BINDING, vk::DescriptorType::SAMPLED_IMAGE, fragment),
            (
                NORMAL_SAMPLER_BINDING,
                vk::DescriptorType::SAMPLER,
                fragment,
            ),
            (PBR_MAP_BINDING, vk::DescriptorType::SAMPLER, fragment),
            (
                PBR_MAP_BINDING + 1,
                vk::DescriptorType::SAMPLED_IMAGE,
                fragment,
            ),
            (PBR_MAP_BINDING + 2, vk::DescriptorType::SAMPLER, fragment),
            (
                PBR_MAP_BINDING + 3,
                vk::DescriptorType::SAMPLED_IMAGE,
                fragment,
            ),
            (PBR_MAP_BINDING + 4, vk::DescriptorType::SAMPLER, fragment),
            (
                PBR_MAP_BINDING + 5,
                vk::DescriptorType::SAMPLED_IMAGE,
                fragment,
            ),
        ])?;
        self.environment_set_layout = set_layout(&[
            (
                ENVIRONMENT_SAMPLER_BINDING,
                vk::DescriptorType::SAMPLER,
                fragment,
            ),
            (
                ENVIRONMENT_SPECULAR_BINDING,
                vk::DescriptorType::SAMPLED_IMAGE,
                fragment,
            ),
            (
                ENVIRONMENT_BRDF_BINDING,
                vk::DescriptorType::SAMPLED_IMAGE,
                fragment,
            ),
            (
                ENVIRONMENT_IRRADIANCE_BINDING,
                vk::DescriptorType::SAMPLED_IMAGE,
                fragment,
            ),
        ])?;
        Ok(())
    }

    /// The pipeline for a key, built the first time it is asked for.
    ///
    /// # Errors
    /// A failed shader module or pipeline creation, or an unknown method code.
    pub fn get(&mut self, context: &Context, key: PipelineKey) -> Result<vk::Pipeline> {
        if let Some(&pipeline) = self.pipelines.get(&key) {
            return Ok(pipeline);
        }
        let color = key.color_format;
        let formats = match key.kind {
            VariantKey::Aux => vec![color, self.aux_format, self.aux_format],
            VariantKey::Method { .. } | VariantKey::UniformMethod | VariantKey::Sky { .. } => {
                vec![color]
            }
        };
        let variant = shader::find(key.kind)?;
        // Masked draws (the alpha variant without blending) in a multisampled frame.
        let masked = matches!(
            key.kind,
            VariantKey::Method {
                alpha_modes: true,
                ..
            }
        );
        let targets = Targets {
            color_formats: &formats,
            depth_format: key.depth_format,
            samples: key.samples,
            alpha_to_coverage: masked
                && key.pass == DepthPass::Single
                && key.samples != vk::SampleCountFlags::TYPE_1,
        };
        let built = build_variant(
            context,
            self.layout,
            self.cache,
            &targets,
            variant,
            key.pass,
        )?;
        context.set_name(built, variant.name);
        self.pipelines.insert(key, built);
        self.built_new = true;
        Ok(built)
    }

    /// What the driver's pipeline cache holds now, to save for the next run.
    ///
    /// # Errors
    /// A failed `vkGetPipelineCacheData`.
    pub fn cache_data(&self, context: &Context) -> Result<Vec<u8>> {
        // SAFETY: the cache is live; `&self` keeps pipeline creation (which writes the cache)
        // from running at the same time.
        unsafe { context.device.get_pipeline_cache_data(self.cache) }
            .during("vkGetPipelineCacheData")
    }

    /// Destroys the pipelines, layouts and pool (freeing every descriptor set).
    ///
    /// # Safety
    /// No submission that uses a pipeline or a descriptor set may be pending.
    pub unsafe fn destroy(self, context: &Context) {
        let device = &context.device;
        // SAFETY: the caller guarantees no pending work uses these objects; destroying a null
        // handle is a no-op.
        unsafe {
            for pipeline in self.pipelines.values() {
                device.destroy_pipeline(*pipeline, None);
            }
            device.destroy_descriptor_pool(self.descriptor_pool, None);
            device.destroy_pipeline_cache(self.cache, None);
            device.destroy_pipeline_layout(self.layout, None);
            device.destroy_descriptor_set_layout(self.frame_set_layout, None);
            device.destroy_descriptor_set_layout(self.material_set_layout, None);
            device.destroy_descriptor_set_layout(self.environment_set_layout, None);
        }
    }
}

/// What a pipeline renders into.
struct Targets<'a> {
    color_formats: &'a [vk::Format],
    depth_format: vk::Format,
    samples: vk::SampleCountFlags,
    /// glTF's MASK by alpha to coverage: the shader's alpha picks the samples covered, and
    /// no alpha is written (mesh.frag).
    alpha_to_coverage: bool,
}

fn build_variant(
    context: &Context,
    layout: vk::PipelineLayout,
    cache: vk::PipelineCache,
    targets: &Targets<'_>,
    variant: shader::Variant,
    pass: DepthPass,
) -> Result<vk::Pipeline> {
    let device = &context.device;
    let vertex_module = shader::create_shader_module(context, variant.name, variant.vertex)?;
    let fragment_module = match pass {
        DepthPass::Prepass => None,
        DepthPass::AfterPrepass | DepthPass::Single | DepthPass::Blended | DepthPass::Sky => {
            match shader::create_shader_module(context, variant.name, variant.fragment) {
                Ok(module) => Some(module),
                Err(e) => {
                    // SAFETY: the module is not used by any pipeline yet.
                    unsafe { device.destroy_shader_module(vertex_module, None) };
                    return Err(e);
                }
            }
        }
    };
    let result = build_pipeline(
        context,
        layout,
        cache,
        targets,
        (vertex_module, fragment_module),
        pass,
    );
    // SAFETY: pipeline creation has returned; modules are not needed after it.
    unsafe {
        device.destroy_shader_module(vertex_module, None);
        if let Some(fragment_module) = fragment_module {
            device.destroy_shader_module(fragment_module, None);
        }
    }
    result
}

fn build_pipeline(
    context: &Context,
    layout: vk::PipelineLayout,
    cache: vk::PipelineCache,
    targets: &Targets<'_>,
    (vertex_module, fragment_module): (vk::ShaderModule, Option<vk::ShaderModule>),
    pass: DepthPass,
) -> Result<vk::Pipeline> {
    let depth_only = pass == DepthPass::Prepass;
    let mut stages = vec![vk::PipelineShaderStageCreateInfo::default()
        .stage(vk::ShaderStageFlags::VERTEX)
        .module(vertex_module)
        .name(c"main")];
    if let Some(fragment_module) = fragment_module {
        stages.push(
            vk::PipelineShaderStageCreateInfo::default()
                .stage(vk::ShaderStageFlags::FRAGMENT)
                .module(fragment_module)
                .name(c"main"),
        );
    }
    let vertex_bindings = [vk::VertexInputBindingDescription {
        binding: 0,
        stride: size_of::<Vertex>() as u32,
        input_rate: vk::VertexInputRate::VERTEX,
    }];
    let vertex_attributes = VERTEX_ATTRIBUTES.map(|(location, format, offset, _)| {
        vk::VertexInputAttributeDescription {
            location,
            binding: 0,
            format,
            offset: offset as u32,
        }
    });
    let vertex_input = match pass {
        // The sky's triangle comes from gl_VertexIndex alone.
        DepthPass::Sky => vk::PipelineVertexInputStateCreateInfo::default(),
        _ => vk::PipelineVertexInputStateCreateInfo::default()
            .vertex_binding_descriptions(&vertex_bindings)
            .vertex_attribute_descriptions(&vertex_attributes),
    };
    let input_assembly = vk::PipelineInputAssemblyStateCreateInfo::default()
        .topology(vk::PrimitiveTopology::TRIANGLE_LIST);
    let viewport = vk::PipelineViewportStateCreateInfo::default()
        .viewport_count(1)
        .scissor_count(1);
    // The cull mode is dynamic (set per draw: closed meshes seen from outside lose their
    // inward faces, the rest draw double-sided); the front face is the shaders' convention.
    let rasterization = vk::PipelineRasterizationStateCreateInfo::default()
        .polygon_mode(vk::PolygonMode::FILL)
        .cull_mode(vk::CullModeFlags::NONE)
        .front_face(vk::FrontFace::COUNTER_CLOCKWISE)
        .line_width(1.0);
    let multisample = vk::PipelineMultisampleStateCreateInfo::default()
        .rasterization_samples(targets.samples)
        .alpha_to_coverage_enable(targets.alpha_to_coverage);
    // The pre-pass finds the nearest surface; the shading pass then shades only fragments
    // at exactly that depth (the same vertex shader computes the same positions), so a
    // hidden surface, a back face behind the front most of all, is never shaded.
    let depth = vk::PipelineDepthStencilStateCreateInfo::default()
        .depth_test_enable(true)
        .depth_write_enable(!matches!(
            pass,
            DepthPass::AfterPrepass | DepthPass::Blended | DepthPass::Sky
        ))
        .depth_compare_op(match pass {
            DepthPass::Prepass | DepthPass::Single | DepthPass::Blended => vk::CompareOp::LESS,
            DepthPass::AfterPrepass => vk::CompareOp::EQUAL,
            // Its depth test is also switched off when it is drawn (dynamic state).
            DepthPass::Sky => vk::CompareOp::ALWAYS,
        });
    let blend_attachments: Vec<_> = targets
        .color_formats
        .iter()
        .map(|_| {
            let attachment = vk::PipelineColorBlendAttachmentState::default().color_write_mask(
                match (depth_only, targets.alpha_to_coverage) {
                    (true, _) => vk::ColorComponentFlags::empty(),
                    // The alpha is the coverage; the target's own is kept.
                    (false, true) => {
                        vk::ColorComponentFlags::R
                            | vk::ColorComponentFlags::G
                            | vk::ColorComponentFlags::B
                    }
                    (false, false) => vk::ColorComponentFlags::RGBA,
                },
            );
            match pass {
                DepthPass::Blended => attachment
                    .blend_enable(true)
                    .src_color_blend_factor(vk::BlendFactor::ONE)
                    .dst_color_blend_factor(vk::BlendFactor::ONE_MINUS_SRC_ALPHA)
                    .color_blend_op(vk::BlendOp::ADD)
                    .src_alpha_blend_factor(vk::BlendFactor::ONE)
                    .dst_alpha_blend_factor(vk::BlendFactor::ONE_MINUS_SRC_ALPHA)
                    .alpha_blend_op(vk::BlendOp::ADD),
                _ => attachment,
            }
        })
        .collect();
    let blend = vk::PipelineColorBlendStateCreateInfo::default().attachments(&blend_attachments);
    // Culling is per draw (closed meshes seen from outside): dynamic state, core in 1.3.
    let dynamic_states = [
        vk::DynamicState::VIEWPORT,
        vk::DynamicState::SCISSOR,
        vk::DynamicState::CULL_MODE,
        // Off for a frame of one convex mesh (the renderer's draw calls).
        vk::DynamicState::DEPTH_TEST_ENABLE,
    ];
    let dynamic = vk::PipelineDynamicStateCreateInfo::default().dynamic_states(&dynamic_states);
    let mut rendering = vk::PipelineRenderingCreateInfo::default()
        .color_attachment_formats(targets.color_formats)
        .depth_attachment_format(targets.depth_format);
    let info = vk::GraphicsPipelineCreateInfo::default()
        .stages(&stages)
        .vertex_input_state(&vertex_input)
        .input_assembly_state(&input_assembly)
        .viewport_state(&viewport)
        .rasterization_state(&rasterization)
        .multisample_state(&multisample)
        .depth_stencil_state(&depth)
        .color_blend_state(&blend)
        .dynamic_state(&dynamic)
        .layout(layout)
        .push_next(&mut rendering);
    // SAFETY: every state struct referenced by info lives until the call returns.
    let pipelines = unsafe {
        context
            .device
            .create_graphics_pipelines(cache, &[info], None)
    }
    .map_err(|(_, result)| result)
    .during("vkCreateGraphicsPipelines")?;
    Ok(pipelines[0])
}
