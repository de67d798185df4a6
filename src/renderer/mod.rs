//! The renderer an engine or the CLI uses: owns the GPU context and every resource made on it,
//! uploads meshes and materials once, and renders frames (lists of draws) into host memory,
//! with several frames in flight.
//!
//! Soundness rules, kept by every method here:
//! - a frame slot is written, and its targets or buffers freed, only when it is idle (its
//!   fence waited on); meshes and materials are destroyed only when no frame is in flight;
//! - after a timeout or a lost device the renderer is lost: every call returns
//!   [`Error::Lost`], and nothing a pending submission may use is destroyed before the device
//!   is idle (or ever, when the device is lost);
//! - `Drop` waits for the device to go idle before it destroys anything.

use std::{
    mem::ManuallyDrop,
    path::PathBuf,
    sync::{
        atomic::{AtomicU32, Ordering},
        Arc,
    },
    time::Duration,
};

use ash::vk;
use image::{Rgba32FImage, RgbaImage};

use crate::{
    error::{Error, Result},
    gpu::{
        command::Commands,
        context::{Context, ContextDesc, DeviceInfo, RawVulkan, ValidationLog},
        frame::{self, DrawCall, DrawState, FrameCommands, HostPixels, TargetKey},
        image::Image,
        pipeline::{DepthPass, MeshPipeline, PipelineKey, PipelineKind, MAX_FRAME_SLOTS},
        pipeline_cache,
        upload::Deferred,
    },
    scene::{srgb_decode, MAX_LIGHTS},
};

mod desc;
#[cfg(feature = "measure")]
pub(crate) mod measure;
mod record;
mod resources;
mod slot;
pub(crate) mod uniforms;

pub use crate::gpu::context::DeviceSelector;
pub use desc::{Draw, FrameDesc, MaterialHandle, MeshHandle, RendererDesc};
use record::Ring;
pub use record::{ExternalDepth, ExternalTarget, TargetLoad};
use resources::{GpuMaterial, GpuMesh};
use slot::{FrameSlot, InFlight};
use uniforms::{DrawUniforms, FrameUniforms};

/// A frame submitted with [`Renderer::submit`] and not yet waited for. Hand it to
/// [`Renderer::wait`] for the image; dropping it discards the frame.
#[must_use = "a submitted frame is read back by Renderer::wait"]
#[derive(Debug)]
pub struct Pending {
    renderer: u32,
    serial: u64,
    slot: usize,
    /// The slot (or the finished list) holds a `Weak` to this: a dropped `Pending` tells the
    /// renderer that nobody will read its frame.
    _alive: Arc<()>,
}

impl Pending {
    /// The frame's number in submission order, from 0.
    pub fn serial(&self) -> u64 {
        self.serial
    }
}

/// A frame read back from its slot before its `Pending` was waited for.
struct Finished {
    serial: u64,
    waiter: std::sync::Weak<()>,
    frame: ReadFrame,
}

/// What a frame's colour target is, and so what its readback gives.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Output {
    /// sRGB bytes: `submit`/`wait`, `render`.
    Srgb8,
    /// Linear f32: `submit_linear`/`wait_linear`.
    Linear,
    /// sRGB bytes and the float normal and position targets: `Measure::render_measured`.
    #[cfg_attr(not(feature = "measure"), allow(dead_code))]
    Measured,
}

/// A frame's colour as read back.
enum FrameColor {
    Srgb8(RgbaImage),
    Linear(Rgba32FImage),
}

/// Everything read back of one frame.
struct ReadFrame {
    color: FrameColor,
    /// Read only by `Measure::render_measured`.
    #[cfg_attr(not(feature = "measure"), allow(dead_code))]
    normals: Vec<[f32; 4]>,
    #[cfg_attr(not(feature = "measure"), allow(dead_code))]
    positions: Vec<[f32; 4]>,
    gpu_ms: Option<f64>,
}

/// Why the renderer refuses further work.
#[derive(Clone, Debug)]
struct LostState {
    cause: String,
    device_lost: bool,
}

static NEXT_RENDERER_ID: AtomicU32 = AtomicU32::new(1);

