"""The run file's layout: paths, the shared clock, the series table, chunking, the version.

The single description of where everything lives in a run file (docs/output.md); the
writer, the checkpoint code and the reader all take their paths from here, and the reader
does not import the writer.
"""

from __future__ import annotations

import numpy as np

#: Version of this layout, written as ``/parameters@format_version``. Files without it
#: were written before versioning (read as version 0: same series, no resume). Version 2
#: (H5MD 1.1 throughout): the arms' joint series are ``joint_angle``/``joint_rate`` (H5MD's
#: ``position`` is a coordinate in the box), units, fixed-length strings, and a connectivity
#: over the recorded ids.
FORMAT_VERSION = 2

#: (HDF5 path, Frame attribute, item kind, unit) of every per-agent and per-edge series.
#: Item kinds: "nd" a d-vector per agent (Module I, R^d), "nm" one value per joint,
#: "n3m" the observer's three states per joint, "l" one value per edge; "n2", "l2" (in
#: `LINK_SERIES`) two per agent or edge.
AGENT_SERIES: tuple[tuple[str, str, str, str], ...] = (
    ("particles/virtual/position", "phi", "nd", "m"),
    ("particles/virtual/velocity", "sigma", "nd", "m s-1"),
    ("particles/arms/joint_angle", "q", "nm", "rad"),
    ("particles/arms/joint_rate", "dq", "nm", "rad s-1"),
    ("particles/arms/torque", "tau", "nm", "N m"),
    ("particles/arms/observer", "xhat", "n3m", "rad, rad s-1, rad s-2"),
    ("particles/arms/surface", "s", "nm", "rad s-1"),
    ("particles/arms/funnel", "rho", "nm", "rad s-1"),
    ("particles/arms/control", "u", "nm", "rad s-2"),
    ("particles/arms/disturbance", "x3", "nm", "rad s-2"),
)


EDGE_SERIES: tuple[tuple[str, str, str, str], ...] = (
    ("observables/edges/distance", "edge_dist", "l", "m"),
    ("observables/edges/squared_error", "edge_varpi", "l", "m+2"),
    ("observables/edges/lower_bound", "_lower", "l", "m+2"),
    ("observables/edges/upper_bound", "_upper", "l", "m+2"),
)

#: What agents act on under imperfect links [D12] (`LinkParams.viewed`), recorded beside the
#: series above: each recorded edge's two own views' ϖ (item "l2": its first endpoint's,
#: then its second's) and the messages to each recorded agent lost and cut so far ("n2").
LINK_SERIES: tuple[tuple[str, str, str, str], ...] = (
    ("observables/edges/own_view_squared_error", "edge_views", "l2", "m+2"),
    ("particles/virtual/messages_lost_cut", "messages", "n2", ""),
)

#: Names of format version < 2 (read by `engine.io.reader` for older files).
RENAMED = {"particles/arms/joint_angle": "particles/arms/position",
           "particles/arms/joint_rate": "particles/arms/velocity"}

#: Units of the summaries that have one (the rest are dimensionless margins and counts).
SUMMARY_UNITS = {"formation_error_max": "m", "tracking_error_max": "rad"}


def plant_unit(unit: str, units: tuple[str, str] | None) -> str:
    """A unit of the tables above, which are a revolute arm's (rad, N m), for a plant whose
    joint coordinate and input are in ``units`` (`Plant.common_units`; a point mass: m and
    N). "" for an arm unit where ``units`` is None, a swarm that mixes units: no one unit
    is true of the series, so none is written (each agent's plant is in its θ row's first
    entry)."""
    if units is None:
        return "" if "rad" in unit or "N m" in unit else unit
    joint, effort = units
    return unit.replace("N m", effort.replace("·", " ")).replace("rad", joint)


def display_unit(unit: str) -> str:
    """A unit as the file writes it (UDUNITS: "rad s-2", "N m", "m+2") as a label shows it
    ("rad/s²", "N·m", "m²"); "" stays "" (a series without one, or of a mixed swarm)."""
    for file_form, shown in ((" s-1", "/s"), (" s-2", "/s²"), ("N m", "N·m"), ("m+2", "m²")):
        unit = unit.replace(file_form, shown)
    return unit


#: Fill value of `/connectivity/edges` for an end whose agent was not recorded.
NOT_RECORDED = -1


#: The element that owns the shared step/time (every series hard-links them).
CLOCK = "observables/generator_funnel"


def write_h5md_root(f, creator_version: str) -> None:
    """``/h5md`` of a new file: version [1, 1], author and creator as fixed-length scalar
    strings (H5MD 1.1), and the units module (SI). ``f`` is an open, writable h5py File."""
    h5 = f.create_group("h5md")
    h5.attrs["version"] = np.array([1, 1], dtype=np.int32)
    h5.create_group("creator").attrs.update({"name": np.bytes_("ppc-swarm"),
                                             "version": np.bytes_(creator_version)})
    h5.create_group("author").attrs["name"] = np.bytes_("ppc-swarm user")
    units = h5.create_group("modules/units")
    units.attrs["version"] = np.array([1, 0], dtype=np.int32)
    units.attrs["system"] = np.bytes_("SI")


#: Bytes of the fixed-length `/parameters/status` string.
STATUS_LEN = 256


#: At most this many samples per chunk along time. A SWMR writer writes a partly filled
#: chunk anew at every flush (checkpoints flush), and HDF5 does not reuse the space it
#: leaves; short chunks keep that waste to the last chunk of each series.
CHUNK_ROWS = 256


def chunk(item: tuple[int, ...], target_bytes: int = 256 * 1024) -> tuple[int, ...]:
    """Chunk of at most ~256 KiB: up to `CHUNK_ROWS` whole frames along time when a frame
    is small, else one frame split into slabs of agents (fast frame-wise and per agent)."""
    per_frame = int(np.prod(item, dtype=np.int64)) * 8 if item else 8
    if per_frame >= target_bytes:
        rows = max(1, target_bytes // max(1, per_frame // item[0]))
        pieces = -(-item[0] // rows)
        rows = -(-item[0] // pieces)  # equal slabs: a ragged last chunk wasted up to 15 %
        return (1, rows, *item[1:])
    return (max(1, min(CHUNK_ROWS, target_bytes // per_frame)), *item)


def recorded_ids(choice: str | int, total: int, seed: int, salt: int) -> np.ndarray:
    """Ids recorded for ``record.agents``/``record.edges``: all, none, or N seeded (sorted)."""
    if choice == "all":
        return np.arange(total, dtype=np.int64)
    if choice == "none":
        return np.zeros(0, dtype=np.int64)
    k = min(int(choice), total)
    rng = np.random.default_rng([seed, salt])
    return np.sort(rng.choice(total, size=k, replace=False)).astype(np.int64)


