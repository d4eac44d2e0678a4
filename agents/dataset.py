"""The labelled affordance dataset file: JSON lines, written scene by scene, resumable.

Layout (one JSON object per line, UTF-8)::

    {"format": "pile-task-affordance-dataset", "version": 1, "feature_names": [41 names]}
    {"scene_seed": 7, "facet_index": 0, "features": [41 floats],
     "labels": {"actionable": 1, "push": 0, "pull": 1, "grasp_p": 0, "grasp_s": null},
     "outcomes": {"push": {...Outcome.to_dict()...}, ...}, "purity": 0.93,
     "versions": {"pile-task": "0.1.0", ...},
     "target": 3, "in_graspable_zone": true, "geometry": {"cog_m": [...], "normal": [...], ...}}
    ... the other facets of scene 7 ...
    {"scene_done": 7}
    ... the next scene ...

A scene's facet lines are written as one block followed by its ``scene_done`` marker,
then flushed and fsynced, so after a crash the file holds whole scenes plus possibly an
unfinished tail. :class:`DatasetWriter` truncates that tail when it reopens the file and
:func:`load_dataset` ignores it. A label is 0, 1 or ``null`` (not determined, e.g. the
action was not tried); ``null`` loads as -1, which :class:`agents.svm.AffordanceSVM`
treats as unlabelled.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from pile_task.files import package_version
from pile_task.types import AFFORDANCES, FEATURE_NAMES

DATASET_FORMAT = "pile-task-affordance-dataset"
DATASET_VERSION = 1

#: Keys every facet line must have.
RECORD_KEYS = ("scene_seed", "facet_index", "features", "labels", "outcomes", "purity", "versions")
#: Keys a facet line may have (``pile label`` writes them): the facet's target object, whether
#: it lies inside the graspable zone, and its pose in the cell (``cog_m``, ``normal``, ``axes``,
#: ``lengths_m``, world frame).
OPTIONAL_KEYS = ("target", "in_graspable_zone", "geometry")


def _header(feature_names) -> dict:
    return {"format": DATASET_FORMAT, "version": DATASET_VERSION, "feature_names": list(feature_names)}


def _check_header(doc, path: Path, feature_names) -> None:
    if not isinstance(doc, dict) or doc.get("format") != DATASET_FORMAT:
        got = doc.get("format") if isinstance(doc, dict) else type(doc).__name__
        raise ValueError(f"{path}:1: expected a header with format {DATASET_FORMAT!r}, got {got!r}")
    if doc.get("version") != DATASET_VERSION:
        raise ValueError(f"{path}:1: expected dataset version {DATASET_VERSION}, got {doc.get('version')!r}")
    names = doc.get("feature_names")
    if names != list(feature_names):
        n = len(names) if isinstance(names, list) else names
        raise ValueError(
            f"{path}:1: expected the {len(feature_names)} feature names of this version "
            f"({feature_names[0]}, ...), got other feature names ({n} names)"
        )


def _parse(line: bytes):
    # Reject NaN/Infinity tokens: they are not JSON and features must be finite.
    def bad_constant(token):
        raise ValueError(f"non-finite number {token}")

    return json.loads(line.decode("utf-8"), parse_constant=bad_constant)


def _label_value(v, where: str) -> int:
    if v is None:
        return -1
    if isinstance(v, bool) or v not in (0, 1):
        raise ValueError(f"{where}: expected a label 0, 1 or null, got {v!r}")
    return int(v)


#: No feature of a facet comes near this (the largest, cloudSize, counts pixels of a frame);
#: a larger value is a damaged record, whose square overflowed the scaler and gave a model of
#: NaN weights (refused only when it was saved), and a JSON integer of 400 digits overflowed
#: ``math.isfinite`` without naming the record. ``abs(v) < limit`` is False for NaN too.
FEATURE_LIMIT = 1e9


def validate_record(rec: dict, where: str, n_features: int = len(FEATURE_NAMES)) -> dict:
    """Check one facet record's keys, types and sizes; return it.

    Raises
    ------
    ValueError
        Naming ``where`` (e.g. ``"file.jsonl:12"``) and what is wrong.
    """
    if not isinstance(rec, dict):
        raise ValueError(f"{where}: expected a JSON object, got {type(rec).__name__}")
    missing = [k for k in RECORD_KEYS if k not in rec]
    if missing:
        raise ValueError(f"{where}: expected keys {list(RECORD_KEYS)}, missing {missing}")
    for key in ("scene_seed", "facet_index"):
        if isinstance(rec[key], bool) or not isinstance(rec[key], int):
            raise ValueError(f"{where}: expected an integer {key}, got {rec[key]!r}")
    f = rec["features"]
    if not isinstance(f, list) or len(f) != n_features:
        got = len(f) if isinstance(f, list) else type(f).__name__
        raise ValueError(f"{where}: expected {n_features} features, got {got}")
    if not all(isinstance(v, (int, float)) and not isinstance(v, bool) and abs(v) < FEATURE_LIMIT for v in f):
        raise ValueError(f"{where}: expected finite numeric features of magnitude below {FEATURE_LIMIT:g}")
    labels = rec["labels"]
    if not isinstance(labels, dict) or sorted(labels) != sorted(AFFORDANCES):
        got = sorted(labels) if isinstance(labels, dict) else labels
        raise ValueError(f"{where}: expected labels for {list(AFFORDANCES)}, got {got!r}")
    for name in AFFORDANCES:
        _label_value(labels[name], f"{where} ({name})")
    if not isinstance(rec["outcomes"], dict):
        raise ValueError(f"{where}: expected outcomes to be an object, got {rec['outcomes']!r}")
    p = rec["purity"]
    if isinstance(p, bool) or not isinstance(p, (int, float)) or not 0.0 <= p <= 1.0:
        raise ValueError(f"{where}: expected a purity in [0, 1], got {p!r}")
    if not isinstance(rec["versions"], dict):
        raise ValueError(f"{where}: expected versions to be an object, got {rec['versions']!r}")
    _check_optional(rec, where)
    return rec


def _plain(v):
    """``v`` with numpy scalars and arrays turned into Python numbers and lists."""
    if isinstance(v, dict):
        return {k: _plain(x) for k, x in v.items()}
    if isinstance(v, (list, tuple, np.ndarray)):
        return [_plain(x) for x in v]
    return v.item() if isinstance(v, np.generic) else v


#: The shape of each vector of a record's ``geometry``.
GEOMETRY_SHAPES = {"cog_m": (3,), "normal": (3,), "axes": (2, 3), "lengths_m": (2,)}


def _check_optional(rec: dict, where: str) -> None:
    """The optional keys, when present: ``target`` an integer, ``in_graspable_zone`` a bool,
    ``geometry`` finite vectors of :data:`GEOMETRY_SHAPES`."""
    if "target" in rec and (isinstance(rec["target"], bool) or not isinstance(rec["target"], int)):
        raise ValueError(f"{where}: expected an integer target, got {rec['target']!r}")
    if "in_graspable_zone" in rec and not isinstance(rec["in_graspable_zone"], bool):
        raise ValueError(f"{where}: expected in_graspable_zone true or false, got {rec['in_graspable_zone']!r}")
    if "geometry" not in rec:
        return
    g = rec["geometry"]
    if not isinstance(g, dict) or sorted(g) != sorted(GEOMETRY_SHAPES):
        raise ValueError(f"{where}: expected geometry with {sorted(GEOMETRY_SHAPES)}, got {g!r:.80}")
    for key, shape in GEOMETRY_SHAPES.items():
        try:
            v = np.asarray(g[key], dtype=float)
        except (TypeError, ValueError):
            v = None
        if v is None or v.shape != shape or not np.isfinite(v).all():
            raise ValueError(f"{where}: expected geometry {key} of {shape} finite numbers, got {g[key]!r:.80}")


class DatasetWriter:
    """Appends labelled scenes to a dataset file; resumes an interrupted one.

    Opening an existing file checks its header, reads which scenes are complete and
    truncates the file after the last ``scene_done`` marker (the lines of a scene being
    written when the previous run stopped). A new or empty file gets the header.

    Parameters
    ----------
    path : path-like
    feature_names : tuple of str
        Must match the header of an existing file.
    versions : dict, optional
        Merged into every record's ``versions`` (the record's own entries win); always
        includes ``"pile-task"``.

    Raises
    ------
    ValueError
        If an existing file has another header or a corrupt line among its complete scenes.

    Examples
    --------
    >>> with DatasetWriter("data.jsonl") as w:            # doctest: +SKIP
    ...     for seed in range(100):
    ...         if seed not in w.done_seeds():
    ...             w.write_scene(seed, label_scene(seed))
    """

    def __init__(self, path, feature_names=FEATURE_NAMES, versions: dict | None = None) -> None:
        self.path = Path(path)
        self.feature_names = tuple(feature_names)
        self.versions = {"pile-task": package_version(), **(versions or {})}
        self._done: list[int] = []
        self.n_facets = 0
        #: Bytes of an unfinished trailing scene removed when the file was reopened.
        self.truncated_bytes = 0
        self.path.parent.mkdir(parents=True, exist_ok=True)
        keep = self._scan()
        self._f = open(self.path, "ab")
        if keep == 0:
            self._f.write((json.dumps(_header(self.feature_names)) + "\n").encode())
            self._sync()

    def _scan(self) -> int:
        """Read an existing file; truncate it after its last complete scene; return its size."""
        if not self.path.exists():
            return 0
        data = self.path.read_bytes()
        first_nl = data.find(b"\n")
        if first_nl < 0:
            # Not even a complete header line: a run that died while creating the file.
            self.truncated_bytes = len(data)
            self._truncate(0)
            return 0
        try:
            header = _parse(data[:first_nl])
        except ValueError as e:
            raise ValueError(f"{self.path}:1: corrupt header line ({e})") from None
        _check_header(header, self.path, self.feature_names)
        keep = first_nl + 1
        pos, lineno = keep, 1
        pending, pending_err, pending_seed = 0, None, None
        while pos < len(data):
            nl = data.find(b"\n", pos)
            if nl < 0:  # a last line without newline: always part of an unfinished write
                break
            lineno += 1
            line = data[pos:nl]
            pos = nl + 1
            try:
                doc = _parse(line)
            except ValueError as e:
                pending_err = pending_err or f"{self.path}:{lineno}: corrupt line ({e})"
                continue
            if isinstance(doc, dict) and "scene_done" in doc:
                seed = doc["scene_done"]
                if pending_err:
                    raise ValueError(pending_err)
                if isinstance(seed, bool) or not isinstance(seed, int):
                    raise ValueError(f"{self.path}:{lineno}: expected an integer scene_done, got {seed!r}")
                if pending_seed is not None and pending_seed != seed:
                    raise ValueError(
                        f"{self.path}:{lineno}: expected scene_done {pending_seed}, got {seed!r}"
                    )
                if seed in self._done:
                    raise ValueError(f"{self.path}:{lineno}: scene {seed} appears twice")
                self._done.append(seed)
                self.n_facets += pending
                pending, pending_seed, keep = 0, None, pos
                continue
            try:
                validate_record(doc, f"{self.path}:{lineno}", len(self.feature_names))
            except ValueError as e:
                pending_err = pending_err or str(e)
                continue
            pending += 1
            pending_seed = doc["scene_seed"] if pending_seed is None else pending_seed
        self.truncated_bytes = len(data) - keep
        if self.truncated_bytes:
            self._truncate(keep)
        return keep

    def _truncate(self, size: int) -> None:
        with open(self.path, "r+b") as f:
            f.truncate(size)
            f.flush()
            os.fsync(f.fileno())

    def _sync(self) -> None:
        self._f.flush()
        os.fsync(self._f.fileno())

    def done_seeds(self) -> set[int]:
        """Seeds of the scenes already complete in the file."""
        return set(self._done)

    def write_scene(self, scene_seed: int, records: list[dict]) -> None:
        """Append one scene's facet records and its ``scene_done`` marker, then fsync.

        Parameters
        ----------
        scene_seed : int
        records : list of dict
            One per facet, with keys ``facet_index``, ``features`` (41 numbers),
            ``labels`` (the 5 affordances -> 0, 1 or None), ``outcomes`` (action ->
            outcome dict), ``purity`` (fraction of the facet's pixels on its main object)
            and optionally ``versions`` and ``scene_seed`` (must equal ``scene_seed``).
            An empty list records a scene without facets.

        Raises
        ------
        ValueError
            If the scene is already in the file or a record is malformed.
        """
        if self._f.closed:
            raise ValueError(f"expected an open DatasetWriter, got one closed ({self.path})")
        if isinstance(scene_seed, bool) or not isinstance(scene_seed, (int, np.integer)):
            raise ValueError(f"expected an integer scene_seed, got {scene_seed!r}")
        scene_seed = int(scene_seed)
        if scene_seed in self._done:
            raise ValueError(f"scene {scene_seed} is already in {self.path} (see done_seeds())")
        lines = []
        for k, rec in enumerate(records):
            if rec.get("scene_seed", scene_seed) != scene_seed:
                raise ValueError(
                    f"record {k}: expected scene_seed {scene_seed}, got {rec['scene_seed']!r}"
                )
            full = {
                "scene_seed": scene_seed,
                "facet_index": int(rec["facet_index"]) if "facet_index" in rec else None,
                "features": [float(v) for v in np.asarray(rec.get("features", []), dtype=float).reshape(-1)],
                "labels": {
                    # checked before the cast: int() would store 0.9 as 0 and True as 1
                    name: (None if v is None else _label_value(v, f"scene {scene_seed} record {k} ({name})"))
                    for name, v in dict(rec.get("labels", {})).items()
                },
                "outcomes": rec.get("outcomes", {}),
                "purity": float(rec["purity"]) if "purity" in rec else None,
                "versions": {**self.versions, **dict(rec.get("versions", {}))},
            }
            # kept when given: the target object, the white line and the facet's pose in the cell
            # (numpy scalars and arrays as plain JSON values)
            full.update({key: _plain(rec[key]) for key in OPTIONAL_KEYS if key in rec})
            validate_record(full, f"scene {scene_seed} record {k}", len(self.feature_names))
            lines.append(json.dumps(full, allow_nan=False))
        lines.append(json.dumps({"scene_done": scene_seed}))
        # One write per scene, then fsync: a crash leaves whole scenes plus one partial tail.
        self._f.write(("\n".join(lines) + "\n").encode())
        self._sync()
        self._done.append(scene_seed)
        self.n_facets += len(records)

    def close(self) -> None:
        """Close the file (idempotent); the scenes written are already on disk."""
        if not self._f.closed:
            self._f.close()

    def __enter__(self) -> DatasetWriter:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _dataset_lines(path: Path, feature_names: tuple[str, ...]) -> list[bytes]:
    """The complete lines of a dataset file, its header checked; a line after the final
    newline (empty, or cut short by a crash) is never data."""
    data = path.read_bytes()
    lines = data.split(b"\n")
    lines.pop()
    if not lines or not lines[0].strip():
        raise ValueError(f"{path}: expected a dataset header line, got an empty file")
    try:
        header = _parse(lines[0])
    except ValueError as e:
        raise ValueError(f"{path}:1: corrupt header line ({e})") from None
    _check_header(header, path, feature_names)
    return lines


def _scene_facets(path: Path, lineno: int, seed, pending: list[tuple[int, dict]], pending_err: str | None,
                  done: set[int]) -> list[tuple[list[float], list[int], dict]]:
    """The facets of a scene whose ``scene_done`` marker (of ``seed``, on line ``lineno``)
    closes the ``pending`` records, as ``(features, labels, meta)``; a marker after a bad
    line, of a seed already done or not the records' own is refused."""
    if pending_err:
        raise ValueError(pending_err)
    if isinstance(seed, bool) or not isinstance(seed, int):
        raise ValueError(f"{path}:{lineno}: expected an integer scene_done, got {seed!r}")
    if seed in done:
        raise ValueError(f"{path}:{lineno}: scene {seed!r} appears twice")
    facets = []
    for ln, rec in pending:
        if rec["scene_seed"] != seed:
            raise ValueError(
                f"{path}:{ln}: expected scene_seed {seed} (its block ends at line "
                f"{lineno}), got {rec['scene_seed']}"
            )
        meta = {"scene_seed": rec["scene_seed"], "facet_index": rec["facet_index"], "outcomes": rec["outcomes"],
                "purity": float(rec["purity"]), "versions": rec["versions"], "line": ln}
        if "geometry" in rec:  # written since 2026-12-25: the facet's pose in the cell
            meta["geometry"] = rec["geometry"]
        facets.append(([float(v) for v in rec["features"]],
                       [_label_value(rec["labels"][a], f"{path}:{ln}") for a in AFFORDANCES], meta))
    return facets


def load_dataset(path, feature_names=FEATURE_NAMES) -> tuple[np.ndarray, np.ndarray, list[dict]]:
    """Read the complete scenes of a dataset file.

    Parameters
    ----------
    path : path-like
    feature_names : tuple of str
        Required to match the file's header.

    Returns
    -------
    X : (n, 41) float ndarray
        Features, :data:`~pile_task.types.FEATURE_NAMES` order.
    Y : (n, 5) int ndarray
        Labels in :data:`~pile_task.types.AFFORDANCES` order; -1 = not determined.
    meta : list of dict
        Per facet: ``scene_seed``, ``facet_index``, ``outcomes``, ``purity``, ``versions``
        and ``line`` (1-based line number in the file).

    Raises
    ------
    ValueError
        On a missing or foreign header, other feature names, a corrupt or malformed line
        among complete scenes (with its line number), or a scene written twice. The
        lines of an unfinished trailing scene are ignored.
    """
    path = Path(path)
    lines = _dataset_lines(path, tuple(feature_names))
    facets: list[tuple[list[float], list[int], dict]] = []
    pending: list[tuple[int, dict]] = []
    pending_err: str | None = None
    done: set[int] = set()
    for lineno, line in enumerate(lines[1:], start=2):
        if not line.strip():
            continue
        try:
            doc = _parse(line)
        except ValueError as e:
            pending_err = pending_err or f"{path}:{lineno}: corrupt line ({e})"
            continue
        if isinstance(doc, dict) and "scene_done" in doc:
            facets += _scene_facets(path, lineno, doc["scene_done"], pending, pending_err, done)
            done.add(doc["scene_done"])
            pending = []
            continue
        try:
            pending.append((lineno, validate_record(doc, f"{path}:{lineno}", len(feature_names))))
        except ValueError as e:
            pending_err = pending_err or str(e)
    X = np.asarray([f[0] for f in facets], dtype=np.float64).reshape(-1, len(feature_names))
    Y = np.asarray([f[1] for f in facets], dtype=np.int64).reshape(-1, len(AFFORDANCES))
    return X, Y, [f[2] for f in facets]
