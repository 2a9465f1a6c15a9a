//! Proximal policy optimization (Schulman et al. 2017), actor-critic with the clipped
//! surrogate objective, as in rsl_rl and CleanRL: GAE, advantage normalization, clipped value
//! loss, entropy bonus, epochs of shuffled minibatches, global gradient-norm clipping and a
//! fixed or KL-adaptive learning rate.
//!
//! The loss of a minibatch of `B` samples is
//! `L = mean_i(-min(r_i A_i, clip(r_i, 1-eps, 1+eps) A_i))
//!    + c_v mean_i(max((V_i - R_i)^2, (V_old,i + clip(V_i - V_old,i, -eps_v, eps_v) - R_i)^2))
//!    - c_e mean_i(H_i)`
//! with `r_i = exp(logp_i - logp_old,i)`. Its gradient is assembled by hand from
//! [`clipped_surrogate`] and [`clipped_value_loss`] and backpropagated through the networks.

use crate::adam::{clip_global_norm, Adam, AdamConfig};
use crate::comm::{Communicator, SingleProcess};
use crate::error::{Result, RlError};
use crate::mlp::MlpWorkspace;
use crate::storage::Rollout;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

// The model moved to `crate::actor_critic`; these paths stay for the crates that use them
// (`anymal` builds `rl::ppo::ActorCritic` and `rl::ppo::PolicyConfig`).
pub use crate::actor_critic::{ActorCritic, DistributionConfig, PolicyConfig};

/// Learning-rate schedule.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case", tag = "kind")]
pub enum LrSchedule {
    /// Constant learning rate.
    Fixed,
    /// rsl_rl's rule, applied before every minibatch step: divide the learning rate by 1.5 when
    /// the KL to the rollout policy exceeds `2 desired_kl`, multiply it by 1.5 when it is below
    /// `desired_kl / 2`, within `[min_lr, max_lr]`.
    Adaptive {
        /// Target KL divergence.
        #[schemars(extend("range" = "(0, inf)"))]
        desired_kl: f64,
        /// Lower bound (rsl_rl: 1e-5).
        #[schemars(extend("range" = "(0, 1]"))]
        min_lr: f64,
        /// Upper bound (rsl_rl: 1e-2).
        #[schemars(extend("range" = "(0, 1]"))]
        max_lr: f64,
    },
}

/// One step of the KL-adaptive rule (see [`LrSchedule::Adaptive`]); `Fixed` returns `lr`.
pub fn adapt_lr(schedule: LrSchedule, lr: f64, kl: f64) -> f64 {
    match schedule {
        LrSchedule::Fixed => lr,
        LrSchedule::Adaptive {
            desired_kl,
            min_lr,
            max_lr,
        } => {
            if kl > 2.0 * desired_kl {
                (lr / 1.5).max(min_lr)
            } else if kl < 0.5 * desired_kl && kl > 0.0 {
                (lr * 1.5).min(max_lr)
            } else {
                lr
            }
        }
    }
}

