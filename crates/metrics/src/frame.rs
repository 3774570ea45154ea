//! The metrics of one frame, in one pass over the faces.

use glam::DVec3;
use psi_ops::FaceGeometry;

use crate::measure::{
    DistortionSum, Flips, Shape, TangentMap, Triangle, domain_area, vertex_centroid,
};

/// What [`Metrics::frame`] measures of one frame: one row of `metrics.csv`.
#[derive(Debug, Clone, PartialEq)]
pub struct FrameMetrics {
    /// Frame number.
    pub frame: usize,
    /// Time value of the frame.
    pub t: f64,
    /// Signed volume of the frame ([`crate::signed_volume`]).
    pub volume: f64,
    /// Surface area of the frame ([`crate::surface_area`]).
    pub area: f64,
    /// Signed volume of the vertex-wise linear blend at the same `t`.
    pub linear_volume: f64,
    /// Surface area of that linear blend.
    pub linear_area: f64,
    /// Area-weighted mean of [`crate::face_distortion`] over the domain faces
    /// ([`crate::distortion`]).
    pub distortion_mean: f64,
    /// Largest per-face distortion.
    pub distortion_max: f64,
    /// The distortion the interpolation adds: the largest amount by which a face's distortion
    /// exceeds the largest distortion that face has in the frame's keys ([`Sample::keys`]),
    /// 0 when no face exceeds it.
    pub distortion_added: f64,
    /// Faces whose normal points against the expected one ([`crate::flipped_faces`]).
    pub flipped: Flips,
    /// The solver's residual for this frame ([`psi_ops::SolveStats::residual`]; 0 for the linear
    /// method).
    pub residual: f64,
}

/// The normals a frame's faces should have, for counting flipped faces.
#[derive(Debug, Clone, Copy)]
pub enum Expected<'a> {
    /// The domain's face normals ([`FaceGeometry::normals`]): a plain check against the domain,
    /// for a frame that was not solved for a gradient field (the linear method).
    Domain,
    /// The normals the frame's target gradient field asks for, one per domain face, of any
    /// length: the direction of `G_T t1 × G_T t2` for a tangent basis with `t1 × t2 = n_T`
    /// (`psi_morph::Frame::normals`, which the interpolator computes with the field). A face
    /// whose expected normal is zero (an inactive domain face) is not counted.
    Normals(&'a [DVec3]),
}

/// One frame as the pipeline has it: the inputs of [`Metrics::frame`].
#[derive(Debug, Clone, Copy)]
pub struct Sample<'a> {
    /// Frame number.
    pub frame: usize,
    /// Time value.
    pub t: f64,
    /// The frame's vertex positions, in the domain's vertex order.
    pub positions: &'a [DVec3],
    /// The vertex-wise linear blend at the same `t`
    /// (`psi_morph::Interpolator::linear_positions`).
    pub linear: &'a [DVec3],
    /// The normals the faces should have.
    pub expected: Expected<'a>,
    /// The models the frame lies between, as their distortions face by face
    /// ([`crate::face_distortions`]): [`FrameMetrics::distortion_added`] is measured beyond the
    /// largest of them, face by face (beyond 0 when there are none).
    pub keys: &'a [&'a [f64]],
    /// An edit composed on top of the frame: the edited model's distortions face by face and
    /// the edit's weight; the weighted distortion of the edit is allowed on top of the keys'.
    pub edit: Option<(&'a [f64], f64)>,
    /// The solver's residual.
    pub residual: f64,
}

/// Faces that [`Metrics::frame`] takes at a time: a multiple of every vector width (the fastest
/// of 8 to 128 on the benchmark torus).
const CHUNK: usize = 16;

/// What [`Metrics`] keeps of [`CHUNK`] consecutive domain faces, by entry (`[i]` is face `i` of
/// the chunk), so that a loop over the faces of a chunk runs on vector registers.
#[derive(Debug, Clone)]
struct DomainChunk {
    /// Faces in the chunk: [`CHUNK`], fewer in the last one (the other entries are zero).
    len: usize,
    /// The faces' vertex indices.
    corners: [[u32; 3]; CHUNK],
    /// Domain areas; 0 for an inactive face.
    area: [f64; CHUNK],
    /// Domain unit normals, by coordinate (zero for an inactive face).
    normal: [[f64; CHUNK]; 3],
    /// [`TangentMap::alpha`], by entry (zero for an inactive face).
    alpha: [[f64; CHUNK]; 2],
    /// [`TangentMap::beta`], by entry.
    beta: [[f64; CHUNK]; 2],
}

