//! Culling the inward faces of closed pieces: a draw of a mesh's part (an OBJ material's
//! index range) made of whole closed pieces is culled as a closed mesh is, and a mesh whose
//! pieces are wound opposite ways (a part turned inside out) is not culled one way, with
//! the pixels of the frame drawn double-sided either way; an open mesh's closed parts are
//! culled on their own, its open ones not. Validation on, as everywhere.

mod common;

use relief::{Draw, Faces, FrameDesc, Measure, Mesh};

/// Two cubes as an OBJ: a unit one, and a half-size one beside it wound the same way or
/// turned inside out (its faces' corners reversed, as a mirrored part exported without
/// flipping them; the file has no normals).
fn two_cubes(second_inside_out: bool) -> Mesh {
    let mut text = String::new();
    for (centre, half) in [(0.0f32, 0.5f32), (1.6, 0.25)] {
        for corner in 0..8 {
            let at = |bit: i32| if corner & bit == 0 { -half } else { half };
            text += &format!("v {} {} {}\n", centre + at(1), at(2), at(4));
        }
    }
    // Each face's corners counter-clockwise seen from outside (bits: 1 x, 2 y, 4 z).
    let faces = [
        [0, 2, 3, 1],
        [4, 5, 7, 6],
        [0, 1, 5, 4],
        [2, 6, 7, 3],
        [0, 4, 6, 2],
        [1, 3, 7, 5],
    ];
    for (cube, first) in [(0, 1), (1, 9)] {
        for face in faces {
            let mut corners = face.map(|c| c + first);
            if cube == 1 && second_inside_out {
                corners.reverse();
            }
            let [a, b, c, d] = corners;
            text += &format!("f {a} {b} {c} {d}\n");
        }
    }
    relief::scene::load_obj_bytes(std::path::Path::new("two-cubes.obj"), text.as_bytes())
        .expect("two cubes load")
        .mesh
}

/// A renderer with validation on, and the default scene's material uploaded to it.
fn renderer_and_default_material() -> (relief::Renderer, relief::MaterialHandle) {
    let mut renderer = common::renderer();
    let scene = relief::default_scene().expect("default scene");
    let material = renderer
        .upload_material(&scene.materials[0])
        .expect("material");
    (renderer, material)
}

/// `frame` with closed-mesh culling on (its pixels and path), and with it off (the
/// double-sided pixels); culling is left on.
fn culled_and_double_sided(
    renderer: &mut relief::Renderer,
    frame: &FrameDesc,
) -> (image::RgbaImage, relief::FramePath, image::RgbaImage) {
    renderer.use_closed_mesh_culling(true);
    let culled = renderer.render(frame).expect("culled");
    let path = renderer.last_frame_path().expect("a path").clone();
    renderer.use_closed_mesh_culling(false);
    let double_sided = renderer.render(frame).expect("double-sided");
    (culled, path, double_sided)
}

#[test]
fn closed_parts_are_culled_and_pieces_wound_both_ways_are_not() {
    let (mut renderer, material) = renderer_and_default_material();
    for inside_out in [false, true] {
        let mesh = two_cubes(inside_out);
        let handle = renderer.upload_mesh(&mesh).expect("mesh");
        let half = mesh.indices.len() as u32 / 2;
        let whole = FrameDesc {
            draws: vec![Draw::new(handle, material)],
            ..FrameDesc::framing(&mesh, 128, 72)
        };
        let mut parts = whole.clone();
        parts.draws = [0..half, half..2 * half]
            .map(|range| Draw {
                indices: Some(range),
                ..Draw::new(handle, material)
            })
            .to_vec();
        for (frame, what) in [(&whole, "whole"), (&parts, "parts")] {
            let (culled, path, double_sided) = culled_and_double_sided(&mut renderer, frame);
            let expected = match (inside_out, what) {
                (true, "whole") => Faces::BothOpen,
                _ => Faces::InwardCulled,
            };
            assert!(
                path.draws.iter().all(|d| d.faces == expected),
                "inside out {inside_out}, {what}: {path}"
            );
            let background = image::Rgba(frame.background);
            let drawn = culled.pixels().filter(|p| **p != background).count();
            assert!(drawn > 128 * 72 / 10, "{what}: {drawn} pixels drawn");
            assert!(
                culled == double_sided,
                "inside out {inside_out}, {what}: culling changed the picture"
            );
        }
    }
    common::finish(renderer);
}

