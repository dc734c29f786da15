//! A URDF damaged anywhere (a character dropped, replaced or inserted, the file cut short) loads
//! or fails with an error; it never panics, and what loads is a consistent tree.

use model::RobotModel;
use proptest::prelude::*;

const CHAIR: &str = include_str!("../../assets/folding_chair.urdf");

fn damage(text: &str, edits: &[(usize, u8, u8)]) -> String {
    let mut bytes = text.as_bytes().to_vec();
    for &(at, kind, c) in edits {
        if bytes.is_empty() {
            break;
        }
        let i = at % bytes.len();
        let c = b"<>/=\"' 0123456789.-eNaIfx"[(c as usize) % 25];
        match kind % 4 {
            0 => {
                bytes.remove(i);
            }
            1 => bytes[i] = c,
            2 => bytes.insert(i, c),
            _ => bytes.truncate(i),
        }
    }
    String::from_utf8_lossy(&bytes).into_owned()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(300))]

    #[test]
    fn damaged_chair_urdf_never_panics(edits in prop::collection::vec((any::<usize>(), any::<u8>(), any::<u8>()), 1..6)) {
        let text = damage(CHAIR, &edits);
        if let Ok(m) = RobotModel::from_urdf_str(&text) {
            // Whatever loads is a tree whose FK runs and whose limits are ordered.
            let q = m.zero_configuration();
            prop_assert_eq!(m.link_poses(&q).len(), m.links().len());
            for v in m.variables() {
                prop_assert!(v.limits.lower <= v.limits.upper);
            }
        }
    }

    #[test]
    fn any_joint_values_are_checked_not_panicked_on(values in prop::collection::vec(prop_oneof![
        any::<f64>(),
        Just(f64::NAN),
        Just(f64::INFINITY),
        -4.0f64..4.0,
    ], 0..4)) {
        let m = RobotModel::from_urdf_str(CHAIR).unwrap();
        let seat = m.link_id("chair_seat").unwrap();
        match m.link_pose(&values, seat) {
            Ok(p) => prop_assert!(p.translation.vector.iter().all(|x| x.is_finite())),
            Err(e) => prop_assert!(!e.to_string().is_empty()),
        }
    }
}
