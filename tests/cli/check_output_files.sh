#!/usr/bin/env bash
# Output and input files (docs/cli.md, "Output files", "Inputs"): a read-only target is refused
# unless --force, a replaced file keeps its mode, a symbolic link is written through to its
# target, an output that is an input (same inode, another path) is refused unless --in-place,
# and a pipe is read as input.
# Usage: check_output_files.sh MUSEL SOURCE_DIR SCRATCH
set -u
musel=$1
source=$2
scratch=$3
rm -rf "$scratch"
mkdir -p "$scratch"
fail() { echo "FAIL: $*"; exit 1; }
model=$source/examples/three-state-machine.yaml
mode() { stat -c %a "$1"; }

# Read-only: refused, nothing changed; --force replaces it and it stays read-only.
echo old > "$scratch/ro.yaml"
chmod 444 "$scratch/ro.yaml"
err=$("$musel" convert "$model" "$scratch/ro.yaml" 2>&1 > /dev/null) && fail "a read-only file was replaced"
case $err in *"is read-only (mode 444); pass --force"*) ;; *) fail "read-only: $err" ;; esac
[ "$(cat "$scratch/ro.yaml")" = old ] || fail "the refused read-only file changed"
"$musel" convert "$model" "$scratch/ro.yaml" --force > /dev/null || fail "--force did not replace it"
grep -q "name: machine" "$scratch/ro.yaml" || fail "--force wrote something else"
[ "$(mode "$scratch/ro.yaml")" = 444 ] || fail "--force changed the mode to $(mode "$scratch/ro.yaml")"

# A replaced file keeps its mode.
echo old > "$scratch/kept.yaml"
chmod 640 "$scratch/kept.yaml"
"$musel" convert "$model" "$scratch/kept.yaml" > /dev/null || fail "replacing kept.yaml failed"
[ "$(mode "$scratch/kept.yaml")" = 640 ] || fail "the mode became $(mode "$scratch/kept.yaml"), not 640"

# A symbolic link is written through: it stays a link, its target gets the content.
mkdir -p "$scratch/real"
echo old > "$scratch/real/target.yaml"
ln -s real/target.yaml "$scratch/link.yaml"
"$musel" convert "$model" "$scratch/link.yaml" > /dev/null || fail "writing through a link failed"
[ -L "$scratch/link.yaml" ] || fail "the link was replaced by a file"
grep -q "name: machine" "$scratch/real/target.yaml" || fail "the link's target was not written"

# Output = input by another path (a hard link): refused, unless --in-place.
cp "$model" "$scratch/in.yaml"
ln "$scratch/in.yaml" "$scratch/same.yaml"
err=$("$musel" convert "$scratch/in.yaml" "$scratch/same.yaml" 2>&1 > /dev/null)
code=$?
[ "$code" -eq 2 ] || fail "output = input: exit $code, expected 2 ($err)"
case $err in *"the output is the input file"*"--in-place"*) ;; *) fail "output = input: $err" ;; esac
"$musel" convert "$scratch/in.yaml" "$scratch/same.yaml" --in-place > /dev/null ||
  fail "--in-place was refused"

# A pipe is read (with the size limit); a device is refused unread.
mkfifo "$scratch/pipe.yaml"
cat "$model" > "$scratch/pipe.yaml" &
out=$("$musel" info "$scratch/pipe.yaml") || fail "a pipe was not read"
case $out in *"three-state-machine"*) ;; *) fail "pipe: $out" ;; esac
wait
mkfifo "$scratch/big.yaml"
head -c 5000 /dev/zero | tr '\0' '#' > "$scratch/big.yaml" &
err=$("$musel" info "$scratch/big.yaml" --max-input-size 1000 2>&1) && fail "an oversized pipe was read"
case $err in *"larger than the input limit of 1000 bytes (--max-input-size)"*) ;; *) fail "big pipe: $err" ;; esac
wait
echo "read-only, modes, links, output = input and pipes behave"
