//! A compute pipeline over storage buffers: its set layout (bindings 0 to n − 1, each a
//! storage buffer), one push-constant range, the pipeline, and a pool holding its one
//! descriptor set. For work done once per resource (an environment's prefilter): made before
//! it and destroyed after it, so nothing of it outlives the call.

use ash::vk;

use super::{context::Context, shader::create_shader_module};
use crate::error::{Result, VkResultExt};

/// What a [`ComputePipeline`] runs and binds.
pub struct ComputeDesc<'a> {
    pub name: &'a str,
    /// The shader's SPIR-V (entry point `main`).
    pub spirv: &'a [u8],
    /// Storage buffers at bindings 0 to `storage_buffers − 1` of set 0.
    pub storage_buffers: u32,
    /// The bytes of the shader's push-constant block.
    pub push_constant_size: u32,
}

/// A compute pipeline and the one descriptor set it is dispatched with.
pub struct ComputePipeline {
    set_layout: vk::DescriptorSetLayout,
    layout: vk::PipelineLayout,
    pipeline: vk::Pipeline,
    pool: vk::DescriptorPool,
    set: vk::DescriptorSet,
    storage_buffers: u32,
}

impl ComputePipeline {
    /// # Errors
    /// A failed layout, pool, set, shader module or pipeline creation.
    pub fn create(context: &Context, desc: &ComputeDesc<'_>) -> Result<Self> {
        let mut made = ComputePipeline {
            set_layout: vk::DescriptorSetLayout::null(),
            layout: vk::PipelineLayout::null(),
            pipeline: vk::Pipeline::null(),
            pool: vk::DescriptorPool::null(),
            set: vk::DescriptorSet::null(),
            storage_buffers: desc.storage_buffers,
        };
        match made.build(context, desc) {
            Ok(()) => Ok(made),
            Err(e) => {
                // SAFETY: nothing was submitted with the pipeline; null handles are skipped by
                // vkDestroy* as the spec allows.
                unsafe { made.destroy(context) };
                Err(e)
            }
        }
    }

    fn build(&mut self, context: &Context, desc: &ComputeDesc<'_>) -> Result<()> {
        let device = &context.device;
        let bindings: Vec<_> = (0..desc.storage_buffers)
            .map(|binding| {
                vk::DescriptorSetLayoutBinding::default()
                    .binding(binding)
                    .descriptor_type(vk::DescriptorType::STORAGE_BUFFER)
                    .descriptor_count(1)
                    .stage_flags(vk::ShaderStageFlags::COMPUTE)
            })
            .collect();
        let info = vk::DescriptorSetLayoutCreateInfo::default().bindings(&bindings);
        // SAFETY: the device is live and the bindings are fully initialised.
        self.set_layout = unsafe { device.create_descriptor_set_layout(&info, None) }
            .during("vkCreateDescriptorSetLayout")?;
        let set_layouts = [self.set_layout];
        let ranges = [vk::PushConstantRange::default()
            .stage_flags(vk::ShaderStageFlags::COMPUTE)
            .size(desc.push_constant_size)];
        let info = vk::PipelineLayoutCreateInfo::default()
            .set_layouts(&set_layouts)
            .push_constant_ranges(&ranges);
        // SAFETY: the set layout is live.
        self.layout = unsafe { device.create_pipeline_layout(&info, None) }
            .during("vkCreatePipelineLayout")?;
        let sizes = [vk::DescriptorPoolSize::default()
            .ty(vk::DescriptorType::STORAGE_BUFFER)
            .descriptor_count(desc.storage_buffers)];
        let info = vk::DescriptorPoolCreateInfo::default()
            .max_sets(1)
            .pool_sizes(&sizes);
        // SAFETY: the device is live.
        self.pool = unsafe { device.create_descriptor_pool(&info, None) }
            .during("vkCreateDescriptorPool")?;
        let info = vk::DescriptorSetAllocateInfo::default()
            .descriptor_pool(self.pool)
            .set_layouts(&set_layouts);
        // SAFETY: pool and layout are live; the pool has room for exactly this set.
        let sets =
            unsafe { device.allocate_descriptor_sets(&info) }.during("vkAllocateDescriptorSets")?;
        self.set = sets.first().copied().unwrap_or_default();
        let module = create_shader_module(context, desc.name, desc.spirv)?;
        let stage = vk::PipelineShaderStageCreateInfo::default()
            .stage(vk::ShaderStageFlags::COMPUTE)
            .module(module)
            .name(c"main");
        let info = vk::ComputePipelineCreateInfo::default()
            .stage(stage)
            .layout(self.layout);
        // SAFETY: module and layout are live; naga validated the module at build time.
        let pipelines =
            unsafe { device.create_compute_pipelines(vk::PipelineCache::null(), &[info], None) };
        // SAFETY: the module is needed only while the pipeline is created.
        unsafe { device.destroy_shader_module(module, None) };
        let pipelines = pipelines
            .map_err(|(_, result)| result)
            .during("vkCreateComputePipelines")?;
        self.pipeline = pipelines.first().copied().unwrap_or_default();
        context.set_name(self.pipeline, desc.name);
        Ok(())
    }

