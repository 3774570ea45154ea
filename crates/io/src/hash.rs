//! BLAKE3 of files in pieces, without hashing again the large pieces that every frame shares.
//!
//! BLAKE3 hashes 1 KiB chunks, each with its position in the file, and merges their chaining
//! values in a binary tree whose shape depends only on the file's length. A subtree that lies
//! inside bytes shared by every frame, at the same place in files of the same length, has the
//! same chaining value in every frame. [`SharedTree`] computes those once; [`hash`] then hashes
//! the other bytes and merges, which gives the bytes of `blake3::hash` of the whole file.

use std::ops::Range;

use blake3::hazmat::{
    ChainingValue, HasherExt, Mode, left_subtree_len, merge_subtrees_non_root, merge_subtrees_root,
};
use blake3::{CHUNK_LEN, Hash, Hasher};

/// Shared pieces shorter than this are hashed with the rest (caching them saves nothing).
const SHARED_MIN: u64 = 8 * CHUNK_LEN as u64;

/// One piece of a file layout: its bytes when every file of the layout has them, else its
/// length.
#[derive(Debug, Clone, Copy)]
pub(crate) enum Span<'a> {
    /// The same bytes in every file.
    Shared(&'a [u8]),
    /// This many bytes of each file's own.
    Own(usize),
}

impl Span<'_> {
    fn len(&self) -> usize {
        match self {
            Span::Shared(bytes) => bytes.len(),
            Span::Own(len) => *len,
        }
    }
}

/// The chaining values of the subtrees that lie inside the shared pieces of files of one layout:
/// pieces of the same lengths, the shared ones with the same bytes.
#[derive(Debug)]
pub(crate) struct SharedTree {
    /// The files' length.
    len: u64,
    /// Where each piece ends.
    ends: Vec<u64>,
    /// The byte ranges of the shared pieces long enough to cache, in order.
    shared: Vec<Range<u64>>,
    /// The chaining value of each cached subtree, by its first byte (sorted).
    values: Vec<(u64, ChainingValue)>,
}

