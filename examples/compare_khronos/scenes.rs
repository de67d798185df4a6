//! The scenes compared with the Khronos sample viewer, written as `.glb` files: sphere grids,
//! the furnace, alpha, emissive, texture transform, punctual lights, and assets/cube.glb.

use std::path::Path;

use relief::{glam::Vec3, scene::Triangles, Mesh};
use serde_json::{json, Value};

#[path = "../../tests/common/gltf_writer.rs"]
mod gltf_writer;
use gltf_writer::Writer;

/// One compared scene: its model, its light, and the camera as the Render Fidelity harness
/// gives it to the viewer (an orbit about a target, 45° vertically).
pub struct Scene {
    pub name: &'static str,
    /// What it shows, for the table.
    pub about: &'static str,
    /// File name inside the scene directory.
    pub environment: &'static str,
    pub environment_intensity: f32,
    pub tonemap: &'static str,
    /// relief's `--background`: black, or `environment` (the viewer's skybox).
    pub background: &'static str,
    pub yaw_degrees: f32,
    pub pitch_degrees: f32,
    pub radius: f32,
    pub target: [f32; 3],
}

impl Scene {
    /// The eye the viewer's camera ends at: its transform is R_y(yaw)·R_x(pitch), looking
    /// down its −Z from `radius` away (the viewer's setRotation and setDistanceFromTarget).
    pub fn eye(&self) -> Vec3 {
        let (yaw, pitch) = (
            self.yaw_degrees.to_radians(),
            self.pitch_degrees.to_radians(),
        );
        let back = Vec3::new(
            yaw.sin() * pitch.cos(),
            -pitch.sin(),
            yaw.cos() * pitch.cos(),
        );
        Vec3::from(self.target) + back * self.radius
    }

    pub fn model(&self) -> String {
        format!("{}.glb", self.name)
    }
}

const FRONT: (f32, f32) = (0.0, 0.0);

fn scene(
    name: &'static str,
    about: &'static str,
    environment: &'static str,
    (yaw_degrees, pitch_degrees): (f32, f32),
    radius: f32,
) -> Scene {
    Scene {
        name,
        about,
        environment,
        environment_intensity: 1.0,
        tonemap: "khr-pbr-neutral",
        background: "0,0,0",
        yaw_degrees,
        pitch_degrees,
        radius,
        target: [0.0; 3],
    }
}

/// The scenes, in table order.
pub fn scenes() -> Vec<Scene> {
    vec![
        scene(
            "spheres",
            "metal (top) and dielectric, roughness 0 to 1",
            "studio.hdr",
            FRONT,
            7.0,
        ),
        Scene {
            tonemap: "none",
            background: "environment",
            ..scene(
                "furnace",
                "white spheres in a uniform grey (0.5) environment drawn behind, no tone curve",
                "grey.hdr",
                FRONT,
                5.5,
            )
        },
        scene(
            "emissive",
            "emissive factor, texture and strength 4, over a dark base",
            "studio.hdr",
            FRONT,
            5.5,
        ),
        scene(
            "alpha",
            "MASK (cutoff 0.5) and BLEND spheres before an opaque wall",
            "studio.hdr",
            FRONT,
            5.0,
        ),
        scene(
            "texture-transform",
            "one texture plain, offset, rotated and scaled",
            "studio.hdr",
            FRONT,
            5.0,
        ),
        Scene {
            environment_intensity: 0.1,
            ..scene(
                "lights",
                "a spot and a point light (KHR_lights_punctual), the studio at 0.1",
                "studio.hdr",
                (0.0, -35.0),
                6.0,
            )
        },
        scene("cube", "assets/cube.glb", "studio.hdr", (30.0, -25.0), 4.0),
    ]
}