/// PPO hyperparameters (defaults follow rsl_rl's locomotion settings).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct PpoConfig {
    /// Passes over the rollout per update.
    #[schemars(extend("range" = "[1, 1000]"))]
    pub epochs: usize,
    /// Minibatches per pass.
    #[schemars(extend("range" = "[1, 1000000]"))]
    pub minibatches: usize,
    /// Surrogate clip range `eps`.
    #[schemars(extend("range" = "(0, 1]"))]
    pub clip: f64,
    /// Value clip range `eps_v` (`None`: plain squared error).
    #[schemars(extend("range" = "(0, inf)"))]
    pub value_clip: Option<f64>,
    /// Weight `c_v` of the value loss.
    #[schemars(extend("range" = "[0, inf)"))]
    pub value_coef: f64,
    /// Weight `c_e` of the entropy bonus.
    #[schemars(extend("range" = "[0, inf)"))]
    pub entropy_coef: f64,
    /// Discount.
    #[schemars(extend("range" = "[0, 1]"))]
    pub gamma: f64,
    /// GAE lambda.
    #[schemars(extend("range" = "[0, 1]"))]
    pub lambda: f64,
    /// Global gradient-norm limit (`None`: no clipping).
    #[schemars(extend("range" = "(0, inf)"))]
    pub max_grad_norm: Option<f64>,
    /// Initial learning rate.
    #[schemars(extend("range" = "(0, 1]"))]
    pub lr: f64,
    /// Learning-rate schedule.
    pub schedule: LrSchedule,
    /// Normalize advantages over the whole rollout before the update.
    pub normalize_advantages: bool,
    /// Adam's beta1, beta2, eps (the learning rate comes from `lr`).
    pub adam: AdamConfig,
    /// Threads for the update's GEMMs (1: the calling thread).
    #[schemars(extend("range" = "[1, 1024]"))]
    pub threads: usize,
}

impl Default for PpoConfig {
    fn default() -> Self {
        PpoConfig {
            epochs: 5,
            minibatches: 4,
            clip: 0.2,
            value_clip: Some(0.2),
            value_coef: 1.0,
            entropy_coef: 0.01,
            gamma: 0.99,
            lambda: 0.95,
            max_grad_norm: Some(1.0),
            lr: 1e-3,
            schedule: LrSchedule::Adaptive {
                desired_kl: 0.01,
                min_lr: 1e-5,
                max_lr: 1e-2,
            },
            normalize_advantages: true,
            adam: AdamConfig::default(),
            threads: 1,
        }
    }
}

impl PpoConfig {
    /// Checks ranges; errors name the field.
    pub fn validate(&self) -> Result<()> {
        if self.epochs == 0 {
            return Err(RlError::config("ppo.epochs", "must be at least 1"));
        }
        if self.minibatches == 0 {
            return Err(RlError::config("ppo.minibatches", "must be at least 1"));
        }
        if self.clip.is_nan() || self.clip <= 0.0 {
            return Err(RlError::config("ppo.clip", "must be positive"));
        }
        if !(0.0..=1.0).contains(&self.gamma) {
            return Err(RlError::config("ppo.gamma", "must be in [0, 1]"));
        }
        if !(0.0..=1.0).contains(&self.lambda) {
            return Err(RlError::config("ppo.lambda", "must be in [0, 1]"));
        }
        if self.lr.is_nan() || self.lr <= 0.0 {
            return Err(RlError::config("ppo.lr", "must be positive"));
        }
        if matches!(self.schedule, LrSchedule::Adaptive { .. })
            && self.epochs * self.minibatches < 2
        {
            // Each minibatch step adapts the rate to the KL its own forward pass measures,
            // before its gradient step: with one step per update that KL is always 0.
            return Err(RlError::config(
                "ppo.schedule",
                "the adaptive schedule reads the KL left by the earlier minibatch steps of an update: expected epochs x minibatches of at least 2 (or kind = \"fixed\")",
            ));
        }
        Ok(())
    }
}

/// Per-sample clipped surrogate loss `-min(r A, clip(r, 1-eps, 1+eps) A)` and its derivative
/// with respect to the ratio `r` (zero where the clipped branch is the minimum and active).
pub fn clipped_surrogate(ratio: f64, adv: f64, clip: f64) -> (f64, f64) {
    let unclipped = ratio * adv;
    let clipped = ratio.clamp(1.0 - clip, 1.0 + clip) * adv;
    if unclipped <= clipped {
        (-unclipped, -adv)
    } else {
        (-clipped, 0.0)
    }
}

