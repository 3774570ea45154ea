//! The metrics of frames, in one pass over the faces: of one frame, or of a panel of frames
//! side by side as the solver has them.

use glam::DVec3;
use psi_ops::{FRAMES_PER_PANEL, FaceGeometry, Lanes};

use crate::measure::{
    DistortionSum, Flips, Shape, TangentMap, Triangle, domain_area, gram_distortion,
    vertex_centroid,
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
    /// exceeds the largest distortion that face has in the frame's keys ([`FrameInfo::keys`]),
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

/// What a frame's row says besides what is measured of its embedding.
#[derive(Debug, Clone, Copy)]
pub struct FrameInfo<'a> {
    /// Frame number.
    pub frame: usize,
    /// Time value.
    pub t: f64,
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

/// One frame, one position per vertex: the input of [`Metrics::frame`].
#[derive(Debug, Clone, Copy)]
pub struct Sample<'a> {
    /// Frame number, time, keys, edit and residual.
    pub info: FrameInfo<'a>,
    /// The frame's vertex positions, in the domain's vertex order.
    pub positions: &'a [DVec3],
    /// The vertex-wise linear blend at the same `t`
    /// (`psi_morph::Interpolator::linear_positions`).
    pub linear: &'a [DVec3],
    /// The normals the faces should have.
    pub expected: Expected<'a>,
}

/// Frames side by side, as `psi_morph` solves them ([`psi_ops::Lanes`]: lane `l` of every entry
/// is frame `l`): the input of [`Metrics::panel`].
#[derive(Debug, Clone, Copy)]
pub struct Panel<'a> {
    /// The frames' vertex positions, one entry per vertex.
    pub positions: &'a [Lanes],
    /// Their vertex-wise linear blends, one entry per vertex.
    pub linear: &'a [Lanes],
    /// The normals their target fields ask for ([`Expected::Normals`]), one entry per face.
    pub normals: &'a [Lanes],
    /// The vertex centroids of the positions and of the linear blends, lane by lane: the sum of
    /// the vertex positions in vertex order, from zero, divided by their number (the apex of
    /// the cones [`crate::signed_volume`] adds up; `psi_morph::PanelView::centroids`).
    pub centroids: [Lanes; 2],
    /// What each frame's row says besides, lane by lane: at most [`FRAMES_PER_PANEL`]; the
    /// lanes past the last are ignored.
    pub frames: &'a [FrameInfo<'a>],
}

/// Lanes of the per-face pass: the faces of a chunk of one frame ([`Metrics::frame`]) or one
/// face of the frames of a panel ([`Metrics::panel`]).
const W: usize = FRAMES_PER_PANEL;

/// One value per lane.
type L = [f64; W];

/// What [`Metrics`] keeps of [`W`] consecutive domain faces, by entry (`[i]` is face `i` of
/// the chunk), so that a loop over the faces of a chunk runs on vector registers.
#[derive(Debug, Clone)]
struct DomainChunk {
    /// Faces in the chunk: [`W`], fewer in the last one (the other entries are zero).
    len: usize,
    /// The faces' vertex indices.
    corners: [[u32; 3]; W],
    /// Domain areas; 0 for an inactive face.
    area: L,
    /// Domain unit normals, by coordinate (zero for an inactive face).
    normal: [L; 3],
    /// [`TangentMap::alpha`], by entry (zero for an inactive face).
    alpha: [L; 2],
    /// [`TangentMap::beta`], by entry.
    beta: [L; 2],
}

/// The distortion face `f` may have in a frame: the largest in any of its keys, plus the
/// weighted edit's.
#[inline(always)]
fn allowed(info: &FrameInfo<'_>, f: usize) -> f64 {
    let mut out = 0.0f64;
    for key in info.keys {
        out = out.max(key[f]);
    }
    if let Some((values, weight)) = info.edit {
        out += weight.abs() * values[f];
    }
    out
}

