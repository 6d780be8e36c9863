#!/usr/bin/env bash
# Runs the scale-out topology of deploy/compose.yaml as local processes (this kind of machine has no
# Docker engine): redis-server from Debian, one API lucentd and N worker lucentd, with the same
# commands and flags as the compose services (tests/redis/compose_cluster_test.py checks that they
# agree). Everything stops when this script exits (Ctrl-C, SIGTERM, or any of the processes dying).
#
#   deploy/cluster.sh [--workers N] [--threads T] [--port P] [--redis-port R] [--data DIR]
#                     [--assets DIR] [--bin DIR] [--queue-params K=V&...] [--dry-run]
#
# --assets is the API's (scene files named without an "assets" manifest resolve there). Workers have no
# assets folder: each fetches the blobs its jobs name from the API (--api-url) into DIR/worker-N, its own.
#
# --queue-params appends tuning parameters to the queue URL (e.g. visibility_ms=2000, see
# docs/scale-out.md). --dry-run prints the three command lines (redis, api, worker) and exits. Logs: DIR/logs/*.log.
set -euo pipefail

here="$(cd "$(dirname "$0")" && pwd)"
root="$(dirname "$here")"
workers=3            # compose.yaml: services.worker.deploy.replicas
threads=0            # render threads per worker (0 = all cores)
port=8080
redis_port=6379
data="./lucent-cluster"
assets="$root/scenes"
bin="$root/build/bin"
dry_run=0
queue_params=""

while (($#)); do
  case "$1" in
    --workers) workers="$2"; shift 2 ;;
    --threads) threads="$2"; shift 2 ;;
    --port) port="$2"; shift 2 ;;
    --redis-port) redis_port="$2"; shift 2 ;;
    --data) data="$2"; shift 2 ;;
    --assets) assets="$2"; shift 2 ;;
    --bin) bin="$2"; shift 2 ;;
    --queue-params) queue_params="$2"; shift 2 ;;
    --dry-run) dry_run=1; shift ;;
    -h|--help) sed -n '2,14p' "$0"; exit 0 ;;
    *) echo "cluster.sh: unknown argument $1" >&2; exit 2 ;;
  esac
done
[[ "$workers" =~ ^[0-9]+$ ]] || { echo "cluster.sh: --workers must be a number" >&2; exit 2; }

# Tiled jobs keep their tiles' films in a folder every worker shares (compose: a volume). Assets are not
# shared: the API keeps the jobs' blobs in its --data, each worker fetches them from it into its own.
queue="redis://127.0.0.1:$redis_port?spool=$data/spool${queue_params:+&$queue_params}"
# The same flags as compose.yaml, in the same order (only addresses and paths differ).
redis_cmd=(redis-server --bind 127.0.0.1 --port "$redis_port" --protected-mode no --save "" --appendonly yes --appendfsync always
           --dir "$data/redis")
api_cmd=("$bin/lucentd" --role api --queue "$queue" --host 127.0.0.1 --port "$port" --data "$data/api"
         --assets "$assets")
# Worker i's --data is $data/worker-i (the dry run prints worker 1's).
worker_cmd() {
  worker=("$bin/lucentd" --role worker --queue "$queue" --workers 1 --threads "$threads" --data "$data/worker-$1"
          --api-url "http://127.0.0.1:$port")
}

if ((dry_run)); then
  printf 'redis:'; printf ' %q' "${redis_cmd[@]}"; echo
  printf 'api:'; printf ' %q' "${api_cmd[@]}"; echo
  worker_cmd 1
  printf 'worker:'; printf ' %q' "${worker[@]}"; echo
  printf 'replicas: %s\n' "$workers"
  exit 0
fi

[[ -x "$bin/lucentd" ]] || { echo "cluster.sh: $bin/lucentd not found (build first, or pass --bin)" >&2; exit 1; }
command -v redis-server >/dev/null || { echo "cluster.sh: redis-server not installed (deploy/deps.sh)" >&2; exit 1; }
mkdir -p "$data/redis" "$data/api" "$data/logs" "$data/spool"

pids=()
cleanup() {
  trap - EXIT INT TERM
  # Workers and API first (they give their ranges back), Redis last so nothing is cut mid-commit.
  for ((i = ${#pids[@]} - 1; i >= 0; i--)); do kill -TERM "${pids[i]}" 2>/dev/null || true; done
  for pid in "${pids[@]}"; do wait "$pid" 2>/dev/null || true; done
}
trap cleanup EXIT
trap 'exit 130' INT
trap 'exit 143' TERM

"${redis_cmd[@]}" --logfile "$data/logs/redis.log" &
pids+=($!)
for _ in $(seq 100); do
  redis-cli -p "$redis_port" ping >/dev/null 2>&1 && break
  sleep 0.1
done
redis-cli -p "$redis_port" ping >/dev/null 2>&1 || { echo "cluster.sh: redis-server did not start" >&2; exit 1; }

"${api_cmd[@]}" >"$data/logs/api.log" 2>&1 &
pids+=($!)
for ((i = 1; i <= workers; i++)); do
  worker_cmd "$i"
  mkdir -p "$data/worker-$i"
  "${worker[@]}" >"$data/logs/worker-$i.log" 2>&1 &
  pids+=($!)
done
echo "cluster.sh: redis $queue, API http://127.0.0.1:$port, $workers workers (logs in $data/logs)" >&2

# Run until any process ends (or a signal arrives); then stop the rest.
wait -n "${pids[@]}" || true
echo "cluster.sh: a process exited; stopping the cluster" >&2
