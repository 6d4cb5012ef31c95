#!/usr/bin/env bash
# Seed fuzz/corpus/<target>/ from samples/ (the corpora are not committed).
set -euo pipefail
cd "$(dirname "$0")"
s=../samples
mkdir -p corpus/{inform,fanuc_ls,rapid,krl,gcode_program,apt_cldata}
cp $s/inform/*.JBI corpus/inform/
cp $s/fanuc/*.LS corpus/fanuc_ls/
cp $s/rapid/* corpus/rapid/
cp $s/gcode/*.nc corpus/gcode_program/
cp $s/apt/*.cl corpus/apt_cldata/
# KRL: the .src, a NUL byte, then its .dat.
for src in $s/krl/*.src; do
  dat="${src%.src}.dat"
  { cat "$src"; printf '\0'; [ -f "$dat" ] && cat "$dat"; } > "corpus/krl/$(basename "$src" .src)"
done
