"""Stroke model files: the fitted `StrokeModel`, skops archives (no pickle, only trusted types),
the shipped model's path, and the library versions a file records.

Models are skops archives (`StrokeModel.save`, `load_model`). `read_skops` also reads the hand
and contact models (`classify.handedness`, `classify.contact`).
"""

from __future__ import annotations

import importlib.abc
import sys
import zipfile
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np

from tennis_coach.classify.ensemble import MirrorAveragedClassifier
from tennis_coach.errors import InputError, warn
from tennis_coach.features import FeatureConfig
from tennis_coach.files import write_atomic
from tennis_coach.models import STROKE_MODEL_FILE, shipped_path

DEFAULT_MODEL_FILE = STROKE_MODEL_FILE
MODEL_FORMAT = "tennis_coach.stroke_model/2"  # /1: joblib pickles of tennis-coach 0.1.0
# The only types `load_model` lets skops build, besides its own safe set (numpy, scikit-learn).
# The two `classify.training` paths are those of files written before tennis-coach 0.2: they
# are read through the deprecated names that module still gives.
TRUSTED_TYPES = (
    "tennis_coach.classify.model_files.StrokeModel",
    "tennis_coach.classify.ensemble.MirrorAveragedClassifier",
    "tennis_coach.classify.training.StrokeModel",
    "tennis_coach.classify.training.MirrorAveragedClassifier",
    "tennis_coach.classify.psosvc.PSOSVC",
    "tennis_coach.classify.ensemble.StrokeEnsemble",
    "tennis_coach.classify.sequence_model.SequenceCNNClassifier",
    "sklearn.ensemble._forest.ExtraTreesClassifier",
    "sklearn.tree._classes.ExtraTreeClassifier",
    "sklearn.tree._tree.Tree",
    "tennis_coach.features.FeatureConfig",
    "tennis_coach.kinematics.KinematicsConfig",
    "sklearn.calibration._CalibratedClassifier",
    "sklearn.calibration._SigmoidCalibration",
    "tennis_coach.classify.handedness.HandModel",
    "tennis_coach.classify.handedness.HandednessClassifier",
    "tennis_coach.classify.contact.ContactModel",
)
CARD_LIBRARIES = ("tennis-coach", "numpy", "scipy", "pandas", "scikit-learn", "pyswarms",
                  "skops", "mediapipe")
VERSIONED = ("tennis-coach", "numpy", "scipy", "scikit-learn", "skops")
RETRAIN = "retrain with `tennis-coach train DATA -o MODEL.skops`"


@dataclass
class StrokeModel:
    """A fitted classifier with the feature settings it was trained with."""

    estimator: MirrorAveragedClassifier
    feature_config: FeatureConfig = field(default_factory=FeatureConfig)
    info: dict[str, Any] = field(default_factory=dict)
    format: str = MODEL_FORMAT
    versions: dict[str, str] = field(default_factory=dict)  # libraries that made the model

    @property
    def classes(self) -> list[str]:
        return [str(c) for c in self.estimator.classes_]

    def predict_proba(self, pair: np.ndarray) -> np.ndarray:
        """(n_classes,) probabilities of one stroke from its (2, F) `mirror_pair` features."""
        return self.estimator.predict_proba(np.asarray(pair)[None])[0]

    def save(self, path: Path) -> Path:
        return write_skops(self, path)


def write_skops(model: Any, path: str | Path) -> Path:
    """Write a model dataclass with a `versions` field as a skops archive (no pickle),
    recording the library versions that made it if not yet."""
    sio = skops_io()
    model = model if model.versions else replace(model, versions=library_versions(VERSIONED))
    write_atomic(path, sio.dumps(model, compression=zipfile.ZIP_DEFLATED))
    return Path(path)


def skops_io() -> Any:
    """The `skops.io` module, imported without torch: at import it lists scikit-learn's
    estimators by importing every subpackage, and so torch through
    `sklearn.externals.array_api_compat.torch` when torch is installed (the import alone 1.4 s
    here, about 1 s of every `analyze`, for a module no model file needs; a package that fails to
    import is skipped). Once torch is loaded, hiding it saves nothing."""
    hidden = _NoTorch() if "torch" not in sys.modules else None
    if hidden:
        sys.meta_path.insert(0, hidden)
    try:
        import skops.io
    finally:
        if hidden:
            sys.meta_path.remove(hidden)
    return skops.io


