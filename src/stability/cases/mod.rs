//! The failure cases, one function each (case 10, minification, has its own file).

mod lighting;
mod maps;
mod transform;
mod uv;

pub(super) use lighting::{back_faces, below_horizon, leaning_normals, silhouette};
pub(crate) use lighting::{leaning_quad, LEANING_LIGHT_DEGREES};
pub(crate) use maps::two_channel_map;
pub(super) use maps::{colour_space, green_channel, two_channel};
pub(crate) use transform::{moved, pre_transformed};
pub(super) use transform::{negative_scale, nonuniform_scale, precision, translation};
pub(crate) use uv::degenerate_uv_strip;
pub(super) use uv::{degenerate_uv, mirrored_quad, mirrored_sphere, obj_repair};
