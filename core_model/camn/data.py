"""CaMN's data: a BEAT-layout folder -> cached per-take arrays at 15 fps -> training windows.

No torch here (the training module wraps :class:`WindowSet` in a torch Dataset).
:class:`CamnData` composes the steps: the takes (``takes.py``: parsing and the cache), their
split (``splits.py``), the word and speaker ids (``vocabulary.py``), the pose statistics
(``normalisation.py``) and the windows (``windows.py``).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from core_model.camn.config import CamnConfig
from core_model.camn.splits import Split, split_takes
from core_model.camn.takes import TakeArrays, discover_stems, load_take
from core_model.camn.vocabulary import SpeakerMap, Vocabulary
from core_model.camn.windows import WindowSet
from core_model.normalisation import Normalisation


@dataclass
class CamnData:
    """The takes of a folder with their split, vocabulary, speakers and training statistics."""

    folder: Path
    takes: dict[str, TakeArrays]
    split: Split
    vocabulary: Vocabulary
    speakers: SpeakerMap
    normalisation: Normalisation

    @classmethod
    def build(
        cls,
        folder: str | Path,
        *,
        cache_dir: str | Path | None = None,
        split: Split | None = None,
        vocabulary: Vocabulary | None = None,
        base_vocabulary: Vocabulary | None = None,
        normalisation: Normalisation | None = None,
        speakers: SpeakerMap | None = None,
        log: Callable[[str], None] | None = None,
    ) -> CamnData:
        """Return the folder's data; vocabulary and statistics from the training split only.

        Pass ``vocabulary``/``normalisation``/``split`` to reuse a run's (resume, generation);
        ``base_vocabulary`` extends an earlier run's vocabulary with new training words.
        """
        folder = Path(folder)
        stems = discover_stems(folder)
        takes = {stem: load_take(folder, stem, cache_dir) for stem in stems}
        if log is not None:
            for take in takes.values():
                for note in take.notes:
                    log(f"{take.stem}: {note}")
        if split is None:
            split = split_takes(stems)
        else:
            missing = [s for s in (*split.train, *split.val, *split.test) if s not in takes]
            if missing:
                raise ValueError(f"{folder}: takes of the saved split are missing: {missing[:5]}")
        train = [takes[s] for s in split.train]
        if vocabulary is None:
            vocabulary = Vocabulary.from_takes(train, base=base_vocabulary)
        if normalisation is None:
            normalisation = Normalisation.fit([take.pose for take in train])
        if speakers is None:
            speakers = SpeakerMap.for_stems(stems)
        return cls(folder, takes, split, vocabulary, speakers, normalisation)

    def windows(self, split: str, config: CamnConfig, *, drop_static: bool = True) -> WindowSet:
        """Return the windows of ``split``, less the static ones unless ``drop_static`` is False."""
        takes = [self.takes[s] for s in self.split.stems(split)]
        return WindowSet(
            takes,
            config,
            self.vocabulary,
            self.speakers,
            self.normalisation,
            drop_static=drop_static,
        )
