"""``springbench.suite``: the canonical suite from Python, peers included when installed.

The measuring is the core's (``springbench._core._suite``, the same code as
``springbench suite``); this module describes the machine, finds the peers and writes
``suite.json`` and ``leaderboard.html`` safely (docs/suite.md).
"""

from __future__ import annotations

import datetime
import json
import os
import platform
import tempfile
from pathlib import Path
from typing import Any, Iterable, Optional, Sequence, Union

from . import _core

#: Files the suite writes into its output folder.
FILES = ("suite.json", "leaderboard.html")

#: The lock file springbench's CLI takes on an output folder (flock), taken here too, so
#: that the CLI and Python never write the same folder at once.
LOCK = ".springbench.lock"


#: Iteration budgets of the peers' iterative methods: those of our PBD and XPBD.
PEER_BUDGETS = {False: (1, 5, 20, 50, 100), True: (1, 20)}


def _peer_methods(quick: bool) -> list[Any]:
    """The installed peers' methods as suite items (``springbench.peers``: each available
    peer at :data:`PEER_BUDGETS`, one adapter class per iteration count; a peer without
    iterations at one budget); none when the module or the peers are missing."""
    try:
        from . import peers
    except ImportError:
        return []
    items: list[Any] = []
    for name in peers.names():
        if not peers.available(name):
            continue
        tag = " ".join(f"{d} {v}" for d, v in peers.versions(name).items())
        budgets: list[tuple[Optional[int], Any]]
        if "iterations" in peers.info(name)["options"]:
            budgets = [(n, peers.method(name, iterations=n)) for n in PEER_BUDGETS[quick]]
        else:
            budgets = [(None, peers.method(name))]
        items.append({"label": name, "peer": tag, "budgets": budgets})
    return items


def _peer_versions(items: Iterable[Any]) -> list[str]:
    """The peers named by the method items (their ``peer`` field or attribute), once each."""
    seen: list[str] = []
    for m in items:
        peer = m.get("peer") if isinstance(m, dict) else getattr(m, "peer", None)
        if isinstance(peer, str) and peer not in seen:
            seen.append(peer)
    return seen


def machine(peers: Sequence[str] = ()) -> dict[str, Any]:
    """The machine header of ``suite.json``: CPU model, cores, load now, OS, versions."""
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as f:
            for line in f:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    try:
        load = [round(x, 2) for x in os.getloadavg()]
    except OSError:
        load = []
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    return {
        "cpu": cpu,
        "cores": cores,
        "load_at_start": load,
        "os": f"{platform.system()} {platform.machine()}, {platform.release()}, {platform.platform()}",
        "springbench_version": _core.__version__,
        # The wheel does not record the commit it was built from.
        "springbench_commit": "unknown",
        "runner": f"Python {platform.python_version()} (springbench wheel)",
        "peers": list(peers),
        "started_utc": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
    }


def _ours(path: Path, name: str) -> bool:
    """Whether an existing ``path`` is an earlier suite output (so it may be replaced)."""
    try:
        text = path.read_text(encoding="utf-8", errors="replace")
    except OSError:
        return False
    if name == "suite.json":
        try:
            return str(json.loads(text).get("schema", "")).startswith("springbench-suite/")
        except (ValueError, AttributeError):
            return False
    return '<meta name="generator" content="springbench suite">' in text


def _write(folder: Path, name: str, text: str) -> Path:
    """Writes ``text`` as ``folder/name`` through a temporary file renamed into place."""
    target = folder / name
    fd, tmp = tempfile.mkstemp(prefix=f".{name}.", suffix=".tmp", dir=folder)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        # mkstemp makes the file private (0600); give it the permissions of a normal write.
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, target)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise
    return target


def suite(
    out: Union[str, os.PathLike[str], None] = None,
    quick: bool = False,
    methods: Optional[Sequence[Any]] = None,
    jobs: Optional[int] = None,
) -> dict[str, Any]:
    """Runs the canonical suite (``springbench suite``) and returns ``suite.json`` as a dict;
    with ``out``, also writes ``out/suite.json`` and ``out/leaderboard.html``.

    ``methods`` None: the suite's own methods, plus every installed peer's
    (``springbench.peers``) at the budgets of our PBD/XPBD (:data:`PEER_BUDGETS`). Otherwise a
    list of items: a registry name or label (``"xpbd"``; the suite's budgets if the suite
    lists it, else its default count), a Python method class (one budget; a ``peer``
    attribute such as ``"pyPBD 2.2.2"`` marks it as a peer's), or a dict
    ``{"label": str, "peer": str or None, "budgets": [(iterations or None, method), ...]}``
    whose budgets each name a registry method (set to that many iterations) or a Python
    class built as it is (e.g. a peer adapter configured for that many iterations).

    The folder is locked (the CLI's lock file, so the CLI and Python never write it at
    once); each file goes to a temporary name and is renamed into place; an existing file
    of those names that is not an earlier suite output is never replaced (OptionError).
    Ctrl-C raises KeyboardInterrupt and writes nothing. Raises OptionError for bad
    arguments, MethodError when a Python method fails.
    """
    items: Optional[list[Any]]
    if methods is None:
        peers = _peer_methods(quick)
        items = [*_core._suite_methods(quick), *peers] if peers else None
    else:
        items = list(methods)
    folder: Optional[Path] = None
    lock = None
    if out is not None:
        folder = Path(out)
        try:
            folder.mkdir(parents=True, exist_ok=True)
        except OSError as e:
            raise _core.OptionError(f"invalid out = {str(out)!r}: cannot create the folder: {e}") from None
        for name in FILES:
            path = folder / name
            if path.exists() and not _ours(path, name):
                raise _core.OptionError(
                    f"invalid out = {str(out)!r}: {path} exists and is not a springbench suite output; "
                    "move it or choose another folder (it is never overwritten)"
                )
        import fcntl

        lock = open(folder / LOCK, "a+")
        try:
            fcntl.flock(lock.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            lock.close()
            raise _core.OptionError(
                f"invalid out = {str(out)!r}: another springbench is writing there; wait for it or choose another folder"
            ) from None
    try:
        header = machine(_peer_versions(items or []))
        text, html = _core._suite(json.dumps(header), quick=quick, methods=items, jobs=jobs)
        if folder is not None:
            _write(folder, "suite.json", text)
            _write(folder, "leaderboard.html", html)
    finally:
        if lock is not None:
            lock.close()
    result: dict[str, Any] = json.loads(text)
    return result
