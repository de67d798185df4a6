//! The owned path's frames: submitting one into an idle slot, waiting for it, and reading it
//! back. A slot changes state only here, by value ([`super::slot`]): the idle slot is taken
//! out of the table, written, submitted (in flight), waited for (idle again, or stuck).

use std::sync::{Arc, Weak};

use image::{Rgba32FImage, RgbaImage};

use super::{
    slot::{IdleSlot, InFlight, InFlightSlot, Slot, Submitted, Waited},
    srgb_to_linear,
    uniforms::FrameUniforms,
    FrameDesc, Renderer,
};
use crate::{
    error::{Error, Result},
    gpu::frame::{self, DrawState, FrameCommands, HostPixels, TargetKey},
};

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
pub(super) struct Finished {
    serial: u64,
    waiter: Weak<()>,
    frame: ReadFrame,
}

/// What a frame's colour target is, and so what its readback gives.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Output {
    /// sRGB bytes: `submit`/`wait`, `render`.
    Srgb8,
    /// Linear f32: `submit_linear`/`wait_linear`.
    Linear,
    /// sRGB bytes and the float normal and position targets: `Measure::render_measured`.
    #[cfg_attr(not(feature = "measure"), allow(dead_code))]
    Measured,
}

/// A frame's colour as read back.
pub(super) enum FrameColor {
    Srgb8(RgbaImage),
    Linear(Rgba32FImage),
}

/// Everything read back of one frame.
pub(super) struct ReadFrame {
    pub color: FrameColor,
    /// Read only by `Measure::render_measured`.
    #[cfg_attr(not(feature = "measure"), allow(dead_code))]
    pub normals: Vec<[f32; 4]>,
    #[cfg_attr(not(feature = "measure"), allow(dead_code))]
    pub positions: Vec<[f32; 4]>,
    pub gpu_ms: Option<f64>,
}

impl Renderer {
    pub(super) fn submit_frame(&mut self, frame: &FrameDesc, output: Output) -> Result<Pending> {
        self.check_usable()?;
        let samples = self.validate_frame(frame)?;
        if output != Output::Srgb8 && !self.aux_targets {
            return Err(Error::Unsupported(format!(
                "{} cannot render to RGBA32F targets (linear and measured frames)",
                self.context.info.name
            )));
        }
        let with_aux = output == Output::Measured;
        let (kind, alpha) = self.variant_key(frame, with_aux)?;
        let environment = self.frame_environment(frame, kind)?;
        let color_format = match output {
            Output::Linear => frame::LINEAR_FORMAT,
            Output::Srgb8 | Output::Measured => frame::COLOR_FORMAT,
        };
        let pipelines = self.pipeline_for(
            (kind, alpha, Self::sky_tone(frame)),
            samples,
            color_format,
            self.depth_format,
        )?;
        let (records, calls, paths, order) = self.draw_calls(frame, true)?;
        self.note_path(kind, paths, order);
        let key = TargetKey {
            width: frame.width,
            height: frame.height,
            samples,
            color_format,
            aux: with_aux,
            read_in_place: self.read_in_place,
        };
        let slot_index = self.next_slot;
        let mut idle = self.idle_slot(slot_index)?;
        let prepared = idle.prepare(
            &mut self.context,
            (key, self.depth_format),
            &FrameUniforms::new(frame),
            &records,
        );
        let target = match prepared {
            Ok(target) => target,
            Err(e) => {
                self.slots[slot_index] = Some(Slot::Idle(idle));
                return Err(self.note_fatal(e));
            }
        };
        let alive = Arc::new(());
        let serial = self.next_serial;
        let in_flight = InFlight {
            serial,
            target,
            waiter: Arc::downgrade(&alive),
        };
        let (clear, layout) = (srgb_to_linear(frame.background), self.pipeline.layout);
        let draw_stride = super::uniforms::draw_stride(&self.context.limits) as u32;
        // SAFETY: the pipelines and the meshes' and materials' buffers, images and sets the
        // frame draws stay alive while it is in flight: pipelines until the renderer drops,
        // meshes and materials are destroyed only with no frame in flight.
        let submitted = unsafe {
            idle.submit(&self.context, in_flight, |device, cmd, slot| {
                let commands = FrameCommands {
                    target: slot.target,
                    clear,
                    draw: DrawState {
                        depth_pipeline: pipelines.depth,
                        pipeline: pipelines.shade,
                        mask_pipeline: pipelines.mask,
                        blend_pipeline: pipelines.blend,
                        layout,
                        frame_set: slot.frame_set,
                        draw_stride,
                        environment_set: environment,
                        sky_pipeline: pipelines.sky,
                        draws: &calls,
                    },
                    timestamps: slot.timestamps,
                };
                frame::record_frame(device, cmd, &commands);
            })
        };
        match submitted {
            Submitted::InFlight(in_flight) => {
                self.slots[slot_index] = Some(Slot::InFlight(in_flight))
            }
            Submitted::Failed(slot, e) => {
                self.slots[slot_index] = Some(slot);
                return Err(self.note_fatal(e));
            }
        }
        self.next_serial += 1;
        self.next_slot = (slot_index + 1) % self.slots.len();
        Ok(Pending {
            renderer: self.id,
            serial,
            slot: slot_index,
            _alive: alive,
        })
    }

