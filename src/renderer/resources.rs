//! Uploading meshes and materials (all of a scene in one submission) and destroying them.

use std::{
    collections::{hash_map::Entry, HashMap},
    sync::Arc,
};

use ash::vk;
use glam::Vec3;

use super::textures::{
    check_material_chains, level_bytes, material_chains, narrowed_chains, texture_descs,
    MaterialChains, MaterialTextures,
};
use super::{desc::live, MaterialHandle, MeshHandle, Renderer};
use crate::{
    error::{Error, Result},
    gpu::{
        buffer::Buffer,
        context::Context,
        descriptor::{self, MaterialBindings, SetKind},
        image::Image,
        pipeline::{self, MeshPipeline, MATERIAL_TEXTURES},
        texture::TextureDesc,
        upload::{upload, BufferContents, Uploaded},
    },
    scene::{ClosedPieces, MaterialDesc, Mesh, PreparedMaterial, Vertex},
};

/// What a material's set binds: the upload's texture in each slot, and the samplers.
type MaterialBinds = (
    [Option<usize>; MATERIAL_TEXTURES as usize],
    [vk::Sampler; MATERIAL_TEXTURES as usize],
);

/// What the renderer keeps of a mesh besides its buffers.
struct MeshShape {
    index_count: u32,
    closed: ClosedPieces,
    convex: bool,
    bounds: (Vec3, Vec3),
}

pub(super) struct GpuMesh {
    pub(super) vertices: Buffer,
    pub(super) indices: Buffer,
    pub(super) index_count: u32,
    /// Which of its triangles make closed pieces, and their outward winding
    /// (`Mesh::closed_winding` for the whole): the inward faces of a draw of whole closed
    /// pieces may be culled when the camera is outside them.
    pub(super) closed: ClosedPieces,
    /// Closed and convex (`Mesh::is_convex`): seen from outside with its inward faces culled,
    /// it needs no depth test on its own.
    pub(super) convex: bool,
    /// Object-space bounds (min, max).
    pub(super) bounds: (Vec3, Vec3),
}

impl GpuMesh {
    /// # Safety
    /// No frame in flight may draw the mesh.
    pub(super) unsafe fn destroy(self, context: &mut Context) {
        // SAFETY: the caller's promise.
        unsafe {
            self.vertices.destroy(context);
            self.indices.destroy(context);
        }
    }
}

/// A material on the device: its constants (which reach the shaders through the draw's
/// record) and the set of textures and samplers its draws bind.
pub(super) struct GpuMaterial {
    pub(super) desc: MaterialDesc,
    /// Shared by the materials of one upload that bind the same textures and samplers (props
    /// of one texture atlas in colours of their own): consecutive draws of them bind it once.
    pub(super) set: Arc<MaterialSet>,
}

/// A material descriptor set and the textures it binds.
pub(super) struct MaterialSet {
    pub(super) descriptor_set: vk::DescriptorSet,
    /// Shared with the sets of the same upload that bind the same chain; the last set freed
    /// destroys the image.
    textures: Vec<Arc<Image>>,
}

impl GpuMaterial {
    /// # Safety
    /// No frame in flight may use the material.
    pub(super) unsafe fn destroy(self, context: &mut Context, pipeline: &MeshPipeline) {
        let Ok(set) = Arc::try_unwrap(self.set) else {
            return; // another material binds the set
        };
        // SAFETY: the caller's promise: no command buffer uses the set.
        unsafe { descriptor::free(context, pipeline, set.descriptor_set) };
        for image in set.textures {
            if let Ok(image) = Arc::try_unwrap(image) {
                // SAFETY: as above; no other set holds the image.
                unsafe { image.destroy(context) };
            }
        }
    }
}

fn check_mesh(mesh: &Mesh) -> Result<u32> {
    if mesh.indices.is_empty() || !mesh.indices.len().is_multiple_of(3) {
        return Err(Error::InvalidInput(format!(
            "a mesh needs a whole number of triangles; it has {} indices",
            mesh.indices.len()
        )));
    }
    if mesh
        .indices
        .iter()
        .any(|&i| i as usize >= mesh.vertices.len())
    {
        return Err(Error::InvalidInput("a mesh index is out of range".into()));
    }
    u32::try_from(mesh.indices.len())
        .map_err(|_| Error::InvalidInput("a mesh has over 2^32 indices".into()))
}

