"""Roughness figures of a terrain's height grid, comparable across robot sizes.

The dissertation (§8.3.4) asks for standardised test terrains "scaled to present the same
relative terrain unevenness to legged robots of different sizes", characterised by "heights at
multiple points ... or a two-dimensional equivalent of a PSD". This module gives both for a
regular height grid:

* :func:`grid_statistics`: RMS height about the mean, height range, the largest step between
  neighbouring samples (along x or y), and the RMS slope (finite differences, the magnitude of
  the height gradient) - in metres and, divided by a robot length scale, as fractions of it.
* :func:`radial_psd`: the radially averaged 2-D power spectral density of the grid (mean
  removed, periodogram ``|FFT|^2 dx dy / (Nx Ny)`` [m^2 m^2] binned by |k|), with the
  wavenumber ``|k|`` [cycles/m] multiplied by the robot length scale, so that a field and the
  same field scaled with the robot give the same curve in these units (PSD divided by
  length_scale^4 likewise).

The length scale is the leg length (:data:`LEG_LENGTH_M`, coxa + femur + tibia of
:mod:`hexapod_gym.robot.geometry`, Appendix A): the reach that sets which steps a leg can take.
Block fields are sampled at one value per block (their tops, the Appendix E-2 convention);
other terrains on a regular grid of ``height_at``.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from hexapod_gym.robot import geometry
from hexapod_gym.terrain.base import Terrain

#: The robot length scale [m]: coxa + femur + tibia (robot/geometry.py, Appendix A link lengths).
LEG_LENGTH_M = geometry.COXA_LENGTH_M + geometry.FEMUR_LENGTH_M + geometry.TIBIA_LENGTH_M


@dataclass(frozen=True)
class GridStatistics:
    """Height statistics of a grid [m] (slope dimensionless), and the length scale used."""

    rms_height_m: float
    height_range_m: float
    max_step_m: float
    rms_slope: float
    spacing_m: float
    length_scale_m: float

    def relative(self) -> dict[str, float]:
        """The height figures as fractions of the length scale (slope as is)."""
        ell = self.length_scale_m
        return {"rms_height": self.rms_height_m / ell, "height_range": self.height_range_m / ell,
                "max_step": self.max_step_m / ell, "rms_slope": self.rms_slope,
                "spacing": self.spacing_m / ell}

    def as_dict(self) -> dict[str, float]:
        return asdict(self)


def _check_grid(heights_m: np.ndarray, spacing_m: float) -> np.ndarray:
    h = np.asarray(heights_m, dtype=float)
    if h.ndim != 2 or min(h.shape) < 2:
        raise ValueError(f"heights_m must be a 2-D grid of at least 2 x 2, got shape {h.shape}")
    if not np.all(np.isfinite(h)):
        raise ValueError("heights_m has non-finite values")
    if not (np.isfinite(spacing_m) and spacing_m > 0):
        raise ValueError(f"spacing_m must be > 0, got {spacing_m}")
    return h


def grid_statistics(heights_m: np.ndarray, spacing_m: float,
                    length_scale_m: float = LEG_LENGTH_M) -> GridStatistics:
    """RMS height, range, largest neighbour step and RMS slope of a height grid.

    heights_m: (nx, ny) [m] at a regular ``spacing_m`` [m]; length_scale_m [m] for
    :meth:`GridStatistics.relative`. The RMS slope is sqrt(mean(dh/dx^2) + mean(dh/dy^2)) with
    forward differences (a block field's slope is its steps over the block size).
    """
    h = _check_grid(heights_m, spacing_m)
    if not length_scale_m > 0:
        raise ValueError(f"length_scale_m must be > 0, got {length_scale_m}")
    dx, dy = np.diff(h, axis=0), np.diff(h, axis=1)
    rms = float(np.sqrt(np.mean((h - h.mean()) ** 2)))
    step = float(max(np.abs(dx).max(), np.abs(dy).max()))
    slope = float(np.sqrt(np.mean((dx / spacing_m) ** 2) + np.mean((dy / spacing_m) ** 2)))
    return GridStatistics(rms, float(np.ptp(h)), step, slope, float(spacing_m),
                          float(length_scale_m))


def radial_psd(heights_m: np.ndarray, spacing_m: float, length_scale_m: float = LEG_LENGTH_M,
               n_bins: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Radially averaged 2-D PSD of a height grid in robot-relative units.

    Returns (k_rel, psd_rel): bin-centre wavenumbers |k| [cycles/m] x length_scale_m
    (dimensionless: cycles per leg length), and the mean of the 2-D periodogram
    |FFT(h - mean)|^2 dx dy / (Nx Ny) [m^4] over each bin divided by length_scale_m^4. The DC
    term is left out; bins run from 0 to the Nyquist wavenumber 1 / (2 spacing); empty bins are
    dropped. By Parseval the periodogram summed times dk_x dk_y is the height variance.
    """
    h = _check_grid(heights_m, spacing_m)
    nx, ny = h.shape
    spectrum = np.abs(np.fft.fft2(h - h.mean())) ** 2 * spacing_m ** 2 / (nx * ny)
    kx = np.fft.fftfreq(nx, d=spacing_m)
    ky = np.fft.fftfreq(ny, d=spacing_m)
    k = np.hypot(kx[:, None], ky[None, :])
    nyquist = 0.5 / spacing_m
    n_bins = n_bins or max(2, min(nx, ny) // 2)
    edges = np.linspace(0.0, nyquist, n_bins + 1)
    keep = (k > 0) & (k <= nyquist)
    idx = np.clip(np.digitize(k[keep], edges) - 1, 0, n_bins - 1)
    sums = np.bincount(idx, weights=spectrum[keep], minlength=n_bins)
    counts = np.bincount(idx, minlength=n_bins)
    centres = 0.5 * (edges[1:] + edges[:-1])
    filled = counts > 0
    return (centres[filled] * length_scale_m,
            sums[filled] / counts[filled] / length_scale_m ** 4)


def sample_grid(terrain: Terrain, x_range_m: tuple[float, float], y_range_m: tuple[float, float],
                spacing_m: float) -> np.ndarray:
    """``terrain.height_at`` on a regular grid over the ranges [m] (both ends included)."""
    if not spacing_m > 0:
        raise ValueError(f"spacing_m must be > 0, got {spacing_m}")
    xs = np.arange(x_range_m[0], x_range_m[1] + 1e-9, spacing_m)
    ys = np.arange(y_range_m[0], y_range_m[1] + 1e-9, spacing_m)
    return np.array([[terrain.height_at(float(x), float(y)) for y in ys] for x in xs])


def terrain_grid(terrain: Terrain) -> tuple[np.ndarray, float]:
    """The height grid [m] and its spacing [m] that characterise ``terrain``.

    Block fields: the block tops, one per block (spacing = block size). Terrains with a
    ``height_grid()`` method (heightfields, slopes, steps): theirs. Others: ``height_at``
    at 1 cm over the 1.2 m x 1.2 m around the origin.
    """
    from hexapod_gym.terrain.blocks import BlockField

    if isinstance(terrain, BlockField):
        return terrain.block_top_m(), terrain.block_size_m
    grid = getattr(terrain, "height_grid", None)
    if callable(grid):
        return grid()
    return sample_grid(terrain, (-0.6, 0.6), (-0.6, 0.6), 0.01), 0.01


def describe(terrain: Terrain, length_scale_m: float = LEG_LENGTH_M) -> dict:
    """Statistics, relative figures and the PSD of ``terrain`` (see :func:`terrain_grid`)."""
    h, spacing = terrain_grid(terrain)
    stats = grid_statistics(h, spacing, length_scale_m)
    k_rel, psd_rel = radial_psd(h, spacing, length_scale_m)
    return {"statistics": stats.as_dict(), "relative": stats.relative(),
            "psd": {"k_cycles_per_leg_length": k_rel.tolist(),
                    "psd_per_leg_length4": psd_rel.tolist()}}
