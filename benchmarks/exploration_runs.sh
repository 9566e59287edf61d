#!/bin/sh
# The closed-loop runs of results/exploration.md: every shape and policy in the own world
# (450 mm on the square and the triangle, 600 mm on the hexagon and the ellipse, which take
# longer to reach G <= 0.5 mm), the engine world (400 mm: it steps 250 times a mm), and info
# counter-clockwise only on the square and the triangle (the sense contour following takes).
# Usage: sh benchmarks/exploration_runs.sh OUT STREAM   (STREAM: own-polygons | own-smooth |
# engine-polygons | engine-smooth; they can run at once). From the repository root,
# PYTHONPATH=$PWD.
set -e
out=${1:?output folder}; stream=${2:?own-polygons, own-smooth, engine-polygons or engine-smooth}
run() {  # name problem budget [options]
  name=$1; shape=$2; budget=$3; shift 3
  python -m tactile_nlp.cli explore problems/$shape.yaml --budget-mm "$budget" --follow-mm 25 \
    --out "$out/$name" "$@" || echo "$name: exit $?"
}
case $stream in
  own-polygons)
    for s in square triangle; do for p in contour info random; do
      run $s-$p $s 450 --policy $p; done; done
    for s in square triangle; do run $s-info_ccw $s 450 --policy info --ccw-only; done ;;
  own-smooth)
    for s in hexagon ellipse; do for p in contour info random; do
      run $s-$p $s 600 --policy $p; done; done ;;
  engine-polygons)
    for s in square triangle; do for p in contour info random; do
      run engine-$s-$p $s 400 --policy $p --world engine --no-animation; done; done ;;
  engine-smooth)
    for s in hexagon ellipse; do for p in contour info random; do
      run engine-$s-$p $s 400 --policy $p --world engine --no-animation; done; done ;;
esac
