//! The environment prefiltered on the GPU: the panorama's mip chain copied to a storage
//! buffer, one dispatch per specular level (shaders/prefilter.comp) and one projecting the
//! panorama on the harmonics a row per invocation (shaders/irradiance.comp), read back. The
//! same sums as the CPU prefilter ([`Environment::prefilter`]), texel for texel; the CPU
//! adds the rows' projections in double precision.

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
        shader::compute::{IRRADIANCE, PREFILTER},
    },
    scene::{
        irradiance_from_rows, Environment, FlatChain, LevelParams, PrefilteredEnvironment,
        PREFILTER_SAMPLES, SPECULAR_FACE_SIZE, SPECULAR_LEVELS,
    },
};

/// The shader's work group (`local_size_x`).
const GROUP_SIZE: u32 = 64;
/// prefilter.comp's push-constant block: eight 4-byte members.
const PUSH_CONSTANT_SIZE: u32 = 32;

/// The buffers one prefilter uses: the chain's staging and device copies, its level table,
/// and the cube's texels and the rows' projections, which the host reads.
struct PrefilterBuffers {
    staging: Buffer,
    chain: Buffer,
    levels: Buffer,
    cube: Buffer,
    rows: Buffer,
}

impl PrefilterBuffers {
    fn all(self) -> [Buffer; 5] {
        [self.staging, self.chain, self.levels, self.cube, self.rows]
    }
}

/// The two compute pipelines: the cube's levels and the harmonics.
struct PrefilterPipelines {
    cube: ComputePipeline,
    irradiance: ComputePipeline,
}

impl PrefilterPipelines {
    fn create(context: &Context) -> Result<Self> {
        let cube = ComputePipeline::create(
            context,
            &ComputeDesc {
                name: "environment prefilter",
                spirv: PREFILTER,
                storage_buffers: 3,
                push_constant_size: PUSH_CONSTANT_SIZE,
            },
        )?;
        let irradiance = ComputePipeline::create(
            context,
            &ComputeDesc {
                name: "environment irradiance",
                spirv: IRRADIANCE,
                storage_buffers: 2,
                push_constant_size: 8,
            },
        );
        match irradiance {
            Ok(irradiance) => Ok(PrefilterPipelines { cube, irradiance }),
            Err(e) => {
                // SAFETY: nothing was dispatched with it.
                unsafe { cube.destroy(context) };
                Err(e)
            }
        }
    }

