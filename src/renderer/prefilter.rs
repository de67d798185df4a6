//! The environment prefiltered on the GPU (shaders/prefilter.comp): the panorama's mip chain
//! copied to a storage buffer, one dispatch per specular level, the levels read back. The
//! same sums as the CPU prefilter ([`Environment::prefilter`]), texel for texel; the nine
//! irradiance coefficients (one pass over the panorama) stay on the CPU.

use ash::vk;
use gpu_allocator::MemoryLocation;

use super::Renderer;
use crate::{
    error::{Error, Result},
    gpu::{
        buffer::{Buffer, BufferDesc},
        command::{barrier, SubmitWaitError},
        compute::{ComputeDesc, ComputePipeline},
        context::Context,
        shader::compute::PREFILTER,
    },
    scene::{
        Environment, FlatChain, LevelParams, PrefilteredEnvironment, PREFILTER_SAMPLES,
        SPECULAR_FACE_SIZE, SPECULAR_LEVELS,
    },
};

/// The shader's work group (`local_size_x`).
const GROUP_SIZE: u32 = 64;
/// The shader's push-constant block: eight 4-byte members.
const PUSH_CONSTANT_SIZE: u32 = 32;

/// The buffers one prefilter uses: the chain's staging and device copies, its level table,
/// and the cube's texels, which the host reads.
struct PrefilterBuffers {
    staging: Buffer,
    chain: Buffer,
    levels: Buffer,
    cube: Buffer,
}

impl PrefilterBuffers {
    fn all(self) -> [Buffer; 4] {
        [self.staging, self.chain, self.levels, self.cube]
    }
}

/// Where level k's texels start in the cube buffer (in texels), and the total.
fn level_offsets() -> (Vec<u32>, u32) {
    let mut offsets = Vec::new();
    let mut total = 0;
    for level in 0..SPECULAR_LEVELS {
        offsets.push(total);
        let size = SPECULAR_FACE_SIZE >> level;
        total += 6 * size * size;
    }
    (offsets, total)
}

impl Renderer {
    /// Prefilters an environment on this renderer's device: the same specular cube as
    /// [`Environment::prefilter`] (the same samples, sums and chain; the two agree to float
    /// rounding, tests/environment.rs), made by a compute shader, and the same irradiance.
    /// Returns what [`Renderer::upload_environment`] takes, so that a caller can cache it.
    ///
    /// # Errors
    /// [`Error::Unsupported`] when the panorama's chain is larger than the device's
    /// `maxStorageBufferRange` (then use [`Environment::prefilter`]); a failed allocation,
    /// pipeline creation, submission or wait.
    pub fn prefilter_environment(
        &mut self,
        environment: &Environment,
    ) -> Result<PrefilteredEnvironment> {
        self.check_usable()?;
        let chain = environment.flat_chain();
        let chain_bytes = std::mem::size_of_val(chain.texels.as_slice()) as u64;
        let range = u64::from(self.context.limits.max_storage_buffer_range);
        if chain_bytes > range {
            return Err(Error::Unsupported(format!(
                "a {}x{} panorama's mip chain ({} MiB) is larger than this device's storage \
                 buffers ({} MiB); prefilter it on the CPU",
                environment.width(),
                environment.height(),
                chain_bytes >> 20,
                range >> 20
            )));
        }
        let (offsets, total) = level_offsets();
        let buffers = self.prefilter_buffers(&chain, total)?;
        let pipeline = match ComputePipeline::create(
            &self.context,
            &ComputeDesc {
                name: "environment prefilter",
                spirv: PREFILTER,
                storage_buffers: 3,
                push_constant_size: PUSH_CONSTANT_SIZE,
            },
        ) {
            Ok(pipeline) => pipeline,
            Err(e) => {
                destroy_buffers(&mut self.context, buffers);
                return Err(e);
            }
        };
        // SAFETY: the set is new and the buffers were made with STORAGE_BUFFER usage.
        unsafe {
            pipeline.write_buffers(
                &self.context,
                &[buffers.chain.raw, buffers.levels.raw, buffers.cube.raw],
            )
        };
        let (width, height) = (environment.width(), environment.height());
        let chain_count = chain.levels.len() as u32;
        let record = |device: &ash::Device, cmd: vk::CommandBuffer| {
            record_prefilter(device, cmd, &pipeline, &buffers, chain_bytes, |level| {
                push_constants(
                    &LevelParams::new(width, height, level),
                    offsets[level as usize],
                    chain_count,
                )
            });
        };
        // SAFETY: every upload waits, so the upload command buffer is not pending; the
        // buffers and pipeline live until the wait below, or go to `deferred`.
        let done = unsafe {
            self.upload_commands.submit_and_wait(
                &self.context,
                "prefiltering an environment",
                record,
            )
        };
        match done {
            Ok(()) => {}
            Err(SubmitWaitError::MayBePending(e)) => {
                self.deferred.keep(buffers.all(), Vec::new());
                self.deferred.keep_compute(pipeline);
                return Err(self.note_fatal(e));
            }
            Err(SubmitWaitError::NotQueued(e)) => {
                // SAFETY: nothing was queued.
                unsafe { pipeline.destroy(&self.context) };
                destroy_buffers(&mut self.context, buffers);
                return Err(e);
            }
        }
        let specular = read_levels(&buffers.cube, &offsets);
        // SAFETY: the fence signalled: the dispatches are done.
        unsafe { pipeline.destroy(&self.context) };
        destroy_buffers(&mut self.context, buffers);
        Ok(PrefilteredEnvironment {
            specular: specular?,
            irradiance: environment.irradiance_sh(),
        })
    }

