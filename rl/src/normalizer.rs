//! Running observation normalization (mergeable across workers) and reward scaling.

use crate::comm::Communicator;

use serde::{Deserialize, Serialize};

/// Running mean and variance of vectors (Chan et al.'s parallel update), in `f64`.
///
/// Two accumulators over disjoint data merge into exactly the statistics of the union, so
/// parallel workers can each keep one and [`RunningMeanStd::merge`] them.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunningMeanStd {
    /// Number of vectors seen.
    pub count: f64,
    /// Mean per component.
    pub mean: Vec<f64>,
    /// Sum of squared deviations from the mean per component (`var = m2 / count`).
    pub m2: Vec<f64>,
}

impl RunningMeanStd {
    /// Empty statistics for vectors of `dim` components.
    pub fn new(dim: usize) -> Self {
        RunningMeanStd {
            count: 0.0,
            mean: vec![0.0; dim],
            m2: vec![0.0; dim],
        }
    }

    /// Vector width.
    pub fn dim(&self) -> usize {
        self.mean.len()
    }

    /// Population variance per component (1 where nothing was seen).
    pub fn var(&self, i: usize) -> f64 {
        if self.count > 0.0 {
            self.m2[i] / self.count
        } else {
            1.0
        }
    }

    /// Merges the statistics of another accumulator (disjoint data).
    pub fn merge(&mut self, other: &RunningMeanStd) {
        assert_eq!(
            self.dim(),
            other.dim(),
            "RunningMeanStd::merge: widths differ"
        );
        self.merge_parts(other.count, &other.mean, &other.m2);
    }

    /// [`Self::merge`] of statistics given by their parts (`count`, `mean`, `m2`).
    pub fn merge_parts(&mut self, count: f64, mean: &[f64], m2: &[f64]) {
        if count == 0.0 {
            return;
        }
        let n = self.count + count;
        for i in 0..self.dim() {
            let delta = mean[i] - self.mean[i];
            self.mean[i] += delta * count / n;
            self.m2[i] += m2[i] + delta * delta * self.count * count / n;
        }
        self.count = n;
    }

    /// The statistics of a sample-major `batch` of `dim`-wide vectors as one flat record
    /// `[count, mean (dim), m2 (dim)]` in `out` (`1 + 2 dim` values; two-pass, as
    /// [`Self::update`] computes them): what the ranks of a data-parallel run exchange.
    pub fn batch_record(batch: &[f32], dim: usize, out: &mut [f64]) {
        let n = batch.len() / dim;
        out[0] = n as f64;
        let (mean, m2) = out[1..1 + 2 * dim].split_at_mut(dim);
        mean.fill(0.0);
        m2.fill(0.0);
        if n == 0 {
            return;
        }
        for x in batch.chunks_exact(dim) {
            for (m, v) in mean.iter_mut().zip(x) {
                *m += *v as f64;
            }
        }
        for m in mean.iter_mut() {
            *m /= n as f64;
        }
        for x in batch.chunks_exact(dim) {
            for ((s, m), v) in m2.iter_mut().zip(mean.iter()).zip(x) {
                let e = *v as f64 - m;
                *s += e * e;
            }
        }
    }

    /// Merges the records of every rank ([`Self::batch_record`], concatenated in rank order
    /// as [`Communicator::all_gather`] gives them), in rank order: the statistics of the
    /// union of the ranks' batches.
    pub fn merge_records(&mut self, records: &[f64]) {
        let d = self.dim();
        for r in records.chunks_exact(1 + 2 * d) {
            self.merge_parts(r[0], &r[1..1 + d], &r[1 + d..1 + 2 * d]);
        }
    }

    /// Adds a sample-major batch of vectors (two-pass statistics of the batch, then a merge);
    /// `scratch` must hold `1 + 2 * dim` values (so the update allocates nothing).
    pub fn update(&mut self, batch: &[f32], scratch: &mut [f64]) {
        let d = self.dim();
        if batch.len() < d {
            return;
        }
        Self::batch_record(batch, d, scratch);
        let (n, rest) = scratch[..1 + 2 * d]
            .split_first()
            .expect("1 + 2 dim values");
        let (mean, m2) = rest.split_at(d);
        self.merge_parts(*n, mean, m2);
    }
}

