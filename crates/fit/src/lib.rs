//! Compatible meshes: the source's connectivity fitted onto a target of any tessellation.
//!
//! Poisson Shape Interpolation needs models that share one connectivity. Models made
//! separately (a sculpt and a scan, two characters) do not; the paper's first step is to
//! "obtain compatible meshes" by remeshing the target with the source's connectivity from a few
//! corresponding feature points. [`fit`] does that: it deforms the source onto the target's
//! surface, so that vertex `i` of the result is vertex `i` of the source (same faces, in the same
//! order) and the shape is the target's.
//!
//! # The method
//!
//! The correspondence step of Sumner & Popović, "Deformation Transfer for Triangle Meshes"
//! (SIGGRAPH 2004), §5:
//!
//! 1. **Initial similarity.** The landmarks (source vertex → target point) give the rotation,
//!    uniform scale and translation that best align the source with the target
//!    ([`Similarity::fit`], Umeyama 1991): the target may be at any scale and position.
//! 2. **Deformation by per-face affine maps.** Each source face `f` gets an affine map `T_f`
//!    (with Sumner's fourth vertex, so it is a full 3 × 3 matrix, linear in the unknown vertex
//!    positions). The energy is `w_S Σ ‖T_f − T_h‖²` over faces sharing an edge (smoothness),
//!    plus `w_I Σ ‖T_f − I‖²` (identity: keep the source's shape), plus
//!    `w_C Σ ‖ṽ_i − c_i‖²` (closest points), plus the landmarks `w_L Σ ‖ṽ_s − m_s‖²`.
//! 3. **Rounds.** The first round has `w_C = 0`: landmarks only. Each later round finds, for
//!    every vertex of the current deformed source, the *closest compatible point* `c_i` on the
//!    target's triangles (the nearest point within [`FitOptions::max_distance`] on a face whose
//!    normal is within 90° of the vertex normal, and not on the rim of a hole), and solves again
//!    with a larger `w_C` ([`FitOptions::closest_weights`]); the paper raises `w_C` from 1 to
//!    5000 in four steps. Each round is one sparse least-squares solve: normal equations
//!    with the same pattern every round, so the AMD ordering and symbolic Cholesky
//!    factorization (faer) are computed once and each round refactors numerically.
//!
//! The weights are the paper's (`w_S = 1`, `w_I = 0.001`) for coordinates in which the target's
//! bounding-box diagonal is 1 (the paper's meshes are about that size); psi scales the problem
//! so, which makes the fit independent of the units. The landmarks are soft constraints with
//! a weight 10⁴ times the last closest-point weight: consistent landmarks are met to well
//! within the fit's accuracy, and a landmark that contradicts the others shows as a residual in
//! the [`Quality`] report instead of tearing the mesh around it.
//!
//! # Closest points
//!
//! [`TargetSurface`] keeps the target's triangles in parry3d-f64's bounding-volume hierarchy
//! (`Bvh`, binned SAH build) and finds the nearest compatible point by a best-first search
//! whose leaf test skips incompatible faces; the exact point on a triangle is parry's
//! projection, which also says whether it lies on an edge or a corner (for the rim test). The
//! unit tests check both queries against brute force. The crate's benchmark
//! (`cargo bench -p psi-fit`) measures the queries; they are a small share of a fit, whose time
//! goes into the factorizations.
//!
//! # Quality and bounds
//!
//! [`fit`] measures the result ([`Quality`], serializable): the distance of every fitted vertex
//! to the target (max and mean, relative to the target's diagonal), the reverse distance of the
//! target's vertices to the fit (coverage), every landmark's residual, the faces whose
//! orientation flipped against the source (`det T_f ≤ 0` for the solved affine map: the face
//! turned over against the way its neighbourhood carries the source), and the worst stretch of a
//! face against the aligned source (`max(σ1, 1/σ2)` of its in-plane map). A fit that exceeds
//! one of its [`Bounds`] is an error, [`FitError::OutOfBounds`], that names each failed bound and
//! the region of the worst elements as source vertex ids.
//!
//! # Landmarks files
//!
//! [`LandmarkFile`] reads the `psi fit --landmarks` format: one pair a line, `source_vertex
//! target_vertex` or `source_vertex x y z`, with `#` comments; every bad line is reported with
//! its number.

#![deny(missing_docs)]

mod deformation;
mod landmarks;
mod quality;
mod similarity;
mod surface;

pub use deformation::SystemError;
pub use landmarks::{
    Landmark, LandmarkEntry, LandmarkError, LandmarkFile, LandmarkProblem, LandmarkTarget,
};
pub use quality::{Bounds, LandmarkResidual, Measure, Quality, Violation};
pub use similarity::{MIN_LANDMARKS, Similarity, SimilarityError};
pub use surface::{NoSurface, SurfacePoint, TargetSurface};

