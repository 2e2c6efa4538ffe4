"""The terrain of the `terrain` section, composed into what the core takes: one ground polyline,
rock caps on it and friction patches (docs/model.md, "Terrain").

The polyline is the base profile (``terrain.points_m`` or ``terrain.points_file``, level beyond
its ends; none: z = 0) plus every step's ramp plus the rough profile, summed on the union of
their x samples; each part is linear between its samples, so the sum is exact. The rocks are
the explicit ones and those sampled by ``terrain.rock_field``. The upper envelope of the
polyline and the rock caps is the core's (`ciliahop._core.terrain_profile` evaluates it).

Every refusal is a `ConfigError` naming the key (``terrain.rocks[2].height_m``), the value and
what would be valid; a bad cell of the CSV names its file, line and column.

Example::

    params = load_params(overrides={"terrain.rock_field.per_metre": 20})
    compose(params)["rocks"]     # [[x_m, radius_m, height_m], ...]
"""

from __future__ import annotations

import codecs
import functools
import io
import itertools
import math
import os
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt
import pandas as pd

from .errors import ConfigError
from .formatting import format_value
from .limits import check_memory, not_a_regular_file

if TYPE_CHECKING:
    from .config.params import Params
    from .config.sections import RockFieldSection, RoughnessSection, StepTable, TerrainSection

__all__ = [
    "MAX_POINTS_FILE_BYTES",
    "MAX_ROCKS",
    "MAX_ROUGH_SAMPLES",
    "body_outline_m",
    "compose",
    "describe",
    "extent_m",
    "ground_m",
    "is_flat",
    "read_points_csv",
    "rock_diameter_cdf",
    "rock_diameters",
    "rough_profile",
    "sample_rocks",
]

Array = npt.NDArray[np.float64]

SAMPLES_PER_WAVELENGTH = 8
"""The rough profile is sampled every wavelength_min_m / 8: its shortest wave is a smooth
polyline, not a zigzag."""

TAPER_WAVELENGTHS = 4
"""The rough profile fades in and out over this many shortest wavelengths (at most a tenth of
the track), so that it meets the level ground without a step."""

MAX_ROUGH_SAMPLES = 4_000_000
MAX_ROCKS = 1_000_000
"""More samples or rocks than these is a mistake of units, not a terrain (and would take
gigabytes); refused by the key that asks for them."""

MAX_POINTS_FILE_BYTES = 2**30
"""The largest `terrain.points_file` read (checked before it is opened): about 25 million
lines, more than the memory limit lets a terrain hold by default."""

TERRAIN_BYTES_PER_POINT = 220
TERRAIN_BYTES_PER_ROCK = 200
"""The peak memory of a terrain per profile point and per rock, from composing it to the
core's pieces (measured by benchmarks/bench_terrain.py --construction, with headroom)."""


def _refuse(key: str, value: Any, message: str) -> ConfigError:
    return ConfigError(f"`{key}` = {format_value(value)}: {message}", key=key, value=value)


# ---------------------------------------------------------------------------------------------
# The base profile from a CSV file.


def read_points_csv(path: str | Path) -> tuple[Array, Array]:
    """The x and z columns (m) of a CSV profile: two cells a line, a first line of names
    optional, blank lines and lines starting with # skipped, x strictly increasing; a UTF-8
    byte-order mark (as spreadsheets write) is skipped.

    The file is checked with `os.stat` before it is opened (a FIFO, a device or a directory is
    refused by name, and so is a file over `MAX_POINTS_FILE_BYTES`), read by pandas' compiled
    reader, and kept while its size and modification time are unchanged: a run that validates
    its config and then builds its terrain reads it once. The arrays are read-only."""
    key = "terrain.points_file"
    problem = not_a_regular_file(path, "a CSV of x, z", MAX_POINTS_FILE_BYTES)
    if problem is not None:
        raise _refuse(key, str(path), problem)
    try:
        st = os.stat(path)
    except FileNotFoundError:
        raise _refuse(key, str(path), "no such file (a CSV of x, z in metres)") from None
    except OSError as err:
        raise _refuse(key, str(path), f"cannot read it as a CSV of x, z ({err.strerror})") from None
    return _read_points(str(path), (st.st_dev, st.st_ino, st.st_size, st.st_mtime_ns))


