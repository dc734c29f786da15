//! `msp bench ipc`: the command/state round trip between two processes, the way the executor
//! and the simulator talk, over iceoryx2 beside a Unix-domain socket carrying the same bytes.
//!
//! The client sends a [`JointCommand`] (800 bytes) and waits for the [`JointState`] (544
//! bytes) the peer answers it with; the time from before the send to the receipt is one round
//! trip. Each peer is a second process (`msp bench ipc --serve ...`, started by the bench).
//! Four variants, alternating in rounds within one run so that all see the same machine:
//!
//! - **iceoryx2, spinning** (the figure the goal is judged on): both sides busy-poll their
//!   subscribers, each pinned to its own CPU, as a robot-side deployment runs its control
//!   processes on dedicated cores. Nothing in a round trip enters the kernel.
//! - **iceoryx2, yielding**: both sides poll and `sched_yield` between polls (no pinning), as a
//!   process that shares its core does.
//! - **socket, blocking** (the baseline): both sides block in `read`, how a socket client
//!   waits.
//! - **socket, spinning**: both sides busy-poll a non-blocking socket, pinned like the
//!   spinning iceoryx2 pair: what spinning alone buys the socket (its system calls and copies
//!   remain).
//!
//! A peer that sees no message for [`IDLE_AFTER`] naps between polls, so that an idle peer
//! takes no CPU from the variant being measured; each round of each variant starts with
//! [`ROUND_WARM_UP`] untimed round trips that wake its peer.

use std::io::{ErrorKind, Read, Write};
use std::os::unix::net::{UnixListener, UnixStream};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitCode, Stdio};
use std::time::{Duration, Instant};

use anyhow::Context;
use clap::{Args, ValueEnum};
use executor::rt::{setup_realtime, RtConfig};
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
/// A peer that has seen no message for this long naps between polls.
const IDLE_AFTER: Duration = Duration::from_millis(2);
/// The nap of an idle peer.
const IDLE_NAP: Duration = Duration::from_micros(500);
/// Untimed round trips at the start of each round of each variant (they wake its peer).
const ROUND_WARM_UP: usize = 50;
/// The CPU the client is pinned to in the spinning variants; each spinning peer gets
/// [`PEER_CPU`]. With one CPU nothing is pinned.
const CLIENT_CPU: usize = 0;
/// The CPU of the spinning peers.
const PEER_CPU: usize = 1;

/// Which transport a `--serve` peer answers on.
#[derive(ValueEnum, Debug, Clone, Copy, PartialEq, Eq)]
pub enum Transport {
    /// iceoryx2 publish-subscribe, polled.
    Iceoryx2,
    /// A Unix-domain stream socket.
    Uds,
}

/// Arguments of `msp bench ipc`.
#[derive(Args, Debug)]
pub struct BenchIpcArgs {
    /// Round trips per variant.
    #[arg(long, default_value_t = 20_000, value_parser = crate::output::positive_count)]
    pub round_trips: usize,
    /// Rounds the round trips are split into, alternating the variants.
    #[arg(long, default_value_t = 10, value_parser = crate::output::positive_count)]
    pub rounds: usize,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
    /// Internal: be the answering peer on this transport (the bench starts it).
    #[arg(long, hide = true, value_enum)]
    pub serve: Option<Transport>,
    /// Internal: the peer busy-polls (pinned to `--cpu`) instead of yielding or blocking.
    #[arg(long, hide = true)]
    pub spin: bool,
    /// Internal: the CPU a spinning peer is pinned to.
    #[arg(long, hide = true)]
    pub cpu: Option<usize>,
    /// Internal: the peer's iceoryx2 instance prefix.
    #[arg(long, hide = true)]
    pub instance: Option<String>,
    /// Internal: the peer's socket path.
    #[arg(long, hide = true)]
    pub socket: Option<PathBuf>,
}

/// Percentiles of one variant's round trips.
#[derive(Serialize, Debug, Clone, Copy)]
struct Figures {
    p50_us: f64,
    p99_us: f64,
    p999_us: f64,
    max_us: f64,
}

