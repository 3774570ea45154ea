//! The camera: framing a box, orbit conventions, projection to pixels.

use psi_mesh::DVec3;

use crate::RenderError;

/// Largest accepted image side, in pixels.
const MAX_SIDE: u32 = 8192;

/// How the camera projects the scene onto the image.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Projection {
    /// A pinhole camera with the given vertical field of view, in degrees (strictly between 0
    /// and 180).
    Perspective {
        /// Vertical field of view, in degrees.
        fov_y_deg: f64,
    },
    /// Parallel projection along the view axis.
    Orthographic,
}

/// What a user chooses about the camera; [`Camera::try_new`] adds the box to frame.
///
/// Angles follow the crate's conventions: azimuth about +y from +z towards +x, elevation above
/// the horizon (see the crate documentation).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CameraSettings {
    /// Turn about +y, in degrees, measured from +z towards +x. Any finite value.
    pub azimuth_deg: f64,
    /// Height above the horizon, in degrees. Any finite value (90 looks straight down).
    pub elevation_deg: f64,
    /// Perspective or orthographic.
    pub projection: Projection,
    /// Margin around the framed bounding sphere, as a fraction of its radius (≥ 0).
    pub padding: f64,
    /// Image width in pixels (1 to 8192).
    pub width: u32,
    /// Image height in pixels (1 to 8192).
    pub height: u32,
}

impl Default for CameraSettings {
    /// A three-quarter view from the front right and a little above: azimuth 30°, elevation
    /// 20°, perspective with a 30° field of view, 5 % padding, 512 × 512.
    fn default() -> Self {
        Self {
            azimuth_deg: 30.0,
            elevation_deg: 20.0,
            projection: Projection::Perspective { fov_y_deg: 30.0 },
            padding: 0.05,
            width: 512,
            height: 512,
        }
    }
}

/// A camera framed on a box: where it is, where it looks, and how it maps points to pixels.
///
/// The whole box is in view (with the padding) for any azimuth and elevation: the camera frames
/// the box's bounding sphere, centred on the box's centre. In perspective the eye is as close as
/// the narrower of the two fields of view allows; in orthographic the eye is two padded radii
/// from the centre and the visible extent fits the padded sphere.
#[derive(Debug, Clone, PartialEq)]
pub struct Camera {
    eye: DVec3,
    right: DVec3,
    up: DVec3,
    forward: DVec3,
    perspective: bool,
    /// Pixels per unit of `x / depth` (perspective) or per world unit (orthographic).
    focal: f64,
    /// Perspective only: points nearer than this depth are not projected.
    near: f64,
    width: u32,
    height: u32,
}

