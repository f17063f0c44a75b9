#!/usr/bin/env python
"""Build data/scenes/ithor.json.gz from the two pinned registry wheels (see docs/scenes.md).

Downloads ``procthor==0.0.1.dev2`` (object metadata) and ``alfworld==0.4.2`` (reachable grids and
openable poses) with ``pip download --no-deps``, checks their sha256, trims the objects to the
fields the package uses and writes one compact, schema-validated file. Run once; the output is
committed, so users never need this script.
"""

from __future__ import annotations

import argparse
import hashlib
import io
import json
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from loat_graph.io import atomic_write_json, atomic_write_text  # noqa: E402
from loat_graph.paths import data_dir  # noqa: E402
from loat_graph.scenes import FORMAT, SCHEMA_VERSION, validate_scene_file  # noqa: E402

WHEELS = {
    "procthor": ("0.0.1.dev2", "ec0121ba0597525ac539df6923de11796349c329c4946637db3cfc0bd09c9831"),
    "alfworld": ("0.4.2", "29affbea28f6041d1e8516ed3efd6b55becd52cfca4fb9dd5c75b9d6b8a56c2f"),
}
ROOM_KEYS = {
    "kitchens": ("kitchen", 0),
    "living_rooms": ("living_room", 200),
    "bedrooms": ("bedroom", 300),
    "bathrooms": ("bathroom", 400),
}
METADATA = "procthor/databases/ai2thor-object-metadata.json"


def fetch_wheel(name: str, dest: Path) -> Path:
    version, sha = WHEELS[name]
    existing = list(dest.glob(f"{name}-{version}-*.whl"))
    if not existing:
        subprocess.run(
            [
                sys.executable,
                "-m",
                "pip",
                "download",
                "--no-deps",
                "-q",
                "-d",
                str(dest),
                f"{name}=={version}",
            ],
            check=True,
        )
        existing = list(dest.glob(f"{name}-{version}-*.whl"))
    if len(existing) != 1:
        raise FileNotFoundError(f"pip download of {name}=={version} produced {existing}")
    digest = hashlib.sha256(existing[0].read_bytes()).hexdigest()
    if digest != sha:
        raise ValueError(f"{existing[0]}: sha256 {digest} != pinned {sha}; refusing to use it")
    return existing[0]


def _r(v: float) -> float:
    return round(float(v), 4)


def trim_object(o: dict) -> dict:
    aabb = o["axisAlignedBoundingBox"]
    parents = o.get("parentReceptacles") or []
    # Non-pickupable objects list overlap relations (a CounterTop "inside" a Sink) as parents;
    # only a pickupable object really rests in or on a receptacle. The Floor is no receptacle here.
    parents = [p for p in parents if not p.startswith("Floor|")] if o["pickupable"] else []
    return {
        "id": o["objectId"],
        "type": o["objectType"],
        "position": [_r(o["position"][k]) for k in "xyz"],
        "rotation": [_r(o["rotation"][k]) for k in "xyz"],
        "aabb_center": [_r(aabb["center"][k]) for k in "xyz"],
        "aabb_size": [_r(aabb["size"][k]) for k in "xyz"],
        "parents": parents,
        "pickupable": bool(o["pickupable"]),
        "receptacle": bool(o["receptacle"]),
        "openable": bool(o["openable"]),
        "is_open": bool(o["isOpen"]),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--out", type=Path, default=data_dir() / "scenes" / "ithor.json.gz")
    ap.add_argument("--wheels", type=Path, default=None, help="folder to keep the wheels in")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        wdir = args.wheels or Path(tmp)
        wdir.mkdir(parents=True, exist_ok=True)
        procthor = zipfile.ZipFile(fetch_wheel("procthor", wdir))
        alfworld = zipfile.ZipFile(fetch_wheel("alfworld", wdir))
        meta = json.loads(procthor.read(METADATA))
        scenes = []
        for key, (room_type, base) in ROOM_KEYS.items():
            for i, objs in enumerate(meta[key]):
                name = f"FloorPlan{base + i + 1}"
                layout = np.load(
                    io.BytesIO(alfworld.read(f"alfworld/gen/layouts/{name}-layout.npy"))
                )
                openable = json.loads(alfworld.read(f"alfworld/gen/layouts/{name}-openable.json"))
                reachable = sorted(
                    {(int(round(x / 0.25)), int(round(z / 0.25))) for x, z in layout}
                )
                poses = []
                for oid, (x, z, rot, hor) in sorted(openable.items()):
                    parts = oid.split("|")
                    poses.append(
                        {
                            "object_type": parts[0],
                            "object_position": [float(p) for p in parts[1:4]],
                            "position": [float(x), float(z)],
                            "rotation": int(rot),
                            "horizon": int(hor),
                        }
                    )
                scenes.append(
                    {
                        "name": name,
                        "room_type": room_type,
                        "reachable": [list(c) for c in reachable],
                        "objects": [trim_object(o) for o in objs if o["objectType"] != "Floor"],
                        "openable_poses": poses,
                    }
                )
    doc = {
        "format": FORMAT,
        "version": SCHEMA_VERSION,
        "grid_size": 0.25,
        "source": {
            "objects": "procthor==0.0.1.dev2 " + METADATA,
            "grid": "alfworld==0.4.2 alfworld/gen/layouts/FloorPlanN-{layout.npy,openable.json}",
            "licences": "Apache-2.0 (procthor), MIT (alfworld); see data/scenes/NOTICE",
        },
        "scenes": scenes,
    }
    validate_scene_file(doc, str(args.out))
    atomic_write_json(args.out, doc, indent=None)
    atomic_write_text(args.out.parent / "NOTICE", NOTICE)
    print(f"wrote {args.out} ({args.out.stat().st_size / 1e6:.2f} MB, {len(scenes)} scenes)")


NOTICE = """data/scenes/ithor.json.gz is derived from two packages on PyPI:

1. procthor 0.0.1.dev2 (https://pypi.org/project/procthor/), file
   procthor/databases/ai2thor-object-metadata.json: AI2-THOR object metadata of the iTHOR scenes.
   Copyright Allen Institute for AI. Licensed under the Apache License, Version 2.0
   (http://www.apache.org/licenses/LICENSE-2.0). The objects were trimmed to a subset of their
   fields (id, type, position, rotation, AABB centre and size, filtered parent receptacles,
   pickupable/receptacle/openable/isOpen) by scripts/prepare_ithor.py.

2. alfworld 0.4.2 (https://pypi.org/project/alfworld/), files alfworld/gen/layouts/FloorPlanN-layout.npy
   and FloorPlanN-openable.json: reachable agent positions and receptacle interaction poses.
   Copyright (c) 2020 ALFWorld authors. MIT License:
   Permission is hereby granted, free of charge, to any person obtaining a copy of this software and
   associated documentation files (the "Software"), to deal in the Software without restriction,
   including without limitation the rights to use, copy, modify, merge, publish, distribute,
   sublicense, and/or sell copies of the Software, and to permit persons to whom the Software is
   furnished to do so, subject to the following conditions: The above copyright notice and this
   permission notice shall be included in all copies or substantial portions of the Software.
   THE SOFTWARE IS PROVIDED "AS IS", WITHOUT WARRANTY OF ANY KIND.
"""

if __name__ == "__main__":
    main()