@functools.lru_cache(maxsize=4)
def _read_points(path: str, signature: tuple[int, ...]) -> tuple[Array, Array]:
    """`read_points_csv` once per file and `signature` (device, inode, size, mtime)."""
    key = "terrain.points_file"
    try:
        raw = Path(path).read_bytes()
    except FileNotFoundError:
        raise _refuse(key, path, "no such file (a CSV of x, z in metres)") from None
    except OSError as err:
        raise _refuse(key, path, f"cannot read it as a CSV of x, z ({err.strerror})") from None
    raw = raw.removeprefix(codecs.BOM_UTF8)
    x, z = _parse_points_fast(raw)
    if x is None or z is None or not _points_valid(x, z):
        x, z = _parse_points_checked(raw, Path(path))  # finds the line at fault and says it
    x.flags.writeable = z.flags.writeable = False  # cached: shared by every caller
    return x, z


def _parse_points_fast(raw: bytes) -> tuple[Array | None, Array | None]:
    """The two columns by pandas' C reader (every number parsed as Python's float() parses it);
    (None, None) where it cannot say more than that something is wrong."""
    header_end = _header_end(raw)
    if header_end is None:
        return None, None
    body = io.BytesIO(memoryview(raw)[header_end:])
    try:
        frame = pd.read_csv(
            body,
            header=None,
            names=["x", "z"],
            dtype=np.float64,
            comment="#",
            skip_blank_lines=True,
            skipinitialspace=True,
            encoding="utf-8",
            engine="c",
            **_EXACT_FLOATS,
        )
    except (ValueError, UnicodeDecodeError, pd.errors.ParserError, pd.errors.EmptyDataError):
        return None, None
    return frame["x"].to_numpy(dtype=float), frame["z"].to_numpy(dtype=float)


# pandas 3 parses every float as Python's float() does (and deprecates the option); earlier
# versions do so only with float_precision="round_trip"
_EXACT_FLOATS: dict[str, Any] = (
    {} if int(pd.__version__.split(".")[0]) >= 3 else {"float_precision": "round_trip"}
)


def _header_end(raw: bytes) -> int | None:
    """The offset just past the first line that is not blank or a comment when that line is a
    header (no cell a number), else 0; None when it cannot be decided (not UTF-8)."""
    offset = 0
    while offset < len(raw):
        end = raw.find(b"\n", offset)
        end = len(raw) if end < 0 else end + 1
        try:
            stripped = raw[offset:end].decode("utf-8").strip()
        except UnicodeDecodeError:
            return None
        if stripped and not stripped.startswith("#"):
            cells = [_number(cell.strip()) for cell in stripped.split(",")]
            return end if all(v is None for v in cells) else offset
        offset = end
    return 0


def _points_valid(x: Array, z: Array) -> bool:
    return bool(x.size and np.isfinite(x).all() and np.isfinite(z).all() and (np.diff(x) > 0).all())


def _parse_points_checked(raw: bytes, file: Path) -> tuple[Array, Array]:
    """The profile line by line in Python, refusing the first bad line by its file, line and
    column: the reader of a file the fast one refused."""
    key = "terrain.points_file"
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as err:
        raise _refuse(key, str(file), f"cannot read it as a CSV of x, z ({err.reason})") from None
    xs: list[float] = []
    zs: list[float] = []
    first = True
    for number, line in enumerate(text.splitlines(), start=1):
        stripped = line.strip()
        if not stripped or stripped.startswith("#"):
            continue
        cells = [cell.strip() for cell in stripped.split(",")]
        numbers = [_number(cell) for cell in cells]
        if first and all(v is None for v in numbers):
            first = False
            continue  # a header
        first = False

        def bad(message: str, value: Any, line_number: int = number) -> ConfigError:
            return ConfigError(
                f"`{key}` {message}", key=key, value=value, file=file, line=line_number
            )

        if len(cells) != 2:
            shown = stripped if len(stripped) <= 60 else stripped[:57] + "..."
            raise bad(f"has {len(cells)} cells on this line: each line holds x, z (m)", shown)
        for column, (cell, value) in enumerate(zip(cells, numbers, strict=True), start=1):
            if value is None or not math.isfinite(value):
                name = "x" if column == 1 else "z"
                shown = cell if len(cell) <= 40 else cell[:37] + "..."
                raise bad(
                    f"column {column} ({name}) = {shown!r}: not a finite number; each line "
                    "holds x, z in metres",
                    cell,
                )
        x, z = numbers[0], numbers[1]
        assert x is not None and z is not None
        if xs and not x > xs[-1]:
            what = "a duplicate x" if x == xs[-1] else "an overhang (x goes back)"
            raise bad(
                f"column 1 (x) = {cell_text(x)}: after x = {cell_text(xs[-1])} m it is {what}; "
                "x must increase strictly (the ground is a height field)",
                x,
            )
        xs.append(x)
        zs.append(z)
    if not xs:
        raise _refuse(key, str(file), "the file holds no x, z lines")
    return np.asarray(xs, dtype=float), np.asarray(zs, dtype=float)


