//! Real round trips over iceoryx2 shared memory (`ipc` service type), one unique instance
//! prefix per test, checking that nothing is left behind.

mod common;

use common::*;
use iceoryx2::prelude::*;
use ipc_types::*;

fn node() -> Node<ipc::Service> {
    // remove what crashed earlier runs left behind (never touches live nodes)
    cleanup_dead_nodes::<ipc::Service>(Config::global_config()).unwrap();
    NodeBuilder::new().create::<ipc::Service>().unwrap()
}

fn assert_no_services_left(names: &ServiceNames) {
    for t in Topic::ALL {
        let exists = ipc::Service::does_exist(
            names.service_name(t),
            Config::global_config(),
            MessagingPattern::PublishSubscribe,
        )
        .unwrap();
        assert!(!exists, "service {} left behind", names.get(t));
    }
}

fn roundtrip<T: Message + PartialEq>(names: &ServiceNames, node: &Node<ipc::Service>, msgs: &[&T]) {
    let service = open_service::<_, T>(node, names).unwrap();
    let mut publisher = MessagePublisher::new(&service).unwrap();
    let mut subscriber = MessageSubscriber::new(&service).unwrap();
    for (i, m) in msgs.iter().enumerate() {
        assert_eq!(publisher.send_copy(m).unwrap(), i as u64);
        let sample = subscriber.receive().unwrap().expect("sample delivered");
        let got = sample.payload();
        got.validate().unwrap();
        assert_eq!(got.header().sequence, i as u64);
        // intact apart from the sequence number the publisher stamped
        let mut expected = m.boxed_copy();
        expected.header_mut().sequence = i as u64;
        assert!(*got == *expected, "{} {i} changed in transit", T::NAME);
    }
    assert!(subscriber.receive().unwrap().is_none());
    assert_eq!((subscriber.lost(), subscriber.rejected()), (0, 0));
}

#[test]
fn every_message_type_round_trips() {
    let names = ServiceNames::new(&unique_prefix("all")).unwrap();
    {
        let node = node();
        roundtrip(
            &names,
            &node,
            &[&tag_detections(), &TagDetections::default()],
        );
        roundtrip(
            &names,
            &node,
            &[&chair_estimate(), &ChairEstimate::default()],
        );
        roundtrip(
            &names,
            &node,
            &[&joint_state(15), &joint_state(3), &joint_state(32)],
        );
        roundtrip(&names, &node, &[&joint_command(15)]);
        roundtrip(&names, &node, &[&gripper_state()]);
        roundtrip(&names, &node, &[&gripper_command()]);
        roundtrip(&names, &node, &[&plan_request()]);
        roundtrip(&names, &node, &[&*plan(), &*Plan::new_boxed()]);
        roundtrip(&names, &node, &[&executor_status()]);
    }
    assert_no_services_left(&names);
}

#[test]
fn plan_is_built_in_shared_memory() {
    let names = ServiceNames::new(&unique_prefix("plan")).unwrap();
    {
        let node = node();
        let service = open_service::<_, Plan>(&node, &names).unwrap();
        let mut publisher = MessagePublisher::new(&service).unwrap();
        let mut subscriber = MessageSubscriber::new(&service).unwrap();
        let expected = plan();
        publisher
            .send_with(|p| {
                p.header.stamp = 3.0;
                p.begin(42, PlanStatus::Ok, expected.joint_ids())?;
                for (s, step) in expected.steps().iter().enumerate() {
                    p.push_step(
                        step.kind().unwrap(),
                        step.arm(),
                        step.grasp(),
                        step.chair_from,
                        step.chair_to,
                        expected.step_rows(s).unwrap(),
                    )?;
                }
                Ok(())
            })
            .unwrap();
        let sample = subscriber.receive().unwrap().unwrap();
        assert!(*sample.payload() == *expected);
        // a builder error refuses to send
        let r = publisher.send_with(|p| {
            p.begin(43, PlanStatus::Ok, &[0, 0])?;
            Ok(())
        });
        assert!(matches!(
            r,
            Err(TransportError::InvalidOutgoing(
                MessageError::Duplicate { .. }
            ))
        ));
        assert!(subscriber.receive().unwrap().is_none());
    }
    assert_no_services_left(&names);
}

