//! How the box is cut among the ranks: a tensor grid of `px * py * pz`
//! sub-boxes, by default full columns along z (`pz = 1`, so a settling bed
//! keeps every rank's share as it forms; a case may ask for cuts along z
//! with `run.ranks_along_z`), rank `ix + px * (iy + py * iz)`, with the
//! cuts shifted at neighbour rebuilds to even out the particle counts (as
//! LAMMPS's `fix balance shift`).

use crate::geometry::Vec3;
use crate::walls::Domain;

/// Bins per rank of the histograms that place the balanced cuts.
const BINS_PER_RANK: usize = 64;

/// The cuts of the box among the ranks.
#[derive(Debug, Clone, PartialEq)]
pub struct Layout {
    /// Ranks along x, y and z.
    pub counts: [usize; 3],
    /// Along each axis: `counts[a] + 1` ascending cut positions from the
    /// box's lower to its upper face, m.
    pub cuts: [Vec<f64>; 3],
    /// Whether x, y and z are periodic.
    periodic: [bool; 3],
    /// Box lengths, m.
    lengths: [f64; 3],
    /// Ghost reach: the largest diameter plus the skin, m.
    reach: f64,
    /// The most a rebalance moves a cut, m: a particle then never lands
    /// beyond the ranks next to its old one.
    max_shift: f64,
}

impl Layout {
    /// The even split of `domain` among `ranks`, `along_z` of them along z,
    /// that cuts the least face area and leaves every sub-box at least
    /// `reach` (m) wide, for particles up to `max_diameter` (m). Errors name
    /// what to change.
    pub fn new(domain: &Domain, ranks: usize, along_z: usize, reach: f64, max_diameter: f64) -> Result<Layout, String> {
        if along_z == 0 || !ranks.is_multiple_of(along_z) {
            return Err(format!(
                "{ranks} ranks cannot be cut {along_z} along z (run.ranks_along_z): run on a multiple of it"
            ));
        }
        let lengths = [domain.lengths().x, domain.lengths().y, domain.lengths().z];
        let mut best: Option<(f64, Layout)> = None;
        let mut refusal = String::new();
        let across = ranks / along_z;
        for px in (1..=across).filter(|&px| across.is_multiple_of(px)) {
            let counts = [px, across / px, along_z];
            let cuts = [0, 1, 2]
                .map(|a| (0..=counts[a]).map(|k| domain.min[a] + lengths[a] * k as f64 / counts[a] as f64).collect());
            let layout =
                Layout { counts, cuts, periodic: domain.periodic, lengths, reach, max_shift: 0.5 * max_diameter };
            if let Err(why) = layout.check() {
                refusal = why;
                continue;
            }
            let face = |a: usize| (counts[a] - 1) as f64 * lengths[(a + 1) % 3] * lengths[(a + 2) % 3];
            let area = face(0) + face(1) + face(2);
            if best.as_ref().is_none_or(|(a, _)| area < *a) {
                best = Some((area, layout));
            }
        }
        best.map(|(_, l)| l).ok_or_else(|| {
            format!(
                "the box cannot be split among {ranks} ranks: {refusal}. Run on fewer ranks (mpirun -n), \
                 or widen the box along the cut axes"
            )
        })
    }

    /// Number of ranks.
    pub fn ranks(&self) -> usize {
        self.counts[0] * self.counts[1] * self.counts[2]
    }

    /// Checks that each sub-box is at least a ghost reach wide, and that a
    /// periodic axis cut among ranks is long enough that a sub-box and its
    /// ghost layers on both sides do not meet through the periodic face.
    fn check(&self) -> Result<(), String> {
        for a in 0..3 {
            let name = ["x", "y", "z"][a];
            let widths: Vec<f64> = self.cuts[a].windows(2).map(|w| w[1] - w[0]).collect();
            let thinnest = widths.iter().copied().fold(f64::INFINITY, f64::min);
            if self.counts[a] > 1 && thinnest < self.reach {
                return Err(format!(
                    "a sub-box {:.3e} m wide in {name} is thinner than the neighbour cut-off (largest diameter \
                     plus skin, {:.3e} m)",
                    thinnest, self.reach
                ));
            }
            let widest = widths.iter().copied().fold(0.0, f64::max);
            if self.counts[a] > 1 && self.periodic[a] && widest + 2.0 * self.reach > self.lengths[a] {
                return Err(format!(
                    "the periodic {name} axis ({:.3e} m) is too short for {} ranks along it: it must exceed a \
                     sub-box plus two neighbour cut-offs ({:.3e} m)",
                    self.lengths[a],
                    self.counts[a],
                    widest + 2.0 * self.reach
                ));
            }
        }
        Ok(())
    }

