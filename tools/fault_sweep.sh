#!/usr/bin/env bash
# Usage: tools/fault_sweep.sh LIST [OUTDIR]
#
# Runs `msp run --json` once for each line of LIST (`SCENARIO FAULT[,FAULT...]`, e.g.
# `fold slip@1,bump@+6.0:15`; `#` starts a comment) and prints one line per run: the faults,
# the launcher's exit code and outcome, the replans and their reasons, the executed time, and
# the simulator's jams and pushes (a robot link run into the chair where the planner had not
# let it). Each report is kept in OUTDIR (default: a new directory under /tmp). Random (the
# processes share the host), so not a test: BENCHMARKS.md ("A fault sweep") gives the list of
# `tools/fault_sweep.list` and what it found. Expects `target/release/msp` and the process
# binaries beside it (`cargo build --release -p sim -p estimator -p planner -p executor -p msp
# --bins`).
set -u
list="${1:?usage: tools/fault_sweep.sh LIST [OUTDIR]}"
out="${2:-$(mktemp -d /tmp/fault_sweep.XXXXXX)}"
root="$(cd "$(dirname "$0")/.." && pwd)"
msp="$root/target/release/msp"
[ -x "$msp" ] || { echo "no $msp: build it first" >&2; exit 2; }
mkdir -p "$out"
echo "reports in $out"
n=0
grep -v '^[[:space:]]*\(#\|$\)' "$list" | while read -r scenario faults; do
  n=$((n + 1))
  args=()
  for f in ${faults//,/ }; do args+=(--fault "$f"); done
  report="$out/$n.json"
  "$msp" run --scenario "$scenario" --json --timeout 120 "${args[@]}" > "$report" 2> "$out/$n.err"
  rc=$?
  python3 - "$report" "$rc" "$scenario" "$faults" <<'PY'
import json, sys
path, rc, scenario, faults = sys.argv[1:]
try:
    d = json.load(open(path))
except (OSError, ValueError) as e:
    print(f"{scenario:7} {faults:30} exit {rc} no report ({e})", flush=True)
    sys.exit()
sim = next((p.get("report") or {} for p in d["processes"] if p["name"] == "sim"), {})
reasons = ",".join(r["reason"] for r in d.get("replan_reasons", []))
jams = ";".join(j["by"] for j in sim.get("jams", []))
pushes = ";".join(p["by"] for p in sim.get("pushes", []))
print(f"{scenario:7} {faults:30} exit {rc} {d['outcome']:16} replans {d['replans']} "
      f"[{reasons}] executed {d['executed_s']:.2f} s jams [{jams}] pushes [{pushes}]", flush=True)
PY
done
