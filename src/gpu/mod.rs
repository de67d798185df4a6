//! Explicit Vulkan on ash: one file per concept. Nothing here knows about OBJ files.

pub mod buffer;
pub mod command;
pub mod compute;
pub mod context;
pub mod descriptor;
pub mod device;
pub mod format;
pub mod frame;
pub mod image;
pub mod messenger;
pub mod pipeline;
pub mod pipeline_cache;
pub mod query;
pub mod sampler;
pub mod shader;
pub mod target;
pub mod texture;
pub mod upload;
