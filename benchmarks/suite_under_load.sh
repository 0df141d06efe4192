#!/usr/bin/env bash
# The README's test command beside two CPU-bound processes (one per core of a 2-core machine), RUNS times in a
# row: each run's exit status, wall seconds and pytest's last line.
#   bash benchmarks/suite_under_load.sh [RUNS]        (default 3; about 10 minutes a run on 2 cores)
set -u
cd "$(dirname "$0")/.."
for i in $(seq 1 "${1:-3}"); do
    python3 -c "while 1: pass" & a=$!
    python3 -c "while 1: pass" & b=$!
    start=$(date +%s)
    log=$(mktemp)
    python -m pytest -q -n 2 -p no:cacheprovider > "$log" 2>&1
    rc=$?
    kill "$a" "$b"
    echo "run $i: exit $rc, $(( $(date +%s) - start )) s, $(tail -n 1 "$log")"
done
