#!/usr/bin/env bash
# The retrieval evaluation (issue 4), every table from one command:
# - Shorin-ryu (../shared/data, or $BUYOFU_DATA): the 360 clips, dictionary from two sessions, the
#   third searched, all three rotations;
# - synthetic (eval/synthetic.sh): the simulator's kata by 3 actors, teacher two actors, the third
#   searched, all three rotations; per part only (its truth has no whole-body rows).
# Each under the paper's key (n = m = 5, one site a part) and under `buyofu eval`'s default key
# (n = 8, m = 9, both feet, hand and forearm), picked on all three Shorin-ryu sessions (README,
# Retrieval evaluation: each rotation's database took part, so its Shorin-ryu figures are optimistic). Printed: per mode and part the mean recall, precision (and for ranked P@R, mAP)
# over the rotations, and each rotation's recall/precision.
# Then Shorin-ryu with the settings chosen per rotation on its two teacher sessions only
# (`buyofu eval --choose`, default grid, body): per rotation the chosen setting and the database
# session's recall/precision, and the mean.
# Then issue 12's tables: Shorin-ryu's continuous takes (settings, travel and reject distance
# chosen on the teachers; keys, then keys or poses), the pre-cut clips through the range search,
# the Bandai Namco leave-styles-out folds (eval/bandai.sh) and the boundary detector.
# Usage: eval/run.sh [MODE...] (default: exact within:1 within:2 ranked nearest knn knn:3)
set -euo pipefail
cd "$(dirname "$0")"
root=$(cd .. && pwd)
bin=$root/target/release/buyofu
(cd .. && cargo build --release -q -p buyofu)
modes=("$@")
[ ${#modes[@]} -gt 0 ] || modes=(exact within:1 within:2 ranked nearest knn knn:3)
modelist=$(IFS=,; echo "${modes[*]}")
paper=(--n 5 --m 5 --legs right_foot --right-arm right_hand --left-arm left_hand)
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT

# table TITLE PARTS LABEL_PREFIX LABEL_SUFFIX KEY_ARGS...: three rotations (teacher 1 2 / db 3,
# 1 3 / 2, 2 3 / 1) of label files PREFIX<k>SUFFIX.
table() {
  local title=$1 parts=$2 pre=$3 suf=$4
  shift 4
  : > "$tmp/out"
  for rot in "1 2 3" "1 3 2" "2 3 1"; do
    set -- $rot "$@"
    local a=$1 b=$2 c=$3
    shift 3
    "$bin" eval --teacher "$pre$a$suf" --teacher "$pre$b$suf" --database "$pre$c$suf" \
      --mode "$modelist" --part "$parts" --json "$@" | sed "s/^/$c\t/" >> "$tmp/out"
  done
  echo "== $title"
  python3 - "$tmp/out" <<'PY'
import json, sys
by = {}
for line in open(sys.argv[1]):
    rot, js = line.split("\t", 1)
    r = json.loads(js)
    mode = "ranked" if r["mode"] == "ranked:0" else r["mode"]
    by.setdefault((mode, r["part"]), []).append((rot, r))
fmt = lambda v: "  -  " if v is None else f"{v:.3f}"
def mean(rs, k):
    return None if any(r[k] is None for _, r in rs) else sum(r[k] for _, r in rs) / len(rs)
print(f"{'mode':<9} {'part':<10} {'recall':>6} {'prec.':>6} {'P@R':>6} {'mAP':>6}   per rotation recall/precision (database 3, 2, 1)")
for (mode, part), rs in by.items():
    per = " ".join(f"{fmt(r['recall'])}/{fmt(r['precision'])}" for _, r in rs)
    print(f"{mode:<9} {part:<10} {fmt(mean(rs, 'recall')):>6} {fmt(mean(rs, 'precision')):>6} "
          f"{fmt(mean(rs, 'p_at_r')):>6} {fmt(mean(rs, 'map')):>6}   {per}")
PY
}

data=${BUYOFU_DATA:-$root/../shared/data}
if [ -d "$data" ]; then
  data=$(cd "$data" && pwd)
  # The label files name clips as ../../shared/data/…: point them at $data.
  for s in 1 2 3; do
    sed "s#^\.\./\.\./shared/data#$data#" "shorinryu-session$s.tsv" > "$tmp/shorin$s.tsv"
  done
  parts=body,head,right_arm,left_arm,trunk,legs
  table "Shorin-ryu, paper key (n=5 m=5, right foot, hands)" $parts "$tmp/shorin" .tsv "${paper[@]}"
  table "Shorin-ryu, default key (n=8 m=9, both feet, hand+forearm; picked with all 3 sessions)" $parts "$tmp/shorin" .tsv

  # Per rotation: the sweep on its two teacher sessions (progress to $tmp/choose<db>.err, its last
  # line echoed), then the database session with the winner.
  : > "$tmp/chosen"
  for rot in "1 2 3" "1 3 2" "2 3 1"; do
    set -- $rot
    echo "choosing for database session $3 on sessions $1 and $2 ..." >&2
    if ! "$bin" eval --choose --teacher "$tmp/shorin$1.tsv" --teacher "$tmp/shorin$2.tsv" \
      --database "$tmp/shorin$3.tsv" --part body --json > "$tmp/choose$3.json" 2> "$tmp/choose$3.err"; then
      cat "$tmp/choose$3.err" >&2
      exit 1
    fi
    tail -1 "$tmp/choose$3.err" >&2
    printf '%s\t%s,%s\t' "$3" "$1" "$2" >> "$tmp/chosen"
    cat "$tmp/choose$3.json" >> "$tmp/chosen"
  done
  # Continuous (issue 12): each rotation's database session joined into one take, boundaries
  # detected, names searched as time ranges, IoU >= 0.5; reject distance chosen on the teachers.
  # Twice: the keys alone (session 5's protocol), then keys or poses as the teachers choose.
  continuous() {
    echo "== Shorin-ryu, continuous takes (buyofu eval --continuous --choose --travel teachers $*: key, travel weight and reject chosen on the teachers, IoU >= 0.5)"
    : > "$tmp/cont"
    for rot in "1 2 3" "1 3 2" "2 3 1"; do
      set -- $rot "$@"
      echo "continuous: choosing for database session $3 on sessions $1 and $2 ..." >&2
      printf '%s\t%s,%s\t' "$3" "$1" "$2" >> "$tmp/cont"
      local a=$1 b=$2 c=$3 t0=$SECONDS
      shift 3
      "$bin" eval --continuous --choose --travel teachers "$@" --json --teacher "$tmp/shorin$a.tsv" \
        --teacher "$tmp/shorin$b.tsv" --database "$tmp/shorin$c.tsv" 2>/dev/null >> "$tmp/cont"
      echo "continuous: database session $c done in $((SECONDS - t0)) s" >&2
    done
    python3 - "$tmp/cont" <<'PY'
import json, sys
rows = [line.split("\t", 2) for line in open(sys.argv[1])]
print(f"{'db':<3} {'teachers':<9} {'recall':>6} {'prec.':>6} {'mAP':>6} {'reject':>7}  chosen key")
for db, teachers, js in rows:
    o = json.loads(js)
    r = o["report"]
    print(f"{db:<3} {teachers:<9} {r['recall']:>6.3f} {r['precision']:>6.3f} {r['map']:>6.3f} {r['reject'] or 0:>7.3f}  {o['chosen']['key']}")
mean = lambda k: sum(json.loads(js)["report"][k] for _, _, js in rows) / len(rows)
print(f"{'mean':<13} {mean('recall'):>6.3f} {mean('precision'):>6.3f} {mean('map'):>6.3f}")
PY
  }
  continuous --grid-travel 0,0.5,1
  continuous --compare teachers --grid-travel 0,0.25,0.5,1
  # Pre-cut clips through the range search (buyofu::eval::clips): the key setting, the travel
  # weight and the comparison (keys or poses) chosen on the teacher sessions (each searched
  # with the other as teachers).
  echo "== Shorin-ryu, pre-cut clips through the range search (buyofu eval --clips --choose --travel teachers --compare teachers)"
  for rot in "1 2 3" "1 3 2" "2 3 1"; do
    set -- $rot
    "$bin" eval --clips --choose --travel teachers --compare teachers --json --teacher "$tmp/shorin$1.tsv" --teacher "$tmp/shorin$2.tsv" \
      --database "$tmp/shorin$3.tsv" 2>/dev/null | python3 -c "
import json, sys
o = json.load(sys.stdin)
print(f\"db $3 teachers $1,$2  recall {o['report']['recall']:.3f} precision {o['report']['precision']:.3f}  {o['chosen']['key']}\")"
  done
  echo "== Shorin-ryu, settings chosen per rotation on its teacher sessions only"
  python3 - "$tmp/chosen" <<'PY'
import json, sys
rows = []
for line in open(sys.argv[1]):
    db, teachers, js = line.split("\t", 2)
    rows.append((db, teachers, json.loads(js)))
print("(buyofu eval --choose, default grid, part body: each rotation's setting is the best mean of")
print(" (recall + precision) / 2 over its two ordered teacher-session pairs; the database session is")
print(" searched once, with that setting)")
print(f"{'db':<3} {'teachers':<9} {'score':>6} {'recall':>6} {'prec.':>6}  chosen setting")
for db, teachers, r in rows:
    c, rep = r["chosen"], r["report"]
    setting = (f"n={c['n']} m={c['m']} legs={','.join(c['legs'])} right_arm={','.join(c['right_arm'])} "
               f"left_arm={','.join(c['left_arm'])} mode={c['mode']}")
    print(f"{db:<3} {teachers:<9} {c['score']:>6.3f} {rep['recall']:>6.3f} {rep['precision']:>6.3f}  {setting}")
mean = lambda k: sum(r["report"][k] for _, _, r in rows) / len(rows)
print(f"{'mean':<13} {'':>6} {mean('recall'):>6.3f} {mean('precision'):>6.3f}")
PY
else
  echo "skipping Shorin-ryu: $data not found (set BUYOFU_DATA to the shared data directory)"
fi

syn=$root/$("$root/eval/synthetic.sh" | tail -1)
parts=head,right_arm,left_arm,trunk,legs
echo "synthetic: no body tables (the simulator's truth has per-part rows only, no ranges all parts share)"
# Actors are files a0..a2; rotations name them 1..3.
for k in 1 2 3; do cp "$syn/a$((k - 1)).tsv" "$syn/actor$k.tsv"; done
table "synthetic kata, paper key (n=5 m=5, right foot, hands)" $parts "$syn/actor" .tsv "${paper[@]}"
table "synthetic kata, default key (n=8 m=9, both feet, hand+forearm; picked on Shorin-ryu)" $parts "$syn/actor" .tsv

# Bandai Namco, pre-cut, leave-styles-out (issue 12): default key, and --clips chosen on the
# teacher styles.
"$root/eval/bandai.sh"

# The boundary detector on the synthetic katas and on the joined Shorin-ryu clips (issue 12,
# item 5: recall of the clip joins, `pooled`, at ±5 frames of 30 fps).
echo "== boundary detector (buyofu eval-boundaries: per part and pooled, ±5 frames)"
BUYOFU_DATA="$data" "$bin" eval-boundaries
