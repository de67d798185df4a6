//! Environments on the device: a prefiltered specular cube (RGBA16F, one roughness per mip),
//! the split-sum BRDF table, the irradiance's harmonics as a small cube, and a descriptor
//! set pointing at the three.

use std::sync::OnceLock;

use ash::vk;

use super::Renderer;
use crate::{
    error::{Error, Result},
    gpu::{
        context::Context,
        descriptor::{self, SetKind},
        image::Image,
        pipeline::{MeshPipeline, MAX_ENVIRONMENTS},
        texture::TextureDesc,
        upload::upload,
    },
    scene::{
        brdf_table, Filter, PrefilteredEnvironment, SamplerDesc, Wrap, BRDF_TABLE_SIZE,
        IRRADIANCE_FACE_SIZE, SPECULAR_FACE_SIZE, SPECULAR_LEVELS,
    },
};

/// An environment uploaded to a renderer. Valid until that renderer destroys it or drops.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct EnvironmentHandle {
    pub(crate) renderer: u32,
    pub(crate) index: usize,
}

impl EnvironmentHandle {
    /// A handle of no renderer, for frames described before their environment is uploaded
    /// (conformance cases).
    #[cfg(feature = "measure")]
    pub(crate) const PLACEHOLDER: EnvironmentHandle = EnvironmentHandle {
        renderer: 0,
        index: usize::MAX,
    };
}

/// Image-based light for a frame's PBR materials, in place of [`super::FrameDesc::ambient`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EnvironmentLight {
    pub environment: EnvironmentHandle,
    /// Multiplies the environment's radiance (1: as the file holds it).
    pub intensity: f32,
    /// Turns the environment about world +Y, in radians: the Khronos sample viewer's
    /// environment rotation. A world direction d is looked up in the panorama at R_y(θ)·d
    /// (x' = x cos θ + z sin θ, z' = −x sin θ + z cos θ): at 90° the panorama's centre
    /// column (+X) is seen looking along world +Z.
    pub rotation: f32,
    /// Draw the environment behind the model (its sharpest prefiltered level, as the sample
    /// viewer's skybox, times the intensity, exposed and toned as the model) in place of
    /// `FrameDesc::background`.
    pub background: bool,
}

impl EnvironmentLight {
    /// The environment as the file holds it, unrotated.
    pub fn new(environment: EnvironmentHandle) -> EnvironmentLight {
        EnvironmentLight {
            environment,
            intensity: 1.0,
            rotation: 0.0,
            background: false,
        }
    }
}

/// An environment's images and set on the device.
pub(super) struct GpuEnvironment {
    images: Vec<Image>,
    pub(super) descriptor_set: vk::DescriptorSet,
}

impl GpuEnvironment {
    /// # Safety
    /// No frame in flight may use the environment.
    pub(super) unsafe fn destroy(self, context: &mut Context, pipeline: &MeshPipeline) {
        // SAFETY: the caller's promise: no command buffer uses the set or the images.
        unsafe { descriptor::free(context, pipeline, self.descriptor_set) };
        for image in self.images {
            // SAFETY: as above.
            unsafe { image.destroy(context) };
        }
    }
}

/// RGBA16F bytes of linear texels. Radiance above half's largest finite value (a sun in
/// some HDR files) is clamped there rather than becoming infinite.
fn half_bytes(texels: impl Iterator<Item = [f32; 4]>) -> Vec<u8> {
    texels
        .flat_map(|t| t.map(|c| half::f16::from_f32(c.min(65504.0)).to_le_bytes()))
        .flatten()
        .collect()
}

/// The BRDF table's RGBA16F bytes, made once per process (it depends on nothing).
fn brdf_table_bytes() -> &'static [u8] {
    static BYTES: OnceLock<Vec<u8>> = OnceLock::new();
    BYTES.get_or_init(|| half_bytes(brdf_table().iter().map(|&[a, b]| [a, b, 0.0, 1.0])))
}

/// A `PrefilteredEnvironment`'s fields are public: its levels are checked, not trusted.
fn check(environment: &PrefilteredEnvironment) -> Result<()> {
    if environment.specular.len() != SPECULAR_LEVELS as usize {
        return Err(Error::InvalidInput(format!(
            "a prefiltered environment has {SPECULAR_LEVELS} specular levels; this one {}",
            environment.specular.len()
        )));
    }
    for (k, level) in environment.specular.iter().enumerate() {
        let side = (SPECULAR_FACE_SIZE >> k) as usize;
        if level.len() != 6 * side * side {
            return Err(Error::InvalidInput(format!(
                "specular level {k} holds {} texels, not six faces of {side}x{side}",
                level.len()
            )));
        }
        if level.iter().flatten().any(|c| !c.is_finite() || *c < 0.0) {
            return Err(Error::InvalidInput(format!(
                "specular level {k} holds a NaN, infinite or negative texel"
            )));
        }
    }
    if environment
        .irradiance
        .iter()
        .flatten()
        .any(|c| !c.is_finite())
    {
        return Err(Error::InvalidInput(
            "the irradiance coefficients hold a NaN or an infinity".into(),
        ));
    }
    Ok(())
}

