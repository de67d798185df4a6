//! The path a frame took through the renderer's fast paths, and why: which faces each draw
//! culled, whether it tested depth, the shader variant and the pre-pass. For
//! `RELIEF_LOG=timings` and `relief bench`, and for engines that want to know what a frame
//! costs them.

use std::fmt;

/// Which faces a draw drew, and why.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Faces {
    /// A closed mesh, or a part of a mesh made of whole closed pieces wound one way, wholly in
    /// front of the near plane: its inward faces are never seen.
    InwardCulled,
    /// A mesh (or a part of one) that is not closed: inward faces culled where they are
    /// hidden (its closed parts seen from outside, each by its own bounds; its parts that
    /// are convex once their openings are capped, away from the openings turned towards the
    /// eye), both sides of the rest drawn.
    HiddenPartsCulled,
    /// A single-sided material (glTF's `doubleSided: false`): back faces culled.
    BackCulled,
    /// Both sides drawn: an open (or non-manifold, or inconsistently wound) mesh, or one with
    /// closed pieces wound opposite ways.
    BothOpen,
    /// Both sides drawn: a closed mesh the near plane may cut open.
    BothNearPlane,
    /// Both sides drawn: part of a mesh (an index range) that is not whole closed pieces
    /// wound one way (open, or closed pieces wound opposite ways).
    BothPartial,
    /// Both sides drawn: a masked or blended material, through which a closed mesh's inside
    /// shows.
    BothSeeThrough,
    /// Both sides drawn: culling of closed meshes switched off (`Measure`).
    BothCullingOff,
}

impl Faces {
    fn describe(self) -> &'static str {
        match self {
            Faces::InwardCulled => "inward faces culled (closed, seen from outside)",
            Faces::HiddenPartsCulled => {
                "inward faces culled where hidden (closed parts; parts convex once capped, \
                 away from their openings), both sides of the rest drawn (open mesh)"
            }
            Faces::BackCulled => "back faces culled (single-sided material)",
            Faces::BothOpen => "both sides drawn (open mesh)",
            Faces::BothNearPlane => "both sides drawn (closed, but the near plane may cut it)",
            Faces::BothPartial => "both sides drawn (a part of a mesh not closed one way)",
            Faces::BothSeeThrough => "both sides drawn (masked or blended)",
            Faces::BothCullingOff => "both sides drawn (closed-mesh culling off)",
        }
    }
}

/// One draw's path.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct DrawPath {
    pub faces: Faces,
    /// False for a lone convex mesh drawn culled into relief's own depth: no two of its
    /// fragments meet in a pixel.
    pub depth_test: bool,
    /// Drawn by an alpha pipeline (glTF's MASK or BLEND), after the opaque draws.
    pub masked: bool,
}

/// The order a frame's draws were submitted in.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DrawOrder {
    /// One draw, or the frame's order was already nearest first.
    AsGiven,
    /// Nearest first: no two draws swapped can meet at one depth.
    FrontToBack,
    /// The frame's order: nearest first would swap two draws whose depth ranges overlap
    /// (where the first drawn wins a tie).
    AsGivenOverlapping,
    /// The frame's order: front-to-back sorting switched off (`Measure`).
    AsGivenSortingOff,
}

/// A frame's path: every draw's, the shader variant and whether a depth pre-pass ran.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct FramePath {
    /// The shader variant, e.g. "tangent method, one light, directional lights".
    pub variant: &'static str,
    pub depth_prepass: bool,
    pub draws: Vec<DrawPath>,
    pub draw_order: DrawOrder,
}

impl fmt::Display for FramePath {
    /// One line: the draws grouped by path, with their counts, then the variant.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let mut groups: Vec<(DrawPath, usize)> = Vec::new();
        for draw in &self.draws {
            match groups.iter_mut().find(|(path, _)| path == draw) {
                Some((_, count)) => *count += 1,
                None => groups.push((*draw, 1)),
            }
        }
        let parts: Vec<String> = groups
            .iter()
            .map(|(path, count)| {
                let depth = if path.depth_test {
                    "depth-tested"
                } else {
                    "no depth test (one convex mesh)"
                };
                let noun = if *count == 1 { "draw" } else { "draws" };
                let masked = if path.masked {
                    ", alpha-masked or blended"
                } else {
                    ""
                };
                format!("{count} {noun}: {}, {depth}{masked}", path.faces.describe())
            })
            .collect();
        write!(f, "{}; {}", parts.join("; "), self.variant)?;
        if self.depth_prepass {
            write!(f, "; depth pre-pass")?;
        }
        match self.draw_order {
            DrawOrder::AsGiven => {}
            DrawOrder::FrontToBack => write!(f, "; draws nearest first")?,
            DrawOrder::AsGivenOverlapping => {
                write!(f, "; draws as given (their depth ranges overlap)")?;
            }
            DrawOrder::AsGivenSortingOff => write!(f, "; draws as given (sorting off)")?,
        }
        Ok(())
    }
}
