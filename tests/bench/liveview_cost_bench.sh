#!/usr/bin/env bash
# What a live view costs the lock-step loop (issue 16, docs/BENCHMARKS.md
# "Live view cost"): the default sphere run (sim, controller, recorder;
# 120 s simulated, seed 1) in three set-ups, interleaved round by round so
# that the machine's load hits them alike:
#   none     no bridge
#   bridge   `direx-monitor bridge` as a service of the run, no client
#   client   the same with a Foxglove WebSocket client (npm
#            @foxglove/ws-protocol, tests/monitor/js/foxglove_client.mjs)
#            subscribed to every advertised topic, decoding every message
# Each prints the seconds of the loop alone (the launcher's "… s simulated in
# T s"; the bridge waits for the client's subscription before the run starts).
# Usage: tests/bench/liveview_cost_bench.sh [BIN_DIR] [ROUNDS]
set -euo pipefail
bin="${1:-build/bin}"
rounds="${2:-5}"
here="$(cd "$(dirname "$0")" && pwd)"
spec="$here/../../deploy/experiments/sphere_homeokinesis.pbtxt"
js="$here/../monitor/js"
out="$(mktemp -d)"
client_pid=""
cleanup() {
  [[ -n "$client_pid" ]] && kill "$client_pid" 2>/dev/null || true
  rm -rf "$out"
}
trap cleanup EXIT
loop_s() { sed -n 's/^direx: .* s simulated in \([0-9.e+-]*\) s$/\1/p' "$1" | tail -1; }
# The default services (recorder, controller, sim) with the bridge first.
bridge_spec() {  # $1: the port file, $2: more bridge args
  cat "$spec"
  printf 'services { name: "bridge" binary: "direx-monitor" args: "bridge" args: "--port" args: "0" %s args: "--port-file" args: "%s" }\n' \
    "$2" "$1"
  printf 'services { name: "monitor" binary: "direx-monitor" args: "record" }\n'
  printf 'services { name: "controller" binary: "direx-controller" }\n'
  printf 'services { name: "sim" binary: "direx-sim" }\n'
}

run_none() {
  "$bin/direx" run "$spec" --quiet --runs-dir "$out/runs" >/dev/null 2>"$out/none.log"
  loop_s "$out/none.log"
}
run_bridge() {
  bridge_spec "$out/port.bridge" "" >"$out/bridge.pbtxt"
  "$bin/direx" run "$out/bridge.pbtxt" --quiet --runs-dir "$out/runs" >/dev/null 2>"$out/bridge.log"
  loop_s "$out/bridge.log"
}
run_client() {
  local port_file="$out/port.client"
  rm -f "$port_file"
  bridge_spec "$port_file" 'args: "--wait-subscriber"' >"$out/client.pbtxt"
  "$bin/direx" run "$out/client.pbtxt" --quiet --runs-dir "$out/runs" >/dev/null 2>"$out/client.log" &
  local run_pid=$!
  for _ in $(seq 600); do [[ -s "$port_file" ]] && break; sleep 0.1; done
  node "$js/foxglove_client.mjs" "ws://127.0.0.1:$(cat "$port_file")" '*' >"$out/client.out" 2>"$out/client.err" &
  client_pid=$!
  wait "$run_pid"
  kill -TERM "$client_pid" && wait "$client_pid" || true
  client_pid=""
  loop_s "$out/client.log"
  # What the client decoded, to stderr: messages per topic and errors.
  tail -1 "$out/client.out" | python3 -c 'import json,sys; d=json.loads(sys.stdin.read()); print("  client:", sum(d["counts"].values()), "messages on", len(d["counts"]), "topics, errors", d["errors"], file=sys.stderr)'
}

printf 'round\tnone_s\tbridge_s\tclient_s\tspeed_with_client\n'
for r in $(seq 1 "$rounds"); do
  none="$(run_none)"
  bridge="$(run_bridge)"
  client="$(run_client)"
  printf '%s\t%s\t%s\t%s\t%.2f\n' "$r" "$none" "$bridge" "$client" "$(echo "$none / $client" | bc -l)"
done
