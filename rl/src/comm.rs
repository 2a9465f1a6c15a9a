//! Communication between the processes of a data-parallel training run.
//!
//! Data-parallel PPO (OpenAI Baselines' MPI PPO, DD-PPO) runs one copy of the learner per
//! process ("rank"), each with its own environments, and keeps the copies identical by
//! exchanging a few sums: the observation and reward statistics of every step, the advantage
//! statistics of every rollout, and the gradient of every minibatch. [`Communicator`] names the
//! handful of collective operations that needs; [`SingleProcess`] is today's one-process run
//! (every operation the identity, no dependency), and with the cargo feature `mpi`,
//! [`mpi::Mpi`] runs them over MPI (the `mpi` crate on the system's MPI library).
//!
//! What a run communicates (docs/rl.md, "Data-parallel training"):
//! - once at start (and after a resume): a checksum of the configuration, then everything
//!   rank 0 holds (parameters, Adam moments, normalizer statistics, learning rate) broadcast;
//! - every environment step: each rank's batch statistics of the observations (count, mean,
//!   M2: `1 + 2 obs_dim` numbers) and of the discounted returns, when those are tracked;
//! - every update: the rollout sizes, the advantage sums, and per minibatch one sum of
//!   `params + 5` numbers (the gradient and the minibatch's loss statistics);
//! - every iteration: the episode statistics and the stop flag.

use std::cell::Cell;
use std::time::Instant;

/// The collective operations of a data-parallel run. Every rank must call the same operations
/// in the same order with buffers of the same length (the runner and [`crate::ppo::Ppo`] do).
///
/// Not `Send`: an MPI communicator belongs to the thread that initialized MPI; create it on the
/// thread that trains.
pub trait Communicator {
    /// This process's rank, `0..size()`.
    fn rank(&self) -> usize;
    /// Number of ranks.
    fn size(&self) -> usize;
    /// Element-wise sum over all ranks, in place; every rank receives the sum.
    fn all_reduce_sum(&self, buf: &mut [f64]);
    /// Every rank's `local` (all of the same length), concatenated in rank order into `out`
    /// (`size() * local.len()` values).
    fn all_gather(&self, local: &[f64], out: &mut [f64]);
    /// Rank 0's `buf` copied into every rank's.
    fn broadcast(&self, buf: &mut [f64]);
    /// Stops every rank of the run with exit code `code` (MPI_Abort); the single process just
    /// exits.
    fn abort(&self, code: i32) -> !;
    /// Seconds spent inside the collective operations so far (waiting included).
    fn seconds(&self) -> f64;
    /// A name for logs (`single process`, `MPI`).
    fn name(&self) -> &'static str;
}

/// One process: rank 0 of 1; every operation is the identity.
#[derive(Clone, Copy, Debug, Default)]
pub struct SingleProcess;

impl Communicator for SingleProcess {
    fn rank(&self) -> usize {
        0
    }
    fn size(&self) -> usize {
        1
    }
    fn all_reduce_sum(&self, _buf: &mut [f64]) {}
    fn all_gather(&self, local: &[f64], out: &mut [f64]) {
        out.copy_from_slice(local);
    }
    fn broadcast(&self, _buf: &mut [f64]) {}
    fn abort(&self, code: i32) -> ! {
        std::process::exit(code)
    }
    fn seconds(&self) -> f64 {
        0.0
    }
    fn name(&self) -> &'static str {
        "single process"
    }
}

/// Accumulates the wall time of collective calls (for [`Communicator::seconds`]).
#[derive(Debug, Default)]
pub struct Timer(Cell<f64>);

impl Timer {
    /// Runs `f`, adding its wall time.
    pub fn time<T>(&self, f: impl FnOnce() -> T) -> T {
        let t = Instant::now();
        let r = f();
        self.0.set(self.0.get() + t.elapsed().as_secs_f64());
        r
    }
    /// Total seconds.
    pub fn seconds(&self) -> f64 {
        self.0.get()
    }
}

