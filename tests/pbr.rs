//! Frames shaded with glTF's metallic-roughness BRDF (`MaterialDesc::pbr`): a frame's draws
//! shade one way, and the BRDF behaves as Appendix B says where that is easy to see (the
//! conformance case `pbr-spheres` checks it pixel by pixel against the CPU reference).

mod common;

use relief::{glam::Vec3, scene::PbrFactors, Draw, Light, MaterialDesc, Method};

fn material(metallic: f32, roughness: f32) -> MaterialDesc {
    MaterialDesc {
        base_color: [0.8, 0.8, 0.8],
        pbr: Some(PbrFactors {
            metallic,
            roughness,
            emissive: [0.0; 3],
        }),
        ..MaterialDesc::default()
    }
}

/// The quad over [-1, 1]² at z = 0, facing +Z.
fn quad() -> relief::Mesh {
    relief::Mesh::from_triangles(&relief::scene::Triangles::quad(
        -1.0,
        1.0,
        -1.0,
        1.0,
        [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]],
    ))
}

/// A quad facing the camera with `material`, lit head on by a light of `intensity`, no
/// ambient: the centre pixel's red byte.
fn centre(material: &MaterialDesc, intensity: f32) -> u8 {
    centre_toned(material, intensity, relief::Tone::default())
}

/// As [`centre`], through an exposure and a tone curve.
fn centre_toned(material: &MaterialDesc, intensity: f32, tone: relief::Tone) -> u8 {
    let mut renderer = common::renderer();
    let mesh = quad();
    let mut frame = common::front_view(32, 32, Vec3::Z);
    frame.lights = vec![Light {
        intensity,
        ..Light::directional(Vec3::Z, Vec3::ONE)
    }];
    frame.ambient = Vec3::ZERO;
    frame.tone = tone;
    let image = common::render(&mut renderer, &mesh, material, frame);
    common::finish(renderer);
    image.get_pixel(16, 16).0[0]
}

#[test]
fn a_rough_dielectric_is_lambert_and_a_smooth_metal_holds_its_highlight() {
    // Lit and seen head on (N·L = N·V = V·H = 1), a fully rough dielectric shows
    // (1 − F) · baseColor / π plus F · Vis · D, with F = f0 = 0.04, D = 1/(π α²) = 1/π and
    // Vis = 1/4 at α = 1: (0.96 · 0.8 + 0.04/4) / π = 0.2477 of E. Under E = π: 0.778, sRGB
    // byte 228.
    let rough = centre(&material(0.0, 1.0), std::f32::consts::PI);
    eprintln!("rough dielectric, head on under E = π: {rough}");
    assert!((227..=231).contains(&rough), "{rough}");
    // A smooth metal's highlight head on is far brighter than its rough self.
    let smooth_metal = centre(&material(1.0, 0.2), 0.2);
    let rough_metal = centre(&material(1.0, 1.0), 0.2);
    assert!(
        smooth_metal > rough_metal + 100,
        "{smooth_metal} vs {rough_metal}"
    );
}

#[test]
fn exposure_and_tone_curves_shape_the_linear_colour() {
    use relief::{Tone, ToneCurve};
    let rough = material(0.0, 1.0);
    let pi = std::f32::consts::PI;
    let toned = |curve, exposure| centre_toned(&rough, pi, Tone { curve, exposure });
    // The rough dielectric above shows 0.778. Khronos PBR Neutral takes 0.04 off a grey in
    // [0.08, 0.76): 0.738, byte 223.
    let neutral = toned(ToneCurve::KhrPbrNeutral, 0.0);
    // A stop brighter, 1.556 is clipped without a curve; the curve rolls it off to
    // 1 - 0.24² / (1.516 + 0.24 - 0.76) = 0.942, byte 248.
    let bright_clipped = toned(ToneCurve::None, 1.0);
    let bright_neutral = toned(ToneCurve::KhrPbrNeutral, 1.0);
    // A stop darker and no curve: 0.389, byte 167.
    let dark = toned(ToneCurve::None, -1.0);
    // ACES Hill, boosted: 0.778 / 0.6 = 1.297 through the RRT and ODT fit (a grey stays grey
    // through both matrices, whose rows sum to 1) is 0.698, sRGB byte 218.
    let aces = toned(ToneCurve::AcesHill, 0.0);
    eprintln!("neutral {neutral}, a stop up {bright_clipped} / {bright_neutral}, a stop down {dark}, aces {aces}");
    assert!((221..=225).contains(&neutral), "{neutral}");
    assert_eq!(bright_clipped, 255);
    assert!((246..=250).contains(&bright_neutral), "{bright_neutral}");
    assert!((165..=170).contains(&dark), "{dark}");
    assert!((216..=220).contains(&aces), "{aces}");
}