#[test]
fn corrupted_messages_are_rejected_on_receipt() {
    let names = ServiceNames::new(&unique_prefix("corrupt")).unwrap();
    {
        let node = node();
        let service = open_service::<_, JointState>(&node, &names).unwrap();
        let publisher = MessagePublisher::new(&service).unwrap();
        let mut subscriber = MessageSubscriber::new(&service).unwrap();
        // the validating publisher refuses; bypass it as a faulty peer would
        let raw = publisher.raw();
        let mut nan = joint_state(7);
        nan.positions[6] = f64::NAN;
        nan.header.sequence = 0;
        let mut too_many = joint_state(7);
        too_many.count = 1000;
        too_many.header.sequence = 1;
        let mut good = joint_state(7);
        good.header.sequence = 3; // one message "lost"
        for m in [nan, too_many, good] {
            raw.loan_uninit().unwrap().write_payload(m).send().unwrap();
        }
        match subscriber.receive() {
            Err(TransportError::InvalidIncoming { sequence: 0, error }) => {
                assert_eq!(error.field().to_string(), "JointState.positions[6]")
            }
            other => panic!("expected rejection, got {other:?}"),
        }
        match subscriber.receive() {
            Err(TransportError::InvalidIncoming {
                sequence: 1,
                error: MessageError::CountAboveCapacity { count: 1000, .. },
            }) => {}
            other => panic!("expected rejection, got {other:?}"),
        }
        let ok = subscriber.receive().unwrap().unwrap();
        assert_eq!(ok.positions(), good.positions());
        assert_eq!(subscriber.rejected(), 2);
        drop(ok);
        assert!(subscriber.receive().unwrap().is_none());

        // and the validating publisher never sends it
        let mut publisher = publisher;
        assert!(matches!(
            publisher.send_copy(&nan),
            Err(TransportError::InvalidOutgoing(
                MessageError::NotFinite { .. }
            ))
        ));
        assert!(subscriber.receive().unwrap().is_none());
    }
    assert_no_services_left(&names);
}

#[test]
fn instances_do_not_cross_talk() {
    let a = ServiceNames::new(&unique_prefix("a")).unwrap();
    let b = ServiceNames::new(&unique_prefix("b")).unwrap();
    {
        let node = node();
        let sa = open_service::<_, ChairEstimate>(&node, &a).unwrap();
        let sb = open_service::<_, ChairEstimate>(&node, &b).unwrap();
        let mut pa = MessagePublisher::new(&sa).unwrap();
        let mut sub_b = MessageSubscriber::new(&sb).unwrap();
        let mut sub_a = MessageSubscriber::new(&sa).unwrap();
        pa.send_copy(&chair_estimate()).unwrap();
        assert!(sub_b.receive().unwrap().is_none());
        assert!(sub_a.receive().unwrap().is_some());
    }
    assert_no_services_left(&a);
    assert_no_services_left(&b);
}

#[test]
fn late_subscriber_gets_latest_state() {
    let names = ServiceNames::new(&unique_prefix("history")).unwrap();
    {
        let node = node();
        let service = open_service::<_, JointState>(&node, &names).unwrap();
        let mut publisher = MessagePublisher::new(&service).unwrap();
        publisher.send_copy(&joint_state(2)).unwrap();
        publisher.send_copy(&joint_state(3)).unwrap();
        let mut late = MessageSubscriber::new(&service).unwrap();
        publisher.send_copy(&joint_state(4)).unwrap(); // delivers history on this update
        let first = late.receive().unwrap().unwrap();
        assert_eq!(first.len(), 3, "history of 1 gives the latest state first");
    }
    assert_no_services_left(&names);
}