#[derive(Serialize, Debug)]
struct Report {
    /// iceoryx2, both sides spinning on their own CPUs (the goal's figure).
    iceoryx2_p50_us: f64,
    iceoryx2_p99_us: f64,
    iceoryx2_max_us: f64,
    /// The socket, both sides blocking in `read` (the goal's baseline).
    uds_p50_us: f64,
    uds_p99_us: f64,
    uds_max_us: f64,
    /// uds_p99_us / iceoryx2_p99_us (goal >= 5).
    p99_ratio: f64,
    /// Every variant with p50, p99, p99.9 and max.
    iceoryx2_spin: Figures,
    iceoryx2_yield: Figures,
    uds_blocking: Figures,
    uds_spin: Figures,
    /// uds_spin p99 / iceoryx2_spin p99: the two transports with the same waiting.
    p99_ratio_both_spinning: f64,
    /// Whether the spinning sides were pinned to CPUs (needs two CPUs).
    pinned: bool,
    round_trips: usize,
    rounds: usize,
    command_bytes: usize,
    state_bytes: usize,
}

fn figures(v: &mut [f64]) -> Figures {
    let (p50, p99) = crate::bench::percentiles(v);
    let p999 = if v.is_empty() {
        f64::NAN
    } else {
        v[((v.len() - 1) as f64 * 0.999).round() as usize]
    };
    Figures {
        p50_us: p50,
        p99_us: p99,
        p999_us: p999,
        max_us: v.last().copied().unwrap_or(f64::NAN),
    }
}

/// Pins the calling thread to `cpu` (a warning when not permitted: the figures then say
/// `pinned: false`).
fn pin(cpu: usize) -> bool {
    let r = setup_realtime(&RtConfig {
        cpu: Some(cpu),
        ..RtConfig::default()
    });
    for w in &r.warnings {
        eprintln!("msp bench ipc: warning: {w}");
    }
    r.warnings.is_empty()
}

fn cpus() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