impl DomainChunk {
    /// The chunk of the domain faces `faces`, from face `first` of `geometry` on.
    fn new(geometry: &FaceGeometry, first: usize, faces: &[[u32; 3]]) -> Self {
        let mut chunk = Self {
            len: faces.len(),
            corners: [[0; 3]; W],
            area: [0.0; W],
            normal: [[0.0; W]; 3],
            alpha: [[0.0; W]; 2],
            beta: [[0.0; W]; 2],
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

/// Entries measured together: the faces of [`W`] chunks of one frame, or the frames of the
/// [`W`] faces of one chunk. Each entry's terms go in two steps over the whole block, so that the
/// square roots and divisions of different entries overlap instead of each waiting for the
/// last.
const BLOCK: usize = W * W;

/// The terms of a block's entries, by entry: what the sums of a row take of one face of a
/// frame.
struct Block {
    twice_area: [f64; BLOCK],
    linear_twice_area: [f64; BLOCK],
    six_cone: [f64; BLOCK],
    linear_six_cone: [f64; BLOCK],
    facing: [f64; BLOCK],
    /// [`TangentMap::gram`] of the frame's face.
    gram: [[f64; BLOCK]; 3],
    /// [`TangentMap::det`] of the domain face.
    det: [f64; BLOCK],
    /// The domain face's area.
    area: [f64; BLOCK],
    /// The distortion the face may have in the frame.
    allowed: [f64; BLOCK],
    /// [`crate::face_distortion`] of the frame's face, 0 on an inactive domain face.
    distortion: [f64; BLOCK],
    /// How far the distortion exceeds the allowed one.
    added: [f64; BLOCK],
}

impl Default for Block {
    fn default() -> Self {
        let zero = [0.0; BLOCK];
        Self {
            twice_area: zero,
            linear_twice_area: zero,
            six_cone: zero,
            linear_six_cone: zero,
            facing: zero,
            gram: [zero; 3],
            det: zero,
            area: zero,
            allowed: zero,
            distortion: zero,
            added: zero,
        }
    }
}

impl Block {
    /// The first step of entry `e`, the face `frame` of the frame and `linear` of its linear
    /// blend, with the cones from `apexes` (the frame's and the blend's), the domain face's
    /// tangent map and area, the distortion the face may have and the normal it should have:
    /// everything before a square root. Without branches, so that a loop of it over entries
    /// runs on vector registers.
    #[inline(always)]
    fn first(
        &mut self,
        e: usize,
        (frame, linear): ([DVec3; 3], [DVec3; 3]),
        apexes: [DVec3; 2],
        (map, area, allowed): (TangentMap, f64, f64),
        expected: DVec3,
    ) {
        // The same entry for every `e < BLOCK`; it tells the compiler that every store below
        // is in range, so the callers' loops run without bounds checks, on vector registers.
        let e = e % BLOCK;
        let tri = Triangle::of(frame);
        let blend = Triangle::of(linear);
        self.twice_area[e] = tri.twice_area_squared();
        self.linear_twice_area[e] = blend.twice_area_squared();
        self.six_cone[e] = tri.six_cone(apexes[0]);
        self.linear_six_cone[e] = blend.six_cone(apexes[1]);
        self.facing[e] = tri.facing(expected);
        let [a, b, c] = map.gram(&tri);
        (self.gram[0][e], self.gram[1][e], self.gram[2][e]) = (a, b, c);
        self.det[e] = map.det();
        self.area[e] = area;
        self.allowed[e] = allowed;
    }

    /// The second step of every entry: the areas' square roots ([`Triangle::twice_area`]) and
    /// the distortion ([`TangentMap::distortion`], 0 on an inactive domain face, of area 0).
    #[inline(always)]
    fn second(&mut self) {
        for e in 0..BLOCK {
            let twice = self.twice_area[e].sqrt();
            self.twice_area[e] = twice;
            self.linear_twice_area[e] = self.linear_twice_area[e].sqrt();
            let gram = [self.gram[0][e], self.gram[1][e], self.gram[2][e]];
            let d = gram_distortion(gram, self.det[e] * twice);
            self.distortion[e] = if self.area[e] > 0.0 { d } else { 0.0 };
            self.added[e] = self.distortion[e] - self.allowed[e];
        }
    }
}

/// The running sums of the rows of `K` frames, lane by lane, added in face order: one frame
/// ([`Metrics::frame`], `K = 1`) or the frames of a panel ([`Metrics::panel`], `K = W`).
struct RowSums<const K: usize> {
    twice_area: [f64; K],
    six_volume: [f64; K],
    linear_twice_area: [f64; K],
    linear_six_volume: [f64; K],
    weighted: [f64; K],
    max: [f64; K],
    added: [f64; K],
    flipped: [Flips; K],
}

impl<const K: usize> RowSums<K> {
    fn new() -> Self {
        let zero = [0.0; K];
        Self {
            twice_area: zero,
            six_volume: zero,
            linear_twice_area: zero,
            linear_six_volume: zero,
            weighted: zero,
            max: zero,
            added: zero,
            flipped: std::array::from_fn(|_| Flips::default()),
        }
    }

    /// Adds face `f`, whose terms in lane `l` are entry `e + l` of `block`: [`Shape::add`],
    /// [`DistortionSum::add`] and [`Flips::record`] lane by lane, their fields kept by lane so
    /// that the adds run on vector registers (an inactive face adds no distortion: its terms are
    /// 0 with its area 0).
    #[inline(always)]
    fn add(&mut self, f: usize, block: &Block, e: usize) {
        let lanes = e..e + K;
        let at = |values: &[f64; BLOCK]| -> [f64; K] {
            values[lanes.clone()].try_into().expect("K entries")
        };
        let (twice, cone) = (at(&block.twice_area), at(&block.six_cone));
        let (linear_twice, linear_cone) =
            (at(&block.linear_twice_area), at(&block.linear_six_cone));
        let (d, area, added) = (at(&block.distortion), at(&block.area), at(&block.added));
        for l in 0..K {
            self.twice_area[l] += twice[l];
            self.six_volume[l] += cone[l];
            self.linear_twice_area[l] += linear_twice[l];
            self.linear_six_volume[l] += linear_cone[l];
            self.weighted[l] += area[l] * d[l];
            self.max[l] = self.max[l].max(d[l]);
            self.added[l] = self.added[l].max(added[l]);
        }
        let facing = at(&block.facing);
        if facing.iter().any(|&x| x < 0.0) {
            for (flipped, facing) in self.flipped.iter_mut().zip(facing) {
                flipped.record(f, facing);
            }
        }
    }

    /// The rows of frames `infos` (lane by lane), on a domain of area `area`.
    fn finish(self, infos: &[FrameInfo<'_>], area: f64) -> Vec<FrameMetrics> {
        let flipped = self.flipped;
        infos
            .iter()
            .zip(flipped)
            .enumerate()
            .map(|(l, (info, flipped))| {
                let shape = Shape {
                    twice_area: self.twice_area[l],
                    six_volume: self.six_volume[l],
                };
                let linear = Shape {
                    twice_area: self.linear_twice_area[l],
                    six_volume: self.linear_six_volume[l],
                };
                let d = DistortionSum {
                    weighted: self.weighted[l],
                    max: self.max[l],
                }
                .finish(area);
                FrameMetrics {
                    frame: info.frame,
                    t: info.t,
                    volume: shape.volume(),
                    area: shape.area(),
                    linear_volume: linear.volume(),
                    linear_area: linear.area(),
                    distortion_mean: d.mean,
                    distortion_max: d.max,
                    distortion_added: self.added[l],
                    flipped,
                    residual: info.residual,
                }
            })
            .collect()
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
                .chunks(W)
                .enumerate()
                .map(|(k, faces)| DomainChunk::new(geometry, k * W, faces))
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
    /// names), added up in the same face order, but in one pass over the faces. It runs with
    /// the widest SIMD the processor has (AVX-512 or AVX2 on x86-64, through `pulp`); every
    /// operation is the same per lane and none is fused, so the bits do not depend on the
    /// vector width.
    ///
    /// # Panics
    /// If the expected normals or a key's distortions are not one per face, or a face index is
    /// out of range for the positions.
    pub fn frame(&self, sample: &Sample<'_>) -> FrameMetrics {
        self.check_keys(std::slice::from_ref(&sample.info));
        if let Expected::Normals(normals) = sample.expected {
            assert_eq!(normals.len(), self.faces, "one expected normal per face");
        }
        pulp::Arch::new().dispatch(MeasureFrame {
            metrics: self,
            sample,
        })
    }

    /// Measures the frames of a panel, side by side: one row per frame of
    /// [`Panel::frames`], each the same bits as [`Metrics::frame`] gives that frame alone
    /// with [`Expected::Normals`] (the same terms, added up in the same face order, lane by
    /// lane). Reading a face's corners once for every frame of the panel, it costs about
    /// what [`Metrics::frame`] costs for one frame.
    ///
    /// # Panics
    /// If the panel has more than [`FRAMES_PER_PANEL`] frames, the normals or a key's
    /// distortions are not one per face, or a face index is out of range for the positions.
    pub fn panel(&self, panel: &Panel<'_>) -> Vec<FrameMetrics> {
        assert!(panel.frames.len() <= W, "at most {W} frames in a panel");
        assert_eq!(
            panel.normals.len(),
            self.faces,
            "one expected normal per face"
        );
        self.check_keys(panel.frames);
        pulp::Arch::new().dispatch(MeasurePanel {
            metrics: self,
            panel,
        })
    }

    fn check_keys(&self, frames: &[FrameInfo<'_>]) {
        for info in frames {
            for key in info.keys.iter().chain(info.edit.as_ref().map(|e| &e.0)) {
                assert_eq!(key.len(), self.faces, "one key distortion per face");
            }
        }
    }

    /// [`Metrics::frame`]: the faces go [`W`] chunks at a time, one face per entry
    /// of a [`Block`]. A chunk is gathered by coordinate (its corners from the positions, its
    /// expected normals), its faces' steps are computed in loops that run on vector registers
    /// (four faces at a time with AVX2, eight with AVX-512), and they are added up in face
    /// order.
    #[inline(always)]
    fn measure_frame(&self, sample: &Sample<'_>) -> FrameMetrics {
        let apexes = [
            vertex_centroid(sample.positions),
            vertex_centroid(sample.linear),
        ];
        // Both embeddings cut to one length: one bounds check per corner for the two.
        let n = sample.positions.len().min(sample.linear.len());
        let (positions, blend) = (&sample.positions[..n], &sample.linear[..n]);
        let mut sums = RowSums::<1>::new();
        let (mut frame, mut linear) = (Corners::default(), Corners::default());
        let mut expected = [[0.0; W]; 3];
        let mut block = Block::default();
        for (b, chunks) in self.chunks.chunks(W).enumerate() {
            for (c, chunk) in chunks.iter().enumerate() {
                let first = (b * W + c) * W;
                for (i, &corners) in chunk.corners[..chunk.len].iter().enumerate() {
                    frame.set(i, positions, corners);
                    linear.set(i, blend, corners);
                    let n = match sample.expected {
                        Expected::Domain => chunk.normal(i),
                        Expected::Normals(normals) => normals[first + i],
                    };
                    for (j, e) in expected.iter_mut().enumerate() {
                        e[i] = n[j];
                    }
                }
                let mut allowance = [0.0; W];
                for (i, a) in allowance[..chunk.len].iter_mut().enumerate() {
                    *a = allowed(&sample.info, first + i);
                }
                for i in 0..W {
                    let normal = DVec3::new(expected[0][i], expected[1][i], expected[2][i]);
                    let face = (chunk.map(i), chunk.area[i], allowance[i]);
                    let corners = (frame.corners(i), linear.corners(i));
                    block.first(c * W + i, corners, apexes, face, normal);
                }
            }
            block.second();
            for (c, chunk) in chunks.iter().enumerate() {
                for i in 0..chunk.len {
                    sums.add((b * W + c) * W + i, &block, c * W + i);
                }
            }
        }
        let mut rows = sums.finish(std::slice::from_ref(&sample.info), self.area);
        rows.remove(0)
    }

    /// [`Metrics::panel`]: the faces go a chunk at a time, a [`Block`] of one frame per entry.
    /// A face's corners are read in place (each a [`Lanes`] of every frame), the first steps
    /// computed in a loop over the lanes that runs on vector registers, then the block's second
    /// steps, and each frame's sums take their lane, face by face.
    #[inline(always)]
    fn measure_panel(&self, panel: &Panel<'_>) -> Vec<FrameMetrics> {
        let apexes = panel.centroids;
        let n = panel.positions.len().min(panel.linear.len());
        let (positions, blend) = (&panel.positions[..n], &panel.linear[..n]);
        let frames = panel.frames;
        let mut sums = RowSums::<W>::new();
        // Frames reading the same keys and edit (a panel within one pair, most often) need the
        // allowance once per face.
        let shared = frames.windows(2).all(|w| same_allowance(&w[0], &w[1]));
        let mut block = Block::default();
        for (k, chunk) in self.chunks.iter().enumerate() {
            for (i, &tri) in chunk.corners[..chunk.len].iter().enumerate() {
                let f = k * W + i;
                let (a, b, c) = (tri[0] as usize, tri[1] as usize, tri[2] as usize);
                let corners = [&positions[a], &positions[b], &positions[c]];
                let blends = [&blend[a], &blend[b], &blend[c]];
                let normal = &panel.normals[f];
                let mut allowance = [0.0; W];
                match frames.first() {
                    Some(info) if shared => allowance = [allowed(info, f); W],
                    _ => {
                        for (a, info) in allowance.iter_mut().zip(frames) {
                            *a = allowed(info, f);
                        }
                    }
                }
                let map = chunk.map(i);
                for l in 0..W {
                    let at = |x: &Lanes| DVec3::new(x[0][l], x[1][l], x[2][l]);
                    // Explicit arrays: `<[_; 3]>::map` may be left out of line, without the
                    // SIMD level this is compiled for.
                    let faces = (
                        [at(corners[0]), at(corners[1]), at(corners[2])],
                        [at(blends[0]), at(blends[1]), at(blends[2])],
                    );
                    let apexes = [at(&apexes[0]), at(&apexes[1])];
                    let face = (map, chunk.area[i], allowance[l]);
                    block.first(i * W + l, faces, apexes, face, at(normal));
                }
            }
            block.second();
            for i in 0..chunk.len {
                sums.add(k * W + i, &block, i * W);
            }
        }
        sums.finish(frames, self.area)
    }
}

/// Whether two frames may have the same distortion on every face: the same keys and edit.
fn same_allowance(a: &FrameInfo<'_>, b: &FrameInfo<'_>) -> bool {
    let same = |x: &[f64], y: &[f64]| std::ptr::eq(x, y);
    a.keys.len() == b.keys.len()
        && a.keys.iter().zip(b.keys).all(|(x, y)| same(x, y))
        && match (a.edit, b.edit) {
            (None, None) => true,
            (Some((x, v)), Some((y, w))) => same(x, y) && v.abs() == w.abs(),
            _ => false,
        }
}

/// [`Metrics::measure_frame`] as a [`pulp::WithSimd`] operation: pulp calls it from a function
/// compiled for the processor's SIMD level, and since it and everything it calls per face are
/// `#[inline(always)]`, they are compiled for that level too.
struct MeasureFrame<'a> {
    metrics: &'a Metrics,
    sample: &'a Sample<'a>,
}

impl pulp::WithSimd for MeasureFrame<'_> {
    type Output = FrameMetrics;

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _: S) -> FrameMetrics {
        self.metrics.measure_frame(self.sample)
    }
}

/// [`Metrics::measure_panel`] as a [`pulp::WithSimd`] operation, as [`MeasureFrame`].
struct MeasurePanel<'a> {
    metrics: &'a Metrics,
    panel: &'a Panel<'a>,
}

impl pulp::WithSimd for MeasurePanel<'_> {
    type Output = Vec<FrameMetrics>;

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _: S) -> Vec<FrameMetrics> {
        self.metrics.measure_panel(self.panel)
    }
}

/// The corners of a chunk of faces of one embedding, by corner and coordinate.
#[derive(Default)]
struct Corners([[L; 3]; 3]);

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
        let corner = |[x, y, z]: &[L; 3]| DVec3::new(x[i], y[i], z[i]);
        [corner(&self.0[0]), corner(&self.0[1]), corner(&self.0[2])]
    }
}
