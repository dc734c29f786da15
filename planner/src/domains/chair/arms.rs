//! The chair domain's arms: each arm's kinematics (its chain, two IK solvers, the box its
//! joints sample from), where the grasps are for them (grasp targets in the chains' base
//! frame), and the IK answers kept between queries (per arm, grasp and chair angle).
//!
//! IK never checks collisions; [`super::collision`] does. What the domain does with the
//! answers (sampling, paths) is in [`super::reachability`].

use std::collections::HashMap;

use model::ik::{IkConfig, IkSolver};
use model::{Chain, LinkId, RobotModel};
use nalgebra::{Isometry3, Translation3, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use super::{angle_key, q_hash, ChairConfig, ChairError, ChairSetup, ARMS, ARM_DOF};
use crate::domain::Counters;
use crate::stance::GraspId;

/// Reach of an arm from its shoulder to the tool frame, with a margin (m): a target farther
/// than this is not tried.
const REACH: f64 = 0.95;

/// One arm's kinematics.
#[derive(Clone, Debug)]
pub(crate) struct Arm {
    /// The arm as the scene describes it (name, chain, hand).
    pub(crate) spec: model::arms::Arm,
    pub(crate) chain: Chain,
    pub(crate) sample_ik: IkSolver,
    pub(crate) track_ik: IkSolver,
    /// `track_ik` converged to a tight tolerance, for the rows a found plan's closed-chain
    /// steps are executed along: a row left at the search's tolerance carries up to 1e-4 rad
    /// of error in a random direction, which the executor's spline through the 0.0125 rad rows
    /// turns into third derivatives of hundreds of rad/rad³.
    pub(crate) row_ik: IkSolver,
    /// Shoulder position in the chains' base frame (for a cheap reach test).
    pub(crate) shoulder: Vector3<f64>,
    pub(crate) lower: Vec<f64>,
    pub(crate) upper: Vec<f64>,
    /// The chain variable that turns the tool frame about its approach axis
    /// ([`Chain::tip_roll`]): a half turn of it takes a half-turn-symmetric grasp's solution
    /// to the grasp's other form.
    pub(crate) tip_roll: Option<usize>,
}

impl Arm {
    /// The kinematics of the scene's arm `spec`; `base_pose` is the chain base's pose in the
    /// robot's root frame at `q_full`.
    fn new(
        robot: &RobotModel,
        spec: &model::arms::Arm,
        q_full: &[f64],
        base_pose: &Isometry3<f64>,
        opts: &ChairConfig,
    ) -> Result<Arm, ChairError> {
        let chain = spec.chain().clone();
        let sample_ik = IkSolver::new(
            chain.clone(),
            IkConfig {
                max_restarts: opts.ik_restarts,
                limit_margin: opts.ik_limit_margin,
                ..IkConfig::default()
            },
        );
        let track_ik = IkSolver::new(
            chain.clone(),
            IkConfig {
                max_restarts: 0,
                max_iterations: 40,
                limit_margin: opts.ik_limit_margin,
                ..IkConfig::default()
            },
        );
        let row_ik = IkSolver::new(
            chain.clone(),
            IkConfig {
                max_restarts: 0,
                max_iterations: 40,
                position_tolerance: 1e-9,
                orientation_tolerance: 1e-8,
                limit_margin: opts.ik_limit_margin,
                ..IkConfig::default()
            },
        );
        let shoulder = (base_pose.inverse() * robot.link_pose(q_full, spec.shoulder())?)
            .translation
            .vector;
        // a continuous joint samples from one turn
        let bound = |limit: f64, continuous: bool, turn: f64| if continuous { turn } else { limit };
        let lower = chain
            .limits()
            .iter()
            .zip(chain.continuous())
            .map(|(l, &c)| bound(l.lower, c, -std::f64::consts::PI))
            .collect();
        let upper = chain
            .limits()
            .iter()
            .zip(chain.continuous())
            .map(|(l, &c)| bound(l.upper, c, std::f64::consts::PI))
            .collect();
        let tip_roll = chain.tip_roll();
        Ok(Arm {
            spec: spec.clone(),
            tip_roll,
            chain,
            sample_ik,
            track_ik,
            row_ik,
            shoulder,
            lower,
            upper,
        })
    }
}

/// The robot states that put arm `arm` of `robot` at the grasp IK solution `q`, the one the
/// arm reaches with less motion first. Each continuous joint (forearm and wrist roll) is on
/// the turn nearest where the arm is: the solutions are cached from the rest posture's seed,
/// and the transfer then turns each such joint the short way (the same grasp, up to a whole
/// turn less travel). For a half-turn-symmetric grasp (`half_turn`) on an arm whose last
/// joint turns the tool about its approach axis, the solution with that joint half a turn
/// further holds the grasp too (its other form, the fingers swapped): the two differ in that
/// joint alone, and the one it turns less to comes first (at most a quarter turn). The caller
/// takes the first that is free of collisions.
pub(crate) fn grasp_solutions(
    arms: &[Arm],
    robot: &[f64],
    arm: usize,
    q: &[f64],
    half_turn: bool,
) -> Vec<Vec<f64>> {
    let (a0, a1) = (arm * ARM_DOF, (arm + 1) * ARM_DOF);
    let a = &arms[arm];
    let place = |q: &[f64]| {
        let mut out = robot.to_vec();
        out[a0..a1].copy_from_slice(q);
        a.chain.nearest_turns(&mut out[a0..a1], &robot[a0..a1]);
        out
    };
    let first = place(q);
    let Some(k) = a.tip_roll.filter(|_| half_turn) else {
        return vec![first];
    };
    let mut turned = q.to_vec();
    turned[k] += std::f64::consts::PI;
    let second = place(&turned);
    let roll = |x: &[f64]| (x[a0 + k] - robot[a0 + k]).abs();
    if roll(&second) < roll(&first) {
        vec![second, first]
    } else {
        vec![first, second]
    }
}

/// Seed of the random stream of one grasp IK (arm, grasp, quantised angle).
pub(crate) fn ik_seed_key(arm: usize, g: GraspId, angle: u64) -> u64 {
    let mut h = crate::store::Fnv::new();
    h.write_u64(arm as u64);
    h.write_u64(g as u64);
    h.write_u64(angle);
    h.finish()
}

/// IK solutions of one arm for a grasp target (chain base frame): the first attempt seeded
/// from the rest posture, the next ones from random postures; a solution within 0.3 rad of one
/// already kept ends the search, as does a failed solve (which has spent all its restarts). A
/// pure function of its inputs, so that it can run on any thread and give the same answer.
pub(crate) fn solve_grasp_ik(
    arm: &Arm,
    target: &Isometry3<f64>,
    rest: &[f64],
    n: usize,
    seed_key: u64,
    ik_calls: &mut u64,
) -> Vec<Vec<f64>> {
    let mut sols: Vec<Vec<f64>> = Vec::new();
    if (target.translation.vector - arm.shoulder).norm() > REACH {
        return sols;
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed_key);
    let mut seed = rest.to_vec();
    let mut failures = 0;
    while sols.len() < n.max(1) && failures < 2 {
        *ik_calls += 1;
        match arm.sample_ik.solve(target, &seed, &mut rng) {
            Ok(s) => {
                if sols.iter().all(|k| arm.sample_ik.distance(k, &s.q) > 0.3) {
                    sols.push(s.q);
                } else {
                    failures += 1;
                }
            }
            Err(_) => failures += 2,
        }
        for (i, v) in seed.iter_mut().enumerate() {
            use rand::Rng;
            *v = rng.random_range(arm.lower[i]..=arm.upper[i]);
        }
    }
    sols
}

/// The arms, where the grasps are for them, and the IK answers kept.
#[derive(Clone, Debug)]
pub(crate) struct Arms {
    pub(crate) arms: [Arm; ARMS],
    /// The chair's root pose in the chains' base frame.
    torso_from_chair: Isometry3<f64>,
    /// IK solutions per (arm, grasp, quantised chair angle).
    pub(crate) ik_cache: HashMap<(usize, GraspId, u64), Vec<Vec<f64>>>,
    /// Pre-grasp postures per (arm, grasp, quantised angle, grasp posture hash).
    pregrasp_cache: HashMap<(usize, GraspId, u64, u64), Option<Vec<f64>>>,
}

impl Arms {
    /// The arms of `setup` with the robot at `q_full` (its planning configuration).
    pub(crate) fn new(
        setup: &ChairSetup,
        q_full: &[f64],
        opts: &ChairConfig,
    ) -> Result<Arms, ChairError> {
        let robot = &setup.robot;
        // both chains start from this link (the setup checked it): grasp targets are poses in
        // its frame
        let torso_pose = robot.link_pose(q_full, setup.arms[0].base())?;
        let arms = [
            Arm::new(robot, &setup.arms[0], q_full, &torso_pose, opts)?,
            Arm::new(robot, &setup.arms[1], q_full, &torso_pose, opts)?,
        ];
        Ok(Arms {
            arms,
            torso_from_chair: torso_pose.inverse() * setup.chair_pose,
            ik_cache: HashMap::new(),
            pregrasp_cache: HashMap::new(),
        })
    }

    /// Moves the chair from `old` to `new` (poses in the robot's root frame): every IK answer
    /// is dropped.
    pub(crate) fn set_chair_pose(&mut self, old: &Isometry3<f64>, new: &Isometry3<f64>) {
        let torso_inverse = self.torso_from_chair * old.inverse();
        self.torso_from_chair = torso_inverse * new;
        self.ik_cache.clear();
        self.pregrasp_cache.clear();
    }

    /// Target pose of an arm's tool frame, in the chains' base frame, for grasp `pose` on
    /// chair link `link` at chair angle `theta`; backed off along the tool x axis by `back` m.
    pub(crate) fn target(
        &self,
        chair: &RobotModel,
        link: LinkId,
        pose: &Isometry3<f64>,
        theta: f64,
        back: f64,
    ) -> Option<Isometry3<f64>> {
        let link_pose = chair.link_pose(&[theta], link).ok()?;
        Some(self.torso_from_chair * link_pose * pose * Translation3::new(-back, 0.0, 0.0))
    }

    /// The cached IK solutions of `arm` for grasp `g` at chair angle `theta`, if computed.
    pub(crate) fn cached_ik(&self, arm: usize, g: GraspId, theta: f64) -> Option<&Vec<Vec<f64>>> {
        self.ik_cache.get(&(arm, g, angle_key(theta)))
    }

    /// IK solutions of `arm` for grasp `g` at `theta` whose tool target is `target`, computed
    /// (seeded from `rest`, at most `n`) and cached.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn solve_and_cache(
        &mut self,
        arm: usize,
        g: GraspId,
        theta: f64,
        target: Option<Isometry3<f64>>,
        rest: &[f64],
        n: usize,
        counters: &mut Counters,
    ) -> Vec<Vec<f64>> {
        let key = (arm, g, angle_key(theta));
        let sols = match target {
            Some(target) => solve_grasp_ik(
                &self.arms[arm],
                &target,
                rest,
                n,
                ik_seed_key(arm, g, key.2),
                &mut counters.ik_calls,
            ),
            None => Vec::new(),
        };
        self.ik_cache.insert(key, sols.clone());
        sols
    }

    /// The pre-grasp posture of `arm` whose tool frame is at `target` (the grasp backed off),
    /// tracked from the grasp posture `q_grasp` and no more than 1 rad from it; cached.
    pub(crate) fn pregrasp(
        &mut self,
        arm: usize,
        g: GraspId,
        theta: f64,
        target: Option<Isometry3<f64>>,
        q_grasp: &[f64],
        counters: &mut Counters,
    ) -> Option<Vec<f64>> {
        let key = (arm, g, angle_key(theta), q_hash(q_grasp));
        if let Some(p) = self.pregrasp_cache.get(&key) {
            counters.ik_cache_hits += 1;
            return p.clone();
        }
        let target = target?;
        counters.ik_calls += 1;
        let mut rng = ChaCha8Rng::seed_from_u64(key.3);
        let a = &self.arms[arm];
        let r = a
            .track_ik
            .solve(&target, q_grasp, &mut rng)
            .ok()
            .map(|s| s.q)
            .filter(|q| a.track_ik.distance(q, q_grasp) < 1.0);
        self.pregrasp_cache.insert(key, r.clone());
        r
    }
}