/// Runs `msp bench ipc` (or its peer).
pub fn run_bench_ipc(args: &BenchIpcArgs) -> anyhow::Result<ExitCode> {
    // iceoryx2's notes (no config file: defaults) are not figures; its errors still show.
    set_log_level_from_env_or(LogLevel::Error);
    if let Some(t) = args.serve {
        if let (true, Some(cpu)) = (args.spin, args.cpu) {
            pin(cpu);
        }
        let wait = if args.spin { Wait::Spin } else { Wait::Yield };
        match t {
            Transport::Iceoryx2 => {
                let instance = args
                    .instance
                    .as_deref()
                    .context("--serve needs --instance")?;
                serve_iceoryx2(instance, wait)?;
            }
            Transport::Uds => {
                let socket = args.socket.as_ref().context("--serve uds needs --socket")?;
                serve_uds(socket, args.spin)?;
            }
        }
        return Ok(ExitCode::SUCCESS);
    }
    let tag = format!("{}_{}", std::process::id(), unix_millis());
    let pinned = cpus() >= 2 && pin(CLIENT_CPU);
    let exe = std::env::current_exe().context("finding the msp executable")?;
    let peer_cpu = pinned.then_some(PEER_CPU);

    let iox_spin_instance = format!("msp_bench_ipc/{tag}_spin");
    let iox_yield_instance = format!("msp_bench_ipc/{tag}_yield");
    let mut iox_spin = Iox2Client::new(&iox_spin_instance, Wait::Spin)?;
    let mut iox_yield = Iox2Client::new(&iox_yield_instance, Wait::Yield)?;
    let _peer_iox_spin = Peer::start(
        &exe,
        Transport::Iceoryx2,
        &iox_spin_instance,
        peer_cpu,
        true,
    )?;
    let _peer_iox_yield = Peer::start(&exe, Transport::Iceoryx2, &iox_yield_instance, None, false)?;
    let socket_blocking = std::env::temp_dir().join(format!("msp-bench-ipc-{tag}.sock"));
    let socket_spin = std::env::temp_dir().join(format!("msp-bench-ipc-{tag}-spin.sock"));
    let (mut uds_blocking, _peer_uds_blocking) =
        UdsClient::start(&exe, &socket_blocking, None, false)?;
    let (mut uds_spin, _peer_uds_spin) = UdsClient::start(&exe, &socket_spin, peer_cpu, true)?;
    iox_spin.wait_for_peer()?;
    iox_yield.wait_for_peer()?;

    let cmd = payload();
    let per_round = args.round_trips.div_ceil(args.rounds);
    let mut samples: [Vec<f64>; 4] = std::array::from_fn(|_| Vec::with_capacity(args.round_trips));
    {
        let mut variants: [&mut dyn RoundTrip; 4] = [
            &mut iox_spin,
            &mut iox_yield,
            &mut uds_blocking,
            &mut uds_spin,
        ];
        // Warm-up: page in every path before anything is counted.
        for v in variants.iter_mut() {
            for _ in 0..200 {
                v.round_trip(&cmd)?;
            }
        }
        for _ in 0..args.rounds {
            for (v, s) in variants.iter_mut().zip(samples.iter_mut()) {
                for _ in 0..ROUND_WARM_UP {
                    v.round_trip(&cmd)?;
                }
                for _ in 0..per_round.min(args.round_trips - s.len()) {
                    s.push(v.round_trip(&cmd)?);
                }
            }
        }
    }
    // the socket peers see end of file and exit; the iceoryx2 peers are stopped by signal
    drop(uds_blocking);
    drop(uds_spin);

    let [a, b, c, d] = &mut samples;
    let (spin, yielding, blocking, uds_spin_f) = (figures(a), figures(b), figures(c), figures(d));
    let report = Report {
        iceoryx2_p50_us: spin.p50_us,
        iceoryx2_p99_us: spin.p99_us,
        iceoryx2_max_us: spin.max_us,
        uds_p50_us: blocking.p50_us,
        uds_p99_us: blocking.p99_us,
        uds_max_us: blocking.max_us,
        p99_ratio: blocking.p99_us / spin.p99_us,
        iceoryx2_spin: spin,
        iceoryx2_yield: yielding,
        uds_blocking: blocking,
        uds_spin: uds_spin_f,
        p99_ratio_both_spinning: uds_spin_f.p99_us / spin.p99_us,
        pinned,
        round_trips: args.round_trips,
        rounds: args.rounds,
        command_bytes: std::mem::size_of::<JointCommand>(),
        state_bytes: std::mem::size_of::<JointState>(),
    };
    if args.json {
        print_json(&report)?;
    } else {
        println!(
            "command/state round trip ({} B command, {} B state, {} round trips each, {} rounds alternating{})",
            report.command_bytes,
            report.state_bytes,
            report.round_trips,
            report.rounds,
            if pinned { "; spinning sides pinned to CPUs 0 and 1" } else { "; not pinned" }
        );
        for (name, f) in [
            ("iceoryx2, spinning", spin),
            ("iceoryx2, yielding", yielding),
            ("socket, blocking", blocking),
            ("socket, spinning", uds_spin_f),
        ] {
            println!(
                "  {name:<20} p50 {:8.1} µs  p99 {:8.1} µs  p99.9 {:8.1} µs  max {:8.1} µs",
                f.p50_us, f.p99_us, f.p999_us, f.max_us
            );
        }
        println!(
            "  p99 blocking socket / spinning iceoryx2: {:.1}x (goal >= 5x); both spinning: {:.1}x",
            report.p99_ratio, report.p99_ratio_both_spinning
        );
    }
    Ok(ExitCode::SUCCESS)
}

/// How a polling side waits between polls.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Wait {
    /// Busy-poll (a spin-loop hint between polls).
    Spin,
    /// `sched_yield` between polls.
    Yield,
}

impl Wait {
    fn pause(self) {
        match self {
            Wait::Spin => std::hint::spin_loop(),
            Wait::Yield => std::thread::yield_now(),
        }
    }
}

/// One variant's client side.
trait RoundTrip {
    /// One round trip (µs): send the command, wait for the answer to it.
    fn round_trip(&mut self, cmd: &JointCommand) -> anyhow::Result<f64>;
}