/// A closed UV sphere of `segments` × 10 rings (its poles shared: 18·segments triangles)
/// and an open sheet beside it that faces away from the camera,
/// the sheet first or last in the file.
fn sphere_and_sheet(segments: usize, sheet_first: bool) -> Mesh {
    let rings = 10;
    let mut text = String::new();
    let mut sphere = Vec::new();
    text += "v 0 0.5 0\n";
    for ring in 1..rings {
        let polar = std::f32::consts::PI * ring as f32 / rings as f32;
        for s in 0..segments {
            let azimuth = std::f32::consts::TAU * s as f32 / segments as f32;
            let (x, z) = (polar.sin() * azimuth.cos(), polar.sin() * azimuth.sin());
            text += &format!("v {} {} {}\n", 0.5 * x, 0.5 * polar.cos(), 0.5 * z);
        }
    }
    text += "v 0 -0.5 0\n";
    let at = |ring: usize, s: usize| 2 + (ring - 1) * segments + s % segments;
    let bottom = 2 + (rings - 1) * segments;
    for s in 0..segments {
        sphere.push([1, at(1, s + 1), at(1, s)]);
        for ring in 1..rings - 1 {
            let (a, b) = (at(ring, s), at(ring, s + 1));
            let (c, d) = (at(ring + 1, s + 1), at(ring + 1, s));
            sphere.push([a, b, c]);
            sphere.push([a, c, d]);
        }
        sphere.push([bottom, at(rings - 1, s), at(rings - 1, s + 1)]);
    }
    // The sheet in the plane z = 0 beside the sphere, counter-clockwise seen from -z.
    let first = bottom + 1;
    for (x, y) in [(0.8, -0.5), (1.8, -0.5), (1.8, 0.5), (0.8, 0.5)] {
        text += &format!("v {x} {y} 0\n");
    }
    let sheet = [[first, first + 2, first + 1], [first, first + 3, first + 2]];
    let faces: Vec<[usize; 3]> = match sheet_first {
        true => sheet.iter().chain(&sphere).copied().collect(),
        false => sphere.iter().chain(&sheet).copied().collect(),
    };
    for [a, b, c] in faces {
        text += &format!("f {a} {b} {c}\n");
    }
    relief::scene::load_obj_bytes(
        std::path::Path::new("sphere-and-sheet.obj"),
        text.as_bytes(),
    )
    .expect("sphere and sheet load")
    .mesh
}

#[test]
fn an_open_mesh_culls_its_closed_parts_and_draws_both_sides_of_the_rest() {
    // The sheet faces away from the camera: its back is what the frame shows, so culling
    // it as the sphere is culled would leave it out. 16 segments make the sphere 288
    // triangles, a part of its own; 6 make 108, fewer than a split pays for.
    let (mut renderer, material) = renderer_and_default_material();
    for (segments, sheet_first, expected) in [
        (16, false, Faces::HiddenPartsCulled),
        (16, true, Faces::HiddenPartsCulled),
        (6, false, Faces::BothOpen),
    ] {
        let mesh = sphere_and_sheet(segments, sheet_first);
        let handle = renderer.upload_mesh(&mesh).expect("mesh");
        let frame = FrameDesc {
            draws: vec![Draw::new(handle, material)],
            ..FrameDesc::framing(&mesh, 128, 72)
        };
        let (culled, path, double_sided) = culled_and_double_sided(&mut renderer, &frame);
        let what = format!("{segments} segments, sheet first {sheet_first}");
        assert_eq!(path.draws[0].faces, expected, "{what}: {path}");
        let background = image::Rgba(frame.background);
        let sheet = culled
            .enumerate_pixels()
            .filter(|(x, _, p)| *x >= 64 && **p != background)
            .count();
        assert!(
            sheet > 600,
            "{what}: the sheet's back covers {sheet} pixels"
        );
        assert!(
            culled == double_sided,
            "{what}: culling the closed part changed the picture"
        );
        // From inside the sphere its inward faces are all there is to see.
        let mut inside = frame.clone();
        inside.camera.eye = glam::Vec3::new(0.0, 0.1, 0.2);
        inside.camera.target = glam::Vec3::new(1.3, 0.0, 0.0);
        inside.camera.near = 0.01;
        let (culled, path, double_sided) = culled_and_double_sided(&mut renderer, &inside);
        assert!(culled == double_sided, "{what}: the inside was culled");
        assert_eq!(
            path.draws[0].faces,
            Faces::BothOpen,
            "{what}, inside: {path}"
        );
        renderer.destroy_mesh(handle).expect("destroy");
    }
    common::finish(renderer);
}

