#!/usr/bin/env bash
# Re-runs the commands behind the figures of docs/accuracy.md and docs/performance.md and writes
# each figure's output to docs/figures/<name>.json, or docs/figures/<name>.txt where the command
# has no JSON output (the tests, `coilpick sim`, the criterion bench). Every file is written under
# a temporary name and moved into place when its command has succeeded, so an interrupted or
# failed run leaves no partial figure.
#
# Usage: scripts/figures.sh [--quick] [--list] [NAME...]
#   --quick   skip the long figures: the five-run picking trials (20-30 min each on two cores)
#   --list    print the figure names (long ones marked) and exit
#   NAME...   run only these figures (default: all)
#
# Uses target/release/coilpick, built with `cargo build --release` only if it is missing.
# `make figures` runs this script (QUICK=1 for --quick, NAMES="a b" for some figures).
set -euo pipefail

cd "$(dirname "$0")/.."

CARGO=${CARGO:-cargo}
TARGET=${CARGO_TARGET_DIR:-target}
BIN=$TARGET/release/coilpick
OUT=docs/figures
WORK=$TARGET/figures-work
SIM=presets/paper-spring-sim.json
WEIGHTED=presets/paper-spring-sim-weighted.json

# Figures in the order they are run; the long ones also in LONG.
FIGURES=(
  # docs/accuracy.md
  calibrate-opencv-sample
  test-hand-eye
  fit-paper-seed100
  fit-sim-seed100
  fit-sim-seed300
  fit-sim-touchoff-seed100
  fit-sim-touchoff-seed300
  fit-weighted-seed100
  eval-singles30-seed7-sim
  eval-singles60-seed7-sim
  eval-singles60-seed37-sim
  eval-singles60-seed7-weighted
  eval-singles60-seed37-weighted
  eval-singles60-seed100-weighted
  eval-piles6-seed1-sim
  eval-piles6-seed1-weighted
  test-pile-physics
  # docs/performance.md
  bench-pipeline
  bench-pathological
  sim-pile45-seed1
  sim-single-seed1
  detect-pile45-seed1-sim
  detect-pile45-seed1-weighted
  gui-measure
  # both (long)
  trial-sim-seed6
  trial-weighted-seed6
  trial-sim-unchecked-seed6
)
LONG=(trial-sim-seed6 trial-weighted-seed6 trial-sim-unchecked-seed6)

is_long() {
  local n
  for n in "${LONG[@]}"; do [[ $n == "$1" ]] && return 0; done
  return 1
}

is_figure() {
  local n
  for n in "${FIGURES[@]}"; do [[ $n == "$1" ]] && return 0; done
  return 1
}

# emit NAME EXT CMD...: runs CMD with its stdout into a temporary file, moved to
# docs/figures/NAME.EXT once CMD has succeeded.
emit() {
  local name=$1 ext=$2
  shift 2
  local tmp="$OUT/.$name.$ext.tmp"
  "$@" >"$tmp" || { rm -f "$tmp"; return 1; }
  mv "$tmp" "$OUT/$name.$ext"
}

# Samples of `fit --sim 60 --seed SEED` with the simulator's truth, for --validate.
samples_sim() {
  local file="$WORK/samples-sim-seed$1.csv"
  if [[ ! -f $file ]]; then
    "$BIN" fit --sim 60 --seed "$1" --with-e --with-theta --preset "$SIM" \
      --save-samples "$file" >/dev/null || return 1
  fi
  echo "$file"
}

# The 45-spring pile of seed 1, rendered once per run of this script.
pile_seed1() {
  if [[ ! -f $WORK/pile-seed1/left.png ]]; then
    "$BIN" sim --springs 45 --seed 1 --out "$WORK/pile-seed1" >/dev/null || return 1
  fi
  echo "$WORK/pile-seed1"
}

# ---- docs/accuracy.md ------------------------------------------------------------------------

fig_calibrate_opencv_sample() {
  # The calibration file goes to the work folder, not into calib/.
  emit calibrate-opencv-sample json "$BIN" calibrate --pairs tests/data/opencv-stereo-chessboard \
    --board 9x6 --square 30 --out "$WORK/opencv-sample.json" --json
}

fig_test_hand_eye() {
  # No command: the figures are the unit tests' own; their pass/fail output is kept as text.
  emit test-hand-eye txt "$CARGO" test --release --lib hand_eye
}

fig_fit_paper_seed100() {
  emit fit-paper-seed100 json "$BIN" fit --sim 40 --seed 100 --json
}

fig_fit_sim_seed100() {
  emit fit-sim-seed100 json "$BIN" fit --sim 60 --seed 100 --with-e --with-theta --preset "$SIM" \
    --save-samples "$WORK/samples-sim-seed100.csv" --json
}