    /// Points bindings 0, 1, … of the set at `buffers`, whole.
    ///
    /// # Safety
    /// No pending submission uses the set; the buffers were made with STORAGE_BUFFER usage.
    pub unsafe fn write_buffers(&self, context: &Context, buffers: &[vk::Buffer]) {
        debug_assert_eq!(buffers.len(), self.storage_buffers as usize);
        let infos: Vec<[vk::DescriptorBufferInfo; 1]> = buffers
            .iter()
            .map(|&buffer| {
                [vk::DescriptorBufferInfo::default()
                    .buffer(buffer)
                    .range(vk::WHOLE_SIZE)]
            })
            .collect();
        let writes: Vec<_> = infos
            .iter()
            .enumerate()
            .map(|(binding, info)| {
                vk::WriteDescriptorSet::default()
                    .dst_set(self.set)
                    .dst_binding(binding as u32)
                    .descriptor_type(vk::DescriptorType::STORAGE_BUFFER)
                    .buffer_info(info)
            })
            .collect();
        // SAFETY: the caller's promise: the set is not in use; the writes match the layout.
        unsafe { context.device.update_descriptor_sets(&writes, &[]) };
    }

    /// Records one dispatch of `groups` work groups along x with these push constants.
    ///
    /// # Safety
    /// `cmd` is recording; the set's buffers stay alive until the submission completes.
    pub unsafe fn record_dispatch(
        &self,
        device: &ash::Device,
        cmd: vk::CommandBuffer,
        push_constants: &[u8],
        groups: u32,
    ) {
        // SAFETY: the caller's promise; pipeline, layout and set are this pipeline's own.
        unsafe {
            device.cmd_bind_pipeline(cmd, vk::PipelineBindPoint::COMPUTE, self.pipeline);
            device.cmd_bind_descriptor_sets(
                cmd,
                vk::PipelineBindPoint::COMPUTE,
                self.layout,
                0,
                &[self.set],
                &[],
            );
            device.cmd_push_constants(
                cmd,
                self.layout,
                vk::ShaderStageFlags::COMPUTE,
                0,
                push_constants,
            );
            device.cmd_dispatch(cmd, groups, 1, 1);
        }
    }

    /// # Safety
    /// No submission that dispatched with this pipeline is pending.
    pub unsafe fn destroy(self, context: &Context) {
        let device = &context.device;
        // SAFETY: the caller's promise; the pool's set goes with the pool.
        unsafe {
            device.destroy_pipeline(self.pipeline, None);
            device.destroy_descriptor_pool(self.pool, None);
            device.destroy_pipeline_layout(self.layout, None);
            device.destroy_descriptor_set_layout(self.set_layout, None);
        }
    }
}