#[test]
fn a_frame_shades_one_way_and_pbr_needs_a_per_fragment_method() {
    let mut renderer = common::renderer();
    let mesh = renderer.upload_mesh(&quad()).expect("mesh");
    let pbr = renderer
        .upload_material(&material(0.0, 0.5))
        .expect("material");
    let phong = renderer
        .upload_material(&MaterialDesc::default())
        .expect("material");
    let mut frame = common::front_view(16, 16, Vec3::Z);
    frame.draws = vec![Draw::new(mesh, pbr), Draw::new(mesh, phong)];
    let error = renderer.render(&frame).expect_err("a mixed frame");
    assert!(
        error.to_string().contains("mixes 1 draw(s) of PBR"),
        "{error}"
    );
    frame.draws = vec![Draw::new(mesh, pbr)];
    frame.method = Method::Vertex;
    let error = renderer.render(&frame).expect_err("PBR with Gouraud");
    assert!(
        error.to_string().contains("not with the vertex method"),
        "{error}"
    );
    // The renderer is still usable, and a PBR frame of the tangent method renders.
    frame.method = Method::Tangent;
    renderer.render(&frame).expect("a PBR frame");
    let path = renderer.last_frame_path().expect("a path").to_string();
    assert!(path.contains("PBR"), "{path}");
    common::finish(renderer);
}

/// An OBJ whose MTL uses the PBR extension is shaded with PBR by default (`Shading::Auto`),
/// its grey roughness and metallic maps packed into one metallic-roughness map; a plain OBJ
/// stays Blinn-Phong, and `Shading::BlinnPhong` drops the extension.
#[test]
fn an_mtl_pbr_extension_selects_pbr_and_packs_its_maps() {
    use relief::scene::{load_model, ModelOptions, Shading, Texels};
    let dir = common::scratch_dir("pbr", "mtl-extension");
    let obj = "mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 0 1\nusemtl a\nf 1/1 2/2 3/3\n";
    std::fs::write(dir.join("m.obj"), obj).unwrap();
    std::fs::write(dir.join("plain.obj"), obj.replace("mtllib m.mtl\n", "")).unwrap();
    std::fs::write(
        dir.join("m.mtl"),
        "newmtl a\nKd 0.8 0.8 0.8\nPm 0.5\nmap_Pr rough.png\nmap_Pm metal.png\nKe 0.2 0.1 0\n",
    )
    .unwrap();
    let grey = |size, value| image::GrayImage::from_pixel(size, size, image::Luma([value]));
    grey(8, 200).save(dir.join("rough.png")).unwrap();
    grey(4, 100).save(dir.join("metal.png")).unwrap();
    let auto = load_model(&dir.join("m.obj"), &ModelOptions::default()).expect("loads");
    assert!(auto.pbr_authored);
    let factors = auto.materials[0].pbr.expect("PBR");
    // Pm given: 0.5 (times the map); Pr absent with a map: 1; Ke read.
    assert_eq!((factors.metallic, factors.roughness), (0.5, 1.0));
    assert_eq!(factors.emissive, [0.2, 0.1, 0.0]);
    let prepared = auto.materials[0].prepare().expect("textures");
    let Some(Texels::Rgba8(packed)) = prepared.pbr_maps[0].as_ref().map(|c| c[0].clone()) else {
        panic!("a packed 8-bit metallic-roughness map");
    };
    // At the larger map's size; green the roughness map, blue the metallic one.
    assert_eq!(packed.dimensions(), (8, 8));
    assert_eq!(packed.get_pixel(3, 3).0[1..3], [200, 100]);
    let phong = load_model(
        &dir.join("m.obj"),
        &ModelOptions {
            shading: Shading::BlinnPhong,
            ..ModelOptions::default()
        },
    )
    .expect("loads");
    assert_eq!(phong.materials[0].pbr, None);
    let plain = load_model(&dir.join("plain.obj"), &ModelOptions::default()).expect("loads");
    assert!(!plain.pbr_authored && plain.materials[0].pbr.is_none());
}

