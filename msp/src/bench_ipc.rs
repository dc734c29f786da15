//! `msp bench ipc`: the command/state round trip between two processes, the way the executor
//! and the simulator talk, over iceoryx2 beside a Unix-domain socket carrying the same bytes.
//!
//! The client sends a [`JointCommand`] (800 bytes) and waits for the [`JointState`] (544
//! bytes) the peer answers it with; the time from before the send to the receipt is one round
//! trip. The peer is a second process (`msp bench ipc --serve ...`, started by the bench).
//! Over iceoryx2 both sides poll their subscribers as the executor's loop and the sim's loop
//! do (no notification: the control topics do not notify, see `docs/IPC.md`), yielding the
//! CPU between polls; over the socket both sides block in `read` (how a socket client waits).
//! The two transports alternate in rounds within one run, so both see the same machine.

use std::io::{Read, Write};
use std::os::unix::net::{UnixListener, UnixStream};
use std::path::PathBuf;
use std::process::{Child, Command, ExitCode, Stdio};
use std::time::{Duration, Instant};

use anyhow::Context;
use clap::{Args, ValueEnum};
use iceoryx2::prelude::*;
use ipc_types::{
    open_service, JointCommand, JointState, MessagePublisher, MessageSubscriber, ServiceNames,
};
use serde::Serialize;

use crate::output::print_json;

/// Joints in the payload (the PR2 model's joint variables: torso, two 7-DOF arms, grippers).
const JOINTS: usize = 19;
/// A round trip that takes longer than this is a lost peer, not a figure.
const ROUND_TRIP_LIMIT: Duration = Duration::from_secs(5);

/// Which transport a `--serve` peer answers on.
#[derive(ValueEnum, Debug, Clone, Copy, PartialEq, Eq)]
pub enum Transport {
    /// iceoryx2 publish-subscribe, polled.
    Iceoryx2,
    /// A Unix-domain stream socket, blocking reads.
    Uds,
}

/// Arguments of `msp bench ipc`.
#[derive(Args, Debug)]
pub struct BenchIpcArgs {
    /// Round trips per transport.
    #[arg(long, default_value_t = 20_000, value_parser = crate::output::positive_count)]
    pub round_trips: usize,
    /// Rounds the round trips are split into, alternating the transports.
    #[arg(long, default_value_t = 10, value_parser = crate::output::positive_count)]
    pub rounds: usize,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
    /// Internal: be the answering peer on this transport (the bench starts it).
    #[arg(long, hide = true, value_enum)]
    pub serve: Option<Transport>,
    /// Internal: the peer's iceoryx2 instance prefix.
    #[arg(long, hide = true)]
    pub instance: Option<String>,
    /// Internal: the peer's socket path.
    #[arg(long, hide = true)]
    pub socket: Option<PathBuf>,
}

/// Percentiles of one transport's round trips.
#[derive(Serialize, Debug, Clone, Copy)]
struct Figures {
    p50_us: f64,
    p99_us: f64,
    max_us: f64,
}

#[derive(Serialize, Debug)]
struct Report {
    iceoryx2_p50_us: f64,
    iceoryx2_p99_us: f64,
    iceoryx2_max_us: f64,
    uds_p50_us: f64,
    uds_p99_us: f64,
    uds_max_us: f64,
    /// uds_p99_us / iceoryx2_p99_us (goal >= 5).
    p99_ratio: f64,
    round_trips: usize,
    rounds: usize,
    command_bytes: usize,
    state_bytes: usize,
}

fn figures(v: &mut [f64]) -> Figures {
    let (p50, p99) = crate::bench::percentiles(v);
    Figures {
        p50_us: p50,
        p99_us: p99,
        max_us: v.last().copied().unwrap_or(f64::NAN),
    }
}

