//! Resolving: per pixel and sample, the reference's own outcome and every outcome the spec
//! allows (the candidates' colours), the pixel's class, and the shading of a triangle at a
//! pixel with its 2×2 quad's derivatives.

use std::collections::HashMap;

use glam::Vec3;
use image::{Rgba, RgbaImage};

use super::{
    raster::{attributes_at, sealed, Hit, Role, Triangle},
    shade::{self, Fragment, FrameConstants, Shaded, Textures},
    DrawState, PixelClass, Reference, Settings,
};
use crate::scene::srgb_encode;

/// Depths closer than this may be ordered either way (the spec leaves the interpolated
/// depth's precision to the implementation; D32_SFLOAT keeps 24 bits).
const DEPTH_EPSILON: f32 = 2e-6;

/// What resolving reads: the triangles, their draws' states and the frame's constants, with
/// each triangle's shading at a pixel kept once made.
pub(super) struct Resolver<'r, 'd> {
    pub(super) triangles: &'r [Triangle],
    pub(super) states: &'r [DrawState<'d>],
    pub(super) frame_constants: &'r FrameConstants,
    pub(super) scale: i64,
    pub(super) settings: &'r Settings,
    /// Each pixel's background (the clear colour or the environment), linear.
    pub(super) background: &'r [Vec3],
    pub(super) samples: usize,
    pub(super) shaded: HashMap<(u32, u32), Shaded>,
}

/// One sample's outcomes.
struct SampleOutcome {
    /// The reference's own colour.
    own: Vec3,
    /// The low and high colour of each outcome the spec allows.
    ranges: Vec<(Vec3, Vec3)>,
    /// The first triangle that may win, if any may.
    first_possible: Option<u32>,
    /// Whether exactly one triangle can win, and not the background.
    sure: bool,
}

fn encode(c: Vec3) -> Rgba<u8> {
    let e = |v: f32| (srgb_encode(v.clamp(0.0, 1.0)) * 255.0).round() as u8;
    image::Rgba([e(c.x), e(c.y), e(c.z), 255])
}

impl Resolver<'_, '_> {
    /// The reference frame from every sample's hits.
    pub(super) fn resolve(&mut self, hits: &[Vec<Hit>], (width, height): (u32, u32)) -> Reference {
        let samples = self.samples;
        let pixel_count = (width * height) as usize;
        let mut color = RgbaImage::new(width, height);
        let mut low = RgbaImage::new(width, height);
        let mut high = RgbaImage::new(width, height);
        let mut class = vec![PixelClass::Background; pixel_count];
        let mut candidates = HashMap::new();
        for pixel in 0..pixel_count as u32 {
            let (x, y) = (pixel % width, pixel / width);
            let mut own = Vec3::ZERO;
            let (mut lo, mut hi) = (Vec3::ZERO, Vec3::ZERO);
            let mut winners = Vec::new();
            let mut certain = true;
            let mut any_cover = false;
            for s in 0..samples {
                let list = &hits[pixel as usize * samples + s];
                let outcome = self.sample(list, pixel, (x, y));
                own += outcome.own;
                let any_possible = outcome.first_possible.is_some();
                any_cover |= any_possible;
                certain &= outcome.sure;
                if samples == 1 && !outcome.sure && any_possible {
                    let one_by_one = outcome
                        .ranges
                        .iter()
                        .map(|&(l, h)| (encode(l), encode(h)))
                        .collect();
                    candidates.insert(pixel, one_by_one);
                }
                winners.push(outcome.first_possible);
                lo += outcome
                    .ranges
                    .iter()
                    .map(|r| r.0)
                    .fold(Vec3::splat(f32::INFINITY), Vec3::min);
                hi += outcome
                    .ranges
                    .iter()
                    .map(|r| r.1)
                    .fold(Vec3::splat(f32::NEG_INFINITY), Vec3::max);
            }
            let n = samples as f32;
            color.put_pixel(x, y, encode(own / n));
            low.put_pixel(x, y, encode(lo / n));
            high.put_pixel(x, y, encode(hi / n));
            class[pixel as usize] = if !any_cover {
                PixelClass::Background
            } else if certain && winners.windows(2).all(|w| w[0] == w[1]) {
                PixelClass::Interior
            } else {
                PixelClass::Edge
            };
        }
        Reference {
            color,
            class,
            low,
            high,
            candidates,
        }
    }

