#!/bin/sh
# The closed-loop runs of results/exploration.md: every polygon and policy in the own world
# (450 mm on the square and the triangle, 600 mm on the hexagon, which takes longer than a
# turn to reach G <= 0.5 mm), the ellipse (450 mm: its G is at the estimator's floor from
# 400 mm on, benchmarks/explore_floor.py), and the engine world (400 mm: it steps 250 times a
# mm). Usage: sh benchmarks/exploration_runs.sh OUT STREAM   (STREAM: own-polygons |
# own-hexagon | own-ellipse | engine-polygons | engine-hexagon; they can run at once). From
# the repository root, PYTHONPATH=$PWD.
set -e
out=${1:?output folder}; stream=${2:?own-polygons, own-hexagon, own-ellipse, engine-polygons or engine-hexagon}
run() {  # name problem budget [options]
  name=$1; shape=$2; budget=$3; shift 3
  python -m tactile_nlp.cli explore problems/$shape.yaml --budget-mm "$budget" --follow-mm 25 \
    --out "$out/$name" "$@" || echo "$name: exit $?"
}
case $stream in
  own-polygons)
    for s in square triangle; do for p in contour info random; do
      run $s-$p $s 450 --policy $p; done; done ;;
  own-hexagon)
    for p in contour info random; do run hexagon-$p hexagon 600 --policy $p; done ;;
  own-ellipse)
    for p in info contour random; do run ellipse-$p ellipse 450 --policy $p; done ;;
  engine-polygons)
    for s in square triangle; do for p in contour info random; do
      run engine-$s-$p $s 400 --policy $p --world engine --no-animation; done; done ;;
  engine-hexagon)
    for p in contour info random; do
      run engine-hexagon-$p hexagon 400 --policy $p --world engine --no-animation; done ;;
esac
