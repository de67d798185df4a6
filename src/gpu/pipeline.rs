//! The mesh pipeline: descriptor set layout, pipeline layout and graphics pipeline, built once
//! per renderer for its colour and depth formats, and the descriptor pool material sets come from.

use std::mem::offset_of;

use ash::vk;

use super::{context::Context, shader};
use crate::{
    error::{Result, VkResultExt},
    scene::Vertex,
};

pub const UNIFORM_BINDING: u32 = 0;
pub const SAMPLER_BINDING: u32 = 1;
pub const ALBEDO_BINDING: u32 = 2;
pub const NORMAL_BINDING: u32 = 3;

/// How many materials one renderer can hold at once; each takes one descriptor set.
pub const MAX_MATERIALS: u32 = 256;

/// Which shader variant a pipeline runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PipelineKind {
    /// The shading method (`Method::shader_code`) compiled in as a constant: what frames use.
    Method(u32),
    /// The method read from the `shadingMethod` uniform, one pipeline for all methods: kept
    /// to measure against (`relief bench --compare-variants`).
    UniformMethod,
    /// The uniform-method variant that also writes the float normal and position targets.
    Aux,
}

/// The graphics pipelines that draw meshes, each built on first use and kept, and the
/// layouts and descriptor pool they share.
pub struct MeshPipeline {
    /// Indexed by shader code (`Method::shader_code`). Null until first used.
    methods: [vk::Pipeline; 6],
    uniform_method: vk::Pipeline,
    aux: vk::Pipeline,
    color_format: vk::Format,
    depth_format: vk::Format,
    pub layout: vk::PipelineLayout,
    pub set_layout: vk::DescriptorSetLayout,
    pub descriptor_pool: vk::DescriptorPool,
}

fn vertex_attribute(
    location: u32,
    format: vk::Format,
    offset: usize,
) -> vk::VertexInputAttributeDescription {
    vk::VertexInputAttributeDescription {
        location,
        binding: 0,
        format,
        offset: offset as u32,
    }
}

impl MeshPipeline {
    /// # Errors
    /// A failed layout, pool, shader module or pipeline creation.
    pub fn create(
        context: &Context,
        color_format: vk::Format,
        depth_format: vk::Format,
    ) -> Result<Self> {
        let mut pipeline = MeshPipeline {
            methods: [vk::Pipeline::null(); 6],
            uniform_method: vk::Pipeline::null(),
            aux: vk::Pipeline::null(),
            color_format,
            depth_format,
            layout: vk::PipelineLayout::null(),
            set_layout: vk::DescriptorSetLayout::null(),
            descriptor_pool: vk::DescriptorPool::null(),
        };
        match pipeline.build(context) {
            Ok(()) => Ok(pipeline),
            Err(e) => {
                pipeline.destroy(context);
                Err(e)
            }
        }
    }