    /// A triangle's shading at a pixel (its colour, and the lowest and highest the allowed
    /// filtering precision gives), made once.
    fn shade_of(&mut self, triangle: u32, pixel: u32, (x, y): (u32, u32)) -> &Shaded {
        self.shaded.entry((triangle, pixel)).or_insert_with(|| {
            shade_pixel(
                &self.triangles[triangle as usize],
                self.states,
                self.frame_constants,
                (x, y),
                self.scale,
                self.settings,
            )
        })
    }

    /// A hit as ALPHA_MODES leaves it: a masked draw's fragment whose alpha is surely below
    /// the cutoff is not drawn (excluded), one that may fall either side may or may not be
    /// (a maybe), and the reference's own rule keeps it when its own alpha is not below.
    /// The second value: whether the alpha may fall either side (then what is behind the
    /// fragment may show whatever its edges do).
    fn masked(&mut self, hit: &Hit, pixel: u32, (x, y): (u32, u32)) -> (Hit, bool) {
        let Some((_, cutoff)) = self.states[self.triangles[hit.triangle as usize].draw]
            .constants
            .mask
        else {
            return (*hit, false);
        };
        let (own, low, high) = self.shade_of(hit.triangle, pixel, (x, y)).alpha;
        let mut hit = *hit;
        hit.covered &= own >= cutoff;
        let either = low < cutoff && high >= cutoff;
        if high < cutoff {
            hit.role = Role::Excluded;
        } else if either && hit.role == Role::Certain {
            hit.role = Role::Maybe;
        }
        (hit, either)
    }

    /// Whether the hit's draw is blended (glTF's BLEND).
    fn is_blended(&self, hit: &Hit) -> bool {
        let draw = self.triangles[hit.triangle as usize].draw;
        self.states[draw].constants.blend.is_some()
    }