    /// Index along axis `a` of the sub-box holding coordinate `x` (m);
    /// periodic coordinates are wrapped, others clamped.
    fn index(&self, a: usize, x: f64) -> usize {
        let cuts = &self.cuts[a];
        let (lo, hi) = (cuts[0], cuts[self.counts[a]]);
        let x = if self.periodic[a] { lo + (x - lo).rem_euclid(hi - lo) } else { x };
        cuts[1..self.counts[a]].partition_point(|&c| c <= x)
    }

    /// The rank that owns a particle centred at `x`.
    pub fn owner(&self, x: &Vec3) -> usize {
        self.index(0, x[0]) + self.counts[0] * (self.index(1, x[1]) + self.counts[1] * self.index(2, x[2]))
    }

    /// Along axis `a`, the interval `[lo, hi)` of `rank`'s sub-box, m.
    fn interval(&self, rank: usize, a: usize) -> (f64, f64) {
        let i = match a {
            0 => rank % self.counts[0],
            1 => (rank / self.counts[0]) % self.counts[1],
            _ => rank / (self.counts[0] * self.counts[1]),
        };
        (self.cuts[a][i], self.cuts[a][i + 1])
    }

    /// Along axis `a`, how far coordinate `x` lies outside `rank`'s
    /// interval (0 inside), under the periodic images.
    fn gap(&self, rank: usize, a: usize, x: f64) -> f64 {
        let (lo, hi) = self.interval(rank, a);
        let outside = |x: f64| (lo - x).max(x - hi).max(0.0);
        if self.periodic[a] {
            let l = self.lengths[a];
            outside(x).min(outside(x - l)).min(outside(x + l))
        } else {
            outside(x)
        }
    }

    /// Whether a particle centred at `x` lies within the ghost reach of
    /// `rank`'s sub-box (it is then a ghost there unless it is owned there).
    pub fn near(&self, rank: usize, x: &Vec3) -> bool {
        let g: f64 = (0..3).map(|a| self.gap(rank, a, x[a]).powi(2)).sum();
        g < self.reach * self.reach
    }

    /// The other ranks whose sub-boxes lie within a ghost reach of
    /// `rank`'s, ascending: the partners of every exchange. The relation is
    /// symmetric.
    pub fn neighbours(&self, rank: usize) -> Vec<usize> {
        let apart = |a: usize, s: usize| {
            let (lo, hi) = self.interval(rank, a);
            let (slo, shi) = self.interval(s, a);
            let d = |shift: f64| (slo + shift - hi).max(lo - (shi + shift)).max(0.0);
            if self.periodic[a] { d(0.0).min(d(self.lengths[a])).min(d(-self.lengths[a])) } else { d(0.0) }
        };
        (0..self.ranks())
            .filter(|&s| s != rank)
            .filter(|&s| (0..3).map(|a| apart(a, s).powi(2)).sum::<f64>() < self.reach * self.reach)
            .collect()
    }

    /// The box `rank` bins its particles in: its sub-box widened by a
    /// ghost reach along the axes that are cut (the whole box along the
    /// others): lower corner and lengths, m, and which of its axes wrap.
    pub fn region(&self, rank: usize, domain: &Domain) -> (Vec3, Vec3, [bool; 3]) {
        let (mut origin, mut lengths, mut periodic) = (domain.min, domain.lengths(), domain.periodic);
        for a in 0..3 {
            if self.counts[a] > 1 {
                let (lo, hi) = self.interval(rank, a);
                origin[a] = lo - self.reach;
                lengths[a] = hi - lo + 2.0 * self.reach;
                periodic[a] = false;
            }
        }
        (origin, lengths, periodic)
    }

