"""CaMN's training windows: 34-frame windows of takes as NumPy arrays, less the static ones.

No torch here (the training module wraps :class:`WindowSet` in a torch Dataset).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from core_model.camn.config import CamnConfig
from core_model.fgd.data import static_window_mask
from core_model.fgd.data import windows as pose_windows

if TYPE_CHECKING:
    from core_model.camn.takes import TakeArrays
    from core_model.camn.vocabulary import SpeakerMap, Vocabulary
    from core_model.normalisation import Normalisation


def window_starts(n_frames: int, window: int, stride: int) -> list[int]:
    """Return the first frames of the floor((T - window) / stride) + 1 windows of a take."""
    if n_frames < window:
        return []
    return list(range(0, n_frames - window + 1, stride))


class WindowSet:
    """34-frame windows of some takes, as NumPy arrays ready for the model.

    With ``drop_static`` the config's static filter drops windows (mean |raw pose - centre|
    below ``static_window_deg``; the ``reference`` rule's centre is ``normalisation.mean``,
    the training split's mean pose).
    """

    def __init__(
        self,
        takes: Sequence[TakeArrays],
        config: CamnConfig,
        vocabulary: Vocabulary,
        speakers: SpeakerMap,
        normalisation: Normalisation,
        *,
        drop_static: bool,
    ) -> None:
        self.config = config
        self.takes = list(takes)
        self.normalisation = normalisation
        self.pose = [normalisation.apply(t.pose) for t in self.takes]
        self.words = [vocabulary.frame_ids(t) for t in self.takes]
        self.speaker = [speakers.id(t.stem) for t in self.takes]
        self.static_filter = config.static_filter if drop_static else "none"
        self.index: list[tuple[int, int]] = []
        self.dropped = 0
        for k, take in enumerate(self.takes):
            starts = np.array(window_starts(take.n_frames, config.window, config.stride))
            static = static_window_mask(
                pose_windows(take.pose, config.window, config.stride),
                rule=self.static_filter,
                mean_pose=normalisation.mean,
                threshold=config.static_window_deg,
            )
            self.dropped += int(static.sum())
            self.index += [(k, int(start)) for start in starts[~static]]

    def __len__(self) -> int:
        return len(self.index)

    def audio_start(self, start_frame: int) -> int:
        """Return the first audio sample of the window starting at ``start_frame``."""
        return start_frame * self.config.sample_rate // self.config.fps

    def __getitem__(self, i: int) -> dict[str, np.ndarray]:
        k, start = self.index[i]
        take, w = self.takes[k], self.config.window
        frames = slice(start, start + w)
        a = self.audio_start(start)
        # A copy: the cached audio is a read-only memory map.
        audio = np.array(take.audio[a : a + self.config.audio_samples], dtype=np.float32)
        if audio.shape[0] < self.config.audio_samples:
            audio = np.pad(audio, (0, self.config.audio_samples - audio.shape[0]))
        return {
            "pose": self.pose[k][frames],
            "audio": audio,
            "facial": np.asarray(take.facial[frames], dtype=np.float32),
            "words": self.words[k][frames],
            "speaker": np.int64(self.speaker[k]),
            "emotion": np.asarray(take.emo[frames], dtype=np.int64),
            "sem": np.asarray(take.sem[frames], dtype=np.float32),
        }
