"""The models `analyze`, the reference build and a batch worker run: the stroke model and, beside
it, the hand and contact models, from what a caller gives for each."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

from tennis_coach.classify.contact import (ContactModel, default_contact_model_path,
                                           load_contact_model)
from tennis_coach.classify.handedness import HandModel, default_hand_model_path, load_hand_model
from tennis_coach.classify.model_files import StrokeModel, default_model_path, load_model

READ_ONCE_FILES = 8  # model files `models_read_once` keeps in memory, the latest used
_READ: dict[tuple[str, str, int, int], Any] = {}


def helper_models(hand_model: Any = None, contact_model: Any = None
                  ) -> tuple[HandModel | None, ContactModel | None]:
    """The hand and contact models from what is given for each: the model, its file, None for
    the shipped one, or False for none (then None); files read as `models_read_once` reads
    them."""
    return (None if hand_model is False else
            _read_once(hand_model, HandModel, load_hand_model, default_hand_model_path),
            None if contact_model is False else
            _read_once(contact_model, ContactModel, load_contact_model,
                       default_contact_model_path))


def models_read_once(model: Any = None, hand_model: Any = None, contact_model: Any = None
                     ) -> tuple[StrokeModel, HandModel | None, ContactModel | None]:
    """The stroke model (`load_model`) and the hand and contact models (`helper_models`), each
    file read once per process and file version (path, size, modification time), so that a
    program calling `tennis_coach.analyze` clip after clip reads the models once. The models
    are shared: treat them as read-only."""
    return (_read_once(model, StrokeModel, load_model, default_model_path),
            *helper_models(hand_model, contact_model))


def _read_once(given: Any, kind: type, load: Callable[[Path], Any],
               default_path: Callable[[], Path]) -> Any:
    """A model object as given; a file (None: the shipped one) from memory when this version of
    it was read before, else `load(path)`."""
    if isinstance(given, kind):
        return given
    path = Path(given) if given is not None else default_path()
    try:
        stat = path.stat()
    except OSError:
        return load(path)  # its one-line error
    key = (kind.__name__, str(path.resolve()), stat.st_size, stat.st_mtime_ns)
    if key not in _READ:
        if len(_READ) >= READ_ONCE_FILES:
            del _READ[next(iter(_READ))]
        _READ[key] = load(path)
    return _READ[key]
