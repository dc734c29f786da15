#!/usr/bin/env bash
# Stops the running `sim` process (SIGSTOP) for 15-34 ms every 3-7 s, as a host that deschedules
# the robot's driver, until it is killed; then lets the simulator go on (SIGCONT). Used to
# measure how closed-loop runs (`msp run`) come back from the executor's StaleJointState stops,
# with binaries that have no `--fault stall@S:MS` (BENCHMARKS.md, "Stops the robot comes back
# from"). Random, so not a test: the process test is `--fault stall@S:MS`.
set -u
trap 'pkill -CONT -x sim; exit 0' INT TERM
while true; do
  pid=$(pgrep -x sim | head -1)
  if [ -n "$pid" ]; then
    sleep "$(printf "%d.%03d" $((RANDOM % 4 + 3)) $((RANDOM % 1000)))"
    kill -STOP "$pid" 2>/dev/null
    sleep "$(printf "0.%03d" $((RANDOM % 20 + 15)))"
    kill -CONT "$pid" 2>/dev/null
  else
    sleep 0.05
  fi
done