impl Camera {
    /// Frames the box `bounds = (min, max)` with the given settings.
    ///
    /// Fails with [`RenderError::InvalidSetting`] for a size out of 1..=8192, a non-finite
    /// angle, a negative or non-finite padding or a field of view outside (0, 180), and with
    /// [`RenderError::InvalidBounds`] for a box that is not finite, is inverted, or is a point.
    pub fn try_new(settings: &CameraSettings, bounds: (DVec3, DVec3)) -> Result<Self, RenderError> {
        let invalid = |name, value: f64, expected| {
            Err(RenderError::InvalidSetting {
                name,
                value,
                expected,
            })
        };
        for (name, side) in [("width", settings.width), ("height", settings.height)] {
            if !(1..=MAX_SIDE).contains(&side) {
                return invalid(name, f64::from(side), "1 to 8192 pixels");
            }
        }
        for (name, angle) in [
            ("azimuth_deg", settings.azimuth_deg),
            ("elevation_deg", settings.elevation_deg),
        ] {
            if !angle.is_finite() {
                return invalid(name, angle, "a finite angle in degrees");
            }
        }
        if !(settings.padding.is_finite() && settings.padding >= 0.0) {
            return invalid("padding", settings.padding, "a finite fraction ≥ 0");
        }
        let (min, max) = bounds;
        let radius = 0.5 * (max - min).length();
        if !(min.is_finite() && max.is_finite() && min.cmple(max).all() && radius > 0.0) {
            return Err(RenderError::InvalidBounds { min, max });
        }
        let centre = 0.5 * (min + max);
        let radius = radius * (1.0 + settings.padding);

        let (sa, ca) = settings.azimuth_deg.to_radians().sin_cos();
        let (se, ce) = settings.elevation_deg.to_radians().sin_cos();
        let back = DVec3::new(sa * ce, se, ca * ce);
        let right = DVec3::new(ca, 0.0, -sa);
        let up = back.cross(right);
        let (w, h) = (f64::from(settings.width), f64::from(settings.height));

        let (distance, focal, near, perspective) = match settings.projection {
            Projection::Perspective { fov_y_deg } => {
                if !(fov_y_deg > 0.0 && fov_y_deg < 180.0) {
                    return invalid(
                        "fov_y_deg",
                        fov_y_deg,
                        "an angle strictly between 0 and 180",
                    );
                }
                let tan_y = (0.5 * fov_y_deg.to_radians()).tan();
                let tan_x = tan_y * w / h;
                let half_angle = tan_x.min(tan_y).atan();
                let distance = radius / half_angle.sin();
                (distance, 0.5 * h / tan_y, 0.01 * distance, true)
            }
            Projection::Orthographic => {
                let half_height = radius * (h / w).max(1.0);
                (
                    2.0 * radius,
                    0.5 * h / half_height,
                    f64::NEG_INFINITY,
                    false,
                )
            }
        };
        Ok(Self {
            eye: centre + distance * back,
            right,
            up,
            forward: -back,
            perspective,
            focal,
            near,
            width: settings.width,
            height: settings.height,
        })
    }

    /// Image width in pixels.
    pub fn width(&self) -> u32 {
        self.width
    }

    /// Image height in pixels.
    pub fn height(&self) -> u32 {
        self.height
    }

    /// Position of the eye (in orthographic: of the plane the depth is measured from).
    pub fn eye(&self) -> DVec3 {
        self.eye
    }

    /// Unit view direction, from the eye towards the centre of the framed box.
    pub fn forward(&self) -> DVec3 {
        self.forward
    }

    /// True for a perspective camera.
    pub fn is_perspective(&self) -> bool {
        self.perspective
    }

    /// A world direction in camera coordinates: x to the right of the image, y up, z towards the
    /// viewer (right-handed). Lights of a [`crate::Style`] are given in these coordinates.
    pub fn to_camera_direction(&self, d: DVec3) -> DVec3 {
        DVec3::new(d.dot(self.right), d.dot(self.up), -d.dot(self.forward))
    }

