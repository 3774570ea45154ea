//! The metrics of frames, in one pass over the faces: of one frame, or of a panel of frames
//! side by side as the solver has them.

use glam::DVec3;
use psi_ops::simd8::{self, FirstLane, LANES, Simd8, WithSimd8};
use psi_ops::{Blends, DirectionLanes, FaceGeometry, Lanes};

use crate::kernel::{DomainFace, Face, LaneSums, Sums, Terms, Vec3, terms};
use crate::measure::{Flips, TangentMap, domain_area, vertex_centroid};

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
    /// Their vertex-wise linear blends (`psi_morph::PanelView::linear`).
    pub linear: Blends<'a>,
    /// The normals their target fields ask for ([`Expected::Normals`]), one entry per face, to
    /// `f32` precision (`psi_morph::PanelView::normals`).
    pub normals: &'a [DirectionLanes],
    /// The vertex centroids of the positions and of the linear blends, lane by lane: the sum of
    /// the vertex positions in vertex order, from zero, divided by their number (the apex of
    /// the cones [`crate::signed_volume`] adds up; `psi_morph::PanelView::centroids`).
    pub centroids: [Lanes; 2],
    /// What each frame's row says besides, lane by lane: at most [`psi_ops::FRAMES_PER_PANEL`]; the
    /// lanes past the last are ignored.
    pub frames: &'a [FrameInfo<'a>],
}

/// Lanes of the per-face pass: the faces of a chunk of one frame ([`Metrics::frame`]) or the
/// frames of a panel on one face ([`Metrics::panel`]).
const W: usize = LANES;

/// One value per lane.
type L = [f64; W];

