#!/usr/bin/env python3
"""Read msp `JointState` messages over iceoryx2 from Python, written from docs/IPC.md alone.

    pip install iceoryx2==0.10.0        # must match the iceoryx2 version of the Rust side
    python3 examples/python/joint_state.py --instance lab2 --count 10

Prints one JSON object per valid message ({"publisher", "sequence", "stamp", "positions",
"velocities"}), then a summary line ({"received", "lost", "rejected"}). `--layout` prints the
ctypes layout instead (the Rust test `python_client` compares it with `ipc_types::layout`).
Exit codes: 0 done, 1 timed out before `--count` messages, 2 bad arguments or wrong package.
"""

import argparse
import ctypes
import importlib.metadata
import json
import math
import sys
import time

import iceoryx2 as iox2

SCHEMA_VERSION = 2
MAX_JOINTS = 32


class Header(ctypes.Structure):
    """`Header`: 24 bytes, every message starts with it."""

    _fields_ = [
        ("schema_version", ctypes.c_uint32),
        ("reserved", ctypes.c_uint32),
        ("sequence", ctypes.c_uint64),  # per publisher
        ("stamp", ctypes.c_double),  # seconds
    ]


class JointState(ctypes.Structure):
    """`JointState`: 544 bytes, alignment 8; the first `count` joints are used."""

    _fields_ = [
        ("header", Header),
        ("count", ctypes.c_uint32),
        ("reserved", ctypes.c_uint32),
        ("positions", ctypes.c_double * MAX_JOINTS),
        ("velocities", ctypes.c_double * MAX_JOINTS),
    ]

    @staticmethod
    def type_name() -> str:
        # iceoryx2 connects only peers whose payload type names (and sizes) agree
        return f"msp.JointState.v{SCHEMA_VERSION}"


def problem(m: JointState):
    """What `JointState::validate` would reject, or None."""
    if m.header.schema_version != SCHEMA_VERSION:
        return f"schema_version {m.header.schema_version}"
    if not (math.isfinite(m.header.stamp) and m.header.stamp >= 0.0):
        return f"stamp {m.header.stamp}"
    if m.count > MAX_JOINTS:
        return f"count {m.count} > {MAX_JOINTS}"
    for name in ("positions", "velocities"):
        for i, v in enumerate(getattr(m, name)[: m.count]):
            if not math.isfinite(v):
                return f"{name}[{i}] = {v}"
    return None


def layout(t) -> dict:
    return {
        "size": ctypes.sizeof(t),
        "align": ctypes.alignment(t),
        "fields": [[n, getattr(t, n).offset, getattr(t, n).size] for n, _ in t._fields_],
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--instance", help="instance prefix (the --instance of the msp processes)")
    ap.add_argument("--count", type=int, default=10, help="messages to read")
    ap.add_argument("--timeout", type=float, default=10.0, help="seconds before giving up")
    ap.add_argument("--layout", action="store_true", help="print the ctypes layout and exit")
    args = ap.parse_args()
    if args.layout:
        print(json.dumps({"Header": layout(Header), "JointState": layout(JointState)}))
        return 0
    if not args.instance:
        ap.error("--instance is required")
    version = importlib.metadata.version("iceoryx2")
    if not version.startswith("0.10."):
        print(f"error: iceoryx2 {version} installed, the Rust side uses 0.10", file=sys.stderr)
        return 2

    node = iox2.NodeBuilder.new().create(iox2.ServiceType.Ipc)
    # The settings of docs/IPC.md (Services): whoever comes first creates the service with
    # them, and a later peer asking for more than the creator chose is refused.
    service = (
        node.service_builder(iox2.ServiceName.new(f"{args.instance}/msp/joint_state"))
        .publish_subscribe(JointState)
        .max_publishers(2)
        .max_subscribers(6)
        .subscriber_max_buffer_size(4)
        .subscriber_max_borrowed_samples(2)
        .history_size(1)
        .open_or_create()
    )
    subscriber = service.subscriber_builder().create()
    events = (
        node.service_builder(iox2.ServiceName.new(f"{args.instance}/msp/joint_state/event"))
        .event()
        .max_notifiers(2)
        .max_listeners(6)
        .event_id_max_value(0)
        .open_or_create()
    )
    listener = events.listener_builder().create()
    print(json.dumps({"ready": True}), flush=True)

    received = lost = rejected = 0
    last = {}  # publisher id -> last sequence: sequence numbers are per publisher
    deadline = time.monotonic() + args.timeout
    while received < args.count and time.monotonic() < deadline:
        # sleep until a notifying publisher signals (or 50 ms pass: it may not notify)
        listener.timed_wait(iox2.Duration.from_millis(50))
        while received < args.count:
            sample = subscriber.receive()
            if sample is None:
                break
            m = sample.payload().contents
            why = problem(m)
            if why is not None:
                rejected += 1
                print(f"rejected: {why}", file=sys.stderr)
                continue
            publisher = sample.header.publisher_id.value
            seq = m.header.sequence
            if publisher in last and seq > last[publisher]:
                lost += seq - last[publisher] - 1
            last[publisher] = seq
            received += 1
            n = m.count
            print(
                json.dumps(
                    {
                        "publisher": str(publisher),
                        "sequence": seq,
                        "stamp": m.header.stamp,
                        "positions": list(m.positions[:n]),
                        "velocities": list(m.velocities[:n]),
                    }
                ),
                flush=True,
            )
    print(json.dumps({"received": received, "lost": lost, "rejected": rejected}), flush=True)
    return 0 if received == args.count else 1


if __name__ == "__main__":
    sys.exit(main())
