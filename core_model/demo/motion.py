"""Motion synthesis: BEAT's 75-joint skeleton at 120 fps, idle sway and the gestures' strokes."""

from __future__ import annotations

import numpy as np
from scipy.ndimage import gaussian_filter1d

from core_model.demo.gestures import _Gesture
from core_model.demo.plan import _Take
from core_model.demo.signals import _pulse_train, _smooth_noise
from core_model.demo.transcript import _Timeline
from core_model.formats import (
    BvhMotion,
)
from core_model.skeleton import BEAT_HIERARCHY

BVH_FPS = 120
# Per-arm control signals in degrees, for the right arm; the left mirrors Z and Y rotations.
_CONTROLS = (
    "arm_lower",  # Arm Z: lowers the T-pose arm to the side
    "arm_flex",  # Arm Y: swings the arm forward
    "arm_twist",  # Arm X: internal rotation, brings the forearm across the body
    "elbow",  # ForeArm Y: flexes the elbow forward
    "forearm_twist",  # ForeArm X: negative turns the palm up
    "wrist_flex",  # Hand Z
    "wrist_dev",  # Hand Y
    "curl",  # finger curl
    "index_open",  # index finger straightening (pointing)
    "thumb",  # thumb curl
    "clavicle",  # Shoulder Z: shrug with raised arms
)
_REST = np.array([78.0, 6.0, 4.0, 14.0, 0.0, 8.0, 0.0, 18.0, 0.0, 10.0, 0.0])
_IDLE_AMPLITUDE = np.array([1.5, 1.5, 1.5, 2.0, 3.0, 2.0, 1.5, 2.5, 0.0, 2.0, 0.3])
_APEX = {
    "beat": np.array([-3.0, 9.0, 2.0, 26.0, -15.0, 12.0, 0.0, 6.0, 0.0, 3.0, 0.0]),
    "point": np.array([-22.0, 62.0, -4.0, 8.0, 35.0, -5.0, 0.0, 55.0, 68.0, 20.0, -4.0]),
    "self": np.array([-8.0, 28.0, 45.0, 92.0, 25.0, -10.0, 0.0, 4.0, 0.0, 0.0, 0.0]),
    "iconic": np.array([-32.0, 40.0, 8.0, 62.0, -45.0, -10.0, 5.0, -10.0, 0.0, -5.0, -3.0]),
    "metaphoric": np.array([-16.0, 34.0, 4.0, 72.0, -78.0, -18.0, 0.0, -12.0, 0.0, -6.0, -2.0]),
}
# Hold value as a share of the peak: an iconic or pointing hold stays, a beat has none.
_HOLD_SHARE = {"beat": 0.0, "point": 0.92, "self": 0.9, "iconic": 0.85, "metaphoric": 0.8}


def _gesture_controls(gestures: list[_Gesture], t: np.ndarray) -> np.ndarray:
    """(T, 2·C + 1) deltas from rest: right-arm controls, left-arm controls, torso lean."""
    n_controls = len(_CONTROLS)
    times = [0.0]
    values = [np.zeros(2 * n_controls + 1)]
    for g in gestures:
        delta = _APEX[g.variant] * g.gain
        sides = np.concatenate([delta * g.right, delta * g.left, [g.gain * (g.level >= 2)]])
        if g.variant == "beat":
            keys = [(g.start, 0.0), (g.stroke, 1.0), (g.end, 0.0)]
        else:
            peak = g.stroke + 0.12  # the arm arrives just after the stroke starts
            keys = [
                (g.start, 0.0),
                (peak, 1.0),
                (g.hold_end, _HOLD_SHARE[g.variant]),
                (g.end, 0.0),
            ]
        for time, share in keys:
            times.append(time)
            values.append(sides * share)
    times.append(max(t[-1], times[-1]) + 1.0)
    values.append(np.zeros(2 * n_controls + 1))
    xp = np.array(times)
    fp = np.array(values)
    track = np.stack([np.interp(t, xp, fp[:, c]) for c in range(fp.shape[1])], axis=1)
    return gaussian_filter1d(track, 3.0, axis=0, mode="nearest")


