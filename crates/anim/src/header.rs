//! What every animation file states before its first frame.

use psi_io::{Attributes, ErrorKind, IoError};
use psi_mesh::DVec3;
use std::path::Path;

/// Frames per second when a run does not say.
pub const DEFAULT_FPS: f64 = 24.0;

/// Which axis points up in the positions.
///
/// psi does not move vertices, so this only labels them: USD gets `upAxis`, glTF (whose +Y is
/// up by definition) a node rotation that turns +Z onto +Y when the data is Z-up. Point caches
/// carry no axis; their readers have an axis setting instead.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum UpAxis {
    /// +Y is up: the convention of OBJ and of the meshes psi's users bring (the default).
    #[default]
    Y,
    /// +Z is up.
    Z,
}

/// Texture coordinates as the mesh readers give them.
#[derive(Debug, Clone, PartialEq)]
pub enum Uvs {
    /// One `(u, v)` per vertex (PLY `s t`, `u v`, …).
    PerVertex(Vec<[f32; 2]>),
    /// A table of `(u, v)` entries and, per triangle, the entry of each corner (OBJ `vt`, with
    /// seams where one vertex has several entries).
    PerCorner {
        /// The entries.
        values: Vec<[f32; 2]>,
        /// Per triangle, the entry of each of its three corners.
        corners: Vec<[u32; 3]>,
    },
}

/// The part of an animation that is known before the first frame: connectivity, what the
/// reference model carries, and the time base.
///
/// Built with [`Header::new`] (defaults below), then [`Header::carry_attributes`] and the
/// public fields. Every writer checks it before it creates anything.
#[derive(Debug, Clone, PartialEq)]
pub struct Header {
    /// The run's name (the config's stem): the USD prim, the glTF node and the viewer's title.
    pub name: String,
    /// The reference model's positions, in input order: glTF's base mesh (its morph targets are
    /// differences from it). Its length is the vertex count of every frame.
    pub reference: Vec<DVec3>,
    /// The triangles psi solves on, in input vertex order (polygons are fan-triangulated by the
    /// readers).
    pub faces: Vec<[u32; 3]>,
    /// Texture coordinates, if the reference has them.
    pub uvs: Option<Uvs>,
    /// Vertex colours, linear RGB in 0 … 1, if the reference has them.
    pub colors: Option<Vec<[f32; 3]>>,
    /// Frames per second (default [`DEFAULT_FPS`]); frame `k` is at `k / fps` seconds.
    pub fps: f64,
    /// The frame number of frame 0 (default 0; studios often start at 1001): USD time codes
    /// and PC2's start frame.
    pub first_frame: i64,
    /// How many frames the writers will be given. Each writer checks that it got exactly this
    /// many before it puts a file in place.
    pub frame_count: usize,
    /// Which axis is up (default [`UpAxis::Y`]).
    pub up_axis: UpAxis,
    /// The length of one unit in meters (default 1). psi does not know the units of its
    /// inputs; 1 makes USD agree with glTF, whose unit is the meter.
    pub meters_per_unit: f64,
}

impl Header {
    /// A header with the defaults: no UVs or colours, 24 fps, first frame 0, +Y up, 1 m per unit.
    pub fn new(
        name: impl Into<String>,
        reference: Vec<DVec3>,
        faces: Vec<[u32; 3]>,
        frame_count: usize,
    ) -> Self {
        Self {
            name: name.into(),
            reference,
            faces,
            uvs: None,
            colors: None,
            fps: DEFAULT_FPS,
            first_frame: 0,
            frame_count,
            up_axis: UpAxis::Y,
            meters_per_unit: 1.0,
        }
    }

    /// Number of vertices of every frame.
    pub fn vertex_count(&self) -> usize {
        self.reference.len()
    }