def cell_text(x: float) -> str:
    return f"{x:.10g}"


def _number(cell: str) -> float | None:
    try:
        return float(cell)
    except ValueError:
        return None


# ---------------------------------------------------------------------------------------------
# Sampled features.


def rock_diameters(u: Array, alpha: float, d_min_m: float, d_max_m: float) -> Array:
    """Diameters (m) at quantiles `u` in [0, 1] of the cumulative law N(>D) ∝ D^−α truncated to
    [d_min_m, d_max_m] (the inverse of `rock_diameter_cdf`)."""
    low, high = d_min_m**-alpha, d_max_m**-alpha
    return np.asarray((low - np.asarray(u) * (low - high)) ** (-1.0 / alpha), dtype=float)


def rock_diameter_cdf(d_m: Array, alpha: float, d_min_m: float, d_max_m: float) -> Array:
    """The fraction of rocks smaller than `d_m` under the truncated cumulative power law."""
    low, high = d_min_m**-alpha, d_max_m**-alpha
    d = np.clip(np.asarray(d_m, dtype=float), d_min_m, d_max_m)
    return np.asarray((low - d**-alpha) / (low - high), dtype=float)


def sample_rocks(field: RockFieldSection, x_min_m: float, x_max_m: float) -> Array:
    """The rocks of a rock field, (n, 3) rows [x_m, radius_m, height_m] sorted by x: a Poisson
    number with mean per_metre × length, centres uniform on [x_min_m, x_max_m], diameters from
    the truncated power law, cap radius D/2 and height height_ratio·D."""
    if field.per_metre == 0.0:
        return np.empty((0, 3))
    mean = _rock_mean(field, x_min_m, x_max_m)
    rng = np.random.default_rng(field.seed)
    count = int(rng.poisson(mean))
    x = rng.uniform(x_min_m, x_max_m, count)
    d = rock_diameters(rng.uniform(size=count), field.alpha, field.d_min_m, field.d_max_m)
    rocks = np.column_stack([x, d / 2.0, field.height_ratio * d])
    return rocks[np.argsort(x, kind="stable")]


def _rock_mean(field: RockFieldSection, x_min_m: float, x_max_m: float) -> float:
    """The mean number of sampled rocks; more than MAX_ROCKS refused."""
    mean = field.per_metre * (x_max_m - x_min_m) if field.per_metre > 0 else 0.0
    if mean > MAX_ROCKS:
        raise _refuse(
            "terrain.rock_field.per_metre",
            field.per_metre,
            f"asks for {mean:.3g} rocks on the track, more than {MAX_ROCKS:,}; give fewer per "
            "metre (or a shorter track)",
        )
    return mean


def _rough_count(roughness: RoughnessSection, x_min_m: float, x_max_m: float) -> int:
    """The number of samples of the rough profile (0 without one); more than
    MAX_ROUGH_SAMPLES refused."""
    if roughness.rms_m == 0.0:
        return 0
    length = x_max_m - x_min_m
    count = math.ceil(length / (roughness.wavelength_min_m / SAMPLES_PER_WAVELENGTH)) + 1
    if count > MAX_ROUGH_SAMPLES:
        raise _refuse(
            "terrain.roughness.wavelength_min_m",
            roughness.wavelength_min_m,
            f"needs {count:.3g} samples over the {length:g} m of track, more than "
            f"{MAX_ROUGH_SAMPLES:,}; give a longer shortest wavelength (or a shorter track)",
        )
    return count


