//! Time-parameterisation of one plan step's path, into storage allocated once at start-up.
//!
//! * [`FreePath`] (free-arm steps): the polyline of the step's rows, started at the current
//!   command, is simplified greedily (a vertex is dropped only when every dropped row lies
//!   within `tolerance / 2` of the chord that replaces it, so the chord stays inside the tube of
//!   the original polyline), and each remaining straight segment gets a jerk-limited profile
//!   on its arc length, with limits `limit_j / |u_j|` for its unit direction `u`. A corner is
//!   rounded by a blend inside what is left of the tube where passing it at speed is faster
//!   than resting there (gentle corners: densified curves, shortcuts that bend a little), and
//!   passed at rest otherwise (the fold's 37-115 degree corners in the 1.1 mrad tube). The
//!   joints move on the chords and the blends, so they never leave the tube; velocity and
//!   acceleration are continuous either way.
//! * [`ChairPath`] (chair steps): the arm joints as not-a-knot cubic splines (C²) of the chair
//!   angle through the closed-chain rows, as few as cover the rows with each inside the joint
//!   limits and the tube (checked at preparation). Each spline is timed as segments of the
//!   chair angle (runs of knot intervals), each with its own chair-angle limits that bound
//!   every joint's velocity, acceleration and jerk through the spline's exact derivative
//!   bounds on that segment (`q' = q_u u'`, `q'' = q_uu u'² + q_u u''`,
//!   `q''' = q_uuu u'³ + 3 q_uu u' u'' + q_u u'''`), joined at speed with zero chair-angle
//!   acceleration; the arms rest where one spline hands over to the next. Those limits hold
//!   for any profile; each segment is then timed again with a higher acceleration and jerk
//!   where its one profile, checked exactly phase by phase against each knot interval's
//!   bounds, still keeps every joint within its limits (the boost).
//!
//! Both kinds of path join their segments at speed through one piece of code (`Joined`: join
//! speeds lowered until every segment fits, then one state-to-state profile per segment, each
//! checked exactly to stay where its limits hold).
//!
//! Both stop on the same parameter (a jerk-limited stop computed online from the current
//! state), so a stop keeps the arms on the path (and on the closed chain while the chair is
//! held).

use ipc_types::capacity::{MAX_PLANNED_JOINTS, MAX_PLAN_POINTS, PLAN_ROW_LEN};

use crate::profile::{
    stop_speed, velocity_change_distance, Generator, Profile, ProfileError, Sample,
};

/// Joint values of the planned joints (the first `n` entries are used).
pub type Row = [f64; MAX_PLANNED_JOINTS];

/// Limits of the planned joints, in plan order.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Bounds {
    /// Number of planned joints.
    pub n: usize,
    /// Lowest positions.
    pub lower: Row,
    /// Highest positions.
    pub upper: Row,
    /// Largest |velocity|.
    pub velocity: Row,
    /// Largest |acceleration|.
    pub acceleration: Row,
    /// Largest |jerk|.
    pub jerk: Row,
}

