//! The frame model: many draws per frame, lights, frames in flight, multisampling, and the
//! failure paths (bad frames refused before anything is submitted, a timeout that leaves the
//! renderer lost but its teardown clean). Every renderer runs with validation and
//! synchronization validation on; `common::finish` fails on any message, leaks included.

use relief::Measure as _;
mod common;

use std::{collections::VecDeque, time::Duration};

use glam::{DMat4, DVec3, Vec3};
use image::{Rgba, RgbaImage};
use relief::{
    scene::{Mesh, Triangles, Vertex},
    Draw, Error, FrameDesc, Light, Renderer, RendererDesc,
};

const UNIT_UV: [[f32; 2]; 4] = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]];

fn renderer_with(slots: usize) -> Renderer {
    Renderer::new(&RendererDesc {
        device: common::device(),
        validation: true,
        frames_in_flight: slots,
        ..RendererDesc::default()
    })
    .expect("a validated renderer")
}

/// 20 frames of the default scene from cameras around it.
fn orbit(base: &FrameDesc) -> Vec<FrameDesc> {
    (0..20)
        .map(|i| {
            let mut frame = base.clone();
            let angle = i as f32 * 0.31;
            let offset = frame.camera.eye - frame.camera.target;
            let turned = glam::Quat::from_rotation_y(angle) * offset;
            frame.camera.eye = frame.camera.target + turned;
            frame
        })
        .collect()
}

#[test]
fn frames_in_flight_give_the_images_of_render_one_by_one() {
    let mut reference_renderer = renderer_with(1);
    let base = common::default_frame(&mut reference_renderer, 96, 80);
    let reference: Vec<RgbaImage> = orbit(&base)
        .iter()
        .map(|f| reference_renderer.render(f).expect("render"))
        .collect();
    common::finish(reference_renderer);
    // The frames differ from each other, so a stale or swapped readback cannot pass.
    assert!(reference.windows(2).all(|w| w[0] != w[1]));
    for slots in [1, 2, 3] {
        let mut renderer = renderer_with(slots);
        let base = common::default_frame(&mut renderer, 96, 80);
        let frames = orbit(&base);
        // Keep `slots` frames in flight, waiting for the oldest.
        let mut pending = VecDeque::new();
        let mut images = Vec::new();
        for frame in &frames {
            if pending.len() == slots {
                images.push(renderer.wait(pending.pop_front().unwrap()).expect("wait"));
            }
            pending.push_back(renderer.submit(frame).expect("submit"));
        }
        while let Some(p) = pending.pop_front() {
            images.push(renderer.wait(p).expect("wait"));
        }
        for (i, (image, expected)) in images.iter().zip(&reference).enumerate() {
            assert!(image == expected, "{slots} slots: frame {i} differs");
        }
        // Submitting all 20 before waiting for any: the renderer waits for the oldest slot
        // and keeps its image; waiting in reverse order still gives each frame its own.
        let all: Vec<_> = frames
            .iter()
            .map(|f| renderer.submit(f).expect("submit"))
            .collect();
        for (i, p) in all.into_iter().enumerate().rev() {
            let image = renderer.wait(p).expect("wait");
            assert!(
                image == reference[i],
                "{slots} slots, all submitted: frame {i} differs"
            );
        }
        common::finish(renderer);
    }
}

#[test]
fn a_timeout_makes_the_renderer_lost_and_teardown_stays_clean() {
    let mut renderer = renderer_with(2);
    let frame = common::default_frame(&mut renderer, 1024, 1024);
    renderer
        .render(&frame)
        .expect("a frame with the normal timeout");
    // A zero timeout: the wait returns before lavapipe has drawn a 1024² frame.
    renderer.set_fence_timeout(Duration::ZERO);
    let mut timed_out = None;
    for _ in 0..10 {
        match renderer.render(&frame) {
            Ok(_) => continue,
            Err(e) => {
                timed_out = Some(e);
                break;
            }
        }
    }
    let error = timed_out.expect("a zero fence timeout times out within 10 frames");
    assert!(matches!(error, Error::Timeout(_)), "{error}");
    assert!(renderer.is_lost());
    // Every later call says so, and touches nothing the pending frame uses.
    renderer.set_fence_timeout(Duration::from_secs(60));
    for result in [
        renderer.render(&frame).map(drop),
        renderer.submit(&frame).map(drop),
        renderer
            .upload_mesh(&Mesh::from_triangles(&Triangles::quad(
                -1.0, 1.0, -1.0, 1.0, UNIT_UV,
            )))
            .map(drop),
        renderer.destroy_mesh(frame.draws[0].mesh),
    ] {
        let e = result.expect_err("a lost renderer refuses work");
        assert!(matches!(e, Error::Lost(_)), "{e}");
    }
    // Drop waits for the device, then frees everything: no validation message, no leak.
    common::finish(renderer);
}