class _NoTorch(importlib.abc.MetaPathFinder):
    """An import finder for which torch does not exist."""

    def find_spec(self, name: str, path: Any = None, target: Any = None) -> None:
        if name.split(".")[0] == "torch":
            raise ModuleNotFoundError(f"No module named {name!r}", name=name)
        return None


def default_model_path() -> Path:
    """The shipped strokes7 model, as installed with the package `tennis_coach.models`."""
    return shipped_path(DEFAULT_MODEL_FILE)


DEFAULT_MODEL = default_model_path()


def load_model(path: str | Path | None = None) -> StrokeModel:
    """A model written by `StrokeModel.save` (default: the shipped strokes7 model).

    The file is read with skops, which builds only the types in `TRUSTED_TYPES` (never runs
    code from the file); anything else gets one InputError saying what the file is.
    """
    return read_skops(Path(path) if path is not None else DEFAULT_MODEL, StrokeModel,
                      MODEL_FORMAT, "stroke model", RETRAIN)


def read_skops(path: Path, kind: type, model_format: str, what: str, retrain: str) -> Any:
    """An object of type `kind` and `model_format` from a skops archive built only from
    `TRUSTED_TYPES`; InputError (ending with `retrain`) for anything else."""
    sio = skops_io()
    if not path.is_file():
        raise InputError(path, f"model file not found ({retrain})")
    if not zipfile.is_zipfile(path):
        raise InputError(path, f"not a readable model file: {_foreign_kind(path)} ({retrain})")
    try:  # skops audits the archive against `TRUSTED_TYPES` before it builds anything
        model = sio.load(path, trusted=list(TRUSTED_TYPES))
    except Exception as error:
        raise _refusal(sio, path, what, retrain, error) from None
    if not isinstance(model, kind) or model.format != model_format:
        found = getattr(model, "format", type(model).__name__)
        raise InputError(path, f"not a tennis_coach {what} of format {model_format} "
                               f"(found {found}): {retrain}")
    _warn_if_versions_differ(path, model.versions, retrain)
    return model


def _refusal(sio: Any, path: Path, what: str, retrain: str, error: Exception) -> InputError:
    """Why skops would not load `path`: not its archive, types a `what` never has, or content
    these library versions cannot build."""
    try:
        untrusted = sorted(set(sio.get_untrusted_types(file=path)) - set(TRUSTED_TYPES))
    except Exception as audit_error:  # skops raises many types on a zip that is not its own
        return InputError(path, f"not a readable model file: a zip archive but no skops model "
                                f"({type(audit_error).__name__}; {retrain})")
    if untrusted:
        return InputError(path, f"refused: the file holds types a {what} never has "
                                f"({', '.join(untrusted[:3])}); {retrain}")
    return InputError(path, f"cannot be read with {_versions_text()} "
                            f"({type(error).__name__}): {retrain}")


def _foreign_kind(path: Path) -> str:
    """What a file that is not a skops archive looks like."""
    with path.open("rb") as file:
        head = file.read(2)
    if head[:1] == b"\x80":
        return "a Python pickle, refused because loading it could run code"
    if head[:1] == b"\x78":  # zlib: how joblib compresses (tennis-coach 0.1.0 models)
        return "a compressed joblib pickle, refused because loading it could run code"
    return "not a skops archive"


def _versions_text(names: Sequence[str] = ("scikit-learn", "skops")) -> str:
    installed = library_versions(names)
    return ", ".join(f"{name} {installed[name]}" for name in names)


def _warn_if_versions_differ(path: Path, made_with: dict[str, str], retrain: str) -> None:
    """Warn when the model was made with another minor version of scikit-learn."""
    made = made_with.get("scikit-learn", "unknown")
    here = library_versions(("scikit-learn",))["scikit-learn"]
    if made.split(".")[:2] != here.split(".")[:2]:
        warn(path, f"model made with scikit-learn {made}, this is {here}: if the classes look "
                   f"wrong, {retrain}")


def library_versions(names: Sequence[str] = CARD_LIBRARIES) -> dict[str, str]:
    versions = {}
    for name in names:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = "not installed"
    return versions

