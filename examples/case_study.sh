#!/usr/bin/env bash
# Reproduces results/case-study/: the controller comparisons on the shipped reference machine over its 90 s spin
# profile to 1000 rpm. About three minutes on two cores (the first run also compiles the simulator).
#   bash examples/case_study.sh [OUT]        (default OUT = results/case-study)
# DURATION=0.2 shortens every run to that many seconds (the smoke run of tests/test_examples.py); CACHE names the
# FEM and fit cache (default out/cache).
set -euo pipefail
cd "$(dirname "$0")/.."
out="${1:-results/case-study}"
short=()
if [[ -n "${DURATION:-}" ]]; then short=(--duration "$DURATION"); fi
cache=(--cache "${CACHE:-out/cache}")
# 1. the published damper as the reference machine ships it (Spencer et al. 1997 set x 0.12, a washer-sized damper)
mrdesign machine --compare off,on,pi,pid "${short[@]}" --out "$out/spencer-x0.12"
# 2. the damper designed for this machine: FEM -> maps -> virtual tests -> fit of geometry/washer.toml
mrdesign machine --geometry geometry/washer.toml "${cache[@]}" --compare off,on,pi,pid "${short[@]}" \
    --out "$out/washer-design"
# 3. the laws beyond the case study, on the published damper
mrdesign machine --compare off,on,pi-force,skyhook,skyhook-continuous,speed-scheduled,vibration-scheduled \
    "${short[@]}" --out "$out/other-laws"
# 4. the published set unscaled (the thesis replication): its off state already exceeds the tub's forces
mrdesign machine --damper src/mrdesign/damper/data/spencer1997.toml --compare off,on \
    --duration "${DURATION:-30}" --out "$out/spencer-unscaled"
