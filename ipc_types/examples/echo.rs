//! Publisher and subscriber of `JointState` over iceoryx2, in two threads of one process
//! (each with its own node, as two processes would have).
//!
//! ```text
//! cargo run -p ipc_types --example echo -- [instance_prefix] [count]
//! ```

use std::time::Duration;

use iceoryx2::prelude::*;
use ipc_types::{
    cleanup_dead_nodes, open_service, JointState, MessagePublisher, MessageSubscriber,
    ServiceNames, TransportError,
};

const PERIOD: Duration = Duration::from_millis(10);

fn publish(names: ServiceNames, count: u64) -> Result<(), Box<dyn std::error::Error>> {
    let node = NodeBuilder::new()
        .name(&"echo_publisher".try_into()?)
        .create::<ipc::Service>()?;
    let service = open_service::<_, JointState>(&node, &names)?;
    let mut publisher = MessagePublisher::new(&service)?;
    // give the subscriber time to connect (JointState keeps a history of 1 anyway)
    std::thread::sleep(Duration::from_millis(50));
    for i in 0..count {
        let t = i as f64 * PERIOD.as_secs_f64();
        let q: Vec<f64> = (0..7).map(|j| (t + j as f64).sin()).collect();
        let v: Vec<f64> = (0..7).map(|j| (t + j as f64).cos()).collect();
        // built in place in shared memory; stamped with the next sequence number
        let seq = publisher.send_with(|m| {
            *m = JointState::from_slice(t, &q, &v)?;
            Ok(())
        })?;
        println!("sent     #{seq} t={t:.2}");
        node.wait(PERIOD)?;
    }
    Ok(())
}

fn subscribe(names: ServiceNames, count: u64) -> Result<(), Box<dyn std::error::Error>> {
    let node = NodeBuilder::new()
        .name(&"echo_subscriber".try_into()?)
        .create::<ipc::Service>()?;
    let service = open_service::<_, JointState>(&node, &names)?;
    let mut subscriber = MessageSubscriber::new(&service)?;
    let mut received = 0;
    let deadline = std::time::Instant::now() + PERIOD * (count as u32 + 100);
    while received < count && std::time::Instant::now() < deadline {
        loop {
            match subscriber.receive() {
                Ok(Some(sample)) => {
                    let js = sample.payload();
                    println!(
                        "received #{} t={:.2} q0={:+.3} ({} joints)",
                        js.header.sequence,
                        js.header.stamp,
                        js.positions()[0],
                        js.len()
                    );
                    received += 1;
                }
                Ok(None) => break,
                Err(TransportError::InvalidIncoming { sequence, error }) => {
                    eprintln!("dropped invalid message #{sequence}: {error}");
                }
                Err(e) => return Err(e.into()),
            }
        }
        node.wait(PERIOD / 2)?;
    }
    println!(
        "received {received}/{count}, lost {}, rejected {}",
        subscriber.lost(),
        subscriber.rejected()
    );
    Ok(())
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let prefix = args
        .next()
        .unwrap_or_else(|| format!("echo_{}", std::process::id()));
    let count: u64 = args.next().map(|s| s.parse()).transpose()?.unwrap_or(10);
    let names = ServiceNames::new(&prefix)?;
    println!("service: {}", names.joint_state());

    let report = cleanup_dead_nodes::<ipc::Service>(Config::global_config())?;
    if report.cleaned + report.failed > 0 {
        println!("cleaned up after {} dead node(s)", report.cleaned);
    }

    let sub_names = names.clone();
    let sub = std::thread::spawn(move || subscribe(sub_names, count).map_err(|e| e.to_string()));
    publish(names, count)?;
    sub.join().map_err(|_| "subscriber panicked")??;
    Ok(())
}
