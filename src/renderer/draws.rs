//! What a frame draws: the checks of a frame against the device and the renderer's handles,
//! the pipelines it draws with, and each draw's record and call, with the fast paths decided
//! here (inward faces of closed meshes culled, a lone convex mesh drawn without the depth
//! test on relief's own depth).

use ash::vk;

use crate::gpu::frame::AlphaPass;

use super::{
    path::{DrawOrder, DrawPath, Faces, FramePath},
    resources::GpuMesh,
    uniforms::DrawUniforms,
    FrameDesc, Renderer,
};
use crate::{
    error::{Error, Result},
    gpu::{
        frame::{DrawCall, DrawPart},
        pipeline::{DepthPass, PipelineKey},
        shader::{self, VariantKey},
    },
    scene::MAX_LIGHTS,
};

/// A frame's draw records (by the frame's order), its draw calls (in submission order), each
/// draw's path and the submission order taken.
pub(super) type FrameDraws = (Vec<DrawUniforms>, Vec<DrawCall>, Vec<DrawPath>, DrawOrder);

/// Whether any of a frame's draws is alpha-masked, and whether any is blended: which of the
/// alpha pipelines it needs.
#[derive(Clone, Copy, Debug, Default)]
pub(super) struct AlphaDraws {
    pub masked: bool,
    pub blended: bool,
}

