//! rsruckig (the pure-Rust port the loop uses) against the official ruckig 0.19 crate (the C++
//! core through cxx; offline calculation only, never its remote intermediate waypoints) on
//! random cases: durations agree to 1e-6 relative, positions along the profile to 1e-9.
//!
//! One degree of freedom, which is what the executor computes (a profile on a path parameter).
//! With several time-synchronised degrees of freedom the profile of a joint that does not set
//! the duration is not unique, and the two implementations were seen to pick different ones
//! (3 DoF, seed 9, case 69: equal durations, positions 2e-5 apart), so that case does not
//! measure agreement.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rsruckig::prelude as rs;

const DOF: usize = 1;

struct Case {
    interface_velocity: bool,
    p0: [f64; DOF],
    v0: [f64; DOF],
    a0: [f64; DOF],
    pf: [f64; DOF],
    vf: [f64; DOF],
    af: [f64; DOF],
    vmax: [f64; DOF],
    amax: [f64; DOF],
    jmax: [f64; DOF],
}

fn case(rng: &mut ChaCha8Rng, k: usize) -> Case {
    let mut c = Case {
        interface_velocity: k % 5 == 4,
        p0: [0.0; DOF],
        v0: [0.0; DOF],
        a0: [0.0; DOF],
        pf: [0.0; DOF],
        vf: [0.0; DOF],
        af: [0.0; DOF],
        vmax: [0.0; DOF],
        amax: [0.0; DOF],
        jmax: [0.0; DOF],
    };
    for d in 0..DOF {
        c.vmax[d] = rng.random_range(0.5..4.0);
        c.amax[d] = rng.random_range(1.0..10.0);
        c.jmax[d] = rng.random_range(5.0..100.0);
        c.p0[d] = rng.random_range(-2.0..2.0);
        c.pf[d] = rng.random_range(-2.0..2.0);
        // every other case from rest to rest (what the executor's segments are), the others
        // from moving states (what its stops start from), within the limits
        if k % 2 == 1 {
            c.v0[d] = rng.random_range(-0.5..0.5) * c.vmax[d];
            c.a0[d] = rng.random_range(-0.5..0.5) * c.amax[d];
            c.vf[d] = rng.random_range(-0.3..0.3) * c.vmax[d];
        }
        if c.interface_velocity {
            c.vf[d] = 0.0;
            c.af[d] = 0.0;
        }
    }
    c
}

fn rs_profile(c: &Case) -> (f64, rs::Trajectory<DOF>) {
    let mut otg = rs::Ruckig::<DOF, rs::ThrowErrorHandler>::new(None, 0.001);
    let mut input = rs::InputParameter::<DOF>::new(None);
    if c.interface_velocity {
        input.control_interface = rs::ControlInterface::Velocity;
    }
    for d in 0..DOF {
        input.current_position[d] = c.p0[d];
        input.current_velocity[d] = c.v0[d];
        input.current_acceleration[d] = c.a0[d];
        input.target_position[d] = c.pf[d];
        input.target_velocity[d] = c.vf[d];
        input.target_acceleration[d] = c.af[d];
        input.max_velocity[d] = c.vmax[d];
        input.max_acceleration[d] = c.amax[d];
        input.max_jerk[d] = c.jmax[d];
    }
    let mut traj = rs::Trajectory::<DOF>::new(None);
    otg.calculate(&input, &mut traj)
        .expect("rsruckig computes the case");
    (traj.get_duration(), traj)
}

fn official(c: &Case) -> (f64, ruckig::Trajectory) {
    let mut input = ruckig::InputParameter::new(DOF);
    if c.interface_velocity {
        input.control_interface = ruckig::ControlInterface::Velocity;
    }
    input.current_position = c.p0.to_vec();
    input.current_velocity = c.v0.to_vec();
    input.current_acceleration = c.a0.to_vec();
    input.target_position = c.pf.to_vec();
    input.target_velocity = c.vf.to_vec();
    input.target_acceleration = c.af.to_vec();
    input.max_velocity = c.vmax.to_vec();
    input.max_acceleration = c.amax.to_vec();
    input.max_jerk = c.jmax.to_vec();
    let mut otg = ruckig::Ruckig::new_direct_and_offline(DOF);
    let mut traj = ruckig::Trajectory::new_direct(DOF);
    let r = otg.calculate(&mut input, &mut traj);
    assert!(
        matches!(r, ruckig::Result::Working | ruckig::Result::Finished),
        "official ruckig rejected a case: {r:?}"
    );
    (traj.get_duration(), traj)
}

#[test]
fn rsruckig_agrees_with_the_official_ruckig_on_random_cases() {
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let cases = 1200;
    let (mut worst_d, mut worst_p) = (0.0f64, 0.0f64);
    for k in 0..cases {
        let c = case(&mut rng, k);
        let (d_rs, t_rs) = rs_profile(&c);
        let (d_off, t_off) = official(&c);
        let rel = (d_rs - d_off).abs() / d_off.max(1e-12);
        worst_d = worst_d.max(rel);
        assert!(rel <= 1e-6, "case {k}: durations {d_rs} vs {d_off}");
        for s in 0..=50 {
            let t = d_off * s as f64 / 50.0;
            let mut p = rs::DataArrayOrVec::<f64, DOF>::Stack([0.0; DOF]);
            let mut section = None;
            t_rs.at_time(
                t,
                &mut Some(&mut p),
                &mut None,
                &mut None,
                &mut None,
                &mut section,
            );
            let (po, _, _) = t_off.at_time(t);
            for d in 0..DOF {
                let e = (p[d] - po[d]).abs();
                worst_p = worst_p.max(e);
                assert!(
                    e <= 1e-9,
                    "case {k}, t = {t}, dof {d}: {} vs {}",
                    p[d],
                    po[d]
                );
            }
        }
    }
    eprintln!("{cases} cases: worst duration difference {worst_d:.1e} relative, worst position {worst_p:.1e}");
}