impl SharedTree {
    /// The cached subtrees of the layout `pieces`; `None` when no piece is worth caching.
    pub(crate) fn new(pieces: &[Span<'_>]) -> Option<Self> {
        let mut shared = Vec::new();
        let mut ends = Vec::new();
        let mut at = 0u64;
        for piece in pieces {
            let end = at + piece.len() as u64;
            if matches!(piece, Span::Shared(_)) && end - at >= SHARED_MIN {
                shared.push(at..end);
            }
            ends.push(end);
            at = end;
        }
        if shared.is_empty() || at <= CHUNK_LEN as u64 {
            return None;
        }
        let mut tree = Self {
            len: at,
            ends,
            shared,
            values: Vec::new(),
        };
        // Only shared bytes are read: a cached subtree lies inside one shared piece.
        let slices: Vec<&[u8]> = pieces
            .iter()
            .map(|p| match p {
                Span::Shared(bytes) => *bytes,
                Span::Own(_) => &[][..],
            })
            .collect();
        let left = left_subtree_len(at);
        tree.collect(&slices, 0, left);
        tree.collect(&slices, left, at - left);
        Some(tree)
    }

    /// Computes the cached subtrees below the subtree `start..start + len`.
    fn collect(&mut self, pieces: &[&[u8]], start: u64, len: u64) {
        match self.node(start, len) {
            Node::Shared => {
                let i = self.ends.partition_point(|&e| e <= start);
                let piece_start = if i == 0 { 0 } else { self.ends[i - 1] };
                let cv = subtree(&pieces[i..=i], start, len, piece_start);
                self.values.push((start, cv));
            }
            Node::Direct => {}
            Node::Split(left) => {
                self.collect(pieces, start, left);
                self.collect(pieces, start + left, len - left);
            }
        }
    }

    /// How the subtree `start..start + len` is hashed.
    fn node(&self, start: u64, len: u64) -> Node {
        let end = start + len;
        if self.shared.iter().any(|r| r.start <= start && end <= r.end) {
            Node::Shared
        } else if len <= CHUNK_LEN as u64
            || self.shared.iter().all(|r| r.end <= start || end <= r.start)
        {
            Node::Direct
        } else {
            Node::Split(left_subtree_len(len))
        }
    }

    /// The cached value of the subtree starting at `start`.
    fn value(&self, start: u64) -> Option<ChainingValue> {
        let i = self.values.binary_search_by_key(&start, |(s, _)| *s).ok()?;
        Some(self.values[i].1)
    }
}

/// What a subtree is to [`SharedTree`].
enum Node {
    /// Inside a shared piece: cached.
    Shared,
    /// Outside the shared pieces, or one chunk: hashed from the bytes.
    Direct,
    /// Both: the length of the left subtree.
    Split(u64),
}

/// The BLAKE3 hash of the concatenation of `pieces`, using the cached subtrees of `tree` when
/// the pieces have its layout (the caller vouches that its shared pieces are those of `tree`).
pub(crate) fn hash(pieces: &[&[u8]], tree: Option<&SharedTree>) -> Hash {
    let len: u64 = pieces.iter().map(|p| p.len() as u64).sum();
    let tree = tree.filter(|t| {
        t.len == len
            && t.ends.len() == pieces.len()
            && pieces
                .iter()
                .scan(0u64, |at, p| {
                    *at += p.len() as u64;
                    Some(*at)
                })
                .eq(t.ends.iter().copied())
    });
    let Some(tree) = tree else {
        let mut hasher = Hasher::new();
        pieces.iter().for_each(|p| {
            hasher.update(p);
        });
        return hasher.finalize();
    };
    let left = left_subtree_len(len);
    merge_subtrees_root(
        &node_value(pieces, tree, 0, left),
        &node_value(pieces, tree, left, len - left),
        Mode::Hash,
    )
}

/// The chaining value of the subtree `start..start + len`.
fn node_value(pieces: &[&[u8]], tree: &SharedTree, start: u64, len: u64) -> ChainingValue {
    match tree.node(start, len) {
        Node::Shared => tree
            .value(start)
            .unwrap_or_else(|| subtree(pieces, start, len, 0)),
        Node::Direct => subtree(pieces, start, len, 0),
        Node::Split(left) => merge_subtrees_non_root(
            &node_value(pieces, tree, start, left),
            &node_value(pieces, tree, start + left, len - left),
            Mode::Hash,
        ),
    }
}

/// The chaining value of the subtree `start..start + len`, hashed from the bytes of `pieces`,
/// the first of which starts at byte `at`.
fn subtree(pieces: &[&[u8]], start: u64, len: u64, mut at: u64) -> ChainingValue {
    let mut hasher = Hasher::new();
    hasher.set_input_offset(start);
    let end = start + len;
    for piece in pieces {
        let piece_end = at + piece.len() as u64;
        let (from, to) = (start.max(at), end.min(piece_end));
        if from < to {
            hasher.update(&piece[(from - at) as usize..(to - at) as usize]);
        }
        at = piece_end;
    }
    hasher.finalize_non_root()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Bytes that differ from position to position.
    fn bytes(len: usize, seed: u8) -> Vec<u8> {
        (0..len)
            .map(|i| (i as u32).wrapping_mul(2_654_435_761).to_le_bytes()[3] ^ seed)
            .collect()
    }

    #[test]
    fn hashes_are_those_of_the_whole_file() {
        // Header, frame block, shared block, at sizes around chunk and subtree boundaries.
        let sizes = [
            (0, 0, 9000),
            (200, 0, 1024),
            (200, 5000, 8192),
            (187, 12 * 42_321, 13 * 84_638),
            (1, 1023, 65_537),
            (1024, 1024, 1024 * 64),
            (333, 70_000, 8191),
            (333, 70_000, 300_000),
        ];
        for (h, v, f) in sizes {
            let (header, shared) = (bytes(h, 1), bytes(f, 2));
            let tree =
                SharedTree::new(&[Span::Shared(&header), Span::Own(v), Span::Shared(&shared)]);
            for seed in [3, 4] {
                let frame = bytes(v, seed);
                let pieces = [&header[..], &frame, &shared];
                let whole: Vec<u8> = pieces.concat();
                assert_eq!(
                    hash(&pieces, tree.as_ref()),
                    blake3::hash(&whole),
                    "{h} {v} {f}"
                );
            }
            // Another length: the cache does not apply, the hash is still right.
            let frame = bytes(v + 5, 4);
            let pieces = [&header[..], &frame, &shared];
            assert_eq!(hash(&pieces, tree.as_ref()), blake3::hash(&pieces.concat()));
        }
    }
}