/// A step path that cannot be executed.
#[derive(Debug, thiserror::Error, Clone, Copy, PartialEq)]
pub enum PathError {
    /// The chair angle of a chair step goes back or repeats with different joints.
    #[error("chair step: the chair angle is not monotonic at row {row}")]
    NotMonotonic {
        /// The row.
        row: usize,
    },
    /// The chair step does not move the chair.
    #[error("chair step: the chair angle does not change")]
    NoChairMotion,
    /// The spline through the chair step's rows leaves a joint's limits.
    #[error("chair step: the joint path leaves the limits of planned joint {joint}")]
    LeavesLimits {
        /// Planned joint index.
        joint: usize,
    },
    /// The spline through the chair step's rows leaves the path tube.
    #[error("chair step: the joint path leaves the tube by up to {deviation} rad")]
    LeavesTube {
        /// Bound on the deviation.
        deviation: f64,
    },
    /// A profile could not be computed.
    #[error(transparent)]
    Profile(#[from] ProfileError),
}

fn dist(a: &Row, b: &Row, n: usize) -> f64 {
    let mut s = 0.0;
    for j in 0..n {
        s += (a[j] - b[j]).powi(2);
    }
    s.sqrt()
}

/// Distance from `p` to the segment `[a, b]` (first `n` joints).
fn dist_to_segment(p: &Row, a: &Row, b: &Row, n: usize) -> f64 {
    let (mut ab2, mut ap_ab) = (0.0, 0.0);
    for j in 0..n {
        let d = b[j] - a[j];
        ab2 += d * d;
        ap_ab += (p[j] - a[j]) * d;
    }
    let t = if ab2 > 0.0 {
        (ap_ab / ab2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let mut s = 0.0;
    for j in 0..n {
        s += (p[j] - (a[j] + t * (b[j] - a[j]))).powi(2);
    }
    s.sqrt()
}

fn row_of(src: &[f64; PLAN_ROW_LEN], n: usize) -> Row {
    let mut r = [0.0; MAX_PLANNED_JOINTS];
    r[..n].copy_from_slice(&src[..n]);
    r
}

/// A row's joints plus, when there is room, the chair angle at column `n` (carried along the
/// segments of a chair step that falls back to straight segments).
fn row_with_chair(src: &[f64; PLAN_ROW_LEN], n: usize) -> Row {
    let mut r = row_of(src, n);
    if n < MAX_PLANNED_JOINTS {
        r[n] = src[n];
    }
    r
}

/// One timed piece of a free-arm path, in time order: `Line(k)` runs along segment `k` (between
/// its corner blends), `Blend(k)` rounds the corner at vertex `k` (between segments `k - 1` and
/// `k`).
#[derive(Clone, Copy, Debug, PartialEq)]
enum FreePiece {
    Line(usize),
    Blend(usize),
}

/// A stop of a path in progress (free-arm or chair step).
#[derive(Clone, Copy, Debug, PartialEq)]
enum Stop {
    /// Not stopping.
    None,
    /// The stop profile on the parameter of piece `piece`, from step time `t_start` (before
    /// that, the plan is followed).
    Along { piece: usize, t_start: f64 },
    /// The plan is followed to step time `t_end`, where it is at rest.
    Until { t_end: f64 },
}

/// Cubic smoothstep of a blend, `w(x) = 3x² - 2x³` (the share of the outgoing direction at
/// `x = σ / 2d`), its derivative and its integral `W(x) = x³ - x⁴ / 2`.
fn smoothstep(x: f64) -> (f64, f64, f64) {
    let x2 = x * x;
    (
        3.0 * x2 - 2.0 * x2 * x,
        6.0 * x - 6.0 * x2,
        x2 * x - 0.5 * x2 * x2,
    )
}

/// Largest of `|w'|` (at `x = 1/2`) and of `|w''| = |6 - 12x|` (at the ends) over `[0, 1]`.
const SMOOTHSTEP_D1: f64 = 1.5;
const SMOOTHSTEP_D2: f64 = 6.0;
/// Largest distance of a blend from its corner's two segments per unit of `d |u2 - u1|`:
/// `2 W(1/2) = 3/16`.
const BLEND_DEVIATION: f64 = 3.0 / 16.0;

/// Parameter limits `(V, A, J)` of a path piece whose joint derivatives in its parameter `u`
/// are bounded per joint by `m1 >= |q_u|`, `m2 >= |q_uu|`, `m3 >= |q_uuu|`: any profile on `u`
/// within them keeps every joint within its velocity, acceleration and jerk limits
/// (`q' = q_u u'`, `q'' = q_uu u'² + q_u u''`, `q''' = q_uuu u'³ + 3 q_uu u' u'' + q_u u'''`):
/// `V = min(vmax/m1, sqrt(amax/(2 m2)), cbrt(jmax/(3 m3)))`, so the terms in `u'` alone take at
/// most half of the acceleration and a third of the jerk, `A = min((amax - m2 V²)/m1,
/// (jmax/3)/(3 m2 V))`, `J = (jmax - m3 V³ - 3 m2 V A)/m1`, minimum over joints.
fn parameter_limits(m1: &Row, m2: &Row, m3: &Row, bounds: &Bounds) -> (f64, f64, f64) {
    let n = bounds.n;
    let mut v = 1e3f64;
    for j in 0..n {
        let (vm, am, jm) = (bounds.velocity[j], bounds.acceleration[j], bounds.jerk[j]);
        if m1[j] > 0.0 {
            v = v.min(vm / m1[j]);
        }
        if m2[j] > 0.0 {
            v = v.min((0.5 * am / m2[j]).sqrt());
        }
        if m3[j] > 0.0 {
            v = v.min((jm / (3.0 * m3[j])).cbrt());
        }
    }
    let mut acc = 1e3f64;
    for j in 0..n {
        let (am, jm) = (bounds.acceleration[j], bounds.jerk[j]);
        if m1[j] > 0.0 {
            acc = acc.min((am - m2[j] * v * v) / m1[j]);
        }
        if m2[j] > 0.0 {
            acc = acc.min(jm / 3.0 / (3.0 * m2[j] * v));
        }
    }
    let mut jerk = 1e4f64;
    for j in 0..n {
        if m1[j] > 0.0 {
            let jm = bounds.jerk[j];
            jerk = jerk.min((jm - m3[j] * v * v * v - 3.0 * m2[j] * v * acc) / m1[j]);
        }
    }
    (v, acc, jerk)
}

/// Sub-intervals each constant-jerk phase is cut into by [`keeps_joint_limits`] (more bound
/// the phase more tightly, at more work).
const CHECK_SUBINTERVALS: usize = 8;

/// Relative slack of [`keeps_joint_limits`] against the joints' limits: rounding, and ruckig's
/// own, far below the 1e-9 the executor's commands are held to.
const CHECK_SLACK: f64 = 1e-12;

/// Whether every joint stays within its velocity, acceleration and jerk limits while the
/// parameter follows `profile`, where `covering(p0, p1, within)` calls `within` with the
/// derivative bounds of each stretch of the path (a knot interval) the parameter meets while
/// it lies in `[p0, p1]` (the profile's own position; `-inf..inf` where the range is not
/// known), and answers whether every call did. Exact, not sampled: on each sub-interval of
/// each constant-jerk phase, `u''` is linear and `u'` quadratic in time, so their largest
/// magnitudes there are at its ends or at the vertex of `u'`, the position is monotone unless
/// the velocity changes sign, and on each stretch `|q'| <= m1 |u'|`,
/// `|q''| <= m2 u'² + m1 |u''|`, `|q'''| <= m3 |u'|³ + 3 m2 |u'| |u''| + m1 |u'''|` bound each
/// joint by them. Unlike the limits of [`parameter_limits`], which hold for any profile within
/// them, this holds for the one profile: its largest speed and its largest acceleration need
/// not come together, nor where the path bends most.
fn keeps_joint_limits(
    profile: &Profile,
    bounds: &Bounds,
    mut covering: impl FnMut(f64, f64, &mut dyn FnMut(&Fit) -> bool) -> bool,
) -> bool {
    let mut ok = true;
    let over = |x: f64, limit: f64| x > limit * (1.0 + CHECK_SLACK);
    profile.phases(|t, p0, v0, a0, jk| {
        if !ok {
            return;
        }
        let v_at = |tau: f64| v0 + a0 * tau + 0.5 * jk * tau * tau;
        let p_at = |tau: f64| p0 + v0 * tau + 0.5 * a0 * tau * tau + jk * tau * tau * tau / 6.0;
        let h = t / CHECK_SUBINTERVALS as f64;
        for s in 0..CHECK_SUBINTERVALS {
            let (t0, t1) = (s as f64 * h, (s + 1) as f64 * h);
            let acc = (a0 + jk * t0).abs().max((a0 + jk * t1).abs());
            let (va, vb) = (v_at(t0), v_at(t1));
            let (mut vlo, mut vhi) = (va.min(vb), va.max(vb));
            if jk != 0.0 {
                let vertex = -a0 / jk;
                if vertex > t0 && vertex < t1 {
                    vlo = vlo.min(v_at(vertex));
                    vhi = vhi.max(v_at(vertex));
                }
            }
            let vel = vlo.abs().max(vhi.abs());
            let (pa, pb) = if vlo >= 0.0 || vhi <= 0.0 {
                let (pa, pb) = (p_at(t0), p_at(t1));
                (pa.min(pb), pa.max(pb))
            } else {
                (f64::NEG_INFINITY, f64::INFINITY)
            };
            let jerk = jk.abs();
            ok = covering(pa, pb, &mut |fit: &Fit| {
                (0..bounds.n).all(|j| {
                    let (m1, m2, m3) = (fit.m1[j], fit.m2[j], fit.m3[j]);
                    !(over(m1 * vel, bounds.velocity[j])
                        || over(m2 * vel * vel + m1 * acc, bounds.acceleration[j])
                        || over(
                            m3 * vel * vel * vel + 3.0 * m2 * vel * acc + m1 * jerk,
                            bounds.jerk[j],
                        ))
                })
            });
            if !ok {
                return;
            }
        }
    });
    ok
}

/// The piece whose time span holds `tau`, given the pieces' start times followed by the end of
/// the last (`t0`; before the first piece the first, past the end the last), searched from
/// `cursor` (the previous cycle's piece, so a cycle steps at most a few pieces) and left there.
fn locate(cursor: &mut usize, t0: &[f64], tau: f64) -> usize {
    let count = t0.len().saturating_sub(1);
    if *cursor >= count {
        *cursor = 0;
    }
    while *cursor + 1 < count && tau >= t0[*cursor + 1] {
        *cursor += 1;
    }
    while *cursor > 0 && tau < t0[*cursor] {
        *cursor -= 1;
    }
    *cursor
}

/// Relative margin kept by the corner speeds against the closed-form distances (ruckig's
/// profiles are checked exactly afterwards; the margin only avoids needless fallbacks).
const SPEED_MARGIN: f64 = 1e-6;

/// Segments timed one after another, each by a state-to-state profile on its own parameter from
/// 0 to its length within its own limits `(V, A, J)`, joined at speed with zero parameter
/// acceleration: the free-arm path's lines between corner blends ([`FreePath`]) and the chair
/// path's intervals of the chair angle ([`ChairPath`]). Segment `k` runs from join `k` to join
/// `k + 1` (`0..=m` for `m` segments); a join at speed 0 is a rest. [`feasible_speeds`] and
/// [`time_joined`] choose the speeds and the profiles for both.
trait Joined {
    /// Number of segments.
    fn segment_count(&self) -> usize;
    /// Parameter length of segment `k`.
    fn length(&self, k: usize) -> f64;
    /// Parameter limits of segment `k`.
    fn limits(&self, k: usize) -> (f64, f64, f64);
    /// Parameter speed at join `k`.
    fn speed(&self, k: usize) -> f64;
    /// Lowers the speed at join `k` (never raises it).
    fn set_speed(&mut self, k: usize, c: f64);
    /// Brings join `k` to rest; whether it was moving.
    fn rest(&mut self, k: usize) -> bool;
    /// How far segment `k`'s profile may run before 0 and past its length while staying where
    /// its limits hold.
    fn room(&self, k: usize) -> (f64, f64);
    /// Storage of segment `k`'s profile.
    fn profile(&mut self, k: usize) -> &mut Profile;
}

/// Whether segment `k` can change from its start speed to its end speed within its length.
fn fits<C: Joined>(c: &C, k: usize) -> bool {
    let (_, a, j) = c.limits(k);
    velocity_change_distance(c.speed(k), c.speed(k + 1), a, j) <= c.length(k) * (1.0 - SPEED_MARGIN)
}

/// Lowers join speeds until every segment can change from its start speed to its end speed
/// within its length ([`velocity_change_distance`]), lowering the higher of the two (the
/// distance grows with it) to the highest speed the segment reaches from the lower one
/// (bisection). Sweeps alternate forward (speeds lowered by what can be reached accelerating
/// from the join before) and backward (by what can be braked from before the join after), so
/// a slow segment's speed reaches every join it constrains within two sweeps; joins still in
/// conflict after a bounded number of sweeps rest (speed 0), which can only help.
fn feasible_speeds<C: Joined>(c: &mut C) {
    let m = c.segment_count();
    for sweep in 0..16 {
        let mut changed = false;
        for i in 0..m {
            let k = if sweep % 2 == 0 { i } else { m - 1 - i };
            if fits(c, k) {
                continue;
            }
            changed = true;
            let (lo, hi) = if c.speed(k) <= c.speed(k + 1) {
                (k, k + 1)
            } else {
                (k + 1, k)
            };
            let (vmax, a, j) = c.limits(k);
            let (v0, len) = (c.speed(lo), c.length(k) * (1.0 - 2.0 * SPEED_MARGIN));
            // bisect the highest speed reachable from v0 within the segment
            let (mut ok, mut bad) = (v0, c.speed(hi).min(vmax));
            for _ in 0..60 {
                let mid = 0.5 * (ok + bad);
                if velocity_change_distance(v0, mid, a, j) <= len {
                    ok = mid;
                } else {
                    bad = mid;
                }
            }
            c.set_speed(hi, ok);
        }
        if !changed {
            return;
        }
    }
    while let Some(k) = (0..m).find(|&k| !fits(c, k)) {
        c.rest(k);
        c.rest(k + 1);
    }
}

/// Times every segment from its start speed to its end speed; the first segment whose profile
/// would leave the part of its parameter where its limits hold (position outside
/// `[-room.0, length + room.1]`, checked exactly with [`Profile::extrema`]), if any.
fn segment_profiles<C: Joined>(c: &mut C, gen: &mut Generator) -> Result<Option<usize>, PathError> {
    for k in 0..c.segment_count() {
        let (len, lim, room) = (c.length(k), c.limits(k), c.room(k));
        let ends = (c.speed(k), c.speed(k + 1));
        let profile = c.profile(k);
        match gen.state_to_state(len, ends, lim, profile) {
            Ok(_) => {
                let (lo, hi) = profile.extrema();
                let slack = 1e-12 * len.max(1.0);
                if lo < -room.0 - slack || hi > len + room.1 + slack {
                    return Ok(Some(k));
                }
            }
            Err(e) if ends == (0.0, 0.0) => return Err(e.into()),
            Err(_) => return Ok(Some(k)),
        }
    }
    Ok(None)
}

/// Join speeds every segment can reach ([`feasible_speeds`]), then the segments' profiles; a
/// segment ruckig cannot time inside its room brings its joins to rest and the speeds are
/// chosen again (each round rests at least one more join, and all at rest always works).
fn time_joined<C: Joined>(c: &mut C, gen: &mut Generator) -> Result<(), PathError> {
    loop {
        feasible_speeds(c);
        match segment_profiles(c, gen)? {
            None => return Ok(()),
            Some(k) => {
                let rested = c.rest(k) | c.rest(k + 1);
                if !rested {
                    return Err(PathError::Profile(ProfileError(
                        "a rest-to-rest segment left its room",
                    )));
                }
            }
        }
    }
}

/// The timed free-arm path of one step.
pub struct FreePath {
    n: usize,
    pts: Vec<Row>,
    verts: Vec<Row>,
    dirs: Vec<Row>,
    lens: Vec<f64>,
    /// Arc-length limits of each segment.
    lims: Vec<(f64, f64, f64)>,
    /// Half-length of the blend at each vertex (0 at the ends and where the arm rests).
    half: Vec<f64>,
    /// Parameter speed through the blend at each vertex (0: rest at the vertex).
    speed: Vec<f64>,
    /// Parameter limits of the blend at each vertex.
    blend_lims: Vec<(f64, f64, f64)>,
    /// The line profile of each segment.
    profiles: Vec<Profile>,
    pieces: Vec<FreePiece>,
    /// Start time of each piece, then the end of the last.
    t0: Vec<f64>,
    piece: usize,
    total: f64,
    stop: Stop,
    stop_profile: Profile,
    carry: bool,
    carried: f64,
    /// Largest distance from the rows' polyline the construction allows (rad).
    deviation: f64,
}

impl std::fmt::Debug for FreePath {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("FreePath")
            .field("segments", &self.lens.len())
            .field("blends", &self.blends())
            .field("duration", &self.total)
            .finish_non_exhaustive()
    }
}

impl Default for FreePath {
    fn default() -> Self {
        Self::new()
    }
}

impl FreePath {
    /// Storage for the longest path a plan can carry (allocated here, once).
    pub fn new() -> Self {
        let cap = MAX_PLAN_POINTS + 1;
        FreePath {
            n: 0,
            pts: Vec::with_capacity(cap),
            verts: Vec::with_capacity(cap),
            dirs: Vec::with_capacity(cap),
            lens: Vec::with_capacity(cap),
            lims: Vec::with_capacity(cap),
            half: Vec::with_capacity(cap + 1),
            speed: Vec::with_capacity(cap + 1),
            blend_lims: Vec::with_capacity(cap + 1),
            profiles: vec![Profile::default(); cap],
            pieces: Vec::with_capacity(2 * cap),
            t0: Vec::with_capacity(2 * cap + 1),
            piece: 0,
            total: 0.0,
            stop: Stop::None,
            stop_profile: Profile::default(),
            carry: false,
            carried: 0.0,
            deviation: 0.0,
        }
    }

    /// Parameterises the path `start`, then `rows` (planned joints first in each row), keeping
    /// it within `tolerance` of the rows' polyline: the start's own distance from the first row,
    /// then half of what is left for the simplification into chords and half for the corner
    /// blends (module docs, `docs/EXECUTOR.md`). With `carry`, column `n` of `start` and of the
    /// rows (the chair angle) is interpolated along ([`Self::carried`]) and every corner is
    /// passed at rest. Returns the duration. Allocation-free.
    pub fn prepare(
        &mut self,
        start: &Row,
        rows: &[[f64; PLAN_ROW_LEN]],
        bounds: &Bounds,
        tolerance: f64,
        gen: &mut Generator,
        carry: bool,
    ) -> Result<f64, PathError> {
        let n = bounds.n;
        self.n = n;
        self.pts.clear();
        self.pts.push(*start);
        // a chair step's angle rides along in the spare column (when `start[n]` holds it)
        self.carry = carry && n < MAX_PLANNED_JOINTS;
        if self.carry {
            self.pts.extend(rows.iter().map(|r| row_with_chair(r, n)));
        } else {
            self.pts.extend(rows.iter().map(|r| row_of(r, n)));
        }
        self.carried = start[n.min(MAX_PLANNED_JOINTS - 1)];
        // the polyline (start, rows[1..]) is within |start - rows[0]| of the rows' polyline
        // (pointwise, between points at the same fraction of each first segment); what is left
        // of the tube, less a rounding margin, is split between the chords and the blends
        let offset = rows.first().map_or(0.0, |r| dist(start, &row_of(r, n), n));
        let budget = (tolerance * (1.0 - 1e-6) - offset).max(0.0);
        let eps = 0.5 * budget;
        let blend_dev = if self.carry { 0.0 } else { budget - eps };
        self.simplify(eps);
        self.segments_from_vertices(bounds);
        let m = self.lens.len();
        self.blend_corners(bounds, blend_dev);
        feasible_speeds(self);
        self.keep_blends_that_pay(gen);
        // corner speeds that every line can join, then the line profiles, each on its chord
        time_joined(self, gen)?;
        self.pieces.clear();
        self.t0.clear();
        let mut t = 0.0;
        for k in 0..m {
            if k > 0 && self.speed[k] > 0.0 {
                self.pieces.push(FreePiece::Blend(k));
                self.t0.push(t);
                t += 2.0 * self.half[k] / self.speed[k];
            }
            self.pieces.push(FreePiece::Line(k));
            self.t0.push(t);
            t += self.profiles[k].duration();
        }
        self.t0.push(t);
        let blended = (1..m)
            .map(|k| self.half[k] * self.corner_turn(k))
            .fold(0.0, f64::max);
        self.deviation = offset + eps.min(budget) + BLEND_DEVIATION * blended;
        self.piece = 0;
        self.total = t;
        self.stop = Stop::None;
        Ok(self.total)
    }

    /// Greedy simplification of `pts` into `verts`: from an anchor, the farthest end whose chord
    /// keeps every row between within `eps`.
    fn simplify(&mut self, eps: f64) {
        let n = self.n;
        self.verts.clear();
        self.verts.push(self.pts[0]);
        let last = self.pts.len() - 1;
        let mut a = 0;
        while a < last {
            // gallop then bisect for the farthest end whose chord keeps every row between
            // within eps (each accepted chord is checked, so the result is valid even where
            // validity is not monotonic in the end index)
            let valid = |e: usize| {
                (a + 1..e)
                    .all(|k| dist_to_segment(&self.pts[k], &self.pts[a], &self.pts[e], n) <= eps)
            };
            let mut good = a + 1;
            let mut step = 1;
            let mut bad = None;
            while good < last {
                let e = (good + step).min(last);
                if valid(e) {
                    good = e;
                    step *= 2;
                } else {
                    bad = Some(e);
                    break;
                }
            }
            if let Some(mut hi) = bad {
                while hi - good > 1 {
                    let mid = (good + hi) / 2;
                    if valid(mid) {
                        good = mid;
                    } else {
                        hi = mid;
                    }
                }
            }
            self.verts.push(self.pts[good]);
            a = good;
        }
    }

    /// Directions, lengths and arc-length limits of the chords between the vertices (a
    /// zero-length chord is dropped); `verts` keeps one vertex per segment start and the end.
    fn segments_from_vertices(&mut self, bounds: &Bounds) {
        let n = self.n;
        self.dirs.clear();
        self.lens.clear();
        self.lims.clear();
        let mut k = 0;
        for w in 1..self.verts.len() {
            let (p, q) = (self.verts[w - 1], self.verts[w]);
            let len = dist(&p, &q, n);
            if len <= 1e-12 {
                continue;
            }
            let mut u = [0.0; MAX_PLANNED_JOINTS];
            let (mut v, mut acc, mut jerk) = (f64::INFINITY, f64::INFINITY, f64::INFINITY);
            for j in 0..n {
                u[j] = (q[j] - p[j]) / len;
                let c = u[j].abs();
                if c > 0.0 {
                    v = v.min(bounds.velocity[j] / c);
                    acc = acc.min(bounds.acceleration[j] / c);
                    jerk = jerk.min(bounds.jerk[j] / c);
                }
            }
            // a segment keeps its own start vertex (a dropped zero-length one is skipped)
            self.verts[k] = p;
            self.dirs.push(u);
            self.lens.push(len);
            self.lims.push((v, acc, jerk));
            k += 1;
        }
        let end = *self.verts.last().unwrap_or(&self.pts[0]);
        self.verts.truncate(k);
        self.verts.push(end);
    }

    /// `|u_k - u_{k-1}|` at interior vertex `k`.
    fn corner_turn(&self, k: usize) -> f64 {
        dist(&self.dirs[k - 1], &self.dirs[k], self.n)
    }

    /// The blend at each interior vertex: half-length `d` so that it stays within `blend_dev`
    /// of its two segments and takes at most half of each, its parameter limits, and its
    /// speed, the largest the limits allow from which a stop on the blend's parameter ends
    /// within `d` past the blend (so on the next chord, before its far vertex).
    fn blend_corners(&mut self, bounds: &Bounds, blend_dev: f64) {
        let n = self.n;
        let m = self.lens.len();
        self.half.clear();
        self.speed.clear();
        self.blend_lims.clear();
        for k in 0..=m {
            self.half.push(0.0);
            self.speed.push(0.0);
            self.blend_lims.push((0.0, 0.0, 0.0));
            if k == 0 || k == m || blend_dev <= 0.0 {
                continue;
            }
            let turn = self.corner_turn(k);
            let d = if turn > 0.0 {
                (blend_dev / (BLEND_DEVIATION * turn))
                    .min(0.5 * self.lens[k - 1])
                    .min(0.5 * self.lens[k])
            } else {
                0.5 * self.lens[k - 1].min(self.lens[k])
            };
            if d <= 1e-9 {
                continue;
            }
            let (u1, u2) = (&self.dirs[k - 1], &self.dirs[k]);
            let (mut m1, mut m2, mut m3) = ([0.0; MAX_PLANNED_JOINTS], row0(), row0());
            for j in 0..n {
                let turn_j = (u2[j] - u1[j]).abs();
                m1[j] = u1[j].abs().max(u2[j].abs());
                m2[j] = turn_j * SMOOTHSTEP_D1 / (2.0 * d);
                m3[j] = turn_j * SMOOTHSTEP_D2 / (4.0 * d * d);
            }
            let lim = parameter_limits(&m1, &m2, &m3, bounds);
            let (v, a, jerk) = lim;
            if !(v > 0.0 && a > 0.0 && jerk > 0.0) {
                continue;
            }
            let c = v.min(stop_speed(d, a, jerk)) * (1.0 - SPEED_MARGIN);
            self.half[k] = d;
            self.speed[k] = c;
            self.blend_lims[k] = lim;
        }
    }

    /// Time of line `k` from speed `v0` to `v1` over `len` (infinite when no monotone profile
    /// fits), on the scratch profile.
    fn line_time(&mut self, gen: &mut Generator, k: usize, len: f64, v0: f64, v1: f64) -> f64 {
        let (_, a, j) = self.lims[k];
        if velocity_change_distance(v0, v1, a, j) > len * (1.0 - SPEED_MARGIN) {
            return f64::INFINITY;
        }
        gen.state_to_state(len, (v0, v1), self.lims[k], &mut self.stop_profile)
            .map_or(f64::INFINITY, |t| t)
    }

    /// A blend turns the arm at its (low) speed over its whole length, while a rest turns it
    /// in no time: from the first corner on, each blend is kept only if passing it (the two
    /// lines into and out of it plus the blend) is faster than resting there with the two lines
    /// extended to the vertex, the neighbours' speeds as they stand. Sharp corners in a narrow
    /// tube are passed at rest this way, gentle ones in a blend.
    fn keep_blends_that_pay(&mut self, gen: &mut Generator) {
        for k in 1..self.lens.len() {
            let c = self.speed[k];
            if c <= 0.0 {
                continue;
            }
            let (before, after) = (self.line_len(k - 1), self.line_len(k));
            let (c0, c1) = (self.speed[k - 1], self.speed[k + 1]);
            let d = self.half[k];
            let blend = self.line_time(gen, k - 1, before, c0, c)
                + 2.0 * d / c
                + self.line_time(gen, k, after, c, c1);
            let rest = self.line_time(gen, k - 1, before + d, c0, 0.0)
                + self.line_time(gen, k, after + d, 0.0, c1);
            if rest <= blend {
                self.rest_corner(k);
            }
        }
    }

    /// Length of line `k` between its blends.
    fn line_len(&self, k: usize) -> f64 {
        (self.lens[k] - self.half[k] - self.half[k + 1]).max(0.0)
    }

    /// Brings vertex `k` to rest (no blend); whether it was moving.
    fn rest_corner(&mut self, k: usize) -> bool {
        let moving = self.speed[k] > 0.0;
        self.speed[k] = 0.0;
        self.half[k] = 0.0;
        moving
    }

    /// Duration of the prepared path (s).
    pub fn duration(&self) -> f64 {
        self.total
    }

    /// Number of straight segments.
    pub fn segments(&self) -> usize {
        self.lens.len()
    }

    /// Number of corners passed in a blend (the others are passed at rest).
    pub fn blends(&self) -> usize {
        self.speed.iter().filter(|&&c| c > 0.0).count()
    }

    /// Bound on the distance of the executed joints from the rows' polyline (rad), from the
    /// construction: the start's offset, the simplification's tolerance and the largest blend's
    /// deviation.
    pub fn deviation(&self) -> f64 {
        self.deviation
    }

    /// The piece at step time `tau` and its parameter state.
    fn sample_at(&mut self, tau: f64) -> (usize, Sample) {
        let i = locate(&mut self.piece, &self.t0, tau);
        let t = tau - self.t0[i];
        let s = match self.pieces[i] {
            FreePiece::Line(k) => self.profiles[k].at(t),
            FreePiece::Blend(k) => {
                let c = self.speed[k];
                Sample {
                    p: (c * t).clamp(0.0, 2.0 * self.half[k]),
                    v: c,
                    a: 0.0,
                    j: 0.0,
                }
            }
        };
        (i, s)
    }

    /// Writes the joints at parameter state `s` of piece `piece`. A parameter past a piece's
    /// end (a stop running on) continues along the chord it ends on.
    fn write(&mut self, piece: usize, s: Sample, q: &mut Row, v: &mut Row, a: &mut Row) {
        let n = self.n;
        match self.pieces[piece] {
            FreePiece::Line(k) => {
                let along = self.half[k] + s.p;
                if self.carry {
                    let (c0, c1) = (self.verts[k][n], self.verts[k + 1][n]);
                    self.carried = c0 + (c1 - c0) * (along / self.lens[k]).clamp(0.0, 1.0);
                }
                let (p, u) = (&self.verts[k], &self.dirs[k]);
                for j in 0..n {
                    q[j] = p[j] + u[j] * along;
                    v[j] = u[j] * s.v;
                    a[j] = u[j] * s.a;
                }
            }
            FreePiece::Blend(k) => {
                let d = self.half[k];
                let (p, u1, u2) = (&self.verts[k], &self.dirs[k - 1], &self.dirs[k]);
                if s.p <= 2.0 * d {
                    let (w, dw, iw) = smoothstep(s.p / (2.0 * d));
                    for j in 0..n {
                        let turn = u2[j] - u1[j];
                        q[j] = p[j] + (s.p - d) * u1[j] + turn * 2.0 * d * iw;
                        let q_u = u1[j] + turn * w;
                        let q_uu = turn * dw / (2.0 * d);
                        v[j] = q_u * s.v;
                        a[j] = q_uu * s.v * s.v + q_u * s.a;
                    }
                } else {
                    for j in 0..n {
                        q[j] = p[j] + (s.p - d) * u2[j];
                        v[j] = u2[j] * s.v;
                        a[j] = u2[j] * s.a;
                    }
                }
            }
        }
    }

    /// The chair angle carried along the last evaluated point (see [`Self::prepare`]).
    pub fn carried(&self) -> f64 {
        self.carried
    }

    /// The setpoint at time `tau` since the step started (or since the stop began); returns
    /// whether the motion (or the stop) is over.
    pub fn eval(&mut self, tau: f64, q: &mut Row, v: &mut Row, a: &mut Row) -> bool {
        if self.lens.is_empty() {
            q[..self.n].copy_from_slice(&self.verts[0][..self.n]);
            v[..self.n].fill(0.0);
            a[..self.n].fill(0.0);
            return true;
        }
        match self.stop {
            Stop::Along { piece, t_start } if tau >= t_start => {
                let t = tau - t_start;
                let s = self.stop_profile.at(t);
                self.write(piece, s, q, v, a);
                return t >= self.stop_profile.duration();
            }
            Stop::Until { t_end } if tau >= t_end => {
                let (piece, s) = self.sample_at(t_end);
                self.write(piece, s, q, v, a);
                return true;
            }
            _ => {}
        }
        if tau >= self.total {
            let last = self.pieces.len() - 1;
            let FreePiece::Line(k) = self.pieces[last] else {
                unreachable!("a free path ends on a line")
            };
            let end = Sample {
                p: self.line_len(k),
                ..Sample::default()
            };
            self.write(last, end, q, v, a);
            return true;
        }
        let (piece, s) = self.sample_at(tau);
        self.write(piece, s, q, v, a);
        false
    }

    /// Starts a jerk-limited stop from the state at `tau`, on the parameter of the current
    /// piece. On a line, the time-optimal stop is taken if it ends on the line's chord (before
    /// the vertex it heads for); otherwise the plan is followed to the line's end and the stop
    /// runs on the blend there (at rest: nothing more to do). On a blend, the stop on its
    /// parameter ends within the blend's half-length past it, on the next chord (the blend's
    /// speed was chosen so).
    pub fn begin_stop(&mut self, tau: f64, gen: &mut Generator) -> Result<(), PathError> {
        if self.lens.is_empty() || self.stop != Stop::None || tau >= self.total {
            return Ok(());
        }
        let (piece, s) = self.sample_at(tau);
        match self.pieces[piece] {
            FreePiece::Blend(k) => {
                gen.stop(s.p, s.v, s.a, self.blend_lims[k], &mut self.stop_profile)?;
                self.stop = Stop::Along {
                    piece,
                    t_start: tau,
                };
            }
            FreePiece::Line(k) => {
                gen.stop(s.p, s.v, s.a, self.lims[k], &mut self.stop_profile)?;
                let (lo, hi) = self.stop_profile.extrema();
                let slack = 1e-12 * self.lens[k].max(1.0);
                if lo >= -self.half[k] - slack && hi <= self.line_len(k) + self.half[k + 1] + slack
                {
                    self.stop = Stop::Along {
                        piece,
                        t_start: tau,
                    };
                } else if self.speed[k + 1] > 0.0 {
                    let c = self.speed[k + 1];
                    gen.stop(0.0, c, 0.0, self.blend_lims[k + 1], &mut self.stop_profile)?;
                    self.stop = Stop::Along {
                        piece: piece + 1,
                        t_start: self.t0[piece + 1],
                    };
                } else {
                    self.stop = Stop::Until {
                        t_end: self.t0[piece + 1],
                    };
                }
            }
        }
        Ok(())
    }
}

/// The lines of a free-arm path between their corner blends (a blend's half-length on either
/// side is still on the line's chord).
impl Joined for FreePath {
    fn segment_count(&self) -> usize {
        self.lens.len()
    }
    fn length(&self, k: usize) -> f64 {
        self.line_len(k)
    }
    fn limits(&self, k: usize) -> (f64, f64, f64) {
        self.lims[k]
    }
    fn speed(&self, k: usize) -> f64 {
        self.speed[k]
    }
    fn set_speed(&mut self, k: usize, c: f64) {
        self.speed[k] = c;
    }
    fn rest(&mut self, k: usize) -> bool {
        self.rest_corner(k)
    }
    fn room(&self, k: usize) -> (f64, f64) {
        (self.half[k], self.half[k + 1])
    }
    fn profile(&mut self, k: usize) -> &mut Profile {
        &mut self.profiles[k]
    }
}

fn row0() -> Row {
    [0.0; MAX_PLANNED_JOINTS]
}

/// One piece of a chair step: a not-a-knot cubic spline through knots `k0..=k1`. The arms rest at
/// its ends: where one spline hands over to the next, the joints' slopes in the chair angle
/// change.
#[derive(Clone, Copy, Debug, Default)]
struct Piece {
    k0: usize,
    k1: usize,
    /// Index in `ChairPath::m` of knot `k0`'s second derivatives.
    m0: usize,
}

/// Shortest stretch of the parameter (rad) a segment of a spline piece is timed over: runs of
/// knot intervals shorter than this barely change speed (each starts and ends at zero
/// acceleration), so they are not tried (preparation time: each run length tried is one
/// profile per segment).
const MIN_SEGMENT_LENGTH: f64 = 0.03;

/// Tries per segment of [`ChairPath::boost`]: the whole raise, then bisection on its share
/// (each try one profile and one check, one unit of preparation).
const BOOST_STEPS: usize = 8;

/// One timed segment of a chair step: a stretch of one knot interval of the chair angle, with
/// the chair-angle limits of its own derivative bounds.
#[derive(Clone, Copy, Debug, Default)]
struct Segment {
    /// Chair angle (from the step's first row, in the direction of motion) where it starts.
    u0: f64,
    /// Its length in the chair angle.
    len: f64,
    /// The piece (spline) it lies on.
    piece: usize,
    /// Chair-angle limits `(V, A, J)` that keep every joint within its limits on it, for any
    /// profile within them.
    lim: (f64, f64, f64),
    /// The limits its planned profile was computed with: `lim`, or a higher acceleration and
    /// jerk with which that one profile keeps every joint within its limits
    /// ([`ChairPath::boost`]).
    plan: (f64, f64, f64),
    /// Its knot intervals, `i0..i1`.
    i0: usize,
    i1: usize,
}

/// A stop begun at a join of a chair step at the join's speed: its limits (the smallest of
/// those of every segment it may reach) and how far past the join it may run.
#[derive(Clone, Copy, Debug, Default)]
struct JoinStop {
    lim: (f64, f64, f64),
    reach: f64,
}

/// Per-joint bounds of one fitted piece: `|q_u|`, `|q_uu|`, `|q_uuu|`, and the bound on its
/// distance from the rows' polyline.
struct Fit {
    m1: Row,
    m2: Row,
    m3: Row,
    deviation: f64,
}

impl Fit {
    fn new() -> Self {
        Fit {
            m1: row0(),
            m2: row0(),
            m3: row0(),
            deviation: 0.0,
        }
    }
}

/// Raises `fit`'s derivative bounds to those of the cubic on one knot interval (width `h`,
/// values `yi`, `yj`, second derivatives `mi`, `mj`).
/// Exact: `q_uuu` is constant, `q_uu = (1 - B) mi + B mj` linear, and `q_u` quadratic with its
/// extremum where `q_uu = 0`.
fn cubic_bounds(h: f64, (yi, yj): (&Row, &Row), (mi, mj): (&Row, &Row), n: usize, fit: &mut Fit) {
    for j in 0..n {
        let (mi, mj) = (mi[j], mj[j]);
        let slope = (yj[j] - yi[j]) / h;
        // q_u(B) = s + h/6 (-(3(1-B)^2 - 1) mi + (3B^2 - 1) mj)
        let d1 = |b: f64| {
            let a = 1.0 - b;
            slope + h / 6.0 * (-(3.0 * a * a - 1.0) * mi + (3.0 * b * b - 1.0) * mj)
        };
        let mut peak = d1(0.0).abs().max(d1(1.0).abs());
        if (mi - mj).abs() > 0.0 {
            let b = mi / (mi - mj);
            if (0.0..=1.0).contains(&b) {
                peak = peak.max(d1(b).abs());
            }
        }
        fit.m1[j] = fit.m1[j].max(peak);
        // q_uu = (1 - B) mi + B mj: largest at an end
        fit.m2[j] = fit.m2[j].max(mi.abs()).max(mj.abs());
        fit.m3[j] = fit.m3[j].max((mj - mi).abs() / h);
    }
}

/// The timed closed-chain path of one chair step.
pub struct ChairPath {
    n: usize,
    u: Vec<f64>,
    y: Vec<Row>,
    m: Vec<Row>,
    cp: Vec<f64>,
    pieces: Vec<Piece>,
    segs: Vec<Segment>,
    /// The finest segments of the piece being timed (scratch).
    atoms: Vec<Segment>,
    /// Chair-angle speed at each join (the start of each segment, then the end): 0 at the ends
    /// of the pieces.
    speed: Vec<f64>,
    /// A stop begun at each join.
    join_stops: Vec<JoinStop>,
    /// The profile of each segment.
    profiles: Vec<Profile>,
    /// A profile tried for a segment ([`ChairPath::boost`]).
    trial: Profile,
    /// Start time of each segment, then the end of the last.
    t0: Vec<f64>,
    dir: f64,
    theta0: f64,
    total: f64,
    stop_profile: Profile,
    stop: Stop,
    seg: usize,
    interval: usize,
    /// Largest distance of the spline from the rows' polyline, bounded at preparation.
    deviation: f64,
    /// Where a preparation spread over cycles stands ([`ChairPath::prepare_some`]).
    prep: Prep,
    /// The tube of the preparation under way.
    tube: f64,
    /// The joint limits given to [`ChairPath::begin`] (a stop is checked against them).
    bounds: Bounds,
}

/// Where a chair path's preparation stands between two calls of [`ChairPath::prepare_some`].
/// Each state but `Idle` and `Piece` is one unit of work: one spline fit, the derivative
/// bounds of one piece's knot intervals, or one timing of a piece's segments.
///
/// Timing a piece (`Atoms` to `Final`): each knot interval (an "atom") gets the limits of its
/// own exact derivative bounds; runs of `g` atoms are joined into one segment with the smallest
/// of their limits, for a few `g` from 1 to all of them (the whole piece rest to rest, the
/// former method), and the fastest is kept. Short segments follow the limits closely but change
/// speed slowly (each starts and ends at zero chair-angle acceleration), long ones the other way
/// round.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Prep {
    /// Nothing under way (not begun, finished or failed).
    Idle,
    /// The next piece starts at knot `a`.
    Piece { a: usize },
    /// From knot `a` (second derivatives stored from `off`), the run to `good` is valid; the
    /// next try is `step` knots further.
    Gallop {
        a: usize,
        off: usize,
        good: usize,
        step: usize,
    },
    /// The run to `good` is valid, the run to `hi` is not.
    Bisect {
        a: usize,
        off: usize,
        good: usize,
        hi: usize,
    },
    /// The run from `a` to `good` is the piece: refit it (a failed try overwrote its storage).
    Accept { a: usize, off: usize, good: usize },
    /// The last piece (ending at knot `next`) needs its knot intervals' limits.
    Atoms { next: usize },
    /// The last piece timed whole, rest to rest.
    Whole { next: usize, s0: usize },
    /// The last piece timed as runs of `g` atoms (`best` the fastest run length so far, its
    /// time `best_t`, `worse` tries in a row no faster).
    Group {
        next: usize,
        s0: usize,
        g: usize,
        best: usize,
        best_t: f64,
        worse: u32,
    },
    /// The last piece timed for good as runs of `best` atoms.
    Final { next: usize, s0: usize, best: usize },
    /// Segment `k` of the last piece timed again with a higher acceleration and jerk
    /// ([`ChairPath::boost`]), one try per unit: `ok` the highest share of the raise tried
    /// whose profile kept every joint within its limits, `bad` the lowest that did not, `step`
    /// tries made.
    Boost {
        next: usize,
        k: usize,
        ok: f64,
        bad: f64,
        step: usize,
    },
}

impl Prep {
    /// Boosting segment `k` of the last piece, or, past its last segment (`count`), the next
    /// piece.
    fn boost(next: usize, k: usize, count: usize) -> Prep {
        if k < count {
            Prep::Boost {
                next,
                k,
                ok: 0.0,
                bad: 1.0,
                step: 0,
            }
        } else {
            Prep::Piece { a: next }
        }
    }

