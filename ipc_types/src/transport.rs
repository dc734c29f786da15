//! Thin helpers over iceoryx2 publish-subscribe for [`Message`] types: open a topic's service
//! with the shared settings, publish with automatic sequence numbers and sender-side
//! validation, receive with validation and gap counting, clean up after dead nodes.
//!
//! ## Waiting instead of polling
//!
//! Beside each publish-subscribe service there is an event service
//! ([`crate::ServiceNames::event`], settings [`crate::Topic::event_qos`]). A publisher made with
//! [`MessagePublisher::with_notifier`] signals it after every message it sends; a receiver gets
//! a [`Listener`] for the topic with [`topic_listener`], attaches it to an iceoryx2 `WaitSet`
//! (`attach_notification`, next to `attach_interval` for its timers) and sleeps in
//! `wait_and_process` until a message (or a tick) arrives. On a wake-up it consumes the
//! notifications ([`drain_notifications`], else the `WaitSet` wakes again at once) and then
//! receives every waiting sample with [`MessageSubscriber::receive`] (a notification may stand
//! for several samples, and a sample may arrive before its notification).
//!
//! Notifying is opt-in because it costs a system call per message: the fixed-rate
//! executor ↔ sim topics poll and do not need it; the planner and the estimator wait on
//! `PlanRequest` and `TagDetections`.
//!
//! Plain iceoryx2 works too (the types are ordinary `ZeroCopySend` payloads); these helpers
//! only make every process do the same thing.

use core::time::Duration;

use iceoryx2::config::Config;
use iceoryx2::identifiers::UniquePublisherId;
use iceoryx2::node::{NodeListFailure, NodeState};
use iceoryx2::port::event_id::EventId;
use iceoryx2::port::listener::{Listener, ListenerCreateError, ListenerWaitError};
use iceoryx2::port::notifier::{Notifier, NotifierCreateError, NotifierNotifyError};
use iceoryx2::port::publisher::{Publisher, PublisherCreateError};
use iceoryx2::port::subscriber::{Subscriber, SubscriberCreateError};
use iceoryx2::port::update_connections::{ConnectionFailure, UpdateConnections};
use iceoryx2::port::{LoanError, ReceiveError, SendError};
use iceoryx2::prelude::{CallbackProgression, Node};
use iceoryx2::sample::Sample;
use iceoryx2::sample_mut::SampleMut;
use iceoryx2::service::builder::event::EventOpenOrCreateError;
use iceoryx2::service::builder::publish_subscribe::PublishSubscribeOpenOrCreateError;
use iceoryx2::service::port_factory::event::PortFactory as EventPortFactory;
use iceoryx2::service::port_factory::publish_subscribe::PortFactory;
use iceoryx2::service::Service;

use crate::error::MessageError;
use crate::message::{Message, SCHEMA_VERSION};
use crate::names::{ServiceNames, Topic, SAMPLE_SENT_EVENT_ID};