/// Renders meshes offscreen and reads the frames back.
///
/// Resources live in the renderer and are addressed by handles, so that nothing can outlive
/// the device: dropping the renderer destroys them all, then the device.
pub struct Renderer {
    context: Context,
    id: u32,
    /// Taken out and destroyed once, in `Drop`.
    upload_commands: ManuallyDrop<Commands>,
    /// Taken out and destroyed once, in `Drop`, after everything made from its layouts.
    pipeline: ManuallyDrop<MeshPipeline>,
    /// One sampler per distinct description the materials ask for (few: most share the
    /// default), made at upload and kept to the end.
    samplers: Vec<(crate::scene::SamplerDesc, vk::Sampler)>,
    depth_format: vk::Format,
    /// Whether 16-bit normal maps can be filtered linearly; if not they are uploaded as 8-bit.
    filter_16_bit: bool,
    /// Whether the device renders to the RGBA32F targets measured frames use.
    aux_targets: bool,
    /// The 1×1 white albedo and flat normal map of materials without textures. Empty only
    /// while `Renderer::new` runs.
    defaults: Vec<Image>,
    slots: Vec<FrameSlot>,
    next_slot: usize,
    next_serial: u64,
    finished: Vec<Finished>,
    /// The per-frame buffers `record` writes, one per engine frame index.
    ring: Ring,
    meshes: Vec<Option<GpuMesh>>,
    materials: Vec<Option<GpuMaterial>>,
    deferred: Deferred,
    lost: Option<LostState>,
    last_gpu_ms: Option<f64>,
    /// Draw with the one pipeline that reads the method from a uniform (for measurement).
    uniform_method: bool,
    // The switches of `measure::Measure` (`relief bench --compare-*`): the defaults are the
    // fastest paths measured, and every setting draws the same image.
    /// Draw a depth pre-pass before shading (off by default: measured slower).
    depth_prepass: bool,
    /// Cull the back faces of closed meshes seen from outside (the default).
    cull_closed: bool,
    /// Draw a frame of one convex mesh, culled, without the depth test (the default).
    convex_without_depth: bool,
    /// See [`Renderer::read_targets_in_place`].
    read_in_place: bool,
    /// Where the pipeline cache is kept (`RendererDesc::pipeline_cache`).
    cache_file: Option<PathBuf>,
    /// What the cache file held when read (or was last written with).
    cache_loaded: Vec<u8>,
    /// What the renderer chose to ignore or work around, for the caller to show.
    notes: Vec<String>,
}

fn check_slot_count(slot_count: usize) -> Result<()> {
    if !(1..=MAX_FRAME_SLOTS as usize).contains(&slot_count) {
        return Err(Error::InvalidInput(format!(
            "frames in flight: {slot_count}; a renderer has 1 to {MAX_FRAME_SLOTS}"
        )));
    }
    Ok(())
}

fn pick_depth_format(context: &Context) -> Result<vk::Format> {
    frame::DEPTH_FORMATS
        .into_iter()
        .find(|&format| {
            context
                .optimal_features(format)
                .contains(vk::FormatFeatureFlags::DEPTH_STENCIL_ATTACHMENT)
        })
        .ok_or_else(|| Error::Unsupported("the device supports no depth format".into()))
}

/// Checks the formats relief cannot do without; says which is missing.
fn check_formats(context: &Context) -> Result<()> {
    use vk::FormatFeatureFlags as F;
    let needs = [
        (
            frame::COLOR_FORMAT,
            F::COLOR_ATTACHMENT | F::TRANSFER_SRC,
            "the sRGB colour target (R8G8B8A8_SRGB) as an attachment copied from",
        ),
        (
            vk::Format::R8G8B8A8_SRGB,
            F::SAMPLED_IMAGE | F::SAMPLED_IMAGE_FILTER_LINEAR | F::TRANSFER_DST,
            "albedo textures (R8G8B8A8_SRGB) sampled with linear filtering",
        ),
        (
            vk::Format::R8G8B8A8_UNORM,
            F::SAMPLED_IMAGE | F::SAMPLED_IMAGE_FILTER_LINEAR | F::TRANSFER_DST,
            "normal maps (R8G8B8A8_UNORM) sampled with linear filtering",
        ),
    ];
    for (format, features, what) in needs {
        if !context.optimal_features(format).contains(features) {
            return Err(Error::Unsupported(format!(
                "device {} cannot use {what}",
                context.info.name
            )));
        }
    }
    Ok(())
}

impl Renderer {
    /// Creates the device, the pipeline layouts, the frame slots and the default textures.
    ///
    /// # Errors
    /// No loader, no (matching) device, a missing validation layer, a missing format, a
    /// `frames_in_flight` outside 1..=8, or a failed Vulkan call.
    pub fn new(desc: &RendererDesc) -> Result<Self> {
        let slot_count = desc.frames_in_flight;
        check_slot_count(slot_count)?;
        let mut context = Context::new(&ContextDesc {
            device: desc.device.clone(),
            validation: desc.validation,
        })?;
        context.fence_timeout = desc.fence_timeout;
        let cache_file = desc
            .pipeline_cache
            .as_ref()
            .map(|dir| context.cache_identity.file_in(dir));
        Renderer::on_context(context, slot_count, cache_file)
    }

