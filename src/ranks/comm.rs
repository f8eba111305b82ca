//! The communicator: the ranks of one run and the few collective and
//! neighbour operations the decomposition needs, over MPI (rsmpi) when the
//! run was started by `mpirun` and as no-ops on one rank. Every message is
//! a vector of `f64`; ids and counts travel as exact integers in them.

use mpi::datatype::Equivalence;
use mpi::topology::SimpleCommunicator;
use mpi::traits::*;
use std::cell::Cell;

/// Tag of the neighbour exchanges.
const EXCHANGE: i32 = 17;

/// What this rank has sent since the start: point-to-point messages and
/// their payload, bytes (collectives are counted apart).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Traffic {
    /// Point-to-point messages sent.
    pub messages: u64,
    /// Their payload, bytes.
    pub bytes: u64,
    /// All-reduce calls, each carrying `reduced_values` doubles in total.
    pub reductions: u64,
    /// Doubles contributed to all-reduces.
    pub reduced_values: u64,
}

/// The world communicator, movable to the thread that runs the
/// simulation.
struct World(SimpleCommunicator);

// SAFETY: MPI is initialised with `MPI_THREAD_SERIALIZED` (see
// `main.rs`), so any thread may call it as long as no two do at once; a
// `Comm` is owned by one simulation and used only through `&self` on the
// thread that steps it, never from the rayon workers.
unsafe impl Send for World {}

impl std::ops::Deref for World {
    type Target = SimpleCommunicator;
    fn deref(&self) -> &SimpleCommunicator {
        &self.0
    }
}

/// The ranks of a run.
pub struct Comm {
    world: Option<World>,
    rank: usize,
    size: usize,
    traffic: Cell<Traffic>,
}

impl std::fmt::Debug for Comm {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Comm(rank {} of {})", self.rank, self.size)
    }
}

impl Comm {
    /// One rank, no MPI.
    pub fn serial() -> Comm {
        Comm { world: None, rank: 0, size: 1, traffic: Cell::new(Traffic::default()) }
    }

    /// The world of an initialised MPI `universe` (one rank: serial).
    pub fn world(universe: &mpi::environment::Universe) -> Comm {
        let world = universe.world();
        let (rank, size) = (world.rank() as usize, world.size() as usize);
        if size == 1 {
            return Comm::serial();
        }
        Comm { world: Some(World(world)), rank, size, traffic: Cell::new(Traffic::default()) }
    }

    /// This rank, 0-based.
    pub fn rank(&self) -> usize {
        self.rank
    }

    /// Number of ranks.
    pub fn size(&self) -> usize {
        self.size
    }

    /// Whether this is the rank that writes the outputs.
    pub fn is_root(&self) -> bool {
        self.rank == 0
    }

    /// What this rank has sent so far.
    pub fn traffic(&self) -> Traffic {
        self.traffic.get()
    }

    /// Sets what this rank has sent so far (a resumed run's counts).
    pub fn set_traffic(&self, traffic: Traffic) {
        self.traffic.set(traffic);
    }

    fn count_reduction(&self, values: usize) {
        let mut t = self.traffic.get();
        t.reductions += 1;
        t.reduced_values += values as u64;
        self.traffic.set(t);
    }

    /// Replaces each value by its maximum over the ranks.
    pub fn max(&self, values: &mut [f64]) {
        if let Some(world) = &self.world {
            let local = values.to_vec();
            world.all_reduce_into(&local[..], values, mpi::collective::SystemOperation::max());
            self.count_reduction(values.len());
        }
    }

    /// Replaces each value by its sum over the ranks (the same sum, to the
    /// bit, on every rank).
    pub fn sum(&self, values: &mut [f64]) {
        if let Some(world) = &self.world {
            let local = values.to_vec();
            world.all_reduce_into(&local[..], values, mpi::collective::SystemOperation::sum());
            self.count_reduction(values.len());
        }
    }

    /// Sends `outgoing[k]` to rank `partners[k]` and returns what each of
    /// them sent back, in the same order. Every partner must call this with
    /// this rank among its partners.
    pub fn exchange(&self, partners: &[usize], outgoing: &[Vec<f64>]) -> Vec<Vec<f64>> {
        let Some(world) = &self.world else {
            assert!(partners.is_empty(), "a serial run has no partners");
            return Vec::new();
        };
        let mut t = self.traffic.get();
        t.messages += partners.len() as u64;
        t.bytes += outgoing.iter().map(|m| 8 * m.len() as u64).sum::<u64>();
        self.traffic.set(t);
        mpi::request::scope(|scope| {
            let sends: Vec<_> = partners
                .iter()
                .zip(outgoing)
                .map(|(&r, m)| world.process_at_rank(r as i32).immediate_send_with_tag(scope, &m[..], EXCHANGE))
                .collect();
            let received = partners
                .iter()
                .map(|&r| world.process_at_rank(r as i32).receive_vec_with_tag::<f64>(EXCHANGE).0)
                .collect();
            for send in sends {
                send.wait();
            }
            received
        })
    }

    /// Every rank's `data`, on rank 0 (None elsewhere).
    pub fn gather<T: Equivalence + Copy + Default>(&self, data: &[T]) -> Option<Vec<Vec<T>>> {
        let Some(world) = &self.world else { return Some(vec![data.to_vec()]) };
        let root = world.process_at_rank(0);
        let count = data.len() as i32;
        if self.rank == 0 {
            let mut counts = vec![0i32; self.size];
            root.gather_into_root(&count, &mut counts[..]);
            let displs: Vec<i32> = counts.iter().scan(0, |at, &c| Some(std::mem::replace(at, *at + c))).collect();
            let mut all = vec![T::default(); counts.iter().sum::<i32>() as usize];
            {
                let mut partition = mpi::datatype::PartitionMut::new(&mut all[..], &counts[..], &displs[..]);
                root.gather_varcount_into_root(data, &mut partition);
            }
            Some(displs.iter().zip(&counts).map(|(&d, &c)| all[d as usize..(d + c) as usize].to_vec()).collect())
        } else {
            root.gather_into(&count);
            root.gather_varcount_into(data);
            None
        }
    }

    /// Rank 0's `data`, on every rank.
    pub fn broadcast(&self, data: &mut Vec<f64>) {
        let Some(world) = &self.world else { return };
        let root = world.process_at_rank(0);
        let mut count = data.len() as u64;
        root.broadcast_into(&mut count);
        data.resize(count as usize, 0.0);
        root.broadcast_into(&mut data[..]);
    }

    /// Rank `root_rank`'s text, on every rank.
    pub fn broadcast_text(&self, text: &mut String, root_rank: usize) {
        let Some(world) = &self.world else { return };
        let root = world.process_at_rank(root_rank as i32);
        let mut bytes = text.as_bytes().to_vec();
        let mut count = bytes.len() as u64;
        root.broadcast_into(&mut count);
        bytes.resize(count as usize, 0);
        root.broadcast_into(&mut bytes[..]);
        *text = String::from_utf8_lossy(&bytes).into_owned();
    }

    /// Stops every rank at once with `code` (a rank that failed alone).
    pub fn abort(&self, code: i32) -> ! {
        match &self.world {
            Some(world) => world.abort(code),
            None => std::process::exit(code),
        }
    }
}
