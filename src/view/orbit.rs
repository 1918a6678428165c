//! The view's camera moves, pure: orbit about `look_at`, pan in the image plane, dolly towards `look_at`, and the camera as scene TOML.

use crate::scene::Camera;
use glam::{DQuat, DVec3};

/// Radians of turn per pixel dragged (a drag across a 640-pixel window turns about 180°).
const TURN_PER_PIXEL: f64 = std::f64::consts::PI / 640.0;

/// The camera turned about `look_at`: `dx` pixels to the right swings it left around the up axis,
/// `dy` pixels down tilts it up over the target, never past the up axis (its direction would
/// flip). The distance to `look_at`, the up vector and the focus distance stay.
pub fn orbit(camera: &Camera, dx: f64, dy: f64) -> Camera {
    let up = camera.up.normalize();
    let offset = camera.position - camera.look_at;
    let distance = offset.length();
    if distance.is_nan() || distance <= 0.0 {
        return camera.clone();
    }
    let yaw = DQuat::from_axis_angle(up, -dx * TURN_PER_PIXEL);
    let mut turned = yaw * offset;
    // Tilt about the camera's right axis, kept within 1° of the poles.
    let elevation = (turned.dot(up) / distance).clamp(-1.0, 1.0).asin();
    let limit = std::f64::consts::FRAC_PI_2 - 1f64.to_radians();
    let pitch = (elevation + dy * TURN_PER_PIXEL).clamp(-limit, limit) - elevation;
    if let Some(right) = turned.cross(up).try_normalize() {
        turned = DQuat::from_axis_angle(right, pitch) * turned;
    }
    Camera { position: camera.look_at + turned, ..camera.clone() }
}

/// The camera and its target moved together in the image plane by (`dx`, `dy`) pixels of a
/// window `height` pixels tall: a point at the target's distance follows the cursor.
pub fn pan(camera: &Camera, dx: f64, dy: f64, height: f64) -> Camera {
    let (right, up, _) = camera.basis();
    let distance = (camera.look_at - camera.position).length();
    let per_pixel = 2.0 * distance * (camera.fov.to_radians() / 2.0).tan() / height.max(1.0);
    // Dragging right moves the scene right: the camera moves left. `right` is forward × up,
    // which points to the image's left (Camera::basis), so the camera moves along +right.
    let shift = (dx * right + dy * up) * per_pixel;
    Camera { position: camera.position + shift, look_at: camera.look_at + shift, ..camera.clone() }
}

/// The camera moved towards `look_at` by `steps` wheel notches (negative: away), each a tenth
/// of the distance; it never reaches the target. The focus follows the target.
pub fn dolly(camera: &Camera, steps: f64) -> Camera {
    let offset = camera.position - camera.look_at;
    let scaled = offset * 0.9f64.powf(steps);
    if scaled.length() <= 1e-9 * (1.0 + camera.look_at.length()) || !scaled.is_finite() {
        return camera.clone();
    }
    let focus_distance = camera.focus_distance * scaled.length() / offset.length();
    Camera { position: camera.look_at + scaled, focus_distance, ..camera.clone() }
}

/// The camera as the scene file's `[camera]` table.
pub fn toml(camera: &Camera) -> String {
    let v = |p: DVec3| format!("[{}, {}, {}]", p.x, p.y, p.z);
    let mut text = format!(
        "[camera]\nposition = {}\nlook_at = {}\nup = {}\nfov = {}\n",
        v(camera.position),
        v(camera.look_at),
        v(camera.up),
        camera.fov
    );
    if camera.aperture > 0.0 {
        text.push_str(&format!("aperture = {}\nfocus_distance = {}\n", camera.aperture, camera.focus_distance));
    }
    text
}

#[cfg(test)]
mod tests {
    use super::*;

    fn camera() -> Camera {
        Camera::pinhole(DVec3::new(0.0, 1.0, -5.0), DVec3::new(0.0, 1.0, 0.0), DVec3::Y, 40.0)
    }

    #[test]
    fn orbit_keeps_the_distance_and_stops_short_of_the_pole() {
        let c = camera();
        let turned = orbit(&c, 320.0, 0.0);
        assert!((turned.position - c.look_at).length() - 5.0 < 1e-12);
        // Half a window to the right: a quarter turn about +y, from -z to +x or -x.
        assert!(turned.position.z.abs() < 1e-9 && (turned.position.x.abs() - 5.0).abs() < 1e-9, "{}", turned.position);
        let over = orbit(&c, 0.0, 1e4);
        let elevation = ((over.position - c.look_at).normalize().dot(DVec3::Y)).asin().to_degrees();
        assert!((elevation - 89.0).abs() < 1e-9, "{elevation}");
        assert!(((over.position - c.look_at).length() - 5.0).abs() < 1e-9);
    }

    #[test]
    fn pan_moves_camera_and_target_alike_and_dolly_approaches() {
        let c = camera();
        let p = pan(&c, 10.0, 0.0, 480.0);
        assert_eq!(p.position - c.position, p.look_at - c.look_at);
        assert!((p.position - c.position).y.abs() < 1e-12);
        let d = dolly(&c, 1.0);
        assert!(((d.position - d.look_at).length() - 4.5).abs() < 1e-12);
        assert!((d.focus_distance - 4.5).abs() < 1e-12);
        assert_eq!(dolly(&c, 1e6).position, c.position, "never onto the target");
    }

    #[test]
    fn the_printed_camera_parses_back() {
        let mut c = orbit(&camera(), 37.0, -12.0);
        c.aperture = 0.05;
        let text = format!(
            "{}[materials.m]\ntype = \"phong\"\n[[spheres]]\ncenter = [0.0, 1.0, 0.0]\nradius = 0.5\nmaterial = \"m\"\n",
            toml(&c)
        );
        let scene =
            crate::scene::parse(&text, "view.toml", &crate::scene::Assets::Embedded(&[])).unwrap_or_else(|e| panic!("{e}"));
        assert!((scene.camera.position - c.position).length() < 1e-12);
        assert_eq!((scene.camera.aperture, scene.camera.focus_distance), (c.aperture, c.focus_distance));
    }
}
