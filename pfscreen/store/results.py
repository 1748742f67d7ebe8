"""HDF5 result files: provenance, exclusive writing, crash-safe incremental output.

Every file carries root attributes ``pfscreen_version``, ``command``, ``created``
(UTC), ``kind`` (simulate/screen/optimize/sweep), ``options`` (JSON), ``case_name``,
``case_text`` (the YAML that made it), ``case_sources`` (JSON: every file the case was
read from, PSS/E RAW and DYR files included, with its SHA-256), ``case_dropped`` (JSON:
every record dropped, netted or substituted when the case was read), ``case_load_model``,
``case_init_limits``, ``init_notes`` (JSON: every controller limit widened at t = 0
under ``init_limits = extend``), ``inputs_digest`` (of everything that determines the
numbers, all of the above included; written when the file is created), ``status``
(``incomplete`` until the run ends, then ``complete``). Results are flushed as they finish, so an interrupted run
leaves a readable file with everything finished so far.

Rules (``docs/files.md``):

- Only one process writes a result file: a lock file ``OUT.h5.lock`` is held with
  ``flock`` for the duration of the run and removed at its end.
- An existing file is never replaced unless ``overwrite``; then the new run writes to a
  temporary file beside it, which replaces the old one at the first saved result (a run
  that fails before any result leaves the old file as it was).
- ``resume`` checks the file read-only first (kind, inputs digest, the stored inputs,
  every stored result's range): a refused resume leaves the file byte-identical.
- The output must be a regular file path: a directory, ``newdir/`` or a device such as
  ``/dev/null`` is refused.
- Any write failure (disk full, read-only directory, a file size limit) is an
  :class:`OutputError` (exit 2) naming the file.
- Reading a file while a run writes it is not supported (HDF5 without SWMR): pfscreen's
  own readers (``--gains``, ``--warm-start``, ``plot``) refuse such a file with a clear
  message while its lock is held (:func:`check_not_being_written`).
"""

from __future__ import annotations

import datetime as _dt
import errno
import fcntl
import json
import os
import sys
from pathlib import Path
from typing import Callable

import h5py
import numpy as np

from pfscreen import __version__
from pfscreen.errors import OutputError

WRITE_ERRORS = (OSError, RuntimeError, ValueError)     # what h5py raises when a write fails
_LOCK_FDS: set[int] = set()      # lock files held by this process


def _close_locks_in_child() -> None:
    """A forked child (a pool worker) must not keep the parent's lock alive."""
    for fd in list(_LOCK_FDS):
        try:
            os.close(fd)
        except OSError:
            pass
    _LOCK_FDS.clear()


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_close_locks_in_child)


def check_output_path(path: str | Path, what: str = "output file") -> Path:
    """A path that can name a regular file: refuses directories (``newdir/``) and
    existing non-regular files (``/dev/null``)."""
    text = str(path)
    if not text:
        raise OutputError(f"empty {what} name")
    p = Path(text)
    if text.endswith(os.sep) or (os.altsep and text.endswith(os.altsep)) or p.is_dir():
        raise OutputError(f"{text}: is a directory; the {what} must be a file path (e.g. {p / 'out.h5'})")
    if p.exists() and not p.is_file():
        raise OutputError(f"{text}: not a regular file (a device or pipe?); the {what} must be a file path")
    return p


def _describe(exc: BaseException) -> str:
    no = getattr(exc, "errno", None)
    if no is None:
        msg = str(exc)
        for code, text in ((errno.ENOSPC, "No space left on device"), (errno.EDQUOT, "Disk quota exceeded"),
                           (errno.EFBIG, "File too large"), (errno.EACCES, "Permission denied"),
                           (errno.EROFS, "Read-only file system")):
            if text in msg:
                return text
        return msg.split("\n")[0][:200]
    return os.strerror(no)


