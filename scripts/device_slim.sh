#!/usr/bin/env bash
# A borrowed GPU machine's call ships this checkout's working tree (tracked files and untracked files
# git does not ignore, plus the carried .whl/) and refuses more than 64 MiB. The committed results are
# larger than that, and a training job reads only the policies it resumes. So, around a GPU session:
#
#   bash scripts/device_slim.sh on [KEEP ...]  # take figures/, data/export/, data/policies/, data/training/,
#                                              # benchmarks/raw/ (what the benchmarks printed; nothing
#                                              # there reads it back)
#                                              # (minus each KEEP path: what the job resumes, e.g.
#                                              # data/training for seeds 1-2, data/policies for seed 0, or
#                                              # a folder below them, e.g. data/policies/PLS/seed0) out
#                                              # of the index and ignore them in .git/info/exclude: they
#                                              # stay on disk and are not shipped
#   bash scripts/device_slim.sh size           # bytes that would travel (tracked + untracked-not-ignored + .whl)
#   bash scripts/device_slim.sh off            # put them back in the index exactly as committed (HEAD)
#
# Run `off` before any commit: a commit made while `on` would record those folders as deleted. Nor `git
# stash push -- <paths>` while `on`: it checks the staged deletions out, deleting those folders from disk
# (`git checkout -- <folders>` after `off` brings them back).
set -euo pipefail
cd "$(dirname "$0")/.."
EX=$(git rev-parse --git-path info/exclude)  # in a worktree too, where .git is a file
BEGIN="# device_slim begin"
END="# device_slim end"
DEFAULT="figures data/export data/policies data/training benchmarks/raw"

travel_bytes() {
  { git ls-files -z; git ls-files -z --others --exclude-standard; } | xargs -0 -r du -cb 2>/dev/null | tail -1 | cut -f1
}

folder_bytes() { du -sb "$1" 2>/dev/null | cut -f1 || echo 0; }
report_size() {  # a training call carries .whl; gpu.sh bench carries .whl and .whl_peer
  local t; t=$(travel_bytes)
  echo "would travel: $t bytes carrying nothing (limit 67108864)"
  echo "would travel: $(( t + $(folder_bytes .whl) )) bytes carrying .whl (limit 67108864)"
  [ -d .whl_peer ] && echo "would travel: $(( t + $(folder_bytes .whl) + $(folder_bytes .whl_peer) )) bytes carrying .whl and .whl_peer"
  return 0
}

case ${1:?on, off or size} in
on)
  shift
  if grep -qx "$BEGIN" "$EX" 2>/dev/null; then echo "device_slim is already on (run: $0 off)" >&2; exit 1; fi
  if ! git diff --quiet HEAD -- $DEFAULT; then
    echo "uncommitted changes under $DEFAULT: commit them first" >&2; exit 1
  fi
  keeps=()
  for k in "$@"; do
    k=${k%/}
    under=0
    for p in $DEFAULT; do [ "$k" = "$p" ] || [ "${k#"$p"/}" != "$k" ] && under=1; done
    [ $under = 1 ] || { echo "KEEP $k is not under one of: $DEFAULT (only those are left out)" >&2; exit 2; }
    [ -e "$k" ] || { echo "KEEP $k does not exist" >&2; exit 2; }
    keeps+=("$k")
  done
  paths=""
  # leave out $1 unless a KEEP path is $1 or below it; if below, go one level down (committed entries)
  slim() {
    local p=$1 k below=0
    [ -n "$(git ls-tree HEAD -- "$p")" ] || return 0  # not committed: nothing to leave out
    for k in "${keeps[@]}"; do
      [ "$k" = "$p" ] && return 0
      [ "${k#"$p"/}" != "$k" ] && below=1
    done
    if [ $below = 0 ]; then paths="$paths $p"; return 0; fi
    local c
    while IFS= read -r c; do slim "$c"; done < <(git ls-tree --name-only HEAD -- "$p/")
  }
  for p in $DEFAULT; do slim "$p"; done
  mkdir -p "$(dirname "$EX")"
  { echo "$BEGIN"; for p in $paths; do if [ -d "$p" ]; then echo "/$p/"; else echo "/$p"; fi; done; echo "$END"; } >> "$EX"
  git rm -r -q --cached -- $paths
  echo "not shipped now:$paths"
  report_size
  ;;
off)
  if ! grep -qx "$BEGIN" "$EX" 2>/dev/null; then echo "device_slim is not on"; exit 0; fi
  paths=$(sed -n "/^$BEGIN\$/,/^$END\$/p" "$EX" | grep '^/' | sed 's#^/##; s#/$##')
  sed -i "/^$BEGIN\$/,/^$END\$/d" "$EX"
  git reset -q HEAD -- $paths
  echo "back in the index: $paths"
  git status --short -- $paths | head -5
  ;;
size)
  report_size
  ;;
*)
  echo "usage: $0 on [KEEP ...] | off | size" >&2; exit 2
  ;;
esac