/// Per-sample clipped value loss `max((v - R)^2, (v_old + clip(v - v_old, -eps, eps) - R)^2)`
/// and its derivative with respect to `v` (`clip = None`: `(v - R)^2`).
pub fn clipped_value_loss(v: f64, v_old: f64, ret: f64, clip: Option<f64>) -> (f64, f64) {
    let e = v - ret;
    let plain = e * e;
    match clip {
        None => (plain, 2.0 * e),
        Some(c) => {
            let dv = v - v_old;
            let vc = v_old + dv.clamp(-c, c);
            let ec = vc - ret;
            let clipped = ec * ec;
            if plain >= clipped {
                (plain, 2.0 * e)
            } else if dv.abs() < c {
                (clipped, 2.0 * ec)
            } else {
                (clipped, 0.0)
            }
        }
    }
}

/// Statistics of one update (means over all minibatch steps unless said otherwise).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct UpdateStats {
    /// Surrogate loss.
    pub surrogate_loss: f64,
    /// Value loss (before `value_coef`).
    pub value_loss: f64,
    /// Mean entropy of the action distribution.
    pub entropy: f64,
    /// KL(rollout policy || current policy), measured before each step.
    pub approx_kl: f64,
    /// Fraction of samples with `|r - 1| > clip`.
    pub clip_fraction: f64,
    /// Global gradient norm before clipping.
    pub grad_norm: f64,
    /// Learning rate after the update.
    pub learning_rate: f64,
    /// `1 - Var(R - V) / Var(R)` of the rollout's values and value targets.
    pub explained_variance: f64,
    /// The distribution's spread (mean action std) after the update.
    pub action_std: f64,
}

/// Minibatch buffers (sample-major), sized at construction.
#[derive(Clone, Debug, Default)]
struct Minibatch {
    obs: Vec<f32>,
    actions: Vec<f32>,
    old_out: Vec<f32>,
    old_logp: Vec<f32>,
    adv: Vec<f32>,
    ret: Vec<f32>,
    old_v: Vec<f32>,
    logp: Vec<f32>,
    dlogp: Vec<f32>,
    grad_out: Vec<f32>,
    grad_v: Vec<f32>,
}

/// PPO's optimizer state and scratch buffers; [`Ppo::update`] is allocation-free after the
/// first call for a given rollout size.
#[derive(Debug)]
pub struct Ppo {
    /// Hyperparameters.
    pub config: PpoConfig,
    /// Current learning rate (changes under the adaptive schedule).
    pub lr: f64,
    /// Adam state of the actor.
    pub adam_actor: Adam<f32>,
    /// Adam state of the critic.
    pub adam_critic: Adam<f32>,
    /// Adam state of the distribution parameters.
    pub adam_dist: Adam<f32>,
    /// Whether updates move the actor and the distribution parameters (true by default);
    /// when false only the critic learns and the learning rate is held (the runner's
    /// `actor_warmup_iterations`).
    pub train_actor: bool,
    ws_actor: MlpWorkspace<f32>,
    ws_critic: MlpWorkspace<f32>,
    g_actor: Vec<f32>,
    g_critic: Vec<f32>,
    g_dist: Vec<f32>,
    g_dist64: Vec<f64>,
    old_params: Vec<f32>,
    perm: Vec<usize>,
    mb: Minibatch,
    // Data-parallel runs: the sum exchanged per minibatch (gradients, then loss statistics)
    // and the ranks' rollout sizes.
    reduce: Vec<f64>,
    counts: Vec<f64>,
}

impl Ppo {
    /// Optimizer state for `ac`.
    pub fn new(config: PpoConfig, ac: &ActorCritic) -> Result<Self> {
        config.validate()?;
        let adam = AdamConfig {
            lr: config.lr,
            ..config.adam
        };
        let mut ws_actor = ac.actor.workspace(1);
        let mut ws_critic = ac.critic.workspace(1);
        ws_actor.set_threads(config.threads);
        ws_critic.set_threads(config.threads);
        let np = ac.dist.params().len();
        Ok(Ppo {
            lr: config.lr,
            adam_actor: Adam::new(ac.actor.num_params(), adam),
            adam_critic: Adam::new(ac.critic.num_params(), adam),
            adam_dist: Adam::new(np, adam),
            train_actor: true,
            ws_actor,
            ws_critic,
            g_actor: vec![0.0; ac.actor.num_params()],
            g_critic: vec![0.0; ac.critic.num_params()],
            g_dist: vec![0.0; np],
            g_dist64: vec![0.0; np],
            old_params: vec![0.0; np],
            perm: Vec::new(),
            mb: Minibatch::default(),
            reduce: Vec::new(),
            counts: Vec::new(),
            config,
        })
    }