/// A UV sphere of `radius` at `centre`: 48 segments around, 24 rings, MikkTSpace tangents.
fn sphere(radius: f32, centre: Vec3) -> Mesh {
    let (segments, rings) = (48u32, 24u32);
    let point = |i: u32, j: u32| {
        let phi = std::f32::consts::TAU * i as f32 / segments as f32;
        let theta = std::f32::consts::PI * j as f32 / rings as f32;
        let n = Vec3::new(
            -phi.sin() * theta.sin(),
            theta.cos(),
            -phi.cos() * theta.sin(),
        );
        (
            centre + n * radius,
            n,
            [i as f32 / segments as f32, 1.0 - j as f32 / rings as f32],
        )
    };
    let mut triangles = Triangles {
        normals: Some(Vec::new()),
        ..Default::default()
    };
    for j in 0..rings {
        for i in 0..segments {
            let corners = [
                point(i, j),
                point(i, j + 1),
                point(i + 1, j + 1),
                point(i + 1, j),
            ];
            for k in [0, 1, 2, 0, 2, 3] {
                let (p, n, uv) = corners[k];
                triangles.positions.push(p.to_array());
                if let Some(normals) = &mut triangles.normals {
                    normals.push(n.to_array());
                }
                triangles.uvs.push(uv);
            }
        }
    }
    Mesh::from_triangles(&triangles)
}

/// A quad facing +Z, `half` wide each way, at `centre`, UVs 0 to 1.
fn quad(half: f32, centre: Vec3) -> Mesh {
    let mut triangles = Triangles::quad(
        -half,
        half,
        -half,
        half,
        [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]],
    );
    for p in &mut triangles.positions {
        *p = (Vec3::from(*p) + centre).to_array();
    }
    Mesh::from_triangles(&triangles)
}

/// A model of `meshes` (each with its material index), `materials` and the images given.
fn model(
    meshes: &[(Mesh, usize)],
    materials: Value,
    images: &[image::RgbaImage],
    extra: Value,
) -> anyhow::Result<Vec<u8>> {
    let mut writer = Writer::default();
    let primitives: Vec<Value> = meshes
        .iter()
        .map(|(mesh, material)| gltf_writer::mesh_primitive(&mut writer, mesh, Some(*material)))
        .collect();
    let mut image_values = Vec::new();
    for image in images {
        let view = writer.view(&gltf_writer::png(image));
        image_values.push(json!({ "bufferView": view, "mimeType": "image/png" }));
    }
    let node_count = primitives.len();
    let mut root = json!({
        "scene": 0,
        "scenes": [{ "nodes": (0..node_count).collect::<Vec<_>>() }],
        "nodes": (0..node_count).map(|i| json!({ "mesh": i })).collect::<Vec<_>>(),
        "meshes": primitives.into_iter().map(|p| json!({ "primitives": [p] })).collect::<Vec<_>>(),
        "materials": materials,
        "samplers": [{ "magFilter": 9729, "minFilter": 9987 }],
        "textures": (0..images.len()).map(|i| json!({ "source": i, "sampler": 0 })).collect::<Vec<_>>(),
    });
    if !images.is_empty() {
        root["images"] = json!(image_values);
    }
    if let (Value::Object(fields), Value::Object(more)) = (&mut root, extra) {
        fields.extend(more);
    }
    Ok(writer.glb(root))
}

fn pbr(base: [f32; 4], metallic: f32, roughness: f32) -> Value {
    json!({ "pbrMetallicRoughness": { "baseColorFactor": base, "metallicFactor": metallic, "roughnessFactor": roughness } })
}

fn sphere_grid() -> anyhow::Result<Vec<u8>> {
    let mut meshes = Vec::new();
    let mut materials = Vec::new();
    for (row, (base, metallic)) in [
        ([1.0, 0.766, 0.336, 1.0], 1.0),
        ([0.8, 0.08, 0.06, 1.0], 0.0),
    ]
    .into_iter()
    .enumerate()
    {
        for column in 0..5 {
            let roughness = column as f32 / 4.0;
            let centre = Vec3::new(column as f32 * 1.05 - 2.1, 0.55 - row as f32 * 1.1, 0.0);
            meshes.push((sphere(0.48, centre), materials.len()));
            materials.push(pbr(base, metallic, roughness));
        }
    }
    model(&meshes, json!(materials), &[], json!({}))
}

fn furnace() -> anyhow::Result<Vec<u8>> {
    let mut meshes = Vec::new();
    let mut materials = Vec::new();
    for (row, metallic) in [1.0f32, 0.0].into_iter().enumerate() {
        for column in 0..3 {
            let centre = Vec3::new(column as f32 * 1.2 - 1.2, 0.6 - row as f32 * 1.2, 0.0);
            meshes.push((sphere(0.5, centre), materials.len()));
            materials.push(pbr([1.0; 4], metallic, column as f32 / 2.0));
        }
    }
    model(&meshes, json!(materials), &[], json!({}))
}

