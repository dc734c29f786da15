#!/usr/bin/env bash
# Usage: tools/stall_sim.sh [INSTANCE]
#
# Stops the running `sim` process (SIGSTOP) for 15-34 ms every 3-7 s, as a host that deschedules
# the robot's driver, until it is killed; then lets the simulator go on (SIGCONT). Used to
# measure how closed-loop runs (`msp run`) come back from the executor's StaleJointState stops,
# with binaries that have no `--fault stall@S:MS` (BENCHMARKS.md, "Stops the robot comes back
# from"). Random, so not a test: the process test is `--fault stall@S:MS`.
#
# With INSTANCE (the run's `--instance` prefix, e.g. from `msp run --instance lab2`), only the
# simulator started with that prefix is stopped; without it, the first process named `sim`
# (which, with several runs on the host, may be another run's).
set -u
instance="${1:-}"
pid=""
find_sim() {
  if [ -n "$instance" ]; then
    pgrep -a -x sim | awk -v want="--instance $instance" \
      '{ line = $0 " "; if (index(line, want " ") > 0) { print $1; exit } }'
  else
    pgrep -x sim | head -1
  fi
}
# the process stopped last is the one to let go on
trap '[ -n "$pid" ] && kill -CONT "$pid" 2>/dev/null; exit 0' INT TERM
while true; do
  pid=$(find_sim)
  if [ -n "$pid" ]; then
    sleep "$(printf "%d.%03d" $((RANDOM % 4 + 3)) $((RANDOM % 1000)))"
    # the simulator may have exited (and its pid been reused) during the sleep
    if [ "$(find_sim)" = "$pid" ]; then
      kill -STOP "$pid" 2>/dev/null
      sleep "$(printf "0.%03d" $((RANDOM % 20 + 15)))"
      kill -CONT "$pid" 2>/dev/null
    fi
  else
    sleep 0.05
  fi
done
