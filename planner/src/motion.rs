//! The core's motion planning, used by every domain: joint-space interpolation at a stated
//! resolution ([`intervals`], [`lerp_into`], [`densify_into`]), segment checks at a stated
//! resolution ([`segment_free`]) and certified by conservative advancement
//! ([`segment_certified`]), and RRT-Connect when a straight segment is blocked
//! ([`rrt_connect`]; the fastest to execute of several runs: [`rrt_connect_best`], or side by
//! side on threads, one check each: [`rrt_connect_best_parallel`]). It knows nothing of
//! robots: a domain supplies the checks as closures.
//! (The validator does not use it: it interpolates and steps at its own resolution.)
//!
//! The motion guarantee: along a straight joint-space segment no point of any link moves
//! further than the segment's motion bound (`model::motion::MotionBound`: each joint's change
//! times its lever arm), and two links approach each other at most by the sum of their motion
//! bounds relative to their common ancestor (`CollisionWorld::pair_speeds`). From a checked
//! state where a pair is `d` apart, [`segment_certified`] advances at most as far as that pair
//! needs to close `d - margin`, for every pair, and never more than [`MotionCheck::max_step`]
//! of motion bound; so every state on the segment, not only the checked ones, keeps every
//! pair at least `margin` apart.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// How motions are certified collision-free between checked states (every motion: free-arm
/// paths, approach and retreat, closed-chain steps).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MotionCheck {
    /// Largest motion bound of one step between two checked states (m): `d` of the guarantee.
    pub max_step: f64,
    /// Clearance every state along a certified motion keeps (m).
    pub margin: f64,
    /// Smallest step worth taking (m of motion bound): a shorter one counts as blocked.
    pub min_step: f64,
}

impl Default for MotionCheck {
    fn default() -> Self {
        MotionCheck {
            max_step: 0.05,
            margin: 0.003,
            min_step: 0.0005,
        }
    }
}

/// Conservative advancement along the straight segment from `a` to `b`, whose motion bound is
/// `total` (m): `advance(q, max_t)` says how far (as a fraction of the segment, at most
/// `max_t`) the motion may go on from state `q` with every pair keeping the margin (`None` when
/// a pair is within it; see `model::collision::CollisionWorld::advance`). No step moves any
/// point further than [`MotionCheck::max_step`]; a step shorter than
/// [`MotionCheck::min_step`] counts as blocked. Both ends are checked. Returns the number of
/// states checked, or `None` when the segment cannot be certified.
pub fn segment_certified(
    a: &[f64],
    b: &[f64],
    check: &MotionCheck,
    total: f64,
    buf: &mut [f64],
    advance: &mut impl FnMut(&[f64], f64) -> Option<f64>,
) -> Option<usize> {
    segment_certified_at(a, b, check, total, buf, &mut |q, _, max_t| {
        advance(q, max_t)
    })
}

/// [`segment_certified`], with `advance(q, t, max_t)` also told the segment parameter `t` of
/// the state `q` (0 at `a`, 1 at `b`), so that it can reuse what it learnt at earlier states
/// of the same segment (`model::collision::CollisionWorld::advance`).
pub fn segment_certified_at(
    a: &[f64],
    b: &[f64],
    check: &MotionCheck,
    total: f64,
    buf: &mut [f64],
    advance: &mut impl FnMut(&[f64], f64, f64) -> Option<f64>,
) -> Option<usize> {
    let (max_t, min_t) = if total > 0.0 {
        ((check.max_step / total).min(1.0), check.min_step / total)
    } else {
        (1.0, 0.0)
    };
    let mut t = 0.0;
    let mut checked = 0;
    loop {
        let q: &[f64] = if t == 0.0 {
            a
        } else if t >= 1.0 {
            b
        } else {
            lerp_into(a, b, t, buf);
            buf
        };
        let dt = advance(q, t.min(1.0), max_t)?;
        checked += 1;
        if t >= 1.0 {
            return Some(checked);
        }
        if dt < min_t.min(max_t) {
            return None;
        }
        t = (t + dt).min(1.0);
    }
}