def rough_profile(
    roughness: RoughnessSection, x_min_m: float, x_max_m: float
) -> tuple[Array, Array]:
    """A self-affine profile on [x_min_m, x_max_m] by spectral synthesis: Fourier coefficients
    of random phase whose power is ∝ k^−(1+2H) between 1/wavelength_max_m and
    1/wavelength_min_m (zero outside), sampled every wavelength_min_m / 8, scaled to an RMS of
    rms_m, then tapered to zero at both ends. Returns (x, z) in m; empty without roughness."""
    if roughness.rms_m == 0.0:
        return np.empty(0), np.empty(0)
    length = x_max_m - x_min_m
    count = _rough_count(roughness, x_min_m, x_max_m)
    x = np.linspace(x_min_m, x_max_m, count)
    k = np.fft.rfftfreq(count, x[1] - x[0])  # cycles per metre
    band = (k >= 1.0 / roughness.wavelength_max_m) & (k <= 1.0 / roughness.wavelength_min_m)
    band &= k > 0
    if not band.any():
        raise _refuse(
            "terrain.roughness.wavelength_min_m",
            roughness.wavelength_min_m,
            f"no wavelength between it and `terrain.roughness.wavelength_max_m` fits the "
            f"{length:g} m of track; give a shortest wavelength below {length:g} m",
        )
    rng = np.random.default_rng(roughness.seed)
    amplitude = np.zeros_like(k)
    amplitude[band] = k[band] ** (-(1.0 + 2.0 * roughness.hurst) / 2.0)
    # random phases under the exact amplitudes: every seed has the requested spectrum
    coefficients = amplitude * np.exp(2j * np.pi * rng.uniform(size=k.size))
    z = np.fft.irfft(coefficients, count)
    z *= roughness.rms_m / math.sqrt(float(np.mean(z**2)))
    taper = min(TAPER_WAVELENGTHS * roughness.wavelength_min_m, length / 10.0)
    edge = np.minimum(x - x_min_m, x_max_m - x) / taper
    z *= np.where(edge < 1.0, 0.5 * (1.0 - np.cos(np.pi * np.clip(edge, 0.0, 1.0))), 1.0)
    return x, z


# ---------------------------------------------------------------------------------------------
# Composition.


def is_flat(params: Params) -> bool:
    """True when the terrain section adds nothing to the flat ground."""
    t = params.terrain
    return not (
        t.points_m
        or t.points_file
        or t.steps
        or t.rocks
        or t.friction_patches
        or t.rock_field.per_metre > 0
        or t.roughness.rms_m > 0
    )


def compose(params: Params) -> dict[str, list[list[float]]]:
    """The core's terrain: ``points_m`` [[x, z], ...], ``rocks`` [[x_m, radius_m, height_m],
    ...] and ``friction_patches`` [[x_from_m, x_to_m, mu0], ...]; all empty for flat ground.
    Raises ConfigError for the first invalid part."""
    points, rocks, patches = composed_arrays(params)
    return {"points_m": points.tolist(), "rocks": rocks.tolist(), "friction_patches": patches}


def composed_arrays(params: Params) -> tuple[Array, Array, list[list[float]]]:
    """`compose` as the core takes it fastest: the points (n, 2) and rocks (m, 3) as read-only
    arrays (a profile of 40,001 points as lists costs 6 ms each way), the patches as rows."""
    t = params.terrain
    # the file's identity and modification time in the key: a changed file composes again
    return _compose(t, _file_signature(t.points_file) if t.points_file else None)


def _file_signature(path: str) -> tuple[int, ...] | None:
    try:
        st = os.stat(path)
    except (OSError, ValueError):
        return None  # reported by the read
    return (st.st_dev, st.st_ino, st.st_size, st.st_mtime_ns)