    /// Sizes the buffers for a rollout of `r.len()` local samples out of `total` over all
    /// ranks.
    fn ensure(&mut self, r: &Rollout, total: usize) {
        let m = total.div_ceil(self.config.minibatches).min(r.len());
        if self.perm.len() != total {
            self.perm = vec![0; total];
        }
        let mb = &mut self.mb;
        if mb.adv.len() < m {
            mb.obs = vec![0.0; m * r.obs_dim];
            mb.actions = vec![0.0; m * r.action_dim];
            mb.old_out = vec![0.0; m * r.dist_dim];
            mb.grad_out = vec![0.0; m * r.dist_dim];
            for v in [
                &mut mb.old_logp,
                &mut mb.adv,
                &mut mb.ret,
                &mut mb.old_v,
                &mut mb.logp,
                &mut mb.dlogp,
                &mut mb.grad_v,
            ] {
                *v = vec![0.0; m];
            }
        }
    }

    /// One PPO update from a rollout whose advantages and returns are computed. Shuffles with
    /// `rng`; normalizes the rollout's advantages in place if configured.
    pub fn update(
        &mut self,
        ac: &mut ActorCritic,
        rollout: &mut Rollout,
        rng: &mut ChaCha8Rng,
    ) -> UpdateStats {
        self.update_distributed(ac, rollout, rng, &SingleProcess)
    }

