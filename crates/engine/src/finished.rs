//! The finished edges of a refinement (vertex pair → unit), filed under their lower vertex.
//!
//! Why not a hash map: refinement looks up every edge each insertion flips away, and a
//! hash spreads those look-ups over the whole table. At a million points the table is
//! several megabytes and nearly every look-up missed the cache (refinement grew 17x for
//! 12x the points). Vertex ids follow the Hilbert curve and refinement walks the pieces
//! in that order, so the lists it reads here sit next to the ones it just read.

use crate::mesh::EMPTY;

/// One finished edge `(lower, other)` in the list of `lower`.
#[derive(Debug, Clone, Copy)]
struct Entry {
    other: u32,
    unit: u32,
    /// Next entry of the same list (or of the free list), `EMPTY` at the end.
    next: u32,
}

#[derive(Debug, Clone, Default)]
pub struct FinishedEdges {
    /// Per vertex: its first entry, `EMPTY` for none.
    head: Vec<u32>,
    entries: Vec<Entry>,
    /// Entries freed by `remove`, reused before new ones are appended.
    free: u32,
    len: usize,
}

impl FinishedEdges {
    /// Room for edges among `n_vertices` vertices and about `n_edges` edges; both grow.
    pub fn with_capacity(n_vertices: usize, n_edges: usize) -> Self {
        FinishedEdges {
            head: vec![EMPTY; n_vertices],
            entries: Vec::with_capacity(n_edges),
            free: EMPTY,
            len: 0,
        }
    }

    pub fn len(&self) -> usize {
        self.len
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Files edge `ab` under `unit` unless it is filed already (then the first unit stays).
    pub fn insert_if_absent(&mut self, a: u32, b: u32, unit: u32) {
        let (lower, other) = (a.min(b), a.max(b));
        if self.find(lower, other).is_some() {
            return;
        }
        if lower as usize >= self.head.len() {
            self.head.resize(lower as usize + 1, EMPTY);
        }
        let entry = Entry {
            other,
            unit,
            next: self.head[lower as usize],
        };
        let slot = if self.free != EMPTY {
            let slot = self.free;
            self.free = self.entries[slot as usize].next;
            self.entries[slot as usize] = entry;
            slot
        } else {
            self.entries.push(entry);
            (self.entries.len() - 1) as u32
        };
        self.head[lower as usize] = slot;
        self.len += 1;
    }

    /// Removes edge `ab` and returns its unit, if it was filed.
    pub fn remove(&mut self, a: u32, b: u32) -> Option<u32> {
        let (lower, other) = (a.min(b), a.max(b));
        let mut previous = EMPTY;
        let mut slot = *self.head.get(lower as usize)?;
        while slot != EMPTY {
            let entry = self.entries[slot as usize];
            if entry.other == other {
                if previous == EMPTY {
                    self.head[lower as usize] = entry.next;
                } else {
                    self.entries[previous as usize].next = entry.next;
                }
                self.entries[slot as usize].next = self.free;
                self.free = slot;
                self.len -= 1;
                return Some(entry.unit);
            }
            previous = slot;
            slot = entry.next;
        }
        None
    }

    /// Unit of edge `ab`, if filed.
    pub fn get(&self, a: u32, b: u32) -> Option<u32> {
        self.find(a.min(b), a.max(b))
            .map(|slot| self.entries[slot as usize].unit)
    }

    fn find(&self, lower: u32, other: u32) -> Option<u32> {
        let mut slot = *self.head.get(lower as usize)?;
        while slot != EMPTY {
            let entry = &self.entries[slot as usize];
            if entry.other == other {
                return Some(slot);
            }
            slot = entry.next;
        }
        None
    }

    /// Every filed edge as ([lower, higher], unit), in no particular order.
    pub fn iter(&self) -> impl Iterator<Item = ([u32; 2], u32)> + '_ {
        self.head
            .iter()
            .enumerate()
            .flat_map(move |(lower, &first)| {
                let mut slot = first;
                std::iter::from_fn(move || {
                    if slot == EMPTY {
                        return None;
                    }
                    let entry = &self.entries[slot as usize];
                    slot = entry.next;
                    Some(([lower as u32, entry.other], entry.unit))
                })
            })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use std::collections::BTreeMap;

    #[test]
    fn first_unit_stays_and_either_orientation_finds_the_edge() {
        let mut f = FinishedEdges::with_capacity(0, 0);
        f.insert_if_absent(7, 3, 1);
        f.insert_if_absent(3, 7, 2);
        assert_eq!(f.len(), 1);
        assert_eq!(f.get(7, 3), Some(1));
        assert_eq!(f.remove(3, 7), Some(1));
        assert_eq!(f.remove(7, 3), None);
        assert!(f.is_empty());
    }

    proptest! {
        /// Any sequence of inserts and removes leaves the same edges as an ordered map.
        #[test]
        fn behaves_as_a_map(ops in prop::collection::vec((any::<bool>(), 0u32..12, 0u32..12, 0u32..5), 0..200)) {
            let mut f = FinishedEdges::with_capacity(4, 2);
            let mut reference: BTreeMap<[u32; 2], u32> = BTreeMap::new();
            for (insert, a, b, unit) in ops {
                let key = [a.min(b), a.max(b)];
                if insert {
                    f.insert_if_absent(a, b, unit);
                    reference.entry(key).or_insert(unit);
                } else {
                    prop_assert_eq!(f.remove(a, b), reference.remove(&key));
                }
                prop_assert_eq!(f.len(), reference.len());
            }
            let mut listed: Vec<([u32; 2], u32)> = f.iter().collect();
            listed.sort_unstable();
            let expected: Vec<([u32; 2], u32)> = reference.into_iter().collect();
            prop_assert_eq!(listed, expected);
        }
    }
}
