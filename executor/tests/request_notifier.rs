//! The plan request's notification, made beside the loop (`node::RequestNotifier`): a listener
//! on the requests' event service, as the planner's `WaitSet` has one, is woken for each
//! request the cycle counted (whether the machine is executing or not), and not while none is
//! counted. (The cycle itself makes no system
//! call: `node_syscalls.rs`; the planner also wakes on its own tick, so the process tests pass
//! without the notification: this test is what shows it arrives.)

use std::time::Duration;

use executor::node::{RequestNotifier, REQUEST_NOTIFY_IDLE_POLL, REQUEST_NOTIFY_POLL};
use iceoryx2::prelude::*;
use ipc_types::{topic_listener, ServiceNames, Topic, SAMPLE_SENT_EVENT_ID};

#[test]
fn a_listener_is_woken_for_each_request_counted_and_not_otherwise() {
    let names = ServiceNames::new(&format!("execnotify_{}", std::process::id())).unwrap();
    let node = NodeBuilder::new().create::<ipc::Service>().unwrap();
    let listener = topic_listener(&node, &names, Topic::PlanRequest).unwrap();
    let notifier =
        RequestNotifier::spawn(&names, REQUEST_NOTIFY_POLL, REQUEST_NOTIFY_IDLE_POLL).unwrap();
    // nothing counted: 50 polls go by without a wake-up
    let woken = listener
        .timed_wait(|_| {}, 50 * REQUEST_NOTIFY_POLL)
        .unwrap();
    assert_eq!(woken, 0, "woken with no request counted");
    for request in 1..=3 {
        notifier.sent();
        let mut ids = Vec::new();
        let woken = listener
            .timed_wait(|e| ids.push(e.id.as_value()), Duration::from_secs(5))
            .unwrap();
        assert_eq!(woken, 1, "request {request}: {woken} wake-ups");
        assert_eq!(ids, vec![SAMPLE_SENT_EVENT_ID], "request {request}");
        // one count, one notification: nothing more follows
        let more = listener
            .timed_wait(|_| {}, 20 * REQUEST_NOTIFY_POLL)
            .unwrap();
        assert_eq!(more, 0, "request {request}: notified again");
    }
    // while the machine executes, the thread looks less often; a request still wakes it
    notifier.may_request(false);
    notifier.sent();
    let woken = listener.timed_wait(|_| {}, Duration::from_secs(5)).unwrap();
    assert_eq!(woken, 1, "not woken while executing");
    // stopping joins the thread
    drop(notifier);
}
