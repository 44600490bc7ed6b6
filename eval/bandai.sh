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
    # The twelve teacher styles in four groups of three (style order), for choices made on
    # the teachers alone (each group searched with the other three as teachers).
    groups=()
    g=0
    for s in "${styles[@]}"; do
        [[ "$db_styles" == *" $s "* ]] && continue
        groups+=("$out/fold$k-teacher-g$((g / 3)).tsv")
        [ $((g % 3)) -eq 0 ] && : >"$out/fold$k-teacher-g$((g / 3)).tsv"
        g=$((g + 1))
    done
    for f in "$data"/data/*.bvh; do
        IFS=_ read -r _ content style _ <<<"$(basename "$f" .bvh)"
        if [[ "$db_styles" == *" $style "* ]]; then
            printf '%s\t%s\n' "$f" "$content" >>"$base.all"
        else
            printf '%s\t%s\n' "$f" "$content" >>"$teach"
            i=0
            for s in "${styles[@]}"; do
                [[ "$db_styles" == *" $s "* ]] && continue
                [ "$s" == "$style" ] && printf '%s\t%s\n' "$f" "$content" >>"$out/fold$k-teacher-g$((i / 3)).tsv"
                i=$((i + 1))
            done
        fi
    done
    taught=" $(cut -f2 "$teach" | sort -u | tr '\n' ' ') "
    while IFS=$'\t' read -r f content; do
        [[ "$taught" == *" $content "* ]] && printf '%s\t%s\n' "$f" "$content"
    done <"$base.all" >"$base"
    rm "$base.all"
    echo "== fold $k: database styles${db_styles}($(wc -l <"$base") clips), teachers $(wc -l <"$teach") clips"
    "$bin" eval --teacher "$teach" --database "$base" --mode knn,nearest --part body | grep -E '^(mode|knn|nearest|recall|precision)|recall' || true
    # The range search's comparison on the clips, the travel weight chosen on the teacher
    # groups alone (buyofu::eval::clips).
    teach_args=()
    for t in $(printf '%s\n' "${groups[@]}" | sort -u); do teach_args+=(--teacher "$t"); done
    "$bin" eval --clips --choose --travel teachers "${teach_args[@]}" --database "$base" 2>/dev/null |
        grep -E "^(chosen|recall)" | sed 's/^/clips: /' || true
done
