//! Stances: what each gripper is attached to, and adjacency between stances.
//!
//! A stance assigns every gripper either [`Attachment::Free`] or
//! [`Attachment::Holding`] a grasp. Two stances are *adjacent* when they differ in exactly one
//! gripper, and in that gripper one side is free and the other holds a grasp: one grasp or one
//! release. Changing a grip (holding `g1` then `g2`) therefore takes two steps.

use serde::{Deserialize, Serialize};

/// Identifier of a grasp in a domain's grasp set (an index the domain defines).
pub type GraspId = u32;

/// The largest number of grippers a [`Stance`] can describe.
pub const MAX_GRIPPERS: usize = 4;

/// What one gripper is attached to.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub enum Attachment {
    /// The gripper holds nothing and may move freely.
    Free,
    /// The gripper holds the object at the given grasp.
    Holding(GraspId),
}

impl Attachment {
    /// The grasp held, if any.
    pub fn grasp(self) -> Option<GraspId> {
        match self {
            Attachment::Free => None,
            Attachment::Holding(g) => Some(g),
        }
    }
}

/// Error building a stance.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum StanceError {
    /// More grippers were requested than [`MAX_GRIPPERS`].
    #[error("a stance supports at most {max} grippers, {requested} were requested")]
    TooManyGrippers {
        /// The number requested.
        requested: usize,
        /// The supported maximum.
        max: usize,
    },
    /// A gripper index beyond the stance's grippers.
    #[error("gripper {gripper} does not exist in a stance of {grippers} grippers")]
    NoSuchGripper {
        /// The index given.
        gripper: usize,
        /// The number of grippers in the stance.
        grippers: usize,
    },
}

/// The attachment of every gripper. Fixed capacity, `Copy`, hashable and ordered, so that it
/// can key maps without allocation.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Stance {
    slots: [Attachment; MAX_GRIPPERS],
    len: u8,
}

impl Stance {
    /// A stance of `grippers` grippers, all free.
    pub fn all_free(grippers: usize) -> Result<Stance, StanceError> {
        if grippers > MAX_GRIPPERS {
            return Err(StanceError::TooManyGrippers {
                requested: grippers,
                max: MAX_GRIPPERS,
            });
        }
        Ok(Stance {
            slots: [Attachment::Free; MAX_GRIPPERS],
            len: grippers as u8,
        })
    }

    /// A stance of `N` grippers, all free, with the bound checked at compile time.
    pub const fn free<const N: usize>() -> Stance {
        const { assert!(N <= MAX_GRIPPERS) };
        Stance {
            slots: [Attachment::Free; MAX_GRIPPERS],
            len: N as u8,
        }
    }

    /// A stance from one attachment per gripper.
    pub fn from_attachments(attachments: &[Attachment]) -> Result<Stance, StanceError> {
        let mut s = Stance::all_free(attachments.len())?;
        s.slots[..attachments.len()].copy_from_slice(attachments);
        Ok(s)
    }

    /// Number of grippers.
    pub fn grippers(&self) -> usize {
        self.len as usize
    }

    /// The attachments, one per gripper.
    pub fn attachments(&self) -> &[Attachment] {
        &self.slots[..self.len as usize]
    }

    /// The attachment of one gripper (`Free` for an index out of range).
    pub fn get(&self, gripper: usize) -> Attachment {
        if gripper < self.len as usize {
            self.slots[gripper]
        } else {
            Attachment::Free
        }
    }

    /// This stance with one gripper's attachment replaced.
    pub fn with(&self, gripper: usize, attachment: Attachment) -> Result<Stance, StanceError> {
        if gripper >= self.len as usize {
            return Err(StanceError::NoSuchGripper {
                gripper,
                grippers: self.len as usize,
            });
        }
        let mut s = *self;
        s.slots[gripper] = attachment;
        Ok(s)
    }

    /// Number of grippers holding something.
    pub fn holding_count(&self) -> usize {
        self.attachments()
            .iter()
            .filter(|a| matches!(a, Attachment::Holding(_)))
            .count()
    }