fig_fit_sim_seed300() {
  emit fit-sim-seed300 json "$BIN" fit --sim 60 --seed 300 --with-e --with-theta --preset "$SIM" \
    --save-samples "$WORK/samples-sim-seed300.csv" --json
}

fig_fit_sim_touchoff_seed100() {
  local other
  other=$(samples_sim 300)
  emit fit-sim-touchoff-seed100 json "$BIN" fit --sim 60 --seed 100 --with-e --with-theta \
    --touch-off --preset "$SIM" --validate "$other" --json
}

fig_fit_sim_touchoff_seed300() {
  local other
  other=$(samples_sim 100)
  emit fit-sim-touchoff-seed300 json "$BIN" fit --sim 60 --seed 300 --with-e --with-theta \
    --touch-off --preset "$SIM" --validate "$other" --json
}

fig_fit_weighted_seed100() {
  emit fit-weighted-seed100 json "$BIN" fit --sim 60 --seed 100 --with-e --with-theta \
    --preset "$WEIGHTED" --json
}

eval_singles() { # NAME COUNT SEED PRESET
  emit "$1" json "$BIN" eval --singles "$2" --seed "$3" --preset "$4" --json
}

fig_eval_singles30_seed7_sim() { eval_singles eval-singles30-seed7-sim 30 7 "$SIM"; }
fig_eval_singles60_seed7_sim() { eval_singles eval-singles60-seed7-sim 60 7 "$SIM"; }
fig_eval_singles60_seed37_sim() { eval_singles eval-singles60-seed37-sim 60 37 "$SIM"; }
fig_eval_singles60_seed7_weighted() { eval_singles eval-singles60-seed7-weighted 60 7 "$WEIGHTED"; }
fig_eval_singles60_seed37_weighted() { eval_singles eval-singles60-seed37-weighted 60 37 "$WEIGHTED"; }
fig_eval_singles60_seed100_weighted() { eval_singles eval-singles60-seed100-weighted 60 100 "$WEIGHTED"; }

fig_eval_piles6_seed1_sim() {
  emit eval-piles6-seed1-sim json "$BIN" eval --generate 6 --seed 1 --preset "$SIM" --json
}

fig_eval_piles6_seed1_weighted() {
  emit eval-piles6-seed1-weighted json "$BIN" eval --generate 6 --seed 1 --preset "$WEIGHTED" --json
}

fig_test_pile_physics() {
  # No command gives the clearance of a poured pile: the tests measure it; their output is text.
  emit test-pile-physics txt "$CARGO" test --release --test simulated_cell -- \
    no_two_settled_springs_interpenetrate clearance_between_springs_is_measured_right
}

# ---- docs/performance.md ---------------------------------------------------------------------

