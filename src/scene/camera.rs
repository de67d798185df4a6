//! Camera and light: where the scene is seen from and lit from, in world space.

use glam::{Mat4, Vec3};

use crate::error::{Error, Result};

/// A perspective camera looking from `eye` at `target`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    pub eye: Vec3,
    pub target: Vec3,
    pub up: Vec3,
    /// Vertical field of view in degrees.
    pub fov_y_degrees: f32,
    pub near: f32,
    pub far: f32,
}

/// The direction the default camera looks from, towards the target: above, right and in front.
pub const DEFAULT_VIEW_DIRECTION: Vec3 = Vec3::new(0.9, 0.75, 1.4);

impl Camera {
    /// A camera at `direction` from the centre of the bounds, far enough that the whole
    /// bounding sphere fits the view, with near and far planes around it.
    pub fn framing(min: Vec3, max: Vec3, direction: Vec3) -> Camera {
        let fov_y_degrees: f32 = 35.0;
        let center = (min + max) * 0.5;
        let radius = ((max - min).length() * 0.5).max(1e-3);
        let distance = radius / (fov_y_degrees.to_radians() * 0.5).sin() * 1.02;
        let direction = direction.normalize_or(Vec3::Z);
        Camera {
            eye: center + direction * distance,
            target: center,
            up: Vec3::Y,
            fov_y_degrees,
            near: (distance - radius * 1.5).max(distance * 0.01),
            far: distance + radius * 1.5,
        }
    }

    /// Checks that the camera defines a view: distinct eye and target, an up vector not along
    /// the view direction, a field of view in (0°, 180°) and 0 < near < far.
    ///
    /// # Errors
    /// [`Error::InvalidInput`] saying which part is wrong.
    pub fn validate(&self) -> Result<()> {
        let values = [self.eye, self.target, self.up];
        if values.iter().any(|v| !v.is_finite()) {
            return Err(Error::InvalidInput(
                "camera: non-finite eye, target or up".into(),
            ));
        }
        let forward = self.target - self.eye;
        if forward.length() <= f32::EPSILON * self.eye.length().max(1.0) {
            return Err(Error::InvalidInput(
                "camera: eye and target are the same point".into(),
            ));
        }
        if forward
            .normalize()
            .cross(self.up.normalize_or_zero())
            .length()
            < 1e-4
        {
            return Err(Error::InvalidInput(
                "camera: up is parallel to the view direction".into(),
            ));
        }
        if !(self.fov_y_degrees > 0.0 && self.fov_y_degrees < 180.0) {
            return Err(Error::InvalidInput(format!(
                "camera: field of view {}° is outside (0, 180)",
                self.fov_y_degrees
            )));
        }
        if !(self.near > 0.0 && self.far > self.near) {
            return Err(Error::InvalidInput(format!(
                "camera: needs 0 < near < far (near {}, far {})",
                self.near, self.far
            )));
        }
        Ok(())
    }

    /// World to view space (right-handed, looking down −Z).
    pub fn view(&self) -> Mat4 {
        glam::camera::rh::view::look_at_mat4(self.eye, self.target, self.up.normalize())
    }

    /// World to view space in f64, for composing with a model matrix far from the origin.
    pub fn view_f64(&self) -> glam::DMat4 {
        glam::dcamera::rh::view::look_at_mat4(
            self.eye.as_dvec3(),
            self.target.as_dvec3(),
            self.up.normalize().as_dvec3(),
        )
    }

    /// View to Vulkan clip space (y down, depth in [0, 1]).
    pub fn projection(&self, aspect: f32) -> Mat4 {
        glam::camera::rh::proj::vulkan::perspective(
            self.fov_y_degrees.to_radians(),
            aspect,
            self.near,
            self.far,
        )
    }
}

/// One directional light and an ambient term.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Light {
    /// World-space direction towards the light (need not be unit length).
    pub direction: Vec3,
    /// Linear colour and intensity.
    pub color: Vec3,
    /// Linear ambient colour, multiplied by the albedo.
    pub ambient: Vec3,
}

impl Default for Light {
    /// A light from the upper left, in front, raking enough to show relief.
    fn default() -> Self {
        Light {
            direction: Vec3::new(-0.55, 0.75, 0.45),
            color: Vec3::splat(1.0),
            ambient: Vec3::splat(0.08),
        }
    }
}
