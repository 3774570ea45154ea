//! The rasterizer: visibility with integer edge functions, then shading fused with the box
//! filter.

use glam::Vec3;
use psi_mesh::{DVec3, TriMesh};

use crate::{Camera, RenderError};

/// Sub-sample precision of snapped vertex positions: 1/256 of a sample.
const SUB_BITS: u32 = 8;
const SUB: i64 = 1 << SUB_BITS;
/// Triangles with a corner more than this many samples from the image's origin (on either axis)
/// are skipped. With images of at most 2¹⁶ samples a side it keeps snapped coordinates within
/// ±2²⁵ and every edge function, even summed over 64 samples, within ±2⁶¹.
const GUARD_SAMPLES: f64 = (1u64 << 17) as f64;
/// Largest accepted [`Style::supersampling`].
const MAX_SUPERSAMPLING: u32 = 8;
/// Triangle index of a sample that no triangle covers.
const EMPTY: u32 = u32::MAX;

/// A directional light fixed to the camera.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Light {
    /// Direction *towards* the light in camera coordinates (x right, y up, z towards the
    /// viewer); normalised by [`render`], must not be zero.
    pub direction: Vec3,
    /// Scale of the light's Lambert term (≥ 0).
    pub intensity: f32,
}

/// How a mesh looks: colours, lights and antialiasing.
///
/// The shade of a sample is `colour · (ambient + Σ_light intensity · max(0, n · l))` with `n` the
/// interpolated vertex normal (flipped on faces seen from behind). Colours are scene-linear.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Style {
    /// Linear albedo of faces seen from the front (corners counter-clockwise on screen).
    pub front_color: Vec3,
    /// Linear albedo of faces seen from behind: a distinct tint makes holes and flipped faces
    /// visible.
    pub back_color: Vec3,
    /// The main light.
    pub key: Light,
    /// A weaker light from the other side, to open up the shadows.
    pub fill: Light,
    /// Light reaching every sample (≥ 0).
    pub ambient: f32,
    /// Samples per pixel along each axis (1 to 8): the frame is rendered at this multiple of
    /// its size and box-filtered down.
    pub supersampling: u32,
}

impl Default for Style {
    /// Warm light grey fronts, brick red backs, a key light from the upper left, a fill from
    /// the right, 2 × 2 supersampling.
    fn default() -> Self {
        Self {
            front_color: Vec3::new(0.70, 0.68, 0.64),
            back_color: Vec3::new(0.75, 0.22, 0.16),
            key: Light {
                direction: Vec3::new(-0.45, 0.6, 0.65),
                intensity: 0.85,
            },
            fill: Light {
                direction: Vec3::new(0.7, -0.1, 0.5),
                intensity: 0.3,
            },
            ambient: 0.12,
            supersampling: 2,
        }
    }
}

impl Style {
    fn check(&self) -> Result<(), RenderError> {
        let invalid = |name, value: f64, expected| {
            Err(RenderError::InvalidSetting {
                name,
                value,
                expected,
            })
        };
        if !(1..=MAX_SUPERSAMPLING).contains(&self.supersampling) {
            return invalid(
                "supersampling",
                f64::from(self.supersampling),
                "1 to 8 samples per pixel side",
            );
        }
        for (name, color) in [
            ("front_color", self.front_color),
            ("back_color", self.back_color),
        ] {
            if !(color.is_finite() && color.min_element() >= 0.0) {
                return invalid(
                    name,
                    f64::from(color.length()),
                    "finite, non-negative components",
                );
            }
        }
        for (name, light) in [("key", self.key), ("fill", self.fill)] {
            let length = light.direction.length();
            if !(length.is_finite() && length > 0.0) {
                return invalid(name, f64::from(length), "a finite, non-zero direction");
            }
            if !(light.intensity.is_finite() && light.intensity >= 0.0) {
                return invalid(name, f64::from(light.intensity), "a finite intensity ≥ 0");
            }
        }
        if !(self.ambient.is_finite() && self.ambient >= 0.0) {
            return invalid("ambient", f64::from(self.ambient), "a finite value ≥ 0");
        }
        Ok(())
    }
}