    /// Makes the pipeline layouts, the frame slots and the default textures on a context.
    fn on_context(
        context: Context,
        slot_count: usize,
        cache_file: Option<PathBuf>,
    ) -> Result<Self> {
        let mut notes = Vec::new();
        let cache_data = match &cache_file {
            Some(path) => match pipeline_cache::load(path, &context.cache_identity) {
                Ok(data) => data.unwrap_or_default(),
                Err(why) => {
                    notes.push(format!("pipeline cache ignored: {why}"));
                    Vec::new()
                }
            },
            None => Vec::new(),
        };
        check_formats(&context)?;
        let depth_format = pick_depth_format(&context)?;
        let filter_16_bit = context
            .optimal_features(vk::Format::R16G16B16A16_UNORM)
            .contains(
                vk::FormatFeatureFlags::SAMPLED_IMAGE
                    | vk::FormatFeatureFlags::SAMPLED_IMAGE_FILTER_LINEAR,
            );
        let aux_targets = context
            .optimal_features(frame::AUX_FORMAT)
            .contains(vk::FormatFeatureFlags::COLOR_ATTACHMENT);
        let upload_commands = Commands::create(&context, "upload")?;
        let pipeline = match MeshPipeline::create(&context, frame::AUX_FORMAT, &cache_data) {
            Ok(pipeline) => pipeline,
            Err(e) => {
                // SAFETY: nothing was submitted.
                unsafe { upload_commands.destroy(&context) };
                return Err(e);
            }
        };
        if pipeline.cache_refused {
            notes.push("pipeline cache ignored: the driver refused its data".into());
        }
        // From here on, a failure returns early and Drop destroys whatever exists.
        let mut renderer = Renderer {
            context,
            id: NEXT_RENDERER_ID.fetch_add(1, Ordering::Relaxed),
            upload_commands: ManuallyDrop::new(upload_commands),
            pipeline: ManuallyDrop::new(pipeline),
            samplers: Vec::new(),
            depth_format,
            filter_16_bit,
            aux_targets,
            defaults: Vec::new(),
            slots: Vec::with_capacity(slot_count),
            next_slot: 0,
            next_serial: 0,
            finished: Vec::new(),
            ring: Ring::new(slot_count),
            meshes: Vec::new(),
            materials: Vec::new(),
            deferred: Deferred::default(),
            lost: None,
            last_gpu_ms: None,
            uniform_method: false,
            depth_prepass: false,
            cull_closed: true,
            convex_without_depth: true,
            read_in_place: true,
            cache_file,
            cache_loaded: cache_data,
            notes,
        };
        for index in 0..slot_count {
            let slot = FrameSlot::create(&mut renderer.context, &renderer.pipeline, index)?;
            renderer.slots.push(slot);
        }
        renderer.defaults = renderer.upload_default_textures()?;
        Ok(renderer)
    }

    /// A renderer on an engine's Vulkan device. relief makes its own memory allocator,
    /// pipelines, buffers and textures on the device, submits uploads (and frames of the
    /// owned path, [`Renderer::render`]) to `raw.queue`, and on drop destroys only what it made.
    /// `frames_in_flight` (1 to 8) is both the owned path's slots and the size of the ring
    /// [`Renderer::begin_frame`] chooses from.
    ///
    /// # Safety
    /// The caller promises that:
    /// - every handle in `raw` is valid, and `device` was created from `instance` and
    ///   `physical_device` with `queue` in `queue_family`; all outlive the renderer;
    /// - `instance_api_version` and `enabled_features` say truly what the instance and device
    ///   were created with (Vulkan cannot be asked which features were enabled; relief checks
    ///   that they are 1.3 and have dynamicRendering and synchronization2);
    /// - no other thread uses `queue` while a `Renderer` method runs or the renderer drops
    ///   (relief submits uploads to it and waits for it: `vkQueueSubmit` and
    ///   `vkQueueWaitIdle` need the queue externally synchronised);
    /// - the command buffers [`Renderer::record`] wrote into have finished executing before
    ///   the renderer drops or destroys a mesh or material they draw.
    ///
    /// relief allocates device memory of its own (gpu-allocator blocks), which counts against
    /// the device's `maxMemoryAllocationCount` with the engine's. It has no debug messenger on
    /// a borrowed device and names no objects: validation messages go to the engine's
    /// messenger, and [`Renderer::validation_log`] holds only relief's own reports
    /// (allocations alive at teardown). If waiting for the queue fails at drop, relief leaks
    /// everything it made on the device rather than destroy what may be in use.
    ///
    /// # Errors
    /// [`Error::Unsupported`] naming what is missing (Vulkan 1.3, a graphics queue family,
    /// dynamicRendering, synchronization2, a format relief needs), [`Error::InvalidInput`]
    /// for null handles or a `frames_in_flight` outside 1..=8, or a failed Vulkan call.
    pub unsafe fn from_raw(raw: RawVulkan, frames_in_flight: usize) -> Result<Self> {
        check_slot_count(frames_in_flight)?;
        // SAFETY: the caller's promise, passed on.
        let context = unsafe { Context::from_raw(raw) }?;
        Renderer::on_context(context, frames_in_flight, None)
    }

    /// Writes the driver's pipeline cache to the `RendererDesc::pipeline_cache` directory,
    /// when there is one and a pipeline was compiled since it was read, atomically (a
    /// temporary file renamed into place). Returns the file written, if any.
    ///
    /// # Errors
    /// A failed `vkGetPipelineCacheData`, or the file could not be written.
    pub fn save_pipeline_cache(&mut self) -> Result<Option<PathBuf>> {
        self.check_usable()?;
        let Some(path) = self.cache_file.clone() else {
            return Ok(None);
        };
        if !self.pipeline.built_new {
            return Ok(None);
        }
        let data = self.pipeline.cache_data(&self.context)?;
        // Pipelines found in the cache leave it as it was read: no need to write it again.
        if data == self.cache_loaded {
            self.pipeline.built_new = false;
            return Ok(None);
        }
        pipeline_cache::save(&path, &data)?;
        self.cache_loaded = data;
        self.pipeline.built_new = false;
        Ok(Some(path))
    }

