"""Synthetic BEAT-format takes for demos and tests: motion, speech, words, face and raters' labels.

``make_demo_data`` writes, per take ``<stem>`` (BEAT naming ``<speaker>_<name>_<recType>_<seq>_<seq>``):

    OUT/<stem>.bvh                      120 fps, BEAT's 75-joint skeleton, 228 channels, centimetres, Y up
    OUT/<stem>.wav                      16 kHz mono 16-bit speech-like audio
    OUT/<stem>.TextGrid                 Praat long format, tiers "words" and "phones"
    OUT/<stem>.json                     60 fps facial blendshapes, 51 ARKit names
    OUT/raters/<rater>/sem/<stem>.txt   each synthetic rater's semantic gesture segments
    OUT/raters/<rater>/emo/<stem>.csv   each synthetic rater's emotion segments
    OUT/sem/<stem>.txt, OUT/emo/<stem>.csv   a copy of the first rater's files

Skeleton conventions: X points to the character's left, Y up, Z forward; the rest pose of the
offsets is a T-pose. Hips channels are ``Xposition Yposition Zposition Zrotation Yrotation
Xrotation``, every other joint ``Zrotation Yrotation Xrotation``, composed in file order
(R = Rz · Ry · Rx, the usual BVH reading). Hips OFFSET is zero and its Yposition carries the
~100 cm height, so readers that add or replace the root offset agree.

The gestures in the motion are the hidden truth behind the labels: every rater sees each of them
with some probability and reports it with jittered edges, a sometimes different level, and
sometimes a neighbouring word as keyword. Everything is drawn from ``numpy.random`` generators
seeded from ``seed`` and the take's index, so the same arguments give the same bytes.

The package, one module per part: ``plan`` (which takes), ``transcript`` (timed words and
phones, the TextGrid), ``gestures`` (the hidden truth), ``motion`` (the BVH), ``speech`` (the
WAV), ``face`` (the blendshapes), ``raters`` (the labels), ``signals`` (smooth noise shared by
motion, speech and face) and ``folder`` (:func:`make_demo_data`, which writes them).
"""

from __future__ import annotations

from core_model.demo.face import ARKIT_BLENDSHAPES, FACE_FPS
from core_model.demo.folder import make_demo_data
from core_model.demo.motion import BVH_FPS
from core_model.demo.speech import SAMPLE_RATE
from core_model.demo.transcript import CORPUS

__all__ = ["ARKIT_BLENDSHAPES", "BVH_FPS", "CORPUS", "FACE_FPS", "SAMPLE_RATE", "make_demo_data"]