    /// Takes slot `index` out of the table, to change its state.
    fn take_slot(&mut self, index: usize) -> Result<Slot> {
        self.slots
            .get_mut(index)
            .and_then(Option::take)
            .ok_or_else(|| Error::Internal(format!("frame slot {index} is missing")))
    }

    /// Slot `index`, idle, taken out of the table (the caller puts it back): a frame in
    /// flight there is waited for first, and its image kept while its `Pending` is held.
    fn idle_slot(&mut self, index: usize) -> Result<IdleSlot> {
        match self.take_slot(index)? {
            Slot::Idle(idle) => Ok(idle),
            Slot::InFlight(slot) => {
                let wanted = slot.frame.waiter.upgrade().is_some();
                let (idle, in_flight, frame) = self.finish(index, slot, wanted)?;
                if let Some(frame) = frame {
                    match frame {
                        Ok(frame) => self.finished.push(Finished {
                            serial: in_flight.serial,
                            waiter: in_flight.waiter,
                            frame,
                        }),
                        Err(e) => {
                            self.slots[index] = Some(Slot::Idle(idle));
                            return Err(e);
                        }
                    }
                }
                // Frames whose Pending was dropped are nobody's any more.
                self.finished.retain(|f| f.waiter.strong_count() > 0);
                Ok(idle)
            }
            Slot::Stuck(stuck) => {
                self.slots[index] = Some(Slot::Stuck(stuck));
                self.check_usable()?;
                Err(Error::Internal(format!("frame slot {index} is stuck")))
            }
        }
    }

    /// Waits for the slot's frame and, when `read`, reads its target back. A failed wait
    /// leaves the slot stuck in the table (and the renderer lost); otherwise the idle slot
    /// and the frame are the caller's, whatever the reading gives.
    fn finish(
        &mut self,
        index: usize,
        slot: InFlightSlot,
        read: bool,
    ) -> Result<(IdleSlot, InFlight, Option<Result<ReadFrame>>)> {
        match slot.wait(&self.context) {
            Waited::Stuck(stuck, e) => {
                self.slots[index] = Some(Slot::Stuck(stuck));
                Err(self.note_fatal(e))
            }
            Waited::Idle(idle, in_flight) => {
                let frame = read.then(|| self.read_frame(&idle, in_flight.target));
                let frame = frame.map(|f| f.map_err(|e| self.note_fatal(e)));
                Ok((idle, in_flight, frame))
            }
        }
    }

    /// Reads target `target` of an idle slot back (an sRGB frame into the spare colour
    /// buffer, if [`Renderer::wait_into`] left one).
    fn read_frame(&mut self, slot: &IdleSlot, target: usize) -> Result<ReadFrame> {
        let target = slot.target(target)?;
        let (width, height) = (target.key.width, target.key.height);
        let pixels = target.color.pixels()?;
        let color = match target.key.color_format {
            frame::LINEAR_FORMAT => FrameColor::Linear(read_linear(&pixels, width, height)?),
            _ => {
                let buffer = std::mem::take(&mut self.spare_color);
                FrameColor::Srgb8(read_color(&pixels, width, height, buffer)?)
            }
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
    }

    /// Waits for every frame in flight (keeping the images still wanted): afterwards every
    /// slot is idle.
    pub(super) fn retire_all(&mut self) -> Result<()> {
        for index in 0..self.slots.len() {
            let idle = self.idle_slot(index)?;
            self.slots[index] = Some(Slot::Idle(idle));
        }
        Ok(())
    }

    /// As [`Renderer::wait`], into `image`: its memory is handed to the readback, which
    /// fills it (when the frame is still in flight; a frame read back early, to free its
    /// slot, has its own). Frames of every size may share one image.
    ///
    /// # Errors
    /// As [`Renderer::wait`]; `image` is then left empty.
    pub fn wait_into(&mut self, pending: Pending, image: &mut RgbaImage) -> Result<()> {
        self.spare_color = std::mem::take(image).into_raw();
        *image = self.wait(pending)?;
        Ok(())
    }

    pub(super) fn wait_frame(&mut self, pending: Pending) -> Result<ReadFrame> {
        self.check_usable()?;
        if pending.renderer != self.id {
            return Err(Error::InvalidHandle(
                "a pending frame of another renderer".into(),
            ));
        }
        let finished = self
            .finished
            .iter()
            .position(|f| f.serial == pending.serial);
        let frame = if let Some(i) = finished {
            self.finished.swap_remove(i).frame
        } else {
            let index = pending.slot;
            let in_flight_here = self.slots.get(index).and_then(|s| s.as_ref()?.serial());
            if in_flight_here != Some(pending.serial) {
                return Err(Error::Internal(format!(
                    "frame {} is neither in flight nor finished",
                    pending.serial
                )));
            }
            let Slot::InFlight(slot) = self.take_slot(index)? else {
                return Err(Error::Internal("a frame in flight in no slot".into()));
            };
            let (idle, _, frame) = self.finish(index, slot, true)?;
            self.slots[index] = Some(Slot::Idle(idle));
            frame.ok_or_else(|| Error::Internal("a read frame has no image".into()))??
        };
        self.last_gpu_ms = frame.gpu_ms;
        Ok(frame)
    }
}

fn read_color(
    pixels: &HostPixels<'_>,
    width: u32,
    height: u32,
    mut buffer: Vec<u8>,
) -> Result<RgbaImage> {
    pixels.pack_into(&mut buffer);
    RgbaImage::from_raw(width, height, buffer)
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