/// Failures of the transport helpers.
#[derive(Debug, thiserror::Error)]
pub enum TransportError {
    /// Opening or creating the service failed (e.g. a peer built with another schema: the
    /// type names differ).
    #[error("open or create service {service:?}: {source:?}")]
    Service {
        /// The service name.
        service: String,
        /// iceoryx2's error.
        source: PublishSubscribeOpenOrCreateError,
    },
    /// Opening or creating a topic's event service failed.
    #[error("open or create event service {service:?}: {source:?}")]
    EventService {
        /// The event service name.
        service: String,
        /// iceoryx2's error.
        source: EventOpenOrCreateError,
    },
    /// Creating a notifier failed.
    #[error("create notifier: {0:?}")]
    Notifier(#[from] NotifierCreateError),
    /// Creating a listener failed.
    #[error("create listener: {0:?}")]
    Listener(#[from] ListenerCreateError),
    /// The message was sent (and counted) but notifying the listeners failed.
    #[error("sample {sequence} sent, but notifying listeners failed: {source:?}")]
    Notify {
        /// Sequence number of the message that was sent.
        sequence: u64,
        /// iceoryx2's error.
        source: NotifierNotifyError,
    },
    /// Consuming a listener's notifications failed.
    #[error("consume notifications: {0:?}")]
    ListenerWait(#[from] ListenerWaitError),
    /// Creating a publisher failed.
    #[error("create publisher: {0:?}")]
    Publisher(#[from] PublisherCreateError),
    /// Creating a subscriber failed.
    #[error("create subscriber: {0:?}")]
    Subscriber(#[from] SubscriberCreateError),
    /// Loaning a sample failed.
    #[error("loan sample: {0:?}")]
    Loan(#[from] LoanError),
    /// Sending failed.
    #[error("send sample: {0:?}")]
    Send(#[from] SendError),
    /// Receiving failed.
    #[error("receive sample: {0:?}")]
    Receive(#[from] ReceiveError),
    /// Connecting a port to its peers failed.
    #[error("connect to peers: {0:?}")]
    Connect(#[from] ConnectionFailure),
    /// Listing nodes or creating this process's node failed.
    #[error("iceoryx2 node: {0}")]
    Node(String),
    /// The message to send failed validation; nothing was sent.
    #[error("refusing to send an invalid message: {0}")]
    InvalidOutgoing(MessageError),
    /// A received message failed validation; it was dropped (log it and go on).
    #[error("dropped invalid message (sequence {sequence}): {error}")]
    InvalidIncoming {
        /// The sequence number it claimed.
        sequence: u64,
        /// What was wrong.
        error: MessageError,
    },
}

/// Opens (or creates) the publish-subscribe service of `T` under `names`, with the settings of
/// [`crate::Topic::qos`].
pub fn open_service<S: Service, T: Message>(
    node: &Node<S>,
    names: &ServiceNames,
) -> Result<PortFactory<S, T, ()>, TransportError> {
    let name = names.service_name(T::TOPIC);
    let q = T::TOPIC.qos();
    node.service_builder(name)
        .publish_subscribe::<T>()
        .max_publishers(q.max_publishers)
        .max_subscribers(q.max_subscribers)
        .subscriber_max_buffer_size(q.subscriber_max_buffer_size)
        .subscriber_max_borrowed_samples(q.subscriber_max_borrowed_samples)
        .history_size(q.history_size)
        .open_or_create()
        .map_err(|source| TransportError::Service {
            service: name.as_str().to_owned(),
            source,
        })
}

/// Opens (or creates) the event service beside `topic`'s publish-subscribe service
/// (`"{prefix}/msp/<topic>/event"`), with the settings of [`Topic::event_qos`].
pub fn open_event_service<S: Service>(
    node: &Node<S>,
    names: &ServiceNames,
    topic: Topic,
) -> Result<EventPortFactory<S>, TransportError> {
    let name = names.event_service_name(topic);
    let q = topic.event_qos();
    node.service_builder(name)
        .event()
        .max_notifiers(q.max_notifiers)
        .max_listeners(q.max_listeners)
        .event_id_max_value(q.event_id_max_value)
        .open_or_create()
        .map_err(|source| TransportError::EventService {
            service: name.as_str().to_owned(),
            source,
        })
}

/// A listener on `topic`'s event service, to attach to a `WaitSet`
/// (`waitset.attach_notification(&listener)`): it wakes the waiter whenever a publisher made
/// with [`MessagePublisher::with_notifier`] sends on the topic. The listener keeps the event
/// service open on its own.
pub fn topic_listener<S: Service>(
    node: &Node<S>,
    names: &ServiceNames,
    topic: Topic,
) -> Result<Listener<S>, TransportError> {
    Ok(open_event_service(node, names, topic)?
        .listener_builder()
        .create()?)
}

/// Consumes the notifications pending on `listener` without blocking and returns how many
/// there were. Call it when a `WaitSet` reports the listener, before receiving the samples:
/// the `WaitSet` keeps waking while notifications are pending.
pub fn drain_notifications<S: Service>(listener: &Listener<S>) -> Result<u64, TransportError> {
    Ok(listener.try_wait(|_| {})?)
}

/// Loans a sample and initialises it in shared memory to the empty message (zeros, current
/// schema version) without building it on the stack.
#[allow(unsafe_code)]
pub fn loan_empty<S: Service, T: Message>(
    publisher: &Publisher<S, T, ()>,
) -> Result<SampleMut<S, T, ()>, LoanError> {
    let mut sample = publisher.loan_uninit()?;
    // Zeroes the payload in place (`MaybeUninit<T>` is `Zeroable`; no stack temporary).
    bytemuck::write_zeroes(sample.payload_mut());
    // SAFETY: the whole payload was just zeroed, and all zeros is a valid `T`: `Message`
    // requires `T: bytemuck::Zeroable` (derived, so checked at compile time). iceoryx2 has no
    // safe way to initialise a loaned sample in place, hence this one `unsafe`.
    let mut sample = unsafe { sample.assume_init() };
    sample.payload_mut().header_mut().schema_version = SCHEMA_VERSION;
    Ok(sample)
}

/// A publisher of `T` that numbers messages (`header.sequence` = 0, 1, 2, ...) and validates
/// them before sending.
#[derive(Debug)]
pub struct MessagePublisher<S: Service, T: Message> {
    publisher: Publisher<S, T, ()>,
    notifier: Option<Notifier<S>>,
    next_sequence: u64,
}

impl<S: Service, T: Message> MessagePublisher<S, T> {
    /// Creates a publisher on the service.
    pub fn new(service: &PortFactory<S, T, ()>) -> Result<Self, TransportError> {
        Ok(Self {
            publisher: service.publisher_builder().create()?,
            notifier: None,
            next_sequence: 0,
        })
    }

    /// Creates a publisher on the service that also notifies the topic's event service
    /// (`events`, from [`open_event_service`] for `T`'s topic) after each message it sends,
    /// waking receivers that wait on a `WaitSet` (see the [module docs](self)).
    pub fn with_notifier(
        service: &PortFactory<S, T, ()>,
        events: &EventPortFactory<S>,
    ) -> Result<Self, TransportError> {
        let notifier = events
            .notifier_builder()
            .default_event_id(EventId::new(SAMPLE_SENT_EVENT_ID))
            .create()?;
        Ok(Self {
            notifier: Some(notifier),
            ..Self::new(service)?
        })
    }

    /// Whether this publisher notifies after each send.
    pub fn notifies(&self) -> bool {
        self.notifier.is_some()
    }

    /// Fills a message in place in shared memory (it starts empty), stamps its schema version
    /// and sequence number, validates and sends it. Returns the sequence number used.
    pub fn send_with(
        &mut self,
        fill: impl FnOnce(&mut T) -> Result<(), MessageError>,
    ) -> Result<u64, TransportError> {
        let mut sample = loan_empty(&self.publisher)?;
        let msg = sample.payload_mut();
        fill(msg).map_err(TransportError::InvalidOutgoing)?;
        let header = msg.header_mut();
        header.schema_version = SCHEMA_VERSION;
        header.sequence = self.next_sequence;
        msg.validate().map_err(TransportError::InvalidOutgoing)?;
        sample.send()?;
        let sequence = self.next_sequence;
        self.next_sequence += 1;
        if let Some(notifier) = &self.notifier {
            // after the send, so that a woken receiver finds the sample
            notifier
                .notify()
                .map_err(|source| TransportError::Notify { sequence, source })?;
        }
        Ok(sequence)
    }

    /// Sends a copy of `msg` (byte copy into shared memory, no stack temporary), with this
    /// publisher's next sequence number.
    pub fn send_copy(&mut self, msg: &T) -> Result<u64, TransportError> {
        self.send_with(|dst| {
            // `T: bytemuck::Pod`: no padding, so a byte copy copies the whole value.
            bytemuck::bytes_of_mut(dst).copy_from_slice(bytemuck::bytes_of(msg));
            Ok(())
        })
    }

    /// The sequence number the next message will get.
    pub fn next_sequence(&self) -> u64 {
        self.next_sequence
    }

    /// The underlying iceoryx2 publisher (e.g. to send without validation in fault tests).
    pub fn raw(&self) -> &Publisher<S, T, ()> {
        &self.publisher
    }
}

/// Publishers whose last sequence number a [`MessageSubscriber`] remembers at once. A topic
/// has at most [`crate::Qos::max_publishers`] (2) at a time; the rest of the room is for
/// publishers that were replaced (a restarted process) and whose samples may still be queued.
const TRACKED_PUBLISHERS: usize = 8;

/// A subscriber of `T` that validates each received message and counts rejected and lost
/// ones (from gaps in the sequence numbers, per publisher).
#[derive(Debug)]
pub struct MessageSubscriber<S: Service, T: Message> {
    subscriber: Subscriber<S, T, ()>,
    /// Last sequence number seen from each recent publisher (iceoryx2's id of the sending
    /// port, from the sample header), most recently seen last.
    last_sequence: Vec<(UniquePublisherId, u64)>,
    rejected: u64,
    lost: u64,
}

impl<S: Service, T: Message> MessageSubscriber<S, T> {
    /// Creates a subscriber on the service.
    pub fn new(service: &PortFactory<S, T, ()>) -> Result<Self, TransportError> {
        Ok(Self {
            subscriber: service.subscriber_builder().create()?,
            last_sequence: Vec::with_capacity(TRACKED_PUBLISHERS),
            rejected: 0,
            lost: 0,
        })
    }

    /// Connects to every publisher of the service now, mapping their data segments, instead of
    /// in the next [`Self::receive`]: a real-time loop calls it before its first cycle (with
    /// `mlockall(MCL_FUTURE)` a mapping is populated and locked when it is made, milliseconds
    /// for a plan service's segment).
    pub fn update_connections(&self) -> Result<(), TransportError> {
        Ok(self.subscriber.update_connections()?)
    }

    /// The next message: `Ok(None)` when none is waiting, `Err(InvalidIncoming)` for a message
    /// that failed validation (it is dropped and counted; keep receiving).
    pub fn receive(&mut self) -> Result<Option<Sample<S, T, ()>>, TransportError> {
        let Some(sample) = self.subscriber.receive()? else {
            return Ok(None);
        };
        let msg = sample.payload();
        let sequence = msg.header().sequence;
        if let Err(error) = msg.validate() {
            self.rejected += 1;
            return Err(TransportError::InvalidIncoming { sequence, error });
        }
        self.count_gap(sample.header().publisher_id(), sequence);
        Ok(Some(sample))
    }

    /// Adds the gap between `sequence` and the last one from the same publisher to `lost`.
    /// A publisher seen for the first time starts its stream (what it sent before is unknown).
    fn count_gap(&mut self, publisher: UniquePublisherId, sequence: u64) {
        let streams = &mut self.last_sequence;
        if let Some(i) = streams.iter().position(|&(p, _)| p == publisher) {
            let (_, last) = streams.remove(i);
            if sequence > last {
                self.lost += sequence - last - 1;
            }
        } else if streams.len() == TRACKED_PUBLISHERS {
            streams.remove(0); // the publisher seen least recently
        }
        streams.push((publisher, sequence));
    }

    /// Messages dropped because they failed validation.
    pub fn rejected(&self) -> u64 {
        self.rejected
    }

    /// Messages missing from the sequences (overwritten in a full queue, or never sent).
    ///
    /// Sequence numbers are per publisher, so gaps are counted per publisher: each sample is
    /// compared with the last one from the same sending port (iceoryx2's publisher id in the
    /// sample header). Counting across publishers instead would be meaningless: with two,
    /// their interleaved numbers make gaps (and go backwards) that are no loss. A publisher's
    /// first sample starts its stream (earlier losses from it are not seen), and a message
    /// whose sequence does not increase is not counted as lost.
    pub fn lost(&self) -> u64 {
        self.lost
    }

    /// The underlying iceoryx2 subscriber.
    pub fn raw(&self) -> &Subscriber<S, T, ()> {
        &self.subscriber
    }
}

/// Result of [`cleanup_dead_nodes`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct CleanupReport {
    /// Dead nodes whose resources were removed.
    pub cleaned: u64,
    /// Dead nodes that could not be cleaned (permissions, or another process is cleaning).
    pub failed: u64,
}

/// Removes what crashed processes left behind: lists all iceoryx2 nodes under `config` and
/// removes the stale resources of the dead ones (their ports are removed from the services
/// they used, and services nobody uses any more disappear). Call it at process start, before
/// opening services, and from a supervisor after a peer died.
pub fn cleanup_dead_nodes<S: Service>(config: &Config) -> Result<CleanupReport, NodeListFailure> {
    let mut report = CleanupReport::default();
    Node::<S>::list(config, |state| {
        if let NodeState::Dead(view) = state {
            match view.blocking_remove_stale_resources(Duration::from_millis(100)) {
                Ok(_) => report.cleaned += 1,
                Err(_) => report.failed += 1,
            }
        }
        CallbackProgression::Continue
    })?;
    Ok(report)
}

/// Starts a process's iceoryx2 node as every `msp` process does: first removes what dead
/// nodes left behind ([`cleanup_dead_nodes`] under the global config), then creates the node
/// named `name` (e.g. `"planner"`, shown by `iox2 node list`). Returns the node and what was
/// cleaned.
pub fn process_node<S: Service>(name: &str) -> Result<(Node<S>, CleanupReport), TransportError> {
    let cleaned = cleanup_dead_nodes::<S>(Config::global_config())
        .map_err(|e| TransportError::Node(format!("listing nodes: {e:?}")))?;
    let node_name = iceoryx2::prelude::NodeName::new(name)
        .map_err(|e| TransportError::Node(format!("node name {name:?}: {e:?}")))?;
    let node = iceoryx2::prelude::NodeBuilder::new()
        .name(&node_name)
        .create::<S>()
        .map_err(|e| TransportError::Node(format!("create node {name:?}: {e:?}")))?;
    Ok((node, cleaned))
}
