//! Generated content: the default scene (a brick cube) and height-field normal maps.
//!
//! `cargo run --example make_default_scene` writes the default scene's files into `assets/`
//! from these functions; the renderer embeds those files. Everything here is deterministic.

use std::fmt::Write as _;

use glam::Vec3;
use image::{Rgba, RgbaImage};

/// Side of the default scene's textures, in texels.
pub const DEFAULT_TEXTURE_SIZE: u32 = 256;

/// Brick rows and bricks per row over one texture repeat.
const BRICK_ROWS: f32 = 6.0;
const BRICKS_PER_ROW: f32 = 3.0;
/// Half the mortar joint and the width of a brick's bevelled edge, in UV units.
const MORTAR_HALF_WIDTH: f32 = 0.012;
const BEVEL_WIDTH: f32 = 0.022;
/// Relief depth in UV units: how far the brick faces stand out of the mortar.
const BRICK_DEPTH: f32 = 0.018;

fn hash(x: i32, y: i32) -> f32 {
    let mut h = (x as u32).wrapping_mul(0x8da6_b343) ^ (y as u32).wrapping_mul(0xd816_3841);
    h ^= h >> 13;
    h = h.wrapping_mul(0x2c1b_3c6d);
    h ^= h >> 16;
    (h & 0xffff) as f32 / 65535.0
}

