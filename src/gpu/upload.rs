//! One submission that fills device-local buffers and textures from one staging buffer, and
//! the place resources go when a submission that may still use them failed.

use ash::vk;
use gpu_allocator::MemoryLocation;

use super::{
    buffer::{Buffer, BufferDesc},
    command::{barrier, buffer_barrier, Commands, SubmitWaitError},
    compute::ComputePipeline,
    context::Context,
    image::Image,
    texture::{create_texture, level_regions, record_texture_copy, TextureDesc},
};
use crate::error::{Error, Result};

/// A device-local buffer to create and fill.
pub struct BufferContents<'a> {
    pub name: &'a str,
    pub usage: vk::BufferUsageFlags,
    pub bytes: &'a [u8],
}

/// What one upload made, in the order it was asked for.
#[derive(Default)]
pub struct Uploaded {
    pub buffers: Vec<Buffer>,
    pub textures: Vec<Image>,
}

/// Resources that a failed (timed out, lost) submission may still use: kept until the device
/// is idle, then destroyed (or leaked with the device when it is lost).
#[derive(Default)]
pub struct Deferred {
    buffers: Vec<Buffer>,
    images: Vec<Image>,
    compute: Vec<ComputePipeline>,
}

impl Deferred {
    pub fn keep(&mut self, buffers: impl IntoIterator<Item = Buffer>, images: Vec<Image>) {
        self.buffers.extend(buffers);
        self.images.extend(images);
    }

    pub fn keep_compute(&mut self, pipeline: ComputePipeline) {
        self.compute.push(pipeline);
    }

    /// # Safety
    /// The device must be idle.
    pub unsafe fn destroy(&mut self, context: &mut Context) {
        for pipeline in self.compute.drain(..) {
            // SAFETY: the caller guarantees the device is idle.
            unsafe { pipeline.destroy(context) };
        }
        for buffer in self.buffers.drain(..) {
            // SAFETY: the caller guarantees the device is idle.
            unsafe { buffer.destroy(context) };
        }
        for image in self.images.drain(..) {
            // SAFETY: as above.
            unsafe { image.destroy(context) };
        }
    }
}

/// Where each buffer's bytes and each texture level start in the staging buffer, and its
/// size. Every piece starts 16-byte aligned: a buffer-to-image copy's offset must be a
/// multiple of the texel size (8 for RGBA16) and of 4
/// (VUID-vkCmdCopyBufferToImage-bufferOffset-01558), and an odd-sized mip chain or index
/// buffer before it would break that.
struct StagingLayout {
    total: usize,
    buffers: Vec<usize>,
    levels: Vec<Vec<usize>>,
}

impl StagingLayout {
    fn new(buffers: &[BufferContents<'_>], textures: &[TextureDesc<'_>]) -> Self {
        const ALIGN: usize = 16;
        let mut total = 0usize;
        let mut place = |len: usize| {
            let at = total.next_multiple_of(ALIGN);
            total = at + len;
            at
        };
        let buffer_offsets = buffers.iter().map(|b| place(b.bytes.len())).collect();
        let levels = textures
            .iter()
            .map(|t| t.levels.iter().map(|l| place(l.len())).collect())
            .collect();
        StagingLayout {
            total,
            buffers: buffer_offsets,
            levels,
        }
    }
}

/// Destroys what an upload made before anything was submitted.
fn destroy_unsubmitted(context: &mut Context, made: Uploaded, staging: Option<Buffer>) {
    // SAFETY: nothing was submitted that uses these resources.
    unsafe {
        made.buffers.into_iter().for_each(|b| b.destroy(context));
        made.textures.into_iter().for_each(|i| i.destroy(context));
        if let Some(staging) = staging {
            staging.destroy(context);
        }
    }
}

