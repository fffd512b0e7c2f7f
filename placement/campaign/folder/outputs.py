"""Output folders of a campaign: atomic writes, the overwrite rules and the checkpoint files.

Every file is written atomically: into a temporary file in the same folder, flushed to disk,
then moved over the target with :func:`os.replace` — a reader (or a run killed half-way)
sees the old file or the new one, never a torn one.

Folder rules (:func:`prepare_output`, applied under the folder's lock by
:func:`output_folder`, so that two runs never share a folder):

* a missing or empty folder is used as it is;
* a folder with outputs in it is refused unless ``force`` (then the campaign's own files are
  removed first) or ``resume`` with a checkpoint to resume from;
* ``resume`` refuses a missing folder, a checkpoint written for another study file, one
  whose study or model files changed since it was written (their SHA-256 hashes are kept in
  ``.checkpoint/study.json``), and one whose run settings that no file holds
  (``vgt place --refine``) differ;
* nothing is changed until the run saves its first product: a run that fails before its
  first checkpoint (a study whose settings cannot be assembled, a scenario with nothing to
  correct, an interruption while the settings are solved) leaves the output folder as it
  found it — not created, not cleared by ``force``, no empty checkpoint that a rerun would
  take for an unfinished run.

The checkpoint (:class:`Checkpoint`) is a folder ``<out>/.checkpoint/`` of plain ``.json`` and
``.npz`` files, each with its format version and a checksum, validated when read: a damaged
piece that can be computed again is (configurations, precompute chunks, search states,
finished runs), ``study.json`` is refused by name ("use --force to start again"). The
checkpoint is removed when the campaign has written its last output.
"""

from __future__ import annotations

import hashlib
import io
import json
import math
import os
import shutil
import tempfile
import warnings
import zipfile
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from placement.campaign.folder.lock import FolderLock
from placement.errors import CheckpointError, OutputError

CHECKPOINT_DIR = ".checkpoint"
#: the process umask (mkstemp creates 0600 files; outputs get the usual 0666 & ~umask)
_UMASK = os.umask(0)
os.umask(_UMASK)
#: the name patterns of the files a campaign writes (removed by ``force``)
OUTPUT_PATTERNS = ("summary.json", "*.csv", "*.png", "report.html", "best_u*.vtu",
                   "best_u*_opensees.py")
#: the folder of the copies of the study file and every file it read
INPUTS_DIR = "inputs"



# ---------------------------------------------------------------------------------------
# atomic writes
# ---------------------------------------------------------------------------------------

def write_bytes(path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically (temporary file + fsync + os.replace)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, 0o666 & ~_UMASK)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def write_text(path, text: str) -> Path:
    return write_bytes(path, text.encode("utf-8"))


def write_json(path, obj) -> Path:
    """Indented JSON; NaN and infinity are refused (they are not JSON)."""
    return write_text(path, json.dumps(obj, indent=2, allow_nan=False) + "\n")


def write_csv(path, frame, digits: int | None = None) -> Path:
    """A pandas DataFrame as CSV (no index); floats as their shortest exact ``repr``, or
    rounded to ``digits`` significant digits."""
    fmt = None if digits is None else f"%.{digits}g"
    return write_text(path, frame.to_csv(index=False, lineterminator="\n", float_format=fmt))


def write_npz(path, **arrays) -> Path:
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    return write_bytes(path, buf.getvalue())


def write_figure(path, fig, dpi: int = 120, fmt: str = "png") -> Path:
    """A matplotlib figure as PNG (or ``fmt``: pdf, svg), atomically."""
    buf = io.BytesIO()
    fig.savefig(buf, format=fmt, dpi=dpi, bbox_inches="tight")
    return write_bytes(path, buf.getvalue())