/// Observation normalizer: `clip((x - mean) / sqrt(var + eps), -clip, clip)` with running
/// statistics, saved with the policy so inference uses the training-time statistics.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ObsNormalizer {
    /// The running statistics.
    pub stats: RunningMeanStd,
    /// Variance epsilon.
    pub eps: f64,
    /// Symmetric clip of normalized values.
    pub clip: f32,
    /// Whether [`Self::update`] changes the statistics (false freezes them, as at inference).
    pub enabled: bool,
    #[serde(skip)]
    scale: Vec<f32>,
    #[serde(skip)]
    shift: Vec<f32>,
    #[serde(skip)]
    scratch: Vec<f64>,
    // Data-parallel runs: this rank's batch record and every rank's.
    #[serde(skip)]
    record: Vec<f64>,
    #[serde(skip)]
    records: Vec<f64>,
}

impl ObsNormalizer {
    /// A normalizer for `dim`-wide observations; `enabled = false` makes it the identity
    /// (statistics never updated, mean 0, variance 1 and `eps` ignored).
    pub fn new(dim: usize, enabled: bool, clip: f32) -> Self {
        let mut n = ObsNormalizer {
            stats: RunningMeanStd::new(dim),
            eps: 1e-8,
            clip,
            enabled,
            scale: Vec::new(),
            shift: Vec::new(),
            scratch: Vec::new(),
            record: Vec::new(),
            records: Vec::new(),
        };
        n.refresh();
        n
    }

    /// Rebuilds the cached `f32` affine map after the statistics changed by hand.
    pub fn refresh(&mut self) {
        let d = self.stats.dim();
        self.scale.resize(d, 1.0);
        self.shift.resize(d, 0.0);
        self.scratch.resize(1 + 2 * d, 0.0);
        for i in 0..d {
            if self.enabled && self.stats.count > 0.0 {
                let s = 1.0 / (self.stats.var(i) + self.eps).sqrt();
                self.scale[i] = s as f32;
                self.shift[i] = (-self.stats.mean[i] * s) as f32;
            } else {
                self.scale[i] = 1.0;
                self.shift[i] = 0.0;
            }
        }
    }

    /// Observation width.
    pub fn dim(&self) -> usize {
        self.stats.dim()
    }

    /// The `f32` affine map [`Self::normalize`] applies before clipping: `(scale, shift)` with
    /// `x ↦ clip(x · scale + shift, -clip, clip)`.
    pub fn affine(&self) -> (&[f32], &[f32]) {
        (self.scale.as_slice(), self.shift.as_slice())
    }

    /// Adds a batch to the statistics (no-op when disabled).
    pub fn update(&mut self, batch: &[f32]) {
        if self.enabled {
            self.stats.update(batch, &mut self.scratch);
            self.refresh();
        }
    }

    /// [`Self::update`] in a data-parallel run: every rank's batch statistics are gathered and
    /// merged in rank order, so all ranks hold the statistics of the union of their batches
    /// (with one rank, exactly [`Self::update`]).
    pub fn update_across(&mut self, batch: &[f32], comm: &dyn Communicator) {
        if comm.size() == 1 {
            return self.update(batch);
        }
        if !self.enabled {
            return;
        }
        let d = self.dim();
        self.record.resize(1 + 2 * d, 0.0);
        self.records.resize(comm.size() * (1 + 2 * d), 0.0);
        RunningMeanStd::batch_record(batch, d, &mut self.record);
        comm.all_gather(&self.record, &mut self.records);
        self.stats.merge_records(&self.records);
        self.refresh();
    }

    /// Rank 0's statistics copied to every rank.
    pub fn broadcast(&mut self, comm: &dyn Communicator) {
        if comm.size() == 1 {
            return;
        }
        broadcast_stats(&mut self.stats, comm);
        self.refresh();
    }