    /// `x` moved by whole periods to the image nearest `rank`'s sub-box
    /// along the cut periodic axes: where it lies in that rank's region.
    pub fn local_image(&self, rank: usize, x: &Vec3) -> Vec3 {
        let mut y = *x;
        for a in 0..3 {
            if self.counts[a] > 1 && self.periodic[a] {
                let (lo, hi) = self.interval(rank, a);
                let centre = 0.5 * (lo + hi);
                let l = self.lengths[a];
                y[a] = centre + (x[a] - centre + 0.5 * l).rem_euclid(l) - 0.5 * l;
            }
        }
        y
    }

    /// Bins of the balance histograms along axis `a`.
    pub fn bins(&self, a: usize) -> usize {
        if self.counts[a] > 1 { BINS_PER_RANK * self.counts[a] } else { 0 }
    }

    /// The histogram bin along axis `a` of coordinate `x` (m, wrapped or
    /// clamped into the box).
    pub fn bin(&self, a: usize, x: f64) -> usize {
        let (lo, hi) = (self.cuts[a][0], self.cuts[a][self.counts[a]]);
        let x = if self.periodic[a] { lo + (x - lo).rem_euclid(hi - lo) } else { x };
        let n = self.bins(a);
        (((x - lo) / (hi - lo) * n as f64).floor().max(0.0) as usize).min(n - 1)
    }