/// Stripes across u: `on` where the stripe is set, `off` between.
fn stripes(on: [u8; 4], off: [u8; 4]) -> image::RgbaImage {
    image::RgbaImage::from_fn(128, 128, |x, _| {
        image::Rgba(if (x / 16) % 2 == 0 { on } else { off })
    })
}

fn emissive() -> anyhow::Result<Vec<u8>> {
    let dark = |extra: Value| {
        let mut m = pbr([0.05, 0.05, 0.05, 1.0], 0.0, 0.5);
        if let (Value::Object(fields), Value::Object(more)) = (&mut m, extra) {
            fields.extend(more);
        }
        m
    };
    let materials = json!([
        dark(json!({ "emissiveFactor": [1.0, 0.45, 0.1] })),
        dark(json!({ "emissiveFactor": [1.0, 1.0, 1.0], "emissiveTexture": { "index": 0 } })),
        dark(
            json!({ "emissiveFactor": [0.1, 0.3, 1.0], "extensions": { "KHR_materials_emissive_strength": { "emissiveStrength": 4.0 } } })
        ),
    ]);
    let meshes: Vec<(Mesh, usize)> = (0..3)
        .map(|i| (sphere(0.55, Vec3::new(i as f32 * 1.3 - 1.3, 0.0, 0.0)), i))
        .collect();
    let texture = stripes([40, 220, 90, 255], [200, 30, 160, 255]);
    model(
        &meshes,
        materials,
        &[texture],
        json!({ "extensionsUsed": ["KHR_materials_emissive_strength"] }),
    )
}

fn alpha() -> anyhow::Result<Vec<u8>> {
    let materials = json!([
        pbr([0.7, 0.7, 0.7, 1.0], 0.0, 0.6),
        {
            "pbrMetallicRoughness": { "baseColorTexture": { "index": 0 }, "metallicFactor": 0.0, "roughnessFactor": 0.4 },
            "alphaMode": "MASK", "alphaCutoff": 0.5, "doubleSided": true
        },
        {
            "pbrMetallicRoughness": { "baseColorFactor": [0.1, 0.35, 0.9, 0.45], "metallicFactor": 0.0, "roughnessFactor": 0.2 },
            "alphaMode": "BLEND"
        },
    ]);
    let meshes = vec![
        (quad(2.0, Vec3::new(0.0, 0.0, -1.0)), 0),
        (sphere(0.7, Vec3::new(-0.85, 0.0, 0.0)), 1),
        (sphere(0.7, Vec3::new(0.85, 0.0, 0.0)), 2),
    ];
    // Opaque orange stripes with clear gaps; the cutoff falls between them.
    let texture = stripes([230, 120, 30, 255], [230, 120, 30, 40]);
    model(&meshes, materials, &[texture], json!({}))
}

/// A texture that shows its orientation: u in red, v in green, a dark grid every eighth.
fn orientation_texture() -> image::RgbaImage {
    image::RgbaImage::from_fn(128, 128, |x, y| {
        let line = x % 16 == 0 || y % 16 == 0;
        let shade = if line { 40 } else { 255 };
        let r = (x * 2) as u8;
        let g = (y * 2) as u8;
        image::Rgba([r.min(shade), g.min(shade), if line { 40 } else { 120 }, 255])
    })
}

fn texture_transform() -> anyhow::Result<Vec<u8>> {
    let textured = |transform: Value| {
        let mut info = json!({ "index": 0 });
        if !transform.is_null() {
            info["extensions"] = json!({ "KHR_texture_transform": transform });
        }
        json!({ "pbrMetallicRoughness": { "baseColorTexture": info, "metallicFactor": 0.0, "roughnessFactor": 0.7 } })
    };
    let materials = json!([
        textured(Value::Null),
        textured(json!({ "offset": [0.25, 0.1] })),
        textured(json!({ "rotation": 0.5 })),
        textured(json!({ "scale": [2.5, 1.5], "offset": [-0.2, 0.0] })),
    ]);
    let meshes: Vec<(Mesh, usize)> = (0..4)
        .map(|i| {
            let centre = Vec3::new(
                (i % 2) as f32 * 2.1 - 1.05,
                1.05 - (i / 2) as f32 * 2.1,
                0.0,
            );
            (quad(0.95, centre), i)
        })
        .collect();
    model(
        &meshes,
        materials,
        &[orientation_texture()],
        json!({ "extensionsUsed": ["KHR_texture_transform"] }),
    )
}