    /// Bisecting between the valid run to `good` and the invalid one to `hi`, or, once they
    /// are neighbours, accepting the run to `good`.
    fn bisect(a: usize, off: usize, good: usize, hi: usize) -> Prep {
        if hi - good <= 1 {
            Prep::Accept { a, off, good }
        } else {
            Prep::Bisect { a, off, good, hi }
        }
    }

    /// Timing runs of `g` of the piece's `count` atoms next, or, once `g` reaches them all or
    /// two run lengths in a row were no faster than `best` (length, time), timing the best for
    /// good: the time is about unimodal in the run length (short runs cannot change speed,
    /// long ones take the worst limits of many intervals).
    fn group(
        next: usize,
        s0: usize,
        g: usize,
        count: usize,
        (best, best_t): (usize, f64),
        worse: u32,
    ) -> Prep {
        if g < count && worse < 2 {
            Prep::Group {
                next,
                s0,
                g,
                best,
                best_t,
                worse,
            }
        } else {
            Prep::Final { next, s0, best }
        }
    }
}

impl std::fmt::Debug for ChairPath {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ChairPath")
            .field("knots", &self.u.len())
            .field("pieces", &self.pieces.len())
            .field("segments", &self.segs.len())
            .field("duration", &self.total)
            .finish_non_exhaustive()
    }
}