/// A rendered image: scene-linear RGBA with premultiplied (associated) alpha, and depth.
///
/// Both buffers are row-major, top row first. Alpha is the fraction of the pixel's samples that
/// a triangle covers (0 on the transparent background); colour is already multiplied by it, as
/// EXR viewers expect. Depth is the camera-space distance along the view axis of the nearest
/// covered sample in the pixel (not an average, which would invent surfaces at silhouettes),
/// and `+∞` where no sample is covered.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// `width × height × 4` values: linear R, G, B premultiplied by A, then A.
    pub rgba: Vec<f32>,
    /// `width × height` depths, `+∞` where the pixel is empty.
    pub depth: Vec<f32>,
}

/// A vertex as the rasterizer sees it.
#[derive(Clone, Copy, Default)]
struct Vertex {
    /// Position in samples, in units of 1/256 sample (within ±2²⁵ by the guard band).
    x: i32,
    y: i32,
    /// Depth key, affine in screen space, larger is nearer: 1/depth (perspective) or −depth.
    key: f32,
    /// Camera-space unit normal, divided by the depth in perspective, so that interpolating it
    /// with screen-space barycentrics is perspective-correct up to a positive scale.
    normal: Vec3,
    /// False behind the near plane or outside the guard band: faces using it are skipped.
    drawable: bool,
}

impl Vertex {
    /// The snapped position, widened for exact products.
    fn xy(&self) -> [i64; 2] {
        [i64::from(self.x), i64::from(self.y)]
    }
}

/// One sample of the visibility buffer.
#[derive(Clone, Copy)]
struct Sample {
    /// Depth key of the nearest triangle so far (larger is nearer).
    key: f32,
    /// Index of that triangle, [`EMPTY`] if none.
    face: u32,
}

/// A sample that no triangle covers.
const CLEAR: Sample = Sample {
    key: f32::NEG_INFINITY,
    face: EMPTY,
};

/// Sample rows per band, aimed at: the visibility buffer holds one band of the image at a time,
/// small enough to stay in cache and to be reused for the whole frame.
const BAND_SAMPLE_ROWS: u32 = 32;

/// Renders a mesh, seen by `camera`, into a frame of the camera's size.
///
/// `positions` and `faces` must form a valid [`TriMesh`] (faces counter-clockwise seen from
/// outside); its smooth vertex normals are computed here. Triangles with a corner nearer than
/// the perspective camera's near plane, or more than 2¹⁷ samples from the image, are skipped:
/// neither happens to geometry inside the bounds the camera frames. Degenerate triangles cover
/// nothing. Runs on the calling thread, allocates a few buffers per call (none per pixel), and
/// gives bit-identical results for the same input. The crate documentation describes the
/// algorithm.
pub fn render(
    positions: &[DVec3],
    faces: &[[u32; 3]],
    camera: &Camera,
    style: &Style,
) -> Result<Frame, RenderError> {
    style.check()?;
    if faces.len() >= EMPTY as usize {
        return Err(RenderError::TooManyFaces(faces.len()));
    }
    let mesh = TriMesh::try_new(positions.to_vec(), faces.to_vec())?;
    let s = style.supersampling;
    let vertices = project_vertices(&mesh, camera, s);
    let size = (camera.width() * s, camera.height() * s);
    let band_pixel_rows = (BAND_SAMPLE_ROWS / s).max(1);
    let band_rows = band_pixel_rows * s;
    let bins = Bins::new(faces, &vertices, size, band_rows);
    let shading = Shading::new(style, camera.is_perspective());
    let mut frame = Frame {
        width: camera.width(),
        height: camera.height(),
        rgba: vec![0.0; camera.width() as usize * camera.height() as usize * 4],
        depth: vec![f32::INFINITY; camera.width() as usize * camera.height() as usize],
    };
    let mut band = vec![CLEAR; (size.0 * band_rows) as usize];
    for b in 0..bins.count() {
        let rows = b as u32 * band_rows..((b as u32 + 1) * band_rows).min(size.1);
        band.fill(CLEAR);
        for &t in bins.faces(b) {
            let corners = corners_of(&faces[t as usize], &vertices);
            rasterize(t, corners, size.0, rows.clone(), &mut band);
        }
        let pixel_rows = rows.start / s..rows.end / s;
        shading.resolve(&band, faces, &vertices, s, pixel_rows, &mut frame);
    }
    Ok(frame)
}