/// A mesh's shape as the renderer keeps it, checked.
fn mesh_shape(mesh: &Mesh) -> Result<MeshShape> {
    let index_count = check_mesh(mesh)?;
    let (closed, convex) = mesh.closed_shape();
    Ok(MeshShape {
        index_count,
        closed,
        convex,
        bounds: mesh.bounds(),
    })
}

/// Each mesh's vertex and index bytes, in upload order.
fn mesh_bytes(meshes: &[&Mesh]) -> Vec<(Vec<u8>, Vec<u8>)> {
    meshes
        .iter()
        .map(|m| {
            let indices = m.indices.iter().flat_map(|i| i.to_le_bytes()).collect();
            (vertex_bytes(&m.vertices), indices)
        })
        .collect()
}

/// The device-local buffers of the meshes: a vertex and an index buffer each.
fn mesh_buffers(mesh_bytes: &[(Vec<u8>, Vec<u8>)]) -> Vec<BufferContents<'_>> {
    let mut buffers = Vec::with_capacity(2 * mesh_bytes.len());
    for (vertices, indices) in mesh_bytes {
        buffers.push(BufferContents {
            name: "vertex buffer",
            usage: vk::BufferUsageFlags::VERTEX_BUFFER,
            bytes: vertices,
        });
        buffers.push(BufferContents {
            name: "index buffer",
            usage: vk::BufferUsageFlags::INDEX_BUFFER,
            bytes: indices,
        });
    }
    buffers
}

impl Renderer {
    /// Uploads meshes and prepared materials (textures decoded, mip chains made) in one
    /// submission through one staging buffer.
    ///
    /// # Errors
    /// An empty mesh, an index out of range, a texture larger than the device allows, too
    /// many materials, or a failed allocation or submission; nothing is kept then.
    pub fn upload_scene(
        &mut self,
        meshes: &[&Mesh],
        materials: &[&PreparedMaterial],
    ) -> Result<(Vec<MeshHandle>, Vec<MaterialHandle>)> {
        self.check_usable()?;
        let live_materials = self.materials.iter().flatten().count();
        if live_materials + materials.len() > pipeline::MAX_MATERIALS as usize {
            return Err(Error::Unsupported(format!(
                "a renderer holds at most {} materials",
                pipeline::MAX_MATERIALS
            )));
        }
        let shapes = meshes
            .iter()
            .map(|m| mesh_shape(m))
            .collect::<Result<Vec<_>>>()?;
        let mesh_bytes = mesh_bytes(meshes);
        let buffers = mesh_buffers(&mesh_bytes);
        check_material_chains(materials)?;
        let narrowed = narrowed_chains(materials, self.filter_16_bit);
        let chains: Vec<MaterialChains<'_>> = materials
            .iter()
            .zip(&narrowed)
            .map(|(m, narrowed)| {
                let own = material_chains(m);
                std::array::from_fn(|k| narrowed[k].as_ref().or(own[k]))
            })
            .collect();
        let level_bytes = level_bytes(&chains);
        let (textures, slots) = texture_descs(&chains, &level_bytes)?;
        let uploaded = upload(
            &mut self.context,
            &self.upload_commands,
            &mut self.deferred,
            &buffers,
            &textures,
        )
        .map_err(|e| self.note_fatal(e))?;
        self.keep_or_destroy(uploaded, shapes, materials, slots)
    }

    /// Keeps what an upload made, or, when keeping fails, destroys all of it: its handles
    /// were never returned.
    fn keep_or_destroy(
        &mut self,
        uploaded: Uploaded,
        shapes: Vec<MeshShape>,
        materials: &[&PreparedMaterial],
        slots: Vec<MaterialTextures>,
    ) -> Result<(Vec<MeshHandle>, Vec<MaterialHandle>)> {
        let (meshes_before, materials_before) = (self.meshes.len(), self.materials.len());
        let made_textures: Vec<Arc<Image>> = uploaded.textures.into_iter().map(Arc::new).collect();
        let made = self.keep_uploads(uploaded.buffers, &made_textures, shapes, materials, slots);
        if made.is_err() {
            let meshes: Vec<GpuMesh> = self.meshes.drain(meshes_before..).flatten().collect();
            let gpu_materials: Vec<GpuMaterial> =
                self.materials.drain(materials_before..).flatten().collect();
            // SAFETY: the upload was waited on and no frame was given these resources.
            unsafe {
                for mesh in meshes {
                    mesh.destroy(&mut self.context);
                }
                for material in gpu_materials {
                    material.destroy(&mut self.context, &self.pipeline);
                }
            }
        }
        for image in made_textures {
            if let Ok(image) = Arc::try_unwrap(image) {
                // SAFETY: as above; a texture no material holds is not used by anything.
                unsafe { image.destroy(&mut self.context) };
            }
        }
        made
    }

