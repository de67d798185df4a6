//! What the study sweeps: its grids of geometry, maps, samples and BRDFs, and every
//! configuration they make, in the order the study runs them.

use super::{Brdf, Config};
use crate::{scene::analytic::Surface, Method};

/// The grids the study sweeps.
#[derive(Clone, Debug)]
pub struct Plan {
    pub width: u32,
    pub height: u32,
    pub frames: usize,
    pub warmup: usize,
    pub reference_cells: u32,
    pub geometry_cells: Vec<u32>,
    pub base_cells: Vec<u32>,
    pub map_sizes: Vec<u32>,
    pub scenes: Vec<Surface>,
    /// Bits per channel of the baked normal maps: 8 (the default) or 16.
    pub map_bits: u8,
    /// Sample counts above 1 at which the first scene's geometry configurations are
    /// measured again (the MSAA rows, under Blinn-Phong).
    pub msaa_samples: Vec<u32>,
    /// The BRDFs every configuration is measured under (GGX without the vertex method).
    pub brdfs: Vec<Brdf>,
}

impl Plan {
    /// The full study: geometry up to 724² cells (1.05 M triangles), maps 64² to 2048².
    pub fn full() -> Plan {
        Plan {
            width: 256,
            height: 256,
            frames: 30,
            warmup: 5,
            reference_cells: 1024,
            geometry_cells: vec![4, 8, 16, 32, 64, 128, 256, 512, 724],
            base_cells: vec![2, 4, 8, 16, 32],
            map_sizes: vec![16, 32, 64, 128, 256, 512, 1024, 2048],
            scenes: Surface::STUDIED.to_vec(),
            map_bits: 8,
            msaa_samples: vec![4],
            brdfs: Brdf::ALL.to_vec(),
        }
    }

    /// What `relief render --max-error` chooses from: the quick sweep of one surface, with
    /// the full range of geometry so that the geometry-only answer is not coarse.
    pub fn least_model(scene: Surface) -> Plan {
        Plan {
            scenes: vec![scene],
            brdfs: vec![Brdf::BlinnPhong],
            geometry_cells: Plan::full().geometry_cells,
            ..Plan::quick()
        }
    }

    /// A small sweep for CI (well under a minute on 2 cores).
    pub fn quick() -> Plan {
        Plan {
            width: 128,
            height: 128,
            frames: 30,
            warmup: 3,
            reference_cells: 512,
            geometry_cells: vec![4, 16, 64, 128],
            base_cells: vec![4, 16],
            map_sizes: vec![16, 32, 64, 128, 256],
            scenes: Surface::STUDIED.to_vec(),
            map_bits: 8,
            msaa_samples: vec![4],
            brdfs: Brdf::ALL.to_vec(),
        }
    }

    /// Every configuration, in the order the study runs them: each scene under each BRDF.
    pub fn configs(&self) -> Vec<Config> {
        let mut configs = Vec::new();
        for &scene in &self.scenes {
            for &brdf in &self.brdfs {
                configs.extend(self.scene_configs(scene, brdf));
            }
        }
        configs
    }

    /// One scene's configurations under one BRDF.
    fn scene_configs(&self, scene: Surface, brdf: Brdf) -> Vec<Config> {
        let config = |method, cells, map_size, samples| Config {
            scene,
            method,
            cells,
            map_size,
            samples,
            brdf,
        };
        let mut configs = Vec::new();
        for &cells in &self.geometry_cells {
            configs.push(config(Method::Geometry, cells, 0, 1));
        }
        if Some(&scene) == self.scenes.first() && brdf == Brdf::BlinnPhong {
            for &samples in &self.msaa_samples {
                for &cells in &self.geometry_cells {
                    configs.push(config(Method::Geometry, cells, 0, samples));
                }
            }
        }
        let unmapped: &[Method] = match brdf {
            Brdf::BlinnPhong => &[Method::Vertex, Method::Fragment],
            Brdf::Ggx => &[Method::Fragment],
        };
        for &method in unmapped {
            for &cells in &self.base_cells {
                configs.push(config(method, cells, 0, 1));
            }
        }
        for method in [Method::Tangent, Method::Derivative] {
            for &cells in &self.base_cells {
                for &map_size in &self.map_sizes {
                    configs.push(config(method, cells, map_size, 1));
                }
            }
        }
        configs
    }
}
