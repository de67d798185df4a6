//! Descriptor sets: allocated from the mesh pipeline's pool, written, and freed. A frame set
//! points at one frame's uniforms and draw records; a material set at its five textures and
//! samplers. The pool and the set layouts are the pipeline's (`pipeline.rs`).

use ash::vk;

use super::{
    context::Context,
    pipeline::{
        MeshPipeline, ALBEDO_BINDING, ALBEDO_SAMPLER_BINDING, DRAW_BUFFER_BINDING,
        ENVIRONMENT_BRDF_BINDING, ENVIRONMENT_IRRADIANCE_BINDING, ENVIRONMENT_SAMPLER_BINDING,
        ENVIRONMENT_SPECULAR_BINDING, FRAME_UNIFORM_BINDING, MAX_ENVIRONMENTS, MAX_MATERIALS,
        NORMAL_BINDING, NORMAL_SAMPLER_BINDING, PBR_MAP_BINDING,
    },
};
use crate::error::{Error, Result};

/// Which layout a set is allocated with.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SetKind {
    Frame,
    Material,
    Environment,
}

/// Allocates one set of `kind` from the pipeline's pool.
///
/// # Errors
/// The pool is exhausted (at most [`MAX_MATERIALS`] materials: [`Error::Unsupported`]), or a
/// failed allocation.
pub fn allocate(
    context: &Context,
    pipeline: &MeshPipeline,
    kind: SetKind,
) -> Result<vk::DescriptorSet> {
    let layouts = [match kind {
        SetKind::Frame => pipeline.frame_set_layout,
        SetKind::Material => pipeline.material_set_layout,
        SetKind::Environment => pipeline.environment_set_layout,
    }];
    let info = vk::DescriptorSetAllocateInfo::default()
        .descriptor_pool(pipeline.descriptor_pool)
        .set_layouts(&layouts);
    // SAFETY: pool and layout are live; the pool is only used through `&mut Renderer`.
    let sets = unsafe { context.device.allocate_descriptor_sets(&info) };
    let sets = sets.map_err(|result| match result {
        vk::Result::ERROR_OUT_OF_POOL_MEMORY | vk::Result::ERROR_FRAGMENTED_POOL => {
            Error::Unsupported(match kind {
                SetKind::Environment => {
                    format!("a renderer holds at most {MAX_ENVIRONMENTS} environments")
                }
                _ => format!("a renderer holds at most {MAX_MATERIALS} materials"),
            })
        }
        result => Error::vulkan("vkAllocateDescriptorSets", result),
    })?;
    sets.first()
        .copied()
        .ok_or_else(|| Error::Internal("vkAllocateDescriptorSets returned no set".into()))
}

/// Points a frame set at the frame's uniforms and draw records (`record` bytes each, bound
/// one at a time at a dynamic offset).
///
/// # Safety
/// No pending submission uses the set.
pub unsafe fn write_frame_set(
    context: &Context,
    set: vk::DescriptorSet,
    uniforms: vk::Buffer,
    draws: vk::Buffer,
    record: u64,
) {
    let info = |buffer, range| {
        [vk::DescriptorBufferInfo {
            buffer,
            offset: 0,
            range,
        }]
    };
    // The draw buffer is bound one record (`record` bytes) at a time, at each draw's dynamic
    // offset.
    let (uniform_info, draw_info) = (info(uniforms, vk::WHOLE_SIZE), info(draws, record));
    let writes = [
        vk::WriteDescriptorSet::default()
            .dst_set(set)
            .dst_binding(FRAME_UNIFORM_BINDING)
            .descriptor_type(vk::DescriptorType::STORAGE_BUFFER)
            .buffer_info(&uniform_info),
        vk::WriteDescriptorSet::default()
            .dst_set(set)
            .dst_binding(DRAW_BUFFER_BINDING)
            .descriptor_type(vk::DescriptorType::STORAGE_BUFFER_DYNAMIC)
            .buffer_info(&draw_info),
    ];
    // SAFETY: the caller's promise: no pending command buffer uses the set.
    unsafe { context.device.update_descriptor_sets(&writes, &[]) };
}

/// What a material set points at: the image views (in `SHADER_READ_ONLY_OPTIMAL`) and
/// their samplers.
pub struct MaterialBindings {
    pub albedo: vk::ImageView,
    pub normal_map: vk::ImageView,
    pub albedo_sampler: vk::Sampler,
    pub normal_sampler: vk::Sampler,
    /// The metallic-roughness, occlusion and emissive maps, each with its sampler.
    pub pbr_maps: [(vk::ImageView, vk::Sampler); 3],
}

