//! TD3's replay buffer: a ring of transitions (s, a/rating, r, s', done) stored as flat f32
//! arrays, each with the DP's label at s (unit command and BC weight; NaN where the DP has
//! none) for the BC term of DRL-BC. Uniform sampling from the trainer's seeded generator; a
//! byte encoding for checkpoints.

use crate::rng::SplitMix64;
use anyhow::{ensure, Result};
use controller::N_IN;

/// One transition.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Transition {
    pub s: [f32; N_IN],
    /// The unit command in [−1, 1]: by default the actor's command plus exploration noise before
    /// the limiter; with `rl.replay_command = "applied"` the one the limiter let through
    /// ([`crate::train::ReplayCommand`]).
    pub a: f32,
    pub r: f32,
    pub s2: [f32; N_IN],
    pub done: bool,
    /// The DP's command at s / rating (NaN: no label).
    pub label: f32,
    /// BC weight of the label (0 with no label).
    pub label_w: f32,
}

/// Columns of a sampled batch, row-major, ready for tensors.
#[derive(Clone, Debug, Default)]
pub struct Batch {
    pub s: Vec<f32>,
    pub a: Vec<f32>,
    pub r: Vec<f32>,
    pub s2: Vec<f32>,
    /// 1 − done.
    pub not_done: Vec<f32>,
    /// Label (0 where none) and its weight (0 where none).
    pub label: Vec<f32>,
    pub label_w: Vec<f32>,
}

impl Batch {
    pub fn len(&self) -> usize {
        self.a.len()
    }
    pub fn is_empty(&self) -> bool {
        self.a.is_empty()
    }
}

/// Number of f32 columns per transition in storage.
const ROW: usize = 2 * N_IN + 5;

/// The ring buffer.
#[derive(Clone, Debug, PartialEq)]
pub struct Replay {
    capacity: usize,
    /// `ROW` floats per transition: s, a, r, s2, done, label, label_w.
    data: Vec<f32>,
    len: usize,
    next: usize,
}

impl Replay {
    pub fn new(capacity: usize) -> Self {
        Self {
            capacity: capacity.max(1),
            data: Vec::new(),
            len: 0,
            next: 0,
        }
    }

