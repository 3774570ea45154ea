//! Working buffers kept between calls.

use std::any::Any;
use std::sync::{Mutex, PoisonError};

/// Vectors kept for reuse between calls, of any element type.
///
/// A frame's solve needs buffers of several megabytes (a 24-column panel of a 25k-vertex mesh
/// is 4.8 MB). Freshly allocated, every such buffer is freshly mapped memory, and its first
/// touch costs a page fault per 4 KiB page. A pool hands back the buffers of earlier calls instead; with several threads
/// it holds at most one buffer of a kind per thread that was working at the same time, and it
/// frees them when it is dropped with its owner. Buffers given that were not taken (results a
/// caller hands back) are kept only up to the most that were ever out at once, or
/// sixteen, so the pool never grows with the number of calls.
#[derive(Default)]
pub struct ScratchPool {
    free: Mutex<Free>,
}

/// Buffers a pool keeps whatever was taken.
const KEPT_ANYWAY: usize = 16;

#[derive(Default)]
struct Free {
    buffers: Vec<Box<dyn Any + Send>>,
    /// Buffers taken and not given back.
    out: usize,
    /// The most that were out at once.
    peak: usize,
}

impl ScratchPool {
    /// An empty vector of `T`, with the capacity of a vector given back earlier when there is
    /// one (the one holding the fewest entries, so that the longest stay for
    /// [`ScratchPool::take_len`]).
    pub fn take<T: Send + 'static>(&self) -> Vec<T> {
        let mut vector = self.reuse(0);
        vector.clear();
        vector
    }

    /// A vector of `len` entries of `T`: a vector given back earlier (of those, the one that
    /// needs the fewest entries filled), with whatever values its entries held, cut or extended
    /// with `fill` to `len` (all `fill` when there is none). For a buffer the caller writes
    /// wherever it later reads: it saves filling the whole of it.
    pub fn take_len<T: Copy + Send + 'static>(&self, len: usize, fill: T) -> Vec<T> {
        let mut vector = self.reuse(len);
        vector.resize(len, fill);
        vector
    }

    /// A vector of `T` given back earlier, as it was given (a new one when there is none),
    /// counted as taken: of those, the one that needs the fewest entries added to hold `len`,
    /// and among them the one holding the fewest.
    fn reuse<T: Send + 'static>(&self, len: usize) -> Vec<T> {
        let mut free = self.free.lock().unwrap_or_else(PoisonError::into_inner);
        free.out += 1;
        free.peak = free.peak.max(free.out);
        let found = free
            .buffers
            .iter()
            .enumerate()
            .filter_map(|(i, b)| b.downcast_ref::<Vec<T>>().map(|v| (i, v.len())))
            .min_by_key(|&(_, held)| (len.saturating_sub(held), held))
            .map(|(i, _)| i);
        found
            .and_then(|i| free.buffers.swap_remove(i).downcast::<Vec<T>>().ok())
            .map_or_else(Vec::new, |b| *b)
    }

    /// How many vectors the pool holds.
    pub fn held(&self) -> usize {
        self.free
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .buffers
            .len()
    }

    /// Keeps `vector` for a later [`ScratchPool::take`].
    pub fn give<T: Send + 'static>(&self, vector: Vec<T>) {
        let mut free = self.free.lock().unwrap_or_else(PoisonError::into_inner);
        free.out = free.out.saturating_sub(1);
        if free.buffers.len() < free.peak.max(KEPT_ANYWAY) {
            free.buffers.push(Box::new(vector));
        }
    }
}

impl std::fmt::Debug for ScratchPool {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ScratchPool")
            .field("buffers", &self.held())
            .finish()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn buffers_come_back_by_type_and_empty() {
        let pool = ScratchPool::default();
        let mut a: Vec<f64> = pool.take();
        a.extend([1.0, 2.0, 3.0]);
        let capacity = a.capacity();
        pool.give(a);
        pool.give(vec![7u32; 10]);
        let b: Vec<f64> = pool.take();
        assert!(b.is_empty());
        assert_eq!(b.capacity(), capacity);
        let c: Vec<u32> = pool.take();
        assert!(c.is_empty() && c.capacity() >= 10);
        let d: Vec<f64> = pool.take();
        assert_eq!(d.capacity(), 0);
    }

    #[test]
    fn a_sized_buffer_keeps_what_it_held_and_fills_the_rest() {
        let pool = ScratchPool::default();
        assert_eq!(pool.take_len(2, 9u8), [9, 9]);
        pool.give(vec![1u8, 2, 3]);
        assert_eq!(pool.take_len(5, 0u8), [1, 2, 3, 0, 0]);
        pool.give(vec![4u8, 5, 6]);
        assert_eq!(pool.take_len(2, 0u8), [4, 5]);
    }

    #[test]
    fn a_sized_buffer_comes_from_the_longest_and_an_empty_one_from_the_shortest() {
        let pool = ScratchPool::default();
        pool.give(vec![1u8; 2]);
        pool.give(vec![2u8; 6]);
        pool.give(vec![3u8; 4]);
        // Four entries: the one holding four needs none filled and is shorter than six.
        assert_eq!(pool.take_len(4, 0u8), [3; 4]);
        // Five: the one holding six is cut; none is filled.
        assert_eq!(pool.take_len(5, 0u8), [2; 5]);
        pool.give(vec![4u8; 8]);
        let empty: Vec<u8> = pool.take();
        assert!(empty.is_empty() && empty.capacity() >= 2 && empty.capacity() < 8);
        // Ten: the one holding eight needs the fewest filled.
        assert_eq!(pool.take_len(10, 0u8), [4, 4, 4, 4, 4, 4, 4, 4, 0, 0]);
    }

    #[test]
    fn buffers_given_without_taking_do_not_pile_up() {
        let pool = ScratchPool::default();
        for _ in 0..1000 {
            pool.give(vec![0.0f64; 4]);
        }
        assert_eq!(format!("{pool:?}"), "ScratchPool { buffers: 16 }");
    }
}
