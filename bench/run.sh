#!/usr/bin/env bash
# The real-model benchmark in one command (bench/README.md):
#
#   bench/run.sh            # everything: about 40 min on an idle 2-core machine; resumable
#   bench/run.sh --quick    # 2 small models (unremeshed) at target 100k tets, into bench/results-quick/
#   bench/run.sh --summary  # only rewrite summary.md and the plots from the JSONs
#
# Installs what it needs from Debian (libcgal-demo, prusa-slicer, gnuplot),
# builds the release tools, prepares the inputs (cached in bench/inputs/),
# runs each model x resolution in its own process (so peak RSS is per run),
# checks every run's part files with PrusaSlicer's own mesh check (prusa_check.py),
# slices the part sets, and writes bench/results/: runs/*.json, summary.md,
# plots/*.png. A run whose JSON exists is skipped: rerun to resume.
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
BENCH="$ROOT/bench"
BUILD="$ROOT/build-release"
MODE=full
case "${1:-}" in
  --quick) MODE=quick ;;
  --summary) MODE=summary ;;
  "") ;;
  *) echo "usage: bench/run.sh [--quick|--summary]" >&2; exit 2 ;;
esac
RESULTS="$BENCH/results"
[ "$MODE" = quick ] && RESULTS="$BENCH/results-quick"
INPUTS="$BENCH/inputs"
WORK="$BENCH/work"   # part STLs for slicing (large, gitignored)
mkdir -p "$RESULTS/runs" "$RESULTS/logs" "$INPUTS" "$WORK"
log() { echo "[$(date -u +%H:%M:%S)] $*"; }

if [ "$MODE" = summary ]; then
  python3 "$BENCH/summarize.py" "$RESULTS"
  exit 0
fi