/// Projects every vertex to snapped sample coordinates with its camera-space normal.
fn project_vertices(mesh: &TriMesh, camera: &Camera, s: u32) -> Vec<Vertex> {
    let scale = f64::from(s) * SUB as f64;
    mesh.positions()
        .iter()
        .zip(mesh.vertex_normals())
        .map(|(&p, n)| {
            let Some(q) = camera.project(p) else {
                return Vertex::default();
            };
            let (sx, sy) = (q.x * f64::from(s), q.y * f64::from(s));
            if !(sx.abs() <= GUARD_SAMPLES && sy.abs() <= GUARD_SAMPLES) {
                return Vertex::default();
            }
            let (key, weight) = if camera.is_perspective() {
                (1.0 / q.z, 1.0 / q.z)
            } else {
                (-q.z, 1.0)
            };
            Vertex {
                x: (q.x * scale).round() as i32,
                y: (q.y * scale).round() as i32,
                key: key as f32,
                normal: (camera.to_camera_direction(n) * weight).as_vec3(),
                drawable: true,
            }
        })
        .collect()
}

/// The corners of a face.
fn corners_of(&[a, b, c]: &[u32; 3], vertices: &[Vertex]) -> [Vertex; 3] {
    [
        vertices[a as usize],
        vertices[b as usize],
        vertices[c as usize],
    ]
}

/// Twice the signed area of a snapped triangle, positive when its corners run clockwise on
/// screen (y down), i.e. when it is seen from behind.
fn doubled_area(a: &Vertex, b: &Vertex, c: &Vertex) -> i64 {
    let ([ax, ay], [bx, by], [cx, cy]) = (a.xy(), b.xy(), c.xy());
    (bx - ax) * (cy - ay) - (cx - ax) * (by - ay)
}

/// First sample index whose centre (`i · SUB + SUB/2`) is at or after the snapped coordinate
/// `v`.
fn first_sample_from(v: i64) -> i64 {
    -(SUB / 2 - v).div_euclid(SUB)
}

/// Last sample index whose centre is at or before the snapped coordinate `v`.
fn last_sample_to(v: i64) -> i64 {
    (v - SUB / 2).div_euclid(SUB)
}

/// The samples `(x0..=x1, y0..=y1)` of the image (`size` samples) whose centres lie in the
/// bounding box of a drawable, non-degenerate triangle; `None` if there are none.
fn sample_box(corners: &[Vertex; 3], size: (u32, u32)) -> Option<[i64; 4]> {
    let [a, b, c] = corners;
    if !(a.drawable && b.drawable && c.drawable) || doubled_area(a, b, c) == 0 {
        return None;
    }
    let ([ax, ay], [bx, by], [cx, cy]) = (a.xy(), b.xy(), c.xy());
    let x0 = first_sample_from(ax.min(bx).min(cx)).max(0);
    let x1 = last_sample_to(ax.max(bx).max(cx)).min(i64::from(size.0) - 1);
    let y0 = first_sample_from(ay.min(by).min(cy)).max(0);
    let y1 = last_sample_to(ay.max(by).max(cy)).min(i64::from(size.1) - 1);
    (x0 <= x1 && y0 <= y1).then_some([x0, x1, y0, y1])
}

/// Faces binned by the bands of sample rows their sample boxes touch, in face order within each
/// band (a counting sort, so the order, and with it the result of depth ties, is fixed).
struct Bins {
    /// `start[b]..start[b + 1]` indexes `faces` for band `b`.
    start: Vec<usize>,
    faces: Vec<u32>,
}

impl Bins {
    fn new(faces: &[[u32; 3]], vertices: &[Vertex], size: (u32, u32), band_rows: u32) -> Self {
        let bands = size.1.div_ceil(band_rows) as usize;
        let band_of_row: Vec<u32> = (0..size.1).map(|y| y / band_rows).collect();
        let ranges: Vec<Option<[u32; 2]>> = faces
            .iter()
            .map(|face| {
                sample_box(&corners_of(face, vertices), size)
                    .map(|[_, _, y0, y1]| [band_of_row[y0 as usize], band_of_row[y1 as usize]])
            })
            .collect();
        let mut start = vec![0usize; bands + 1];
        for &[b0, b1] in ranges.iter().flatten() {
            for b in b0..=b1 {
                start[b as usize + 1] += 1;
            }
        }
        for b in 0..bands {
            start[b + 1] += start[b];
        }
        let mut next = start.clone();
        let mut binned = vec![0u32; start[bands]];
        for (t, range) in ranges.iter().enumerate() {
            if let Some([b0, b1]) = *range {
                for b in b0 as usize..=b1 as usize {
                    binned[next[b]] = t as u32;
                    next[b] += 1;
                }
            }
        }
        Self {
            start,
            faces: binned,
        }
    }