    /// What the renderer ignored or worked around at creation (a damaged pipeline cache),
    /// one line each, for the caller to show as warnings.
    pub fn notes(&self) -> &[String] {
        &self.notes
    }

    /// The device the renderer runs on.
    pub fn device_info(&self) -> &DeviceInfo {
        self.context.device_info()
    }

    /// The validation layer's warnings and errors. The log is shared: keep it to read the
    /// messages the layer gives while the renderer is dropped (leaked objects).
    pub fn validation_log(&self) -> Arc<ValidationLog> {
        self.context.validation_log()
    }

    /// The largest frame or texture side the device takes.
    pub fn max_image_side(&self) -> u32 {
        self.context
            .limits
            .max_image_dimension2_d
            .min(self.context.limits.max_framebuffer_width)
            .min(self.context.limits.max_framebuffer_height)
    }

    /// The sample counts frames can use on this device (colour and depth both), ascending.
    pub fn supported_sample_counts(&self) -> Vec<u32> {
        let limits = &self.context.limits;
        let both = limits.framebuffer_color_sample_counts & limits.framebuffer_depth_sample_counts;
        [1u32, 2, 4, 8, 16, 32, 64]
            .into_iter()
            .filter(|&n| both.contains(vk::SampleCountFlags::from_raw(n)))
            .collect()
    }

    /// How many frames can be in flight at once (`RendererDesc::frames_in_flight`).
    pub fn frames_in_flight(&self) -> usize {
        self.slots.len()
    }

    /// Changes how long fence waits may take before they fail with [`Error::Timeout`].
    pub fn set_fence_timeout(&mut self, timeout: Duration) {
        self.context.fence_timeout = timeout;
    }

    /// Whether an earlier timeout or device loss made the renderer unusable.
    pub fn is_lost(&self) -> bool {
        self.lost.is_some()
    }

    /// Renders one frame and reads it back: RGBA8, sRGB-encoded, top row first. The same as
    /// [`Renderer::submit`] then [`Renderer::wait`].
    ///
    /// # Errors
    /// As [`Renderer::submit`] and [`Renderer::wait`].
    pub fn render(&mut self, frame: &FrameDesc) -> Result<RgbaImage> {
        let pending = self.submit(frame)?;
        self.wait(pending)
    }

    /// Builds the pipelines a frame like this one will draw with (its method, light count,
    /// sample count and colour target), so that the first `submit` does not: for engines that
    /// warm up before their first frame, and to time start-up by stage.
    ///
    /// # Errors
    /// As [`Renderer::submit`]'s checks, or a failed pipeline creation.
    pub fn prepare(&mut self, frame: &FrameDesc) -> Result<()> {
        self.check_usable()?;
        let samples = self.validate_frame(frame)?;
        self.pipeline_for(
            frame,
            false,
            samples,
            frame::COLOR_FORMAT,
            self.depth_format,
        )?;
        Ok(())
    }

    /// Records the frame's draws and submits them without waiting. Up to `frames_in_flight`
    /// frames render at once; submitting when every slot is busy first waits for the oldest
    /// frame and keeps its image for its [`Renderer::wait`].
    ///
    /// # Errors
    /// Checked before anything is submitted, leaving the renderer usable: a size of zero or
    /// over the device limit, an unsupported sample count, an invalid camera or light, more
    /// than 8 lights, a destroyed or foreign handle, an index range outside its mesh. A failed
    /// submission, a timeout or a lost device (the last two make the renderer lost).
    pub fn submit(&mut self, frame: &FrameDesc) -> Result<Pending> {
        self.submit_frame(frame, Output::Srgb8)
    }

    /// Waits for a submitted frame and returns its image. Frames can be waited for in any
    /// order. The GPU time of the frame is then [`Renderer::last_gpu_ms`].
    ///
    /// # Errors
    /// A `Pending` of another renderer, already waited for or of [`Renderer::submit_linear`],
    /// a timeout, a lost device, or a renderer lost earlier.
    pub fn wait(&mut self, pending: Pending) -> Result<RgbaImage> {
        match self.wait_frame(pending)?.color {
            FrameColor::Srgb8(image) => Ok(image),
            FrameColor::Linear(_) => Err(Error::InvalidInput(
                "a frame of submit_linear: wait for it with wait_linear".into(),
            )),
        }
    }

    /// As [`Renderer::submit`], into a float colour target: the frame's linear light (before
    /// sRGB encoding) in f32, for 16-bit and float outputs. The background is the linear value
    /// of `FrameDesc::background`. Wait for it with [`Renderer::wait_linear`].
    ///
    /// # Errors
    /// As [`Renderer::submit`], and a device that cannot render to RGBA32F.
    pub fn submit_linear(&mut self, frame: &FrameDesc) -> Result<Pending> {
        self.submit_frame(frame, Output::Linear)
    }

