//! The camera path: `--orbit` and `--path` checked and sampled into planned frames, and each
//! planned frame's description.

use anyhow::bail;
use glam::Vec3;
use relief::{FrameDesc, LightKind};

use super::{CaptureArgs, MOST_FRAMES};
use crate::{
    camera_path::{self, Keyframe, Orbit, Shot},
    scene_args::fit_depth_range,
};

/// One frame of the sequence: its number and camera.
#[derive(Clone, Copy, Debug)]
pub(super) struct PlannedFrame {
    pub(super) index: usize,
    pub(super) shot: Shot,
}

/// The camera path the flags give, checked before the device starts.
pub(super) enum CameraPath {
    Keyframes {
        keys: Vec<Keyframe>,
        start: f64,
        count: usize,
    },
    Orbit {
        frames: usize,
    },
}

impl CameraPath {
    pub(super) fn from_args(args: &CaptureArgs) -> anyhow::Result<CameraPath> {
        if !(args.fps.is_finite() && args.fps > 0.0 && args.fps <= 10_000.0) {
            bail!(
                "--fps {}: must be a positive number, at most 10000",
                args.fps
            );
        }
        if let Some(elevation) = args.elevation {
            if !(elevation.is_finite() && elevation.abs() < 90.0) {
                bail!("--elevation {elevation}: must be strictly between -90 and 90 degrees");
            }
        }
        if let Some(radius) = args.radius {
            if !(radius.is_finite() && radius > 0.0) {
                bail!("--radius {radius}: must be a positive distance");
            }
        }
        if !args.turns.is_finite() {
            bail!("--turns {}: must be a finite number", args.turns);
        }
        if let Some(path) = &args.path {
            let keys: Vec<Keyframe> = camera_path::read_keyframes(path)?;
            let (first, last) = (keys[0].time, keys[keys.len() - 1].time);
            let start = args.start.unwrap_or(first);
            let end = args.end.unwrap_or(last);
            if !(start.is_finite() && end.is_finite()) {
                bail!("--start and --end must be finite numbers of seconds");
            }
            if end < start {
                bail!("--end {end} is before --start {start}");
            }
            if start < first || end > last {
                bail!(
                    "--start {start} to --end {end} leaves the path's keyframes ({first} to \
                     {last} s)"
                );
            }
            let Some(count) = camera_path::frame_count(start, end, args.fps, MOST_FRAMES) else {
                bail!(
                    "{start} to {end} s at {} fps is more than {MOST_FRAMES} frames, the most \
                     one run captures (split it with --start and --end)",
                    args.fps
                );
            };
            return Ok(CameraPath::Keyframes { keys, start, count });
        }
        let Some(frames) = args.orbit else {
            bail!("give a camera path: --orbit N (frames around the model) or --path FILE");
        };
        if frames == 0 {
            bail!("--orbit 0: an orbit has at least 1 frame");
        }
        if frames > MOST_FRAMES {
            bail!("--orbit {frames}: at most {MOST_FRAMES} frames in one run");
        }
        if args.start.is_some() || args.end.is_some() {
            bail!("--start and --end sample a --path; an orbit has --orbit N frames");
        }
        Ok(CameraPath::Orbit { frames })
    }

    pub(super) fn frame_count(&self) -> usize {
        match self {
            CameraPath::Keyframes { count, .. } => *count,
            CameraPath::Orbit { frames } => *frames,
        }
    }

    /// Every frame's camera (every shard's); an orbit starts from the base frame's view.
    pub(super) fn shots(&self, args: &CaptureArgs, base: &FrameDesc) -> Vec<Shot> {
        match self {
            CameraPath::Keyframes { keys, start, count } => (0..*count)
                .map(|k| camera_path::sample(keys, start + k as f64 / args.fps, args.interpolation))
                .collect(),
            CameraPath::Orbit { frames } => {
                let offset = (base.camera.eye - base.camera.target).as_dvec3();
                let up = base.camera.up.as_dvec3().normalize_or_zero();
                let default_elevation = offset
                    .normalize_or_zero()
                    .dot(up)
                    .clamp(-1.0, 1.0)
                    .asin()
                    .to_degrees();
                let orbit = Orbit {
                    frames: *frames,
                    target: base.camera.target,
                    up: base.camera.up,
                    start_eye: base.camera.eye,
                    elevation_degrees: args.elevation.unwrap_or(default_elevation),
                    radius: args.radius.unwrap_or(offset.length()),
                    turns: args.turns,
                };
                (0..*frames)
                    .map(|k| Shot {
                        // An orbit's clock is the frame rate's, as the y4m header says.
                        time: k as f64 / args.fps,
                        ..orbit.shot(k)
                    })
                    .collect()
            }
        }
    }
}

/// The frame description of one planned frame, checked (camera, light kind).
pub(super) fn frame_for(
    base: &FrameDesc,
    planned: &PlannedFrame,
    bounds: (Vec3, Vec3),
) -> anyhow::Result<FrameDesc> {
    let shot = &planned.shot;
    let mut frame = base.clone();
    frame.camera.eye = shot.eye;
    frame.camera.target = shot.target;
    fit_depth_range(&mut frame.camera, bounds);
    let at = || format!("frame {} (time {} s)", planned.index, shot.time);
    if let Some(direction) = shot.light {
        match frame.lights.first_mut().map(|l| &mut l.kind) {
            Some(LightKind::Directional { direction: d }) => *d = direction,
            _ => bail!(
                "{}: the path sets a light direction: the first light must be directional",
                at()
            ),
        }
    }
    frame
        .camera
        .validate()
        .map_err(|e| anyhow::anyhow!("{}: {e}", at()))?;
    Ok(frame)
}
