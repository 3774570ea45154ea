//! The per-pair state of an interpolator: one slot for every ordered pair of models, and what
//! carries over to a rebuilt interpolator.

use std::sync::OnceLock;

use glam::DVec3;

use crate::FaceTransforms;
use crate::assembly::PairFace;

/// What the interpolator computes once for an ordered pair of models `(s, t)`, each part on
/// first use (whichever thread asks first).
#[derive(Debug, Default)]
pub(crate) struct PairSlot {
    /// The per-face transforms from `s` to `t`.
    pub(crate) transforms: OnceLock<FaceTransforms>,
    /// Per face, what the expected normals need whatever `h` is
    /// ([`crate::assembly::normal_terms`]).
    pub(crate) normal_terms: OnceLock<Vec<[DVec3; 3]>>,
    /// The [`PairFace`] records of the panel assembly.
    pub(crate) faces: OnceLock<Vec<PairFace>>,
}

/// What a pair's slot takes over from the same pair's slot of an earlier interpolator.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Carry {
    /// Nothing: the pair's models or the options that shape its transforms changed.
    Nothing,
    /// What depends on the two models only: the transforms and the normal terms.
    Models,
    /// Everything, the assembly records too (they also read the domain's metric).
    All,
}

/// One [`PairSlot`] for every ordered pair of `count` models.
#[derive(Debug)]
pub(crate) struct PairTable {
    count: usize,
    slots: Vec<PairSlot>,
}

impl PairTable {
    /// Empty slots for `count` models.
    pub(crate) fn new(count: usize) -> Self {
        Self {
            count,
            slots: (0..count * count).map(|_| PairSlot::default()).collect(),
        }
    }

    /// Empty slots for `count` models, each holding what `old`'s slot of the same pair has
    /// computed and `carry(s, t)` allows (nothing when `old` has another model count).
    pub(crate) fn carried(
        old: &PairTable,
        count: usize,
        carry: impl Fn(usize, usize) -> Carry,
    ) -> Self {
        let mut table = Self::new(count);
        if old.count != count {
            return table;
        }
        for s in 0..count {
            for t in 0..count {
                let (from, to) = (old.get(s, t), &mut table.slots[s * count + t]);
                match carry(s, t) {
                    Carry::Nothing => {}
                    Carry::Models => {
                        to.transforms = copy(&from.transforms);
                        to.normal_terms = copy(&from.normal_terms);
                    }
                    Carry::All => {
                        to.transforms = copy(&from.transforms);
                        to.normal_terms = copy(&from.normal_terms);
                        to.faces = copy(&from.faces);
                    }
                }
            }
        }
        table
    }

    /// The slot of the pair from model `s` to model `t`.
    ///
    /// # Panics
    /// If `s` or `t` is not a model index.
    pub(crate) fn get(&self, s: usize, t: usize) -> &PairSlot {
        assert!(
            s < self.count && t < self.count,
            "pair ({s}, {t}) of {} models",
            self.count
        );
        &self.slots[s * self.count + t]
    }
}

/// A lock holding a clone of what `from` holds, if anything.
fn copy<T: Clone>(from: &OnceLock<T>) -> OnceLock<T> {
    from.get()
        .cloned()
        .map_or_else(OnceLock::new, OnceLock::from)
}