# ---- Debian packages the benchmark needs beyond the normal build ----
need=()
for p in libcgal-demo prusa-slicer gnuplot-nox kicad-packages3d; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || need+=("$p")
done
if [ ${#need[@]} -gt 0 ]; then
  log "installing ${need[*]}"
  SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO=sudo
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${need[@]}"
fi
TARBALL=/usr/share/doc/libcgal-dev/data.tar.gz
MESHES="$WORK/cgal-data/data/meshes"
if [ ! -d "$MESHES" ]; then
  mkdir -p "$WORK/cgal-data"
  tar -xzf "$TARBALL" -C "$WORK/cgal-data" data/meshes
fi

# ---- build ----
if [ ! -f "$BUILD/build.ninja" ]; then
  cmake -S "$ROOT" -B "$BUILD" -G Ninja -DCMAKE_BUILD_TYPE=Release -DVOLSEG_BUILD_BENCH=ON \
        -DVOLSEG_BUILD_TESTS=OFF >/dev/null
fi
log "building prepare_inputs, volseg_eval"
ninja -C "$BUILD" -j"${VOLSEG_BENCH_JOBS:-2}" prepare_inputs volseg_eval >/dev/null
PREP="$BUILD/bench/prepare_inputs"
EVAL="$BUILD/bench/volseg_eval"

# ---- inputs ----
# The paper's scale: 300k-1.2M tets from 50k-200k-vertex inputs. Every model
# is remeshed to 52k vertices (the same rule for all; the remesher lands
# within about 2% of its target, so 50k would leave some below 50k), and both resolutions
# are tetrahedralized from that one input: target 300k and 1.2M tets with a
# TetGen radius-edge bound of 2.0 (volseg's default 1.6 adds enough Steiner
# points near a 50k-vertex surface to give about 1.5x the target: armadillo
# 451k for 300k). The scaling inputs are the unremeshed sources (closed and
# scaled only, 2.8k-3.2k vertices) so that 100k tets is reachable.
SIZE_MM=100
INPUT_VERTICES=52000
INPUT_TAG="$((INPUT_VERTICES / 1000))k"
RADIUS_EDGE=2.0
prepare() {  # name source out [switches...]
  local name=$1 src=$2 out=$3; shift 3
  if [ ! -s "$out" ]; then
    log "preparing $(basename "$out")"
    "$PREP" "$MESHES/$src" "$out" --size-mm $SIZE_MM "$@" > "$out.json.tmp"
    mv "$out.json.tmp" "$out.json"
  fi
}
mapfile -t MODELS < <(grep -v '^#' "$BENCH/models.tsv" | awk 'NF && $2 !~ /^kicad:/')
# CAD models (bench/models.tsv, kicad:...): converted once to OBJ + MTL, one
# label per material, scaled to the same 100 mm (bench/kicad_to_obj.py).
mapfile -t CAD < <(grep -v '^#' "$BENCH/models.tsv" | awk 'NF && $2 ~ /^kicad:/')
KICAD=/usr/share/kicad/3dmodels
if [ "$MODE" = quick ]; then
  MODELS=("elephant elephant.off 4 geodesic" "fandisk fandisk.off 3 bands")
  CAD=()
fi
for line in "${CAD[@]}"; do
  read -r name src labels painter <<<"$line"
  out="$INPUTS/$name.obj"
  if [ ! -s "$out" ]; then
    log "converting ${src#kicad:}"
    python3 "$BENCH/kicad_to_obj.py" "$KICAD/${src#kicad:}" "$out" --size-mm $SIZE_MM >/dev/null
  fi
done
for line in "${MODELS[@]}"; do
  read -r name src labels painter <<<"$line"
  if [ "$MODE" = full ]; then
    prepare "$name" "$src" "$INPUTS/$name-$INPUT_TAG.off" --target-vertices $INPUT_VERTICES
  fi
  prepare "$name" "$src" "$INPUTS/$name-raw.off" --no-remesh
done
FIXTURES=(sphere-cap cube torus dumbbell)
[ "$MODE" = quick ] && FIXTURES=()
# Input descriptions for the summary.
# Only this configuration's inputs (the cache may hold others).
python3 - "$INPUTS" "$RESULTS/inputs.json" "$INPUT_TAG" "$MODE" "${MODELS[@]}" <<'PY'
import json, os, sys
inputs, out, tag, mode, models = sys.argv[1], sys.argv[2], sys.argv[3], sys.argv[4], sys.argv[5:]
table = {}
for line in models:
    name, src, labels, painter = line.split()
    for kind in ([tag] if mode == "full" else []) + ["raw"]:
        f = os.path.join(inputs, "%s-%s.off.json" % (name, kind))
        if os.path.exists(f):
            d = json.load(open(f))
            d.update(painter=painter, labels=int(labels))
            table["%s-%s" % (name, kind)] = d
json.dump(table, open(out, "w"), indent=2)
PY

# ---- the run plan, in priority order (what finishes first is most useful) ----
PLAN="$RESULTS/plan.txt"
: > "$PLAN"
plan() { echo "$*" >> "$PLAN"; }   # name input labels painter target [flags]
for line in "${MODELS[@]}"; do
  read -r name src labels painter <<<"$line"
  if [ "$MODE" = full ]; then
    plan "$name-300k $INPUTS/$name-$INPUT_TAG.off $labels $painter 300000 --parts"
  else
    plan "$name-100k $INPUTS/$name-raw.off $labels $painter 100000 --parts"
  fi
done
for line in "${CAD[@]}"; do
  read -r name src labels painter <<<"$line"
  plan "cad-$name-300k $INPUTS/$name.obj $labels none 300000"
done
for f in "${FIXTURES[@]}"; do plan "fixture-$f-300k fixture:$f 1 none 300000"; done
if [ "$MODE" = full ]; then
  for t in 100000 200000 400000; do
    for m in elephant knot; do
      plan "scaling-$m-$((t / 1000))k $INPUTS/$m-raw.off 4 geodesic $t --no-baseline"
    done
  done
  for line in "${MODELS[@]}"; do
    read -r name src labels painter <<<"$line"
    plan "$name-1.2M $INPUTS/$name-$INPUT_TAG.off $labels $painter 1200000"
  done
  for t in 800000 1200000; do
    for m in elephant knot; do
      plan "scaling-$m-$((t / 1000))k $INPUTS/$m-raw.off 4 geodesic $t --no-baseline"
    done
  done
fi

# ---- runs ----
while read -r -u 3 name input labels painter target flags; do
  json="$RESULTS/runs/$name.json"
  # Every run writes its part files: PrusaSlicer checks them below (issue 21),
  # and the --parts runs are also sliced at the end.
  parts_args=(--parts-dir "$WORK/parts/$name")
  extra=()
  case "$flags" in
    *--no-baseline*) extra=(--no-baseline) ;;
  esac
  if [ ! -s "$json" ]; then
    log "run $name ($target tets)"
    rm -rf "$WORK/parts/$name"
    if ! "$EVAL" --input "$input" --labels "$labels" --painter "$painter" --target-tets "$target" \
         --radius-edge-ratio $RADIUS_EDGE --name "$name" --out "$json" "${parts_args[@]}" "${extra[@]}" \
         > "$RESULTS/logs/$name.log" 2>&1; then
      log "run $name FAILED (see $RESULTS/logs/$name.log)"
      continue
    fi
    tail -1 "$RESULTS/logs/$name.log"
  fi
  if [ ! -s "$RESULTS/runs/$name.prusa.json" ] && [ -d "$WORK/parts/$name/volseg" ]; then
    python3 "$BENCH/prusa_check.py" "$WORK/parts/$name" "$RESULTS/runs/$name.prusa.json" \
      >> "$RESULTS/logs/$name.log" 2>&1 || log "PrusaSlicer check of $name FAILED"
  fi
  python3 "$BENCH/summarize.py" "$RESULTS" > /dev/null || true
done 3< "$PLAN"

# ---- print time: after every timed run, so that slicing never overlaps one ----
while read -r -u 3 name input labels painter target flags; do
  case "$flags" in *--parts*) ;; *) continue ;; esac
  if [ ! -s "$RESULTS/runs/$name.print.json" ] && [ -d "$WORK/parts/$name" ]; then
    log "slicing $name"
    python3 "$BENCH/slice.py" "$WORK/parts/$name" "$RESULTS/runs/$name.print.json" \
      >> "$RESULTS/logs/$name.log" 2>&1 || log "slicing $name FAILED"
    python3 "$BENCH/summarize.py" "$RESULTS" > /dev/null || true
  fi
done 3< "$PLAN"

python3 "$BENCH/summarize.py" "$RESULTS"
log "done: $RESULTS/summary.md"
