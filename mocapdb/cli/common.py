"""What every ``mocapdb`` command shares: its row (:class:`Command`), what it returns
(:class:`Result`: the JSON, the text, the warnings), the options several commands take,
each declared once, and the small helpers their handlers use.

Nothing here imports the store, the query layer or faiss: a command imports the layer it
runs when it runs (``tests/test_cli.py`` checks which modules each command loads).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from ..core.atomic import library_holding
from ..core.body import PARTS
from ..core.errors import InputError
from ..core.processes import EXECUTORS
from ..io.columns import FORMATS
from ..io.motion import UNITS

__all__ = [
    "Command",
    "Options",
    "Result",
    "check_output_dir",
    "check_outputs",
    "device_option",
    "format_options",
    "json_option",
    "library_arg",
    "policy",
    "policy_option",
    "progress",
    "read_options",
    "read_rec",
    "recording_options",
    "recordings_options",
    "rig_option",
    "scale_option",
    "seed_option",
    "version_arg",
    "version_option",
]

#: Adds options to a parser.
Options = Callable[[argparse.ArgumentParser], None]


@dataclass
class Result:
    """What a command's handler returns: ``data`` for ``--json``, ``lines`` of text
    otherwise, ``warnings`` (each one line on stderr, whichever the output), and an
    ``error`` (one line on stderr, exit 2) when it refused after all."""

    data: object = None
    lines: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    error: str | None = None


@dataclass(frozen=True)
class Command:
    """One ``mocapdb`` command: what it does, an example, its own options and the shared
    ones it takes; ``run`` gets the parsed arguments and returns a :class:`Result`."""

    name: str
    run: Callable[[argparse.Namespace], Result]
    help: str
    description: str
    example: str
    options: Options
    shared: tuple[Options, ...] = ()

    def add_options(self, p: argparse.ArgumentParser) -> None:
        """Add the shared options, then the command's own, to its parser ``p``."""
        for build in self.shared:
            build(p)
        self.options(p)


# -------------------------------------------------------------------- shared options


def json_option(p: argparse.ArgumentParser) -> None:
    p.add_argument("--json", action="store_true", help="print machine-readable JSON")


def seed_option(p: argparse.ArgumentParser) -> None:
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0)")


def version_option(p: argparse.ArgumentParser) -> None:
    p.add_argument("--version", default=None, help="library version number or tag (default latest)")


def policy_option(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--policy",
        default="",
        help="ground condition per part, e.g. l_arm=standing,l_leg=lying "
        f"(parts {', '.join(PARTS)}; default arms standing, legs lying, as Takahashi & Kuriyama 2011)",
    )


def rig_option(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--rig",
        default="auto",
        help="rig profile: auto (default), cmu-mb, cmu-3dsmax, mixamo, mocapdb or a .toml file",
    )


def _scale_arg(text: str) -> float | str:
    try:
        return float(text)
    except ValueError:
        return text


def scale_option(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--scale",
        default="auto",
        type=_scale_arg,
        help=f"metres per file unit, a unit ({', '.join(UNITS)}) or auto (default)",
    )


def device_option(p: argparse.ArgumentParser) -> None:
    """``--device``, the sensor model (its choices from :data:`~mocapdb.signals.simulate.DEVICES`)."""
    from ..signals.simulate import DEVICES

    p.add_argument("--device", default="waa006", choices=list(DEVICES), help="sensor model (default waa006)")


def format_options(p: argparse.ArgumentParser, mounting: bool = True) -> None:
    """How a recording is read: ``--format``, ``--wrist`` and (``mounting``) ``--mounting``."""
    p.add_argument(
        "--format",
        default="contract",
        metavar="FORMAT",
        help=f"recording layout: contract (default), {', '.join(FORMATS)}, or a column map FILE.toml "
        "(see mocapdb.io.columns.ColumnMap)",
    )
    if mounting:
        p.add_argument(
            "--mounting",
            default=None,
            metavar="FILE.json",
            help="mounting rotations {sensor: [w, x, y, z]} (sensor <- bone); overrides the file's; "
            "unstated mountings are identity, with a warning",
        )
    p.add_argument("--wrist", default="left", choices=["left", "right"], help="wrist of a one-watch format")


def recording_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("library", help="library directory")
    p.add_argument("recording", help="IMU recording (.parquet or .csv; a folder for one file per sensor)")
    _recording_rest(p)


