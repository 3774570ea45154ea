//! What a frame is: the models it mixes, how, and the edit it carries; which models and pairs
//! it reads; and whether it fits an interpolator's models.

use crate::MorphError;

/// Transition values `h` of a two-model interpolation: 0 is the source, 1 the target.
#[derive(Debug, Clone, PartialEq)]
pub enum Transition {
    /// The same `h` everywhere (global interpolation, `h = t`).
    Uniform(f64),
    /// One `h` per vertex (local interpolation); a face uses the mean of its corners.
    PerVertex(Vec<f64>),
}

impl Transition {
    /// The value of vertex `v`.
    pub(crate) fn vertex(&self, v: usize) -> f64 {
        match self {
            Transition::Uniform(h) => *h,
            Transition::PerVertex(h) => h[v],
        }
    }

    /// The value of face `tri`: the mean of its corners' values.
    #[inline]
    pub(crate) fn face(&self, tri: [u32; 3]) -> f64 {
        match self {
            Transition::Uniform(h) => *h,
            Transition::PerVertex(h) => tri.iter().map(|&v| h[v as usize]).sum::<f64>() / 3.0,
        }
    }
}

/// What a frame mixes.
#[derive(Debug, Clone, PartialEq)]
pub enum Mix {
    /// The paper's two-model interpolation from model `source` to model `target`
    /// (`G_T = H_h J_T(V_source)`); a key sequence is a chain of these.
    Pair {
        /// Index of the source model.
        source: usize,
        /// Index of the target model.
        target: usize,
        /// Transition values.
        h: Transition,
    },
    /// Weighted blend relative to the reference model (model 0):
    /// `G_T = exp(Σ w_k ω_k) (Σ w_k S_k) J_T(V_0)`, one weight per model.
    Blend {
        /// One weight per model, in model order.
        weights: Vec<f64>,
    },
    /// A rig frame: model 0 is the base, every other model a target, and the listed targets
    /// are mixed with their weights, the rest at 0 (sparse: a frame lists its active targets
    /// only). It is the blend with the base's weight `1 − Σ w_k`, so the field is
    /// `exp(Σ w_k ω_k) (I + Σ w_k (S_k − I)) J_T(V_0)` with `R_k S_k` the transform from the
    /// base to target `k`, and the translation follows the linear rig
    /// `V_0 + Σ w_k (V_k − V_0)`. Weights are not normalised: a one-hot weight 1 gives that
    /// target, all zeros the base, weights beyond 1 extrapolate (rotations turn further, in
    /// log space, stretches grow linearly) and negative weights turn and stretch the other way.
    Rig {
        /// `(target, weight)`: model indices from 1, each at most once.
        weights: Vec<(usize, f64)>,
    },
}

impl Mix {
    /// The weight of every model a blend or a rig frame mixes, non-zero ones only, in model
    /// order: a blend's own weights, and for a rig frame the base's `1 − Σ w_k` (summed in the
    /// order listed) and the targets'. `None` for a two-model pair.
    pub fn model_weights(&self) -> Option<Vec<(usize, f64)>> {
        match self {
            Mix::Pair { .. } => None,
            Mix::Blend { weights } => Some(
                weights
                    .iter()
                    .copied()
                    .enumerate()
                    .filter(|(_, w)| *w != 0.0)
                    .collect(),
            ),
            Mix::Rig { weights } => {
                let base = 1.0 - weights.iter().map(|(_, w)| w).sum::<f64>();
                let mut all: Vec<(usize, f64)> = std::iter::once((0, base))
                    .chain(weights.iter().copied())
                    .filter(|(_, w)| *w != 0.0)
                    .collect();
                all.sort_by_key(|&(k, _)| k);
                Some(all)
            }
        }
    }
}

/// A user's edit composed into a frame (paper §4.3): model `model` is an edited copy of the
/// reference model; its per-face transform `D` is applied with weight `weight` as
/// `D_w = R(w ω_D) ((1 − w) I + w S_D)`, before the morph's own transform.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Edit {
    /// Index of the edited model.
    pub model: usize,
    /// Weight of the edit: 0 changes nothing, 1 applies it fully.
    pub weight: f64,
}