impl Renderer {
    /// Uploads a prefiltered environment ([`crate::Environment::prefilter`]) for frames to
    /// light their PBR materials with ([`super::FrameDesc::environment`]).
    ///
    /// # Errors
    /// Levels of the wrong size or holding NaN, more than 16 environments at once, or a
    /// failed upload.
    pub fn upload_environment(
        &mut self,
        environment: &PrefilteredEnvironment,
    ) -> Result<EnvironmentHandle> {
        self.check_usable()?;
        check(environment)?;
        // Counted here: a pool that has room left for materials may still give a set.
        let live = self.environments.iter().flatten().count();
        if live >= MAX_ENVIRONMENTS as usize {
            return Err(Error::Unsupported(format!(
                "a renderer holds at most {MAX_ENVIRONMENTS} environments"
            )));
        }
        let levels: Vec<Vec<u8>> = environment
            .specular
            .iter()
            .map(|level| half_bytes(level.iter().copied()))
            .collect();
        let irradiance = half_bytes(environment.irradiance_cube().into_iter());
        let textures = [
            TextureDesc {
                name: "environment specular cube",
                width: SPECULAR_FACE_SIZE,
                height: SPECULAR_FACE_SIZE,
                format: vk::Format::R16G16B16A16_SFLOAT,
                layers: 6,
                levels: levels.iter().map(Vec::as_slice).collect(),
            },
            TextureDesc {
                name: "split-sum BRDF table",
                width: BRDF_TABLE_SIZE,
                height: BRDF_TABLE_SIZE,
                format: vk::Format::R16G16B16A16_SFLOAT,
                layers: 1,
                levels: vec![brdf_table_bytes()],
            },
            TextureDesc {
                name: "environment irradiance cube",
                width: IRRADIANCE_FACE_SIZE,
                height: IRRADIANCE_FACE_SIZE,
                format: vk::Format::R16G16B16A16_SFLOAT,
                layers: 6,
                levels: vec![&irradiance],
            },
        ];
        let uploaded = upload(
            &mut self.context,
            &self.upload_commands,
            &mut self.deferred,
            &[],
            &textures,
        )
        .map_err(|e| self.note_fatal(e))?;
        let mut gpu = GpuEnvironment {
            images: uploaded.textures,
            descriptor_set: vk::DescriptorSet::null(),
        };
        match self.environment_set(&gpu.images) {
            Ok(set) => gpu.descriptor_set = set,
            Err(e) => {
                // SAFETY: the upload was waited on; no frame uses the new images.
                unsafe { gpu.destroy(&mut self.context, &self.pipeline) };
                return Err(e);
            }
        }
        self.environments.push(Some(gpu));
        Ok(EnvironmentHandle {
            renderer: self.id,
            index: self.environments.len() - 1,
        })
    }

    fn environment_set(&mut self, images: &[Image]) -> Result<vk::DescriptorSet> {
        let [specular, brdf, irradiance] = images else {
            return Err(Error::Internal(
                "an environment uploads three images".into(),
            ));
        };
        // Trilinear, clamped: the BRDF table's edges are n·v and roughness 0 and 1.
        let sampler = self.samplers.get(
            &self.context,
            &SamplerDesc {
                wrap_u: Wrap::ClampToEdge,
                wrap_v: Wrap::ClampToEdge,
                mag: Filter::Linear,
                min: Filter::Linear,
                mipmap: Some(Filter::Linear),
            },
        )?;
        let set = descriptor::allocate(&self.context, &self.pipeline, SetKind::Environment)?;
        // SAFETY: the set is freshly allocated and not in use by any command buffer.
        unsafe {
            descriptor::write_environment_set(
                &self.context,
                set,
                sampler,
                [specular.view, brdf.view, irradiance.view],
            )
        };
        Ok(set)
    }

    /// The environment set a frame drawn with variant `kind` reads, if its
    /// variant samples one (a frame of PBR draws with an environment) or it shows the
    /// environment behind the model.
    pub(super) fn frame_environment(
        &self,
        frame: &super::FrameDesc,
        kind: crate::gpu::shader::VariantKey,
    ) -> Result<Option<vk::DescriptorSet>> {
        let sampled = matches!(
            kind,
            crate::gpu::shader::VariantKey::Method {
                environment: true,
                ..
            }
        );
        match frame.environment {
            Some(light) if sampled || light.background => {
                let environment = self.environment(light.environment)?;
                Ok(Some(environment.descriptor_set))
            }
            _ => Ok(None),
        }
    }

    pub(super) fn environment(&self, handle: EnvironmentHandle) -> Result<&GpuEnvironment> {
        super::desc::live(
            &self.environments,
            self.id,
            (handle.renderer, handle.index),
            ("an", "environment"),
        )
    }

    /// Frees an environment's images and set now rather than at drop, after the frames in
    /// flight (as [`Renderer::destroy_material`]).
    ///
    /// # Errors
    /// [`Error::InvalidHandle`] for a handle destroyed or foreign, or a failed wait.
    pub fn destroy_environment(&mut self, handle: EnvironmentHandle) -> Result<()> {
        self.check_usable()?;
        self.environment(handle)?;
        self.retire_all()?;
        if let Some(environment) = self.environments[handle.index].take() {
            // SAFETY: every frame in flight was retired: no submission uses it.
            unsafe { environment.destroy(&mut self.context, &self.pipeline) };
        }
        Ok(())
    }
}