    /// Projects a world point to `(x, y, depth)`: pixel coordinates (x to the right, y down,
    /// `(0, 0)` the top-left corner of the image) and the camera-space depth along the view
    /// axis. `None` in perspective for a point nearer than the near plane (1 % of the eye's
    /// distance to the box's centre) or behind the eye.
    pub fn project(&self, p: DVec3) -> Option<DVec3> {
        let v = p - self.eye;
        let depth = v.dot(self.forward);
        let scale = if self.perspective {
            if depth < self.near {
                return None;
            }
            self.focal / depth
        } else {
            self.focal
        };
        Some(DVec3::new(
            0.5 * f64::from(self.width) + scale * v.dot(self.right),
            0.5 * f64::from(self.height) - scale * v.dot(self.up),
            depth,
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn settings(azimuth_deg: f64, elevation_deg: f64, projection: Projection) -> CameraSettings {
        CameraSettings {
            azimuth_deg,
            elevation_deg,
            projection,
            padding: 0.0,
            width: 320,
            height: 200,
        }
    }

    #[test]
    fn conventions_of_azimuth_and_elevation() {
        let b = (DVec3::splat(-1.0), DVec3::splat(1.0));
        let persp = Projection::Perspective { fov_y_deg: 40.0 };
        let front = Camera::try_new(&settings(0.0, 0.0, persp), b).unwrap();
        assert!((front.forward() - DVec3::NEG_Z).length() < 1e-15);
        assert!(front.eye().z > 1.0);
        // +x is to the right, +y up.
        let c = front.project(DVec3::ZERO).unwrap();
        assert!((c.x - 160.0).abs() < 1e-9 && (c.y - 100.0).abs() < 1e-9);
        assert!(front.project(DVec3::X).unwrap().x > c.x);
        assert!(front.project(DVec3::Y).unwrap().y < c.y);
        let side = Camera::try_new(&settings(90.0, 0.0, persp), b).unwrap();
        assert!((side.forward() - DVec3::NEG_X).length() < 1e-15);
        let top = Camera::try_new(&settings(0.0, 90.0, persp), b).unwrap();
        assert!((top.forward() - DVec3::NEG_Y).length() < 1e-15);
        // Looking down from the front, −z is at the top of the image.
        assert!(top.project(DVec3::NEG_Z).unwrap().y < top.project(DVec3::ZERO).unwrap().y);
        let d = front.to_camera_direction(DVec3::new(1.0, 2.0, 3.0));
        assert!((d - DVec3::new(1.0, 2.0, 3.0)).length() < 1e-15);
    }

    #[test]
    fn frames_the_whole_box_from_every_direction() {
        let (lo, hi) = (DVec3::new(-3.0, 0.5, 1.0), DVec3::new(2.0, 1.0, 4.0));
        let corners: Vec<DVec3> = (0..8)
            .map(|i| {
                DVec3::new(
                    if i & 1 == 0 { lo.x } else { hi.x },
                    if i & 2 == 0 { lo.y } else { hi.y },
                    if i & 4 == 0 { lo.z } else { hi.z },
                )
            })
            .collect();
        for projection in [
            Projection::Perspective { fov_y_deg: 25.0 },
            Projection::Perspective { fov_y_deg: 120.0 },
            Projection::Orthographic,
        ] {
            for az in (-180..=180).step_by(15) {
                for el in (-90..=90).step_by(15) {
                    let s = settings(f64::from(az), f64::from(el), projection);
                    let cam = Camera::try_new(&s, (lo, hi)).unwrap();
                    for &p in &corners {
                        let q = cam.project(p).unwrap();
                        assert!(q.z > 0.0, "{projection:?} {az} {el}");
                        assert!((-1e-9..=320.0 + 1e-9).contains(&q.x), "{q} {az} {el}");
                        assert!((-1e-9..=200.0 + 1e-9).contains(&q.y), "{q} {az} {el}");
                    }
                }
            }
        }
    }

    #[test]
    fn rejects_bad_settings_and_bounds() {
        let b = (DVec3::ZERO, DVec3::ONE);
        let mut s = CameraSettings {
            width: 0,
            ..CameraSettings::default()
        };
        assert!(matches!(
            Camera::try_new(&s, b),
            Err(RenderError::InvalidSetting { name: "width", .. })
        ));
        s.width = 64;
        s.projection = Projection::Perspective { fov_y_deg: 180.0 };
        assert!(matches!(
            Camera::try_new(&s, b),
            Err(RenderError::InvalidSetting {
                name: "fov_y_deg",
                ..
            })
        ));
        s.projection = Projection::Orthographic;
        s.padding = -0.1;
        assert!(Camera::try_new(&s, b).is_err());
        s.padding = 0.1;
        for bad in [
            (DVec3::ONE, DVec3::ONE),
            (DVec3::ONE, DVec3::ZERO),
            (DVec3::ZERO, DVec3::splat(f64::INFINITY)),
        ] {
            assert_eq!(
                Camera::try_new(&s, bad),
                Err(RenderError::InvalidBounds {
                    min: bad.0,
                    max: bad.1
                })
            );
        }
        // A flat box is fine.
        assert!(Camera::try_new(&s, (DVec3::ZERO, DVec3::new(1.0, 1.0, 0.0))).is_ok());
    }
}