/// Settings of the free-arm path planner.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FreePathConfig {
    /// Largest change of any joint between two rows of a path (rad); collisions are certified
    /// by [`MotionCheck`], not at rows.
    pub resolution: f64,
    /// RRT-Connect extension step (joint-space distance, rad).
    pub rrt_step: f64,
    /// RRT-Connect iterations before giving up.
    pub rrt_max_iterations: usize,
    /// Random vertex-pair shortcuts over an RRT path before the greedy pass (which always
    /// runs). None by default: on the fold the greedy pass alone gave paths as fast to
    /// execute or faster (15.87 s against 16.24 s with 40 random passes, one candidate) at less
    /// planning time (`BENCHMARKS.md`).
    pub shortcut_passes: usize,
    /// Random shortcuts between two points inside the segments of a path after the greedy
    /// pass ([`partial_shortcut`]): each tries a straight segment from a point on one segment
    /// to a point on a later one, kept when it lowers [`path_time_cost`] and the motion checker
    /// certifies it. The greedy pass only joins vertices, so a corner an RRT step left just
    /// beside an obstacle stays; joining points inside two segments cuts such corners. 100 by
    /// default: on the fold, 30 found nothing, 100 took the first grasp step from 3.634 to
    /// 3.551 s and 300 found no more, with the planning time within its noise
    /// (`BENCHMARKS.md`); a rejected draw costs no collision query, since the cost is tested
    /// first.
    pub partial_shortcuts: usize,
    /// RRT-Connect runs per blocked segment, each from its own seed; the path with the lowest
    /// [`path_time_cost`] is kept ([`rrt_connect_best`]; on the chair domain's threads,
    /// [`rrt_connect_best_parallel`], the same path). At least 1. Each run costs planning
    /// time, and the chair domain plans only the transfers of the plan found (two in the
    /// fold); the runs share the domain's threads. 3 by default: on the fold 1, 2, 3 and 4
    /// runs executed in 12.901, 12.792, 12.754 and 12.375 s, and 6, 8 and 12 found no faster
    /// path than 4; the plan of 4 runs hides the chair from both cameras at one row and gives
    /// knocked starts whose escape the validator refuses (`BENCHMARKS.md`), so 3 stays.
    pub candidates: usize,
    /// How every motion is certified between checked states.
    pub motion: MotionCheck,
}

impl Default for FreePathConfig {
    fn default() -> Self {
        FreePathConfig {
            resolution: 0.02,
            rrt_step: 0.3,
            rrt_max_iterations: 1500,
            shortcut_passes: 0,
            partial_shortcuts: 100,
            candidates: 3,
            motion: MotionCheck::default(),
        }
    }
}

/// Number of intervals needed between `a` and `b` at `resolution`.
pub fn intervals(a: &[f64], b: &[f64], resolution: f64) -> usize {
    let d = a
        .iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max);
    ((d / resolution).ceil() as usize).max(1)
}

/// Linear interpolation `a + t (b - a)` into `out`.
pub fn lerp_into(a: &[f64], b: &[f64], t: f64, out: &mut [f64]) {
    for ((o, x), y) in out.iter_mut().zip(a).zip(b) {
        *o = x + (y - x) * t;
    }
}

/// Whether the straight segment from `a` to `b` is free, checked at `resolution` (endpoint `b`
/// included, `a` assumed checked). Points are checked coarse-to-fine (bisection order) so that
/// a blocked segment is usually rejected after a few queries.
pub fn segment_free(
    a: &[f64],
    b: &[f64],
    resolution: f64,
    buf: &mut [f64],
    free: &mut impl FnMut(&[f64]) -> bool,
) -> bool {
    let n = intervals(a, b, resolution);
    if !free(b) {
        return false;
    }
    // bisection order over the interior points 1..n
    let mut stride = n.next_power_of_two();
    while stride > 1 {
        let half = stride / 2;
        let mut k = half;
        while k < n {
            if !k.is_multiple_of(stride) {
                lerp_into(a, b, k as f64 / n as f64, buf);
                if !free(buf) {
                    return false;
                }
            }
            k += half;
        }
        stride = half;
    }
    true
}

/// Append the interpolated points from `a` (excluded) to `b` (included) at `resolution`.
pub fn densify_into(a: &[f64], b: &[f64], resolution: f64, out: &mut Vec<Vec<f64>>) {
    let n = intervals(a, b, resolution);
    for k in 1..=n {
        let mut p = vec![0.0; a.len()];
        lerp_into(a, b, k as f64 / n as f64, &mut p);
        out.push(p);
    }
}

struct Tree {
    nodes: Vec<Vec<f64>>,
    parent: Vec<usize>,
}

