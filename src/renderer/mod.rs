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
        frame,
        image::Image,
        pipeline::{MeshPipeline, MAX_FRAME_SLOTS},
        pipeline_cache,
        sampler::Samplers,
        upload::Deferred,
    },
    scene::srgb_decode,
};

mod desc;
pub(crate) mod draw_order;
mod draws;
mod environment;
mod frames;
#[cfg(feature = "measure")]
pub(crate) mod measure;
mod path;
mod prefilter;
mod record;
mod resources;
mod slot;
mod textures;
mod tone;
pub(crate) mod uniforms;

pub use crate::gpu::context::DeviceSelector;
pub use desc::{Draw, FrameDesc, MaterialHandle, MeshHandle, RendererDesc};
use environment::GpuEnvironment;
pub use environment::{EnvironmentHandle, EnvironmentLight};
pub use frames::Pending;
use frames::{Finished, FrameColor, Output};
pub use path::{DrawOrder, DrawPath, Faces, FramePath};
use record::Ring;
pub use record::{ExternalDepth, ExternalTarget, TargetLoad};
use resources::{GpuMaterial, GpuMesh};
use slot::{IdleSlot, Slot};
pub use tone::{Tone, ToneCurve};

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
    /// One sampler per distinct description the materials ask for, made at upload and kept
    /// to the end. Taken out and destroyed once, in `Drop`.
    samplers: Samplers,
    depth_format: vk::Format,
    /// Whether 16-bit normal maps can be filtered linearly; if not they are uploaded as 8-bit.
    filter_16_bit: bool,
    /// Whether the device renders to the RGBA32F targets measured frames use.
    aux_targets: bool,
    /// The 1×1 white albedo and flat normal map of materials without textures. Empty only
    /// while `Renderer::new` runs.
    defaults: Vec<Image>,
    /// The owned path's frame slots, each in its state; `None` only while a slot is taken
    /// out to change state (`frames.rs`).
    slots: Vec<Option<Slot>>,
    next_slot: usize,
    next_serial: u64,
    finished: Vec<Finished>,
    /// The per-frame buffers `record` writes, one per engine frame index.
    ring: Ring,
    meshes: Vec<Option<GpuMesh>>,
    materials: Vec<Option<GpuMaterial>>,
    environments: Vec<Option<GpuEnvironment>>,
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
    /// Whether a frame's draws go nearest first where that cannot change the picture
    /// (`draw_order.rs`).
    front_to_back: bool,
    /// Whether an open mesh's opaque draw goes as two, its faces towards the camera first
    /// (`DrawCall::fronts_first`).
    fronts_first: bool,
    /// See [`Renderer::read_targets_in_place`].
    read_in_place: bool,
    /// Where the pipeline cache is kept (`RendererDesc::pipeline_cache`).
    cache_file: Option<PathBuf>,
    /// What the cache file held when read (or was last written with).
    cache_loaded: Vec<u8>,
    /// What the renderer chose to ignore or work around, for the caller to show.
    notes: Vec<String>,
    /// A colour buffer given back by [`Renderer::wait_into`], which the next readback fills
    /// instead of allocating (a fresh frame-sized allocation costs a page fault per 4 KiB).
    spare_color: Vec<u8>,
    /// The path of the last frame submitted or recorded ([`Renderer::last_frame_path`]).
    last_path: Option<FramePath>,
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
            samplers: Samplers::default(),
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
            environments: Vec::new(),
            deferred: Deferred::default(),
            lost: None,
            last_gpu_ms: None,
            uniform_method: false,
            depth_prepass: false,
            cull_closed: true,
            convex_without_depth: true,
            front_to_back: true,
            // Measured, not adopted: 0.95-0.99 of the frame at 1024² on open meshes, 0.99-1.07
            // at 512² (docs/speed.md, "Open meshes' front faces first").
            fronts_first: false,
            read_in_place: true,
            cache_file,
            cache_loaded: cache_data,
            notes,
            spare_color: Vec::new(),
            last_path: None,
        };
        for index in 0..slot_count {
            let slot = IdleSlot::create(&mut renderer.context, &renderer.pipeline, index)?;
            renderer.slots.push(Some(Slot::Idle(slot)));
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

    /// The largest texture side the device takes (`maxImageDimension2D`).
    pub fn max_texture_side(&self) -> u32 {
        self.context.limits.max_image_dimension2_d
    }

    /// The largest frame side the device takes, which is also a texture side it takes: the
    /// smaller of `maxImageDimension2D` and the framebuffer limits (8,192 on SwiftShader,
    /// whose textures may be 16,384 wide).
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

    /// As [`Renderer::render`], into `image`, whose memory the readback reuses: a loop of
    /// frames allocates nothing after the first (see [`Renderer::wait_into`]).
    ///
    /// # Errors
    /// As [`Renderer::render`]; `image` is then left empty.
    pub fn render_into(&mut self, frame: &FrameDesc, image: &mut RgbaImage) -> Result<()> {
        let pending = self.submit(frame)?;
        self.wait_into(pending, image)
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
        let (kind, alpha) = self.variant_key(frame, false)?;
        self.pipeline_for(
            (kind, alpha, Self::sky_tone(frame)),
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
            for slot in std::mem::take(&mut self.slots).into_iter().flatten() {
                slot.destroy(&mut self.context, &self.pipeline);
            }
            std::mem::take(&mut self.ring).destroy(&mut self.context, &self.pipeline);
            for mesh in std::mem::take(&mut self.meshes).into_iter().flatten() {
                mesh.destroy(&mut self.context);
            }
            for material in std::mem::take(&mut self.materials).into_iter().flatten() {
                material.destroy(&mut self.context, &self.pipeline);
            }
            for environment in std::mem::take(&mut self.environments).into_iter().flatten() {
                environment.destroy(&mut self.context, &self.pipeline);
            }
            for image in std::mem::take(&mut self.defaults) {
                image.destroy(&mut self.context);
            }
            self.deferred.destroy(&mut self.context);
            // No material's or environment's descriptor set refers to a sampler any more.
            std::mem::take(&mut self.samplers).destroy(&self.context);
            ManuallyDrop::take(&mut self.pipeline).destroy(&self.context);
            ManuallyDrop::take(&mut self.upload_commands).destroy(&self.context);
        }
    }
}
