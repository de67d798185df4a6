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
        command::{barrier, buffer_barrier, Scope, SubmitWaitError},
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

/// Where each level's texels start in the cube buffer (in texels), and after the last level
/// where they end: level k is `offsets[k]..offsets[k + 1]`.
fn level_offsets() -> Vec<u32> {
    let mut offsets = vec![0];
    for level in 0..SPECULAR_LEVELS {
        let size = SPECULAR_FACE_SIZE >> level;
        offsets.push(offsets[level as usize] + 6 * size * size);
    }
    offsets
}

impl Renderer {
    /// Prefilters an environment on this renderer's device: the same specular cube as
    /// [`Environment::prefilter`] (the same samples, sums and chain; the two agree to float
    /// rounding, tests/prefilter.rs), made by a compute shader, and the same irradiance.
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
        let offsets = level_offsets();
        let (width, height) = (environment.width(), environment.height());
        let total = offsets[SPECULAR_LEVELS as usize];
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
            let panorama_push = [width, height];
            let pushes = (level_push, panorama_push);
            record_prefilter(
                device,
                cmd,
                &pipelines,
                &buffers,
                (chain_bytes, height),
                &offsets,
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
        let filled = fill(&mut buffers.staging, bytemuck::cast_slice(&chain.texels))
            && fill(&mut buffers.levels, bytemuck::cast_slice(&chain.levels));
        if !filled {
            destroy_buffers(&mut self.context, buffers);
            return Err(Error::Internal(
                "a host-visible prefilter buffer is not mapped".into(),
            ));
        }
        Ok(buffers)
    }
}

/// Copies bytes to the start of a mapped buffer; false when it is not mapped (or smaller).
fn fill(buffer: &mut Buffer, bytes: &[u8]) -> bool {
    match buffer.mapped_mut().and_then(|m| m.get_mut(..bytes.len())) {
        Some(mapped) => {
            mapped.copy_from_slice(bytes);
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
fn push_constants(params: &LevelParams, first_texel: u32, chain_count: u32) -> [u32; 8] {
    [
        params.size,
        first_texel,
        chain_count,
        u32::from(params.mirror),
        params.alpha.to_bits(),
        params.texel_angle.to_bits(),
        params.mirror_lod.to_bits(),
        PREFILTER_SAMPLES,
    ]
}

const COMPUTE_WRITE: Scope = (
    vk::PipelineStageFlags2::COMPUTE_SHADER,
    vk::AccessFlags2::SHADER_STORAGE_WRITE,
);
const HOST_READ: Scope = (vk::PipelineStageFlags2::HOST, vk::AccessFlags2::HOST_READ);

/// The copy of the chain; one dispatch per cube level (each after the last: they write one
/// buffer) and the harmonics' dispatch; then both outputs made visible to the host.
/// `pushes`: the level's push constants, and the panorama's (width, height).
fn record_prefilter(
    device: &ash::Device,
    cmd: vk::CommandBuffer,
    pipelines: &PrefilterPipelines,
    buffers: &PrefilterBuffers,
    (chain_bytes, rows): (u64, u32),
    offsets: &[u32],
    (level_push, panorama_push): (impl Fn(u32) -> [u32; 8], [u32; 2]),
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
        pipelines.irradiance.record_dispatch(
            device,
            cmd,
            bytemuck::bytes_of(&panorama_push),
            rows.div_ceil(GROUP_SIZE),
        )
    };
    for level in 0..SPECULAR_LEVELS {
        if level > 0 {
            let previous = buffer_barrier(buffers.cube.raw, COMPUTE_WRITE, COMPUTE_WRITE);
            barrier(device, cmd, &[], &[previous]);
        }
        let level = level as usize;
        let groups = (offsets[level + 1] - offsets[level]).div_ceil(GROUP_SIZE);
        let push = level_push(level as u32);
        // SAFETY: as above.
        unsafe { (pipelines.cube).record_dispatch(device, cmd, bytemuck::bytes_of(&push), groups) };
    }
    let done = [
        buffer_barrier(buffers.cube.raw, COMPUTE_WRITE, HOST_READ),
        buffer_barrier(buffers.rows.raw, COMPUTE_WRITE, HOST_READ),
    ];
    barrier(device, cmd, &[], &done);
}

/// The rows buffer: per row, nine RGB sums.
fn read_rows(rows: &Buffer, height: u32) -> Result<Vec<[[f32; 3]; 9]>> {
    let rows: Vec<[[f32; 3]; 9]> = mapped_floats(rows, "the irradiance rows")?;
    if rows.len() != height as usize {
        return Err(Error::Internal("the irradiance rows' count".into()));
    }
    Ok(rows)
}

/// The cube buffer's levels as `PrefilteredEnvironment::specular` holds them.
fn read_levels(cube: &Buffer, offsets: &[u32]) -> Result<Vec<Vec<[f32; 4]>>> {
    let texels: Vec<[f32; 4]> = mapped_floats(cube, "the prefiltered cube")?;
    Ok(offsets
        .windows(2)
        .map(|level| texels[level[0] as usize..level[1] as usize].to_vec())
        .collect())
}

/// A host-visible buffer's contents as plain values (copied: the mapping need not be aligned
/// for them).
fn mapped_floats<T: bytemuck::Pod>(buffer: &Buffer, what: &str) -> Result<Vec<T>> {
    let bytes =
        (buffer.mapped()).ok_or_else(|| Error::Internal(format!("{what} are not mapped")))?;
    Ok(bytemuck::pod_collect_to_vec(bytes))
}