#[test]
fn bad_frames_are_refused_and_the_renderer_stays_usable() {
    let mut renderer = renderer_with(2);
    let good = common::default_frame(&mut renderer, 32, 32);
    let mut other = renderer_with(1);
    let foreign = common::default_frame(&mut other, 32, 32).draws;
    let quad = Mesh::from_triangles(&Triangles::quad(-1.0, 1.0, -1.0, 1.0, UNIT_UV));
    let destroyed = renderer.upload_mesh(&quad).expect("mesh");
    renderer.destroy_mesh(destroyed).expect("destroy");
    let max = renderer.max_image_side();
    let mut cases: Vec<(&str, FrameDesc)> = vec![
        (
            "destroyed mesh",
            FrameDesc {
                draws: vec![Draw {
                    mesh: destroyed,
                    ..good.draws[0].clone()
                }],
                ..good.clone()
            },
        ),
        (
            "foreign handles",
            FrameDesc {
                draws: foreign,
                ..good.clone()
            },
        ),
        (
            "nine lights",
            FrameDesc {
                lights: vec![Light::default(); 9],
                ..good.clone()
            },
        ),
        (
            "zero light direction",
            FrameDesc {
                lights: vec![Light::directional(Vec3::ZERO, Vec3::ONE)],
                ..good.clone()
            },
        ),
        (
            "3 samples",
            FrameDesc {
                samples: 3,
                ..good.clone()
            },
        ),
        (
            "zero width",
            FrameDesc {
                width: 0,
                ..good.clone()
            },
        ),
        (
            "over the limit",
            FrameDesc {
                width: max + 1,
                ..good.clone()
            },
        ),
        (
            "indices not whole triangles",
            FrameDesc {
                draws: vec![Draw {
                    indices: Some(0..4),
                    ..good.draws[0].clone()
                }],
                ..good.clone()
            },
        ),
        (
            "non-finite model",
            FrameDesc {
                draws: vec![Draw {
                    model: DMat4::from_scale(DVec3::splat(f64::NAN)),
                    ..good.draws[0].clone()
                }],
                ..good.clone()
            },
        ),
    ];
    if !renderer.supported_sample_counts().contains(&8) {
        cases.push((
            "unsupported 8 samples",
            FrameDesc {
                samples: 8,
                ..good.clone()
            },
        ));
    }
    let expected = renderer.render(&good).expect("a good frame");
    for (what, frame) in &cases {
        let error = renderer.submit(frame).expect_err(what);
        let message = error.to_string();
        assert!(
            !message.is_empty() && !message.contains('\n'),
            "{what}: {message:?}"
        );
        assert!(!renderer.is_lost(), "{what}: {message}");
        // Nothing was submitted: the next frame renders as before.
        assert!(
            renderer.render(&good).expect("still usable") == expected,
            "{what}"
        );
    }
    // A pending frame belongs to its renderer.
    let theirs = other.submit(&FrameDesc {
        draws: Vec::new(),
        ..good.clone()
    });
    let error = renderer
        .wait(theirs.expect("submit"))
        .expect_err("foreign pending");
    assert!(matches!(error, Error::InvalidHandle(_)), "{error}");
    common::finish(other);
    common::finish(renderer);
}

/// Pixels that are neither the background nor the flat interior colour: the edges.
fn edge_pixels(image: &RgbaImage, background: Rgba<u8>, interior: Rgba<u8>) -> usize {
    image
        .pixels()
        .filter(|&&p| p != background && p != interior)
        .count()
}

