//! A replay memory of (input, target) pairs for supervised learning beside the RL loop: a
//! fixed-capacity ring buffer with uniform sampling.
//!
//! The seed's Algorithm 1 trains its height estimator this way: every control step appends a
//! (state, true height) pair, every iteration samples `K` pairs and takes a regression step
//! (see [`crate::supervised::Regressor`]). Written here because it is a flat ring over two
//! preallocated slices: pushing never allocates, so it can sit on a rollout's hot path.
//!
//! Once full, a push overwrites the oldest pair. Sampling draws `K` indices uniformly among
//! the pairs held, with replacement. [`ReplayMemory::clear`] empties it: no pair pushed
//! before a clear is ever sampled after it.

use crate::{Result, RlError};
use rand::{Rng, RngExt};
use serde::{Deserialize, Serialize};

/// The replay memory (see the module documentation).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ReplayMemory {
    input_dim: usize,
    target_dim: usize,
    capacity: usize,
    inputs: Vec<f32>,
    targets: Vec<f32>,
    len: usize,
    next: usize,
    pushed: u64,
}

impl ReplayMemory {
    /// An empty memory of `capacity` pairs of `input_dim` and `target_dim` values (all
    /// positive); its storage is allocated here, once.
    pub fn new(capacity: usize, input_dim: usize, target_dim: usize) -> Result<Self> {
        if capacity == 0 || input_dim == 0 || target_dim == 0 {
            return Err(RlError::config(
                "replay memory",
                format!(
                    "capacity, input and target widths must be positive, got {capacity}, {input_dim}, {target_dim}"
                ),
            ));
        }
        Ok(ReplayMemory {
            input_dim,
            target_dim,
            capacity,
            inputs: vec![0.0; capacity * input_dim],
            targets: vec![0.0; capacity * target_dim],
            len: 0,
            next: 0,
            pushed: 0,
        })
    }

    /// Width of an input.
    pub fn input_dim(&self) -> usize {
        self.input_dim
    }

    /// Width of a target.
    pub fn target_dim(&self) -> usize {
        self.target_dim
    }

    /// Pairs it can hold.
    pub fn capacity(&self) -> usize {
        self.capacity
    }

    /// Pairs it holds.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether it holds no pair.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Pairs pushed since it was made or last cleared (counting those overwritten).
    pub fn pushed(&self) -> u64 {
        self.pushed
    }

    /// Appends one pair, overwriting the oldest once full. Panics if the widths are wrong (a
    /// programming error, not bad data).
    pub fn push(&mut self, input: &[f32], target: &[f32]) {
        assert_eq!(input.len(), self.input_dim, "replay memory: input width");
        assert_eq!(target.len(), self.target_dim, "replay memory: target width");
        let i = self.next;
        self.inputs[i * self.input_dim..(i + 1) * self.input_dim].copy_from_slice(input);
        self.targets[i * self.target_dim..(i + 1) * self.target_dim].copy_from_slice(target);
        self.next = (i + 1) % self.capacity;
        self.len = (self.len + 1).min(self.capacity);
        self.pushed += 1;
    }

    /// Appends a sample-major batch of pairs (in order).
    pub fn push_batch(&mut self, inputs: &[f32], targets: &[f32]) {
        for (x, t) in inputs
            .chunks_exact(self.input_dim)
            .zip(targets.chunks_exact(self.target_dim))
        {
            self.push(x, t);
        }
    }

    /// Forgets every pair (the storage is kept).
    pub fn clear(&mut self) {
        self.len = 0;
        self.next = 0;
        self.pushed = 0;
    }

    /// The pair at slot `i` (`i < len`; slots are not in push order once the ring wrapped).
    pub fn get(&self, i: usize) -> Option<(&[f32], &[f32])> {
        (i < self.len).then(|| {
            (
                &self.inputs[i * self.input_dim..(i + 1) * self.input_dim],
                &self.targets[i * self.target_dim..(i + 1) * self.target_dim],
            )
        })
    }