    /// Normalizes a sample-major batch in place.
    pub fn normalize(&self, batch: &mut [f32]) {
        let d = self.dim();
        let c = self.clip;
        for x in batch.chunks_exact_mut(d) {
            for ((v, s), t) in x.iter_mut().zip(&self.scale).zip(&self.shift) {
                *v = (*v * s + t).clamp(-c, c);
            }
        }
    }

    /// Normalizes `src` into `dst`.
    pub fn normalize_into(&self, src: &[f32], dst: &mut [f32]) {
        dst.copy_from_slice(src);
        self.normalize(dst);
    }
}

/// Reward scaling by the running standard deviation of the discounted return (as Gymnasium's
/// `NormalizeReward`): `r / sqrt(var(G) + eps)` with `G <- gamma G (1 - done) + r` per env.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RewardScaler {
    /// Running statistics of the per-env discounted returns.
    pub stats: RunningMeanStd,
    /// Discounted return of each env's current episode.
    pub returns: Vec<f64>,
    /// Discount.
    pub gamma: f64,
    /// Variance epsilon.
    pub eps: f64,
    // Data-parallel runs: every rank's batch record `[count, mean, m2]`.
    #[serde(skip)]
    records: Vec<f64>,
}

impl RewardScaler {
    /// A scaler for `num_envs` environments.
    pub fn new(num_envs: usize, gamma: f64) -> Self {
        RewardScaler {
            stats: RunningMeanStd::new(1),
            returns: vec![0.0; num_envs],
            gamma,
            eps: 1e-8,
            records: Vec::new(),
        }
    }

    /// Updates the return statistics with this step's rewards and scales them in place;
    /// `done[i]` ends env `i`'s episode after this reward.
    pub fn scale(&mut self, rewards: &mut [f32], done: &[bool]) {
        self.scale_across(rewards, done, &crate::comm::SingleProcess)
    }

    /// [`Self::scale`] in a data-parallel run: the return statistics of every rank's batch
    /// are merged in rank order, so every rank scales by the same statistics.
    pub fn scale_across(&mut self, rewards: &mut [f32], done: &[bool], comm: &dyn Communicator) {
        let n = rewards.len() as f64;
        // Batch mean/M2 of the updated returns, merged into the running statistics.
        let mut mean = 0.0;
        for (g, r) in self.returns.iter_mut().zip(rewards.iter()) {
            *g = self.gamma * *g + *r as f64;
            mean += *g;
        }
        mean /= n;
        let m2: f64 = self.returns.iter().map(|g| (g - mean).powi(2)).sum();
        if comm.size() == 1 {
            self.stats.merge_parts(n, &[mean], &[m2]);
        } else {
            self.records.resize(3 * comm.size(), 0.0);
            comm.all_gather(&[n, mean, m2], &mut self.records);
            self.stats.merge_records(&self.records);
        }
        let s = 1.0 / (self.stats.var(0) + self.eps).sqrt();
        for (r, g) in rewards.iter_mut().zip(self.returns.iter_mut().zip(done)) {
            *r = (*r as f64 * s) as f32;
            if *g.1 {
                *g.0 = 0.0;
            }
        }
    }
}

/// Rank 0's `stats` copied to every rank.
pub fn broadcast_stats(stats: &mut RunningMeanStd, comm: &dyn Communicator) {
    let d = stats.dim();
    let mut buf = Vec::with_capacity(1 + 2 * d);
    buf.push(stats.count);
    buf.extend_from_slice(&stats.mean);
    buf.extend_from_slice(&stats.m2);
    comm.broadcast(&mut buf);
    stats.count = buf[0];
    stats.mean.copy_from_slice(&buf[1..1 + d]);
    stats.m2.copy_from_slice(&buf[1 + d..]);
}

#[cfg(test)]
mod tests {
    use super::*;

