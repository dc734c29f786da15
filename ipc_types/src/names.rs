//! Service names: one iceoryx2 publish-subscribe service per [`Topic`], all under an instance
//! prefix so that several systems (and parallel tests) share a machine without crosstalk.

use iceoryx2::constants::MAX_SERVICE_NAME_LENGTH;
use iceoryx2::prelude::ServiceName;

use crate::capacity::MAX_INSTANCE_PREFIX_LEN;

/// The services of the system, one per message type.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Topic {
    /// [`crate::TagDetections`]: sim/camera → estimator.
    TagDetections,
    /// [`crate::ChairEstimate`]: estimator → executor, planner.
    ChairEstimate,
    /// [`crate::JointCommand`]: executor → sim/drivers.
    JointCommand,
    /// [`crate::JointState`]: sim/drivers → executor.
    JointState,
    /// [`crate::GripperCommand`]: executor → sim/drivers.
    GripperCommand,
    /// [`crate::GripperState`]: sim/drivers → executor.
    GripperState,
    /// [`crate::PlanRequest`]: executor → planner.
    PlanRequest,
    /// [`crate::Plan`]: planner → executor.
    Plan,
    /// [`crate::ExecutorStatus`]: executor → launcher/UI.
    ExecutorStatus,
}

/// Queue settings of a service. Every process opens a service with the same settings (from
/// [`Topic::qos`]), so whichever process comes first creates it compatibly.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Qos {
    /// Most publishers at once.
    pub max_publishers: usize,
    /// Most subscribers at once.
    pub max_subscribers: usize,
    /// Samples a subscriber queues before the oldest is overwritten.
    pub subscriber_max_buffer_size: usize,
    /// Samples a subscriber may hold at once.
    pub subscriber_max_borrowed_samples: usize,
    /// Samples a late subscriber receives on connecting (the latest state).
    pub history_size: usize,
}

impl Topic {
    /// All topics.
    pub const ALL: [Topic; 9] = [
        Topic::TagDetections,
        Topic::ChairEstimate,
        Topic::JointCommand,
        Topic::JointState,
        Topic::GripperCommand,
        Topic::GripperState,
        Topic::PlanRequest,
        Topic::Plan,
        Topic::ExecutorStatus,
    ];

    /// The part of the service name after the instance prefix.
    pub const fn suffix(self) -> &'static str {
        match self {
            Topic::TagDetections => "/msp/tag_detections",
            Topic::ChairEstimate => "/msp/chair_estimate",
            Topic::JointCommand => "/msp/joint_command",
            Topic::JointState => "/msp/joint_state",
            Topic::GripperCommand => "/msp/gripper_command",
            Topic::GripperState => "/msp/gripper_state",
            Topic::PlanRequest => "/msp/plan_request",
            Topic::Plan => "/msp/plan",
            Topic::ExecutorStatus => "/msp/executor_status",
        }
    }

    /// Queue settings. State-like topics keep a history of 1 so a late subscriber gets the
    /// latest value at once; the ~1 MiB [`crate::Plan`] has small queues to bound shared memory.
    pub const fn qos(self) -> Qos {
        let (max_subscribers, buffer, history) = match self {
            Topic::TagDetections => (4, 4, 0),
            Topic::ChairEstimate => (6, 4, 1),
            Topic::JointCommand => (4, 4, 0),
            Topic::JointState => (6, 4, 1),
            Topic::GripperCommand => (4, 4, 0),
            Topic::GripperState => (6, 4, 1),
            Topic::PlanRequest => (2, 4, 0),
            Topic::Plan => (2, 2, 0),
            Topic::ExecutorStatus => (4, 8, 1),
        };
        Qos {
            max_publishers: 2,
            max_subscribers,
            subscriber_max_buffer_size: buffer,
            subscriber_max_borrowed_samples: 2,
            history_size: history,
        }
    }

    fn index(self) -> usize {
        self as usize
    }
}

const fn longest_suffix_len() -> usize {
    let mut max = 0;
    let mut i = 0;
    while i < Topic::ALL.len() {
        let n = Topic::ALL[i].suffix().len();
        if n > max {
            max = n;
        }
        i += 1;
    }
    max
}

/// Length of the longest [`Topic::suffix`].
pub(crate) const LONGEST_SUFFIX_LEN: usize = longest_suffix_len();

/// Why an instance prefix is refused.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum NameError {
    /// The prefix is empty.
    #[error("instance prefix is empty")]
    Empty,
    /// The prefix is longer than [`MAX_INSTANCE_PREFIX_LEN`].
    #[error("instance prefix is {len} bytes long, at most {max} allowed")]
    TooLong {
        /// Its length.
        len: usize,
        /// The limit.
        max: usize,
    },
    /// A character outside `A-Z a-z 0-9 _ - .` and the separator `/`.
    #[error("instance prefix has invalid character {ch:?} at byte {position}")]
    InvalidCharacter {
        /// The character.
        ch: char,
        /// Its byte offset.
        position: usize,
    },
    /// A `/` at the start or end, or two in a row.
    #[error("instance prefix {0:?}: '/' separates non-empty parts (not first, last or doubled)")]
    BadSeparator(String),
    /// Reserved for iceoryx2's internal services.
    #[error("instance prefix {0:?} starts with the reserved \"iox2\"")]
    Reserved(String),
    /// iceoryx2 refused the resulting name (should not happen after the checks above).
    #[error("iceoryx2 refused service name {name:?}: {reason}")]
    Rejected {
        /// The name.
        name: String,
        /// iceoryx2's error.
        reason: String,
    },
}

