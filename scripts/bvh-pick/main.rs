//! Picks the BVH crate for `relief bake`: build time and short-ray (bake-like) throughput on a
//! 1M-triangle displaced sphere, obvhs 0.4 (CWBVH, PLOC) against bvh 0.13 (SAH, rayon build).
use std::time::Instant;
use glam::{Vec3, Vec3A};
use rayon::prelude::*;

fn sphere(rings: u32, segs: u32) -> (Vec<Vec3>, Vec<[u32; 3]>) {
    let mut p = Vec::new();
    for j in 0..=rings { for i in 0..=segs {
        let th = std::f32::consts::PI * j as f32 / rings as f32;
        let ph = std::f32::consts::TAU * i as f32 / segs as f32;
        let d = Vec3::new(th.sin() * ph.cos(), th.sin() * ph.sin(), th.cos());
        let r = 1.0 + 0.03 * (17.0 * d.x).sin() * (13.0 * d.y).sin() * (11.0 * d.z).sin();
        p.push(d * r);
    }}
    let mut t = Vec::new();
    for j in 0..rings { for i in 0..segs {
        let a = j * (segs + 1) + i; let b = a + 1; let c = a + segs + 1; let d = c + 1;
        t.push([a, c, b]); t.push([b, c, d]);
    }}
    (p, t)
}

struct Shape { a: Vec3, b: Vec3, c: Vec3, node: usize }
impl bvh::aabb::Bounded<f32, 3> for Shape {
    fn aabb(&self) -> bvh::aabb::Aabb<f32, 3> {
        let mn = self.a.min(self.b).min(self.c); let mx = self.a.max(self.b).max(self.c);
        bvh::aabb::Aabb::with_bounds(nalgebra::Point3::new(mn.x, mn.y, mn.z), nalgebra::Point3::new(mx.x, mx.y, mx.z))
    }
}
impl bvh::bounding_hierarchy::BHShape<f32, 3> for Shape {
    fn set_bh_node_index(&mut self, i: usize) { self.node = i }
    fn bh_node_index(&self) -> usize { self.node }
}

fn median(mut v: Vec<f64>) -> f64 { v.sort_by(f64::total_cmp); v[v.len() / 2] }

fn main() {
    let (p, t) = sphere(500, 1000);
    println!("triangles {}", t.len());
    // bake-like rays: from points on the undisplaced sphere along the radial direction, both ways
    let n_rays = 1_000_000usize;
    let rays: Vec<(Vec3, Vec3)> = (0..n_rays).map(|k| {
        let h = (k as f64 * 0.6180339887).fract() as f32; let g = (k as f64 * 0.7548776662).fract() as f32;
        let th = (1.0 - 2.0 * h).acos(); let ph = std::f32::consts::TAU * g;
        let d = Vec3::new(th.sin() * ph.cos(), th.sin() * ph.sin(), th.cos());
        (d * 0.95, d)
    }).collect();
    let cage = 0.1f32;
    let tris: Vec<obvhs::triangle::Triangle> = t.iter().map(|i| obvhs::triangle::Triangle {
        v0: p[i[0] as usize].into(), v1: p[i[1] as usize].into(), v2: p[i[2] as usize].into() }).collect();
    let mut ob_build = vec![]; let mut ob_rays = vec![]; let mut bv_build = vec![]; let mut bv_rays = vec![];
    for _round in 0..3 {
        let s = Instant::now();
        let cw = obvhs::cwbvh::builder::build_cwbvh_from_tris(&tris, obvhs::BvhBuildParams::medium_build(), &mut Default::default());
        ob_build.push(s.elapsed().as_secs_f64());
        let s = Instant::now();
        let hits: usize = rays.par_iter().map(|(o, d)| {
            let ray = obvhs::ray::Ray::new(Vec3A::from(*o), Vec3A::from(*d), 0.0, cage);
            let mut hit = obvhs::ray::RayHit::none();
            cw.ray_traverse(ray, &mut hit, |r, id| tris[cw.primitive_indices[id] as usize].intersect(r)) as usize
        }).sum();
        ob_rays.push(n_rays as f64 / s.elapsed().as_secs_f64());
        let mut shapes: Vec<Shape> = t.iter().map(|i| Shape { a: p[i[0] as usize], b: p[i[1] as usize], c: p[i[2] as usize], node: 0 }).collect();
        let s = Instant::now();
        let bh = <bvh::bvh::Bvh<f32, 3> as bvh::bounding_hierarchy::BoundingHierarchy<f32, 3>>::build_par(&mut shapes);
        bv_build.push(s.elapsed().as_secs_f64());
        let s = Instant::now();
        let hits2: usize = rays.par_iter().map(|(o, d)| {
            let ray = bvh::ray::Ray::new(nalgebra::Point3::new(o.x, o.y, o.z), nalgebra::Vector3::new(d.x, d.y, d.z));
            for sh in bh.nearest_traverse_iterator(&ray, &shapes) {
                let pt = |v: Vec3| nalgebra::Point3::new(v.x, v.y, v.z);
                let i = ray.intersects_triangle(&pt(sh.a), &pt(sh.b), &pt(sh.c));
                // bvh's test culls back faces: try both windings. The first hit is taken,
                // which favours bvh (a closest hit would test more triangles).
                if i.distance <= cage { return 1; }
                let j = ray.intersects_triangle(&pt(sh.a), &pt(sh.c), &pt(sh.b));
                if j.distance <= cage { return 1; }
            }
            0
        }).sum();
        bv_rays.push(n_rays as f64 / s.elapsed().as_secs_f64());
        println!("hits obvhs {hits} bvh {hits2}");
    }
    println!("obvhs 0.4 CWBVH: build {:.3} s, {:.2} M rays/s", median(ob_build), median(ob_rays) / 1e6);
    println!("bvh 0.13 SAH:    build {:.3} s, {:.2} M rays/s", median(bv_build), median(bv_rays) / 1e6);
}
