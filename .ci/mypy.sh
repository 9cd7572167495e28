#!/usr/bin/env bash
# mypy over sb3_uav with its two folders mapped in (sb3_uav.envs is envs/, sb3_uav.tuning is
# tuning/: pyproject.toml's package-dir, which mypy cannot read), and over the drivers of
# experiments/ against that layout: a tree of links in a temporary folder holds the installed
# layout, and mypy reads pyproject.toml's [tool.mypy]. The cache is the
# checkout's .mypy_cache (a new temporary folder each run would make every run a cold one).
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
tree=$(mktemp -d)
trap 'rm -rf "$tree"' EXIT
mkdir "$tree/sb3_uav"
for entry in "$root"/sb3_uav/*; do
    ln -s "$entry" "$tree/sb3_uav/$(basename "$entry")"
done
ln -s "$root/envs" "$tree/sb3_uav/envs"
ln -s "$root/tuning" "$tree/sb3_uav/tuning"
ln -s "$root/experiments" "$tree/experiments"
cd "$tree"
python -m mypy --config-file "$root/pyproject.toml" --cache-dir "$root/.mypy_cache" sb3_uav \
    experiments "$@"
