"""Studies built in code, and the serialized form of any study: :func:`build_study`,
:func:`with_keys`, :func:`write_study`, :func:`serialized_inputs`.

A study built in code holds the keys of a study file (``docs/study-format.md``) as its
``document`` and is validated by the same reader
(:func:`~placement.campaign.study.reader.study_from_dict`): a key a file may not hold, the code may
not pass either, with the same one-line
:class:`~placement.errors.StudyError`. Its model may be a :class:`~vgtcore.model.Model`
object with no file. Such a study is *in memory*, and its **serialized form** — the study as
TOML and each model object as TOML (:func:`serialized_inputs`) — stands for the files a
campaign hashes for ``--resume`` and copies into its output folder; :func:`write_study` writes
that form to disk, where ``vgt place`` runs it as it is.
"""

from __future__ import annotations

import copy
import hashlib
import os
from pathlib import Path

import numpy as np
import tomli_w

from placement.campaign.study.reader import study_from_dict
from placement.campaign.study.types import Study
from placement.errors import StudyError
from vgtcore.model import Model, model_to_dict

#: keys of a study document that name files (relative to the study's folder)
_PATH_KEYS = ("model", "reduced", "output")


def build_study(model, reduced=None, *, base=".", **keys) -> Study:
    """A study built in code: ``model`` (and ``reduced``) a :class:`~vgtcore.model.Model` or
    a model file, ``keys`` the keys of a study file as keyword arguments (``links=[1, 3]``,
    ``methods=["exhaustive"]``, ``ga={"population": 40}``, ``configurations={"grid": ...}``).
    Relative paths (coordinate files, ``output``) are taken from the folder ``base``; a key
    given as None is not given."""
    name = keys.get("name", model.name if isinstance(model, Model) else Path(model).stem)
    data = {"name": name, **_plain({k: v for k, v in keys.items() if v is not None})}
    models = {}
    for key, value in (("model", model), ("reduced", reduced)):
        if isinstance(value, Model):
            data[key] = f"{name}.{key}.toml"
            models[key] = value
        elif value is not None:
            data[key] = os.fspath(value)
    return study_from_dict(data, Path(base) / f"{name}.toml", models=models)


def with_keys(study: Study, **changes) -> Study:
    """The study with some keys of its file form changed (``with_keys(s, links=[1, 4])``,
    ``candidates=...``); a key given as None is removed. The result is in memory; model
    objects are kept (unless ``model`` / ``reduced`` is changed), model files read again."""
    data = copy.deepcopy(study.document)
    for key, value in _plain(changes).items():
        if value is None:
            data.pop(key, None)
        else:
            data[key] = value
    models = {key: obj for key, obj in _model_objects(study).items() if key not in changes}
    return study_from_dict(data, study.path, models=models, in_memory=True)


def serialized_inputs(study: Study) -> dict[str, bytes]:
    """``{name: bytes}`` of what a campaign hashes and copies: every file the study read,
    named relative to its folder, and, for a study in memory, the study as TOML
    (``<name>.toml``) and each model object as TOML under the name its document gives it."""
    base = study.path.parent
    out = {}
    if study.in_memory:
        out[study.path.name] = _toml(study, study.document)
        for key, obj in _model_objects(study).items():
            out[study.document[key]] = _toml(study, model_to_dict(obj))
    for path in study.inputs:
        out[os.path.relpath(path, base)] = Path(path).read_bytes()
    return out


def input_digests(study: Study) -> dict[str, str]:
    """``{name: SHA-256}`` of :func:`serialized_inputs` (the checkpoint's ``study.json``)."""
    return {name: hashlib.sha256(data).hexdigest()
            for name, data in serialized_inputs(study).items()}


def write_study(study: Study, path) -> Path:
    """Write the study to ``path`` as TOML, and each model object it holds beside it (named
    as its document names it); paths to files are rewritten relative to the new folder, so
    ``load_study(path)`` (and ``vgt place path``) reads the same study back."""
    path = Path(path)
    folder, base = path.parent, study.path.parent
    data = copy.deepcopy(study.document)
    objects = _model_objects(study)
    for key in _PATH_KEYS:
        if key in data and key not in objects:
            data[key] = _moved(data[key], base, folder)
    spec = data.get("configurations", {})
    if "files" in spec:
        spec["files"] = [_moved(p, base, folder) for p in spec["files"]]
    if "file" in spec.get("trajectory", {}):
        spec["trajectory"]["file"] = _moved(spec["trajectory"]["file"], base, folder)
    try:
        folder.mkdir(parents=True, exist_ok=True)
        path.write_bytes(_toml(study, data))
        for key, obj in objects.items():
            (folder / data[key]).write_bytes(_toml(study, model_to_dict(obj)))
    except OSError as exc:
        raise StudyError(f"{path}: cannot write the study ({exc.strerror})") from None
    return path


def _model_objects(study: Study) -> dict[str, Model]:
    """The models of an in-memory study that have no file of their own (by key)."""
    if not study.in_memory:
        return {}
    read = {os.path.abspath(p) for p in study.inputs}
    return {key: obj for key, obj in (("model", study.model), ("reduced", study.reduced))
            if obj is not None and os.path.abspath(study.path.parent / study.document[key])
            not in read}


def _moved(value: str, base: Path, folder: Path) -> str:
    """A path relative to ``base`` as seen from ``folder``."""
    return Path(os.path.relpath(base / value, folder)).as_posix()


def _toml(study: Study, data: dict) -> bytes:
    try:
        return tomli_w.dumps(data).encode("utf-8")
    except (TypeError, ValueError) as exc:
        raise StudyError(f"{study.path}: the study cannot be written as TOML ({exc})") from None


def _plain(obj):
    """Numpy values and tuples as the plain numbers, strings and lists of a study file."""
    if isinstance(obj, dict):
        return {str(k): _plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple, np.ndarray)):
        return [_plain(v) for v in obj]
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, os.PathLike):
        return os.fspath(obj)
    return obj
