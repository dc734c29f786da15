//! Serial chains cut out of the tree for the solvers: forward kinematics of the tip and the
//! geometric Jacobian, with fixed joints folded into the moving ones so the inner loops touch
//! only what moves.

use nalgebra::{Isometry3, Matrix6xX, Unit, Vector3, Vector6};

use crate::error::ModelError;
use crate::tree::{JointKind, JointLimits, RobotModel};

/// Most variables a [`Chain`] may have; solvers keep fixed-size workspaces of this size.
pub const MAX_CHAIN_DOF: usize = 12;

#[derive(Clone, Debug)]
struct Segment {
    /// Fixed transform from the previous moving joint's frame to this joint's frame.
    pre: Isometry3<f64>,
    axis: Unit<Vector3<f64>>,
    prismatic: bool,
    /// Index of the chain variable that drives this joint.
    var: usize,
    multiplier: f64,
    offset: f64,
}

/// A moving joint's axis and origin in the chain base frame, for one Jacobian evaluation.
#[derive(Clone, Copy, Default)]
struct JointFrame {
    axis: Vector3<f64>,
    origin: Vector3<f64>,
    prismatic: bool,
    var: usize,
    multiplier: f64,
}

/// A serial chain from a base link to a tip link of a [`RobotModel`].
///
/// Its variables are the model variables that drive joints on the path, in path order; a mimic
/// joint on the path counts towards its leader. Joint values passed to a chain are chain
/// variables, not whole-model vectors.
#[derive(Clone, Debug)]
pub struct Chain {
    base: String,
    tip: String,
    segments: Vec<Segment>,
    tail: Isometry3<f64>,
    variable_indices: Vec<usize>,
    variable_names: Vec<String>,
    limits: Vec<JointLimits>,
    continuous: Vec<bool>,
}

impl RobotModel {
    /// The serial chain from link `base` to link `tip`.
    pub fn chain(&self, base: &str, tip: &str) -> Result<Chain, ModelError> {
        let base_id = self.link_id(base)?;
        let tip_id = self.link_id(tip)?;
        let path = self.path(base_id, tip_id)?;
        let mut segments = Vec::new();
        let mut pre = Isometry3::identity();
        let mut variable_indices: Vec<usize> = Vec::new();
        for jid in path {
            let j = &self.joints()[jid.0];
            if j.kind == JointKind::Fixed {
                pre *= j.origin;
                continue;
            }
            let (model_var, multiplier, offset) = match (j.variable, j.mimic) {
                (Some(v), _) => (v, 1.0, 0.0),
                (None, Some(m)) => match self.joints()[m.leader.0].variable {
                    Some(v) => (v, m.multiplier, m.offset),
                    None => continue,
                },
                (None, None) => continue,
            };
            let var = match variable_indices.iter().position(|&v| v == model_var) {
                Some(p) => p,
                None => {
                    variable_indices.push(model_var);
                    variable_indices.len() - 1
                }
            };
            segments.push(Segment {
                pre: pre * j.origin,
                axis: j.axis,
                prismatic: j.kind == JointKind::Prismatic,
                var,
                multiplier,
                offset,
            });
            pre = Isometry3::identity();
        }
        if variable_indices.len() > MAX_CHAIN_DOF || segments.len() > 2 * MAX_CHAIN_DOF {
            return Err(ModelError::ChainTooLong {
                base: base.into(),
                tip: tip.into(),
                dof: variable_indices.len(),
                max: MAX_CHAIN_DOF,
            });
        }
        let vars = self.variables();
        Ok(Chain {
            base: base.to_string(),
            tip: tip.to_string(),
            segments,
            tail: pre,
            variable_names: variable_indices
                .iter()
                .map(|&v| vars[v].name.clone())
                .collect(),
            limits: variable_indices.iter().map(|&v| vars[v].limits).collect(),
            continuous: variable_indices
                .iter()
                .map(|&v| vars[v].continuous)
                .collect(),
            variable_indices,
        })
    }
}

impl Chain {
    /// Name of the base link.
    pub fn base(&self) -> &str {
        &self.base
    }

    /// Name of the tip link.
    pub fn tip(&self) -> &str {
        &self.tip
    }

    /// Number of chain variables.
    pub fn dof(&self) -> usize {
        self.variable_indices.len()
    }

    /// For each chain variable, its index in the model's joint vector.
    pub fn variable_indices(&self) -> &[usize] {
        &self.variable_indices
    }

    /// Names of the chain variables.
    pub fn variable_names(&self) -> &[String] {
        &self.variable_names
    }

    /// Limits of the chain variables.
    pub fn limits(&self) -> &[JointLimits] {
        &self.limits
    }

    /// Which chain variables are continuous joints (no limits, wrap around).
    pub fn continuous(&self) -> &[bool] {
        &self.continuous
    }

