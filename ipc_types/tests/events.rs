//! The event services beside the publish-subscribe services, over real iceoryx2 services (one
//! unique instance prefix per test): a receiver blocked in `WaitSet::wait_and_process` wakes
//! when a notifying publisher sends, intervals fire without messages, notifying is opt-in, and
//! `lost` counts gaps per publisher.

mod common;

use std::sync::mpsc;
use std::time::{Duration, Instant};

use common::*;
use iceoryx2::prelude::*;
use iceoryx2::waitset::WaitSetRunResult;
use ipc_types::*;

/// How long a test waits for another thread before it fails (a bound on a hang, not a speed
/// goal: a working wake-up takes microseconds).
const HANG: Duration = Duration::from_secs(20);

fn new_node() -> Node<ipc::Service> {
    cleanup_dead_nodes::<ipc::Service>(Config::global_config()).unwrap();
    NodeBuilder::new().create::<ipc::Service>().unwrap()
}

fn request(id: u64) -> PlanRequest {
    let mut r = plan_request();
    r.request_id = id;
    r
}

fn assert_no_services_left(names: &ServiceNames, topic: Topic) {
    let config = Config::global_config();
    let pubsub = ipc::Service::does_exist(
        names.service_name(topic),
        config,
        MessagingPattern::PublishSubscribe,
    )
    .unwrap();
    let event = ipc::Service::does_exist(
        names.event_service_name(topic),
        config,
        MessagingPattern::Event,
    )
    .unwrap();
    assert!(!pubsub && !event, "services of {topic:?} left behind");
}

/// What the waiting thread saw.
#[derive(Debug)]
struct Woken {
    result: WaitSetRunResult,
    request_ids: Vec<u64>,
    notifications: u64,
    wake_ups: u32,
}

/// A planner-like receiver: subscribes to `PlanRequest`, attaches the topic's listener to a
/// `WaitSet`, says it is ready and sleeps in `wait_and_process` until a request arrives.
fn wait_for_one_request(names: ServiceNames, ready: mpsc::Sender<()>) -> Woken {
    let node = new_node();
    let service = open_service::<_, PlanRequest>(&node, &names).unwrap();
    let mut subscriber = MessageSubscriber::new(&service).unwrap();
    let listener = topic_listener(&node, &names, Topic::PlanRequest).unwrap();
    let waitset = WaitSetBuilder::new().create::<ipc::Service>().unwrap();
    let guard = waitset.attach_notification(&listener).unwrap();
    ready.send(()).unwrap();

    let mut request_ids = Vec::new();
    let mut notifications = 0;
    let mut wake_ups = 0;
    let result = waitset
        .wait_and_process(|id| {
            wake_ups += 1;
            assert!(id.has_event_from(&guard), "only the listener is attached");
            notifications += drain_notifications(&listener).unwrap();
            while let Some(sample) = subscriber.receive().unwrap() {
                request_ids.push(sample.payload().request_id);
            }
            if request_ids.is_empty() {
                CallbackProgression::Continue
            } else {
                CallbackProgression::Stop
            }
        })
        .unwrap();
    Woken {
        result,
        request_ids,
        notifications,
        wake_ups,
    }
}

#[test]
fn waitset_wakes_when_a_message_is_sent() {
    let names = ServiceNames::new(&unique_prefix("wake")).unwrap();
    {
        let (ready_tx, ready_rx) = mpsc::channel();
        let (done_tx, done_rx) = mpsc::channel();
        let waiter_names = names.clone();
        let waiter = std::thread::spawn(move || {
            done_tx
                .send(wait_for_one_request(waiter_names, ready_tx))
                .unwrap()
        });
        ready_rx.recv_timeout(HANG).expect("waiter ready");

        let node = new_node();
        let service = open_service::<_, PlanRequest>(&node, &names).unwrap();
        let events = open_event_service(&node, &names, Topic::PlanRequest).unwrap();
        let mut publisher = MessagePublisher::with_notifier(&service, &events).unwrap();
        assert!(publisher.notifies());
        // the waiter is (most likely) asleep by now; either way it must wake for this message
        std::thread::sleep(Duration::from_millis(50));
        assert_eq!(publisher.send_copy(&request(7)).unwrap(), 0);

        let woken = done_rx
            .recv_timeout(HANG)
            .expect("the waiter did not wake up for the message");
        waiter.join().unwrap();
        assert_eq!(woken.result, WaitSetRunResult::StopRequest);
        assert_eq!(woken.request_ids, [7]);
        assert_eq!(woken.notifications, 1);
        assert_eq!(woken.wake_ups, 1);
    }
    assert_no_services_left(&names, Topic::PlanRequest);
}

