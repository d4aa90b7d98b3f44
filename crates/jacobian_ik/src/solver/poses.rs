//! The poses a solve keeps of its joints besides the one they are in, for the loop's
//! [`Poses`](super::solve_loop::Poses): written once for chains and skeletons.

use glam::Quat;

use crate::Joint;
use crate::joint::Joints;

/// Which of [`PoseStore::turns`] holds which pose.
const START: usize = 0;
const BEST: usize = 1;
const STASH: usize = 2;

/// The start, the best pose seen and the best before a nudge left it (the stash): each joint's
/// angle, and each ball's turn where the joints have balls. Its buffers only grow, so a solve of
/// no more joints than before allocates nothing.
#[derive(Clone, Debug, Default)]
pub(crate) struct PoseStore {
    start: Vec<f32>,
    best: Vec<f32>,
    stash: Vec<f32>,
    /// The balls' rotations at the start, the best pose and the stash (one per joint, used
    /// only where `balls`).
    turns: [Vec<Quat>; 3],
}

impl PoseStore {
    /// Takes `joints`' pose as the start, the best and the stash (`balls`: the joints have
    /// balls, whose turns are kept too).
    pub(crate) fn begin(&mut self, joints: &[Joint], balls: bool) {
        let n = joints.len();
        for angles in [&mut self.start, &mut self.best, &mut self.stash] {
            if angles.len() < n {
                angles.resize(n, 0.0);
            }
        }
        joints.angles_into(&mut self.start);
        self.best[..n].copy_from_slice(&self.start[..n]);
        self.stash[..n].copy_from_slice(&self.start[..n]);
        if balls {
            for turns in &mut self.turns {
                if turns.len() < n {
                    turns.resize(n, Quat::IDENTITY);
                }
            }
            let [start, best, stash] = &mut self.turns;
            joints.turns_into(start);
            best[..n].copy_from_slice(&start[..n]);
            stash[..n].copy_from_slice(&start[..n]);
        }
    }

    /// Keeps `joints`' pose as the best.
    pub(crate) fn keep_best(&mut self, joints: &[Joint], balls: bool) {
        joints.angles_into(&mut self.best);
        if balls {
            joints.turns_into(&mut self.turns[BEST]);
        }
    }

    /// Puts `joints` back in the best pose.
    pub(crate) fn restore_best(&self, joints: &mut [Joint], balls: bool) {
        self.restore(BEST, &self.best, joints, balls);
    }

    /// Sets the best pose of `n` joints aside (before a nudge).
    pub(crate) fn stash_best(&mut self, n: usize, balls: bool) {
        self.stash[..n].copy_from_slice(&self.best[..n]);
        if balls {
            let [_, best, stash] = &mut self.turns;
            stash[..n].copy_from_slice(&best[..n]);
        }
    }

    /// Puts `joints` back in the pose set aside.
    pub(crate) fn restore_stash(&self, joints: &mut [Joint], balls: bool) {
        self.restore(STASH, &self.stash, joints, balls);
    }

    /// Puts `joints` back in the start.
    pub(crate) fn restore_start(&self, joints: &mut [Joint], balls: bool) {
        self.restore(START, &self.start, joints, balls);
    }

    fn restore(&self, which: usize, angles: &[f32], joints: &mut [Joint], balls: bool) {
        joints.set_angles(angles);
        if balls {
            joints.set_turns(&self.turns[which]);
        }
    }
}