    /// Waits for a frame of [`Renderer::submit_linear`] and returns its linear colour.
    ///
    /// # Errors
    /// As [`Renderer::wait`], and a frame of [`Renderer::submit`].
    pub fn wait_linear(&mut self, pending: Pending) -> Result<Rgba32FImage> {
        match self.wait_frame(pending)?.color {
            FrameColor::Linear(image) => Ok(image),
            FrameColor::Srgb8(_) => Err(Error::InvalidInput(
                "a frame of submit: wait for it with wait".into(),
            )),
        }
    }

    /// GPU time of the last frame waited for (its clear and draws), from timestamp queries.
    pub fn last_gpu_ms(&self) -> Option<f64> {
        self.last_gpu_ms
    }

    fn check_usable(&self) -> Result<()> {
        match &self.lost {
            Some(lost) => Err(Error::Lost(lost.cause.clone())),
            None => Ok(()),
        }
    }

    /// Marks the renderer lost after a timeout or device loss; passes the error on.
    fn note_fatal(&mut self, error: Error) -> Error {
        if error.is_fatal() && self.lost.is_none() {
            self.lost = Some(LostState {
                cause: error.to_string(),
                device_lost: matches!(error, Error::DeviceLost(_)),
            });
        }
        error
    }

    /// Checks a frame against the device and the renderer's handles; nothing is touched.
    fn validate_frame(&self, frame: &FrameDesc) -> Result<vk::SampleCountFlags> {
        let (width, height) = (frame.width, frame.height);
        let max = self.max_image_side();
        if width == 0 || height == 0 || width > max || height > max {
            return Err(Error::InvalidSize {
                width,
                height,
                reason: format!("each side must be 1..={max} on {}", self.context.info.name),
            });
        }
        let supported = self.supported_sample_counts();
        if !supported.contains(&frame.samples) {
            return Err(Error::Unsupported(format!(
                "{} samples per pixel: {} supports {supported:?}",
                frame.samples, self.context.info.name
            )));
        }
        frame.camera.validate()?;
        if frame.lights.len() > MAX_LIGHTS {
            return Err(Error::InvalidInput(format!(
                "{} lights in a frame; at most {MAX_LIGHTS}",
                frame.lights.len()
            )));
        }
        for light in &frame.lights {
            light.validate()?;
        }
        if !frame.ambient.is_finite() || frame.ambient.min_element() < 0.0 {
            return Err(Error::InvalidInput(format!(
                "ambient light {} must be finite and not negative",
                frame.ambient
            )));
        }
        let record = size_of::<DrawUniforms>() as u64;
        let most_draws = u64::from(self.context.limits.max_storage_buffer_range) / record;
        if frame.draws.len() as u64 > most_draws {
            return Err(Error::InvalidInput(format!(
                "{} draws in a frame; {} takes at most {most_draws}",
                frame.draws.len(),
                self.context.info.name
            )));
        }
        for (i, draw) in frame.draws.iter().enumerate() {
            let mesh = self.mesh(draw.mesh)?;
            self.material(draw.material)?;
            if let Some(range) = &draw.indices {
                if range.start > range.end
                    || range.end > mesh.index_count
                    || range.start % 3 != 0
                    || range.end % 3 != 0
                {
                    return Err(Error::InvalidInput(format!(
                        "draw {i}: indices {range:?} are not whole triangles of its mesh's {}",
                        mesh.index_count
                    )));
                }
            }
            if !draw.model.is_finite() {
                return Err(Error::InvalidInput(format!(
                    "draw {i}: the model matrix is not finite"
                )));
            }
            // Its inverse transpose carries the normals: a singular matrix has none.
            if draw.model.determinant() == 0.0 {
                return Err(Error::InvalidInput(format!(
                    "draw {i}: the model matrix is singular (determinant 0)"
                )));
            }
        }
        Ok(vk::SampleCountFlags::from_raw(frame.samples))
    }

    /// The pipelines a frame draws with (depth pre-pass, shading), into attachments of
    /// these formats.
    fn pipeline_for(
        &mut self,
        frame: &FrameDesc,
        with_aux: bool,
        samples: vk::SampleCountFlags,
        color_format: vk::Format,
        depth_format: vk::Format,
    ) -> Result<(Option<vk::Pipeline>, vk::Pipeline)> {
        let kind = if with_aux {
            PipelineKind::Aux
        } else if self.uniform_method {
            PipelineKind::UniformMethod
        } else {
            PipelineKind::Method {
                code: frame.method.shader_code(),
                one_light: frame.lights.len() == 1,
                directional: frame
                    .lights
                    .iter()
                    .all(|light| matches!(light.kind, crate::scene::LightKind::Directional { .. })),
            }
        };
        let key = |pass| PipelineKey {
            kind,
            samples,
            color_format,
            depth_format,
            pass,
        };
        let built = if self.depth_prepass {
            self.pipeline
                .get(&self.context, key(DepthPass::Prepass))
                .and_then(|depth| {
                    let shade = self
                        .pipeline
                        .get(&self.context, key(DepthPass::AfterPrepass))?;
                    Ok((Some(depth), shade))
                })
        } else {
            let shade = self.pipeline.get(&self.context, key(DepthPass::Single));
            shade.map(|shade| (None, shade))
        };
        built.map_err(|e| self.note_fatal(e))
    }

