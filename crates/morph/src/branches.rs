//! Rotation branches: which way round, and how many times, each face turns.
//!
//! [`FaceTransforms::between`] stores each face's rotation as the *shortest* rotation vector
//! `ω` (`|ω| ≤ π`, the logarithm of the rotation), and the interpolator turns a face by
//! `R(hω)`. Every vector `ω + 2πk ω̂` (`k` an integer) is the same rotation at `h = 1`, but a
//! different path in between. Where a part turns by about half a turn or more, the shortest choice
//! flips between neighbouring faces (one takes 179° one way, its neighbour 179° the other way) and
//! the in-between shape tears; where a part turns by more than half a turn the shortest choice
//! goes the wrong way round.
//!
//! [`consistent_rotations`] chooses one branch per face so that neighbouring faces' rotation
//! vectors are close, by a deterministic traversal of the face adjacency graph
//! ([`Adjacency::of_faces`]):
//!
//! 1. Faces that have no transform ([`FaceTransforms::is_singular`]) are left out of the graph
//!    and keep their (zero) vector.
//! 2. Each connected component of the remaining faces is seeded at its least-turning face
//!    (smallest `|ω|`, lowest index on ties), which keeps its shortest vector: that face's
//!    rotation is the best determined one of the component.
//! 3. From the seed, faces are placed in the order of a maximum spanning tree of the graph with
//!    edges weighted by rotation similarity (Prim's algorithm; the distance of an edge is the
//!    chord `min(|q_f − q_g|, |q_f + q_g|)` between the faces' unit quaternions, which does not
//!    depend on the branch; ties go to the lower face index). Faces that agree best are thus
//!    joined first, and a face whose rotation is far from all its neighbours' (a flipped or
//!    sliver face) is placed last, from its most similar neighbour, and cannot steer the branch
//!    of the rest.
//! 4. A face placed from a neighbour with vector `p` takes the branch nearest to `p`: for
//!    `ω = θ ω̂`, `k = round((ω̂·p − θ) / 2π)`, but only if the face itself or that neighbour
//!    turns by more than [`LARGE_TURN`] (`θ > 170°` or `|p| > 170°`); otherwise it keeps its
//!    shortest vector. The branch is ambiguous only near half a turn: a rotation field that
//!    really goes past π passes through faces beyond 170° (given neighbouring faces within 20° of
//!    each other), and from there on carries its branch along; shortest vectors that jump by more
//!    than π between two faces that both turn by less than 170° are a discontinuity of the
//!    field (crumpled or folded faces of captured data), which no branch repairs.
//!
//! So the result is exactly the input, bit for bit, on every pair where no face turns by more
//! than [`LARGE_TURN`], and on every face whose chosen `k` is 0.
//!
//! *Time.* In a key sequence A → B → C the transforms of B → C are taken relative to B, so
//! spatial consistency already carries each pair; what is left free is the overall "which way
//! round" of a component whose least-turning face is itself ambiguous (it turns by more than
//! [`LARGE_TURN`], e.g. a separate part or a whole body half-turning rigidly at every key). With
//! a reference field (the consistent vectors of the previous pair A → B), such a seed takes
//! whichever of its two ways round (`ω` or `ω − 2π ω̂`) is nearer to the reference vector of that
//! face, so the part keeps turning the way it turned before instead of swinging back; the rest of
//! the component follows by the traversal. A seed that turns by less than [`LARGE_TURN`] is well
//! determined and ignores the reference: a genuine reversal of direction between keys stays a
//! reversal.
//!
//! *Extra turns.* No face-local choice can see a rotation beyond a full turn that is not spread
//! over many faces (a wheel spinning by 400° looks like 40°); [`add_turns`] adds deliberate full
//! turns to a set of faces, `ω + 2π·turns·ω̂` (the per-region `turns` override).
//!
//! *Checks.* [`large_turns`] counts and locates the faces of a pair that turn by more than a
//! threshold, for `psi check`.

