//! A deterministic software rasterizer for psi's previews.
//!
//! psi writes a picture of every frame next to its mesh (`preview/NNNN.exr`, `preview/NNNN.png`)
//! and a contact sheet of the whole sequence (`preview/sheet.png`). This crate makes those
//! pictures. It is small on purpose: a preview must be cheap enough to run in the per-frame
//! workers without holding up mesh export, and identical, byte for byte, on every run.
//!
//! # One camera per sequence
//!
//! A [`Camera`] is built once, from [`CameraSettings`] and a bounding box that the caller makes
//! the union of the bounds of every frame (in practice: of the inputs). It frames the box's
//! bounding sphere, so the whole box is in view whatever the azimuth and elevation, and every
//! frame of a sequence is seen from the same place: frames can be compared and played as an
//! animation. Conventions (world space, right-handed):
//!
//! - +y is up; the camera orbits the centre of the box.
//! - *azimuth* turns the camera about +y, measured from +z towards +x: at azimuth 0 and
//!   elevation 0 the camera sits on the +z side looking towards −z, with +x to the right of the
//!   image; at azimuth 90° it sits on the +x side.
//! - *elevation* lifts the camera above the horizon (towards +y); at 90° it looks straight down
//!   with −z at the top of the image. Any value works: the image's right axis is always
//!   `(cos az, 0, −sin az)`, so there is no singularity at the poles.
//! - pixels are square; row 0 is the top row; pixel `(x, y)` covers `[x, x+1] × [y, y+1]`, so
//!   the image centre is `(width/2, height/2)`.
//! - *depth* is the camera-space distance along the view axis (not the distance to the eye).
//!
//! # Rasterizing
//!
//! [`render`] draws a mesh with smooth shading into a [`Frame`] of linear, premultiplied RGBA
//! and depth, on one thread (the pipeline renders frames on its own worker threads). Coverage
//! and depth are sampled `s × s` times per pixel ([`Style::supersampling`], 2 by default) and
//! box-filtered down. The image is processed in bands of whole pixel rows, so that the
//! visibility buffer of one band stays in cache and is reused; faces are first binned by the
//! bands they touch (a counting sort, which keeps them in face order). Then, band by band:
//!
//! 1. *Visibility.* Vertices are projected and snapped to 1/256 of a sample; each triangle's
//!    bounding box is scanned with three integer edge functions stepped incrementally, with the
//!    top-left fill rule, so that triangles sharing an edge neither overlap nor leave cracks and
//!    the coverage is exact and reproducible. Each covered sample keeps the nearest triangle's
//!    index and an affine depth key (1/depth in perspective, −depth in orthographic); ties go
//!    to the earlier face.
//! 2. *Shading,* fused with the box filter. Only visible faces are shaded: once per pixel for
//!    each face that covers samples in it, at the centroid of those samples, weighted by their
//!    number (as multisampling does; the smooth shading varies little within a pixel, and an
//!    interior pixel costs one evaluation instead of `s²`). The perspective-correct
//!    interpolation of the vertex normals uses the same integer edge functions, exact.
//!
//! Normals are the area-weighted vertex normals of [`psi_mesh::TriMesh::vertex_normals`]. The
//! lights of a [`Style`] (a key, a fill, an ambient term) are fixed to the camera, so a turntable
//! is lit the same from every side. A triangle seen from behind (its corners clockwise on
//! screen) is shaded with its normal flipped and a distinct colour, so holes and flipped faces
//! show at a glance. The background is transparent.
//!
//! # Images
//!
//! [`to_srgb8`] turns a frame into straight-alpha sRGB RGBA8 for PNG; [`contact_sheet`] lays
//! such images out in a grid, each tile labelled with its `t` in a tiny built-in bitmap font,
//! and [`sheet_picks`] chooses evenly spaced frames for it. Encoding files (PNG, EXR, animated
//! previews) is psi-io's business.

#![deny(missing_docs)]

mod camera;
mod font;
mod raster;
mod sheet;
mod srgb;

pub use camera::{Camera, CameraSettings, Projection};
pub use glam::Vec3;
pub use raster::{Frame, Light, Style, render};
pub use sheet::{contact_sheet, format_t, sheet_picks};
pub use srgb::to_srgb8;

use psi_mesh::{DVec3, MeshError};

/// Why a camera could not be built or a frame not rendered.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RenderError {
    /// A camera or style setting is out of its range.
    #[error("invalid render setting `{name}` = {value}: expected {expected}")]
    InvalidSetting {
        /// Name of the setting, as a field of [`CameraSettings`] or [`Style`].
        name: &'static str,
        /// The value given (a vector setting reports its length).
        value: f64,
        /// The accepted range, in words.
        expected: &'static str,
    },
    /// The box to frame is not finite, is inverted, or is a single point.
    #[error(
        "cannot frame the bounds {min} to {max}: they must be finite, with min ≤ max, and not a single point"
    )]
    InvalidBounds {
        /// Lower corner as given.
        min: DVec3,
        /// Upper corner as given.
        max: DVec3,
    },
    /// The positions and faces do not form a valid mesh.
    #[error("cannot render the mesh: {0}")]
    Mesh(#[from] MeshError),
    /// More faces than a 32-bit triangle index can name.
    #[error("{0} faces are more than the renderer can index")]
    TooManyFaces(usize),
}