    fn build(&mut self, context: &Context) -> Result<()> {
        let device = &context.device;
        let fragment = vk::ShaderStageFlags::FRAGMENT;
        let bindings = [
            (
                UNIFORM_BINDING,
                vk::DescriptorType::UNIFORM_BUFFER,
                vk::ShaderStageFlags::VERTEX | fragment,
            ),
            (SAMPLER_BINDING, vk::DescriptorType::SAMPLER, fragment),
            (ALBEDO_BINDING, vk::DescriptorType::SAMPLED_IMAGE, fragment),
            (NORMAL_BINDING, vk::DescriptorType::SAMPLED_IMAGE, fragment),
        ]
        .map(|(binding, kind, stages)| {
            vk::DescriptorSetLayoutBinding::default()
                .binding(binding)
                .descriptor_type(kind)
                .descriptor_count(1)
                .stage_flags(stages)
        });
        let set_info = vk::DescriptorSetLayoutCreateInfo::default().bindings(&bindings);
        // SAFETY: the device is live.
        self.set_layout = unsafe { device.create_descriptor_set_layout(&set_info, None) }
            .during("vkCreateDescriptorSetLayout")?;
        let set_layouts = [self.set_layout];
        let layout_info = vk::PipelineLayoutCreateInfo::default().set_layouts(&set_layouts);
        // SAFETY: the set layout is live.
        self.layout = unsafe { device.create_pipeline_layout(&layout_info, None) }
            .during("vkCreatePipelineLayout")?;
        let pool_sizes = [
            (vk::DescriptorType::UNIFORM_BUFFER, 1),
            (vk::DescriptorType::SAMPLER, 1),
            (vk::DescriptorType::SAMPLED_IMAGE, 2),
        ]
        .map(|(ty, per_set)| vk::DescriptorPoolSize {
            ty,
            descriptor_count: per_set * MAX_MATERIALS,
        });
        let pool_info = vk::DescriptorPoolCreateInfo::default()
            .flags(vk::DescriptorPoolCreateFlags::FREE_DESCRIPTOR_SET)
            .max_sets(MAX_MATERIALS)
            .pool_sizes(&pool_sizes);
        // SAFETY: the device is live.
        self.descriptor_pool = unsafe { device.create_descriptor_pool(&pool_info, None) }
            .during("vkCreateDescriptorPool")?;

        Ok(())
    }

    /// The pipeline of a kind, built the first time it is asked for.
    ///
    /// # Errors
    /// A failed shader module or pipeline creation, or an unknown method code.
    pub fn get(
        &mut self,
        context: &Context,
        kind: PipelineKind,
        aux_format: vk::Format,
    ) -> Result<vk::Pipeline> {
        let color = self.color_format;
        let (slot, variant, formats): (&mut vk::Pipeline, _, Vec<vk::Format>) = match kind {
            PipelineKind::Method(code) => {
                let variant = shader::for_method(code).ok_or_else(|| {
                    crate::Error::Unsupported(format!("no shader for method code {code}"))
                })?;
                let slot = &mut self.methods[code as usize];
                (slot, variant, vec![color])
            }
            PipelineKind::UniformMethod => {
                (&mut self.uniform_method, shader::MESH_UNIFORM, vec![color])
            }
            PipelineKind::Aux => (
                &mut self.aux,
                shader::MESH_AUX,
                vec![color, aux_format, aux_format],
            ),
        };
        if *slot == vk::Pipeline::null() {
            let built = build_variant(context, self.layout, self.depth_format, variant, &formats)?;
            context.set_name(built, variant.name);
            *slot = built;
        }
        Ok(*slot)
    }

    /// Destroys the pipeline, layouts and pool (freeing every material set). The GPU must be idle.
    pub fn destroy(&self, context: &Context) {
        let device = &context.device;
        // SAFETY: no pending work uses these objects; destroying a null handle is a no-op.
        unsafe {
            for pipeline in self.methods.iter().chain([&self.uniform_method, &self.aux]) {
                device.destroy_pipeline(*pipeline, None);
            }
            device.destroy_descriptor_pool(self.descriptor_pool, None);
            device.destroy_pipeline_layout(self.layout, None);
            device.destroy_descriptor_set_layout(self.set_layout, None);
        }
    }
}

fn build_variant(
    context: &Context,
    layout: vk::PipelineLayout,
    depth_format: vk::Format,
    variant: shader::Variant,
    color_formats: &[vk::Format],
) -> Result<vk::Pipeline> {
    let device = &context.device;
    let vertex_module = shader::create_shader_module(context, variant.name, variant.vertex)?;
    let fragment_module =
        match shader::create_shader_module(context, variant.name, variant.fragment) {
            Ok(module) => module,
            Err(e) => {
                // SAFETY: the module is not used by any pipeline yet.
                unsafe { device.destroy_shader_module(vertex_module, None) };
                return Err(e);
            }
        };
    let result = build_pipeline(
        context,
        layout,
        depth_format,
        vertex_module,
        fragment_module,
        color_formats,
    );
    // SAFETY: pipeline creation has returned; modules are not needed after it.
    unsafe {
        device.destroy_shader_module(vertex_module, None);
        device.destroy_shader_module(fragment_module, None);
    }
    result
}

