"""A recording session relaunched into its dataset stores no demonstration twice.

``scripts/record_demos.py`` appends to its dataset as it goes, so a killed session leaves a prefix of its demos
there. Relaunched, the session records again from its seed (the recorder is deterministic) and
:func:`skip_stored` drops what it streams until it has passed the stored prefix, checking it bit for bit; a
finished session relaunched appends nothing. Each demo names its session (``meta["session"]``,
:meth:`warp_assembly.demos.recorder.RecordConfig.session_key`), and :func:`stored_session` refuses a dataset that
holds demos of the same seed from other settings, whose starts and people would repeat.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from warp_assembly.demos.dataset import DatasetError, Demo, load_demos


def stored_session(dataset: Path, task_name: str, key: str, seed: int, num_demos: int) -> list[Demo]:
    """The demos of session ``key`` already in ``dataset``, in stored order (none when it does not exist).

    Raises:
        DatasetError: ``dataset`` holds demos of ``task_name`` recorded with ``seed`` by another session (other
            settings, or recorded before demos named their session), or more than ``num_demos`` of this one.
    """
    if not Path(dataset).exists():
        return []
    demos = load_demos(dataset).demos
    mine = [d for d in demos if d.meta.get("session") == key]
    others = [d for d in demos if d.meta.get("session") != key and d.meta["task"] == task_name
              and d.meta["seed"] == seed]
    if others:
        sessions = sorted({str(d.meta.get("session", "unnamed")) for d in others})
        raise DatasetError(f"{dataset}: holds {len(others)} {task_name} demos recorded with seed={seed} under "
                           f"other settings (session {', '.join(sessions)}; this one is {key}): their starts "
                           "and people would repeat. Record with another seed= or into another dataset=.")
    if len(mine) > num_demos:
        raise DatasetError(f"{dataset}: holds {len(mine)} demos of session {key}, which records {num_demos}: "
                           "the session was stored more than once")
    return mine


def skip_stored(stored: Sequence[Demo], sink: Callable[[list[Demo]], None]) -> Callable[[list[Demo]], None]:
    """``on_demos`` for a relaunched session: the first ``len(stored)`` demos it streams are compared with the
    stored ones (trial, ``x``, ``x_dot``, ``f_h``, exactly) and dropped; every later one goes to ``sink``.

    Raises (from the returned callable):
        DatasetError: a re-recorded demo differs from the stored one (another device or version of the code
            recorded the dataset): the relaunch cannot continue that session.
    """
    seen = 0

    def on_demos(new: list[Demo]) -> None:
        nonlocal seen
        fresh = []
        for demo in new:
            if seen < len(stored):
                old = stored[seen]
                same = old.meta.get("trial") == demo.meta.get("trial") and all(
                    np.array_equal(getattr(old, a), getattr(demo, a)) for a in ("x", "x_dot", "f_h"))
                if not same:
                    raise DatasetError(f"demo {seen} of session {demo.meta.get('session')} (trial "
                                       f"{demo.meta.get('trial')}) differs from the one stored (trial "
                                       f"{old.meta.get('trial')}): the dataset was recorded by another device or "
                                       "version of the code; record into another dataset=")
            else:
                fresh.append(demo)
            seen += 1
        if fresh:
            sink(fresh)

    return on_demos