    pub fn len(&self) -> usize {
        self.len
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    pub fn capacity(&self) -> usize {
        self.capacity
    }

    /// Append, overwriting the oldest transition once full.
    pub fn push(&mut self, t: &Transition) {
        let mut row = [0.0_f32; ROW];
        row[..N_IN].copy_from_slice(&t.s);
        row[N_IN] = t.a;
        row[N_IN + 1] = t.r;
        row[N_IN + 2..2 * N_IN + 2].copy_from_slice(&t.s2);
        row[2 * N_IN + 2] = f32::from(u8::from(t.done));
        row[2 * N_IN + 3] = t.label;
        row[2 * N_IN + 4] = t.label_w;
        if self.len < self.capacity {
            self.data.extend_from_slice(&row);
            self.len += 1;
        } else {
            self.data[self.next * ROW..(self.next + 1) * ROW].copy_from_slice(&row);
        }
        self.next = (self.next + 1) % self.capacity;
    }

    /// The transition at `i` (0 ≤ i < len, storage order).
    pub fn get(&self, i: usize) -> Transition {
        let r = &self.data[i * ROW..(i + 1) * ROW];
        let mut s = [0.0; N_IN];
        let mut s2 = [0.0; N_IN];
        s.copy_from_slice(&r[..N_IN]);
        s2.copy_from_slice(&r[N_IN + 2..2 * N_IN + 2]);
        Transition {
            s,
            a: r[N_IN],
            r: r[N_IN + 1],
            s2,
            done: r[2 * N_IN + 2] != 0.0,
            label: r[2 * N_IN + 3],
            label_w: r[2 * N_IN + 4],
        }
    }

    /// `n` transitions drawn uniformly with replacement.
    pub fn sample(&self, n: usize, rng: &mut SplitMix64) -> Batch {
        let mut b = Batch {
            s: Vec::with_capacity(n * N_IN),
            a: Vec::with_capacity(n),
            r: Vec::with_capacity(n),
            s2: Vec::with_capacity(n * N_IN),
            not_done: Vec::with_capacity(n),
            label: Vec::with_capacity(n),
            label_w: Vec::with_capacity(n),
        };
        if self.len == 0 {
            return b;
        }
        for _ in 0..n {
            let r = &self.data[rng.below(self.len) * ROW..][..ROW];
            b.s.extend_from_slice(&r[..N_IN]);
            b.a.push(r[N_IN]);
            b.r.push(r[N_IN + 1]);
            b.s2.extend_from_slice(&r[N_IN + 2..2 * N_IN + 2]);
            b.not_done.push(1.0 - r[2 * N_IN + 2]);
            let (l, w) = (r[2 * N_IN + 3], r[2 * N_IN + 4]);
            if l.is_finite() {
                b.label.push(l);
                b.label_w.push(w);
            } else {
                b.label.push(0.0);
                b.label_w.push(0.0);
            }
        }
        b
    }

    /// Bytes for a checkpoint: capacity, len, next (u64 LE each), then the f32 data (LE).
    pub fn to_bytes(&self) -> Vec<u8> {
        let mut out = Vec::with_capacity(24 + self.data.len() * 4);
        for v in [self.capacity, self.len, self.next] {
            out.extend_from_slice(&(v as u64).to_le_bytes());
        }
        for v in &self.data {
            out.extend_from_slice(&v.to_le_bytes());
        }
        out
    }

    /// Inverse of [`Self::to_bytes`], checking every length.
    pub fn from_bytes(b: &[u8]) -> Result<Self> {
        ensure!(b.len() >= 24, "replay buffer: truncated header");
        let word = |i: usize| -> usize {
            let mut w = [0u8; 8];
            w.copy_from_slice(&b[i * 8..i * 8 + 8]);
            u64::from_le_bytes(w) as usize
        };
        let (capacity, len, next) = (word(0), word(1), word(2));
        ensure!(
            capacity >= 1 && len <= capacity && next < capacity,
            "replay buffer: inconsistent header (capacity {capacity}, len {len}, next {next})"
        );
        let body = &b[24..];
        ensure!(
            body.len() == len * ROW * 4,
            "replay buffer: {} data bytes, header says {}",
            body.len(),
            len * ROW * 4
        );
        let data = body
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .collect();
        Ok(Self {
            capacity,
            data,
            len,
            next,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn t(i: usize) -> Transition {
        let x = i as f32;
        Transition {
            s: [x, 0.5, 0.75, 0.1],
            a: 0.01 * x,
            r: -x,
            s2: [x + 1.0, 0.5, 0.75, 0.2],
            done: i.is_multiple_of(7),
            label: if i.is_multiple_of(3) { f32::NAN } else { 0.2 },
            label_w: if i.is_multiple_of(3) { 0.0 } else { 1.5 },
        }
    }

    #[test]
    fn ring_overwrites_oldest() {
        let mut r = Replay::new(5);
        for i in 0..8 {
            r.push(&t(i));
        }
        assert_eq!(r.len(), 5);
        // Slots 0..3 now hold 5, 6, 7; slots 3, 4 still 3, 4.
        assert_eq!(r.get(0).s[0], 5.0);
        assert_eq!(r.get(2).s[0], 7.0);
        assert_eq!(r.get(3).s[0], 3.0);
        assert!(r.get(0).label.is_finite());
        assert!(r.get(3).label.is_nan());
    }

    #[test]
    fn sample_is_seeded_and_masks_missing_labels() {
        let mut r = Replay::new(100);
        for i in 0..30 {
            r.push(&t(i));
        }
        let b1 = r.sample(64, &mut SplitMix64::new(3));
        let b2 = r.sample(64, &mut SplitMix64::new(3));
        assert_eq!(b1.s, b2.s);
        assert_eq!(b1.len(), 64);
        for i in 0..64 {
            let id = b1.s[i * N_IN] as usize;
            assert_eq!(b1.r[i], -(id as f32));
            assert_eq!(b1.not_done[i], if id.is_multiple_of(7) { 0.0 } else { 1.0 });
            if id.is_multiple_of(3) {
                assert_eq!((b1.label[i], b1.label_w[i]), (0.0, 0.0));
            } else {
                assert_eq!((b1.label[i], b1.label_w[i]), (0.2, 1.5));
            }
        }
    }

    #[test]
    fn bytes_round_trip_and_refuse_damage() {
        let mut r = Replay::new(4);
        for i in 0..6 {
            r.push(&t(i));
        }
        let b = r.to_bytes();
        let back = Replay::from_bytes(&b).unwrap();
        // NaN labels compare unequal; compare the bit patterns.
        assert_eq!(back.to_bytes(), b);
        assert!(Replay::from_bytes(&b[..b.len() - 1]).is_err());
        assert!(Replay::from_bytes(&b[..10]).is_err());
    }
}