    /// Chain variables drawn uniformly within the limits (continuous joints over one turn),
    /// written into `out` (at least [`dof`](Self::dof) long).
    pub fn random_configuration_into(&self, rng: &mut impl rand::Rng, out: &mut [f64]) {
        for ((o, l), &c) in out.iter_mut().zip(&self.limits).zip(&self.continuous) {
            *o = crate::tree::sample_variable(l, c, rng);
        }
    }

    /// Chain variables drawn uniformly within the limits.
    pub fn random_configuration(&self, rng: &mut impl rand::Rng) -> Vec<f64> {
        let mut q = vec![0.0; self.dof()];
        self.random_configuration_into(rng, &mut q);
        q
    }

    /// Copies the chain variables out of a whole-model joint vector.
    pub fn extract(&self, model_q: &[f64], out: &mut [f64]) {
        for (o, &i) in out.iter_mut().zip(&self.variable_indices) {
            *o = model_q[i];
        }
    }

    /// Writes chain variables into a whole-model joint vector.
    pub fn insert(&self, q: &[f64], model_q: &mut [f64]) {
        for (&v, &i) in q.iter().zip(&self.variable_indices) {
            model_q[i] = v;
        }
    }

    /// Checks chain variables: length, finite, within limits.
    pub fn check(&self, q: &[f64]) -> Result<(), ModelError> {
        if q.len() != self.dof() {
            return Err(ModelError::WrongLength {
                expected: self.dof(),
                got: q.len(),
            });
        }
        for ((name, l), &value) in self.variable_names.iter().zip(&self.limits).zip(q) {
            if !value.is_finite() {
                return Err(ModelError::NonFiniteValue {
                    joint: name.clone(),
                    value,
                });
            }
            if !l.contains(value, 1e-9) {
                return Err(ModelError::OutOfLimits {
                    joint: name.clone(),
                    value,
                    lower: l.lower,
                    upper: l.upper,
                });
            }
        }
        Ok(())
    }

    #[inline]
    fn segment_motion(s: &Segment, q: &[f64]) -> Isometry3<f64> {
        let value = s.multiplier * q[s.var] + s.offset;
        if s.prismatic {
            Isometry3::from_parts(
                nalgebra::Translation3::from(s.axis.into_inner() * value),
                nalgebra::UnitQuaternion::identity(),
            )
        } else {
            Isometry3::from_parts(
                nalgebra::Translation3::identity(),
                nalgebra::UnitQuaternion::from_axis_angle(&s.axis, value),
            )
        }
    }

    /// Pose of the tip in the base frame. `q` holds the chain variables.
    #[inline]
    pub fn fk(&self, q: &[f64]) -> Isometry3<f64> {
        debug_assert_eq!(q.len(), self.dof());
        let mut pose = Isometry3::identity();
        for s in &self.segments {
            pose = pose * s.pre * Self::segment_motion(s, q);
        }
        pose * self.tail
    }

    /// Tip pose and geometric Jacobian (rows: linear velocity, then angular velocity, both in
    /// the base frame; one column per chain variable), written into `columns` without
    /// allocating. `columns` needs at least [`dof`](Self::dof) entries.
    #[inline]
    pub fn fk_jacobian_into(&self, q: &[f64], columns: &mut [Vector6<f64>]) -> Isometry3<f64> {
        debug_assert_eq!(q.len(), self.dof());
        for c in columns.iter_mut().take(self.dof()) {
            *c = Vector6::zeros();
        }
        // First pass: joint frames and axes in the base frame; store axis and origin in the
        // column temporarily, then fold in the tip position once it is known.
        let mut pose = Isometry3::identity();
        let mut frames = [JointFrame::default(); MAX_CHAIN_DOF * 2];
        let n = self.segments.len().min(frames.len());
        for (k, s) in self.segments.iter().take(n).enumerate() {
            pose *= s.pre;
            let axis = pose.rotation * s.axis.into_inner();
            frames[k] = JointFrame {
                axis,
                origin: pose.translation.vector,
                prismatic: s.prismatic,
                var: s.var,
                multiplier: s.multiplier,
            };
            pose *= Self::segment_motion(s, q);
        }
        let tip = pose * self.tail;
        let p_tip = tip.translation.vector;
        for f in frames.iter().take(n) {
            let col = &mut columns[f.var];
            if f.prismatic {
                col.fixed_rows_mut::<3>(0).axpy(f.multiplier, &f.axis, 1.0);
            } else {
                let lin = f.axis.cross(&(p_tip - f.origin));
                col.fixed_rows_mut::<3>(0).axpy(f.multiplier, &lin, 1.0);
                col.fixed_rows_mut::<3>(3).axpy(f.multiplier, &f.axis, 1.0);
            }
        }
        tip
    }

    /// The geometric Jacobian as a 6 x dof matrix (linear rows first), in the base frame.
    pub fn jacobian(&self, q: &[f64]) -> Matrix6xX<f64> {
        let mut cols = [Vector6::zeros(); MAX_CHAIN_DOF];
        self.fk_jacobian_into(q, &mut cols);
        Matrix6xX::from_columns(&cols[..self.dof()])
    }
}
