//! What the commands share: the scene and device flags, their parsers, loading a scene onto
//! a renderer, checking validation, and writing outputs whole or not at all.

use std::path::PathBuf;

use clap::ValueEnum;
use glam::Vec3;
use relief::{DeviceSelector, Light};

pub(crate) mod cpu_caps;
mod environment;
mod load;
mod parse;
mod write;

pub(crate) use load::{
    check_validation, fit_depth_range, load_scene, new_renderer, save_pipeline_cache, Loaded,
};
pub(crate) use parse::{
    parse_degrees, parse_fraction, parse_light, parse_map_bits, parse_rgb8, parse_size, parse_vec3,
    Size,
};
pub(crate) use write::{
    create_dir, png_output, progress_bar, render_and_write, temporary_beside, write_atomically,
};

#[derive(Clone, Copy, Debug, ValueEnum)]
pub(crate) enum NormalYArg {
    /// Green is +V (OpenGL, Blender, glTF): the default.
    Up,
    /// Green is −V (DirectX).
    Down,
}

#[derive(Clone, Copy, Debug, ValueEnum)]
pub(crate) enum NormalChannelsArg {
    Rgb,
    Rg,
}

/// `--prefilter`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub(crate) enum PrefilterOn {
    Gpu,
    Cpu,
}

#[derive(Clone, Copy, Debug, ValueEnum)]
pub(crate) enum NormalMipsArg {
    Off,
    Renormalized,
    Toksvig,
}

#[derive(clap::Args, Clone)]
pub(crate) struct DeviceArgs {
    /// Vulkan device: an index, or part of a name or driver from `relief devices`
    /// (`lavapipe` and `swiftshader` name the CPU drivers). Default: the first hardware GPU,
    /// else the first device (lavapipe on a machine without a GPU).
    #[arg(long, value_name = "NAME|INDEX", env = "RELIEF_DEVICE")]
    pub(crate) device: Option<DeviceSelector>,
    /// Enable VK_LAYER_KHRONOS_validation with synchronization validation; any warning or
    /// error it reports is printed and makes the exit status non-zero.
    #[arg(long)]
    pub(crate) validate: bool,
    /// Directory of the Vulkan pipeline cache, one file per device and driver version, and
    /// of prefiltered environments (environments/, by the file's content).
    /// Default: $XDG_CACHE_HOME/relief, else ~/.cache/relief.
    #[arg(long, value_name = "DIR", conflicts_with = "no_pipeline_cache")]
    pub(crate) pipeline_cache: Option<PathBuf>,
    /// Compile every pipeline and prefilter every environment anew: neither read nor write
    /// the cache.
    #[arg(long)]
    pub(crate) no_pipeline_cache: bool,
}

impl DeviceArgs {
    /// The pipeline cache directory the flags and the environment give, if any.
    pub(super) fn pipeline_cache_dir(&self) -> Option<PathBuf> {
        if self.no_pipeline_cache {
            return None;
        }
        if let Some(dir) = &self.pipeline_cache {
            return Some(dir.clone());
        }
        let from_env = |name: &str| std::env::var_os(name).filter(|v| !v.is_empty());
        from_env("XDG_CACHE_HOME")
            .map(PathBuf::from)
            .or_else(|| from_env("HOME").map(|home| PathBuf::from(home).join(".cache")))
            .map(|cache| cache.join("relief"))
    }
}