class ResultFile:
    """A result file open for writing, as a context manager.

    ``digest`` (see :func:`inputs_digest`) is written at creation and must match on
    ``resume``; ``stored_inputs`` (attribute name → value, e.g. ``case_text``) must read
    back equal on resume; ``check`` is called on the file, read-only, before a resume
    is accepted: it returns the finished work to continue from (``self.done``) or raises
    OutputError for a damaged file.
    """

    def __init__(self, path: str | Path, kind: str, *, overwrite: bool = False,
                 resume: bool = False, options: dict | None = None, case=None,
                 extra_inputs: dict | None = None, digest: str | None = None,
                 check: Callable[[h5py.File], object] | None = None, init_notes: list | None = None):
        self.path = check_output_path(path)
        self.kind = kind
        self.overwrite, self.resume = overwrite, resume
        self.options = options or {}
        self.case = case
        self.extra_inputs = dict(extra_inputs or {})
        if case is not None:
            self.extra_inputs.update(case_attrs(case, init_notes))
        self.digest = digest
        self.check = check
        self.done = None
        self._lock_fd = None
        self._lock_path = Path(str(self.path) + ".lock")
        self._tmp: Path | None = None          # overwrite: the new file until its first result
        self.h5: h5py.File | None = None
        self.resumed = False
        self.broken = False
        self.broken_reason = ""

    # --- locking -------------------------------------------------------------------
    def _lock(self):
        lock = self._lock_path
        for _ in range(20):
            try:
                fd = os.open(lock, os.O_CREAT | os.O_RDWR, 0o644)
            except OSError as exc:
                raise OutputError(f"{self.path}: cannot create the lock file {lock}: {_describe(exc)} "
                                  "(is the directory writable?)") from None
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                os.close(fd)
                raise OutputError(f"{self.path}: another pfscreen run is writing this file "
                                  f"(lock {lock} is held); wait for it or choose another -o") from None
            # the previous holder may have removed the lock file before we locked it
            try:
                same = os.fstat(fd).st_ino == os.stat(lock).st_ino
            except FileNotFoundError:
                same = False
            if same:
                self._lock_fd = fd
                _LOCK_FDS.add(fd)
                return
            os.close(fd)
        raise OutputError(f"{self.path}: could not take the lock {lock}")

    def _unlock(self):
        if self._lock_fd is not None:
            try:
                try:
                    os.unlink(self._lock_path)
                except OSError:
                    pass
                fcntl.flock(self._lock_fd, fcntl.LOCK_UN)
            finally:
                _LOCK_FDS.discard(self._lock_fd)
                os.close(self._lock_fd)
                self._lock_fd = None

    # --- opening -------------------------------------------------------------------
    def __enter__(self) -> "ResultFile":
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise OutputError(f"{self.path}: cannot create the directory {self.path.parent}: {_describe(exc)}") from None
        self._lock()
        _watch_unraisable(self)
        try:
            self._open()
        except BaseException:
            self._abandon()
            self._unlock()
            raise
        return self

    def _open(self):
        exists = self.path.exists()
        if exists and self.resume:
            self._check_resumable()
            try:
                self.h5 = h5py.File(self.path, "a", locking=False)
                self.h5.attrs["status"] = "incomplete"
                self.h5.flush()
            except WRITE_ERRORS as exc:
                raise OutputError(f"{self.path}: cannot resume, the file cannot be written: {_describe(exc)}") from None
            self.resumed = True
            return
        if exists and not self.overwrite:
            raise OutputError(f"{self.path}: file exists; pass --overwrite to replace it"
                              + (" or --resume to finish it" if self.kind != "simulate" else ""))
        target = self.path
        if exists:
            self._tmp = target = self.path.with_name(f".{self.path.name}.{os.getpid()}.tmp")
        # default (earliest) file format: no write-consistency flags, so a file whose
        # writer was killed still opens; HDF5's own lock is off (our flock guards writers)
        try:
            self.h5 = h5py.File(target, "w", locking=False)
            a = self.h5.attrs
            a["pfscreen_version"] = __version__
            a["kind"] = self.kind
            a["command"] = " ".join(sys.argv)
            a["created"] = _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")
            a["options"] = _options_json(self.options)
            a["status"] = "incomplete"
            if self.digest is not None:
                a["inputs_digest"] = self.digest
            if self.case is not None:
                a["case_name"] = self.case.name
                a["case_file"] = str(self.case.file)
                a["case_text"] = self.case.text
                a["case_scale"] = self.case.scale
            for k, v in self.extra_inputs.items():
                a[k] = v
            self.h5.flush()
        except WRITE_ERRORS as exc:
            if self.h5 is not None:
                try:
                    self.h5.close()
                except WRITE_ERRORS:
                    pass
                self.h5 = None
            try:
                os.unlink(target)
            except OSError:
                pass
            self._tmp = None
            raise OutputError(f"{self.path}: cannot create the result file: {_describe(exc)}") from None

    def _check_resumable(self):
        """Everything a resume relies on, read-only: a refusal leaves the file untouched."""
        bad = f"{self.path}: cannot resume"
        try:
            h5 = h5py.File(self.path, "r", locking=False)
        except OSError as exc:
            raise OutputError(f"{bad}, the file is not readable HDF5 ({_describe(exc)}); "
                              "use --overwrite to start again") from None
        try:
            with h5:
                a = h5.attrs
                kind = _attr_str(a, "kind")
                if kind != self.kind:
                    raise OutputError(f"{bad}, the file holds a {kind!r} run, not {self.kind!r}")
                if self.digest is not None and _attr_str(a, "inputs_digest") != self.digest:
                    raise OutputError(f"{bad}: the file was made from other inputs or options (case, faults, "
                                      "gains, scale or options differ); use --overwrite to start again")
                expected = {"options": _options_json(self.options), **self.extra_inputs}
                if self.case is not None:
                    expected.update(case_text=self.case.text, case_name=self.case.name)
                for k, v in expected.items():
                    if _attr_str(a, k) != v:
                        raise OutputError(f"{bad}: the stored {k} does not match the inputs (the file is damaged "
                                          "or was made from other inputs); use --overwrite to start again")
                if self.check is not None:
                    try:
                        self.done = self.check(h5)
                    except OutputError as exc:
                        raise OutputError(f"{bad}: {exc}") from None
        except OutputError:
            raise
        except Exception as exc:  # noqa: BLE001 - any failure to read back is a damaged file
            raise OutputError(f"{bad}, the file is damaged ({type(exc).__name__}: {_describe(exc)}); "
                              "use --overwrite to start again") from None

    # --- writing -------------------------------------------------------------------
    def _promote(self):
        if self._tmp is not None:
            os.replace(self._tmp, self.path)
            self._tmp = None

    def flush(self):
        """Flush after a saved result; an --overwrite run's file replaces the old one now."""
        if self.broken:
            raise OutputError(f"{self.path}: cannot write results: {self.broken_reason}")
        try:
            self.h5.flush()
            self._promote()
        except WRITE_ERRORS as exc:
            self.broken, self.broken_reason = True, _describe(exc)
            raise OutputError(f"{self.path}: cannot write results: {_describe(exc)}") from None

    def finish(self, status: str = "complete"):
        self.check_room(0)
        try:
            self.h5.attrs["status"] = status
            self.h5.attrs["finished"] = _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")
        except WRITE_ERRORS as exc:
            self.broken, self.broken_reason = True, _describe(exc)
            raise OutputError(f"{self.path}: cannot write results: {_describe(exc)}") from None
        self.flush()

    def guard(self, nbytes: int = 0):
        """A context for a block of writes of about ``nbytes``: refused beforehand when
        the disk (or the file size limit) has no room for it, and a failure becomes an
        OutputError. After a failed write the file is never touched again (HDF5's state
        is then unreliable)."""
        return _Guard(self, nbytes)

    def check_room(self, nbytes: int) -> None:
        """OutputError unless about ``nbytes`` more (plus a margin) fit on the disk and
        under the process's file size limit."""
        if self.broken:
            raise OutputError(f"{self.path}: cannot write results: {self.broken_reason}")
        need = int(1.2 * nbytes) + ROOM_MARGIN
        target = self._tmp or self.path
        try:
            st = os.statvfs(target.parent if str(target.parent) else ".")
            free = st.f_bavail * st.f_frsize
            size = os.path.getsize(target) if target.exists() else 0
        except OSError:
            return
        if free < need:
            raise OutputError(f"{self.path}: cannot write results: No space left on device "
                              f"({free} bytes free, about {need} needed)")
        try:
            import resource
            soft = resource.getrlimit(resource.RLIMIT_FSIZE)[0]
            if soft != resource.RLIM_INFINITY and size + need > soft:
                raise OutputError(f"{self.path}: cannot write results: File too large (the file size limit "
                                  f"is {soft} bytes)")
        except (ImportError, ValueError, OSError):
            pass

    def _abandon(self):
        """Close and, for an --overwrite run without results, drop the temporary file.
        A broken file is left unclosed: closing it would write into HDF5's damaged state."""
        if self.h5 is not None and not self.broken:
            try:
                self.h5.close()
            except WRITE_ERRORS:
                pass
        elif self.h5 is not None:
            _LEFT_OPEN.append(self.h5)        # never closed nor collected (the process ends soon)
        self.h5 = None
        if self._tmp is not None:
            try:
                os.unlink(self._tmp)
            except OSError:
                pass
            self._tmp = None

    def __exit__(self, exc_type, exc, tb):
        try:
            if self.h5 is not None and not self.broken:
                try:
                    if exc_type is not None:
                        self.h5.attrs["status"] = "incomplete"
                        self.h5.attrs["interrupted_by"] = exc_type.__name__
                    self.h5.flush()
                except WRITE_ERRORS:
                    self.broken = True
            if self.broken or self._tmp is not None:
                self._abandon()
            elif self.h5 is not None:
                self.h5.close()
                self.h5 = None
        finally:
            if self in _OPEN_FILES:
                _OPEN_FILES.remove(self)
            self._unlock()
        return False