impl Default for ChairPath {
    fn default() -> Self {
        Self::new()
    }
}

/// Spline value and first two derivatives of every joint at one point (the third is bounded
/// at preparation; the command carries positions, velocities and accelerations).
struct SplineAt {
    q: Row,
    d1: Row,
    d2: Row,
}

/// The segments of one piece of a chair step, joined at speed (the piece's ends at rest).
struct PieceTiming<'a> {
    segs: &'a [Segment],
    speed: &'a mut [f64],
    profiles: &'a mut [Profile],
}

impl Joined for PieceTiming<'_> {
    fn segment_count(&self) -> usize {
        self.segs.len()
    }
    fn length(&self, k: usize) -> f64 {
        self.segs[k].len
    }
    fn limits(&self, k: usize) -> (f64, f64, f64) {
        self.segs[k].lim
    }
    fn speed(&self, k: usize) -> f64 {
        self.speed[k]
    }
    fn set_speed(&mut self, k: usize, c: f64) {
        self.speed[k] = c;
    }
    fn rest(&mut self, k: usize) -> bool {
        let moving = self.speed[k] > 0.0;
        self.speed[k] = 0.0;
        moving
    }
    /// None: the bounds behind a segment's limits hold on its own stretch only.
    fn room(&self, _k: usize) -> (f64, f64) {
        (0.0, 0.0)
    }
    fn profile(&mut self, k: usize) -> &mut Profile {
        &mut self.profiles[k]
    }
}

/// The fitted splines and segments of a chair path, borrowed apart from its profiles (so that a
/// profile being tried can be checked against them): `spline_view!(path)`.
struct SplineView<'a> {
    n: usize,
    u: &'a [f64],
    y: &'a [Row],
    m: &'a [Row],
    pieces: &'a [Piece],
    segs: &'a [Segment],
}

/// A [`SplineView`] of a [`ChairPath`], borrowing only the fields it names.
macro_rules! spline_view {
    ($path:expr) => {
        SplineView {
            n: $path.n,
            u: &$path.u,
            y: &$path.y,
            m: &$path.m,
            pieces: &$path.pieces,
            segs: &$path.segs,
        }
    };
}

impl SplineView<'_> {
    /// Calls `f` with the derivative bounds of each of segment `k`'s knot intervals that
    /// meet `[p0, p1]` (chair angle from the segment's start), one at a time (the largest of
    /// each bound over several intervals need not come from one); whether every call answered
    /// true. Only the segment's own intervals: a profile checked with these must also stay on
    /// the segment (its extrema).
    fn for_intervals(&self, k: usize, p0: f64, p1: f64, f: &mut dyn FnMut(&Fit) -> bool) -> bool {
        let sg = self.segs[k];
        let pc = self.pieces[sg.piece];
        let (ua, ub) = (sg.u0 + p0, sg.u0 + p1);
        // the knots rise: the first interval ending at or after `ua`, up to the first
        // starting after `ub`
        let first = sg.i0 + self.u[sg.i0 + 1..=sg.i1].partition_point(|&x| x < ua);
        for i in first..sg.i1 {
            if self.u[i] > ub {
                break;
            }
            let h = self.u[i + 1] - self.u[i];
            let (mi, mj) = (&self.m[pc.m0 + i - pc.k0], &self.m[pc.m0 + i + 1 - pc.k0]);
            let mut fit = Fit::new();
            cubic_bounds(h, (&self.y[i], &self.y[i + 1]), (mi, mj), self.n, &mut fit);
            if !f(&fit) {
                return false;
            }
        }
        true
    }

    /// Whether `profile`, started on segment `k`, stays on it with every joint within its
    /// limits (its extrema, then [`keeps_joint_limits`] with the bounds of the knot intervals
    /// it passes).
    fn keeps_to_segment(&self, k: usize, profile: &mut Profile, bounds: &Bounds) -> bool {
        let len = self.segs[k].len;
        let (lo, hi) = profile.extrema();
        let slack = 1e-12 * len.max(1.0);
        lo >= -slack
            && hi <= len + slack
            && keeps_joint_limits(profile, bounds, |p0, p1, within| {
                self.for_intervals(k, p0, p1, within)
            })
    }
}

fn min_limits(a: (f64, f64, f64), b: (f64, f64, f64)) -> (f64, f64, f64) {
    (a.0.min(b.0), a.1.min(b.1), a.2.min(b.2))
}

impl ChairPath {
    /// Storage for the longest path a plan can carry (allocated here, once).
    pub fn new() -> Self {
        let cap = MAX_PLAN_POINTS + 1;
        let segs = cap;
        ChairPath {
            n: 0,
            u: Vec::with_capacity(cap),
            y: Vec::with_capacity(cap),
            // each piece stores its own second derivatives: at most one extra knot per piece
            m: Vec::with_capacity(2 * cap),
            cp: Vec::with_capacity(cap),
            pieces: Vec::with_capacity(cap),
            segs: Vec::with_capacity(segs),
            atoms: Vec::with_capacity(segs),
            speed: Vec::with_capacity(segs + 1),
            join_stops: Vec::with_capacity(segs + 1),
            profiles: vec![Profile::default(); segs],
            trial: Profile::default(),
            t0: Vec::with_capacity(segs + 1),
            dir: 1.0,
            theta0: 0.0,
            total: 0.0,
            stop_profile: Profile::default(),
            stop: Stop::None,
            seg: 0,
            interval: 0,
            deviation: 0.0,
            prep: Prep::Idle,
            tube: 0.0,
            bounds: Bounds {
                n: 0,
                lower: row0(),
                upper: row0(),
                velocity: row0(),
                acceleration: row0(),
                jerk: row0(),
            },
        }
    }

    /// Parameterises the chair step whose rows are `rows` (planned joints, then the chair angle
    /// at column `bounds.n`), starting the arms at `start`; the spline may deviate from the rows'
    /// polyline by at most `tube`. Returns the duration. Allocation-free.
    ///
    /// The rows are covered greedily by as few splines as possible, each the longest
    /// run of knots from the previous one's end whose spline stays inside the joint limits and
    /// the tube (a run of two knots is a straight line, inside both whenever its ends are). The
    /// arms rest where one spline ends; in between, each knot interval is cut into
    /// segments of one or more knot intervals, each with its own chair-angle limits from its
    /// own derivative bounds, joined at speed (zero chair-angle acceleration at each join). A join's speed is
    /// at most what lets a stop begun there end inside the piece within the limits of every
    /// segment it reaches.
    pub fn prepare(
        &mut self,
        start: &Row,
        rows: &[[f64; PLAN_ROW_LEN]],
        bounds: &Bounds,
        tube: f64,
        gen: &mut Generator,
    ) -> Result<f64, PathError> {
        self.begin(start, rows, bounds, tube)?;
        match self.prepare_some(bounds, gen, u32::MAX)? {
            Some(t) => Ok(t),
            // an unbounded budget finishes (every unit advances the state)
            None => Err(PathError::NoChairMotion),
        }
    }

    /// The first part of [`ChairPath::prepare`], in time linear in the rows: takes the rows
    /// as knots. The rest follows in [`ChairPath::prepare_some`], a few units of work per call,
    /// so that a control cycle need not do it all (the fold's second chair step took up to
    /// 0.6 ms in one cycle).
    pub fn begin(
        &mut self,
        start: &Row,
        rows: &[[f64; PLAN_ROW_LEN]],
        bounds: &Bounds,
        tube: f64,
    ) -> Result<(), PathError> {
        self.prep = Prep::Idle;
        let n = bounds.n;
        self.n = n;
        let (first, last) = match (rows.first(), rows.last()) {
            (Some(f), Some(l)) => (f[n], l[n]),
            _ => return Err(PathError::NoChairMotion),
        };
        if (last - first).abs() <= 1e-9 {
            return Err(PathError::NoChairMotion);
        }
        self.dir = (last - first).signum();
        self.theta0 = first;
        self.u.clear();
        self.y.clear();
        for (r, row) in rows.iter().enumerate() {
            let u = (row[n] - first) * self.dir;
            let q = if r == 0 { *start } else { row_of(row, n) };
            match self.u.last() {
                Some(&prev) if u <= prev + 1e-9 => {
                    // a repeated angle is dropped if its joints agree with the kept row
                    let same = dist(&q, &self.y[self.y.len() - 1], n) <= 1e-6;
                    if u < prev - 1e-9 || !same {
                        return Err(PathError::NotMonotonic { row: r });
                    }
                }
                _ => {
                    self.u.push(u);
                    self.y.push(q);
                }
            }
        }
        if self.u.len() < 2 {
            return Err(PathError::NoChairMotion);
        }
        self.m.clear();
        self.pieces.clear();
        self.segs.clear();
        self.speed.clear();
        self.join_stops.clear();
        self.deviation = 0.0;
        self.tube = tube;
        self.bounds = *bounds;
        self.prep = Prep::Piece { a: 0 };
        Ok(())
    }

