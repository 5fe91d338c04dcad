#!/bin/sh
# run.sh NAME SECONDS - runs the libFuzzer harness build/fuzz/fuzz_NAME for SECONDS on its corpus
# (build/fuzz/corpus/NAME, seeded from tests/fuzz/seeds/NAME); prints its summary; fails on a
# crash, a leak or a broken property (the input is kept as build/fuzz/crash-NAME-*).
set -eu
name=$1
secs=$2
mkdir -p build/fuzz/corpus/"$name"
log=build/fuzz/"$name".log
if ./build/fuzz/fuzz_"$name" -max_total_time="$secs" -timeout=10 -rss_limit_mb=2048 \
	-artifact_prefix=build/fuzz/crash-"$name"- -print_final_stats=1 \
	build/fuzz/corpus/"$name" tests/fuzz/seeds/"$name" >"$log" 2>&1; then
	grep -E "^fuzz_$name:|stat::number_of_executed_units|^#[0-9]+.*DONE" "$log" | sed "s/^/  /"
else
	rc=$?
	tail -40 "$log"
	echo "fuzz_$name: FAILED (exit $rc); see $log" >&2
	exit 1
fi