    /// Each draw's record for the draw buffer and its call (of a validated frame).
    /// `own_depth`: the depth image is relief's, cleared for this frame; an engine's depth
    /// holds other geometry, so no draw may leave the depth test out.
    fn draw_calls(
        &self,
        frame: &FrameDesc,
        own_depth: bool,
    ) -> Result<(Vec<DrawUniforms>, Vec<DrawCall>)> {
        let aspect = frame.width as f32 / frame.height as f32;
        let view_projection = (
            frame.camera.view_f64(),
            frame.camera.projection(aspect).as_dmat4(),
        );
        let mut records = Vec::with_capacity(frame.draws.len());
        let mut calls = Vec::with_capacity(frame.draws.len());
        for (i, draw) in frame.draws.iter().enumerate() {
            let mesh = self.mesh(draw.mesh)?;
            let material = self.material(draw.material)?;
            let range = draw.indices.clone().unwrap_or(0..mesh.index_count);
            let whole = range.start == 0 && range.end == mesh.index_count;
            let cull = if !material.desc.double_sided {
                // glTF's doubleSided: false. The front face is counter-clockwise, and a
                // mirroring model matrix reverses the winding (glTF's rule as well).
                Some(match draw.model.determinant() < 0.0 {
                    false => vk::CullModeFlags::BACK,
                    true => vk::CullModeFlags::FRONT,
                })
            } else {
                match mesh.closed {
                    Some(winding) if whole && self.cull_closed => {
                        inward_faces(winding, draw.model, mesh.bounds, &frame.camera)
                    }
                    _ => None,
                }
            };
            // One convex mesh seen from outside, its inward faces culled: no two fragments
            // meet in a pixel. Not with the pre-pass, whose second pass tests for equality.
            let depth_test = !(self.convex_without_depth
                && own_depth
                && !self.depth_prepass
                && frame.draws.len() == 1
                && mesh.convex
                && material.desc.double_sided
                && cull.is_some());
            records.push(DrawUniforms::new(
                frame,
                view_projection,
                draw.model,
                &material.desc,
            ));
            calls.push(DrawCall {
                material_set: material.descriptor_set,
                vertex_buffer: mesh.vertices.raw,
                index_buffer: mesh.indices.raw,
                first_index: range.start,
                index_count: range.end - range.start,
                draw_index: i as u32,
                cull: cull.unwrap_or(vk::CullModeFlags::NONE),
                depth_test,
            });
        }
        Ok((records, calls))
    }

    fn submit_frame(&mut self, frame: &FrameDesc, output: Output) -> Result<Pending> {
        self.check_usable()?;
        let samples = self.validate_frame(frame)?;
        if output != Output::Srgb8 && !self.aux_targets {
            return Err(Error::Unsupported(format!(
                "{} cannot render to RGBA32F targets (linear and measured frames)",
                self.context.info.name
            )));
        }
        let slot_index = self.next_slot;
        self.retire(slot_index)?;
        let with_aux = output == Output::Measured;
        let color_format = match output {
            Output::Linear => frame::LINEAR_FORMAT,
            Output::Srgb8 | Output::Measured => frame::COLOR_FORMAT,
        };
        let (depth_pipeline, pipeline) =
            self.pipeline_for(frame, with_aux, samples, color_format, self.depth_format)?;
        let (records, calls) = self.draw_calls(frame, true)?;
        let key = TargetKey {
            width: frame.width,
            height: frame.height,
            samples,
            color_format,
            aux: with_aux,
            read_in_place: self.read_in_place,
        };
        let slot = &mut self.slots[slot_index];
        let prepared = slot
            .buffers
            .reserve_draws(&mut self.context, records.len())
            .and_then(|()| slot.target(&mut self.context, key, self.depth_format))
            .and_then(|target| {
                slot.buffers.write(&FrameUniforms::new(frame), &records)?;
                Ok(target)
            });
        let target_index = prepared.map_err(|e| self.note_fatal(e))?;
        let slot = &self.slots[slot_index];
        let commands = FrameCommands {
            target: &slot.targets[target_index],
            clear: srgb_to_linear(frame.background),
            draw: DrawState {
                depth_pipeline,
                pipeline,
                layout: self.pipeline.layout,
                frame_set: slot.buffers.frame_set,
                draws: &calls,
            },
            timestamps: (slot.timestamps != vk::QueryPool::null()).then_some(slot.timestamps),
        };
        // SAFETY: the slot is idle (retired above), so its command buffer is not pending; the
        // target, buffers and sets recorded stay alive while the frame is in flight (slots are
        // retired before reuse, meshes and materials only destroyed with no frame in flight).
        let submitted = unsafe {
            slot.commands
                .submit(&self.context, "submitting a frame", |device, cmd| {
                    frame::record_frame(device, cmd, &commands);
                })
        };
        submitted.map_err(|e| self.note_fatal(e))?;
        let alive = Arc::new(());
        let serial = self.next_serial;
        self.next_serial += 1;
        self.slots[slot_index].in_flight = Some(InFlight {
            serial,
            target: target_index,
            waiter: Arc::downgrade(&alive),
        });
        self.next_slot = (slot_index + 1) % self.slots.len();
        Ok(Pending {
            renderer: self.id,
            serial,
            slot: slot_index,
            _alive: alive,
        })
    }