def file_hash(path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


# ---------------------------------------------------------------------------------------
# checkpoint files
# ---------------------------------------------------------------------------------------

#: the format of the checkpoint files; a file of another version is not read
CHECKPOINT_VERSION = 1
#: the array that an ``.npz`` checkpoint file carries beside its own: version, checksum,
#: the dtype and shape of every array
_HEADER = "__checkpoint__"


class CheckpointWarning(UserWarning):
    """A damaged checkpoint file was set aside and its content is computed again."""


def _array_digest(arrays: dict[str, np.ndarray]) -> str:
    """SHA-256 over the names, dtypes, shapes and bytes of ``arrays`` (in name order)."""
    h = hashlib.sha256()
    for name in sorted(arrays):
        a = np.ascontiguousarray(arrays[name])
        h.update(f"{name}|{a.dtype.str}|{a.shape}|".encode())
        h.update(a.tobytes())
    return h.hexdigest()


def _json_digest(obj) -> str:
    text = json.dumps(obj, sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def _version_fault(version) -> str:
    return f"format version {version!r}, this vgt reads {CHECKPOINT_VERSION}"


def _expect_arrays(arrays: dict, expect: dict) -> str | None:
    """The first way ``arrays`` differ from ``expect`` ({name: (dtype, shape)}, None in a
    shape for any length), or None."""
    for name, (dtype, shape) in expect.items():
        if name not in arrays:
            return f"array {name!r} is missing"
        a = arrays[name]
        if a.dtype != np.dtype(dtype):
            return f"array {name!r} holds {a.dtype}, expected {np.dtype(dtype)}"
        if len(shape) != a.ndim or any(n is not None and n != m for n, m in zip(shape, a.shape)):
            want = "(" + ", ".join("*" if n is None else str(n) for n in shape) + ")"
            return f"array {name!r} has shape {a.shape}, expected {want}"
    return None


class Checkpoint:
    """Plain files under ``<out>/.checkpoint/``, each written with its format version and a
    checksum, and validated when read.

    ``save_json``/``save_npz`` write by name (no extension). ``load_json``/``load_npz`` read
    what must be there (a damaged file raises :class:`~placement.errors.CheckpointError`:
    "... use --force to start again"); ``recall_json``/``recall_npz`` read what can be
    computed again (None when missing; a damaged file is set aside with a
    :class:`CheckpointWarning` and None returned, so that the caller recomputes it).
    ``load_npz``/``recall_npz`` take ``expect``: ``{array: (dtype, shape)}``, e.g.
    ``{"coords": ("f8", (M, None, 2))}``; ``recall_json`` a ``check(data)`` that returns what
    is wrong with the data, or None.

    A checkpoint made by :func:`prepare_output` for a fresh run is *pending*: the folder rules'
    changes (clearing the old outputs, creating the folders, ``study.json``) are made by its
    first save, so that a run that fails before then has touched nothing.
    """

    def __init__(self, out):
        self.folder = Path(out) / CHECKPOINT_DIR
        self._pending: dict | None = None

    def _path(self, name: str, ext: str) -> Path:
        return self.folder / f"{name}.{ext}"

    def has(self, name: str, ext: str = "json") -> bool:
        return self._path(name, ext).is_file()

    def _commit(self) -> None:
        """Carry out the folder rules held back by :func:`prepare_output` (once)."""
        pending, self._pending = self._pending, None
        if pending is None:
            return
        out = self.folder.parent
        if pending["clear"]:
            self.clear()
            for path in _our_files(out):
                path.unlink()
            shutil.rmtree(out / INPUTS_DIR, ignore_errors=True)
        out.mkdir(parents=True, exist_ok=True)
        self.folder.mkdir(exist_ok=True)
        self.save_json("study", pending["study"])

    def save_json(self, name: str, obj) -> None:
        self._commit()
        write_json(self._path(name, "json"), {"checkpoint": CHECKPOINT_VERSION,
                                              "sha256": _json_digest(obj), "data": obj})

    def save_npz(self, name: str, **arrays) -> None:
        self._commit()
        arrays = {k: np.asarray(v) for k, v in arrays.items()}
        header = {"checkpoint": CHECKPOINT_VERSION, "sha256": _array_digest(arrays)}
        write_npz(self._path(name, "npz"), **arrays, **{_HEADER: np.array(json.dumps(header))})

    def load_json(self, name: str, check=None):
        data, fault = self._read_json(name)
        if fault is None and check is not None:
            fault = check(data)
        if fault is not None:
            self._refuse(name, "json", fault)
        return data

    def load_npz(self, name: str, expect: dict | None = None) -> dict[str, np.ndarray]:
        arrays, fault = self._read_npz(name, expect or {})
        if fault is not None:
            self._refuse(name, "npz", fault)
        return arrays

    def recall_json(self, name: str, check=None):
        if not self.has(name, "json"):
            return None
        data, fault = self._read_json(name)
        if fault is None and check is not None:
            fault = check(data)
        return data if fault is None else self._discard(name, "json", fault)

    def recall_npz(self, name: str, expect: dict | None = None) -> dict[str, np.ndarray] | None:
        if not self.has(name, "npz"):
            return None
        arrays, fault = self._read_npz(name, expect or {})
        return arrays if fault is None else self._discard(name, "npz", fault)

    def _read_json(self, name: str):
        """(data, None) or (None, what is wrong) for checkpoint file ``name``.json."""
        try:
            record = json.loads(self._path(name, "json").read_text(encoding="utf-8"))
        except FileNotFoundError:
            return None, "the file is missing"
        except (OSError, UnicodeDecodeError, ValueError, RecursionError) as exc:
            return None, f"not readable JSON: {exc}"
        if not isinstance(record, dict) or set(record) != {"checkpoint", "sha256", "data"}:
            return None, "not a vgt checkpoint file"
        if record["checkpoint"] != CHECKPOINT_VERSION:
            return None, _version_fault(record["checkpoint"])
        try:
            digest = _json_digest(record["data"])
        except ValueError:
            digest = None
        if digest != record["sha256"]:
            return None, "its checksum does not match its content"
        return record["data"], None

    def _read_npz(self, name: str, expect: dict):
        """(arrays, None) or (None, what is wrong) for checkpoint file ``name``.npz."""
        path = self._path(name, "npz")
        if not zipfile.is_zipfile(path):
            return None, "not an .npz (zip) file"
        try:
            with np.load(path, allow_pickle=False) as data:
                arrays = {k: data[k] for k in data.files}
        except Exception as exc:        # numpy and zipfile raise many kinds on a damaged file
            return None, f"not a readable .npz file: {type(exc).__name__}: {exc}"
        header = arrays.pop(_HEADER, None)
        try:
            header = json.loads(str(header)) if header is not None and header.ndim == 0 else None
        except ValueError:
            header = None
        if not isinstance(header, dict):
            return None, "not a vgt checkpoint file"
        if header.get("checkpoint") != CHECKPOINT_VERSION:
            return None, _version_fault(header.get("checkpoint"))
        if header.get("sha256") != _array_digest(arrays):
            return None, "its checksum does not match its content"
        fault = _expect_arrays(arrays, expect)
        return (None, fault) if fault else (arrays, None)

    def _refuse(self, name: str, ext: str, fault: str):
        raise CheckpointError(f"{self._path(name, ext)}: damaged checkpoint file ({fault}): "
                              f"use --force to start again")

    def _discard(self, name: str, ext: str, fault: str) -> None:
        path = self._path(name, ext)
        warnings.warn(CheckpointWarning(f"{path}: damaged checkpoint file ({fault}): "
                                        f"computed again"), stacklevel=3)
        path.unlink(missing_ok=True)
        return None

    def exists(self) -> bool:
        return (self.folder / "study.json").is_file()

    def clear(self) -> None:
        """Remove the checkpoint; ``study.json`` first, so a half-removed one is no
        checkpoint to resume from."""
        (self.folder / "study.json").unlink(missing_ok=True)
        shutil.rmtree(self.folder, ignore_errors=True)


# ---------------------------------------------------------------------------------------
# the folder rules
# ---------------------------------------------------------------------------------------

def input_hashes(files) -> dict[str, str]:
    """``{path: sha256}`` of the study file and every model/data file it names."""
    return {str(p): file_hash(p) for p in files}


def copy_inputs(out, study_path, files) -> dict[str, dict]:
    """Copy the study file and every file it read into ``<out>/inputs/``; return
    ``{path relative to the study's folder: {"sha256", "copy"}}`` (``copy`` relative to
    ``out``).

    The copies keep their places relative to each other (below the deepest folder that
    holds them all), so the copied study runs as it is: ``vgt place <out>/inputs/…``. The
    hash is of the bytes copied.
    """
    out, base = Path(out), Path(study_path).parent
    files = [Path(p) for p in files]
    root = Path(os.path.commonpath([p.absolute().parent for p in files]))
    folder = out / INPUTS_DIR
    listed = {}
    for path in files:
        data = path.read_bytes()
        copy = folder / path.absolute().relative_to(root)
        write_bytes(copy, data)
        listed[os.path.relpath(path, base)] = {
            "sha256": hashlib.sha256(data).hexdigest(),
            "copy": copy.relative_to(out).as_posix()}
    return listed

def _our_files(out: Path) -> list[Path]:
    found = {p for pattern in OUTPUT_PATTERNS for p in out.glob(pattern) if p.is_file()}
    return sorted(found)


def _study_record(ckpt: Checkpoint) -> dict:
    """``study.json``: what the checkpoint was written for (refused when damaged)."""
    def check(data):
        if not (isinstance(data, dict) and isinstance(data.get("study"), str)
                and isinstance(data.get("hashes"), dict)
                and isinstance(data.get("settings", {}), dict)):
            return "it names no study and input files"
        return None
    return ckpt.load_json("study", check)


def _check_resumable(out: Path, ckpt: Checkpoint, hashes: dict[str, str], study: str,
                     settings: dict) -> None:
    """Refuse a checkpoint written for another study file, whose inputs changed, or written
    with other run settings."""
    record = _study_record(ckpt)
    if record["study"] != study:
        raise OutputError(f"{out}: cannot resume: the checkpoint was written for study "
                          f"{record['study']}, not {study} (use --force to start again)")
    stored = record["hashes"]
    changed = [p for p in hashes if stored.get(p) != hashes[p]] + \
              [p for p in stored if p not in hashes]
    if changed:
        raise OutputError(f"{out}: cannot resume: {changed[0]} changed since the checkpoint "
                          f"was written (use --force to start again)")
    was = record.get("settings", {})
    moved = sorted(k for k in set(was) | set(settings) if was.get(k) != settings.get(k))
    if moved:
        raise OutputError(f"{out}: cannot resume: the checkpoint was written with "
                          f"{moved[0]} = {json.dumps(was.get(moved[0]))}, this run has "
                          f"{json.dumps(settings.get(moved[0]))} (use --force to start again)")


def _check_path(out: Path, force: bool, resume: bool) -> None:
    if out.exists() and not out.is_dir():
        raise OutputError(f"{out}: exists and is not a folder")
    if resume and not force and not out.exists():
        raise OutputError(f"{out}: nothing to resume: no such folder (run without --resume "
                          f"to start)")


def prepare_output(out, hashes: dict[str, str], force: bool = False, resume: bool = False,
                   study: str | None = None,
                   settings: dict | None = None) -> tuple[Checkpoint, bool]:
    """Apply the folder rules; return (checkpoint, resuming).

    ``hashes`` are the input file hashes of the study (see :func:`input_hashes`), ``study``
    the study file's name among them (default: the first); ``settings`` the run's settings
    that no input file holds (plain JSON values), compared on resume like the hashes. Raises
    :class:`OutputError` (one line) when the folder must not be used. For a fresh run nothing
    is changed here: the checkpoint's first save does it (:class:`Checkpoint`).
    """
    out = Path(out)
    study = next(iter(hashes), "") if study is None else study
    settings = settings or {}
    ckpt = Checkpoint(out)
    _check_path(out, force, resume)
    if resume and not force and ckpt.exists():
        _check_resumable(out, ckpt, hashes, study, settings)
        return ckpt, True
    occupied = out.is_dir() and (ckpt.folder.exists() or _our_files(out)
                                 or (out / INPUTS_DIR).exists())
    if occupied and not force:
        if resume:
            raise OutputError(f"{out}: nothing to resume (no checkpoint; the run had finished "
                              f"or never started): use --force to run again")
        what = ("an unfinished run (use --resume or --force)" if ckpt.exists()
                else "outputs of an earlier run (use --force to overwrite)" if _our_files(out)
                else "a partly removed checkpoint (use --force)")
        raise OutputError(f"{out}: output folder holds {what}")
    ckpt._pending = {"clear": bool(occupied),
                     "study": {"study": study, "hashes": hashes, "settings": settings}}
    return ckpt, False


@contextmanager
def output_folder(out, hashes: dict[str, str], force: bool = False, resume: bool = False,
                  study: str | None = None, settings: dict | None = None):
    """:func:`prepare_output` under the folder's lock (:mod:`placement.campaign.folder.lock`),
    held for the block: yields (checkpoint, resuming). The lock needs the folder: one made
    for it is removed again if the run ends before saving anything, so that a failed run
    leaves no trace."""
    out = Path(out)
    _check_path(out, force, resume)
    made = not out.exists()
    out.mkdir(parents=True, exist_ok=True)
    try:
        with FolderLock(out) as lock:
            ckpt, resuming = prepare_output(out, hashes, force, resume, study, settings)
            lock.report_stale()
            yield ckpt, resuming
    finally:
        if made and out.is_dir() and not any(out.iterdir()):
            out.rmdir()


def plain(obj):
    """Numpy scalars and arrays as plain Python values (JSON-ready), recursively."""
    if isinstance(obj, dict):
        return {str(k): plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [plain(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return plain(obj.tolist())
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj
