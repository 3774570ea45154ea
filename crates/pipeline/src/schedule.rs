//! The multi-model blending and deformation-composition stages: what each frame mixes.
//!
//! A [`Blender`] says which models each frame mixes and how (a [`Mix`]), read in frame order
//! through a [`MixReader`]: a function of the frame's time `t`, or a rig's take read row by
//! row; a [`Composer`] says which edit a frame carries. Both are chosen by name from the plan
//! in [`blender`] and [`composer`]: a new built-in is a new type and one line there.

use psi_config::{Curves, Easing, Keyframe, Mode, Plan, Rest, RigWeights, WeightPolicy};
use psi_curves::{Rows, Take};
use psi_morph::{Edit, FrameSpec, Mix, Transition};

use crate::PipelineError;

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

/// Multi-model blending: what the frames of a sequence mix.
pub(crate) trait Blender: Send + Sync {
    /// A reader of the mixes of the frames of a sequence of `total` frames.
    fn reader(&self, total: usize) -> Result<Box<dyn MixReader + Send + '_>, PipelineError>;
    /// The `(source, target)` model pairs whose per-face transforms the frames use (computed
    /// once, before any frame).
    fn pairs(&self) -> Vec<(usize, usize)>;
    /// For a rig, its targets: every frame reads only their transforms from the base, so that
    /// only those are extracted ([`psi_morph::Interpolator::prepare_targets`]).
    fn targets(&self) -> Option<Vec<usize>> {
        None
    }
    /// For a take, a hash of every row's weights in row order (what watch mode compares to
    /// find the frames whose rows changed); `None` when the mixes are a function of time.
    fn row_hashes(&self) -> Result<Option<Vec<u64>>, PipelineError> {
        Ok(None)
    }
}

/// The mixes of a sequence's frames, asked for in increasing frame order (a frame before the
/// last one asked is read again from the start of a take).
pub(crate) trait MixReader {
    /// The mix of frame `frame`.
    fn mix(&mut self, frame: usize) -> Result<Mix, PipelineError>;
}

/// The mixes of a blender that is a function of the frame's time.
struct Timed<F> {
    mix: F,
    total: usize,
}

impl<F: Fn(f64) -> Mix> MixReader for Timed<F> {
    fn mix(&mut self, frame: usize) -> Result<Mix, PipelineError> {
        Ok((self.mix)(frame_time(frame, self.total)))
    }
}

/// A reader of `mix`'s values at each frame's time.
fn timed<'a>(
    mix: impl Fn(f64) -> Mix + Send + 'a,
    total: usize,
) -> Result<Box<dyn MixReader + Send + 'a>, PipelineError> {
    Ok(Box::new(Timed { mix, total }))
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
        Mode::Rig(RigWeights::Keyframes(keyframes)) => Box::new(KeyframedRig {
            keyframes: keyframes.clone(),
        }),
        Mode::Rig(RigWeights::Curves(Curves { take, .. })) => {
            Box::new(TakeRig { take: take.clone() })
        }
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

/// The specs of a sequence's frames, read in increasing frame order as frames are scheduled:
/// the blender's mix and the composer's edit. It holds one frame's weights at a time, whatever
/// the length of the sequence.
pub(crate) struct Specs<'a> {
    mixes: Box<dyn MixReader + Send + 'a>,
    composer: Option<&'a dyn Composer>,
    total: usize,
}

impl<'a> Specs<'a> {
    /// The specs of the `total` frames of `blender` and `composer`.
    pub(crate) fn new(
        blender: &'a dyn Blender,
        composer: Option<&'a dyn Composer>,
        total: usize,
    ) -> Result<Self, PipelineError> {
        Ok(Self {
            mixes: blender.reader(total)?,
            composer,
            total,
        })
    }

    /// The spec of frame `i`.
    pub(crate) fn spec(&mut self, i: usize) -> Result<FrameSpec, PipelineError> {
        let t = frame_time(i, self.total);
        Ok(FrameSpec {
            mix: self.mixes.mix(i)?,
            edit: self.composer.and_then(|c| c.edit(t)),
        })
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
    fn reader(&self, total: usize) -> Result<Box<dyn MixReader + Send + '_>, PipelineError> {
        timed(|t| self.mix(t), total)
    }

    fn pairs(&self) -> Vec<(usize, usize)> {
        self.keys.windows(2).map(|w| (w[0], w[1])).collect()
    }
}

impl KeySequence {
    /// The mix at `t ∈ [0, 1]`.
    fn mix(&self, t: f64) -> Mix {
        let (segment, s) = psi_morph::key_segment(&self.times, t);
        let s = s.clamp(0.0, 1.0);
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
}

/// A weighted blend of all models, weights interpolated linearly between keyframes.
struct WeightedBlend {
    keyframes: Vec<Keyframe<Vec<f64>>>,
    policy: WeightPolicy,
}

impl Blender for WeightedBlend {
    fn reader(&self, total: usize) -> Result<Box<dyn MixReader + Send + '_>, PipelineError> {
        timed(|t| self.mix(t), total)
    }

    fn pairs(&self) -> Vec<(usize, usize)> {
        let n = self.keyframes.first().map_or(0, |k| k.value.len());
        (1..n).map(|k| (0, k)).collect()
    }
}

impl WeightedBlend {
    /// The mix at `t ∈ [0, 1]`.
    fn mix(&self, t: f64) -> Mix {
        let mut weights = keyframed(&self.keyframes, t);
        if self.policy == WeightPolicy::Normalize {
            let sum: f64 = weights.iter().sum();
            weights.iter_mut().for_each(|w| *w /= sum);
        }
        Mix::Blend { weights }
    }
}

/// A rig frame from per-model weights (the base's, index 0, is not used): its non-zero targets.
fn rig_mix(weights: &[f64]) -> Mix {
    Mix::Rig {
        weights: (1..weights.len())
            .filter(|&k| weights[k] != 0.0)
            .map(|k| (k, weights[k]))
            .collect(),
    }
}

/// A rig whose target weights follow `[[sequence.weights]]` keyframes.
struct KeyframedRig {
    keyframes: Vec<Keyframe<Vec<f64>>>,
}

impl Blender for KeyframedRig {
    fn reader(&self, total: usize) -> Result<Box<dyn MixReader + Send + '_>, PipelineError> {
        timed(|t| rig_mix(&keyframed(&self.keyframes, t)), total)
    }

    fn pairs(&self) -> Vec<(usize, usize)> {
        let n = self.keyframes.first().map_or(0, |k| k.value.len());
        (1..n).map(|k| (0, k)).collect()
    }

    fn targets(&self) -> Option<Vec<usize>> {
        Some(self.pairs().into_iter().map(|p| p.1).collect())
    }
}

/// A rig whose target weights are a take's rows, one frame per row.
struct TakeRig {
    take: Take,
}

impl Blender for TakeRig {
    fn reader(&self, _total: usize) -> Result<Box<dyn MixReader + Send + '_>, PipelineError> {
        Ok(Box::new(TakeReader {
            take: &self.take,
            rows: self.take.rows()?,
            weights: vec![0.0; self.take.mapping().targets().len() + 1],
        }))
    }

    fn pairs(&self) -> Vec<(usize, usize)> {
        (1..=self.take.mapping().targets().len())
            .map(|k| (0, k))
            .collect()
    }

    fn targets(&self) -> Option<Vec<usize>> {
        Some(self.pairs().into_iter().map(|p| p.1).collect())
    }

    fn row_hashes(&self) -> Result<Option<Vec<u64>>, PipelineError> {
        let mut rows = self.take.rows()?;
        let mut weights = vec![0.0; self.take.mapping().targets().len()];
        let mut hashes = Vec::with_capacity(self.take.len());
        while rows.next_into(&mut weights)?.is_some() {
            let mut hasher = blake3::Hasher::new();
            for w in &weights {
                hasher.update(&w.to_le_bytes());
            }
            let bytes = hasher.finalize();
            let first: [u8; 8] = bytes.as_bytes()[..8].try_into().expect("8 bytes");
            hashes.push(u64::from_le_bytes(first));
        }
        Ok(Some(hashes))
    }
}

/// A take's rows read as frames ask for them: one row's weights held at a time.
struct TakeReader<'a> {
    take: &'a Take,
    rows: Rows<'a>,
    /// Per model the weight of the row read last (index 0, the base, stays 0).
    weights: Vec<f64>,
}

impl MixReader for TakeReader<'_> {
    fn mix(&mut self, frame: usize) -> Result<Mix, PipelineError> {
        if self.rows.position() > frame {
            self.rows = self.take.rows()?;
        }
        self.rows.skip_to(frame)?;
        if self.rows.next_into(&mut self.weights[1..])?.is_none() {
            return Err(PipelineError::Internal(format!(
                "frame {frame} is past the take's {} rows",
                self.take.len()
            )));
        }
        Ok(rig_mix(&self.weights))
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
    fn a_take_is_read_one_row_at_a_time_as_frames_are_asked_for() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("take.csv");
        let mut text = String::from("frame,a,b\n");
        for f in 0..1000 {
            text.push_str(&format!("{f},{},0\n", f as f64 / 1000.0));
        }
        std::fs::write(&path, text).unwrap();
        let targets = vec!["a".to_string(), "b".to_string()];
        let rig = TakeRig {
            take: Take::open(&path, &targets, &[]).unwrap(),
        };
        let mut reader = TakeReader {
            take: &rig.take,
            rows: rig.take.rows().unwrap(),
            weights: vec![0.0; 3],
        };
        // One row's weights are held; the cursor stops after the row asked for.
        assert_eq!(
            reader.mix(5).unwrap(),
            Mix::Rig {
                weights: vec![(1, 0.005)]
            }
        );
        assert_eq!(reader.rows.position(), 6);
        assert_eq!(reader.mix(0).unwrap(), Mix::Rig { weights: vec![] });
        assert_eq!(reader.rows.position(), 1);
        reader.mix(999).unwrap();
        assert_eq!(reader.rows.position(), 1000);
        assert_eq!(rig.row_hashes().unwrap().unwrap().len(), 1000);
        assert_eq!(rig.targets(), Some(vec![1, 2]));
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
