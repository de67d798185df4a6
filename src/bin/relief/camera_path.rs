//! Camera paths for `relief capture`: an orbit around the model, or keyframes read from a
//! CSV or JSON file and sampled at a fixed timestep. Each frame's camera is computed from
//! its index alone (never accumulated), so frame k is the same whichever shard renders it.

use std::path::Path;

use anyhow::{bail, Context as _};
use glam::{DVec3, Vec3};

/// Where the camera is for one frame, and the light direction when the path sets one.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Shot {
    pub(crate) time: f64,
    pub(crate) eye: Vec3,
    pub(crate) target: Vec3,
    /// Towards the first light (it must be directional), when the path gives it.
    pub(crate) light: Option<Vec3>,
}

/// One keyframe of a path file.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Keyframe {
    pub(crate) time: f64,
    pub(crate) eye: DVec3,
    pub(crate) target: DVec3,
    pub(crate) light: Option<DVec3>,
    /// Where it was read: "line N" (CSV) or "keyframe N" (JSON, counted from 1).
    pub(crate) place: Place,
}

/// Where a keyframe was read, for error messages.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Place {
    Line(usize),
    Keyframe(usize),
}

impl std::fmt::Display for Place {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Place::Line(n) => write!(f, "line {n}"),
            Place::Keyframe(n) => write!(f, "keyframe {n}"),
        }
    }
}

/// How positions are interpolated between keyframes (directions are always slerped).
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub(crate) enum Interpolation {
    Linear,
    /// Uniform Catmull-Rom through the keyframes' eyes (the ends repeat their neighbour's
    /// step): smooth, and through every keyframe.
    CatmullRom,
}

/// An orbit: N frames on a circle around `target` about `up`, starting where `eye` is seen
/// from (its azimuth), at `elevation` degrees above the plane and `radius` away, `turns`
/// times round. The last frame is one step short of the first, so a loop has no duplicate.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Orbit {
    pub(crate) frames: usize,
    pub(crate) target: Vec3,
    pub(crate) up: Vec3,
    /// Where the orbit's azimuth 0 is: the horizontal direction from target to this eye.
    pub(crate) start_eye: Vec3,
    pub(crate) elevation_degrees: f64,
    pub(crate) radius: f64,
    pub(crate) turns: f64,
}

impl Orbit {
    pub(crate) fn shot(&self, index: usize) -> Shot {
        let up = self.up.as_dvec3().normalize();
        let offset = (self.start_eye - self.target).as_dvec3();
        let mut across = offset - up * offset.dot(up);
        if across.length() < 1e-9 {
            across = up.any_orthonormal_vector();
        }
        let across = across.normalize();
        let side = up.cross(across);
        let angle = std::f64::consts::TAU * self.turns * index as f64 / self.frames as f64;
        let elevation = self.elevation_degrees.to_radians();
        let horizontal = across * angle.cos() + side * angle.sin();
        let direction = horizontal * elevation.cos() + up * elevation.sin();
        let eye = self.target.as_dvec3() + direction * self.radius;
        Shot {
            time: index as f64,
            eye: eye.as_vec3(),
            target: self.target,
            light: None,
        }
    }
}

/// Reads keyframes from a CSV (`time,eye_x,eye_y,eye_z,target_x,target_y,target_z` and
/// optionally `light_x,light_y,light_z`, one header line, `#` comments) or JSON file (an array
/// of `{"time": .., "eye": [..], "target": [..], "light": [..]}`), chosen by its first
/// character. Errors name the file and line.
pub(crate) fn read_keyframes(path: &Path) -> anyhow::Result<Vec<Keyframe>> {
    const MOST_BYTES: u64 = 64 << 20;
    let shown = path.display();
    let metadata = std::fs::metadata(path).with_context(|| format!("{shown}"))?;
    if !metadata.is_file() {
        bail!("{shown}: not a regular file");
    }
    if metadata.len() > MOST_BYTES {
        bail!("{shown}: larger than {} MiB", MOST_BYTES >> 20);
    }
    let text = std::fs::read_to_string(path).with_context(|| format!("{shown}"))?;
    let keys = if text.trim_start().starts_with('[') {
        parse_json(&text).map_err(|e| anyhow::anyhow!("{shown}: {e}"))?
    } else {
        parse_csv(&text).map_err(|e| anyhow::anyhow!("{shown}:{e}"))?
    };
    check_keyframes(&keys).map_err(|e| anyhow::anyhow!("{shown}: {e}"))?;
    Ok(keys)
}