use std::cmp::Ordering;
use std::f64::consts::{PI, TAU};
use std::fmt;

use glam::{DQuat, DVec3};
use psi_mesh::{Adjacency, TriMesh};

use crate::FaceTransforms;

/// 170° in radians: a face turning by more than this is near the ambiguity of the shortest
/// representation at 180°. It is the threshold of [`large_turns`] in `psi check`, and, in
/// [`consistent_rotations`], the angle beyond which a face (or the neighbour it is reached from)
/// may take another branch, and beyond which a seed face is ambiguous in time.
pub const LARGE_TURN: f64 = 170.0 * (PI / 180.0);

/// How many face indices a [`TurnReport`] lists.
const LISTED_FACES: usize = 10;

/// How many patches a [`TurnReport`] describes.
const LISTED_PATCHES: usize = 5;

/// Which branch `ω + 2πk ω̂` of each face's rotation the interpolation follows.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum RotationBranch {
    /// The shortest rotation vector of every face (`|ω| ≤ π`), as in the paper; tears where a
    /// part turns by about half a turn or more.
    #[default]
    Shortest,
    /// Branches continuous across neighbouring faces and, in a key sequence, from one pair to
    /// the next ([`consistent_rotations`]); identical to [`RotationBranch::Shortest`], bit for bit, on a pair where no
    /// face turns by more than [`LARGE_TURN`].
    Consistent,
}

impl RotationBranch {
    /// Applies the choice to transforms with shortest rotation vectors (as made by
    /// [`FaceTransforms::between`]); `graph` gives the models' face graph
    /// ([`Adjacency::of_faces`], asked for only by the consistent choice) and `before` is the
    /// rotation field of the previous pair of a key sequence, the time reference of
    /// [`consistent_rotations`].
    ///
    /// # Panics
    /// If the graph's node count differs from the transforms' face count.
    pub(crate) fn choose<'a>(
        self,
        graph: impl FnOnce() -> &'a Adjacency,
        mut transforms: FaceTransforms,
        before: Option<&[DVec3]>,
    ) -> FaceTransforms {
        if self == RotationBranch::Consistent {
            let rotations = consistent_rotations(graph(), &transforms, before);
            transforms.set_rotations(rotations);
        }
        transforms
    }
}

/// Distance between two rotations given as unit quaternions, independent of their signs.
fn chord(a: DQuat, b: DQuat) -> f64 {
    (a - b).length().min((a + b).length())
}

/// The branch `ω + 2πk ω̂` of `omega` nearest to `target`, with `k` limited to `ks`; `omega`
/// itself (bit for bit) when that is `k = 0` or when `omega` is zero (no axis).
fn nearest_branch(omega: DVec3, target: DVec3, ks: (f64, f64)) -> DVec3 {
    let theta = omega.length();
    if theta == 0.0 {
        return omega;
    }
    let axis = omega / theta;
    let k = ((axis.dot(target) - theta) / TAU).round().clamp(ks.0, ks.1);
    if k == 0.0 {
        omega
    } else {
        axis * (theta + TAU * k)
    }
}