use std::fmt;

use psi_mesh::{DVec3, TriMesh};
use serde::Serialize;

use crate::deformation::Deformation;
use crate::quality::Measures;

/// How to fit.
#[derive(Debug, Clone, PartialEq)]
pub struct FitOptions {
    /// `w_S`, the smoothness weight between neighbouring faces' maps.
    pub smoothness: f64,
    /// `w_I`, the weight that keeps each face's map near the identity.
    pub identity: f64,
    /// `w_C` of the rounds after the first (landmarks-only) one, in order. The default is the
    /// paper's rise from 1 to 5000 in four steps, then two more rounds at 5000 (which reuse the
    /// factorization when the same vertices find closest points).
    pub closest_weights: Vec<f64>,
    /// Closest points farther than this fraction of the target's diagonal are ignored.
    pub max_distance: f64,
    /// The bounds a fit must keep.
    pub bounds: Bounds,
    /// Threads for the closest-point queries and the factorizations.
    pub threads: usize,
}

impl Default for FitOptions {
    fn default() -> Self {
        Self {
            smoothness: 1.0,
            identity: 0.001,
            closest_weights: vec![1.0, 20.0, 300.0, 5000.0, 5000.0, 5000.0],
            max_distance: 0.1,
            bounds: Bounds::default(),
            threads: 1,
        }
    }
}

/// The landmark weight, relative to the largest closest-point weight.
const LANDMARK_WEIGHT: f64 = 1e4;

/// A pull of every unknown towards its previous value, tiny against every other term: it keeps
/// a source component without landmarks where it is until closest points reach it.
const PROXIMAL_WEIGHT: f64 = 1e-4;

/// A fitted mesh: the target's shape with the source's connectivity.
#[derive(Debug, Clone, PartialEq)]
pub struct Fit {
    /// One position per source vertex, in the target's coordinates. Vertices on no face of the
    /// source (nor on a non-degenerate one) follow the initial similarity.
    pub positions: Vec<DVec3>,
    /// What the fit measures.
    pub quality: Quality,
    /// The initial similarity from the landmarks.
    pub similarity: Similarity,
    /// One entry per round.
    pub rounds: Vec<Round>,
    /// Unknowns per coordinate (vertices and one fourth vertex per face).
    pub unknowns: usize,
    /// Non-zeros of the Cholesky factor.
    pub factor_nonzeros: usize,
}

/// What one round did.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Round {
    /// Its closest-point weight (0 for the landmarks-only round).
    pub weight: f64,
    /// Vertices that had a compatible closest point.
    pub matched: usize,
    /// The largest distance a vertex moved in this round, as a fraction of the diagonal.
    pub moved: f64,
}

/// A fit that failed its bounds: the measures and what is wrong where.
#[derive(Debug, Clone, PartialEq)]
pub struct Rejected {
    /// The fit, for inspection (not to be written).
    pub fit: Fit,
    /// Each failed bound.
    pub violations: Vec<Violation>,
}

impl fmt::Display for Rejected {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "the fit fails its bounds:")?;
        for v in &self.violations {
            write!(f, "\n  {v}")?;
        }
        Ok(())
    }
}

