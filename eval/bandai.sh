#!/usr/bin/env bash
# Bandai Namco Research Motiondataset-1, pre-cut, leave-styles-out (issue 12): five folds of
# three styles each, in the order of cfg/style_label.txt; fold k searches styles 3k..3k+2
# with the other twelve styles as teachers. Name = content. Only contents the teacher styles
# have count (the database rows of other contents are left out). Settings: `buyofu eval`'s
# defaults (picked on Shorin-ryu, never on this data). Label files go to
# target/eval-bandai/; BUYOFU_DATA overrides ../shared/data.
set -euo pipefail
cd "$(dirname "$0")/.."
data="${BUYOFU_DATA:-../shared/data}/bandai-namco-motion-1"
if [ ! -d "$data" ]; then
    echo "skipping Bandai Namco: $data is absent"
    exit 0
fi
data="$(cd "$data" && pwd)"
out=target/eval-bandai
mkdir -p "$out"
bin=target/release/buyofu
[ -x "$bin" ] || cargo build --release -q
mapfile -t styles < <(sed 's/^dataset-1_//' "$data/cfg/style_label.txt")
for k in 0 1 2 3 4; do
    db_styles=" ${styles[$((3 * k))]} ${styles[$((3 * k + 1))]} ${styles[$((3 * k + 2))]} "
    teach="$out/fold$k-teacher.tsv"
    base="$out/fold$k-database.tsv"
    : >"$teach"
    : >"$base.all"
    for f in "$data"/data/*.bvh; do
        IFS=_ read -r _ content style _ <<<"$(basename "$f" .bvh)"
        if [[ "$db_styles" == *" $style "* ]]; then
            printf '%s\t%s\n' "$f" "$content" >>"$base.all"
        else
            printf '%s\t%s\n' "$f" "$content" >>"$teach"
        fi
    done
    taught=" $(cut -f2 "$teach" | sort -u | tr '\n' ' ') "
    while IFS=$'\t' read -r f content; do
        [[ "$taught" == *" $content "* ]] && printf '%s\t%s\n' "$f" "$content"
    done <"$base.all" >"$base"
    rm "$base.all"
    echo "== fold $k: database styles${db_styles}($(wc -l <"$base") clips), teachers $(wc -l <"$teach") clips"
    "$bin" eval --teacher "$teach" --database "$base" --mode knn,nearest --part body | grep -E '^(mode|knn|nearest|recall|precision)|recall' || true
done