/// The distortion the faces of chunk `k` (of `len` faces) may have, by entry: the largest in
/// any of the sample's keys, plus the weighted edit's (0 past the chunk's end).
#[inline(always)]
fn allowed(sample: &Sample<'_>, k: usize, len: usize) -> [f64; CHUNK] {
    let mut out = [0.0; CHUNK];
    let range = k * CHUNK..k * CHUNK + len;
    for key in sample.keys {
        if let Some(values) = key.get(range.clone()) {
            for (o, &d) in out.iter_mut().zip(values) {
                *o = f64::max(*o, d);
            }
        }
    }
    if let Some((values, weight)) = sample.edit
        && let Some(values) = values.get(range)
    {
        for (o, &d) in out.iter_mut().zip(values) {
            *o += weight.abs() * d;
        }
    }
    out
}

impl DomainChunk {
    /// The chunk of the domain faces `faces`, from face `first` of `geometry` on.
    fn new(geometry: &FaceGeometry, first: usize, faces: &[[u32; 3]]) -> Self {
        let mut chunk = Self {
            len: faces.len(),
            corners: [[0; 3]; CHUNK],
            area: [0.0; CHUNK],
            normal: [[0.0; CHUNK]; 3],
            alpha: [[0.0; CHUNK]; 2],
            beta: [[0.0; CHUNK]; 2],
        };
        for (i, &corners) in faces.iter().enumerate() {
            let f = first + i;
            let (n, map) = (geometry.normals()[f], TangentMap::new(geometry, f));
            chunk.corners[i] = corners;
            chunk.area[i] = geometry.areas()[f];
            for j in 0..3 {
                chunk.normal[j][i] = n[j];
            }
            for j in 0..2 {
                chunk.alpha[j][i] = map.alpha[j];
                chunk.beta[j][i] = map.beta[j];
            }
        }
        chunk
    }

    /// The domain normal of face `i`.
    #[inline(always)]
    fn normal(&self, i: usize) -> DVec3 {
        DVec3::new(self.normal[0][i], self.normal[1][i], self.normal[2][i])
    }

    /// The tangent map of face `i`.
    #[inline(always)]
    fn map(&self, i: usize) -> TangentMap {
        TangentMap {
            alpha: [self.alpha[0][i], self.alpha[1][i]],
            beta: [self.beta[0][i], self.beta[1][i]],
        }
    }
}

/// The metrics of a morph on one domain mesh: built once per domain from its geometry (what
/// every frame needs of each face: corners, area, normal, and the Jacobian on the face's
/// tangent plane as four constants on the frame's edges), it measures frames with
/// [`Metrics::frame`] (`&self`, from any number of threads).
#[derive(Debug, Clone)]
pub struct Metrics {
    chunks: Vec<DomainChunk>,
    /// Number of faces.
    faces: usize,
    /// [`domain_area`], the weight of the mean distortion.
    area: f64,
}

impl Metrics {
    /// Metrics on the domain whose per-face geometry is `geometry` and whose faces are `faces`
    /// (shared by every model).
    ///
    /// # Panics
    /// If `faces` and `geometry` differ in length.
    pub fn new(geometry: &FaceGeometry, faces: &[[u32; 3]]) -> Self {
        assert_eq!(faces.len(), geometry.face_count(), "one face per face");
        Self {
            chunks: faces
                .chunks(CHUNK)
                .enumerate()
                .map(|(k, faces)| DomainChunk::new(geometry, k * CHUNK, faces))
                .collect(),
            faces: faces.len(),
            area: domain_area(geometry),
        }
    }