/// Runs `msp bench ipc` (or its peer).
pub fn run_bench_ipc(args: &BenchIpcArgs) -> anyhow::Result<ExitCode> {
    // iceoryx2's notes (no config file: defaults) are not figures; its errors still show.
    set_log_level_from_env_or(LogLevel::Error);
    match args.serve {
        Some(Transport::Iceoryx2) => {
            let instance = args
                .instance
                .as_deref()
                .context("--serve needs --instance")?;
            serve_iceoryx2(instance)?;
            return Ok(ExitCode::SUCCESS);
        }
        Some(Transport::Uds) => {
            let socket = args.socket.as_ref().context("--serve uds needs --socket")?;
            serve_uds(socket)?;
            return Ok(ExitCode::SUCCESS);
        }
        None => {}
    }
    let tag = format!("{}_{}", std::process::id(), unix_millis());
    let instance = format!("msp_bench_ipc/{tag}");
    let socket = std::env::temp_dir().join(format!("msp-bench-ipc-{tag}.sock"));

    let mut client = Iox2Client::new(&instance)?;
    let listener = UnixListener::bind(&socket)
        .with_context(|| format!("binding socket {}", socket.display()))?;
    let exe = std::env::current_exe().context("finding the msp executable")?;
    let peer_iox = Peer(
        Command::new(&exe)
            .args([
                "bench",
                "ipc",
                "--serve",
                "iceoryx2",
                "--instance",
                &instance,
            ])
            .stdin(Stdio::null())
            .spawn()
            .context("starting the iceoryx2 peer")?,
    );
    let peer_uds = Peer(
        Command::new(&exe)
            .args(["bench", "ipc", "--serve", "uds", "--socket"])
            .arg(&socket)
            .stdin(Stdio::null())
            .spawn()
            .context("starting the socket peer")?,
    );
    let (mut stream, _) = listener.accept().context("accepting the socket peer")?;
    let _ = std::fs::remove_file(&socket);
    client.wait_for_peer()?;

    let cmd = payload();
    let per_round = args.round_trips.div_ceil(args.rounds);
    let mut iox = Vec::with_capacity(args.round_trips);
    let mut uds = Vec::with_capacity(args.round_trips);
    // Warm-up: page in both paths before anything is counted.
    for _ in 0..200 {
        client.round_trip(&cmd)?;
        uds_round_trip(&mut stream, &cmd)?;
    }
    for _ in 0..args.rounds {
        for _ in 0..per_round.min(args.round_trips - iox.len()) {
            iox.push(client.round_trip(&cmd)?);
        }
        for _ in 0..per_round.min(args.round_trips - uds.len()) {
            uds.push(uds_round_trip(&mut stream, &cmd)?);
        }
    }
    drop(stream); // the socket peer sees end of file and exits
    drop(peer_uds);
    drop(peer_iox);

    let i = figures(&mut iox);
    let u = figures(&mut uds);
    let report = Report {
        iceoryx2_p50_us: i.p50_us,
        iceoryx2_p99_us: i.p99_us,
        iceoryx2_max_us: i.max_us,
        uds_p50_us: u.p50_us,
        uds_p99_us: u.p99_us,
        uds_max_us: u.max_us,
        p99_ratio: u.p99_us / i.p99_us,
        round_trips: args.round_trips,
        rounds: args.rounds,
        command_bytes: std::mem::size_of::<JointCommand>(),
        state_bytes: std::mem::size_of::<JointState>(),
    };
    if args.json {
        print_json(&report)?;
    } else {
        println!(
            "command/state round trip ({} B command, {} B state, {} round trips each, {} rounds alternating)",
            report.command_bytes, report.state_bytes, report.round_trips, report.rounds
        );
        println!(
            "  iceoryx2 (polled):      p50 {:8.1} µs  p99 {:8.1} µs  max {:8.1} µs",
            i.p50_us, i.p99_us, i.max_us
        );
        println!(
            "  Unix socket (blocking): p50 {:8.1} µs  p99 {:8.1} µs  max {:8.1} µs",
            u.p50_us, u.p99_us, u.max_us
        );
        println!(
            "  p99 socket / iceoryx2: {:.1}x (goal >= 5x)",
            report.p99_ratio
        );
    }
    Ok(ExitCode::SUCCESS)
}

/// A peer process, stopped (SIGINT, then killed) when dropped.
struct Peer(Child);