#[derive(clap::Args)]
pub(crate) struct SceneArgs {
    /// Model to render: an OBJ (with its MTL), a glTF 2.0 `.gltf` or a `.glb`, told apart by
    /// the file's content. Without it, the built-in default scene (a brick cube).
    pub(crate) model: Option<PathBuf>,
    /// The glTF scene to draw, by index. Default: the file's default scene.
    #[arg(long, value_name = "N")]
    pub(crate) scene: Option<usize>,
    /// Look through the glTF file's camera N (perspective; the aspect ratio is the frame's, and
    /// its field of view replaces --fov). Default: frame the model's bounds, as for an OBJ.
    #[arg(long, value_name = "N", conflicts_with_all = ["eye", "target", "up"])]
    pub(crate) camera: Option<usize>,
    /// Let a glTF file read buffers and images outside its own folder (absolute paths, or
    /// `..` leading out), which is refused by default.
    #[arg(long)]
    pub(crate) allow_outside: bool,
    /// The order triangles are drawn in. auto: meshoptimizer's overdraw order for a draw
    /// where it cuts the overdraw (meshoptimizer's measure, at load) to 0.8 of the file
    /// order's or less, the file's order for the rest; file: the file's order; overdraw:
    /// the overdraw order for every draw. The order decides only which of two fragments at
    /// exactly the same depth wins.
    #[arg(long, value_enum, value_name = "ORDER", default_value = "auto")]
    pub(crate) triangle_order: TriangleOrderArg,
    /// How materials are shaded: auto (the default: pbr for glTF files and for an OBJ whose
    /// MTL uses the PBR extension, Pr, Pm, map_Pr or map_Pm; blinn-phong for the other OBJ
    /// files), blinn-phong (the lesson's model), or pbr: glTF's metallic-roughness BRDF
    /// (Appendix B) with a glTF file's metallic, roughness and emissive factors and its
    /// metallic-roughness, occlusion and emissive textures, an MTL's PBR extension, and
    /// other OBJ materials read as the dielectric of their Ns. Light intensities are glTF's (lux,
    /// candela): the default light then has intensity π, so that a white surface facing it
    /// shows white as under Blinn-Phong.
    #[arg(long, value_enum, value_name = "MODEL", default_value = "auto")]
    pub(crate) shading: ShadingArg,
    /// Tone curve taking the linear colour into [0, 1] before the sRGB encoding:
    /// khr-pbr-neutral (Khronos PBR Neutral), aces (ACES Hill with the Khronos sample
    /// viewer's exposure boost, as glTF's Render Fidelity scenarios use) or none. Default:
    /// khr-pbr-neutral for a frame shaded with PBR, none for Blinn-Phong. EXR frames are linear:
    /// written with neither a curve nor an exposure.
    #[arg(long, value_enum, value_name = "CURVE")]
    pub(crate) tonemap: Option<ToneArg>,
    /// Exposure in stops: the linear colour times 2^EV before the tone curve, -16 to 16.
    #[arg(
        long,
        value_name = "EV",
        default_value_t = 0.0,
        allow_hyphen_values = true
    )]
    pub(crate) exposure: f32,
    /// Image-based light for PBR materials, in place of --ambient: an equirectangular
    /// Radiance .hdr or OpenEXR .exr file (2:1 of linear radiance, +Y up, its centre column
    /// looking along +X, as the Khronos sample viewer reads it), `studio` (a studio made in
    /// code), or `none` (the ambient colour and the default light). Prefiltered at load (a
    /// GGX cube of five roughness levels, the irradiance, the split-sum table) and cached
    /// with the pipeline cache; bounded as textures are (--max-texture-mib). Default: studio
    /// for a frame shaded with PBR. A frame lit by an environment has no default light: only
    /// the file's lights and --light, --light-dir.
    #[arg(long, value_name = "FILE|studio|none")]
    pub(crate) environment: Option<PathBuf>,
    /// Where an environment is prefiltered when the cache does not hold it: gpu (a compute
    /// shader on the device that renders), or cpu (relief's threads, beside the device's
    /// start). Both sum the same samples: their cubes agree to float rounding (the GPU's
    /// atan2 and acos are approximate). A panorama larger than the device's storage buffers
    /// is prefiltered on the CPU, with a note.
    #[arg(long, value_enum, value_name = "WHERE", default_value = "gpu")]
    pub(crate) prefilter: PrefilterOn,
    /// Multiplies the environment's radiance.
    #[arg(long, value_name = "FACTOR", default_value_t = 1.0, value_parser = parse_fraction, requires = "environment")]
    pub(crate) environment_intensity: f32,
    /// Turns the environment about +Y by DEG degrees (the sample viewer's environment
    /// rotation: at 90 the file's centre column is seen looking along +Z).
    #[arg(long, value_name = "DEG", default_value_t = 0.0, value_parser = parse_degrees, allow_hyphen_values = true, requires = "environment")]
    pub(crate) environment_rotation: f32,
    /// Normal map (tangent space, UNORM) to use instead of the MTL's map_Bump/bump/norm.
    #[arg(long, value_name = "PATH")]
    pub(crate) normal_map: Option<PathBuf>,
    /// Albedo texture (sRGB) to use instead of the MTL's map_Kd.
    #[arg(long, value_name = "PATH")]
    pub(crate) albedo: Option<PathBuf>,
    /// Shade with the interpolated vertex normal (useNormalTexture = 0); same as
    /// `--method fragment`.
    #[arg(long)]
    pub(crate) no_normal_map: bool,
    /// Shading method: vertex (Gouraud), fragment (vertex normal per pixel), tangent (normal
    /// map with vertex tangents, the default), derivative (normal map with a screen-space
    /// frame), geometry (per-pixel, no map: for dense meshes), lesson and lesson-mv (the
    /// lesson's literal listing, with mNormal the inverse transpose or the model-view; kept
    /// to show where it fails, see docs/stability.md).
    #[arg(long, default_value = "tangent", value_name = "METHOD")]
    pub(crate) method: relief::Method,
    /// What the normal map's channels hold: rgb (x, y, z), or rg (x, y; z rebuilt).
    #[arg(long, value_enum, default_value = "rgb")]
    pub(crate) normal_channels: NormalChannelsArg,
    /// Normal map filtering at a distance: off (no mips), renormalized (mips), toksvig (mips
    /// and a specular lobe widened by the averaged normal's length: the stablest, measured).
    #[arg(long, value_enum, default_value = "toksvig")]
    pub(crate) normal_mips: NormalMipsArg,
    /// Normal map green-channel convention.
    #[arg(long, value_enum, value_name = "up|down", default_value = "up")]
    pub(crate) normal_y: NormalYArg,
    /// Camera position, world space. Default: framing the mesh from above, right and front.
    #[arg(long, value_parser = parse_vec3, value_name = "X,Y,Z", allow_hyphen_values = true)]
    pub(crate) eye: Option<Vec3>,
    /// Point the camera looks at. Default: the centre of the mesh's bounds.
    #[arg(long, value_parser = parse_vec3, value_name = "X,Y,Z", allow_hyphen_values = true)]
    pub(crate) target: Option<Vec3>,
    /// Camera up direction. Default: +Y, or +Z when the camera looks straight along Y.
    #[arg(long, value_parser = parse_vec3, value_name = "X,Y,Z", allow_hyphen_values = true)]
    pub(crate) up: Option<Vec3>,
    /// Vertical field of view in degrees, in (0, 180).
    #[arg(
        long,
        value_name = "DEGREES",
        default_value_t = 35.0,
        allow_hyphen_values = true
    )]
    pub(crate) fov: f32,
    /// Largest model file (OBJ, glTF, glb) and glTF buffer read, in MiB.
    #[arg(long, value_name = "MIB", default_value_t = 1024)]
    pub(crate) max_obj_mib: u64,
    /// Largest MTL file read, in MiB.
    #[arg(long, value_name = "MIB", default_value_t = 16)]
    pub(crate) max_mtl_mib: u64,
    /// Largest texture, in MiB: the file, and its decoded texels with their mip chain
    /// (checked from the header, before decoding).
    #[arg(long, value_name = "MIB", default_value_t = 256)]
    pub(crate) max_texture_mib: u64,
    /// Direction towards the one directional light, world space (with --light-color; for
    /// several lights or point lights use --light instead). Default -0.55,0.75,0.45, unless
    /// a glTF file has lights of its own (KHR_lights_punctual): then those, unless this or
    /// --light is given.
    #[arg(long, value_parser = parse_vec3, value_name = "X,Y,Z", allow_hyphen_values = true)]
    pub(crate) light_dir: Option<Vec3>,
    /// Colour of the one directional light, linear. Default 1,1,1.
    #[arg(long, value_parser = parse_vec3, value_name = "R,G,B")]
    pub(crate) light_color: Option<Vec3>,
    /// A light, given once per light (up to 8), replacing the --light-dir one:
    /// `dir:X,Y,Z:R,G,B[:INTENSITY]` (directional, X,Y,Z towards the light) or
    /// `point:X,Y,Z:R,G,B:RANGE[:INTENSITY]` (a point light at X,Y,Z, inverse-square
    /// falloff windowed to zero at RANGE; 0 = no range). Colours linear, intensity default 1.
    #[arg(long, value_parser = parse_light, value_name = "dir:..|point:..", allow_hyphen_values = true, conflicts_with_all = ["light_dir", "light_color"])]
    pub(crate) light: Vec<Light>,
    /// Samples per pixel (1, 2, 4, 8: what the device supports), resolved before the PNG is
    /// written. 1 (the default) matches the goldens exactly; 4 smooths silhouettes.
    #[arg(long, value_name = "N", default_value_t = 1)]
    pub(crate) samples: u32,
    /// Ambient light, linear, as a fraction of the albedo.
    #[arg(long, value_name = "FRACTION", default_value_t = 0.08, value_parser = parse_fraction)]
    pub(crate) ambient: f32,
    /// Background: a colour as sRGB bytes, or `environment`, the frame's environment drawn
    /// behind the model (its sharpest prefiltered level, 256² a face, as the Khronos sample
    /// viewer's skybox), exposed and toned as the model; for PBR frames.
    #[arg(long, value_parser = parse_background, value_name = "R,G,B|environment", default_value = "24,26,31")]
    pub(crate) background: Background,
    #[command(flatten)]
    pub(crate) gpu: DeviceArgs,
}

