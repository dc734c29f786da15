//! The store of sampled world states, indexed by the stance intersection they lie in.
//!
//! A world state sampled in the intersection of two adjacent stances at one object state is
//! valid in both stances. The store files each sample under its [`IntersectionKey`] (the
//! unordered pair of stances plus the object state), and under each of the two stances, so
//! that the samples of an intersection are found by one hash lookup, never by a scan. Each
//! intersection holds at most `cap` samples and is sampled once: when the search comes back to
//! it (from the other side, or from another node of the same configuration) it reuses what is
//! there instead of sampling more.

use std::collections::HashMap;

use crate::stance::Stance;

/// Index of a sample in the store.
pub type SampleId = u32;

/// The intersection of two adjacent stances at one object state. The two stances are stored in
/// order, so `new(a, b, o) == new(b, a, o)`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct IntersectionKey {
    lo: Stance,
    hi: Stance,
    object: u64,
}

impl IntersectionKey {
    /// The key of the intersection of `a` and `b` at object state `object` (a domain index).
    pub fn new(a: Stance, b: Stance, object: u64) -> IntersectionKey {
        let (lo, hi) = if a <= b { (a, b) } else { (b, a) };
        IntersectionKey { lo, hi, object }
    }

    /// The two stances, in order.
    pub fn stances(&self) -> (Stance, Stance) {
        (self.lo, self.hi)
    }

    /// The object index.
    pub fn object(&self) -> u64 {
        self.object
    }

    /// A deterministic 64-bit hash (FNV-1a over the fields), used to derive a per-intersection
    /// random stream so that sampling does not depend on the order the search visits things.
    pub fn stable_hash(&self) -> u64 {
        let mut h = Fnv::new();
        for s in [&self.lo, &self.hi] {
            h.write_u64(s.grippers() as u64);
            for a in s.attachments() {
                h.write_u64(match a.grasp() {
                    None => u64::MAX,
                    Some(g) => g as u64,
                });
            }
        }
        h.write_u64(self.object);
        h.finish()
    }
}

/// A tiny deterministic FNV-1a hasher.
#[derive(Clone, Copy, Debug)]
pub struct Fnv(u64);

impl Fnv {
    /// A fresh hasher.
    pub fn new() -> Fnv {
        Fnv(0xcbf2_9ce4_8422_2325)
    }
    /// Mix in a value.
    pub fn write_u64(&mut self, v: u64) {
        for b in v.to_le_bytes() {
            self.0 ^= b as u64;
            self.0 = self.0.wrapping_mul(0x0100_0000_01b3);
        }
    }
    /// The hash so far.
    pub fn finish(&self) -> u64 {
        self.0
    }
}

impl Default for Fnv {
    fn default() -> Self {
        Fnv::new()
    }
}

/// A world state sampled in an intersection (its stance is implied by the key: it is valid in
/// both stances of the key).
#[derive(Clone, Debug, PartialEq)]
pub struct Sample {
    /// The object state.
    pub object: Vec<f64>,
    /// The robot state.
    pub robot: Vec<f64>,
}

#[derive(Debug, Default)]
struct Entry {
    samples: Vec<SampleId>,
    sampled: bool,
}

/// Sampled world states indexed by intersection and by stance, capped per intersection.
#[derive(Debug)]
pub struct StateStore {
    cap: usize,
    samples: Vec<Sample>,
    by_intersection: HashMap<IntersectionKey, Entry>,
    by_stance: HashMap<Stance, Vec<SampleId>>,
}

impl StateStore {
    /// An empty store holding at most `cap` samples per intersection (at least 1).
    pub fn new(cap: usize) -> StateStore {
        StateStore {
            cap: cap.max(1),
            samples: Vec::new(),
            by_intersection: HashMap::new(),
            by_stance: HashMap::new(),
        }
    }

    /// The cap on samples per intersection.
    pub fn cap(&self) -> usize {
        self.cap
    }

    /// Whether this intersection has already been sampled (whatever the sampler returned).
    pub fn is_sampled(&self, key: &IntersectionKey) -> bool {
        self.by_intersection.get(key).is_some_and(|e| e.sampled)
    }

    /// Room left in this intersection before the cap.
    pub fn room(&self, key: &IntersectionKey) -> usize {
        self.cap - self.by_intersection.get(key).map_or(0, |e| e.samples.len())
    }

    /// Record that the intersection has been sampled, and file the samples drawn (beyond the
    /// cap they are dropped). Returns how many were kept.
    pub fn insert_sampled(
        &mut self,
        key: IntersectionKey,
        drawn: impl IntoIterator<Item = Sample>,
    ) -> usize {
        let entry = self.by_intersection.entry(key).or_default();
        entry.sampled = true;
        let mut kept = 0;
        for s in drawn {
            if entry.samples.len() >= self.cap {
                break;
            }
            let id = self.samples.len() as SampleId;
            self.samples.push(s);
            entry.samples.push(id);
            let (lo, hi) = key.stances();
            self.by_stance.entry(lo).or_default().push(id);
            if hi != lo {
                self.by_stance.entry(hi).or_default().push(id);
            }
            kept += 1;
        }
        kept
    }

    /// The samples of one intersection.
    pub fn intersection(&self, key: &IntersectionKey) -> &[SampleId] {
        self.by_intersection
            .get(key)
            .map_or(&[][..], |e| e.samples.as_slice())
    }

    /// Every sample valid in one stance (from any of its intersections).
    pub fn in_stance(&self, stance: &Stance) -> &[SampleId] {
        self.by_stance.get(stance).map_or(&[][..], |v| v.as_slice())
    }

    /// One sample.
    pub fn get(&self, id: SampleId) -> Option<&Sample> {
        self.samples.get(id as usize)
    }

    /// Number of samples stored.
    pub fn len(&self) -> usize {
        self.samples.len()
    }

    /// Whether the store is empty.
    pub fn is_empty(&self) -> bool {
        self.samples.is_empty()
    }

    /// Number of intersections sampled.
    pub fn intersections(&self) -> usize {
        self.by_intersection.len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::stance::Attachment;

    fn sample(x: f64) -> Sample {
        Sample {
            object: vec![x],
            robot: vec![x],
        }
    }

    #[test]
    fn indexes_by_unordered_key_and_caps() {
        let a = Stance::all_free(1).unwrap();
        let b = a.with(0, Attachment::Holding(2)).unwrap();
        let k1 = IntersectionKey::new(a, b, 7);
        let k2 = IntersectionKey::new(b, a, 7);
        assert_eq!(k1, k2);
        assert_eq!(k1.stable_hash(), k2.stable_hash());
        assert_ne!(
            k1.stable_hash(),
            IntersectionKey::new(a, b, 8).stable_hash()
        );
        let mut store = StateStore::new(2);
        assert!(!store.is_sampled(&k1));
        let kept = store.insert_sampled(k1, (0..5).map(|i| sample(i as f64)));
        assert_eq!(kept, 2);
        assert!(store.is_sampled(&k2));
        assert_eq!(store.intersection(&k2).len(), 2);
        assert_eq!(store.room(&k1), 0);
        assert_eq!(store.in_stance(&a).len(), 2);
        assert_eq!(store.in_stance(&b).len(), 2);
        assert!(store
            .intersection(&IntersectionKey::new(a, b, 8))
            .is_empty());
        let id = store.intersection(&k1)[1];
        assert_eq!(store.get(id), Some(&sample(1.0)));
    }
}