    /// One sample of a pixel from its hits (in draw order).
    fn sample(&mut self, list: &[Hit], pixel: u32, (x, y): (u32, u32)) -> SampleOutcome {
        // Blended draws write no depth: the rest decide what is behind them.
        let (blended, list): (Vec<Hit>, Vec<Hit>) = list.iter().partition(|h| self.is_blended(h));
        let (list, alpha_maybe): (Vec<Hit>, Vec<bool>) =
            list.iter().map(|h| self.masked(h, pixel, (x, y))).unzip();
        let list = &list[..];
        let triangles = self.triangles;
        let background = self.background[pixel as usize];
        // The reference's own outcome: draw order, depth test LESS against the clear (1).
        let mut depth = 1.0f32;
        let mut winner = None;
        for hit in list.iter().filter(|h| h.covered) {
            if hit.depth < depth && hit.depth >= 0.0 {
                depth = hit.depth;
                winner = Some(hit.triangle);
            }
        }
        let mut own = winner.map_or(background, |t| self.shade_of(t, pixel, (x, y)).color.0);
        for hit in blended
            .iter()
            .filter(|h| h.covered && (0.0..depth).contains(&h.depth))
        {
            let shaded = self.shade_of(hit.triangle, pixel, (x, y));
            let alpha = shaded.alpha.0.clamp(0.0, 1.0);
            own = alpha * shaded.color.0 + (1.0 - alpha) * own;
        }
        // What any allowed outcome could show. The certain front hit, as LESS picks it
        // (hits are in draw order: a later one must be strictly nearer to replace it).
        let mut front: Option<Hit> = None;
        for hit in list
            .iter()
            .filter(|h| h.role == Role::Certain && (0.0..1.0).contains(&h.depth))
        {
            if front.is_none_or(|f| hit.depth < f.depth) {
                front = Some(*hit);
            }
        }
        let front_certain = front.map_or(f32::INFINITY, |f| f.depth);
        // Any other hit may win too when it is nearer, or within the depth precision;
        // one of exactly the same constant depth drawn after the certain front never does.
        let possible: Vec<u32> = list
            .iter()
            .filter(|h| h.role != Role::Excluded && (0.0..1.0).contains(&h.depth))
            .filter(|h| match front {
                None => true,
                Some(f) if f.triangle == h.triangle => true,
                Some(f)
                    if h.depth == f.depth
                        && triangles[h.triangle as usize].flat_depth
                        && triangles[f.triangle as usize].flat_depth =>
                {
                    h.triangle < f.triangle
                }
                Some(f) => h.depth <= f.depth + DEPTH_EPSILON,
            })
            .map(|h| h.triangle)
            .collect();
        let background_possible = front_certain.is_infinite()
            && list
                .iter()
                .zip(&alpha_maybe)
                .filter(|(h, _)| h.role == Role::Maybe)
                .all(|(h, &either)| either || !sealed(h, list, triangles));
        let mut ranges: Vec<(Vec3, Vec3)> = possible
            .iter()
            .map(|&t| {
                let (_, low, high) = self.shade_of(t, pixel, (x, y)).color;
                (low, high)
            })
            .collect();
        if background_possible {
            ranges.push((background, background));
        }
        // The depths the blended fragments are tested against: each candidate's.
        let candidate_depths: Vec<f32> = list
            .iter()
            .filter(|h| possible.contains(&h.triangle))
            .map(|h| h.depth)
            .chain(background_possible.then_some(1.0))
            .collect();
        let nearest = candidate_depths.iter().copied().fold(1.0f32, f32::min);
        let farthest = candidate_depths.iter().copied().fold(0.0f32, f32::max);
        let mut blend_sure = true;
        let mut first_blended = None;
        for hit in &blended {
            if hit.role == Role::Excluded || !(0.0..1.0).contains(&hit.depth) {
                continue;
            }
            if hit.depth > farthest + DEPTH_EPSILON {
                continue;
            }
            let certain = hit.role == Role::Certain && hit.depth + DEPTH_EPSILON < nearest;
            blend_sure &= certain;
            first_blended = first_blended.or(Some(hit.triangle));
            let shaded = self.shade_of(hit.triangle, pixel, (x, y));
            let (_, color_low, color_high) = shaded.color;
            let (_, alpha_low, alpha_high) = shaded.alpha;
            let ends = [alpha_low.clamp(0.0, 1.0), alpha_high.clamp(0.0, 1.0)];
            for (low, high) in &mut ranges {
                // "Over" is linear in the alpha: its extremes are at the alpha's ends.
                let over_low = ends
                    .map(|a| a * color_low + (1.0 - a) * *low)
                    .into_iter()
                    .fold(Vec3::splat(f32::INFINITY), Vec3::min);
                let over_high = ends
                    .map(|a| a * color_high + (1.0 - a) * *high)
                    .into_iter()
                    .fold(Vec3::splat(f32::NEG_INFINITY), Vec3::max);
                if certain {
                    (*low, *high) = (over_low, over_high);
                } else {
                    (*low, *high) = (low.min(over_low), high.max(over_high));
                }
            }
        }
        SampleOutcome {
            own,
            ranges,
            // Over the background alone, the blended draw is what covers the pixel.
            first_possible: possible.first().copied().or(first_blended),
            sure: blend_sure
                && match possible.len() {
                    0 => first_blended.is_some(),
                    n => !background_possible && n == 1,
                },
        }
    }
}

fn shade_pixel(
    t: &Triangle,
    states: &[DrawState<'_>],
    frame: &FrameConstants,
    (x, y): (u32, u32),
    scale: i64,
    settings: &Settings,
) -> Shaded {
    let faults = &settings.faults;
    let (x, y) = (i64::from(x), i64::from(y));
    let (qx, qy) = (x & !1, y & !1);
    let at = |p| attributes_at(t, p, scale, faults.affine_interpolation);
    let centre = at((x, y));
    let (left, right) = (at((qx, y)), at((qx + 1, y)));
    let (top, bottom) = (at((x, qy)), at((x, qy + 1)));
    let fragment = Fragment {
        at: centre,
        dx: std::array::from_fn(|k| right[k] - left[k]),
        dy: std::array::from_fn(|k| bottom[k] - top[k]),
        front_facing: t.front_facing,
    };
    let state = &states[t.draw];
    let textures = Textures {
        albedo: &state.albedo,
        normal: &state.normal,
        pbr_maps: &state.pbr_maps,
    };
    shade::fragment(
        frame,
        &state.constants,
        &textures,
        &fragment,
        faults,
        settings.precision,
    )
}