    /// Waits for the slot's frame, if one is in flight, and keeps its image when its
    /// `Pending` is still held. Afterwards the slot is idle.
    fn retire(&mut self, slot_index: usize) -> Result<()> {
        let Some(in_flight) = &self.slots[slot_index].in_flight else {
            return Ok(());
        };
        let wanted = in_flight.waiter.upgrade().is_some();
        let (in_flight, frame) = self.finish_slot(slot_index, wanted)?;
        if let Some(frame) = frame {
            self.finished.push(Finished {
                serial: in_flight.serial,
                waiter: in_flight.waiter,
                frame: frame?,
            });
        }
        // Frames whose Pending was dropped are nobody's any more.
        self.finished.retain(|f| f.waiter.strong_count() > 0);
        Ok(())
    }

    /// Waits for every frame in flight (keeping the images still wanted).
    fn retire_all(&mut self) -> Result<()> {
        for slot in 0..self.slots.len() {
            self.retire(slot)?;
        }
        Ok(())
    }

    /// Waits for the slot's fence and, when `read`, reads its target back. After a
    /// successful wait the slot is idle whatever the reading gives: its `InFlight` is
    /// returned to the caller.
    fn finish_slot(
        &mut self,
        slot_index: usize,
        read: bool,
    ) -> Result<(InFlight, Option<Result<ReadFrame>>)> {
        let waited = self.slots[slot_index]
            .commands
            .wait(&self.context, "a frame to finish");
        waited.map_err(|e| self.note_fatal(e))?;
        let in_flight = self.slots[slot_index]
            .in_flight
            .take()
            .ok_or_else(|| Error::Internal("finishing an idle frame slot".into()))?;
        if !read {
            return Ok((in_flight, None));
        }
        let slot = &self.slots[slot_index];
        let target = &slot.targets[in_flight.target];
        let read = (|| {
            let (width, height) = (target.key.width, target.key.height);
            let pixels = target.color.pixels()?;
            let color = match target.key.color_format {
                frame::LINEAR_FORMAT => FrameColor::Linear(read_linear(&pixels, width, height)?),
                _ => FrameColor::Srgb8(read_color(&pixels, width, height)?),
            };
            let mut floats = target
                .aux
                .iter()
                .map(|aux| Ok(read_floats(&aux.pixels()?)))
                .collect::<Result<Vec<_>>>()?
                .into_iter();
            Ok(ReadFrame {
                color,
                normals: floats.next().unwrap_or_default(),
                positions: floats.next().unwrap_or_default(),
                gpu_ms: slot.gpu_ms(&self.context)?,
            })
        })();
        let read = read.map_err(|e| self.note_fatal(e));
        Ok((in_flight, Some(read)))
    }

    fn wait_frame(&mut self, pending: Pending) -> Result<ReadFrame> {
        self.check_usable()?;
        if pending.renderer != self.id {
            return Err(Error::InvalidHandle(
                "a pending frame of another renderer".into(),
            ));
        }
        let frame = if let Some(i) = self
            .finished
            .iter()
            .position(|f| f.serial == pending.serial)
        {
            self.finished.swap_remove(i).frame
        } else {
            let slot = pending.slot;
            let ours = self.slots[slot]
                .in_flight
                .as_ref()
                .is_some_and(|f| f.serial == pending.serial);
            if !ours {
                return Err(Error::Internal(format!(
                    "frame {} is neither in flight nor finished",
                    pending.serial
                )));
            }
            let (_, frame) = self.finish_slot(slot, true)?;
            frame.ok_or_else(|| Error::Internal("a read frame has no image".into()))??
        };
        self.last_gpu_ms = frame.gpu_ms;
        Ok(frame)
    }
}

