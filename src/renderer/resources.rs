//! Uploading meshes and materials once (through staging buffers) and destroying them.

use ash::vk;
use gpu_allocator::MemoryLocation;

use super::{MaterialHandle, MeshHandle, Renderer};
use crate::gpu::context::Context;
use crate::{
    error::{Error, Result},
    gpu::{
        buffer::{Buffer, BufferDesc},
        image::Image,
        pipeline,
        texture::{upload_texture, TextureDesc},
    },
    scene::{MaterialDesc, Mesh, NormalMips, Texels, Vertex},
};

/// A mesh's buffers on the device.
pub(super) struct GpuMesh {
    pub(super) vertices: Buffer,
    pub(super) indices: Buffer,
    pub(super) index_count: u32,
}

impl GpuMesh {
    /// Frees both buffers. The GPU must be done with them.
    pub(super) fn destroy(self, context: &mut Context) {
        self.vertices.destroy(context);
        self.indices.destroy(context);
    }
}

/// A material's textures and descriptor set on the device.
pub(super) struct GpuMaterial {
    pub(super) desc: MaterialDesc,
    pub(super) albedo: Option<Image>,
    pub(super) normal_map: Option<Image>,
    pub(super) descriptor_set: vk::DescriptorSet,
}

impl Renderer {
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
        let [vertices, indices] = self.upload_buffers([
            (
                "vertex buffer",
                vk::BufferUsageFlags::VERTEX_BUFFER,
                &vertex_bytes,
            ),
            (
                "index buffer",
                vk::BufferUsageFlags::INDEX_BUFFER,
                &index_bytes,
            ),
        ])?;
        self.meshes.push(Some(GpuMesh {
            vertices,
            indices,
            index_count,
        }));
        Ok(MeshHandle(self.meshes.len() - 1))
    }

    /// Creates device-local buffers and fills them through one staging buffer in one
    /// submission.
    fn upload_buffers<const N: usize>(
        &mut self,
        contents: [(&str, vk::BufferUsageFlags, &[u8]); N],
    ) -> Result<[Buffer; N]> {
        let context = &mut self.context;
        let total: usize = contents.iter().map(|(_, _, bytes)| bytes.len()).sum();
        let mut staging = Buffer::create(
            context,
            &BufferDesc {
                name: "mesh staging",
                size: total as u64,
                usage: vk::BufferUsageFlags::TRANSFER_SRC,
                location: MemoryLocation::CpuToGpu,
            },
        )?;
        let mut offsets = [0u64; N];
        if let Some(mapped) = staging.mapped_mut() {
            let mut offset = 0;
            for (slot, (_, _, bytes)) in offsets.iter_mut().zip(&contents) {
                mapped[offset..offset + bytes.len()].copy_from_slice(bytes);
                *slot = offset as u64;
                offset += bytes.len();
            }
        }
        let mut buffers = Vec::with_capacity(N);
        for (name, usage, bytes) in &contents {
            let desc = BufferDesc {
                name,
                size: bytes.len() as u64,
                usage: *usage | vk::BufferUsageFlags::TRANSFER_DST,
                location: MemoryLocation::GpuOnly,
            };
            match Buffer::create(context, &desc) {
                Ok(buffer) => buffers.push(buffer),
                Err(e) => {
                    buffers.into_iter().for_each(|b| b.destroy(context));
                    staging.destroy(context);
                    return Err(e);
                }
            }
        }
        let copied = self
            .commands
            .submit_and_wait(context, "buffer upload", |device, cmd| {
                let mut to_vertex_input = Vec::with_capacity(N);
                for ((buffer, (_, _, bytes)), offset) in buffers.iter().zip(&contents).zip(offsets)
                {
                    let region = vk::BufferCopy {
                        src_offset: offset,
                        dst_offset: 0,
                        size: bytes.len() as u64,
                    };
                    // SAFETY: both buffers are live; the region lies inside each.
                    unsafe { device.cmd_copy_buffer(cmd, staging.raw, buffer.raw, &[region]) };
                    // Vertex input waits on the copy (submission order alone does not order memory).
                    to_vertex_input.push(
                        vk::BufferMemoryBarrier2::default()
                            .buffer(buffer.raw)
                            .size(vk::WHOLE_SIZE)
                            .src_stage_mask(vk::PipelineStageFlags2::COPY)
                            .src_access_mask(vk::AccessFlags2::TRANSFER_WRITE)
                            .dst_stage_mask(vk::PipelineStageFlags2::VERTEX_INPUT)
                            .dst_access_mask(
                                vk::AccessFlags2::VERTEX_ATTRIBUTE_READ
                                    | vk::AccessFlags2::INDEX_READ,
                            )
                            .src_queue_family_index(vk::QUEUE_FAMILY_IGNORED)
                            .dst_queue_family_index(vk::QUEUE_FAMILY_IGNORED),
                    );
                }
                crate::gpu::command::barrier(device, cmd, &[], &to_vertex_input);
            });
        staging.destroy(context);
        if let Err(e) = copied {
            buffers.into_iter().for_each(|b| b.destroy(context));
            return Err(e);
        }
        Ok(buffers
            .try_into()
            .unwrap_or_else(|_| unreachable!("one buffer per content")))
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
    pub(super) fn upload_texels(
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
        let chain = if mipmapped {
            texels.mip_chain(srgb)
        } else {
            vec![texels.clone()]
        };
        let bytes: Vec<_> = chain.iter().map(Texels::bytes).collect();
        let levels: Vec<&[u8]> = bytes.iter().map(|b| b.as_ref()).collect();
        let desc = TextureDesc {
            name,
            width,
            height,
            format,
        };
        upload_texture(&mut self.context, &self.commands, &desc, &levels)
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
        mesh.destroy(&mut self.context);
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

    pub(super) fn destroy_gpu_material(&mut self, material: GpuMaterial) {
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
