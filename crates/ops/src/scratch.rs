//! Working buffers kept between calls.

use std::any::Any;
use std::sync::{Mutex, PoisonError};

/// Vectors kept for reuse between calls, of any element type.
///
/// A frame's solve needs buffers of several megabytes (a 24-column panel of a 25k-vertex mesh
/// is 4.8 MB). Freshly allocated, every such buffer is freshly mapped memory, and its first
/// touch costs a page fault per 4 KiB page. A pool hands back the buffers of earlier calls instead; with several threads
/// it holds at most one buffer of a kind per thread that was working at the same time, and it
/// frees them when it is dropped with its owner.
#[derive(Default)]
pub struct ScratchPool {
    free: Mutex<Vec<Box<dyn Any + Send>>>,
}

impl ScratchPool {
    /// An empty vector of `T`, with the capacity of a vector given back earlier when there is
    /// one.
    pub fn take<T: Send + 'static>(&self) -> Vec<T> {
        let mut free = self.free.lock().unwrap_or_else(PoisonError::into_inner);
        let found = free.iter().position(|b| b.is::<Vec<T>>());
        let mut vector = found
            .and_then(|i| free.swap_remove(i).downcast::<Vec<T>>().ok())
            .map_or_else(Vec::new, |b| *b);
        vector.clear();
        vector
    }

    /// Keeps `vector` for a later [`ScratchPool::take`].
    pub fn give<T: Send + 'static>(&self, vector: Vec<T>) {
        self.free
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .push(Box::new(vector));
    }
}

impl std::fmt::Debug for ScratchPool {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let count = self
            .free
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .len();
        f.debug_struct("ScratchPool")
            .field("buffers", &count)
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
}