    /// [`Self::update`] of one rank of a data-parallel run: the same update as one process
    /// would make on the union of all ranks' rollouts (rank order), to rounding.
    ///
    /// `rng` must be in the same state on every rank: it draws one permutation of the global
    /// sample indices per epoch, and each minibatch is the global slice of it; every rank
    /// computes the loss gradient over its own samples of that slice, scaled by the global
    /// minibatch size, and the sum over ranks is the minibatch's gradient. Advantages are
    /// normalized with the global mean and standard deviation, the KL of the adaptive learning
    /// rate is the global mean, and the gradient-norm clip sees the summed gradient, so every
    /// rank takes the same Adam step. With one rank this is exactly [`Self::update`].
    pub fn update_distributed(
        &mut self,
        ac: &mut ActorCritic,
        rollout: &mut Rollout,
        rng: &mut ChaCha8Rng,
        comm: &dyn Communicator,
    ) -> UpdateStats {
        let cfg = self.config.clone();
        let n = rollout.len();
        // The ranks' sizes and this rank's first global index.
        let (total, offset) = if comm.size() == 1 {
            (n, 0)
        } else {
            self.counts.resize(comm.size(), 0.0);
            comm.all_gather(&[n as f64], &mut self.counts);
            let total = self.counts.iter().sum::<f64>() as usize;
            let offset = self.counts[..comm.rank()].iter().sum::<f64>() as usize;
            (total, offset)
        };
        self.ensure(rollout, total);
        let explained_variance = explained_variance_global(&rollout.values, &rollout.returns, comm);
        if cfg.normalize_advantages && total > 1 {
            let mut s = [rollout.advantages.iter().map(|&a| a as f64).sum::<f64>()];
            comm.all_reduce_sum(&mut s);
            let mean = s[0] / total as f64;
            let mut ss = [rollout
                .advantages
                .iter()
                .map(|&a| (a as f64 - mean).powi(2))
                .sum::<f64>()];
            comm.all_reduce_sum(&mut ss);
            let var = ss[0] / (total - 1) as f64;
            let inv = 1.0 / (var.sqrt() + 1e-8);
            for a in &mut rollout.advantages {
                *a = ((*a as f64 - mean) * inv) as f32;
            }
        }
        self.old_params.copy_from_slice(ac.dist.params());
        let (od, ad, dd) = (rollout.obs_dim, rollout.action_dim, rollout.dist_dim);
        let mut stats = UpdateStats::default();
        let mut steps = 0usize;
        for _ in 0..cfg.epochs {
            // Shuffle from the identity every epoch: the permutation is a function of the rng
            // state alone (so a resumed run shuffles exactly like an uninterrupted one).
            for (i, p) in self.perm.iter_mut().enumerate() {
                *p = i;
            }
            self.perm.shuffle(rng);
            for k in 0..cfg.minibatches {
                let lo = k * total / cfg.minibatches;
                let hi = (k + 1) * total / cfg.minibatches;
                if hi == lo {
                    continue;
                }
                let mb = &mut self.mb;
                let mut b = 0;
                for &g in &self.perm[lo..hi] {
                    let Some(i) = g.checked_sub(offset).filter(|&i| i < n) else {
                        continue;
                    };
                    let j = b;
                    b += 1;
                    mb.obs[j * od..(j + 1) * od]
                        .copy_from_slice(&rollout.obs[i * od..(i + 1) * od]);
                    mb.actions[j * ad..(j + 1) * ad]
                        .copy_from_slice(&rollout.actions[i * ad..(i + 1) * ad]);
                    mb.old_out[j * dd..(j + 1) * dd]
                        .copy_from_slice(&rollout.net_out[i * dd..(i + 1) * dd]);
                    mb.old_logp[j] = rollout.logp[i];
                    mb.adv[j] = rollout.advantages[i];
                    mb.ret[j] = rollout.returns[i];
                    mb.old_v[j] = rollout.values[i];
                }
                let s = self.minibatch_step(ac, b, hi - lo, comm);
                stats.surrogate_loss += s.surrogate_loss;
                stats.value_loss += s.value_loss;
                stats.entropy += s.entropy;
                stats.approx_kl += s.approx_kl;
                stats.clip_fraction += s.clip_fraction;
                stats.grad_norm += s.grad_norm;
                steps += 1;
            }
        }
        let inv = 1.0 / steps.max(1) as f64;
        stats.surrogate_loss *= inv;
        stats.value_loss *= inv;
        stats.entropy *= inv;
        stats.approx_kl *= inv;
        stats.clip_fraction *= inv;
        stats.grad_norm *= inv;
        stats.learning_rate = self.lr;
        stats.explained_variance = explained_variance;
        stats.action_std = ac.dist.spread();
        stats
    }

