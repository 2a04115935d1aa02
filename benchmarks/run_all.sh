#!/bin/sh
# Runs every benchmark script and writes their output to BENCHMARKS.md (make bench).
set -eu
PY="${PY:-.venv/bin/python}"
out=BENCHMARKS.md.tmp
{
  echo "# Benchmarks"
  echo
  echo "Latest output of each script in \`benchmarks/\`, written by \`make bench\` on $(nproc) cores"
  echo "($(uname -m), $(date -u +%Y-%m-%d)). Ratios are against references timed in the same run."
  for s in benchmarks/*.py; do
    echo
    echo "## \`$s\`"
    echo
    echo '```'
    case "$s" in
      *lssvm_prune.py) "$PY" "$s" --naive ;;
      *) "$PY" "$s" ;;
    esac
    echo '```'
  done
} > "$out"
mv "$out" BENCHMARKS.md
