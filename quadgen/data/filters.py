"""Zero-phase temporal smoothing of motion tracks, batched over channels.

All functions filter along one time dimension (``dim``, default 0) of a
tensor of any shape and return a float64 tensor of the same shape; every
other dimension is an independent channel, filtered in one call (scipy's
filters run along an axis of an N-d array, no Python loop over frames or
channels).

* :func:`butterworth` - forward-backward (zero-phase) Butterworth low-pass
  (``scipy.signal.sosfiltfilt``). The ends are padded by odd reflection about
  the end sample, long enough for the filter transient to die out, so a
  constant or a linear ramp passes unchanged (to ~1e-9) and there is no lag.
  The effective order is twice ``order`` and the gain at ``cutoff_hz`` is
  -6 dB (two passes of -3 dB).
* :func:`savgol` - Savitzky-Golay: a local least-squares polynomial of degree
  ``polyorder`` over ``window`` frames; preserves polynomials up to that
  degree exactly, including at the ends (``mode='interp'``).
* :func:`smooth_rotations` - smooths unit quaternions (w, x, y, z) through the
  continuous 6D representation (first two matrix columns), re-orthonormalised
  by Gram-Schmidt; no hemisphere flips, no wrap-around problems.
* :func:`smooth` - dispatch on a method name, ``'none'`` passes through.

Very short tracks (fewer frames than the filter needs) are returned unchanged
rather than raising: a 3-frame clip has nothing to smooth.
"""

from __future__ import annotations

import math

import numpy as np
import torch
from scipy import signal
from torch import Tensor

from quadgen.utils import rotations as rot

__all__ = ["butterworth", "savgol", "smooth", "smooth_rotations", "FILTER_METHODS"]

FILTER_METHODS = ("butterworth", "savgol", "none")


def _to_numpy(x: Tensor, dim: int) -> tuple[np.ndarray, int]:
    x = torch.as_tensor(x, dtype=torch.float64)
    return x.detach().cpu().numpy(), dim % max(x.dim(), 1)


def butterworth(x: Tensor, fps: float, cutoff_hz: float, order: int = 2, dim: int = 0) -> Tensor:
    """Zero-phase Butterworth low-pass of ``x`` along ``dim``.

    Args:
        x: (..., T, ...) tensor.
        fps: sampling rate of the track (frames per second).
        cutoff_hz: -3 dB frequency of one pass; must be below fps / 2.
        order: order of one pass (the forward-backward result has twice it).
    """
    if not (0.0 < cutoff_hz < 0.5 * fps):
        raise ValueError(f"cutoff_hz must be in (0, fps/2 = {0.5 * fps}), got {cutoff_hz}")
    if order < 1:
        raise ValueError(f"order must be >= 1, got {order}")
    arr, axis = _to_numpy(x, dim)
    T = arr.shape[axis] if arr.ndim else 0
    if T < 2 * order + 2:
        return torch.as_tensor(arr.copy(), dtype=torch.float64)
    sos = signal.butter(order, cutoff_hz, btype="low", fs=fps, output="sos")
    # Transient length: a few time constants of the slowest pole, in frames.
    poles = np.concatenate([np.roots(s[3:]) for s in sos])
    slowest = float(np.max(np.abs(poles)))  # radius of the z-plane pole closest to the unit circle
    settle = int(math.ceil(np.log(1e-9) / np.log(max(slowest, 1e-6)))) if slowest > 0 else 1
    padlen = min(T - 1, max(3 * (2 * len(sos) + 1), settle))
    y = signal.sosfiltfilt(sos, arr, axis=axis, padtype="odd", padlen=padlen)
    return torch.from_numpy(np.ascontiguousarray(y))


def savgol(x: Tensor, window: int = 9, polyorder: int = 3, dim: int = 0) -> Tensor:
    """Savitzky-Golay smoothing along ``dim`` (odd ``window`` frames, degree ``polyorder``)."""
    if window % 2 == 0 or window < 3:
        raise ValueError(f"window must be odd and >= 3, got {window}")
    if not (0 <= polyorder < window):
        raise ValueError(f"polyorder must be in [0, window), got {polyorder}")
    arr, axis = _to_numpy(x, dim)
    T = arr.shape[axis] if arr.ndim else 0
    if T < window:
        # Shrink the window to the track (keeping it odd and > polyorder).
        w = T if T % 2 == 1 else T - 1
        if w <= polyorder:
            return torch.as_tensor(arr.copy(), dtype=torch.float64)
        window = w
    y = signal.savgol_filter(arr, window, polyorder, axis=axis, mode="interp")
    return torch.from_numpy(np.ascontiguousarray(y))


def smooth(x: Tensor, fps: float, method: str = "butterworth", cutoff_hz: float = 8.0, order: int = 2,
           window: int = 9, polyorder: int = 3, dim: int = 0) -> Tensor:
    """Smooth with the named method (:data:`FILTER_METHODS`)."""
    if method == "butterworth":
        return butterworth(x, fps, cutoff_hz, order=order, dim=dim)
    if method == "savgol":
        return savgol(x, window=window, polyorder=polyorder, dim=dim)
    if method == "none":
        return torch.as_tensor(x, dtype=torch.float64).clone()
    raise ValueError(f"unknown filter method {method!r}; expected one of {FILTER_METHODS}")


def smooth_rotations(q: Tensor, fps: float, method: str = "butterworth", dim: int = 0, **kwargs) -> Tensor:
    """Smooth a track of unit quaternions (w, x, y, z) via the 6D representation."""
    if method == "none":
        return torch.as_tensor(q, dtype=torch.float64).clone()
    q = torch.as_tensor(q, dtype=torch.float64).movedim(dim, 0)
    d6 = rot.quat_to_6d(q)
    d6 = smooth(d6, fps, method=method, dim=0, **kwargs)
    out = rot.make_continuous(rot.sixd_to_quat(d6), dim=0)
    return out.movedim(0, dim)