def recordings_options(p: argparse.ArgumentParser) -> None:
    """A library and one or more recordings, run in one process pool (``--jobs``) or on
    Dask (``--executor dask``)."""
    p.add_argument("library", help="library directory")
    p.add_argument(
        "recording", nargs="+", help="IMU recording(s) (.parquet or .csv; a folder for one file per sensor)"
    )
    p.add_argument("--jobs", type=int, default=1, help="recordings at once, in a process pool (default 1)")
    p.add_argument(
        "--executor",
        default="local",
        choices=list(EXECUTORS),
        help="where many recordings run (default local)",
    )
    p.add_argument("--scheduler", default=None, help="Dask scheduler address (default: a local cluster)")
    _recording_rest(p)


def read_options(args: argparse.Namespace) -> dict:
    """How ``args`` says recordings are read (:func:`~mocapdb.io.recording_files.read_recording`'s
    keywords)."""
    return {"format": args.format, "wrist": args.wrist, "mounting": getattr(args, "mounting", None)}


def _recording_rest(p: argparse.ArgumentParser) -> None:
    format_options(p)
    p.add_argument(
        "--mmap", action="store_true", help="memory-map the indexes (large libraries: opens at once, shared)"
    )


def library_arg(p: argparse.ArgumentParser) -> None:
    p.add_argument("library", help="library directory")


# ---------------------------------------------------------------------------- helpers


def progress(total: int, desc: str, unit: str = "clip"):
    """A tqdm bar on a terminal, nothing when piped; returns a callback (done, total, name)."""
    if not sys.stderr.isatty():
        return None
    from tqdm import tqdm

    bar = tqdm(total=total, desc=desc, unit=unit, leave=False)

    def update(done: int, _total: int, name: str) -> None:
        if bar.total != _total:
            bar.total = _total
        bar.set_postfix_str(name)
        bar.update(done - bar.n)
        if done >= _total:
            bar.close()

    return update


def check_outputs(outputs: Sequence[str | Path | None], inputs: Sequence[str | Path] = ()) -> list[Path]:
    """The outputs given (None left out), refused before anything is written when one is
    a directory, lies inside a library (which only its own commands change), repeats
    another output, or is one of the ``inputs``."""
    seen: set[Path] = set()
    ins = {Path(p).resolve() for p in inputs}
    out = [Path(p) for p in outputs if p]
    for path in out:
        real = path.resolve()
        if path.is_dir():
            raise InputError("is a directory, not an output file", path)
        inside = library_holding(real, itself=False)
        if inside is not None:
            raise InputError(
                f"is inside the library {inside}: a command writes there only what it owns", path
            )
        if real in ins:
            raise InputError("output would overwrite an input of this command", path)
        if real in seen:
            raise InputError("named twice as an output", path)
        seen.add(real)
    return out


def check_output_dir(path: str | Path) -> Path:
    """An output folder (``synth --out``, ``demo --out``), refused before anything is
    written when it is a file, a library or inside one."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise InputError("is a file, not an output folder", path)
    inside = library_holding(path)
    if inside is not None:
        where = "is the library" if inside == path.resolve() else "is inside the library"
        raise InputError(f"{where} {inside}: a command writes there only what it owns", path)
    return path


def check_csv_name(path: str | Path | None) -> None:
    """Refuse a table (``--csv``) not named ``.csv``: the format follows the name."""
    if path and Path(path).suffix.lower() != ".csv":
        raise InputError("--csv writes CSV: name it FILE.csv", path)


def check_page_name(path: str | Path | None) -> None:
    """Refuse a session page (``--html``, ``view --out``) not named ``.html``: the format
    follows the name."""
    if path and Path(path).suffix.lower() not in (".html", ".htm"):
        raise InputError("the session page is HTML: name it FILE.html", path)
    if path and not Path(path).resolve().parent.is_dir():
        raise InputError("its folder does not exist", path)


def version_arg(text: str | None) -> int | str | None:
    """A ``--version`` value: a number, a tag, or None (the latest)."""
    if text is None:
        return None
    return int(text) if text.lstrip("-").isdigit() else text


def policy(args: argparse.Namespace) -> dict:
    """``--policy l_arm=standing,l_leg=lying`` as {part: condition} (checked by the library)."""
    out = {}
    for item in (x.strip() for x in (getattr(args, "policy", "") or "").split(",")):
        if not item:
            continue
        if "=" not in item:
            raise InputError(f"--policy items look like l_arm=standing, got {item!r}")
        part, cond = item.split("=", 1)
        out[part.strip()] = cond.strip()
    return out


def read_rec(args: argparse.Namespace, warnings: list[str]):
    """The recording of ``args`` (``--format``, ``--wrist``, ``--mounting``); what reading
    it warns of goes into ``warnings``."""
    from ..io.recording_files import read_recording

    rec = read_recording(
        args.recording, format=args.format, wrist=args.wrist, mounting=getattr(args, "mounting", None)
    )
    warnings += rec.meta.get("warnings", [])
    return rec