    /// The chain in a staging buffer and a device-local one to copy it to, the level table,
    /// and the host-readable cube.
    fn prefilter_buffers(
        &mut self,
        chain: &FlatChain,
        cube_texels: u32,
    ) -> Result<PrefilterBuffers> {
        let chain_words = chain.texels.iter().map(|t| t.to_bits());
        let level_words = chain.levels.iter().flatten().copied();
        let storage = vk::BufferUsageFlags::STORAGE_BUFFER;
        let descs = [
            (
                "environment chain staging",
                4 * chain.texels.len(),
                vk::BufferUsageFlags::TRANSFER_SRC,
                MemoryLocation::CpuToGpu,
            ),
            (
                "environment chain",
                4 * chain.texels.len(),
                storage | vk::BufferUsageFlags::TRANSFER_DST,
                MemoryLocation::GpuOnly,
            ),
            (
                "environment chain levels",
                16 * chain.levels.len(),
                storage,
                MemoryLocation::CpuToGpu,
            ),
            (
                "environment prefiltered cube",
                cube_texels as usize * 16,
                storage,
                MemoryLocation::GpuToCpu,
            ),
        ];
        let mut made = Vec::with_capacity(descs.len());
        for (name, size, usage, location) in descs {
            let desc = BufferDesc {
                name,
                size: size as u64,
                usage,
                location,
            };
            match Buffer::create(&mut self.context, &desc) {
                Ok(buffer) => made.push(buffer),
                Err(e) => {
                    for buffer in made {
                        // SAFETY: no submission used the buffers.
                        unsafe { buffer.destroy(&mut self.context) };
                    }
                    return Err(e);
                }
            }
        }
        let [staging, device_chain, levels, cube]: [Buffer; 4] = made
            .try_into()
            .map_err(|_| Error::Internal("four prefilter buffers".into()))?;
        let mut buffers = PrefilterBuffers {
            staging,
            chain: device_chain,
            levels,
            cube,
        };
        let filled =
            fill(&mut buffers.staging, chain_words) && fill(&mut buffers.levels, level_words);
        if !filled {
            destroy_buffers(&mut self.context, buffers);
            return Err(Error::Internal(
                "a host-visible prefilter buffer is not mapped".into(),
            ));
        }
        Ok(buffers)
    }
}

/// Writes 4-byte words into a mapped buffer, in order (straight into the mapping: a 4k
/// panorama's chain is 128 MiB); false when it is not mapped.
fn fill(buffer: &mut Buffer, words: impl Iterator<Item = u32>) -> bool {
    match buffer.mapped_mut() {
        Some(mapped) => {
            for (chunk, word) in mapped.chunks_exact_mut(4).zip(words) {
                chunk.copy_from_slice(&word.to_ne_bytes());
            }
            true
        }
        None => false,
    }
}

fn destroy_buffers(context: &mut Context, buffers: PrefilterBuffers) {
    for buffer in buffers.all() {
        // SAFETY: the callers call this only when no submission using the buffers is pending.
        unsafe { buffer.destroy(context) };
    }
}

