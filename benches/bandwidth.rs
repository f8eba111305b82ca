//! The memory bandwidth that a drift-like pass gets on this machine, on 1
//! and 2 threads: per particle it reads a centre, a velocity and a force
//! and writes the centre and the velocity back (three Vec3 read, two
//! written, 120 B counted once each, as `B/part-step` counts them), over
//! arrays of 10^4, 10^5 and 10^6 particles (or the counts given), in rounds
//! of 1 thread then 2.
//!
//!     cargo bench --bench bandwidth -- [rounds] [particles ...]
//!
//! It prints GB/s per run and the median over the rounds of each round's
//! 2-thread / 1-thread ratio: where the ratio stays well under 2, a pass
//! that streams its arrays cannot gain 2× from the second core.

use rayon::prelude::*;
use std::time::Instant;

/// Particles per parallel task, as the drift's.
const CHUNK: usize = 2048;

/// One pass: x += dt v; v += dt f (three doubles per particle each).
fn pass(x: &mut [f64], v: &mut [f64], f: &[f64], dt: f64, parallel: bool) {
    let kernel = |(x, v, f): (&mut [f64], &mut [f64], &[f64])| {
        for ((x, v), f) in x.iter_mut().zip(v.iter_mut()).zip(f) {
            *v += dt * f;
            *x += dt * *v;
        }
    };
    if parallel {
        x.par_chunks_mut(3 * CHUNK)
            .zip(v.par_chunks_mut(3 * CHUNK))
            .zip(f.par_chunks(3 * CHUNK))
            .for_each(|((x, v), f)| kernel((x, v, f)));
    } else {
        kernel((x, v, f));
    }
}

/// GB/s of `passes` passes over `n` particles on the current pool.
fn rate(n: usize, passes: usize, parallel: bool) -> f64 {
    let (mut x, mut v, f) = (vec![1.0; 3 * n], vec![0.0; 3 * n], vec![1e-3; 3 * n]);
    pass(&mut x, &mut v, &f, 1e-9, parallel);
    let start = Instant::now();
    for _ in 0..passes {
        pass(&mut x, &mut v, &f, 1e-9, parallel);
    }
    let seconds = start.elapsed().as_secs_f64();
    std::hint::black_box((&x, &v));
    (120 * n * passes) as f64 / seconds / 1e9
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).filter(|a| a != "--bench").collect();
    let rounds: usize = args.first().and_then(|s| s.parse().ok()).unwrap_or(5);
    let pools = [1, 2].map(|t| rayon::ThreadPoolBuilder::new().num_threads(t).build().expect("thread pool"));
    println!("{:>9} {:>6} {:>12} {:>12} {:>10}", "particles", "round", "1 thread", "2 threads", "ratio");
    let mut counts: Vec<usize> = args.iter().skip(1).filter_map(|s| s.parse().ok()).collect();
    if counts.is_empty() {
        counts = vec![10_000, 100_000, 1_000_000];
    }
    for n in counts {
        // About 2e9 particle-passes per run, at least 20 passes.
        let passes = (200_000_000 / n).max(20);
        let mut ratios = Vec::new();
        for round in 1..=rounds {
            let one = pools[0].install(|| rate(n, passes, false));
            let two = pools[1].install(|| rate(n, passes, true));
            ratios.push(two / one);
            println!("{n:>9} {round:>6} {one:>9.1} GB/s {two:>7.1} GB/s {:>10.2}", two / one);
        }
        ratios.sort_by(f64::total_cmp);
        println!("{n:>9} median 2-thread / 1-thread ratio {:.2}", ratios[ratios.len() / 2]);
    }
}