#[test]
fn interval_fires_without_messages() {
    let names = ServiceNames::new(&unique_prefix("tick")).unwrap();
    let interval = Duration::from_millis(20);
    {
        let node = new_node();
        // an estimator-like receiver: tag frames wake it, and so does its timer when none come
        let service = open_service::<_, TagDetections>(&node, &names).unwrap();
        let mut subscriber = MessageSubscriber::new(&service).unwrap();
        let listener = topic_listener(&node, &names, Topic::TagDetections).unwrap();
        let waitset = WaitSetBuilder::new().create::<ipc::Service>().unwrap();
        let frames = waitset.attach_notification(&listener).unwrap();
        let timer = waitset.attach_interval(interval).unwrap();

        let (mut ticks, mut notified, mut samples) = (0, 0, 0);
        let start = Instant::now();
        let result = waitset
            .wait_and_process(|id| {
                if id.has_event_from(&timer) {
                    ticks += 1;
                } else if id.has_event_from(&frames) {
                    notified += drain_notifications(&listener).unwrap();
                }
                while subscriber.receive().unwrap().is_some() {
                    samples += 1;
                }
                if ticks == 3 {
                    CallbackProgression::Stop
                } else {
                    CallbackProgression::Continue
                }
            })
            .unwrap();
        assert_eq!(result, WaitSetRunResult::StopRequest);
        assert_eq!((ticks, notified, samples), (3, 0, 0));
        // an interval, not a spin: three ticks cannot come before three intervals have passed
        assert!(start.elapsed() >= interval * 3 - Duration::from_millis(1));
    }
    assert_no_services_left(&names, Topic::TagDetections);
}

#[test]
fn notifying_is_opt_in() {
    let names = ServiceNames::new(&unique_prefix("optin")).unwrap();
    {
        let node = new_node();
        let service = open_service::<_, PlanRequest>(&node, &names).unwrap();
        let events = open_event_service(&node, &names, Topic::PlanRequest).unwrap();
        let listener = events.listener_builder().create().unwrap();
        let mut subscriber = MessageSubscriber::new(&service).unwrap();

        let mut quiet = MessagePublisher::new(&service).unwrap();
        assert!(!quiet.notifies());
        quiet.send_copy(&request(1)).unwrap();
        assert_eq!(drain_notifications(&listener).unwrap(), 0);

        let mut loud = MessagePublisher::with_notifier(&service, &events).unwrap();
        loud.send_copy(&request(2)).unwrap();
        loud.send_copy(&request(3)).unwrap();
        // notify() signals the listener before send_with returns
        assert_eq!(drain_notifications(&listener).unwrap(), 2);
        assert_eq!(drain_notifications(&listener).unwrap(), 0, "drained");

        let mut ids = Vec::new();
        while let Some(s) = subscriber.receive().unwrap() {
            ids.push(s.payload().request_id);
        }
        assert_eq!(ids, [1, 2, 3]);
    }
    assert_no_services_left(&names, Topic::PlanRequest);
}

#[test]
fn event_service_settings_are_shared() {
    let names = ServiceNames::new(&unique_prefix("evqos")).unwrap();
    {
        let node = new_node();
        let events = open_event_service(&node, &names, Topic::ChairEstimate).unwrap();
        let q = Topic::ChairEstimate.event_qos();
        let config = events.static_config();
        assert_eq!(config.max_notifiers(), q.max_notifiers);
        assert_eq!(config.max_listeners(), q.max_listeners);
        assert_eq!(q.max_listeners, Topic::ChairEstimate.qos().max_subscribers);
        // a second process opening it with the same settings succeeds
        let other = new_node();
        open_event_service(&other, &names, Topic::ChairEstimate).unwrap();
        // more listeners than the settings allow are refused with a clear error
        let listeners: Vec<_> = (0..q.max_listeners)
            .map(|_| events.listener_builder().create().unwrap())
            .collect();
        assert!(matches!(
            topic_listener(&node, &names, Topic::ChairEstimate),
            Err(TransportError::Listener(_))
        ));
        drop(listeners);
    }
    assert_no_services_left(&names, Topic::ChairEstimate);
}

#[test]
fn lost_counts_gaps_per_publisher() {
    let names = ServiceNames::new(&unique_prefix("lost")).unwrap();
    {
        let node = new_node();
        let service = open_service::<_, PlanRequest>(&node, &names).unwrap();
        let mut subscriber = MessageSubscriber::new(&service).unwrap();
        let mut first = MessagePublisher::new(&service).unwrap();
        let mut second = MessagePublisher::new(&service).unwrap();
        let drain = |s: &mut MessageSubscriber<_, PlanRequest>| {
            let mut seqs = Vec::new();
            while let Some(m) = s.receive().unwrap() {
                seqs.push(m.header.sequence);
            }
            seqs
        };

        first.send_copy(&request(1)).unwrap();
        assert_eq!(drain(&mut subscriber), [0]);
        // six more than the queue holds: the two oldest are overwritten (a real loss)
        let buffer = Topic::PlanRequest.qos().subscriber_max_buffer_size as u64;
        for _ in 0..buffer + 2 {
            first.send_copy(&request(1)).unwrap();
        }
        assert_eq!(drain(&mut subscriber), [3, 4, 5, 6]);
        assert_eq!(subscriber.lost(), 2);

        // a second publisher numbers from 0: interleaving the two streams is no loss
        // (received one by one, so the subscriber sees them interleaved; a single running
        // "last sequence" would count 6 lost at the 7)
        let mut seen = Vec::new();
        for use_second in [true, false, true, false] {
            let publisher = if use_second { &mut second } else { &mut first };
            publisher.send_copy(&request(2)).unwrap();
            seen.extend(drain(&mut subscriber));
        }
        assert_eq!(seen, [0, 7, 1, 8]);
        assert_eq!(subscriber.lost(), 2);
        assert_eq!(subscriber.rejected(), 0);
    }
    assert_no_services_left(&names, Topic::PlanRequest);
}