fn smoothstep(edge0: f32, edge1: f32, x: f32) -> f32 {
    let t = ((x - edge0) / (edge1 - edge0)).clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

/// Which brick (row, column) a UV point lies in, and its distance to the nearest joint.
fn brick_at(u: f32, v: f32) -> ((i32, i32), f32) {
    let row_f = v.rem_euclid(1.0) * BRICK_ROWS;
    let row = row_f.floor();
    let shift = if (row as i32) % 2 == 1 { 0.5 } else { 0.0 };
    let col_f = u.rem_euclid(1.0) * BRICKS_PER_ROW + shift;
    let col = col_f.floor();
    let (fu, fv) = (col_f - col, row_f - row);
    let du = fu.min(1.0 - fu) / BRICKS_PER_ROW;
    let dv = fv.min(1.0 - fv) / BRICK_ROWS;
    let column = (col as i32).rem_euclid(BRICKS_PER_ROW as i32);
    ((row as i32, column), du.min(dv))
}

/// Brick relief height in [0, 1] at a UV point (v up): 0 in the mortar, 1 on a brick face.
pub fn brick_height(u: f32, v: f32) -> f32 {
    let (_, edge_distance) = brick_at(u, v);
    smoothstep(
        MORTAR_HALF_WIDTH,
        MORTAR_HALF_WIDTH + BEVEL_WIDTH,
        edge_distance,
    )
}

/// A tangent-space normal map (OpenGL convention: green is +V) of a height field given in
/// UV space with v up, `depth` in UV units, tiling, by central differences.
pub fn normal_map_from_height(
    size: u32,
    depth: f32,
    height: impl Fn(f32, f32) -> f32,
) -> RgbaImage {
    let texel = 1.0 / size as f32;
    // Row 0 of the image is the top, v = 1.
    let sample = |x: f32, row: f32| height((x + 0.5) * texel, 1.0 - (row + 0.5) * texel);
    RgbaImage::from_fn(size, size, |x, row| {
        let (x, row) = (x as f32, row as f32);
        let dh_du = (sample(x + 1.0, row) - sample(x - 1.0, row)) / (2.0 * texel);
        // Moving up one row is +v.
        let dh_dv = (sample(x, row - 1.0) - sample(x, row + 1.0)) / (2.0 * texel);
        let n = Vec3::new(-depth * dh_du, -depth * dh_dv, 1.0).normalize();
        encode_normal(n)
    })
}

/// Encodes a unit tangent-space normal as UNORM8 RGB (n · 0.5 + 0.5, rounded).
pub fn encode_normal(n: Vec3) -> Rgba<u8> {
    let byte = |c: f32| ((c * 0.5 + 0.5) * 255.0).round().clamp(0.0, 255.0) as u8;
    Rgba([byte(n.x), byte(n.y), byte(n.z), 255])
}

/// The same as UNORM16 (0 is still not exact, but off by 1/65535 instead of 1/255).
pub fn encode_normal_16(n: Vec3) -> Rgba<u16> {
    let channel = |c: f32| ((c * 0.5 + 0.5) * 65535.0).round().clamp(0.0, 65535.0) as u16;
    Rgba([channel(n.x), channel(n.y), channel(n.z), u16::MAX])
}

/// The brick albedo (sRGB bytes): bricks varying in tone, lighter mortar.
pub fn brick_albedo(size: u32) -> RgbaImage {
    let texel = 1.0 / size as f32;
    RgbaImage::from_fn(size, size, |x, row| {
        let (u, v) = ((x as f32 + 0.5) * texel, 1.0 - (row as f32 + 0.5) * texel);
        let ((brick_row, brick_col), _) = brick_at(u, v);
        let tone = 0.82 + 0.3 * hash(brick_row, brick_col);
        let grain = 0.94 + 0.12 * hash((u * 211.0) as i32, (v * 197.0) as i32);
        let brick = Vec3::new(168.0, 70.0, 48.0) * tone * grain;
        let mortar = Vec3::new(196.0, 188.0, 172.0) * grain;
        let c = mortar.lerp(brick, brick_height(u, v));
        Rgba([c.x as u8, c.y as u8, c.z as u8, 255])
    })
}

/// The brick normal map of the default scene.
pub fn brick_normal_map(size: u32) -> RgbaImage {
    normal_map_from_height(size, BRICK_DEPTH, brick_height)
}

/// A unit cube centred at the origin as OBJ text: 12 triangles, each face mapping the whole
/// texture with u to the right and v up as seen from outside.
pub fn cube_obj(mtl_name: &str, material: &str) -> String {
    let faces = [
        (Vec3::Z, Vec3::Y),
        (Vec3::X, Vec3::Y),
        (Vec3::NEG_Z, Vec3::Y),
        (Vec3::NEG_X, Vec3::Y),
        (Vec3::Y, Vec3::NEG_Z),
        (Vec3::NEG_Y, Vec3::Z),
    ];
    let mut obj = String::new();
    let _ = writeln!(
        obj,
        "# relief default scene: a brick cube (src/scene/procedural.rs)"
    );
    let _ = writeln!(obj, "mtllib {mtl_name}");
    for (normal, up) in faces {
        let right = up.cross(normal);
        for (sr, su) in [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)] {
            let p = (normal + right * sr + up * su) * 0.5;
            let _ = writeln!(obj, "v {} {} {}", p.x, p.y, p.z);
        }
    }
    for (u, v) in [(0, 0), (1, 0), (1, 1), (0, 1)] {
        let _ = writeln!(obj, "vt {u} {v}");
    }
    for (normal, _) in faces {
        let _ = writeln!(obj, "vn {} {} {}", normal.x, normal.y, normal.z);
    }
    let _ = writeln!(obj, "usemtl {material}");
    for face in 0..6 {
        let corner = |k: usize| format!("{}/{}/{}", face * 4 + k + 1, k + 1, face + 1);
        let _ = writeln!(
            obj,
            "f {} {} {} {}",
            corner(0),
            corner(1),
            corner(2),
            corner(3)
        );
    }
    obj
}

/// The MTL for the default scene.
pub fn cube_mtl(material: &str, albedo: &str, normal_map: &str) -> String {
    format!(
        "# relief default scene material\nnewmtl {material}\nKd 1 1 1\nKs 0.3 0.3 0.3\nNs 40\n\
         map_Kd {albedo}\nmap_Bump {normal_map}\n"
    )
}