/// Why [`fit`] failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FitError {
    /// Every face of the source is degenerate (or it has none).
    #[error("the source has no face with an area ({faces} faces)")]
    NoSourceFaces {
        /// The source's face count.
        faces: usize,
    },
    /// A landmark names a source vertex that does not exist.
    #[error(
        "landmark {index}: source vertex {vertex} does not exist (the source has {count} vertices)"
    )]
    LandmarkOutOfRange {
        /// Position of the landmark in the list.
        index: usize,
        /// The vertex it names.
        vertex: u32,
        /// The source's vertex count.
        count: usize,
    },
    /// A landmark names a source vertex that is on no face with an area.
    #[error("landmark {index}: source vertex {vertex} is on no face with an area")]
    LandmarkUnused {
        /// Position of the landmark in the list.
        index: usize,
        /// The vertex it names.
        vertex: u32,
    },
    /// Two landmarks name one source vertex.
    #[error("landmarks {first} and {second} both name source vertex {vertex}")]
    DuplicateLandmark {
        /// The earlier landmark.
        first: usize,
        /// The later one.
        second: usize,
        /// The vertex.
        vertex: u32,
    },
    /// A landmark's target point is not finite.
    #[error("landmark {index}: the target point is not finite")]
    NonFiniteLandmark {
        /// Position of the landmark in the list.
        index: usize,
    },
    /// No similarity fits the landmarks.
    #[error(transparent)]
    Similarity(#[from] SimilarityError),
    /// A solve failed.
    #[error(transparent)]
    Solve(#[from] SystemError),
    /// The fit exceeds its bounds.
    #[error("{0}")]
    OutOfBounds(Box<Rejected>),
}

/// Fits `source` onto `target`: the target's shape with the source's connectivity, from the
/// landmarks (see the crate documentation for the method). Returns the fit when it keeps
/// `options.bounds`, [`FitError::OutOfBounds`] with the measures and the regions otherwise.
///
/// The result is deterministic: the same inputs give the same bits for any thread count.
///
/// # Panics
/// If `options.threads` is 0 or a weight is not finite and positive.
pub fn fit(
    source: &TriMesh,
    target: &TargetSurface,
    landmarks: &[Landmark],
    options: &FitOptions,
) -> Result<Fit, FitError> {
    assert!(options.threads >= 1, "at least one thread");
    assert!(
        [options.smoothness, options.identity, options.max_distance]
            .iter()
            .chain(&options.closest_weights)
            .all(|w| w.is_finite() && *w > 0.0),
        "weights and the distance bound are finite and positive"
    );
    let degenerate = source.degenerate_faces();
    let mut active = vec![true; source.face_count()];
    for &f in &degenerate {
        active[f as usize] = false;
    }
    if degenerate.len() == source.face_count() {
        return Err(FitError::NoSourceFaces {
            faces: source.face_count(),
        });
    }
    check_landmarks(source, &active, landmarks)?;
    let from: Vec<DVec3> = landmarks
        .iter()
        .map(|l| source.positions()[l.source as usize])
        .collect();
    let to: Vec<DVec3> = landmarks.iter().map(|l| l.target).collect();
    let similarity = Similarity::fit(&from, &to)?;

    // Coordinates in which the target's diagonal is 1, centred on its box.
    let diagonal = target.diagonal();
    let (lo, hi) = target
        .mesh()
        .bounds()
        .expect("a target surface has vertices");
    let center = 0.5 * (lo + hi);
    let unit = |p: DVec3| (p - center) / diagonal;
    let back = |p: DVec3| p * diagonal + center;
    let aligned: Vec<DVec3> = source
        .positions()
        .iter()
        .map(|&p| unit(similarity.apply(p)))
        .collect();
    let faces = source.faces();
    let par = if options.threads > 1 {
        faer::Par::rayon(options.threads)
    } else {
        faer::Par::Seq
    };
    let mut system = Deformation::new(
        &aligned,
        faces,
        &active,
        (options.smoothness, options.identity),
        par,
    )?;
    let unknowns = system.unknowns();
    let mut x = system.initial(&aligned, faces);
    let vertex_vars: Vec<(usize, usize)> = (0..source.vertex_count())
        .filter_map(|v| system.vertex_var(v).map(|u| (v, u)))
        .collect();
    let landmark_weight =
        LANDMARK_WEIGHT * options.closest_weights.iter().copied().fold(1.0, f64::max);
    let landmark_at: Vec<(usize, DVec3)> = landmarks
        .iter()
        .map(|l| {
            let u = system
                .vertex_var(l.source as usize)
                .expect("checked: landmarks are on active faces");
            (u, unit(l.target))
        })
        .collect();

    let mut rounds = Vec::with_capacity(options.closest_weights.len() + 1);
    let mut positions = aligned.clone();
    let mut matched_last = vertex_vars.len();
    for &weight in std::iter::once(&0.0).chain(&options.closest_weights) {
        let mut weights = vec![PROXIMAL_WEIGHT; unknowns];
        let mut targets: Vec<DVec3> = x.iter().map(|&p| PROXIMAL_WEIGHT * p).collect();
        for &(u, m) in &landmark_at {
            weights[u] += landmark_weight;
            targets[u] += landmark_weight * m;
        }
        let mut matched = 0;
        if weight > 0.0 {
            let normals = psi_mesh::vertex_normals(&positions, faces);
            let max = options.max_distance * diagonal;
            let hits = parallel_map(vertex_vars.len(), options.threads, |i| {
                let (v, u) = vertex_vars[i];
                target.closest_compatible(back(x[u]), normals[v], max)
            });
            for (&(_, u), hit) in vertex_vars.iter().zip(&hits) {
                if let Some(hit) = hit {
                    weights[u] += weight;
                    targets[u] += weight * unit(hit.point);
                    matched += 1;
                }
            }
            matched_last = matched;
        }
        let next = system.solve(&weights, &targets)?;
        let moved = next
            .iter()
            .zip(&x)
            .map(|(a, b)| a.distance(*b))
            .fold(0.0, f64::max);
        x = next;
        for &(v, u) in &vertex_vars {
            positions[v] = x[u];
        }
        rounds.push(Round {
            weight,
            matched,
            moved,
        });
    }

    let fitted: Vec<DVec3> = positions.iter().map(|&p| back(p)).collect();
    let flipped_active = system.flipped(&x);
    let mut flipped = vec![false; faces.len()];
    let mut stretch = vec![None; faces.len()];
    for (i, &f) in system.active_faces().iter().enumerate() {
        let f = f as usize;
        flipped[f] = flipped_active[i];
        let tri = faces[f];
        stretch[f] = Some(quality::stretch(
            tri.map(|v| aligned[v as usize]),
            tri.map(|v| positions[v as usize]),
        ));
    }
    let distances = parallel_map(vertex_vars.len(), options.threads, |i| {
        let v = vertex_vars[i].0;
        target.closest(fitted[v]).distance / diagonal
    });
    let mut distance = vec![None; source.vertex_count()];
    for (&(v, _), &d) in vertex_vars.iter().zip(&distances) {
        distance[v] = Some(d);
    }
    let (worst_vertex, distance_max) = vertex_vars
        .iter()
        .zip(&distances)
        .map(|(&(v, _), &d)| (v as u32, d))
        .fold((0, 0.0), |best, c| if c.1 > best.1 { c } else { best });
    let distance_mean = distances.iter().sum::<f64>() / distances.len().max(1) as f64;
    let (stretch_worst_face, stretch_max) = stretch
        .iter()
        .enumerate()
        .filter_map(|(f, s)| s.map(|s| (f as u32, s)))
        .fold((0, 0.0), |best, c| if c.1 > best.1 { c } else { best });
    let (coverage_max, coverage_mean) =
        quality::coverage(source, &fitted, target, diagonal, options.threads)
            .unwrap_or((f64::INFINITY, f64::INFINITY));
    let quality = Quality {
        diagonal,
        distance_max,
        distance_mean,
        distance_worst_vertex: worst_vertex,
        coverage_max,
        coverage_mean,
        landmarks: landmarks
            .iter()
            .map(|l| LandmarkResidual {
                source: l.source,
                residual: fitted[l.source as usize].distance(l.target) / diagonal,
            })
            .collect(),
        flipped_faces: flipped_active.iter().filter(|&&f| f).count(),
        faces: system.active_faces().len(),
        stretch_max,
        stretch_worst_face,
        matched: matched_last as f64 / vertex_vars.len().max(1) as f64,
    };
    let measures = Measures {
        faces,
        distance,
        stretch,
        flipped,
    };
    let violations = measures.violations(&quality, &options.bounds);
    let mut positions = fitted;
    for v in 0..source.vertex_count() {
        if system.vertex_var(v).is_none() {
            positions[v] = similarity.apply(source.positions()[v]);
        }
    }
    let fit = Fit {
        positions,
        quality,
        similarity,
        rounds,
        unknowns,
        factor_nonzeros: system.factor_nonzeros(),
    };
    if violations.is_empty() {
        Ok(fit)
    } else {
        Err(FitError::OutOfBounds(Box::new(Rejected {
            fit,
            violations,
        })))
    }
}

/// Landmarks name distinct source vertices on active faces and finite points.
fn check_landmarks(
    source: &TriMesh,
    active: &[bool],
    landmarks: &[Landmark],
) -> Result<(), FitError> {
    let mut on_active = vec![false; source.vertex_count()];
    for (tri, _) in source.faces().iter().zip(active).filter(|(_, a)| **a) {
        for &v in tri {
            on_active[v as usize] = true;
        }
    }
    let mut first = std::collections::HashMap::new();
    for (index, l) in landmarks.iter().enumerate() {
        let Some(&used) = on_active.get(l.source as usize) else {
            return Err(FitError::LandmarkOutOfRange {
                index,
                vertex: l.source,
                count: source.vertex_count(),
            });
        };
        if !used {
            return Err(FitError::LandmarkUnused {
                index,
                vertex: l.source,
            });
        }
        if !l.target.is_finite() {
            return Err(FitError::NonFiniteLandmark { index });
        }
        if let Some(&earlier) = first.get(&l.source) {
            return Err(FitError::DuplicateLandmark {
                first: earlier,
                second: index,
                vertex: l.source,
            });
        }
        first.insert(l.source, index);
    }
    Ok(())
}

/// `f(0) … f(n − 1)` computed on up to `threads` scoped threads, in order.
pub(crate) fn parallel_map<T: Send>(
    n: usize,
    threads: usize,
    f: impl Fn(usize) -> T + Sync,
) -> Vec<T> {
    let threads = threads.clamp(1, n.max(1));
    if threads == 1 {
        return (0..n).map(f).collect();
    }
    let chunk = n.div_ceil(threads);
    std::thread::scope(|scope| {
        let f = &f;
        let handles: Vec<_> = (0..threads)
            .map(|t| {
                scope.spawn(move || {
                    (t * chunk..((t + 1) * chunk).min(n))
                        .map(f)
                        .collect::<Vec<T>>()
                })
            })
            .collect();
        handles
            .into_iter()
            .flat_map(|h| h.join().expect("a query thread does not panic"))
            .collect()
    })
}