/// The service names of one system instance: `"{prefix}/msp/tag_detections"`, ...
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ServiceNames {
    prefix: String,
    names: [ServiceName; Topic::ALL.len()],
}

impl ServiceNames {
    /// Names under `instance_prefix`: non-empty, at most [`MAX_INSTANCE_PREFIX_LEN`] bytes,
    /// characters `A-Z a-z 0-9 _ - .`, parts separated by single `/` (e.g. `"lab2"`,
    /// `"test/4711_3"`), not starting with `iox2`.
    pub fn new(instance_prefix: &str) -> Result<Self, NameError> {
        let p = instance_prefix;
        if p.is_empty() {
            return Err(NameError::Empty);
        }
        if p.len() > MAX_INSTANCE_PREFIX_LEN {
            return Err(NameError::TooLong {
                len: p.len(),
                max: MAX_INSTANCE_PREFIX_LEN,
            });
        }
        if let Some((position, ch)) = p
            .char_indices()
            .find(|&(_, c)| !(c.is_ascii_alphanumeric() || matches!(c, '_' | '-' | '.' | '/')))
        {
            return Err(NameError::InvalidCharacter { ch, position });
        }
        if p.starts_with('/') || p.ends_with('/') || p.contains("//") {
            return Err(NameError::BadSeparator(p.to_owned()));
        }
        if p.starts_with("iox2") {
            return Err(NameError::Reserved(p.to_owned()));
        }
        let mut names = [ServiceName::new("x").map_err(|e| NameError::Rejected {
            name: "x".into(),
            reason: e.to_string(),
        })?; Topic::ALL.len()];
        for t in Topic::ALL {
            let name = format!("{p}{}", t.suffix());
            debug_assert!(name.len() <= MAX_SERVICE_NAME_LENGTH);
            names[t.index()] = ServiceName::new(&name).map_err(|e| NameError::Rejected {
                name: name.clone(),
                reason: e.to_string(),
            })?;
        }
        Ok(Self {
            prefix: p.to_owned(),
            names,
        })
    }

    /// The instance prefix.
    pub fn prefix(&self) -> &str {
        &self.prefix
    }

    /// The iceoryx2 service name of `topic`.
    pub fn service_name(&self, topic: Topic) -> &ServiceName {
        &self.names[topic.index()]
    }

    /// The name of `topic` as a string.
    pub fn get(&self, topic: Topic) -> &str {
        self.names[topic.index()].as_str()
    }

    /// `"{prefix}/msp/tag_detections"`.
    pub fn tag_detections(&self) -> &str {
        self.get(Topic::TagDetections)
    }
    /// `"{prefix}/msp/chair_estimate"`.
    pub fn chair_estimate(&self) -> &str {
        self.get(Topic::ChairEstimate)
    }
    /// `"{prefix}/msp/joint_command"`.
    pub fn joint_command(&self) -> &str {
        self.get(Topic::JointCommand)
    }
    /// `"{prefix}/msp/joint_state"`.
    pub fn joint_state(&self) -> &str {
        self.get(Topic::JointState)
    }
    /// `"{prefix}/msp/gripper_command"`.
    pub fn gripper_command(&self) -> &str {
        self.get(Topic::GripperCommand)
    }
    /// `"{prefix}/msp/gripper_state"`.
    pub fn gripper_state(&self) -> &str {
        self.get(Topic::GripperState)
    }
    /// `"{prefix}/msp/plan_request"`.
    pub fn plan_request(&self) -> &str {
        self.get(Topic::PlanRequest)
    }
    /// `"{prefix}/msp/plan"`.
    pub fn plan(&self) -> &str {
        self.get(Topic::Plan)
    }
    /// `"{prefix}/msp/executor_status"`.
    pub fn executor_status(&self) -> &str {
        self.get(Topic::ExecutorStatus)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_have_prefix_and_suffix() {
        let n = ServiceNames::new("lab2/sys_1").unwrap();
        assert_eq!(n.tag_detections(), "lab2/sys_1/msp/tag_detections");
        assert_eq!(n.plan(), "lab2/sys_1/msp/plan");
        assert_eq!(n.executor_status(), "lab2/sys_1/msp/executor_status");
        assert_eq!(n.service_name(Topic::JointState).as_str(), n.joint_state());
        let all: std::collections::HashSet<_> = Topic::ALL.iter().map(|&t| n.get(t)).collect();
        assert_eq!(all.len(), Topic::ALL.len());
    }

    #[test]
    fn prefixes_are_validated() {
        assert_eq!(ServiceNames::new(""), Err(NameError::Empty));
        assert!(matches!(
            ServiceNames::new("a b"),
            Err(NameError::InvalidCharacter {
                ch: ' ',
                position: 1
            })
        ));
        assert!(matches!(
            ServiceNames::new("é"),
            Err(NameError::InvalidCharacter { .. })
        ));
        for bad in ["/a", "a/", "a//b"] {
            assert!(matches!(
                ServiceNames::new(bad),
                Err(NameError::BadSeparator(_))
            ));
        }
        assert!(matches!(
            ServiceNames::new("iox2x"),
            Err(NameError::Reserved(_))
        ));
        let longest = "p".repeat(MAX_INSTANCE_PREFIX_LEN);
        let n = ServiceNames::new(&longest).unwrap();
        assert!(n.executor_status().len() <= MAX_SERVICE_NAME_LENGTH);
        assert!(matches!(
            ServiceNames::new(&format!("{longest}p")),
            Err(NameError::TooLong { .. })
        ));
    }
}