/// Rotation vectors, one per face, that are continuous across neighbouring faces: each face's
/// shortest vector of `transforms` moved to the branch `ω + 2πk ω̂` chosen by the traversal of the
/// module documentation over the face graph `graph` ([`Adjacency::of_faces`]). Singular faces
/// keep their vector and do not connect their neighbours.
///
/// `previous`, the consistent vectors of the preceding pair of a key sequence (one per face),
/// decides which way round a component turns when its least-turning face turns by more than
/// [`LARGE_TURN`]; without it such a seed keeps its shortest vector.
///
/// Deterministic: the same input gives the same bits. `exp` of every output vector is the input
/// rotation, so the end points of an interpolation stay exact. Where no face turns by more than
/// [`LARGE_TURN`] the output is the input, bit for bit.
///
/// # Panics
/// If `graph` or `previous` has another face count than `transforms`.
pub fn consistent_rotations(
    graph: &Adjacency,
    transforms: &FaceTransforms,
    previous: Option<&[DVec3]>,
) -> Vec<DVec3> {
    let m = transforms.face_count();
    assert_eq!(graph.node_count(), m, "one graph node per face");
    if let Some(p) = previous {
        assert_eq!(p.len(), m, "one previous rotation per face");
    }
    let shortest = transforms.rotations();
    let angle: Vec<f64> = shortest.iter().map(|w| w.length()).collect();
    let quats: Vec<DQuat> = shortest
        .iter()
        .map(|&w| DQuat::from_scaled_axis(w))
        .collect();
    // The faces adjacent to `f` that have a transform.
    let links = |f: usize| {
        graph
            .neighbours(f)
            .iter()
            .map(|&g| g as usize)
            .filter(|&g| !transforms.is_singular(g))
    };
    // Links between faces with a transform, as long as the chord between their rotations.
    let distance =
        |f: usize, g: usize| (!transforms.is_singular(g)).then(|| chord(quats[f], quats[g]));
    let mut out = shortest.to_vec();
    let mut seen = vec![false; m];
    let mut placed = vec![false; m];
    let mut stack = Vec::new();
    for start in 0..m {
        if seen[start] || transforms.is_singular(start) {
            continue;
        }
        // The component of `start`, and its least-turning face.
        seen[start] = true;
        stack.push(start);
        let mut seed = start;
        while let Some(f) = stack.pop() {
            if angle[f] < angle[seed] || (angle[f] == angle[seed] && f < seed) {
                seed = f;
            }
            for g in links(f) {
                if !seen[g] {
                    seen[g] = true;
                    stack.push(g);
                }
            }
        }
        if let Some(reference) = previous.filter(|_| angle[seed] > LARGE_TURN) {
            out[seed] = nearest_branch(shortest[seed], reference[seed], (-1.0, 0.0));
        }
        // Prim's algorithm from the seed, the most similar neighbour first.
        graph.spanning_order(seed, &mut placed, distance, |from, to| {
            // Only a rotation near or beyond half a turn, of this face or of the one it is
            // reached from, can call for another branch.
            let target = out[from];
            if angle[to] > LARGE_TURN || target.length() > LARGE_TURN {
                out[to] = nearest_branch(shortest[to], target, (f64::NEG_INFINITY, f64::INFINITY));
            }
        });
    }
    out
}

/// Adds `turns` full turns to the rotation of each face in `faces`: `ω ← ω + 2π·turns·ω̂`, the
/// same rotation at the end point, turned `turns` more times on the way (negative: fewer, or the
/// other way round). A zero vector has no axis and is left unchanged.
///
/// The override is per face: where the set borders faces without the extra turns, the extra turns
/// happen across that border, so the set should hold the whole part that turns (a separate
/// component, or everything beyond a joint).
///
/// # Panics
/// If a face index is out of range.
pub fn add_turns(rotations: &mut [DVec3], faces: &[u32], turns: i32) {
    for &f in faces {
        let w = &mut rotations[f as usize];
        let theta = w.length();
        if theta > 0.0 {
            *w += *w * (TAU * f64::from(turns) / theta);
        }
    }
}

/// A connected group of faces that turn by more than the threshold of a [`TurnReport`].
#[derive(Debug, Clone, PartialEq)]
pub struct TurnPatch {
    /// Number of faces in the patch.
    pub faces: usize,
    /// The face that turns the most.
    pub largest_face: u32,
    /// Its rotation angle, radians.
    pub max_angle: f64,
    /// Area-weighted centroid of the patch on the source model.
    pub centroid: DVec3,
    /// Lower corner of the patch's bounding box on the source model.
    pub min: DVec3,
    /// Upper corner of the patch's bounding box on the source model.
    pub max: DVec3,
}