#[test]
fn multisampling_resolves_edges_and_keeps_interiors() {
    let mut renderer = renderer_with(2);
    let counts = renderer.supported_sample_counts();
    assert!(counts.contains(&1) && counts.contains(&4), "{counts:?}");
    // A quad turned 20° so that its edges cross pixels at every coverage.
    let quad = Mesh::from_triangles(&Triangles::quad(-1.0, 1.0, -1.0, 1.0, UNIT_UV));
    let mesh = renderer.upload_mesh(&quad).expect("mesh");
    let material = renderer
        .upload_material(&common::grey_material(None))
        .expect("material");
    let base = FrameDesc {
        draws: vec![Draw {
            model: DMat4::from_rotation_z(20f64.to_radians()),
            ..Draw::new(mesh, material)
        }],
        ..common::front_view(64, 64, Vec3::new(0.0, 0.0, 1.0))
    };
    let background = Rgba([0, 0, 0, 255]);
    let one = renderer.render(&base).expect("1 sample");
    let interior = *one.get_pixel(32, 32);
    assert_ne!(interior, background);
    for samples in counts.iter().copied().filter(|&n| n > 1) {
        let image = renderer
            .render(&FrameDesc {
                samples,
                ..base.clone()
            })
            .expect("multisampled");
        // The interior shades at the pixel centre either way: the same colour.
        assert_eq!(*image.get_pixel(32, 32), interior, "{samples} samples");
        let (edges_one, edges_n) = (
            edge_pixels(&one, background, interior),
            edge_pixels(&image, background, interior),
        );
        assert!(
            edges_n > edges_one + 50,
            "{samples} samples: {edges_n} partly covered pixels, 1 sample {edges_one}"
        );
    }
    common::finish(renderer);
}

#[test]
fn lights_add_up_point_lights_fall_off_and_stop_at_their_range() {
    let mut renderer = renderer_with(1);
    let quad = Mesh::from_triangles(&Triangles::quad(-1.0, 1.0, -1.0, 1.0, UNIT_UV));
    let mesh = renderer.upload_mesh(&quad).expect("mesh");
    let material = renderer
        .upload_material(&common::grey_material(None))
        .expect("material");
    let frame = |lights: Vec<Light>| FrameDesc {
        lights,
        draws: vec![Draw::new(mesh, material)],
        ..common::front_view(64, 64, Vec3::Z)
    };
    let centre = |image: &RgbaImage| image.get_pixel(32, 32).0[0];
    let dark = renderer.render(&frame(Vec::new())).expect("ambient only");
    let red = Light::directional(Vec3::new(0.3, 0.2, 1.0), Vec3::new(0.6, 0.0, 0.0));
    let green = Light::directional(Vec3::new(-0.3, 0.1, 1.0), Vec3::new(0.0, 0.6, 0.0));
    let both = renderer
        .render(&frame(vec![red, green]))
        .expect("two lights");
    let only_red = renderer.render(&frame(vec![red])).expect("red");
    let p = both.get_pixel(32, 32).0;
    let r = only_red.get_pixel(32, 32).0;
    // Each light adds its own colour: the red channel is the red light's alone.
    assert_eq!(p[0], r[0]);
    assert!(p[1] > r[1] + 40, "green light missing: {p:?} vs {r:?}");
    // A point light 1 unit in front of the quad: the centre, nearest, is brightest.
    let near = Light::point(Vec3::new(0.0, 0.0, 1.0), Vec3::ONE, 0.0);
    let lit = renderer.render(&frame(vec![near])).expect("point");
    let corner = lit.get_pixel(44, 44).0[0];
    assert!(centre(&lit) > corner + 20, "{} vs {corner}", centre(&lit));
    // Out of range (range 0.5 < distance 1): nothing but the ambient term.
    let short = Light::point(Vec3::new(0.0, 0.0, 1.0), Vec3::ONE, 0.5);
    let unlit = renderer.render(&frame(vec![short])).expect("short range");
    assert!(unlit == dark, "a light beyond its range shines");
    common::finish(renderer);
}

