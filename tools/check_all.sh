#!/usr/bin/env bash
# Every documented target in turn — make test, make test-sanitize, make fuzz, make bench —
# each timed; a summary line per target and, at the end, the table the README's "Other
# targets" times come from. Goes on after a failure; exits 1 when any target failed.
# Logs: out/check_all/<target>.log. Usage: tools/check_all.sh [target ...] (default all four)
set -uo pipefail
cd "$(dirname "$0")/.."
targets=("$@")
[ ${#targets[@]} -eq 0 ] && targets=(test test-sanitize fuzz bench)
logs=out/check_all
mkdir -p "$logs"
summary=()
status=0
echo "machine: $(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs); $(date -u '+%F %H:%M UTC'); load $(cut -d' ' -f1 /proc/loadavg)"
for t in "${targets[@]}"; do
  start=$(date +%s)
  if make "$t" >"$logs/$t.log" 2>&1; then result=passed; else result=FAILED; status=1; fi
  secs=$(( $(date +%s) - start ))
  line=$(printf '%-14s %-7s %4d min %02d s  (log: %s)' "make $t" "$result" $((secs / 60)) $((secs % 60)) "$logs/$t.log")
  echo "$line"
  summary+=("$line")
done
echo
echo "summary ($(date -u '+%F %H:%M UTC')):"
printf '  %s\n' "${summary[@]}"
exit $status
