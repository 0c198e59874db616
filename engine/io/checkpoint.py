"""Checkpoints inside a run file: two slots of the integration state, one of them active.

A checkpoint is written into the inactive slot, flushed, and only then made active, so a
kill at any moment leaves one consistent checkpoint (docs/output.md). The slots are
created with the file, because nothing can be created once the writer is in SWMR mode.

Each slot holds the per-agent state ([n, d] or [n, m]) for every name of
`engine.state.STATE_NAMES` and `LATCHED_NAMES` (a digital controller's hold, a sampled
sensor's reading),
the step, the number of samples written, the time, and the metrics accumulator's state by
name in the slot's group ``metrics`` (`engine.metrics.state_shapes`). Files of format 2
hold the accumulator's state in a fixed layout instead (``metrics_scalars``,
``last_bad_obs``); `read` passes that on as it is, and the accumulator decodes it.
"""

from __future__ import annotations

import h5py
import numpy as np

from ..state import LATCHED_NAMES, LINK_NAMES, STATE_NAMES

GROUP = "checkpoint"
#: Each slot's group of the metrics accumulator's named state.
METRICS = "metrics"


def create_slots(f: h5py.File, shapes: dict[str, tuple[int, ...]],
                 metrics_shapes: dict[str, tuple[int, ...]]) -> None:
    """Create the empty checkpoint group (``active`` = −1: no valid slot yet); ``shapes``
    gives each state array's shape by name (`State.named` of the initial state),
    ``metrics_shapes`` each of the metrics accumulator's (`engine.metrics.state_shapes`)."""
    ck = f.create_group(GROUP)
    ck.create_dataset("active", data=np.int64(-1))
    for slot in ("0", "1"):
        g = ck.create_group(slot)
        for name, shape in _slot_shapes(shapes, metrics_shapes).items():
            if name in ("step", "samples"):
                g.create_dataset(name, data=np.int64(-1))
            elif name == "time":
                g.create_dataset(name, data=np.float64(np.nan))
            else:  # (a metric's path makes its group, ``metrics``, on the way)
                g.create_dataset(name, shape, np.float64)


def _slot_shapes(shapes: dict[str, tuple[int, ...]],
                 metrics_shapes: dict[str, tuple[int, ...]]) -> dict[str, tuple[int, ...]]:
    """Every dataset of one slot by its path in the slot, with its shape (`create_slots`)."""
    out = dict.fromkeys(("step", "samples", "time"), ())
    out.update({name: shapes.get(name, shapes["q"]) for name in STATE_NAMES + LATCHED_NAMES
                if name in shapes or name not in LINK_NAMES})  # links' slots only if sampled
    out.update({f"{METRICS}/{name}": shape for name, shape in metrics_shapes.items()})
    return out


def check_slots(f: h5py.File, shapes: dict[str, tuple[int, ...]],
                metrics_shapes: dict[str, tuple[int, ...]]) -> None:
    """Raise ValueError naming the first dataset of the checkpoint group that `write` will
    fill and that is missing, not numbers or shaped otherwise than `create_slots` made it
    (a damaged file would stop a resumed run at its first checkpoint). What a file predates
    is skipped: a latched name's slot (`write` skips it) and the metrics' named datasets
    (format 2's fixed layout; `write` creates them)."""
    ck = f.get(GROUP)
    active = ck.get("active") if isinstance(ck, h5py.Group) else None
    if not isinstance(active, h5py.Dataset) or active.shape != ():
        raise ValueError(f"/{GROUP}/active is missing")
    for slot in ("0", "1"):
        g = ck.get(slot)
        metrics = g.get(METRICS) if isinstance(g, h5py.Group) else None
        if not isinstance(g, h5py.Group) or not (metrics is None
                                                 or isinstance(metrics, h5py.Group)):
            raise ValueError(f"/{GROUP}/{slot} is missing or its {METRICS} is not a group")
        for name, shape in _slot_shapes(shapes, metrics_shapes).items():
            ds = g.get(name)
            if ds is None and (name in LATCHED_NAMES or name.startswith(f"{METRICS}/")):
                continue
            if not isinstance(ds, h5py.Dataset) or ds.shape != shape \
                    or ds.dtype.kind not in "biuf":
                want = f"numbers shaped {list(shape)}" if shape else "a number"
                raise ValueError(f"/{GROUP}/{slot}/{name} is missing or not {want}")


def write(f: h5py.File, step: int, samples: int, time: float, state: dict[str, np.ndarray],
          metrics_state: dict[str, np.ndarray]) -> None:
    """Fill the inactive slot, flush, then make it active (and flush again)."""
    ck = f[GROUP]
    active = int(ck["active"][()])
    slot = ck["1" if active == 0 else "0"]
    for name in STATE_NAMES:
        slot[name][...] = state[name]
    for name in LATCHED_NAMES:  # what is latched (files before a name have no slot for it)
        if name in state and name in slot:
            slot[name][...] = state[name]
    metrics = slot.get(METRICS)
    if metrics is None:  # a slot of format 2's fixed layout: named from now on
        metrics = slot.create_group(METRICS)
    for name, value in metrics_state.items():
        if name not in metrics:  # (that layout, or a file from before the name)
            metrics.create_dataset(name, np.shape(value), np.float64)
        metrics[name][...] = value
    slot["step"][()] = step
    slot["samples"][()] = samples
    slot["time"][()] = time
    f.flush()
    ck["active"][()] = int(slot.name.rsplit("/", 1)[1])
    f.flush()


def read(f: h5py.File, state: bool = True) -> dict | None:
    """The active checkpoint: ``step``, ``samples``, ``time`` and, with ``state``, the
    state arrays and the metrics state; None when the file has no valid checkpoint."""
    ck = f.get(GROUP)
    active = -1 if ck is None else int(ck["active"][()])
    if active < 0:
        return None
    slot = ck[str(active)]
    point: dict = {"step": int(slot["step"][()]), "samples": int(slot["samples"][()]),
                   "time": float(slot["time"][()])}
    if state:
        point["state"] = {name: slot[name][()] for name in STATE_NAMES + LATCHED_NAMES
                          if name in slot}
        if METRICS in slot:
            group = slot[METRICS]
            if not isinstance(group, h5py.Group):
                raise ValueError(f"{group.name} is not a group of the metrics' state")
            point["metrics"] = {name: ds[()] for name, ds in group.items()}
        else:  # format 2: the fixed layout
            point["metrics"] = {"scalars": slot["metrics_scalars"][()],
                                "last_bad_obs": slot["last_bad_obs"][()]}
    return point