    /// One gradient step on the `b` local samples of a minibatch of `total_b` samples over
    /// all ranks (`b == total_b` in one process).
    fn minibatch_step(
        &mut self,
        ac: &mut ActorCritic,
        b: usize,
        total_b: usize,
        comm: &dyn Communicator,
    ) -> UpdateStats {
        let cfg = &self.config;
        let mb = &mut self.mb;
        let (od, ad, dd) = (ac.obs_dim(), ac.dist.action_dim(), ac.dist.input_dim());
        let obs = &mb.obs[..b * od];
        let actions = &mb.actions[..b * ad];
        let mut out = UpdateStats::default();
        // Every per-sample term is scaled by the global minibatch size, so that the ranks'
        // gradients add up to the minibatch's.
        let inv_b = 1.0 / total_b as f64;
        let (mut kl, mut entropy, mut surr, mut vloss, mut clipped) = (0.0, 0.0, 0.0, 0.0, 0usize);
        if b == 0 {
            // No local sample in this minibatch: this rank adds nothing to the sum.
            self.g_actor.fill(0.0);
            self.g_critic.fill(0.0);
            self.g_dist.fill(0.0);
        } else {
            // Actor: distribution inputs, KL to the rollout policy, log-probabilities.
            let mean = ac
                .actor
                .forward(&mut self.ws_actor, obs)
                .expect("minibatch sized for the actor");
            kl = ac.dist.kl(&mb.old_out[..b * dd], &self.old_params, mean);
            entropy = ac.dist.log_prob(mean, actions, &mut mb.logp[..b]);
            for j in 0..b {
                let ratio = ((mb.logp[j] - mb.old_logp[j]) as f64).exp();
                let (l, dl) = clipped_surrogate(ratio, mb.adv[j] as f64, cfg.clip);
                surr += l;
                if (ratio - 1.0).abs() > cfg.clip {
                    clipped += 1;
                }
                mb.dlogp[j] = (dl * ratio * inv_b) as f32;
            }
            self.g_dist64.fill(0.0);
            ac.dist.backward(
                mean,
                actions,
                &mb.dlogp[..b],
                (-cfg.entropy_coef * inv_b) as f32,
                &mut mb.grad_out[..b * dd],
                &mut self.g_dist64,
            );
            for (g, g64) in self.g_dist.iter_mut().zip(&self.g_dist64) {
                *g = *g64 as f32;
            }
            ac.actor
                .backward(
                    &mut self.ws_actor,
                    &mb.grad_out[..b * dd],
                    &mut self.g_actor,
                    None,
                )
                .expect("sizes checked");

            // Critic.
            let v = ac
                .critic
                .forward(&mut self.ws_critic, obs)
                .expect("minibatch sized for the critic");
            for j in 0..b {
                let (l, dl) = clipped_value_loss(
                    v[j] as f64,
                    mb.old_v[j] as f64,
                    mb.ret[j] as f64,
                    cfg.value_clip,
                );
                vloss += l;
                mb.grad_v[j] = (cfg.value_coef * dl * inv_b) as f32;
            }
            ac.critic
                .backward(
                    &mut self.ws_critic,
                    &mb.grad_v[..b],
                    &mut self.g_critic,
                    None,
                )
                .expect("sizes checked");
        }
        if comm.size() == 1 {
            out.approx_kl = kl;
            out.entropy = entropy;
            out.surrogate_loss = surr * inv_b;
            out.clip_fraction = clipped as f64 * inv_b;
            out.value_loss = vloss * inv_b;
        } else {
            // One sum over the ranks: the gradients, then the minibatch's loss statistics
            // (KL and entropy are means over the local samples: weighted by their count).
            let bf = b as f64;
            let r = &mut self.reduce;
            r.clear();
            for g in [&self.g_actor, &self.g_critic, &self.g_dist] {
                r.extend(g.iter().map(|&x| x as f64));
            }
            r.extend([kl * bf, entropy * bf, surr, clipped as f64, vloss]);
            comm.all_reduce_sum(r);
            let mut it = r.iter();
            for g in [&mut self.g_actor, &mut self.g_critic, &mut self.g_dist] {
                for (x, y) in g.iter_mut().zip(&mut it) {
                    *x = *y as f32;
                }
            }
            let t = &r[r.len() - 5..];
            out.approx_kl = t[0] * inv_b;
            out.entropy = t[1] * inv_b;
            out.surrogate_loss = t[2] * inv_b;
            out.clip_fraction = t[3] * inv_b;
            out.value_loss = t[4] * inv_b;
        }
        if self.train_actor {
            self.lr = adapt_lr(cfg.schedule, self.lr, out.approx_kl);
        }

        // Clip, step, project (the critic alone while the actor is held).
        if !self.train_actor {
            self.g_actor.fill(0.0);
            self.g_dist.fill(0.0);
        }
        out.grad_norm = match cfg.max_grad_norm {
            Some(max) => clip_global_norm(
                &mut [&mut self.g_actor, &mut self.g_critic, &mut self.g_dist],
                max,
            ),
            None => crate::adam::global_norm(&[&self.g_actor, &self.g_critic, &self.g_dist]),
        };
        for adam in [
            &mut self.adam_actor,
            &mut self.adam_critic,
            &mut self.adam_dist,
        ] {
            adam.config.lr = self.lr;
        }
        self.adam_critic
            .step(ac.critic.params_mut(), &self.g_critic);
        if self.train_actor {
            self.adam_actor.step(ac.actor.params_mut(), &self.g_actor);
            self.adam_dist.step(ac.dist.params_mut(), &self.g_dist);
            ac.dist.project();
        }
        out
    }