impl Tree {
    fn nearest(&self, q: &[f64]) -> usize {
        let mut best = (f64::INFINITY, 0);
        for (i, n) in self.nodes.iter().enumerate() {
            let d: f64 = n.iter().zip(q).map(|(a, b)| (a - b) * (a - b)).sum();
            if d < best.0 {
                best = (d, i);
            }
        }
        best.1
    }

    fn path_to_root(&self, mut i: usize) -> Vec<Vec<f64>> {
        let mut out = vec![self.nodes[i].clone()];
        while i != 0 {
            i = self.parent[i];
            out.push(self.nodes[i].clone());
        }
        out
    }
}

enum Extend {
    Trapped,
    Advanced(usize),
    Reached(usize),
}

fn extend(
    tree: &mut Tree,
    target: &[f64],
    cfg: &FreePathConfig,
    free: &mut impl FnMut(&[f64], &[f64]) -> bool,
) -> Extend {
    let near = tree.nearest(target);
    let from = tree.nodes[near].clone();
    let d = from
        .iter()
        .zip(target)
        .map(|(a, b)| (a - b) * (a - b))
        .sum::<f64>()
        .sqrt();
    let (new, reached) = if d <= cfg.rrt_step {
        (target.to_vec(), true)
    } else {
        let mut p = vec![0.0; from.len()];
        lerp_into(&from, target, cfg.rrt_step / d, &mut p);
        (p, false)
    };
    if !free(&from, &new) {
        return Extend::Trapped;
    }
    tree.nodes.push(new);
    tree.parent.push(near);
    let id = tree.nodes.len() - 1;
    if reached {
        Extend::Reached(id)
    } else {
        Extend::Advanced(id)
    }
}

/// The executor's time for a free path, up to a constant factor: the sum over its segments of
/// the square root of the segment's largest joint change. The executor passes the sharp
/// corners of a free path at rest (`docs/EXECUTOR.md`), and an acceleration-limited
/// rest-to-rest move of `x` takes `2 sqrt(x / a)`, its slowest joint the one that moves most;
/// on the fold's free paths the segments are short enough that the velocity limits rarely
/// cap them (keeping the cheapest of 1, 2 and 3 runs, the fold executed in 15.87, 15.22 and
/// 14.86 s; `BENCHMARKS.md`). It needs no limits, so the planner keeps none of the
/// executor's.
pub fn path_time_cost(path: &[Vec<f64>]) -> f64 {
    path.windows(2)
        .map(|w| segment_time_cost(&w[0], &w[1]))
        .sum()
}

/// [`rrt_connect`] `cfg.candidates` times, candidate `i` seeded with `seed ^ i * 0x9E37...`
/// (candidate 0 with `seed` itself), keeping the path with the lowest [`path_time_cost`]
/// (the first of equal ones). `None` only when every run fails; `stop()` ends the runs early
/// and the best path found so far is kept.
#[allow(clippy::too_many_arguments)]
pub fn rrt_connect_best(
    start: &[f64],
    goal: &[f64],
    lower: &[f64],
    upper: &[f64],
    cfg: &FreePathConfig,
    seed: u64,
    free: &mut impl FnMut(&[f64], &[f64]) -> bool,
    stop: &impl Fn() -> bool,
) -> Option<Vec<Vec<f64>>> {
    let found = (0..cfg.candidates.max(1))
        .filter_map(|i| rrt_candidate(i, start, goal, lower, upper, cfg, seed, free, stop));
    cheapest(found)
}

/// [`rrt_connect_best`] with the candidates shared among scoped threads, one per checker of
/// `free` (each thread takes the next candidate not yet taken). The checkers must answer alike
/// (each its own scratch over one world): each candidate is then the same run as on one
/// thread, and the cheapest (the lowest candidate of equal ones) the same path, whatever the
/// number of threads and the order they finish in.
#[allow(clippy::too_many_arguments)]
pub fn rrt_connect_best_parallel<F>(
    start: &[f64],
    goal: &[f64],
    lower: &[f64],
    upper: &[f64],
    cfg: &FreePathConfig,
    seed: u64,
    free: &mut [F],
    stop: &(impl Fn() -> bool + Sync),
) -> Option<Vec<Vec<f64>>>
where
    F: FnMut(&[f64], &[f64]) -> bool + Send,
{
    let count = cfg.candidates.max(1);
    let next = std::sync::atomic::AtomicUsize::new(0);
    // each worker takes the next candidate not yet taken until none is left
    let work = |free: &mut F| {
        let mut mine = Vec::new();
        loop {
            let i = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
            if i >= count {
                break mine;
            }
            mine.extend(rrt_candidate(
                i, start, goal, lower, upper, cfg, seed, free, stop,
            ));
        }
    };
    let (own, others) = free.split_first_mut()?;
    let runs = crossbeam::thread::scope(|scope| {
        // the calling thread is the first worker: one thread fewer to start
        let handles: Vec<_> = others
            .iter_mut()
            .take(count - 1)
            .map(|free| scope.spawn(|_| work(free)))
            .collect();
        let mut all = work(own);
        // a worker that panicked loses only its own candidates
        all.extend(
            handles
                .into_iter()
                .flat_map(|h| h.join().unwrap_or_default()),
        );
        all.sort_by_key(|r| r.0);
        all
    })
    .unwrap_or_default();
    cheapest(runs.into_iter())
}