/// Faces of a pair that turn by more than a threshold, and where they are (for `psi check`).
#[derive(Debug, Clone, PartialEq)]
pub struct TurnReport {
    /// The threshold, radians.
    pub threshold: f64,
    /// Number of faces of the models.
    pub face_count: usize,
    /// Number of faces that turn by more than the threshold.
    pub count: usize,
    /// The largest rotation angle of any face, radians (0 without faces).
    pub max_angle: f64,
    /// Up to 10 of the faces beyond the threshold, the largest angle first (lowest index on
    /// ties).
    pub largest: Vec<u32>,
    /// Number of connected patches (over shared edges) that the faces beyond the threshold form.
    pub patch_count: usize,
    /// Up to 5 patches, the largest first (most faces, then largest angle, then lowest face).
    pub patches: Vec<TurnPatch>,
}

impl fmt::Display for TurnReport {
    /// One line, e.g. `5512 of 55152 faces turn by more than 170° (up to 180.0°) in 3 patches:
    /// 5100 faces around (0.1, 1.2, 0.0), box (…)–(…), most at face 881 (180.0°); …`.
    fn fmt(&self, out: &mut fmt::Formatter<'_>) -> fmt::Result {
        let deg = f64::to_degrees;
        write!(
            out,
            "{} of {} faces turn by more than {:.0}° (up to {:.1}°)",
            self.count,
            self.face_count,
            deg(self.threshold),
            deg(self.max_angle)
        )?;
        if self.patch_count == 0 {
            return Ok(());
        }
        write!(
            out,
            " in {} patch{}:",
            self.patch_count,
            if self.patch_count == 1 { "" } else { "es" }
        )?;
        let v = |p: DVec3| format!("({:.4}, {:.4}, {:.4})", p.x, p.y, p.z);
        for (i, p) in self.patches.iter().enumerate() {
            write!(
                out,
                "{} {} face{} around {}, box {}–{}, most at face {} ({:.1}°)",
                if i == 0 { "" } else { ";" },
                p.faces,
                if p.faces == 1 { "" } else { "s" },
                v(p.centroid),
                v(p.min),
                v(p.max),
                p.largest_face,
                deg(p.max_angle)
            )?;
        }
        if self.patch_count > self.patches.len() {
            write!(out, "; and {} more", self.patch_count - self.patches.len())?;
        }
        Ok(())
    }
}

/// The faces whose rotation from `source` to `target` (the shortest angle of
/// [`FaceTransforms::between`], in `[0, π]`) exceeds `threshold` radians, counted and located on
/// `source`. Use [`LARGE_TURN`] for the warning of `psi check`: such faces are where the shortest
/// choice may tear and where the consistent choice matters.
///
/// # Panics
/// If the models have different face counts.
pub fn large_turns(source: &TriMesh, target: &TriMesh, threshold: f64) -> TurnReport {
    let transforms = FaceTransforms::between(source, target);
    let angle: Vec<f64> = transforms.rotations().iter().map(|w| w.length()).collect();
    let m = angle.len();
    let beyond: Vec<bool> = angle.iter().map(|&a| a > threshold).collect();
    let by_angle = |a: &u32, b: &u32| {
        angle[*b as usize]
            .total_cmp(&angle[*a as usize])
            .then(a.cmp(b))
    };
    let mut largest: Vec<u32> = (0..m as u32).filter(|&f| beyond[f as usize]).collect();
    let count = largest.len();
    largest.sort_unstable_by(by_angle);
    largest.truncate(LISTED_FACES);

    let graph = Adjacency::of_faces(source.faces());
    let mut seen = vec![false; m];
    let mut patches = Vec::new();
    for start in 0..m {
        if seen[start] || !beyond[start] {
            continue;
        }
        seen[start] = true;
        let mut stack = vec![start];
        let mut members = Vec::new();
        while let Some(f) = stack.pop() {
            members.push(f as u32);
            for &g in graph.neighbours(f) {
                let g = g as usize;
                if beyond[g] && !seen[g] {
                    seen[g] = true;
                    stack.push(g);
                }
            }
        }
        patches.push(patch(source, &members, &by_angle, &angle));
    }
    let patch_count = patches.len();
    patches.sort_by(|a, b| {
        b.faces
            .cmp(&a.faces)
            .then(b.max_angle.total_cmp(&a.max_angle))
            .then(a.largest_face.cmp(&b.largest_face))
    });
    patches.truncate(LISTED_PATCHES);
    TurnReport {
        threshold,
        face_count: m,
        count,
        max_angle: angle.iter().copied().fold(0.0, f64::max),
        largest,
        patch_count,
        patches,
    }
}