/// A peer process, stopped (SIGINT, then killed) when dropped.
struct Peer(Child);

impl Peer {
    /// Starts `msp bench ipc --serve` on `transport` at `at` (an instance or a socket path).
    fn start(
        exe: &Path,
        transport: Transport,
        at: &str,
        cpu: Option<usize>,
        spin: bool,
    ) -> anyhow::Result<Peer> {
        let mut c = Command::new(exe);
        c.args(["bench", "ipc", "--serve"]);
        match transport {
            Transport::Iceoryx2 => c.args(["iceoryx2", "--instance", at]),
            Transport::Uds => c.args(["uds", "--socket", at]),
        };
        if spin {
            c.arg("--spin");
        }
        if let Some(cpu) = cpu {
            c.args(["--cpu", &cpu.to_string()]);
        }
        let child = c
            .stdin(Stdio::null())
            .spawn()
            .with_context(|| format!("starting the {transport:?} peer"))?;
        Ok(Peer(child))
    }
}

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
    wait: Wait,
    _node: Node<ipc::Service>,
}

impl Iox2Client {
    fn new(instance: &str, wait: Wait) -> anyhow::Result<Self> {
        let names = ServiceNames::new(instance)?;
        let node = iox_node("msp-bench-ipc")?;
        let cmd = MessagePublisher::new(&open_service::<_, JointCommand>(&node, &names)?)?;
        let state = MessageSubscriber::new(&open_service::<_, JointState>(&node, &names)?)?;
        Ok(Iox2Client {
            cmd,
            state,
            wait,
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
}

impl RoundTrip for Iox2Client {
    /// Send, then poll until the answer to this command arrives.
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
            self.wait.pause();
        }
    }
}

/// Tracks when a peer last saw a message, to nap once it is idle.
struct Idle {
    last: Instant,
    polls: u32,
}

impl Idle {
    fn new() -> Idle {
        Idle {
            last: Instant::now(),
            polls: 0,
        }
    }

    fn busy(&mut self) {
        self.last = Instant::now();
    }

    /// Waits between polls: `wait` while messages come, a nap once idle.
    fn pause(&mut self, wait: Wait) {
        self.polls = self.polls.wrapping_add(1);
        // reading the clock on every poll would slow the spin: every 64th
        if self.polls.is_multiple_of(64) && self.last.elapsed() > IDLE_AFTER {
            std::thread::sleep(IDLE_NAP);
        } else {
            wait.pause();
        }
    }
}

/// The simulator's side over iceoryx2: polls commands, answers each with a state. Ends on
/// SIGINT / SIGTERM.
fn serve_iceoryx2(instance: &str, wait: Wait) -> anyhow::Result<()> {
    let names = ServiceNames::new(instance)?;
    let node = iox_node("msp-bench-ipc-peer")?;
    let mut cmd = MessageSubscriber::new(&open_service::<_, JointCommand>(&node, &names)?)?;
    let mut state = MessagePublisher::new(&open_service::<_, JointState>(&node, &names)?)?;
    let mut idle = Idle::new();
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
            idle.busy();
        } else {
            idle.pause(wait);
        }
        // Checking for a signal costs a system call: not on every poll.
        if idle.polls.is_multiple_of(1024) && node.wait(Duration::ZERO).is_err() {
            return Ok(());
        }
    }
}

/// The client side of a socket variant: the connection and whether it spins.
struct UdsClient {
    stream: UnixStream,
    spin: bool,
}

impl UdsClient {
    /// Binds `socket`, starts its peer and accepts it; returns the client and the peer.
    fn start(
        exe: &Path,
        socket: &Path,
        cpu: Option<usize>,
        spin: bool,
    ) -> anyhow::Result<(UdsClient, Peer)> {
        let listener = UnixListener::bind(socket)
            .with_context(|| format!("binding socket {}", socket.display()))?;
        let path = socket.to_str().context("a socket path that is not UTF-8")?;
        let peer = Peer::start(exe, Transport::Uds, path, cpu, spin)?;
        let (stream, _) = listener.accept().context("accepting the socket peer")?;
        let _ = std::fs::remove_file(socket);
        stream
            .set_nonblocking(spin)
            .context("setting the socket's blocking mode")?;
        Ok((UdsClient { stream, spin }, peer))
    }
}