ROOM_MARGIN = 1 << 20      # bytes kept free beyond each write block (HDF5 metadata, the final flush)


class _Guard:
    def __init__(self, rf, nbytes):
        self.rf, self.nbytes = rf, nbytes

    def __enter__(self):
        self.rf.check_room(self.nbytes)
        return self.rf

    def __exit__(self, exc_type, exc, tb):
        if self.rf.broken:
            raise OutputError(f"{self.rf.path}: cannot write results: {self.rf.broken_reason}") from None
        if exc_type is not None and issubclass(exc_type, WRITE_ERRORS) and not issubclass(exc_type, OutputError):
            self.rf.broken, self.rf.broken_reason = True, _describe(exc)
            raise OutputError(f"{self.rf.path}: cannot write results: {_describe(exc)}") from None
        return False


_OPEN_FILES: list = []
_LEFT_OPEN: list = []
_PREV_HOOK = None


def _unraisable(u):
    """h5py reports some failed writes only from a destructor (an 'Exception ignored'):
    mark every open result file broken, so nothing touches it again."""
    msg = str(getattr(u, "exc_value", ""))
    if "write failed" in msg or "No space left" in msg or "File too large" in msg:
        for rf in _OPEN_FILES:
            rf.broken, rf.broken_reason = True, _describe(u.exc_value)
        return
    (_PREV_HOOK or sys.__unraisablehook__)(u)


