//! The vertex-wise linear blend of a frame: the linear method's result, and the positions the
//! translation rule and the anchors refer to. The blends and rig frames of a panel are summed
//! together, one SIMD lane per frame.

use glam::DVec3;
use psi_ops::FRAMES_PER_PANEL;

use crate::assembly::each;
use crate::field::Fields;
use crate::{FrameSpec, Mix};
use psi_ops::simd8::{Simd8, WithSimd8};

/// Lanes per vector: one per frame of a panel.
const N: usize = FRAMES_PER_PANEL;

/// Vertices per block of [`LinearBlends`] (its sums, three vectors a vertex: 24 KiB, within the
/// L1 cache).
const BLOCK: usize = 128;

impl Fields {
    /// The vertex-wise linear blends of `specs` (at most [`FRAMES_PER_PANEL`]) into `outs` (one
    /// buffer per spec, replacing what it holds): `(1 − h) V_s + h V_t` for a two-model frame,
    /// `Σ w_k V_k` for a blend or a rig frame, plus `w (V_e − V_0)` for an edit. The blends and
    /// rig frames are summed side by side ([`LinearBlends`]); each adds its models' terms in
    /// model order, so a spec's blend has the same bits whatever specs it is computed with.
    pub(crate) fn linear_into(&self, specs: &[FrameSpec], outs: &mut [Vec<DVec3>]) {
        let pos = |k: usize| self.models[k].mesh.positions();
        let n = pos(0).len();
        let mut blends: [Option<Vec<(usize, f64)>>; N] = Default::default();
        for (l, (spec, out)) in specs.iter().zip(outs.iter_mut()).enumerate() {
            out.clear();
            match &spec.mix {
                Mix::Pair { source, target, h } => out.extend(
                    pos(*source)
                        .iter()
                        .zip(pos(*target))
                        .enumerate()
                        .map(|(v, (a, b))| a.lerp(*b, h.vertex(v))),
                ),
                mix => {
                    out.reserve(n);
                    blends[l] = mix.model_weights();
                }
            }
        }
        if blends.iter().any(Option::is_some) {
            let op = LinearBlends {
                fields: self,
                blends: &blends,
                outs: &mut *outs,
            };
            psi_ops::simd8::dispatch(op, specs.len() == 1);
        }
        for (spec, out) in specs.iter().zip(outs) {
            if let Some(edit) = &spec.edit {
                for ((o, e), r) in out.iter_mut().zip(pos(edit.model)).zip(pos(0)) {
                    *o += edit.weight * (*e - *r);
                }
            }
        }
    }
}

/// Writes `Σ w_k V_k` of the blends and rig frames of a panel (lane `l` for the model weights
/// `blends[l]`) to their (empty) buffers. Per lane the sum starts at `+0` and adds each term as a
/// product then a sum, in model order, with `0 · V_k` for the models only other lanes weigh,
/// which leaves its bits as they are (a sum that starts at `+0` and adds products never becomes
/// `−0`): every lane gets the bits it would get alone.
struct LinearBlends<'a> {
    fields: &'a Fields,
    blends: &'a [Option<Vec<(usize, f64)>>; N],
    outs: &'a mut [Vec<DVec3>],
}

impl WithSimd8 for LinearBlends<'_> {
    #[inline(always)]
    fn run<S: Simd8>(self, simd: S) {
        let Self {
            fields,
            blends,
            outs,
        } = self;
        let mut used: Vec<usize> = blends.iter().flatten().flatten().map(|m| m.0).collect();
        used.sort_unstable();
        used.dedup();
        let models: Vec<(&[DVec3], S::V)> = used
            .iter()
            .map(|&k| {
                let weight = |l: usize| {
                    blends[l]
                        .as_ref()
                        .and_then(|b| b.iter().find(|m| m.0 == k))
                        .map_or(0.0, |m| m.1)
                };
                let weights = simd.load(std::array::from_fn(weight));
                (fields.models[k].mesh.positions(), weights)
            })
            .collect();
        let n = fields.models[0].mesh.vertex_count();
        let zero = simd.splat(0.0);
        let mut sums = [[zero; 3]; BLOCK];
        for start in (0..n).step_by(BLOCK) {
            let block = start..(start + BLOCK).min(n);
            let sums = &mut sums[..block.len()];
            sums.fill([zero; 3]);
            for (positions, w) in &models {
                for (sum, p) in sums.iter_mut().zip(&positions[block.clone()]) {
                    sum[0] = simd.add(sum[0], simd.mul(*w, simd.splat(p.x)));
                    sum[1] = simd.add(sum[1], simd.mul(*w, simd.splat(p.y)));
                    sum[2] = simd.add(sum[2], simd.mul(*w, simd.splat(p.z)));
                }
            }
            for sum in sums.iter() {
                let [x, y, z] = each(*sum, |c| simd.store(c));
                for (l, out) in outs.iter_mut().enumerate() {
                    if blends[l].is_some() {
                        out.push(DVec3::new(x[l], y[l], z[l]));
                    }
                }
            }
        }
    }
}