/// Writes a material set.
///
/// # Safety
/// No pending submission uses the set (it is new, or its material's frames are done).
pub unsafe fn write_material_set(
    context: &Context,
    set: vk::DescriptorSet,
    bindings: &MaterialBindings,
) {
    let sampler = |sampler| [vk::DescriptorImageInfo::default().sampler(sampler)];
    let image = |view| {
        [vk::DescriptorImageInfo::default()
            .image_view(view)
            .image_layout(vk::ImageLayout::SHADER_READ_ONLY_OPTIMAL)]
    };
    let albedo_sampler = sampler(bindings.albedo_sampler);
    let normal_sampler = sampler(bindings.normal_sampler);
    let albedo = image(bindings.albedo);
    let normal = image(bindings.normal_map);
    let pbr_samplers = bindings.pbr_maps.map(|(_, s)| sampler(s));
    let pbr_images = bindings.pbr_maps.map(|(view, _)| image(view));
    let write = |binding, kind| {
        vk::WriteDescriptorSet::default()
            .dst_set(set)
            .dst_binding(binding)
            .descriptor_type(kind)
    };
    let mut writes = vec![
        write(ALBEDO_SAMPLER_BINDING, vk::DescriptorType::SAMPLER).image_info(&albedo_sampler),
        write(NORMAL_SAMPLER_BINDING, vk::DescriptorType::SAMPLER).image_info(&normal_sampler),
        write(ALBEDO_BINDING, vk::DescriptorType::SAMPLED_IMAGE).image_info(&albedo),
        write(NORMAL_BINDING, vk::DescriptorType::SAMPLED_IMAGE).image_info(&normal),
    ];
    for (k, (sampler, image)) in pbr_samplers.iter().zip(&pbr_images).enumerate() {
        let binding = PBR_MAP_BINDING + 2 * k as u32;
        writes.push(write(binding, vk::DescriptorType::SAMPLER).image_info(sampler));
        writes.push(write(binding + 1, vk::DescriptorType::SAMPLED_IMAGE).image_info(image));
    }
    // SAFETY: the caller's promise.
    unsafe { context.device.update_descriptor_sets(&writes, &[]) };
}

/// Writes an environment set: its sampler, its specular cube, its BRDF table and its
/// irradiance cube (all in `SHADER_READ_ONLY_OPTIMAL`).
///
/// # Safety
/// No pending submission uses the set (it is new).
pub unsafe fn write_environment_set(
    context: &Context,
    set: vk::DescriptorSet,
    sampler: vk::Sampler,
    [specular, brdf, irradiance]: [vk::ImageView; 3],
) {
    let sampler = [vk::DescriptorImageInfo::default().sampler(sampler)];
    let image = |view| {
        [vk::DescriptorImageInfo::default()
            .image_view(view)
            .image_layout(vk::ImageLayout::SHADER_READ_ONLY_OPTIMAL)]
    };
    let (specular, brdf, irradiance) = (image(specular), image(brdf), image(irradiance));
    let write = |binding, kind| {
        vk::WriteDescriptorSet::default()
            .dst_set(set)
            .dst_binding(binding)
            .descriptor_type(kind)
    };
    let writes = [
        write(ENVIRONMENT_SAMPLER_BINDING, vk::DescriptorType::SAMPLER).image_info(&sampler),
        write(
            ENVIRONMENT_SPECULAR_BINDING,
            vk::DescriptorType::SAMPLED_IMAGE,
        )
        .image_info(&specular),
        write(ENVIRONMENT_BRDF_BINDING, vk::DescriptorType::SAMPLED_IMAGE).image_info(&brdf),
        write(
            ENVIRONMENT_IRRADIANCE_BINDING,
            vk::DescriptorType::SAMPLED_IMAGE,
        )
        .image_info(&irradiance),
    ];
    // SAFETY: the caller's promise.
    unsafe { context.device.update_descriptor_sets(&writes, &[]) };
}

/// Returns a set to the pool; a failure is logged (the pool frees it at teardown anyway).
///
/// # Safety
/// No pending submission uses the set, and it is never used again.
pub unsafe fn free(context: &Context, pipeline: &MeshPipeline, set: vk::DescriptorSet) {
    if set == vk::DescriptorSet::null() {
        return;
    }
    // SAFETY: the caller's promise; the pool was made with FREE_DESCRIPTOR_SET.
    let freed = unsafe {
        context
            .device
            .free_descriptor_sets(pipeline.descriptor_pool, &[set])
    };
    if let Err(e) = freed {
        context
            .validation_log()
            .push(format!("[relief] freeing a descriptor set: {e}"));
    }
}
