#!/usr/bin/env bash
# The GenICam figures of docs/cameras.md: two coilpick-fake-camera serving the bundled pair in
# a network namespace of their own; the pair rate and skew of 50 software-triggered pairs
# written to a folder, and the time of a whole `detect --live` (open both cameras, trigger,
# capture, detect, exit) by serial and by address. Run from the repository after
# `cargo build --release --bins`; needs `unshare` (root, or user namespaces with -r).
set -euo pipefail
if [ "${COILPICK_IN_NETNS:-}" != 1 ]; then
  flag=-n
  unshare -n true 2>/dev/null || flag=-rn
  exec env COILPICK_IN_NETNS=1 unshare "$flag" bash "$0" "$@"
fi
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
bin="$root/target/release"
sample="$root/assets/sample"
out="$(mktemp -d)"
trap 'kill $(jobs -p) 2>/dev/null; rm -rf "$out"' EXIT
ip link set lo up
ip addr add 127.0.0.2/8 dev lo
# Each fake camera runs until its stdin (a pipe from sleep) closes.
sleep 600 | "$bin/coilpick-fake-camera" --address 127.0.0.1 --serial LEFT1 --image "$sample/left.png" >/dev/null &
sleep 600 | "$bin/coilpick-fake-camera" --address 127.0.0.2 --serial RIGHT1 --image "$sample/right.png" >/dev/null &
sleep 1
start=$(date +%s.%N)
"$bin/coilpick" capture --left LEFT1 --right RIGHT1 --out "$out/pairs" --count 50 --max-skew-ms 200 \
  2>"$out/capture.log" >/dev/null
end=$(date +%s.%N)
echo "50 pairs (open, trigger, capture, write PNGs): $(awk -v a="$start" -v b="$end" 'BEGIN {printf "%.2f", b - a}') s"
grep -o 'skew [0-9.]* ms' "$out/capture.log" | awk '{print $2}' | sort -n |
  awk '{a[NR]=$1} END {printf "skew ms: min %s, median %s, p90 %s, max %s (n %d)\n", a[1], a[int((NR+1)/2)], a[int(NR*0.9)], a[NR], NR}'
for name in "LEFT1 RIGHT1" "127.0.0.1 127.0.0.2"; do
  set -- $name
  for i in 1 2 3; do
    s=$(date +%s.%N)
    "$bin/coilpick" detect --live --left "$1" --right "$2" --max-skew-ms 200 --compact >/dev/null 2>&1
    e=$(date +%s.%N)
    echo "detect --live --left $1 --right $2: $(awk -v a="$s" -v b="$e" 'BEGIN {printf "%.2f", b - a}') s"
  done
done