    fn count(&self) -> usize {
        self.start.len() - 1
    }

    fn faces(&self, band: usize) -> &[u32] {
        &self.faces[self.start[band]..self.start[band + 1]]
    }
}

/// Scans the triangle's sample box within the band's sample `rows`, keeping the nearest
/// triangle per covered sample. `band` holds `rows` of `width` samples.
fn rasterize(
    t: u32,
    corners: [Vertex; 3],
    width: u32,
    rows: std::ops::Range<u32>,
    band: &mut [Sample],
) {
    let Some([x0, x1, y0, y1]) = sample_box(&corners, (width, rows.end)) else {
        return;
    };
    let y0 = y0.max(i64::from(rows.start));
    if y0 > y1 {
        return;
    }
    let [v0, mut v1, mut v2] = corners;
    if doubled_area(&v0, &v1, &v2) < 0 {
        std::mem::swap(&mut v1, &mut v2);
    }
    let area = doubled_area(&v0, &v1, &v2);
    let (px, py) = (x0 * SUB + SUB / 2, y0 * SUB + SUB / 2);
    // Edge k runs between the two corners other than k; it is ≥ 0 inside. The bias applies the
    // top-left rule: samples exactly on an edge belong to the triangle only for top and left
    // edges, so neighbours sharing the edge never both claim (or both miss) a sample.
    let edge = |a: &Vertex, b: &Vertex| {
        let ([ax, ay], [bx, by]) = (a.xy(), b.xy());
        let (dx, dy) = (bx - ax, by - ay);
        let top_left = dy < 0 || (dy == 0 && dx > 0);
        let start = dx * (py - ay) - dy * (px - ax) - i64::from(!top_left);
        (start, -dy * SUB, dx * SUB)
    };
    let [(mut r0, sx0, sy0), (mut r1, sx1, sy1), (mut r2, sx2, sy2)] =
        [edge(&v1, &v2), edge(&v2, &v0), edge(&v0, &v1)];

    // Depth key as an affine function of the sample position, from the box's first sample.
    let (ax, ay) = (f64::from(v1.x - v0.x), f64::from(v1.y - v0.y));
    let (bx, by) = (f64::from(v2.x - v0.x), f64::from(v2.y - v0.y));
    let (k0, k1, k2) = (f64::from(v0.key), f64::from(v1.key), f64::from(v2.key));
    let inv_area = 1.0 / area as f64;
    let gx = ((k1 - k0) * by - (k2 - k0) * ay) * inv_area * SUB as f64;
    let gy = ((k2 - k0) * ax - (k1 - k0) * bx) * inv_area * SUB as f64;
    let [ox, oy] = v0.xy();
    let k_start = k0 + (gx * (px - ox) as f64 + gy * (py - oy) as f64) / SUB as f64;
    let step_x = gx as f32;

    let (x0, x1) = (x0 as usize, x1 as usize);
    let width = width as usize;
    for j in 0..=(y1 - y0) as usize {
        let row = (y0 as usize - rows.start as usize + j) * width;
        let k_row = (k_start + gy * j as f64) as f32;
        let (mut e0, mut e1, mut e2) = (r0, r1, r2);
        for (i, sample) in band[row + x0..=row + x1].iter_mut().enumerate() {
            if (e0 | e1 | e2) >= 0 {
                let k = k_row + step_x * i as f32;
                if k > sample.key {
                    *sample = Sample { key: k, face: t };
                }
            }
            e0 += sx0;
            e1 += sx1;
            e2 += sx2;
        }
        r0 += sy0;
        r1 += sy1;
        r2 += sy2;
    }
}

/// What the shading of a sample needs from the style and the camera.
struct Shading {
    front: Vec3,
    back: Vec3,
    ambient: f32,
    lights: [(Vec3, f32); 2],
    perspective: bool,
}

impl Shading {
    fn new(style: &Style, perspective: bool) -> Self {
        Self {
            front: style.front_color,
            back: style.back_color,
            ambient: style.ambient,
            lights: [style.key, style.fill].map(|l| (l.direction.normalize(), l.intensity)),
            perspective,
        }
    }