/// An open tube along y (radius 0.5, from y = -1 to 1) of 16 × 10 quads, wound either way;
/// `bent`: its upper half turned 90° (an elbow, not convex once capped); `row_reversed`: its
/// fourth row of quads wound the other way (a part modelled facing in).
fn tube(inside_out: bool, bent: bool, row_reversed: bool) -> Mesh {
    let (segments, rows) = (16, 10);
    let mut text = String::new();
    for row in 0..=rows {
        let y = -1.0 + 2.0 * row as f32 / rows as f32;
        for s in 0..segments {
            let a = std::f32::consts::TAU * s as f32 / segments as f32;
            let (x, z) = (0.5 * a.cos(), 0.5 * a.sin());
            let (x, y) = match bent && y > 0.0 {
                true => (y + 0.5, 0.5 - x),
                false => (x, y),
            };
            text += &format!("v {x} {y} {z}\n");
        }
    }
    let at = |row: usize, s: usize| 1 + row * segments + s % segments;
    for row in 0..rows {
        for s in 0..segments {
            let (a, b) = (at(row, s), at(row, s + 1));
            let (c, d) = (at(row + 1, s + 1), at(row + 1, s));
            let mut quad = [a, d, c, b];
            if inside_out != (row_reversed && row == 3) {
                quad.reverse();
            }
            let [a, b, c, d] = quad;
            text += &format!("f {a} {b} {c} {d}\n");
        }
    }
    relief::scene::load_obj_bytes(std::path::Path::new("tube.obj"), text.as_bytes())
        .expect("tube loads")
        .mesh
}

/// Pixels on a mesh's outline that culling its hidden inward faces may change (see below).
const OUTLINE_TIES: usize = 4;

#[test]
fn an_open_tube_culls_its_inside_only_where_no_opening_shows_it() {
    // A tube is convex once its ends are capped: its inside shows only through an end
    // turned towards the eye. Seen from every side, and along its axis into either end,
    // the frame must be the double-sided one's, pixel for pixel; from the side the
    // clusters away from the ends cull their inward faces.
    let (mut renderer, material) = renderer_and_default_material();
    let directions = [
        glam::Vec3::new(1.0, 0.2, 0.3),
        glam::Vec3::new(-0.4, 0.6, 1.0),
        glam::Vec3::new(0.2, -0.7, -1.0),
        glam::Vec3::new(0.05, 1.0, 0.1),
        glam::Vec3::new(-0.1, -1.0, 0.05),
        glam::Vec3::new(0.6, 1.0, 0.4),
        glam::Vec3::new(1.0, 0.0, 0.0),
        // Down the tilted tube's axis, into its upper end.
        glam::Vec3::new(-0.7, 0.75, 0.1),
    ];
    // Upright, and tilted 45° about z (across the screen from most sides: the clusters are
    // told apart from the ends along the screen's diagonals, not only along x and y).
    let tilts = [
        glam::DMat4::IDENTITY,
        glam::DMat4::from_rotation_z(std::f64::consts::FRAC_PI_4),
    ];
    // Wound outward, inside out, and with one row inside out.
    let wound = [(false, false), (true, false), (false, true)];
    for ((inside_out, row_reversed), model) in wound.into_iter().flat_map(|w| tilts.map(|m| (w, m)))
    {
        let mesh = tube(inside_out, false, row_reversed);
        let handle = renderer.upload_mesh(&mesh).expect("mesh");
        let (mut culled_views, mut inside_seen) = (0, false);
        for direction in directions {
            let mut frame = FrameDesc {
                draws: vec![Draw {
                    model,
                    ..Draw::new(handle, material)
                }],
                ..FrameDesc::framing(&mesh, 96, 96)
            };
            frame.camera.eye = frame.camera.target + direction.normalize() * 4.0;
            frame.camera.near = 0.5;
            let (culled, path, double_sided) = culled_and_double_sided(&mut renderer, &frame);
            // Fronts first, with the hidden clusters culled.
            renderer.use_fronts_first(true);
            let fronts = renderer.render(&frame).expect("fronts first");
            renderer.use_fronts_first(false);
            let what = format!(
                "inside out {inside_out}, a row reversed {row_reversed}, model {model}, from {direction}"
            );
            // Where the outside meets the inside at the outline, the two lie within the
            // depth's rounding of each other, and either may win a pixel there: a few such
            // pixels may differ. A missed opening differs by hundreds (the inside it shows).
            let (differ_culled, differ_fronts) = (
                common::differing_pixels(&culled, &double_sided),
                common::differing_pixels(&fronts, &double_sided),
            );
            assert!(
                differ_culled <= OUTLINE_TIES,
                "{what}: culling changed {differ_culled} pixels ({path})"
            );
            assert!(
                differ_fronts <= OUTLINE_TIES,
                "{what}: fronts first changed {differ_fronts} pixels"
            );
            culled_views += usize::from(path.draws[0].faces == Faces::HiddenPartsCulled);
            inside_seen |= direction.y.abs() > 0.9;
        }
        assert!(inside_seen);
        assert!(
            culled_views >= 3,
            "inside out {inside_out}, a row reversed {row_reversed}: {culled_views} views culled"
        );
        renderer.destroy_mesh(handle).expect("destroy");
    }
    // The elbow is not convex once capped: both sides, whatever the view.
    let mesh = tube(false, true, false);
    let handle = renderer.upload_mesh(&mesh).expect("mesh");
    let frame = FrameDesc {
        draws: vec![Draw::new(handle, material)],
        ..FrameDesc::framing(&mesh, 64, 64)
    };
    renderer.render(&frame).expect("render");
    let path = renderer.last_frame_path().expect("a path").clone();
    assert_eq!(path.draws[0].faces, Faces::BothOpen, "the elbow: {path}");
    common::finish(renderer);
}