const CSV_COLUMNS: [&str; 10] = [
    "time", "eye_x", "eye_y", "eye_z", "target_x", "target_y", "target_z", "light_x", "light_y",
    "light_z",
];

/// CSV keyframes; an error starts with the line number.
pub(crate) fn parse_csv(text: &str) -> Result<Vec<Keyframe>, String> {
    let mut lines = text
        .lines()
        .enumerate()
        .map(|(i, line)| (i + 1, line.trim()))
        .filter(|(_, line)| !line.is_empty() && !line.starts_with('#'));
    let Some((header_line, header)) = lines.next() else {
        return Err("1: no header line; the first line names the columns".into());
    };
    let names: Vec<&str> = header.split(',').map(str::trim).collect();
    let with_light = match names.len() {
        7 => false,
        10 => true,
        _ => {
            return Err(format!(
                "{header_line}: the header has {} columns; expected {} (light optional)",
                names.len(),
                CSV_COLUMNS.join(",")
            ))
        }
    };
    if names[..] != CSV_COLUMNS[..names.len()] {
        return Err(format!(
            "{header_line}: the header must be {}",
            CSV_COLUMNS[..names.len()].join(",")
        ));
    }
    let mut keys = Vec::new();
    for (number, line) in lines {
        let fields: Vec<&str> = line.split(',').map(str::trim).collect();
        if fields.len() != names.len() {
            return Err(format!(
                "{number}: {} values; the header has {} columns",
                fields.len(),
                names.len()
            ));
        }
        let mut values = Vec::with_capacity(fields.len());
        for (field, name) in fields.iter().zip(&names) {
            match field.parse::<f64>() {
                Ok(v) if v.is_finite() => values.push(v),
                _ => {
                    return Err(format!(
                        "{number}: {name} is {field:?}, not a finite number"
                    ))
                }
            }
        }
        let vec3 = |at: usize| DVec3::new(values[at], values[at + 1], values[at + 2]);
        keys.push(Keyframe {
            time: values[0],
            eye: vec3(1),
            target: vec3(4),
            light: with_light.then(|| vec3(7)),
            place: Place::Line(number),
        });
    }
    Ok(keys)
}

#[derive(serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct JsonKeyframe {
    time: f64,
    eye: [f64; 3],
    target: [f64; 3],
    #[serde(default)]
    light: Option<[f64; 3]>,
}

/// JSON keyframes; serde_json's errors give the line and column.
pub(crate) fn parse_json(text: &str) -> Result<Vec<Keyframe>, String> {
    let keys: Vec<JsonKeyframe> = serde_json::from_str(text).map_err(|e| e.to_string())?;
    Ok(keys
        .into_iter()
        .enumerate()
        .map(|(i, k)| Keyframe {
            time: k.time,
            eye: DVec3::from(k.eye),
            target: DVec3::from(k.target),
            light: k.light.map(DVec3::from),
            place: Place::Keyframe(i + 1),
        })
        .collect())
}

fn check_keyframes(keys: &[Keyframe]) -> Result<(), String> {
    if keys.is_empty() {
        return Err("no keyframes".into());
    }
    for pair in keys.windows(2) {
        // Finite times (checked as they were read) are totally ordered.
        if pair[1].time <= pair[0].time {
            return Err(format!(
                "{}: time {} is not after {} (time {}): times must increase",
                pair[1].place, pair[1].time, pair[0].place, pair[0].time
            ));
        }
    }
    for key in keys {
        let magnitude = key
            .eye
            .abs()
            .max_element()
            .max(key.target.abs().max_element());
        if magnitude > 1e15 {
            return Err(format!("{}: a position beyond ±1e15", key.place));
        }
        if (key.target - key.eye).length() < 1e-9 {
            return Err(format!("{}: the eye is at the target", key.place));
        }
        if key.light.is_some_and(|l| l.length() < 1e-12) {
            return Err(format!("{}: a zero light direction", key.place));
        }
        if key.light.is_some() != keys[0].light.is_some() {
            return Err(format!(
                "{}: give a light in every keyframe or in none",
                key.place
            ));
        }
    }
    Ok(())
}