    /// Goes on with the preparation [`ChairPath::begin`] started, for at most `units` units of
    /// work (one spline fit, one piece's interval bounds, or one timing of a piece's segments;
    /// the fold's chair steps take about 15, the longest about 150 us in a release build).
    /// `Some(duration)` when the path is ready, `None` when more is left. `bounds` must be
    /// those given to `begin`. The result is the same as [`ChairPath::prepare`]'s, whatever
    /// the budgets. Allocation-free.
    pub fn prepare_some(
        &mut self,
        bounds: &Bounds,
        gen: &mut Generator,
        units: u32,
    ) -> Result<Option<f64>, PathError> {
        let r = self.advance_prep(bounds, gen, units);
        if !matches!(r, Ok(None)) {
            self.prep = Prep::Idle;
        }
        r
    }

    /// Whether a preparation is under way ([`ChairPath::begin`] called, not yet ready).
    pub fn preparing(&self) -> bool {
        self.prep != Prep::Idle
    }

    fn advance_prep(
        &mut self,
        bounds: &Bounds,
        gen: &mut Generator,
        mut units: u32,
    ) -> Result<Option<f64>, PathError> {
        let k = self.u.len();
        let tube = self.tube;
        loop {
            // the states that work take a unit each; the others only move on
            let works = !matches!(self.prep, Prep::Idle | Prep::Piece { .. });
            if works {
                if units == 0 {
                    return Ok(None);
                }
                units -= 1;
            }
            self.prep = match self.prep {
                Prep::Idle => return Err(PathError::NoChairMotion),
                Prep::Piece { a } if a >= k - 1 => {
                    self.finish();
                    return Ok(Some(self.total));
                }
                Prep::Piece { a } => {
                    let off = self.m.len();
                    // even the straight line between two rows not valid: no piece can be
                    // (checked as the first try of the gallop)
                    Prep::Gallop {
                        a,
                        off,
                        good: a,
                        step: 1,
                    }
                }
                Prep::Gallop { a, off, good, step } => {
                    // gallop then bisect for the farthest end whose spline is valid (each
                    // accepted end is checked, so the result is valid even where validity is
                    // not monotonic)
                    let e = (good + step).min(k - 1);
                    match self.fit(a, e, off, bounds, tube) {
                        Ok(_) if e >= k - 1 => Prep::Accept { a, off, good: e },
                        Ok(_) => Prep::Gallop {
                            a,
                            off,
                            good: e,
                            step: if good == a { 1 } else { step * 2 },
                        },
                        Err(err) if good == a => return Err(err),
                        Err(_) => Prep::bisect(a, off, good, e),
                    }
                }
                Prep::Bisect { a, off, good, hi } => {
                    let mid = (good + hi) / 2;
                    if self.fit(a, mid, off, bounds, tube).is_ok() {
                        Prep::bisect(a, off, mid, hi)
                    } else {
                        Prep::bisect(a, off, good, mid)
                    }
                }
                Prep::Accept { a, off, good } => {
                    let fit = self.fit(a, good, off, bounds, tube)?;
                    self.m.truncate(off + good - a + 1);
                    self.deviation = self.deviation.max(fit.deviation);
                    self.pieces.push(Piece {
                        k0: a,
                        k1: good,
                        m0: off,
                    });
                    Prep::Atoms { next: good }
                }
                Prep::Atoms { next } => {
                    self.piece_atoms(bounds);
                    Prep::Whole {
                        next,
                        s0: self.segs.len(),
                    }
                }
                Prep::Whole { next, s0 } => {
                    // the whole piece rest to rest first (the former method), then runs from
                    // the shortest worth timing up
                    let count = self.atoms.len();
                    let best_t = self.time_grouped(s0, count, gen)?;
                    let mean = self.atoms.iter().map(|a| a.len).sum::<f64>() / count as f64;
                    let g = ((MIN_SEGMENT_LENGTH / mean).ceil() as usize).clamp(1, count);
                    Prep::group(next, s0, g, count, (count, best_t), 0)
                }
                Prep::Group {
                    next,
                    s0,
                    g,
                    best,
                    best_t,
                    worse,
                } => {
                    let t = self.time_grouped(s0, g, gen)?;
                    let (best, worse) = if t < best_t {
                        ((g, t), 0)
                    } else {
                        ((best, best_t), worse + 1)
                    };
                    let count = self.atoms.len();
                    Prep::group(next, s0, (g * 3 / 2).max(g + 1), count, best, worse)
                }
                Prep::Final { next, s0, best } => {
                    self.time_grouped(s0, best, gen)?;
                    Prep::boost(next, s0, self.segs.len())
                }
                Prep::Boost {
                    next,
                    k,
                    ok,
                    bad,
                    step,
                } => {
                    let share = if step == 0 { 1.0 } else { 0.5 * (ok + bad) };
                    let fits = self.boost(k, share, bounds, gen);
                    let (ok, bad) = if fits { (share, bad) } else { (ok, share) };
                    if (step == 0 && fits) || step + 1 >= BOOST_STEPS {
                        Prep::boost(next, k + 1, self.segs.len())
                    } else {
                        Prep::Boost {
                            next,
                            k,
                            ok,
                            bad,
                            step: step + 1,
                        }
                    }
                }
            };
        }
    }

    /// The segments' start times and the path's duration, once every piece is timed.
    fn finish(&mut self) {
        self.t0.clear();
        let mut t = 0.0;
        for s in 0..self.segs.len() {
            self.t0.push(t);
            t += self.profiles[s].duration();
        }
        self.t0.push(t);
        self.total = t;
        self.stop = Stop::None;
        self.seg = 0;
        self.interval = 0;
    }

    /// The last piece's knot intervals ("atoms"), each with the limits of its own exact
    /// derivative bounds.
    fn piece_atoms(&mut self, bounds: &Bounds) {
        let p = self.pieces.len() - 1;
        let pc = self.pieces[p];
        self.atoms.clear();
        for i in pc.k0..pc.k1 {
            let h = self.u[i + 1] - self.u[i];
            let (mi, mj) = (&self.m[pc.m0 + i - pc.k0], &self.m[pc.m0 + i + 1 - pc.k0]);
            let mut fit = Fit::new();
            cubic_bounds(h, (&self.y[i], &self.y[i + 1]), (mi, mj), self.n, &mut fit);
            let lim = parameter_limits(&fit.m1, &fit.m2, &fit.m3, bounds);
            self.atoms.push(Segment {
                u0: self.u[i],
                len: h,
                piece: p,
                lim,
                plan: lim,
                i0: i,
                i1: i + 1,
            });
        }
    }

    /// The last piece's segments from `s0` on as runs of `g` atoms, timed; their duration.
    fn time_grouped(&mut self, s0: usize, g: usize, gen: &mut Generator) -> Result<f64, PathError> {
        self.segs.truncate(s0);
        for run in self.atoms.chunks(g) {
            let (first, last) = (run[0], run[run.len() - 1]);
            let lim = run.iter().fold(first.lim, |l, a| min_limits(l, a.lim));
            self.segs.push(Segment {
                u0: first.u0,
                len: last.u0 + last.len - first.u0,
                piece: first.piece,
                lim,
                plan: lim,
                i0: first.i0,
                i1: last.i1,
            });
        }
        self.join_speeds(s0);
        let s1 = self.segs.len();
        let mut view = PieceTiming {
            segs: &self.segs[s0..],
            speed: &mut self.speed[s0..],
            profiles: &mut self.profiles[s0..s1],
        };
        time_joined(&mut view, gen)?;
        Ok(self.profiles[s0..s1].iter().map(Profile::duration).sum())
    }

    /// One try at timing segment `k` between its join speeds with a higher acceleration and
    /// jerk than its limits `(V, A, J)`: `A` and `J` raised by `share` of the way to the limits
    /// of a straight path with the segment's slopes (`min amax/m1`, `min jmax/m1`), the speed
    /// limit kept. `(V, A, J)` hold for any profile, so they leave the terms in `u'` alone half
    /// of the acceleration and a third of the jerk at the speed `V`; a profile is fastest where
    /// it accelerates below that speed, and jerks hardest where it barely accelerates. The
    /// try is kept (the segment's profile and `plan` limits) when its profile stays on the
    /// segment with every joint within its limits ([`ChairPath::keeps_to_segment`]) and is
    /// faster; returns whether it kept the limits.
    fn boost(&mut self, k: usize, share: f64, bounds: &Bounds, gen: &mut Generator) -> bool {
        let sg = self.segs[k];
        // the target: the limits of a straight path with the segment's largest slopes
        let mut whole = Fit::new();
        spline_view!(self).for_intervals(k, f64::NEG_INFINITY, f64::INFINITY, &mut |fit| {
            for j in 0..fit.m1.len() {
                whole.m1[j] = whole.m1[j].max(fit.m1[j]);
            }
            true
        });
        let (v, a0, j0) = sg.lim;
        let (mut a1, mut j1) = (f64::INFINITY, f64::INFINITY);
        for j in 0..self.n {
            if whole.m1[j] > 0.0 {
                a1 = a1.min(bounds.acceleration[j] / whole.m1[j]);
                j1 = j1.min(bounds.jerk[j] / whole.m1[j]);
            }
        }
        // (a path that does not move the joints keeps its limits)
        let a1 = if a1.is_finite() { a1.max(a0) } else { a0 };
        let j1 = if j1.is_finite() { j1.max(j0) } else { j0 };
        let lim = (v, a0 + share * (a1 - a0), j0 + share * (j1 - j0));
        let ends = (self.speed[k], self.speed[k + 1]);
        let fits = gen
            .state_to_state(sg.len, ends, lim, &mut self.trial)
            .is_ok()
            && spline_view!(self).keeps_to_segment(k, &mut self.trial, bounds);
        if fits && self.trial.duration() < self.profiles[k].duration() {
            std::mem::swap(&mut self.trial, &mut self.profiles[k]);
            self.segs[k].plan = lim;
        }
        fits
    }

    /// Starting speeds of the joins, lowered afterwards until every segment fits
    /// ([`time_joined`]): 0 at the ends of the pieces; inside a piece, the lower of the two
    /// segments' velocity limits and of the highest speed from which a stop ends inside the
    /// piece within the limits of every segment it reaches (the smallest of those, over as
    /// many segments as give the highest such speed; [`stop_speed`]). For the last piece,
    /// whose segments start at `s0`.
    fn join_speeds(&mut self, s0: usize) {
        let count = self.segs.len();
        self.speed.truncate(s0);
        self.join_stops.truncate(s0);
        for k in s0..=count {
            let mut c = 0.0;
            let mut best = JoinStop::default();
            if k > s0 && k < count {
                let mut lim = self.segs[k].lim;
                for r in k..count {
                    if self.segs[r].piece != self.segs[k].piece {
                        break;
                    }
                    lim = min_limits(lim, self.segs[r].lim);
                    if lim.0 <= c {
                        // no further reach can give more than the lowest velocity limit
                        break;
                    }
                    let reach = self.segs[r].u0 + self.segs[r].len - self.segs[k].u0;
                    let s = lim.0.min(stop_speed(reach, lim.1, lim.2)) * (1.0 - SPEED_MARGIN);
                    if s > c {
                        c = s;
                        best = JoinStop { lim, reach };
                    }
                }
                c = c.min(self.segs[k - 1].lim.0);
            }
            self.speed.push(c);
            self.join_stops.push(best);
        }
    }