/// What [`Metrics`] keeps of [`W`] consecutive domain faces, by entry (`[i]` is face `i` of
/// the chunk): loaded into the lanes of a chunk's faces, or each entry into every lane.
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
    /// [`TangentMap::det`], by entry.
    det: L,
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
            det: [0.0; W],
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
            chunk.det[i] = map.det();
        }
        chunk
    }

    /// The chunk's faces, one per lane.
    #[inline(always)]
    fn faces<S: Simd8>(&self, s: S) -> DomainFace<S::V> {
        DomainFace {
            alpha: [s.load(self.alpha[0]), s.load(self.alpha[1])],
            beta: [s.load(self.beta[0]), s.load(self.beta[1])],
            det: s.load(self.det),
            area: s.load(self.area),
        }
    }

    /// Face `i` of the chunk in every lane.
    #[inline(always)]
    fn face<S: Simd8>(&self, s: S, i: usize) -> DomainFace<S::V> {
        DomainFace {
            alpha: [s.splat(self.alpha[0][i]), s.splat(self.alpha[1][i])],
            beta: [s.splat(self.beta[0][i]), s.splat(self.beta[1][i])],
            det: s.splat(self.det[i]),
            area: s.splat(self.area[i]),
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
    /// the widest SIMD the processor has (AVX-512 or AVX2 on x86-64, [`psi_ops::simd8`]), a
    /// face per lane; every operation is the same per lane and none is fused, so the bits do not
    /// depend on the vector width.
    ///
    /// # Panics
    /// If the expected normals or a key's distortions are not one per face, or a face index is
    /// out of range for the positions.
    pub fn frame(&self, sample: &Sample<'_>) -> FrameMetrics {
        self.check_keys(std::slice::from_ref(&sample.info));
        if let Expected::Normals(normals) = sample.expected {
            assert_eq!(normals.len(), self.faces, "one expected normal per face");
        }
        let mut rows = Vec::with_capacity(1);
        simd8::dispatch(
            MeasureFrame {
                metrics: self,
                sample,
                rows: &mut rows,
            },
            false,
        );
        rows.remove(0)
    }

    /// Measures the frames of a panel, side by side: one row per frame of
    /// [`Panel::frames`], each the same bits as [`Metrics::frame`] gives that frame alone
    /// with [`Expected::Normals`] holding the panel's normals (the same terms, added up in the
    /// same face order, lane by lane, a frame per lane). Reading a face's corners once for every
    /// frame of the panel, it costs about what [`Metrics::frame`] costs for one frame.
    ///
    /// # Panics
    /// If the panel has more than [`psi_ops::FRAMES_PER_PANEL`] frames, the normals or a key's
    /// distortions are not one per face, or a face index is out of range for the positions.
    pub fn panel(&self, panel: &Panel<'_>) -> Vec<FrameMetrics> {
        assert!(panel.frames.len() <= W, "at most {W} frames in a panel");
        assert_eq!(
            panel.normals.len(),
            self.faces,
            "one expected normal per face"
        );
        self.check_keys(panel.frames);
        let mut rows = Vec::with_capacity(panel.frames.len());
        simd8::dispatch(
            MeasurePanel {
                metrics: self,
                panel,
                rows: &mut rows,
            },
            false,
        );
        rows
    }

    fn check_keys(&self, frames: &[FrameInfo<'_>]) {
        for info in frames {
            for key in info.keys.iter().chain(info.edit.as_ref().map(|e| &e.0)) {
                assert_eq!(key.len(), self.faces, "one key distortion per face");
            }
        }
    }

    /// [`Metrics::frame`]: the faces go a chunk at a time, a face per lane. A chunk is gathered
    /// by coordinate (its corners from the positions, its expected normals), its terms
    /// computed in the lanes and added up face by face, in face order.
    #[inline(always)]
    fn measure_frame<S: Simd8>(&self, s: S, sample: &Sample<'_>) -> FrameMetrics {
        let apexes = [
            vertex_centroid(sample.positions),
            vertex_centroid(sample.linear),
        ]
        .map(|c| [s.splat(c.x), s.splat(c.y), s.splat(c.z)]);
        // Both embeddings cut to one length: one bounds check per corner for the two.
        let n = sample.positions.len().min(sample.linear.len());
        let (positions, blend) = (&sample.positions[..n], &sample.linear[..n]);
        let mut sums = Sums::new(FirstLane, 1);
        let (mut frame, mut linear) = (Corners::default(), Corners::default());
        for (k, chunk) in self.chunks.iter().enumerate() {
            let first = k * W;
            let mut expected = [[0.0; W]; 3];
            let mut allowance = [0.0; W];
            for (i, &corners) in chunk.corners[..chunk.len].iter().enumerate() {
                frame.set(i, positions, corners);
                linear.set(i, blend, corners);
                let n = match sample.expected {
                    Expected::Domain => {
                        DVec3::new(chunk.normal[0][i], chunk.normal[1][i], chunk.normal[2][i])
                    }
                    Expected::Normals(normals) => normals[first + i],
                };
                for (j, e) in expected.iter_mut().enumerate() {
                    e[i] = n[j];
                }
                allowance[i] = allowed(&sample.info, first + i);
            }
            let face = Face {
                frame: frame.load(s),
                linear: linear.load(s),
                allowed: s.load(allowance),
                expected: [
                    s.load(expected[0]),
                    s.load(expected[1]),
                    s.load(expected[2]),
                ],
            };
            let terms = terms(s, &face, &chunk.faces(s), &apexes).store(s);
            for i in 0..chunk.len {
                sums.add(FirstLane, first + i, &Terms::lane(&terms, i), chunk.area[i]);
            }
        }
        let mut rows = rows(
            sums.lanes(FirstLane),
            std::slice::from_ref(&sample.info),
            self.area,
        );
        rows.remove(0)
    }

    /// [`Metrics::panel`], with the corners of the linear blends read or computed in place
    /// ([`Metrics::measure_panel_with`]).
    #[inline(always)]
    fn measure_panel<S: Simd8>(&self, s: S, panel: &Panel<'_>) -> Vec<FrameMetrics> {
        match panel.linear {
            Blends::Lanes(blend) => {
                let blend = &blend[..blend.len().min(panel.positions.len())];
                self.measure_panel_with(s, panel, blend.len(), Packed(blend))
            }
            Blends::Between { source, target, h } => {
                let n = source.len().min(target.len()).min(panel.positions.len());
                let between = Between {
                    source: &source[..n],
                    target: &target[..n],
                    k: s.sub(s.splat(1.0), s.load(h)),
                    h: s.load(h),
                };
                self.measure_panel_with(s, panel, n, between)
            }
        }
    }

    /// [`Metrics::panel`]: the faces go one at a time, a frame per lane: a face's corners are
    /// read in place (each a [`Lanes`] of every frame) and those of the blends from `blend`
    /// (vertex `v` of every frame, for `v` below `n`), its terms computed in the lanes and added
    /// to every frame's sums.
    #[inline(always)]
    fn measure_panel_with<S: Simd8>(
        &self,
        s: S,
        panel: &Panel<'_>,
        n: usize,
        blend: impl BlendCorners<S>,
    ) -> Vec<FrameMetrics> {
        let lanes = |x: &Lanes| lanes(s, x);
        let apexes = [lanes(&panel.centroids[0]), lanes(&panel.centroids[1])];
        let positions = &panel.positions[..n];
        let frames = panel.frames;
        let mut sums = Sums::new(s, frames.len());
        // Frames reading the same keys and edit (a panel within one pair, most often) need the
        // allowance once per face.
        let shared = frames.windows(2).all(|w| same_allowance(&w[0], &w[1]));
        for (k, chunk) in self.chunks.iter().enumerate() {
            for (i, &tri) in chunk.corners[..chunk.len].iter().enumerate() {
                let f = k * W + i;
                let (a, b, c) = (tri[0] as usize, tri[1] as usize, tri[2] as usize);
                assert!(a.max(b).max(c) < n, "face {f} out of range");
                let allowed = match frames.first() {
                    Some(info) if shared => s.splat(allowed(info, f)),
                    _ => {
                        let mut allowance = [0.0; W];
                        for (a, info) in allowance.iter_mut().zip(frames) {
                            *a = allowed(info, f);
                        }
                        s.load(allowance)
                    }
                };
                let face = Face {
                    frame: [
                        lanes(&positions[a]),
                        lanes(&positions[b]),
                        lanes(&positions[c]),
                    ],
                    linear: [blend.at(s, a), blend.at(s, b), blend.at(s, c)],
                    allowed,
                    expected: directions(s, &panel.normals[f]),
                };
                let domain = chunk.face(s, i);
                sums.add(s, f, &terms(s, &face, &domain, &apexes), domain.area);
            }
        }
        rows(sums.lanes(s), frames, self.area)
    }
}

/// The lanes of `x`.
#[inline(always)]
fn lanes<S: Simd8>(s: S, x: &Lanes) -> Vec3<S::V> {
    [s.load(x[0]), s.load(x[1]), s.load(x[2])]
}

/// The lanes of `x`, widened to `f64` (exactly).
#[inline(always)]
fn directions<S: Simd8>(s: S, x: &DirectionLanes) -> Vec3<S::V> {
    let mut wide = [[0.0; W]; 3];
    for (wide, x) in wide.iter_mut().zip(x) {
        for (wide, &x) in wide.iter_mut().zip(x) {
            *wide = f64::from(x);
        }
    }
    [s.load(wide[0]), s.load(wide[1]), s.load(wide[2])]
}

/// Where [`Metrics::measure_panel_with`] takes the blends' corners from ([`Blends`]).
trait BlendCorners<S: Simd8> {
    /// Vertex `v` of every frame.
    fn at(&self, s: S, v: usize) -> Vec3<S::V>;
}

/// [`Blends::Lanes`]: read.
struct Packed<'a>(&'a [Lanes]);

impl<S: Simd8> BlendCorners<S> for Packed<'_> {
    #[inline(always)]
    fn at(&self, s: S, v: usize) -> Vec3<S::V> {
        lanes(s, &self.0[v])
    }
}