    /// Measures one frame: volume and area of the frame and of its linear blend, distortion
    /// against the domain, flipped faces against the expected normals.
    ///
    /// The numbers are exactly those of [`crate::signed_volume`], [`crate::surface_area`],
    /// [`crate::distortion`] and [`crate::flipped_faces`] (with the normals [`Expected`]
    /// names), added up in the same face order, but in one pass over the
    /// faces. It runs with the widest SIMD the processor has (AVX-512 or AVX2 on x86-64,
    /// through `pulp`); every operation is the same per lane and none is fused, so the
    /// bits do not depend on the vector width.
    ///
    /// # Panics
    /// If the expected normals or a key's distortions are not one per face, or a face index is
    /// out of range for the positions.
    pub fn frame(&self, sample: &Sample<'_>) -> FrameMetrics {
        for key in sample.keys.iter().chain(sample.edit.as_ref().map(|e| &e.0)) {
            assert_eq!(key.len(), self.faces, "one key distortion per face");
        }
        let arch = pulp::Arch::new();
        match sample.expected {
            Expected::Domain => arch.dispatch(Measure {
                metrics: self,
                sample,
                expected: DomainNormals,
            }),
            Expected::Normals(normals) => {
                assert_eq!(normals.len(), self.faces, "one expected normal per face");
                arch.dispatch(Measure {
                    metrics: self,
                    sample,
                    expected: GivenNormals::new(normals),
                })
            }
        }
    }

    /// [`Metrics::frame`] with the expected normals from `expected`.
    ///
    /// A chunk of faces goes in three loops: the corners are copied from the positions, by
    /// coordinate; everything per face is computed, entry by entry, in a loop without branches
    /// that runs on vector registers, square roots and divisions included (four faces at a time
    /// with AVX2, eight with AVX-512, where a loop of whole faces would wait for each face's square roots); the
    /// results are added up in face order, so the sums are those of the public functions.
    #[inline(always)]
    fn measure<E: ExpectedNormals>(&self, sample: &Sample<'_>, expected: E) -> FrameMetrics {
        let (apex, linear_apex) = (
            vertex_centroid(sample.positions),
            vertex_centroid(sample.linear),
        );
        let (mut shape, mut linear) = (Shape::default(), Shape::default());
        let mut distortion = DistortionSum::default();
        let mut added = 0.0f64;
        let mut flipped = Flips::default();
        let mut lanes = Lanes::default();
        // Both embeddings cut to one length: one bounds check per corner for the two.
        let n = sample.positions.len().min(sample.linear.len());
        let (positions, blend) = (&sample.positions[..n], &sample.linear[..n]);
        for (k, chunk) in self.chunks.iter().enumerate() {
            for (i, &corners) in chunk.corners[..chunk.len].iter().enumerate() {
                lanes.frame.set(i, positions, corners);
                lanes.linear.set(i, blend, corners);
            }
            let field = expected.chunk(k);
            let allowed = allowed(sample, k, chunk.len);
            let out = &mut lanes.out;
            for i in 0..CHUNK {
                let tri = Triangle::of(lanes.frame.corners(i));
                let blend = Triangle::of(lanes.linear.corners(i));
                out.twice_area[i] = tri.twice_area();
                out.linear_twice_area[i] = blend.twice_area();
                out.six_cone[i] = tri.six_cone(apex);
                out.linear_six_cone[i] = blend.six_cone(linear_apex);
                // An inactive face has no distortion (and adds 0 with its area 0).
                let d = chunk.map(i).distortion(&tri);
                out.distortion[i] = if chunk.area[i] > 0.0 { d } else { 0.0 };
                out.added[i] = out.distortion[i] - allowed[i];
                out.facing[i] = E::facing(field, i, &tri, chunk.normal(i));
            }
            for i in 0..chunk.len {
                shape.add(out.twice_area[i], out.six_cone[i]);
                linear.add(out.linear_twice_area[i], out.linear_six_cone[i]);
                distortion.add(out.distortion[i], chunk.area[i]);
                added = added.max(out.added[i]);
            }
            for i in 0..chunk.len {
                flipped.record(k * CHUNK + i, out.facing[i]);
            }
        }
        let d = distortion.finish(self.area);
        FrameMetrics {
            frame: sample.frame,
            t: sample.t,
            volume: shape.volume(),
            area: shape.area(),
            linear_volume: linear.volume(),
            linear_area: linear.area(),
            distortion_mean: d.mean,
            distortion_max: d.max,
            distortion_added: added,
            flipped,
            residual: sample.residual,
        }
    }
}

/// [`Metrics::measure`] as a [`pulp::WithSimd`] operation: pulp calls it from a function
/// compiled for the processor's SIMD level, and since it and everything it calls per face are
/// `#[inline(always)]`, they are compiled for that level too.
struct Measure<'a, E> {
    metrics: &'a Metrics,
    sample: &'a Sample<'a>,
    expected: E,
}

