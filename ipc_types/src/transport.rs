//! Thin helpers over iceoryx2 publish-subscribe for [`Message`] types: open a topic's service
//! with the shared settings, publish with automatic sequence numbers and sender-side
//! validation, receive with validation and gap counting, clean up after dead nodes.
//!
//! Plain iceoryx2 works too (the types are ordinary `ZeroCopySend` payloads); these helpers
//! only make every process do the same thing.

use core::time::Duration;

use iceoryx2::config::Config;
use iceoryx2::node::{NodeListFailure, NodeState};
use iceoryx2::port::publisher::{Publisher, PublisherCreateError};
use iceoryx2::port::subscriber::{Subscriber, SubscriberCreateError};
use iceoryx2::port::{LoanError, ReceiveError, SendError};
use iceoryx2::prelude::{CallbackProgression, Node};
use iceoryx2::sample::Sample;
use iceoryx2::sample_mut::SampleMut;
use iceoryx2::service::builder::publish_subscribe::PublishSubscribeOpenOrCreateError;
use iceoryx2::service::port_factory::publish_subscribe::PortFactory;
use iceoryx2::service::Service;

use crate::error::MessageError;
use crate::message::{Message, SCHEMA_VERSION};
use crate::names::ServiceNames;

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
    next_sequence: u64,
}

impl<S: Service, T: Message> MessagePublisher<S, T> {
    /// Creates a publisher on the service.
    pub fn new(service: &PortFactory<S, T, ()>) -> Result<Self, TransportError> {
        Ok(Self {
            publisher: service.publisher_builder().create()?,
            next_sequence: 0,
        })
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
        self.next_sequence += 1;
        Ok(self.next_sequence - 1)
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

/// A subscriber of `T` that validates each received message and counts rejected and lost
/// ones (from gaps in the sequence numbers of a single publisher).
#[derive(Debug)]
pub struct MessageSubscriber<S: Service, T: Message> {
    subscriber: Subscriber<S, T, ()>,
    last_sequence: Option<u64>,
    rejected: u64,
    lost: u64,
}

impl<S: Service, T: Message> MessageSubscriber<S, T> {
    /// Creates a subscriber on the service.
    pub fn new(service: &PortFactory<S, T, ()>) -> Result<Self, TransportError> {
        Ok(Self {
            subscriber: service.subscriber_builder().create()?,
            last_sequence: None,
            rejected: 0,
            lost: 0,
        })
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
        if let Some(last) = self.last_sequence {
            if sequence > last {
                self.lost += sequence - last - 1;
            }
        }
        self.last_sequence = Some(sequence);
        Ok(Some(sample))
    }

    /// Messages dropped because they failed validation.
    pub fn rejected(&self) -> u64 {
        self.rejected
    }

    /// Messages missing from the sequence (overwritten in a full queue, or never sent). Only
    /// meaningful with one publisher per service.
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
