#!/usr/bin/env bash
# Run the test suite N times in a row and print each run's result line; exit 1 if any run failed.
#   bash scripts/test_repeat.sh N [pytest arguments ...]     (default: the whole suite, -n 2; -q is added)
#   bash scripts/test_repeat.sh 10 tests/ros/test_tools_record_replay.py -x
set -uo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
n="${1:?usage: test_repeat.sh N [pytest args]}"
shift
args=("$@")
[ ${#args[@]} -eq 0 ] && args=(tests -n 2)
source "$root/scripts/ros_env.sh"
py="$("$root/scripts/bootstrap.sh")"
cd "$root"
failed=0
for i in $(seq 1 "$n"); do
    start=$(date +%s)
    out="$("$py" -m pytest "${args[@]}" -q -p no:cacheprovider 2>&1)"
    rc=$?
    line="$(printf '%s\n' "$out" | grep -E '[0-9]+ (passed|failed|errors?)( |,|$)' | tail -1)"
    log="${TMPDIR:-/tmp}/test_repeat_run$i.log"
    printf '%s\n' "$out" > "$log"
    printf 'run %d/%d: rc %d, %s (%d s, load %s)\n' "$i" "$n" "$rc" "${line:-no result line}" \
        "$(( $(date +%s) - start ))" "$(cut -d' ' -f1-3 /proc/loadavg)"
    if [ "$rc" -ne 0 ]; then
        failed=$((failed + 1))
        printf '%s\n' "$out" | grep -E '^(FAILED|ERROR)' | sed 's/^/    /'
        echo "    full output: $log"
    fi
done
echo "$((n - failed)) of $n runs passed"
[ "$failed" -eq 0 ]
