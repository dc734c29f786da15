//! The executor's exchange with the planner, made beside the loop (`node::PlanLink`): each
//! request the cycle hands over is published (a subscriber on the requests' service receives
//! it as it was) and wakes a listener on the requests' event service, as the planner's
//! `WaitSet` has one, once, whether the machine is executing or not, and nothing wakes it
//! while no request is handed over; the plans a publisher sends are received, validated, and
//! handed to the cycle in buffers made at start-up, the newest only, with invalid ones
//! counted, and given back buffers are filled again; a request the queue has no room for is
//! refused, not sent late. (The cycle itself makes no system call:
//! `node_syscalls.rs`; the planner also wakes on its own tick, so the process tests pass
//! without the notification: this test is what shows it arrives.)

mod common;

use std::time::Duration;

use executor::node::{PlanLink, PLAN_LINK_IDLE_POLL, PLAN_LINK_POLL};
use iceoryx2::prelude::*;
use ipc_types::{
    open_service, topic_listener, Message, MessagePublisher, MessageSubscriber, Plan, PlanRequest,
    PlanStatus, ServiceNames, Topic, SAMPLE_SENT_EVENT_ID,
};

fn names(tag: &str) -> ServiceNames {
    ServiceNames::new(&format!("execlink{tag}_{}", std::process::id())).unwrap()
}

#[test]
fn each_request_handed_over_is_published_and_wakes_the_listener_once() {
    let names = names("req");
    let node = NodeBuilder::new().create::<ipc::Service>().unwrap();
    let listener = topic_listener(&node, &names, Topic::PlanRequest).unwrap();
    let mut requests =
        MessageSubscriber::new(&open_service::<_, PlanRequest>(&node, &names).unwrap()).unwrap();
    let link = PlanLink::spawn(&names, PLAN_LINK_POLL, PLAN_LINK_IDLE_POLL).unwrap();
    // nothing handed over: 50 polls go by without a wake-up
    let woken = listener.timed_wait(|_| {}, 50 * PLAN_LINK_POLL).unwrap();
    assert_eq!(woken, 0, "woken with no request");
    for id in 1..=3u64 {
        let r = PlanRequest {
            request_id: id,
            goal_angle: 0.25 * id as f64,
            ..Default::default()
        };
        assert!(link.send_request(&r), "request {id} refused");
        let mut ids = Vec::new();
        let woken = listener
            .timed_wait(|e| ids.push(e.id.as_value()), Duration::from_secs(5))
            .unwrap();
        assert_eq!(woken, 1, "request {id}: {woken} wake-ups");
        assert_eq!(ids, vec![SAMPLE_SENT_EVENT_ID], "request {id}");
        let got = requests
            .receive()
            .unwrap()
            .expect("the request was published");
        assert_eq!(got.payload().request_id, id);
        assert_eq!(got.payload().goal_angle, r.goal_angle);
        drop(got);
        // one request, one notification: nothing more follows
        let more = listener.timed_wait(|_| {}, 20 * PLAN_LINK_POLL).unwrap();
        assert_eq!(more, 0, "request {id}: notified again");
        assert!(
            requests.receive().unwrap().is_none(),
            "request {id}: sent twice"
        );
    }
    assert_eq!(link.sent(), 3);
    // while the machine executes, the thread looks less often; a request still goes out
    link.may_request(false);
    assert!(link.send_request(&PlanRequest::default()));
    let woken = listener.timed_wait(|_| {}, Duration::from_secs(5)).unwrap();
    assert_eq!(woken, 1, "not woken while executing");
    assert_eq!(link.send_failures(), 0);
    // stopping joins the thread
    drop(link);
}

/// Waits up to 5 s for the link to have received `count` plans in all.
fn wait_received(link: &PlanLink, count: u64) {
    common::wait_for(
        PLAN_LINK_POLL,
        || (link.received() >= count).then_some(()),
        || format!("plan {count} not received"),
    );
}

/// Waits up to 5 s for the link to hand over a plan.
fn wait_plan(link: &PlanLink) -> Box<Plan> {
    common::wait_for(
        PLAN_LINK_POLL,
        || link.take_plan(),
        || "no plan handed over".into(),
    )
}