/// Candidate `i` of [`rrt_connect_best`]: its index, cost and path (`None` when it fails, or
/// when `stop()` holds before a candidate after the first).
#[allow(clippy::too_many_arguments)]
fn rrt_candidate(
    i: usize,
    start: &[f64],
    goal: &[f64],
    lower: &[f64],
    upper: &[f64],
    cfg: &FreePathConfig,
    seed: u64,
    free: &mut impl FnMut(&[f64], &[f64]) -> bool,
    stop: &impl Fn() -> bool,
) -> Option<(usize, f64, Vec<Vec<f64>>)> {
    if i > 0 && stop() {
        return None;
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ (i as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15));
    let path = rrt_connect(start, goal, lower, upper, cfg, &mut rng, free, stop)?;
    Some((i, path_time_cost(&path), path))
}

/// The cheapest of candidates in increasing order (the first of equal ones).
fn cheapest(found: impl Iterator<Item = (usize, f64, Vec<Vec<f64>>)>) -> Option<Vec<Vec<f64>>> {
    let mut best: Option<(f64, Vec<Vec<f64>>)> = None;
    for (_, cost, path) in found {
        if best.as_ref().is_none_or(|(c, _)| cost < *c) {
            best = Some((cost, path));
        }
    }
    best.map(|(_, path)| path)
}

/// RRT-Connect from `start` to `goal` (both assumed free) within the box `lower..upper`;
/// `free(a, b)` says whether the straight segment from `a` to `b` is free (the motion checker),
/// and `stop()` whether to give up now (a deadline). Returns the waypoints (start and goal
/// included), shortcut, or `None` after `cfg.rrt_max_iterations`.
#[allow(clippy::too_many_arguments)]
pub fn rrt_connect(
    start: &[f64],
    goal: &[f64],
    lower: &[f64],
    upper: &[f64],
    cfg: &FreePathConfig,
    rng: &mut ChaCha8Rng,
    free: &mut impl FnMut(&[f64], &[f64]) -> bool,
    stop: &impl Fn() -> bool,
) -> Option<Vec<Vec<f64>>> {
    let mut a = Tree {
        nodes: vec![start.to_vec()],
        parent: vec![0],
    };
    let mut b = Tree {
        nodes: vec![goal.to_vec()],
        parent: vec![0],
    };
    let mut a_is_start = true;
    let mut sample = vec![0.0; start.len()];
    for _ in 0..cfg.rrt_max_iterations {
        if stop() {
            return None;
        }
        for (i, s) in sample.iter_mut().enumerate() {
            *s = if upper[i] > lower[i] {
                rng.random_range(lower[i]..=upper[i])
            } else {
                lower[i]
            };
        }
        if let Extend::Advanced(na) | Extend::Reached(na) = extend(&mut a, &sample, cfg, free) {
            let target = a.nodes[na].clone();
            // connect: extend b towards the new node until reached or trapped
            loop {
                match extend(&mut b, &target, cfg, free) {
                    Extend::Advanced(_) => continue,
                    Extend::Trapped => break,
                    Extend::Reached(nb) => {
                        let mut pa = a.path_to_root(na);
                        pa.reverse();
                        let pb = b.path_to_root(nb);
                        pa.extend(pb.into_iter().skip(1));
                        if !a_is_start {
                            pa.reverse();
                        }
                        shortcut(&mut pa, cfg, rng, free);
                        return Some(pa);
                    }
                }
            }
        }
        std::mem::swap(&mut a, &mut b);
        a_is_start = !a_is_start;
    }
    None
}