/// [`Blends::Between`]: computed, `source (1 − h) + target h` coordinate by coordinate as
/// `DVec3::lerp`, with `k = 1 − h`.
struct Between<'a, V> {
    source: &'a [DVec3],
    target: &'a [DVec3],
    k: V,
    h: V,
}

impl<S: Simd8> BlendCorners<S> for Between<'_, S::V> {
    #[inline(always)]
    fn at(&self, s: S, v: usize) -> Vec3<S::V> {
        let (a, b) = (self.source[v], self.target[v]);
        let blend = |j: usize| s.add(s.mul(s.splat(a[j]), self.k), s.mul(s.splat(b[j]), self.h));
        [blend(0), blend(1), blend(2)]
    }
}

/// The rows of frames `infos` from their sums, on a domain of area `area`.
fn rows(
    sums: impl Iterator<Item = LaneSums>,
    infos: &[FrameInfo<'_>],
    area: f64,
) -> Vec<FrameMetrics> {
    infos
        .iter()
        .zip(sums)
        .map(|(info, sums)| {
            let d = sums.distortion.finish(area);
            FrameMetrics {
                frame: info.frame,
                t: info.t,
                volume: sums.shape.volume(),
                area: sums.shape.area(),
                linear_volume: sums.linear.volume(),
                linear_area: sums.linear.area(),
                distortion_mean: d.mean,
                distortion_max: d.max,
                distortion_added: sums.added,
                flipped: sums.flipped,
                residual: info.residual,
            }
        })
        .collect()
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

/// [`Metrics::measure_frame`] as a [`WithSimd8`] operation: [`simd8::dispatch`] calls it from a
/// function compiled for the processor's SIMD level, and since it and everything it calls per
/// face are `#[inline(always)]`, they are compiled for that level too.
struct MeasureFrame<'a> {
    metrics: &'a Metrics,
    sample: &'a Sample<'a>,
    rows: &'a mut Vec<FrameMetrics>,
}

impl WithSimd8 for MeasureFrame<'_> {
    #[inline(always)]
    fn run<S: Simd8>(self, s: S) {
        self.rows.push(self.metrics.measure_frame(s, self.sample));
    }
}

/// [`Metrics::measure_panel`] as a [`WithSimd8`] operation, as [`MeasureFrame`].
struct MeasurePanel<'a> {
    metrics: &'a Metrics,
    panel: &'a Panel<'a>,
    rows: &'a mut Vec<FrameMetrics>,
}

impl WithSimd8 for MeasurePanel<'_> {
    #[inline(always)]
    fn run<S: Simd8>(self, s: S) {
        *self.rows = self.metrics.measure_panel(s, self.panel);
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

    /// The corners, one face per lane.
    #[inline(always)]
    fn load<S: Simd8>(&self, s: S) -> [Vec3<S::V>; 3] {
        let corner = |[x, y, z]: &[L; 3]| [s.load(*x), s.load(*y), s.load(*z)];
        [corner(&self.0[0]), corner(&self.0[1]), corner(&self.0[2])]
    }
}