#[test]
fn an_obj_with_two_materials_draws_each_with_its_own() {
    let dir = std::env::temp_dir().join(format!("relief-two-materials-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(
        dir.join("two.mtl"),
        "newmtl red\nKd 0.9 0.05 0.05\nKs 0 0 0\nnewmtl blue\nKd 0.05 0.05 0.9\nKs 0 0 0\n",
    )
    .unwrap();
    // Two quads side by side, the left red and the right blue, the blue one written first.
    std::fs::write(
        dir.join("two.obj"),
        "mtllib two.mtl\n\
         v -1 -1 0\nv 0 -1 0\nv 0 1 0\nv -1 1 0\nv 1 -1 0\nv 1 1 0\n\
         vn 0 0 1\n\
         usemtl blue\nf 2//1 5//1 6//1\nf 2//1 6//1 3//1\n\
         usemtl red\nf 1//1 2//1 3//1\nf 1//1 3//1 4//1\n",
    )
    .unwrap();
    let obj = relief::load_obj(&dir.join("two.obj")).expect("load");
    std::fs::remove_dir_all(&dir).ok();
    assert!(obj.warnings.is_empty(), "{:?}", obj.warnings);
    assert_eq!(obj.materials.len(), 2);
    assert_eq!(obj.parts.len(), 2);
    let mut renderer = renderer_with(1);
    let prepared: Vec<_> = obj.materials.iter().map(|m| m.prepare().unwrap()).collect();
    let prepared: Vec<_> = prepared.iter().collect();
    let (meshes, materials) = renderer
        .upload_scene(&[&obj.mesh], &prepared)
        .expect("upload");
    let frame = FrameDesc {
        draws: relief::Draw::for_obj(&obj, meshes[0], &materials),
        ..common::front_view(64, 64, Vec3::Z)
    };
    assert_eq!(frame.draws.len(), 2);
    let image = renderer.render(&frame).expect("render");
    let left = image.get_pixel(20, 32).0;
    let right = image.get_pixel(44, 32).0;
    assert!(
        left[0] > 3 * left[2] && left[0] > 100,
        "left is not red: {left:?}"
    );
    assert!(
        right[2] > 3 * right[0] && right[2] > 100,
        "right is not blue: {right:?}"
    );
    common::finish(renderer);
}

#[test]
fn many_draws_of_one_mesh_each_take_their_own_matrix() {
    let mut renderer = renderer_with(2);
    let quad = Mesh::from_triangles(&Triangles::quad(-0.1, 0.1, -0.1, 0.1, UNIT_UV));
    let mesh = renderer.upload_mesh(&quad).expect("mesh");
    let material = renderer
        .upload_material(&common::grey_material(None))
        .expect("material");
    // A 10×10 grid of small quads, 100 draws.
    let draws: Vec<Draw> = (0..100)
        .map(|i| Draw {
            model: DMat4::from_translation(DVec3::new(
                f64::from(i % 10) * 0.22 - 0.99,
                f64::from(i / 10) * 0.22 - 0.99,
                0.0,
            )),
            ..Draw::new(mesh, material)
        })
        .collect();
    let frame = FrameDesc {
        draws,
        ..common::front_view(128, 128, Vec3::Z)
    };
    let image = renderer.render(&frame).expect("render");
    // Count the separate lit blobs along the middle row and column: ten each.
    let runs = |pixels: Vec<Rgba<u8>>| {
        let lit: Vec<bool> = pixels.iter().map(|p| p.0[0] > 20).collect();
        lit.windows(2).filter(|w| w[1] && !w[0]).count() + usize::from(lit[0])
    };
    let row = (0..128).map(|x| *image.get_pixel(x, 60)).collect();
    let column = (0..128).map(|y| *image.get_pixel(60, y)).collect();
    assert_eq!(runs(row), 10);
    assert_eq!(runs(column), 10);
    common::finish(renderer);
}

#[test]
fn uploads_align_16_bit_maps_and_refuse_broken_mip_chains() {
    use relief::scene::{MaterialDesc, Rgba16Image, Texels};
    let mut renderer = renderer_with(1);
    let quad = Mesh::from_triangles(&Triangles::quad(-1.0, 1.0, -1.0, 1.0, UNIT_UV));
    // An 8-bit albedo chain of an odd number of texels (4 bytes each) before a 16-bit
    // normal map (8 bytes a texel): unaligned, the map's copy offset breaks
    // VUID-vkCmdCopyBufferToImage-bufferOffset-01558, which the validation layer reports.
    let albedo = Texels::Rgba8(RgbaImage::from_pixel(5, 3, Rgba([200, 180, 160, 255])));
    let normal = Texels::Rgba16(Rgba16Image::from_pixel(
        8,
        8,
        image::Rgba([32768, 32768, 65535, 65535]),
    ));
    let prepared = relief::PreparedMaterial {
        desc: MaterialDesc::default(),
        albedo: Some(albedo.mip_chain(true)),
        normal_map: Some(normal.mip_chain(false)),
        pbr_maps: [None, None, None],
        notes: Vec::new(),
    };
    // A 16-bit albedo too: there is no 16-bit sRGB format, it is narrowed to 8 bits.
    let wide_albedo = relief::PreparedMaterial {
        albedo: Some(
            Texels::Rgba16(Rgba16Image::from_pixel(4, 4, image::Rgba([40000; 4]))).mip_chain(true),
        ),
        ..prepared.clone()
    };
    let (meshes, materials) = renderer
        .upload_scene(&[&quad], &[&prepared, &wide_albedo])
        .expect("upload");
    for material in &materials {
        let frame = FrameDesc {
            draws: vec![Draw::new(meshes[0], *material)],
            ..common::front_view(32, 32, Vec3::Z)
        };
        renderer.render(&frame).expect("render");
    }
    // Broken chains, as a caller could build them: refused, nothing kept.
    let level = |w, h| Texels::Rgba8(RgbaImage::from_pixel(w, h, Rgba([128, 128, 255, 255])));
    let broken = [
        ("no levels", vec![]),
        ("a wrong level size", vec![level(8, 8), level(3, 4)]),
        ("too many levels", vec![level(1, 1), level(1, 1)]),
        (
            "mixed depths",
            vec![level(2, 2), Texels::Rgba16(Rgba16Image::new(1, 1))],
        ),
    ];
    for (what, chain) in broken {
        let material = relief::PreparedMaterial {
            normal_map: Some(chain),
            ..prepared.clone()
        };
        let error = renderer.upload_scene(&[], &[&material]).expect_err(what);
        assert!(matches!(error, Error::InvalidInput(_)), "{what}: {error}");
    }
    common::finish(renderer);
}

#[test]
fn culling_closed_meshes_changes_no_pixel_from_outside_inside_or_through_the_near_plane() {
    let mut renderer = renderer_with(1);
    let base = common::default_frame(&mut renderer, 96, 80);
    let target = base.camera.target;
    let cameras = [
        // Outside, as framed: culled.
        (base.camera.eye, base.camera.near),
        // Inside the cube, looking at a face: nothing may be culled.
        (target + Vec3::new(0.1, 0.05, 0.2), 0.01),
        // Outside, but the near plane cuts into the cube: its inside shows through the cut.
        (target + Vec3::new(0.0, 0.0, 1.2), 0.5),
    ];
    let mirrored = DMat4::from_scale(DVec3::new(-1.0, 1.0, 1.0));
    for (eye, near) in cameras {
        for model in [DMat4::IDENTITY, mirrored] {
            let mut frame = base.clone();
            frame.camera.eye = eye;
            frame.camera.near = near;
            frame.draws[0].model = model;
            renderer.use_closed_mesh_culling(true);
            let culled = renderer.render(&frame).expect("culled");
            renderer.use_closed_mesh_culling(false);
            let double_sided = renderer.render(&frame).expect("double-sided");
            let background = Rgba(frame.background);
            assert!(
                culled.pixels().any(|p| *p != background),
                "eye {eye}: nothing drawn"
            );
            assert!(
                culled == double_sided,
                "eye {eye}, near {near}, det {}: culling changed the picture",
                model.determinant()
            );
        }
    }
    common::finish(renderer);
}

#[test]
fn the_light_variants_draw_what_the_light_loop_draws() {
    // One light takes the variant whose loop has a constant length, and lights that are all
    // directional the variant without the point-light branch; adding a black light takes the
    // general loop (and a black point light the point-light branch), which must add exactly
    // nothing. Each kind of light, each variant against the general one.
    let mut renderer = renderer_with(1);
    let directional = common::default_frame(&mut renderer, 96, 80);
    assert_eq!(directional.lights.len(), 1);
    let mut point = directional.clone();
    point.lights = vec![Light::point(
        Vec3::new(1.5, 2.0, 3.0),
        Vec3::splat(8.0),
        0.0,
    )];
    let black_directional = Light::directional(Vec3::new(0.3, 1.0, 0.2), Vec3::ZERO);
    let black_point = Light::point(Vec3::new(-1.0, 0.5, 2.0), Vec3::ZERO, 0.0);
    let with = |frame: &relief::FrameDesc, extra: &Light| {
        let mut more = frame.clone();
        more.lights.push(*extra);
        more
    };
    let background = Rgba(directional.background);
    for (name, one) in [("directional", &directional), ("point", &point)] {
        let variant = renderer.render(one).expect("one light");
        assert!(
            variant.pixels().filter(|p| **p != background).count() > 1000,
            "{name}: nothing drawn"
        );
        for (extra_name, extra) in [("directional", &black_directional), ("point", &black_point)] {
            let general = renderer.render(&with(one, extra)).expect("two lights");
            assert!(
                variant == general,
                "one {name} light: its variant differs from the loop with a black {extra_name} light"
            );
        }
    }
    common::finish(renderer);
}

/// A latitude-longitude sphere of radius `radius` at `center`, smooth normals, as triangles.
fn uv_sphere(center: Vec3, radius: f32, segments: u32, rings: u32) -> relief::scene::Triangles {
    sphere_of_quads(center, radius, segments, rings, false)
}

/// A UV sphere as many exporters write it: every ring of quads split in two, so each quad
/// at a pole gives one triangle with two corners at the pole (zero area).
fn uv_sphere_with_degenerate_poles(
    center: Vec3,
    radius: f32,
    segments: u32,
    rings: u32,
) -> relief::scene::Triangles {
    sphere_of_quads(center, radius, segments, rings, true)
}

fn sphere_of_quads(
    center: Vec3,
    radius: f32,
    segments: u32,
    rings: u32,
    degenerate_poles: bool,
) -> relief::scene::Triangles {
    let point = |r: u32, s: u32| {
        let theta = std::f32::consts::PI * r as f32 / rings as f32;
        let phi = std::f32::consts::TAU * (s % segments) as f32 / segments as f32;
        // sin(π) is not 0 in f32: the poles are put exactly on the axis.
        let ring = if r == 0 || r == rings {
            0.0
        } else {
            theta.sin()
        };
        let unit = Vec3::new(ring * phi.cos(), theta.cos(), ring * phi.sin());
        (
            (center + radius * unit).to_array(),
            [s as f32 / segments as f32, r as f32 / rings as f32],
        )
    };
    let mut triangles = relief::scene::Triangles::default();
    for r in 0..rings {
        for s in 0..segments {
            // Counter-clockwise seen from outside (y up, phi turning from +x towards +z).
            let quad = [
                point(r, s),
                point(r, s + 1),
                point(r + 1, s + 1),
                point(r + 1, s),
            ];
            let mut corners = vec![[quad[0], quad[2], quad[3]]];
            if r > 0 || degenerate_poles {
                corners.push([quad[0], quad[1], quad[2]]);
            }
            if r + 1 == rings && !degenerate_poles {
                corners = vec![[quad[0], quad[1], quad[2]]];
            }
            for (position, uv) in corners.into_iter().flatten() {
                triangles.positions.push(position);
                triangles.uvs.push(uv);
            }
        }
    }
    triangles
}

/// A mesh of bare positions (the other attributes zero) and triangles.
fn positions_mesh(positions: &[[f32; 3]], triangles: &[[u32; 3]]) -> Mesh {
    Mesh {
        vertices: positions
            .iter()
            .map(|&position| Vertex {
                position,
                ..Vertex::default()
            })
            .collect(),
        indices: triangles.iter().flatten().copied().collect(),
    }
}

/// An octahedron with its top apex at `top` on the z axis (1: regular; below 0: a dimple),
/// counter-clockwise seen from outside.
fn octahedron(top: f32) -> Mesh {
    let positions = [
        [1.0, 0.0, 0.0],
        [0.0, 1.0, 0.0],
        [-1.0, 0.0, 0.0],
        [0.0, -1.0, 0.0],
        [0.0, 0.0, top],
        [0.0, 0.0, -1.0],
    ];
    let mut triangles = Vec::new();
    for k in 0..4u32 {
        let (a, b) = (k, (k + 1) % 4);
        triangles.push([a, b, 4]);
        triangles.push([b, a, 5]);
    }
    positions_mesh(&positions, &triangles)
}

#[test]
fn convex_meshes_are_told_from_dented_split_and_open_ones() {
    let cube = relief::default_scene().expect("default scene").mesh;
    assert!(cube.is_convex(), "the cube, its faces split at seams");
    let mut flipped = cube.clone();
    for triangle in flipped.indices.chunks_exact_mut(3) {
        triangle.swap(1, 2);
    }
    assert!(flipped.is_convex(), "the cube wound clockwise");
    let sphere = Mesh::from_triangles(&uv_sphere(Vec3::ZERO, 1.0, 24, 12));
    assert_eq!(
        sphere.closed_winding(),
        Some(relief::scene::Winding::CounterClockwise)
    );
    assert!(sphere.is_convex(), "a UV sphere");
    let poles = Mesh::from_triangles(&uv_sphere_with_degenerate_poles(Vec3::ZERO, 1.0, 24, 12));
    assert_eq!(poles.indices.len(), 2 * 24 * 12 * 3, "every quad in two");
    assert!(
        poles.is_convex(),
        "a UV sphere with zero-area triangles at its poles"
    );
    assert!(octahedron(1.0).is_convex(), "an octahedron");
    assert!(
        octahedron(0.01).is_convex(),
        "an octahedron, nearly flat on top"
    );
    let dimpled = octahedron(-0.01);
    assert_eq!(
        dimpled.closed_winding(),
        Some(relief::scene::Winding::CounterClockwise)
    );
    assert!(!dimpled.is_convex(), "a dimple in the top");
    let mut two = octahedron(1.0);
    let far = two.vertices.iter().map(|v| Vertex {
        position: [v.position[0] + 3.0, v.position[1], v.position[2]],
        ..*v
    });
    let offset = two.vertices.len() as u32;
    let far: Vec<Vertex> = far.collect();
    two.vertices.extend(far);
    let more: Vec<u32> = two.indices.iter().map(|i| i + offset).collect();
    two.indices.extend(more);
    assert!(two.closed_winding().is_some());
    assert!(!two.is_convex(), "two convex pieces overlap on screen");
    let mut open = sphere;
    open.indices.truncate(open.indices.len() - 3);
    assert!(!open.is_convex(), "an open sphere");
}

#[test]
fn the_depth_test_is_left_out_only_where_no_two_fragments_meet() {
    // A frame of one convex mesh, culled, draws without the depth test: each pixel gets one
    // fragment anyway. Two spheres in one mesh are closed but not convex: one hides part of
    // the other, and without the test the one drawn last would show through.
    let mut renderer = renderer_with(1);
    let base = common::default_frame(&mut renderer, 96, 80);
    let sphere = uv_sphere(Vec3::ZERO, 0.6, 24, 12);
    // The nearer sphere (seen from +z) first, so that the farther one would be drawn over it.
    let mut two = uv_sphere(Vec3::new(0.0, 0.0, 0.6), 0.3, 16, 8);
    let behind = uv_sphere(Vec3::new(0.0, 0.0, -0.5), 0.5, 16, 8);
    two.positions.extend(behind.positions);
    two.uvs.extend(behind.uvs);
    let meshes = [
        ("the cube", None),
        ("a sphere", Some(relief::Mesh::from_triangles(&sphere))),
        (
            "a sphere with degenerate poles",
            Some(relief::Mesh::from_triangles(
                &uv_sphere_with_degenerate_poles(Vec3::ZERO, 0.6, 24, 12),
            )),
        ),
        ("two spheres", Some(relief::Mesh::from_triangles(&two))),
    ];
    assert!(meshes[1].1.as_ref().is_some_and(relief::Mesh::is_convex));
    assert!(meshes[2].1.as_ref().is_some_and(relief::Mesh::is_convex));
    let pair = meshes[3].1.as_ref().expect("two spheres");
    assert!(pair.closed_winding().is_some() && !pair.is_convex());
    let target = base.camera.target;
    for (name, mesh) in meshes {
        let mut frame = base.clone();
        if let Some(mesh) = mesh {
            frame.draws[0].mesh = renderer.upload_mesh(&mesh).expect("mesh");
        }
        for direction in [
            Vec3::new(0.3, 0.4, 1.0),
            Vec3::new(-1.0, 0.2, 0.1),
            Vec3::new(0.1, -0.9, -0.4),
            Vec3::new(0.05, 0.1, 1.0),
        ] {
            frame.camera.eye = target + 3.0 * direction.normalize();
            renderer.use_convex_without_depth(true);
            let without = renderer
                .render(&frame)
                .expect("convex frames without depth");
            renderer.use_convex_without_depth(false);
            let with = renderer.render(&frame).expect("every frame with depth");
            let background = Rgba(frame.background);
            assert!(
                with.pixels().filter(|p| **p != background).count() > 500,
                "{name} from {direction}: nothing drawn"
            );
            assert!(
                without == with,
                "{name} from {direction}: leaving the depth test out changed the picture"
            );
        }
    }
    renderer.use_convex_without_depth(true);
    common::finish(renderer);
}

/// The path each frame took is reported, and says why: a convex mesh culled and drawn
/// without the depth test, the same with the near plane through it, an open mesh, part of a
/// mesh, a single-sided material, two draws; and the variant.
#[test]
fn the_path_a_frame_took_is_reported_with_its_reasons() {
    use relief::{DrawPath, Faces};
    let mut renderer = renderer_with(1);
    assert!(renderer.last_frame_path().is_none(), "no frame yet");
    let base = common::default_frame(&mut renderer, 48, 40);
    let path_of = |renderer: &mut Renderer, frame: &FrameDesc| {
        renderer.render(frame).expect("render");
        renderer.last_frame_path().expect("a path").clone()
    };
    let culled = DrawPath {
        faces: Faces::InwardCulled,
        depth_test: false,
        masked: false,
    };
    let path = path_of(&mut renderer, &base);
    assert_eq!(path.draws, [culled]);
    assert_eq!(
        path.variant,
        "tangent method, one light, directional lights"
    );
    assert!(
        path.to_string().contains("no depth test (one convex mesh)"),
        "{path}"
    );
    // The eye inside the cube: the near plane cuts it, both sides are drawn and tested.
    let mut inside = base.clone();
    inside.camera.eye = inside.camera.target + Vec3::new(0.05, 0.02, 0.1);
    let path = path_of(&mut renderer, &inside);
    assert_eq!(path.draws[0].faces, Faces::BothNearPlane);
    assert!(path.draws[0].depth_test);
    // An open mesh (the cube less one triangle), and part of the closed one.
    let scene = relief::default_scene().expect("default scene");
    let mut open = scene.mesh.clone();
    open.indices.truncate(open.indices.len() - 3);
    let mut open_frame = base.clone();
    open_frame.draws[0].mesh = renderer.upload_mesh(&open).expect("mesh");
    assert_eq!(
        path_of(&mut renderer, &open_frame).draws[0].faces,
        Faces::BothOpen
    );
    let mut part = base.clone();
    part.draws[0].indices = Some(0..6);
    assert_eq!(
        path_of(&mut renderer, &part).draws[0].faces,
        Faces::BothPartial
    );
    // A single-sided material; then two draws, which leave the depth test on.
    let single = renderer
        .upload_material(&relief::MaterialDesc {
            double_sided: false,
            ..scene.materials[0].clone()
        })
        .expect("material");
    let mut one_sided = base.clone();
    one_sided.draws[0].material = single;
    assert_eq!(
        path_of(&mut renderer, &one_sided).draws[0].faces,
        Faces::BackCulled
    );
    let mut two = base.clone();
    two.draws.push(two.draws[0].clone());
    let path = path_of(&mut renderer, &two);
    assert_eq!(
        path.draws,
        [DrawPath {
            faces: Faces::InwardCulled,
            depth_test: true,
            masked: false,
        }; 2]
    );
    assert!(
        path.to_string().starts_with("2 draws: inward faces culled"),
        "{path}"
    );
    common::finish(renderer);
}
