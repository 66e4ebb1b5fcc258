#!/usr/bin/env bash
# Issue 38's acceptance sweep: 20 seeded layouts (10 circuits x seeds 200, 300),
# 10 laps, a-mpcc and ad-mpcc with caution none and build-up, and the oracle. Resumable: run it
# again and every finished race is kept (runs/build-up-acceptance/, git-ignored); each finished
# sweep's table is copied to docs/build-up/acceptance/.
# Usage: ADMPCC_TRACK_PATH=../shared/tracks bash docs/build-up/acceptance.sh [SOLVER [CONFIG...]]
# A CONFIG is "CONTROLLER CAUTION" (the scenario multi-10-CAUTION.toml), all five by default;
# IPOPT's run: acceptance.sh ipopt "a-mpcc build-up-1s" (a 1 s deadline, see that file).
# Then: python docs/build-up/acceptance_report.py COMMIT [SOLVER] for the tables and the plot.
set -u
solver=${1:-fatrop}
shift || true
[ $# -gt 0 ] || set -- "a-mpcc build-up" "a-mpcc none" "oracle none" "ad-mpcc build-up" "ad-mpcc none"
configs=("$@")
tracks="Austin BrandsHatch Budapest Catalunya Hockenheim IMS Melbourne MexicoCity Montreal Silverstone"
here=docs/build-up
mkdir -p runs/build-up-acceptance
for seed in 200 300; do
  for run in "${configs[@]}"; do
    set -- $run
    name="$1-$2-seed$seed-$solver"
    out=runs/build-up-acceptance/$name
    admpcc sweep --tracks $tracks --controller "$1" --scenario "$here/scenarios/multi-10-$2.toml" \
      --zones-seed "$seed" --solver "$solver" --workers 2 --quiet --out "$out" > "$out.log" 2>&1 || true
    mkdir -p "$here/acceptance/$name"
    cp "$out/sweep.md" "$out/sweep.csv" "$here/acceptance/$name/" 2>/dev/null || true
  done
done
