#!/usr/bin/env bash
# Run every benchmark the README's speed table quotes, twice, into benchmarks/results/*.json, then
# regenerate the table. Run it on a quiet machine (nothing else running): about 40 minutes here.
#   bash scripts/run_benchmarks.sh            # everything
#   bash scripts/run_benchmarks.sh node_cost  # only the named benchmarks (results file names)
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
source "$root/scripts/ros_env.sh"
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-$(( 20 + RANDOM % 60 ))}"
py="$("$root/scripts/bootstrap.sh")"
"$py" -m pip --disable-pip-version-check install --quiet -r "$root/benchmarks/requirements.txt"
cd "$root"
out=benchmarks/results
logs="$(mktemp -d)"   # the printed output; the numbers are in the results files
declare -A cmd=(
  [bench_simulator]="benchmarks/bench_simulator.py"
  [bench_sbhe]="benchmarks/bench_sbhe.py"
  [bench_recovery]="benchmarks/bench_recovery.py"
  [bench_classifier]="benchmarks/bench_classifier.py"
  [bench_reproduce]="benchmarks/bench_reproduce.py --full --solvers libsvm"
  [soak]="benchmarks/soak.py --frames 60000 --report-every 20000"
  [rclpy_floor]="benchmarks/bench_rclpy_floor.py --seconds 20"
  [node_cost]="benchmarks/bench_node_cost.py --seconds 20"
  [bench_skins]="benchmarks/bench_skins.py --skins 1 2 4 --modes inprocess processes --seconds 20"
  [bench_serial_driver]="benchmarks/bench_serial_driver.py"
  [inspect]="benchmarks/bench_inspect.py --runs 7"
  [discovery]="benchmarks/bench_discovery.py --rounds 2"
  [sweep]="benchmarks/bench_sweep.py --mesh-dir ../shared/ycb --rounds 1"
  # A/B of the middleware settings (docs/ros_graph.md, "Cost per message"); one run, two rounds
  [node_cost_fastdds_profile_ab]="benchmarks/bench_node_cost.py --scenarios chain --seconds 10
    --rounds 2 --baseline HEAD --baseline-env TACTILE_FASTDDS_PROFILE=off"
  [node_cost_async_publishing_ab]="benchmarks/bench_node_cost.py --scenarios chain --seconds 10
    --rounds 2 --baseline HEAD --baseline-env RMW_FASTRTPS_PUBLICATION_MODE=ASYNCHRONOUS"
  [node_cost_single_executor_ab]="benchmarks/bench_node_cost.py --scenarios chain --seconds 10
    --rounds 2 --baseline HEAD --baseline-env TACTILE_EXECUTOR=single"
)
runs_of() { case "$1" in *_ab) echo 1 ;; *) echo "1 2" ;; esac; }
order=(bench_sbhe bench_classifier bench_serial_driver bench_simulator bench_recovery rclpy_floor node_cost
       bench_skins soak bench_reproduce inspect discovery sweep node_cost_fastdds_profile_ab node_cost_async_publishing_ab
       node_cost_single_executor_ab)
names=("$@")
[ ${#names[@]} -gt 0 ] || names=("${order[@]}")
for name in "${names[@]}"; do
  [ -n "${cmd[$name]:-}" ] || { echo "run_benchmarks: unknown benchmark '$name'" >&2; exit 2; }
  rm -f "$out/$name.json"
  for run in $(runs_of "$name"); do
    echo "== $name, run $run: ${cmd[$name]} (load $(cut -d' ' -f1-3 /proc/loadavg))" >&2
    # shellcheck disable=SC2086
    "$py" ${cmd[$name]} --out "$out/$name.json" > "$logs/$name.run$run.log" 2>&1 \
      || { echo "run_benchmarks: $name failed, see $logs/$name.run$run.log" >&2; exit 1; }
  done
done
"$py" scripts/update_speed_docs.py