    /// Copies rank 0's optimizer state (learning rate, Adam moments and step counts) to every
    /// rank ([`Communicator::broadcast`]).
    pub fn broadcast(&mut self, comm: &dyn Communicator) {
        if comm.size() == 1 {
            return;
        }
        let mut lr = [self.lr];
        comm.broadcast(&mut lr);
        self.lr = lr[0];
        for adam in [
            &mut self.adam_actor,
            &mut self.adam_critic,
            &mut self.adam_dist,
        ] {
            let (m, v) = adam.moments();
            let mut buf: Vec<f64> = m.iter().chain(v).map(|&x| x as f64).collect();
            buf.push(adam.steps() as f64);
            comm.broadcast(&mut buf);
            let k = m.len();
            let m: Vec<f32> = buf[..k].iter().map(|&x| x as f32).collect();
            let v: Vec<f32> = buf[k..2 * k].iter().map(|&x| x as f32).collect();
            adam.restore(&m, &v, buf[2 * k] as u64);
        }
    }
}

/// [`explained_variance`] over the union of all ranks' rollouts (two-pass sums, summed over
/// the ranks).
fn explained_variance_global(values: &[f32], returns: &[f32], comm: &dyn Communicator) -> f64 {
    let mut s = [
        values.len() as f64,
        returns.iter().map(|&r| r as f64).sum::<f64>(),
        returns
            .iter()
            .zip(values)
            .map(|(&r, &v)| (r - v) as f64)
            .sum::<f64>(),
    ];
    comm.all_reduce_sum(&mut s);
    if s[0] < 2.0 {
        return 0.0;
    }
    let (mr, md) = (s[1] / s[0], s[2] / s[0]);
    let mut q = [
        returns
            .iter()
            .map(|&r| (r as f64 - mr).powi(2))
            .sum::<f64>(),
        returns
            .iter()
            .zip(values)
            .map(|(&r, &v)| ((r - v) as f64 - md).powi(2))
            .sum::<f64>(),
    ];
    comm.all_reduce_sum(&mut q);
    if q[0] <= 0.0 {
        0.0
    } else {
        1.0 - q[1] / q[0]
    }
}

