#!/usr/bin/env python3
"""Adds landmark distances to a road dataset (`fairl generate road` or `city`), as value-only inputs.

A copy of DATASET in OUT whose features.csv has 2 K more columns, `lm{i}_from` and `lm{i}_to`:
each segment's free-flow travel time (its `travel_time` column) from and to landmark i, by
Dijkstra over the transitions, divided by the largest. Landmarks are chosen farthest-first from a
seeded random segment. The distances bound the road distance between any two segments (the
triangle inequality, as in A* with landmarks), which a value head V(s, g) that reads both
segments' rows can use; the reward should not, so train with `model.value_features` naming them:

    python3 scripts/datasets/road_landmarks.py data/road-helsinki/seed-0 data/road-lm --landmarks 8
    fairl train --config configs/road.toml --data data/road-lm \\
        --set 'model.value_features=["lm0_from","lm0_to",...]'

The script prints that list. Only the dataset's own geometry and tags enter (no reward.csv).
Standard library only.
"""

import argparse
import csv
import heapq
import random
import shutil
from pathlib import Path


def dijkstra(source, adjacency, cost):
    dist = [float("inf")] * len(adjacency)
    dist[source] = 0.0
    heap = [(0.0, source)]
    while heap:
        d, u = heapq.heappop(heap)
        if d > dist[u]:
            continue
        for v in adjacency[u]:
            nd = d + cost[v]
            if nd < dist[v]:
                dist[v] = nd
                heapq.heappush(heap, (nd, v))
    return dist


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dataset", type=Path)
    ap.add_argument("out", type=Path)
    ap.add_argument("--landmarks", type=int, default=8)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    rows = list(csv.reader(open(args.dataset / "features.csv")))
    header, features = rows[0], [list(map(float, r)) for r in rows[1:]]
    if "travel_time" not in header:
        raise SystemExit(f"{args.dataset / 'features.csv'}: no travel_time column (not a road dataset)")
    states, col = len(features), header.index("travel_time")
    # Entering a segment costs its travel time (and a little more, so zero-length ones count).
    cost = [f[col] + 1e-3 for f in features]
    succ, pred = [[] for _ in range(states)], [[] for _ in range(states)]
    for r in csv.DictReader(open(args.dataset / "transitions.csv")):
        s, n = int(r["state"]), int(r["next_state"])
        succ[s].append(n)
        pred[n].append(s)
    rng = random.Random(args.seed)
    landmarks, nearest = [rng.randrange(states)], None
    columns = []
    while True:
        lm = landmarks[-1]
        # From the landmark to s (forward), and from s to the landmark (over reversed edges).
        columns += [dijkstra(lm, succ, cost), dijkstra(lm, pred, cost)]
        d = columns[-2]
        nearest = d if nearest is None else [min(a, b) for a, b in zip(nearest, d)]
        if len(landmarks) == args.landmarks:
            break
        landmarks.append(max(range(states), key=lambda s: nearest[s]))
    top = max(max(c) for c in columns)
    names = [f"lm{i}_{way}" for i in range(args.landmarks) for way in ("from", "to")]
    if args.out.exists():
        shutil.rmtree(args.out)
    shutil.copytree(args.dataset, args.out)
    with open(args.out / "features.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(header + names)
        for s in range(states):
            w.writerow([repr(x) for x in features[s]] + [repr(c[s] / top) for c in columns])
    print("model.value_features=[" + ",".join(f'"{n}"' for n in names) + "]")


if __name__ == "__main__":
    main()