    /// Fits the spline ([`Self::solve_spline`]) through knots `a..=b` into `m[off..]` and
    /// bounds it; an error if it leaves a joint's limits or the tube.
    fn fit(
        &mut self,
        a: usize,
        b: usize,
        off: usize,
        bounds: &Bounds,
        tube: f64,
    ) -> Result<Fit, PathError> {
        let n = self.n;
        self.solve_spline(a, b, off);
        let mut fit = Fit::new();
        for i in a..b {
            let h = self.u[i + 1] - self.u[i];
            let mut dev2 = 0.0;
            let (mrow_i, mrow_j) = (&self.m[off + i - a], &self.m[off + i + 1 - a]);
            let (yrow_i, yrow_j) = (&self.y[i], &self.y[i + 1]);
            cubic_bounds(h, (yrow_i, yrow_j), (mrow_i, mrow_j), n, &mut fit);
            for j in 0..n {
                let (mi, mj) = (mrow_i[j], mrow_j[j]);
                let (yi, yj) = (yrow_i[j], yrow_j[j]);
                let slope = (yj - yi) / h;
                // |spline - chord| = |(A^3 - A) mi + (B^3 - B) mj| h^2 / 6 <= 0.3849 (|mi| + |mj|) h^2 / 6
                let e = 0.384_900_179_459_750_5 * (mi.abs() + mj.abs()) * h * h / 6.0;
                dev2 += e * e;
                // position extrema: q'(B) = 0 is a quadratic in B
                let lo = bounds.lower[j];
                let hi = bounds.upper[j];
                let value = |b: f64| {
                    let a = 1.0 - b;
                    a * yi + b * yj + ((a * a * a - a) * mi + (b * b * b - b) * mj) * h * h / 6.0
                };
                // coefficients of q'(B) = c2 B^2 + c1 B + c0
                let c2 = h / 6.0 * (-3.0 * mi + 3.0 * mj);
                let c1 = h / 6.0 * (6.0 * mi);
                let c0 = slope + h / 6.0 * (-2.0 * mi - mj);
                let check = |b: f64| {
                    if (0.0..=1.0).contains(&b) {
                        let v = value(b);
                        if v < lo || v > hi {
                            return Err(PathError::LeavesLimits { joint: j });
                        }
                    }
                    Ok(())
                };
                if c2.abs() > 1e-300 {
                    let disc = c1 * c1 - 4.0 * c2 * c0;
                    if disc >= 0.0 {
                        let s = disc.sqrt();
                        check((-c1 + s) / (2.0 * c2))?;
                        check((-c1 - s) / (2.0 * c2))?;
                    }
                } else if c1.abs() > 1e-300 {
                    check(-c0 / c1)?;
                }
                check(0.0)?;
                check(1.0)?;
            }
            fit.deviation = fit.deviation.max(dev2.sqrt());
        }
        if fit.deviation > tube {
            return Err(PathError::LeavesTube {
                deviation: fit.deviation,
            });
        }
        Ok(fit)
    }
    /// Not-a-knot cubic spline second derivatives at knots `a..=b`, into
    /// `m[off..=off + b - a]`: the third derivative is continuous across the second and the
    /// last but one knots (the first and last intervals continue their neighbours' cubics), so
    /// the ends carry the rows' own curvature instead of a forced `q_uu = 0` (the natural
    /// condition, which puts a jump of the whole end curvature into the first interval's third
    /// derivative). With three knots, one parabola (`q_uuu = 0`); with two, the straight line.
    /// Thomas algorithm; the matrix is the same for every joint, so its forward sweep is done
    /// once.
    fn solve_spline(&mut self, a: usize, b: usize, off: usize) {
        let k = b - a + 1;
        let n = self.n;
        self.m.truncate(off);
        self.m.resize(off + k, [0.0; MAX_PLANNED_JOINTS]);
        self.cp.clear();
        self.cp.resize(k, 0.0);
        if k < 3 {
            return;
        }
        let (u, y) = (&self.u[a..=b], &self.y[a..=b]);
        let m = &mut self.m[off..off + k];
        let h = |i: usize| u[i + 1] - u[i];
        // interior equations i = 1..k-2:
        // h[i-1] m[i-1] + 2 (h[i-1] + h[i]) m[i] + h[i] m[i+1] = 6 (s[i] - s[i-1]),
        // with the end values substituted:
        // not-a-knot  m[0] = ((h0 + h1) m[1] - h0 m[2]) / h1 (and its mirror at the far end),
        // parabola    m[0] = m[1] = m[2] (three knots)
        // forward sweep: cp[i] = upper[i] / denom[i], the rhs is reduced in m
        let parabola = k == 3;
        for i in 1..k - 1 {
            let (h0, h1) = (h(i - 1), h(i));
            // the end value substituted into the row next to it: what it adds to the diagonal
            // and to the coefficient of the row's other neighbour (`near` the end interval,
            // `far` the one after it)
            let end = |near: f64, far: f64| {
                if parabola {
                    (near, 0.0)
                } else {
                    (near * (near + far) / far, -near * near / far)
                }
            };
            let (mut lower, mut diag, mut upper) = (h0, 2.0 * (h0 + h1), h1);
            if i == 1 {
                let (d, o) = end(h0, h1);
                (diag, upper, lower) = (diag + d, upper + o, 0.0);
            }
            if i == k - 2 {
                let (d, o) = end(h1, h0);
                (diag, lower, upper) = (diag + d, lower + o, 0.0);
            }
            let denom = diag - lower * self.cp[i - 1];
            self.cp[i] = upper / denom;
            for j in 0..n {
                let rhs = 6.0 * ((y[i + 1][j] - y[i][j]) / h1 - (y[i][j] - y[i - 1][j]) / h0);
                let prev = if i > 1 { m[i - 1][j] } else { 0.0 };
                m[i][j] = (rhs - lower * prev) / denom;
            }
        }
        // back substitution
        for i in (1..k - 2).rev() {
            let c = self.cp[i];
            let next = m[i + 1];
            for (mij, nj) in m[i][..n].iter_mut().zip(&next[..n]) {
                *mij -= c * nj;
            }
        }
        // the end values
        let (h0, h1) = (h(0), h(1));
        let (g0, g1) = (h(k - 3), h(k - 2));
        if parabola {
            (m[0], m[2]) = (m[1], m[1]);
        } else {
            let (r1, r2, s1, s2) = (m[1], m[2], m[k - 2], m[k - 3]);
            for ((x, a), b) in m[0][..n].iter_mut().zip(&r1[..n]).zip(&r2[..n]) {
                *x = ((h0 + h1) * a - h0 * b) / h1;
            }
            for ((x, a), b) in m[k - 1][..n].iter_mut().zip(&s1[..n]).zip(&s2[..n]) {
                *x = ((g0 + g1) * a - g1 * b) / g0;
            }
        }
    }

    fn spline(&mut self, piece: usize, u: f64) -> SplineAt {
        let pc = self.pieces[piece];
        if self.interval < pc.k0 || self.interval >= pc.k1 {
            self.interval = pc.k0;
        }
        while self.interval + 1 < pc.k1 && u > self.u[self.interval + 1] {
            self.interval += 1;
        }
        while self.interval > pc.k0 && u < self.u[self.interval] {
            self.interval -= 1;
        }
        let i = self.interval;
        let h = self.u[i + 1] - self.u[i];
        let b = ((u - self.u[i]) / h).clamp(0.0, 1.0);
        let a = 1.0 - b;
        let mut out = SplineAt {
            q: [0.0; MAX_PLANNED_JOINTS],
            d1: [0.0; MAX_PLANNED_JOINTS],
            d2: [0.0; MAX_PLANNED_JOINTS],
        };
        let (mrow_i, mrow_j) = (&self.m[pc.m0 + i - pc.k0], &self.m[pc.m0 + i + 1 - pc.k0]);
        for j in 0..self.n {
            let (yi, yj, mi, mj) = (self.y[i][j], self.y[i + 1][j], mrow_i[j], mrow_j[j]);
            out.q[j] =
                a * yi + b * yj + ((a * a * a - a) * mi + (b * b * b - b) * mj) * h * h / 6.0;
            out.d1[j] = (yj - yi) / h - (3.0 * a * a - 1.0) / 6.0 * h * mi
                + (3.0 * b * b - 1.0) / 6.0 * h * mj;
            out.d2[j] = a * mi + b * mj;
        }
        out
    }

    /// Writes the joints at chair-angle state `s` of segment `seg` (a stop may run past the
    /// segment's end: the spline is evaluated wherever the angle is, inside the segment's piece);
    /// returns the chair angle.
    fn write(&mut self, seg: usize, s: Sample, q: &mut Row, v: &mut Row, a: &mut Row) -> f64 {
        let sg = self.segs[seg];
        let pc = self.pieces[sg.piece];
        let u = (sg.u0 + s.p).clamp(self.u[pc.k0], self.u[pc.k1]);
        let sp = self.spline(sg.piece, u);
        for j in 0..self.n {
            q[j] = sp.q[j];
            v[j] = sp.d1[j] * s.v;
            a[j] = sp.d2[j] * s.v * s.v + sp.d1[j] * s.a;
        }
        self.theta0 + self.dir * u
    }

    /// Duration of the prepared profile (s).
    pub fn duration(&self) -> f64 {
        self.total
    }

    /// Number of splines the step was covered with (the arms rest between two).
    pub fn pieces(&self) -> usize {
        self.pieces.len()
    }

    /// Number of timed segments (each with its own chair-angle limits).
    pub fn segments(&self) -> usize {
        self.segs.len()
    }

    /// Number of joins inside the pieces where the arms come to rest anyway (the speeds did not
    /// allow passing them).
    pub fn rests(&self) -> usize {
        (1..self.segs.len())
            .filter(|&k| self.segs[k].piece == self.segs[k - 1].piece && self.speed[k] <= 0.0)
            .count()
    }

    /// Bound on the distance of the executed joints from the rows' polyline (rad).
    pub fn deviation(&self) -> f64 {
        self.deviation
    }

    /// The segment at step time `tau` and its chair-angle state.
    fn sample_at(&mut self, tau: f64) -> (usize, Sample) {
        let i = locate(&mut self.seg, &self.t0, tau);
        (i, self.profiles[i].at(tau - self.t0[i]))
    }

    /// The setpoint at time `tau` since the step started (or since the stop began), and the
    /// chair angle the arms hold it at; returns whether the motion (or the stop) is over.
    pub fn eval(
        &mut self,
        tau: f64,
        q: &mut Row,
        v: &mut Row,
        a: &mut Row,
        theta: &mut f64,
    ) -> bool {
        match self.stop {
            Stop::Along { piece, t_start } if tau >= t_start => {
                let t = tau - t_start;
                let s = self.stop_profile.at(t);
                *theta = self.write(piece, s, q, v, a);
                return t >= self.stop_profile.duration();
            }
            Stop::Until { t_end } if tau >= t_end => {
                let (seg, s) = self.sample_at(t_end);
                *theta = self.write(seg, s, q, v, a);
                return true;
            }
            _ => {}
        }
        let (seg, s) = self.sample_at(tau);
        *theta = self.write(seg, s, q, v, a);
        tau >= self.total
    }

