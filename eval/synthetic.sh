#!/usr/bin/env bash
# The synthetic half of the retrieval evaluation (issue 4): the simulator's kata performed by 3
# actors (seed 1), written as BVH with its per-part ground truth, split into one label file per
# actor. Usage: eval/synthetic.sh [OUT_DIR] (default target/eval-synthetic); prints OUT_DIR.
# The files are generated, not committed: the same seed gives the same files.
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-target/eval-synthetic}
sim=target/release/buyofu-sim
[ -x "$sim" ] || cargo build --release -q -p buyofu-sim
mkdir -p "$out"
if [ ! -s "$out/a2.tsv" ]; then
  rm -f "$out/truth.tsv"
  # The simulator writes the files, then serves a pseudo-terminal until stopped: stop it (and
  # only it) once the truth, written last and in one piece, is there.
  "$sim" --source synthetic --actors 3 --seed 1 --write-bvh "$out/kata.bvh" --truth "$out/truth.tsv" \
    >/dev/null 2>"$out/sim.log" &
  pid=$!
  for _ in $(seq 600); do
    [ -s "$out/truth.tsv" ] && break
    kill -0 "$pid" 2>/dev/null || { cat "$out/sim.log" >&2; exit 1; }
    sleep 0.1
  done
  kill "$pid" 2>/dev/null || true
  wait "$pid" 2>/dev/null || true
  [ -s "$out/truth.tsv" ] || { echo "synthetic.sh: the simulator wrote no truth" >&2; exit 1; }
  for k in 0 1 2; do
    { echo "# synthetic kata, actor $k (buyofu-sim --actors 3 --seed 1), per-part ground truth"
      grep "^kata-a$k.bvh" "$out/truth.tsv"; } > "$out/a$k.tsv"
  done
fi
echo "$out"