    /// Takes the UVs and vertex colours of the reference model's attributes (as psi-io's readers
    /// give them); returns what a user should know about what was left out.
    ///
    /// UVs: OBJ `vt` corners become [`Uvs::PerCorner`] (only the first two components of each
    /// entry), PLY per-vertex UVs [`Uvs::PerVertex`]; OBJ UVs are left out when some triangle
    /// has none, since no format here can say "no UV" for one corner. Colours: OBJ `v x y z r g
    /// b` and PLY `red green blue`, read as sRGB and stored linear; alpha is dropped.
    pub fn carry_attributes(&mut self, attributes: &Attributes) -> Vec<String> {
        let mut notes = Vec::new();
        self.uvs = None;
        if let Some(tc) = &attributes.texcoords {
            let missing = tc.corners.iter().filter(|c| c.is_none()).count();
            if missing > 0 {
                notes.push(format!(
                    "UVs left out of the animation files: {missing} of {} triangles have none",
                    tc.corners.len()
                ));
            } else {
                let values = tc
                    .values
                    .chunks(tc.dim.max(1))
                    .map(|e| [e[0] as f32, e.get(1).copied().unwrap_or(0.0) as f32])
                    .collect();
                let corners = tc.corners.iter().flatten().copied().collect();
                self.uvs = Some(Uvs::PerCorner { values, corners });
            }
        } else if let Some(uv) = attributes.vertex_uvs() {
            self.uvs = Some(Uvs::PerVertex(
                uv.iter().map(|&[u, v]| [u as f32, v as f32]).collect(),
            ));
        }
        self.colors = if let Some(colors) = &attributes.vertex_colors {
            Some(
                colors
                    .iter()
                    .map(|c| c.map(|x| srgb_to_linear(x) as f32))
                    .collect(),
            )
        } else {
            attributes.vertex_colors_rgba8().map(|colors| {
                colors
                    .iter()
                    .map(|c| [0, 1, 2].map(|i| srgb_to_linear(f64::from(c[i]) / 255.0) as f32))
                    .collect()
            })
        };
        if attributes
            .vertex_property("alpha")
            .is_some_and(|_| self.colors.is_some())
        {
            notes.push("vertex alpha left out of the animation files (colours are RGB)".into());
        }
        notes
    }

    /// Checks that the header describes a mesh the formats can hold; errors name `path`.
    pub(crate) fn check(&self, path: &Path) -> Result<(), IoError> {
        let bad = |what: String| Err(IoError::new(path, ErrorKind::Mismatch, what));
        let n = self.reference.len();
        if n == 0 {
            return bad("the reference model has no vertex".into());
        }
        if i32::try_from(n).is_err() || i32::try_from(self.faces.len()).is_err() {
            return bad(format!(
                "{n} vertices and {} triangles do not fit the 32-bit counts of the animation formats",
                self.faces.len()
            ));
        }
        if let Some((v, p)) = self
            .reference
            .iter()
            .enumerate()
            .find(|(_, p)| !p.is_finite())
        {
            return bad(format!("reference vertex {v} is not finite: {p}"));
        }
        if let Some((f, tri)) = self
            .faces
            .iter()
            .enumerate()
            .find(|(_, t)| t.iter().any(|&i| i as usize >= n))
        {
            return bad(format!(
                "triangle {f} {tri:?} refers to a vertex past the last of {n}"
            ));
        }
        if self.frame_count == 0 || i32::try_from(self.frame_count).is_err() {
            return bad(format!(
                "{} frames: an animation needs 1 to {} frames",
                self.frame_count,
                i32::MAX
            ));
        }
        if !(self.fps.is_finite() && self.fps > 0.0) {
            return bad(format!(
                "{} frames per second is not a positive number",
                self.fps
            ));
        }
        if !(self.meters_per_unit.is_finite() && self.meters_per_unit > 0.0) {
            return bad(format!(
                "{} meters per unit is not a positive number",
                self.meters_per_unit
            ));
        }
        match &self.uvs {
            Some(Uvs::PerVertex(uv)) if uv.len() != n => {
                return bad(format!("{} per-vertex UVs for {n} vertices", uv.len()));
            }
            Some(Uvs::PerCorner { values, corners }) => {
                if corners.len() != self.faces.len() {
                    return bad(format!(
                        "UV corners for {} triangles, the mesh has {}",
                        corners.len(),
                        self.faces.len()
                    ));
                }
                if let Some(i) = corners
                    .iter()
                    .flatten()
                    .find(|&&i| i as usize >= values.len())
                {
                    return bad(format!(
                        "UV corner index {i} out of range ({} entries)",
                        values.len()
                    ));
                }
            }
            _ => {}
        }
        let uv_values = match &self.uvs {
            Some(Uvs::PerVertex(uv)) => uv.as_slice(),
            Some(Uvs::PerCorner { values, .. }) => values.as_slice(),
            None => &[],
        };
        if uv_values.iter().flatten().any(|x| !x.is_finite()) {
            return bad("a UV is not finite".into());
        }
        if let Some(colors) = &self.colors {
            if colors.len() != n {
                return bad(format!("{} vertex colours for {n} vertices", colors.len()));
            }
            if colors.iter().flatten().any(|x| !x.is_finite()) {
                return bad("a vertex colour is not finite".into());
            }
        }
        Ok(())
    }
}