/// `--shading`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub(crate) enum ShadingArg {
    Auto,
    BlinnPhong,
    Pbr,
}

impl From<ShadingArg> for relief::scene::Shading {
    fn from(shading: ShadingArg) -> Self {
        match shading {
            ShadingArg::Auto => relief::scene::Shading::Auto,
            ShadingArg::BlinnPhong => relief::scene::Shading::BlinnPhong,
            ShadingArg::Pbr => relief::scene::Shading::Pbr,
        }
    }
}

/// `--background`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Background {
    Color([u8; 4]),
    Environment,
}

fn parse_background(text: &str) -> Result<Background, String> {
    if text.trim() == "environment" {
        return Ok(Background::Environment);
    }
    parse_rgb8(text).map(Background::Color)
}

/// `--tonemap`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub(crate) enum ToneArg {
    KhrPbrNeutral,
    Aces,
    None,
}

impl SceneArgs {
    /// The exposure and tone curve the flags ask for, with the default curve of the
    /// shading the model took (`pbr`).
    pub(crate) fn tone(&self, pbr: bool) -> relief::Tone {
        let curve = match self.tonemap {
            Some(ToneArg::KhrPbrNeutral) => relief::ToneCurve::KhrPbrNeutral,
            Some(ToneArg::Aces) => relief::ToneCurve::AcesHill,
            Some(ToneArg::None) => relief::ToneCurve::None,
            None if pbr => relief::ToneCurve::KhrPbrNeutral,
            None => relief::ToneCurve::None,
        };
        relief::Tone {
            curve,
            exposure: self.exposure,
        }
    }
}

/// `--triangle-order`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub(crate) enum TriangleOrderArg {
    Auto,
    File,
    Overdraw,
}

impl From<TriangleOrderArg> for relief::scene::TriangleOrder {
    fn from(order: TriangleOrderArg) -> Self {
        match order {
            TriangleOrderArg::Auto => relief::scene::TriangleOrder::Auto,
            TriangleOrderArg::File => relief::scene::TriangleOrder::File,
            TriangleOrderArg::Overdraw => relief::scene::TriangleOrder::Overdraw,
        }
    }
}