fig_bench_pipeline() {
  # criterion's report is text; its estimates (JSON, one file per benchmark) are gathered into
  # one object keyed by benchmark, taking only those this run wrote.
  local stamp="$WORK/bench-stamp" tmp="$OUT/.bench-pipeline.json.tmp" first=1 f key
  touch "$stamp"
  emit bench-pipeline txt "$CARGO" bench --bench pipeline
  {
    printf '{\n'
    while IFS= read -r f; do
      key=${f#"$TARGET"/criterion/}
      key=${key%/new/estimates.json}
      [[ $first == 1 ]] || printf ',\n'
      first=0
      printf '  "%s": ' "$key"
      cat "$f"
    done < <(find "$TARGET/criterion" -path '*/new/estimates.json' -newer "$stamp" | sort)
    printf '\n}\n'
  } >"$tmp" || { rm -f "$tmp"; return 1; }
  mv "$tmp" "$OUT/bench-pipeline.json"
}

fig_bench_pathological() {
  emit bench-pathological txt "$CARGO" bench --bench pathological
}

fig_sim_pile45_seed1() {
  # `coilpick sim` reports its times as one line of text.
  rm -rf "$WORK/pile-seed1"
  emit sim-pile45-seed1 txt "$BIN" sim --springs 45 --seed 1 --out "$WORK/pile-seed1"
}

fig_sim_single_seed1() {
  rm -rf "$WORK/single-seed1"
  emit sim-single-seed1 txt "$BIN" sim --single --seed 1 --out "$WORK/single-seed1"
}

detect_three() { # PILE PRESET: three detection JSONs as one array
  # Called by emit inside `||`, where set -e does not apply: each failure is returned.
  local k
  printf '[\n'
  for k in 1 2 3; do
    [[ $k == 1 ]] || printf ',\n'
    "$BIN" detect --left "$1/left.png" --right "$1/right.png" --preset "$2" || return 1
  done
  printf ']\n'
}

fig_detect_pile45_seed1_sim() {
  local pile
  pile=$(pile_seed1)
  emit detect-pile45-seed1-sim json detect_three "$pile" "$SIM"
}

fig_detect_pile45_seed1_weighted() {
  local pile
  pile=$(pile_seed1)
  emit detect-pile45-seed1-weighted json detect_three "$pile" "$WEIGHTED"
}

fig_gui_measure() {
  # The workbench writes its own JSON (`gui --measure`), under Xvfb as `make measure-gui` does.
  local tmp="$OUT/.gui-measure.json.tmp"
  rm -f "$tmp"
  if command -v xvfb-run >/dev/null; then
    xvfb-run -a -s "-screen 0 1600x900x24" "$BIN" gui --measure "$tmp" || { rm -f "$tmp"; return 1; }
  elif [[ -n ${DISPLAY:-} || -n ${WAYLAND_DISPLAY:-} ]]; then
    "$BIN" gui --measure "$tmp" || { rm -f "$tmp"; return 1; }
  else
    echo "figures: gui-measure needs xvfb-run or a display" >&2
    return 1
  fi
  [[ -s $tmp ]] || { rm -f "$tmp"; return 1; }
  mv "$tmp" "$OUT/gui-measure.json"
}

# ---- the picking trial (long) ----------------------------------------------------------------

trial() { # NAME ARGS...: the trial's JSON report, and its wall-clock time as NAME-wall.txt
  local name=$1 start end
  shift
  start=$(date +%s)
  emit "$name" json "$BIN" trial --springs 45 --runs 5 --seed 6 --json "$@"
  end=$(date +%s)
  emit "$name-wall" txt printf '%s s wall-clock, %s cores, %s\n' \
    "$((end - start))" "$(nproc)" "$(date -u +%Y-%m-%dT%H:%MZ)"
}

fig_trial_sim_seed6() { trial trial-sim-seed6 --preset "$SIM"; }
fig_trial_weighted_seed6() { trial trial-weighted-seed6 --preset "$WEIGHTED"; }
fig_trial_sim_unchecked_seed6() { trial trial-sim-unchecked-seed6 --no-collision-check --preset "$SIM"; }

# ---- main ------------------------------------------------------------------------------------

quick=0
selected=()
for arg in "$@"; do
  case $arg in
    --quick) quick=1 ;;
    --list)
      for n in "${FIGURES[@]}"; do
        if is_long "$n"; then echo "$n (long)"; else echo "$n"; fi
      done
      exit 0
      ;;
    -h | --help)
      sed -n '2,14p' "$0" | sed 's/^# \{0,1\}//'
      exit 0
      ;;
    -*)
      echo "figures: unknown option $arg (try --help)" >&2
      exit 2
      ;;
    *)
      if ! is_figure "$arg"; then
        echo "figures: no figure named $arg; the figures are:" >&2
        printf '  %s\n' "${FIGURES[@]}" >&2
        exit 2
      fi
      selected+=("$arg")
      ;;
  esac
done
if [[ ${#selected[@]} -eq 0 ]]; then
  selected=("${FIGURES[@]}")
fi
if [[ $quick == 1 ]]; then
  kept=()
  for n in "${selected[@]}"; do
    if is_long "$n"; then echo "figures: --quick: skipping $n" >&2; else kept+=("$n"); fi
  done
  selected=("${kept[@]+"${kept[@]}"}")
fi
if [[ ${#selected[@]} -eq 0 ]]; then
  echo "figures: nothing to run" >&2
  exit 0
fi

mkdir -p "$OUT"
rm -rf "$WORK"
mkdir -p "$WORK"
trap 'rm -rf "$WORK"' EXIT

# The release binary, built only when a selected figure uses it and it is missing.
needs_bin=0
for n in "${selected[@]}"; do
  case $n in test-* | bench-*) ;; *) needs_bin=1 ;; esac
done
if [[ $needs_bin == 1 && ! -x $BIN ]]; then
  echo "figures: $BIN is missing; building it" >&2
  "$CARGO" build --release
fi

failed=()
for n in "${selected[@]}"; do
  echo "figures: $n" >&2
  start=$(date +%s)
  set +e
  (
    set -e
    "fig_${n//-/_}"
  )
  rc=$?
  set -e
  end=$(date +%s)
  if [[ $rc == 0 ]]; then
    echo "figures: $n done in $((end - start)) s" >&2
  else
    echo "figures: $n FAILED (exit $rc); its figure file was left as it was" >&2
    failed+=("$n")
  fi
done

if [[ ${#failed[@]} -gt 0 ]]; then
  echo "figures: failed: ${failed[*]}" >&2
  exit 1
fi
echo "figures: written to $OUT/" >&2
