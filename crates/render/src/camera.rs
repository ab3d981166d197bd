//! A pinhole camera: a ray through each pixel, jittered inside it.

use glam::DVec3;

/// A perspective camera.
#[derive(Debug, Clone, Copy)]
pub struct Camera {
    origin: DVec3,
    forward: DVec3,
    right: DVec3,
    up: DVec3,
    tan_half: f64,
    /// Image width in pixels.
    pub width: usize,
    /// Image height in pixels.
    pub height: usize,
}

impl Camera {
    /// Looking from `position` at `look_at`, `up` roughly upwards, vertical field of view
    /// `fov_deg`. Fails when the view direction is zero or parallel to `up`.
    pub fn new(
        position: DVec3,
        look_at: DVec3,
        up: DVec3,
        fov_deg: f64,
        width: usize,
        height: usize,
    ) -> Result<Camera, String> {
        let f = look_at - position;
        if f.length_squared() <= 0.0 {
            return Err("camera.look_at equals camera.position".into());
        }
        let forward = f.normalize();
        let r = forward.cross(up);
        if r.length_squared() < 1e-12 * up.length_squared().max(1e-300) {
            return Err("camera.up is parallel to the view direction (or zero)".into());
        }
        let right = r.normalize();
        Ok(Camera {
            origin: position,
            forward,
            right,
            up: right.cross(forward),
            tan_half: (fov_deg.to_radians() / 2.0).tan(),
            width,
            height,
        })
    }

    /// The ray through image point `(px, py)` (pixels, y down): origin and unit direction.
    pub fn ray(&self, px: f64, py: f64) -> (DVec3, DVec3) {
        let aspect = self.width as f64 / self.height as f64;
        let sx = (2.0 * px / self.width as f64 - 1.0) * self.tan_half * aspect;
        let sy = (1.0 - 2.0 * py / self.height as f64) * self.tan_half;
        let d = (self.forward + self.right * sx + self.up * sy).normalize();
        (self.origin, d)
    }
}