impl<E: ExpectedNormals> pulp::WithSimd for Measure<'_, E> {
    type Output = FrameMetrics;

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _: S) -> FrameMetrics {
        self.metrics.measure(self.sample, self.expected)
    }
}

/// Where [`Metrics::measure`] gets the expected normals from, a chunk at a time.
trait ExpectedNormals {
    /// What a chunk needs.
    type Chunk<'c>: Copy
    where
        Self: 'c;

    /// What chunk `k` needs.
    fn chunk(&self, k: usize) -> Self::Chunk<'_>;

    /// [`Triangle::facing`] of entry `i` of a chunk, embedded as `face`, to its expected
    /// normal; `n` is its domain normal.
    fn facing(chunk: Self::Chunk<'_>, i: usize, face: &Triangle, n: DVec3) -> f64;
}

/// [`Expected::Domain`].
struct DomainNormals;

impl ExpectedNormals for DomainNormals {
    type Chunk<'c> = ();

    #[inline(always)]
    fn chunk(&self, _: usize) {}

    #[inline(always)]
    fn facing((): (), _: usize, face: &Triangle, n: DVec3) -> f64 {
        face.facing(n)
    }
}

/// [`Expected::Normals`], read where they are; the last chunk's, if it is not full, from a copy
/// padded with zeros.
struct GivenNormals<'a> {
    normals: &'a [DVec3],
    tail: [DVec3; CHUNK],
}

impl<'a> GivenNormals<'a> {
    fn new(normals: &'a [DVec3]) -> Self {
        let full = normals.len() / CHUNK * CHUNK;
        let mut tail = [DVec3::ZERO; CHUNK];
        tail[..normals.len() - full].copy_from_slice(&normals[full..]);
        Self { normals, tail }
    }
}

impl ExpectedNormals for GivenNormals<'_> {
    type Chunk<'c>
        = &'c [DVec3; CHUNK]
    where
        Self: 'c;

    #[inline(always)]
    fn chunk(&self, k: usize) -> &[DVec3; CHUNK] {
        self.normals
            .get(k * CHUNK..(k + 1) * CHUNK)
            .map_or(&self.tail, |chunk| chunk.try_into().expect("CHUNK normals"))
    }

    #[inline(always)]
    fn facing(normals: &[DVec3; CHUNK], i: usize, face: &Triangle, _: DVec3) -> f64 {
        face.facing(normals[i])
    }
}

/// The corners of a chunk of faces of one embedding, by corner and coordinate.
struct Corners([[[f64; CHUNK]; 3]; 3]);

impl Corners {
    /// Takes the corners of entry `i`, the face `corners` of `positions`.
    #[inline(always)]
    fn set(&mut self, i: usize, positions: &[DVec3], corners: [u32; 3]) {
        for (c, &v) in corners.iter().enumerate() {
            let x = positions[v as usize];
            for j in 0..3 {
                self.0[c][j][i] = x[j];
            }
        }
    }

    /// The corners of entry `i`.
    #[inline(always)]
    fn corners(&self, i: usize) -> [DVec3; 3] {
        let corner = |[x, y, z]: &[[f64; CHUNK]; 3]| DVec3::new(x[i], y[i], z[i]);
        [corner(&self.0[0]), corner(&self.0[1]), corner(&self.0[2])]
    }
}

/// What [`Metrics::measure`] computes of the faces of a chunk, by entry.
struct Out {
    twice_area: [f64; CHUNK],
    linear_twice_area: [f64; CHUNK],
    six_cone: [f64; CHUNK],
    linear_six_cone: [f64; CHUNK],
    distortion: [f64; CHUNK],
    added: [f64; CHUNK],
    facing: [f64; CHUNK],
}

/// The working space of [`Metrics::measure`] for a chunk (entries past the last face of the last
/// chunk hold the previous chunk's numbers, computed and ignored).
struct Lanes {
    frame: Corners,
    linear: Corners,
    out: Out,
}

impl Default for Lanes {
    fn default() -> Self {
        let zero = [0.0; CHUNK];
        Self {
            frame: Corners([[zero; 3]; 3]),
            linear: Corners([[zero; 3]; 3]),
            out: Out {
                twice_area: zero,
                linear_twice_area: zero,
                six_cone: zero,
                linear_six_cone: zero,
                distortion: zero,
                added: zero,
                facing: zero,
            },
        }
    }
}