/// Describes one patch of faces on `mesh`.
fn patch(
    mesh: &TriMesh,
    members: &[u32],
    by_angle: &impl Fn(&u32, &u32) -> Ordering,
    angle: &[f64],
) -> TurnPatch {
    let largest_face = *members
        .iter()
        .min_by(|a, b| by_angle(a, b))
        .expect("a patch has a face");
    let mut weighted = DVec3::ZERO;
    let mut area = 0.0;
    let mut plain = DVec3::ZERO;
    let first = mesh.corners(members[0] as usize)[0];
    let (mut min, mut max) = (first, first);
    for &f in members {
        let corners = mesh.corners(f as usize);
        let c = (corners[0] + corners[1] + corners[2]) / 3.0;
        let a = 0.5 * mesh.face_cross(f as usize).length();
        weighted += a * c;
        area += a;
        plain += c;
        for p in corners {
            min = min.min(p);
            max = max.max(p);
        }
    }
    let centroid = if area > 0.0 {
        weighted / area
    } else {
        plain / members.len() as f64
    };
    TurnPatch {
        faces: members.len(),
        largest_face,
        max_angle: angle[largest_face as usize],
        centroid,
        min,
        max,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rotation::exp_rotation;

    fn max_abs(m: glam::DMat3) -> f64 {
        m.to_cols_array()
            .iter()
            .map(|v| v.abs())
            .fold(0.0, f64::max)
    }

    #[test]
    fn every_branch_is_the_same_rotation() {
        let w = DVec3::new(0.3, -1.2, 2.1);
        let axis = w.normalize();
        for k in [-2.0, -1.0, 1.0, 3.0] {
            let b = w + axis * (TAU * k);
            assert!(max_abs(exp_rotation(b) - exp_rotation(w)) < 1e-14, "{k}");
        }
    }

    #[test]
    fn nearest_branch_keeps_k_zero_bitwise_and_flips_near_pi() {
        let w = DVec3::new(-3.1, 0.0, 0.0);
        assert_eq!(
            nearest_branch(w, DVec3::new(-2.0, 0.1, 0.0), (-9.0, 9.0)),
            w
        );
        let other = nearest_branch(w, DVec3::new(3.1, 0.0, 0.0), (-9.0, 9.0));
        assert!((other - DVec3::new(TAU - 3.1, 0.0, 0.0)).length() < 1e-15);
        let far = nearest_branch(w, DVec3::new(-9.0, 0.0, 0.0), (-9.0, 9.0));
        assert!((far - DVec3::new(-3.1 - TAU, 0.0, 0.0)).length() < 1e-14);
        assert_eq!(
            nearest_branch(DVec3::ZERO, DVec3::X, (-9.0, 9.0)),
            DVec3::ZERO
        );
    }

    #[test]
    fn turns_add_full_turns_along_the_axis() {
        let mut w = vec![DVec3::new(0.0, 0.0, 1.0), DVec3::ZERO, DVec3::X];
        add_turns(&mut w, &[0, 1], 1);
        assert!((w[0] - DVec3::new(0.0, 0.0, 1.0 + TAU)).length() < 1e-15);
        assert_eq!(w[1], DVec3::ZERO);
        assert_eq!(w[2], DVec3::X);
        add_turns(&mut w, &[0], -2);
        assert!((w[0] - DVec3::new(0.0, 0.0, 1.0 - TAU)).length() < 1e-14);
    }
}