    fn two_pass(data: &[f32], d: usize) -> (Vec<f64>, Vec<f64>) {
        let n = (data.len() / d) as f64;
        let mut mean = vec![0.0; d];
        for x in data.chunks(d) {
            for i in 0..d {
                mean[i] += x[i] as f64 / n;
            }
        }
        let mut var = vec![0.0; d];
        for x in data.chunks(d) {
            for i in 0..d {
                var[i] += (x[i] as f64 - mean[i]).powi(2) / n;
            }
        }
        (mean, var)
    }

    /// Workers that each saw part of the data merge into the two-pass statistics of all of it.
    #[test]
    fn merge_matches_two_pass() {
        let d = 3;
        let data: Vec<f32> = (0..3 * 1000)
            .map(|i| ((i * 7919 % 1013) as f32 / 100.0 - 5.0) * (1.0 + (i % 3) as f32) + 100.0)
            .collect();
        let mut workers = [
            RunningMeanStd::new(d),
            RunningMeanStd::new(d),
            RunningMeanStd::new(d),
        ];
        let mut scratch = vec![0.0; 1 + 2 * d];
        // Uneven chunks, several updates each.
        let cuts = [0usize, 37, 400, 401, 777, 1000];
        for (k, w) in cuts.windows(2).enumerate() {
            workers[k % 3].update(&data[w[0] * d..w[1] * d], &mut scratch);
        }
        let mut total = RunningMeanStd::new(d);
        for w in &workers {
            total.merge(w);
        }
        let (mean, var) = two_pass(&data, d);
        assert_eq!(total.count, 1000.0);
        for i in 0..d {
            assert!((total.mean[i] - mean[i]).abs() < 1e-9 * mean[i].abs());
            assert!(
                (total.var(i) - var[i]).abs() < 1e-9 * var[i],
                "{} {}",
                total.var(i),
                var[i]
            );
        }
    }

    #[test]
    fn normalizer_whitens_and_clips() {
        let mut n = ObsNormalizer::new(2, true, 5.0);
        let data: Vec<f32> = (0..2000)
            .map(|i| {
                if i % 2 == 0 {
                    3.0 + (i % 7) as f32
                } else {
                    -1.0
                }
            })
            .collect();
        n.update(&data);
        let mut x = data.clone();
        n.normalize(&mut x);
        let (mean, var) = two_pass(&x, 2);
        assert!(
            mean[0].abs() < 1e-5 && (var[0] - 1.0).abs() < 1e-4,
            "{mean:?} {var:?}"
        );
        // Constant component: normalized to 0, not NaN.
        assert!(x[1].abs() < 1e-3 && x.iter().all(|v| v.is_finite()));
        let mut far = [1e6f32, -1.0];
        n.normalize(&mut far);
        assert_eq!(far[0], 5.0);
        // Disabled: identity.
        let mut off = ObsNormalizer::new(2, false, 5.0);
        off.update(&data);
        let mut y = [2.5f32, -3.0];
        off.normalize(&mut y);
        assert_eq!(y, [2.5, -3.0]);
    }

    #[test]
    fn reward_scaler_tracks_discounted_return() {
        let mut s = RewardScaler::new(2, 0.5);
        let mut r = [1.0f32, 2.0];
        s.scale(&mut r, &[false, true]);
        assert_eq!(s.returns, vec![1.0, 0.0]);
        let mut r2 = [1.0f32, 2.0];
        s.scale(&mut r2, &[false, false]);
        assert_eq!(s.returns, vec![1.5, 2.0]);
        // Statistics over the returns seen: {1, 2, 1.5, 2}.
        let all = [1.0f64, 2.0, 1.5, 2.0];
        let m = all.iter().sum::<f64>() / 4.0;
        let v = all.iter().map(|g| (g - m).powi(2)).sum::<f64>() / 4.0;
        assert!((s.stats.var(0) - v).abs() < 1e-12);
        assert!((r2[1] as f64 - 2.0 / (v + 1e-8).sqrt()).abs() < 1e-5);
    }
}
