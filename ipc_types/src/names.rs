//! Service names: one iceoryx2 publish-subscribe service per [`Topic`], all under an instance
//! prefix so that several systems (and parallel tests) share a machine without crosstalk.

use iceoryx2::constants::MAX_SERVICE_NAME_LENGTH;
use iceoryx2::prelude::ServiceName;

/// Defines [`Topic`] from one table (variant, docs, name stem), with [`Topic::ALL`], the
/// service suffixes ([`Topic::suffix`], [`Topic::event_suffix`]) and the per-topic accessors of
/// [`ServiceNames`], so that a topic's names are written once.
macro_rules! topics {
    ( $( $(#[doc = $doc:literal])+ $variant:ident => $stem:ident; )+ ) => {
        /// The services of the system, one per message type.
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
        pub enum Topic {
            $( $(#[doc = $doc])+ $variant, )+
        }

        impl Topic {
            /// All topics.
            pub const ALL: [Topic; [$(stringify!($stem)),+].len()] = [$(Topic::$variant),+];

            /// The part of the publish-subscribe service name after the instance prefix
            /// (`"/msp/tag_detections"`, ...).
            pub const fn suffix(self) -> &'static str {
                match self {
                    $( Topic::$variant => concat!("/msp/", stringify!($stem)), )+
                }
            }

            /// The part of the event service name after the instance prefix: the
            /// publish-subscribe suffix followed by `"/event"` (`"/msp/tag_detections/event"`,
            /// ...). Publishers that notify signal it after each message, so that a receiver
            /// can wait on a `WaitSet` instead of polling (see [`crate::transport`]).
            pub const fn event_suffix(self) -> &'static str {
                match self {
                    $( Topic::$variant => concat!("/msp/", stringify!($stem), "/event"), )+
                }
            }
        }

        impl ServiceNames {
            $(
                #[doc = concat!("`\"{prefix}/msp/", stringify!($stem), "\"`.")]
                pub fn $stem(&self) -> &str {
                    self.get(Topic::$variant)
                }
            )+
        }
    };
}

topics! {
    /// [`crate::TagDetections`]: sim/camera → estimator.
    TagDetections => tag_detections;
    /// [`crate::ChairEstimate`]: estimator → executor, planner.
    ChairEstimate => chair_estimate;
    /// [`crate::JointCommand`]: executor → sim/drivers.
    JointCommand => joint_command;
    /// [`crate::JointState`]: sim/drivers → executor.
    JointState => joint_state;
    /// [`crate::GripperCommand`]: executor → sim/drivers.
    GripperCommand => gripper_command;
    /// [`crate::GripperState`]: sim/drivers → executor.
    GripperState => gripper_state;
    /// [`crate::PlanRequest`]: executor → planner.
    PlanRequest => plan_request;
    /// [`crate::Plan`]: planner → executor.
    Plan => plan;
    /// [`crate::ExecutorStatus`]: executor → launcher/UI.
    ExecutorStatus => executor_status;
}

/// Queue settings of a publish-subscribe service. Every process opens a service with the same
/// settings (from [`Topic::qos`]), so whichever process comes first creates it compatibly.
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

/// Settings of the event service beside a publish-subscribe service (from
/// [`Topic::event_qos`]): one notifier per publisher, one listener per subscriber.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct EventQos {
    /// Most notifiers at once (= the topic's [`Qos::max_publishers`]).
    pub max_notifiers: usize,
    /// Most listeners at once (= the topic's [`Qos::max_subscribers`]).
    pub max_listeners: usize,
    /// Largest event id; publishers notify with event id [`SAMPLE_SENT_EVENT_ID`].
    pub event_id_max_value: usize,
}

/// The event id a notifying publisher signals after each message it sends (the only one used).
pub const SAMPLE_SENT_EVENT_ID: usize = 0;

impl Topic {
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

    /// Settings of the topic's event service: as many notifiers as publishers and listeners
    /// as subscribers, so that every port of the publish-subscribe service can have its
    /// event-side partner.
    pub const fn event_qos(self) -> EventQos {
        let q = self.qos();
        EventQos {
            max_notifiers: q.max_publishers,
            max_listeners: q.max_subscribers,
            event_id_max_value: SAMPLE_SENT_EVENT_ID,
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
        // the event suffix is the longer of a topic's two
        let n = Topic::ALL[i].event_suffix().len();
        if n > max {
            max = n;
        }
        i += 1;
    }
    max
}

/// Longest instance prefix accepted by [`ServiceNames::new`]: iceoryx2's service name limit
/// ([`MAX_SERVICE_NAME_LENGTH`]) minus the longest service suffix
/// (`"/msp/executor_status/event"`). Also re-exported as
/// [`crate::capacity::MAX_INSTANCE_PREFIX_LEN`].
pub const MAX_INSTANCE_PREFIX_LEN: usize = MAX_SERVICE_NAME_LENGTH - longest_suffix_len();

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

/// The service names of one system instance: `"{prefix}/msp/tag_detections"`, ... and the
/// event services beside them, `"{prefix}/msp/tag_detections/event"`, ...
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ServiceNames {
    prefix: String,
    names: [ServiceName; Topic::ALL.len()],
    event_names: [ServiceName; Topic::ALL.len()],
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
        let name = |suffix: &str| {
            let name = format!("{p}{suffix}");
            debug_assert!(name.len() <= MAX_SERVICE_NAME_LENGTH);
            ServiceName::new(&name).map_err(|e| NameError::Rejected {
                name: name.clone(),
                reason: e.to_string(),
            })
        };
        let mut names = Vec::with_capacity(Topic::ALL.len());
        let mut event_names = Vec::with_capacity(Topic::ALL.len());
        for t in Topic::ALL {
            names.push(name(t.suffix())?);
            event_names.push(name(t.event_suffix())?);
        }
        Ok(Self {
            prefix: p.to_owned(),
            // one name per topic was pushed, in `Topic::ALL` order (= `Topic::index`)
            names: names.try_into().expect("one name per topic"),
            event_names: event_names.try_into().expect("one name per topic"),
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

    /// The iceoryx2 name of the event service beside `topic`'s publish-subscribe service.
    pub fn event_service_name(&self, topic: Topic) -> &ServiceName {
        &self.event_names[topic.index()]
    }

    /// The name of `topic`'s event service as a string (`"{prefix}/msp/plan_request/event"`).
    pub fn event(&self, topic: Topic) -> &str {
        self.event_names[topic.index()].as_str()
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
        assert_eq!(
            n.event(Topic::PlanRequest),
            "lab2/sys_1/msp/plan_request/event"
        );
        assert_eq!(
            n.event_service_name(Topic::Plan).as_str(),
            "lab2/sys_1/msp/plan/event"
        );
        let all: std::collections::HashSet<_> = Topic::ALL
            .iter()
            .flat_map(|&t| [n.get(t), n.event(t)])
            .collect();
        assert_eq!(all.len(), 2 * Topic::ALL.len());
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
        for t in Topic::ALL {
            assert!(
                n.event(t).len() <= MAX_SERVICE_NAME_LENGTH,
                "{}",
                n.event(t)
            );
        }
        assert_eq!(
            n.event(Topic::ExecutorStatus).len(),
            MAX_SERVICE_NAME_LENGTH,
            "the longest prefix fills the longest name exactly"
        );
        assert!(matches!(
            ServiceNames::new(&format!("{longest}p")),
            Err(NameError::TooLong { .. })
        ));
    }
}