def _watch_unraisable(rf) -> None:
    global _PREV_HOOK
    if sys.unraisablehook is not _unraisable:
        _PREV_HOOK, sys.unraisablehook = sys.unraisablehook, _unraisable
    _OPEN_FILES.append(rf)


def _options_json(options: dict) -> str:
    return json.dumps(options, sort_keys=True, default=_json_default)


def _attr_str(a, name):
    v = a.get(name)
    return v.decode() if isinstance(v, bytes) else (None if v is None else str(v))


def check_not_being_written(path: str | Path) -> None:
    """Refuse (InputError) to read a result file whose writer still holds its lock."""
    from pfscreen.errors import InputError
    lock = str(path) + ".lock"
    try:
        fd = os.open(lock, os.O_RDONLY)
    except OSError:
        return
    try:
        fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
    except BlockingIOError:
        raise InputError("a pfscreen run is still writing this file (its lock is held); wait until it ends "
                         "(reading a result file while it is written is not supported)", str(path)) from None
    finally:
        os.close(fd)


def _json_default(o):
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    return str(o)


def trajectory_bytes(res) -> int:
    """The uncompressed size of a run's trajectory datasets (for ``ResultFile.guard``)."""
    return int(sum(getattr(res, k).nbytes for k in ("t", "delta", "omega", "v", "theta", "p_branch", "pm", "efd")))