    /// Linear colour of a face (corners `a`, `b`, `c`) at the centroid of `count` sample
    /// centres whose snapped coordinates sum to `(sx, sy)`.
    fn shade(&self, [a, b, c]: [Vertex; 3], (sx, sy): (i64, i64), count: i64) -> Vec3 {
        // Barycentrics times the doubled area, summed over the samples: exact in integers, and
        // a positive multiple of their values at the centroid.
        let ([ax, ay], [bx, by], [cx, cy]) = (a.xy(), b.xy(), c.xy());
        let (dx, dy) = (sx - count * ax, sy - count * ay);
        let area = doubled_area(&a, &b, &c);
        let eb = dx * (cy - ay) - (cx - ax) * dy;
        let ec = (bx - ax) * dy - dx * (by - ay);
        let ea = count * area - eb - ec;
        // Σ λ n times that multiple of the doubled area, which is negative exactly when the face
        // is seen from the front: the negated sum is the normal turned towards the viewer on
        // both sides (flipped on faces seen from behind).
        let n = -(a.normal * ea as f32 + b.normal * eb as f32 + c.normal * ec as f32);
        let n = n.normalize_or_zero();
        let intensity = self.ambient
            + self
                .lights
                .iter()
                .map(|&(l, i)| i * n.dot(l).max(0.0))
                .sum::<f32>();
        let albedo = if area < 0 { self.front } else { self.back };
        albedo * intensity
    }

    /// Shades the visible samples of a band and box-filters them into the frame's
    /// `pixel_rows`; the band starts at the first of them.
    ///
    /// Each face covering samples of a pixel is shaded once, at the centroid of those samples
    /// (inside the face, which is convex), and weighted by their number, as multisampling does:
    /// the shading varies little within a pixel, and interior pixels cost one evaluation
    /// instead of `s²`.
    fn resolve(
        &self,
        band: &[Sample],
        faces: &[[u32; 3]],
        vertices: &[Vertex],
        s: u32,
        pixel_rows: std::ops::Range<u32>,
        frame: &mut Frame,
    ) {
        let (w, s) = (frame.width as usize, s as usize);
        let per_sample = 1.0 / (s * s) as f32;
        let band_width = w * s;
        // Faces seen in the current pixel: (face, samples, Σ x, Σ y of their centres).
        let mut seen =
            [(EMPTY, 0i64, 0i64, 0i64); (MAX_SUPERSAMPLING * MAX_SUPERSAMPLING) as usize];
        for y in pixel_rows.start as usize..pixel_rows.end as usize {
            let local = (y - pixel_rows.start as usize) * s;
            for x in 0..w {
                let mut distinct = 0;
                let mut nearest = f32::NEG_INFINITY;
                for sy in 0..s {
                    let row = (local + sy) * band_width;
                    let cy = (y * s + sy) as i64 * SUB + SUB / 2;
                    for sx in x * s..(x + 1) * s {
                        let sample = band[row + sx];
                        if sample.face == EMPTY {
                            continue;
                        }
                        nearest = nearest.max(sample.key);
                        let cx = sx as i64 * SUB + SUB / 2;
                        let k = seen[..distinct]
                            .iter()
                            .position(|g| g.0 == sample.face)
                            .unwrap_or_else(|| {
                                seen[distinct] = (sample.face, 0, 0, 0);
                                distinct += 1;
                                distinct - 1
                            });
                        let g = &mut seen[k];
                        (g.1, g.2, g.3) = (g.1 + 1, g.2 + cx, g.3 + cy);
                    }
                }
                if distinct == 0 {
                    continue;
                }
                let mut color = Vec3::ZERO;
                let mut covered = 0;
                for &(face, count, sum_x, sum_y) in &seen[..distinct] {
                    let corners = corners_of(&faces[face as usize], vertices);
                    color += self.shade(corners, (sum_x, sum_y), count) * count as f32;
                    covered += count;
                }
                let p = y * w + x;
                let c = color * per_sample;
                let alpha = covered as f32 * per_sample;
                frame.rgba[4 * p..4 * p + 4].copy_from_slice(&[c.x, c.y, c.z, alpha]);
                frame.depth[p] = if self.perspective {
                    1.0 / nearest
                } else {
                    -nearest
                };
            }
        }
    }
}