/// The seed of rank `rank`'s environments and exploration noise in a run seeded `seed`: rank
/// 0 keeps `seed` (so rank 0 of a run is the single process of the same seed), the others get
/// distinct streams.
pub fn rank_seed(seed: u64, rank: usize) -> u64 {
    if rank == 0 {
        seed
    } else {
        // SplitMix64 of (seed, rank): well-separated ChaCha seeds for neighbouring ranks.
        let mut z = seed ^ (rank as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15);
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
}

/// Whether every rank holds the same `text` (compared by CRC-32 and length): `Err` names the
/// first rank that differs from rank 0, on every rank.
pub fn check_same(comm: &dyn Communicator, text: &str, what: &str) -> Result<(), String> {
    if comm.size() == 1 {
        return Ok(());
    }
    let local = [crc32fast::hash(text.as_bytes()) as f64, text.len() as f64];
    let mut all = vec![0.0; 2 * comm.size()];
    comm.all_gather(&local, &mut all);
    for (r, h) in all.chunks_exact(2).enumerate().skip(1) {
        if h != &all[..2] {
            return Err(format!(
                "rank {r}'s {what} differs from rank 0's (CRC-32 {:08x}, {} bytes, against \
                 {:08x}, {} bytes): every rank must be started with the same configuration \
                 and flags",
                h[0] as u32, h[1], all[0] as u32, all[1]
            ));
        }
    }
    Ok(())
}

#[cfg(feature = "mpi")]
pub mod mpi {
    //! The [`Communicator`] over MPI (cargo feature `mpi`).
    use super::{Communicator, Timer};
    use ::mpi::collective::SystemOperation;
    use ::mpi::topology::SimpleCommunicator;
    use ::mpi::traits::{Communicator as _, CommunicatorCollectives as _, Root as _};

    /// `MPI_COMM_WORLD` of an initialized MPI environment (finalized when dropped).
    pub struct Mpi {
        world: SimpleCommunicator,
        timer: Timer,
        // The send buffer of the all-reduce (MPI_IN_PLACE is not exposed), grown once.
        send: std::cell::RefCell<Vec<f64>>,
        // Dropped last: MPI_Finalize.
        _universe: ::mpi::environment::Universe,
    }

    impl Mpi {
        /// Initializes MPI (a process started without `mpirun` or `srun` is a world of one);
        /// `None` when MPI was initialized before in this process.
        pub fn init() -> Option<Self> {
            let universe = ::mpi::initialize()?;
            Some(Mpi {
                world: universe.world(),
                timer: Timer::default(),
                send: Default::default(),
                _universe: universe,
            })
        }
    }

    impl Communicator for Mpi {
        fn rank(&self) -> usize {
            self.world.rank() as usize
        }
        fn size(&self) -> usize {
            self.world.size() as usize
        }
        fn all_reduce_sum(&self, buf: &mut [f64]) {
            self.timer.time(|| {
                let mut send = self.send.borrow_mut();
                if send.len() < buf.len() {
                    send.resize(buf.len(), 0.0);
                }
                send[..buf.len()].copy_from_slice(buf);
                self.world
                    .all_reduce_into(&send[..buf.len()], buf, SystemOperation::sum());
            })
        }
        fn all_gather(&self, local: &[f64], out: &mut [f64]) {
            self.timer.time(|| self.world.all_gather_into(local, out))
        }
        fn broadcast(&self, buf: &mut [f64]) {
            self.timer
                .time(|| self.world.process_at_rank(0).broadcast_into(buf))
        }
        fn abort(&self, code: i32) -> ! {
            self.world.abort(code)
        }
        fn seconds(&self) -> f64 {
            self.timer.seconds()
        }
        fn name(&self) -> &'static str {
            "MPI"
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rank_seeds_are_distinct_and_rank_zero_keeps_the_seed() {
        assert_eq!(rank_seed(7, 0), 7);
        let s: std::collections::BTreeSet<u64> = (0..64).map(|r| rank_seed(7, r)).collect();
        assert_eq!(s.len(), 64);
        assert_ne!(rank_seed(7, 1), rank_seed(8, 1));
    }

    #[test]
    fn single_process_is_the_identity() {
        let c = SingleProcess;
        let mut b = [1.0, 2.0];
        c.all_reduce_sum(&mut b);
        c.broadcast(&mut b);
        let mut out = [0.0; 2];
        c.all_gather(&b, &mut out);
        assert_eq!((b, out, c.rank(), c.size()), ([1.0, 2.0], [1.0, 2.0], 0, 1));
        assert!(check_same(&c, "a", "configuration").is_ok());
    }
}