/// The faces to cull (the inward ones) when a closed mesh is drawn whole in front of the
/// near plane: every corner of its world-space bounds is further along the view than the
/// near plane. Then every ray from the eye enters the mesh through an outward face first,
/// which is drawn (or lies past the far plane with all that is behind it), so the inward
/// faces are never seen; a near plane that cut the mesh open would show them. `None` draws
/// both sides.
fn inward_faces(
    winding: crate::scene::Winding,
    model: glam::DMat4,
    (min, max): (glam::Vec3, glam::Vec3),
    camera: &crate::Camera,
) -> Option<vk::CullModeFlags> {
    let eye = camera.eye.as_dvec3();
    let forward = (camera.target.as_dvec3() - eye).normalize_or_zero();
    let nearest = (0..8)
        .map(|k| {
            let pick = |bit: u32, lo: f32, hi: f32| f64::from(if k & bit == 0 { lo } else { hi });
            let corner = glam::DVec3::new(
                pick(1, min.x, max.x),
                pick(2, min.y, max.y),
                pick(4, min.z, max.z),
            );
            (model.transform_point3(corner) - eye).dot(forward)
        })
        .fold(f64::INFINITY, f64::min);
    // A margin for the rounding of the clip-space transform.
    if nearest.is_nan() || nearest <= f64::from(camera.near) * 1.001 {
        return None;
    }
    // The pipelines' front face is counter-clockwise (the shaders' gl_FrontFacing is the
    // outward side of a counter-clockwise mesh, as OBJ and glTF wind them); a clockwise mesh
    // or a mirroring model matrix turns it round, and the other side is culled.
    let outward_is_front =
        (winding == crate::scene::Winding::CounterClockwise) == (model.determinant() > 0.0);
    Some(match outward_is_front {
        true => vk::CullModeFlags::BACK,
        false => vk::CullModeFlags::FRONT,
    })
}

fn read_color(pixels: &HostPixels<'_>, width: u32, height: u32) -> Result<RgbaImage> {
    RgbaImage::from_raw(width, height, pixels.to_packed())
        .ok_or_else(|| Error::Internal("a colour target has the wrong size".into()))
}

fn read_linear(pixels: &HostPixels<'_>, width: u32, height: u32) -> Result<Rgba32FImage> {
    let floats: Vec<f32> = read_floats(pixels).into_iter().flatten().collect();
    Rgba32FImage::from_raw(width, height, floats)
        .ok_or_else(|| Error::Internal("a colour target has the wrong size".into()))
}

fn read_floats(pixels: &HostPixels<'_>) -> Vec<[f32; 4]> {
    pixels
        .bytes
        .chunks(pixels.row_pitch)
        .take(pixels.height)
        .flat_map(|row| row[..pixels.row_bytes].chunks_exact(16))
        .map(|texel| {
            let f =
                |i: usize| f32::from_le_bytes([texel[i], texel[i + 1], texel[i + 2], texel[i + 3]]);
            [f(0), f(4), f(8), f(12)]
        })
        .collect()
}

/// sRGB byte to linear float, per channel (alpha stays linear), so that clearing an sRGB
/// target with it stores the same byte back.
fn srgb_to_linear(color: [u8; 4]) -> [f32; 4] {
    let channel = |byte: u8| srgb_decode(f32::from(byte) / 255.0);
    [
        channel(color[0]),
        channel(color[1]),
        channel(color[2]),
        f32::from(color[3]) / 255.0,
    ]
}

impl Drop for Renderer {
    /// Waits for relief's work to finish, then frees every resource made on the device; the
    /// context's own Drop then tears the device down (see `Context`'s teardown order).
    ///
    /// When the wait fails or the device was lost, an owned device is leaked whole, on
    /// purpose (the log says so): a process that goes on has nothing to gain from freeing
    /// objects a broken device may still use. A borrowed device is the engine's, which must
    /// destroy it with no child object left (VUID-vkDestroyDevice-device-00378): relief
    /// destroys its objects all the same, which is legal once the device is lost (the spec's
    /// "Lost Device": destroying objects stays valid).
    fn drop(&mut self) {
        let device_lost = self.lost.as_ref().is_some_and(|l| l.device_lost);
        let borrowed = self.context.is_borrowed();
        // On a lost device the wait returns at once; an owned one is not even asked.
        let idle = (borrowed || !device_lost) && self.context.wait_idle().is_ok();
        if !idle && !borrowed {
            self.context.leak_on_drop = true;
            return;
        }
        // SAFETY: every destroy below: relief's submissions are done (the device is idle, or
        // on a borrowed device relief's queue is, or the device is lost), and the engine's
        // command buffers that `record` wrote into have finished (from_raw's and record's
        // contract). The two `ManuallyDrop::take`s happen once, here, and the fields are
        // never used again.
        unsafe {
            for slot in std::mem::take(&mut self.slots) {
                slot.destroy(&mut self.context, &self.pipeline);
            }
            std::mem::take(&mut self.ring).destroy(&mut self.context, &self.pipeline);
            for mesh in std::mem::take(&mut self.meshes).into_iter().flatten() {
                mesh.destroy(&mut self.context);
            }
            for material in std::mem::take(&mut self.materials).into_iter().flatten() {
                material.destroy(&mut self.context, &self.pipeline);
            }
            for image in std::mem::take(&mut self.defaults) {
                image.destroy(&mut self.context);
            }
            self.deferred.destroy(&mut self.context);
            // No material's descriptor set refers to a sampler any more.
            for (_, sampler) in std::mem::take(&mut self.samplers) {
                self.context.device.destroy_sampler(sampler, None);
            }
            ManuallyDrop::take(&mut self.pipeline).destroy(&self.context);
            ManuallyDrop::take(&mut self.upload_commands).destroy(&self.context);
        }
    }
}