/// `1 - Var(returns - values) / Var(returns)` (NaN-free: 0 when the returns are constant).
pub fn explained_variance(values: &[f32], returns: &[f32]) -> f64 {
    explained_variance_global(values, returns, &SingleProcess)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The adaptive schedule needs two minibatch steps per update (the KL it reads is left by
    /// the steps before); one step is refused, with the field named, and a fixed rate is not.
    #[test]
    fn one_minibatch_step_is_refused_with_the_adaptive_schedule() {
        let one = PpoConfig {
            epochs: 1,
            minibatches: 1,
            ..PpoConfig::default()
        };
        let e = one.validate().unwrap_err().to_string();
        assert!(
            e.contains("ppo.schedule") && e.contains("at least 2"),
            "{e}"
        );
        let fixed = PpoConfig {
            schedule: LrSchedule::Fixed,
            ..one.clone()
        };
        assert!(fixed.validate().is_ok());
        let two = PpoConfig { epochs: 2, ..one };
        assert!(two.validate().is_ok());
    }

    /// The clipped surrogate and its gradient inside and outside the clip range, for both signs
    /// of the advantage; the gradient is checked by finite differences where it is smooth.
    #[test]
    fn clipped_surrogate_cases() {
        let c = 0.2;
        // Inside: loss -rA, grad -A.
        assert_eq!(clipped_surrogate(1.1, 2.0, c), (-2.2, -2.0));
        assert_eq!(clipped_surrogate(0.9, -1.0, c), (0.9, 1.0));
        // A > 0, ratio above 1+eps: clipped, no gradient.
        let (l, g) = clipped_surrogate(1.5, 2.0, c);
        assert!((l + 2.4).abs() < 1e-12 && g == 0.0);
        // A > 0, ratio below 1-eps: unclipped branch is the minimum, gradient -A.
        assert_eq!(clipped_surrogate(0.5, 2.0, c), (-1.0, -2.0));
        // A < 0, ratio below 1-eps: clipped, no gradient.
        let (l, g) = clipped_surrogate(0.5, -2.0, c);
        assert!((l - 1.6).abs() < 1e-12 && g == 0.0);
        // A < 0, ratio above 1+eps: unclipped (pessimistic), gradient -A.
        assert_eq!(clipped_surrogate(1.5, -2.0, c), (3.0, 2.0));
        for (r, a) in [
            (1.05, 0.7),
            (0.6, 1.3),
            (1.4, -0.4),
            (1.4, 0.4),
            (0.7, -1.0),
        ] {
            let h = 1e-6;
            let fd =
                (clipped_surrogate(r + h, a, c).0 - clipped_surrogate(r - h, a, c).0) / (2.0 * h);
            assert!(
                (fd - clipped_surrogate(r, a, c).1).abs() < 1e-6,
                "r={r} A={a}"
            );
        }
    }

    #[test]
    fn clipped_value_loss_cases() {
        // Unclipped larger: plain squared error.
        assert_eq!(clipped_value_loss(1.0, 0.9, 3.0, Some(0.2)), (4.0, -4.0));
        // Clipped larger and active (moved past the clip toward R overshooting): zero gradient.
        let (l, g) = clipped_value_loss(2.9, 1.0, 3.0, Some(0.2));
        assert!((l - (1.2f64 - 3.0).powi(2)).abs() < 1e-12 && g == 0.0);
        // Within the clip range both agree.
        let (l, g) = clipped_value_loss(1.1, 1.0, 3.0, Some(0.2));
        assert!((l - 3.61).abs() < 1e-12 && (g + 3.8).abs() < 1e-12);
        assert_eq!(clipped_value_loss(1.0, 0.0, 3.0, None), (4.0, -4.0));
    }

    /// rsl_rl's KL-adaptive steps: /1.5 above 2x target, x1.5 below half, bounded.
    #[test]
    fn adaptive_lr_steps() {
        let s = LrSchedule::Adaptive {
            desired_kl: 0.01,
            min_lr: 1e-5,
            max_lr: 1e-2,
        };
        assert!((adapt_lr(s, 1e-3, 0.03) - 1e-3 / 1.5).abs() < 1e-15);
        assert!((adapt_lr(s, 1e-3, 0.001) - 1.5e-3).abs() < 1e-15);
        assert_eq!(adapt_lr(s, 1e-3, 0.01), 1e-3);
        assert_eq!(adapt_lr(s, 1e-3, 0.0), 1e-3);
        assert_eq!(adapt_lr(s, 1e-5, 1.0), 1e-5);
        assert_eq!(adapt_lr(s, 9e-3, 1e-4), 1e-2);
        assert_eq!(adapt_lr(LrSchedule::Fixed, 3e-4, 1.0), 3e-4);
    }

    #[test]
    fn explained_variance_limits() {
        let r = [1.0f32, 2.0, 3.0, 4.0];
        assert!((explained_variance(&r, &r) - 1.0).abs() < 1e-12);
        let zeros = [0.0f32; 4];
        assert!(explained_variance(&zeros, &r).abs() < 1e-12);
    }
}