/// The shader's `Level` block for one specular level.
fn push_constants(params: &LevelParams, first_texel: u32, chain_count: u32) -> [u8; 32] {
    let words = [
        params.size,
        first_texel,
        chain_count,
        u32::from(params.mirror),
        params.alpha.to_bits(),
        params.texel_angle.to_bits(),
        params.mirror_lod.to_bits(),
        PREFILTER_SAMPLES,
    ];
    let mut bytes = [0u8; 32];
    for (chunk, word) in bytes.chunks_exact_mut(4).zip(words) {
        chunk.copy_from_slice(&word.to_ne_bytes());
    }
    bytes
}

/// The copy of the chain, then one dispatch per level (each after the last: they write one
/// buffer), then the cube made visible to the host.
fn record_prefilter(
    device: &ash::Device,
    cmd: vk::CommandBuffer,
    pipeline: &ComputePipeline,
    buffers: &PrefilterBuffers,
    chain_bytes: u64,
    push: impl Fn(u32) -> [u8; 32],
) {
    let region = vk::BufferCopy::default().size(chain_bytes);
    // SAFETY: the command buffer is recording; both buffers are live and large enough.
    unsafe { device.cmd_copy_buffer(cmd, buffers.staging.raw, buffers.chain.raw, &[region]) };
    let buffer_barrier =
        |buffer: vk::Buffer,
         (src_stage, src_access): (vk::PipelineStageFlags2, vk::AccessFlags2),
         (dst_stage, dst_access): (vk::PipelineStageFlags2, vk::AccessFlags2)| {
            vk::BufferMemoryBarrier2::default()
                .buffer(buffer)
                .size(vk::WHOLE_SIZE)
                .src_stage_mask(src_stage)
                .src_access_mask(src_access)
                .dst_stage_mask(dst_stage)
                .dst_access_mask(dst_access)
                .src_queue_family_index(vk::QUEUE_FAMILY_IGNORED)
                .dst_queue_family_index(vk::QUEUE_FAMILY_IGNORED)
        };
    let transfer = (
        vk::PipelineStageFlags2::COPY,
        vk::AccessFlags2::TRANSFER_WRITE,
    );
    let compute_read = (
        vk::PipelineStageFlags2::COMPUTE_SHADER,
        vk::AccessFlags2::SHADER_STORAGE_READ,
    );
    let compute_write = (
        vk::PipelineStageFlags2::COMPUTE_SHADER,
        vk::AccessFlags2::SHADER_STORAGE_WRITE,
    );
    let host_read = (vk::PipelineStageFlags2::HOST, vk::AccessFlags2::HOST_READ);
    barrier(
        device,
        cmd,
        &[],
        &[buffer_barrier(buffers.chain.raw, transfer, compute_read)],
    );
    for level in 0..SPECULAR_LEVELS {
        if level > 0 {
            barrier(
                device,
                cmd,
                &[],
                &[buffer_barrier(
                    buffers.cube.raw,
                    compute_write,
                    compute_write,
                )],
            );
        }
        let size = SPECULAR_FACE_SIZE >> level;
        let groups = (6 * size * size).div_ceil(GROUP_SIZE);
        // SAFETY: recording; the pipeline's set points at the live buffers.
        unsafe { pipeline.record_dispatch(device, cmd, &push(level), groups) };
    }
    barrier(
        device,
        cmd,
        &[],
        &[buffer_barrier(buffers.cube.raw, compute_write, host_read)],
    );
}

/// The cube buffer's levels as `PrefilteredEnvironment::specular` holds them.
fn read_levels(cube: &Buffer, offsets: &[u32]) -> Result<Vec<Vec<[f32; 4]>>> {
    let bytes = cube
        .mapped()
        .ok_or_else(|| Error::Internal("the prefiltered cube is not mapped".into()))?;
    let float = |b: &[u8]| f32::from_ne_bytes([b[0], b[1], b[2], b[3]]);
    let texels: Vec<[f32; 4]> = bytes
        .chunks_exact(16)
        .map(|t| {
            [
                float(&t[0..4]),
                float(&t[4..8]),
                float(&t[8..12]),
                float(&t[12..16]),
            ]
        })
        .collect();
    Ok((0..SPECULAR_LEVELS)
        .map(|level| {
            let size = (SPECULAR_FACE_SIZE >> level) as usize;
            let first = offsets[level as usize] as usize;
            texels[first..first + 6 * size * size].to_vec()
        })
        .collect())
}
