"""Compact playback data for the browser: joint positions at 30 fps as float32 + the skeleton.

The browser never parses a raw 120 fps BVH (a 10-minute take is ~150 MB of text, docs/design/annotation.md#playback-motion).
"""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np

from core_model.formats import BvhMotion
from core_model.skeleton import forward_kinematics, skeleton_bones

PLAYBACK_FPS = 30.0


def playback_data(motion: BvhMotion, duration: float) -> tuple[bytes, bytes]:
    """Return the player's inputs: joint positions at 30 fps (float32 LE) and the skeleton JSON."""
    count = max(1, math.floor(duration * PLAYBACK_FPS + 1e-9))
    source_index = np.minimum(
        np.rint(np.arange(count) / PLAYBACK_FPS * motion.fps).astype(np.int64), motion.n_frames - 1
    )
    positions = forward_kinematics(dataclasses.replace(motion, frames=motion.frames[source_index]))
    positions = np.ascontiguousarray(positions, dtype="<f4")
    flat = positions.reshape(-1, 3)
    skeleton = {
        "format": "float32-le, frames x joints x 3",
        "fps": PLAYBACK_FPS,
        "frame_count": int(count),
        "joint_names": list(motion.joint_names),
        "parents": [int(p) for p in motion.parents],
        "bones": [[int(a), int(b)] for a, b in skeleton_bones(motion)],
        "bounds": {
            "min": [float(v) for v in flat.min(axis=0)],
            "max": [float(v) for v in flat.max(axis=0)],
        },
    }
    return positions.tobytes(), json.dumps(skeleton, separators=(",", ":")).encode()