/// The sRGB transfer function undone (IEC 61966-2-1).
fn srgb_to_linear(x: f64) -> f64 {
    let x = x.clamp(0.0, 1.0);
    if x <= 0.04045 {
        x / 12.92
    } else {
        ((x + 0.055) / 1.055).powf(2.4)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use psi_io::{Column, Property, TexCoords};

    fn triangle() -> Header {
        Header::new(
            "t",
            vec![DVec3::ZERO, DVec3::X, DVec3::Y],
            vec![[0, 1, 2]],
            2,
        )
    }

    #[test]
    fn obj_uvs_become_per_corner_and_ply_uvs_per_vertex() {
        let mut h = triangle();
        let obj = Attributes {
            texcoords: Some(TexCoords {
                dim: 3,
                values: vec![0.0, 0.5, 9.0, 1.0, 0.25, 9.0],
                corners: vec![Some([1, 0, 1])],
            }),
            ..Attributes::default()
        };
        assert!(h.carry_attributes(&obj).is_empty());
        assert_eq!(
            h.uvs,
            Some(Uvs::PerCorner {
                values: vec![[0.0, 0.5], [1.0, 0.25]],
                corners: vec![[1, 0, 1]],
            })
        );
        h.check(Path::new("x")).unwrap();

        let column = |v: &[f32]| Column::F32(v.to_vec());
        let ply = Attributes {
            vertex_properties: vec![
                Property {
                    name: "s".into(),
                    values: column(&[0.0, 1.0, 0.5]),
                },
                Property {
                    name: "t".into(),
                    values: column(&[0.0, 0.0, 1.0]),
                },
                Property {
                    name: "red".into(),
                    values: Column::U8(vec![255, 0, 188]),
                },
                Property {
                    name: "green".into(),
                    values: Column::U8(vec![0, 0, 188]),
                },
                Property {
                    name: "blue".into(),
                    values: Column::U8(vec![0, 255, 188]),
                },
            ],
            ..Attributes::default()
        };
        assert!(h.carry_attributes(&ply).is_empty());
        assert_eq!(
            h.uvs,
            Some(Uvs::PerVertex(vec![[0.0, 0.0], [1.0, 0.0], [0.5, 1.0]]))
        );
        let colors = h.colors.clone().unwrap();
        assert_eq!(colors[0], [1.0, 0.0, 0.0]);
        // sRGB 188 is about linear 0.5.
        assert!((colors[2][0] - 0.5).abs() < 0.01, "{:?}", colors[2]);
    }

    #[test]
    fn partial_obj_uvs_are_left_out_with_a_note() {
        let mut h = Header::new(
            "t",
            vec![DVec3::ZERO, DVec3::X, DVec3::Y, DVec3::Z],
            vec![[0, 1, 2], [0, 2, 3]],
            1,
        );
        let obj = Attributes {
            texcoords: Some(TexCoords {
                dim: 2,
                values: vec![0.0, 0.0],
                corners: vec![Some([0, 0, 0]), None],
            }),
            ..Attributes::default()
        };
        let notes = h.carry_attributes(&obj);
        assert_eq!(h.uvs, None);
        assert!(notes[0].contains("1 of 2 triangles"), "{notes:?}");
    }

    #[test]
    fn check_names_what_does_not_fit() {
        let path = Path::new("out/animation.pc2");
        let message = |h: &Header| h.check(path).unwrap_err().to_string();
        let mut h = triangle();
        h.faces.push([0, 1, 3]);
        assert!(message(&h).contains("triangle 1"), "{}", message(&h));
        let mut h = triangle();
        h.frame_count = 0;
        assert!(message(&h).contains("0 frames"));
        let mut h = triangle();
        h.fps = 0.0;
        assert!(message(&h).starts_with("out/animation.pc2: 0 frames per second"));
        let mut h = triangle();
        h.uvs = Some(Uvs::PerCorner {
            values: vec![[0.0, 0.0]],
            corners: vec![[0, 0, 1]],
        });
        assert!(message(&h).contains("UV corner index 1"));
        let mut h = triangle();
        h.colors = Some(vec![[0.0; 3]; 2]);
        assert!(message(&h).contains("2 vertex colours for 3 vertices"));
    }
}