/// A quad `half` wide each way lying in the XZ plane, facing +Y.
fn floor(half: f32) -> Mesh {
    let mut triangles = Triangles::quad(
        -half,
        half,
        -half,
        half,
        [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]],
    );
    // R_x(−90°): +Z, the quad's face, turns to +Y.
    let turn = |p: &mut [f32; 3]| *p = [p[0], p[2], -p[1]];
    triangles.positions.iter_mut().for_each(turn);
    triangles.normals.iter_mut().flatten().for_each(turn);
    Mesh::from_triangles(&triangles)
}

fn lights() -> anyhow::Result<Vec<u8>> {
    let materials = json!([
        pbr([0.8, 0.8, 0.8, 1.0], 0.0, 0.5),
        pbr([0.9, 0.6, 0.3, 1.0], 1.0, 0.3)
    ]);
    let meshes = vec![(floor(3.0), 0), (sphere(0.6, Vec3::new(-0.5, 0.6, 0.0)), 1)];
    let half = std::f32::consts::FRAC_1_SQRT_2;
    let extra = json!({
        "extensionsUsed": ["KHR_lights_punctual"],
        "extensions": { "KHR_lights_punctual": { "lights": [
            { "type": "spot", "color": [1.0, 0.9, 0.75], "intensity": 12.0,
              "spot": { "innerConeAngle": 0.25, "outerConeAngle": 0.45 } },
            { "type": "point", "color": [0.4, 0.6, 1.0], "intensity": 5.0, "range": 4.0 },
        ] } },
        "scenes": [{ "nodes": [0, 1, 2, 3] }],
        "nodes": [
            { "mesh": 0 },
            { "mesh": 1 },
            // The spot looks down its node's −Z, turned to −Y.
            { "translation": [0.3, 2.6, 0.4], "rotation": [-half, 0.0, 0.0, half],
              "extensions": { "KHR_lights_punctual": { "light": 0 } } },
            { "translation": [1.4, 0.8, 0.9], "extensions": { "KHR_lights_punctual": { "light": 1 } } },
        ],
    });
    model(&meshes, materials, &[], extra)
}

/// A uniform panorama, 64×32, of radiance 0.5: a sphere that loses or gains energy shows
/// darker or brighter than the background, neither clamped (no tone curve).
fn write_grey(path: &Path) -> anyhow::Result<()> {
    let texels = vec![image::Rgb([0.5f32; 3]); 64 * 32];
    let file = std::io::BufWriter::new(std::fs::File::create(path)?);
    image::codecs::hdr::HdrEncoder::new(file).encode(&texels, 64, 32)?;
    Ok(())
}

/// relief's built-in studio as a Radiance file, so that both renderers light with its texels.
fn write_studio(path: &Path) -> anyhow::Result<()> {
    let studio = relief::Environment::studio();
    let texels: Vec<image::Rgb<f32>> = studio.texels().iter().map(|t| image::Rgb(*t)).collect();
    let file = std::io::BufWriter::new(std::fs::File::create(path)?);
    image::codecs::hdr::HdrEncoder::new(file).encode(
        &texels,
        studio.width() as usize,
        studio.height() as usize,
    )?;
    Ok(())
}

/// Writes every scene's model and the two environments into `dir`.
pub fn write_all(dir: &Path) -> anyhow::Result<()> {
    std::fs::create_dir_all(dir)?;
    write_studio(&dir.join("studio.hdr"))?;
    write_grey(&dir.join("grey.hdr"))?;
    let models: [(&str, Vec<u8>); 6] = [
        ("spheres", sphere_grid()?),
        ("furnace", furnace()?),
        ("emissive", emissive()?),
        ("alpha", alpha()?),
        ("texture-transform", texture_transform()?),
        ("lights", lights()?),
    ];
    for (name, bytes) in models {
        std::fs::write(dir.join(format!("{name}.glb")), bytes)?;
    }
    let cube = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/cube.glb");
    std::fs::copy(&cube, dir.join("cube.glb"))?;
    Ok(())
}