@functools.lru_cache(maxsize=16)
def _compose(
    t: TerrainSection, file_signature: tuple[int, ...] | None
) -> tuple[Array, Array, list[list[float]]]:
    # cached: the config composes once to validate, and every run again for the core
    base_x, base_z = _base_profile(t)
    sampled = t.rock_field.per_metre > 0 or t.roughness.rms_m > 0
    if sampled and not t.x_max_m > t.x_min_m:
        raise _refuse(
            "terrain.x_max_m",
            t.x_max_m,
            f"must exceed `terrain.x_min_m` = {t.x_min_m:g} m (the track of the sampled rocks "
            "and roughness)",
        )
    _check_sizes(t)
    _check_terrain_memory(t, base_x.size)
    rough_x, rough_z = rough_profile(t.roughness, t.x_min_m, t.x_max_m)
    corners = [np.array([s.x_m, s.x_m + s.width_m]) for s in t.steps]
    xs = np.unique(np.concatenate([base_x, rough_x, *corners]))
    zs = np.zeros_like(xs)
    if base_x.size:
        zs += np.interp(xs, base_x, base_z)  # level beyond its ends
    _add_steps(xs, zs, t.steps)
    if rough_x.size:
        zs += np.interp(xs, rough_x, rough_z, left=0.0, right=0.0)
    points = np.column_stack([xs, zs]) if xs.size else np.empty((0, 2))
    explicit = np.array([[r.x_m, r.radius_m, r.height_m] for r in t.rocks]).reshape(-1, 3)
    rocks = np.vstack([explicit, sample_rocks(t.rock_field, t.x_min_m, t.x_max_m)])
    patches = [[p.x_from_m, p.x_to_m, p.mu0] for p in t.friction_patches]
    points.flags.writeable = rocks.flags.writeable = False  # cached: shared by every caller
    return points, rocks, patches


def _add_steps(xs: Array, zs: Array, steps: tuple[StepTable, ...]) -> None:
    """Add every step's ramp to the heights `zs` at the sorted `xs`, in O((n + steps) log n):
    each ramp on the samples within it, the full rises beyond the ramps as one running sum
    (rather than a pass over every sample per step)."""
    if not steps:
        return
    rises = np.zeros(xs.size + 1)
    for s in steps:
        x_to = s.x_m + s.width_m
        lo, hi = np.searchsorted(xs, [s.x_m, x_to], side="left")
        zs[lo:hi] += np.interp(xs[lo:hi], [s.x_m, x_to], [0.0, s.height_m])
        rises[hi] += s.height_m  # from x_to on, the whole rise
    zs += np.cumsum(rises[:-1])


def _check_terrain_memory(t: TerrainSection, base_points: int) -> None:
    """Refuse a terrain whose estimated memory exceeds the limit before any of it is built,
    by the key that asks for the most of it."""
    rough_points = _rough_count(t.roughness, t.x_min_m, t.x_max_m)
    sampled = _rock_mean(t.rock_field, t.x_min_m, t.x_max_m)
    parts = {
        "terrain.points_file" if t.points_file else "terrain.points_m": (
            TERRAIN_BYTES_PER_POINT * base_points
        ),
        "terrain.roughness.wavelength_min_m": TERRAIN_BYTES_PER_POINT * rough_points,
        "terrain.steps": TERRAIN_BYTES_PER_POINT * 2 * len(t.steps),
        "terrain.rocks": TERRAIN_BYTES_PER_ROCK * len(t.rocks),
        "terrain.rock_field.per_metre": TERRAIN_BYTES_PER_ROCK * sampled,
    }
    key = max(parts, key=lambda k: parts[k])
    check_memory(
        sum(parts.values()),
        f"`{key}`: the terrain (this key its largest part)",
        key=key,
        hint="give a coarser or shorter terrain",
    )


def _base_profile(t: TerrainSection) -> tuple[Array, Array]:
    if t.points_m and t.points_file:
        raise _refuse(
            "terrain.points_file",
            t.points_file,
            "`terrain.points_m` is given too: give the base profile one way",
        )
    if t.points_file:
        return read_points_csv(t.points_file)
    if t.points_m:
        points = np.asarray(t.points_m, dtype=float)
        return points[:, 0], points[:, 1]
    return np.empty(0), np.empty(0)