    /// Moves the inner cuts along each cut axis towards the quantiles of the
    /// particle counts `histogram[a]` (over [`Self::bins`] equal bins), each
    /// by at most `max_shift`, keeping every sub-box at least a reach wide.
    /// The same histograms give the same cuts on every rank.
    pub fn rebalance(&mut self, histogram: &[Vec<f64>; 3]) {
        for (a, histogram) in histogram.iter().enumerate() {
            let n = self.counts[a];
            if n < 2 {
                continue;
            }
            let (lo, hi) = (self.cuts[a][0], self.cuts[a][n]);
            let bins = histogram.len();
            let total: f64 = histogram.iter().sum();
            if total <= 0.0 {
                continue;
            }
            let width = (hi - lo) / bins as f64;
            let mut cumulative = 0.0;
            let mut bin = 0;
            for k in 1..n {
                let want = total * k as f64 / n as f64;
                while bin < bins && cumulative + histogram[bin] < want {
                    cumulative += histogram[bin];
                    bin += 1;
                }
                let inside =
                    if bin < bins && histogram[bin] > 0.0 { (want - cumulative) / histogram[bin] } else { 0.0 };
                let target = lo + (bin as f64 + inside) * width;
                let old = self.cuts[a][k];
                self.cuts[a][k] = old + (target - old).clamp(-self.max_shift, self.max_shift);
            }
            // Keep the sub-boxes a reach wide, walking up then down. Two
            // ranks along a periodic axis face each other through both
            // faces, so there each must stay two reaches wide: a particle
            // is then within reach of one face of the other's sub-box only
            // (its one ghost image is the right one).
            let least = if n == 2 && self.periodic[a] { 2.0 * self.reach } else { self.reach };
            for k in 1..n {
                self.cuts[a][k] = self.cuts[a][k].max(self.cuts[a][k - 1] + least);
            }
            for k in (1..n).rev() {
                self.cuts[a][k] = self.cuts[a][k].min(self.cuts[a][k + 1] - least);
            }
        }
        debug_assert!(self.check().is_ok(), "a rebalance broke the layout's rules: {:?}", self.check());
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::case::{Boundaries, DomainSpec, Face};

    fn domain(periodic: bool) -> Domain {
        let face = if periodic { Face::Periodic } else { Face::Wall };
        Domain::new(&DomainSpec {
            min: [0.0, 0.0, 0.0],
            max: [1.0, 1.0, 2.0],
            boundaries: Boundaries { x_min: face, x_max: face, y_min: face, y_max: face, ..Default::default() },
        })
    }

    #[test]
    fn four_ranks_cut_a_square_box_two_by_two_and_own_every_point_once() {
        let d = domain(true);
        let layout = Layout::new(&d, 4, 1, 0.1, 0.05).expect("splits");
        assert_eq!(layout.counts, [2, 2, 1]);
        assert_eq!(layout.owner(&Vec3::new(0.2, 0.7, 1.0)), 2);
        assert_eq!(layout.owner(&Vec3::new(1.2, -0.2, 1.0)), 2, "wrapped through both periodic faces to (0.2, 0.8)");
        assert_eq!(layout.neighbours(0), vec![1, 2, 3]);
        // A point near the periodic x face is near the rank across it.
        assert!(layout.near(1, &Vec3::new(0.02, 0.3, 0.0)));
        assert!(!layout.near(1, &Vec3::new(0.2, 0.3, 0.0)));
        let image = layout.local_image(1, &Vec3::new(0.02, 0.3, 0.0));
        assert!((image.x - 1.02).abs() < 1e-15);
    }

    /// Cut along z on request: 4 ranks of a 1 x 1 x 2 box, 2 along z,
    /// numbered x fastest then y then z, the layers neighbours.
    #[test]
    fn cuts_along_z_come_when_a_case_asks() {
        let layout = Layout::new(&domain(false), 4, 2, 0.1, 0.05).expect("splits");
        assert_eq!(layout.counts[2], 2);
        let top = layout.owner(&Vec3::new(0.1, 0.2, 1.9));
        assert_eq!(top, 2, "the upper layer's first rank");
        assert!(layout.neighbours(0).contains(&top));
        let (_, lengths, periodic) = layout.region(0, &domain(false));
        assert!((lengths.z - 1.2).abs() < 1e-12 && !periodic[2], "half the height and a reach above and below");
    }

    #[test]
    fn a_split_thinner_than_the_cut_off_is_refused_with_the_fix() {
        let err = Layout::new(&domain(false), 16, 1, 0.3, 0.2).expect_err("too thin");
        assert!(err.contains("fewer ranks"), "{err}");
        let err = Layout::new(&domain(true), 2, 1, 0.3, 0.2).expect_err("periodic too short");
        assert!(err.contains("periodic"), "{err}");
        let err = Layout::new(&domain(false), 4, 3, 0.1, 0.1).expect_err("not a multiple");
        assert!(err.contains("run.ranks_along_z"), "{err}");
    }

    /// Two ranks along a periodic axis: however the particles crowd one
    /// side, no sub-box gets narrower than two reaches, so a sub-box and
    /// its ghost layers never meet through the periodic face.
    #[test]
    fn two_ranks_along_a_periodic_axis_stay_two_reaches_wide() {
        let d = domain(true);
        let mut layout = Layout::new(&d, 2, 1, 0.1, 0.1).expect("splits");
        let axis = if layout.counts[0] == 2 { 0 } else { 1 };
        let mut h = [0, 1, 2].map(|a| vec![0.0; layout.bins(a)]);
        h[axis][..4].fill(1.0);
        for _ in 0..40 {
            layout.rebalance(&h);
            assert!(layout.check().is_ok(), "{:?}", layout.check());
        }
        assert!((layout.cuts[axis][1] - 0.2).abs() < 1e-12, "stops at two reaches: {}", layout.cuts[axis][1]);
    }

    #[test]
    fn rebalancing_moves_cuts_towards_the_count_quantiles_by_bounded_steps() {
        let d = domain(false);
        let mut layout = Layout::new(&d, 2, 1, 0.1, 0.1).expect("splits");
        let bins = layout.bins(layout.counts.iter().position(|&c| c == 2).expect("one cut axis"));
        let axis = if layout.counts[0] == 2 { 0 } else { 1 };
        // All the particles in the lowest quarter: the cut moves down by
        // half a diameter per rebalance until it stops at the quantile.
        let mut h = [0, 1, 2].map(|a| vec![0.0; layout.bins(a)]);
        h[axis][..bins / 4].fill(1.0);
        let mut cut = layout.cuts[axis][1];
        for _ in 0..20 {
            layout.rebalance(&h);
            let now = layout.cuts[axis][1];
            assert!(cut - now <= 0.05 + 1e-15 && now <= cut);
            cut = now;
        }
        assert!((cut - 0.125).abs() < 1e-12, "settles at the median, {cut}");
    }
}
