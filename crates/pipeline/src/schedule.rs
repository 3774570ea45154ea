//! The multi-model blending and deformation-composition stages: what each frame mixes.
//!
//! A [`Blender`] says which models a frame at time `t` mixes and how (a [`Mix`]); a
//! [`Composer`] says which edit it carries. Both are chosen by name from the plan in
//! [`blender`] and [`composer`]: a new built-in is a new type and one line there.

use psi_config::{Easing, Keyframe, Mode, Plan, Rest, WeightPolicy};
use psi_morph::{Edit, FrameSpec, Mix, Transition};

/// The value of sorted `keyframes` at `t`: linear between the two keyframes around `t`, the
/// first's before it and the last's after it (the only one's throughout; the default for none,
/// which a plan never has).
pub(crate) fn keyframed<T: Lerp>(keyframes: &[Keyframe<T>], t: f64) -> T {
    let i = keyframes.partition_point(|k| k.at <= t);
    match (i.checked_sub(1).map(|i| &keyframes[i]), keyframes.get(i)) {
        (Some(a), Some(b)) => a.value.lerp(&b.value, (t - a.at) / (b.at - a.at)),
        (Some(k), None) | (None, Some(k)) => k.value.clone(),
        (None, None) => T::default(),
    }
}

/// A value that [`keyframed`] interpolates.
pub(crate) trait Lerp: Clone + Default {
    /// `self + (other − self) s`.
    fn lerp(&self, other: &Self, s: f64) -> Self;
}

impl Lerp for f64 {
    fn lerp(&self, other: &Self, s: f64) -> Self {
        self + (other - self) * s
    }
}

impl Lerp for Vec<f64> {
    fn lerp(&self, other: &Self, s: f64) -> Self {
        self.iter().zip(other).map(|(a, b)| a.lerp(b, s)).collect()
    }
}

/// The time of frame `i` of `frames`: `i / (frames − 1)`, and 0 for a single frame.
pub(crate) fn frame_time(i: usize, frames: usize) -> f64 {
    if frames <= 1 {
        0.0
    } else {
        i as f64 / (frames - 1) as f64
    }
}

/// Multi-model blending: the mix of models at time `t`.
pub(crate) trait Blender: Send + Sync {
    /// The models mixed at `t ∈ [0, 1]`.
    fn mix(&self, t: f64) -> Mix;
    /// The `(source, target)` model pairs whose per-face transforms the frames use (computed
    /// once, before any frame).
    fn pairs(&self) -> Vec<(usize, usize)>;
}

/// Deformation composition: the edit a frame at time `t` carries.
pub(crate) trait Composer: Send + Sync {
    /// The edit at `t`, if any.
    fn edit(&self, t: f64) -> Option<Edit>;
}

/// The blender a plan asks for (the registration point of the built-ins).
pub(crate) fn blender(plan: &Plan, memberships: Vec<Vec<f64>>) -> Box<dyn Blender> {
    match &plan.sequence.mode {
        Mode::Keys {
            keys,
            times,
            easing,
        } => Box::new(KeySequence {
            keys: keys.clone(),
            times: times.clone(),
            easing: *easing,
            local: (!memberships.is_empty()).then(|| Local {
                memberships,
                schedules: plan.regions.iter().map(|r| (r.start, r.end)).collect(),
                rest: plan.sequence.rest,
                easing: *easing,
            }),
        }),
        Mode::Blend { keyframes, policy } => Box::new(WeightedBlend {
            keyframes: keyframes.clone(),
            policy: *policy,
        }),
    }
}

/// The composer a plan asks for; `edited` is the index of the edited mesh among the models.
pub(crate) fn composer(plan: &Plan, edited: Option<usize>) -> Option<Box<dyn Composer>> {
    let (d, model) = (plan.deformation.as_ref()?, edited?);
    Some(Box::new(KeyframedEdit {
        model,
        weight: d.weight.clone(),
    }))
}

/// The spec of the frame at `t`: the blender's mix and the composer's edit.
pub(crate) fn frame_spec(
    blender: &dyn Blender,
    composer: Option<&dyn Composer>,
    t: f64,
) -> FrameSpec {
    FrameSpec {
        mix: blender.mix(t),
        edit: composer.and_then(|c| c.edit(t)),
    }
}

/// A path through models: between consecutive keys the two-model interpolation with the
/// earlier key as source, eased within each segment. With regions (two keys only), every
/// vertex follows its own schedule.
struct KeySequence {
    keys: Vec<usize>,
    times: Vec<f64>,
    easing: Easing,
    local: Option<Local>,
}

/// Per-vertex transition values of a local interpolation.
struct Local {
    memberships: Vec<Vec<f64>>,
    schedules: Vec<(f64, f64)>,
    rest: Rest,
    easing: Easing,
}

impl Local {
    /// `h(v, t)`. Outside every region the rest schedule applies (`h₀ = t` eased, or 0 when
    /// frozen). With total membership `M = Σ m_r` of a vertex: `h = (1 − M) h₀ + Σ m_r h_r`
    /// when `M ≤ 1`, and the membership-weighted mean `Σ m_r h_r / M` where regions overlap
    /// beyond a total of 1.
    fn transition(&self, t: f64) -> Vec<f64> {
        let rest = match self.rest {
            Rest::Global => self.easing.apply(t),
            Rest::Frozen => 0.0,
        };
        let region_h: Vec<f64> = self
            .schedules
            .iter()
            .map(|&(s, e)| self.easing.apply(((t - s) / (e - s)).clamp(0.0, 1.0)))
            .collect();
        let n = self.memberships.first().map_or(0, Vec::len);
        (0..n)
            .map(|v| {
                let mut total = 0.0;
                let mut sum = 0.0;
                for (m, h) in self.memberships.iter().zip(&region_h) {
                    total += m[v];
                    sum += m[v] * h;
                }
                if total <= 1.0 {
                    (1.0 - total) * rest + sum
                } else {
                    sum / total
                }
            })
            .collect()
    }
}

