"""Finding and reading a case: a YAML file, a shipped case by bare name, a PSS/E RAW
file with its DYR dynamics, or a YAML overlay pointing at PSS/E files.

``CaseOptions`` are the command line's case options (``--dyr``, ``--loads``,
``--unsupported``, ``--unsupported-network``, ``--net-as``, ``--init-limits``); given
ones override what a YAML file or overlay says.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

from pfscreen.case.model import Case, LoadModel
from pfscreen.errors import InputError
from pfscreen.io.yamlio import read_yaml

BUILTIN_DIR = "configs"
RAW_SUFFIXES = (".raw",)
DEFAULT_RAW_LOADS = "i/z"     # the load model of a RAW case unless told otherwise (PSS/E's usual CONL)

CHOICES = {"unsupported": ("error", "drop"), "unsupported_network": ("error", "drop"), "net_as": ("p", "i"),
           "init_limits": ("error", "extend")}


def _flag(key: str) -> str:
    return "--" + key.replace("_", "-")


@dataclass(frozen=True)
class CaseOptions:
    """How to read a case; None means "as the file says, else the default".

    ``dyr``: DYR files of a RAW case (records of all of them are combined); ``loads``: the
    load model text (``z``, ``i``, ``p``, ``raw``, ``P/Q``); ``unsupported``: ``error`` or
    ``drop`` for DYR models pfscreen does not have; ``unsupported_network``: the same for
    dc lines, FACTS, GNE devices and induction machines in the RAW; ``net_as``: ``p`` or
    ``i``, how a unit without a supported machine model is netted; ``init_limits``:
    ``error`` or ``extend`` for controller limits violated at t = 0."""
    dyr: tuple[str, ...] = ()
    loads: str | None = None
    unsupported: str | None = None
    unsupported_network: str | None = None
    net_as: str | None = None
    init_limits: str | None = None

    def __post_init__(self):
        for key, ok in CHOICES.items():
            v = getattr(self, key)
            if v is not None and v not in ok:
                raise InputError(f"expected {' or '.join(ok)}, got {v!r}", None, _flag(key))
        if self.loads is not None:
            LoadModel.parse(self.loads)

    def given(self) -> dict:
        """The options given (for the options stored in result files)."""
        out = {k: v for k, v in dataclasses.asdict(self).items() if v not in (None, ())}
        if "dyr" in out:
            out["dyr"] = list(out["dyr"])
        return out

    def psse_only(self) -> list[str]:
        """The given options that apply only to PSS/E files."""
        return [_flag(k) for k in ("dyr", "unsupported", "unsupported_network", "net_as") if getattr(self, k)]

    def check_yaml(self, file: str) -> None:
        """Refuse options that a plain YAML case cannot use."""
        bad = self.psse_only()
        if bad:
            raise InputError(f"{', '.join(bad)} appl{'ies' if len(bad) == 1 else 'y'} to PSS/E files; this is a "
                             "pfscreen YAML case (a YAML overlay names its DYR files in `psse: {dyr: ...}` and "
                             "sets `unsupported`, `net_as` itself)", file, bad[0])

    def apply_yaml(self, case: Case) -> Case:
        """``--loads`` and ``--init-limits`` on a case read from YAML."""
        if self.loads is not None:
            case = case.with_load_model(LoadModel.parse(self.loads))
        if self.init_limits is not None:
            case = case.with_init_limits(self.init_limits)
        return case


def builtin_names() -> list[str]:
    """Names of the cases and fault files shipped with the package."""
    d = resources.files("pfscreen").joinpath(BUILTIN_DIR)
    return sorted(p.name[:-5] for p in d.iterdir() if p.name.endswith(".yaml"))


def resolve(name_or_path: str) -> Path:
    """A path as given if it exists; otherwise a bare name of a shipped file."""
    p = Path(name_or_path)
    if p.exists():
        return p
    if p.suffix in ("", ".yaml", ".yml") and p.parent == Path("."):
        stem = p.stem if p.suffix else p.name
        cand = resources.files("pfscreen").joinpath(BUILTIN_DIR, stem + ".yaml")
        if cand.is_file():
            return Path(str(cand))
    raise InputError(f"no such file, and not a built-in name (built-in: {', '.join(builtin_names())})",
                     str(name_or_path))


def is_raw(path: str | Path) -> bool:
    """A PSS/E RAW file, by its suffix (``.raw``, any case)."""
    return Path(str(path)).suffix.lower() in RAW_SUFFIXES


def open_case(name_or_path: str | Path, options: CaseOptions | None = None) -> tuple[Case, list[str]]:
    """Read a case and the warnings to show the user: a RAW file (with ``options.dyr``),
    a YAML case or overlay, or a shipped case by bare name."""
    options = options or CaseOptions()
    text = str(name_or_path)
    if is_raw(text):
        if not Path(text).exists():
            raise InputError("file not found", text)
        return read_raw_case(text, options)
    path = resolve(text)
    if options.dyr:
        raise InputError(f"--dyr goes with a PSS/E RAW file (CASE ending in .raw); {text} is a YAML case "
                         "(a YAML overlay names its DYR files in `psse: {dyr: ...}`)", text, "--dyr")
    doc = read_yaml(path)
    if isinstance(doc.data, dict) and "psse" in doc.data:
        from pfscreen.io.psse_overlay import parse_overlay
        return parse_overlay(doc, options)
    from pfscreen.io.yaml_case import parse_case
    return parse_case(doc, options), []


def read_raw_case(raw: str, options: CaseOptions, substitute=(),
                  defaults: dict | None = None) -> tuple[Case, list[str]]:
    """A RAW file and its DYR files read with ``options`` over ``defaults`` (the
    overlay's settings: the keys of CaseOptions)."""
    from pfscreen.io.psse import read_psse
    d = defaults or {}

    def pick(key, default):
        v = getattr(options, key)
        return v if v is not None else d.get(key, default)

    dyr = list(options.dyr) or list(d.get("dyr", ()))
    case, warnings = read_psse(raw, dyr or None, unsupported=pick("unsupported", "error"),
                               net_as=pick("net_as", "p"),
                               drop_unsupported_network=pick("unsupported_network", "error") == "drop",
                               load_model=pick("loads", DEFAULT_RAW_LOADS), substitute=substitute)
    return case.with_init_limits(pick("init_limits", "error")), warnings


def load_case(name_or_path: str | Path, options: CaseOptions | None = None) -> Case:
    """Load and validate a case (a YAML file, a shipped case by bare name, or a RAW
    file with ``options.dyr``); warnings are dropped (see :func:`open_case`)."""
    return open_case(name_or_path, options)[0]


def parse_case_text(text: str, file: str = "<string>", options: CaseOptions | None = None) -> Case:
    from pfscreen.io.yaml_case import parse_case
    return parse_case(read_yaml(file, text), options)