/// Reads exactly `buf` from `stream`, spinning over `WouldBlock` when it is non-blocking;
/// `Ok(false)` at end of file before the first byte.
fn read_all(
    stream: &mut UnixStream,
    buf: &mut [u8],
    deadline: Option<Instant>,
) -> anyhow::Result<bool> {
    let mut got = 0;
    while got < buf.len() {
        match stream.read(&mut buf[got..]) {
            Ok(0) if got == 0 => return Ok(false),
            Ok(0) => anyhow::bail!("the socket closed inside a message"),
            Ok(n) => got += n,
            Err(e) if e.kind() == ErrorKind::WouldBlock => {
                if let Some(d) = deadline {
                    anyhow::ensure!(Instant::now() < d, "the socket peer stopped answering");
                }
                std::hint::spin_loop();
            }
            Err(e) if e.kind() == ErrorKind::Interrupted => {}
            Err(e) => return Err(e.into()),
        }
    }
    Ok(true)
}

/// Writes all of `buf`, spinning over `WouldBlock` when the stream is non-blocking.
fn write_all(stream: &mut UnixStream, buf: &[u8]) -> anyhow::Result<()> {
    let mut sent = 0;
    while sent < buf.len() {
        match stream.write(&buf[sent..]) {
            Ok(n) => sent += n,
            Err(e) if e.kind() == ErrorKind::WouldBlock => std::hint::spin_loop(),
            Err(e) if e.kind() == ErrorKind::Interrupted => {}
            Err(e) => return Err(e.into()),
        }
    }
    Ok(())
}

impl RoundTrip for UdsClient {
    /// Write the command's bytes, read the state's.
    fn round_trip(&mut self, cmd: &JointCommand) -> anyhow::Result<f64> {
        let mut answer = JointState::default();
        let t0 = Instant::now();
        write_all(&mut self.stream, bytemuck::bytes_of(cmd))?;
        let deadline = self.spin.then(|| t0 + ROUND_TRIP_LIMIT);
        let whole = read_all(
            &mut self.stream,
            bytemuck::bytes_of_mut(&mut answer),
            deadline,
        )?;
        let us = t0.elapsed().as_secs_f64() * 1e6;
        anyhow::ensure!(whole, "the socket peer closed the connection");
        anyhow::ensure!(
            answer.positions == cmd.positions,
            "the socket peer answered another command"
        );
        Ok(us)
    }
}

/// The simulator's side over the socket: reads commands, answers each with a state, until
/// the client closes the connection. Spinning, it busy-polls a non-blocking socket (napping
/// once idle).
fn serve_uds(path: &Path, spin: bool) -> anyhow::Result<()> {
    let mut stream =
        UnixStream::connect(path).with_context(|| format!("connecting to {}", path.display()))?;
    stream.set_nonblocking(spin)?;
    let mut c = JointCommand::default();
    let mut idle = Idle::new();
    loop {
        let got = if spin {
            // poll for the first byte ourselves, so that an idle peer can nap
            let buf = bytemuck::bytes_of_mut(&mut c);
            match stream.read(buf) {
                Ok(0) => return Ok(()),
                Ok(n) => {
                    idle.busy();
                    read_all(&mut stream, &mut buf[n..], None)?
                }
                Err(e) if e.kind() == ErrorKind::WouldBlock => {
                    idle.pause(Wait::Spin);
                    continue;
                }
                Err(e) if e.kind() == ErrorKind::Interrupted => continue,
                Err(e) => return Err(e.into()),
            }
        } else {
            read_all(&mut stream, bytemuck::bytes_of_mut(&mut c), None)?
        };
        if !got {
            return Ok(());
        }
        let js = JointState {
            header: c.header,
            count: c.count,
            positions: c.positions,
            velocities: c.velocities,
            ..JointState::default()
        };
        write_all(&mut stream, bytemuck::bytes_of(&js))?;
    }
}