def _check_sizes(t: TerrainSection) -> None:
    """The checks across keys of one table: a cap lower than its radius, patches in order and
    disjoint, the smallest size below the largest."""
    for i, rock in enumerate(t.rocks):
        if not rock.height_m < rock.radius_m:
            raise _refuse(
                f"terrain.rocks[{i}].height_m",
                rock.height_m,
                f"must be less than its `radius_m` = {rock.radius_m:g} m (a cap stands out less "
                "than its radius, so that its sides meet the ground below 90°)",
            )
    ordered = sorted(enumerate(t.friction_patches), key=lambda item: item[1].x_from_m)
    for i, patch in enumerate(t.friction_patches):
        if not patch.x_to_m > patch.x_from_m:
            raise _refuse(
                f"terrain.friction_patches[{i}].x_to_m",
                patch.x_to_m,
                f"must exceed its `x_from_m` = {patch.x_from_m:g} m",
            )
    for (i, before), (j, after) in itertools.pairwise(ordered):
        if after.x_from_m < before.x_to_m:
            raise _refuse(
                f"terrain.friction_patches[{j}].x_from_m",
                after.x_from_m,
                f"overlaps `terrain.friction_patches[{i}]`, which ends at {before.x_to_m:g} m; "
                "give disjoint patches",
            )
    field, rough = t.rock_field, t.roughness
    if field.per_metre > 0 and not field.d_max_m > field.d_min_m:
        raise _refuse(
            "terrain.rock_field.d_min_m",
            field.d_min_m,
            f"must be less than `terrain.rock_field.d_max_m` = {field.d_max_m:g} m",
        )
    if rough.rms_m > 0 and not rough.wavelength_max_m > rough.wavelength_min_m:
        raise _refuse(
            "terrain.roughness.wavelength_min_m",
            rough.wavelength_min_m,
            f"must be less than `terrain.roughness.wavelength_max_m` = "
            f"{rough.wavelength_max_m:g} m",
        )


# ---------------------------------------------------------------------------------------------
# What a terrain looks like.


def extent_m(params: Params) -> tuple[float, float] | None:
    """The x range (m) that holds the terrain's features: the polyline, the rocks' feet and the
    friction patches; None for flat ground."""
    core = compose(params)
    edges: list[float] = [p[0] for p in core["points_m"]]
    edges += [x + side * r for x, r, _ in core["rocks"] for side in (-1.0, 1.0)]
    edges += [x for patch in core["friction_patches"] for x in patch[:2]]
    return (min(edges), max(edges)) if edges else None


def ground_m(
    params: Params, x_from_m: float, x_to_m: float, count: int = 4000
) -> tuple[Array, Array]:
    """The core's ground height (the upper envelope) on [x_from_m, x_to_m]: `count` even samples
    and every piece boundary and peak inside, so that corners and rock tops are drawn exactly."""
    from . import _core

    core = params.to_core_dict()
    xs = np.linspace(x_from_m, x_to_m, count)
    first = _core.terrain_profile(core, [x_from_m])
    inside = [x for x in first["boundaries_m"] if x_from_m < x < x_to_m]
    inside += [p[0] for p in first["peaks_m"] if x_from_m < p[0] < x_to_m]
    xs = np.unique(np.concatenate([xs, np.asarray(inside, dtype=float)]))
    z = np.asarray(_core.terrain_profile(core, xs.tolist())["z_m"], dtype=float)
    return xs, z


def describe(params: Params) -> dict[str, float | int]:
    """A short summary of the terrain: its x range and length (m), the numbers of steps, rocks
    and friction patches, the highest and lowest ground (m) and the RMS height of the ground
    about its mean over the range (m)."""
    core = compose(params)
    span = extent_m(params)
    counts: dict[str, float | int] = {
        "steps": len(params.terrain.steps),
        "rocks": len(core["rocks"]),
        "sampled_rocks": len(core["rocks"]) - len(params.terrain.rocks),
        "friction_patches": len(core["friction_patches"]),
    }
    if span is None:
        return {"length_m": 0.0, **counts, "rms_height_m": 0.0}
    x, z = ground_m(params, *span, count=20000)
    # the RMS over equal lengths of track, not over the extra samples at the corners
    even = np.interp(np.linspace(span[0], span[1], 20000), x, z)
    return {
        "from_m": span[0],
        "to_m": span[1],
        "length_m": span[1] - span[0],
        **counts,
        "max_height_m": float(z.max()),
        "min_height_m": float(z.min()),
        "rms_height_m": float(np.sqrt(np.mean((even - even.mean()) ** 2))),
    }


def body_outline_m(params: Params) -> Array:
    """The body outline that meets the terrain, (k, 2) in the body frame (m): `body.outline_m`,
    or the core's default, the rectangle from the smallest to the largest root x (and 0) and
    from the lowest root z (and 0) to as far above the centre of mass."""
    if params.body.outline_m:
        return np.asarray(params.body.outline_m, dtype=float)
    rx, rz = params.cilia.values("root_x_m"), params.cilia.values("root_z_m")
    left, right = min(0.0, *rx), max(0.0, *rx)
    bottom = min(0.0, *rz)
    return np.array([[left, bottom], [right, bottom], [right, -bottom], [left, -bottom]])
