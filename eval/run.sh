#!/usr/bin/env bash
# The retrieval evaluation on ../shared/data (issue 4): the 360 Shorin-ryu clips, dictionary
# from two sessions, the third searched, all three rotations; Table 1 per mode and part, and
# the mean over rotations. Usage: eval/run.sh [MODE...] (default: exact within:1 within:2 ranked nearest)
set -euo pipefail
cd "$(dirname "$0")"
bin=../target/release/buyofu
[ -x "$bin" ] || (cd .. && cargo build --release -p buyofu)
[ -d ../../shared/data ] || { echo "skipping: ../shared/data not found"; exit 0; }
modes=("$@")
[ ${#modes[@]} -gt 0 ] || modes=(exact within:1 within:2 ranked nearest)
parts=(body head right_arm left_arm trunk legs)
rotations=("1 2 3" "1 3 2" "2 3 1")
for mode in "${modes[@]}"; do
  arg=$mode
  for part in "${parts[@]}"; do
    tmp=$(mktemp)
    for rot in "${rotations[@]}"; do
      set -- $rot
      "$bin" eval --teacher "shorinryu-session$1.tsv" --teacher "shorinryu-session$2.tsv" \
        --database "shorinryu-session$3.tsv" --mode "$arg" --part "$part" --json >> "$tmp"
    done
    python3 - "$mode" "$part" "$tmp" <<'PY'
import json, sys
mode, part, path = sys.argv[1:]
rs = [json.loads(l) for l in open(path)]
mean = lambda k: sum(r[k] for r in rs) / len(rs) if all(r[k] is not None for r in rs) else None
fmt = lambda v: "  -  " if v is None else f"{v:.3f}"
per = " ".join(f"{fmt(r['recall'])}/{fmt(r['precision'])}" for r in rs)
print(f"{mode:<10} {part:<10} recall {fmt(mean('recall'))} precision {fmt(mean('precision'))} "
      f"P@R {fmt(mean('p_at_r'))} mAP {fmt(mean('map'))}   per rotation (db 3, 2, 1): {per}")
PY
    rm -f "$tmp"
  done
done