def write_trajectory(group: h5py.Group, res, compression: str | None = None, summary: dict | None = None) -> None:
    """Datasets of one simulation run (a SimulationResult): t, delta, omega, v, theta,
    p_branch, pm, efd, with names and units as attributes. ``summary`` (default
    ``res.summary()``): the figures and status to store with it (the studies pass the
    classified one, see ``pfscreen.studies.metrics.normalize_summary``)."""
    if summary is None:
        from pfscreen.studies.metrics import normalize_summary
        summary = normalize_summary(res.summary())
    summary = {k: v for k, v in summary.items() if k != "trajectory"}
    kw = {"compression": compression} if compression else {}
    nm = res.names
    gen = np.array(nm["generators"], dtype=h5py.string_dtype())
    bus = np.array([str(b) for b in nm["buses"]], dtype=h5py.string_dtype())
    br = np.array(nm["branches"], dtype=h5py.string_dtype())
    spec = [("t", res.t, "s", None), ("delta", res.delta, "rad", "generators"),
            ("omega", res.omega, "pu (synchronous speed)", "generators"),
            ("v", res.v, "pu", "buses"), ("theta", res.theta, "rad", "buses"),
            ("p_branch", res.p_branch, "pu on system base, entering at the from end", "branches"),
            ("pm", res.pm, "pu on system base", "generators"),
            ("efd", res.efd, "pu (field voltage)", "generators")]
    for name, data, unit, cols in spec:
        d = group.create_dataset(name, data=data, **kw)
        d.attrs["unit"] = unit
        if cols:
            d.attrs["columns"] = cols
    group.attrs["generators"] = gen
    group.attrs["buses"] = bus
    group.attrs["branches"] = br
    group.attrs["branch_from"] = np.array(nm["branch_from"])
    group.attrs["branch_to"] = np.array(nm["branch_to"])
    group.attrs["status"] = summary.get("status", res.status)
    group.attrs["message"] = summary.get("message", res.message)
    group.attrs["t_clear"] = res.t_clear
    if res.fault is not None:
        group.attrs["fault_bus"] = res.fault.bus
        group.attrs["fault_duration"] = res.fault.duration
    group.attrs["summary"] = json.dumps(summary, default=_json_default)
    for k, v in summary.items():
        if isinstance(v, (int, float, bool, str)) and v is not None:
            group.attrs[k] = v


# ---------------------------------------------------------------------------------
# work units (for --resume) and result tables

def case_inputs(case, init_notes: list | None = None) -> dict:
    """What identifies a case in a digest: its text, the files it was read from with
    their SHA-256 (the RAW and DYR files of a PSS/E case), the records dropped, netted
    or substituted, the load model, the initialization policy and the limits it widened."""
    return {"text": case.text, "sources": [[str(f), h] for f, h in case.sources],
            "dropped": [list(r.values()) for r in dropped_rows(case)],
            "load_model": _load_model(case), "init_limits": case.init_limits, "init_notes": init_notes or []}


def dropped_rows(case) -> list[dict]:
    """``Case.dropped`` as JSON-able rows {model, bus, id, source, treatment}."""
    return [{"model": d.model, "bus": d.bus, "id": d.id, "source": d.source, "treatment": d.treatment}
            for d in case.dropped]


def source_rows(case) -> list[dict]:
    """``Case.sources`` as JSON-able rows {file, sha256}."""
    return [{"file": str(f), "sha256": h} for f, h in case.sources]


def _load_model(case) -> dict:
    lm = case.load_model
    return {"spec": lm.spec, "p": lm.p, "q": lm.q, "convert_all": lm.convert_all, "v_low_p": lm.v_low_p,
            "v_low_i": lm.v_low_i}