    /// Starts a jerk-limited stop on the chair angle from the state at `tau`. The time-optimal
    /// stop within the current segment's limits is taken if it ends inside the segment (checked
    /// exactly). On a boosted segment the state may lie outside those limits (its acceleration
    /// above theirs), so the stop within the plan's limits, then the one within the segment's,
    /// is taken if it ends inside the segment with every joint within its limits
    /// ([`keeps_joint_limits`]) and no later than the plan comes to rest. Otherwise the plan is
    /// followed to the segment's end and the stop begins at the join there, within the limits
    /// of every segment it can reach (the join's speed was chosen so that it ends inside the
    /// piece), if that ends no later than the plan's own rest; otherwise, and where the join is
    /// at rest, the plan is followed to its next rest.
    pub fn begin_stop(&mut self, tau: f64, gen: &mut Generator) -> Result<(), PathError> {
        if self.segs.is_empty() || self.stop != Stop::None || tau >= self.total {
            return Ok(());
        }
        let (k, s) = self.sample_at(tau);
        let sg = self.segs[k];
        let slack = 1e-12 * sg.len.max(1.0);
        // where the plan itself comes to rest next: no stop taken ends later
        let mut r = k + 1;
        while self.speed[r] > 0.0 {
            r += 1;
        }
        let rest_at = self.t0[r];
        if sg.plan == sg.lim {
            // the plan is within the limits that hold for any profile: so is the stop
            gen.stop(s.p, s.v, s.a, sg.lim, &mut self.stop_profile)?;
            let (lo, hi) = self.stop_profile.extrema();
            if lo >= -slack && hi <= sg.len + slack {
                self.stop = Stop::Along {
                    piece: k,
                    t_start: tau,
                };
                return Ok(());
            }
        } else {
            // a boosted segment: the state may lie outside those limits, so each stop tried
            // (the plan's limits, then those) is checked against the joints' limits
            for lim in [sg.plan, sg.lim] {
                if gen.stop(s.p, s.v, s.a, lim, &mut self.stop_profile).is_ok()
                    && tau + self.stop_profile.duration() <= rest_at
                    && spline_view!(self).keeps_to_segment(k, &mut self.stop_profile, &self.bounds)
                {
                    self.stop = Stop::Along {
                        piece: k,
                        t_start: tau,
                    };
                    return Ok(());
                }
            }
        }
        let c = self.speed[k + 1];
        if c > 0.0 {
            let js = self.join_stops[k + 1];
            gen.stop(0.0, c, 0.0, js.lim, &mut self.stop_profile)?;
            let (lo, hi) = self.stop_profile.extrema();
            if lo >= -slack
                && hi <= js.reach + slack
                && self.t0[k + 1] + self.stop_profile.duration() <= rest_at
            {
                self.stop = Stop::Along {
                    piece: k + 1,
                    t_start: self.t0[k + 1],
                };
                return Ok(());
            }
        }
        // the plan to its next rest (where the segment ends at rest, where the stops above
        // would end later, and where the closed form chose a join speed ruckig does not stop
        // from inside the reach, not expected)
        self.stop = Stop::Until { t_end: rest_at };
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn bounds(n: usize) -> Bounds {
        let mut b = Bounds {
            n,
            lower: [-1.0; MAX_PLANNED_JOINTS],
            upper: [1.0; MAX_PLANNED_JOINTS],
            velocity: [1.0; MAX_PLANNED_JOINTS],
            acceleration: [6.0; MAX_PLANNED_JOINTS],
            jerk: [60.0; MAX_PLANNED_JOINTS],
        };
        b.upper[0] = 0.5;
        b
    }

    /// Rows of a chair step: joint 0 rises to its upper limit 0.5 and stays there (as rows the
    /// IK clamped at a limit do), joint 1 moves steadily; the chair angle is column 2.
    fn clamped_rows() -> Vec<[f64; PLAN_ROW_LEN]> {
        (0..12)
            .map(|i| {
                let mut r = [0.0; PLAN_ROW_LEN];
                r[0] = (0.1 * i as f64).min(0.5);
                r[1] = 0.02 * i as f64;
                r[2] = 0.05 * i as f64;
                r
            })
            .collect()
    }

    #[test]
    fn a_spline_that_would_overshoot_a_limit_is_split_into_pieces_inside_it() {
        let b = bounds(2);
        let rows = clamped_rows();
        let mut gen = Generator::new();
        let mut path = ChairPath::new();
        let start = row_of(&rows[0], 2);
        // the single spline through all rows overshoots joint 0's upper limit
        path.prepare(&start, &rows, &b, 0.01, &mut gen).unwrap();
        assert!(path.pieces() > 1, "one spline cannot stay at the limit");
        assert!(path.pieces() < rows.len() - 1, "{} pieces", path.pieces());
        let (mut q, mut v, mut a, mut theta) = (
            [0.0; MAX_PLANNED_JOINTS],
            [0.0; MAX_PLANNED_JOINTS],
            [0.0; MAX_PLANNED_JOINTS],
            0.0,
        );
        let dt = 1e-3;
        let (mut prev_v, mut prev_a) = (0.0f64, 0.0f64);
        let mut k = 0;
        loop {
            let done = path.eval(k as f64 * dt, &mut q, &mut v, &mut a, &mut theta);
            for j in 0..2 {
                assert!(
                    q[j] >= b.lower[j] && q[j] <= b.upper[j],
                    "joint {j} at {}",
                    q[j]
                );
                assert!(v[j].abs() <= b.velocity[j] * (1.0 + 1e-9));
                assert!(a[j].abs() <= b.acceleration[j] * (1.0 + 1e-9));
            }
            // the joints' acceleration changes no faster than the jerk limit allows
            assert!((a[0] - prev_a).abs() <= b.jerk[0] * dt * (1.0 + 1e-6) + 1e-12);
            assert!((v[0] - prev_v).abs() <= b.acceleration[0] * dt * (1.0 + 1e-6) + 1e-12);
            prev_v = v[0];
            prev_a = a[0];
            assert!(path.deviation() <= 0.01);
            if done {
                break;
            }
            k += 1;
        }
        let end = rows.last().unwrap();
        assert!((q[0] - end[0]).abs() < 1e-9 && (q[1] - end[1]).abs() < 1e-9);
        assert!((theta - end[2]).abs() < 1e-9);
        assert!(v[0].abs() < 1e-9 && v[1].abs() < 1e-9);
        assert!((k as f64 * dt - path.duration()).abs() <= dt);
        // and one spline through every row would indeed leave joint 0's limit
        let last = path.u.len() - 1;
        let off = path.m.len();
        assert!(matches!(
            path.fit(0, last, off, &b, 0.01),
            Err(PathError::LeavesLimits { joint: 0 })
        ));
    }

    /// The end condition: rows on a cubic of the chair angle (unevenly spaced) give back that
    /// cubic's second derivatives at every knot, the ends included, where the natural condition
    /// would have forced them to 0; three rows give one parabola.
    #[test]
    fn the_spline_keeps_the_rows_curvature_at_its_ends() {
        let cubic = |x: f64| 0.4 - 0.7 * x + 1.3 * x * x - 2.1 * x * x * x;
        let cubic_uu = |x: f64| 2.6 - 12.6 * x;
        let xs = [0.0, 0.03, 0.05, 0.1, 0.12, 0.2, 0.23, 0.3];
        let mut path = ChairPath::new();
        path.n = 2;
        for &x in &xs {
            let mut q = row0();
            q[0] = cubic(x);
            q[1] = 0.5 * x;
            path.u.push(x);
            path.y.push(q);
        }
        let k = xs.len();
        path.solve_spline(0, k - 1, 0);
        for (i, &x) in xs.iter().enumerate() {
            assert!(
                (path.m[i][0] - cubic_uu(x)).abs() < 1e-9,
                "knot {i}: {} against {}",
                path.m[i][0],
                cubic_uu(x)
            );
            assert!(path.m[i][1].abs() < 1e-9, "a straight joint stays straight");
        }
        // a sub-run, stored at an offset, is a spline of its own knots
        path.solve_spline(2, 6, 3);
        for (i, &x) in xs.iter().enumerate().take(7).skip(2) {
            assert!((path.m[3 + i - 2][0] - cubic_uu(x)).abs() < 1e-9);
        }
        // three knots: the parabola through them (a constant second derivative)
        let (x0, x1, x2) = (xs[0], xs[1], xs[3]);
        path.u.clear();
        path.y.clear();
        for x in [x0, x1, x2] {
            let mut q = row0();
            q[0] = cubic(x);
            path.u.push(x);
            path.y.push(q);
        }
        path.solve_spline(0, 2, 0);
        let s01 = (cubic(x1) - cubic(x0)) / (x1 - x0);
        let s12 = (cubic(x2) - cubic(x1)) / (x2 - x1);
        let curvature = 2.0 * (s12 - s01) / (x2 - x0);
        for i in 0..3 {
            assert!((path.m[i][0] - curvature).abs() < 1e-9, "{}", path.m[i][0]);
        }
    }

    #[test]
    fn a_smooth_step_is_one_spline() {
        let b = bounds(2);
        let rows: Vec<[f64; PLAN_ROW_LEN]> = (0..12)
            .map(|i| {
                let x = 0.05 * i as f64;
                let mut r = [0.0; PLAN_ROW_LEN];
                r[0] = 0.3 * x.sin();
                r[1] = 0.2 * x;
                r[2] = x;
                r
            })
            .collect();
        let mut gen = Generator::new();
        let mut path = ChairPath::new();
        path.prepare(&row_of(&rows[0], 2), &rows, &b, 0.01, &mut gen)
            .unwrap();
        assert_eq!(path.pieces(), 1);
    }

    /// Two joints, limits well away from the paths below.
    fn free_bounds() -> Bounds {
        Bounds {
            upper: [2.0; MAX_PLANNED_JOINTS],
            lower: [-2.0; MAX_PLANNED_JOINTS],
            ..bounds(2)
        }
    }

    /// Rows along a quarter circle of radius 0.8 (a gently turning densified path).
    fn arc_rows() -> Vec<[f64; PLAN_ROW_LEN]> {
        (0..=60)
            .map(|i| {
                let t = std::f64::consts::FRAC_PI_2 * i as f64 / 60.0;
                let mut r = [0.0; PLAN_ROW_LEN];
                r[0] = 0.8 * t.cos();
                r[1] = 0.8 * t.sin();
                r
            })
            .collect()
    }

    /// Distance of `q` (2 joints) from the rows' polyline, computed here on its own.
    fn polyline_distance(rows: &[[f64; PLAN_ROW_LEN]], q: &Row) -> f64 {
        rows.windows(2)
            .map(|w| {
                let (a, b) = (&w[0], &w[1]);
                let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
                let l2 = dx * dx + dy * dy;
                let t = (((q[0] - a[0]) * dx + (q[1] - a[1]) * dy) / l2).clamp(0.0, 1.0);
                ((q[0] - a[0] - t * dx).powi(2) + (q[1] - a[1] - t * dy).powi(2)).sqrt()
            })
            .fold(f64::INFINITY, f64::min)
    }

    /// A path the checks below can sample: a free-arm or a chair step.
    trait Sampled {
        fn begin_stop_at(&mut self, t: f64, gen: &mut Generator);
        fn sample(&mut self, t: f64, q: &mut Row, v: &mut Row, a: &mut Row) -> bool;
        fn bound(&self) -> f64;
    }

    impl Sampled for FreePath {
        fn begin_stop_at(&mut self, t: f64, gen: &mut Generator) {
            self.begin_stop(t, gen).unwrap();
        }
        fn sample(&mut self, t: f64, q: &mut Row, v: &mut Row, a: &mut Row) -> bool {
            self.eval(t, q, v, a)
        }
        fn bound(&self) -> f64 {
            self.deviation()
        }
    }

    impl Sampled for ChairPath {
        fn begin_stop_at(&mut self, t: f64, gen: &mut Generator) {
            self.begin_stop(t, gen).unwrap();
        }
        fn sample(&mut self, t: f64, q: &mut Row, v: &mut Row, a: &mut Row) -> bool {
            let mut theta = 0.0;
            self.eval(t, q, v, a, &mut theta)
        }
        fn bound(&self) -> f64 {
            self.deviation()
        }
    }

    /// Samples `path` every `dt` from `t0` (optionally starting a stop at `stop_at`) until it
    /// reports done; checks positions, limits (values and finite differences, 1e-9 relative) and the tube
    /// at every sample; returns the last sample time and state.
    fn run_checked(
        path: &mut impl Sampled,
        gen: &mut Generator,
        rows: &[[f64; PLAN_ROW_LEN]],
        b: &Bounds,
        tol: f64,
        stop_at: Option<f64>,
    ) -> (f64, Row, Row) {
        let dt = 1e-3;
        let (mut q, mut v, mut a) = (row0(), row0(), row0());
        let (mut pq, mut pv, mut pa) = (row0(), row0(), row0());
        let over = |x: f64, lim: f64| x.abs() > lim * (1.0 + 1e-9) + 1e-12;
        let mut k = 0u64;
        loop {
            let t = k as f64 * dt;
            if stop_at.is_some_and(|s| (t - s).abs() < 0.5 * dt) {
                path.begin_stop_at(t, gen);
            }
            let done = path.sample(t, &mut q, &mut v, &mut a);
            for j in 0..2 {
                assert!(
                    q[j] >= b.lower[j] && q[j] <= b.upper[j],
                    "t {t}: joint {j} at {}",
                    q[j]
                );
                assert!(
                    !over(v[j], b.velocity[j]),
                    "t {t}: joint {j} velocity {}",
                    v[j]
                );
                assert!(
                    !over(a[j], b.acceleration[j]),
                    "t {t}: joint {j} acc {}",
                    a[j]
                );
                if k > 0 {
                    assert!(
                        !over((q[j] - pq[j]) / dt, b.velocity[j]),
                        "t {t}: joint {j} step"
                    );
                    assert!(
                        !over((v[j] - pv[j]) / dt, b.acceleration[j]),
                        "t {t}: dv {j}"
                    );
                    let jerk = (a[j] - pa[j]) / dt;
                    assert!(!over(jerk, b.jerk[j]), "t {t}: joint {j} jerk {jerk}");
                }
            }
            let d = polyline_distance(rows, &q);
            assert!(d <= tol * (1.0 + 1e-9), "t {t}: {d} rad from the polyline");
            assert!(
                d <= path.bound() * (1.0 + 1e-9) + 1e-12,
                "t {t}: {d} above the bound"
            );
            if done {
                return (t, q, v);
            }
            (pq, pv, pa) = (q, v, a);
            k += 1;
            assert!(k < 100_000, "the path never ended");
        }
    }

    /// Runs a prepared path of duration `d` to its end (checked as [`run_checked`]): it ends
    /// within one sample of `d`, at the last row, at rest.
    fn run_to_the_end(
        path: &mut impl Sampled,
        gen: &mut Generator,
        rows: &[[f64; PLAN_ROW_LEN]],
        b: &Bounds,
        tol: f64,
        d: f64,
    ) {
        let (t, q, v) = run_checked(path, gen, rows, b, tol, None);
        assert!(
            (t - d).abs() <= 1e-3 + 1e-9,
            "ended at {t} s, parameterised {d} s"
        );
        let end = rows.last().unwrap();
        assert!((q[0] - end[0]).abs() < 1e-9 && (q[1] - end[1]).abs() < 1e-9);
        assert!(v[0].abs() < 1e-12 && v[1].abs() < 1e-12);
    }

    /// A stop begun every 7 ms of a path of duration `d` (prepared anew by `prepare` each
    /// time; checked as [`run_checked`] and then by `after`) ends at rest, no later than the
    /// motion would have.
    fn stop_everywhere<P: Sampled>(
        path: &mut P,
        (rows, b, tol, d): (&[[f64; PLAN_ROW_LEN]], &Bounds, f64, f64),
        mut prepare: impl FnMut(&mut P, &mut Generator),
        after: impl Fn(&P),
    ) {
        let mut gen = Generator::new();
        let mut at = 0.0;
        while at < d {
            prepare(path, &mut gen);
            let (t, _, v) = run_checked(path, &mut gen, rows, b, tol, Some(at));
            assert!(
                v[0].abs() < 1e-9 && v[1].abs() < 1e-9,
                "stop at {at}: still moving"
            );
            assert!(
                t <= d + 1e-3,
                "stop at {at} ended at {t}, after the motion's {d}"
            );
            after(path);
            at += 7e-3;
        }
    }

    #[test]
    fn a_gently_turning_path_is_blended_inside_the_tube_and_limits_and_beats_resting() {
        let (b, rows, tol) = (free_bounds(), arc_rows(), 0.01);
        let mut gen = Generator::new();
        let mut path = FreePath::new();
        let start = row_of(&rows[0], 2);
        // the same chords passed at rest at every corner (`carry` rests every corner)
        let rest = path
            .prepare(&start, &rows, &b, tol, &mut gen, true)
            .unwrap();
        assert_eq!(path.blends(), 0);
        let segments = path.segments();
        let d = path
            .prepare(&start, &rows, &b, tol, &mut gen, false)
            .unwrap();
        assert_eq!(path.segments(), segments, "the same chords");
        assert!(segments > 3, "{segments} chords: the arc needs several");
        assert!(path.blends() > 0, "no corner blended");
        // (8 % here: the blends turn at constant speed with half the acceleration and a third
        // of the jerk kept for a stop on them)
        assert!(d < 0.95 * rest, "blended {d} s against {rest} s at rest");
        run_to_the_end(&mut path, &mut gen, &rows, &b, tol, d);
    }

    #[test]
    fn a_stop_anywhere_on_a_blended_path_stays_in_the_tube_and_limits_and_ends_at_rest() {
        let (b, rows, tol) = (free_bounds(), arc_rows(), 0.01);
        let mut gen = Generator::new();
        let mut path = FreePath::new();
        let start = row_of(&rows[0], 2);
        let d = path
            .prepare(&start, &rows, &b, tol, &mut gen, false)
            .unwrap();
        // every 7 ms: on lines and on blends, accelerating, cruising and braking
        stop_everywhere(
            &mut path,
            (&rows, &b, tol, d),
            |p, g| {
                p.prepare(&start, &rows, &b, tol, g, false).unwrap();
            },
            |_| {},
        );
    }

    #[test]
    fn a_sharp_corner_in_a_narrow_tube_is_passed_at_rest() {
        let b = free_bounds();
        let rows: Vec<[f64; PLAN_ROW_LEN]> = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]]
            .iter()
            .map(|p| {
                let mut r = [0.0; PLAN_ROW_LEN];
                r[..2].copy_from_slice(p);
                r
            })
            .collect();
        let mut gen = Generator::new();
        let mut path = FreePath::new();
        path.prepare(&row_of(&rows[0], 2), &rows, &b, 0.01, &mut gen, false)
            .unwrap();
        // a 90 degree turn within 5 mrad allows well under 0.3 rad/s through the blend, which
        // costs more time than it saves
        assert_eq!((path.segments(), path.blends()), (2, 0));
        run_checked(&mut path, &mut gen, &rows, &b, 0.01, None);
    }

    /// Rows of a chair step whose middle is steep: joint 0 follows `0.15 tanh((u - 0.5) / 0.15)`
    /// of the chair angle `u` (slope 1 at the middle, almost flat at the ends), joint 1 moves
    /// steadily; 21 rows over one radian, the chair angle in column 2.
    fn steep_middle_rows() -> Vec<[f64; PLAN_ROW_LEN]> {
        (0..=20)
            .map(|i| {
                let u = 0.05 * i as f64;
                let mut r = [0.0; PLAN_ROW_LEN];
                r[0] = 0.15 * ((u - 0.5) / 0.15).tanh();
                r[1] = 0.2 * u;
                r[2] = u;
                r
            })
            .collect()
    }

    /// The steep-middle rows' chair path, prepared (two joints, a 0.01 rad tube), with what
    /// made it.
    struct SteepMiddle {
        b: Bounds,
        rows: Vec<[f64; PLAN_ROW_LEN]>,
        tube: f64,
        start: Row,
        gen: Generator,
        path: ChairPath,
        /// Its duration.
        d: f64,
    }

    fn steep_middle_path() -> SteepMiddle {
        let (b, rows, tube) = (bounds(2), steep_middle_rows(), 0.01);
        let mut gen = Generator::new();
        let mut path = ChairPath::new();
        let start = row_of(&rows[0], 2);
        let d = path.prepare(&start, &rows, &b, tube, &mut gen).unwrap();
        SteepMiddle {
            b,
            rows,
            tube,
            start,
            gen,
            path,
            d,
        }
    }

    /// The former timing of the same pieces: one rest-to-rest profile per piece with the limits
    /// of its worst derivative bounds.
    fn one_limit_per_piece(
        path: &mut ChairPath,
        b: &Bounds,
        tube: f64,
        gen: &mut Generator,
    ) -> f64 {
        let mut total = 0.0;
        let mut scratch = Profile::default();
        for p in 0..path.pieces() {
            let Piece { k0, k1, .. } = path.pieces[p];
            let off = path.m.len();
            let fit = path.fit(k0, k1, off, b, tube).unwrap();
            let (v, a, j) = parameter_limits(&fit.m1, &fit.m2, &fit.m3, b);
            total += gen
                .rest_to_rest(path.u[k1] - path.u[k0], v, a, j, &mut scratch)
                .unwrap();
        }
        total
    }

    /// The invariant behind the chair step's limits, checked on the chair angle itself: every
    /// segment's profile stays on its own stretch within the limits it was computed with (its
    /// limits for any profile, or a boost of their acceleration and jerk at the same speed), and
    /// a stop in progress is at every point within the limits of the segment the angle is in
    /// (1e-9 relative). A stop begun inside a boosted segment starts from a state that may lie
    /// outside those limits; it was checked against the joints' own limits instead (which
    /// [`run_checked`] samples) and must stay on its segment.
    fn check_chair_parameter(path: &ChairPath) {
        let within = |s: Sample, (v, a, j): (f64, f64, f64)| {
            s.v.abs() <= v * (1.0 + 1e-9)
                && s.a.abs() <= a * (1.0 + 1e-9)
                && s.j.abs() <= j * (1.0 + 1e-9)
        };
        for (k, sg) in path.segs.iter().enumerate() {
            let p = &path.profiles[k];
            for i in 0..=200 {
                let s = p.at(p.duration() * i as f64 / 200.0);
                assert!(
                    s.p >= -1e-12 && s.p <= sg.len + 1e-12,
                    "segment {k} left at {}",
                    s.p
                );
                assert!(
                    within(s, sg.plan),
                    "segment {k}: {s:?} outside {:?}",
                    sg.plan
                );
            }
            let (l, pl) = (sg.lim, sg.plan);
            assert!(
                pl.0 == l.0 && pl.1 >= l.1 && pl.2 >= l.2,
                "{pl:?} against {l:?}"
            );
        }
        if let Stop::Along { piece, t_start } = path.stop {
            let boosted = path.segs[piece].plan != path.segs[piece].lim;
            if boosted && t_start != path.t0[piece] {
                let (lo, hi) = path.stop_profile.clone().extrema();
                let len = path.segs[piece].len;
                assert!(
                    lo >= -1e-12 && hi <= len + 1e-12,
                    "the stop left its segment"
                );
                return;
            }
            let p = &path.stop_profile;
            for i in 0..=400 {
                let s = p.at(p.duration() * i as f64 / 400.0);
                let u = path.segs[piece].u0 + s.p;
                let k = path.segs.iter().rposition(|sg| sg.u0 <= u + 1e-12).unwrap();
                let sg = path.segs[k];
                assert_eq!(sg.piece, path.segs[piece].piece, "the stop left its piece");
                assert!(
                    u <= sg.u0 + sg.len + 1e-12,
                    "the stop ran past the step's end"
                );
                // at a join, the angle (never going back) moves on into the later segment
                let lim = sg.lim;
                assert!(within(s, lim), "stop in segment {k}: {s:?} outside {lim:?}");
            }
        }
    }

    /// A preparation spread over many calls, one unit of work each, gives the path that one
    /// call gives, bit for bit (pieces, segments, every sample), for rows that make one piece
    /// and rows that make several; it takes more than one call for either, and the path is not
    /// ready (`preparing`) until the last.
    #[test]
    fn a_preparation_spread_over_calls_gives_the_same_path_as_one_call() {
        let b = bounds(2);
        for rows in [steep_middle_rows(), clamped_rows()] {
            let start = row_of(&rows[0], 2);
            let mut gen = Generator::new();
            let mut whole = ChairPath::new();
            let d = whole.prepare(&start, &rows, &b, 0.01, &mut gen).unwrap();
            assert!(!whole.preparing());
            let mut spread = ChairPath::new();
            spread.begin(&start, &rows, &b, 0.01).unwrap();
            let mut calls = 1;
            let d2 = loop {
                assert!(spread.preparing());
                match spread.prepare_some(&b, &mut gen, 1).unwrap() {
                    Some(d2) => break d2,
                    None => calls += 1,
                }
                assert!(calls < 10_000, "the preparation does not end");
            };
            assert!(calls > 3, "{calls} calls");
            assert!(!spread.preparing());
            assert_eq!(d.to_bits(), d2.to_bits());
            assert_eq!(whole.pieces(), spread.pieces());
            assert_eq!(whole.segments(), spread.segments());
            let mut out = [([0.0; MAX_PLANNED_JOINTS], [0.0; MAX_PLANNED_JOINTS], 0.0); 2];
            let mut k = 0;
            loop {
                let t = k as f64 * 1e-3;
                let mut done = [false; 2];
                for (i, p) in [&mut whole, &mut spread].into_iter().enumerate() {
                    let (q, v, theta) = &mut out[i];
                    let mut a = [0.0; MAX_PLANNED_JOINTS];
                    done[i] = p.eval(t, q, v, &mut a, theta);
                }
                assert_eq!(out[0], out[1], "at {t} s");
                assert_eq!(done[0], done[1]);
                if done[0] {
                    break;
                }
                k += 1;
            }
        }
        // a budget of nothing does nothing, and without `begin` nothing is under way
        let rows = steep_middle_rows();
        let mut gen = Generator::new();
        let mut path = ChairPath::new();
        path.begin(&row_of(&rows[0], 2), &rows, &b, 0.01).unwrap();
        assert_eq!(path.prepare_some(&b, &mut gen, 0).unwrap(), None);
        assert!(path.preparing());
        let mut idle = ChairPath::new();
        assert!(!idle.preparing());
        assert!(idle.prepare_some(&b, &mut gen, 1).is_err());
    }

    #[test]
    fn a_chair_step_with_a_steep_middle_is_faster_than_one_limit_and_stays_within_limits() {
        let SteepMiddle {
            b,
            rows,
            tube,
            mut gen,
            mut path,
            d,
            ..
        } = steep_middle_path();
        assert_eq!(path.pieces(), 1, "one spline covers the rows");
        assert!(path.segments() > 1, "timed as one segment");
        assert!(path.rests() < path.segments() - 1, "every join at rest");
        // the slow middle bounds the whole piece in the former timing
        let former = one_limit_per_piece(&mut path, &b, tube, &mut gen);
        assert!(d < 0.8 * former, "{d} s against {former} s with one limit");
        check_chair_parameter(&path);
        run_to_the_end(&mut path, &mut gen, &rows, &b, tube, d);
    }

    #[test]
    fn a_stop_anywhere_on_a_chair_step_joined_at_speed_stays_on_it_within_limits_and_ends_at_rest()
    {
        let SteepMiddle {
            b,
            rows,
            tube,
            start,
            mut path,
            d,
            ..
        } = steep_middle_path();
        // every 7 ms: in every segment, accelerating, cruising and braking, and across joins
        stop_everywhere(
            &mut path,
            (&rows, &b, tube, d),
            |p, g| {
                p.prepare(&start, &rows, &b, tube, g).unwrap();
            },
            check_chair_parameter,
        );
    }

    /// The chair angle's state on segment `k` of `path` at profile time `t` as the joints'
    /// velocities and accelerations (through the spline's slopes and curvatures there).
    fn joint_motion(path: &mut ChairPath, k: usize, s: Sample) -> (Row, Row) {
        let sg = path.segs[k];
        let sp = path.spline(sg.piece, sg.u0 + s.p);
        let (mut v, mut a) = (row0(), row0());
        for j in 0..path.n {
            v[j] = sp.d1[j] * s.v;
            a[j] = sp.d2[j] * s.v * s.v + sp.d1[j] * s.a;
        }
        (v, a)
    }

    /// Whether the joints' velocities, accelerations and jerks (finite differences of the
    /// accelerations) sampled every 0.1 ms along `profile` on segment `k` stay within `b`
    /// (1e-9 relative).
    fn sampled_within_limits(
        path: &mut ChairPath,
        k: usize,
        profile: &Profile,
        b: &Bounds,
    ) -> bool {
        let dt = 1e-4;
        let over = |x: f64, lim: f64| x.abs() > lim * (1.0 + 1e-9) + 1e-12;
        let steps = (profile.duration() / dt).ceil() as usize;
        let mut prev: Option<Row> = None;
        for i in 0..=steps {
            let (v, a) = joint_motion(path, k, profile.at(i as f64 * dt));
            for j in 0..b.n {
                let jerk = prev.map_or(0.0, |p| (a[j] - p[j]) / dt);
                if over(v[j], b.velocity[j])
                    || over(a[j], b.acceleration[j])
                    || over(jerk, b.jerk[j])
                {
                    return false;
                }
            }
            prev = Some(a);
        }
        true
    }

    /// The exact check behind the boost passes only profiles whose joints keep their limits:
    /// on every segment of a chair step, profiles between the join speeds with accelerations
    /// and jerks from the limits for any profile up to seven times those, each passed or
    /// refused by the check, each sampled every 0.1 ms. Every one it passes
    /// stays within the limits when sampled; it passes some (at least those within the limits
    /// for any profile) and refuses some that the samples show leaving them.
    #[test]
    fn the_exact_check_passes_only_profiles_whose_joints_keep_their_limits() {
        let SteepMiddle {
            b,
            mut gen,
            mut path,
            ..
        } = steep_middle_path();
        let (mut passed, mut refused_leaving) = (0, 0);
        for k in 0..path.segments() {
            let sg = path.segs[k];
            let ends = (path.speed[k], path.speed[k + 1]);
            let (v, a0, j0) = sg.lim;
            for i in 0..=12 {
                let f = 1.0 + i as f64 * 0.5;
                let mut trial = Profile::default();
                if gen
                    .state_to_state(sg.len, ends, (v, a0 * f, j0 * f), &mut trial)
                    .is_err()
                {
                    continue;
                }
                let checked = spline_view!(path).keeps_to_segment(k, &mut trial, &b);
                let sampled = sampled_within_limits(&mut path, k, &trial, &b);
                if i == 0 {
                    assert!(checked, "segment {k}: the limits for any profile refused");
                }
                if checked {
                    assert!(sampled, "segment {k}, x{f}: passed, but leaves the limits");
                    passed += 1;
                } else if !sampled {
                    refused_leaving += 1;
                }
            }
        }
        assert!(passed > path.segments(), "{passed} passed");
        assert!(refused_leaving > 0, "no refused profile left the limits");
    }

    /// A chair step's segments timed with the boost are faster than with their limits for any
    /// profile, and the whole step, sampled every millisecond, keeps every joint within its
    /// limits (values and finite differences) and the tube and ends on time at rest.
    #[test]
    fn boosted_chair_segments_are_faster_and_keep_the_joints_within_their_limits() {
        let SteepMiddle {
            b,
            rows,
            tube,
            mut gen,
            mut path,
            d,
            ..
        } = steep_middle_path();
        let boosted = path.segs.iter().filter(|sg| sg.plan != sg.lim).count();
        assert!(boosted > 0, "no segment boosted");
        let mut unboosted = 0.0;
        let mut scratch = Profile::default();
        for k in 0..path.segments() {
            let ends = (path.speed[k], path.speed[k + 1]);
            unboosted += gen
                .state_to_state(path.segs[k].len, ends, path.segs[k].lim, &mut scratch)
                .unwrap();
        }
        assert!(
            d < 0.995 * unboosted,
            "{d} s against {unboosted} s unboosted"
        );
        check_chair_parameter(&path);
        run_to_the_end(&mut path, &mut gen, &rows, &b, tube, d);
    }
}