#[test]
fn plans_are_received_beside_the_loop_and_handed_over_newest_first_in_recycled_buffers() {
    let names = names("plan");
    let node = NodeBuilder::new().create::<ipc::Service>().unwrap();
    let link = PlanLink::spawn(&names, PLAN_LINK_POLL, PLAN_LINK_IDLE_POLL).unwrap();
    assert!(link.take_plan().is_none(), "a plan before any was sent");
    // a planner that comes up after the link: its publisher is met by the link's thread
    let mut plans =
        MessagePublisher::new(&open_service::<_, Plan>(&node, &names).unwrap()).unwrap();
    let mut p = Plan::new_boxed();
    let mut received = Vec::new();
    for round in 0..6u64 {
        p.begin(100 + round, PlanStatus::Ok, &[]).unwrap();
        plans.send_copy(&p).unwrap();
        let got = wait_plan(&link);
        assert_eq!(got.request_id, 100 + round, "round {round}");
        assert_eq!(got.status(), Some(PlanStatus::Ok));
        received.push(&*got as *const Plan as usize);
        // the cycle gives the buffer back (after the executor swapped its own into it)
        link.give_back(got);
    }
    // six plans through the two buffers made at start-up: they were filled again
    received.sort_unstable();
    received.dedup();
    assert!(
        received.len() <= 2,
        "{} buffers for six plans",
        received.len()
    );
    // two plans before the cycle looks: only the newer is handed over (each landed in its own
    // buffer, the older went back unread)
    link.may_request(true);
    let before = link.received();
    for (k, (id, status)) in [(200, PlanStatus::Ok), (201, PlanStatus::Infeasible)]
        .into_iter()
        .enumerate()
    {
        p.begin(id, status, &[]).unwrap();
        plans.send_copy(&p).unwrap();
        // the thread has it in a buffer before the next is sent
        wait_received(&link, before + k as u64 + 1);
    }
    let got = wait_plan(&link);
    assert_eq!(got.request_id, 201);
    assert!(
        link.take_plan().is_none(),
        "the older plan was handed over too"
    );
    link.give_back(got);
    // an invalid plan is counted and not handed over
    let rejected = link.rejected();
    let mut bad = ipc_types::loan_empty(plans.raw()).unwrap();
    bad.payload_mut().header_mut().schema_version = ipc_types::SCHEMA_VERSION + 1;
    assert!(bad.payload().validate().is_err());
    bad.send().unwrap();
    common::wait_for(
        PLAN_LINK_POLL,
        || (link.rejected() != rejected).then_some(()),
        || "the invalid plan was not counted".into(),
    );
    assert_eq!(link.rejected(), rejected + 1);
    assert!(
        link.take_plan().is_none(),
        "an invalid plan was handed over"
    );
}

/// A request the link's queue has no room for is refused (the ports count it in the report's
/// `requests_not_sent`, and the plan timeout answers it), not sent late: with the thread asleep
/// for its first second, four requests fit and the fifth is refused; once the thread wakes it
/// sends the four and the queue takes requests again.
#[test]
fn a_request_the_queue_has_no_room_for_is_refused() {
    let names = names("full");
    let node = NodeBuilder::new().create::<ipc::Service>().unwrap();
    let mut requests =
        MessageSubscriber::new(&open_service::<_, PlanRequest>(&node, &names).unwrap()).unwrap();
    let link = PlanLink::spawn(&names, Duration::from_secs(1), Duration::from_secs(1)).unwrap();
    for id in 1..=4u64 {
        let r = PlanRequest {
            request_id: id,
            ..Default::default()
        };
        assert!(link.send_request(&r), "request {id} refused");
    }
    let fifth = PlanRequest {
        request_id: 5,
        ..Default::default()
    };
    assert!(!link.send_request(&fifth), "a fifth request fitted");
    common::wait_for(
        Duration::from_millis(10),
        || (link.sent() >= 4).then_some(()),
        || "the four were not sent".into(),
    );
    let mut ids = Vec::new();
    while let Some(s) = requests.receive().unwrap() {
        ids.push(s.payload().request_id);
    }
    assert_eq!(ids, vec![1, 2, 3, 4]);
    assert!(link.send_request(&fifth), "the queue takes requests again");
}
