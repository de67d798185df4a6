//! Samplers: one per distinct description the materials ask for (most share the default),
//! made on first use and kept until the renderer drops.

use ash::vk;

use super::context::Context;
use crate::{
    error::{Result, VkResultExt},
    scene::{Filter, SamplerDesc, Wrap},
};

/// The samplers made so far, by description.
#[derive(Default)]
pub struct Samplers {
    made: Vec<(SamplerDesc, vk::Sampler)>,
}

impl Samplers {
    /// The sampler for a description, made the first time one is asked for.
    ///
    /// # Errors
    /// A failed `vkCreateSampler`.
    pub fn get(&mut self, context: &Context, desc: &SamplerDesc) -> Result<vk::Sampler> {
        if let Some((_, sampler)) = self.made.iter().find(|(made, _)| made == desc) {
            return Ok(*sampler);
        }
        let sampler = create_sampler(context, desc)?;
        self.made.push((*desc, sampler));
        Ok(sampler)
    }

    /// Destroys every sampler.
    ///
    /// # Safety
    /// No pending submission may use one, and no descriptor set that refers to one may be
    /// used again.
    pub unsafe fn destroy(self, context: &Context) {
        for (_, sampler) in self.made {
            // SAFETY: the caller's promise.
            unsafe { context.device.destroy_sampler(sampler, None) };
        }
    }
}

/// A sampler as a material's texture asks for it (relief's default: trilinear, repeating).
///
/// # Errors
/// A failed `vkCreateSampler`.
pub fn create_sampler(context: &Context, desc: &SamplerDesc) -> Result<vk::Sampler> {
    let filter = |filter: Filter| match filter {
        Filter::Nearest => vk::Filter::NEAREST,
        Filter::Linear => vk::Filter::LINEAR,
    };
    let wrap = |wrap: Wrap| match wrap {
        Wrap::Repeat => vk::SamplerAddressMode::REPEAT,
        Wrap::MirroredRepeat => vk::SamplerAddressMode::MIRRORED_REPEAT,
        Wrap::ClampToEdge => vk::SamplerAddressMode::CLAMP_TO_EDGE,
    };
    // Vulkan has no "no mipmapping" mode: a maxLod of 0.25 with nearest mip selection reads
    // level 0 only and keeps the magnification/minification switch at LOD 0 (the spec's
    // advice for OpenGL's non-mipmapped filters).
    let (mipmap_mode, max_lod) = match desc.mipmap {
        Some(Filter::Linear) => (vk::SamplerMipmapMode::LINEAR, vk::LOD_CLAMP_NONE),
        Some(Filter::Nearest) => (vk::SamplerMipmapMode::NEAREST, vk::LOD_CLAMP_NONE),
        None => (vk::SamplerMipmapMode::NEAREST, 0.25),
    };
    let info = vk::SamplerCreateInfo::default()
        .mag_filter(filter(desc.mag))
        .min_filter(filter(desc.min))
        .mipmap_mode(mipmap_mode)
        .address_mode_u(wrap(desc.wrap_u))
        .address_mode_v(wrap(desc.wrap_v))
        .address_mode_w(vk::SamplerAddressMode::REPEAT)
        .max_lod(max_lod);
    // SAFETY: the device is live and info is fully initialised.
    let sampler =
        unsafe { context.device.create_sampler(&info, None) }.during("vkCreateSampler")?;
    context.set_name(sampler, "texture sampler");
    Ok(sampler)
}