/// A box open at the top as an OBJ, its floor modelled facing in and cut into fewer cells
/// across than its side walls (8 × 4 quads each; the floor 8 × 4, as the chest of
/// scripts/bench_models.py): T-junctions along two of the floor's edges, as where parts of a
/// model meet, and a winding that turns at the seam.
fn seamed_box() -> Mesh {
    let mut text = String::new();
    let mut count = 0;
    let mut grid = |origin: glam::Vec3, u: glam::Vec3, v: glam::Vec3, (nu, nv): (u32, u32)| {
        for j in 0..=nv {
            for i in 0..=nu {
                let p = origin + u * (i as f32 / nu as f32) + v * (j as f32 / nv as f32);
                text += &format!("v {} {} {}\n", p.x, p.y, p.z);
            }
        }
        let at = |i: u32, j: u32| count + 1 + j * (nu + 1) + i;
        for j in 0..nv {
            for i in 0..nu {
                let (a, b, c, d) = (at(i, j), at(i + 1, j), at(i + 1, j + 1), at(i, j + 1));
                text += &format!("f {a} {b} {c} {d}\n");
            }
        }
        count += (nu + 1) * (nv + 1);
    };
    let (x, y, z) = (glam::Vec3::X, glam::Vec3::Y, glam::Vec3::Z);
    grid(glam::Vec3::new(-0.5, -0.5, 0.5), x, y, (8, 4));
    grid(glam::Vec3::new(0.5, -0.5, -0.5), -x, y, (8, 4));
    grid(glam::Vec3::new(0.5, -0.5, 0.5), -z, y, (8, 4));
    grid(glam::Vec3::new(-0.5, -0.5, -0.5), z, y, (8, 4));
    // Facing in: u × v is +y.
    grid(glam::Vec3::new(-0.5, -0.5, 0.5), x, -z, (8, 4));
    relief::scene::load_obj_bytes(std::path::Path::new("box.obj"), text.as_bytes())
        .expect("box loads")
        .mesh
}

#[test]
fn a_box_with_seams_and_a_floor_facing_in_culls_only_what_cannot_show() {
    // Its floor's cells and winding differ from its walls': oriented, zipped along the
    // seam and capped it is a convex body, so the walls cull their inward faces away from
    // the rim and the seam (which may let a pixel through). From every side the frame is
    // the double-sided one's, pixel for pixel.
    let (mut renderer, material) = renderer_and_default_material();
    let mesh = seamed_box();
    let handle = renderer.upload_mesh(&mesh).expect("mesh");
    let mut culled_views = 0;
    for k in 0..12 {
        let azimuth = std::f32::consts::TAU * k as f32 / 8.0;
        let elevation = [-0.7f32, 0.15, 0.9][k % 3];
        let direction = glam::Vec3::new(
            azimuth.cos() * elevation.cos(),
            elevation.sin(),
            azimuth.sin() * elevation.cos(),
        );
        let mut frame = FrameDesc {
            draws: vec![Draw::new(handle, material)],
            ..FrameDesc::framing(&mesh, 96, 96)
        };
        frame.camera.eye = frame.camera.target + direction * 3.0;
        let (culled, path, double_sided) = culled_and_double_sided(&mut renderer, &frame);
        let differ = common::differing_pixels(&culled, &double_sided);
        assert!(
            differ <= OUTLINE_TIES,
            "from {direction}: culling changed {differ} pixels ({path})"
        );
        culled_views += usize::from(path.draws[0].faces == Faces::HiddenPartsCulled);
    }
    assert!(culled_views >= 6, "{culled_views} of 12 views culled");
    renderer.destroy_mesh(handle).expect("destroy");
    common::finish(renderer);
}

