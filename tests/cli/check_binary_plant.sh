#!/usr/bin/env bash
# Binary plants through the command line (docs/model-format.md, "Binary plants"): text -> .mbp ->
# text gives the same file, every command gives the same answer on the .mbp as on the text
# model, `generate` writes the same plant in every format, and a damaged file is exit 1 with
# one line naming the section.
# Usage: check_binary_plant.sh MUSEL SOURCE_DIR SCRATCH
set -u
musel=$1
source=$2
scratch=$3
rm -rf "$scratch"
mkdir -p "$scratch"
fail() { echo "FAIL: $*"; exit 1; }
cd "$scratch" || fail "no scratch folder"

# Every shipped model: convert to .mbp and back gives the text that converting directly gives.
for model in "$source"/examples/three-state-machine.yaml "$source"/examples/counterexample.yaml \
  "$source"/examples/wonham/*.yaml "$source"/examples/robot/plant.yaml \
  "$source"/examples/robot/spec-s1.yaml "$source"/tests/data/yaml/two-component.yaml; do
  name=$(basename "$model" .yaml)
  "$musel" convert "$model" "$name.mbp" -q > /dev/null || fail "convert $model to .mbp"
  "$musel" convert "$name.mbp" "$name.back.yaml" -q > /dev/null || fail "convert $name.mbp back"
  "$musel" convert "$model" "$name.direct.yaml" -q > /dev/null || fail "convert $model to .yaml"
  cmp -s "$name.back.yaml" "$name.direct.yaml" || fail "$name: .mbp round trip differs"
done

# compose -o .mbp is the composition compose -o .yaml writes.
"$musel" compose "$source"/examples/wonham/transfer-line.yaml -o tl.mbp > /dev/null || fail "compose -o .mbp"
"$musel" compose "$source"/examples/wonham/transfer-line.yaml -o tl.yaml > /dev/null || fail "compose -o .yaml"
"$musel" convert tl.mbp tl.back.yaml > /dev/null || fail "convert tl.mbp"
cmp -s tl.back.yaml tl.yaml || fail "compose: .mbp and .yaml differ"

# The same answers from the binary plant as from the text model.
robot=$source/examples/robot
"$musel" measure "$robot/plant.yaml" --costs "$robot/costs.csv" --all --csv mu-text.csv > /dev/null || fail "measure yaml"
"$musel" convert "$robot/plant.yaml" robot.mbp --costs "$robot/costs.csv" > /dev/null || fail "convert robot with costs"
"$musel" measure robot.mbp --all --csv mu-binary.csv > /dev/null || fail "measure mbp"
cmp -s mu-text.csv mu-binary.csv || fail "measure: .mbp and .yaml differ"
"$musel" synthesize "$robot/plant.yaml" --costs "$robot/costs.csv" --rule optimal -o s-text.yaml > /dev/null || fail "synthesize yaml"
"$musel" synthesize robot.mbp --rule optimal -o s-binary.yaml > /dev/null || fail "synthesize mbp"
cmp -s s-text.yaml s-binary.yaml || fail "synthesize: .mbp and .yaml differ"
"$musel" supcon robot.mbp "$robot/spec-s1.yaml" -o sup-binary.yaml > /dev/null || fail "supcon mbp"
"$musel" supcon "$robot/plant.yaml" "$robot/spec-s1.yaml" -o sup-text.yaml > /dev/null || fail "supcon yaml"
cmp -s sup-text.yaml sup-binary.yaml || fail "supcon: .mbp and .yaml differ"

# generate: one plant, whatever the format; the seed matters.
for family in chain random; do
  "$musel" generate $family --states 500 --successors 4 --seed 9 -o g.mbp > /dev/null || fail "generate $family .mbp"
  "$musel" generate $family --states 500 --successors 4 --seed 9 -o g.yaml > /dev/null || fail "generate $family .yaml"
  "$musel" convert g.mbp g.back.yaml > /dev/null || fail "convert generated"
  cmp -s g.yaml g.back.yaml || fail "generate $family: .mbp and .yaml differ"
  "$musel" generate $family --states 500 --successors 4 --seed 10 -o g10.yaml > /dev/null || fail "seed 10"
  cmp -s g.yaml g10.yaml && fail "generate $family: seeds 9 and 10 gave the same plant"
done

# Damage: one flipped byte in the transitions, a truncation; exit 1, one line, the section named.
cp robot.mbp flipped.mbp
size=$(stat -c %s robot.mbp)
printf '\x55' | dd of=flipped.mbp bs=1 seek=$((size - 10)) conv=notrunc status=none
err=$("$musel" info flipped.mbp 2>&1 > /dev/null); code=$?
[ $code = 1 ] || fail "a flipped byte gave exit $code"
case $err in *"flipped.mbp: binary plant: section 'names': CRC-32 mismatch"*) ;; *) fail "flipped: $err" ;; esac
head -c 700 robot.mbp > cut.mbp
err=$("$musel" measure cut.mbp 2>&1 > /dev/null); code=$?
[ $code = 1 ] || fail "a truncated file gave exit $code"
case $err in *"cut.mbp: binary plant: section "*"truncated: the file has 700 bytes"*) ;; *) fail "cut: $err" ;; esac
[ "$(printf '%s\n' "$err" | wc -l)" = 1 ] || fail "more than one line: $err"
echo "musel: 1" > text.mbp
err=$("$musel" info text.mbp 2>&1 > /dev/null); code=$?
[ $code = 1 ] || fail "a text file named .mbp gave exit $code"
case $err in *"fewer than the 512-byte header"*) ;; *) fail "text.mbp: $err" ;; esac
echo "binary plants: ok"