    /// Draws `inputs.len() / input_dim` pairs uniformly (with replacement) into the
    /// sample-major `inputs` and `targets`. Refuses an empty memory and buffers whose sizes do
    /// not match.
    pub fn sample(
        &self,
        rng: &mut (impl Rng + ?Sized),
        inputs: &mut [f32],
        targets: &mut [f32],
    ) -> Result<usize> {
        if self.len == 0 {
            return Err(RlError::config(
                "replay memory",
                "cannot sample from an empty memory".to_string(),
            ));
        }
        let k = inputs.len() / self.input_dim;
        if inputs.len() != k * self.input_dim || targets.len() != k * self.target_dim {
            return Err(RlError::Size {
                what: "replay sample buffers (k inputs and k targets)",
                expected: k * self.target_dim,
                found: targets.len(),
            });
        }
        let (di, dt) = (self.input_dim, self.target_dim);
        for s in 0..k {
            let i = rng.random_range(0..self.len);
            inputs[s * di..(s + 1) * di].copy_from_slice(&self.inputs[i * di..(i + 1) * di]);
            targets[s * dt..(s + 1) * dt].copy_from_slice(&self.targets[i * dt..(i + 1) * dt]);
        }
        Ok(k)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn holds_at_most_its_capacity_and_overwrites_the_oldest() {
        let mut m = ReplayMemory::new(3, 1, 1).unwrap();
        for i in 0..5 {
            m.push(&[i as f32], &[10.0 * i as f32]);
        }
        assert_eq!((m.len(), m.pushed()), (3, 5));
        let mut held: Vec<f32> = (0..3).map(|i| m.get(i).unwrap().0[0]).collect();
        held.sort_by(f32::total_cmp);
        assert_eq!(held, vec![2.0, 3.0, 4.0]);
        for i in 0..3 {
            let (x, t) = m.get(i).unwrap();
            assert_eq!(t[0], 10.0 * x[0], "pairs stay together");
        }
        assert!(m.get(3).is_none());
    }

    #[test]
    fn samples_uniformly_among_the_pairs_held() {
        let mut m = ReplayMemory::new(8, 2, 1).unwrap();
        for i in 0..4 {
            m.push(&[i as f32, -(i as f32)], &[i as f32]);
        }
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let k = 40_000;
        let mut x = vec![0.0; 2 * k];
        let mut t = vec![0.0; k];
        assert_eq!(m.sample(&mut rng, &mut x, &mut t).unwrap(), k);
        let mut counts = [0usize; 4];
        for s in 0..k {
            assert_eq!(x[2 * s], t[s]);
            assert_eq!(x[2 * s + 1], -t[s]);
            counts[t[s] as usize] += 1;
        }
        // Each of 4 pairs has p = 1/4; 5 standard deviations of a binomial(40000, 1/4) is 433.
        for c in counts {
            assert!((c as f64 - 10_000.0).abs() < 433.0, "{counts:?}");
        }
    }

    #[test]
    fn a_cleared_memory_never_returns_a_pair_from_before() {
        let mut m = ReplayMemory::new(4, 1, 1).unwrap();
        for _ in 0..6 {
            m.push(&[1.0], &[1.0]);
        }
        m.clear();
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        let (mut x, mut t) = (vec![0.0; 16], vec![0.0; 16]);
        assert!(
            m.sample(&mut rng, &mut x, &mut t).is_err(),
            "empty after clear"
        );
        m.push(&[2.0], &[2.0]);
        m.sample(&mut rng, &mut x, &mut t).unwrap();
        assert!(t.iter().all(|&v| v == 2.0), "{t:?}");
        assert_eq!((m.len(), m.pushed()), (1, 1));
    }

    #[test]
    fn refuses_zero_sizes_and_mismatched_buffers() {
        assert!(ReplayMemory::new(0, 1, 1).is_err());
        assert!(ReplayMemory::new(1, 0, 1).is_err());
        let mut m = ReplayMemory::new(2, 2, 1).unwrap();
        m.push(&[0.0, 0.0], &[0.0]);
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        assert!(m.sample(&mut rng, &mut [0.0; 4], &mut [0.0; 3]).is_err());
    }
}