impl Drop for Peer {
    fn drop(&mut self) {
        if let Ok(None) = self.0.try_wait() {
            // SAFETY: kill(2) on our own unreaped child with a valid signal.
            unsafe {
                libc::kill(self.0.id() as libc::pid_t, libc::SIGINT);
            }
        }
        let until = Instant::now() + Duration::from_secs(2);
        while Instant::now() < until {
            if let Ok(Some(_)) = self.0.try_wait() {
                return;
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn unix_millis() -> u128 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_millis())
        .unwrap_or(0)
}

/// The command every round trip sends: a plausible posture, velocities and accelerations.
fn payload() -> JointCommand {
    let q: Vec<f64> = (0..JOINTS).map(|i| 0.01 * i as f64).collect();
    let zeros = vec![0.0; JOINTS];
    // In range by construction: JOINTS <= MAX_JOINTS and every value is finite.
    JointCommand::from_slices(0.0, &q, &zeros, &zeros).expect("a valid command")
}

fn iox_node(name: &str) -> anyhow::Result<Node<ipc::Service>> {
    let name = NodeName::new(name).map_err(|e| anyhow::anyhow!("iceoryx2 node name: {e:?}"))?;
    NodeBuilder::new()
        .name(&name)
        .create::<ipc::Service>()
        .map_err(|e| anyhow::anyhow!("iceoryx2: create node: {e:?}"))
}

/// The executor's side: publishes commands, polls states.
struct Iox2Client {
    cmd: MessagePublisher<ipc::Service, JointCommand>,
    state: MessageSubscriber<ipc::Service, JointState>,
    _node: Node<ipc::Service>,
}

impl Iox2Client {
    fn new(instance: &str) -> anyhow::Result<Self> {
        let names = ServiceNames::new(instance)?;
        let node = iox_node("msp-bench-ipc")?;
        let cmd = MessagePublisher::new(&open_service::<_, JointCommand>(&node, &names)?)?;
        let state = MessageSubscriber::new(&open_service::<_, JointState>(&node, &names)?)?;
        Ok(Iox2Client {
            cmd,
            state,
            _node: node,
        })
    }

    /// Sends commands until the peer answers one (its subscriber may connect after the
    /// first sends), then drains what else it answered.
    fn wait_for_peer(&mut self) -> anyhow::Result<()> {
        let until = Instant::now() + Duration::from_secs(10);
        let cmd = payload();
        loop {
            self.cmd.send_copy(&cmd)?;
            std::thread::sleep(Duration::from_millis(5));
            if self.state.receive()?.is_some() {
                break;
            }
            anyhow::ensure!(Instant::now() < until, "the iceoryx2 peer never answered");
        }
        std::thread::sleep(Duration::from_millis(20));
        while self.state.receive()?.is_some() {}
        Ok(())
    }

    /// One round trip (µs): send, then poll until the answer to this command arrives.
    fn round_trip(&mut self, cmd: &JointCommand) -> anyhow::Result<f64> {
        let t0 = Instant::now();
        let seq = self.cmd.send_copy(cmd)?;
        loop {
            if let Some(s) = self.state.receive()? {
                // The peer stamps its answer with the command's sequence number.
                if s.payload().header.stamp == seq as f64 {
                    return Ok(t0.elapsed().as_secs_f64() * 1e6);
                }
            }
            anyhow::ensure!(
                t0.elapsed() < ROUND_TRIP_LIMIT,
                "the iceoryx2 peer stopped answering"
            );
            std::thread::yield_now();
        }
    }
}

/// The simulator's side over iceoryx2: polls commands, answers each with a state. Ends on
/// SIGINT / SIGTERM.
fn serve_iceoryx2(instance: &str) -> anyhow::Result<()> {
    let names = ServiceNames::new(instance)?;
    let node = iox_node("msp-bench-ipc-peer")?;
    let mut cmd = MessageSubscriber::new(&open_service::<_, JointCommand>(&node, &names)?)?;
    let mut state = MessagePublisher::new(&open_service::<_, JointState>(&node, &names)?)?;
    let mut polls: u32 = 0;
    loop {
        if let Some(c) = cmd.receive()? {
            let c = c.payload();
            let seq = c.header.sequence;
            state.send_with(|js| {
                js.header.stamp = seq as f64;
                js.count = c.count;
                js.positions = c.positions;
                js.velocities = c.velocities;
                Ok(())
            })?;
        } else {
            std::thread::yield_now();
        }
        polls = polls.wrapping_add(1);
        // Checking for a signal costs a system call: not on every poll.
        if polls.is_multiple_of(1024) && node.wait(Duration::ZERO).is_err() {
            return Ok(());
        }
    }
}

/// One round trip over the socket (µs): write the command's bytes, read the state's.
fn uds_round_trip(stream: &mut UnixStream, cmd: &JointCommand) -> anyhow::Result<f64> {
    let mut answer = JointState::default();
    let t0 = Instant::now();
    stream.write_all(bytemuck::bytes_of(cmd))?;
    stream.read_exact(bytemuck::bytes_of_mut(&mut answer))?;
    let us = t0.elapsed().as_secs_f64() * 1e6;
    anyhow::ensure!(
        answer.positions == cmd.positions,
        "the socket peer answered another command"
    );
    Ok(us)
}

/// The simulator's side over the socket: reads commands, answers each with a state, until
/// the client closes the connection.
fn serve_uds(path: &std::path::Path) -> anyhow::Result<()> {
    let mut stream =
        UnixStream::connect(path).with_context(|| format!("connecting to {}", path.display()))?;
    let mut c = JointCommand::default();
    loop {
        match stream.read_exact(bytemuck::bytes_of_mut(&mut c)) {
            Ok(()) => {}
            Err(e) if e.kind() == std::io::ErrorKind::UnexpectedEof => return Ok(()),
            Err(e) => return Err(e.into()),
        }
        let js = JointState {
            header: c.header,
            count: c.count,
            positions: c.positions,
            velocities: c.velocities,
            ..JointState::default()
        };
        stream.write_all(bytemuck::bytes_of(&js))?;
    }
}