def case_attrs(case, init_notes: list | None = None) -> dict:
    """The root attributes that record how a case was read (see the module doc)."""
    return {"case_sources": json.dumps(source_rows(case)),
            "case_dropped": json.dumps(dropped_rows(case)),
            "case_load_model": json.dumps(_load_model(case)),
            "case_init_limits": case.init_limits,
            "init_notes": json.dumps(init_notes or [], default=_json_default)}


def inputs_digest(*parts) -> str:
    """A digest of everything that determines a run's numbers (checked on --resume)."""
    import hashlib
    h = hashlib.sha256()
    for p in parts:
        h.update(json.dumps(p, sort_keys=True, default=_json_default).encode())
        h.update(b"\0")
    return h.hexdigest()


def save_work(rf: ResultFile, key: tuple, result: dict) -> None:
    """Store one finished work unit's summary (JSON) and flush."""
    with rf.guard():
        g = rf.h5.require_group("work")
        r = {k: v for k, v in result.items() if k != "trajectory"}
        g.attrs["/".join(map(str, key))] = json.dumps(r, default=_json_default)
    rf.flush()


def load_work(h5) -> dict:
    """The finished work units of a file (``h5``: an h5py File or a ResultFile):
    key tuple → result dict, as saved by :func:`save_work` (unchecked)."""
    h5 = getattr(h5, "h5", h5)
    if "work" not in h5:
        return {}
    out = {}
    for k, v in h5["work"].attrs.items():
        parts = k.split("/")
        key = (parts[0],) + tuple(int(p) for p in parts[1:])
        out[key] = json.loads(v)
    return out


TABLE_FIELDS = ("name", "bus", "duration", "threshold", "metric", "metric_frequency", "metric_voltage",
                "penalty", "margin", "status", "message", "max_angle_spread_deg", "cct")


def write_table(group: h5py.Group, rows: list[dict]) -> None:
    """A column-per-dataset table (replaced whole)."""
    for f in TABLE_FIELDS:
        if f in group:
            del group[f]
        vals = [r[f] for r in rows]
        if isinstance(vals[0], str) or f in ("name", "status", "message"):
            group.create_dataset(f, data=np.array([str(v) for v in vals], dtype=h5py.string_dtype()))
        elif f == "bus":
            group.create_dataset(f, data=np.array(vals, dtype=np.int64))
        else:
            group.create_dataset(f, data=np.array(vals, dtype=float))
    units = {"duration": "s", "cct": "s", "max_angle_spread_deg": "deg"}
    for f, u in units.items():
        group[f].attrs["unit"] = u


def read_table(group: h5py.Group) -> list[dict]:
    cols = {}
    for f in TABLE_FIELDS:
        d = group[f][()]
        cols[f] = [v.decode() if isinstance(v, bytes) else v for v in d.tolist()]
    n = len(cols["name"])
    return [{f: cols[f][i] for f in TABLE_FIELDS} for i in range(n)]


def append(group: h5py.Group, name: str, value, dtype=None) -> None:
    """Append one row to a resizable dataset (created on first use)."""
    v = np.asarray(value) if dtype is None else np.asarray(value, dtype=object if dtype == "str" else dtype)
    if dtype == "str":
        v = np.array([str(value)], dtype=h5py.string_dtype())[0:1]
        if name not in group:
            group.create_dataset(name, shape=(0,), maxshape=(None,), dtype=h5py.string_dtype(), chunks=True)
        d = group[name]
        d.resize((d.shape[0] + 1,))
        d[-1] = v[0]
        return
    if name not in group:
        group.create_dataset(name, shape=(0,) + v.shape, maxshape=(None,) + v.shape, dtype=v.dtype, chunks=True)
    d = group[name]
    d.resize((d.shape[0] + 1,) + d.shape[1:])
    d[-1] = v


def write_gains_group(h5: h5py.File, names, initial, final=None) -> None:
    g = h5.require_group("gains")
    g.attrs["names"] = np.array(list(names), dtype=h5py.string_dtype())
    g.attrs["initial"] = np.asarray(initial, dtype=float)
    g.attrs["unit"] = "pu power per pu power (system base)"
    if final is not None:
        g.attrs["final"] = np.asarray(final, dtype=float)