def _skeleton_offsets(scale: float) -> dict[str, tuple[float, float, float]]:
    right = {
        "Hips": (0.0, 0.0, 0.0),
        "Spine": (0.0, 9.0, -1.0),
        "Spine1": (0.0, 10.0, 0.0),
        "Spine2": (0.0, 10.0, 0.5),
        "Spine3": (0.0, 10.0, 0.5),
        "Neck": (0.0, 12.0, 1.0),
        "Neck1": (0.0, 5.0, 1.0),
        "Head": (0.0, 5.0, 1.0),
        "HeadEnd": (0.0, 17.0, 0.0),
        "RightShoulder": (-3.0, 9.0, 0.0),
        "RightArm": (-15.0, 0.0, 0.0),
        "RightForeArm": (-28.0, 0.0, 0.0),
        "RightHand": (-25.0, 0.0, 0.0),
        "RightHandMiddle1": (-9.5, 0.0, 0.3),
        "RightHandMiddle2": (-4.5, 0.0, 0.0),
        "RightHandMiddle3": (-3.0, 0.0, 0.0),
        "RightHandMiddle4": (-2.2, 0.0, 0.0),
        "RightHandRing": (-3.0, -0.2, -1.2),
        "RightHandRing1": (-6.0, 0.0, -0.3),
        "RightHandRing2": (-4.2, 0.0, 0.0),
        "RightHandRing3": (-2.8, 0.0, 0.0),
        "RightHandRing4": (-2.1, 0.0, 0.0),
        "RightHandPinky": (-2.8, -0.3, -2.4),
        "RightHandPinky1": (-5.5, 0.0, -0.5),
        "RightHandPinky2": (-3.2, 0.0, 0.0),
        "RightHandPinky3": (-2.2, 0.0, 0.0),
        "RightHandPinky4": (-1.8, 0.0, 0.0),
        "RightHandIndex": (-3.0, 0.0, 1.2),
        "RightHandIndex1": (-6.5, 0.0, 0.6),
        "RightHandIndex2": (-4.0, 0.0, 0.0),
        "RightHandIndex3": (-2.6, 0.0, 0.0),
        "RightHandIndex4": (-2.0, 0.0, 0.0),
        "RightHandThumb1": (-2.0, -1.0, 2.5),
        "RightHandThumb2": (-3.0, -0.5, 2.0),
        "RightHandThumb3": (-3.0, 0.0, 1.2),
        "RightHandThumb4": (-2.5, 0.0, 0.8),
        "RightUpLeg": (-9.0, -3.0, 0.0),
        "RightLeg": (0.0, -44.0, 0.0),
        "RightFoot": (0.0, -43.0, -1.0),
        "RightForeFoot": (0.0, -6.0, 8.0),
        "RightToeBase": (0.0, -2.0, 7.0),
        "RightToeBaseEnd": (0.0, 0.0, 5.0),
    }
    offsets = {}
    for name, (x, y, z) in right.items():
        offsets[name] = (x * scale, y * scale, z * scale)
        if name.startswith("Right"):
            offsets["Left" + name[5:]] = (-x * scale, y * scale, z * scale)
    return offsets


