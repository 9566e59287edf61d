#!/bin/sh
# The closed-loop runs of results/exploration.md: every shape and policy in the own world
# (600 mm), the engine world (400 mm: it steps 250 times a mm), and info counter-clockwise
# only on the square and the triangle (the sense contour following takes).
# Usage: sh benchmarks/exploration_runs.sh OUT STREAM   (STREAM: own | engine-polygons |
# engine-smooth; the three can run at once). Run from the repository root, PYTHONPATH=$PWD.
set -e
out=${1:?output folder}; stream=${2:?own, engine-polygons or engine-smooth}
run() {  # name problem budget [options]
  name=$1; shape=$2; budget=$3; shift 3
  python -m tactile_nlp.cli explore problems/$shape.yaml --budget-mm "$budget" --follow-mm 25 \
    --out "$out/$name" "$@" || echo "$name: exit $?"
}
case $stream in
  own)
    for s in square triangle hexagon ellipse; do for p in contour info random; do
      run $s-$p $s 600 --policy $p; done; done
    for s in square triangle; do run $s-info_ccw $s 600 --policy info --ccw-only; done ;;
  engine-polygons)
    for s in square triangle; do for p in contour info random; do
      run engine-$s-$p $s 400 --policy $p --world engine --no-animation; done; done ;;
  engine-smooth)
    for s in hexagon ellipse; do for p in contour info random; do
      run engine-$s-$p $s 400 --policy $p --world engine --no-animation; done; done ;;
esac