impl Blender for KeySequence {
    fn mix(&self, t: f64) -> Mix {
        let last = self.keys.len() - 1;
        let segment = self.times[1..last]
            .partition_point(|&k| k <= t)
            .min(last - 1);
        let (t0, t1) = (self.times[segment], self.times[segment + 1]);
        let s = ((t - t0) / (t1 - t0)).clamp(0.0, 1.0);
        let h = match &self.local {
            Some(local) => Transition::PerVertex(local.transition(t)),
            None => Transition::Uniform(self.easing.apply(s)),
        };
        Mix::Pair {
            source: self.keys[segment],
            target: self.keys[segment + 1],
            h,
        }
    }

    fn pairs(&self) -> Vec<(usize, usize)> {
        self.keys.windows(2).map(|w| (w[0], w[1])).collect()
    }
}

/// A weighted blend of all models, weights interpolated linearly between keyframes.
struct WeightedBlend {
    keyframes: Vec<Keyframe<Vec<f64>>>,
    policy: WeightPolicy,
}

impl Blender for WeightedBlend {
    fn mix(&self, t: f64) -> Mix {
        let mut weights = keyframed(&self.keyframes, t);
        if self.policy == WeightPolicy::Normalize {
            let sum: f64 = weights.iter().sum();
            weights.iter_mut().for_each(|w| *w /= sum);
        }
        Mix::Blend { weights }
    }

    fn pairs(&self) -> Vec<(usize, usize)> {
        let n = self.keyframes.first().map_or(0, |k| k.value.len());
        (1..n).map(|k| (0, k)).collect()
    }
}

/// An edit whose weight follows keyframes.
struct KeyframedEdit {
    model: usize,
    weight: Vec<Keyframe<f64>>,
}

impl Composer for KeyframedEdit {
    fn edit(&self, t: f64) -> Option<Edit> {
        Some(Edit {
            model: self.model,
            weight: keyframed(&self.weight, t),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn keys(times: Vec<f64>, easing: Easing) -> KeySequence {
        KeySequence {
            keys: (0..times.len()).collect(),
            times,
            easing,
            local: None,
        }
    }

    fn pair(mix: Mix) -> (usize, usize, f64) {
        match mix {
            Mix::Pair {
                source,
                target,
                h: Transition::Uniform(h),
            } => (source, target, h),
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn key_sequences_hit_every_key() {
        let k = keys(vec![0.0, 0.4, 1.0], Easing::Linear);
        assert_eq!(pair(k.mix(0.0)), (0, 1, 0.0));
        assert_eq!(pair(k.mix(0.2)), (0, 1, 0.5));
        assert_eq!(pair(k.mix(0.4)), (1, 2, 0.0));
        assert_eq!(pair(k.mix(1.0)), (1, 2, 1.0));
        assert_eq!(k.pairs(), vec![(0, 1), (1, 2)]);
        let eased = keys(vec![0.0, 1.0], Easing::Smoothstep);
        assert_eq!(pair(eased.mix(0.25)).2, 0.15625);
    }

    #[test]
    fn local_schedules_combine_by_membership() {
        let local = Local {
            memberships: vec![vec![1.0, 0.5, 0.0, 1.0], vec![0.0, 0.0, 0.0, 1.0]],
            schedules: vec![(0.0, 0.5), (0.5, 1.0)],
            rest: Rest::Frozen,
            easing: Easing::Linear,
        };
        assert_eq!(local.transition(0.25), vec![0.5, 0.25, 0.0, 0.25]);
        assert_eq!(local.transition(1.0), vec![1.0, 0.5, 0.0, 1.0]);
    }

    fn key<T>(at: f64, value: T) -> Keyframe<T> {
        Keyframe { at, value }
    }

    #[test]
    fn keyframes_interpolate_and_hold() {
        let k = [key(0.2, 1.0), key(0.6, 3.0)];
        assert_eq!(keyframed(&k, 0.0), 1.0);
        assert_eq!(keyframed(&k, 0.4), 2.0);
        assert_eq!(keyframed(&k, 1.0), 3.0);
        assert_eq!(keyframed(&[key(0.0, 0.5)], 0.9), 0.5);
        assert_eq!(keyframed(&[key(0.5, vec![1.0, 2.0])], 0.0), vec![1.0, 2.0]);
    }

    #[test]
    fn blends_interpolate_and_normalise() {
        let b = WeightedBlend {
            keyframes: vec![key(0.0, vec![1.0, 0.0]), key(1.0, vec![1.0, 1.0])],
            policy: WeightPolicy::Normalize,
        };
        assert_eq!(
            b.mix(0.5),
            Mix::Blend {
                weights: vec![1.0 / 1.5, 0.5 / 1.5]
            }
        );
        assert_eq!(b.pairs(), vec![(0, 1)]);
    }
}
