//! The flags' value parsers: frame sizes, vectors, colours, fractions, map bit depths and
//! lights.

use glam::Vec3;
use relief::Light;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct Size {
    pub(crate) width: u32,
    pub(crate) height: u32,
}

pub(crate) fn parse_size(text: &str) -> Result<Size, String> {
    let (w, h) = text
        .split_once(['x', 'X'])
        .ok_or_else(|| format!("{text:?} is not WIDTHxHEIGHT, e.g. 512x512"))?;
    let side = |s: &str| match s.trim().parse::<i64>() {
        // Zero reaches the renderer's own size check, which names the device's limits.
        Ok(v) if v >= 0 => u32::try_from(v).map_err(|_| format!("{v} in {text:?} is too large")),
        Ok(v) => Err(format!("{v} in {text:?}: each side must be at least 1")),
        Err(e) => Err(format!("{s:?} in {text:?}: {e}")),
    };
    Ok(Size {
        width: side(w)?,
        height: side(h)?,
    })
}

pub(crate) fn parse_vec3(text: &str) -> Result<Vec3, String> {
    let parts: Vec<f32> = text
        .split(',')
        .map(|p| p.trim().parse::<f32>())
        .collect::<Result<_, _>>()
        .map_err(|e| format!("{text:?} is not X,Y,Z: {e}"))?;
    match parts[..] {
        [x, y, z] if parts.iter().all(|c| c.is_finite()) => Ok(Vec3::new(x, y, z)),
        _ => Err(format!("{text:?} is not three finite numbers X,Y,Z")),
    }
}

pub(crate) fn parse_map_bits(text: &str) -> Result<u8, String> {
    match text {
        "8" => Ok(8),
        "16" => Ok(16),
        _ => Err(format!("{text:?}: maps are 8 or 16 bits a channel")),
    }
}

pub(crate) fn parse_rgb8(text: &str) -> Result<[u8; 4], String> {
    let parts: Vec<u8> = text
        .split(',')
        .map(|p| p.trim().parse::<u8>())
        .collect::<Result<_, _>>()
        .map_err(|e| format!("{text:?} is not R,G,B bytes (0-255): {e}"))?;
    match parts[..] {
        [r, g, b] => Ok([r, g, b, 255]),
        _ => Err(format!("{text:?} is not three bytes R,G,B")),
    }
}

pub(crate) fn parse_fraction(text: &str) -> Result<f32, String> {
    match text.trim().parse::<f32>() {
        Ok(v) if v.is_finite() && v >= 0.0 => Ok(v),
        Ok(v) => Err(format!("{v} must be a finite number, 0 or more")),
        Err(e) => Err(format!("{text:?}: {e}")),
    }
}

pub(crate) fn parse_degrees(text: &str) -> Result<f32, String> {
    match text.trim().parse::<f32>() {
        Ok(v) if v.is_finite() => Ok(v),
        Ok(v) => Err(format!("{v} must be a finite angle in degrees")),
        Err(e) => Err(format!("{text:?}: {e}")),
    }
}

/// `dir:X,Y,Z:R,G,B[:INTENSITY]` or `point:X,Y,Z:R,G,B:RANGE[:INTENSITY]`.
pub(crate) fn parse_light(text: &str) -> Result<Light, String> {
    let parts: Vec<&str> = text.split(':').collect();
    let number = |s: &str, what: &str| -> Result<f32, String> {
        match s.trim().parse::<f32>() {
            Ok(v) if v.is_finite() && v >= 0.0 => Ok(v),
            _ => Err(format!(
                "{text:?}: {what} {s:?} is not a finite number, 0 or more"
            )),
        }
    };
    let usage = || {
        format!(
            "{text:?} is not dir:X,Y,Z:R,G,B[:INTENSITY] or point:X,Y,Z:R,G,B:RANGE[:INTENSITY]"
        )
    };
    let (light, intensity) = match parts[..] {
        ["dir", direction, color, ref rest @ ..] if rest.len() <= 1 => {
            let direction = parse_vec3(direction)?;
            if direction.length_squared() == 0.0 {
                return Err(format!("{text:?}: the direction must not be zero"));
            }
            (
                Light::directional(direction, parse_vec3(color)?),
                rest.first(),
            )
        }
        ["point", position, color, range, ref rest @ ..] if rest.len() <= 1 => (
            Light::point(
                parse_vec3(position)?,
                parse_vec3(color)?,
                number(range, "range")?,
            ),
            rest.first(),
        ),
        _ => return Err(usage()),
    };
    if light.color.min_element() < 0.0 {
        return Err(format!("{text:?}: a colour is not negative"));
    }
    Ok(Light {
        intensity: match intensity {
            Some(s) => number(s, "intensity")?,
            None => 1.0,
        },
        ..light
    })
}