    /// Keeps what an upload made as meshes and materials, in the order asked for.
    fn keep_uploads(
        &mut self,
        buffers: Vec<Buffer>,
        made_textures: &[Arc<Image>],
        shapes: Vec<MeshShape>,
        materials: &[&PreparedMaterial],
        slots: Vec<MaterialTextures>,
    ) -> Result<(Vec<MeshHandle>, Vec<MaterialHandle>)> {
        let mut made_buffers = buffers.into_iter();
        let mut mesh_handles = Vec::with_capacity(shapes.len());
        for shape in shapes {
            let (Some(vertices), Some(indices)) = (made_buffers.next(), made_buffers.next()) else {
                return Err(Error::Internal("upload made too few buffers".into()));
            };
            self.meshes.push(Some(GpuMesh {
                vertices,
                indices,
                index_count: shape.index_count,
                closed: shape.closed,
                convex: shape.convex,
                bounds: shape.bounds,
            }));
            mesh_handles.push(MeshHandle {
                renderer: self.id,
                index: self.meshes.len() - 1,
            });
        }
        let mut material_handles = Vec::with_capacity(materials.len());
        let mut sets: HashMap<MaterialBinds, Arc<MaterialSet>> = HashMap::new();
        for (material, slot) in materials.iter().zip(slots) {
            let images = slot
                .slots
                .map(|i| i.and_then(|i| made_textures.get(i).cloned()));
            let desc = &material.desc;
            let default = crate::scene::SamplerDesc::default();
            let [mr, occlusion, emissive] = desc
                .pbr_maps
                .slots()
                .map(|(map, _)| map.map_or(default, |m| m.sampler));
            let mut samplers = [vk::Sampler::null(); MATERIAL_TEXTURES as usize];
            for (sampler, want) in samplers.iter_mut().zip([
                desc.albedo_sampler,
                desc.normal_sampler,
                mr,
                occlusion,
                emissive,
            ]) {
                *sampler = self.samplers.get(&self.context, &want)?;
            }
            let set = match sets.entry((slot.slots, samplers)) {
                Entry::Occupied(shared) => shared.get().clone(),
                Entry::Vacant(new) => {
                    // On failure the images go back to the upload, which destroys them.
                    let descriptor_set = self.material_set(&images, samplers)?;
                    let set = MaterialSet {
                        descriptor_set,
                        textures: images.into_iter().flatten().collect(),
                    };
                    new.insert(Arc::new(set)).clone()
                }
            };
            self.materials.push(Some(GpuMaterial {
                desc: material.desc.clone(),
                set,
            }));
            material_handles.push(MaterialHandle {
                renderer: self.id,
                index: self.materials.len() - 1,
            });
        }
        Ok((mesh_handles, material_handles))
    }

    /// Uploads one mesh's vertices and indices to device memory (through a staging buffer).
    ///
    /// # Errors
    /// As [`Renderer::upload_scene`].
    pub fn upload_mesh(&mut self, mesh: &Mesh) -> Result<MeshHandle> {
        let (meshes, _) = self.upload_scene(&[mesh], &[])?;
        meshes
            .into_iter()
            .next()
            .ok_or_else(|| Error::Internal("upload_scene returned no mesh".into()))
    }

    /// Decodes a material's textures and makes their mip chains on the CPU
    /// ([`MaterialDesc::prepare`]), then uploads them.
    ///
    /// # Errors
    /// A texture that is missing, undecodable or too large, or as [`Renderer::upload_scene`].
    pub fn upload_material(&mut self, desc: &MaterialDesc) -> Result<MaterialHandle> {
        self.check_usable()?;
        let prepared = desc.prepare()?;
        let (_, materials) = self.upload_scene(&[], &[&prepared])?;
        materials
            .into_iter()
            .next()
            .ok_or_else(|| Error::Internal("upload_scene returned no material".into()))
    }

    /// The white albedo, flat normal map and white linear map that stand in for a
    /// material's missing textures.
    pub(super) fn upload_default_textures(&mut self) -> Result<Vec<Image>> {
        let white = [255u8; 4];
        let flat = [128u8, 128, 255, 255];
        let texture = |name, format, bytes| TextureDesc {
            name,
            width: 1,
            height: 1,
            format,
            layers: 1,
            levels: vec![bytes],
        };
        let textures = [
            texture("white albedo", vk::Format::R8G8B8A8_SRGB, &white[..]),
            texture("flat normal map", vk::Format::R8G8B8A8_UNORM, &flat[..]),
            texture("white linear map", vk::Format::R8G8B8A8_UNORM, &white[..]),
        ];
        let uploaded = upload(
            &mut self.context,
            &self.upload_commands,
            &mut self.deferred,
            &[],
            &textures,
        )
        .map_err(|e| self.note_fatal(e))?;
        Ok(uploaded.textures)
    }