/// Shortens an RRT-Connect path: `cfg.shortcut_passes` random vertex-pair shortcuts (none by
/// default), then one greedy pass that, from each kept vertex, jumps to
/// the farthest later vertex the motion checker certifies a straight segment to, then
/// `cfg.partial_shortcuts` shortcuts between points inside segments ([`partial_shortcut`])
/// and the greedy pass again (a cut can make a vertex skippable). Every corner
/// left costs the executor a stop (it passes sharp corners at rest, `docs/EXECUTOR.md`), so the
/// greedy pass matters more for execution time than for length: it leaves no pair of kept
/// vertices with a skipped vertex between them whose straight connection is free, which the
/// random passes alone do not promise.
fn shortcut(
    path: &mut Vec<Vec<f64>>,
    cfg: &FreePathConfig,
    rng: &mut ChaCha8Rng,
    free: &mut impl FnMut(&[f64], &[f64]) -> bool,
) {
    for _ in 0..cfg.shortcut_passes {
        if path.len() < 3 {
            break;
        }
        let i = rng.random_range(0..path.len() - 2);
        let j = rng.random_range(i + 2..path.len());
        // a shortcut is checked by the same motion checker as every other segment
        if free(&path[i].clone(), &path[j].clone()) {
            path.drain(i + 1..j);
        }
    }
    greedy_shortcut(path, free);
    if cfg.partial_shortcuts > 0 {
        partial_shortcut(path, cfg.partial_shortcuts, rng, free);
        greedy_shortcut(path, free);
    }
}

/// The root of the largest joint change from `a` to `b`: one segment's share of
/// [`path_time_cost`].
fn segment_time_cost(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (y - x).abs())
        .fold(0.0, f64::max)
        .sqrt()
}

/// `attempts` random shortcuts between points inside two different segments of `path`: two
/// arc-length positions drawn uniformly along the path, the points there `a` (on segment `i`)
/// and `b` (on segment `j > i`); the vertices between them are replaced by `a` and `b` when
/// that lowers [`path_time_cost`] and `free(a, b)` certifies the new segment (the pieces from
/// vertex `i` to `a` and from `b` to vertex `j + 1` lie on certified segments). The cost
/// counts every corner as a rest (the executor's), so trading one corner for two never pays:
/// a kept shortcut removes at least two corners, or shortens the path by more than the extra
/// corner costs.
fn partial_shortcut(
    path: &mut Vec<Vec<f64>>,
    attempts: usize,
    rng: &mut ChaCha8Rng,
    free: &mut impl FnMut(&[f64], &[f64]) -> bool,
) {
    let dist = |a: &[f64], b: &[f64]| -> f64 {
        a.iter()
            .zip(b)
            .map(|(x, y)| (y - x) * (y - x))
            .sum::<f64>()
            .sqrt()
    };
    let mut cum = Vec::with_capacity(path.len());
    for _ in 0..attempts {
        if path.len() < 3 {
            return;
        }
        cum.clear();
        cum.push(0.0);
        for w in path.windows(2) {
            let last = cum[cum.len() - 1];
            cum.push(last + dist(&w[0], &w[1]));
        }
        let total = cum[cum.len() - 1];
        if total <= 0.0 {
            return;
        }
        let (mut s1, mut s2) = (rng.random_range(0.0..total), rng.random_range(0.0..total));
        if s1 > s2 {
            std::mem::swap(&mut s1, &mut s2);
        }
        // segment k spans cum[k]..cum[k + 1]
        let seg_of = |s: f64| (cum.partition_point(|&c| c <= s) - 1).min(path.len() - 2);
        let (i, j) = (seg_of(s1), seg_of(s2));
        if j == i {
            continue;
        }
        let point = |k: usize, s: f64| {
            let len = cum[k + 1] - cum[k];
            let t = if len > 0.0 { (s - cum[k]) / len } else { 0.0 };
            let mut p = vec![0.0; path[k].len()];
            lerp_into(&path[k], &path[k + 1], t.clamp(0.0, 1.0), &mut p);
            p
        };
        let (a, b) = (point(i, s1), point(j, s2));
        let old: f64 = (i..=j)
            .map(|k| segment_time_cost(&path[k], &path[k + 1]))
            .sum();
        let new = segment_time_cost(&path[i], &a)
            + segment_time_cost(&a, &b)
            + segment_time_cost(&b, &path[j + 1]);
        if new >= old * (1.0 - 1e-9) || !free(&a, &b) {
            continue;
        }
        path.splice(i + 1..=j, [a, b]);
    }
}

