//! Free-arm paths: straight joint-space interpolation checked at a fixed resolution, and
//! RRT-Connect when the straight line collides.

use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// Settings of the free-arm path planner.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FreePathConfig {
    /// Largest change of any joint between two checked points (rad).
    pub resolution: f64,
    /// RRT-Connect extension step (joint-space distance, rad).
    pub rrt_step: f64,
    /// RRT-Connect iterations before giving up.
    pub rrt_max_iterations: usize,
    /// Shortcutting passes over an RRT path.
    pub shortcut_passes: usize,
}

impl Default for FreePathConfig {
    fn default() -> Self {
        FreePathConfig {
            resolution: 0.02,
            rrt_step: 0.3,
            rrt_max_iterations: 1500,
            shortcut_passes: 40,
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
    buf: &mut Vec<f64>,
    free: &mut impl FnMut(&[f64]) -> bool,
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
    buf.resize(from.len(), 0.0);
    if !segment_free(&from, &new, cfg.resolution, buf, free) {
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

/// RRT-Connect from `start` to `goal` (both assumed free) within the box `lower..upper`.
/// Returns the waypoints (start and goal included), shortcut, or `None` after
/// `cfg.rrt_max_iterations`.
pub fn rrt_connect(
    start: &[f64],
    goal: &[f64],
    lower: &[f64],
    upper: &[f64],
    cfg: &FreePathConfig,
    rng: &mut ChaCha8Rng,
    free: &mut impl FnMut(&[f64]) -> bool,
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
    let mut buf = vec![0.0; start.len()];
    let mut sample = vec![0.0; start.len()];
    for _ in 0..cfg.rrt_max_iterations {
        for (i, s) in sample.iter_mut().enumerate() {
            *s = if upper[i] > lower[i] {
                rng.random_range(lower[i]..=upper[i])
            } else {
                lower[i]
            };
        }
        if let Extend::Advanced(na) | Extend::Reached(na) =
            extend(&mut a, &sample, cfg, &mut buf, free)
        {
            let target = a.nodes[na].clone();
            // connect: extend b towards the new node until reached or trapped
            loop {
                match extend(&mut b, &target, cfg, &mut buf, free) {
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
                        shortcut(&mut pa, cfg, rng, &mut buf, free);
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

fn shortcut(
    path: &mut Vec<Vec<f64>>,
    cfg: &FreePathConfig,
    rng: &mut ChaCha8Rng,
    buf: &mut [f64],
    free: &mut impl FnMut(&[f64]) -> bool,
) {
    for _ in 0..cfg.shortcut_passes {
        if path.len() < 3 {
            return;
        }
        let i = rng.random_range(0..path.len() - 2);
        let j = rng.random_range(i + 2..path.len());
        if segment_free(
            &path[i].clone(),
            &path[j].clone(),
            cfg.resolution,
            buf,
            free,
        ) {
            path.drain(i + 1..j);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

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
        let p = rrt_connect(&s, &g, &[0.0, 0.0], &[1.0, 1.0], &cfg, &mut rng, &mut free).unwrap();
        assert_eq!(p.first().unwrap(), &s.to_vec());
        assert_eq!(p.last().unwrap(), &g.to_vec());
        for w in p.windows(2) {
            assert!(segment_free(&w[0], &w[1], 0.02, &mut buf, &mut free));
        }
    }
}