    /// A new material set pointing at the textures (the defaults where a material has none).
    fn material_set(
        &self,
        images: &[Option<Arc<Image>>; MATERIAL_TEXTURES as usize],
        samplers: [vk::Sampler; MATERIAL_TEXTURES as usize],
    ) -> Result<vk::DescriptorSet> {
        let [white, flat, white_linear] = &self.defaults[..] else {
            return Err(Error::Internal(
                "the default textures are made before any material".into(),
            ));
        };
        // A missing emissive map is white (sRGB), a missing metallic-roughness or occlusion
        // map white (linear): either leaves its factors as they are.
        let stand_ins = [white, flat, white_linear, white_linear, white];
        let view = |k: usize| images[k].as_deref().unwrap_or(stand_ins[k]).view;
        let set = descriptor::allocate(&self.context, &self.pipeline, SetKind::Material)?;
        let bindings = MaterialBindings {
            albedo: view(0),
            normal_map: view(1),
            albedo_sampler: samplers[0],
            normal_sampler: samplers[1],
            pbr_maps: [
                (view(2), samplers[2]),
                (view(3), samplers[3]),
                (view(4), samplers[4]),
            ],
        };
        // SAFETY: the set is freshly allocated and not in use by any command buffer.
        unsafe { descriptor::write_material_set(&self.context, set, &bindings) };
        Ok(set)
    }

    pub(super) fn mesh(&self, handle: MeshHandle) -> Result<&GpuMesh> {
        live(
            &self.meshes,
            self.id,
            (handle.renderer, handle.index),
            ("a", "mesh"),
        )
    }

    pub(super) fn material(&self, handle: MaterialHandle) -> Result<&GpuMaterial> {
        live(
            &self.materials,
            self.id,
            (handle.renderer, handle.index),
            ("a", "material"),
        )
    }

    /// Frees a mesh's buffers now rather than at drop. Waits for the frames in flight first
    /// (their images are kept for [`Renderer::wait`]). relief cannot see an engine's command
    /// buffers: those that [`Renderer::record`] wrote into must have finished first, as its
    /// `# Safety` section requires.
    ///
    /// # Errors
    /// [`Error::InvalidHandle`] for a handle destroyed or foreign, or a failed wait.
    pub fn destroy_mesh(&mut self, handle: MeshHandle) -> Result<()> {
        self.check_usable()?;
        self.mesh(handle)?;
        self.retire_all()?;
        if let Some(mesh) = self.meshes[handle.index].take() {
            // SAFETY: every frame in flight was retired: no submission draws the mesh.
            unsafe { mesh.destroy(&mut self.context) };
        }
        Ok(())
    }

    /// Frees a material's textures and descriptor set now rather than at drop (those it
    /// shares with other materials of its upload when the last of them goes). Waits for
    /// the frames in flight first (and, as for [`Renderer::destroy_mesh`], the engine's
    /// command buffers that `record` wrote into must have finished).
    ///
    /// # Errors
    /// [`Error::InvalidHandle`] for a handle destroyed or foreign, or a failed wait.
    pub fn destroy_material(&mut self, handle: MaterialHandle) -> Result<()> {
        self.check_usable()?;
        self.material(handle)?;
        self.retire_all()?;
        if let Some(material) = self.materials[handle.index].take() {
            // SAFETY: every frame in flight was retired: no submission uses the material.
            unsafe { material.destroy(&mut self.context, &self.pipeline) };
        }
        Ok(())
    }
}

/// The vertices as the vertex buffer holds them: every field in order, little-endian (the
/// pipeline's attribute offsets are checked against `Vertex`'s layout).
fn vertex_bytes(vertices: &[Vertex]) -> Vec<u8> {
    let mut bytes = Vec::with_capacity(size_of_val(vertices));
    for v in vertices {
        for value in v
            .position
            .iter()
            .chain(&v.normal)
            .chain(&v.uv)
            .chain(&v.tangent)
            .chain(&v.uv1)
        {
            bytes.extend_from_slice(&value.to_le_bytes());
        }
    }
    bytes
}