/// From the first vertex, the farthest later vertex reachable by a certified straight segment
/// (tried from the far end; the next vertex is always reachable, its segment being part of the
/// path), then the same from there. At most n(n-1)/2 checks for n vertices; an RRT-Connect path
/// of 0.3 rad steps across an arm's workspace has tens of vertices.
fn greedy_shortcut(path: &mut Vec<Vec<f64>>, free: &mut impl FnMut(&[f64], &[f64]) -> bool) {
    let mut i = 0;
    while i + 2 < path.len() {
        let far = (i + 2..path.len())
            .rev()
            .find(|&j| free(&path[i], &path[j]));
        if let Some(j) = far {
            path.drain(i + 1..j);
        }
        i += 1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bisection_checks_every_point() {
        let a = [0.0, 0.0];
        let b = [1.0, 0.0];
        let mut seen = Vec::new();
        let mut buf = [0.0; 2];
        assert!(segment_free(&a, &b, 0.1, &mut buf, &mut |q: &[f64]| {
            seen.push((q[0] * 10.0).round() as i32);
            true
        }));
        seen.sort();
        assert_eq!(seen, (1..=10).collect::<Vec<_>>());
    }

    #[test]
    fn rrt_connect_goes_around_a_wall() {
        // a wall at x in [0.4, 0.6] for y < 0.8
        let mut free = |q: &[f64]| !(q[0] > 0.4 && q[0] < 0.6 && q[1] < 0.8);
        let (s, g) = ([0.0, 0.0], [1.0, 0.0]);
        let mut buf = [0.0; 2];
        assert!(!segment_free(&s, &g, 0.02, &mut buf, &mut free));
        let cfg = FreePathConfig {
            resolution: 0.02,
            ..FreePathConfig::default()
        };
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let mut seg = |a: &[f64], b: &[f64]| {
            let mut buf = [0.0; 2];
            segment_free(a, b, 0.02, &mut buf, &mut free)
        };
        let p = rrt_connect(
            &s,
            &g,
            &[0.0, 0.0],
            &[1.0, 1.0],
            &cfg,
            &mut rng,
            &mut seg,
            &|| false,
        )
        .unwrap();
        assert_eq!(p.first().unwrap(), &s.to_vec());
        assert_eq!(p.last().unwrap(), &g.to_vec());
        for w in p.windows(2) {
            assert!(segment_free(&w[0], &w[1], 0.02, &mut buf, &mut free));
        }
    }

    /// The best of several runs is the run whose path the cost ranks first: candidate 0 is the
    /// single run from the same seed, and no candidate, rerun on its own, is cheaper.
    #[test]
    fn rrt_connect_best_keeps_the_cheapest_candidate() {
        let mut free = |q: &[f64]| !(q[0] > 0.4 && q[0] < 0.6 && q[1] < 0.8);
        let mut seg = |a: &[f64], b: &[f64]| {
            let mut buf = [0.0; 2];
            segment_free(a, b, 0.02, &mut buf, &mut free)
        };
        let (s, g) = ([0.0, 0.0], [1.0, 0.0]);
        let (lo, hi) = ([0.0, 0.0], [1.0, 1.0]);
        let one = FreePathConfig {
            resolution: 0.02,
            candidates: 1,
            ..FreePathConfig::default()
        };
        let single = |i: u64, seg: &mut dyn FnMut(&[f64], &[f64]) -> bool| {
            let mut rng = ChaCha8Rng::seed_from_u64(7 ^ i.wrapping_mul(0x9E37_79B9_7F4A_7C15));
            rrt_connect(
                &s,
                &g,
                &lo,
                &hi,
                &one,
                &mut rng,
                &mut |a: &[f64], b: &[f64]| seg(a, b),
                &|| false,
            )
            .unwrap()
        };
        let costs: Vec<f64> = (0..6)
            .map(|i| path_time_cost(&single(i, &mut seg)))
            .collect();
        assert!(
            costs.iter().any(|c| (c - costs[0]).abs() > 1e-9),
            "the seeds should give different paths: {costs:?}"
        );
        let first = rrt_connect_best(&s, &g, &lo, &hi, &one, 7, &mut seg, &|| false).unwrap();
        assert_eq!(first, single(0, &mut seg));
        let six = FreePathConfig {
            candidates: 6,
            ..one
        };
        let best = rrt_connect_best(&s, &g, &lo, &hi, &six, 7, &mut seg, &|| false).unwrap();
        let min = costs.iter().cloned().fold(f64::INFINITY, f64::min);
        assert!(
            (path_time_cost(&best) - min).abs() < 1e-12,
            "{} vs {costs:?}",
            path_time_cost(&best)
        );
        for w in best.windows(2) {
            assert!(seg(&w[0], &w[1]));
        }
    }

    /// Candidates on threads: one checker per thread, each its own closure; whatever the number
    /// of threads, the path kept is the one thread's, and a stop that holds from the start
    /// ends every run (no path), as on one thread.
    #[test]
    fn rrt_candidates_on_threads_keep_the_one_thread_path() {
        let free = |q: &[f64]| !(q[0] > 0.4 && q[0] < 0.6 && q[1] < 0.8);
        let seg = move |a: &[f64], b: &[f64]| {
            let mut buf = [0.0; 2];
            segment_free(a, b, 0.02, &mut buf, &mut |q: &[f64]| free(q))
        };
        let (s, g) = ([0.0, 0.0], [1.0, 0.0]);
        let (lo, hi) = ([0.0, 0.0], [1.0, 1.0]);
        let six = FreePathConfig {
            resolution: 0.02,
            candidates: 6,
            ..FreePathConfig::default()
        };
        let serial = rrt_connect_best(&s, &g, &lo, &hi, &six, 7, &mut seg.clone(), &|| false);
        let serial = serial.unwrap();
        let first = FreePathConfig {
            candidates: 1,
            ..six
        };
        let only_first =
            rrt_connect_best(&s, &g, &lo, &hi, &first, 7, &mut seg.clone(), &|| false).unwrap();
        assert_ne!(
            serial, only_first,
            "the cheapest should not be candidate 0 here"
        );
        for threads in [1, 2, 3, 7] {
            let mut checkers = vec![seg; threads];
            let p = rrt_connect_best_parallel(&s, &g, &lo, &hi, &six, 7, &mut checkers, &|| false);
            assert_eq!(p.as_ref(), Some(&serial), "{threads} threads");
            let stopped =
                rrt_connect_best_parallel(&s, &g, &lo, &hi, &six, 7, &mut checkers, &|| true);
            // candidate 0 meets the stop inside its own run (RRT-Connect gives up at once), the
            // others before theirs
            let alone = rrt_connect_best(&s, &g, &lo, &hi, &six, 7, &mut seg.clone(), &|| true);
            assert_eq!(alone, None);
            assert_eq!(stopped, None, "{threads} threads, stopped");
        }
    }

    /// The cost of a path is the sum over its segments of the root of the largest joint change.
    #[test]
    fn path_time_cost_sums_the_roots_of_the_largest_changes() {
        let p = vec![vec![0.0, 0.0], vec![0.25, -0.04], vec![0.25, 0.96]];
        assert!((path_time_cost(&p) - (0.5 + 1.0)).abs() < 1e-12);
        assert_eq!(path_time_cost(&p[..1]), 0.0);
    }

    /// The greedy pass leaves no skippable vertex: a zig-zag in free space becomes one segment,
    /// and around a wall only the corners the wall forces stay (each kept segment certified).
    #[test]
    fn greedy_shortcut_keeps_only_the_corners_a_wall_forces() {
        let mut open = |_: &[f64], _: &[f64]| true;
        let mut zigzag: Vec<Vec<f64>> = (0..8)
            .map(|k| vec![k as f64, if k % 2 == 0 { 0.0 } else { 0.5 }])
            .collect();
        greedy_shortcut(&mut zigzag, &mut open);
        assert_eq!(zigzag, vec![vec![0.0, 0.0], vec![7.0, 0.5]]);

        // a wall at x in [0.4, 0.6] for y < 0.8: from (0, 0) to (1, 0) over the top
        let mut wall = |q: &[f64]| !(q[0] > 0.4 && q[0] < 0.6 && q[1] < 0.8);
        let mut seg = |a: &[f64], b: &[f64]| {
            let mut buf = [0.0; 2];
            segment_free(a, b, 0.005, &mut buf, &mut wall)
        };
        let mut path: Vec<Vec<f64>> = vec![
            vec![0.0, 0.0],
            vec![0.1, 0.3],
            vec![0.3, 0.85],
            vec![0.5, 0.9],
            vec![0.7, 0.85],
            vec![0.9, 0.3],
            vec![1.0, 0.0],
        ];
        greedy_shortcut(&mut path, &mut seg);
        assert!(path.len() < 7 && path.len() >= 3, "{path:?}");
        assert_eq!(path.first().unwrap(), &vec![0.0, 0.0]);
        assert_eq!(path.last().unwrap(), &vec![1.0, 0.0]);
        for w in path.windows(2) {
            assert!(seg(&w[0], &w[1]), "{w:?}");
        }
        // no kept vertex can be skipped
        for i in 0..path.len() - 2 {
            assert!(!seg(&path[i], &path[i + 2]), "{path:?}");
        }
    }

    /// Around a wall whose corners no vertex-to-vertex segment can skip, shortcuts between
    /// points inside the segments cut the detour: the path is cheaper, keeps its ends, and each
    /// of its segments is free; with no attempts it is left as it was.
    #[test]
    fn partial_shortcuts_cut_corners_the_greedy_pass_cannot() {
        // a wall at x in [0.2, 0.8] for y < 0.8; the path climbs to y = 1 and back down
        let mut wall = |q: &[f64]| !(q[0] > 0.2 && q[0] < 0.8 && q[1] < 0.8);
        let mut seg = |a: &[f64], b: &[f64]| {
            let mut buf = [0.0; 2];
            segment_free(a, b, 0.002, &mut buf, &mut wall)
        };
        let detour: Vec<Vec<f64>> = vec![
            vec![0.0, 0.0],
            vec![0.0, 1.0],
            vec![1.0, 1.0],
            vec![1.0, 0.0],
        ];
        let mut greedy = detour.clone();
        greedy_shortcut(&mut greedy, &mut seg);
        assert_eq!(greedy, detour, "no vertex of the detour can be skipped");
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let mut none = detour.clone();
        partial_shortcut(&mut none, 0, &mut rng, &mut seg);
        assert_eq!(none, detour);
        let mut cut = detour.clone();
        partial_shortcut(&mut cut, 100, &mut rng, &mut seg);
        greedy_shortcut(&mut cut, &mut seg);
        let (before, after) = (path_time_cost(&detour), path_time_cost(&cut));
        assert!(after < before - 0.05, "{before} -> {after}: {cut:?}");
        assert_eq!(cut.first(), detour.first());
        assert_eq!(cut.last(), detour.last());
        for w in cut.windows(2) {
            assert!(seg(&w[0], &w[1]), "{w:?}");
        }
        // the cut passes over the wall, not through it
        assert!(cut.iter().all(|q| wall(q)), "{cut:?}");
    }

    /// Conservative advancement near a wall: a unit-speed point at distance `|x - 0.5| - 0.1`
    /// from a slab; the segment through the slab is refused, one beside it is certified in
    /// steps of at most `max_step`, and no step closes more than the gap beyond the margin.
    #[test]
    fn conservative_advancement_refuses_a_wall_between_checks() {
        let check = MotionCheck::default();
        let bound = |a: &[f64], b: &[f64]| (a[0] - b[0]).abs() + (a[1] - b[1]).abs();
        let gap = |q: &[f64]| {
            if q[1] < 0.8 {
                (q[0] - 0.5).abs() - 0.1
            } else {
                1.0
            }
        };
        let mut buf = [0.0; 2];
        let run = |a: [f64; 2], b: [f64; 2], buf: &mut [f64]| {
            let total = bound(&a, &b);
            let mut prev: Option<(Vec<f64>, f64)> = None;
            let mut advance = |q: &[f64], max_t: f64| {
                let d = gap(q);
                if let Some((p, dp)) = &prev {
                    // the point moved no further than the gap beyond the margin allowed
                    assert!(bound(p, q) <= dp - check.margin + 1e-12);
                }
                prev = Some((q.to_vec(), d));
                (d > check.margin).then(|| ((d - check.margin) / total).min(max_t))
            };
            segment_certified(&a, &b, &check, total, buf, &mut advance)
        };
        // straight over the wall: both ends are free, the middle is not
        assert!(run([0.0, 0.0], [1.0, 0.0], &mut buf).is_none());
        let n = run([0.0, 0.9], [1.0, 0.9], &mut buf);
        assert_eq!(n, Some((1.0 / check.max_step).ceil() as usize + 1));
    }
}