/// Everything that defines one frame.
#[derive(Debug, Clone, PartialEq)]
pub struct FrameSpec {
    /// The models mixed.
    pub mix: Mix,
    /// An optional edit composed on top.
    pub edit: Option<Edit>,
}

/// Where time `t` falls in a key sequence whose keys are at `times` (increasing, at least two):
/// the segment `i` (from key `i` to key `i + 1`) and `t`'s place in it, 0 at its start and 1 at
/// its end. Before the first key it is the first segment with a place below 0, after the last
/// the last segment with a place above 1 (a caller clamps, or extrapolates).
pub fn key_segment(times: &[f64], t: f64) -> (usize, f64) {
    let last = times.len() - 1;
    let segment = times[1..last].partition_point(|&k| k <= t).min(last - 1);
    let (t0, t1) = (times[segment], times[segment + 1]);
    (segment, (t - t0) / (t1 - t0))
}

impl FrameSpec {
    /// Global two-model interpolation at `t`.
    pub fn pair(source: usize, target: usize, t: f64) -> Self {
        Self {
            mix: Mix::Pair {
                source,
                target,
                h: Transition::Uniform(t),
            },
            edit: None,
        }
    }

    /// The model pairs `(source, target)` whose per-face transforms the frame reads, each once,
    /// in the order [`Interpolator::prepare`](crate::Interpolator::prepare) takes them: the
    /// mixed pair (or the blend's pairs from the reference model 0 to every other model with a
    /// weight), then an edit's pair from model 0 to the edited model and, for a mixed pair, the
    /// pair from model 0 to its source (the edit acts in the reference's frame). An edit counts
    /// whatever its weight. A model's pair with itself (the identity) is left out.
    pub fn pairs(&self) -> Vec<(usize, usize)> {
        let mut pairs = Vec::new();
        let mut add = |pair: (usize, usize)| {
            if pair.0 != pair.1 && !pairs.contains(&pair) {
                pairs.push(pair);
            }
        };
        match &self.mix {
            Mix::Pair { source, target, .. } => add((*source, *target)),
            mix => {
                for (k, _) in mix.model_weights().unwrap_or_default() {
                    add((0, k));
                }
            }
        }
        if let Some(edit) = &self.edit {
            add((0, edit.model));
            if let Mix::Pair { source, .. } = &self.mix {
                add((0, *source));
            }
        }
        pairs
    }

    /// The models whose positions the frame reads, in increasing order: the mixed pair's two,
    /// or the reference model 0 and every model with a blend weight; with an edit (whatever its
    /// weight), model 0 and the edited model too.
    pub fn models(&self) -> Vec<usize> {
        let mut models = match &self.mix {
            Mix::Pair { source, target, .. } => vec![*source, *target],
            mix => std::iter::once(0)
                .chain(mix.model_weights().unwrap_or_default().iter().map(|m| m.0))
                .collect(),
        };
        if let Some(edit) = &self.edit {
            models.extend([0, edit.model]);
        }
        models.sort_unstable();
        models.dedup();
        models
    }

