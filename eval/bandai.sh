#!/usr/bin/env bash
# Bandai Namco Research Motiondataset-1, pre-cut, leave-styles-out (issue 12): five folds of
# three styles each, in the order of cfg/style_label.txt; fold k searches styles 3k..3k+2
# with the other twelve styles as teachers. Name = content. Only contents the teacher styles
# have count. `buyofu eval-folds` writes the label files (buyofu::eval::folds) to
# target/eval-bandai/; BUYOFU_DATA overrides ../shared/data. Two tables per fold:
# - `knn` and `nearest` with `buyofu eval`'s defaults (picked on Shorin-ryu, never on this data);
# - `--clips`: the range search's comparison (and travel), the key setting and the travel
#   weight chosen on the teacher styles alone (four groups of three styles, each searched with
#   the other three); with `--compare keys` the keys, with `--compare teachers` keys or poses
#   as the teacher styles choose.
set -euo pipefail
cd "$(dirname "$0")/.."
data="${BUYOFU_DATA:-../shared/data}/bandai-namco-motion-1"
if [ ! -d "$data" ]; then
    echo "skipping Bandai Namco: $data is absent"
    exit 0
fi
out=target/eval-bandai
bin=target/release/buyofu
[ -x "$bin" ] || cargo build --release -q
"$bin" eval-folds --data "$data/data" --styles "$data/cfg/style_label.txt" --per-fold 3 --out "$out" |
    while read -r line; do
        echo "== $line"
        k=$(sed 's/^fold \([0-9]*\):.*/\1/' <<<"$line")
        "$bin" eval --teacher "$out/fold$k-teacher.tsv" --database "$out/fold$k-database.tsv" --mode knn,nearest \
            --part body | grep -E '^(mode|recall)' || true
        teach_args=()
        for t in "$out/fold$k-teacher-g"*.tsv; do teach_args+=(--teacher "$t"); done
        for compare in keys teachers; do
            "$bin" eval --clips --choose --travel teachers --compare $compare "${teach_args[@]}" \
                --database "$out/fold$k-database.tsv" 2>/dev/null | grep -E '^(chosen|recall)' |
                sed "s/^/clips, compare $compare: /" || true
        done
    done