/// The staging buffer, filled with every buffer's bytes and texture level at its offset.
fn create_staging(
    context: &mut Context,
    layout: &StagingLayout,
    buffers: &[BufferContents<'_>],
    textures: &[TextureDesc<'_>],
) -> Result<Buffer> {
    let mut staging = Buffer::create(
        context,
        &BufferDesc {
            name: "upload staging",
            size: layout.total as u64,
            usage: vk::BufferUsageFlags::TRANSFER_SRC,
            location: MemoryLocation::CpuToGpu,
        },
    )?;
    let Some(mapped) = staging.mapped_mut() else {
        destroy_unsubmitted(context, Uploaded::default(), Some(staging));
        return Err(Error::Unsupported(
            "staging memory is not host-visible".into(),
        ));
    };
    for (contents, &at) in buffers.iter().zip(&layout.buffers) {
        mapped[at..at + contents.bytes.len()].copy_from_slice(contents.bytes);
    }
    for (texture, offsets) in textures.iter().zip(&layout.levels) {
        for (level, &at) in texture.levels.iter().zip(offsets) {
            mapped[at..at + level.len()].copy_from_slice(level);
        }
    }
    Ok(staging)
}

/// The device-local buffers and textures the copies fill; on an error, none.
fn create_destinations(
    context: &mut Context,
    buffers: &[BufferContents<'_>],
    textures: &[TextureDesc<'_>],
) -> Result<Uploaded> {
    let mut made = Uploaded {
        buffers: Vec::with_capacity(buffers.len()),
        textures: Vec::with_capacity(textures.len()),
    };
    for contents in buffers {
        let desc = BufferDesc {
            name: contents.name,
            size: contents.bytes.len() as u64,
            usage: contents.usage | vk::BufferUsageFlags::TRANSFER_DST,
            location: MemoryLocation::GpuOnly,
        };
        match Buffer::create(context, &desc) {
            Ok(buffer) => made.buffers.push(buffer),
            Err(e) => {
                destroy_unsubmitted(context, made, None);
                return Err(e);
            }
        }
    }
    for texture in textures {
        match create_texture(context, texture) {
            Ok(image) => made.textures.push(image),
            Err(e) => {
                destroy_unsubmitted(context, made, None);
                return Err(e);
            }
        }
    }
    Ok(made)
}

/// Records the copies from the staging buffer, with the barrier that makes the vertex and
/// index buffers visible to vertex input (submission order alone does not order memory).
fn record_copies(
    device: &ash::Device,
    cmd: vk::CommandBuffer,
    staging: vk::Buffer,
    (made, buffers): (&Uploaded, &[BufferContents<'_>]),
    layout: &StagingLayout,
    texture_regions: &[Vec<vk::BufferImageCopy>],
) {
    let mut to_vertex_input = Vec::with_capacity(buffers.len());
    for ((buffer, contents), &src_offset) in made.buffers.iter().zip(buffers).zip(&layout.buffers) {
        let region = vk::BufferCopy {
            src_offset: src_offset as u64,
            dst_offset: 0,
            size: contents.bytes.len() as u64,
        };
        // SAFETY: both buffers are live; the region lies inside each.
        unsafe { device.cmd_copy_buffer(cmd, staging, buffer.raw, &[region]) };
        to_vertex_input.push(buffer_barrier(
            buffer.raw,
            (
                vk::PipelineStageFlags2::COPY,
                vk::AccessFlags2::TRANSFER_WRITE,
            ),
            (
                vk::PipelineStageFlags2::VERTEX_INPUT,
                vk::AccessFlags2::VERTEX_ATTRIBUTE_READ | vk::AccessFlags2::INDEX_READ,
            ),
        ));
    }
    if !to_vertex_input.is_empty() {
        barrier(device, cmd, &[], &to_vertex_input);
    }
    for (image, regions) in made.textures.iter().zip(texture_regions) {
        record_texture_copy(device, cmd, staging, image, regions);
    }
}

/// Creates every buffer and texture and fills them in one submission, waited on. The staging
/// buffer is freed only after the fence; when the wait fails (a timeout, a lost device), the
/// staging buffer and everything made go to `deferred` instead of being freed under the GPU.
///
/// # Errors
/// A texture over the device's size, a failed allocation, submission or wait.
pub fn upload(
    context: &mut Context,
    commands: &Commands,
    deferred: &mut Deferred,
    buffers: &[BufferContents<'_>],
    textures: &[TextureDesc<'_>],
) -> Result<Uploaded> {
    let layout = StagingLayout::new(buffers, textures);
    let texture_regions: Vec<_> = textures
        .iter()
        .zip(&layout.levels)
        .map(|(texture, offsets)| level_regions(texture, offsets))
        .collect();
    let staging = create_staging(context, &layout, buffers, textures)?;
    let made = match create_destinations(context, buffers, textures) {
        Ok(made) => made,
        Err(e) => {
            destroy_unsubmitted(context, Uploaded::default(), Some(staging));
            return Err(e);
        }
    };
    let record = |device: &ash::Device, cmd: vk::CommandBuffer| {
        let what = (&made, buffers);
        record_copies(device, cmd, staging.raw, what, &layout, &texture_regions);
    };
    // SAFETY: the upload command buffer's previous submission was waited on (every upload
    // waits); everything recorded stays alive until the wait below, or goes to `deferred`.
    let done =
        unsafe { commands.submit_and_wait(context, "uploading meshes and textures", record) };
    match done {
        Ok(()) => {
            // SAFETY: the fence signalled: the copies are done.
            unsafe { staging.destroy(context) };
            Ok(made)
        }
        Err(SubmitWaitError::MayBePending(e)) => {
            // The copies may still be running: nothing they touch is freed before the device
            // is idle, and the error (fatal) stops the renderer.
            deferred.keep(made.buffers.into_iter().chain([staging]), made.textures);
            Err(e)
        }
        Err(SubmitWaitError::NotQueued(e)) => {
            destroy_unsubmitted(context, made, Some(staging));
            Err(e)
        }
    }
}
