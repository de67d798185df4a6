//! What the caller describes: the renderer to make, and each frame (its draws, camera, lights).

use std::{ops::Range, path::PathBuf, time::Duration};

use glam::{DMat4, Vec3};

use crate::{
    gpu::context::{DeviceSelector, DEFAULT_FENCE_TIMEOUT},
    method::Method,
    scene::{Camera, Light, LoadedObj, Mesh, Model, DEFAULT_AMBIENT},
};

use super::Tone;

/// Creation parameters for a [`crate::Renderer`].
#[derive(Clone, Debug)]
pub struct RendererDesc {
    pub device: DeviceSelector,
    /// Enable `VK_LAYER_KHRONOS_validation` with synchronization validation.
    pub validation: bool,
    /// Frame slots: how many frames can be in flight (submitted, not yet waited for) at once,
    /// 1 to 8. Each slot has its own command buffer, fence, uniform and draw buffers, render
    /// targets and readback buffers. Default 2: one frame renders while the last is read.
    pub frames_in_flight: usize,
    /// How long a fence wait may take before it fails with [`crate::Error::Timeout`] (and the
    /// renderer is lost). Default 60 s.
    pub fence_timeout: Duration,
    /// A directory for the Vulkan pipeline cache: one file per device UUID and driver
    /// version, read at creation (a damaged or foreign file is ignored, with a note in
    /// [`crate::Renderer::notes`]) and written by [`crate::Renderer::save_pipeline_cache`].
    /// Default `None`: pipelines are compiled anew by each renderer.
    pub pipeline_cache: Option<PathBuf>,
}

impl Default for RendererDesc {
    fn default() -> Self {
        RendererDesc {
            device: DeviceSelector::default(),
            validation: false,
            frames_in_flight: 2,
            fence_timeout: DEFAULT_FENCE_TIMEOUT,
            pipeline_cache: None,
        }
    }
}

/// A mesh uploaded to a renderer. Valid until that renderer destroys it or drops.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct MeshHandle {
    pub(crate) renderer: u32,
    pub(crate) index: usize,
}

impl MeshHandle {
    /// A handle no renderer gives out: a frame template's draw carries it where the mesh is
    /// filled in later (the stability suite's scenes). Drawing it is an error.
    #[cfg(feature = "measure")]
    pub(crate) const PLACEHOLDER: MeshHandle = MeshHandle {
        renderer: 0,
        index: usize::MAX,
    };
}

/// The live item a handle (its renderer's id, its index) names in `items`, of the renderer
/// whose id is `own`; `what` is its article and noun, for the messages.
pub(super) fn live<'a, T>(
    items: &'a [Option<T>],
    own: u32,
    (renderer, index): (u32, usize),
    (article, noun): (&str, &str),
) -> crate::error::Result<&'a T> {
    use crate::error::Error;
    if renderer != own {
        return Err(Error::InvalidHandle(format!(
            "{article} {noun} handle of another renderer"
        )));
    }
    items
        .get(index)
        .and_then(Option::as_ref)
        .ok_or_else(|| Error::InvalidHandle(format!("a destroyed {noun} handle")))
}

/// A material uploaded to a renderer. Valid until that renderer destroys it or drops.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct MaterialHandle {
    pub(crate) renderer: u32,
    pub(crate) index: usize,
}

impl MaterialHandle {
    /// As [`MeshHandle::PLACEHOLDER`].
    #[cfg(feature = "measure")]
    pub(crate) const PLACEHOLDER: MaterialHandle = MaterialHandle {
        renderer: 0,
        index: usize::MAX,
    };
}

/// One draw of a frame: a mesh (or a range of its indices) with a material, placed by its own
/// model matrix.
#[derive(Clone, Debug, PartialEq)]
pub struct Draw {
    pub mesh: MeshHandle,
    pub material: MaterialHandle,
    /// Object to world, in f64: composed with the camera in f64, so that objects far from the
    /// origin do not shake. A mirroring matrix (negative determinant) flips the tangent frame's
    /// handedness for this draw.
    pub model: DMat4,
    /// The indices to draw (a whole number of triangles), e.g. one material's part of an OBJ;
    /// `None` draws the whole mesh.
    pub indices: Option<Range<u32>>,
}