fn build_pipeline(
    context: &Context,
    layout: vk::PipelineLayout,
    depth_format: vk::Format,
    vertex_module: vk::ShaderModule,
    fragment_module: vk::ShaderModule,
    color_formats: &[vk::Format],
) -> Result<vk::Pipeline> {
    let stages = [
        vk::PipelineShaderStageCreateInfo::default()
            .stage(vk::ShaderStageFlags::VERTEX)
            .module(vertex_module)
            .name(c"main"),
        vk::PipelineShaderStageCreateInfo::default()
            .stage(vk::ShaderStageFlags::FRAGMENT)
            .module(fragment_module)
            .name(c"main"),
    ];
    let vertex_bindings = [vk::VertexInputBindingDescription {
        binding: 0,
        stride: size_of::<Vertex>() as u32,
        input_rate: vk::VertexInputRate::VERTEX,
    }];
    let vertex_attributes = [
        vertex_attribute(
            0,
            vk::Format::R32G32B32_SFLOAT,
            offset_of!(Vertex, position),
        ),
        vertex_attribute(1, vk::Format::R32G32B32_SFLOAT, offset_of!(Vertex, normal)),
        vertex_attribute(2, vk::Format::R32G32_SFLOAT, offset_of!(Vertex, uv)),
        // Four components: the handedness sign lives in w (a 3-component format would read 1).
        vertex_attribute(
            3,
            vk::Format::R32G32B32A32_SFLOAT,
            offset_of!(Vertex, tangent),
        ),
    ];
    let vertex_input = vk::PipelineVertexInputStateCreateInfo::default()
        .vertex_binding_descriptions(&vertex_bindings)
        .vertex_attribute_descriptions(&vertex_attributes);
    let input_assembly = vk::PipelineInputAssemblyStateCreateInfo::default()
        .topology(vk::PrimitiveTopology::TRIANGLE_LIST);
    let viewport = vk::PipelineViewportStateCreateInfo::default()
        .viewport_count(1)
        .scissor_count(1);
    // No culling: OBJ files disagree on winding, and a mesh seen from inside must still draw.
    let rasterization = vk::PipelineRasterizationStateCreateInfo::default()
        .polygon_mode(vk::PolygonMode::FILL)
        .cull_mode(vk::CullModeFlags::NONE)
        .front_face(vk::FrontFace::COUNTER_CLOCKWISE)
        .line_width(1.0);
    let multisample = vk::PipelineMultisampleStateCreateInfo::default()
        .rasterization_samples(vk::SampleCountFlags::TYPE_1);
    let depth = vk::PipelineDepthStencilStateCreateInfo::default()
        .depth_test_enable(true)
        .depth_write_enable(true)
        .depth_compare_op(vk::CompareOp::LESS);
    let blend_attachments: Vec<_> = color_formats
        .iter()
        .map(|_| {
            vk::PipelineColorBlendAttachmentState::default()
                .color_write_mask(vk::ColorComponentFlags::RGBA)
        })
        .collect();
    let blend = vk::PipelineColorBlendStateCreateInfo::default().attachments(&blend_attachments);
    let dynamic_states = [vk::DynamicState::VIEWPORT, vk::DynamicState::SCISSOR];
    let dynamic = vk::PipelineDynamicStateCreateInfo::default().dynamic_states(&dynamic_states);
    let mut rendering = vk::PipelineRenderingCreateInfo::default()
        .color_attachment_formats(color_formats)
        .depth_attachment_format(depth_format);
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
            .create_graphics_pipelines(vk::PipelineCache::null(), &[info], None)
    }
    .map_err(|(_, result)| result)
    .during("vkCreateGraphicsPipelines")?;
    Ok(pipelines[0])
}
