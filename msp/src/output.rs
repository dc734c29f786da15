//! Shared pieces of command output: JSON printing and pose formatting.

use nalgebra::Isometry3;
use serde::Serialize;

/// Prints a value as pretty JSON on standard output.
pub fn print_json<T: Serialize>(value: &T) -> anyhow::Result<()> {
    println!("{}", serde_json::to_string_pretty(value)?);
    Ok(())
}

/// A pose as the CLI prints it: translation and rotation matrix.
#[derive(Serialize, Debug)]
pub struct PoseJson {
    /// x, y, z in metres.
    pub translation: [f64; 3],
    /// Row-major rotation matrix.
    pub rotation: [[f64; 3]; 3],
}

impl From<&Isometry3<f64>> for PoseJson {
    fn from(p: &Isometry3<f64>) -> Self {
        let t = p.translation.vector;
        let r = p.rotation.to_rotation_matrix();
        let m = r.matrix();
        PoseJson {
            translation: [t.x, t.y, t.z],
            rotation: [
                [m[(0, 0)], m[(0, 1)], m[(0, 2)]],
                [m[(1, 0)], m[(1, 1)], m[(1, 2)]],
                [m[(2, 0)], m[(2, 1)], m[(2, 2)]],
            ],
        }
    }
}
