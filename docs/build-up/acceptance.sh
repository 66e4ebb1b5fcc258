#!/usr/bin/env bash
# Issue 38's acceptance sweep, FATROP part: 20 seeded layouts (10 circuits x seeds 200, 300),
# 10 laps, a-mpcc and ad-mpcc with caution none and build-up, and the oracle. Resumable: run it
# again and every finished race is kept (runs/build-up-acceptance/, git-ignored); each finished
# sweep's table is copied to docs/build-up/acceptance/.
# Usage: ADMPCC_TRACK_PATH=../shared/tracks bash docs/build-up/acceptance.sh [SOLVER]
# Then: python docs/build-up/acceptance_report.py COMMIT [SOLVER] for the tables and the plot.
set -u
solver=${1:-fatrop}
tracks="Austin BrandsHatch Budapest Catalunya Hockenheim IMS Melbourne MexicoCity Montreal Silverstone"
here=docs/build-up
mkdir -p runs/build-up-acceptance
for seed in 200 300; do
  for run in "a-mpcc build-up" "a-mpcc none" "oracle none" "ad-mpcc build-up" "ad-mpcc none"; do
    set -- $run
    name="$1-$2-seed$seed-$solver"
    out=runs/build-up-acceptance/$name
    admpcc sweep --tracks $tracks --controller "$1" --scenario "$here/scenarios/multi-10-$2.toml" \
      --zones-seed "$seed" --solver "$solver" --workers 2 --quiet --out "$out" > "$out.log" 2>&1 || true
    mkdir -p "$here/acceptance/$name"
    cp "$out/sweep.md" "$out/sweep.csv" "$here/acceptance/$name/" 2>/dev/null || true
  done
done