    /// # Safety
    /// No submission that dispatched with them is pending.
    unsafe fn destroy(self, context: &Context) {
        // SAFETY: the caller's promise.
        unsafe {
            self.cube.destroy(context);
            self.irradiance.destroy(context);
        }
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
        let (width, height) = (environment.width(), environment.height());
        let buffers = self.prefilter_buffers(&chain, total, height)?;
        let pipelines = match PrefilterPipelines::create(&self.context) {
            Ok(pipelines) => pipelines,
            Err(e) => {
                destroy_buffers(&mut self.context, buffers);
                return Err(e);
            }
        };
        // SAFETY: the sets are new and the buffers were made with STORAGE_BUFFER usage.
        unsafe {
            let cube = [buffers.chain.raw, buffers.levels.raw, buffers.cube.raw];
            pipelines.cube.write_buffers(&self.context, &cube);
            let irradiance = [buffers.chain.raw, buffers.rows.raw];
            pipelines
                .irradiance
                .write_buffers(&self.context, &irradiance);
        }
        let chain_count = chain.levels.len() as u32;
        let record = |device: &ash::Device, cmd: vk::CommandBuffer| {
            let level_push = |level: u32| {
                let params = LevelParams::new(width, height, level);
                push_constants(&params, offsets[level as usize], chain_count)
            };
            let panorama_push = words_bytes([width, height]);
            let pushes = (level_push, panorama_push);
            record_prefilter(
                device,
                cmd,
                &pipelines,
                &buffers,
                (chain_bytes, height),
                pushes,
            );
        };
        // SAFETY: every upload waits, so the upload command buffer is not pending; the
        // buffers and pipelines live until the wait below, or go to `deferred`.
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
                self.deferred.keep_compute(pipelines.cube);
                self.deferred.keep_compute(pipelines.irradiance);
                return Err(self.note_fatal(e));
            }
            Err(SubmitWaitError::NotQueued(e)) => {
                // SAFETY: nothing was queued.
                unsafe { pipelines.destroy(&self.context) };
                destroy_buffers(&mut self.context, buffers);
                return Err(e);
            }
        }
        let specular = read_levels(&buffers.cube, &offsets);
        let rows = read_rows(&buffers.rows, height);
        // SAFETY: the fence signalled: the dispatches are done.
        unsafe { pipelines.destroy(&self.context) };
        destroy_buffers(&mut self.context, buffers);
        Ok(PrefilteredEnvironment {
            specular: specular?,
            irradiance: irradiance_from_rows(width, height, &rows?),
        })
    }

    /// The chain in a staging buffer and a device-local one to copy it to, the level table,
    /// and the host-readable cube.
    fn prefilter_buffers(
        &mut self,
        chain: &FlatChain,
        cube_texels: u32,
        rows: u32,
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
            (
                "environment irradiance rows",
                rows as usize * 27 * 4,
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
        let [staging, device_chain, levels, cube, rows]: [Buffer; 5] = made
            .try_into()
            .map_err(|_| Error::Internal("five prefilter buffers".into()))?;
        let mut buffers = PrefilterBuffers {
            staging,
            chain: device_chain,
            levels,
            cube,
            rows,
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
    words_bytes(words)
}

/// Words as a push-constant block's bytes.
fn words_bytes<const N: usize, const B: usize>(words: [u32; N]) -> [u8; B] {
    let mut bytes = [0u8; B];
    for (chunk, word) in bytes.chunks_exact_mut(4).zip(words) {
        chunk.copy_from_slice(&word.to_ne_bytes());
    }
    bytes
}

/// A buffer barrier over the whole buffer, from one (stage, access) scope to another.
fn buffer_barrier(
    buffer: vk::Buffer,
    (src_stage, src_access): (vk::PipelineStageFlags2, vk::AccessFlags2),
    (dst_stage, dst_access): (vk::PipelineStageFlags2, vk::AccessFlags2),
) -> vk::BufferMemoryBarrier2<'static> {
    vk::BufferMemoryBarrier2::default()
        .buffer(buffer)
        .size(vk::WHOLE_SIZE)
        .src_stage_mask(src_stage)
        .src_access_mask(src_access)
        .dst_stage_mask(dst_stage)
        .dst_access_mask(dst_access)
        .src_queue_family_index(vk::QUEUE_FAMILY_IGNORED)
        .dst_queue_family_index(vk::QUEUE_FAMILY_IGNORED)
}

const COMPUTE_WRITE: (vk::PipelineStageFlags2, vk::AccessFlags2) = (
    vk::PipelineStageFlags2::COMPUTE_SHADER,
    vk::AccessFlags2::SHADER_STORAGE_WRITE,
);
const HOST_READ: (vk::PipelineStageFlags2, vk::AccessFlags2) =
    (vk::PipelineStageFlags2::HOST, vk::AccessFlags2::HOST_READ);

/// The copy of the chain; one dispatch per cube level (each after the last: they write one
/// buffer) and the harmonics' dispatch; then both outputs made visible to the host.
/// `pushes`: the level's push constants, and the panorama's (width, height).
fn record_prefilter(
    device: &ash::Device,
    cmd: vk::CommandBuffer,
    pipelines: &PrefilterPipelines,
    buffers: &PrefilterBuffers,
    (chain_bytes, rows): (u64, u32),
    (level_push, panorama_push): (impl Fn(u32) -> [u8; 32], [u8; 8]),
) {
    let region = vk::BufferCopy::default().size(chain_bytes);
    // SAFETY: the command buffer is recording; both buffers are live and large enough.
    unsafe { device.cmd_copy_buffer(cmd, buffers.staging.raw, buffers.chain.raw, &[region]) };
    let transfer = (
        vk::PipelineStageFlags2::COPY,
        vk::AccessFlags2::TRANSFER_WRITE,
    );
    let compute_read = (
        vk::PipelineStageFlags2::COMPUTE_SHADER,
        vk::AccessFlags2::SHADER_STORAGE_READ,
    );
    let chain_ready = buffer_barrier(buffers.chain.raw, transfer, compute_read);
    barrier(device, cmd, &[], &[chain_ready]);
    // SAFETY: recording; the pipelines' sets point at live buffers (and below).
    unsafe {
        pipelines
            .irradiance
            .record_dispatch(device, cmd, &panorama_push, rows.div_ceil(GROUP_SIZE))
    };
    for level in 0..SPECULAR_LEVELS {
        if level > 0 {
            let previous = buffer_barrier(buffers.cube.raw, COMPUTE_WRITE, COMPUTE_WRITE);
            barrier(device, cmd, &[], &[previous]);
        }
        let size = SPECULAR_FACE_SIZE >> level;
        let groups = (6 * size * size).div_ceil(GROUP_SIZE);
        // SAFETY: as above.
        unsafe {
            pipelines
                .cube
                .record_dispatch(device, cmd, &level_push(level), groups)
        };
    }
    let done = [
        buffer_barrier(buffers.cube.raw, COMPUTE_WRITE, HOST_READ),
        buffer_barrier(buffers.rows.raw, COMPUTE_WRITE, HOST_READ),
    ];
    barrier(device, cmd, &[], &done);
}

/// The rows buffer: per row, nine RGB sums.
fn read_rows(rows: &Buffer, height: u32) -> Result<Vec<[[f32; 3]; 9]>> {
    let bytes = rows
        .mapped()
        .ok_or_else(|| Error::Internal("the irradiance rows are not mapped".into()))?;
    let float = |b: &[u8]| f32::from_ne_bytes([b[0], b[1], b[2], b[3]]);
    let rows: Vec<[[f32; 3]; 9]> = bytes
        .chunks_exact(27 * 4)
        .map(|row| std::array::from_fn(|i| std::array::from_fn(|c| float(&row[4 * (3 * i + c)..]))))
        .collect();
    if rows.len() != height as usize {
        return Err(Error::Internal("the irradiance rows' count".into()));
    }
    Ok(rows)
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