    /// The grasps held, with the gripper holding each.
    pub fn held(&self) -> impl Iterator<Item = (usize, GraspId)> + '_ {
        self.attachments()
            .iter()
            .enumerate()
            .filter_map(|(i, a)| a.grasp().map(|g| (i, g)))
    }

    /// The single switch that turns `self` into `other`, if the two stances are adjacent.
    pub fn switch_to(&self, other: &Stance) -> Option<Switch> {
        if self.len != other.len {
            return None;
        }
        let mut found = None;
        for i in 0..self.len as usize {
            if self.slots[i] != other.slots[i] {
                if found.is_some() {
                    return None;
                }
                found = Some(match (self.slots[i], other.slots[i]) {
                    (Attachment::Free, Attachment::Holding(g)) => Switch::Grasp {
                        gripper: i,
                        grasp: g,
                    },
                    (Attachment::Holding(g), Attachment::Free) => Switch::Release {
                        gripper: i,
                        grasp: g,
                    },
                    _ => return None,
                });
            }
        }
        found
    }

    /// Whether the two stances are adjacent (one grasp or one release apart).
    pub fn is_adjacent(&self, other: &Stance) -> bool {
        self.switch_to(other).is_some()
    }

    /// Apply a switch (no check that it fits the current attachment beyond the gripper index).
    pub fn apply(&self, switch: Switch) -> Result<Stance, StanceError> {
        match switch {
            Switch::Grasp { gripper, grasp } => self.with(gripper, Attachment::Holding(grasp)),
            Switch::Release { gripper, .. } => self.with(gripper, Attachment::Free),
        }
    }

    /// Every stance adjacent to this one: each free gripper may take any of its grasps
    /// (`grasps_for(gripper)`), each holding gripper may release. Appended to `out`, in a
    /// deterministic order (gripper by gripper, grasps in the order given).
    pub fn adjacent<'g>(&self, grasps_for: impl Fn(usize) -> &'g [GraspId], out: &mut Vec<Switch>) {
        for i in 0..self.len as usize {
            match self.slots[i] {
                Attachment::Free => {
                    for &g in grasps_for(i) {
                        out.push(Switch::Grasp {
                            gripper: i,
                            grasp: g,
                        });
                    }
                }
                Attachment::Holding(g) => out.push(Switch::Release {
                    gripper: i,
                    grasp: g,
                }),
            }
        }
    }
}

/// One change of stance: a gripper takes a grasp, or lets one go.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub enum Switch {
    /// A free gripper takes a grasp.
    Grasp {
        /// The gripper.
        gripper: usize,
        /// The grasp taken.
        grasp: GraspId,
    },
    /// A holding gripper releases its grasp.
    Release {
        /// The gripper.
        gripper: usize,
        /// The grasp released.
        grasp: GraspId,
    },
}

impl Switch {
    /// The gripper that changes.
    pub fn gripper(&self) -> usize {
        match *self {
            Switch::Grasp { gripper, .. } | Switch::Release { gripper, .. } => gripper,
        }
    }

    /// The grasp taken or released.
    pub fn grasp(&self) -> GraspId {
        match *self {
            Switch::Grasp { grasp, .. } | Switch::Release { grasp, .. } => grasp,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn adjacency_is_one_grasp_or_one_release() {
        let free = Stance::all_free(2).unwrap();
        let a = free.with(0, Attachment::Holding(3)).unwrap();
        let b = a.with(1, Attachment::Holding(5)).unwrap();
        let c = a.with(0, Attachment::Holding(4)).unwrap();
        assert_eq!(
            free.switch_to(&a),
            Some(Switch::Grasp {
                gripper: 0,
                grasp: 3
            })
        );
        assert_eq!(
            a.switch_to(&free),
            Some(Switch::Release {
                gripper: 0,
                grasp: 3
            })
        );
        assert!(a.is_adjacent(&b));
        // a direct regrasp is not adjacent, nor are two changes at once
        assert!(!a.is_adjacent(&c));
        assert!(!free.is_adjacent(&b));
        assert!(!a.is_adjacent(&a));
    }

    #[test]
    fn enumerates_adjacent_stances() {
        let grasps: [Vec<GraspId>; 2] = [vec![1, 2], vec![7]];
        let s = Stance::all_free(2)
            .unwrap()
            .with(1, Attachment::Holding(7))
            .unwrap();
        let mut out = Vec::new();
        s.adjacent(|i| grasps[i].as_slice(), &mut out);
        assert_eq!(out.len(), 3);
        for sw in &out {
            let t = s.apply(*sw).unwrap();
            assert!(s.is_adjacent(&t), "{sw:?}");
        }
    }

    #[test]
    fn rejects_too_many_grippers() {
        assert!(Stance::all_free(MAX_GRIPPERS + 1).is_err());
        assert!(Stance::all_free(1)
            .unwrap()
            .with(1, Attachment::Free)
            .is_err());
    }
}