impl Draw {
    /// The whole mesh with the material, where the mesh was modelled.
    pub fn new(mesh: MeshHandle, material: MaterialHandle) -> Draw {
        Draw {
            mesh,
            material,
            model: DMat4::IDENTITY,
            indices: None,
        }
    }

    /// One draw per part of a loaded OBJ (one per material), given its uploaded mesh and
    /// materials (in `scene.materials`' order). A part whose material is missing from
    /// `materials` is left out.
    pub fn for_obj(scene: &LoadedObj, mesh: MeshHandle, materials: &[MaterialHandle]) -> Vec<Draw> {
        scene
            .parts
            .iter()
            .filter_map(|part| {
                Some(Draw {
                    indices: Some(part.indices.clone()),
                    ..Draw::new(mesh, *materials.get(part.material)?)
                })
            })
            .collect()
    }

    /// One draw per draw of a loaded model (a glTF primitive and node, or an OBJ part), given
    /// its uploaded meshes and materials in the model's order. A draw whose mesh or material
    /// is missing from them is left out.
    pub fn for_model(
        model: &Model,
        meshes: &[MeshHandle],
        materials: &[MaterialHandle],
    ) -> Vec<Draw> {
        model
            .draws
            .iter()
            .filter_map(|draw| {
                Some(Draw {
                    model: draw.model,
                    indices: draw.indices.clone(),
                    ..Draw::new(*meshes.get(draw.mesh)?, *materials.get(draw.material)?)
                })
            })
            .collect()
    }
}

/// One frame: its size, camera, lights, background and the draws in it.
#[derive(Clone, Debug, PartialEq)]
pub struct FrameDesc {
    pub width: u32,
    pub height: u32,
    /// Background, as sRGB bytes (what the PNG will hold where nothing is drawn).
    pub background: [u8; 4],
    pub camera: Camera,
    /// Up to [`crate::scene::MAX_LIGHTS`] lights; every draw is lit by all of them.
    pub lights: Vec<Light>,
    /// Linear ambient light, multiplied by the albedo.
    pub ambient: Vec3,
    /// Where the shading normal comes from. `Tangent` (the default) is the lesson's method;
    /// `Fragment` is the lesson's `useNormalTexture = 0`.
    pub method: Method,
    /// Samples per pixel: 1, 2, 4 or 8 (what the device supports), resolved before readback.
    /// Default 1: one sample at each pixel centre, so that frames compare exactly against
    /// goldens and the CPU-side measurements; 4 smooths silhouettes for capture.
    pub samples: u32,
    /// Drawn in order; empty renders only the background.
    pub draws: Vec<Draw>,
    /// Exposure and tone curve, applied to each fragment's linear colour before it is
    /// written. Default: neither (the colour as shaded).
    pub tone: Tone,
    /// Image-based light for PBR materials (their ambient light then comes from it, not
    /// from `ambient`). Default none.
    pub environment: Option<super::EnvironmentLight>,
}

impl FrameDesc {
    /// A frame of the given size with the default light, a camera framing `mesh`, the
    /// default method and no draws yet.
    pub fn framing(mesh: &Mesh, width: u32, height: u32) -> FrameDesc {
        FrameDesc::framing_bounds(mesh.bounds(), width, height)
    }

    /// As [`FrameDesc::framing`], for world-space bounds (min, max), e.g. a
    /// [`crate::Model`]'s.
    pub fn framing_bounds((min, max): (Vec3, Vec3), width: u32, height: u32) -> FrameDesc {
        FrameDesc {
            width,
            height,
            background: [24, 26, 31, 255],
            camera: Camera::framing(min, max, crate::scene::DEFAULT_VIEW_DIRECTION),
            lights: vec![Light::default()],
            ambient: DEFAULT_AMBIENT,
            method: Method::default(),
            samples: 1,
            draws: Vec::new(),
            tone: Tone::default(),
            environment: None,
        }
    }
}