/// Spherical interpolation of two directions (unit length out), exact at the ends.
fn slerp(a: DVec3, b: DVec3, u: f64) -> DVec3 {
    let (a, b) = (a.normalize(), b.normalize());
    let cos = a.dot(b).clamp(-1.0, 1.0);
    let angle = cos.acos();
    if angle < 1e-9 {
        return a;
    }
    if std::f64::consts::PI - angle < 1e-9 {
        // Opposite directions: any great circle will do; turn about an axis across `a`.
        let axis = a.any_orthonormal_vector();
        return glam::DQuat::from_axis_angle(axis, angle * u) * a;
    }
    let sin = angle.sin();
    (a * ((1.0 - u) * angle).sin() + b * (u * angle).sin()) / sin
}

/// The camera at `time` (within the keyframes' times).
pub(crate) fn sample(keys: &[Keyframe], time: f64, interpolation: Interpolation) -> Shot {
    let last = keys.len() - 1;
    let i = keys
        .iter()
        .rposition(|k| k.time <= time)
        .unwrap_or(0)
        .min(last.saturating_sub(1));
    let (k1, k2) = (keys[i], keys[(i + 1).min(last)]);
    let u = if k2.time > k1.time {
        ((time - k1.time) / (k2.time - k1.time)).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let eye = match interpolation {
        Interpolation::Linear => k1.eye.lerp(k2.eye, u),
        Interpolation::CatmullRom => {
            // Cubic Hermite with Catmull-Rom velocities scaled by the keyframes' times, so
            // that unevenly spaced keyframes give no jump in speed; one-sided at the ends.
            // With evenly spaced keyframes it is the uniform Catmull-Rom spline.
            let span = k2.time - k1.time;
            let velocity =
                |before: Option<&Keyframe>, at: &Keyframe, after: Option<&Keyframe>| match (
                    before, after,
                ) {
                    (Some(b), Some(a)) => (a.eye - b.eye) / (a.time - b.time),
                    (None, Some(a)) => (a.eye - at.eye) / (a.time - at.time),
                    (Some(b), None) => (at.eye - b.eye) / (at.time - b.time),
                    (None, None) => DVec3::ZERO,
                };
            let v1 = velocity(i.checked_sub(1).map(|j| &keys[j]), &k1, Some(&k2));
            let v2 = velocity(Some(&k1), &k2, keys.get(i + 2));
            let (u2, u3) = (u * u, u * u * u);
            k1.eye * (2.0 * u3 - 3.0 * u2 + 1.0)
                + v1 * span * (u3 - 2.0 * u2 + u)
                + k2.eye * (-2.0 * u3 + 3.0 * u2)
                + v2 * span * (u3 - u2)
        }
    };
    let (d1, d2) = (k1.target - k1.eye, k2.target - k2.eye);
    let distance = d1.length() + (d2.length() - d1.length()) * u;
    let target = eye + slerp(d1, d2, u) * distance;
    let light = k1.light.zip(k2.light).map(|(a, b)| slerp(a, b, u));
    Shot {
        time,
        eye: eye.as_vec3(),
        target: target.as_vec3(),
        light: light.map(|l| l.as_vec3()),
    }
}

/// How many frames a fixed-timestep sampling from `start` to `end` inclusive at `fps` has,
/// or `None` past `most`.
pub(crate) fn frame_count(start: f64, end: f64, fps: f64, most: usize) -> Option<usize> {
    // A frame whose time lands on `end` up to rounding is in.
    let steps = ((end - start) * fps + 1e-6).floor();
    // Checked as a float first: a cast would saturate, and adding one would overflow.
    if !(steps.is_finite() && steps >= 0.0 && steps < most as f64) {
        return None;
    }
    Some(steps as usize + 1)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn key(time: f64, eye: [f64; 3]) -> Keyframe {
        Keyframe {
            time,
            eye: DVec3::from(eye),
            target: DVec3::ZERO,
            light: None,
            place: Place::Keyframe(1),
        }
    }

    #[test]
    fn paths_pass_through_their_keyframes_and_interpolate_between() {
        let keys = [
            key(0.0, [4.0, 0.0, 0.0]),
            key(1.0, [0.0, 0.0, 4.0]),
            key(3.0, [-4.0, 0.0, 0.0]),
        ];
        for interpolation in [Interpolation::Linear, Interpolation::CatmullRom] {
            for k in &keys {
                let shot = sample(&keys, k.time, interpolation);
                assert!(
                    (shot.eye.as_dvec3() - k.eye).length() < 1e-5,
                    "{interpolation:?}"
                );
                assert!(
                    shot.target.length() < 1e-5,
                    "the target stays at the origin"
                );
            }
        }
        let half = sample(&keys, 0.5, Interpolation::Linear);
        assert!((half.eye.as_dvec3() - DVec3::new(2.0, 0.0, 2.0)).length() < 1e-5);
        // Catmull-Rom bulges outward on this arc, where linear cuts the corner.
        let curved = sample(&keys, 0.5, Interpolation::CatmullRom);
        assert!(curved.eye.length() > half.eye.length() + 0.1);
        // Keyframes at uneven times: the speed is continuous through the middle one.
        let speed = |t: f64| {
            let (a, b) = (
                sample(&keys, t - 1e-4, Interpolation::CatmullRom),
                sample(&keys, t + 1e-4, Interpolation::CatmullRom),
            );
            (b.eye - a.eye).length() / 2e-4
        };
        let (before, after) = (speed(1.0 - 1e-3), speed(1.0 + 1e-3));
        assert!(
            (before - after).abs() < 0.02 * before,
            "speed {before} then {after} at the key"
        );
        assert_eq!(frame_count(0.0, 3.0, 30.0, 1000), Some(91));
        assert_eq!(frame_count(0.0, 0.0, 30.0, 1000), Some(1));
        assert_eq!(frame_count(0.0, 3.0, 1e300, 1000), None, "no overflow");
    }

    #[test]
    fn directions_are_slerped_at_constant_rate() {
        let a = DVec3::X;
        let b = DVec3::Y;
        let mid = slerp(a, b, 0.5);
        assert!((mid - DVec3::new(1.0, 1.0, 0.0).normalize()).length() < 1e-9);
        let third = slerp(a, b, 1.0 / 3.0);
        assert!((third.angle_between(a) - std::f64::consts::FRAC_PI_6).abs() < 1e-9);
        let opposite = slerp(a, -a, 0.5);
        assert!(opposite.dot(a).abs() < 1e-9 && (opposite.length() - 1.0).abs() < 1e-9);
    }

    #[test]
    fn an_orbit_starts_at_the_eye_and_closes_without_repeating() {
        let orbit = Orbit {
            frames: 8,
            target: Vec3::ZERO,
            up: Vec3::Y,
            start_eye: Vec3::new(0.0, 1.0, 2.0),
            elevation_degrees: 30.0,
            radius: 2.0,
            turns: 1.0,
        };
        let first = orbit.shot(0);
        assert!(
            first.eye.x.abs() < 1e-6 && first.eye.z > 0.0,
            "azimuth of the start eye"
        );
        assert!((first.eye.length() - 2.0).abs() < 1e-5);
        assert!(
            (first.eye.y - 1.0).abs() < 1e-5,
            "30 degrees up at radius 2"
        );
        let quarter = orbit.shot(2);
        assert!(quarter.eye.z.abs() < 1e-5 && quarter.eye.x.abs() > 1.0);
        let shots: Vec<Vec3> = (0..8).map(|k| orbit.shot(k).eye).collect();
        for (i, a) in shots.iter().enumerate() {
            for b in &shots[i + 1..] {
                assert!(a.distance(*b) > 0.1, "two frames of the orbit coincide");
            }
        }
    }

    #[test]
    fn bad_path_files_name_the_line() {
        let header = "time,eye_x,eye_y,eye_z,target_x,target_y,target_z\n";
        let cases = [
            ("", "1: no header"),
            ("time,eye\n", "1: the header has 2 columns"),
            (
                &format!("{header}0,1,2,3,0,0,0\n1,1,2\n") as &str,
                "3: 3 values",
            ),
            (
                &format!("{header}# comment\n0,1,2,x,0,0,0\n"),
                "3: eye_z is \"x\"",
            ),
            (&format!("{header}0,1,2,inf,0,0,0\n"), "2: eye_z is \"inf\""),
        ];
        for (text, expected) in cases {
            let error = parse_csv(text).expect_err(expected);
            assert!(
                error.starts_with(expected),
                "{error:?} should start {expected:?}"
            );
        }
        let unordered =
            parse_csv(&format!("{header}1,1,0,0,0,0,0\n0,2,0,0,0,0,0\n")).expect("parses");
        let error = check_keyframes(&unordered).expect_err("unordered");
        assert!(
            error.starts_with("line 3: time 0 is not after line 2"),
            "{error}"
        );
        let error = parse_json("[{\"time\": 0, \"eye\": [1, 2], \"target\": [0, 0, 0]}]")
            .expect_err("short eye");
        assert!(error.contains("line 1"), "{error}");
    }
}