impl Renderer {
    /// Checks a frame against the device and the renderer's handles; nothing is touched.
    pub(super) fn validate_frame(&self, frame: &FrameDesc) -> Result<vk::SampleCountFlags> {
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
        let most = super::Tone::MAX_EXPOSURE;
        if frame.tone.exposure.is_nan() || frame.tone.exposure.abs() > most {
            return Err(Error::InvalidInput(format!(
                "exposure {} stops: give -{most} to {most}",
                frame.tone.exposure
            )));
        }
        // Every record at its own offset within what one storage buffer may span.
        let record = super::uniforms::draw_stride(&self.context.limits) as u64;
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

    /// The shader variant a frame draws with: its method, and whether it has exactly one
    /// light and only directional ones (or the measuring variants); and whether any of its
    /// draws is alpha-masked or blended.
    ///
    /// # Errors
    /// A frame that mixes PBR and Blinn-Phong materials, or PBR materials with the vertex
    /// method or a measuring variant (their shaders are Blinn-Phong).
    pub(super) fn variant_key(
        &self,
        frame: &FrameDesc,
        with_aux: bool,
    ) -> Result<(VariantKey, AlphaDraws)> {
        let (mut pbr_draws, mut pbr_maps) = (0, false);
        let mut alpha = AlphaDraws::default();
        for draw in &frame.draws {
            let desc = &self.material(draw.material)?.desc;
            pbr_draws += usize::from(desc.pbr.is_some());
            pbr_maps |= desc.pbr.is_some() && desc.pbr_maps.any();
            match desc.alpha {
                crate::scene::AlphaMode::Opaque => {}
                crate::scene::AlphaMode::Mask { .. } => alpha.masked = true,
                crate::scene::AlphaMode::Blend => alpha.blended = true,
            }
        }
        if (alpha.masked || alpha.blended) && (with_aux || self.uniform_method) {
            return Err(Error::InvalidInput(
                "alpha-masked and blended materials are drawn by the fixed-method pipelines: \
                 not in a measured or uniform-method frame"
                    .into(),
            ));
        }
        let pbr = pbr_draws > 0;
        if pbr && pbr_draws < frame.draws.len() {
            return Err(Error::InvalidInput(format!(
                "the frame mixes {pbr_draws} draw(s) of PBR materials with {} of Blinn-Phong \
                 ones: every draw of a frame is shaded one way",
                frame.draws.len() - pbr_draws
            )));
        }
        // The maps' variant uses interface locations 0 to 17 with one light (mesh.vert):
        // 72 components, more than Vulkan's least (64) for either stage.
        let limits = &self.context.limits;
        let components = limits
            .max_vertex_output_components
            .min(limits.max_fragment_input_components);
        if pbr_maps && components < 72 {
            return Err(Error::Unsupported(format!(
                "metallic-roughness, occlusion and emissive maps: {} passes {components} \
                 components between the stages; the maps need 72",
                self.context.info.name
            )));
        }
        // (A measured PBR frame's colour comes from its own pipeline, which has the curve.)
        if frame.tone.curve != super::ToneCurve::None && ((with_aux && !pbr) || self.uniform_method)
        {
            return Err(Error::InvalidInput(format!(
                "tone curve {:?}: the measured Blinn-Phong and uniform-method frames are drawn without one",
                frame.tone.curve
            )));
        }
        self.check_environment(frame, with_aux, pbr)?;
        // A measured frame of PBR draws takes only its float targets from the measuring
        // variant (`Measure::render_measured` shades its colour with the frame's own).
        if pbr && (self.uniform_method || frame.method == crate::Method::Vertex) {
            return Err(Error::InvalidInput(format!(
                "PBR materials are shaded per fragment by the fixed-method pipelines: not with \
                 the {} method{} (shade them with Blinn-Phong: --shading blinn-phong)",
                frame.method.name(),
                if self.uniform_method {
                    " in a uniform-method frame"
                } else {
                    ""
                }
            )));
        }
        let key = if with_aux {
            VariantKey::Aux
        } else if self.uniform_method {
            VariantKey::UniformMethod
        } else {
            VariantKey::Method {
                code: frame.method.shader_code(),
                one_light: frame.lights.len() == 1,
                directional: frame
                    .lights
                    .iter()
                    .all(|light| matches!(light.kind, crate::scene::LightKind::Directional { .. })),
                pbr,
                pbr_maps,
                alpha_modes: false,
                environment: pbr && frame.environment.is_some(),
                tone: frame.tone.curve.shader_code(),
            }
        };
        Ok((key, alpha))
    }

    /// A frame's environment: a live handle, a finite intensity and rotation, PBR draws to
    /// light, and a fixed-method frame if it is drawn behind the model.
    fn check_environment(&self, frame: &FrameDesc, with_aux: bool, pbr: bool) -> Result<()> {
        let Some(light) = &frame.environment else {
            return Ok(());
        };
        self.environment(light.environment)?;
        if light.background && (with_aux || self.uniform_method) {
            return Err(Error::InvalidInput(
                "the environment is drawn behind the model by the fixed-method pipelines: \
                 not in a measured or uniform-method frame"
                    .into(),
            ));
        }
        let intensity_ok = light.intensity.is_finite() && light.intensity >= 0.0;
        if !intensity_ok || !light.rotation.is_finite() {
            return Err(Error::InvalidInput(format!(
                "the environment's intensity ({}) must be finite and not negative, its \
                 rotation ({}) finite",
                light.intensity, light.rotation
            )));
        }
        if !pbr && !frame.draws.is_empty() {
            return Err(Error::InvalidInput(
                "an environment lights PBR materials only; this frame's are Blinn-Phong \
                 (shade them with PBR: --shading pbr)"
                    .into(),
            ));
        }
        Ok(())
    }

    /// The pipelines a frame draws with (depth pre-pass, shading, alpha mask, blending) in
    /// variant `kind`, into attachments of these formats; the mask's and the blending's when
    /// the frame has such draws; the environment's behind them with tone curve `sky` when
    /// it shows one ([`Renderer::sky_tone`]).
    pub(super) fn pipeline_for(
        &mut self,
        (kind, alpha, sky): (VariantKey, AlphaDraws, Option<u32>),
        samples: vk::SampleCountFlags,
        color_format: vk::Format,
        depth_format: vk::Format,
    ) -> Result<FramePipelines> {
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
        let (depth, shade) = built.map_err(|e| self.note_fatal(e))?;
        let alpha_pipeline = |renderer: &mut Renderer, pass| {
            let built = renderer.pipeline.get(
                &renderer.context,
                PipelineKey {
                    kind: kind.with_alpha_modes(),
                    ..key(pass)
                },
            );
            built.map_err(|e| renderer.note_fatal(e))
        };
        // Masked draws: depth LESS and written, with or without the pre-pass (whose depth
        // holds only the opaque draws). Blended ones: LESS, not written, blended.
        let mask = if alpha.masked {
            Some(alpha_pipeline(self, DepthPass::Single)?)
        } else {
            None
        };
        let blend = if alpha.blended {
            Some(alpha_pipeline(self, DepthPass::Blended)?)
        } else {
            None
        };
        let sky = match sky {
            Some(tone) => {
                let key = PipelineKey {
                    kind: VariantKey::Sky { tone },
                    ..key(DepthPass::Sky)
                };
                let built = self.pipeline.get(&self.context, key);
                Some(built.map_err(|e| self.note_fatal(e))?)
            }
            None => None,
        };
        Ok(FramePipelines {
            depth,
            shade,
            mask,
            blend,
            sky,
        })
    }

    /// The tone curve of the environment drawn behind the model, when the frame shows it.
    pub(super) fn sky_tone(frame: &FrameDesc) -> Option<u32> {
        frame
            .environment
            .filter(|light| light.background)
            .map(|_| frame.tone.curve.shader_code())
    }

    /// Each draw's record for the draw buffer and its call (of a validated frame).
    /// `own_depth`: the depth image is relief's, cleared for this frame; an engine's depth
    /// holds other geometry, so no draw may leave the depth test out.
    pub(super) fn draw_calls(&self, frame: &FrameDesc, own_depth: bool) -> Result<FrameDraws> {
        let aspect = frame.width as f32 / frame.height as f32;
        // Once per frame: every draw's record is made from these.
        let views = (
            frame.camera.projection(aspect).as_dmat4() * frame.camera.view_f64(),
            super::uniforms::shading_view(frame),
        );
        let mut records = Vec::with_capacity(frame.draws.len());
        let mut calls = Vec::with_capacity(frame.draws.len());
        let mut paths = Vec::with_capacity(frame.draws.len());
        // Only a frame whose draws may be reordered needs their depth ranges.
        let sorting = self.front_to_back && frame.draws.len() > 1;
        let mut depth_ranges = Vec::with_capacity(if sorting { frame.draws.len() } else { 0 });
        let mut blend_depths = Vec::new();
        for (i, draw) in frame.draws.iter().enumerate() {
            let mesh = self.mesh(draw.mesh)?;
            let material = self.material(draw.material)?;
            let alpha = AlphaPass::of(material.desc.alpha);
            let masked = alpha != AlphaPass::Opaque;
            let (parts, faces) = self.draw_parts(
                (draw, mesh, &material.desc),
                &frame.camera,
                views.0,
                (frame.width, frame.height),
            );
            // One convex mesh seen from outside, its inward faces culled: no two fragments
            // meet in a pixel. Not with the pre-pass, whose second pass tests for equality.
            let depth_test = !(self.convex_without_depth
                && own_depth
                && !self.depth_prepass
                && !masked
                && frame.draws.len() == 1
                && mesh.convex
                && material.desc.double_sided
                && faces == Faces::InwardCulled);
            records.push(DrawUniforms::new(frame, views, draw.model, &material.desc));
            calls.push(DrawCall {
                material_set: material.set.descriptor_set,
                vertex_buffer: mesh.vertices.raw,
                index_buffer: mesh.indices.raw,
                parts,
                draw_index: i as u32,
                depth_test,
                alpha,
            });
            paths.push(DrawPath {
                faces,
                depth_test,
                masked,
            });
            let range = || super::draw_order::depth_range(views.0 * draw.model, mesh.bounds);
            if sorting {
                depth_ranges.push(range());
            }
            if alpha == AlphaPass::Blended {
                blend_depths.push((i as u32, range()));
            }
        }
        let order = self.submission_order(&mut calls, &depth_ranges);
        // Masked draws after the opaque ones, blended ones last, farthest first: each kind's
        // pipeline is bound once for its draws.
        calls.sort_by_key(|call| call.alpha);
        let back_to_front = super::draw_order::back_to_front(&blend_depths);
        let first_blended = calls.len() - back_to_front.len();
        let mut blended: Vec<Option<DrawCall>> = calls.drain(first_blended..).map(Some).collect();
        for draw_index in back_to_front {
            let at = blended
                .iter()
                .position(|c| c.as_ref().is_some_and(|c| c.draw_index == draw_index))
                .ok_or_else(|| Error::Internal("a blended draw went missing".into()))?;
            calls.extend(blended[at].take());
        }
        Ok((records, calls, paths, order))
    }

    /// A draw's index ranges and the faces each culls, and why (`Faces`). A double-sided
    /// opaque draw culls the inward faces of whole closed pieces seen from outside: all of
    /// it, or the hidden parts of an open mesh ([`hidden_parts`]), in the draw's order.
    /// `clip`: the frame's projection and view; `size`: its width and height.
    fn draw_parts(
        &self,
        (draw, mesh, material): (&super::Draw, &GpuMesh, &crate::scene::MaterialDesc),
        camera: &crate::Camera,
        clip: glam::DMat4,
        size: (u32, u32),
    ) -> (Vec<DrawPart>, Faces) {
        let range = draw.indices.clone().unwrap_or(0..mesh.index_count);
        let whole = range.start == 0 && range.end == mesh.index_count;
        let part = |indices: std::ops::Range<u32>, cull| DrawPart {
            first_index: indices.start,
            index_count: indices.end - indices.start,
            cull,
        };
        // An open part drawn as two, the faces towards the camera first (a measurement).
        let both_sides = |indices: std::ops::Range<u32>| match self.fronts_first {
            true => vec![
                part(indices.clone(), vk::CullModeFlags::BACK),
                part(indices, vk::CullModeFlags::FRONT),
            ],
            false => vec![part(indices, vk::CullModeFlags::NONE)],
        };
        if !material.double_sided {
            // glTF's doubleSided: false. The front face is counter-clockwise, and a
            // mirroring model matrix reverses the winding (glTF's rule as well).
            let back = match draw.model.determinant() < 0.0 {
                false => vk::CullModeFlags::BACK,
                true => vk::CullModeFlags::FRONT,
            };
            return (vec![part(range, back)], Faces::BackCulled);
        }
        if material.alpha != crate::scene::AlphaMode::Opaque {
            // Through a masked or blended surface its inside shows, closed or not.
            return (
                vec![part(range, vk::CullModeFlags::NONE)],
                Faces::BothSeeThrough,
            );
        }
        let triangles = range.start / 3..range.end / 3;
        let open = if whole {
            Faces::BothOpen
        } else {
            Faces::BothPartial
        };
        match mesh.closed.closed(triangles.clone()) {
            // Whole closed pieces, all wound one way: the whole mesh or a part of it (an
            // OBJ material's), whatever else the frame draws.
            Some((winding, bounds)) if self.cull_closed => {
                match inward_faces(winding, draw.model, bounds, camera) {
                    Some(inward) => (vec![part(range, inward)], Faces::InwardCulled),
                    None => (both_sides(range), Faces::BothNearPlane),
                }
            }
            Some(_) => (both_sides(range), Faces::BothCullingOff),
            None if !self.cull_closed => (both_sides(range), open),
            None => {
                let hidden = hidden_parts(mesh, triangles, draw.model, camera, (clip, size));
                if hidden.iter().all(|(_, cull)| cull.is_none()) {
                    return (both_sides(range), open);
                }
                let parts = hidden
                    .into_iter()
                    .flat_map(|(indices, cull)| match cull {
                        Some(cull) => vec![part(indices, cull)],
                        None => both_sides(indices),
                    })
                    .collect();
                (parts, Faces::HiddenPartsCulled)
            }
        }
    }

    /// Puts `calls` nearest first where that cannot change the picture (`draw_order.rs`).
    fn submission_order(
        &self,
        calls: &mut Vec<DrawCall>,
        depth_ranges: &[(f64, f64)],
    ) -> DrawOrder {
        if calls.len() < 2 {
            return DrawOrder::AsGiven;
        }
        if !self.front_to_back {
            return DrawOrder::AsGivenSortingOff;
        }
        match super::draw_order::front_to_back(depth_ranges) {
            Some(order) if order.iter().enumerate().all(|(i, &k)| i == k) => DrawOrder::AsGiven,
            Some(order) => {
                let mut given: Vec<Option<DrawCall>> = calls.drain(..).map(Some).collect();
                calls.extend(order.into_iter().filter_map(|k| given[k].take()));
                DrawOrder::FrontToBack
            }
            None => DrawOrder::AsGivenOverlapping,
        }
    }

    /// The path of the frame last submitted or recorded (`None` before the first): which
    /// faces each draw culled and why, whether it tested depth, the shader variant and the
    /// pre-pass. `RELIEF_LOG=timings` and `relief bench` print it.
    pub fn last_frame_path(&self) -> Option<&FramePath> {
        self.last_path.as_ref()
    }

    /// Notes the path of a frame about to be submitted or recorded, drawn in variant `kind`.
    pub(super) fn note_path(
        &mut self,
        kind: VariantKey,
        draws: Vec<DrawPath>,
        draw_order: DrawOrder,
    ) {
        let variant = shader::find(kind).map_or("an unknown variant", |v| {
            v.name.trim_start_matches("mesh, ")
        });
        self.last_path = Some(FramePath {
            variant,
            depth_prepass: self.depth_prepass,
            draws,
            draw_order,
        });
    }
}

/// A frame's pipelines ([`Renderer::pipeline_for`]).
pub(super) struct FramePipelines {
    pub depth: Option<vk::Pipeline>,
    pub shade: vk::Pipeline,
    pub mask: Option<vk::Pipeline>,
    pub blend: Option<vk::Pipeline>,
    /// The environment behind the model, when the frame shows it.
    pub sky: Option<vk::Pipeline>,
}

/// The triangles `triangles` of an open mesh (or of a part of one) in index ranges, each with
/// the inward faces it may cull: a closed part's where its bounds are in front of the near
/// plane (`inward_faces`); a part convex once capped where, in addition, no opening turned
/// towards the eye covers it on screen (`CappedRun::hidden_inward`, capped.rs). `None`:
/// both sides are drawn. Neighbours that cull alike are merged.
fn hidden_parts(
    mesh: &GpuMesh,
    triangles: std::ops::Range<u32>,
    model: glam::DMat4,
    camera: &crate::Camera,
    (view_projection, (width, height)): (glam::DMat4, (u32, u32)),
) -> Vec<(std::ops::Range<u32>, Option<vk::CullModeFlags>)> {
    let mut out: Vec<(std::ops::Range<u32>, Option<vk::CullModeFlags>)> = Vec::new();
    let mut push = |triangles: std::ops::Range<u32>, cull| match out.last_mut() {
        Some(last) if last.1 == cull => last.0.end = triangles.end * 3,
        _ => out.push((triangles.start * 3..triangles.end * 3, cull)),
    };
    // Rasterisation reaches past a triangle's exact outline by its snapping: two pixels of
    // slack on each side, in normalised device coordinates.
    let margin = (4.0 / f64::from(width), 4.0 / f64::from(height));
    let (clip, eye) = (
        view_projection * model,
        model.inverse().transform_point3(camera.eye.as_dvec3()),
    );
    for part in mesh.closed.parts(triangles) {
        let capped = part.capped.and_then(|i| mesh.closed.capped(i));
        match (part.closed, capped) {
            (Some((winding, bounds)), _) => {
                push(part.triangles, inward_faces(winding, model, bounds, camera));
            }
            (None, Some(run)) => {
                use crate::scene::Winding::{Clockwise, CounterClockwise};
                // Each cluster culls by its own triangles' winding (a piece may be wound
                // inconsistently): a clockwise one the other face of a counter-clockwise one.
                match inward_faces(CounterClockwise, model, run.bounds, camera) {
                    Some(ccw) => {
                        let cw = vk::CullModeFlags::FRONT_AND_BACK ^ ccw;
                        for (clusters, hidden) in run.hidden_inward(eye, clip, margin) {
                            let cull = hidden.map(|w| match w {
                                CounterClockwise => ccw,
                                Clockwise => cw,
                            });
                            push(clusters, cull);
                        }
                    }
                    None => push(part.triangles, None),
                }
            }
            (None, None) => push(part.triangles, None),
        }
    }
    out
}

/// The faces to cull (the inward ones) when closed pieces (a whole closed mesh, or a part of
/// one made of whole closed pieces) with these bounds are in front of the near plane: every
/// corner of their world-space bounds is further along the view than the near plane. Then every ray from the eye enters the mesh through an outward face first,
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
    let nearest = crate::scene::bounds_corners((min.as_dvec3(), max.as_dvec3()))
        .into_iter()
        .map(|corner| (model.transform_point3(corner) - eye).dot(forward))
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
