#!/usr/bin/env bash
# Fit a GPU call's copy of the tree into the 64 MiB it carries (../shared/gpu/README.md): every policy folder
# (checkpoints/ and the package's pgf_mjx/policies/) but the ones a call needs moves out of the tree, and the mujoco_studio wheel (never imported by the project's
# commands) out of .whl/; `in` puts everything back. Run from the repository root.
#   bash scripts/gpu/carry.sh out checkpoints/pgf_mappo checkpoints/chunk2   # keep these
#   bash scripts/gpu/carry.sh in
# Prints what the call would carry (tracked and untracked files git does not ignore, plus .whl/).
set -euo pipefail
HOLD=${HOLD:-/tmp/pgf_mjx_carry_hold}
mode=${1:?usage: carry.sh out KEEP... | in}; shift
case $mode in
  out)
    [ -e "$HOLD" ] && { echo "$HOLD exists: run 'carry.sh in' first"; exit 2; }
    for k in "$@"; do [ -d "$k" ] || { echo "no folder $k to keep"; exit 2; }; done
    mkdir -p "$HOLD"
    find checkpoints pgf_mjx/policies -name policy.json | while read -r f; do
      d=$(dirname "$f"); keep=0
      for k in "$@"; do case "$d/" in "${k%/}/"*) keep=1;; esac; done
      if [ $keep = 0 ]; then mkdir -p "$HOLD/$(dirname "$d")"; mv "$d" "$HOLD/$d"; fi
    done
    ls .whl/mujoco_studio-* > /dev/null 2>&1 && { mkdir -p "$HOLD/.whl"; mv .whl/mujoco_studio-* "$HOLD/.whl/"; }
    ;;
  in)
    [ -d "$HOLD" ] || { echo "nothing held in $HOLD"; exit 2; }
    (cd "$HOLD" && find . -name policy.json) | while read -r f; do
      d=$(dirname "${f#./}"); mkdir -p "$(dirname "$d")"; mv "$HOLD/$d" "$d"
    done
    [ -d "$HOLD/.whl" ] && mv "$HOLD"/.whl/* .whl/
    rm -rf "$HOLD"; git status --short checkpoints pgf_mjx/policies
    ;;
  *) echo "usage: carry.sh out KEEP... | in"; exit 2 ;;
esac
bytes=$( { git ls-files -z --cached --others --exclude-standard | xargs -0 stat -c %s 2>/dev/null; \
           find .whl -type f -exec stat -c %s {} + 2>/dev/null; } | awk '{s += $1} END {print s + 0}')
echo "carried: $((bytes / 1048576)) MiB of 64 (tree + .whl)"