/// Grey maps of other shapes are packed at the larger size of each side: a wide roughness
/// map and a tall metallic map make a square, which must fit the texture cap too.
#[test]
fn packed_grey_maps_stay_under_the_texture_cap() {
    use relief::scene::{InputLimits, MapRef, PbrMaps, TextureSource};
    let grey = |name: &str, w, h| {
        MapRef::new(TextureSource::Pixels {
            name: name.into(),
            image: image::RgbaImage::from_pixel(w, h, image::Rgba([90, 90, 90, 255])),
        })
    };
    let material = MaterialDesc {
        pbr_maps: PbrMaps {
            roughness: Some(grey("wide.png", 64, 1)),
            metallic: Some(grey("tall.png", 1, 64)),
            ..PbrMaps::default()
        },
        ..material(0.0, 1.0)
    };
    // 64 x 64 x 4 bytes and a third for the mips: 21,845 bytes.
    let limits = |texture_bytes| InputLimits {
        texture_bytes,
        ..InputLimits::default()
    };
    let prepared = material.prepare_with(&limits(21_845)).expect("fits");
    let chain = prepared.pbr_maps[0].as_ref().expect("packed");
    assert_eq!(chain[0].dimensions(), (64, 64));
    let error = material
        .prepare_with(&limits(21_844))
        .expect_err("over the cap")
        .to_string();
    assert!(
        error.contains("wide.png and tall.png") && error.contains("64x64"),
        "{error}"
    );
}

/// glTF's MASK in a multisampled frame is alpha to coverage: where the texture's alpha
/// crosses the cutoff, the edge is smoothed across the pixel's samples as a geometric edge
/// is, in the same place as discard's hard edge in a single-sample frame. The masked draw
/// writes no alpha: the frame stays opaque.
#[test]
fn a_masked_edge_is_smoothed_by_alpha_to_coverage_when_multisampled() {
    use relief::image::{Rgba, RgbaImage};
    // Alpha ramps across u, crossing the 0.5 cutoff at the quad's middle.
    let ramp = RgbaImage::from_fn(64, 4, |x, _| Rgba([255, 255, 255, (x * 4 + 2) as u8]));
    let material = MaterialDesc {
        albedo: Some(common::pixels("alpha ramp", ramp)),
        alpha: relief::scene::AlphaMode::Mask { cutoff: 0.5 },
        unlit: true,
        base_color: [1.0; 3],
        ..material(0.0, 0.5)
    };
    // A quad wider than the view: the only edge is the mask's.
    let mesh = relief::Mesh::from_triangles(&relief::scene::Triangles::quad(
        -2.0,
        2.0,
        -2.0,
        2.0,
        [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]],
    ));
    let mut renderer = common::renderer();
    let mut frame_at = |samples: u32| {
        let mut frame = common::front_view(64, 64, Vec3::Z);
        frame.samples = samples;
        common::render(&mut renderer, &mesh, &material, frame)
    };
    let (single, multi) = (frame_at(1), frame_at(4));
    common::finish(renderer);
    let partial = |image: &RgbaImage| image.pixels().filter(|p| p[0] > 0 && p[0] < 255).count();
    assert_eq!(partial(&single), 0, "one sample: discard's hard edge");
    assert!(
        partial(&multi) >= 64,
        "four samples: every row has a smoothed edge pixel ({} partial pixels)",
        partial(&multi)
    );
    assert!(
        multi.pixels().chain(single.pixels()).all(|p| p[3] == 255),
        "the frame stays opaque"
    );
    for y in 0..64 {
        let covered = |image: &RgbaImage| -> f32 {
            (0..64)
                .map(|x| f32::from(image.get_pixel(x, y)[0]) / 255.0)
                .sum()
        };
        let (hard, smooth) = (covered(&single), covered(&multi));
        assert!(
            (hard - smooth).abs() <= 1.0,
            "row {y}: {hard} pixels covered, {smooth} with coverage"
        );
    }
}