    /// Checks that the spec fits `model_count` models of `vertex_count` vertices: every model
    /// index names a model, per-vertex values and weights have the right lengths, and every value
    /// is finite.
    pub(crate) fn validate(
        &self,
        model_count: usize,
        vertex_count: usize,
    ) -> Result<(), MorphError> {
        let model = |what, index| MorphError::check_model(what, index, model_count);
        match &self.mix {
            Mix::Pair { source, target, h } => {
                model("source", *source)?;
                model("target", *target)?;
                match h {
                    Transition::Uniform(h) if !h.is_finite() => {
                        return Err(MorphError::NonFiniteInput {
                            what: "transition value",
                        });
                    }
                    Transition::PerVertex(h) if h.len() != vertex_count => {
                        return Err(MorphError::WrongLength {
                            what: "transition values",
                            expected: vertex_count,
                            got: h.len(),
                        });
                    }
                    Transition::PerVertex(h) if h.iter().any(|v| !v.is_finite()) => {
                        return Err(MorphError::NonFiniteInput {
                            what: "transition value",
                        });
                    }
                    _ => {}
                }
            }
            Mix::Blend { weights } => {
                if weights.len() != model_count {
                    return Err(MorphError::WrongLength {
                        what: "blend weights",
                        expected: model_count,
                        got: weights.len(),
                    });
                }
                if weights.iter().any(|w| !w.is_finite()) {
                    return Err(MorphError::NonFiniteInput {
                        what: "blend weight",
                    });
                }
            }
            Mix::Rig { weights } => {
                for (i, &(k, w)) in weights.iter().enumerate() {
                    if k == 0 {
                        return Err(MorphError::RigBase);
                    }
                    model("rig target", k)?;
                    if weights[..i].iter().any(|m| m.0 == k) {
                        return Err(MorphError::RepeatedTarget { index: k });
                    }
                    if !w.is_finite() {
                        return Err(MorphError::NonFiniteInput { what: "rig weight" });
                    }
                }
            }
        }
        if let Some(edit) = &self.edit {
            model("edited model", edit.model)?;
            if !edit.weight.is_finite() {
                return Err(MorphError::NonFiniteInput {
                    what: "edit weight",
                });
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn key_segments_hold_their_times_and_extrapolate_outside() {
        let times = [0.0, 0.25, 1.0];
        assert_eq!(key_segment(&times, 0.0), (0, 0.0));
        assert_eq!(key_segment(&times, 0.125), (0, 0.5));
        assert_eq!(key_segment(&times, 0.25), (1, 0.0));
        assert_eq!(key_segment(&times, 1.0), (1, 1.0));
        assert_eq!(key_segment(&times, -0.25), (0, -1.0));
        assert_eq!(key_segment(&times, 1.75), (1, 2.0));
        assert_eq!(key_segment(&[0.0, 1.0], 0.5), (0, 0.5));
    }

    fn edited(mix: Mix, model: usize, weight: f64) -> FrameSpec {
        FrameSpec {
            mix,
            edit: Some(Edit { model, weight }),
        }
    }

    #[test]
    fn a_spec_names_the_pairs_and_models_it_reads() {
        let pair = FrameSpec::pair(1, 2, 0.5);
        assert_eq!(pair.pairs(), vec![(1, 2)]);
        assert_eq!(pair.models(), vec![1, 2]);
        let blend = Mix::Blend {
            weights: vec![0.5, 0.0, 0.5],
        };
        let spec = FrameSpec {
            mix: blend.clone(),
            edit: None,
        };
        assert_eq!(spec.pairs(), vec![(0, 2)]);
        assert_eq!(spec.models(), vec![0, 2]);
        let with_edit = edited(pair.mix.clone(), 3, 0.0);
        assert_eq!(with_edit.pairs(), vec![(1, 2), (0, 3), (0, 1)]);
        assert_eq!(with_edit.models(), vec![0, 1, 2, 3]);
        let from_reference = edited(FrameSpec::pair(0, 2, 1.0).mix, 3, 1.0);
        assert_eq!(from_reference.pairs(), vec![(0, 2), (0, 3)]);
        assert_eq!(edited(blend, 3, 1.0).pairs(), vec![(0, 2), (0, 3)]);
    }

    #[test]
    fn validation_names_what_does_not_fit() {
        assert_eq!(
            FrameSpec::pair(0, 3, 0.5).validate(3, 4),
            Err(MorphError::NoSuchModel {
                what: "target",
                index: 3,
                count: 3
            })
        );
        let local = FrameSpec {
            mix: Mix::Pair {
                source: 0,
                target: 1,
                h: Transition::PerVertex(vec![0.5; 3]),
            },
            edit: None,
        };
        assert!(matches!(
            local.validate(2, 4),
            Err(MorphError::WrongLength {
                expected: 4,
                got: 3,
                ..
            })
        ));
        assert!(FrameSpec::pair(0, 1, f64::NAN).validate(2, 4).is_err());
        assert!(
            edited(FrameSpec::pair(0, 1, 0.5).mix, 1, 0.5)
                .validate(2, 4)
                .is_ok()
        );
    }
}