def _make_motion(
    rng: np.random.Generator, timeline: _Timeline, gestures: list[_Gesture], take: _Take
) -> BvhMotion:
    scale = take.speaker[2]
    n = int(round(timeline.duration * BVH_FPS))
    t = np.arange(n) / BVH_FPS
    names = [name for name, _ in BEAT_HIERARCHY]
    index = {name: i for i, name in enumerate(names)}
    parents = np.array([index[p] if p else -1 for _, p in BEAT_HIERARCHY], dtype=np.int64)
    offsets_by_name = _skeleton_offsets(scale)
    offsets = np.array([offsets_by_name[name] for name in names], dtype=np.float64)
    has_child = np.zeros(len(names), dtype=bool)
    has_child[parents[parents >= 0]] = True
    end_sites = []
    for j in np.flatnonzero(~has_child):
        tip = offsets[j] / max(np.linalg.norm(offsets[j]), 1e-9) * 2.0 * scale
        end_sites.append((int(j), np.round(tip, 4)))
    rotation = ("Zrotation", "Yrotation", "Xrotation")
    channels = [("Xposition", "Yposition", "Zposition", *rotation)] + [rotation] * (len(names) - 1)
    frames = np.zeros((n, 6 + 3 * (len(names) - 1)))

    def column(joint: str) -> int:
        j = index[joint]
        return 3 if j == 0 else 6 + 3 * (j - 1)

    def set_rotation(
        joint: str, z: np.ndarray | float, y: np.ndarray | float, x: np.ndarray | float
    ) -> None:
        c = column(joint)
        frames[:, c] = z
        frames[:, c + 1] = y
        frames[:, c + 2] = x

    # Trunk: slow sway, breathing and a counter-rotating spine; nods on stressed words.
    sway = _smooth_noise(rng, (n, 12), sigma=1.2 * BVH_FPS)
    breath = np.sin(2 * np.pi * 0.24 * t + rng.uniform(0, 2 * np.pi))
    controls = _gesture_controls(gestures, t)
    n_controls = len(_CONTROLS)
    lean = controls[:, 2 * n_controls]
    frames[:, 0] = 1.0 * sway[:, 0]
    frames[:, 1] = 100.0 * scale + 0.25 * breath
    frames[:, 2] = 0.6 * sway[:, 1] + 0.6 * lean
    hips_z, hips_y, hips_x = 0.8 * sway[:, 2], 2.0 * sway[:, 3], 0.5 * sway[:, 4]
    set_rotation("Hips", hips_z, hips_y, hips_x)
    for k, joint in enumerate(("Spine", "Spine1", "Spine2", "Spine3")):
        set_rotation(
            joint,
            0.4 * sway[:, 5] - hips_z / 4,
            0.5 * sway[:, 6] - hips_y / 4,
            0.3 * breath * (k % 2 * 2 - 1) + 0.6 * lean + 0.3 * sway[:, 7],
        )
    words = timeline.words
    stressed_starts = np.array([w[0] for w, s in zip(words, timeline.stressed, strict=True) if s])
    nod_amps = rng.uniform(1.5, 4.0, size=len(stressed_starts))
    nod = _pulse_train(stressed_starts + 0.05, nod_amps, n, BVH_FPS, sigma=0.08 * BVH_FPS)
    for share, joint in ((0.3, "Neck"), (0.3, "Neck1"), (0.4, "Head")):
        set_rotation(
            joint,
            share * 2.0 * sway[:, 8],
            share * 5.0 * sway[:, 9],
            share * (3.0 * sway[:, 10] + nod) - (0.5 * lean if joint == "Neck" else 0.0),
        )
    # Legs stand still: undo the hips rotation at the hip joints.
    for side in ("Right", "Left"):
        set_rotation(side + "UpLeg", -hips_z, -hips_y, -hips_x)
        set_rotation(side + "Leg", 0.0, 0.0, 2.0 + 0.3 * sway[:, 11])
        set_rotation(side + "Foot", 0.0, 0.0, -2.0)

    # Arms: rest pose + idle drift + gesture deltas, mirrored for the left arm.
    idle = _smooth_noise(rng, (n, 2, n_controls), sigma=0.8 * BVH_FPS) * _IDLE_AMPLITUDE
    arm = _REST + idle + controls[:, : 2 * n_controls].reshape(n, 2, n_controls)
    finger_noise = _smooth_noise(rng, (n, 2, 5), sigma=0.5 * BVH_FPS) * 4.0
    for s, side in enumerate(("Right", "Left")):
        mirror = 1.0 if side == "Right" else -1.0
        a = arm[:, s]
        c = dict(zip(_CONTROLS, a.T, strict=True))
        set_rotation(side + "Shoulder", mirror * c["clavicle"], 0.0, 0.0)
        set_rotation(side + "Arm", mirror * c["arm_lower"], mirror * c["arm_flex"], c["arm_twist"])
        set_rotation(side + "ForeArm", 0.0, mirror * c["elbow"], c["forearm_twist"])
        set_rotation(side + "Hand", mirror * c["wrist_flex"], mirror * c["wrist_dev"], 0.0)
        hand = side + "Hand"
        for f, (finger, share) in enumerate(
            (("Index", 0.85), ("Middle", 1.0), ("Ring", 1.1), ("Pinky", 1.2))
        ):
            curl = c["curl"] * share + finger_noise[:, s, f]
            if finger == "Index":
                curl = np.maximum(curl - c["index_open"], -5.0)
            if finger != "Middle":
                set_rotation(f"{hand}{finger}", mirror * 0.1 * curl, 0.0, 0.0)
            for k, weight in ((1, 0.9), (2, 1.0), (3, 0.7), (4, 0.3)):
                set_rotation(f"{hand}{finger}{k}", mirror * weight * curl, 0.0, 0.0)
        thumb = c["thumb"] + finger_noise[:, s, 4]
        set_rotation(f"{hand}Thumb1", mirror * 0.3 * thumb, mirror * 0.6 * thumb, 0.0)
        for k, weight in ((2, 0.7), (3, 0.6), (4, 0.3)):
            set_rotation(f"{hand}Thumb{k}", mirror * weight * thumb, 0.0, 0.0)

    return BvhMotion(
        joint_names=names,
        parents=parents,
        offsets=offsets,
        channels=channels,
        end_sites=end_sites,
        frames=np.round(frames, 4),
        frame_time=1.0 / BVH_FPS,
    )