#[test]
fn a_closed_mesh_seen_through_its_material_is_not_culled() {
    // Through a masked or blended surface the far side of a closed mesh shows: its inward
    // faces must be drawn, and the frame differs from one without them.
    let mut renderer = common::renderer();
    let scene = relief::default_scene().expect("default scene");
    let mesh = renderer.upload_mesh(&scene.mesh).expect("mesh");
    for alpha in [
        relief::scene::AlphaMode::Blend,
        relief::scene::AlphaMode::Mask { cutoff: 0.5 },
    ] {
        let material = renderer
            .upload_material(&relief::MaterialDesc {
                alpha,
                base_alpha: 0.4,
                ..scene.materials[0].clone()
            })
            .expect("material");
        let frame = FrameDesc {
            draws: vec![Draw::new(mesh, material)],
            ..FrameDesc::framing(&scene.mesh, 64, 48)
        };
        renderer.render(&frame).expect("render");
        let path = renderer.last_frame_path().expect("a path").clone();
        assert_eq!(
            path.draws[0].faces,
            Faces::BothSeeThrough,
            "{alpha:?}: {path}"
        );
    }
    common::finish(renderer);
}

#[test]
fn materials_sharing_textures_draw_as_their_own_and_outlive_each_other() {
    // Materials of one upload with the same maps share one image, and those that also bind
    // the same samplers one descriptor set: each must still draw what it draws uploaded on
    // its own (its own colour; its own sampler), and destroying one must leave the others
    // drawing it (validation reports any image or set left at teardown, or one used after
    // it was destroyed).
    let mut renderer = common::renderer();
    let scene = relief::default_scene().expect("default scene");
    let plain = scene.materials[0].clone();
    let tinted = relief::MaterialDesc {
        base_color: [1.0, 0.4, 0.2],
        ..plain.clone()
    };
    let nearest = relief::MaterialDesc {
        albedo_sampler: relief::scene::SamplerDesc {
            mag: relief::scene::Filter::Nearest,
            min: relief::scene::Filter::Nearest,
            ..plain.albedo_sampler
        },
        ..plain.clone()
    };
    let prepared: Vec<_> = [&plain, &tinted, &nearest]
        .map(|m| m.prepare().expect("prepare"))
        .into_iter()
        .collect();
    let (meshes, shared) = renderer
        .upload_scene(&[&scene.mesh], &prepared.iter().collect::<Vec<_>>())
        .expect("upload");
    // The frame is close enough that the albedo is magnified: its filter shows.
    let mut base = FrameDesc {
        draws: vec![Draw::new(meshes[0], shared[0])],
        ..FrameDesc::framing(&scene.mesh, 96, 64)
    };
    base.camera.eye = base.camera.target + (base.camera.eye - base.camera.target) * 0.35;
    let frame = |material| FrameDesc {
        draws: vec![Draw::new(meshes[0], material)],
        ..base.clone()
    };
    let mut alone = Vec::new();
    for (k, desc) in [&plain, &tinted, &nearest].into_iter().enumerate() {
        let material = renderer.upload_material(desc).expect("material");
        let own = renderer.render(&frame(material)).expect("render");
        assert!(
            own == renderer.render(&frame(shared[k])).expect("render"),
            "material {k} shared draws otherwise than alone"
        );
        alone.push(own);
    }
    assert!(
        alone[0] != alone[1] && alone[0] != alone[2],
        "the three differ"
    );
    renderer.destroy_material(shared[0]).expect("destroy");
    renderer.destroy_material(shared[2]).expect("destroy");
    let after = renderer.render(&frame(shared[1])).expect("render");
    assert!(after == alone[1], "the shared set or texture changed");
    renderer.destroy_material(shared[1]).expect("destroy");
    common::finish(renderer);
}
